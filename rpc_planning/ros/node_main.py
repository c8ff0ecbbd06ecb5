"""The one ``main`` of every node (Jazzy form: init, spin, destroy, try_shutdown)."""
import contextlib
import signal
import sys
import threading

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor


class SpinThread:
    """
    Spin an executor on a background thread; :meth:`stop` ends the thread, then the executor.

    rclpy's ``Executor.shutdown()`` destroys its guard condition while a thread inside
    ``spin()`` may still be building its wait set: that thread then dies with "'NoneType'
    object has no attribute 'handle'" or an ``InvalidHandle`` of a destroyed event handler
    (seen at test teardown under load). Here the thread spins ``spin_once`` until a stop flag
    is set and is joined before the executor shuts down, as :func:`run_node` does in its own
    thread. :meth:`paused` holds the thread outside the executor, for destroying a publisher
    or a subscription under it (their event handlers are in the wait set being built: the
    same ``InvalidHandle``).

    Parameters
    ----------
    executor : rclpy.executors.Executor
        With its nodes added.
    period : float
        ``spin_once`` timeout [s]: how long :meth:`stop` waits at most for the thread.

    """

    def __init__(self, executor, period=0.05):
        self.executor = executor
        self.period = float(period)
        self._stop = threading.Event()
        self._start()

    def _start(self):
        self._stop.clear()
        self.thread = threading.Thread(target=self._spin, daemon=True, name='spin')
        self.thread.start()

    def _spin(self):
        while not self._stop.is_set() and self.executor.context.ok():
            self.executor.spin_once(timeout_sec=self.period)

    def _join(self, timeout):
        self._stop.set()
        self.executor.wake()
        self.thread.join(timeout=timeout)

    @contextlib.contextmanager
    def paused(self, timeout=30.0):
        """Hold the spin thread outside the executor for the ``with`` block."""
        self._join(timeout)
        try:
            yield
        finally:
            self._start()

    def stop(self, timeout=30.0):
        """Stop spinning, join the thread, then shut the executor (and its pool) down."""
        self._join(timeout)
        self.executor.shutdown(timeout_sec=timeout)


class _Termination:
    """
    SIGTERM stops the spin like Ctrl-C.

    While the node is still being built it only sets a flag, so the node is finished properly
    (a recorder writes its footer) instead of being lost half-built.
    """

    def __init__(self):
        self.requested = False
        self.spinning = False

    def __call__(self, signum, frame):
        self.requested = True
        if self.spinning:
            raise KeyboardInterrupt


def run_node(node_class, args=None, num_threads=4):
    """
    Create ``node_class()`` and spin it until SIGINT, SIGTERM or an external shutdown.

    A node that sets a non-zero ``exit_code`` (the mock robot after a fault) stops the spin
    and the process exits with that status, so a supervisor sees the failure.
    """
    rclpy.init(args=args)
    # SIGTERM (ros2 launch, systemd, tests) stops the node like Ctrl-C, from the main thread.
    termination = _Termination()
    signal.signal(signal.SIGTERM, termination)
    node = None
    executor = MultiThreadedExecutor(num_threads=num_threads)
    try:
        node = node_class()
        executor.add_node(node)
        # spin_once with a timeout returns to Python regularly, so the signal handlers run
        # even when no message arrives.
        termination.spinning = True
        while rclpy.ok() and not termination.requested and not getattr(node, 'exit_code', 0):
            executor.spin_once(timeout_sec=0.2)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        termination.spinning = False
        # Shut the executor's thread pool down first: its threads are joined at exit.
        executor.shutdown(timeout_sec=5.0)
        if node is not None:
            node.destroy_node()     # the recorder finishes its MCAP file here
        rclpy.try_shutdown()
    if node is not None and getattr(node, 'exit_code', 0):
        sys.exit(node.exit_code)
