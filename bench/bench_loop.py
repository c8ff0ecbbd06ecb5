"""
Reaction latency in the closed loop: a new obstacle on the remaining path (issue 13).

Runs test_loop_obstacles.py's trials (case 2 with its cube, a 2 cm sphere published on
``obstacles`` during the motion, mock robot at ``--time-scale`` (the test's: real time) on
/clock, the planner on sim time) at its ten delays, ``--rounds`` times, and prints
docs/loop.md's latency table, the median latency against the median warning, and the load
average. The latency is from the sphere's message (the robot's sim time when it was
published) to the first new trajectory received by a client node, in sim time (and in wall
time, ``latency_wall_s``). Exit status 1 when the median latency exceeds a third of the
median warning (issue 13's "Done when").

Run: ROS_DOMAIN_ID=13 .venv/bin/python bench/bench_loop.py [--rounds 2] [--time-scale 1.5]
"""
import argparse
import os
import sys

import numpy as np

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'test'))

from loop_harness import start_loop  # noqa: E402
from test_loop_obstacles import DELAYS, OBSTACLE_TIME_SCALE, markdown_table, run_trial  # noqa: E402,E501
from rpc_planning.core.model.robot import RpcRobot  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--rounds', type=int, default=1)
    parser.add_argument('--time-scale', type=float, default=OBSTACLE_TIME_SCALE)
    args = parser.parse_args()
    robot = RpcRobot.from_config()
    h = start_loop(args.time_scale)
    trials = []
    try:
        for r in range(args.rounds):
            for k, delay in enumerate(DELAYS):
                trials.append(run_trial(h, robot, f'obstacle-{r}-{k}', float(delay)))
    finally:
        h.close()
    print(markdown_table(trials))
    print('wall_s', [t['wall_s'] for t in trials])
    for t in trials:   # the details of any trial that went wrong
        if t['rejected'] or t['min_clearance_all_m'] < 0 or not t['reached']:
            print(t)
    latency = float(np.median([t['latency_s'] for t in trials]))
    warning = float(np.median([t['warning_s'] for t in trials]))
    reached = sum(t['reached'] for t in trials)
    print(f'\ntrials {len(trials)} at time_scale {args.time_scale}; '
          f'median latency {latency:.3f} s, '
          f'median warning {warning:.3f} s, ratio {latency / warning:.3f} (limit 1/3); '
          f'latency p90 {np.percentile([t["latency_s"] for t in trials], 90):.3f} s; '
          f'median wall latency {np.median([t["latency_wall_s"] for t in trials]):.3f} s; '
          f'goal reached {reached}/{len(trials)}; min clearance '
          f'{min(t["min_clearance_all_m"] for t in trials):.4f} m; '
          f'load average {os.getloadavg()[0]:.1f}')
    return 0 if latency <= warning / 3 else 1


if __name__ == '__main__':
    sys.exit(main())
