"""
The rpc_planner node's bad inputs: requests, markers, waypoints, unreadable obstacles.

Issue 14: every input is checked and answered with a report naming the field; a marker that
cannot be read refuses every plan until it is fixed or deleted (split from
test_planner_node.py).
"""
import copy
import json

import numpy as np
import pytest
from std_msgs.msg import String
from visualization_msgs.msg import Marker, MarkerArray

from rpc_planning.ros.testing import as_the_node_plans, Harness, load_scenario, \
    obstacle_markers, planner_alone, pose_array, publish_scene, wait_for
from rpc_planning.core.planning.obstacles import CollisionModel, obstacle_from_dict
from rpc_planning.core.planning.pipeline import plan

pytestmark = pytest.mark.ros


@pytest.fixture(scope='module')
def harness():
    h = Harness(planner_alone)
    yield h
    h.close()


def marker(kind=Marker.SPHERE, scale=(0.1, 0.1, 0.1), frame='rpc_base', pos=(0.0, 0.37, 0.36),
           action=Marker.ADD, quat=(0.0, 0.0, 0.0, 1.0)):
    m = Marker(ns='bad', id=0, type=kind, action=action)
    m.header.frame_id = frame
    m.pose.position.x, m.pose.position.y, m.pose.position.z = pos
    (m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
     m.pose.orientation.w) = quat
    m.scale.x, m.scale.y, m.scale.z = scale
    return MarkerArray(markers=[m])


T5 = load_scenario('t5')
CASE = load_scenario('case1_cube')


def request_with(**changes):
    req = copy.deepcopy(CASE)
    for key, value in changes.items():
        if value is None:
            req.pop(key, None)
        else:
            req[key] = value
    return json.dumps(req)


def cart(points):
    return {'cartesian': points}


BAD_REQUESTS = [
    ('{not json', -100, 'not valid JSON'),
    ('[1, 2, 3]', -100, 'JSON object'),
    ('"just a string"', -100, 'JSON object'),
    ('{}', -100, 'waypoints'),
    (request_with(waypoints={'joint': [[0, 0.2, 0.1, 0, 0]]}), -100, 'waypoints'),
    (request_with(waypoints={'joint': [[0, 0.2, 0.1, 0]] * 2}), -100, 'waypoints'),
    (request_with(waypoints=cart([[0.0, 0.4, 0.4]])), -100, 'waypoints'),
    (request_with(waypoints=cart([[0.0, 0.4, 'x'], [0.1, 0.4, 0.4]])), -100, 'waypoints'),
    (request_with(waypoints={'joint': [[9, 0.2, 0.1, 0, 0], [0, 0.2, 0.1, 0, 0]]}), -27,
     'rpc_joint1'),
    (request_with(waypoints={'joint': [[0, 0.2, 0.1, 0, 0], [0, 0.2, 0.1, 0, 0]]}), -100,
     'identical'),
    (request_with(waypoints=cart([[0.0, 0.9, 0.4], [0.1, 0.4, 0.4]])), -31, 'rpc_joint3'),
    (request_with(waypoints=cart([[0.0, 0.3, 0.99], [0.1, 0.4, 0.4]])), -31, 'rpc_joint2'),
    (request_with(waypoints=cart([[0.0, 0.0, 0.4], [0.1, 0.4, 0.4]])), -31, 'singular'),
    (request_with(obstacles=[{'type': 'cone', 'position': [0, 0.4, 0.4]}]), -100, 'obstacles'),
    (request_with(obstacles=[{'type': 'sphere', 'radius': 0, 'position': [0, 0.4, 0.4]}]), -100,
     'radius: 0 is less than the minimum'),
    (request_with(obstacles=[{'type': 'sphere', 'radius': -1, 'position': [0, 0.4, 0.4]}]), -100,
     'radius: -1 is less than the minimum'),
    (request_with(obstacles=[{'type': 'cube', 'position': [0, 0.4, 0.4]}]), -100, 'edge'),
    (request_with(obstacles=[{'type': 'sphere', 'radius': 0.05, 'position': [0, 0.4]}]), -100,
     'position'),
    (request_with(obstacles=[{'type': 'sphere', 'radius': 0.05,
                              'position': [-0.10, 0.3224, 0.2130]}]), -10, 'start'),
    (request_with(obstacles=[{'type': 'sphere', 'radius': 0.05,
                              'position': [0.20, 0.3224, 0.5130]}]), -12, 'goal'),
    (request_with(options={'algorithm': 'simplex'}), -100, 'options'),
    (request_with(options={'degree': 6}), -100, 'options'),
    (request_with(options={'objective': 'speed'}), -100, 'options'),
    (request_with(options={'seed': -3}), -100, 'options'),
    (request_with(unknown_key=1), -100, 'unknown_key'),
    ('{"waypoints": {"joint": [[NaN, 0.2, 0.1, 0, 0], [0, 0.2, 0.1, 0, 0]]}}', -100,
     'joint/0/0 is nan'),
    ('[' * 5000 + ']' * 5000, -100, 'JSON'),
]
# Issue 14 (red team): accepted nonsense and the NaN tool angle that segfaulted FCL.
BAD_REQUESTS += [
    (request_with(waypoints=dict(CASE['waypoints'], tool_angles=[float('nan'), 0.0])), -100,
     'tool_angles/0 is nan'),
    (request_with(waypoints=dict(CASE['waypoints'], tool_angles=[-1.57, float('nan')])), -100,
     'tool_angles/1 is nan'),
    (request_with(waypoints=dict(CASE['waypoints'], tool_angles=[-1.57, 3.0])), -100,
     'outside the limits of rpc_joint5'),
    (request_with(waypoints=dict(CASE['waypoints'], joint=[[0, 0.2, 0.1, 0, 0]] * 2)), -100,
     'both "joint" and "cartesian"'),
    (request_with(waypoints={}), -100, 'waypoints is empty'),
    (json.dumps(dict(CASE, obstacles=None)), -100, "None is not of type 'array'"),
    (request_with(obstacles=[{'type': 'sphere', 'radius': 1e-300,
                              'position': [0, 0.4, 0.4]}]), -100, 'minimum of 0.001'),
    (request_with(options={'n_samples': 50}), -100, 'n_samples must be odd'),
    (request_with(options={'sample_period': 1e-9}), -100, 'sample_period'),
    (request_with(options={'sample_period': 1e-6}), -100, 'sample_period'),
    (request_with(options={'sample_period': -0.01}), -100, 'sample_period'),
    (request_with(options={'iterations': 0}), -100, 'iterations'),
    (request_with(options={'iterations': -1}), -100, 'iterations'),
    (request_with(options={'population': 1}), -100, 'population'),
    (request_with(waypoints=cart([[0.0, 0.4, 0.4], [0.1, 0.4, 0.4]] * 500)), -100, 'waypoints'),
] + [(request_with(options={name: float(value)}), -100, f'options/{name} is {value}')
     for name in ('step_radius', 'd_rel', 'tol_cov', 'tol_fp', 'time_budget_s')
     for value in ('nan', 'inf', '-inf')]


def test_bad_requests_table(harness):
    harness.obstacle_pub.publish(MarkerArray(markers=[Marker(action=Marker.DELETEALL)]))
    for k, (text, code, words) in enumerate(BAD_REQUESTS):
        n = len(harness.reports)
        harness.request_pub.publish(String(data=text))

        def answers():   # reports of obstacle changes (replan checks) are not answers
            return [r for r in harness.reports[n:] if 'replan' not in r]
        assert wait_for(answers, 30), f'no report for case {k}'
        report = answers()[-1]
        assert report['error_code'] == code, (k, report)
        assert words in report['message'], (k, report['message'])
        assert report['message']
    # ... and the node still plans a good request afterwards.
    good = copy.deepcopy(CASE)
    good['request_id'] = 'after-bad'
    harness.request_pub.publish(String(data=json.dumps(good)))
    assert wait_for(lambda: any(r.get('request_id') == 'after-bad' and r['status'] == 'OK'
                                for r in harness.reports), 30)


BAD_MARKERS = [
    (marker(kind=Marker.ARROW), 'not an obstacle'),
    (marker(scale=(0.0, 0.0, 0.0)), 'positive'),
    (marker(scale=(0.1, 0.2, 0.1)), 'equal scale'),
    (marker(kind=Marker.CYLINDER, scale=(0.1, 0.2, 0.3)), 'scale x = y'),
    (marker(frame='world'), "frame 'world'"),
    (marker(pos=(float('nan'), 0.3, 0.3)), 'NaN'),
    (marker(quat=(0.0, 0.38, 0.0, 0.92)), 'rotated'),
]


def test_bad_markers_and_waypoints(harness):
    node = harness.nodes[0]
    for k, (msg, words) in enumerate(BAD_MARKERS):
        n = len(harness.reports)
        harness.obstacle_pub.publish(msg)
        assert wait_for(lambda: len(harness.reports) > n, 10), k
        assert words in harness.reports[-1]['message'], (k, harness.reports[-1])
    harness.obstacle_pub.publish(MarkerArray(markers=[Marker(action=Marker.DELETEALL)]))
    assert wait_for(lambda: not node.unreadable and not node.obstacles, 10)
    for poses, code, words in [([[0.0, 0.4, 0.4]], -100, 'at least a start and a goal'),
                               ([[float('nan'), 0.4, 0.4], [0, 0.4, 0.4]], -100, 'NaN'),
                               ([[0.0, 0.9, 0.4], [0.1, 0.4, 0.4]], -31, 'rpc_joint2 = -0.0513'),
                               # Issue 14: 1,000 poses planned for 35 s; 64 is the cap.
                               ([[0.0, 0.4, 0.4], [0.1, 0.4, 0.4]] * 500, -100, 'at most 64')]:
        msg = pose_array(poses)
        if code == -31:
            msg.poses[0].orientation.w = 1.0     # a full pose: IK of every waypoint
        n = len(harness.reports)
        harness.waypoint_pub.publish(msg)
        assert wait_for(lambda: len(harness.reports) > n, 10)
        assert harness.reports[-1]['error_code'] == code and words in \
            harness.reports[-1]['message'], harness.reports[-1]
    response = harness.call(harness.plan_client)
    assert not response.success and 'no waypoints' in response.message


def cube_marker(quat, ident=7, pos=(-0.0364, 0.3789, 0.3599), edge=0.08, nan_field=None):
    """Return the case1_cube obstacle as a CUBE marker with a chosen orientation."""
    msg = marker(kind=Marker.CUBE, scale=(edge, edge, edge), pos=pos, quat=quat)
    msg.markers[0].ns, msg.markers[0].id = 'scene', ident
    if nan_field:
        setattr(msg.markers[0].scale, nan_field, float('nan'))
    return msg


def test_unreadable_obstacle_is_never_ignored(harness, robot):
    """Issue 14: a refused marker vanished and the next plan went 4.7 cm into the cube."""
    node = harness.nodes[0]
    scenario = load_scenario('case1_cube')
    cube = scenario['obstacles'][0]
    assert cube['type'] == 'cube'
    pos, edge = tuple(cube['position']), cube['edge']
    publish_scene(harness, dict(scenario, obstacles=[]), node)
    # Float noise within 1e-6 is the identity: the cube is kept and planned around.
    harness.obstacle_pub.publish(cube_marker((1e-8, 0.0, 0.0, 1.0), pos=pos, edge=edge))
    assert wait_for(lambda: 'scene/7' in node.obstacles, 10)
    response = harness.call(harness.plan_client)
    assert response.success, response.message
    q = np.array([p.positions for p in harness.trajectories[-1].points])
    model = CollisionModel(robot, [obstacle_from_dict(cube)])
    assert model.clearance(q).min() >= 0.0
    # A NaN scale cannot be read: the marker is not dropped silently, every plan is refused.
    for bad in (cube_marker((0, 0, 0, 1), pos=pos, edge=edge, nan_field='y'),
                cube_marker((0.0, 0.38, 0.0, 0.92), pos=pos, edge=edge)):
        n = len(harness.reports)
        harness.obstacle_pub.publish(bad)
        assert wait_for(lambda: 'scene/7' in node.unreadable, 10)
        assert 'scene/7' not in node.obstacles
        response = harness.call(harness.plan_client)
        summary = json.loads(response.message)
        assert not response.success and summary['error_code'] == -100
        assert "obstacle 'scene/7'" in summary['message'] and 'unreadable' in summary['message']
        request = copy.deepcopy(scenario)
        request['request_id'] = f'while-unreadable-{n}'
        harness.request_pub.publish(String(data=json.dumps(request)))
        assert wait_for(lambda: any(r.get('request_id') == request['request_id']
                                    for r in harness.reports), 30)
        report = [r for r in harness.reports if r.get('request_id') == request['request_id']][-1]
        assert report['error_code'] == -100 and "'scene/7'" in report['message']
    # Deleting it (or sending it readable) lifts the refusal.
    harness.obstacle_pub.publish(marker(action=Marker.DELETE))   # another id: no effect
    delete = cube_marker((0, 0, 0, 1))
    delete.markers[0].action = Marker.DELETE
    harness.obstacle_pub.publish(delete)
    assert wait_for(lambda: not node.unreadable, 10)
    assert harness.call(harness.plan_client).success


def test_obstacle_messages_published_back_to_back_are_all_kept(harness):
    """
    Each MarkerArray changes the scene, so a burst of them must all arrive.

    Red team: with a history of one on the subscription, the second of two messages sent back
    to back replaced the first before the callback ran (10 of 10 pairs), and in the loop the
    robot drove 16 mm into the lost sphere. Twenty messages, one sphere each, far from the
    robot, published without a pause.
    """
    node = harness.nodes[0]
    harness.obstacle_pub.publish(MarkerArray(markers=[Marker(action=Marker.DELETEALL)]))
    assert wait_for(lambda: not node.obstacles and not node.unreadable, 10)
    for k in range(20):
        msg = marker(pos=(0.8, 0.8, 0.1 + 0.02 * k), scale=(0.04, 0.04, 0.04))
        msg.markers[0].ns, msg.markers[0].id = 'burst', k
        harness.obstacle_pub.publish(msg)
    assert wait_for(lambda: len(node.obstacles) == 20, 10), sorted(node.obstacles)
    assert sorted(node.obstacles) == sorted(f'burst/{k}' for k in range(20))
    harness.obstacle_pub.publish(MarkerArray(markers=[Marker(action=Marker.DELETEALL)]))
    assert wait_for(lambda: not node.obstacles, 10)


def test_plan_request_plans_around_the_topic_obstacles_too(harness, robot):
    """
    A ``plan_request`` with its own obstacles also avoids those held from ``obstacles``.

    Red team: such a request planned around its JSON cube only, and its trajectory went 15 mm
    into a sphere the node had held for a second (``~/plan`` and the replans merge the two).
    Case 1 with its cube in the JSON request; a 2 cm sphere on the topic where the JSON-only
    plan's tool passes halfway: the published trajectory clears both.
    """
    node = harness.nodes[0]
    scenario = load_scenario('case1_cube')
    plain = dict(copy.deepcopy(scenario), request_id='json-and-topic')
    ignoring = plan(as_the_node_plans(node, copy.deepcopy(plain)), robot)   # the JSON cube alone
    q = np.asarray(ignoring.trajectory['positions'])
    sphere = {'type': 'sphere', 'radius': 0.02,
              'position': robot.tool_position(q[len(q) // 2]).tolist()}
    assert CollisionModel(robot, [obstacle_from_dict(sphere)]).clearance(q).min() < 0.0
    publish_scene(harness, dict(scenario, obstacles=[sphere]), node)
    n = len(harness.trajectories)
    harness.request_pub.publish(String(data=json.dumps(plain)))
    assert wait_for(lambda: any(r.get('request_id') == 'json-and-topic'
                                for r in harness.reports), 60)
    report = next(r for r in harness.reports if r.get('request_id') == 'json-and-topic')
    assert report['status'] == 'OK', report['message']
    assert wait_for(lambda: len(harness.trajectories) > n, 10)
    q = np.array([p.positions for p in harness.trajectories[-1].points])
    both = CollisionModel(robot, [obstacle_from_dict(sphere)]
                          + [obstacle_from_dict(o) for o in scenario['obstacles']])
    assert both.clearance(q).min() >= 0.0
    with node._lock:
        held = node.executing
    assert held.base_obstacles == scenario['obstacles']       # the request's own, kept
    harness.obstacle_pub.publish(MarkerArray(markers=[Marker(action=Marker.DELETEALL)]))
    assert wait_for(lambda: not node.obstacles, 10)


def test_an_obstacle_that_comes_while_a_plan_is_made_is_checked_once_it_is_sent(harness, robot):
    """
    A plan made while an obstacle came is checked against it as soon as it is sent.

    No reaction runs while nothing executes, so a sphere published on the motion while the
    plan was being made used to reach the robot unchecked. Now the plan is sent, checked at
    once (the obstacle is not among those it was planned against) and stopped before it.
    """
    node = harness.nodes[0]
    request = copy.deepcopy(CASE)
    request['options'].update(algorithm='pso', iterations=400)   # about a second
    request['request_id'] = 'obstacle-while-planning'
    offline = plan(as_the_node_plans(node, copy.deepcopy(request)), robot)   # the same plan
    assert offline.ok, offline.message
    q = np.asarray(offline.trajectory['positions'])
    sphere = {'type': 'sphere', 'radius': 0.02,
              'position': robot.tool_position(q[2 * len(q) // 3]).tolist()}
    harness.obstacle_pub.publish(MarkerArray(markers=[Marker(action=Marker.DELETEALL)]))
    assert wait_for(lambda: not node.obstacles, 10)
    n_traj, n_rep = len(harness.trajectories), len(harness.reports)
    harness.request_pub.publish(String(data=json.dumps(request)))
    assert wait_for(lambda: (lambda j: j is not None and j.started_at is not None)(
        node.queue.find(('request', request['request_id']))), 30)
    harness.obstacle_pub.publish(obstacle_markers([sphere], ns='late'))
    assert wait_for(lambda: 'late/0' in node.obstacles, 10)
    mine = lambda: [r for r in harness.reports[n_rep:]   # noqa: E731
                    if r.get('request_id') == request['request_id']]
    assert wait_for(lambda: any('stop' in r.get('replan', {}) for r in mine()), 60), \
        [r['message'] for r in mine()]
    assert mine()[0]['status'] == 'OK' and 'replan' not in mine()[0]   # the plan, then...
    assert wait_for(lambda: len(harness.trajectories) >= n_traj + 2, 10)   # ... its stop
    stop = [r for r in mine() if 'stop' in r.get('replan', {})][0]['replan']['stop']
    assert stop['clearance_m'] > 0.0
    harness.obstacle_pub.publish(MarkerArray(markers=[Marker(action=Marker.DELETEALL)]))
    assert wait_for(lambda: not node.queue.active(), 60)
