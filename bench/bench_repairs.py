"""
What the final check's repairs cost and buy on random scenes with obstacles on the way.

The final check (``repair.check_and_repair``) re-optimises the intervals with a raised
collision back-off when the published trajectory touches an obstacle; the pipeline then
tries the ranges inflated by the links' half-width, then via points around the contact
(``pipeline._plan``). Each re-optimisation is a full SLSQP run with its PSO fallback: on a
20-interval path about 1.5-2 s. This benchmark plans seeded random Cartesian scenes whose
obstacles sit on the straight tool segment (1-3 of them, 4-10 cm, centred within 3 cm of
it, as ``bench_trajectory_stage.random_scenes``), with the online default at margins 0 and
0.01 m, and reports for every plan:

- status and wall time;
- every final check's collision violation in order (a tracer around
  ``pipeline._dense_check``), from which: the collision back-off rounds, how many of them
  reduced the penetration, and how the plan ended (first check, a back-off round, the
  inflated ranges, via points).

Run: .venv/bin/python bench/bench_repairs.py [--scenes 120] [--out /tmp/repairs.jsonl]
"""
import argparse
import copy
import json
import time

import numpy as np

from rpc_planning.core.model.robot import RpcRobot
from rpc_planning.core.planning import pipeline
from rpc_planning.core.planning.warmup import warm_up

from bench_trajectory_stage import obstacles_on_a_segment  # the same scene drawing

MARGINS = (0.0, 0.01)


def random_scene(rng, index):
    """Tool-down start and goal in the working area, 1-3 obstacles on the segment between."""
    a, b, obstacles, _ = obstacles_on_a_segment(rng)
    return {'name': f'repair_{index:03d}', 'obstacles': obstacles,
            'waypoints': {'cartesian': [a.tolist(), b.tolist()],
                          'tool_angles': [-np.pi / 2, 0.0]},
            'options': {'seed': 0, 'time_budget_s': 60.0}}


class CheckTracer:
    """Record the collision violation of every final check ``pipeline._dense_check`` runs."""

    def __init__(self):
        self.original = pipeline._dense_check
        self.violations = []

    def __enter__(self):
        def traced(evaluator, h, sample_period, collision=None):
            ver = self.original(evaluator, h, sample_period, collision)
            self.violations.append(float(ver.violations.get('collision', 0.0)))
            return ver
        pipeline._dense_check = traced
        return self

    def __exit__(self, *exc):
        pipeline._dense_check = self.original


def summarise(row):
    """Count the final checks and those with less penetration than the one before; name the end."""
    repairs = row['repairs']
    v = row['violations']
    improved = sum(1 for a, b in zip(v, v[1:]) if b < a)
    via = any('via points' in r for r in repairs)
    if row['status'] != 'OK':
        ended = 'failed'
    elif len(v) <= 1:
        ended = 'first check'
    elif via:
        ended = 'via points'
    else:
        ended = 'back-off or inflated ranges'
    return len(v), improved, ended


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--scenes', type=int, default=120)
    parser.add_argument('--seed', type=int, default=4242)
    parser.add_argument('--out', default=None, help='write every plan as a JSON line')
    args = parser.parse_args()
    robot = RpcRobot.from_config()
    warm_up(robot)
    rng = np.random.default_rng(args.seed)
    scenes = [random_scene(rng, k) for k in range(args.scenes)]
    rows = []
    started_all = time.perf_counter()
    for n, scene in enumerate(scenes):
        for margin in MARGINS:
            request = copy.deepcopy(scene)
            request['options']['safety_margin'] = margin
            with CheckTracer() as tracer:
                started = time.perf_counter()
                result = pipeline.plan(request, robot)
                wall = time.perf_counter() - started
            row = {'name': scene['name'], 'margin': margin, 'status': result.status.name,
                   'wall_s': wall, 'violations': tracer.violations,
                   'repairs': list((result.algorithm or {}).get('repairs', [])),
                   'objective': (result.objective or {}).get('value'),
                   'path_points': len((result.path or {}).get('joint', [])),
                   'optimiser_s': result.timing.get('optimiser_s')}
            rows.append(row)
        if (n + 1) % 20 == 0:
            print(f'<!-- {n + 1}/{len(scenes)} scenes, {time.perf_counter() - started_all:.0f} s'
                  ' -->', flush=True)
    if args.out:
        with open(args.out, 'w', encoding='utf-8') as stream:
            for row in rows:
                stream.write(json.dumps(row) + '\n')
    print('\n| margin [m] | plans | OK | median [ms] | p95 [ms] | max [s] | plans with a '
          'repair | final checks | checks with less penetration than the one before | ended: '
          'first check / back-off or inflated / via points / failed | wall of the plans with a '
          'repair [s] |')
    print('|---|---|---|---|---|---|---|---|---|---|---|')
    for margin in MARGINS:
        chosen = [r for r in rows if r['margin'] == margin]
        walls = np.array([r['wall_s'] for r in chosen])
        summary = [summarise(r) for r in chosen]
        repaired = [r for r in chosen if len(r['violations']) > 1]
        ends = [sum(s[2] == e for s in summary) for e in
                ('first check', 'back-off or inflated ranges', 'via points', 'failed')]
        print(f'| {margin} | {len(chosen)} | {sum(r["status"] == "OK" for r in chosen)} | '
              f'{np.median(walls) * 1e3:.0f} | {np.percentile(walls, 95) * 1e3:.0f} | '
              f'{walls.max():.2f} | {len(repaired)} | {sum(s[0] for s in summary)} | '
              f'{sum(s[1] for s in summary)} | {" / ".join(map(str, ends))} | '
              f'{sum(r["wall_s"] for r in repaired):.1f} |')
    slow = sorted(rows, key=lambda r: -r['wall_s'])[:5]
    print('\nslowest: ' + ', '.join(f'{r["name"]} at {r["margin"]} {r["wall_s"]:.2f} s '
                                    f'({r["status"]}, {len(r["violations"])} checks)'
                                    for r in slow))


if __name__ == '__main__':
    main()
