"""
Package exceptions and plan status codes.

Exceptions are for programming errors and for the core's input checks; the planning pipeline
turns every expected failure into a :class:`Status` value with a message (DESIGN.md,
"Errors are values, not crashes").
"""
import enum


class RpcPlanningError(Exception):
    """Root of every exception raised by rpc_planning."""


class ConfigError(RpcPlanningError):
    """A configuration or scenario file is malformed."""


class InvalidInputError(RpcPlanningError, ValueError):
    """An input value is wrong; the message says what and what to change."""


class IKError(InvalidInputError):
    """
    An inverse-kinematics request cannot be satisfied.

    Attributes
    ----------
    code : str
        ``'UNREACHABLE'``, ``'JOINT_LIMIT'`` or ``'SINGULAR'``.
    joint : str or None
        Name of the offending joint, when one is to blame.
    index : int or None
        Flat index of the first offending pose in a batch.

    """

    def __init__(self, message, code='UNREACHABLE', joint=None, index=None):
        super().__init__(message)
        self.code = code
        self.joint = joint
        self.index = index


class Status(enum.Enum):
    """
    Outcome of a plan, with the MoveIt ``moveit_msgs/MoveItErrorCodes`` value it maps to.

    A MoveIt value is used wherever its meaning fits; our codes without a MoveIt counterpart
    are at -100 and below, outside MoveIt's range (1, 99999, -1 ... -31). The one table is in
    docs/ros_interface.md.
    """

    OK = 1                    # SUCCESS
    PLANNING_FAILED = -1      # PLANNING_FAILED: the optimiser found nothing collision-free
    MOTION_PLAN_INVALIDATED_BY_ENVIRONMENT_CHANGE = -3   # same name: a replan had to stop
    TIMED_OUT = -6            # TIMED_OUT: planning time budget spent, nothing feasible yet
    CANCELED = -7             # PREEMPTED: cancelled or superseded by a newer request
    START_IN_COLLISION = -10  # START_STATE_IN_COLLISION
    GOAL_IN_COLLISION = -12   # GOAL_IN_COLLISION
    ROBOT_STATE_STALE = -23   # ROBOT_STATE_STALE: no joint_states newer than max_state_age
    START_STATE_INVALID = -26  # START_STATE_INVALID: the start outside the joint limits
    INVALID_GOAL = -27        # GOAL_STATE_INVALID: joint waypoint outside Table 4.2's limits
    UNREACHABLE = -31         # NO_IK_SOLUTION
    INVALID_INPUT = -100      # (none in MoveIt) malformed request: JSON, schema, NaN, markers
    INFEASIBLE = -101         # (none in MoveIt) no trajectory meets the dynamic limits
    QUEUE_FULL = -102         # (outside MoveIt's range) the planner's request queue is full

    @property
    def error_code(self):
        """MoveIt-style integer error code (1 is success)."""
        return self.value
