"""
Benchmark the trajectory stage per objective, with TOPP-RA as the reference (issue #17).

Scenes: the thesis cases, T5/T7 and random multi-obstacle scenes; TOPP-RA (toppra 0.6.10) is
the time-optimal reference for ``time``.

For every plan: status, motion time, compute time of the trajectory stage, and the peak of
every family as a percentage of its limit, all from ONE independent dense check at <= 1 ms
(``core/planning/dense_check.py``): SciPy's BSpline (not our Taylor/extrema code) evaluates
the returned spline, SciPy's BPoly the controller's quintics between the published points;
Eq. 5.55 by the sample-based rule (stribeck.stribeck_violation); clearance by FCL at the same
samples.

Random scenes: tool-down Cartesian start and goal in the thesis' working area, 1-3 obstacles
(sphere, cylinder, cube, 4-10 cm) centred within 3 cm of the tool's straight segment. A scene
counts once its path stage succeeds (``path_only``); its joint-space path (the path stage's
waypoints) and obstacles are then planned with each objective. Scenes are cached in
``--scenes`` so reruns plan the same ones.

Run:
  .venv/bin/python bench/bench_trajectory_stage.py --random 100 --out /tmp/traj_stage.jsonl
  .venv/bin/python bench/bench_trajectory_stage.py --table /tmp/traj_stage.jsonl
"""
import argparse
import copy
import json
import os
import time

import numpy as np
import yaml

from rpc_planning.core.io import scenarios as rpc_io
from rpc_planning.core.model.robot import RpcRobot
from rpc_planning.core.planning.dense_check import dense_check
from rpc_planning.core.planning.obstacles import obstacle_from_dict
from rpc_planning.core.planning.pipeline import plan

OBJECTIVES = ('force', 'force_inertial', 'time', 'time_jerk')
THESIS = ('case1_cube', 'case1_sphere', 'case1_cylinder', 'case2_cube', 'case2_sphere',
          'case2_cylinder', 'case3_cube', 'case3_sphere', 'case3_cylinder', 't5', 't7')
CHECK_PERIOD = 1e-3
FAMILIES = ('joint_limits', 'velocity', 'velocity_min', 'acceleration', 'jerk', 'torque',
            'collision')


def independent_check(robot, result, request, period=CHECK_PERIOD):
    """Peaks (% of limit) and violations of a planned trajectory, sampled every <= period."""
    obstacles = [obstacle_from_dict(o, i) for i, o in enumerate(request.get('obstacles', []))]
    check = dense_check(robot, result.spline, result.trajectory, obstacles, period)
    return {'peaks': check['peaks'], 'violated': check['violated'],
            'clearance': check['clearance'], 'worst': check['worst'],
            'velocity_min_sampled': check['velocity_min_sampled'],
            'n_samples': check['n_samples']}


def toppra_time(robot, q_way):
    """Time-optimal duration along a cubic spline through the waypoints (toppra)."""
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint
    ta.setup_logging('WARNING')
    lim = robot.limits
    chord = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(q_way, axis=0), axis=1))]
    path = ta.SplineInterpolator(chord / chord[-1], q_way)
    vlim = np.stack((-lim.velocity_max, lim.velocity_max), axis=1)
    alim = np.stack((-lim.acceleration_max, lim.acceleration_max), axis=1)

    def inverse_dynamics(q, qd, qdd):
        return robot.inverse_dynamics(np.atleast_2d(q), np.atleast_2d(qd),
                                      np.atleast_2d(qdd))[0]

    torque = constraint.JointTorqueConstraint(
        inverse_dynamics, np.stack((-lim.torque_max, lim.torque_max), axis=1),
        np.zeros(5), discretization_scheme=constraint.DiscretizationType.Interpolation)
    cons = [constraint.JointVelocityConstraint(vlim),
            constraint.JointAccelerationConstraint(alim), torque]
    start = time.perf_counter()
    instance = algo.TOPPRA(cons, path, gridpoints=np.linspace(0, 1, 401),
                           parametrizer='ParametrizeConstAccel')
    traj = instance.compute_trajectory(0, 0)
    elapsed = time.perf_counter() - start
    return (None if traj is None else float(traj.duration)), elapsed


def obstacles_on_a_segment(rng):
    """
    Draw a tool segment in the working area and 1-3 obstacles on it.

    Start and goal at radius 0.25-0.45 m, azimuth 30-150 degrees, height 0.2-0.5 m, at least
    0.15 m apart (drawn again until they are); each obstacle a sphere, cylinder or cube of
    4-10 cm centred within 3 cm of the segment's middle half.

    Returns
    -------
    a, b : ndarray, shape (3,)
    obstacles : list of dict
        The request's obstacle entries.
    draws : int
        Start-goal pairs drawn.

    """
    draws = 0
    while True:
        draws += 1
        phi = rng.uniform(np.pi / 6, 5 * np.pi / 6, 2)
        rad = rng.uniform(0.25, 0.45, 2)
        z = rng.uniform(0.2, 0.5, 2)
        a = np.array([rad[0] * np.cos(phi[0]), rad[0] * np.sin(phi[0]), z[0]])
        b = np.array([rad[1] * np.cos(phi[1]), rad[1] * np.sin(phi[1]), z[1]])
        if np.linalg.norm(b - a) >= 0.15:
            break
    obstacles = []
    for k in range(int(rng.integers(1, 4))):
        centre = a + rng.uniform(0.25, 0.75) * (b - a) + rng.uniform(-0.03, 0.03, 3)
        kind = rng.choice(['sphere', 'cylinder', 'cube'])
        size = float(rng.uniform(0.04, 0.10))
        entry = {'id': f'o{k}', 'type': str(kind), 'position': centre.tolist()}
        if kind == 'sphere':
            entry['radius'] = size / 2
        elif kind == 'cylinder':
            entry.update(radius=size / 2, height=size)
        else:
            entry['edge'] = size
        obstacles.append(entry)
    return a, b, obstacles, draws


def random_scenes(robot, n, seed, cache):
    """N random multi-obstacle Cartesian scenes whose path stage succeeds (cached)."""
    if cache and os.path.exists(cache):
        with open(cache, encoding='utf-8') as stream:
            scenes = json.load(stream)
        if len(scenes) >= n:
            return scenes[:n]
    rng = np.random.default_rng(seed)
    scenes, tried = [], 0
    angles = [-np.pi / 2, 0.0]
    while len(scenes) < n:
        a, b, obstacles, draws = obstacles_on_a_segment(rng)
        tried += draws
        request = {'request_id': f'random{len(scenes)}',
                       'waypoints': {'cartesian': [a.tolist(), b.tolist()], 'tool_angles': angles},
                       'obstacles': obstacles, 'options': {'path_only': True, 'seed': 0}}
        result = plan(request, robot)
        if not result.ok:
            continue
        scenes.append({'name': f'random{len(scenes):03d}', 'obstacles': obstacles,
                           'waypoints': {'joint': result.path['joint']}, 'options': {'seed': 0}})
    print(f'random scenes: {n} with a path out of {tried} drawn')
    if cache:
        with open(cache, 'w', encoding='utf-8') as stream:
            json.dump(scenes, stream)
    return scenes


def run(args):
    robot = RpcRobot.from_config()
    scenes = []
    if not args.no_thesis:
        for name in THESIS:
            with open(rpc_io.scenario_path(name), encoding='utf-8') as stream:
                scenes.append(dict(yaml.safe_load(stream), kind='thesis', name=name))
    if args.random:
        for scene in random_scenes(robot, args.random, args.seed, args.scenes):
            scenes.append(dict(scene, kind='random'))
    scenes = scenes[args.first:args.first + args.count if args.count else None]
    done = set()
    if os.path.exists(args.out):
        with open(args.out, encoding='utf-8') as stream:
            done = {(r['scene'], r['objective']) for r in map(json.loads, stream)}
    objectives = args.objectives.split(',')
    with open(args.out, 'a', encoding='utf-8') as out:
        for scene in scenes:
            for objective in objectives:
                if (scene['name'], objective) in done:
                    continue
                request = copy.deepcopy({k: v for k, v in scene.items() if k != 'kind'})
                request.setdefault('options', {})['objective'] = objective
                # The default algorithm (the scenario files name the thesis' reproduction
                # settings), unless --algorithm names one.
                request['options'].pop('algorithm', None)
                if args.algorithm:
                    request['options']['algorithm'] = args.algorithm
                request.pop('name', None)
                request.pop('description', None)
                start = time.perf_counter()
                result = plan(request, robot)
                row = {'scene': scene['name'], 'kind': scene['kind'], 'objective': objective,
                       'algorithm': (result.algorithm or {}).get('name'),
                           'status': result.status.name, 'message': result.message[:300],
                           'wall_s': time.perf_counter() - start,
                           'trajectory_s': result.timing.get('trajectory_s'),
                           'path_ok': result.path is not None or 'cartesian' not in
                           request['waypoints']}
                if result.status.name in ('UNREACHABLE', 'NO_PATH') or (
                        'cartesian' in request['waypoints'] and result.trajectory is None
                        and result.algorithm is None):
                    row['path_ok'] = False
                if result.trajectory is not None and result.spline is not None:
                    row['duration_s'] = result.trajectory['motion_time_s']
                    row['repairs'] = result.algorithm.get('repairs', [])
                    row.update(independent_check(robot, result, request))
                    if objective == 'time':
                        q_way = np.asarray(result.trajectory['waypoints'])
                        row['toppra_s'], row['toppra_compute_s'] = toppra_time(robot, q_way)
                print(json.dumps(row), file=out, flush=True)
                print(row['scene'], objective, row['status'], row.get('duration_s'),
                      row.get('violated'), row.get('toppra_s'), f"{row['wall_s']:.1f}s",
                      flush=True)


def table(paths):
    """
    Print the Markdown table of one or more results files (comma-separated).

    The first row of a (scene, objective) pair wins, so split runs can be combined.
    """
    rows, seen = [], set()
    for path in paths.split(','):
        with open(path, encoding='utf-8') as stream:
            for row in map(json.loads, stream):
                if (row['scene'], row['objective']) not in seen:
                    seen.add((row['scene'], row['objective']))
                    rows.append(row)
    print('| scenes | objective | trajectory-stage OK | 0 violations (1 ms check) | median T [s] '
          '| median compute [s] | peak range / v / a / j / tau [% of limit] (max) '
          '| Eq. 5.55 worst excess | min clearance [mm] |')
    print('|---|---|---|---|---|---|---|---|---|')
    for kind in ('thesis', 'random'):
        for objective in OBJECTIVES:
            sel = [r for r in rows if r['kind'] == kind and r['objective'] == objective
                   and r.get('path_ok', True)]
            if not sel:
                continue
            ok = [r for r in sel if r['status'] == 'OK']
            clean = [r for r in ok if not r.get('violated')]
            peak = {k: max((r['peaks'].get(k, np.nan) for r in ok), default=float('nan'))
                    for k in ('joint_range', 'velocity', 'acceleration', 'jerk', 'torque')}
            stribeck = max((r['worst']['velocity_min'] for r in ok if 'worst' in r),
                           default=float('nan'))
            clear = min((r['clearance'] for r in ok if r.get('clearance') is not None),
                        default=float('nan'))
            print(f'| {kind} ({len(sel)}) | {objective} | {len(ok)}/{len(sel)} '
                  f'({100 * len(ok) / len(sel):.1f} %) | {len(clean)}/{len(ok)} | '
                  f'{np.median([r["duration_s"] for r in ok]) if ok else float("nan"):.3f} | '
                  f'{np.median([r["trajectory_s"] for r in ok]) if ok else float("nan"):.2f} | '
                  + ' / '.join(f'{peak[k]:.1f}' for k in peak) +
                  f' | {stribeck:.1e} | {1e3 * clear:.2f} |')
    tops = [r for r in rows if r['objective'] == 'time' and r['status'] == 'OK'
            and r.get('toppra_s')]
    if tops:
        ratio = np.array([r['duration_s'] / r['toppra_s'] for r in tops])
        ours = np.array([r['trajectory_s'] for r in tops])
        theirs = np.array([r['toppra_compute_s'] for r in tops])
        print(f'\n`time` vs TOPP-RA (v, a, torque limits; no jerk limit) on {len(tops)} scenes: '
              f'duration ratio median {np.median(ratio):.3f} (min {ratio.min():.3f}, max '
              f'{ratio.max():.3f}); compute median {np.median(ours):.2f} s (ours, trajectory '
              f'stage) vs {np.median(theirs) * 1e3:.1f} ms (TOPP-RA)')
        for kind in ('thesis', 'random'):
            sel = np.array([r['kind'] == kind for r in tops])
            if sel.any():
                print(f'  {kind} ({sel.sum()}): ratio median {np.median(ratio[sel]):.3f}, '
                      f'compute median {np.median(ours[sel]):.2f} s vs '
                      f'{np.median(theirs[sel]) * 1e3:.1f} ms')
        for r in tops:
            if r['kind'] == 'thesis':
                print(f"  {r['scene']}: ours {r['duration_s']:.3f} s (compute "
                      f"{r['trajectory_s']:.2f} s), TOPP-RA {r['toppra_s']:.3f} s (compute "
                      f"{1e3 * r['toppra_compute_s']:.0f} ms), ratio "
                      f"{r['duration_s'] / r['toppra_s']:.3f}")
    bad = [r for r in rows if r['status'] != 'OK' and r.get('path_ok', True)]
    for r in bad:
        print(f"not OK: {r['scene']} {r['objective']}: {r['status']}: {r['message']}")
    for r in rows:
        if r.get('violated'):
            print(f"violations by the 1 ms check: {r['scene']} {r['objective']}: {r['violated']}")


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--random', type=int, default=0, help='random scenes with a path')
    parser.add_argument('--seed', type=int, default=17)
    parser.add_argument('--scenes', default='/tmp/traj_stage_scenes.json')
    parser.add_argument('--out', default='/tmp/traj_stage.jsonl')
    parser.add_argument('--objectives', default=','.join(OBJECTIVES))
    parser.add_argument('--algorithm', default=None,
                        help='trajectory optimiser (default: the planner default)')
    parser.add_argument('--no-thesis', action='store_true')
    parser.add_argument('--first', type=int, default=0)
    parser.add_argument('--count', type=int, default=0)
    parser.add_argument('--table', help='print the table of a results file and exit')
    parser.add_argument('--generate-only', action='store_true',
                        help='only draw and cache the random scenes')
    args = parser.parse_args()
    if args.table:
        table(args.table)
    elif args.generate_only:
        random_scenes(RpcRobot.from_config(), args.random, args.seed, args.scenes)
    else:
        run(args)


if __name__ == '__main__':
    main()
