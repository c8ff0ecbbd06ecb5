"""
``planner_node``: the online planning service (node ``rpc_planner``).

Thin adapter: it converts messages to a core request, runs ``pipeline.plan`` on a worker
thread (so the executor keeps answering), and converts the result back. Interface contract:
docs/ros_interface.md.
"""
import collections
import copy
import gc
import json
import sys
import threading
from typing import Any, Deque, Dict

from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Path
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rpc_planning.core.errors import IKError, InvalidInputError, RpcPlanningError, Status
from rpc_planning.core.io import scenarios as rpc_io
from rpc_planning.core.model.robot import RpcRobot
from rpc_planning.core.planning.obstacles import obstacle_from_dict
from rpc_planning.core.planning.pipeline import plan, PlanResult
from rpc_planning.core.planning.replan import PlanningTimeEstimate, start_from
from rpc_planning.core.planning.warmup import warm_up
from rpc_planning.ros import conversions as conv
from rpc_planning.ros import parameters
from rpc_planning.ros.node_main import run_node
from rpc_planning.ros.executing import merge_obstacles
from rpc_planning.ros.plan_queue import PlanJob, PlanQueue
from rpc_planning.ros.replanning import Executing, ReplanningMixin
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

__all__ = ['Executing', 'LATCHED', 'main', 'OBSTACLES', 'PlanJob', 'PlannerNode',
           'REQUEST_DEPTH', 'TRAJECTORIES']

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     reliability=ReliabilityPolicy.RELIABLE)
# joint_trajectory (and the robot's reports on it): a stop and the route or plan from rest that
# follows it must both arrive. With a history of one, a reader whose callback had not run
# yet kept only the later one (issue 13: the robot lost a plan, then refused its stop as a
# jump). A late joiner gets the last ten; those that have ended are refused.
TRAJECTORIES = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                          reliability=ReliabilityPolicy.RELIABLE)

# obstacles: every MarkerArray adds to, changes or deletes from the scene, so none may be
# dropped. With a history of one, the second of two messages published back to back replaced
# the first before the callback ran, in 10 of 10 pairs, and the robot drove 16 mm into the
# lost sphere (red team, docs/reliability.md). Transient local as before: a late joiner gets
# what the publisher keeps.
OBSTACLES = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                       reliability=ReliabilityPolicy.RELIABLE)

# plan_request history: a burst larger than this is lost in DDS before any callback runs;
# the bounded queue (max_queued_requests) refuses the overflow with a report instead.
REQUEST_DEPTH = 100


class PlannerNode(ReplanningMixin, Node):
    """The ``rpc_planner`` node (its replanning part: ``replanning.ReplanningMixin``)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('rpc_planner', **kwargs)
        # Planning is CPU-bound on a worker thread while the executor threads wake for every
        # message. With CPython's default 5 ms GIL switch interval that convoy slowed a plan
        # 6x (one 100 Hz topic recorded in the same process) to 30x (all topics): measured in
        # docs/benchmarks.md. 0.1 ms removes it; it is process-wide, so the node sets it.
        sys.setswitchinterval(min(sys.getswitchinterval(), 1e-4))
        self.robot = RpcRobot.from_config()
        self._declare_parameters()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        group = ReentrantCallbackGroup()
        self.obstacles: Dict[str, dict] = {}  # 'ns/id' -> obstacle dict
        self.unreadable: Dict[str, str] = {}  # 'ns/id' -> why that marker was refused
        self.inputs_handled = 0               # obstacles/waypoints messages handled
        self.waypoints = None                 # request 'waypoints' entry
        self.executing = None                 # Executing: what the robot was last sent
        self.joint_state = None               # (q (5,), stamp_ns) of the last joint_states
        self.planning_time = PlanningTimeEstimate(float(self.param('splice_delay')))
        self.scene_version = 0                # bumped by every obstacle change
        self.obstacle_version = 0             # bumped when the topic's obstacles change
        self.clock_offset_ns = 0              # robot's clock ahead of ours (now_ns)
        self._offsets: Deque[int] = collections.deque(maxlen=20)
        self.reactions: Deque[float] = collections.deque(maxlen=5)   # stop compute times [s]
        self.reaction_done = threading.Event()  # clear while a reaction is computed
        self.reaction_done.set()
        self._lock = threading.Lock()
        self.queue = PlanQueue(self._run, workers=int(self.param('max_concurrent_plans')),
                               max_pending=int(self.param('max_queued_requests')))
        self.traj_pub = self.create_publisher(JointTrajectory, 'joint_trajectory',
                                               TRAJECTORIES)
        self.path_pub = self.create_publisher(Path, '~/path', LATCHED)
        self.markers_pub = self.create_publisher(MarkerArray, '~/markers', LATCHED)
        self.report_pub = self.create_publisher(String, '~/report', 10)
        self.create_subscription(MarkerArray, 'obstacles', self._on_obstacles, OBSTACLES,
                                 callback_group=group)
        self.create_subscription(PoseArray, 'waypoints', self._on_waypoints, LATCHED,
                                 callback_group=group)
        self.create_subscription(String, 'plan_request', self._on_plan_request, REQUEST_DEPTH,
                                 callback_group=group)
        self.create_subscription(JointState, 'joint_states', self._on_joint_states, 10,
                                 callback_group=group)
        self.create_service(Trigger, '~/plan', self._on_plan, callback_group=group)
        self.create_service(Trigger, '~/cancel', self._on_cancel, callback_group=group)
        # "Ready" means ready: compile (first run after an install) or load (Numba cache) every
        # kernel of a plan before saying so; nothing is served before the executor spins.
        seconds = warm_up(self.robot)
        self.get_logger().info(f'warm-up: kernels compiled or loaded and a test plan made in '
                               f'{seconds:.2f} s')
        self._warm_up()
        gc.freeze()   # the warm heap lives as long as the node: no full GC pass walks it mid-plan
        self.get_logger().info('rpc_planner ready')

    # ------------------------------------------------------------------ parameters
    def _declare_parameters(self):
        for spec in parameters.parameter_specs():
            self.declare_parameter(spec.parameter, spec.parameter_default,
                                   parameters.descriptor(spec))
            problem = parameters.parameter_problem(spec.parameter, self.param(spec.parameter))
            if problem:     # a --params-file / -p override the ranges cannot express
                raise InvalidInputError(f'parameter {problem}')

    def _on_set_parameters(self, params):
        for p in params:
            problem = parameters.parameter_problem(p.name, p.value)
            if problem:
                return SetParametersResult(successful=False, reason=problem)
        return SetParametersResult(successful=True)

    def param(self, name):
        """Return the current value of parameter ``name``."""
        return self.get_parameter(name).value

    def options(self):
        """Return the request ``options`` given by the node's parameters."""
        return parameters.plan_options({spec.parameter: self.param(spec.parameter)
                                        for spec in parameters.parameter_specs()})

    # ------------------------------------------------------------------ inputs
    def _on_obstacles(self, msg):
        before = json.dumps(self.obstacles, sort_keys=True)
        unreadable_before = sorted(self.unreadable)
        try:
            errors = conv.apply_marker_array(self.obstacles, msg, obstacle_from_dict,
                                             self.unreadable)
        except Exception as exc:   # keep serving whatever arrives
            errors = [f'obstacles message rejected: {type(exc).__name__}: {exc}']
        if errors:
            errors = [f'{e}; no plan until it is readable or deleted' for e in errors]
        for error in errors[:20]:
            self._publish_report(PlanResult(Status.INVALID_INPUT, error).report())
        if len(errors) > 20:
            self._publish_report(PlanResult(Status.INVALID_INPUT,
                                            f'{len(errors) - 20} more bad markers').report())
        # A stop also waits for the unreadable markers to change: one deleted or sent
        # readable lifts the refusal of its route (replanning._react).
        with self._lock:
            stopping = self.executing is not None and self.executing.kind == 'stop'
        changed = json.dumps(self.obstacles, sort_keys=True) != before
        if changed:
            with self._lock:
                self.obstacle_version += 1
        if changed or (stopping and sorted(self.unreadable) != unreadable_before):
            self._maybe_replan()
        self.inputs_handled += 1

    def _on_waypoints(self, msg):
        try:
            self.waypoints = conv.pose_array_to_waypoints(msg, self.robot,
                                                          self.param('default_tool_angles'))
        except (InvalidInputError, RpcPlanningError) as exc:
            self.waypoints = None
            status = Status.UNREACHABLE if isinstance(exc, IKError) else Status.INVALID_INPUT
            self._publish_report(PlanResult(status, f'waypoints rejected: {exc}').report())
        self.inputs_handled += 1

    def unreadable_obstacles(self):
        """Return a refusal message while a marker on ``obstacles`` is unreadable, else None."""
        if not self.unreadable:
            return None
        ident, reason = next(iter(sorted(self.unreadable.items())))
        more = f' (and {len(self.unreadable) - 1} more)' if len(self.unreadable) > 1 else ''
        return (f'obstacle {ident!r} on the obstacles topic is unreadable{more}: {reason}; no '
                'plan while it is present: send it readable, or DELETE it')

    def _on_plan_request(self, msg):
        try:
            self._handle_plan_request(msg)
        except Exception as exc:   # every request gets a report
            self._publish_report(PlanResult(
                Status.INVALID_INPUT, f'request refused: {type(exc).__name__}: {exc}'[:500],
                request_id=_request_id_of(msg.data)).report())

    def _handle_plan_request(self, msg):
        try:
            request = rpc_io.parse_request_json(msg.data)
        except InvalidInputError as exc:
            rid = _request_id_of(msg.data)
            self._publish_report(PlanResult(Status.INVALID_INPUT, str(exc),
                                            request_id=rid).report())
            return
        if request.get('cancel'):
            job = self.queue.find(('request', request['request_id']))
            if job is not None:
                self._cancel(job)
            else:
                self._publish_report(PlanResult(
                    Status.INVALID_INPUT, 'no plan in progress with request_id '
                    f"{request['request_id']!r}", request_id=request['request_id']).report())
            return
        if 'waypoints' not in request:
            self._publish_report(PlanResult(Status.INVALID_INPUT, 'request has no waypoints',
                                            request_id=request.get('request_id')).report())
            return
        refusal = self.unreadable_obstacles()
        if refusal:
            self._publish_report(PlanResult(Status.INVALID_INPUT, refusal,
                                            request_id=request.get('request_id')).report())
            return
        options = self.options()
        options.update(request.get('options', {}))
        request['options'] = options
        # Planned around the topic's obstacles too, as ~/plan and every replan are: a request
        # with its own obstacles went 15 mm into a sphere the node held (red team,
        # docs/reliability.md). The JSON ones stay the request's own (kept through replans).
        job = PlanJob(dict(request, obstacles=merge_obstacles(request.get('obstacles', []),
                                                              list(self.obstacles.values()))))
        job.base_obstacles = list(request.get('obstacles', []))
        self.submit(job, key=('request', request.get('request_id')))

    def _on_joint_states(self, msg):
        names = list(msg.name)
        try:
            q = np.array([msg.position[names.index(n)] for n in self.robot.joint_names])
        except (ValueError, IndexError):
            return   # not this robot's joints
        clock_ns = self.get_clock().now().nanoseconds
        stamp_ns = conv.time_to_ns(msg.header.stamp) or clock_ns
        self.joint_state = (q, stamp_ns, clock_ns)
        # The largest recent offset: transport only ever makes a stamp look older. (A clock
        # at 0 is a sim-time clock before its first /clock: no offset to learn from it.)
        if clock_ns == 0:
            return
        self._offsets.append(stamp_ns - clock_ns)
        self.clock_offset_ns = max(self._offsets)

    # ------------------------------------------------------------------ services
    def current_request(self):
        if self.waypoints is None:
            return None
        return {'waypoints': copy.deepcopy(self.waypoints),
                'obstacles': list(self.obstacles.values()), 'options': self.options()}

    def _on_plan(self, request, response):
        plan_request = self.current_request()
        refusal = self.unreadable_obstacles()
        if plan_request is None or refusal:
            result = PlanResult(Status.INVALID_INPUT, refusal or 'no waypoints yet: publish a '
                                'PoseArray (start, via points, goal) on "waypoints" first')
            self._publish_report(result.report())
            response.success, response.message = False, json.dumps(_summary(result.report()))
            return response
        job = PlanJob(plan_request)
        job.base_obstacles = []      # every obstacle of a ~/plan comes from the topic
        if self.submit(job) is None:
            response.success = False
            response.message = json.dumps(_summary(self._queue_full_report(None)))
            return response
        job.answered.wait()   # the trajectory and the report are out (_run)
        report = job.result.report(dense=False)
        response.success = job.result.ok
        response.message = json.dumps(_summary(report))
        return response

    def _cancel(self, job):
        """Cancel ``job``; one still queued is reported at once, not when a worker is free."""
        job.cancel.set()
        if self.queue.withdraw(job):
            self._run(job)    # cancelled before it starts: reports CANCELED, plans nothing

    def _on_cancel(self, request, response):
        jobs = self.queue.active()
        for job in jobs:
            self._cancel(job)
        response.success = bool(jobs)
        response.message = f'cancel requested for {len(jobs)} plan(s)' if jobs else \
            'no plan in progress'
        return response

    # ------------------------------------------------------------------ planning
    def now_ns(self):
        """
        Return the robot's time as last heard.

        That is the node's clock plus how far the latest joint_states stamps were ahead of it
        (or behind it): under load the node's /clock lags the robot's, and a simulated robot
        without /clock drifts from the wall clock. Stamps and splices must be in the robot's
        time, the time its controller reads them in. On ``/clock`` (``use_sim_time``) it is
        the later of the clock and the latest joint_states stamp, both the robot's: the
        largest offset of a window ran up to 0.3 s ahead when /clock came in bursts, and a
        "now" ahead of the robot delays every stop by as much (one behind only uses up
        ``reaction_margin``).
        """
        clock_ns = self.get_clock().now().nanoseconds
        if self.get_clock().ros_time_is_active:
            state = self.joint_state
            return max(clock_ns, state[1] if state is not None else 0)
        return clock_ns + self.clock_offset_ns

    def submit(self, job, key=('service', None)):
        """
        Queue ``job`` for a worker thread; None (and a QUEUE_FULL report) when full.

        A newer job with the same key cancels the stale one: ``~/plan`` calls and replans share
        one key, plan_request messages are keyed by their request_id, so two clients with
        their own request ids plan concurrently and independently.
        """
        if job.kind == 'plan':
            self._supersede_replans()
        job.scene_version = self.scene_version
        job.obstacle_version = self.obstacle_version
        if not self.queue.submit(job, key):
            self._queue_full_report(job.request.get('request_id'))
            return None
        return job

    def _queue_full_report(self, request_id):
        report = PlanResult(Status.QUEUE_FULL, f'{self.queue.max_pending} requests are already '
                            'waiting (max_queued_requests); send it again later or cancel one',
                            request_id=request_id).report()
        self._publish_report(report)
        return report

    def _resolve_start(self, job):
        """
        Start state of a new plan: the measured one (``start: current``) or the request's.

        Returns a PlanResult (ROBOT_STATE_STALE) when ``current`` has no fresh state.
        """
        options = job.request['options']
        mode = options.get('start', self.param('start'))
        if mode != 'current':
            job.start_info = {'mode': mode, 'transfer': False}
            return None
        state = self.joint_state
        max_age = float(self.param('max_state_age'))
        rid = job.request.get('request_id')
        if state is None:
            return PlanResult(Status.ROBOT_STATE_STALE, 'start: current needs the robot state, '
                              'and no joint_states message has arrived; start the robot '
                              "driver, or send options.start = 'first_waypoint'", request_id=rid)
        # Age by the stamp (MoveIt's current-state monitor) or, for a robot whose clock
        # drifts from ours, since it was heard: the smaller.
        clock_ns = self.get_clock().now().nanoseconds
        age = min(clock_ns - state[1], clock_ns - state[2]) * 1e-9
        if age > max_age:
            return PlanResult(Status.ROBOT_STATE_STALE, f'the last joint_states is {age:.3f} s '
                              f'old (max_state_age {max_age:g} s); is the robot driver running? '
                              "Or send options.start = 'first_waypoint'", request_id=rid)
        job.request, job.start_state, job.start_info = start_from(
            self.robot, job.request, state[0], float(self.param('start_tolerance')))
        job.start_info['state_age_s'] = age
        return None

    def _run(self, job):
        started_ns = self.now_ns()
        try:
            cancelled = job.cancel.is_set()
            result = self._resolve_start(job) if job.kind == 'plan' and not cancelled else None
            if cancelled:
                result = PlanResult(Status.CANCELED, 'plan cancelled before it started (a '
                                    '~/cancel call or a newer request)',
                                    request_id=job.request.get('request_id'))
            if result is None:
                deadline = job.deadline_ns

                def should_stop():
                    return job.cancel.is_set() or (deadline is not None
                                                   and self.now_ns() > deadline)
                result = plan(job.request, self.robot, should_stop=should_stop,
                              start_state=job.start_state)
                if result.ok and not job.cancel.is_set():   # a failure bounds no route
                    self.planning_time.add((self.now_ns() - started_ns) * 1e-9, job.kind)
        except Exception as exc:   # never let the worker die silently
            result = PlanResult(Status.PLANNING_FAILED, f'internal error: {exc!r}',
                                request_id=job.request.get('request_id'))
        if job.queued_at is not None and job.started_at is not None:
            result.timing['queued_s'] = job.started_at - job.queued_at
        job.result = result
        try:
            self._publish_result(job, result, started_ns)
        except Exception as exc:   # a report still goes out
            self._publish_report(PlanResult(Status.PLANNING_FAILED, f'publishing failed: '
                                            f'{exc!r}', request_id=result.request_id).report())
        finally:
            job.answered.set()
            job.done.set()
            self.queue.finished(job)

    def destroy_node(self):
        self.queue.close()
        for job in self.queue.active():
            job.cancel.set()
        return super().destroy_node()

    def _publish_report(self, report):
        self.report_pub.publish(String(data=json.dumps(report)))


def _summary(report):
    keys = ('request_id', 'status', 'error_code', 'message', 'timing', 'objective',
            'min_clearance_m')
    out = {k: report[k] for k in keys if k in report}
    if 'trajectory' in report:
        out['motion_time_s'] = report['trajectory'].get('motion_time_s')
    return out


def _request_id_of(text):
    try:
        value = json.loads(text)
        rid = value.get('request_id') if isinstance(value, dict) else None
        return rid if isinstance(rid, str) else None
    except Exception:
        return None


def main(args=None):
    run_node(PlannerNode, args, num_threads=4)


if __name__ == '__main__':
    main()
