"""
The safety margin around the request's own obstacles (``options.safety_margin``).

Red team of the closed loop (docs/reliability.md): plans kept clearance >= 0 from the
request's obstacles and no more, and the robot's tracking error took its measured joint
states 1.1-3.95 mm inside them (4 of 99 random trials). The node now plans with a 1 cm
margin: every obstacle is grown by it, less where a waypoint or the start is closer.
Checked here on what is published: the points and the quintics the controller interpolates
between them, against the obstacles as given (python-fcl through ``CollisionModel``).
"""
import math

import numpy as np
import pytest

from rpc_planning.core.planning import replan as rp
from rpc_planning.core.planning.obstacles import CollisionModel, obstacle_from_dict
from rpc_planning.core.planning.pipeline import plan
from rpc_planning.core.planning.waypoints import resolve_waypoints
from rpc_planning.testing import published_clearance, RED_TEAM_SCENE_1014

TOOL_DOWN = [-math.pi / 2, 0.0]
# bench_online.random_scene's scene 1022 with the red team's start (the node prepends it, a
# transfer): planned at margin 0 its trajectory came 0.46 mm to sphere o0, and the measured
# states went 2.19 mm into it.
GRAZED = {
    'waypoints': {'cartesian': [[-0.2767075721327258, 0.14757094582768784, 0.47892815156331414],
                                [-0.0872655590488488, 0.477202872642046, 0.21853189601406908],
                                [0.44666397136764235, 0.1517350847974114, 0.443207360214227]],
                  'tool_angles': TOOL_DOWN},
    'obstacles': [
        {'id': 'o0', 'type': 'sphere', 'radius': 0.04595259336861181,
         'position': [-0.21993165683162164, 0.4351961833345817, 0.35428956832106784]},
        {'id': 'o1', 'type': 'sphere', 'radius': 0.05151108266653491,
         'position': [0.14853242588463866, 0.3171997402623948, 0.3109525200970079]},
        {'id': 'o2', 'type': 'cylinder', 'radius': 0.05015897450533236,
         'height': 0.1253974362633309,
         'position': [0.29829516842315335, 0.29783459544312707, 0.3018679867946576]}]}
# Scene 1014: its first waypoint is 0.3 mm from cylinder o0.
NEXT_TO_WAYPOINT = RED_TEAM_SCENE_1014


def with_margin(request, margin):
    return dict(request, options={'safety_margin': margin})


def test_the_safety_margin_keeps_what_is_published_that_far_from_every_obstacle(robot):
    bare = plan(with_margin(GRAZED, 0.0), robot)
    kept = plan(with_margin(GRAZED, 0.01), robot)
    assert bare.ok and kept.ok, (bare.message, kept.message)
    assert bare.safety_margins_m == [0.0] * 3 and kept.safety_margins_m == [0.01] * 3
    assert kept.report()['safety_margins_m'] == [0.01] * 3
    # Without the margin the published motion grazes o0 (the test can fail) ...
    assert published_clearance(robot, bare, GRAZED['obstacles']).min() < 0.002
    # ... with it every obstacle is at least 1 cm away, and the report's clearance (to the
    # grown obstacles) plus the margin bounds the true one from below.
    true = published_clearance(robot, kept, GRAZED['obstacles'])
    assert true.min() >= 0.01 - 1e-6, true
    assert true.min() >= kept.min_clearance_m + 0.01 - 1e-6
    assert kept.message == 'trajectory planned'


def test_a_waypoint_next_to_an_obstacle_reduces_that_obstacles_margin_only(robot):
    """Per obstacle: the cylinder 0.3 mm from the first waypoint gets none, the others 1 cm."""
    q_way = resolve_waypoints(robot, NEXT_TO_WAYPOINT['waypoints'])
    gap = CollisionModel(robot, [obstacle_from_dict(NEXT_TO_WAYPOINT['obstacles'][0])]) \
        .clearance(q_way[0][None])[0]
    assert 0.0 < gap < rp.MARGIN_FLOOR
    result = plan(with_margin(NEXT_TO_WAYPOINT, 0.01), robot)
    assert result.ok, result.message
    assert result.safety_margins_m == [0.0, 0.01, 0.01]
    assert 'reduced for o0 0.0 mm' in result.message, result.message
    true = published_clearance(robot, result, NEXT_TO_WAYPOINT['obstacles'])
    assert true[0] >= 0.0 and min(true[1:]) >= 0.01 - 1e-6, true


def test_the_default_plan_keeps_the_thesis_constraint(robot):
    """plan() without the option: margin 0 (clearance >= 0, Eq. 5.52-5.54), as before."""
    default = plan(dict(GRAZED), robot)
    bare = plan(with_margin(GRAZED, 0.0), robot)
    assert default.ok and default.safety_margins_m == [0.0] * 3
    assert default.objective['value'] == bare.objective['value']


def test_obstacle_margins_keep_every_configuration_outside_the_grown_obstacles(robot, rng):
    """
    Random cubes, cylinders and spheres next to case 2's start and goal.

    Each margin is at most the one asked, the grown obstacle leaves every configuration
    MARGIN_FLOOR clear (FCL on the grown solid), and an obstacle far enough (its farthest
    surface point moves GROWTH_REACH times the margin) keeps the whole margin.
    """
    cartesian = [[-0.2, 0.3224, 0.363], [0.2, 0.3224, 0.363]]
    both = np.array([robot.inverse_kinematics(np.asarray(p)) for p in cartesian])
    rots, poss = robot.joint_frames(both[0])
    kinds = {'cube': 0, 'cylinder': 0, 'sphere': 0}
    reduced = full = 0
    for _ in range(150):
        centre = poss[int(rng.integers(3, 6))] + rng.normal(size=3) * 0.04
        size = float(rng.uniform(0.015, 0.05))
        kind = str(rng.choice(list(kinds)))
        obstacle = {'cube': {'type': 'cube', 'edge': size},
                    'cylinder': {'type': 'cylinder', 'radius': size / 2, 'height': size},
                    'sphere': {'type': 'sphere', 'radius': size / 2}}[kind]
        obstacle['position'] = centre.tolist()
        plain = float(CollisionModel(robot, [obstacle_from_dict(obstacle)])
                      .clearance(both).min())
        if plain <= rp.MARGIN_FLOOR or np.hypot(*centre[:2]) < 0.1:
            continue
        kinds[kind] += 1
        (margin,) = rp.obstacle_margins(robot, [obstacle], both, 0.01)
        assert 0.0 <= margin <= 0.01
        if margin > 0:
            bigger = obstacle_from_dict(rp.grown(obstacle, margin))
            assert bigger.leaves_base_axis
            assert CollisionModel(robot, [bigger]).clearance(both).min() >= \
                rp.MARGIN_FLOOR - 1e-9, obstacle
        if plain >= rp.GROWTH_REACH[kind] * 0.01 + rp.MARGIN_FLOOR:
            assert margin == 0.01
            full += 1
        else:
            reduced += margin < 0.01
    assert min(kinds.values()) >= 20 and full >= 20 and reduced >= 15, (kinds, full, reduced)


@pytest.mark.parametrize('kind', ['cube', 'cylinder', 'sphere'])
def test_growth_reach_bounds_how_far_the_surface_moves(kind):
    """A point at distance d from the obstacle is at least d - reach * m from it grown by m."""
    rng = np.random.default_rng(5)
    obstacle = {'cube': {'type': 'cube', 'edge': 0.04},
                'cylinder': {'type': 'cylinder', 'radius': 0.02, 'height': 0.04},
                'sphere': {'type': 'sphere', 'radius': 0.02}}[kind]
    obstacle['position'] = [0.0, 0.3, 0.3]
    margin = 0.01
    bigger = rp.grown(obstacle, margin)
    reach = rp.GROWTH_REACH[kind] * margin
    directions = rng.normal(size=(400, 3))
    probes = np.array(obstacle['position']) + 0.06 * directions / np.linalg.norm(
        directions, axis=1, keepdims=True)
    moved = [_point_distance(obstacle, p) - _point_distance(bigger, p) for p in probes]
    assert max(moved) <= reach + 1e-12
    # Tight: straight out from a cube's corner, a cylinder's rim, the surface moves by reach.
    (corner,) = _corner_probes(obstacle)
    assert _point_distance(obstacle, corner) - _point_distance(bigger, corner) == \
        pytest.approx(reach, rel=1e-9)


def _point_distance(obstacle, point):
    """Exact distance from a point to a sphere, an axis-aligned cube or a vertical cylinder."""
    offset = point - np.array(obstacle['position'])
    if obstacle['type'] == 'sphere':
        return max(np.linalg.norm(offset) - obstacle['radius'], 0.0)
    if obstacle['type'] == 'cube':
        return float(np.linalg.norm(np.maximum(np.abs(offset) - obstacle['edge'] / 2, 0.0)))
    radial = max(np.hypot(offset[0], offset[1]) - obstacle['radius'], 0.0)
    return float(np.hypot(radial, max(abs(offset[2]) - obstacle['height'] / 2, 0.0)))


def _corner_probes(obstacle):
    """Points straight out from a cube's corner, a cylinder's rim, a sphere's surface."""
    centre = np.array(obstacle['position'])
    if obstacle['type'] == 'cube':
        diagonal = np.ones(3) / math.sqrt(3.0)
        return [centre + diagonal * (obstacle['edge'] / 2 * math.sqrt(3.0) + 0.05)]
    if obstacle['type'] == 'cylinder':
        rim = np.array([obstacle['radius'], 0.0, obstacle['height'] / 2])
        return [centre + rim + np.array([1.0, 0.0, 1.0]) / math.sqrt(2.0) * 0.05]
    return [centre + np.array([0.0, 0.0, obstacle['radius'] + 0.05])]


def test_a_failure_with_a_margin_says_that_a_smaller_one_may_plan(robot):
    """INFEASIBLE or PLANNING_FAILED with grown obstacles names the margin (what to change)."""
    from rpc_planning.core.errors import Status
    from rpc_planning.core.planning.options import PlanOptions
    from rpc_planning.core.planning.pipeline import PlanContext
    context = PlanContext(robot=robot, options=PlanOptions.from_dict({'safety_margin': 0.01}),
                          started=0.0)
    context.obstacles = [obstacle_from_dict(o, i) for i, o in enumerate(GRAZED['obstacles'])]
    context.safety_margins = [0.01, 0.01, 0.004]
    for status in (Status.INFEASIBLE, Status.PLANNING_FAILED):
        message = context.result(status, 'no trajectory').message
        assert 'safety_margin 10.0 mm; a smaller one may plan' in message, message
    assert context.result(Status.GOAL_IN_COLLISION, 'goal').message == 'goal'
    assert 'reduced for o2 4.0 mm' in context.result(Status.OK, 'trajectory planned').message
    context.safety_margins = [0.0] * 3
    assert context.result(Status.INFEASIBLE, 'no trajectory').message == 'no trajectory'
