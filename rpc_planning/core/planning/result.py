"""What :func:`~rpc_planning.core.planning.pipeline.plan` returns: status, reason, report."""
import dataclasses
import enum
from typing import Any, Optional

from rpc_planning.core.errors import Status


class Failure(enum.Enum):
    """Why a plan failed, finer than :class:`Status`; callers branch on this, not on text."""

    INVALID_INPUT = 'invalid_input'                  # malformed request, option or obstacle
    INVALID_GOAL = 'invalid_goal'                    # joint waypoint outside the limits
    UNREACHABLE = 'unreachable'                      # no IK solution for a waypoint
    START_IN_COLLISION = 'start_in_collision'
    START_STATE_INVALID = 'start_state_invalid'      # the start outside the joint limits
    GOAL_IN_COLLISION = 'goal_in_collision'
    NO_PATH = 'no_path'                              # stage one (section 5.1) found no path
    NO_FEASIBLE_TRAJECTORY = 'no_feasible_trajectory'  # the optimiser found nothing feasible
    TIME_BUDGET = 'time_budget'                      # ... and its time budget ran out
    DENSE_LIMITS = 'dense_limits'                    # the sample_period re-check breaks a limit
    DENSE_COLLISION = 'dense_collision'              # ... or passes into an obstacle (FCL)
    CANCELED = 'canceled'
    ERROR = 'error'                                  # an exception inside the planner
    QUEUE_FULL = 'queue_full'                        # the node's request queue was full
    ROBOT_STATE_STALE = 'robot_state_stale'          # start: current without a fresh state
    ENVIRONMENT_CHANGED = 'environment_changed'      # a new obstacle made the robot stop


# The failure a status stands for when no finer reason is given (e.g. a node's own reports).
STATUS_FAILURES = {Status.INVALID_INPUT: Failure.INVALID_INPUT,
                   Status.INVALID_GOAL: Failure.INVALID_GOAL,
                   Status.UNREACHABLE: Failure.UNREACHABLE,
                   Status.START_IN_COLLISION: Failure.START_IN_COLLISION,
                   Status.START_STATE_INVALID: Failure.START_STATE_INVALID,
                   Status.GOAL_IN_COLLISION: Failure.GOAL_IN_COLLISION,
                   Status.INFEASIBLE: Failure.NO_FEASIBLE_TRAJECTORY,
                   Status.TIMED_OUT: Failure.TIME_BUDGET,
                   Status.CANCELED: Failure.CANCELED,
                   Status.PLANNING_FAILED: Failure.ERROR,
                   Status.QUEUE_FULL: Failure.QUEUE_FULL,
                   Status.ROBOT_STATE_STALE: Failure.ROBOT_STATE_STALE,
                   Status.MOTION_PLAN_INVALIDATED_BY_ENVIRONMENT_CHANGE:
                       Failure.ENVIRONMENT_CHANGED}


def _zero_timing() -> dict:
    return {'path_s': 0.0, 'trajectory_s': 0.0, 'total_s': 0.0}


@dataclasses.dataclass
class PlanResult:
    """
    Outcome of :func:`plan`. ``report()`` gives the JSON report (plan_report.schema.json).

    ``failure`` is None for a successful plan; when a failed result is built without one it
    is the status' default (:data:`STATUS_FAILURES`).
    """

    status: Status
    message: str
    request_id: Optional[str] = None
    timing: dict = dataclasses.field(default_factory=_zero_timing)
    options: Optional[dict] = None
    algorithm: Optional[dict] = None
    objective: Optional[dict] = None
    trajectory: Optional[dict] = None
    peaks: Optional[dict] = None
    limits: Optional[dict] = None
    violations: Optional[dict] = None
    path: Optional[dict] = None
    min_clearance_m: Optional[float] = None
    #: How far each obstacle of the request was grown before planning (options.
    #: safety_margin; request order): min_clearance_m is to the grown ones, so the obstacles
    #: as given are at least min_clearance_m + their margin away.
    safety_margins_m: Optional[list] = None
    spline: Any = None
    failure: Optional[Failure] = None
    #: The published points the final check passed (verify.PublishedTrajectory): what the
    #: node sends, so what is checked is what is published by identity.
    points: Any = None

    def __post_init__(self):
        if self.failure is None and self.status is not Status.OK:
            self.failure = STATUS_FAILURES[self.status]

    @property
    def ok(self) -> bool:
        """True when a trajectory (or the requested path) was planned."""
        return self.status is Status.OK

    def report(self, dense: bool = True) -> dict:
        """Return the JSON report; ``dense=False`` leaves the sampled trajectory arrays empty."""
        out = {'request_id': self.request_id, 'status': self.status.name,
               'error_code': self.status.error_code, 'message': self.message,
               'timing': self.timing}
        for key in ('algorithm', 'objective', 'peaks', 'limits', 'violations', 'path',
                    'min_clearance_m', 'safety_margins_m'):
            value = getattr(self, key)
            if value is not None:
                out[key] = value
        if self.trajectory is not None:
            traj = dict(self.trajectory)
            if not dense:
                for key in ('t', 'positions', 'velocities', 'accelerations', 'jerks', 'efforts'):
                    traj[key] = []
            out['trajectory'] = traj
        return out
