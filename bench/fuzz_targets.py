"""
The nodes under fuzz (bench/fuzz_entry_points.py) and one runner per entry point.

Each node is built once per process and driven through its own callbacks (the code DDS would
call, without the transport): ``_on_plan_request``, ``_on_obstacles`` + ``_on_waypoints`` +
``~/plan`` (``_on_plan``), and the mock robot's ``_on_trajectory`` while its simulation thread
runs. An exception that escapes a callback would end an executor's spin, so it is a crash.
"""
import copy
import json
import math
import os
import threading
import time

import numpy as np

from rpc_planning.core.planning.obstacles import obstacle_from_dict
from fuzz_cases import SCENES, load, mutate_markers, mutate_poses, mutate_trajectory, \
    mutated_request
from fuzz_oracle import check_published

#: Planning budget of the fuzzed planner [s] (its ``planning_time_budget``).
BUDGET_S = 2.0
#: A hang: no answer within the budget plus this [s] (issue 14).
HANG_MARGIN_S = 1.0
#: How long past the hang limit a case is waited for before the run goes on [s].
GIVE_UP_S = 30.0


def fuzz_domain():
    """
    Return the DDS domain of the nodes under fuzz: not the caller's ``ROS_DOMAIN_ID``.

    The harness needs no transport, and on the tests' domain the fuzzed mock robot's
    joint_states (at 1000 times real time) and the fuzzed planner's latched trajectories
    reached the node tests running beside it.
    """
    return (int(os.environ.get('ROS_DOMAIN_ID', '0')) + 23) % 101 + 1


def _init_without_discovery(context):
    """
    Initialise ``context`` in :func:`fuzz_domain` with automatic discovery OFF.

    The nodes under fuzz are driven through their callbacks and need no transport. With
    discovery on, the fuzz nodes of a test run beside a long run (in the same domain) reached
    it: its planner spent 1.3 s of CPU past a deadline receiving another fuzz process' mock
    robot's joint_states at 1000 times real time (``plan_request`` #934, answered after 26 s).
    rcl reads the variable when a context is initialised.
    """
    import rclpy
    old = os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'OFF'
    try:
        rclpy.init(context=context, domain_id=fuzz_domain())
    finally:
        if old is None:
            os.environ.pop('ROS_AUTOMATIC_DISCOVERY_RANGE')
        else:
            os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = old


class CallbackCrash(Exception):
    """An exception escaped a node callback (under an executor: the node stops spinning)."""


def _callback(function, *args):
    try:
        return function(*args)
    except Exception as exc:
        raise CallbackCrash(f'{function.__name__}: {type(exc).__name__}: {exc}') from exc


class PlannerUnderTest:
    """A PlannerNode in its own rclpy context, its callbacks called directly."""

    def __init__(self, budget_s=BUDGET_S):
        import rclpy
        from rclpy.parameter import Parameter
        from rpc_planning.ros.planner_node import PlannerNode
        self.context = rclpy.Context()
        _init_without_discovery(self.context)
        # The constructor warms every kernel up (a deployed node does so before "ready").
        self.node = PlannerNode(context=self.context, parameter_overrides=[
            Parameter('planning_time_budget', value=float(budget_s)),
            Parameter('replan_on_change', value=False), Parameter('iterations', value=30),
            Parameter('start', value='first_waypoint')])
        self.budget_s = budget_s
        self.reports, self.trajectories = [], []
        self.heard = threading.Condition()
        self.node._publish_report = self._report
        self.node.traj_pub.publish = self._trajectory

    def reset(self):
        """
        Forget what the last case heard.

        Kept, 4,000 cases' messages made the garbage collector's full passes take seconds
        under load: the two "hangs" of the first long run.
        """
        with self.heard:
            self.reports.clear()
            self.trajectories.clear()

    def _trajectory(self, msg):
        with self.heard:
            self.trajectories.append(msg)

    def _report(self, report):
        json.dumps(report)     # a report must be JSON (it goes out as a String)
        with self.heard:
            self.reports.append(report)
            self.heard.notify_all()

    def close(self):
        import rclpy
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def _check_new_trajectories(h, n_traj, obstacles, k, stats, detail):
    for msg in h.trajectories[n_traj:]:
        stats.checked += 1
        problems = check_published(msg, h.node.robot, obstacles)
        if problems:
            stats.finding('invalid published trajectory: ' + '; '.join(problems), k, detail)


def _timing(report):
    timing = report.get('timing') or {}
    return {k: round(v, 3) for k, v in timing.items() if isinstance(v, float)}


def _request_budget(request, default):
    options = request.get('options') if isinstance(request, dict) else None
    value = options.get('time_budget_s') if isinstance(options, dict) else None
    if isinstance(value, (int, float)) and not isinstance(value, bool) and \
            math.isfinite(value) and 0 < value <= 3600:
        return float(value)
    return default


def _wait_past_deadline(wait, started, budget):
    """
    Wait for an answer (``wait(timeout) -> bool``) up to the hang limit and ``GIVE_UP_S``.

    Returns the CPU time [s] this process spent between the deadline (``started`` + the
    budget) and the answer: 0 when it came in time. On the shared 2-core machine a niced
    process can get a few per cent of a core, and the wall time past the deadline then
    measures the scheduler as much as the planner; the CPU time past it is the planner's own
    overshoot (the longest stretch between two polls of the deadline, plus the report).
    """
    if wait(max(0.0, started + budget - time.monotonic())):
        return 0.0
    cpu = time.process_time()
    wait(max(0.0, started + budget + HANG_MARGIN_S + GIVE_UP_S - time.monotonic()))
    return time.process_time() - cpu


def _classify_late(stats, k, elapsed, budget, cpu_past, detail):
    """
    Classify an answer that came more than ``HANG_MARGIN_S`` after the deadline.

    Counted as a finding when the process also spent more than ``HANG_MARGIN_S`` of CPU time
    past the deadline (the planner itself overran); otherwise it was starved of the CPU, which
    is counted (``late_starved``) and reported beside the findings, with the CPU time.
    """
    stats.cpu_past_deadline = max(stats.cpu_past_deadline, cpu_past)
    if elapsed <= budget + HANG_MARGIN_S:
        return
    text = (f'{elapsed:.2f} s > budget {budget:g} s + {HANG_MARGIN_S:g} s, '
            f'{cpu_past * 1e3:.0f} ms CPU past the deadline')
    if cpu_past > HANG_MARGIN_S:
        stats.finding(f'hang: {text}', k, detail)
    else:
        stats.late_starved += 1
        print(f'  [{stats.entry} #{k}] late, starved: {text} :: {detail[:200]}', flush=True)


def run_plan_request(h, rng, k, stats):
    from std_msgs.msg import String
    request = mutated_request(rng, k)
    truncated = rng.random() < 0.05
    text = json.dumps(request)[:-rng.randint(1, 20)] if truncated else json.dumps(request)
    rid = request.get('request_id') if isinstance(request, dict) and not truncated else None
    budget = _request_budget(request, h.budget_s)
    h.reset()
    n_reports, n_traj = 0, 0

    def answer():
        mine = [r for r in h.reports[n_reports:] if not rid or r.get('request_id') == rid]
        return mine[-1] if mine else None
    started = time.monotonic()
    _callback(h.node._on_plan_request, String(data=text))
    with h.heard:
        cpu_past = _wait_past_deadline(lambda t: h.heard.wait_for(lambda: answer() is not None,
                                                                  t), started, budget)
    elapsed = time.monotonic() - started
    report = answer()
    if report is None:
        stats.finding('hang: no report', k, text[:300])
        return
    detail = (f"{report['status']} {report['message'][:150]} {_timing(report)} "
              f'load {os.getloadavg()[0]:.1f} request {text[:300]}')
    stats.count(report['status'], elapsed, elapsed - budget, k, detail)
    _classify_late(stats, k, elapsed, budget, cpu_past, detail)
    obstacles = []
    if h.trajectories[n_traj:]:
        obstacles = [obstacle_from_dict(o, i) for i, o in
                     enumerate(request.get('obstacles') or [])]   # optional in a request
    _check_new_trajectories(h, n_traj, obstacles, k, stats,
                            json.dumps(request.get('options'))[:300])


def _plan_service(h, k, stats, obstacles, detail):
    """Call ``~/plan`` on a thread (it blocks until the plan is done) and check its answer."""
    from std_srvs.srv import Trigger
    n_traj = len(h.trajectories)
    done = threading.Event()
    box = {}

    def call():
        try:
            box['response'] = h.node._on_plan(Trigger.Request(), Trigger.Response())
        except Exception as exc:
            box['crash'] = f'_on_plan: {type(exc).__name__}: {exc}'
        done.set()
    started = time.monotonic()
    threading.Thread(target=call, daemon=True).start()
    cpu_past = _wait_past_deadline(done.wait, started, h.budget_s)
    if not done.is_set():
        stats.finding('hang: no ~/plan answer', k, detail)
        return None
    elapsed = time.monotonic() - started
    if 'crash' in box:
        raise CallbackCrash(box['crash'])
    summary = json.loads(box['response'].message)
    detail = (f"{summary['status']} {summary['message'][:150]} {_timing(summary)} "
              f'load {os.getloadavg()[0]:.1f} {detail}')
    stats.count(summary['status'], elapsed, elapsed - h.budget_s, k, detail)
    _classify_late(stats, k, elapsed, h.budget_s, cpu_past, detail)
    _check_new_trajectories(h, n_traj, obstacles, k, stats, detail)
    return summary


def run_obstacles(h, rng, k, stats):
    from visualization_msgs.msg import Marker, MarkerArray
    from rpc_planning.ros.conversions import obstacles_to_markers, points_to_pose_array
    h.reset()
    scene = load(rng.choice(SCENES))
    _callback(h.node._on_obstacles, MarkerArray(markers=[Marker(action=Marker.DELETEALL)]))
    _callback(h.node._on_waypoints, points_to_pose_array(scene['waypoints']['cartesian']))
    msg = obstacles_to_markers(scene['obstacles'])
    mutate_markers(rng, msg)
    _callback(h.node._on_obstacles, msg)
    # What the planner holds is what it must clear; a marker it could not read refuses every
    # plan (checked below), so no obstacle of the message is missing from the check.
    held = [obstacle_from_dict(o, i) for i, o in enumerate(h.node.obstacles.values())]
    summary = _plan_service(h, k, stats, held, f'markers {msg.markers!r}'[:300])
    if summary is not None and summary['status'] == 'OK' and h.node.unreadable:
        stats.finding('planned while an obstacle is unreadable', k, str(h.node.unreadable))


def run_waypoints(h, rng, k, stats):
    from visualization_msgs.msg import Marker
    from rpc_planning.ros.conversions import obstacles_to_markers, points_to_pose_array
    h.reset()
    scene = load(rng.choice(SCENES))
    markers = obstacles_to_markers(scene['obstacles'])
    markers.markers.insert(0, Marker(action=Marker.DELETEALL))
    _callback(h.node._on_obstacles, markers)
    msg = points_to_pose_array(scene['waypoints']['cartesian'])
    mutate_poses(rng, msg)
    n_reports = len(h.reports)
    _callback(h.node._on_waypoints, msg)
    if len(h.reports) > n_reports:      # refused, with a report: nothing to plan
        stats.count(h.reports[-1]['status'] + ' (waypoints)', 0.0, None)
        return
    obstacles = [obstacle_from_dict(o, i) for i, o in enumerate(scene['obstacles'])]
    _plan_service(h, k, stats, obstacles, f'poses {msg.poses!r}'[:300])


class RobotUnderTest:
    """A MockRobotNode (1000 times real time) and three planned trajectories to mutate."""

    def __init__(self):
        import rclpy
        from rclpy.parameter import Parameter
        from rpc_planning.core.planning.pipeline import plan
        from rpc_planning.ros.conversions import trajectory_message
        from rpc_planning.ros.mock_robot_node import MockRobotNode
        self.context = rclpy.Context()
        _init_without_discovery(self.context)
        self.node = MockRobotNode(context=self.context, parameter_overrides=[
            Parameter('time_scale', value=1000.0)])
        robot = self.node.robot
        self.base = []
        for name in ('t5', 'case1_sphere', 'case2_cube'):
            result = plan(dict(load(name), options={'start': 'first_waypoint'}), robot)
            assert result.ok, result.message
            self.base.append(trajectory_message(robot, result.spline, 0.01))

    def close(self):
        import rclpy
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


#: Sim time [s] an accepted trajectory is followed for before the next case.
FOLLOW_S = 0.03


def _check_reference(node, k, stats):
    with node.lock:
        pending = node.pending
    if pending is None:
        return None
    ref = pending['ref']
    lower, upper = node.robot.joint_limits
    lim = node.jtc_limits
    fast = lim.velocity * (1 + lim.margin) + 1e-9
    if np.any(ref.q < lower - 1e-6) or np.any(ref.q > upper + 1e-6):
        stats.finding('accepted a reference outside the joint limits', k, '')
    if np.any(np.abs(ref.qd) > fast):
        stats.finding('accepted a reference beyond the velocity limits', k, '')
    if len(ref.t) > 1 and np.any(np.abs(np.diff(ref.q, axis=0)) / np.diff(ref.t)[:, None]
                                 > fast):
        stats.finding('accepted a reference jumping beyond the velocity limits', k, '')
    return pending['start_s']


def run_joint_trajectory(r, rng, k, stats):
    node = r.node
    msg = copy.deepcopy(rng.choice(r.base))
    q0 = np.array(msg.points[0].positions)
    with node.lock:            # every case starts at rest at the trajectory's first point
        t_now = node.state.t
        node.state = node.sim.initial_state(q0)
        node.state.t = t_now
        node.hold = q0.copy()
        node.active = node.pending = None
        now_ns = node.sim_now_ns()
    mutate_trajectory(rng, msg, now_ns)
    node.rejections.clear()     # not kept from case to case (see PlannerUnderTest.reset)
    n_rejected = 0
    started = time.monotonic()
    _callback(node._on_trajectory, msg)
    accepted = len(node.rejections) == n_rejected
    stats.count('accepted' if accepted else 'refused', time.monotonic() - started, None)
    start_s = _check_reference(node, k, stats) if accepted else None
    # An accepted trajectory is followed from its start for FOLLOW_S of sim time (a start
    # far in the future: the robot holds meanwhile, not followed here).
    until = node.state.t + 2e-3 if start_s is None or start_s > node.state.t + 1.0 else \
        max(start_s, node.state.t) + FOLLOW_S
    end = time.monotonic() + GIVE_UP_S
    while node.state.t < until and time.monotonic() < end and node.thread.is_alive():
        time.sleep(1e-3)       # the simulation thread's progress; not a test
    if not node.thread.is_alive() or node.fault is not None:
        stats.finding(f'crash: simulation thread died: {node.fault}', k, '')
        raise CallbackCrash(f'simulation thread died: {node.fault}')
    if node.state.t < until:
        stats.finding('hang: simulation stalled', k, '')
    if not (np.all(np.isfinite(node.state.q)) and np.all(np.isfinite(node.state.qd))):
        stats.finding('state not finite', k, '')


TARGETS = {'plan_request': PlannerUnderTest, 'obstacles': PlannerUnderTest,
           'waypoints': PlannerUnderTest, 'joint_trajectory': RobotUnderTest}
RUNNERS = {'plan_request': run_plan_request, 'obstacles': run_obstacles,
           'waypoints': run_waypoints, 'joint_trajectory': run_joint_trajectory}
