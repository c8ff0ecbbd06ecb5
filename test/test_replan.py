"""Core replanning (core/planning/replan.py, braking.py): stops, bounds, splices (#13)."""
import numpy as np
import pytest

from rpc_planning.core.planning import braking as br, replan as rp
from rpc_planning.core.planning.obstacles import CollisionModel, obstacle_from_dict
from rpc_planning.core.planning.pipeline import plan
from rpc_planning.core.planning.trajectory import interpolate

HOME = [0.0, 0.25, 0.0172, -np.pi / 2, 0.0]


@pytest.fixture(scope='module')
def executing(robot):
    """case2's start and goal without obstacles, and a sphere on the arm's way."""
    request = {'waypoints': {'cartesian': [[-0.2, 0.3224, 0.363], [0.2, 0.3224, 0.363]]},
               'obstacles': [{'type': 'sphere', 'radius': 0.03, 'position': [-0.3, -0.3, 0.2]}]}
    result = plan(request, robot)
    assert result.ok, result.message
    spline = result.spline
    wrist = robot.joint_frames(spline.evaluate(np.array([[0.9]]), 0)[0, 0, 0])[1][3]
    obstacle = obstacle_from_dict({'type': 'sphere', 'radius': 0.02,
                                   'position': (wrist + [0, 0, 0.035]).tolist()})
    return spline, CollisionModel(robot, [obstacle])


def dense(trajectory, step=1e-3):
    end = float(trajectory.duration[0])
    t = np.linspace(0.0, end, int(np.ceil(end / step)) + 1)
    return t, trajectory.evaluate(t[None], 3)[:, 0]


def test_braking_warp_derivatives_match_finite_differences():
    warp = br.BrakingWarp(tau_start=0.3, t_brake=0.2, brake_s=0.4)
    t = np.linspace(0.0, 0.7, 7001)
    s = warp.derivatives(t)
    for k in (1, 2, 3):
        np.testing.assert_allclose(np.gradient(s[k - 1], t)[5:-5], s[k][5:-5], atol=2e-3 * 10 ** k)
    assert s[0][-1] == pytest.approx(0.3 + 0.2 + 0.2)        # tau_end: half the brake time
    assert s[1][0] == 1.0 and abs(s[1][-1]) < 1e-12 and abs(s[2][-1]) < 1e-9


def test_stop_follows_the_path_within_every_limit_and_rests_before_contact(robot, executing):
    spline, collision = executing
    t_contact, gap = rp.first_contact(spline, collision, 0.1, 0.01, 0.01)
    assert t_contact is not None and gap < 0
    stop = br.plan_stop(robot, spline, collision, 0.2, t_contact, 0.01, 0.01)
    assert stop.before_contact and stop.trajectory.warp.tau_end < t_contact
    t, states = dense(stop.trajectory)
    # Continuous with the old trajectory at its start (position ... jerk).
    old = spline.evaluate(np.array([[0.2]]), 3)[:, 0, 0]
    np.testing.assert_allclose(states[:, 0], old, atol=1e-9)
    # At rest at the end, within velocity, acceleration, jerk and torque limits throughout.
    assert np.abs(states[1:, -1]).max() < 1e-9
    tau = robot.inverse_dynamics(states[0], states[1], states[2])
    lim = robot.limits
    for values, bound in ((states[1], lim.velocity_max), (states[2], lim.acceleration_max),
                          (states[3], lim.jerk_max), (tau, lim.torque_max)):
        assert np.all(np.abs(values) <= bound * (1 + 1e-6))
    # Along the old path: every stop position is an old-trajectory position before contact.
    t_old = np.arange(0.0, t_contact, 1e-4)
    q_old = spline.evaluate(t_old[None], 0)[0, 0]
    nearest = np.min(np.abs(states[0][:, None, :] - q_old[None]).max(axis=2), axis=1)
    assert nearest.max() < 2e-3
    # ... and out of the obstacle with the requested clearance (FCL, the links).
    assert collision.clearance(states[0][::10]).min() >= 0.01 - 1e-6


def test_brake_table_agrees_with_the_exact_search(robot, executing):
    spline, _ = executing
    table = br.BrakeTable(robot, spline)
    for tau in (0.1, 0.45, 0.8):
        exact = br.shortest_brake(robot, spline, tau)
        assert table.at(tau) >= exact * 0.85
    # Braking past the end of the old trajectory is never chosen.
    end = float(spline.duration[0])
    brake = br.shortest_brake(robot, spline, end - 0.05)
    assert brake is None or end - 0.05 + brake / 2 <= end


def test_restart_keeps_the_braking_point(robot, executing):
    spline, collision = executing
    t_contact, _ = rp.first_contact(spline, collision, 0.1, 0.01, 0.01)
    stop = br.plan_stop(robot, spline, collision, 0.2, t_contact, 0.01, 0.01)
    later = br.restart_stop(stop, spline, 0.3)
    np.testing.assert_allclose(later.trajectory.evaluate(np.array([[0.0]]), 0)[0, 0, 0],
                               spline.evaluate(np.array([[0.3]]), 0)[0, 0, 0], atol=1e-12)
    assert later.trajectory.warp.tau_end == pytest.approx(stop.trajectory.warp.tau_end)
    assert br.restart_stop(stop, spline, stop.tau_brake + 0.01) is None


def test_capsule_bound_never_exceeds_fcl(robot):
    rng = np.random.default_rng(3)
    lower, upper = robot.joint_limits
    q = rng.uniform(lower, upper, size=(300, 5))
    obstacles = [obstacle_from_dict({'type': kind, 'position': rng.uniform(-0.4, 0.4, 3).tolist(),
                                     **size})
                 for kind, size in (('sphere', {'radius': 0.05}), ('cube', {'edge': 0.08}),
                                    ('cylinder', {'radius': 0.04, 'height': 0.2}))]
    for obstacle in obstacles:
        model = CollisionModel(robot, [obstacle])
        bound = rp.distance_bound(robot, model, q)
        exact = model.clearance(q)
        assert np.all(bound <= exact + 1e-9)


def test_grown_obstacles_keep_the_margin(robot, rng):
    """A grown obstacle is at least ``margin`` closer than the original (FCL, the links)."""
    lower, upper = robot.joint_limits
    q = rng.uniform(lower, upper, size=(200, 5))
    margin = 0.01
    for entry in ({'type': 'sphere', 'radius': 0.05}, {'type': 'cube', 'edge': 0.08},
                  {'type': 'box', 'size': [0.05, 0.1, 0.2]},
                  {'type': 'cylinder', 'radius': 0.04, 'height': 0.2}):
        entry = dict(entry, position=rng.uniform(-0.3, 0.3, 3).tolist())
        plain = CollisionModel(robot, [obstacle_from_dict(entry)]).clearance(q)
        bigger = CollisionModel(robot, [obstacle_from_dict(rp.grown(entry, margin))]).clearance(q)
        far = plain > 0.005
        assert np.all(bigger[far] <= plain[far] - margin + 1e-5), entry['type']  # FCL's tolerance
        if entry['type'] == 'sphere':   # exactly the margin closer
            np.testing.assert_allclose(bigger[far], plain[far] - margin, atol=1e-5)
    assert rp.grown({'type': 'sphere', 'radius': 0.02, 'position': [0, 0, 0]}, 0.0)['radius'] \
        == 0.02


def test_remaining_waypoints_drop_passed_via_points(robot):
    q = np.array([[0.0, 0.25, 0.1, -np.pi / 2, 0.0], [0.3, 0.25, 0.1, -np.pi / 2, 0.0],
                  [0.6, 0.30, 0.1, -np.pi / 2, 0.0]])
    spline = interpolate(q, np.array([[1.0, 1.0]]), 5)
    waypoints = {'joint': q.tolist()}
    assert rp.remaining_waypoints(robot, spline, waypoints, 0.5)['joint'] == q.tolist()
    assert rp.remaining_waypoints(robot, spline, waypoints, 1.5)['joint'] == \
        q[[0, 2]].tolist()


def test_start_from_prepends_a_transfer_beyond_the_tolerance(robot):
    request = {'waypoints': {'joint': [[0.1, 0.25, 0.1, -np.pi / 2, 0.0],
                                       [0.5, 0.25, 0.1, -np.pi / 2, 0.0]]}}
    near = np.array([0.105, 0.25, 0.1, -np.pi / 2, 0.0])
    out, start, info = rp.start_from(robot, request, near, 0.01)
    assert not info['transfer'] and len(out['waypoints']['joint']) == 2
    np.testing.assert_allclose(start['q'], near)
    out, start, info = rp.start_from(robot, request, HOME, 0.01)
    assert info['transfer'] and out['waypoints']['joint'][0] == HOME
    assert max(info['distance']) == pytest.approx(0.1 - 0.0172 + 0.0, abs=0.1)
    result = plan(out, robot, start_state=start)
    assert result.ok, result.message
    np.testing.assert_allclose(result.trajectory['positions'][0], HOME, atol=1e-9)
    np.testing.assert_allclose(result.trajectory['waypoints'][1], request['waypoints']['joint'][0])


def test_planning_time_estimate_from_measurements():
    estimate = rp.PlanningTimeEstimate(initial=0.5, factor=1.5, window=3)
    assert estimate.value() == pytest.approx(0.75)
    for seconds in (0.2, 0.4, 0.1, 0.1, 0.1):
        estimate.add(seconds)
    assert estimate.value() == pytest.approx(0.15)   # the last three: 0.1 s each
    # Replans: from the plans until a replan is measured, then from the replans alone.
    assert estimate.value('route') == pytest.approx(0.15)
    estimate.add(0.04, 'rest')
    assert estimate.value('route') == pytest.approx(0.06)
    assert estimate.value() == pytest.approx(0.15)
    # Routes from routes once one is measured; plans from rest from the replans.
    estimate.add(0.3, 'route')
    estimate.add(16.0, 'rest')
    assert estimate.value('route') == pytest.approx(0.45)
    assert estimate.value('rest') == pytest.approx(24.0)
    # A slow route is forgotten after ROUTE_MEMORY replans without one (red team: a 3.9 s
    # route kept the estimate at 5.8 s, no route was tried, so none was measured again).
    estimate.add(3.9, 'route')
    for k in range(rp.PlanningTimeEstimate.ROUTE_MEMORY):
        assert estimate.value('route') == pytest.approx(5.85), k
        estimate.add(0.1, 'rest')
    assert estimate.value('route') == pytest.approx(0.15)   # from the last three rests


def test_report_schema_enums_are_the_status_values():
    """
    Check that the report schema's enums are the status values.

    The report schema lists exactly core/errors.py's statuses and codes (MoveIt's where one
    fits: -3, -23, -27 ...; -100 and below otherwise).
    """
    import json
    from rpc_planning.core.errors import Status
    from rpc_planning.core.io import scenarios as rpc_io
    with open(rpc_io.schema_path('plan_report.schema.json'), encoding='utf-8') as stream:
        schema = json.load(stream)['properties']
    assert schema['status']['enum'] == [s.name for s in Status]
    assert schema['error_code']['enum'] == [s.value for s in Status]
    assert Status.MOTION_PLAN_INVALIDATED_BY_ENVIRONMENT_CHANGE.value == -3
    assert Status.ROBOT_STATE_STALE.value == -23 and Status.INVALID_GOAL.value == -27
    moveit_range = set(range(-31, 0)) | {1, 99999}
    assert Status.INVALID_INPUT.value not in moveit_range
    assert Status.INFEASIBLE.value not in moveit_range


#: A replan the node makes (bench/bench_online.py's blocked replans, random scene 19 of seed
#: 2615): a 2 cm sphere on the motion ahead, the robot 30 % of the way along its old
#: trajectory, moving at 1.1 rad/s on theta1 and -0.36 m/s on d3.
MOVING_START_REPLAN = {
    'request': {
        'waypoints': {'cartesian': [[0.44424605497957315, 0.12741083910799514, 0.2425777698285401],
                                    [-0.4323736146646897, 0.1480737881520435, 0.5155308771714091]],
                      'tool_angles': [-1.5707963267948966, 0.0]},
        'obstacles': [
            {'id': 'o0', 'type': 'sphere', 'radius': 0.03644289528778118,
             'position': [-0.2697114079497393, 0.38194969804070755, 0.4218531216898362]},
            {'id': 'o1', 'type': 'cube', 'edge': 0.06284342839995398,
             'position': [-0.25321024527627517, 0.40596213893185173, 0.4323908338974002]},
            {'id': 'blocking', 'type': 'sphere', 'radius': 0.02,
             'position': [0.02219779459477628, 0.2077322766392173, 0.36373501932182895]}],
        'options': {'seed': 0}},
    'q': [-1.0204894035338394, 0.19454178576836828, 0.16994925964848304, -1.570796326794898, 0.0],
    'derivatives': [[1.1386875012868607, 0.11346921207205048, -0.35586490171938356, 0.0, 0.0],
                    [2.8139850252937966, 0.29134030894159607, -0.4624337212295807, 0.0, 0.0],
                    [-0.36907819111714546, 0.041340102580734034, 3.09592618639413, 0.0, 0.0]]}


def test_a_replan_from_a_moving_state_adds_via_points_when_no_timing_fits(robot, monkeypatch):
    """
    From a moving state the path's few points leave the spline no room: via points plan it.

    The path stage gives a 3-point path; from the start's velocity, acceleration and jerk no
    timing keeps d2 within its range (the closest candidate leaves it by 3.9 %). Halving every
    segment once plans it, with the start state as the trajectory's first point. Without the
    via rounds (``VIA_ROUNDS`` 0) the same replan is INFEASIBLE: the test can fail.
    """
    from rpc_planning.core.errors import Status
    from rpc_planning.core.planning import pipeline
    case = MOVING_START_REPLAN
    start_state = {'q': np.array(case['q']), 'derivatives': np.array(case['derivatives'])}
    result = plan(case['request'], robot, start_state=start_state)
    assert result.ok, result.message
    assert any('on every segment' in r for r in result.algorithm['repairs'])
    assert len(result.trajectory['waypoints']) == 5
    np.testing.assert_allclose(result.trajectory['positions'][0], case['q'], atol=1e-12)
    np.testing.assert_allclose(result.trajectory['velocities'][0], case['derivatives'][0],
                               atol=1e-9)
    assert result.min_clearance_m > 0.0
    monkeypatch.setattr(pipeline, 'VIA_ROUNDS', 0)
    refused = plan(case['request'], robot, start_state=start_state)
    assert refused.status is Status.INFEASIBLE
    assert 'joint_limits' in refused.message and 'rpc_joint2' in refused.message


def test_the_replan_margin_keeps_the_start_and_the_goal_outside(robot, rng):
    """
    A replan grows its new obstacles only as far as its start and goal stay 1 mm clear.

    Red team: the margin was the start's clearance to the plain obstacle less 1 mm, but
    growing a cube's faces moves its edges by up to sqrt(2) times as much (a start 6.0 mm
    clear was inside), and the goal was not looked at (a sphere 3.6 mm from it covered it):
    START_IN_COLLISION or GOAL_IN_COLLISION, and the robot parked although a route existed.
    Random cubes and spheres next to case 2's start, and a sphere next to its goal.
    """
    request = {'waypoints': {'cartesian': [[-0.2, 0.3224, 0.363], [0.2, 0.3224, 0.363]]}}
    start, goal = (robot.inverse_kinematics(np.asarray(p))
                   for p in request['waypoints']['cartesian'])
    both = np.array([start, goal])
    rots, poss = robot.joint_frames(start)
    old_rule_failed = 0
    for _ in range(150):
        centre = poss[int(rng.integers(3, 6))] + rng.normal(size=3) * 0.04
        size = float(rng.uniform(0.015, 0.05))
        obstacle = {'type': 'cube', 'edge': size, 'position': centre.tolist()} \
            if rng.random() < 0.7 else {'type': 'sphere', 'radius': size / 2,
                                        'position': centre.tolist()}
        plain = CollisionModel(robot, [obstacle_from_dict(obstacle)])
        room = float(plain.clearance(both).min())
        if room <= rp.MARGIN_FLOOR or np.hypot(*centre[:2]) < 0.1:
            continue
        margin = rp.replan_margin(robot, [obstacle], both, 0.01)
        assert 0.0 <= margin <= 0.01
        bigger = CollisionModel(robot, [obstacle_from_dict(rp.grown(obstacle, margin))])
        assert bigger.clearance(both).min() >= rp.MARGIN_FLOOR - 1e-12
        old = max(0.0, min(0.01, float(plain.clearance(start[None])[0]) - 1e-3))
        old_grown = CollisionModel(robot, [obstacle_from_dict(rp.grown(obstacle, old))])
        old_rule_failed += bool(old_grown.clearance(start[None])[0] < 0.0)
    assert old_rule_failed > 0          # the edge case occurs: the test can fail
    # A sphere 2-5 mm from the goal (and far from the start): the margin leaves the goal out.
    tool = robot.tool_position(goal)
    for lift in np.linspace(-0.08, 0.03, 221):  # below the tool, which points down
        sphere = {'type': 'sphere', 'radius': 0.02,
                  'position': (tool - [0.0, 0.0, 0.02 + lift]).tolist()}
        gap = float(CollisionModel(robot, [obstacle_from_dict(sphere)]).clearance(goal[None])[0])
        if 0.002 < gap < 0.005:
            break
    assert 0.002 < gap < 0.005, gap
    margin = rp.replan_margin(robot, [sphere], both, 0.01)
    assert margin <= gap - rp.MARGIN_FLOOR + 1e-12
    assert CollisionModel(robot, [obstacle_from_dict(rp.grown(sphere, 0.01))]).clearance(
        goal[None])[0] < 0.0                                      # the old, goal-blind margin


def test_a_start_just_past_a_joint_limit_starts_on_it(robot):
    """
    A measured state a little past a joint limit starts on the limit; farther out is refused.

    d3 at 0.302 m (limit 0.3 m) failed PLANNING_FAILED after 3 s of OMPL ("sphere stepping
    is blocked"). As MoveIt's FixStartStateBounds: within start_tolerance of the limit the
    start is moved onto it (``start.clamped``); beyond, START_STATE_INVALID names the joint,
    at once. (The mock robot's plant stops at its limits; a real robot's encoders can
    report such a state.)
    """
    from rpc_planning.core.errors import Status
    from rpc_planning.testing import load_scenario
    request = load_scenario('case2_cube')
    request['options'] = {}
    lower, upper = robot.joint_limits
    rest = np.array([-0.555, 0.2883, upper[2] + 0.002, -np.pi / 2, 0.0])
    out, start, info = rp.start_from(robot, request, rest, 0.01)
    assert info['clamped'] == pytest.approx([0.0, 0.0, -0.002, 0.0, 0.0], abs=1e-12)
    assert info['q'] == rest.tolist()                        # the report keeps the measured
    assert start['q'][2] == upper[2] and robot.within_limits(start['q'][None]).all()
    result = plan(out, robot, start_state=start)
    assert result.ok, result.message
    assert result.trajectory['positions'][0] == pytest.approx(start['q'].tolist(), abs=1e-12)
    # Unclamped, as it came before (the test can fail): plan() refuses it.
    refused = plan(out, robot, start_state={'q': rest, 'derivatives': np.zeros((3, 5))})
    assert refused.status is Status.START_STATE_INVALID, refused.message
    assert 'rpc_joint3 at 0.3020' in refused.message
    assert refused.path is None                      # refused before the path stage
    far = rest.copy()
    far[2] = upper[2] + 0.02
    out, start, info = rp.start_from(robot, request, far, 0.01)
    assert 'clamped' not in info
    assert plan(out, robot, start_state=start).status is Status.START_STATE_INVALID


def test_a_start_with_its_wrist_off_the_tool_angles_at_the_edge_of_the_reach(robot):
    """
    A measured start whose wrist is off the request's tool angles plans from where it is.

    Red team (trial re-run, random_1003): the robot rested at the edge of its reach with
    theta4 0.05 rad off the tool-down angle (its tracking error); with the tool down its own
    tool point needs d3 = 0.3019 m (limit 0.3), so every Cartesian leg from it was blocked and
    four trials (two rest states) failed PLANNING_FAILED after 30 s of OMPL. The path stage
    now starts at the arm joints' point with the request's wrist; the trajectory starts at
    the measured state.
    """
    request = {
        'waypoints': {'cartesian': [[-0.1162612146934614, 0.2041987208387408, 0.4826102621763626],
                                    [0.4092805745357653, 0.16092129928548293,
                                     0.24837910453115292]],
                      'tool_angles': [-np.pi / 2, 0.0]},
        'obstacles': [
            {'id': 'o0', 'type': 'sphere', 'radius': 0.03927881732906328,
             'position': [0.13875745582967303, 0.33106850902566376, 0.46089569335192493]},
            {'id': 'o1', 'type': 'cube', 'edge': 0.09705639805836536,
             'position': [-0.04444497843173123, 0.4321405757326243, 0.4906263904883828]},
            {'id': 'o2', 'type': 'cube', 'edge': 0.05310268165035667,
             'position': [-0.10749206656023336, 0.2824825791431724, 0.4802611580430841]}],
        'options': {'seed': 0, 'safety_margin': 0.01}}
    here = robot.inverse_kinematics(np.array([-0.4764, 0.1395, 0.4332]),
                                    tool_angles=[-np.pi / 2 + 0.05, 0.0])
    with pytest.raises(Exception, match='rpc_joint3'):
        robot.inverse_kinematics(robot.tool_position(here))       # tool down: past d3's limit
    out, start, info = rp.start_from(robot, request, here, 0.01)
    assert info['transfer']
    result = plan(out, robot, start_state=start)
    assert result.ok, result.message
    np.testing.assert_allclose(result.trajectory['positions'][0], here, atol=1e-12)
