"""The mock pneumatic robot node: validation, preemption and the closed loop."""
import json

import numpy as np
import pytest
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from rpc_planning.ros.testing import Harness, latched_once, load_scenario, wait_for
from rpc_planning.core.planning.pipeline import plan
from rpc_planning.core.thesis_tables import thesis_tables
from rpc_planning.core.model.rotations import matrix_to_quaternion, quaternion_to_matrix
from rpc_planning.ros.conversions import TrajectoryRejected, joint_trajectory_to_samples, \
    ns_to_time, seconds_to_duration, trajectory_message
from rpc_planning.ros.mock_robot_node import MockRobotNode
from rpc_planning.ros.planner_node import LATCHED, PlannerNode
from rpc_planning.ros.jtc_validation import validate_trajectory

pytestmark = pytest.mark.ros
NAMES = ['rpc_joint1', 'rpc_joint2', 'rpc_joint3', 'rpc_joint4', 'rpc_joint5']


def traj(times, names=NAMES, n=5, stamp_ns=0, bad_value=None):
    msg = JointTrajectory()
    msg.joint_names = list(names)
    msg.header.stamp = ns_to_time(stamp_ns)
    for k, t in enumerate(times):
        p = JointTrajectoryPoint()
        p.positions = [0.0, 0.25, 0.0172, -1.57, 0.0][:n]
        if bad_value is not None and k == 1:
            p.positions[0] = bad_value
        p.time_from_start = seconds_to_duration(t)
        msg.points.append(p)
    return msg


@pytest.mark.parametrize('msg, words', [
    (traj([0.0, 0.1], names=NAMES[:4] + ['elbow']), 'joint names'),
    (traj([0.0, 0.1], names=NAMES[:4] + ['rpc_joint4']), 'joint names'),
    (traj([]), 'no points'),
    (traj([0.0, 0.1], n=4), 'positions'),
    (traj([0.0, 0.2, 0.2]), 'strictly increase'),
    (traj([0.0, 0.2, 0.1]), 'strictly increase'),
    (traj([0.0, 0.1], stamp_ns=10_000_000_000), 'in the past'),
    (traj([0.0, 0.1], bad_value=float('nan')), 'NaN'),
])
def test_every_validation_rule_rejects(msg, words):
    with pytest.raises(TrajectoryRejected, match=words):
        joint_trajectory_to_samples(msg, NAMES, now_ns=20_000_000_000)


def with_field(msg, field, k, j, value):
    for other in msg.points:
        if not len(getattr(other, field)):
            setattr(other, field, [0.0] * 5)
    point = msg.points[k]
    values = list(getattr(point, field))
    values[j] = value
    setattr(point, field, values)
    return msg


def raw_time(msg, k, sec, nanosec):
    msg.points[k].time_from_start.sec = sec
    msg.points[k].time_from_start.nanosec = nanosec
    return msg


# Issue 14, the mock robot: each of these was accepted (or killed the simulation thread).
@pytest.mark.parametrize('msg, code, words', [
    (with_field(traj([0.0, 1.0]), 'positions', 1, 1, 0.6), 'position_limit',
     'outside its limits'),
    (with_field(traj([0.0, 1.0]), 'positions', 1, 0, 1e6), 'position_limit', 'outside'),
    (with_field(traj([0.0, 1.0]), 'velocities', 1, 0, 1e6), 'velocity_limit', 'velocity of'),
    (with_field(traj([0.0, 1.0]), 'velocities', 1, 0, 1e300), 'velocity_limit', 'velocity'),
    (with_field(traj([0.0, 1.0]), 'accelerations', 1, 2, 1e12), 'acceleration_limit',
     'acceleration of rpc_joint3'),
    # 12 rad/s on joint 1 (limit 11.45, Table 6.4 + 5 % margin = 12.03): refused at 12.1.
    (with_field(traj([0.0, 0.1]), 'positions', 1, 0, 1.21), 'velocity_limit',
     'mean velocity to the next point'),
    (raw_time(traj([0.0, 1.0]), 0, -1, 0), 'negative_time', 'negative'),
    (raw_time(traj([0.0, 1.0]), 1, 0, 1_500_000_000), 'non_normalised_time', 'normalised'),
    (traj([]), 'empty', 'no points'),
    (traj(np.arange(100_000) * 1e-3), 'too_long', 'above the cap'),
])
def test_jtc_like_limits_rejected(msg, code, words, robot):
    from rpc_planning.ros.jtc_validation import JtcLimits
    with pytest.raises(TrajectoryRejected, match=words) as info:
        validate_trajectory(msg, NAMES, now_ns=0, limits=JtcLimits.of_robot(robot))
    assert info.value.code == code


def test_limit_margin_is_the_boundary(robot):
    from rpc_planning.ros.jtc_validation import JtcLimits
    limits = JtcLimits.of_robot(robot, margin=0.05)
    v_max = robot.limits.velocity_max[0]
    inside = with_field(traj([0.0, 1.0]), 'velocities', 1, 0, v_max * 1.049)
    validate_trajectory(inside, NAMES, now_ns=0, limits=limits)
    outside = with_field(traj([0.0, 1.0]), 'velocities', 1, 0, v_max * 1.051)
    with pytest.raises(TrajectoryRejected, match='velocity'):
        validate_trajectory(outside, NAMES, now_ns=0, limits=limits)


def test_start_jump_refused_later_first_point_interpolated(robot):
    from rpc_planning.ros.jtc_validation import JtcLimits, check_start
    limits, tol = JtcLimits.of_robot(robot), np.full(5, 0.01)
    now = np.array([0.0, 0.25, 0.0172, -1.57, 0.0])
    check_start(0.0, now + 0.009, now, tol, limits, NAMES)           # within 0.01
    with pytest.raises(TrajectoryRejected, match='start_tolerance') as info:
        check_start(0.0, now + np.array([1.5, 0, 0, 0, 0]), now, tol, limits, NAMES)
    assert info.value.code == 'start_jump'
    check_start(1.0, now + np.array([1.5, 0, 0, 0, 0]), now, tol, limits, NAMES)
    with pytest.raises(TrajectoryRejected, match='from the current state'):
        check_start(0.1, now + np.array([1.5, 0, 0, 0, 0]), now, tol, limits, NAMES)


def test_valid_trajectory_reordered_and_stamped():
    msg = traj([0.0, 0.1, 0.3], names=list(reversed(NAMES)))
    start, t, q, qd, qdd, effort = joint_trajectory_to_samples(msg, NAMES, now_ns=5)
    assert start is None and effort is None
    np.testing.assert_allclose(t, [0.0, 0.1, 0.3])
    np.testing.assert_allclose(q[0], [0.0, -1.57, 0.0172, 0.25, 0.0])   # reordered


def test_matrix_to_quaternion_matches_scipy_and_round_trips():
    from scipy.spatial.transform import Rotation
    rotations = Rotation.random(2000, random_state=3)
    # Half turns (w = 0) and near-identity: where a trace-only formula loses the signs.
    axes = np.random.default_rng(4).normal(size=(200, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    extra = Rotation.from_rotvec(np.vstack((np.pi * axes, 1e-9 * axes)))
    for rot in (rotations, extra):
        for matrix, reference in zip(rot.as_matrix(), rot.as_quat()):
            quat = np.array(matrix_to_quaternion(matrix))
            assert quat[3] >= 0.0
            assert min(np.abs(quat - reference).max(), np.abs(quat + reference).max()) < 1e-12
            np.testing.assert_allclose(quaternion_to_matrix(quat), matrix, atol=1e-12)


@pytest.fixture(scope='module')
def loop():
    h = Harness(lambda ctx: PlannerNode(context=ctx), lambda ctx: MockRobotNode(context=ctx))
    h.errors, h.rejected = [], []
    h.client.create_subscription(String, '/rpc_mock_robot/trajectory_rejected',
                                 lambda m: h.rejected.append(json.loads(m.data)), 50)
    h.client.create_subscription(String, '/rpc_mock_robot/tracking_error',
                                 latched_once(h.errors, lambda m: json.loads(m.data)), LATCHED)
    h.raw_pub = h.client.create_publisher(JointTrajectory, 'joint_trajectory', LATCHED)
    yield h
    h.close()


def test_node_logs_rejection_and_keeps_holding(loop):
    robot_node = loop.nodes[1]
    n = len(robot_node.rejections)
    # The first test of the module: its publisher is matched with the robot's (and the
    # client's) subscription first. Under load (the node-test loop beside a CPU-bound
    # process) the message published before the match never reached the robot in 30 s.
    assert wait_for(lambda: loop.raw_pub.get_subscription_count() >= 2, 60)
    loop.raw_pub.publish(traj([0.0, 0.2, 0.1]))
    # This message's refusal: a stale latched trajectory of an earlier module can be refused
    # meanwhile ("header stamp is 31.7 s in the past", once under the loop).
    assert wait_for(lambda: any('strictly increase' in r for r in robot_node.rejections[n:]),
                    60)
    assert robot_node.active is None


def test_closed_loop_t5(loop, robot):
    request = load_scenario('t5')
    request['request_id'] = 'closed-loop-t5'
    request['options']['start'] = 'first_waypoint'   # the robot is put there below
    robot_node = loop.nodes[1]
    # Start the robot at the first key point, then plan and execute.
    with robot_node.lock:
        t_now = robot_node.state.t   # keep the sim clock running
        robot_node.state = robot_node.sim.initial_state(np.asarray(
            request['waypoints']['joint'][0]))
        robot_node.state.t = t_now
        robot_node.hold = robot_node.state.q.copy()
    n = len(loop.errors)
    loop.request_pub.publish(String(data=json.dumps(request)))
    assert wait_for(lambda: len(loop.errors) > n, 90), 'no tracking_error report'
    report = loop.errors[-1]
    assert not report['preempted'] and report['samples'] > 1000
    # Table 6.17, T5 on the real robot.
    assert np.all(np.array(report['max_abs_error']) <= thesis_tables().tracking_t5_max), report


def test_preemption_without_jump(loop, robot):
    request = load_scenario('t5')
    first = plan(request, robot)
    # The replacement from the old one's state at t = 0.8 s, planned before either is sent.
    splice = 0.8
    state = first.spline.evaluate(np.array([[splice]]), 3)[:, 0, 0]
    second = plan(request, robot, start_state={'q': state[0], 'derivatives': state[1:]})
    assert second.ok, second.message
    robot_node = loop.nodes[1]
    with robot_node.lock:
        t_now = robot_node.state.t
        robot_node.state = robot_node.sim.initial_state(first.trajectory['positions'][0])
        robot_node.state.t = t_now
        robot_node.hold = robot_node.state.q.copy()
        now = robot_node.sim_now_ns()
    loop.raw_pub.publish(trajectory_message(robot, first.spline, 0.01))
    assert wait_for(lambda: robot_node.active is not None, 10)
    with robot_node.lock:
        start_s = robot_node.active['start_s']
    stamp = robot_node.epoch_ns + int((start_s + splice) * 1e9)
    assert stamp > now
    n = len(loop.errors)
    loop.raw_pub.publish(trajectory_message(robot, second.spline, 0.01,
                                            stamp=ns_to_time(stamp)))
    assert wait_for(lambda: len(loop.errors) > n, 30)
    preempted = loop.errors[n]
    assert preempted['preempted'] and preempted['duration_s'] == pytest.approx(splice, abs=2e-3)
    assert wait_for(lambda: robot_node.active is not None and
                    len(robot_node.active['log']['q_ref']) > 2, 10)
    with robot_node.lock:
        log = robot_node.active['log']
    # The new reference starts where the old one was at the switch: no jump.
    np.testing.assert_allclose(log['q_ref'][0], state[0], atol=1e-6)


def place_robot(robot_node, q):
    """Put the simulated robot at rest at ``q`` (the sim clock keeps running)."""
    with robot_node.lock:
        t_now = robot_node.state.t
        robot_node.state = robot_node.sim.initial_state(np.asarray(q, dtype=float))
        robot_node.state.t = t_now
        robot_node.hold = robot_node.state.q.copy()
        robot_node.active = robot_node.pending = None


def point_traj(q, t):
    msg = JointTrajectory()
    msg.joint_names = list(NAMES)
    p = JointTrajectoryPoint()
    p.positions = [float(v) for v in q]
    p.time_from_start = seconds_to_duration(t)
    msg.points.append(p)
    return msg


def test_start_jump_refused_with_json_reason_and_robot_holds(loop):
    """Issue 13 item 2: a first point 1.5 rad away at t = 0 used to be jumped to."""
    robot_node = loop.nodes[1]
    home = np.array([0.0, 0.25, 0.0172, -1.5707963267948966, 0.0])
    place_robot(robot_node, home)
    n = len(loop.rejected)
    loop.raw_pub.publish(point_traj(home + [1.5, 0, 0, 0, 0], 0.0))

    def this_refusal():     # not an earlier test's refusal still on its way
        return [r for r in loop.rejected[n:] if '+1.5 from' in r['reason']]
    assert wait_for(this_refusal, 30)
    reason = this_refusal()[-1]
    assert reason['code'] == 'start_jump' and 'rpc_joint1' in reason['reason']
    np.testing.assert_allclose(reason['holding'], home, atol=1e-12)
    with robot_node.lock:
        assert robot_node.active is None and robot_node.pending is None
        np.testing.assert_allclose(robot_node.reference_now()[0], home, atol=1e-12)


def test_a_first_point_at_the_measured_rest_position_is_taken(loop):
    """
    At rest the robot takes a first point at its measured position, not only at its reference.

    Red team: after case 2 the robot rests with theta4 0.0328 rad from its reference (the
    actuator's friction holds it there); the next plan starts at the measured state (the
    planner's start: current, MoveIt's allowed_start_tolerance) and was refused as a
    start_jump, 5 plans of 5. A point near neither is still refused.
    """
    robot_node = loop.nodes[1]
    home = np.array([0.0, 0.25, 0.0172, -1.5707963267948966, 0.0])
    place_robot(robot_node, home)
    rest_error = np.array([0.0, 0.0, 0.0, 0.0328, 0.0])
    try:
        with robot_node.lock:      # the simulation waits: measured and reference stay put
            robot_node.hold = robot_node.state.q + rest_error
            measured = robot_node.state.q.copy()
            n = len(robot_node.rejections)
            robot_node._take(point_traj(measured, 0.0))
            assert len(robot_node.rejections) == n, robot_node.rejections[n:]
            np.testing.assert_allclose(robot_node.upcoming[-1]['ref'].at(0.0)[0], measured,
                                       atol=1e-12)
            robot_node.upcoming = []
            robot_node._take(point_traj(measured - 0.5 * rest_error, 0.0))   # 16 mrad off both
            assert len(robot_node.rejections) == n + 1
            assert 'start_tolerance' in robot_node.rejections[-1]
            assert not robot_node.upcoming
    finally:
        place_robot(robot_node, home)


def test_single_point_trajectories_hold_or_move(loop, robot):
    """Issue 14: a single-point trajectory (t = 0 or 1 s) killed the simulation thread."""
    robot_node = loop.nodes[1]
    home = np.array([0.0, 0.25, 0.0172, -1.5707963267948966, 0.0])
    place_robot(robot_node, home)
    near = home + [0.005, 0.0, 0.0, 0.0, 0.0]
    n = len(loop.errors)
    loop.raw_pub.publish(point_traj(near, 0.0))      # within start_tolerance: hold it
    assert wait_for(lambda: len(loop.errors) > n, 30)
    with robot_node.lock:
        np.testing.assert_allclose(robot_node.hold, near, atol=1e-12)
    goal = home + [0.3, 0.02, 0.01, 0.1, 0.2]         # 1 s away: interpolated to it
    n = len(loop.errors)
    loop.raw_pub.publish(point_traj(goal, 1.0))
    assert wait_for(lambda: len(loop.errors) > n, 30)
    report = loop.errors[-1]
    assert not report['preempted'] and report['duration_s'] == pytest.approx(1.0, abs=2e-3)
    with robot_node.lock:
        np.testing.assert_allclose(robot_node.hold, goal, atol=1e-12)
    assert robot_node.thread.is_alive() and robot_node.fault is None


def test_bad_trajectories_refused_and_the_thread_lives_on(loop):
    """Issue 14: 100,000 points and velocities of 1e300 killed the simulation thread."""
    from sensor_msgs.msg import JointState
    robot_node = loop.nodes[1]
    home = np.array([0.0, 0.25, 0.0172, -1.5707963267948966, 0.0])
    place_robot(robot_node, home)
    huge = traj(np.arange(100_000) * 1e-3)
    fast = with_field(traj([0.0, 1.0]), 'velocities', 1, 0, 1e300)
    for msg, code in ((huge, 'too_long'), (fast, 'velocity_limit'),
                      (with_field(traj([0.0, 1.0]), 'positions', 1, 0, 1e6), 'position_limit'),
                      (raw_time(traj([0.0, 1.0]), 1, 0, 1_500_000_000), 'non_normalised_time')):
        n = len(loop.rejected)
        loop.raw_pub.publish(msg)
        # This message's refusal, by its code: under load an earlier test's refusal can
        # still be on its way (a count of refusals alone raced).
        # 120 s: 100,000 points take seconds to (de)serialise at full speed, and once took
        # more than 30 s in the node-test loop.
        assert wait_for(lambda: any(r['code'] == code for r in loop.rejected[n:]), 120), code
    states = []
    sub = loop.client.create_subscription(JointState, '/joint_states', states.append, 10)
    try:
        assert wait_for(lambda: len(states) > 5, 10), 'joint_states stopped'
    finally:
        loop.destroy(sub)
    assert robot_node.thread.is_alive() and robot_node.fault is None
    np.testing.assert_allclose(states[-1].position, home, atol=0.01)


FAULT_SCRIPT = r"""
import sys
from rpc_planning.core.sim import simulator
from rpc_planning.ros import mock_robot_node
nodes = []
original_init = mock_robot_node.MockRobotNode.__init__
def init(self, *args, **kwargs):
    original_init(self, *args, **kwargs)
    nodes.append(self)
mock_robot_node.MockRobotNode.__init__ = init
original = simulator.Simulator.step
def failing_step(self, state, cmd, dt):
    # The plant fails once the test's ~/fault subscription is matched (a condition: the
    # latched fault must reach it before the process exits).
    if nodes and nodes[0].fault_pub.get_subscription_count() > 0:
        raise RuntimeError('injected plant failure')
    return original(self, state, cmd, dt)
simulator.Simulator.step = failing_step
mock_robot_node.main()
"""


def test_simulation_failure_publishes_fault_and_exits_nonzero():
    """The simulation thread never dies silently: fault on ~/fault, exit status 1."""
    import os
    import subprocess
    import sys
    h = Harness(domain_offset=60)
    faults = []
    h.client.create_subscription(String, '/rpc_mock_robot/fault',
                                 lambda m: faults.append(json.loads(m.data)), LATCHED)
    env = dict(os.environ, ROS_DOMAIN_ID=str(h.context.get_domain_id()))
    proc = subprocess.Popen([sys.executable, '-c', FAULT_SCRIPT], env=env)
    try:
        assert proc.wait(timeout=60) == 1
        assert wait_for(lambda: faults, 10), 'no fault message'
    finally:
        if proc.poll() is None:
            proc.kill()
        h.close()
    assert 'injected plant failure' in faults[0]['error'] and faults[0]['sim_time_s'] >= 0
    assert 'failing_step' in faults[0]['traceback']


def test_seconds_to_duration_never_jumps_back():
    """Issue 14: 1.9999999999 s became 1 s (time_from_start dropped near the end)."""
    for seconds, expected in ((1.9999999999, (2, 0)), (0.9796, (0, 979600000)),
                              (2.5, (2, 500000000)), (0.0, (0, 0))):
        d = seconds_to_duration(seconds)
        assert (d.sec, d.nanosec) == expected, seconds
    times = np.cumsum(np.full(500, 0.0204))
    ns = [seconds_to_duration(t).sec * 10**9 + seconds_to_duration(t).nanosec for t in times]
    assert np.all(np.diff(ns) > 0)
