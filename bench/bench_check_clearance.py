"""
The final check's minimum clearance against a brute force (docs/reliability.md).

For every OK plan (the nine Table 6.1 scenes and seeded random three-obstacle scenes of
``bench_online``; degree 5 and 7; several sample periods) the report's ``min_clearance_m`` is
compared with an independent brute force over what is executed: the spline and the quintics
joint_trajectory_controller interpolates between the published points, each on a 0.1 ms grid,
then on a 1 us grid around every sample within 0.1 mm of its minimum, exact FCL.

A failure is an OK plan whose brute-force minimum is below -NOISE (FCL's distance jumps by a
few um along some motions). The table gives, per sample period, reported minus brute force:
it is never negative when the check's minimum is a true sample, and small when the check
finds the minimum.

Run: .venv/bin/python bench/bench_check_clearance.py [--random 6] [--seed 1]
"""
import argparse
import copy
import os
import sys
import time

import numpy as np
import yaml

from rpc_planning.core.io import scenarios as rpc_io
from rpc_planning.core.model.robot import RpcRobot
from rpc_planning.core.planning.obstacles import CollisionModel, obstacle_from_dict
from rpc_planning.core.planning.pipeline import plan
from rpc_planning.core.planning.verify import jtc_at, jtc_quintics

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_online import random_scene  # noqa: E402  (the same random scenes)

#: FCL's own distance noise (m): a plan this far inside by the brute force is not a failure.
NOISE = 3e-6
PERIODS = (0.01, 0.05, 0.2, 0.5)


def brute_force_minimum(positions_at, duration, collision):
    """Smallest exact clearance of ``positions_at(t)`` on [0, duration]: 0.1 ms, then 1 us."""
    t = np.linspace(0.0, duration, int(np.ceil(duration / 1e-4)) + 1)
    c = collision.clearance(positions_at(t), band=1e-4)
    best = float(c.min())
    near = t[c <= best + 1e-4]
    fine = np.unique(np.clip(np.round((near[:, None] + np.arange(-100, 101)[None] * 1e-6)
                                      * 1e6) * 1e-6, 0.0, duration))
    for start in range(0, fine.size, 50000):
        chunk = fine[start:start + 50000]
        best = min(best, float(collision.clearance(positions_at(chunk), band=0.0).min()))
    return best


def executed_minimum(result, collision):
    """Brute-force minimum clearance over the spline and the controller's quintics."""
    coeffs, dt = jtc_quintics(result.points)
    t_points = result.points.t

    def spline_at(t):
        return result.spline.evaluate(t[None], 0)[0, 0]

    def quintics_at(t):
        return jtc_at(coeffs, dt, t_points, t)

    duration = float(result.spline.duration[0])
    return min(brute_force_minimum(spline_at, duration, collision),
               brute_force_minimum(quintics_at, duration, collision))


def scenes(robot, n_random, seed):
    for case in (1, 2, 3):
        for shape in ('cylinder', 'sphere', 'cube'):
            name = f'case{case}_{shape}'
            with open(rpc_io.scenario_path(name), encoding='utf-8') as stream:
                request = yaml.safe_load(stream)
            request['options'].pop('algorithm', None)
            yield name, request
    rng = np.random.default_rng(seed)
    for k in range(n_random):
        request = random_scene(robot, rng, k)
        yield request.pop('name'), request


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--random', type=int, default=6)
    parser.add_argument('--seed', type=int, default=1)
    args = parser.parse_args()
    robot = RpcRobot.from_config()
    rows = []
    started = time.perf_counter()
    for name, scene in scenes(robot, args.random, args.seed):
        collision = CollisionModel(robot, [obstacle_from_dict(e, i) for i, e in
                                           enumerate(scene['obstacles'])])
        for degree in (5, 7):
            for period in PERIODS:
                request = copy.deepcopy(scene)
                request['options'] = dict(request.get('options', {}), degree=degree,
                                          sample_period=period)
                result = plan(request, robot)
                row = {'name': name, 'degree': degree, 'period': period, 'ok': result.ok}
                if result.ok:
                    truth = executed_minimum(result, collision)
                    row.update(truth=truth, diff=result.min_clearance_m - truth)
                rows.append(row)
                print(f'<!-- {name} degree {degree} period {period}: ok {result.ok}'
                      + (f', reported - brute force {row["diff"]:.2e} m' if result.ok else '')
                      + f' ({time.perf_counter() - started:.0f} s) -->', flush=True)
    print('\n| sample_period [s] | OK plans | failures (brute force < -3 um) | reported - brute '
          'force: min | median | p99 | max [m] |')
    print('|---|---|---|---|---|---|---|')
    for period in PERIODS:
        ok = [r for r in rows if r['period'] == period and r['ok']]
        diff = np.array([r['diff'] for r in ok])
        failures = sum(r['truth'] < -NOISE for r in ok)
        total = sum(r['period'] == period for r in rows)
        print(f'| {period} | {len(ok)}/{total} | {failures} | {diff.min():.1e} | '
              f'{np.median(diff):.1e} | {np.percentile(diff, 99):.1e} | {diff.max():.1e} |')
    lowest = min((r for r in rows if r['ok']), key=lambda r: r['truth'])
    print(f'\nlowest brute-force minimum of an OK plan: {lowest["truth"]:.3e} m '
          f'({lowest["name"]}, degree {lowest["degree"]}, period {lowest["period"]})')


if __name__ == '__main__':
    main()
