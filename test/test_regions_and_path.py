"""Collision regions (section 5.1), FCL geometry and the intermediate-point planner."""
import copy

import numpy as np
import pytest

from rpc_planning.core.io import scenarios as rpc_io
from rpc_planning.core.errors import InvalidInputError
from rpc_planning.core.planning.obstacles import (LINK_HALF_WIDTH, CollisionModel,
                                                  obstacle_from_dict)
from rpc_planning.core.planning.path import WORKSPACE_BOX, plan_path
from rpc_planning.core.planning.pipeline import plan
from rpc_planning.core.planning.regions import JointSpaceCollision, make_region
from rpc_planning.testing import load_scenario

CENTRE = [0.0, 0.3724, 0.3630]
OBSTACLES = {
    'cylinder': {'type': 'cylinder', 'radius': 0.07, 'height': 0.30, 'position': CENTRE},
    'sphere': {'type': 'sphere', 'radius': 0.07, 'position': CENTRE},
    'cube': {'type': 'cube', 'edge': 0.10, 'position': CENTRE},
    'off_axis_box': {'type': 'box', 'size': [0.08, 0.12, 0.2], 'position': [0.18, 0.30, 0.40]},
}
SCENARIOS = [f'case{c}_{o}' for c in (1, 2, 3) for o in ('cylinder', 'sphere', 'cube')]


def points_inside(obstacle, rng, n=2000):
    half = obstacle.size / 2
    pts = obstacle.position + rng.uniform(-half, half, (n, 3))
    return pts[obstacle.contains(pts)]


@pytest.mark.parametrize('name', list(OBSTACLES))
def test_tangent_points_and_p5(name):
    obstacle = obstacle_from_dict(OBSTACLES[name])
    region = make_region(obstacle)
    c = obstacle.position[:2]
    for p in region.tangent_points[:, :2]:
        assert np.linalg.norm(p - c) == pytest.approx(region.radius, abs=1e-12)
        assert np.dot(p, p - c) == pytest.approx(0.0, abs=1e-12)   # radius _|_ tangent line
    angle = np.linspace(0, 2 * np.pi, 100001)
    circle = c + region.radius * np.stack((np.cos(angle), np.sin(angle)), 1)
    nearest = circle[np.argmin(np.linalg.norm(circle, axis=1))]
    np.testing.assert_allclose(region.nearest_point[:2], nearest, atol=1e-5)
    # The sector's edges are the theta1 of P1 and P2 (theta1 = atan2(-x, y)).
    theta = np.sort(np.arctan2(-region.tangent_points[:, 0], region.tangent_points[:, 1]))
    np.testing.assert_allclose(theta, [region.theta1_min, region.theta1_max], atol=1e-12)
    # The parabola passes through P1 and P2: d1 = d2 there (in the horizontal plane).
    d1, d2 = region.focus_directrix_distances(region.tangent_points)
    np.testing.assert_allclose(d1, d2, atol=1e-12)


@pytest.mark.parametrize('name', list(OBSTACLES))
def test_points_inside_obstacles_are_inadmissible(name, rng):
    obstacle = obstacle_from_dict(OBSTACLES[name])
    region = make_region(obstacle)
    inside = points_inside(obstacle, rng)
    assert len(inside) > 100
    for d_rel in (0.0, 0.01, 0.1, 0.5):
        assert not region.admissible(inside, d_rel).any()


@pytest.mark.parametrize('name', list(OBSTACLES))
def test_region_one_agrees_with_fcl(name, rng):
    import fcl
    obstacle = obstacle_from_dict(OBSTACLES[name])
    region = make_region(obstacle)
    model = CollisionModel(None, [obstacle])
    points = obstacle.position + rng.uniform(-obstacle.size, obstacle.size, (600, 3))
    probe = fcl.CollisionObject(fcl.Box(1e-7, 1e-7, 1e-7), fcl.Transform())
    request = fcl.DistanceRequest(enable_signed_distance=True)
    fcl_inside = []
    for p in points:
        probe.setTransform(fcl.Transform(p))
        fcl_inside.append(fcl.distance(probe, model.obstacle_objects[0], request,
                                       fcl.DistanceResult()) < 0)
    from rpc_planning.core.planning.regions import outside_distance
    signed = outside_distance(obstacle, points)
    # FCL (GJK/EPA) is off by up to ~1.4e-4 m on curved surfaces: compare outside a 5e-4 m skin.
    clear = np.abs(signed) > 5e-4
    np.testing.assert_array_equal((signed < 0)[clear], np.array(fcl_inside)[clear])
    # ... and every point FCL puts inside fails the admissibility test.
    assert not region.admissible(points[np.array(fcl_inside)], 0.0).any()


def test_joint_space_ranges_flag_the_arm_through_the_obstacle(robot):
    obstacle = obstacle_from_dict(OBSTACLES['cylinder'])
    rng = np.random.default_rng(4)
    q = rng.uniform(robot.joint_limits[0], robot.joint_limits[1], (20000, 5))
    q[:, 3], q[:, 4] = -np.pi / 2, 0.0
    # Independent geometry: sample the tool axis (tip to wrist) and the arm axis (the wrist
    # back to the column) and test them against the obstacle volume.
    tip = robot.tool_position(q)
    s = np.linspace(0.0, 1.0, 25)[:, None, None]
    wrist = tip + np.array([0.0, 0.0, robot.d5])
    tool_axis = tip + s * (wrist - tip)
    arm_axis = wrist * (1 - s) + s * np.concatenate((0.0 * wrist[:, :2], wrist[:, 2:]), 1)
    hits = obstacle.contains(tool_axis).any(0) | obstacle.contains(arm_axis).any(0)
    flagged = JointSpaceCollision(robot, obstacle).penetration(q) > 0
    assert hits.sum() > 50
    assert flagged[hits].all()                    # every axis collision is flagged
    assert flagged.sum() < 0.3 * len(q)           # and the ranges are not the whole space
    # The inflated ranges are conservative against the FCL link geometry too.
    inflated = JointSpaceCollision(robot, obstacle, inflate=LINK_HALF_WIDTH).penetration(
        q[:3000]) > 0
    clearance = CollisionModel(robot, [obstacle]).clearance(q[:3000])
    assert inflated[clearance < 0].all()


def test_invalid_obstacles_rejected():
    bad = [{'type': 'cone', 'position': CENTRE},
           {'type': 'sphere', 'radius': 0, 'position': CENTRE},
           {'type': 'sphere', 'radius': float('nan'), 'position': CENTRE},
           {'type': 'cube', 'edge': -1, 'position': CENTRE},
           {'type': 'box', 'size': [1, 1], 'position': CENTRE},
           {'type': 'cylinder', 'radius': 0.1, 'position': CENTRE},
           {'type': 'sphere', 'radius': 0.1, 'position': [0, float('inf'), 0]}]
    for entry in bad:
        with pytest.raises(InvalidInputError):
            obstacle_from_dict(entry)


load = load_scenario


@pytest.mark.parametrize('algorithm', ['fma', 'pso', 'ga'])
@pytest.mark.parametrize('scenario', SCENARIOS)
def test_thesis_scenarios_paths_are_collision_free(robot, scenario, algorithm):
    request = load(scenario)
    obstacles = [obstacle_from_dict(o) for o in request['obstacles']]
    start, goal = np.asarray(request['waypoints']['cartesian'])
    result = plan_path(robot, start, goal, obstacles, algorithm=algorithm, seed=0)
    assert result.ok, result.message
    points = result.points
    np.testing.assert_allclose(points[0], start)
    np.testing.assert_allclose(points[-1], goal)
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    np.testing.assert_allclose(steps[:-1], 0.10, rtol=1e-9)       # Eq. 5.7, exact
    assert steps[-1] <= 0.10 * (1 + 1e-3)                          # Eq. 5.6
    assert np.all(points >= WORKSPACE_BOX[0] - 1e-9) and np.all(points <= WORKSPACE_BOX[1] + 1e-9)
    region = make_region(obstacles[0])
    assert region.admissible(points[1:-1], 0.10).all()
    model = CollisionModel(robot, obstacles)
    q = robot.inverse_kinematics(points)
    assert model.clearance(q).min() >= 0
    for a, b in zip(q[:-1], q[1:]):
        assert model.segment_clearance(a, b, n=21) >= 0


def test_path_errors(robot):
    obstacle = obstacle_from_dict(OBSTACLES['sphere'])
    res = plan_path(robot, CENTRE, [0.2, 0.3224, 0.363], [obstacle])
    assert res.status.name == 'START_IN_COLLISION' and 'penetrates obstacle' in res.message
    # A goal in the shadow (Eq. 5.8) that the links reach freely is no longer refused
    # (issue 12); test_paths.py plans it through the pipeline.


@pytest.mark.parametrize('scenario', ['case1_cube', 'case2_cylinder'])
def test_full_plan_with_obstacle_is_collision_free(robot, scenario):
    request = load(scenario)
    result = plan(request, robot)
    assert result.ok, result.message
    assert result.min_clearance_m >= 0
    positions = np.asarray(result.trajectory['positions'])
    model = CollisionModel(robot, [obstacle_from_dict(o) for o in request['obstacles']])
    assert model.clearance(positions).min() >= 0
    only = copy.deepcopy(request)
    only['options']['path_only'] = True
    report = plan(only, robot).report()
    rpc_io.validate(report, 'plan_report.schema.json')
    # With path_only the detour (no stepping steps) comes first; the full plan steps.
    assert 'trajectory' not in report and report['path']['method'] == 'detour'
    assert len(result.path['steps']) >= 1
    for step in result.path['steps']:
        assert {'objective', 'step_length', 'd1', 'd2', 'clearance_point_m',
                'clearance_segment_m'} <= set(step)


def test_rpc_plan_path_only_cli(tmp_path):
    import json
    import subprocess
    import sys
    out = tmp_path / 'path.json'
    proc = subprocess.run([sys.executable, '-m', 'rpc_planning.cli.plan', 'case1_cube',
                           '--path-only', '--out', str(out)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())
    rpc_io.validate(report, 'plan_report.schema.json')
    points = np.asarray(report['path']['points'])
    assert len(points) >= 3 and 'trajectory' not in report
    np.testing.assert_allclose(points[0], [-0.10, 0.3224, 0.2130])
    np.testing.assert_allclose(points[-1], [0.20, 0.3224, 0.5130])
