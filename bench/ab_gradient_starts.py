"""
The cold starts of 'gradient' (issue 15): two stages and abandonment against one stage.

Plans the 11 thesis scenes and bench_online's 50 random scenes (the same seeds) with
``gradients.STAGE`` / ``ABANDON_ABOVE`` set per column, best of two CPU times per plan, and
prints per group the median and p95 CPU time and the objective ratio to the first column (1.0:
the same optimum). The first column, ``60:inf``, is every start run to MAXITER.

Run: .venv/bin/python bench/ab_gradient_starts.py [60:inf 35:inf 20:1.25 ...]
"""
import copy
import os
import sys
import time

import numpy as np
import yaml

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bench_online as bo  # noqa: E402  (the scene builder of the online benchmark)

from rpc_planning.core.io import scenarios as rpc_io  # noqa: E402
from rpc_planning.core.model.robot import RpcRobot  # noqa: E402
from rpc_planning.core.planning import gradients  # noqa: E402
from rpc_planning.core.planning.pipeline import plan  # noqa: E402
from rpc_planning.core.planning.warmup import warm_up  # noqa: E402


def main():
    settings = [tuple(float(v) for v in a.split(':')) for a in sys.argv[1:]] or \
        [(60, np.inf), (60, gradients.ABANDON_ABOVE), (gradients.STAGE, gradients.ABANDON_ABOVE)]
    robot = RpcRobot.from_config()
    warm_up(robot)
    scenes = []
    for name in bo.THESIS:
        with open(rpc_io.scenario_path(name), encoding='utf-8') as stream:
            scenes.append(dict(yaml.safe_load(stream), name=name))
    rng = np.random.default_rng(2615)
    scenes += [bo.random_scene(robot, rng, k) for k in range(50)]
    rows = []
    for index, scene in enumerate(scenes):
        request = bo.with_algorithm(scene, None)
        row = []
        for stage, above in settings:
            gradients.STAGE, gradients.ABANDON_ABOVE = int(stage), above
            times = []
            for _ in range(2):
                started = time.process_time()
                result = plan(copy.deepcopy(request), robot)
                times.append(time.process_time() - started)
            row.append((min(times), result.objective['value'] if result.ok else np.nan,
                        result.algorithm['iterations'] if result.ok else -1))
        rows.append(row)
        print(f'<!-- {index + 1}/{len(scenes)} {scene["name"]}: ' + ', '.join(
            f'{t * 1e3:.0f} ms {it} it' for t, _, it in row) + ' -->', flush=True)
    labels = [f'{int(s)}:{a:g}' for s, a in settings]
    print('\n| scenes | STAGE:ABANDON_ABOVE | median CPU [ms] | p95 CPU [ms] | p95 / median | '
          'SLSQP iterations (sum) | objective / first column (min, max) |')
    print('|---|---|---|---|---|---|---|')
    for group, chosen in (('thesis (11)', rows[:11]), ('random (50)', rows[11:]),
                          ('all (61)', rows)):
        for k, label in enumerate(labels):
            t = np.array([r[k][0] for r in chosen]) * 1e3
            ratio = np.array([r[k][1] / r[0][1] for r in chosen])
            print(f'| {group} | {label} | {np.median(t):.1f} | {np.percentile(t, 95):.1f} | '
                  f'{np.percentile(t, 95) / np.median(t):.2f} | '
                  f'{sum(r[k][2] for r in chosen)} | {np.nanmin(ratio):.6f}, '
                  f'{np.nanmax(ratio):.6f} |')


if __name__ == '__main__':
    main()
