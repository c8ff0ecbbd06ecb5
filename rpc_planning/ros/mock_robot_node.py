"""
``mock_robot_node``: a simulated pneumatic RPC (node ``rpc_mock_robot``).

Executes ``joint_trajectory`` with the computed-torque controller on the core simulator and
publishes ``joint_states``, ``~/tracking_error`` (when a trajectory ends) and ``~/markers``.
The simulation runs on its own thread, paced to ``time_scale`` times real time.

A trajectory is checked like joint_trajectory_controller does (``jtc_validation``); a refused
one is logged and its reason published as JSON on ``~/trajectory_rejected``, and the robot
holds its position. If the simulation thread fails, the node logs it, publishes a JSON fault on
``~/fault`` (latched) and exits with status 1, so a supervisor sees it.
"""
import collections
import json
import threading
import time
import traceback
from typing import Any

import numpy as np
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import Marker, MarkerArray

from rpc_planning.core.sim import simulator as sim
from rpc_planning.core.planning.obstacles import LINK_GEOMETRY
from rpc_planning.core.model.robot import RpcRobot
from rpc_planning.core.model.rotations import matrix_to_quaternion
from rpc_planning.ros.conversions import BASE_FRAME, ns_to_time
from rpc_planning.ros.jtc_validation import MAX_POINTS, JtcLimits, TrajectoryRejected, \
    check_start, validate_trajectory
from rpc_planning.ros.node_main import run_node
from rpc_planning.ros.planner_node import LATCHED, TRAJECTORIES

HOME = [0.0, 0.25, 0.0172, -1.5707963267948966, 0.0]
__all__ = ['MockRobotNode', 'TrajectoryRejected', 'validate_trajectory', 'main']


class MockRobotNode(Node):
    """The ``rpc_mock_robot`` node."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('rpc_mock_robot', **kwargs)
        rate = FloatingPointRange(from_value=1.0, to_value=20000.0)
        self.declare_parameter('control_rate', 1000.0, ParameterDescriptor(
            description='controller and plant rate [Hz]', floating_point_range=[rate]))
        self.declare_parameter('publish_rate', 100.0, ParameterDescriptor(
            description='joint_states rate [Hz] (sim time)', floating_point_range=[rate]))
        self.declare_parameter('markers_rate', 20.0, ParameterDescriptor(
            description='~/markers rate [Hz] (sim time); 0: none (each costs about 2 ms)',
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=1000.0)]))
        self.declare_parameter('friction', True, ParameterDescriptor(
            description='LuGre friction in the plant (and its compensation)'))
        self.declare_parameter('pressure_dynamics', False, ParameterDescriptor(
            description='chamber pressure dynamics (valve flows, energy balance)'))
        self.declare_parameter('initial_configuration', HOME, ParameterDescriptor(
            description='initial joint positions [theta1, d2, d3, theta4, theta5]'))
        self.declare_parameter('time_scale', 1.0, ParameterDescriptor(
            description='sim seconds per wall second (> 1: faster than real time); may be '
            'changed while running',
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=1000.0)]))
        self.declare_parameter('use_sim_clock', False, ParameterDescriptor(
            description='publish /clock with the simulation time'))
        self.declare_parameter('start_tolerance', [0.01] * 5, ParameterDescriptor(
            description='per joint [rad or m]: a first point at time_from_start 0 farther '
            'than this from the current reference is refused (MoveIt: 0.01)'))
        self.declare_parameter('limit_margin', 0.05, ParameterDescriptor(
            description='fraction above the velocity and acceleration limits still accepted',
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=1.0)]))
        self.declare_parameter('max_points', MAX_POINTS, ParameterDescriptor(
            description='longest trajectory accepted [points]'))
        self.declare_parameter('effort_feed_forward', True, ParameterDescriptor(
            description="the control law uses the trajectory's effort (planned torques) when "
            'present; false: the model terms (docs/simulator.md)'))
        self.robot = RpcRobot.from_config()
        self.jtc_limits = JtcLimits.of_robot(
            self.robot, margin=float(self.get_parameter('limit_margin').value),
            max_points=int(self.get_parameter('max_points').value))
        self.start_tolerance = np.asarray(self.get_parameter('start_tolerance').value,
                                          dtype=float)
        if self.start_tolerance.shape != (5,) or not np.all(self.start_tolerance >= 0):
            raise ValueError('start_tolerance needs 5 non-negative numbers')
        friction = self.get_parameter('friction').value
        self.sim = sim.Simulator(self.robot, sim.SimConfig(
            friction=friction, pressure_dynamics=self.get_parameter('pressure_dynamics').value))
        self.controller = sim.Controller(
            self.robot, friction_compensation=friction,
            use_effort=bool(self.get_parameter('effort_feed_forward').value))
        q0 = np.asarray(self.get_parameter('initial_configuration').value, dtype=float)
        self.state = self.sim.initial_state(q0)
        self.hold = q0.copy()
        self.active = None      # dict: start_s, ref, log
        self.upcoming: list = []   # trajectories still to start, by start time (``pending``)
        self.lock = threading.Lock()
        self.epoch_ns = self.get_clock().now().nanoseconds   # sim time 0
        self.states_pub = self.create_publisher(JointState, 'joint_states', 10)
        self.error_pub = self.create_publisher(String, '~/tracking_error', TRAJECTORIES)
        self.markers_pub = self.create_publisher(MarkerArray, '~/markers', 10)
        self.rejected_pub = self.create_publisher(String, '~/trajectory_rejected', 10)
        self.fault_pub = self.create_publisher(String, '~/fault', LATCHED)
        self.fault = None
        self.exit_code = 0
        self.clock_pub = self.create_publisher(Clock, '/clock', 10) \
            if self.get_parameter('use_sim_clock').value else None
        # Trajectories are taken by the simulation thread at its next step: a callback that
        # waited for ``lock`` starved under load (behind real time, the simulation thread
        # takes it again at once; a stop then arrived 0.48 s late).
        self.inbox: collections.deque = collections.deque()
        self.create_subscription(JointTrajectory, 'joint_trajectory', self._enqueue,
                                 TRAJECTORIES)
        self.rejections: list = []
        self.time_scale = float(self.get_parameter('time_scale').value)
        self.add_on_set_parameters_callback(self._on_parameters)
        self.running = True
        self.thread = threading.Thread(target=self._loop, daemon=True)
        self.thread.start()

    def _on_parameters(self, params):
        for param in params:
            if param.name == 'time_scale':   # taken by the simulation thread at its next step
                self.time_scale = float(param.value)
            elif param.name == 'effort_feed_forward':
                self.controller.use_effort = bool(param.value)
        return SetParametersResult(successful=True)

    def sim_now_ns(self):
        return self.epoch_ns + int(self.state.t * 1e9)

    # ------------------------------------------------------------------ input
    def _enqueue(self, msg):
        self.inbox.append(msg)

    def _on_trajectory(self, msg):
        """Validate and queue a trajectory now (the simulation thread does it for the topic)."""
        with self.lock:
            self._take(msg)

    def _take(self, msg):
        """Validate and queue a trajectory; the caller holds ``lock``."""
        now_ns = self.sim_now_ns()
        try:
            start, t, q, qd, qdd, effort = validate_trajectory(
                msg, self.robot.joint_names, now_ns, self.jtc_limits)
            start_s = self.state.t if start is None else (start - self.epoch_ns) * 1e-9
            # The start is checked against the reference the robot will have when the
            # trajectory begins (now, or the active trajectory at a future stamp).
            q_now, qd_now, qdd_now, _ = self.reference_at(start_s)
            try:
                check_start(t[0], q[0], q_now, self.start_tolerance, self.jtc_limits,
                            self.robot.joint_names)
            except TrajectoryRejected as exc:
                # At rest, a first point at the measured position is no jump either: it is
                # where the robot is (the planner's start: current, MoveIt's
                # allowed_start_tolerance against the measured state; JTC starts from the
                # measured state). After a motion the robot rests up to 0.033 rad from its
                # reference (theta4 after case 2), and every next plan was refused (red team).
                if exc.code != 'start_jump' or not self._holding_at(start_s) or np.any(
                        np.abs(q[0] - self.state.q) > self.start_tolerance):
                    raise
                q_now = self.state.q.copy()
        except TrajectoryRejected as exc:
            self._reject(exc, now_ns)
            return
        if t[0] > 0:
            # Like joint_trajectory_controller: start from where the reference is now.
            t = np.r_[0.0, t]
            q, qd, qdd = np.vstack((q_now, q)), np.vstack((qd_now, qd)), \
                np.vstack((qdd_now, qdd))
            effort = None if effort is None else np.vstack((effort[:1], effort))
        if len(t) == 1:
            # A single point at t = 0 within start_tolerance: hold it (JTC does the same).
            t, q = np.array([0.0, 1e-3]), np.vstack((q, q))
            qd = qdd = np.zeros_like(q)
            effort = None if effort is None else np.vstack((effort, effort))
        ref = sim.Reference(t, q, qd, qdd, effort)
        self._replace_from({'start_s': start_s, 'ref': ref, 'stamp': start})

    @property
    def pending(self):
        """The next trajectory to start (dict: start_s, ref, stamp), or None."""
        return self.upcoming[0] if self.upcoming else None

    @pending.setter
    def pending(self, entry):
        self.upcoming = [] if entry is None else [entry]

    def _replace_from(self, entry):
        """
        Queue a trajectory: it replaces what was to run from its start time on.

        joint_trajectory_controller's trajectory replacement: the part of the current
        trajectory before the new one's start time is kept. A stop stamped 0.1 s ahead and a
        plan from its rest state that arrives before the stop began both run, in turn.
        """
        self.upcoming = [e for e in self.upcoming if e['start_s'] < entry['start_s']] + [entry]

    def _reject(self, exc, now_ns):
        self.rejections.append(str(exc))
        self.get_logger().warning(f'trajectory rejected: {exc}')
        self.rejected_pub.publish(String(data=json.dumps({
            'reason': str(exc), 'code': getattr(exc, 'code', 'invalid'), 'stamp_ns': int(now_ns),
            'holding': np.asarray(self.reference_now()[0]).tolist()})))

    def _holding_at(self, start_s):
        """Return True when no trajectory runs at sim time ``start_s`` (the robot holds)."""
        return self.active is None and not any(e['start_s'] <= start_s for e in self.upcoming)

    def reference_at(self, start_s):
        """Return the reference (q, qd, qdd, effort) to follow at sim time ``start_s``."""
        active = self.active
        for entry in self.upcoming:   # by start time: the last one started by then
            if entry['start_s'] <= start_s:
                active = entry
        if active is not None and start_s >= active['start_s']:
            return active['ref'].at(start_s - active['start_s'])
        return self.reference_now()

    def reference_now(self):
        """
        Return the reference (q, qd, qdd, effort) at the current sim time.

        It is the active trajectory's, or the hold.
        """
        if self.active is not None:
            return self.active['ref'].at(self.state.t - self.active['start_s'])
        zero = np.zeros(5)
        return self.hold, zero, zero, None

    # ------------------------------------------------------------------ loop
    def _loop(self):
        dt = 1.0 / float(self.get_parameter('control_rate').value)
        publish_every = max(1, int(round(float(self.get_parameter('control_rate').value)
                                         / float(self.get_parameter('publish_rate').value))))
        markers_rate = float(self.get_parameter('markers_rate').value)
        markers_every = max(1, int(round(float(self.get_parameter('control_rate').value)
                                         / markers_rate))) if markers_rate > 0 else 0
        scale, sim0, wall0 = self.time_scale, self.state.t, time.monotonic()
        k = 0
        try:
            while self.running:
                with self.lock:
                    while self.inbox:
                        self._take(self.inbox.popleft())
                    self._control_step(dt)
                    if not (np.all(np.isfinite(self.state.q)) and
                            np.all(np.isfinite(self.state.qd))):
                        raise FloatingPointError(f'the simulated state is not finite at '
                                                 f't = {self.state.t:.3f} s')
                    k += 1
                    if k % publish_every == 0:
                        self._publish_state()
                    if markers_every and k % markers_every == 0:
                        self._publish_markers()
                if self.time_scale != scale:   # re-anchored: sim time stays continuous
                    scale, sim0, wall0 = self.time_scale, self.state.t, time.monotonic()
                ahead = (self.state.t - sim0) / scale - (time.monotonic() - wall0)
                if ahead > 0.002:
                    time.sleep(ahead)
                elif ahead < -0.05:
                    wall0 += -0.05 - ahead   # fell behind (load): don't race to catch up later
        except Exception as exc:   # never die silently: log, publish the fault, exit non-zero
            self._on_fault(exc)

    def _on_fault(self, exc):
        self.running = False
        self.fault = {'error': f'{type(exc).__name__}: {exc}', 'sim_time_s': float(self.state.t),
                      'traceback': traceback.format_exc(limit=8)}
        self.get_logger().error(f'simulation thread failed: {self.fault["error"]}\n'
                                f'{self.fault["traceback"]}')
        try:
            self.fault_pub.publish(String(data=json.dumps(self.fault)))
            from rclpy.duration import Duration
            self.fault_pub.wait_for_all_acked(Duration(seconds=2.0))
        finally:
            self.exit_code = 1

    def _control_step(self, dt):
        while self.upcoming and self.state.t >= self.upcoming[0]['start_s'] - 1e-12:
            if self.active is not None:
                self._finish_trajectory(preempted=True)
            self.active = self.upcoming.pop(0)
            self.active['log'] = {'t': [], 'q': [], 'q_ref': []}
        q_ref, qd_ref, qdd_ref, effort = self.reference_now()
        q_meas = self.sim.measure(self.state)
        cmd = self.controller.command(q_meas, self.state.qd, q_ref, qd_ref, qdd_ref, effort)
        if self.active is not None:
            log = self.active['log']
            log['t'].append(self.state.t - self.active['start_s'])
            log['q'].append(self.state.q.copy())
            log['q_ref'].append(np.asarray(q_ref).copy())
            if self.state.t - self.active['start_s'] > self.active['ref'].t[-1]:
                self.hold = self.active['ref'].q[-1].copy()
                self._finish_trajectory(preempted=False)
                self.active = None
        self.state = self.sim.step(self.state, cmd, dt)

    def _finish_trajectory(self, preempted):
        log = self.active['log']
        if not log['t']:
            return
        errors = sim.tracking_errors({'t': np.array(log['t']), 'q': np.array(log['q']),
                                          'q_ref': np.array(log['q_ref'])})
        self.hold = np.asarray(log['q_ref'][-1])
        report = {'joint_names': list(self.robot.joint_names), 'preempted': preempted,
                      'samples': len(log['t']), 'duration_s': float(log['t'][-1]),
                      'start_stamp_ns': self.active.get('stamp'),
                      'max_abs_error': errors['max'], 'mean_abs_error': errors['mean'],
                      'time_of_max_s': errors['time_of_max']}
        self.error_pub.publish(String(data=json.dumps(report)))

    def _publish_state(self):
        stamp = ns_to_time(self.sim_now_ns())
        msg = JointState()
        msg.header.stamp = stamp
        msg.header.frame_id = BASE_FRAME
        msg.name = list(self.robot.joint_names)
        msg.position = self.state.q.tolist()
        msg.velocity = self.state.qd.tolist()
        force = self.state.force if self.state.force is not None else np.zeros(5)
        msg.effort = (force / self.robot.transmission).tolist()
        self.states_pub.publish(msg)
        if self.clock_pub is not None:
            self.clock_pub.publish(Clock(clock=stamp))

    def _publish_markers(self):
        rots, poss = self.robot.joint_frames(self.state.q)
        out = MarkerArray()
        for i, geom in enumerate(LINK_GEOMETRY):
            if geom is None:
                continue
            kind, dims, offset = geom
            m = Marker(ns='rpc_links', id=i, action=Marker.ADD)
            m.header.frame_id = BASE_FRAME
            m.header.stamp = ns_to_time(self.sim_now_ns())
            centre = poss[i] + rots[i] @ np.asarray(offset)
            m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in centre)
            quat = matrix_to_quaternion(rots[i])
            (m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
             m.pose.orientation.w) = quat
            if kind == 'box':
                m.type = Marker.CUBE
                m.scale.x, m.scale.y, m.scale.z = dims
            elif kind == 'sphere':
                m.type = Marker.SPHERE
                m.scale.x = m.scale.y = m.scale.z = 2 * dims[0]
            else:
                m.type = Marker.CYLINDER
                m.scale.x = m.scale.y = 2 * dims[0]
                m.scale.z = dims[1]
            m.color.r, m.color.g, m.color.b, m.color.a = 0.6, 0.6, 0.7, 1.0
            out.markers.append(m)
        self.markers_pub.publish(out)

    def destroy_node(self):
        self.running = False
        if self.thread.is_alive():
            self.thread.join(timeout=2.0)
        return super().destroy_node()


def main(args=None):
    run_node(MockRobotNode, args, num_threads=2)


if __name__ == '__main__':
    main()
