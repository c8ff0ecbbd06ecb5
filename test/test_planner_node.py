"""The rpc_planner node, in-process and across processes (issue: planner node)."""
import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest
from std_msgs.msg import String

from rpc_planning.ros.testing import Harness, check_like_jtc, load_scenario, obstacle_markers, \
    planner_alone, publish_scene, wait_for
from rpc_planning.core.io import scenarios as rpc_io
from rpc_planning.core.planning.obstacles import CollisionModel, obstacle_from_dict
from rpc_planning.core.planning.trajectory import interpolate
from rpc_planning.ros.planner_node import PlannerNode

pytestmark = pytest.mark.ros


@pytest.fixture(scope='module')
def harness():
    # No robot here: plans start at the first waypoint (test_loop.py covers start: current).
    h = Harness(planner_alone)
    yield h
    h.close()


def check_against_scenario(robot, scenario, msg):
    t, q, qd, qdd, effort = check_like_jtc(msg, robot)
    start, goal = np.asarray(scenario['waypoints']['cartesian'])[[0, -1]]
    np.testing.assert_allclose(robot.tool_position(q[0]), start, atol=1e-6)
    np.testing.assert_allclose(robot.tool_position(q[-1]), goal, atol=1e-6)
    lim = robot.limits
    assert np.all(np.abs(qd) <= lim.velocity_max) and np.all(np.abs(qdd) <= lim.acceleration_max)
    assert np.all(np.abs(effort) <= lim.torque_max)
    assert robot.within_limits(q).all()
    model = CollisionModel(robot, [obstacle_from_dict(o) for o in scenario['obstacles']])
    assert model.clearance(q).min() >= 0.0
    return t


def test_plan_service_with_topics(harness, robot):
    scenario = load_scenario('case1_cube')
    publish_scene(harness, scenario, harness.nodes[0])
    count = len(harness.trajectories)
    response = harness.call(harness.plan_client)
    summary = json.loads(response.message)
    assert response.success, summary
    assert summary['status'] == 'OK' and summary['error_code'] == 1
    assert {'timing', 'objective', 'message'} <= set(summary)
    assert wait_for(lambda: len(harness.trajectories) > count)
    check_against_scenario(robot, scenario, harness.trajectories[-1])


def test_plan_answers_before_the_visualisation_and_the_brake_table_waits(harness, robot,
                                                                          monkeypatch):
    # ~/plan answers once the trajectory and the report are out; the path and markers come
    # after, and the brake table of the new trajectory waits until the job has ended (it
    # used to run beside the next plan and slow it up to 2x).
    import threading
    from rpc_planning.core.planning import braking
    node = harness.nodes[0]
    release, brakes = threading.Event(), []
    shortest = braking.shortest_brake

    def counted(*args, **kwargs):
        brakes.append(node.queue.idle.is_set())
        return shortest(*args, **kwargs)
    # The tables of earlier tests' trajectories end first (done, or replaced: they stop).
    assert wait_for(lambda: node.executing is None or node.executing.brakes is not None)
    visualise = node._publish_visualisation
    monkeypatch.setattr(braking, 'shortest_brake', counted)
    monkeypatch.setattr(node, '_publish_visualisation',
                        lambda *args: (release.wait(60), visualise(*args)))
    publish_scene(harness, load_scenario('case1_cube'), node)
    count = len(harness.trajectories)
    try:
        response = harness.call(harness.plan_client)
        assert response.success
        assert wait_for(lambda: len(harness.trajectories) > count)
        executing = node.executing
        # The job is held in its visualisation: answered, and no brake grid point yet.
        assert not release.is_set() and brakes == [] and not node.queue.idle.is_set()
    finally:
        release.set()
    assert wait_for(lambda: executing.brakes is not None)
    assert len(brakes) == len(executing.brakes.taus) and all(brakes)


def test_plan_request_json_with_request_id(harness, robot):
    scenario = load_scenario('case2_sphere')
    scenario['request_id'] = 'json-1'
    count = len(harness.trajectories)
    harness.request_pub.publish(String(data=json.dumps(scenario)))
    assert wait_for(lambda: any(r.get('request_id') == 'json-1' for r in harness.reports))
    report = [r for r in harness.reports if r.get('request_id') == 'json-1'][-1]
    rpc_io.validate(report, 'plan_report.schema.json')
    assert report['status'] == 'OK', report['message']
    assert wait_for(lambda: len(harness.trajectories) > count)
    check_against_scenario(robot, scenario, harness.trajectories[-1])


def slow_request(request_id):
    slow = load_scenario('t5')
    slow['request_id'] = request_id
    slow['options'].update(algorithm='fma', iterations=100000, tol_cov=1e-12)
    return slow


def planning(node, request_id):
    """Tell whether a worker thread has started planning the request (a condition)."""
    job = node.queue.find(('request', request_id))
    return job is not None and job.started_at is not None and not job.done.is_set()


def test_answers_while_planning_and_cancel(harness):
    node = harness.nodes[0]
    harness.request_pub.publish(String(data=json.dumps(slow_request('slow-1'))))
    assert wait_for(lambda: planning(node, 'slow-1'), 30)
    # A second request while the first is still planning: answered; the stale one cancelled.
    scenario = load_scenario('case3_cube')
    publish_scene(harness, scenario, node)
    started = time.monotonic()
    response = harness.call(harness.plan_client)
    assert json.loads(response.message)['status'] == 'OK'
    assert time.monotonic() - started < 20.0
    assert not any(r.get('request_id') == 'slow-1' for r in harness.reports)   # still running
    # A newer request with the same id cancels the stale one.
    newer = load_scenario('t5')
    newer['request_id'] = 'slow-1'
    harness.request_pub.publish(String(data=json.dumps(newer)))
    assert wait_for(lambda: any(r.get('request_id') == 'slow-1' and r['status'] == 'CANCELED'
                                for r in harness.reports))
    assert wait_for(lambda: any(r.get('request_id') == 'slow-1' and r['status'] == 'OK'
                                for r in harness.reports))
    # ~/cancel stops a plan in progress.
    harness.request_pub.publish(String(data=json.dumps(slow_request('slow-2'))))
    assert wait_for(lambda: planning(node, 'slow-2'), 30)
    response = harness.call(harness.cancel_client)
    assert response.success
    assert wait_for(lambda: any(r.get('request_id') == 'slow-2' and r['status'] == 'CANCELED'
                                and r['error_code'] == -7 for r in harness.reports), 10)


@pytest.fixture(scope='module')
def sim_time_harness():
    """Start a planner on /clock (use_sim_time) whose clock the test publishes."""
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock
    h = Harness(lambda ctx: PlannerNode(context=ctx, parameter_overrides=[
        Parameter('use_sim_time', value=True),
        Parameter('start', value='first_waypoint')]), domain_offset=30)
    h.clock_pub = h.client.create_publisher(Clock, '/clock', 10)

    def set_clock(ns):
        from rpc_planning.ros.conversions import ns_to_time
        node = h.nodes[0]
        assert wait_for(lambda: (h.clock_pub.publish(Clock(clock=ns_to_time(ns))) or
                                 node.get_clock().now().nanoseconds == ns), 10), ns
    h.set_clock = set_clock
    yield h
    h.close()


def test_replan_on_obstacle_change(harness, robot):
    """
    Replan after a new obstacle on the remaining path.

    A stop along the old path is sent at once, then a route (spliced before the braking
    point) or, after the stop, a plan from rest.
    """
    scenario = load_scenario('case2_cube')
    publish_scene(harness, scenario, harness.nodes[0])   # waits until the node has the scene
    n_before = len(harness.reports)
    response = harness.call(harness.plan_client)
    assert response.success
    # The report travels on its own topic and may arrive after the service's answer: wait
    # for this plan's (an earlier test's OK report was once taken for it under load).
    assert wait_for(lambda: any(r['status'] == 'OK' for r in harness.reports[n_before:]), 30)
    first = [r for r in harness.reports[n_before:] if r['status'] == 'OK'][-1]
    # The plan starts rest_start_delay (0.3 s) ahead; until then the robot runs the
    # trajectories sent before it, and the node stops the first one the new obstacle blocks
    # (ReplanningMixin._react). Under load the previous test's T5 was still running, and its
    # stop came 0.26 s before this plan's start: wait until this plan is the one running.
    node = harness.nodes[0]
    assert wait_for(lambda: node.get_clock().now().nanoseconds > first['start_time_ns'], 10)
    count, n_reports = len(harness.trajectories), len(harness.reports)
    # In the arm's way on the old trajectory (clearance -0.034 m at 0.95 s), not the goal.
    new_obstacle = {'type': 'sphere', 'radius': 0.02, 'position': [0.085, 0.259, 0.433]}
    moved = scenario['obstacles'] + [new_obstacle]
    harness.obstacle_pub.publish(obstacle_markers(moved))
    assert wait_for(lambda: len(harness.trajectories) > count, 10)
    stop = harness.trajectories[count]
    traj = first['trajectory']
    old = interpolate(np.asarray(traj['waypoints']), np.diff(traj['waypoint_times'])[None],
                      traj['degree'])
    # The stop starts on the old trajectory at its stamp (position, velocity, acceleration).
    stamp_ns = stop.header.stamp.sec * 1_000_000_000 + stop.header.stamp.nanosec
    t_stop = (stamp_ns - first['start_time_ns']) * 1e-9
    assert 0.0 < t_stop < 0.9
    state = old.evaluate(np.array([[t_stop]]), 2)[:, 0, 0]
    t, q, qd, qdd, _ = check_like_jtc(stop, robot)
    np.testing.assert_allclose(q[0], state[0], atol=1e-6)
    np.testing.assert_allclose(qd[0], state[1], atol=1e-6)
    np.testing.assert_allclose(qdd[0], state[2], atol=1e-6)
    new_model = CollisionModel(robot, [obstacle_from_dict(new_obstacle)])
    assert new_model.clearance(q).min() >= 0.0099      # replan_clearance 0.01 m
    lim = robot.limits
    assert np.all(np.abs(qd) <= lim.velocity_max) and np.all(np.abs(qdd) <= lim.acceleration_max)
    # Then a route or, after a MOTION_PLAN_INVALIDATED_BY_ENVIRONMENT_CHANGE, a plan from rest.
    assert wait_for(lambda: any(r.get('replan', {}).get('kind') in ('route', 'rest')
                                for r in harness.reports[n_reports:]), 60)
    reports = harness.reports[n_reports:]
    final = [r for r in reports if r.get('replan', {}).get('kind') in ('route', 'rest')][-1]
    if final['replan']['kind'] == 'rest':
        assert any(r['error_code'] == -3 for r in reports)
    for report in reports:
        rpc_io.validate(report, 'plan_report.schema.json')
    # From the rest state next to the cube and the sphere the planner may find no route
    # (docs/ros_interface.md, "Measured"): the robot then stays stopped, safely.
    assert final['status'] == 'OK' or final['replan']['kind'] == 'rest', final['message']
    if final['status'] != 'OK':
        return
    assert wait_for(lambda: len(harness.trajectories) > count + 1, 10)
    new = harness.trajectories[-1]
    t, q, qd, qdd, effort = check_like_jtc(new, robot)
    np.testing.assert_allclose(robot.tool_position(q[-1]), scenario['waypoints']['cartesian'][-1],
                               atol=1e-6)
    np.testing.assert_allclose(q[0], final['replan']['start_positions'], atol=1e-9)
    every = CollisionModel(robot, [obstacle_from_dict(o) for o in moved])
    assert every.clearance(q).min() >= 0.0
    assert np.all(np.abs(qd) <= lim.velocity_max) and np.all(np.abs(effort) <= lim.torque_max)


def test_replan_that_misses_its_splice_time_is_not_published(sim_time_harness):
    """Issue 14: a replan slower than splice_delay was reported OK with a stamp in the past."""
    harness = sim_time_harness
    node = harness.nodes[0]
    t0_ns = 2_000_000_000_000
    harness.set_clock(t0_ns)
    scenario = load_scenario('case2_cube')
    publish_scene(harness, scenario, node)
    assert harness.call(harness.plan_client).success
    n_reports = len(harness.reports)
    harness.set_clock(t0_ns + 300_000_000)
    original = node.queue._run

    def late_run(job):   # the clock passes the splice time while this replan plans
        if job.start_state is not None:
            harness.set_clock(job.stamp_ns + 300_000_000)
        original(job)
    node.queue._run = late_run
    try:
        moved = scenario['obstacles'] + [{'type': 'sphere', 'radius': 0.02,
                                          'position': [0.085, 0.259, 0.433]}]
        harness.obstacle_pub.publish(obstacle_markers(moved))
        # The stop goes out at once; a route that would land after its splice deadline is
        # never published (issue 13's loop): the robot stops (-3), then plans from rest.
        assert wait_for(lambda: any(r.get('replan', {}).get('kind') == 'rest'
                                    for r in harness.reports[n_reports:]), 90)
    finally:
        node.queue._run = original
    reports = harness.reports[n_reports:]
    assert any(r['error_code'] == -3 for r in reports)
    published = [r['replan']['kind'] for r in reports
                 if r.get('replan', {}).get('kind') in ('route', 'rest') and r['status'] == 'OK']
    assert 'route' not in published
    last = harness.trajectories[-1]
    stamp_ns = last.header.stamp.sec * 1_000_000_000 + last.header.stamp.nanosec
    assert stamp_ns >= node.get_clock().now().nanoseconds   # never stamped in the past


def test_start_current_without_a_fresh_state_is_robot_state_stale(harness, robot):
    from sensor_msgs.msg import JointState
    from rpc_planning.ros.conversions import ns_to_time
    request = load_scenario('case1_cube')
    request['options']['start'] = 'current'
    request['request_id'] = 'stale-1'
    harness.request_pub.publish(String(data=json.dumps(request)))
    assert wait_for(lambda: any(r.get('request_id') == 'stale-1' for r in harness.reports))
    report = [r for r in harness.reports if r.get('request_id') == 'stale-1'][-1]
    assert report['error_code'] == -23 and report['status'] == 'ROBOT_STATE_STALE'
    assert 'no joint_states' in report['message']
    # A state older than max_state_age (here 1 ms): still stale, the message says how old.
    from rclpy.parameter import Parameter
    node = harness.nodes[0]
    assert node.set_parameters([Parameter('max_state_age', value=0.001)])[0].successful
    state = JointState(name=list(robot.joint_names), position=[0.0, 0.25, 0.1, -1.5708, 0.0])
    state.header.stamp = ns_to_time(node.get_clock().now().nanoseconds - 2_000_000_000)
    pub = harness.client.create_publisher(JointState, 'joint_states', 10)
    assert wait_for(lambda: pub.get_subscription_count() > 0, 10)
    pub.publish(state)
    assert wait_for(lambda: node.joint_state is not None, 10)
    request['request_id'] = 'stale-2'
    harness.request_pub.publish(String(data=json.dumps(request)))
    assert wait_for(lambda: any(r.get('request_id') == 'stale-2' for r in harness.reports))
    report = [r for r in harness.reports if r.get('request_id') == 'stale-2'][-1]
    assert report['error_code'] == -23 and 's old (max_state_age 0.001 s)' in report['message']
    harness.destroy(pub)
    node.set_parameters([Parameter('max_state_age', value=0.5)])
    node.joint_state = None


def test_a_measured_state_past_a_joint_limit(harness, robot):
    """
    ``start: current`` from joint_states past d3's limit.

    Within start_tolerance the plan starts on the limit; beyond it, START_STATE_INVALID (-26),
    and the node serves the next request.
    """
    from sensor_msgs.msg import JointState
    from rpc_planning.ros.conversions import ns_to_time
    node = harness.nodes[0]
    pub = harness.client.create_publisher(JointState, 'joint_states', 10)
    assert wait_for(lambda: pub.get_subscription_count() > 0, 10)
    upper = robot.joint_limits[1]
    request = load_scenario('case1_cube')
    request['options']['start'] = 'current'
    try:
        for rid, d3, status in (('past-limit-near', upper[2] + 0.002, 'OK'),
                                ('past-limit-far', upper[2] + 0.05, 'START_STATE_INVALID')):
            q = robot.inverse_kinematics(np.asarray(request['waypoints']['cartesian'][0]))
            q[2] = d3
            state = JointState(name=list(robot.joint_names), position=q.tolist())
            state.header.stamp = ns_to_time(node.get_clock().now().nanoseconds)
            node.joint_state = None
            pub.publish(state)
            assert wait_for(lambda: node.joint_state is not None, 10)
            request['request_id'] = rid
            harness.request_pub.publish(String(data=json.dumps(request)))
            assert wait_for(lambda: any(r.get('request_id') == rid for r in harness.reports), 60)
            report = [r for r in harness.reports if r.get('request_id') == rid][-1]
            assert report['status'] == status, report['message']
            if status == 'OK':
                assert report['start']['clamped'][2] == pytest.approx(-0.002, abs=1e-9)
                assert wait_for(lambda: harness.trajectories and harness.trajectories[-1]
                                .points[0].positions[2] == pytest.approx(upper[2]), 10)
            else:
                assert report['error_code'] == -26 and 'rpc_joint3 at 0.3500' in \
                    report['message'], report['message']
    finally:
        harness.destroy(pub)
        node.joint_state = None


def test_invalid_parameter_update_refused(harness):
    node = harness.nodes[0]
    from rclpy.parameter import Parameter
    result = node.set_parameters([Parameter('algorithm', value='simplex')])[0]
    assert not result.successful and 'one of' in result.reason
    result = node.set_parameters([Parameter('n_samples', value=50)])[0]
    assert not result.successful and 'odd' in result.reason
    result = node.set_parameters([Parameter('d_rel', value=5.0)])[0]
    assert not result.successful
    assert node.set_parameters([Parameter('seed', value=3)])[0].successful


def test_planner_node_in_a_separate_process(tmp_path):
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str((int(env.get('ROS_DOMAIN_ID', '7')) + 50) % 101 + 1)
    proc = subprocess.Popen([sys.executable, '-m', 'rpc_planning.ros.planner_node', '--ros-args',
                             '-p', 'start:=first_waypoint'], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        code = """
import json, sys, time
from rpc_planning.ros.testing import Harness, load_scenario, wait_for
from std_msgs.msg import String
h = Harness()
try:
    s = load_scenario('case1_sphere'); s['request_id'] = 'remote'
    assert wait_for(lambda: h.request_pub.get_subscription_count() > 0, 30)
    h.request_pub.publish(String(data=json.dumps(s)))
    ok = wait_for(lambda: any(r.get('request_id') == 'remote' for r in h.reports), 60)
    ok = ok and wait_for(lambda: len(h.trajectories) > 0, 20)
    print('RESULT', ok and h.reports[-1]['status'], len(h.trajectories[0].points) if ok else 0)
finally:
    h.close()
"""
        out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                             text=True, timeout=180)
        assert 'RESULT OK' in out.stdout, out.stdout + out.stderr
    finally:
        proc.terminate()
        proc.wait(timeout=20)
