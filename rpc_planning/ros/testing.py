"""
Launch-free node harness for tests and benchmarks: nodes in-process on one executor.

The ROS-free helpers (key points, scenario loader, ``wait_for`` ...) are in
``rpc_planning/testing.py`` and re-exported here for the node tests.
"""
import json
import os
import threading
import time

import numpy as np
import rclpy
from geometry_msgs.msg import Pose, PoseArray
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import Marker, MarkerArray

from rpc_planning.ros.conversions import duration_to_seconds, obstacles_to_markers, \
    points_to_pose_array
from rpc_planning.ros.node_main import SpinThread
from rpc_planning.ros.planner_node import LATCHED, OBSTACLES
from rpc_planning.testing import load_scenario, planner_process, rss_kib, wait_for

__all__ = ['Harness', 'as_the_node_plans', 'call_until_answered', 'check_like_jtc',
           'fuzz_messages', 'latched_once',
           'load_scenario', 'obstacle_markers', 'planner_alone', 'planner_process', 'pose_array',
           'publish_scene', 'rss_kib', 'send', 'wait_for']

obstacle_markers = obstacles_to_markers
pose_array = points_to_pose_array


def latched_once(received, convert=None):
    """
    Return a callback appending each message of a latched topic to ``received`` once.

    Under load a participant's lease can lapse and the match come back: the publisher then
    delivers its last (latched) message again. A test counting messages would take that old
    one for a new one, so a message equal to the last one received is dropped.
    """
    last = []

    def on_message(msg):
        value = convert(msg) if convert is not None else msg
        if last and last[0] == value:
            return
        last[:] = [value]
        received.append(value)
    return on_message


def as_the_node_plans(node, request):
    """
    Return ``request`` with the options the planner ``node`` would plan it with.

    Its parameters, then the request's own options over them (as ``plan_request`` does):
    an offline ``plan()`` of the result is the node's plan (its safety_margin included).
    """
    return dict(request, options=dict(node.options(), **(request.get('options') or {})))


def planner_alone(context, **parameters):
    """Return a PlannerNode for tests without a robot: plans start at the first waypoint."""
    from rclpy.parameter import Parameter
    from rpc_planning.ros.planner_node import PlannerNode
    parameters.setdefault('start', 'first_waypoint')
    return PlannerNode(context=context, parameter_overrides=[
        Parameter(name, value=value) for name, value in parameters.items()])


class Harness:
    """rclpy context, an executor thread, and a client node that records what it hears."""

    def __init__(self, *nodes_factories, domain_offset=0):
        """
        Start the executor with the nodes the factories build (each gets the context).

        ``domain_offset`` > 0: a DDS domain of its own, so two harnesses in one test module
        (each with an rpc_planner) never answer each other's calls.
        """
        self.context = rclpy.Context()
        domain = None
        if domain_offset:
            domain = (int(os.environ.get('ROS_DOMAIN_ID', '0')) + domain_offset) % 101 + 1
        rclpy.init(context=self.context, domain_id=domain)
        self.executor = MultiThreadedExecutor(num_threads=6, context=self.context)
        self.nodes = [factory(self.context) for factory in nodes_factories]
        self.client = Node('test_client', context=self.context)
        self.trajectories, self.reports = [], []
        self.client.create_subscription(JointTrajectory, 'joint_trajectory',
                                        latched_once(self.trajectories), LATCHED)
        self.client.create_subscription(String, '/rpc_planner/report',
                                        lambda m: self.reports.append(json.loads(m.data)), 50)
        self.obstacle_pub = self.client.create_publisher(MarkerArray, 'obstacles', OBSTACLES)
        self.waypoint_pub = self.client.create_publisher(PoseArray, 'waypoints', LATCHED)
        self.request_pub = self.client.create_publisher(String, 'plan_request', 10)
        self.plan_client = self.client.create_client(Trigger, '/rpc_planner/plan')
        self.cancel_client = self.client.create_client(Trigger, '/rpc_planner/cancel')
        for node in self.nodes + [self.client]:
            self.executor.add_node(node)
        self.spinner = SpinThread(self.executor)

    def call(self, client, timeout=60.0):
        assert client.wait_for_service(timeout_sec=20.0)
        future = client.call_async(Trigger.Request())
        # Woken by the response itself: polling added up to its step (20 ms) to every call
        # and to the round trip bench_online measures.
        answered = threading.Event()
        future.add_done_callback(lambda _: answered.set())
        assert answered.wait(timeout) or future.done(), 'service call timed out'
        return future.result()

    def call_async(self, client):
        assert client.wait_for_service(timeout_sec=20.0)
        return client.call_async(Trigger.Request())

    def destroy(self, entity):
        """
        Destroy a publisher or subscription of the client node while nothing spins.

        Destroyed under the spin thread, its event handlers can be in the wait set being
        built, and the thread dies with ``InvalidHandle`` (node_main.SpinThread).
        """
        with self.spinner.paused():
            if hasattr(entity, 'publish'):
                self.client.destroy_publisher(entity)
            else:
                self.client.destroy_subscription(entity)

    def close(self):
        # The spin thread ends, then the executor, then the nodes (node_main.SpinThread).
        self.spinner.stop(timeout=30.0)
        for node in self.nodes + [self.client]:
            node.destroy_node()
        rclpy.shutdown(context=self.context)


def publish_scene(harness, scenario, planner=None, ns='scene', timeout=60.0):
    """
    Publish a scenario's obstacles (replacing the old set) and waypoints.

    With the in-process ``planner``, wait until it has handled both messages and holds
    exactly them (a condition, not a sleep; up to ``timeout``: 30 s ran out once in the
    node-test loop, after the wire-fuzz rounds).
    """
    markers = obstacles_to_markers(scenario.get('obstacles', []), ns=ns)
    markers.markers.insert(0, Marker(action=Marker.DELETEALL))
    handled = planner.inputs_handled if planner is not None else 0
    harness.obstacle_pub.publish(markers)
    harness.waypoint_pub.publish(points_to_pose_array(scenario['waypoints']['cartesian']))
    if planner is None:
        return True
    want = np.asarray(scenario['waypoints']['cartesian'], dtype=float)

    def arrived():
        got = planner.waypoints
        return (got is not None and 'cartesian' in got and np.shape(got['cartesian']) ==
                want.shape and np.allclose(got['cartesian'], want) and
                len(planner.obstacles) == len(scenario.get('obstacles', [])) and
                not planner.unreadable and planner.inputs_handled >= handled + 2)
    assert wait_for(arrived, timeout), 'the planner did not receive the scene'
    return True


def call_until_answered(client, request=None, per_call=5.0, total=60.0):
    """
    Call a service until a server answers; None if none does within ``total`` seconds.

    A killed server can stay in the graph (and pass wait_for_service) while a new one starts,
    so a call without an answer within ``per_call`` seconds is sent again.
    """
    end = time.monotonic() + total
    while time.monotonic() < end:
        if not client.wait_for_service(timeout_sec=max(0.1, end - time.monotonic())):
            break
        future = client.call_async(request or Trigger.Request())
        if wait_for(future.done, per_call):
            return future.result()
    return None


def check_like_jtc(msg, robot):
    """
    Make the checks joint_trajectory_controller makes, plus rest at the end.

    Returns (t, positions, velocities, accelerations, efforts) as arrays.
    """
    assert list(msg.joint_names) == list(robot.joint_names)
    assert len(msg.points) >= 2
    for point in msg.points:
        for field in (point.positions, point.velocities, point.accelerations, point.effort):
            assert len(field) == 5
    t = np.array([duration_to_seconds(p.time_from_start) for p in msg.points])
    assert np.all(np.diff(t) > 0), 'time_from_start must strictly increase'
    arrays = [np.array([getattr(p, f) for p in msg.points])
              for f in ('positions', 'velocities', 'accelerations', 'effort')]
    assert np.abs(arrays[1][-1]).max() == 0.0 and np.abs(arrays[2][-1]).max() == 0.0
    return (t, *arrays)


def fuzz_messages(rng, big=True):
    """Build the wire-fuzz families: a list of (family, message kind, payload)."""
    good = json.dumps(load_scenario('case1_cube'))
    out = []
    for _ in range(5):
        out.append(('random bytes', 'json', bytes(rng.getrandbits(8) for _ in range(
            rng.randint(1, 300))).decode('latin-1')))
        out.append(('truncated JSON', 'json', good[:rng.randint(1, len(good) - 1)]))
    out.append(('deeply nested JSON', 'json', '[' * 100000 + ']' * 100000))
    out.append(('deeply nested object', 'json', '{"a":' * 5000 + '1' + '}' * 5000))
    if big:
        out.append(('10 MB string', 'json', json.dumps({'waypoints': 'x' * 10_000_000})))
    markers = MarkerArray()
    for i in range(10000 if big else 2000):
        m = Marker(ns='fuzz', id=i, type=Marker.SPHERE, action=Marker.ADD)
        m.header.frame_id = 'rpc_base'
        m.pose.position.x, m.pose.position.y, m.pose.position.z = 2.0 + i, 2.0, 2.0
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = 0.0     # all invalid: zero size
        markers.markers.append(m)
    out.append(('10,000 markers', 'markers', markers))
    nan_poses = PoseArray()
    nan_poses.header.frame_id = 'rpc_base'
    for v in (float('nan'), 0.3):
        p = Pose()
        p.position.x = v
        nan_poses.poses.append(p)
    out.append(('NaN poses', 'poses', nan_poses))
    wrong = PoseArray()
    wrong.header.frame_id = 'world'
    wrong.poses = [Pose(), Pose()]
    out.append(('wrong frame id', 'poses', wrong))
    return out


def send(h, kind, payload):
    """Publish a fuzz payload of ``kind`` (json, markers, poses) through the harness ``h``."""
    if kind == 'json':
        h.request_pub.publish(String(data=payload))
    elif kind == 'markers':
        h.obstacle_pub.publish(payload)
    else:
        h.waypoint_pub.publish(payload)
