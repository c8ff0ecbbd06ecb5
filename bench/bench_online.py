"""
Online speed (issue 15): the default ('gradient') next to today's PSO default, in one run.

Sections (markdown tables on stdout):

1. full-plan latency (``pipeline.plan``: path, trajectory, dense re-check) median/p95/p99 on the
   Table 6.1 scenes, T5/T7 (``--repeats`` runs each) and ``--random`` seeded random
   multi-obstacle scenes (2-3 obstacles, one run each); the two algorithms alternate run by
   run so machine load hits both alike;
2. objective ratio to the multi-start best: on the default's own joint waypoints, the best OK
   objective of the default, PSO (same path), hybrid and 'gradient' with 10 starts;
3. replan latency: splice at 30 % of the motion, every obstacle moved by 1 cm; warm
   (``warm_start``) and cold 'gradient', and cold PSO (today's replan); and the replan the
   node makes, a new sphere on the motion still ahead (:func:`blocked_case`);
4. first plan after a cold start: fresh processes (import, warm-up if the algorithm's node
   does it, first and fifth plan of case2_cylinder);
5. ``~/plan`` round trip through the node (``--ros``), 3 calls per Table 6.1 scene.

Run: .venv/bin/python bench/bench_online.py [--random 50] [--repeats 3] [--ros]
"""
import argparse
import copy
import os
import subprocess
import sys
import time

import numpy as np
import yaml

from rpc_planning.core.io import scenarios as rpc_io
from rpc_planning.core.model.robot import RpcRobot
from rpc_planning.core.planning.obstacles import CollisionModel, obstacle_from_dict
from rpc_planning.core.planning.path import WORKSPACE_BOX
from rpc_planning.core.planning.pipeline import plan
from rpc_planning.core.planning.regions import make_region
from rpc_planning.core.planning.warm import ahead as warm_ahead, warm_start_from
from rpc_planning.core.planning.warmup import warm_up

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_ompl import valid_points  # noqa: E402  (same validity rule as the path benchmark)

THESIS = [f'case{c}_{o}' for c in (1, 2, 3) for o in ('cylinder', 'sphere', 'cube')] + \
    ['t5', 't7']
DEFAULT, BASELINE = 'gradient', 'pso'
#: Replans start from the state at this fraction of the first plan's motion.
SPLICE_FRACTION = 0.3
#: The scene groups of every table: (label, row -> bool).
GROUPS = (('Table 6.1 + T5/T7', lambda r: r['thesis']),
          ('random multi-obstacle', lambda r: not r['thesis']),
          ('all', lambda r: True))


def random_scene(robot, rng, index):
    """2-3 random obstacles between a random valid start and goal at least 0.2 m apart."""
    while True:
        entries = []
        for k in range(int(rng.integers(2, 4))):
            kind = str(rng.choice(['cylinder', 'sphere', 'cube']))
            size = rng.uniform(0.03, 0.07)
            centre = [rng.uniform(-0.3, 0.3), rng.uniform(0.25, 0.45), rng.uniform(0.30, 0.50)]
            entry = {'id': f'o{k}', 'type': kind, 'position': centre}
            entry.update(radius=size, height=2.5 * size) if kind == 'cylinder' else \
                entry.update(radius=size) if kind == 'sphere' else entry.update(edge=1.4 * size)
            entries.append(entry)
        obstacles = [obstacle_from_dict(e) for e in entries]
        model = CollisionModel(robot, obstacles)
        pts = rng.uniform(WORKSPACE_BOX[0], WORKSPACE_BOX[1], (400, 3))
        good = valid_points(robot, model, pts)
        for obstacle in obstacles:
            good &= make_region(obstacle).admissible(pts, 0.0)
        pts = pts[good]
        if len(pts) < 2:
            continue
        a, b = pts[0], pts[np.argmax(np.linalg.norm(pts - pts[0], axis=1))]
        if np.linalg.norm(a - b) > 0.2:
            return {'name': f'random_{index:02d}',
                    'waypoints': {'cartesian': [a.tolist(), b.tolist()],
                                  'tool_angles': [-np.pi / 2, 0.0]},
                    'obstacles': entries, 'options': {'seed': 0}}


def with_algorithm(request, name, **extra):
    request = copy.deepcopy(request)
    request.setdefault('options', {})
    request['options'].pop('algorithm', None)
    if name is not None:
        request['options']['algorithm'] = name
    request['options'].update(extra)
    return request


def timed(robot, request, **kwargs):
    started = time.perf_counter()
    result = plan(copy.deepcopy(request), robot, **kwargs)
    return time.perf_counter() - started, result


def milliseconds(rows, key):
    """Column ``key`` of the rows, in ms, shape (len(rows),)."""
    return np.array([r[key] for r in rows]) * 1e3


def stats(values):
    values = np.asarray(values) * 1e3
    return np.median(values), np.percentile(values, 95), np.percentile(values, 99)


def multistart_best(robot, request, result, baseline):
    """
    Return the best OK objective on the default plan's joint waypoints.

    The candidates are the default itself, the PSO baseline (the same path: the path stage is
    the same seeded PSO), hybrid (PSO then SLSQP) and 'gradient' with ten starts.
    """
    joint = {'waypoints': {'joint': result.path['joint']},
             'obstacles': request.get('obstacles', []),
             'options': {k: v for k, v in request.get('options', {}).items()
                         if k in ('degree', 'objective')}}
    values = [result.objective['value']]
    if baseline.ok and np.allclose(baseline.path['joint'], result.path['joint']):
        values.append(baseline.objective['value'])
    runs = [('hybrid', {}), ('gradient', {})]
    for name, extra in runs:
        req = with_algorithm(joint, name, **extra)
        if name == 'gradient':
            from rpc_planning.core.planning import gradients
            saved = gradients.STARTS
            gradients.STARTS = 10
            try:
                res = plan(req, robot)
            finally:
                gradients.STARTS = saved
        else:
            res = plan(req, robot)
        if res.ok:
            values.append(res.objective['value'])
    return min(values)


def splice_state(first, fraction):
    """Return the splice time at ``fraction`` of ``first``'s motion and the state there."""
    splice = fraction * first.trajectory['motion_time_s']
    states = first.spline.evaluate(np.array([[splice]]), 3)[:, 0, 0]
    return splice, {'q': states[0], 'derivatives': states[1:4]}


def replan_case(robot, request, first):
    splice, start_state = splice_state(first, SPLICE_FRACTION)
    moved = copy.deepcopy(request)
    for obstacle in moved.get('obstacles', []):
        obstacle['position'][0] += 0.01
    warm = warm_start_from(first, splice)
    if 'joint' in moved['waypoints']:
        # Joint-space requests: the waypoints still ahead (the first entry is replaced by the
        # splice state), as a replan that does not go back to passed waypoints.
        ahead = first.trajectory['waypoints'][warm_ahead(warm):]
        moved['waypoints']['joint'] = [ahead[0]] + ahead
    return moved, start_state, warm


def blocked_case(robot, request, first):
    """
    Build a replan the node makes: a 2 cm sphere on the tool's path at 60 % of the motion.

    The splice is at 30 % as in :func:`replan_case`; the remaining motion hits the sphere, so
    the old trajectory cannot be kept. Returns (request, start_state, warm) or None for
    joint-space requests (their waypoints are fixed).
    """
    if 'joint' in request['waypoints']:
        return None
    duration = first.trajectory['motion_time_s']
    splice, start_state = splice_state(first, SPLICE_FRACTION)
    q_ahead = first.spline.evaluate(np.array([[0.6 * duration]]), 0)[0, 0, 0]
    blocked = copy.deepcopy(request)
    blocked['obstacles'] = list(blocked.get('obstacles', [])) + [
        {'id': 'blocking', 'type': 'sphere', 'radius': 0.02,
         'position': robot.tool_position(q_ahead).tolist()}]
    return blocked, start_state, warm_start_from(first, splice)


def keep_check(robot, moved, first):
    """
    Time the planner node's first answer to a changed obstacle set (ros/replanning.py).

    The remaining trajectory from the splice, on its published grid, against the moved
    obstacles with the node's defaults (``NodeOptions``: stop_clearance 0.06 m,
    replan_clearance 0.01 m): kept (no replan needed) when it keeps replan_clearance.
    Returns (seconds, kept).
    """
    from rpc_planning.core.planning.obstacles import CollisionModel, obstacle_from_dict
    from rpc_planning.core.planning.replan import clearance_profile, contact_in
    from rpc_planning.ros.parameters import NodeOptions
    defaults = NodeOptions()
    splice = SPLICE_FRACTION * first.trajectory['motion_time_s']
    period = float(moved.get('options', {}).get('sample_period', 0.01))
    started = time.perf_counter()
    collision = CollisionModel(robot, [obstacle_from_dict(o, i)
                                       for i, o in enumerate(moved.get('obstacles', []))])
    keep = max(defaults.stop_clearance, defaults.replan_clearance)   # as ros/replanning.py
    profile = clearance_profile(first.spline, collision, splice, period, keep,
                                stop_below=defaults.replan_clearance)
    kept = contact_in(profile, defaults.replan_clearance) is None
    return time.perf_counter() - started, kept


def cold_start(name, warm):
    code = (
        'import time, copy, sys; t0 = time.perf_counter()\n'
        'import yaml\n'
        'from rpc_planning.core.io import scenarios as rpc_io\n'
        'from rpc_planning.core.planning.pipeline import plan\n'
        'from rpc_planning.core.planning.warmup import warm_up\n'
        'from rpc_planning.core.model.robot import RpcRobot\n'
        'robot = RpcRobot.from_config()\n'
        f'w = warm_up(robot) if {warm} else 0.0\n'
        "req = yaml.safe_load(open(rpc_io.scenario_path('case2_cylinder')))\n"
        f"req['options']['algorithm'] = {name!r}\n"
        'ts = []\n'
        'for _ in range(5):\n'
        '    t = time.perf_counter(); plan(copy.deepcopy(req), robot)\n'
        '    ts.append(time.perf_counter() - t)\n'
        'print(w, ts[0], min(ts[1:]))\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True, env=dict(os.environ))
    return [float(v) for v in out.stdout.split()]


def roundtrip(repeats=3):
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(
        __file__))), 'test'))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    from rclpy.parameter import Parameter
    from ros_helpers import Harness, load_scenario, obstacle_markers, pose_array, wait_for
    from rpc_planning.ros.planner_node import PlannerNode
    h = Harness(lambda ctx: PlannerNode(context=ctx))
    node = h.nodes[0]
    # No robot here: plan from the request's first waypoint (the default start is the
    # measured state, issue 13).
    node.set_parameters([Parameter('replan_on_change', value=False),
                         Parameter('start', value='first_waypoint')])
    times = {DEFAULT: [], BASELINE: []}
    failed = {DEFAULT: 0, BASELINE: 0}
    try:
        for scene in THESIS[:9]:
            s = load_scenario(scene)
            h.obstacle_pub.publish(obstacle_markers(s['obstacles']))
            h.waypoint_pub.publish(pose_array(s['waypoints']['cartesian']))
            time.sleep(0.3)
            for name in (DEFAULT, BASELINE):
                node.set_parameters([Parameter('algorithm', value=name)])
                for _ in range(repeats):
                    n = len(h.trajectories)
                    t0 = time.perf_counter()
                    response = h.call(h.plan_client)
                    if not response.success:
                        failed[name] += 1      # nothing is published for a failed plan
                        continue
                    wait_for(lambda: len(h.trajectories) > n, 30, step=0.001)
                    times[name].append(time.perf_counter() - t0)
    finally:
        h.close()
    return times, failed


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--random', type=int, default=50)
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--ros', action='store_true', help='also the ~/plan round trip')
    parser.add_argument('--cold-runs', type=int, default=5,
                        help='fresh processes per algorithm for the first plan after start-up')
    parser.add_argument('--ros-only', action='store_true', help='only the ~/plan round trip')
    args = parser.parse_args()
    if args.ros_only:
        print_roundtrip()
        return
    robot = RpcRobot.from_config()
    warm_up(robot)
    scenes = []
    for name in THESIS:
        with open(rpc_io.scenario_path(name), encoding='utf-8') as stream:
            scenes.append(dict(yaml.safe_load(stream), name=name))
    rng = np.random.default_rng(2615)
    for k in range(args.random):
        scenes.append(random_scene(robot, rng, k))

    rows = []
    for scene in scenes:
        base_req, new_req = with_algorithm(scene, BASELINE), with_algorithm(scene, None)
        base_t, new_t = [], []
        for _ in range(args.repeats if not scene['name'].startswith('random') else 1):
            t, base = timed(robot, base_req)
            base_t.append(t)
            t, new = timed(robot, new_req)
            new_t.append(t)
        row = {'name': scene['name'], 'base_t': base_t, 'new_t': new_t, 'base_ok': base.ok,
               'new_ok': new.ok, 'thesis': not scene['name'].startswith('random')}
        if new.ok:
            best = multistart_best(robot, scene, new, base)
            row.update(ratio=new.objective['value'] / best,
                       base_ratio=base.objective['value'] / best if base.ok else np.nan)
            moved, start_state, warm = replan_case(robot, scene, new)
            cpu = time.process_time()
            cold_t, cold = timed(robot, with_algorithm(moved, None), start_state=start_state)
            cpu_cold, cpu = time.process_time() - cpu, time.process_time()
            warm_t, hot = timed(robot, with_algorithm(moved, None), start_state=start_state,
                                warm_start=warm)
            cpu_warm = time.process_time() - cpu
            keep_t, kept = keep_check(robot, moved, new)
            row.update(cpu_cold=cpu_cold, cpu_warm=cpu_warm, keep_t=keep_t, kept=kept)
            pso_t, pso = timed(robot, with_algorithm(moved, BASELINE),
                               start_state=start_state)
            if hot.ok:
                # Where the warm replan's time goes: its optimiser, the final check, the rest
                # (request handling, the path reuse check, the report).
                row.update(warm_opt_t=hot.timing['optimiser_s'],
                           warm_check_t=hot.timing['check_s'])
            blocked = blocked_case(robot, scene, new)
            if blocked is not None:
                request, state, warm = blocked
                b_cold_t, b_cold = timed(robot, with_algorithm(request, None),
                                         start_state=state)
                b_warm_t, b_warm = timed(robot, with_algorithm(request, None),
                                         start_state=state, warm_start=warm)
                if b_cold.ok and b_warm.ok:
                    row.update(blocked_cold_t=b_cold_t, blocked_warm_t=b_warm_t,
                               blocked_ratio=b_warm.objective['value']
                               / b_cold.objective['value'],
                               blocked_reused=bool(b_warm.path.get('reused')))
                row.update(blocked_ok=(b_cold.ok, b_warm.ok))
            row.update(cold_t=cold_t, warm_t=warm_t, pso_replan_t=pso_t, cold_ok=cold.ok,
                       warm_ok=hot.ok, pso_replan_ok=pso.ok,
                       warm_ratio=hot.objective['value'] / cold.objective['value']
                       if hot.ok and cold.ok else np.nan)
        rows.append(row)
        print(f'<!-- {row["name"]}: pso {np.median(base_t) * 1e3:.0f} ms, default '
              f'{np.median(new_t) * 1e3:.0f} ms, ratio {row.get("ratio", np.nan):.5f}, '
              f'replan cold {row.get("cold_t", np.nan) * 1e3:.0f} warm '
              f'{row.get("warm_t", np.nan) * 1e3:.0f} ms -->', flush=True)

    print('\n### Full plan latency [ms] (path + trajectory + dense re-check)\n')
    print('| scenes | algorithm | OK | median | p95 | p99 | p95 / median |')
    print('|---|---|---|---|---|---|---|')
    medians = {}
    for label, sel in GROUPS:
        chosen = [r for r in rows if sel(r)]
        for name, key, ok in ((BASELINE, 'base_t', 'base_ok'), (DEFAULT, 'new_t', 'new_ok')):
            values = [t for r in chosen if r[ok] for t in r[key]]
            if not values:
                continue
            med, p95, p99 = stats(values)
            medians[(label, name)] = med
            n_ok = sum(r[ok] for r in chosen)
            print(f'| {label} ({len(chosen)}) | {name} | {n_ok}/{len(chosen)} | {med:.1f} | '
                  f'{p95:.1f} | {p99:.1f} | {p95 / med:.2f} |')
    for label in ('Table 6.1 + T5/T7', 'random multi-obstacle', 'all'):
        if (label, BASELINE) in medians and (label, DEFAULT) in medians:
            print(f'\nspeed-up of the median, {label}: '
                  f'{medians[(label, BASELINE)] / medians[(label, DEFAULT)]:.1f}x')

    print('\n### Objective ratio to the multi-start best\n')
    print('| scenes | default: max ratio | default: median | scenes > 1.01 | '
          'PSO: max ratio | PSO: scenes > 1.01 |')
    print('|---|---|---|---|---|---|')
    for label, sel in GROUPS[:2]:
        chosen = [r for r in rows if sel(r) and 'ratio' in r]
        ratios = np.array([r['ratio'] for r in chosen])
        base = np.array([r['base_ratio'] for r in chosen])
        print(f'| {label} ({len(chosen)}) | {ratios.max():.5f} | {np.median(ratios):.5f} | '
              f'{int(np.sum(ratios > 1.01))} | {np.nanmax(base):.5f} | '
              f'{int(np.sum(base > 1.01))} |')
    worst = sorted((r for r in rows if 'ratio' in r), key=lambda r: -r['ratio'])[:3]
    print('\nworst default ratios: ' + ', '.join(f'{r["name"]} {r["ratio"]:.5f}' for r in worst))

    print('\n### Replan latency [ms] (splice at 30 % of the motion, obstacles moved 1 cm)\n')
    print('| scenes | warm default median | cold default median | PSO (today) median | '
          'cold / warm (median of per-scene ratios) | min per-scene ratio | warm OK | '
          'warm objective / cold (max) |')
    print('|---|---|---|---|---|---|---|---|')
    for label, sel in GROUPS:
        chosen = [r for r in rows if sel(r) and 'cold_t' in r and r['cold_ok']]
        warm = milliseconds(chosen, 'warm_t')
        cold = milliseconds(chosen, 'cold_t')
        pso = milliseconds(chosen, 'pso_replan_t')
        ratio = cold / warm
        objective = np.array([r['warm_ratio'] for r in chosen])
        print(f'| {label} ({len(chosen)}) | {np.median(warm):.1f} | {np.median(cold):.1f} | '
              f'{np.median(pso):.1f} | {np.median(ratio):.1f}x | {ratio.min():.1f}x | '
              f'{sum(r["warm_ok"] for r in chosen)}/{len(chosen)} | '
              f'{np.nanmax(objective):.4f} |')
    print("\nWhere a warm replan's time goes (wall, medians) and the ratio a warm optimiser "
          'of zero cost would reach: cold / (warm - its optimiser), the median of per-scene '
          'ratios. The rest is shared with the cold plan: the final check on the published '
          'trajectory, request handling, the path reuse check and the report.\n')
    print('| scenes | warm total [ms] | optimiser [ms] | final check [ms] | rest [ms] | '
          'cold / warm | cold / (warm - optimiser) |')
    print('|---|---|---|---|---|---|---|')
    for label, sel in GROUPS:
        chosen = [r for r in rows if sel(r) and 'warm_opt_t' in r and r['cold_ok']]
        warm = milliseconds(chosen, 'warm_t')
        opt = milliseconds(chosen, 'warm_opt_t')
        check = milliseconds(chosen, 'warm_check_t')
        cold = milliseconds(chosen, 'cold_t')
        print(f'| {label} ({len(chosen)}) | {np.median(warm):.1f} | {np.median(opt):.1f} | '
              f'{np.median(check):.1f} | {np.median(warm - opt - check):.1f} | '
              f'{np.median(cold / warm):.1f}x | {np.median(cold / (warm - opt)):.1f}x |')
    print('\nA replan the node makes: a 2 cm sphere on the tool path at 60 % of the motion '
          '(Cartesian scenes). The old path and times are kept only when the motion still '
          'ahead clears the new obstacles (warm.reuse_path), so the warm replan plans like '
          'the cold one.\n')
    print('| scenes | cold median [ms] | warm median [ms] | cold / warm (median) | '
          'warm objective / cold (max) | path reused | OK cold, warm |')
    print('|---|---|---|---|---|---|---|')
    for label, sel in GROUPS:
        tried = [r for r in rows if sel(r) and 'blocked_ok' in r]
        chosen = [r for r in tried if 'blocked_cold_t' in r]
        if not chosen:
            continue
        cold = milliseconds(chosen, 'blocked_cold_t')
        warm = milliseconds(chosen, 'blocked_warm_t')
        print(f'| {label} ({len(tried)}) | {np.median(cold):.1f} | {np.median(warm):.1f} | '
              f'{np.median(cold / warm):.2f}x | '
              f'{max(r["blocked_ratio"] for r in chosen):.4f} | '
              f'{sum(r["blocked_reused"] for r in chosen)} | '
              f'{sum(r["blocked_ok"][0] for r in tried)}, '
              f'{sum(r["blocked_ok"][1] for r in tried)} |')
    print("\nThe same replans in CPU time (robust to a loaded machine), and the node's first "
          'answer: the remaining trajectory checked against the moved obstacles (kept when it '
          'keeps replan_clearance; only then is no replan needed).\n')
    print('| scenes | warm CPU median [ms] | cold CPU median [ms] | cold / warm CPU (median) | '
          'keep check median [ms] | kept | cold / keep check (median) |')
    print('|---|---|---|---|---|---|---|')
    for label, sel in GROUPS:
        chosen = [r for r in rows if sel(r) and 'cold_t' in r and r['cold_ok']]
        warm = milliseconds(chosen, 'cpu_warm')
        cold = milliseconds(chosen, 'cpu_cold')
        keep = milliseconds(chosen, 'keep_t')
        wall_cold = milliseconds(chosen, 'cold_t')
        print(f'| {label} ({len(chosen)}) | {np.median(warm):.1f} | {np.median(cold):.1f} | '
              f'{np.median(cold / warm):.1f}x | {np.median(keep):.1f} | '
              f'{sum(r["kept"] for r in chosen)}/{len(chosen)} | '
              f'{np.median(wall_cold / keep):.0f}x |')

    print(f'\n### First plan after a cold start (case2_cylinder, {args.cold_runs} fresh '
          'processes each, the two algorithms alternating; medians) [ms]\n')
    print('| algorithm | warm-up before ready [s] | first plan | best of next 4 | '
          'first / warm (median) | first / warm (each process) |')
    print('|---|---|---|---|---|---|')
    runs = {name: [] for name in (BASELINE, DEFAULT)}
    for _ in range(args.cold_runs):
        for name, warm in ((BASELINE, False), (DEFAULT, True)):
            runs[name].append(cold_start(name, warm))
    for name, warm in ((BASELINE, False), (DEFAULT, True)):
        w, first, best = np.array(runs[name]).T
        label = f'{name} ({"warm-up" if warm else "no warm-up, as today"})'
        print(f'| {label} | {np.median(w):.2f} | {np.median(first) * 1e3:.0f} | '
              f'{np.median(best) * 1e3:.0f} | {np.median(first / best):.2f} | '
              f'{", ".join(f"{r:.2f}" for r in first / best)} |')

    if args.ros:
        print_roundtrip()


def print_roundtrip():
    times, failed = roundtrip()
    print('\n### `~/plan` round trip [ms] (service call to joint_trajectory received)\n')
    print('| algorithm | OK calls | median | p95 |')
    print('|---|---|---|---|')
    for name in (BASELINE, DEFAULT):
        med, p95, _ = stats(times[name])
        print(f'| {name} | {len(times[name])}/{len(times[name]) + failed[name]} | {med:.0f} | '
              f'{p95:.0f} |')


if __name__ == '__main__':
    main()
