"""
Complete path planning under the geometric validity rule (issue 12, beyond the thesis).

Per leg between two waypoints (tool-tip positions, m), in order:

1. ``straight``: the straight segment, when it is valid (``validity.ValidityChecker``).
2. ``sphere_stepping``: the thesis' sphere stepping (section 5.1, Eq. 5.2-5.9; the regions are
   the heuristic that steers it), every step verified by the validity rule, finishing as soon
   as the direct segment to the goal is valid. A step that cannot be made (no valid point on
   the sphere, or a point that returns next to one already visited, i.e. a cycle) makes the
   search back up one point and mark it as a dead end, which the step objective then avoids
   (``sphere_stepping+backtrack``).
3. ``ompl:RRTConnect``: when stepping runs out of steps or backtracks, OMPL's RRTConnect in the
   workspace box, with the same checker as state and motion validator.

The result is smoothed by a greedy shortcut (keep the farthest valid vertex), and the OMPL
result additionally by OMPL's path simplifier. Joint-space requests use OMPL in the 5-D joint
space between their waypoints (:func:`plan_joint_leg`). The OMPL set-up, the joint-space
legs, the smoothing and the leg result :class:`LegResult` are in ``path_fallback``.
"""
import time

import numpy as np

from rpc_planning.core.errors import Status
from rpc_planning.core.planning.path import StepProblem, _nearest_d1_d2
from rpc_planning.core.planning.path_detour import detour, tighten
from rpc_planning.core.planning.path_fallback import FALLBACK_BUDGET_S, FALLBACK_PLANNER, \
    LegResult, ompl_path, ompl_simplify, plan_joint_leg, shortcut
from rpc_planning.core.planning.regions import make_region
from rpc_planning.core.planning.validity_batch import continuous_valid, path_clearances
from rpc_planning.core.planning.waypoint_verdicts import check_waypoints  # noqa: F401

MAX_STEPS = 60          # as path.MAX_STEPS: steps of the stepping search per leg
MAX_BACKTRACKS = 4      # dead ends before the search hands over to the fallback
# The fallback's time per leg without a request budget. RRTConnect returns as soon as it
# has a path, so only the legs it finds hard take longer than FALLBACK_BUDGET_S: the narrow
# passage of bench_paths.py's random_179 takes it 1-3 s.
UNBOUNDED_FALLBACK_S = 3 * FALLBACK_BUDGET_S


class _Tabu:
    """Step objective plus a penalty for points near dead ends and visited points."""

    def __init__(self, problem, avoid, radius):
        # Only points within 2 R of the centre can be within R of a candidate.
        avoid = np.asarray(avoid, float).reshape(-1, 3)
        near = np.linalg.norm(avoid - problem.centre, axis=1) < 2 * radius
        self.problem, self.avoid, self.radius = problem, avoid[near], radius

    def points(self, x):
        return self.problem.points(x)

    def __call__(self, x):
        objective, violation = self.problem(x)
        if len(self.avoid):
            u = self.problem.points(np.ascontiguousarray(x, dtype=float))
            gap = np.linalg.norm(u[:, None] - np.asarray(self.avoid)[None], axis=-1)
            objective = objective + 2.0 * np.clip(self.radius - gap, 0.0, None).sum(axis=1)
        return objective, violation


def grid_step(problem, n_azimuth=36, n_polar=18, refinements=1, keep=6):
    """
    Solve one step problem (min G on the sphere subject to the violation = 0) on a grid.

    The step problem has two variables (azimuth, polar angle); a 10 degree grid (648
    directions, one Numba kernel call) and a 5x-finer local grid around the best give its
    optimum to ~2 degrees (3 mm at R = 10 cm), deterministically, in a millisecond. That is
    enough: the points are intermediate and the path is shortcut afterwards.

    Returns
    -------
    list of ndarray, shape (2,)
        Up to ``keep`` feasible directions, best first, at least 20 degrees apart (the
        alternatives tried when the best fails the geometric check).

    """
    azimuth = np.linspace(-np.pi, np.pi, n_azimuth, endpoint=False)
    polar = (np.arange(n_polar) + 0.5) * np.pi / n_polar
    x = np.stack(np.meshgrid(azimuth, polar, indexing='ij'), axis=-1).reshape(-1, 2)
    objective, violation = problem(x)
    feasible = np.flatnonzero(violation <= 0)
    if not len(feasible):
        return []
    order = feasible[np.argsort(objective[feasible])]
    # The best, then repeatedly the best of those more than 0.35 R (about 20 degrees) from
    # every one chosen so far.
    candidates = problem.points(x[order])
    free = np.ones(len(order), bool)
    chosen = []
    while len(chosen) < keep and free.any():
        k = int(np.argmax(free))
        chosen.append(k)
        free &= np.linalg.norm(candidates - candidates[k], axis=1) > 0.35 * problem.radius
    best = [x[order[k]] for k in chosen]
    # Refine the best direction on finer local grids.
    span = np.array([2 * np.pi / n_azimuth, np.pi / n_polar])
    centre, value = best[0], objective[order[0]]
    for _ in range(refinements):
        offsets = np.linspace(-1, 1, 11)
        local = centre + np.stack(np.meshgrid(offsets * span[0], offsets * span[1],
                                              indexing='ij'), axis=-1).reshape(-1, 2)
        local[:, 1] = np.clip(local[:, 1], 1e-6, np.pi - 1e-6)
        obj, vio = problem(local)
        ok = np.flatnonzero(vio <= 0)
        if len(ok) and obj[ok].min() < value:
            i = ok[np.argmin(obj[ok])]
            centre, value = local[i], obj[i]
        span = span / 5
    best[0] = centre
    return best


def sphere_search(robot, checker, start, goal, regions, radius=0.10, d_rel=0.10,
                  should_stop=None):
    """
    Sphere stepping with backtracking; see the module docstring.

    Returns
    -------
    points : ndarray, shape (n, 3) or None
        Start ... goal when a path was found.
    steps : list of dict
    backtracks : int
    evaluations : int
    message : str

    """
    points, steps, dead = [np.asarray(start, float)], [], []
    backtracks = evaluations = total_steps = 0
    # A heuristic's budget: twice the steps of the straight line, plus a few detours;
    # beyond that the complete fallback is faster than more stepping.
    max_steps = min(MAX_STEPS, 2 * int(np.ceil(np.linalg.norm(goal - start) / radius)) + 4)
    while True:
        current = points[-1]
        # (The start's direct segment was checked by the caller.)
        if len(points) > 1 and checker.segment_valid(current, goal) and \
                checker.segment_compatible(current, goal):
            d1, d2 = _nearest_d1_d2(regions, goal, d_rel)
            steps.append({'objective': 0.0, 'step_length': float(np.linalg.norm(goal - current)),
                              'd1': d1, 'd2': d2,
                              'clearance_point_m': float(checker.clearance(checker.ik(goal))[0]),
                              'clearance_segment_m': checker.segment_clearance(current, goal, 11),
                              'd_rel_used': None, 'goal': True})
            return np.array(points + [goal]), steps, backtracks, evaluations, 'reached'
        if total_steps >= max_steps:
            return None, steps, backtracks, evaluations, f'no path within {max_steps} steps'
        if should_stop is not None and should_stop():
            return None, steps, backtracks, evaluations, 'canceled'
        total_steps += 1
        avoid = dead + points[:-1]
        step = None
        for attempt in range(2):
            problem = _Tabu(StepProblem(robot, current, goal, radius, regions,
                                        d_rel + 0.05 * attempt, checker.tool_angles),
                            avoid, radius)
            candidates = grid_step(problem)
            evaluations += 36 * 18 + 121
            for x in candidates:
                u = problem.points(x[None])[0]
                if any(np.linalg.norm(u - p) < 0.5 * radius for p in avoid):
                    continue    # a cycle: back at a visited point or a dead end
                if checker.segment_valid(current, u):
                    d1, d2 = _nearest_d1_d2(regions, u, d_rel)
                    step = {'objective': float(np.linalg.norm(goal - u)),
                            'step_length': float(np.linalg.norm(u - current)),
                            'd1': d1, 'd2': d2,
                                'clearance_point_m': float(checker.clearance(checker.ik(u))[0]),
                                'clearance_segment_m': checker.segment_clearance(current, u, 11),
                                'd_rel_used': d_rel + 0.05 * attempt}
                    break
            if step is not None or not candidates:
                break
        if step is not None:
            points.append(u)
            steps.append(step)
            continue
        # Dead end (blocked sphere or a cycle): back up one point.
        backtracks += 1
        if backtracks > MAX_BACKTRACKS or len(points) == 1:
            return None, steps, backtracks, evaluations, (
                f'sphere stepping is blocked at {np.round(current, 4).tolist()}')
        dead.append(points.pop())
        steps.pop()


def plan_cartesian_leg(robot, checker, start, goal, obstacles, radius=0.10, d_rel=0.10, seed=0,
                       should_stop=None, fallback_budget=FALLBACK_BUDGET_S):
    """
    Plan one Cartesian leg; see the module docstring.

    Parameters
    ----------
    robot : RpcRobot
        The robot model.
    checker : ValidityChecker
        The validity rule.
    start : array_like, shape (3,)
        Tool-tip position (m), already valid (:func:`check_waypoints`).
    goal : array_like, shape (3,)
        Likewise.
    obstacles : list of Obstacle
        The obstacles (their regions steer the stepping).
    radius : float
        Step radius R (m, Table 6.1).
    d_rel : float
        Relative distance of Eq. 5.9 (m, Table 6.1).
    seed : int
        Seed of the fallback.
    should_stop : callable, optional
        Polled once per step; True cancels.
    fallback_budget : float
        Seconds for OMPL's RRTConnect.

    Returns
    -------
    LegResult

    """
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    timing = {'straight_s': 0.0, 'detour_s': 0.0, 'stepping_s': 0.0, 'fallback_s': 0.0,
              'smoothing_s': 0.0}
    t0 = time.perf_counter()
    straight = checker.segment_valid(start, goal) and continuous_valid(checker, start, goal)
    if straight and checker.segment_compatible(start, goal):
        timing['straight_s'] = time.perf_counter() - t0
        pts = np.array([start, goal])
        return LegResult(Status.OK, 'straight segment', pts, 'straight', timing, pts)
    timing['straight_s'] = time.perf_counter() - t0
    # The thesis' joint-space ranges of a full plan also bound every segment (see above).
    compatible = checker.segment_compatible if checker.joint_ranges else None
    raw, steps, backtracks, evaluations = None, [], 0, 0
    if not checker.joint_ranges:
        t0 = time.perf_counter()
        raw = detour(checker, start, goal)
        timing['detour_s'] = time.perf_counter() - t0
        method = 'detour'
    if raw is None:
        t0 = time.perf_counter()
        regions = [make_region(o) for o in obstacles]
        raw, steps, backtracks, evaluations, why = sphere_search(
            robot, checker, start, goal, regions, radius, d_rel, should_stop)
        timing['stepping_s'] = time.perf_counter() - t0
        if why == 'canceled':
            return LegResult(Status.CANCELED, 'canceled', timing=timing)
        method = 'sphere_stepping+backtrack' if backtracks else 'sphere_stepping'
    if raw is None and checker.joint_ranges:
        t0 = time.perf_counter()
        raw = detour(checker, start, goal, compatible)
        timing['detour_s'] = time.perf_counter() - t0
        method = 'detour'
    if raw is None and straight:
        # Valid, but inside the trajectory stage's joint-space ranges, and stepping found
        # nothing better: the straight segment is still the shortest valid path.
        pts = np.array([start, goal])
        return LegResult(Status.OK, 'straight segment', pts, 'straight', timing, pts, steps,
                         evaluations, backtracks)
    if raw is None:
        t0 = time.perf_counter()
        raw = ompl_path(checker, start, goal, fallback_budget, seed, smooth_first=False,
                        simplify=False)
        timing['fallback_s'] = time.perf_counter() - t0
        method = f'ompl:{FALLBACK_PLANNER}'
        if raw is None:
            return LegResult(Status.PLANNING_FAILED, f'{why}, and OMPL {FALLBACK_PLANNER} '
                             f'found no path ({timing["fallback_s"]:.2f} s of its '
                             f'{fallback_budget} s): the goal is probably '
                             'enclosed by obstacles or the workspace limits; move it',
                             timing=timing, steps=steps, evaluations=evaluations,
                             backtracks=backtracks)
    t0 = time.perf_counter()
    if method == 'detour':
        # One via point: its shortcut, the straight segment, is not valid; two: one may go.
        points = raw if len(raw) == 3 else shortcut(raw, checker.segment_valid if compatible
                                                    is None else lambda a, b: checker.
                                                    segment_valid(a, b) and compatible(a, b))
    elif method.startswith('ompl'):
        points = shortcut(raw, checker.segment_valid)
    else:
        # Keep the stepping path's compatibility with the trajectory stage's ranges.
        points = shortcut(raw, lambda a, b: checker.segment_valid(a, b) and
                          checker.segment_compatible(a, b))
    if method.startswith('ompl') and len(points) > 2:
        points = ompl_simplify(checker, points)    # the fallback planner's own simplifier
    versions = [points]
    if len(points) > 2 and not checker.joint_ranges:
        # With path_only the geometry alone judges: pull the vertices in (path_detour). A
        # full plan keeps the thesis-compatible path (the trajectory stage's ranges).
        versions.insert(0, tighten(checker, points))
    # The first version clear between the samples too (validity_batch.continuous_valid):
    # a pulled-in or simplified segment can graze an obstacle between two samples.
    points = next((v for v in versions + [raw] if all(
        continuous_valid(checker, p, q) for p, q in zip(v[:-1], v[1:]))), versions[0])
    timing['smoothing_s'] = time.perf_counter() - t0
    return LegResult(Status.OK, f'{len(points) - 2} intermediate points ({method})', points,
                     method, timing, raw, steps, evaluations, backtracks)


METHOD_RANK = ('straight', 'detour', 'sphere_stepping', 'sphere_stepping+backtrack',
               f'ompl:{FALLBACK_PLANNER}')


def plan_waypoint_path(robot, checker, waypoints, q_way, obstacles, options,
                       should_stop=None):
    """
    Plan the path stage of ``pipeline.plan``: every leg between consecutive waypoints.

    Parameters
    ----------
    robot : RpcRobot
        The robot model.
    checker : ValidityChecker
        The validity rule.
    waypoints : dict
        The request's ``waypoints`` entry ('cartesian' [+ 'tool_angles'] or 'joint').
    q_way : ndarray, shape (n, 5)
        The waypoints' configurations (the first may be a replanning start state).
    obstacles : list of Obstacle
        The request's obstacles.
    options : dict
        ``step_radius``, ``d_rel``, ``seed`` and ``time_budget_s`` (the fallback's time per
        leg; UNBOUNDED_FALLBACK_S = 3 s without it).
    should_stop : callable, optional
        Polled once per step; True cancels.

    Returns
    -------
    path : dict
        points (m, 3), joint (m, 5), method (the most elaborate over the legs), leg_methods,
        timing (seconds per stage, summed over the legs), steps, stepping_points (the raw
        paths before smoothing), evaluations, backtracks, clearance_points_m.
    q_path : ndarray, shape (m, 5) or None
    failure : LegResult or None

    """
    # The request's time budget, when it has one, is also the fallback's (per leg).
    budget = float(options.get('time_budget_s') or UNBOUNDED_FALLBACK_S)
    timing = {'straight_s': 0.0, 'detour_s': 0.0, 'stepping_s': 0.0, 'fallback_s': 0.0,
              'smoothing_s': 0.0}
    joint = 'cartesian' not in waypoints
    nodes = [q_way[0]] if joint else [np.asarray(waypoints['cartesian'][0], float)]
    methods, steps, raw, evaluations, backtracks = [], [], [], 0, 0
    for i in range(len(q_way) - 1):
        if joint:
            leg = plan_joint_leg(checker, q_way[i], q_way[i + 1], int(options['seed']) + i,
                                 budget)
        else:
            cart = np.asarray(waypoints['cartesian'], float)
            leg = plan_cartesian_leg(robot, checker, cart[i], cart[i + 1], obstacles,
                                     float(options['step_radius']), float(options['d_rel']),
                                     int(options['seed']) + i, should_stop=should_stop,
                                     fallback_budget=budget)
        for key, value in leg.timing.items():
            timing[key] += value
        evaluations += leg.evaluations
        backtracks += leg.backtracks
        if not leg.ok:
            return {'method': leg.method, 'leg_methods': methods, 'timing': timing, 'steps': steps,
                        'evaluations': evaluations, 'failed_leg': i}, None, leg
        methods.append(leg.method)
        steps.extend(leg.steps)
        raw.append(leg.raw_points.tolist())
        nodes.extend(leg.points[1:])
    nodes = np.asarray(nodes)
    if joint:
        q_path, points = nodes, robot.tool_position(nodes)
    else:
        points = nodes
        q_path = checker.ik(points)     # valid points: RpcRobot.inverse_kinematics' checks pass
        q_path[0] = q_way[0]
    clearance_points, clearance_segments = path_clearances(checker, nodes, joint, q_nodes=q_path)
    path = {'points': points.tolist(), 'joint': q_path.tolist(),
                'method': max(methods, key=METHOD_RANK.index), 'leg_methods': methods,
                'timing': timing, 'steps': steps, 'stepping_points': raw, 'algorithm': 'grid',
                'evaluations': evaluations, 'backtracks': backtracks,
                'clearance_points_m': clearance_points,
                'clearance_segments_m': clearance_segments}
    return path, q_path, None
