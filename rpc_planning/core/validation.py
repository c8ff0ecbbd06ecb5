"""
Input checks shared by every entry point: ``plan()``, the request schema and the nodes.

Every number that reaches the planner is checked here, before any FCL or Numba call: a NaN
tool angle used to segfault FCL (issue 14). Each check raises :class:`InvalidInputError`
whose message names the field and says what to change. The bounds below are the documented
caps of docs/reliability.md ("Bounds"); option ranges live in
:class:`~rpc_planning.core.planning.options.PlanOptions` (which generates the schema's options
block); the schema (msg_schemas/plan_request.schema.json) carries the same numbers for the
checks JSON Schema can express.
"""
import functools
import math

import numpy as np

from rpc_planning.core.errors import InvalidInputError

MAX_WAYPOINTS = 64
MAX_OBSTACLES = 64
# Published trajectories: JTC-like consumers and the final check must carry every point.
# 1 ms is the mock robot's control period (control_rate 1000 Hz); 20,000 points are 200 s at
# the default 10 ms, far above the thesis' motions (about 1 to 10 s, Tables 6.8-6.15).
MIN_SAMPLE_PERIOD = 1e-3
MAX_SAMPLE_PERIOD = 1.0
MAX_TRAJECTORY_POINTS = 20_000
# The optimiser evaluates population x n_samples states at once (arrays of 5 joints x
# positions/derivatives/torques): 200,000 states keep one evaluation below ~200 MB.
MAX_POPULATION_SAMPLES = 200_000
# Waypoints of the trajectory stage (request waypoints plus the path's intermediate points):
# each candidate solves the spline's interpolation system, O(n^3); one PSO iteration takes
# 0.06 s at 64 points and about 40 s at 570 (a 64-waypoint zigzag at R = 0.012 m), so the
# budget could not be polled. 128 points keep an iteration below ~0.5 s.
MAX_PATH_POINTS = 128


def check_finite_tree(payload, where=''):
    """
    Raise if any number anywhere in a parsed JSON value is NaN or infinite.

    JSON Schema's ``"type": "number"`` accepts NaN and Infinity (Python's json module reads
    them), and NaN passes every ``minimum``; this walk closes that gap.
    """
    stack = [(payload, where)]
    while stack:
        value, path = stack.pop()
        if isinstance(value, dict):
            stack.extend((v, f'{path}/{k}') for k, v in value.items())
        elif isinstance(value, (list, tuple)):
            stack.extend((v, f'{path}/{i}') for i, v in enumerate(value))
        elif isinstance(value, float) and not math.isfinite(value):
            raise InvalidInputError(f'{path.lstrip("/") or "(top level)"} is {value!r}; every '
                                    'number must be finite')


def _array(value, shape_tail, what, min_rows, max_rows):
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f'{what} must be a list of {shape_tail} numbers per row') \
            from None
    if arr.ndim != 2 or arr.shape[1] != shape_tail:
        raise InvalidInputError(f'{what} must be a list of rows of {shape_tail} numbers, got '
                                f'shape {arr.shape}')
    if not min_rows <= arr.shape[0] <= max_rows:
        raise InvalidInputError(f'{what} has {arr.shape[0]} rows; send {min_rows} to '
                                f'{max_rows}')
    if not np.all(np.isfinite(arr)):
        row, col = np.argwhere(~np.isfinite(arr))[0]
        raise InvalidInputError(f'{what}[{row}][{col}] is {float(arr[row, col])!r}; every '
                                'number must be finite')
    return arr


def check_tool_angles(angles, robot, what='waypoints.tool_angles'):
    """(theta4, theta5): 2 finite numbers within the joint limits of Table 4.2."""
    try:
        arr = np.asarray(angles, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InvalidInputError(f'{what} must be 2 numbers (theta4, theta5) in rad') from None
    if arr.shape != (2,):
        raise InvalidInputError(f'{what} must be 2 numbers (theta4, theta5) in rad, got '
                                f'{arr.size}')
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f'{what} is {arr.tolist()}; both angles must be finite (rad)')
    lower, upper = robot.joint_limits[:, 3:]
    for k in range(2):
        if not lower[k] <= arr[k] <= upper[k]:
            raise InvalidInputError(f'{what}[{k}] = {arr[k]:.6g} rad is outside the limits of '
                                    f'{robot.joint_names[3 + k]} [{lower[k]:.6g}, '
                                    f'{upper[k]:.6g}] rad (Table 4.2)')
    return arr


def check_waypoints(waypoints, robot):
    """Check the request's ``waypoints`` entry: exactly one of ``joint`` or ``cartesian``."""
    if not isinstance(waypoints, dict):
        raise InvalidInputError('waypoints must be an object with "joint" (n x 5) or '
                                f'"cartesian" (n x 3), got {type(waypoints).__name__}')
    unknown = set(waypoints) - {'joint', 'cartesian', 'tool_angles'}
    if unknown:
        raise InvalidInputError(f'waypoints has unknown keys {sorted(unknown)}; use "joint" or '
                                '"cartesian" (and "tool_angles")')
    has_joint, has_cart = 'joint' in waypoints, 'cartesian' in waypoints
    if has_joint and has_cart:
        raise InvalidInputError('waypoints has both "joint" and "cartesian"; send one of them '
                                '(the other would be ignored)')
    if not (has_joint or has_cart):
        raise InvalidInputError('waypoints is empty: give "joint" (n x 5, rad/m) or '
                                '"cartesian" (n x 3 tool-tip positions, m), n >= 2')
    if has_joint:
        if 'tool_angles' in waypoints:
            raise InvalidInputError('waypoints.tool_angles only applies to "cartesian" '
                                    'waypoints; joint waypoints already hold theta4, theta5')
        _array(waypoints['joint'], 5, 'waypoints.joint', 2, MAX_WAYPOINTS)
    else:
        _array(waypoints['cartesian'], 3, 'waypoints.cartesian', 2, MAX_WAYPOINTS)
        if waypoints.get('tool_angles') is not None:
            check_tool_angles(waypoints['tool_angles'], robot)


@functools.lru_cache(maxsize=1)
def _option_specs():
    """Map option names to the :class:`PlanOptions` specs (fixed at import: built once)."""
    from rpc_planning.core.planning.options import PlanOptions, option_specs
    return {spec.name: spec for spec in option_specs(PlanOptions)}


def check_options(options):
    """
    Check every entry of ``options`` against :class:`PlanOptions`.

    Its ranges, finiteness, odd
    n_samples) and the joint memory cap; None values mean "default".
    """
    from rpc_planning.core.planning.options import check_value
    if not isinstance(options, dict):
        raise InvalidInputError(f'options must be an object, got {type(options).__name__}')
    specs = _option_specs()
    for name, value in options.items():
        spec = specs.get(name)
        if spec is None:
            raise InvalidInputError(f'options.{name} is not an option; use one of '
                                    f'{sorted(specs)}')
        if value is None or (name == 'population' and value == 0):
            continue
        if spec.choices is not None and isinstance(value, bool):
            raise InvalidInputError(f'options.{name} must be one of {list(spec.choices)}, '
                                    f'got {value!r}')
        reason = check_value(spec, value)
        if reason:
            raise InvalidInputError(f'options.{reason}')
    population = options.get('population') or 0
    n_samples = options.get('n_samples') or 0
    if population * n_samples > MAX_POPULATION_SAMPLES:
        raise InvalidInputError(f'options.population x options.n_samples = '
                                f'{population * n_samples} exceeds the memory cap '
                                f'{MAX_POPULATION_SAMPLES} (docs/reliability.md); lower one of '
                                'them')


def check_request(request, robot):
    """
    Check the whole request as ``plan()`` receives it (a dict).

    Raises
    ------
    InvalidInputError
        Naming the first bad field.

    """
    if not isinstance(request, dict):
        raise InvalidInputError(f'the request must be an object (dict), got '
                                f'{type(request).__name__}')
    if 'waypoints' not in request:
        raise InvalidInputError('the request has no "waypoints"')
    check_waypoints(request['waypoints'], robot)
    obstacles = request.get('obstacles', [])
    if not isinstance(obstacles, (list, tuple)):
        raise InvalidInputError(f'obstacles must be a list (use [] for none), got '
                                f'{type(obstacles).__name__}')
    if len(obstacles) > MAX_OBSTACLES:
        raise InvalidInputError(f'{len(obstacles)} obstacles; at most {MAX_OBSTACLES} are '
                                'accepted')
    check_options(request.get('options', {}))


def check_start_state(start_state):
    """``plan(start_state=...)``: q (5,) and derivatives (3, 5), finite."""
    if not isinstance(start_state, dict) or 'q' not in start_state or \
            'derivatives' not in start_state:
        raise InvalidInputError('start_state must be a dict with "q" (5,) and "derivatives" '
                                '(3, 5)')
    q = np.asarray(start_state['q'], dtype=float)
    d = np.asarray(start_state['derivatives'], dtype=float)
    if q.shape != (5,) or d.shape != (3, 5):
        raise InvalidInputError(f'start_state q must have shape (5,) and derivatives (3, 5), '
                                f'got {q.shape} and {d.shape}')
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(d))):
        raise InvalidInputError('start_state contains NaN or infinite values')


def check_warm_start(warm_start):
    """
    ``plan(warm_start=...)`` (``warm.warm_start_from``): shapes, finite, times increasing.

    ``waypoints`` (n, 5) and ``waypoint_times`` (n,), n >= 2, from 0 strictly increasing;
    ``splice_s`` finite and >= 0; ``points`` (n, 3) and ``remaining`` (m, 5) when present.
    """
    fix = 'build it with warm.warm_start_from(executing_result, splice_s)'
    if not isinstance(warm_start, dict) or not {'waypoints', 'waypoint_times',
                                                 'splice_s'} <= set(warm_start):
        raise InvalidInputError(f'warm_start must be a dict with "waypoints", '
                                f'"waypoint_times" and "splice_s": {fix}')
    try:
        q = np.asarray(warm_start['waypoints'], dtype=float)
        times = np.asarray(warm_start['waypoint_times'], dtype=float)
        splice = float(warm_start['splice_s'])
        extra = {k: np.asarray(warm_start[k], dtype=float) for k in ('points', 'remaining')
                 if k in warm_start}
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f'warm_start holds a non-number ({exc}): {fix}') from None
    if q.ndim != 2 or q.shape[1] != 5 or q.shape[0] < 2 or times.shape != (q.shape[0],):
        raise InvalidInputError(f'warm_start needs waypoints (n, 5) and waypoint_times (n,), '
                                f'n >= 2, got {q.shape} and {times.shape}: {fix}')
    shapes = {'points': (q.shape[0], 3), 'remaining': (None, 5)}
    for key, value in extra.items():
        want = shapes[key]
        if value.ndim != 2 or value.shape[1] != want[1] or \
                (want[0] is not None and value.shape[0] != want[0]):
            raise InvalidInputError(f'warm_start {key} has shape {value.shape}, expected '
                                    f'({want[0] or "m"}, {want[1]}): {fix}')
    values = [q, times, np.array([splice])] + list(extra.values())
    if not all(np.all(np.isfinite(v)) for v in values):
        raise InvalidInputError(f'warm_start contains NaN or infinite values: {fix}')
    if splice < 0 or np.any(np.diff(times) <= 0) or times[0] < 0:
        raise InvalidInputError('warm_start needs splice_s >= 0 and waypoint_times from 0 on, '
                                f'strictly increasing: {fix}')


def check_point_count(duration, sample_period):
    """Check the published trajectory's point count against MAX_TRAJECTORY_POINTS."""
    n = int(math.ceil(duration / sample_period)) + 1
    if n > MAX_TRAJECTORY_POINTS:
        raise InvalidInputError(
            f'a {duration:.3f} s trajectory at sample_period {sample_period:g} s has {n} '
            f'points, above the cap of {MAX_TRAJECTORY_POINTS}; use sample_period >= '
            f'{duration / (MAX_TRAJECTORY_POINTS - 1):.3g} s')
    return n


def check_path_points(n_points, step_radius):
    """Check the trajectory stage's waypoint count against MAX_PATH_POINTS."""
    if n_points > MAX_PATH_POINTS:
        raise InvalidInputError(
            f'the path has {n_points} points (waypoints plus the intermediate points of '
            f'step_radius {step_radius:g} m), above the cap of {MAX_PATH_POINTS}; use a larger '
            'step_radius or fewer waypoints')


# population x (points / 64)^3: one optimiser iteration solves the interpolation system of
# every candidate (about 2 ms at 64 points, cubic in the points); 300 keeps an iteration near
# 0.6 s on this machine, so the budget is polled at least that often.
MAX_ITERATION_WORK = 300.0


def check_iteration_work(population, n_points):
    """
    Refuse too much work per optimiser iteration.

    A population and waypoint count whose single iteration outlasts the budget's
    polling (docs/reliability.md, "Bounds").
    """
    work = population * (n_points / 64.0) ** 3
    if work > MAX_ITERATION_WORK:
        raise InvalidInputError(
            f'population {population} with {n_points} trajectory waypoints is too much work '
            f'per iteration (population x (points/64)^3 = {work:.0f} > {MAX_ITERATION_WORK:g}); '
            'use a smaller population or fewer waypoints (a larger step_radius)')
