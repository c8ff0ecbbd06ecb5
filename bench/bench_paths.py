"""
Path planning on real scenes (issue 12): ours against OMPL RRTConnect + simplify.

Ours is ``pipeline.plan`` with default options, path only (timed as the whole call:
validation, waypoint verdicts, path stage and report); OMPL has 1 s; side by side in one
run, scene by scene. The sum of ours' ``path.timing`` stages (the planning proper, without
the validation and the report's clearances) is printed as well.

Scenes: the nine Table 6.1 scenes and ``--random`` seeded random scenes. A random scene has a
start and a goal drawn in the workspace box (at least 0.2 m apart, tool pointing down) and
1-4 obstacles (cylinder, sphere, cube, box, drawn uniformly) centred on the straight segment
between them plus a normal offset of 4 cm per axis. A scene is kept when its start and goal
are geometrically valid (inside the box, IK within the joint limits, FCL clearance >= 0 of
the link geometry); the thesis regions play no part in the selection.

Both planners are judged by one independent dense check (``dense_valid``): every segment of
the returned path, along the straight tool-tip line and along the joint-space interpolation,
at <= 5 mm spacing, with the exact all-pairs FCL clearance of ``CollisionModel.clearance``
(not the bounded checker the planners use). A path that fails it counts as not solved.
A "false verdict" is a START/GOAL_IN_COLLISION answer on a scene whose start and goal are
free by that check (all scenes are).

OMPL is run with this package's segment validator as its motion validator (the same rule as
ours) and, with ``--ompl-discrete``, also in its usual set-up (state validity only, OMPL's
discrete motion check at 5 mm; it does not see the joint-space interpolation). Its result is
taken as OMPL gives it (``verify=False``): OMPL's simplifier treats pieces of a validated
motion as valid, which the joint-space part of this rule does not guarantee, so a few of its
paths fail the dense check.

"Ours, the planner alone" is ``plan_cartesian_leg`` called as OMPL is (the construction of
the ``ValidityChecker`` included, one leg, without the request's validation, the waypoint
verdicts and the report's clearances), with its path judged the same way.

Timing: each planner is called ``--repeat`` times per scene (3 by default), one after the
other, and the least wall and CPU time count (on a machine shared with other jobs the
scheduler adds delays that have nothing to do with either planner); the path of the first
call is the one judged. For OMPL this picks its luckiest random run, in its favour.

Run: PYTHONPATH=$PWD .venv/bin/python bench/bench_paths.py [--random 200] [--seed 2026]
[--repeat 3]
"""
import argparse
import time

import numpy as np
import yaml

from rpc_planning.core.io import scenarios as rpc_io
from rpc_planning.core.model.robot import RpcRobot
from rpc_planning.core.planning.obstacles import CollisionModel, obstacle_from_dict
from rpc_planning.core.planning.path_fallback import ompl_path, path_length
from rpc_planning.core.planning.path_search import UNBOUNDED_FALLBACK_S, plan_cartesian_leg
from rpc_planning.core.planning.pipeline import plan
from rpc_planning.core.planning.validity import LINK_REACH, WORKSPACE_BOX, ValidityChecker

SCENES = [f'case{c}_{o}' for c in (1, 2, 3) for o in ('cylinder', 'sphere', 'cube')]
KINDS = ('cylinder', 'sphere', 'cube', 'box')


def dense_valid(robot, model, points, joint=False, spacing=0.005):
    """
    Check a path (n, 3) tool-tip points (or (n, 5) configurations) independently.

    Box, joint limits and exact FCL clearance >= 0 at <= ``spacing`` along every segment's
    tool-tip line and joint-space interpolation.
    """
    points = np.asarray(points, float)
    q_nodes = points if joint else robot.inverse_kinematics(points, check=False)
    for i in range(len(points) - 1):
        samples = []
        if not joint:
            a, b = points[i], points[i + 1]
            n = int(np.ceil(np.linalg.norm(b - a) / spacing)) + 1
            line = a + np.linspace(0, 1, n)[:, None] * (b - a)
            if not np.all((line >= WORKSPACE_BOX[0] - 1e-9) & (line <= WORKSPACE_BOX[1] + 1e-9)):
                return False
            samples.append(robot.inverse_kinematics(line, check=False))
        qa, qb = q_nodes[i], q_nodes[i + 1]
        dq = np.abs(qb - qa)
        travel = LINK_REACH * dq[0] + dq[1] + dq[2] + 0.2 * (dq[3] + dq[4])
        n = int(np.ceil(travel / spacing)) + 1
        samples.append(qa + np.linspace(0, 1, n)[:, None] * (qb - qa))
        q = np.concatenate(samples)
        if not robot.within_limits(q).all() or model.clearance(q).min() < 0:
            return False
    return True


def end_free(robot, model, point):
    q = robot.inverse_kinematics(np.asarray(point, float), check=False)
    inside = np.all((point >= WORKSPACE_BOX[0]) & (point <= WORKSPACE_BOX[1]))
    return bool(inside and robot.within_limits(q) and model.clearance(q) >= 0)


def random_obstacle(rng, centre, index):
    kind = KINDS[rng.integers(4)]
    entry = {'id': f'{kind}_{index}', 'type': kind, 'position': [float(v) for v in centre]}
    if kind == 'cylinder':
        entry.update(radius=float(rng.uniform(0.02, 0.07)), height=float(rng.uniform(0.05, 0.3)))
    elif kind == 'sphere':
        entry.update(radius=float(rng.uniform(0.02, 0.07)))
    elif kind == 'cube':
        entry.update(edge=float(rng.uniform(0.04, 0.12)))
    else:
        entry.update(size=[float(v) for v in rng.uniform(0.03, 0.15, 3)])
    return entry


def random_scene(robot, rng):
    """(obstacle entries, start, goal) with geometrically valid start and goal."""
    while True:
        start, goal = rng.uniform(WORKSPACE_BOX[0], WORKSPACE_BOX[1], (2, 3))
        if np.linalg.norm(goal - start) < 0.2:
            continue
        q = robot.inverse_kinematics(np.array([start, goal]), check=False)
        if not robot.within_limits(q).all():
            continue
        entries = []
        for i in range(int(rng.integers(1, 5))):
            centre = start + rng.uniform(0.2, 0.8) * (goal - start) + rng.normal(0, 0.04, 3)
            entry = random_obstacle(rng, centre, i)
            obstacle = obstacle_from_dict(entry)
            if np.hypot(*obstacle.position[:2]) > obstacle.radius:   # not over the base axis
                entries.append(entry)
        if not entries:
            continue
        model = CollisionModel(robot, [obstacle_from_dict(e) for e in entries])
        if end_free(robot, model, start) and end_free(robot, model, goal):
            return entries, start, goal


def load_scenes(robot, n_random=200, seed=2026):
    """
    Build the nine Table 6.1 scenes, then ``n_random`` seeded random ones.

    Returns a list of (name, obstacle entries, start (3,), goal (3,)).
    """
    rng = np.random.default_rng(seed)
    scenes = []
    for name in SCENES:
        with open(rpc_io.scenario_path(name), encoding='utf-8') as stream:
            req = yaml.safe_load(stream)
        start, goal = np.asarray(req['waypoints']['cartesian'])
        scenes.append((name, req['obstacles'], start, goal))
    for k in range(n_random):
        entries, start, goal = random_scene(robot, rng)
        scenes.append((f'random_{k:03d}', entries, start, goal))
    return scenes


def _timed(call, repeat):
    """Return call()'s first result and the least wall and CPU time (s) of ``repeat`` calls."""
    first, wall, cpu = None, np.inf, np.inf
    for k in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        result = call()
        wall, cpu = min(wall, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
        first = result if k == 0 else first
    return first, wall, cpu


def summarise(label, rows, key):
    ok = np.array([r[key]['ok'] for r in rows])
    times = np.array([r[key]['time'] for r in rows])
    cpu = np.array([r[key]['cpu'] for r in rows])
    return (f'| {label} | {ok.sum()}/{len(rows)} | {np.median(times) * 1e3:.0f} | '
            f'{np.percentile(times, 95) * 1e3:.0f} | {np.median(cpu) * 1e3:.0f} | '
            f'{np.percentile(cpu, 95) * 1e3:.0f} |')


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--random', type=int, default=200)
    parser.add_argument('--seed', type=int, default=2026)
    parser.add_argument('--budget', type=float, default=1.0)
    parser.add_argument('--repeat', type=int, default=3,
                        help='calls per planner and scene: the least time counts (a shared '
                        'machine), the path of the first call is judged')
    parser.add_argument('--ompl-discrete', action='store_true',
                        help='also run OMPL with its own discrete motion check')
    args = parser.parse_args()
    robot = RpcRobot.from_config()
    scenes = load_scenes(robot, args.random, args.seed)
    # Warm-up (Numba kernels, OMPL import), not timed.
    plan({'waypoints': {'cartesian': [scenes[0][2].tolist(), scenes[0][3].tolist()]},
              'obstacles': scenes[0][1], 'options': {'path_only': True}}, robot)
    rows = []
    for name, entries, start, goal in scenes:
        obstacles = [obstacle_from_dict(e, i) for i, e in enumerate(entries)]
        model = CollisionModel(robot, obstacles)
        row = {'name': name, 'n_obstacles': len(obstacles)}
        request = {'waypoints': {'cartesian': [start.tolist(), goal.tolist()]},
                       'obstacles': entries, 'options': {'path_only': True}}
        result, elapsed, cpu = _timed(lambda: plan(request, robot), args.repeat)
        points = np.asarray(result.path['points']) if result.ok else None
        ok = result.ok and dense_valid(robot, model, points)
        row['ours'] = {'ok': ok, 'time': elapsed, 'cpu': cpu,
                           'stages': sum((result.path or {}).get('timing', {}).values()),
                           'length': path_length(points) if ok else np.nan,
                           'method': (result.path or {}).get('method'),
                           'status': result.status.name,
                           'false_verdict': result.status.name in (
                               'START_IN_COLLISION', 'GOAL_IN_COLLISION') and
                           end_free(robot, model, start) and end_free(robot, model, goal)}
        # The planner alone, called as OMPL is: the same ValidityChecker construction, one
        # leg, no request validation, waypoint verdicts or report clearances.
        leg, elapsed, cpu = _timed(lambda: plan_cartesian_leg(
            robot, ValidityChecker(robot, obstacles, model), start, goal, obstacles,
            fallback_budget=UNBOUNDED_FALLBACK_S),
            args.repeat)
        ok = leg.ok and dense_valid(robot, model, leg.points)
        row['ours_planner'] = {'ok': ok, 'time': elapsed, 'cpu': cpu,
                               'length': path_length(leg.points) if ok else np.nan}
        variants = [('ompl', 'checker')] + ([('ompl_discrete', 'discrete')]
                                            if args.ompl_discrete else [])
        for key, motion in variants:
            pts, elapsed, cpu = _timed(lambda: ompl_path(
                ValidityChecker(robot, obstacles, model), start, goal, args.budget, seed=0,
                smooth_first=False, motion=motion, verify=False), args.repeat)
            ok = pts is not None and dense_valid(robot, model, pts)
            row[key] = {'ok': ok, 'time': elapsed, 'cpu': cpu,
                            'length': path_length(pts) if ok else np.nan}
        rows.append(row)
        print(name, row['ours']['status'], row['ours']['method'], f"{row['ours']['time']:.3f}",
              row['ompl']['ok'], f"{row['ompl']['time']:.3f}", flush=True)
    print('\n| planner | solved (dense check) | median time [ms] | p95 time [ms] | '
          'median CPU [ms] | p95 CPU [ms] |')
    print('|---|---|---|---|---|---|')
    keys = [k for k, _ in variants]
    for label, part in (('Table 6.1 scenes', rows[:9]), (f'{args.random} random scenes',
                                                         rows[9:]), ('all', rows)):
        print(f'| **{label}** | | | | | |')
        for key, name in (('ours', 'ours (default options)'),
                          ('ours_planner', 'ours, the planner alone (as OMPL is called)'),
                          ('ompl', 'OMPL RRTConnect + simplify, our motion validator'),
                          ('ompl_discrete', 'OMPL RRTConnect + simplify, OMPL discrete motion '
                           'check')):
            if key in ('ours', 'ours_planner') or key in keys:
                print(summarise(name, part, key))
    for key in keys:
        both = [r for r in rows if r['ours']['ok'] and r[key]['ok']]
        ratio = np.array([r['ours']['length'] / r[key]['length'] for r in both])
        missed = [r['name'] for r in rows if r[key]['ok'] and not r['ours']['ok']]
        speed = np.median([r['ours']['time'] for r in rows]) / \
            np.median([r[key]['time'] for r in rows])
        speed_cpu = np.median([r['ours']['cpu'] for r in rows]) / \
            np.median([r[key]['cpu'] for r in rows])
        alone = np.median([r['ours_planner']['time'] for r in rows]) / \
            np.median([r[key]['time'] for r in rows])
        alone_cpu = np.median([r['ours_planner']['cpu'] for r in rows]) / \
            np.median([r[key]['cpu'] for r in rows])
        print(f'\nvs {key}: solved by both {len(both)}; length ratio ours/OMPL median '
              f'{np.median(ratio):.3f}, p95 {np.percentile(ratio, 95):.3f}; median lengths '
              f'{np.median([r["ours"]["length"] for r in both]):.4f} / '
              f'{np.median([r[key]["length"] for r in both]):.4f} m; median time ratio '
              f'{speed:.3f} (CPU {speed_cpu:.3f}), the planner alone {alone:.3f} (CPU '
              f'{alone_cpu:.3f}); solved by OMPL but not by us: {missed}')
    print(f"\nours, path stages only (sum of path.timing): median "
          f"{np.median([r['ours']['stages'] for r in rows]) * 1e3:.1f} ms; thesis scenes: "
          f"{[(r['name'], r['ours']['method']) for r in rows[:9]]}")
    methods = {}
    for r in rows:
        methods[r['ours']['method']] = methods.get(r['ours']['method'], 0) + 1
    print(f"\nour methods: {methods}; false collision verdicts: "
          f"{sum(r['ours']['false_verdict'] for r in rows)}; statuses: "
          f"{sorted({r['ours']['status'] for r in rows})}")


if __name__ == '__main__':
    main()
