"""
Warm starts for replans: reuse what the executing plan already knows.

A replan (new obstacles while a trajectory executes) starts from the state at the splice time
``splice_s`` of the executing trajectory. Two things of the old plan carry over:

* its waypoints after the splice: when every one of them and every segment between them
  (from the splice configuration on) still clears the new obstacles, the path stage is
  skipped (the same FCL validity rule as ``path.segment_clearance``);
* its waypoint times: the remaining time to the next waypoint, then the old intervals, are the
  optimiser's start (``gradients.minimize`` with ``settings.extra['warm_start']``), close to the
  optimum when the obstacles moved little.

Build one with :func:`warm_start_from` and pass it as ``plan(..., warm_start=...)`` together
with the ``start_state`` at ``splice_s``.
"""
import numpy as np

#: An old waypoint less than this ahead of the splice counts as passed (s): the evaluator's
#: shortest interval (``evaluator.interval_bounds``), so the old times could not reach it
#: (a splice 1e-5 s before a waypoint made the warm replan INFEASIBLE where the cold was OK).
MIN_LEAD_S = 1e-3
#: Clearance (m) the old motion still ahead must keep from the obstacles for its path to be
#: reused: the planner node's ``replan_clearance`` default. With none (clearance >= 0) a
#: reused path hugged a new obstacle at up to 2.5x the cold replan's objective, or could not
#: be timed at all.
REUSE_CLEARANCE = 0.01


def warm_start_from(result, splice_s=0.0):
    """
    Build the warm start of a successful :class:`~pipeline.PlanResult` (or its report dict).

    Parameters
    ----------
    result : PlanResult or dict
        The old plan.
    splice_s : float
        Time since the start of that trajectory at which the replan starts (s).

    Returns
    -------
    dict
        ``waypoints`` (n_wp, 5), ``waypoint_times`` (n_wp,), ``splice_s``, and ``points``
        (n_wp, 3) tool-tip path points when the old plan had a path stage.

    """
    report = result if isinstance(result, dict) else {'trajectory': result.trajectory,
                                                      'path': result.path}
    trajectory = report['trajectory']
    warm = {'waypoints': np.asarray(trajectory['waypoints'], float),
            'waypoint_times': np.asarray(trajectory['waypoint_times'], float),
            'splice_s': float(splice_s)}
    points = np.asarray((report.get('path') or {}).get('points', []), float)
    if points.shape == (len(warm['waypoints']), 3):
        warm['points'] = points
    t = np.asarray(trajectory.get('t', []), float)
    positions = np.asarray(trajectory.get('positions', []), float)
    if t.size and positions.shape == (t.size, warm['waypoints'].shape[1]):
        # The published points still ahead: the old motion from the splice on, which the
        # warm start reproduces (reuse_path checks it against the new obstacles).
        ahead = t >= float(splice_s) - 1e-9
        warm['remaining'] = positions[ahead]
    return warm


def ahead(warm):
    """Index of the first old waypoint strictly after the splice (>= 1)."""
    times = warm['waypoint_times']
    index = int(np.searchsorted(times, warm['splice_s'] + MIN_LEAD_S, side='right'))
    return min(max(index, 1), len(times) - 1)


def reuse_path(robot, collision, warm, start_q, goal, tool_angles=None, n=21, via=()):
    """
    Reuse the old path's remaining joint waypoints from ``start_q``, or return None.

    ``goal`` (3,) and ``via`` (k, 3) are the request's goal and intermediate tool-tip
    waypoints (m): each via point must be an old path point still ahead, in order, and the
    old joint waypoints must be what ``tool_angles`` gives there (a changed via point or tool
    angle was ignored before: a warm replan missed a moved via point by 40 mm).

    None when the old path ends elsewhere than ``goal`` (tool-tip point, m), when any
    remaining point or segment (tool-tip line and joint-space line, as in
    ``path.segment_clearance``) touches an obstacle, leaves the workspace or a joint limit,
    or when the old motion's published points still ahead (``warm['remaining']``) come
    within :data:`REUSE_CLEARANCE` of an obstacle: the polyline can clear an obstacle the
    spline through it hits, and a replan kept on that path then took up to 6 s for up to 3.8x
    the objective of a plan from scratch (a sphere put on the remaining motion, 39 scenes;
    issue 15).

    Returns
    -------
    points : ndarray, shape (n, 3)
    q_way : ndarray, shape (n, 5)

    """
    from rpc_planning.core.planning.validity import box_containing, in_box
    if 'points' not in warm:
        return None
    k = ahead(warm)
    old_points = warm['points'][k:]
    if np.linalg.norm(old_points[-1] - np.asarray(goal, float)) > 1e-9:
        return None
    position = 0
    for point in np.asarray(via, float).reshape(-1, 3):
        match = np.flatnonzero(np.linalg.norm(old_points[position:] - point, axis=1) <= 1e-9)
        if not match.size:
            return None
        position += int(match[0]) + 1
    if not np.allclose(robot.inverse_kinematics(old_points, tool_angles=tool_angles,
                                                check=False), warm['waypoints'][k:],
                       rtol=0.0, atol=1e-9):
        return None      # other tool angles: the old joint waypoints are not this request's
    start_q = np.asarray(start_q, float)
    q_way = np.concatenate((start_q[None], warm['waypoints'][k:]))
    points = np.concatenate((robot.tool_position(start_q)[None], old_points))
    # All segments at once: n samples of every tool-tip line and of every joint-space line.
    s = np.linspace(0.0, 1.0, n)[None, :, None]
    line = (points[:-1, None] + s * (points[1:, None] - points[:-1, None])).reshape(-1, 3)
    # The path stage's rule: the workspace box, grown to contain a start outside it (here
    # the start of these lines, the tool at start_q).
    if not in_box(line, box_containing(points[0])).all():
        return None
    q_line = robot.inverse_kinematics(line, tool_angles=tool_angles, check=False)
    if not robot.within_limits(q_line).all():
        return None
    q_joint = (q_way[:-1, None] + s * (q_way[1:, None] - q_way[:-1, None])).reshape(-1, 5)
    if collision.min_clearance(np.concatenate((q_line, q_joint)), threshold=0.0) < 0:
        return None
    remaining = warm.get('remaining')
    if remaining is not None and len(remaining) and collision.min_clearance(
            remaining, threshold=REUSE_CLEARANCE) < REUSE_CLEARANCE:
        return None
    return points, q_way


def _old_indices(warm, q_way):
    """Index of each waypoint of ``q_way`` (n_wp, 5) among the old ones, -1 if new."""
    old = warm['waypoints']
    index = np.full(len(q_way), -1)
    for i, q in enumerate(q_way[1:], start=1):
        match = np.flatnonzero(np.all(np.abs(old - q) <= 1e-9, axis=1))
        if match.size:
            index[i] = match[0]
    return index


def on_old_path(warm, q_way):
    """
    Tell whether ``q_way`` (n_wp, 5) is the splice state, then consecutive old waypoints.

    Then the old times are the old motion itself (:func:`initial_intervals`), a start next
    to the optimum; on a new path they are only a guess.
    """
    index = _old_indices(warm, np.asarray(q_way, float))[1:]
    return bool(index.size) and bool(np.all(index >= 0)) and bool(np.all(np.diff(index) == 1))


def initial_intervals(warm, q_way):
    """
    Intervals (n_int,) to start from for the new waypoints ``q_way`` (n_wp, 5).

    Every new interval between two old consecutive waypoints keeps its old duration; the
    first one (from the splice state) takes the remaining time to its target when that is
    ahead, the time since it when it was already passed. Any other interval (a new path)
    gets the old plan's median pace: interval over the largest joint gap.
    (The evaluator's bounds clip the result.)
    """
    times, old = warm['waypoint_times'], warm['waypoints']
    splice = warm['splice_s']
    q_way = np.asarray(q_way, float)
    index = _old_indices(warm, q_way)
    old_gap = np.max(np.abs(np.diff(old, axis=0)), axis=1)
    pace = float(np.median(np.diff(times) / np.maximum(old_gap, 1e-9)))
    h = np.max(np.abs(np.diff(q_way, axis=0)), axis=1) * pace
    if index[1] >= 0:
        h[0] = abs(times[index[1]] - splice)
    for i in range(1, len(h)):
        if index[i] >= 0 and index[i + 1] == index[i] + 1:
            h[i] = times[index[i + 1]] - times[index[i]]
    return np.maximum(h, 1e-3)
