"""
Replans from a moving state around an obstacle that appears on the motion ahead.

The replan the planner node makes when a new obstacle blocks the executing trajectory
(``ros/replanning.py``): from the state at a splice time, with the old plan as the warm start,
to the same goal around the new obstacle. Seeded random multi-obstacle scenes
(``bench_online.random_scene``); for each, a first plan, then a 2 cm sphere on the tool's path
``--ahead`` fractions of the motion past splices at ``--splices`` fractions. Replans whose
sphere covers the goal (GOAL_IN_COLLISION, nothing to plan) are left out.

Each replan runs twice, alternating: as shipped, and with via points only for contacts (as
before ``pipeline._via_target`` also densified the path of a moving start that no timing
fits). Prints a markdown table: OK counts, median and max latency, per splice.

Run: .venv/bin/python bench/bench_blocked_replans.py [--scenes 40]
"""
import argparse
import copy
import os
import sys
import time

import numpy as np

from rpc_planning.core.errors import Status
from rpc_planning.core.model.robot import RpcRobot
from rpc_planning.core.planning import pipeline
from rpc_planning.core.planning.result import Failure
from rpc_planning.core.planning.warm import warm_start_from
from rpc_planning.core.planning.warmup import warm_up

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_online import random_scene, with_algorithm  # noqa: E402  (the same scenes)

SHIPPED = pipeline._via_target


def contact_only(context, result):
    """``pipeline._via_target`` without the moving start's via points (the A/B's 'before')."""
    return SHIPPED(context, result) if result.failure is Failure.DENSE_COLLISION else None


def blocked_replan(robot, scene, first, splice_fraction, ahead_fraction):
    """(request, start_state, warm_start) of a sphere on the tool path ahead of the splice."""
    duration = first.trajectory['motion_time_s']
    splice = splice_fraction * duration
    states = first.spline.evaluate(np.array([[splice]]), 3)[:, 0, 0]
    q_ahead = first.spline.evaluate(
        np.array([[(splice_fraction + ahead_fraction) * duration]]), 0)[0, 0, 0]
    request = copy.deepcopy(scene)
    request['obstacles'] = list(request['obstacles']) + [
        {'id': 'blocking', 'type': 'sphere', 'radius': 0.02,
         'position': robot.tool_position(q_ahead).tolist()}]
    return request, {'q': states[0], 'derivatives': states[1:4]}, \
        warm_start_from(first, splice)


def timed_plan(robot, request, start_state, warm, via_target):
    pipeline._via_target = via_target
    try:
        started = time.perf_counter()
        result = pipeline.plan(copy.deepcopy(request), robot, start_state=start_state,
                               warm_start=warm)
        return time.perf_counter() - started, result
    finally:
        pipeline._via_target = SHIPPED


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--scenes', type=int, default=40)
    parser.add_argument('--splices', type=float, nargs='+', default=[0.1, 0.3, 0.5])
    parser.add_argument('--ahead', type=float, nargs='+', default=[0.2, 0.35])
    args = parser.parse_args()
    robot = RpcRobot.from_config()
    warm_up(robot)
    rng = np.random.default_rng(2615)
    rows = []
    for k in range(args.scenes):
        scene = random_scene(robot, rng, k)
        first = pipeline.plan(with_algorithm(scene, None), robot)
        if not first.ok:
            continue
        for splice in args.splices:
            for ahead in args.ahead:
                request, state, warm = blocked_replan(robot, scene, first, splice, ahead)
                row = {'scene': scene['name'], 'splice': splice, 'ahead': ahead}
                for label, target in (('before', contact_only), ('shipped', SHIPPED)):
                    seconds, result = timed_plan(robot, request, state, warm, target)
                    row[label] = (seconds, result.status)
                if row['shipped'][1] is Status.GOAL_IN_COLLISION:
                    continue
                rows.append(row)
                if not (row['before'][1].name == row['shipped'][1].name == 'OK'):
                    print(f'<!-- {row["scene"]} splice {splice} ahead {ahead}: before '
                          f'{row["before"][1].name} {row["before"][0]:.2f} s, shipped '
                          f'{row["shipped"][1].name} {row["shipped"][0]:.2f} s -->', flush=True)
        print(f'<!-- {k + 1}/{args.scenes} scenes, {len(rows)} replans -->', flush=True)

    print('\n| splice | replans | OK before | OK shipped | median before [ms] | '
          'median shipped [ms] | max before [s] | max shipped [s] |')
    print('|---|---|---|---|---|---|---|---|')
    for splice in args.splices + [None]:
        chosen = [r for r in rows if splice is None or r['splice'] == splice]
        before = np.array([r['before'][0] for r in chosen])
        shipped = np.array([r['shipped'][0] for r in chosen])
        ok = {label: sum(r[label][1] is Status.OK for r in chosen)
              for label in ('before', 'shipped')}
        name = 'all' if splice is None else f'{100 * splice:.0f} %'
        print(f'| {name} | {len(chosen)} | {ok["before"]} | {ok["shipped"]} | '
              f'{np.median(before) * 1e3:.1f} | {np.median(shipped) * 1e3:.1f} | '
              f'{before.max():.2f} | {shipped.max():.2f} |')
    gained = [r for r in rows if r['shipped'][1] is Status.OK and r['before'][1] is not Status.OK]
    lost = [r for r in rows if r['before'][1] is Status.OK and r['shipped'][1] is not Status.OK]
    print(f'\nplanned only as shipped: {len(gained)}; only before: {len(lost)}')


if __name__ == '__main__':
    main()
