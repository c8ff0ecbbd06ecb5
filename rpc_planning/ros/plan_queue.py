"""
A bounded plan queue with a fixed number of worker threads (ROS-free).

Every submitted job is either run, cancelled or refused at once when the queue is full, so
every request gets a report (issue 14: a burst of 20 requests used to lose 10 in the
subscription's history). A job keeps its key while queued, so a cancel or a newer job with
the same key finds it before it starts.
"""
import collections
import threading
import time


class PlanJob:
    """
    One plan request on the worker thread.

    ``kind`` is 'plan' (a request), 'route' (a replan from a splice state, which must be on
    the wire before ``deadline_ns``) or 'rest' (a replan from where a stop comes to rest).
    """

    def __init__(self, request, start_state=None, publish=True, stamp_ns=None, splice_s=None,
                 kind='plan', deadline_ns=None, stop=None, start_info=None, replan_info=None):
        self.request = request
        self.start_state = start_state
        self.splice_s = splice_s
        self.publish = publish
        self.stamp_ns = stamp_ns
        self.kind = kind
        self.deadline_ns = deadline_ns
        self.stop = stop
        self.start_info = start_info
        self.replan_info = replan_info
        self.base_obstacles = None   # the request's own obstacles (None: keep the executing's)
        self.plain_request = None    # a replan's request before its margins (replanning.py)
        self.key = None
        self.queued_at = self.started_at = None   # set by PlanQueue
        self.cancel = threading.Event()
        self.answered = threading.Event()   # result, trajectory and report are out (~/plan)
        self.done = threading.Event()       # and the visualisation too: the worker is free
        self.result = None


class PlanQueue:
    """
    Jobs keyed like ``PlannerNode.submit``: a newer job with the same key cancels the old.

    Parameters
    ----------
    run : callable
        ``run(job)`` on a worker thread; it must set ``job.done`` at the end.
    workers : int
        Plans that run at once.
    max_pending : int
        Jobs waiting for a worker; one more is refused.

    """

    def __init__(self, run, workers=2, max_pending=16):
        self._run = run
        self.max_pending = int(max_pending)
        self._lock = threading.Lock()
        self._ready = threading.Condition(self._lock)
        self._pending = collections.deque()
        self.jobs = {}                         # key -> newest job (queued or running)
        self._closed = False
        self._running = 0
        #: Set while no job is queued or running: background work that must not slow a
        #: plan (the brake tables of replanning.py) waits for it.
        self.idle = threading.Event()
        self.idle.set()
        self._threads = [threading.Thread(target=self._work, daemon=True,
                                          name=f'rpc_planner_worker_{i}')
                         for i in range(int(workers))]
        for thread in self._threads:
            thread.start()

    def submit(self, job, key):
        """Queue ``job``; False (and nothing queued) when ``max_pending`` jobs are waiting."""
        with self._lock:
            waiting = sum(1 for j in self._pending if not j.cancel.is_set())
            if waiting >= self.max_pending:
                return False
            stale = self.jobs.get(key)
            if stale is not None:
                stale.cancel.set()
            job.key = key
            job.queued_at = time.monotonic()
            self.jobs[key] = job
            self._pending.append(job)
            self.idle.clear()
            self._ready.notify()
        return True

    def find(self, key):
        with self._lock:
            return self.jobs.get(key)

    def active(self):
        """Jobs queued or running, not yet done."""
        with self._lock:
            return [j for j in self.jobs.values() if not j.done.is_set()]

    def withdraw(self, job):
        """Take ``job`` out of the queue if it has not started; True when it was taken."""
        with self._lock:
            if job not in self._pending:
                return False
            self._pending.remove(job)
            if self.jobs.get(job.key) is job:
                del self.jobs[job.key]
            self._update_idle()
            return True

    def finished(self, job):
        with self._lock:
            if self.jobs.get(job.key) is job:
                del self.jobs[job.key]

    def close(self):
        with self._lock:
            self._closed = True
            for job in self._pending:
                job.cancel.set()
            self._ready.notify_all()
        self.idle.set()   # nothing will run any more: nobody waits for it

    def _update_idle(self):
        # Under self._lock.
        if not self._pending and not self._running:
            self.idle.set()

    def _work(self):
        while True:
            with self._lock:
                while not self._pending and not self._closed:
                    self._ready.wait()
                if self._closed and not self._pending:
                    return
                job = self._pending.popleft()
                self._running += 1
            job.started_at = time.monotonic()
            try:
                self._run(job)
            finally:
                with self._lock:
                    self._running -= 1
                    self._update_idle()
