"""
Fuzz every entry point of the nodes with generated cases (issue 14, item 7).

``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST .venv/bin/python bench/fuzz_entry_points.py
--entry obstacles --cases 5000 --seed 7 --out fuzz.json`` (docs/reliability.md); ``--case K``
replays case K alone. The short version runs in ``make test`` (test/test_fuzz_entry_points.py).

Entry points (``fuzz_targets``), each driven through the node's own callback (the code DDS
would call, minus the transport, so thousands of cases fit in minutes):

- ``plan_request``: a valid request, then 1 to 3 leaves mutated (NaN, +-inf, huge, negative,
  zero, wrong types, deleted, lists lengthened or emptied) and sent as JSON text;
- ``obstacles``: the scene's MarkerArray with fields mutated (type, action, scale, pose,
  frame, ids), then ``~/plan``;
- ``waypoints``: the scene's PoseArray with poses mutated, removed or multiplied, then
  ``~/plan``;
- ``joint_trajectory``: a planned trajectory with times, values, sizes, names and stamps
  mutated, sent to the mock robot while its simulation thread runs.

Every case has its own random generator (``case_rng``): a case replays alone, and a run that
loses its process goes on from the next case. Findings, classified:

- crash: the process dies (the supervisor records the case and its exit status and starts a
  new process from the next case), an exception escapes a node callback (an executor's spin
  would end), or the mock robot's simulation thread dies;
- hang: no report within ``planning_time_budget`` + 1 s of the request (``~/plan``: the call
  does not return in that time);
- invalid published trajectory: every JointTrajectory the planner publishes is re-checked with
  the independent code of ``fuzz_oracle`` (times, limits, penetration between the points as
  joint_trajectory_controller interpolates them);
- an OK plan while an obstacle is unreadable ("a refused marker vanished");
- the mock robot: an accepted reference outside the joint or velocity limits, a state that is
  not finite.
"""
import argparse
import gc
import json
import os
import random
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, '..'))

from fuzz_cases import load  # noqa: E402
from fuzz_oracle import check_published  # noqa: E402
from fuzz_targets import BUDGET_S, CallbackCrash, RUNNERS, TARGETS  # noqa: E402

__all__ = ['BUDGET_S', 'ENTRIES', 'check_published', 'fuzz', 'load', 'main']
ENTRIES = ('plan_request', 'obstacles', 'waypoints', 'joint_trajectory')
KINDS = ('crash', 'hang', 'invalid published trajectory')


def case_rng(entry, seed, k):
    """Return the random generator of case ``k`` (the same whatever ran before it)."""
    return random.Random(f'{entry}-{seed}-{k}')


class Stats:
    def __init__(self, entry, state=None):
        self.entry = entry
        self.cases = 0
        self.statuses = {}
        self.findings = []
        self.slowest = 0.0
        self.worst_over_budget = None    # largest answer time minus the budget [s]
        self.worst_case = None           # ... and its case
        self.checked = 0
        self.longest_gc_pause = 0.0       # s: the collector stops every thread meanwhile
        self.cpu_past_deadline = 0.0      # s: most CPU time spent past a deadline
        self.late_starved = 0             # answers past the hang limit, CPU time within it
        if state:
            self.__dict__.update(state)

    def count(self, status, elapsed, over_budget, k=None, detail=''):
        self.statuses[status] = self.statuses.get(status, 0) + 1
        self.slowest = max(self.slowest, elapsed)
        if over_budget is not None and (self.worst_over_budget is None or
                                        over_budget > self.worst_over_budget):
            self.worst_over_budget = over_budget
            self.worst_case = {'case': k, 'answer_s': round(elapsed, 3), 'status': status,
                               'detail': detail[:400]}

    def finding(self, what, k, detail):
        self.findings.append({'what': what, 'case': k, 'detail': detail})
        print(f'  [{self.entry} #{k}] {what} :: {detail[:300]}', flush=True)

    def kinds(self):
        out = dict.fromkeys(KINDS, 0)
        for f in self.findings:
            key = next((kind for kind in KINDS if f['what'].startswith(kind)), 'other')
            out[key] = out.get(key, 0) + 1
        return out

    def summary(self):
        over = self.worst_over_budget
        return {'entry': self.entry, 'cases': self.cases, 'statuses': self.statuses,
                'findings': len(self.findings), 'finding_kinds': self.kinds(),
                'published_trajectories_checked': self.checked,
                'slowest_answer_s': round(self.slowest, 3),
                'worst_answer_minus_budget_s': None if over is None else round(over, 3),
                'longest_gc_pause_s': round(self.longest_gc_pause, 4),
                'most_cpu_past_the_deadline_s': round(self.cpu_past_deadline, 3),
                'late_starved': self.late_starved,
                'closest_to_the_hang_limit': self.worst_case,
                'examples': self.findings[:40]}


def fuzz(entry, cases, seed=0, log_every=500, first=0, state=None, state_path=None):
    """
    Run cases ``first`` .. ``first + cases - 1`` of ``entry`` in this process.

    ``state``/``state_path``: the statistics to continue from, and where they are written
    after every case (with the case in progress), for the supervisor of :func:`supervised`.
    """
    stats = Stats(entry, state)
    target = TARGETS[entry]()
    started = time.monotonic()
    gc_started = []

    def gc_watch(phase, info):
        if phase == 'start':
            gc_started[:] = [time.perf_counter()]
        elif gc_started:
            stats.longest_gc_pause = max(stats.longest_gc_pause,
                                         time.perf_counter() - gc_started[0])
    gc.callbacks.append(gc_watch)
    try:
        for k in range(first, first + cases):
            if state_path:
                _save(state_path, stats, current=k)
            try:
                RUNNERS[entry](target, case_rng(entry, seed, k), k, stats)
            except CallbackCrash as exc:
                stats.finding(f'crash: {exc}', k, '')
                if 'simulation thread died' in str(exc):
                    stats.cases += 1
                    break        # the robot is gone: the supervisor starts a new process
            stats.cases += 1
            if log_every and (k + 1) % log_every == 0:
                print(f'{entry}: {stats.cases} cases, {len(stats.findings)} findings, '
                      f'{time.monotonic() - started:.0f} s, load {os.getloadavg()[0]:.1f}',
                      flush=True)
    finally:
        gc.callbacks.remove(gc_watch)
        if state_path:
            _save(state_path, stats, current=None)
        target.close()
    out = stats.summary()
    out['wall_s'] = round(time.monotonic() - started, 1)
    return out


def _save(path, stats, current):
    with open(path + '.tmp', 'w', encoding='utf-8') as stream:
        json.dump({'stats': {k: v for k, v in stats.__dict__.items() if k != 'entry'},
                   'current': current}, stream)
    os.replace(path + '.tmp', path)


def supervised(entry, cases, seed, log_every=100, out=None, resume=None):
    """
    Run :func:`fuzz` in child processes: a child that dies is a crash at its current case.

    ``resume``: the statistics of a run that stopped (a worker's state file), to go on from
    its next case. Returns the summary over all cases, with the wall time of the whole run.
    """
    started = time.monotonic()
    state_path = os.path.join(tempfile.mkdtemp(prefix='fuzz_'), f'{entry}.json')
    stats = Stats(entry)
    if resume:
        with open(resume, encoding='utf-8') as stream:
            stats = Stats(entry, json.load(stream)['stats'])
    while stats.cases < cases:
        _save(state_path, stats, current=None)
        done_before = stats.cases
        code = subprocess.call([sys.executable, os.path.abspath(__file__), '--worker',
                                state_path, '--entry', entry, '--seed', str(seed),
                                '--cases', str(cases - done_before), '--first',
                                str(done_before), '--log-every', str(log_every)])
        with open(state_path, encoding='utf-8') as stream:
            saved = json.load(stream)
        stats = Stats(entry, saved['stats'])
        if saved['current'] is not None:     # the process died in the middle of this case
            stats.finding(f'crash: the process ended with status {code}', saved['current'],
                          '')
            stats.cases += 1
        elif code != 0 and stats.cases == done_before:
            raise RuntimeError(f'the fuzz worker failed before its first case ({code})')
        if out:
            _write(out, stats, started, partial=stats.cases < cases)
    summary = stats.summary()
    summary['wall_s'] = round(time.monotonic() - started, 1)
    return summary


def _write(path, stats, started, partial):
    with open(path, 'w', encoding='utf-8') as stream:
        json.dump(dict(stats.summary(), wall_s=round(time.monotonic() - started, 1),
                       partial=partial), stream, indent=1)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--cases', type=int, default=200)
    parser.add_argument('--entry', choices=ENTRIES + ('all',), default='all')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--case', type=int, help='replay this one case, in this process')
    parser.add_argument('--out', help='the summaries as JSON')
    parser.add_argument('--log-every', type=int, default=100)
    parser.add_argument('--resume', help='go on from the state file of a stopped run')
    parser.add_argument('--first', type=int, default=0, help=argparse.SUPPRESS)
    parser.add_argument('--worker', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        with open(args.worker, encoding='utf-8') as stream:
            state = json.load(stream)['stats']
        fuzz(args.entry, args.cases, args.seed, args.log_every, args.first, state, args.worker)
        return 0
    entries = ENTRIES if args.entry == 'all' else (args.entry,)
    if args.case is not None:
        results = [fuzz(e, 1, args.seed, 0, first=args.case) for e in entries]
    else:
        results = [supervised(e, args.cases, args.seed, args.log_every,
                              f'{args.out}.{e}.partial' if args.out else None, args.resume)
                   for e in entries]
    for r in results:
        print(json.dumps({k: v for k, v in r.items() if k != 'examples'}))
    if args.out:
        with open(args.out, 'w', encoding='utf-8') as stream:
            json.dump(results, stream, indent=1)
    return 0 if all(r['findings'] == 0 for r in results) else 1


if __name__ == '__main__':
    sys.exit(main())
