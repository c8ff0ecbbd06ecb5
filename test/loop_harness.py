"""
The closed loop on sim time for the loop tests (#13): planner on ``/clock``, mock robot fast.

The mock robot runs at ``TIME_SCALE`` and publishes ``/clock``; the planner runs on it
(``use_sim_time``). Every time is sim time, read from the robot's own clock
(``sim_now_ns``), and every wait is on a condition, never a sleep.
"""
import json
import time

import numpy as np
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from ros_helpers import Harness, wait_for
from rpc_planning.core.planning.trajectory import interpolate
from rpc_planning.ros.conversions import duration_to_seconds, time_to_ns
from rpc_planning.ros.mock_robot_node import MockRobotNode
from rpc_planning.ros.planner_node import TRAJECTORIES, PlannerNode

TIME_SCALE = 1.5
T5_THESIS_MAX = [0.0478, 0.0146, 0.0214, 0.1101, 0.0524]     # Table 6.17, T5


def start_loop(time_scale=TIME_SCALE):
    """Return a Harness with the planner and the robot; it records errors, states, trajectories."""
    h = Harness(
        lambda ctx: PlannerNode(context=ctx, parameter_overrides=[
            Parameter('use_sim_time', value=True)]),
        lambda ctx: MockRobotNode(context=ctx, parameter_overrides=[
            Parameter('time_scale', value=time_scale), Parameter('use_sim_clock', value=True),
            Parameter('markers_rate', value=0.0)]))   # for RViz only; 2 ms each
    h.planner, h.robot_node = h.nodes
    h.errors, h.states, h.received = [], [], []
    h.client.create_subscription(String, '/rpc_mock_robot/tracking_error',
                                 lambda m: h.errors.append(json.loads(m.data)), TRAJECTORIES)
    h.client.create_subscription(JointState, 'joint_states', h.states.append, 100)
    h.trajectory_pub = h.client.create_publisher(JointTrajectory, 'joint_trajectory', TRAJECTORIES)
    # Every trajectory with the sim time at which it reached the client (and, in
    # ``received_wall``, the wall time: time.monotonic()).
    h.received_wall = []

    def on_trajectory(msg):
        h.received_wall.append(time.monotonic())
        h.received.append((h.robot_node.sim_now_ns(), msg))
    h.client.create_subscription(JointTrajectory, 'joint_trajectory', on_trajectory,
                                 TRAJECTORIES)
    return h


def module_loop(results, name, time_scale=TIME_SCALE):
    """Yield a started loop for a module's fixture; close it and print ``results`` after."""
    h = start_loop(time_scale)
    yield h
    h.close()
    for key, value in results.items():
        print(f'[{name}] {key}: {value}')


def wait_sim(h, sim_ns, timeout=60.0):
    """Wait (on the robot's sim clock) until sim time ``sim_ns``."""
    return wait_for(lambda: h.robot_node.sim_now_ns() >= sim_ns, timeout, step=0.0005)


def final_error(h, n, timeout=120.0):
    """Return the first tracking_error report after index n of a trajectory that ended."""
    assert wait_for(lambda: any(not e['preempted'] for e in h.errors[n:]), timeout), \
        (h.robot_node.rejections[-3:], h.errors[n:])
    return next(e for e in h.errors[n:] if not e['preempted'])


def place_robot(h, q):
    """Put the simulated robot at rest at q, and wait until the planner has heard it there."""
    node = h.robot_node
    with node.lock:
        t_now = node.state.t
        node.state = node.sim.initial_state(np.asarray(q, float))
        node.state.t = t_now
        node.hold = node.state.q.copy()
        node.active = node.pending = None
    assert wait_for(lambda: h.planner.joint_state is not None and np.abs(
        h.planner.joint_state[0] - np.asarray(q)).max() < 1e-3, 10)


def old_spline(report):
    """Rebuild a report's trajectory (waypoints, their times, degree) as a SplineBatch."""
    traj = report['trajectory']
    return interpolate(np.asarray(traj['waypoints']), np.diff(traj['waypoint_times'])[None],
                       traj['degree'])


def message_state(msg, t):
    """
    Position and velocity of a JointTrajectory at ``t`` s after its start: (q (5,), qd (5,)).

    Quintic Hermite between the two neighbouring points (positions, velocities and
    accelerations at both), held at the ends: what a controller interpolates.
    """
    times = np.array([duration_to_seconds(p.time_from_start) for p in msg.points])
    q, qd, qdd = (np.array([getattr(p, f) for p in msg.points])
                  for f in ('positions', 'velocities', 'accelerations'))
    if t <= times[0]:
        return q[0], qd[0]
    if t >= times[-1]:
        return q[-1], qd[-1]
    k = int(np.searchsorted(times, t)) - 1
    h = times[k + 1] - times[k]
    # Coefficients of p(s) = sum c_j s^j, s = (t - t_k) in [0, h], per joint.
    rows = np.array([[1, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0], [0, 0, 2, 0, 0, 0],
                     [1, h, h ** 2, h ** 3, h ** 4, h ** 5],
                     [0, 1, 2 * h, 3 * h ** 2, 4 * h ** 3, 5 * h ** 4],
                     [0, 0, 2, 6 * h, 12 * h ** 2, 20 * h ** 3]], float)
    values = np.stack((q[k], qd[k], qdd[k], q[k + 1], qd[k + 1], qdd[k + 1]))   # (6, 5)
    c = np.linalg.solve(rows, values)
    s = t - times[k]
    powers = s ** np.arange(6)
    dpowers = np.r_[0.0, np.arange(1, 6) * s ** np.arange(5)]
    return powers @ c, dpowers @ c


def splice_jumps(messages):
    """
    Jumps where each trajectory takes over from the one before: [(dq, dqd), ...].

    ``messages`` are JointTrajectory messages in the order they were sent; each one's first
    point is compared with the previous one's reference at its stamp (largest joint
    difference of positions [rad or m] and of velocities [rad/s or m/s]).
    """
    out = []
    for before, after in zip(messages, messages[1:]):
        t = (time_to_ns(after.header.stamp) - time_to_ns(before.header.stamp)) * 1e-9
        q, qd = message_state(before, t)
        first = after.points[0]
        out.append((float(np.abs(np.asarray(first.positions) - q).max()),
                    float(np.abs(np.asarray(first.velocities) - qd).max())))
    return out
