"""
The closed loop on sim time: the start state and the transfer, a far obstacle kept (#13).

The mock robot runs at ``time_scale`` 1.5 and publishes ``/clock``; the planner runs on it
(``use_sim_time``). Every time below is sim time, read from the robot's own clock
(``sim_now_ns``), and the test waits on conditions, never on a sleep. New obstacles on the
path: test_loop_obstacles.py.
"""
import json

import numpy as np
import pytest
from builtin_interfaces.msg import Duration
from rclpy.parameter import Parameter
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from loop_harness import T5_THESIS_MAX, final_error, module_loop, place_robot, wait_sim
from ros_helpers import check_like_jtc, load_scenario, obstacle_markers, wait_for
from rpc_planning.ros.conversions import ns_to_time
from rpc_planning.ros.mock_robot_node import HOME

pytestmark = pytest.mark.ros
RESULTS = {}   # measured numbers, printed at the end of the module (pytest -s)


@pytest.fixture(scope='module')
def loop():
    yield from module_loop(RESULTS, 'test_loop')


def test_on_sim_time(loop):
    # The planner's clock is the robot's /clock: sim time, not wall time.
    assert loop.planner.get_parameter('use_sim_time').value
    planner_clock = loop.planner.get_clock()
    assert wait_for(lambda: planner_clock.now().nanoseconds > 0, 120)   # (a first JIT run)
    gap = loop.robot_node.sim_now_ns() - planner_clock.now().nanoseconds
    assert 0 <= gap < 0.5e9, gap   # /clock at 100 Hz: a little behind the robot
    # ... and the planner's estimate of the robot's time corrects for that lag.
    assert wait_for(lambda: len(loop.planner._offsets) > 5, 20)
    assert abs(loop.robot_node.sim_now_ns() - loop.planner.now_ns()) < 0.5e9


@pytest.mark.parametrize('feed_forward', [True, False], ids=['effort', 'model'])
def test_t5_from_home_runs_to_the_end_within_table_6_17(loop, robot, feed_forward):
    """
    Run T5 on plan_request from a fresh start at home.

    The transfer to T5's first key point is prepended in the same trajectory, and the
    tracking errors stay within Table 6.17, with the effort feed-forward (the robot's
    default) and with the model law (``effort_feed_forward`` false; the robot is put back
    at rest at home first).
    """
    node = loop.robot_node
    node.set_parameters([Parameter('effort_feed_forward', value=feed_forward)])
    if not feed_forward:
        place_robot(loop, HOME)
    try:
        run_t5_from_home(loop, robot, 'effort feed-forward' if feed_forward else 'model law')
    finally:
        node.set_parameters([Parameter('effort_feed_forward', value=True)])


def run_t5_from_home(loop, robot, law):
    with loop.robot_node.lock:
        np.testing.assert_allclose(loop.robot_node.state.q, HOME, atol=1e-3)
    rid = f't5-from-home-{law}'
    request = load_scenario('t5')
    request['request_id'] = rid
    n_err, n_traj = len(loop.errors), len(loop.received)
    loop.request_pub.publish(String(data=json.dumps(request)))
    assert wait_for(lambda: any(r.get('request_id') == rid for r in loop.reports), 60)
    report = [r for r in loop.reports if r.get('request_id') == rid][-1]
    assert report['status'] == 'OK', report['message']
    assert report['start']['mode'] == 'current' and report['start']['transfer']
    assert max(report['start']['distance']) == pytest.approx(np.pi / 2, abs=2e-3)   # theta5
    assert wait_for(lambda: len(loop.received) > n_traj, 10)
    _, msg = loop.received[-1]
    t, q, qd, qdd, _ = check_like_jtc(msg, robot)
    np.testing.assert_allclose(q[0], HOME, atol=2e-3)                  # from where it is
    np.testing.assert_allclose(q[-1], request['waypoints']['joint'][-1], atol=1e-9)
    # It passes through every key point of T5 (the transfer ends at the first one).
    times = report['trajectory']['waypoint_times']
    np.testing.assert_allclose(report['trajectory']['waypoints'][1:],
                               request['waypoints']['joint'], atol=1e-9)
    assert len(times) == len(request['waypoints']['joint']) + 1
    error = final_error(loop, n_err)
    assert error['duration_s'] == pytest.approx(t[-1], abs=0.01)
    RESULTS[f't5 from home, {law}, max_abs_error'] = np.round(error['max_abs_error'], 5).tolist()
    RESULTS[f't5 from home, {law}, mean_abs_error'] = np.round(error['mean_abs_error'],
                                                              5).tolist()
    assert np.all(np.array(error['max_abs_error']) <= T5_THESIS_MAX), error


def test_far_obstacle_keeps_the_trajectory(loop, robot):
    scene = load_scenario('case2_cube')
    place_robot(loop, robot.inverse_kinematics(np.asarray(scene['waypoints']['cartesian'][0])))
    scene['request_id'] = 'keep'
    n_err, n_traj = len(loop.errors), len(loop.received)
    loop.request_pub.publish(String(data=json.dumps(scene)))
    assert wait_for(lambda: any(r.get('request_id') == 'keep' for r in loop.reports), 60)
    first = [r for r in loop.reports if r.get('request_id') == 'keep'][-1]
    assert first['status'] == 'OK', first['message']
    assert wait_for(lambda: len(loop.received) > n_traj, 10)
    n_traj, n_rep = len(loop.received), len(loop.reports)
    far = {'type': 'sphere', 'radius': 0.02, 'position': [-0.3, -0.3, 0.2]}
    loop.obstacle_pub.publish(obstacle_markers([far], ns='loop'))
    assert wait_for(lambda: any('replan' in r for r in loop.reports[n_rep:]), 10)
    kept = next(r for r in loop.reports[n_rep:] if 'replan' in r)
    assert kept['status'] == 'OK' and kept['replan']['needed'] is False, kept
    assert 'no replan needed' in kept['message']
    assert kept['replan']['min_clearance_m'] > 0.3
    assert len(loop.received) == n_traj     # nothing new on the wire
    final_error(loop, n_err)
    loop.obstacle_pub.publish(MarkerArray(markers=[Marker(action=Marker.DELETEALL)]))


def test_a_trajectory_replaces_the_queue_from_its_start_on(loop):
    """
    JTC's trajectory replacement on the mock robot: earlier-starting queued ones still run.

    Three hold trajectories at the current reference, stamped 1, 2 and then 1.5 s ahead: the
    third replaces the second (which starts after it) and keeps the first; both then run.
    """
    node = loop.robot_node
    assert wait_for(lambda: node.active is None and node.pending is None, 60)
    with node.lock:
        q = node.hold.tolist()
        now_ns = node.sim_now_ns()
    n_rejected = len(node.rejections)

    def hold(ahead_s):
        msg = JointTrajectory(joint_names=list(node.robot.joint_names))
        msg.header.stamp = ns_to_time(now_ns + int(ahead_s * 1e9))
        msg.points = [JointTrajectoryPoint(positions=q, velocities=[0.0] * 5,
                                           accelerations=[0.0] * 5,
                                           time_from_start=Duration(sec=0, nanosec=k))
                      for k in (0, 200_000_000)]
        return msg

    def starts():
        with node.lock:
            return [round((e['stamp'] - now_ns) * 1e-9, 3) for e in node.upcoming]

    n_err = len(loop.errors)
    for ahead, queued in ((1.0, [1.0]), (2.0, [1.0, 2.0]), (1.5, [1.0, 1.5])):
        loop.trajectory_pub.publish(hold(ahead))
        assert wait_for(lambda: starts() == queued, 10), (starts(), node.rejections[-1:])
    assert len(node.rejections) == n_rejected
    # Both run in turn: the first, then the one that replaced the second.
    assert wait_sim(loop, now_ns + int(1.9e9))
    assert wait_for(lambda: len(loop.errors) >= n_err + 2, 10)
    ran = [(round((e['start_stamp_ns'] - now_ns) * 1e-9, 3), e['preempted'])
           for e in loop.errors[n_err:]]
    assert ran == [(1.0, False), (1.5, False)], ran


def test_a_failed_plan_from_rest_is_retried_with_the_next_seed():
    """Up to REST_ATTEMPTS plans from rest, each with the next seed; none for a goal inside."""
    from rpc_planning.core.errors import Status
    from rpc_planning.core.planning.pipeline import PlanResult
    from rpc_planning.ros import replanning
    from rpc_planning.ros.plan_queue import PlanJob

    class Logger:
        def info(self, text):
            pass

    class Node(replanning.ReplanningMixin):
        def __init__(self):
            self.submitted = []

        def submit(self, job):
            self.submitted.append(job)
            return job

        def get_logger(self):
            return Logger()

    node = Node()
    job = PlanJob({'options': {'seed': 7, 'safety_margin': 0.01}, 'obstacles': []},
                  start_state={'q': HOME}, stamp_ns=5, kind='rest',
                  replan_info={'after_stop': True})
    failed = PlanResult(Status.INFEASIBLE, 'no trajectory')
    seeds = []
    while node._retry_rest(job, failed):
        job = node.submitted[-1]
        assert job.kind == 'rest' and job.stamp_ns == 5 and job.replan_info['after_stop']
        seeds.append((job.request['options']['seed'], job.replan_info['attempt'],
                      job.request['options']['safety_margin']))
        assert job.plain_request['options']['safety_margin'] == 0.01   # as requested
    # The last attempt keeps half the safety margin.
    assert seeds == [(8, 2, 0.01), (9, 3, 0.005)] and replanning.REST_ATTEMPTS == 3
    assert not Node()._retry_rest(job, PlanResult(Status.GOAL_IN_COLLISION, 'goal'))
    assert not Node()._retry_rest(job, PlanResult(Status.OK, 'planned'))
