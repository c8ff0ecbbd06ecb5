"""
A/B of the whole path-only ``plan()`` call between two checkouts, scene by scene (issue 12).

Two worker processes, one per checkout (each imports its own ``rpc_planning``), build the
scenes of this directory's ``bench_paths.py`` (the nine Table 6.1 scenes and 200 seeded
random ones), warm up, and then plan the scene the driver names; the driver asks them
alternately (the order swapped scene by scene), so that machine load hits both alike. A
scene's time is the least of 5 CPU times per round and the least over the rounds. Printed:
each side's median and the median of the per-scene ratio B/A (the same checkout against
itself gives 0.99-1.01 on the shared 2-core machine).

Run: .venv/bin/python bench/ab_paths.py <checkout A> <checkout B> [--rounds 2]
"""
import argparse
import os
import subprocess
import sys
import time


def worker(tree):
    # The scenes come from this script's bench_paths (the same scenes for both checkouts,
    # also an older one without load_scenes); the planner from the checkout.
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    sys.path.insert(0, tree)
    import bench_paths
    from rpc_planning.core.model.robot import RpcRobot
    from rpc_planning.core.planning.pipeline import plan
    robot = RpcRobot.from_config()
    requests = [{'waypoints': {'cartesian': [start.tolist(), goal.tolist()]},
                 'obstacles': entries, 'options': {'path_only': True}}
                for _, entries, start, goal in bench_paths.load_scenes(robot)]
    for request in requests:
        plan(request, robot)
    print(len(requests), flush=True)
    for line in sys.stdin:
        best = float('inf')
        for _ in range(5):
            t0 = time.process_time()
            plan(requests[int(line)], robot)
            best = min(best, time.process_time() - t0)
        print(best, flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('a')
    parser.add_argument('b')
    parser.add_argument('--rounds', type=int, default=2)
    parser.add_argument('--worker', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker(args.a)
        return
    import numpy as np
    procs = [subprocess.Popen([sys.executable, __file__, tree, tree, '--worker'],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                              stderr=subprocess.DEVNULL, text=True) for tree in (args.a, args.b)]
    n = int(procs[0].stdout.readline())
    assert int(procs[1].stdout.readline()) == n, 'the checkouts build different scenes'
    times = np.full((2, n), np.inf)
    for round_ in range(args.rounds):
        for i in range(n):
            for k in ((0, 1) if (i + round_) % 2 == 0 else (1, 0)):
                procs[k].stdin.write(f'{i}\n')
                procs[k].stdin.flush()
                times[k, i] = min(times[k, i], float(procs[k].stdout.readline()))
    for proc in procs:
        proc.stdin.close()
        proc.wait()
    print(f'A {args.a}: median {np.median(times[0]) * 1e3:.3f} ms; B {args.b}: median '
          f'{np.median(times[1]) * 1e3:.3f} ms; per-scene B/A median '
          f'{np.median(times[1] / times[0]):.3f}')


if __name__ == '__main__':
    main()
