"""
``plan(request) -> PlanResult``: the one entry point of the CLI and the nodes.

A request is the scenario format of ``msg_schemas/plan_request.schema.json`` (already parsed
into a dict). Every expected failure becomes a :class:`PlanResult` with a status and a message
that says what to change; no exception escapes :func:`plan` for bad input.
"""
import dataclasses
import time
import types
from typing import Any, Callable, Optional

import numpy as np

from rpc_planning.core import validation
from rpc_planning.core.errors import IKError, InvalidInputError, RpcPlanningError, Status
from rpc_planning.core.model.robot import RpcRobot
from rpc_planning.core.planning import budget, gradients, optim, warm
from rpc_planning.core.planning.evaluator import LogScaledProblem, TrajectoryEvaluator
from rpc_planning.core.planning.obstacles import LINK_HALF_WIDTH, CollisionModel, \
    obstacle_from_dict
from rpc_planning.core.planning.optim.slsqp import feasible_start
from rpc_planning.core.planning.options import PlanOptions
from rpc_planning.core.planning.path_search import check_waypoints, plan_waypoint_path
from rpc_planning.core.planning.regions import JointSpaceCollision
from rpc_planning.core.planning.replan import grown, obstacle_margins
from rpc_planning.core.planning.repair import MAX_ROUNDS, check_and_repair, describe_candidate
from rpc_planning.core.planning.result import STATUS_FAILURES, Failure, PlanResult
from rpc_planning.core.planning.t7m import T7MEvaluator
from rpc_planning.core.planning.validity import ValidityChecker
from rpc_planning.core.planning.waypoints import resolve_from, resolve_waypoints
from rpc_planning.core.planning.verify import TOLERANCE as VERIFY_TOLERANCE, verify

__all__ = ['Failure', 'PlanContext', 'PlanOptions', 'PlanResult', 'plan', 'resolve_waypoints']


@dataclasses.dataclass
class PlanContext:
    """
    Everything one plan carries from stage to stage (replaces long parameter lists).

    ``waypoints`` (n, 5) are joint-space; ``start_derivatives`` (3, 5) the velocity,
    acceleration and jerk at t = 0 of a replan (None: at rest). Times are
    ``time.perf_counter()`` values.
    """

    robot: RpcRobot
    options: PlanOptions
    started: float
    request_id: Optional[str] = None
    waypoints: Any = None
    obstacles: list = dataclasses.field(default_factory=list)
    collision: Optional[CollisionModel] = None
    start_q: Any = None
    start_derivatives: Any = None
    should_stop: Optional[Callable[[], bool]] = None
    progress: Optional[Callable[[int, float, float], None]] = None
    path: Optional[dict] = None
    path_s: float = 0.0
    trajectory_started: float = 0.0
    warm_start: Optional[dict] = None
    warm_used: bool = False       # the old path or the old times were used (plan's fallback)
    #: How far each obstacle of the request was grown (options.safety_margin), request order.
    safety_margins: Optional[list] = None
    _options_dict: Optional[dict] = None

    def options_dict(self):
        """``options.to_dict()``, built once per plan (the path stage and the result read it)."""
        if self._options_dict is None:
            self._options_dict = self.options.to_dict()
        return self._options_dict

    def result(self, status, message, failure=None, **fields):
        """Build a :class:`PlanResult` with this plan's id and its total time stamped now."""
        if self.safety_margins is not None:
            fields.setdefault('safety_margins_m', [float(m) for m in self.safety_margins])
            reduced = [f'{o.ident} {m * 1e3:.1f} mm' for o, m in
                       zip(self.obstacles, self.safety_margins)
                       if m < self.options.safety_margin]
            if reduced and status is Status.OK:
                message = (f'{message}; safety margin {self.options.safety_margin * 1e3:.1f} mm '
                           f'reduced for {", ".join(reduced)}: a waypoint or the start is '
                           'closer to it (move the waypoint away for the full margin)')
            elif status in (Status.INFEASIBLE, Status.PLANNING_FAILED) and \
                    max(self.safety_margins, default=0.0) > 0:
                # What to change: the margin may be what leaves no room (bench_safety_margin:
                # 3 of 100 replans around a new sphere).
                message = (f'{message} (planned with every obstacle grown by safety_margin '
                           f'{self.options.safety_margin * 1e3:.1f} mm; a smaller one may plan)')
        result = PlanResult(status=status, message=message, request_id=self.request_id,
                            failure=failure, **fields)
        result.timing['total_s'] = time.perf_counter() - self.started
        return result


def _fail(status, message, request_id, started, failure=None):
    result = PlanResult(status, message, request_id=request_id, failure=failure)
    result.timing['total_s'] = time.perf_counter() - started
    return result


def plan(request: dict, robot: Optional[RpcRobot] = None,
         should_stop: Optional[Callable[[], bool]] = None,
         progress: Optional[Callable[[int, float, float], None]] = None,
         start_state: Optional[dict] = None,
         warm_start: Optional[dict] = None) -> PlanResult:
    """
    Plan a collision-free, dynamically feasible trajectory for a request.

    Parameters
    ----------
    request : dict
        Parsed request/scenario (plan_request.schema.json); its ``options`` are the fields of
        :class:`PlanOptions`.
    robot : RpcRobot, optional
        The robot model; the shipped ``config/rpc.yaml`` one when absent.
    should_stop : callable, optional
        Polled once per optimiser iteration; True cancels the plan (status CANCELED).
    progress : callable, optional
        progress(iteration, best_objective, best_violation).
    start_state : dict, optional
        Replanning from a moving state: ``q`` (5,) replaces the first waypoint and
        ``derivatives`` (3, 5) (velocity, acceleration, jerk) become the spline's boundary
        values at t = 0, so the new trajectory joins the old one without a jump.
    warm_start : dict, optional
        ``warm.warm_start_from(executing_result, splice_s)`` for a replan from the state at
        ``splice_s`` (with ``start_state``): the old path is kept when it still clears the
        obstacles, and the optimiser ('gradient') starts from the old waypoint times.

    Returns
    -------
    PlanResult
        ``status`` and ``failure`` say what happened; no exception escapes for bad input.

    """
    started = time.perf_counter()
    request_id = request.get('request_id') if isinstance(request, dict) else None
    try:
        robot = robot or RpcRobot.from_config()
        # Every number is checked before any FCL or Numba call (a NaN tool angle used to
        # segfault FCL): core/validation.py, issue 14.
        validation.check_request(request, robot)
        if start_state is not None:
            validation.check_start_state(start_state)
        if warm_start is not None:
            validation.check_warm_start(warm_start)

        def new_context(warm_start):
            context = PlanContext(robot=robot,
                                  options=PlanOptions.from_dict(request.get('options')),
                                  started=started, request_id=request_id,
                                  should_stop=should_stop, progress=progress,
                                  warm_start=warm_start)
            if start_state is not None:
                context.start_q = np.asarray(start_state['q'], dtype=float)
                context.start_derivatives = np.asarray(start_state['derivatives'],
                                                       dtype=float)
            return context
        context = new_context(warm_start)
        with budget.deadline(context.options.time_budget_s):
            result = _plan(context, request)
            if context.warm_used and result.status in WARM_RETRIED:
                # A warm start never costs a plan the cold one finds: the old path or times
                # can lead where no trajectory passes the final check (red-team: INFEASIBLE
                # on the old path, OK from scratch in 30 ms).
                failed = result
                result = _plan(new_context(None), request)
                if result.algorithm is not None:
                    result.algorithm['repairs'] = [
                        f'warm start dropped: the warm replan ended {failed.status.name} '
                        f'({failed.message[:120]}); planned cold'] + list(
                            result.algorithm.get('repairs', []))
            return result
    except budget.BudgetExceeded as exc:
        return _fail(Status.TIMED_OUT, f'{exc} before a trajectory was checked; raise '
                     'planning_time_budget (options.time_budget_s) or simplify the request '
                     '(fewer waypoints, a larger step_radius)', request_id, started,
                     Failure.TIME_BUDGET)
    except optim.Cancelled:
        return _fail(Status.CANCELED, 'plan cancelled (a ~/cancel call or a newer request)',
                     request_id, started)
    except IKError as exc:
        status = Status.INVALID_GOAL if exc.code == 'JOINT_LIMIT' and 'cartesian' not in \
            request.get('waypoints', {}) else Status.UNREACHABLE
        if exc.code == 'INVALID':
            status = Status.INVALID_INPUT
        return _fail(status, str(exc), request_id, started)
    except InvalidInputError as exc:
        return _fail(Status.INVALID_INPUT, str(exc), request_id, started)
    except (RpcPlanningError, ValueError, TypeError, KeyError, np.linalg.LinAlgError) as exc:
        return _fail(Status.PLANNING_FAILED, f'planning failed: {type(exc).__name__}: {exc}',
                     request_id, started, Failure.ERROR)
    except Exception as exc:   # the contract: no exception escapes plan()
        return _fail(Status.PLANNING_FAILED, f'internal error: {type(exc).__name__}: {exc}; '
                     'please report it with the request', request_id, started, Failure.ERROR)


def _plan(context, request):
    robot, options, start_q = context.robot, context.options, context.start_q
    obstacles = [obstacle_from_dict(o, i) for i, o in enumerate(request.get('obstacles', []))]
    for obs in obstacles:
        if not obs.leaves_base_axis:
            raise InvalidInputError(f'obstacle {obs.ident!r} covers the base axis of the robot '
                                    '(its footprint contains x = y = 0); the RPC cannot move '
                                    'around it: move or shrink it')
    if start_q is not None:
        # Beyond the final check's own round-off (verify.TOLERANCE of the range): a splice
        # state of a checked trajectory always passes.
        lower, upper = robot.joint_limits
        beyond = np.maximum(start_q - upper, lower - start_q) / (upper - lower)
        if np.any(beyond > VERIFY_TOLERANCE):
            j = int(np.argmax(beyond))
            return context.result(
                Status.START_STATE_INVALID,
                f'the start state is outside the joint limits: {robot.joint_names[j]} at '
                f'{start_q[j]:.4f}, its range [{lower[j]:.4f}, {upper[j]:.4f}] (Table 4.2); '
                'move the robot inside its range (the node takes a measured state up to '
                'start_tolerance beyond a limit onto it)')
        request = dict(request, waypoints=dict(request['waypoints']))
        if 'cartesian' in request['waypoints']:
            cart = [list(p) for p in request['waypoints']['cartesian']]
            cart[0] = robot.tool_position(_with_tool_angles(
                start_q, request['waypoints'].get('tool_angles'))).tolist()
            request['waypoints']['cartesian'] = cart
        else:
            joint = [list(p) for p in request['waypoints']['joint']]
            joint[0] = start_q.tolist()
            request['waypoints']['joint'] = joint
    q_way = resolve_from(robot, request['waypoints'], start_q)
    steps = np.max(np.abs(np.diff(q_way, axis=0)), axis=1)
    if np.any(steps < 1e-9):
        index = int(np.argmax(steps < 1e-9))
        if index == 0 and start_q is not None:
            raise InvalidInputError('the start state is already at waypoint 1 (within 1e-9): '
                                    'nothing is left to plan to it; drop the waypoints already '
                                    'reached from the request')
        raise InvalidInputError(f'waypoints {index} and {index + 1} are identical; remove the '
                                'duplicate')
    if options.safety_margin > 0 and obstacles:
        # Room for the tracking error (options.safety_margin): each obstacle is planned grown,
        # less where a waypoint or the start is closer to it (replan.obstacle_margins).
        context.safety_margins = obstacle_margins(robot, request['obstacles'], q_way,
                                                  options.safety_margin)
        obstacles = [obstacle_from_dict(grown(o, m), i) for i, (o, m) in
                     enumerate(zip(request['obstacles'], context.safety_margins))]
    elif obstacles:
        context.safety_margins = [0.0] * len(obstacles)
    context.obstacles = obstacles
    context.collision = collision = CollisionModel(robot, obstacles) if obstacles else None
    path = None
    reused = None
    if context.warm_start is not None and start_q is not None and collision is not None and \
            'cartesian' in request['waypoints']:
        cartesian = request['waypoints']['cartesian']
        reused = warm.reuse_path(robot, collision, context.warm_start, start_q, cartesian[-1],
                                 request['waypoints'].get('tool_angles'), via=cartesian[1:-1])
    if reused is not None:
        context.warm_used = True
        points, q_way = reused
        path = {'points': points.tolist(), 'steps': [], 'algorithm': 'reused', 'evaluations': 0,
                'reused': True,
                'clearance_points_m': [float(c) for c in collision.clearance(q_way)]}
    elif collision is not None:
        # Stage one: the geometric validity of every waypoint, then a path per leg
        # (section 5.1's sphere stepping, backtracking, OMPL; core/planning/path_search.py).
        checker = ValidityChecker(robot, obstacles, collision,
                                  tool_angles=request['waypoints'].get('tool_angles'))
        if not options.path_only:
            checker.use_joint_ranges(robot, obstacles)   # what the trajectory stage constrains
        cartesian = request['waypoints'].get('cartesian')
        if cartesian is not None:
            # The robot is where it is: a start outside the workspace box is planned from
            # (ValidityChecker.contain_start); goals outside it stay INVALID_GOAL.
            checker.contain_start(cartesian[0])
        refusal = check_waypoints(checker, q_way, None if cartesian is None
                                  else np.asarray(cartesian, dtype=float))
        if refusal is not None:
            return context.result(*refusal, STATUS_FAILURES.get(refusal[0]))
        with budget.stage('the path stage'):
            path, q_path, leg = plan_waypoint_path(
                robot, checker, request['waypoints'], q_way, obstacles, context.options_dict(),
                budget.stop_with_deadline(context.should_stop, 'the path stage'))
        if leg is not None:
            failure = Failure.NO_PATH if leg.status is Status.PLANNING_FAILED else \
                STATUS_FAILURES.get(leg.status)
            return context.result(leg.status, leg.message, failure, path=path)
        q_way = q_path
        validation.check_path_points(len(q_way), options.step_radius)
        if start_q is not None:   # the measured or splice state itself, not an IK solution
            q_way[0] = start_q
    context.path_s = time.perf_counter() - context.started
    if path is None:
        path = {'points': robot.tool_position(q_way).tolist(), 'steps': [], 'method': 'straight'}
    path['joint'] = q_way.tolist()
    context.waypoints, context.path = q_way, path
    if options.path_only:
        result = context.result(Status.OK, 'path planned (path only)', path=path,
                                options=context.options_dict())
        result.timing['path_s'] = context.path_s
        return result

    context.trajectory_started = time.perf_counter()
    # The last repair of a contact the final check still finds: via points, the midpoints of
    # the FCL-verified joint-space segments around it (the spline through them hugs the
    # verified polyline more tightly), at most VIA_ROUNDS times.
    via = []
    for _ in range(VIA_ROUNDS + 1):
        result = _optimise_with_ranges(context)
        around = _via_target(context, result)
        if around is None:
            break
        denser, added = _via_points(context.waypoints, *around[:2])
        if len(denser) > validation.MAX_PATH_POINTS:
            break
        context.waypoints = denser
        via.append(f'{added} via points (midpoints of the verified joint-space segments) '
                   f'{around[2]}')
    if via and result.algorithm is not None:
        result.algorithm['repairs'] = via + list(result.algorithm.get('repairs', []))
    return result


def _with_tool_angles(q, tool_angles):
    """
    ``q`` (5,) with theta4, theta5 set to the request's ``tool_angles`` (None: tool down).

    The path stage steps the tool point with the request's tool angles. A measured start
    holds its wrist off them by the tracking error (0.05 rad on theta4): its own tool point
    then needs d3 beyond its limit with the tool down at the edge of the reach, and every
    leg from it was blocked (red team's trial re-run: four trials, from two rest states,
    failed PLANNING_FAILED after 30 s of OMPL; the one reproduced needs d3 = 0.3019 m).
    The arm joints' point with the request's wrist is reachable by construction; the
    trajectory itself still starts at ``q``.
    """
    from rpc_planning.core.model.kinematics import TOOL_DOWN
    out = np.array(q, dtype=float)
    out[3:5] = TOOL_DOWN if tool_angles is None else tool_angles
    return out


#: Rounds of via points around a contact the final check finds (_plan, _via_points).
VIA_ROUNDS = 2
#: A path from a moving start that no timing fits is densified while it has fewer points
#: (_via_target).
MOVING_START_POINTS = 5
#: Statuses after which a warm replan is planned again cold (plan).
WARM_RETRIED = (Status.INFEASIBLE, Status.PLANNING_FAILED)


def _via_target(context, result):
    """
    Return (waypoint times, time, what) to add via points around, or None.

    Two failures are repaired so:

    - a contact the final check finds: the segments around it are halved;
    - for a replan from a moving state, no feasible timing at all on a path of fewer than
      :data:`MOVING_START_POINTS` points: every segment is halved (time None). The start's
      velocity, acceleration and jerk fix the first span's shape, and through two to four
      points the spline cannot absorb them within the joint ranges. Blocked replans of
      random scenes (``bench/bench_blocked_replans.py``): 6 of 201 failed INFEASIBLE, d2 or
      d3 leaving its range, where a plan from rest on the same path needs no via point. The
      four on 2-3 points plan once they have 5; the two on 11 points failed at 21 and 41 as
      well (1.1 and 1.9 s more each).
    """
    if result.failure is Failure.DENSE_COLLISION:
        contact = getattr(result, 'contact_time', None)
        if contact is not None:
            return (result.trajectory['waypoint_times'], contact,
                    f'around the contact at t = {contact:.4f} s')
    elif result.failure is Failure.NO_FEASIBLE_TRAJECTORY and \
            len(context.waypoints) < MOVING_START_POINTS and \
            context.start_derivatives is not None and \
            np.any(context.start_derivatives != 0.0) and \
            getattr(result, 'violation_time', None) is not None:
        return (None, None, 'on every segment: no timing met the limits from the moving '
                f'start ({result.violation_time:.4f} s in, the closest candidate)')
    return None


def _via_points(q_way, times, contact):
    """
    Insert the midpoints of the segments around a contact into the waypoints.

    The segment holding time ``contact`` (waypoint times ``times``) and its two neighbours are
    halved; every segment when ``contact`` is None. Returns the new waypoints (n + added, 5)
    and the number added.
    """
    q_way = np.asarray(q_way, float)
    if contact is None:
        halve = np.arange(len(q_way) - 1)
    else:
        k = int(np.clip(np.searchsorted(times, contact) - 1, 0, len(q_way) - 2))
        halve = np.arange(max(k - 1, 0), min(k + 2, len(q_way) - 1))
    mids = 0.5 * (q_way[halve] + q_way[halve + 1])
    return np.insert(q_way, halve + 1, mids, axis=0), int(halve.size)


def _optimise_with_ranges(context):
    """
    Optimise under the collision ranges, then inflated, then without them.

    First the thesis' joint-space ranges (tool and arm axes, Eq. 5.52-5.54); if the dense FCL
    re-check still finds contact, once more with the ranges inflated by the links'
    half-width (obstacles.LINK_HALF_WIDTH, conservative against the FCL link geometry).
    When the ranges alone leave no feasible timing (the spline must bulge deeper into a range
    than the FCL-verified path does), they are dropped and FCL, the final check, decides.
    """
    for inflate in ((0.0, LINK_HALF_WIDTH) if context.obstacles else (0.0,)):
        result = _optimise(context, inflate)
        if getattr(result, 'ranges_only', False):
            return _optimise(context, None)
        if result.failure is not Failure.DENSE_COLLISION:
            break
    return result


def _optimise(context, inflate):
    """Stage two (section 5.2): optimise the B-spline's time intervals, then check densely."""
    robot, options = context.robot, context.options
    checks = [] if inflate is None else [JointSpaceCollision(robot, o, inflate=inflate)
                                         for o in context.obstacles if o.leaves_base_axis]
    kind = T7MEvaluator if options.trajectory_type == 't7m' else TrajectoryEvaluator
    evaluator = kind(robot, context.waypoints, degree=options.degree,
                     objective=options.objective, n_samples=options.n_samples,
                     collision_checks=checks, start_derivatives=context.start_derivatives)
    if options.intervals is not None:
        return _fixed_timing(context, evaluator)
    bounds = evaluator.interval_bounds()
    problem = LogScaledProblem(evaluator.problem(), bounds)
    name = options.algorithm
    initial, start_evals, extra = None, 0, {}
    if name == 'gradient':
        # It searches its own starts with the compiled kernel; a replan starts from the
        # executing plan's times.
        # Only on the old path: on a new one the old times are a guess, and one SLSQP run from
        # it ended at up to 1.7x the objective of the cold starts (issue 15).
        if context.warm_start is not None and warm.on_old_path(context.warm_start,
                                                               context.waypoints):
            h_warm = warm.initial_intervals(context.warm_start, context.waypoints)
            extra.update(warm_start=problem.to_unit(np.clip(h_warm, bounds[0], bounds[1])),
                         strict_warm_start=True)
            context.warm_used = True
    else:
        # Seed every method with the best feasible point of the uniform time-scaling ray
        # between the lateral bounds (24 evaluations): the metaheuristics keep it as one
        # initial member.
        start, start_evals = feasible_start(problem, problem.bounds)
        initial = start[None]
    # The optimiser returns its best feasible point when its share of the budget is spent;
    # the rest is kept for the dense re-check (the hard deadline stops either beyond it).
    left = budget.remaining()
    settings = optim.settings_for(name, population=options.population,
                                  iterations=options.iterations, tol_cov=options.tol_cov,
                                  tol_fp=options.tol_fp, initial=initial,
                                  should_stop=budget.stop_with_deadline(
                                      context.should_stop, 'the trajectory stage'),
                                  progress=context.progress,
                                  time_budget_s=None if left == float('inf') else
                                  max(0.0, left - min(0.2 * options.time_budget_s, 2.0)),
                                  **extra)
    validation.check_iteration_work(settings.population, len(context.waypoints))
    optimiser_started = time.perf_counter()
    try:
        result = optim.get(name)(problem, problem.bounds, np.random.default_rng(options.seed),
                                 settings)
    except gradients.WarmStartFailed as exc:   # plan() plans again cold
        return context.result(Status.INFEASIBLE, str(exc), Failure.NO_FEASIBLE_TRAJECTORY)
    result.evaluations += start_evals
    now = time.perf_counter()
    timing = {'path_s': context.path_s, 'trajectory_s': now - context.trajectory_started,
              'total_s': 0.0, 'optimiser_s': now - optimiser_started}
    algorithm = {'name': name, 'seed': options.seed, 'iterations': int(result.iterations),
                 'evaluations': int(result.evaluations),
                 'stop_reason': result.stop_reason.value}
    if result.x is None or not result.feasible:
        timed_out = result.stop_reason is optim.StopReason.TIME_BUDGET
        status = Status.TIMED_OUT if timed_out else Status.INFEASIBLE
        worst, ranges_only, violation_time = '', False, None
        if result.x is not None:
            closest, violation_time = describe_candidate(evaluator, problem.to_intervals(result.x))
            worst = f'; the closest candidate violates {closest}'
            margins = evaluator(problem.to_intervals(result.x)[None]).margins
            ranges_only = bool(checks) and not timed_out and all(
                m[0] <= 0 for k, m in margins.items() if k != 'collision')
        failed = context.result(status, f'no trajectory satisfies every limit{worst}; relax the '
                                'limits, move the waypoints apart or allow more iterations',
                                Failure.TIME_BUDGET if timed_out else
                                Failure.NO_FEASIBLE_TRAJECTORY, timing=timing,
                                algorithm=algorithm)
        failed.ranges_only = ranges_only
        # When the closest candidate is worst (_plan's via points for a moving start).
        failed.violation_time = violation_time
        return failed
    h = problem.to_intervals(result.x)
    with budget.stage('the dense re-check'):
        return _finish(context, evaluator, h, result, timing, algorithm, problem)


def _fixed_timing(context, evaluator):
    """No optimisation: check and report the spline at the request's ``intervals``."""
    h = np.asarray(context.options.intervals, dtype=float)
    n_int = len(context.waypoints) - 1
    if h.shape != (n_int,) or np.any(h <= 0.0):
        raise InvalidInputError(f'options.intervals needs {n_int} positive numbers (one per '
                                f'gap between the {n_int + 1} waypoints), got {h.size}; a '
                                'path stage (obstacles) changes the number of waypoints, so '
                                'fixed intervals need joint waypoints without obstacles')
    # The optimiser's value at the optimiser's sampling (n_samples), as for an optimised plan.
    result = types.SimpleNamespace(objective=float(evaluator(h[None]).objective[0]))
    timing = {'path_s': context.path_s, 'total_s': 0.0,
              'trajectory_s': time.perf_counter() - context.trajectory_started}
    algorithm = {'name': 'fixed_intervals', 'seed': context.options.seed, 'iterations': 0,
                 'evaluations': 1, 'stop_reason': 'fixed intervals (options.intervals)'}
    with budget.stage('the dense re-check'):
        return _finish(context, evaluator, h, result, timing, algorithm, max_rounds=0)


def _dense_check(evaluator, h, sample_period, collision=None):
    """Check intervals h as published (verify.verify)."""
    return verify(evaluator, evaluator.splines(h[None]), sample_period, collision)


def _reoptimiser(problem, seed):
    """
    Re-optimise from given intervals, for the repairs (repair.py).

    The default optimiser ('gradient', gradients.py) warm-started from them: SLSQP with the
    compiled kernel's batched derivatives (the back-offs the repair raised are read at every
    call), the cold starts of a first run (gradients.STARTS) and, when the warm start ends
    infeasible, the seeded PSO (100 iterations) as well: the cold starts may find only a poor
    island (random056 `time` of bench_trajectory_stage.py: 6.42 s without it, 2.87 s with it).
    The same for every algorithm: it is only the repair's local search, 10-100x faster than
    SLSQP and PSO on the NumPy evaluator (random089 `force`: 101 s -> 16 s).
    """
    def reoptimise(h):
        u0 = np.clip(problem.to_unit(h), 0.0, 1.0)
        rng = np.random.default_rng(int(seed))
        res = optim.get('gradient')(problem, problem.bounds, rng,
                                    optim.settings_for('gradient', warm_start=u0,
                                                       starts=gradients.STARTS,
                                                       search_if_warm_fails=True,
                                                       iterations=100))
        return problem.to_intervals(res.x) if res.x is not None and res.feasible else None
    return reoptimise


def _finish(context, evaluator, h, result, timing, algorithm, problem=None,
            max_rounds=MAX_ROUNDS):
    # The final check runs on the trajectory as published (the one grid, the exact spline and
    # the controller's quintics), and every constraint family has a repair (repair.py);
    # fixed intervals (options.intervals) are checked as given (max_rounds=0).
    robot = context.robot
    check_started = time.perf_counter()
    outcome = check_and_repair(evaluator, h, context.options.sample_period, context.collision,
                               reoptimise=None if problem is None else
                               _reoptimiser(problem, context.options.seed),
                               check=lambda *args: _dense_check(*args),
                               max_rounds=max_rounds)
    timing = dict(timing, check_s=time.perf_counter() - check_started)
    ver, spline = outcome.verification, outcome.spline
    pts = ver.points
    duration = float(spline.duration[0])
    violations = dict(ver.violations)
    lim = evaluator.limits
    limits = {'velocity': lim.velocity_max.tolist(),
              'acceleration': lim.acceleration_max.tolist(), 'jerk': lim.jerk_max.tolist(),
              'torque': lim.torque_max.tolist(), 'velocity_min': lim.velocity_min.tolist()}
    trajectory = {'joint_names': list(robot.joint_names), 'degree': int(evaluator.degree),
                  'motion_time_s': duration, 'waypoint_times': spline.times[0].tolist(),
                  'waypoints': evaluator.waypoints.tolist(), 't': pts.t.tolist(),
                  'positions': pts.positions.tolist(), 'velocities': pts.velocities.tolist(),
                  'accelerations': pts.accelerations.tolist(), 'jerks': pts.jerks.tolist(),
                  'efforts': pts.efforts.tolist()}
    # The reported objective is the Simpson value on the published grid, not the optimiser's.
    states = np.stack((pts.positions, pts.velocities, pts.accelerations, pts.jerks))[:, None]
    value = evaluator.objective(pts.t[None], states, pts.efforts[None], spline=spline)
    objective = {'name': evaluator.objective_name, 'value': float(value[0]),
                 'optimiser_value': float(result.objective)}
    algorithm = dict(algorithm, repairs=outcome.repairs)
    common = {'timing': timing, 'algorithm': algorithm, 'objective': objective,
              'peaks': ver.peaks, 'limits': limits, 'violations': violations,
              'trajectory': trajectory, 'path': context.path,
              'min_clearance_m': ver.min_clearance}
    if not outcome.ok:
        status, failure, message = Status.INFEASIBLE, Failure.DENSE_LIMITS, outcome.message
        if ver.worst() == 'collision' and not outcome.between_points:
            status, failure = Status.PLANNING_FAILED, Failure.DENSE_COLLISION
            message = (f'the trajectory passes {violations["collision"]:.4f} m into an '
                       f'obstacle; add via points around it ({outcome.message})')
        planned = context.result(status, message, failure, **common)
        planned.contact_time = float(ver.findings['collision'].time)
    else:
        planned = context.result(Status.OK, 'trajectory planned',
                                 options=context.options_dict(), **common)
    planned.spline, planned.points = spline, pts
    # The trajectory stage's time includes the final check and its repairs (and, after via
    # points, the earlier rounds).
    now = time.perf_counter()
    planned.timing.update(trajectory_s=now - context.trajectory_started,
                          total_s=now - context.started)
    return planned
