"""
Requests that plan correctly but slowly: kept so the next speed work starts from them.

Each case is a request, a start state and where it came from. For each, plan() with the
node's safety margin (1 cm) and without, two seeds; prints the wall time, the status, the
path length and the split (path, optimiser, final check with its repairs).

- ``rest_next_to_via``: the red team's random trial run2 #14 (docs/reliability.md). The robot
  braked to rest 0.09 s into a transfer; the plan from rest goes through the request's first
  waypoint, 0.3 mm from cylinder o0, around the new 2.9 cm cube: a 24-point path, 11.6 s of
  motion. In the loop, under load, the plan from rest ran out of its 30 s planning budget.
  Its time is chaotic in the path: at d95a75e (with `.ci/run` beside it) 2.2-2.5 s at the
  node's 1 cm (19-21 points, all of it the optimiser: SLSQP on 18-20 intervals, then the PSO
  fallback) and 4.5-8.5 s with no margin (the final check's 4-5 collision back-offs, each a
  full re-optimisation); at 79b29e3, whose path starts a few nanometres elsewhere
  (``pipeline._with_tool_angles``), 7.4-15.5 s at 1 cm and 1.7-18.0 s at 0 (idle machine):
  a first round whose final check fails its repairs, then a via-point round. At 7d55acd
  (OMPL paths shortcut again: 9-12 points) 1.3-15.9 s, against 2.4-24.4 s at cfe797f on the
  same machine (docs/benchmarks.md). The timing columns are the last round's.

Run: .venv/bin/python bench/bench_slow_cases.py
"""
import copy
import time

import numpy as np

from rpc_planning.core.model.robot import RpcRobot
from rpc_planning.core.planning.pipeline import plan
from rpc_planning.core.planning.warmup import warm_up
from rpc_planning.testing import RED_TEAM_SCENE_1014

CASES = {
    'rest_next_to_via': {
        'start_q': [0.35353015, 0.34495377, 0.15460706, -1.57079633, 0.0],
        'request': {
            'waypoints': dict(RED_TEAM_SCENE_1014['waypoints'], cartesian=[
                None] + RED_TEAM_SCENE_1014['waypoints']['cartesian']),   # None: the start's
            'obstacles': RED_TEAM_SCENE_1014['obstacles'] + [
                {'id': 'new', 'type': 'cube', 'edge': 0.028589538329306087,
                 'position': [-0.023752489161092953, 0.25598061749106393, 0.5543238500768716]}]}},
}


def main():
    robot = RpcRobot.from_config()
    warm_up(robot)
    print('| case | safety_margin [m] | seed | wall [s] | status | path points | path [s] | '
          'optimiser [s] | final check [s] | repairs |')
    print('|---|---|---|---|---|---|---|---|---|---|')
    for name, case in CASES.items():
        start_q = np.asarray(case['start_q'], float)
        request = copy.deepcopy(case['request'])
        request['waypoints']['cartesian'][0] = robot.tool_position(start_q).tolist()
        for margin in (0.01, 0.0):
            for seed in (0, 1):
                request['options'] = {'seed': seed, 'safety_margin': margin,
                                      'time_budget_s': 60.0}
                started = time.perf_counter()
                result = plan(copy.deepcopy(request), robot,
                              start_state={'q': start_q, 'derivatives': np.zeros((3, 5))})
                wall = time.perf_counter() - started
                timing = result.timing
                repairs = len((result.algorithm or {}).get('repairs', []))
                points = len(result.path['joint']) if result.path else 0
                print(f'| {name} | {margin} | {seed} | {wall:.2f} | {result.status.name} | '
                      f'{points} | {timing.get("path_s", 0):.2f} | '
                      f'{timing.get("optimiser_s", 0):.2f} | {timing.get("check_s", 0):.2f} | '
                      f'{repairs} |', flush=True)


if __name__ == '__main__':
    main()
