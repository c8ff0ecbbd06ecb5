"""
What the node's safety margin costs and buys on random multi-obstacle scenes.

``options.safety_margin`` grows every obstacle of a request (docs/ros_interface.md): the
node plans with 1 cm, ``plan()`` and the reproductions with 0. Side by side on seeded random
scenes (``bench_online.random_scene``: 2-3 obstacles, a valid start and goal >= 0.2 m apart),
each planned with margins 0 and 0.01 m by the online default:

- plans OK, and the median latency;
- the clearance of what is published (the points and the controller's quintics at 1 ms,
  ``testing.published_clearance``) to the obstacles as given: how many come within 1, 3 and
  5 mm of one (the tracking error measured in the loop reaches 4 mm at the tool) and the
  smallest;
- how many plans had an obstacle's margin reduced (a waypoint closer than the margin);
- the replans the node makes when a 2 cm sphere appears on the motion ahead (splice at 30 %
  of the motion, the sphere 20 % further; ``bench_blocked_replans.blocked_replan``), the
  sphere grown by ``replan_clearance`` (1 cm) beyond the margin, as the node does: OK.

Run: .venv/bin/python bench/bench_safety_margin.py [--scenes 100]
"""
import argparse
import copy
import os
import sys
import time

import numpy as np

from rpc_planning.core.model.robot import RpcRobot
from rpc_planning.core.planning.pipeline import plan
from rpc_planning.core.planning.replan import grown
from rpc_planning.core.planning.warmup import warm_up
from rpc_planning.testing import published_clearance

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_blocked_replans import blocked_replan  # noqa: E402  (the node's replan case)
from bench_online import random_scene  # noqa: E402  (the same scenes)

MARGINS = (0.0, 0.01)
NEAR = (0.001, 0.003, 0.005)


def with_margin(request, margin):
    request = copy.deepcopy(request)
    request['options'] = dict(request.get('options') or {}, safety_margin=margin)
    return request


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--scenes', type=int, default=100)
    parser.add_argument('--seed', type=int, default=2615)
    args = parser.parse_args()
    robot = RpcRobot.from_config()
    warm_up(robot)
    rng = np.random.default_rng(args.seed)
    rows = {m: [] for m in MARGINS}
    started = time.monotonic()
    for k in range(args.scenes):
        scene = random_scene(robot, rng, k)
        firsts = {}
        for margin in MARGINS:
            t0 = time.perf_counter()
            result = plan(with_margin(scene, margin), robot)
            seconds = time.perf_counter() - t0
            row = {'ok': result.ok, 'seconds': seconds, 'status': result.status.name}
            if result.ok:
                row['clearance'] = float(published_clearance(robot, result,
                                                             scene['obstacles']).min())
                row['reduced'] = any(m < margin for m in result.safety_margins_m)
                firsts[margin] = result
            rows[margin].append(row)
        # The node's replan around a sphere on the motion ahead, from the margin-0 plan's
        # state (the same start for both margins).
        # The node grows a new obstacle by replan_clearance (1 cm) in any case: at margin 0 the
        # sphere is grown by it (as before safety_margin), at 1 cm the margin covers it.
        if 0.0 in firsts:
            request, state, warm = blocked_replan(robot, scene, firsts[0.0], 0.3, 0.2)
            for margin in MARGINS:
                this = copy.deepcopy(request)
                this['obstacles'][-1] = grown(this['obstacles'][-1], max(0.01 - margin, 0.0))
                replanned = plan(with_margin(this, margin), robot, start_state=state,
                                 warm_start=warm)
                rows[margin][-1]['replan'] = replanned.status.name
        if (k + 1) % 10 == 0:
            print(f'<!-- {k + 1}/{args.scenes} scenes, {time.monotonic() - started:.0f} s -->',
                  flush=True)

    print('\n| safety_margin [m] | plans OK | median [ms] | within 1 mm | within 3 mm | '
          'within 5 mm | smallest clearance [mm] | margin reduced | replans OK '
          '(sphere ahead; GOAL_IN_COLLISION left out) |')
    print('|---|---|---|---|---|---|---|---|---|')
    for margin in MARGINS:
        chosen = rows[margin]
        ok = [r for r in chosen if r['ok']]
        clear = np.array([r['clearance'] for r in ok])
        replans = [r['replan'] for r in chosen if r.get('replan') not in (None,
                                                                         'GOAL_IN_COLLISION')]
        near = ' | '.join(str(int(np.sum(clear < d))) for d in NEAR)
        print(f'| {margin} | {len(ok)}/{len(chosen)} | '
              f'{np.median([r["seconds"] for r in chosen]) * 1e3:.1f} | {near} | '
              f'{clear.min() * 1e3:.2f} | {sum(r["reduced"] for r in ok)} | '
              f'{sum(s == "OK" for s in replans)}/{len(replans)} |')
    for margin in MARGINS:
        failed = [r['status'] for r in rows[margin] if not r['ok']]
        if failed:
            print(f'\nmargin {margin}: failed {failed}')


if __name__ == '__main__':
    main()
