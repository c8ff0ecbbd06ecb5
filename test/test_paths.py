"""
Path planning under the geometric validity rule (issue 12).

The checker against python-fcl, start/goal verdicts, the fallback, joint-space paths, many
waypoints and obstacles.

Every OK path is re-checked by ``dense_check``: the exact all-pairs FCL clearance of
``CollisionModel.clearance`` (not the planner's bounded checker) along the straight tool-tip
line and along the joint-space interpolation of every segment, at samples no more than 5 mm
apart for the tool tip, the wrist and the arm (measured by forward kinematics).
"""
import numpy as np
import pytest
from hypothesis import HealthCheck, event, example, given, settings, strategies as st

from rpc_planning.core.planning.obstacles import LINK_GEOMETRY, CollisionModel, obstacle_from_dict
from rpc_planning.core.planning.path import plan_path
from rpc_planning.core.planning.path_detour import detour
from rpc_planning.core.planning.path_search import plan_waypoint_path
from rpc_planning.core.planning.pipeline import plan
from rpc_planning.core.planning.regions import make_region
from rpc_planning.core.planning.validity import LEVERS, WORKSPACE_BOX, ValidityChecker, \
    in_box
from rpc_planning.core.planning.warm import reuse_path, warm_start_from

SPACING = 0.005

# Random scene 66 of bench_paths.py (seed 2026): a box and a sphere on the segment, far
# apart. The start lies in the sphere's shadow region, so no point of the first sphere passes
# the region test (stepping is blocked), and no single via point clears both (the detour
# fails): the OMPL fallback plans it.
BLOCKED = {
    'obstacles': [{'id': 'box_0', 'type': 'box', 'size': [0.03591, 0.1129, 0.14698],
                   'position': [0.22011, 0.21483, 0.46915]},
                  {'id': 'sphere_1', 'type': 'sphere', 'radius': 0.06618,
                   'position': [-0.20472, 0.19223, 0.39214]}],
    'start': [-0.3449, 0.2472, 0.4093], 'goal': [0.3531, 0.215, 0.4838]}


def _fine(robot, q_a, q_b):
    """Joint-space samples from q_a to q_b with every tracked point moving <= SPACING."""
    n = 2
    while True:
        q = q_a + np.linspace(0.0, 1.0, n)[:, None] * (q_b - q_a)
        _, poss = robot.joint_frames(q)
        tip = robot.tool_position(q)
        moved = max(np.linalg.norm(np.diff(tip, axis=0), axis=1).max(),
                    np.linalg.norm(np.diff(poss[2], axis=0), axis=-1).max(),
                    np.linalg.norm(np.diff(poss[3], axis=0), axis=-1).max())
        if moved <= SPACING:
            return q
        n = 2 * n


def dense_check(robot, obstacles, points=None, joint=None, tool_angles=None, box=WORKSPACE_BOX):
    """Smallest exact clearance (m) of a path; -inf if a sample leaves the box or limits."""
    model = CollisionModel(robot, obstacles)
    if joint is None:
        points = np.asarray(points, float)
        joint = robot.inverse_kinematics(points, tool_angles=tool_angles, check=False)
    joint = np.asarray(joint, float)
    samples = []
    for i in range(len(joint) - 1):
        if points is not None:
            a, b = points[i], points[i + 1]
            line = a + np.linspace(0, 1, int(np.ceil(np.linalg.norm(b - a) / SPACING)) + 1
                                   )[:, None] * (b - a)
            if not np.all((line >= box[0] - 1e-9) & (line <= box[1] + 1e-9)):
                return -np.inf
            samples.append(robot.inverse_kinematics(line, tool_angles=tool_angles, check=False))
        samples.append(_fine(robot, joint[i], joint[i + 1]))
    q = np.concatenate(samples)
    if not robot.within_limits(q).all():
        return -np.inf
    return float(model.clearance(q).min())


def request(waypoints, obstacles, **options):
    return {'waypoints': {'cartesian': [list(map(float, p)) for p in waypoints]},
                'obstacles': obstacles, 'options': dict(path_only=True, **options)}


def random_obstacles(rng, n, around, scale=1.0):
    kinds = ('cylinder', 'sphere', 'cube', 'box')
    out = []
    for i in range(n):
        kind = kinds[rng.integers(4)]
        entry = {'id': f'{kind}_{i}', 'type': kind,
                     'position': [float(v) for v in around[i % len(around)] +
                               rng.normal(0, 0.04, 3)]}
        if kind == 'cylinder':
            entry.update(radius=scale * float(rng.uniform(0.02, 0.06)),
                         height=scale * float(rng.uniform(0.05, 0.25)))
        elif kind == 'sphere':
            entry.update(radius=scale * float(rng.uniform(0.02, 0.06)))
        elif kind == 'cube':
            entry.update(edge=scale * float(rng.uniform(0.04, 0.10)))
        else:
            entry.update(size=[scale * float(v) for v in rng.uniform(0.03, 0.12, 3)])
        if np.hypot(*entry['position'][:2]) > 0.12:       # off the base axis
            out.append(entry)
    return out


# --- the checker ---------------------------------------------------------------------------

def test_checker_kernels_match_the_robot_model(robot, rng):
    checker = ValidityChecker(robot, [])
    lower, upper = robot.joint_limits
    q = rng.uniform(lower, upper, (300, 5))
    rots, poss = robot.joint_frames(q)
    fast_rots, fast_poss = checker.frames(q)
    np.testing.assert_allclose(fast_rots, rots[:5], atol=1e-12)
    np.testing.assert_allclose(fast_poss, poss[:5], atol=1e-12)
    points = robot.tool_position(q)
    np.testing.assert_allclose(checker.ik(points), robot.inverse_kinematics(
        points, check=False), atol=1e-12)


def test_levers_bound_every_link_point_displacement(robot, rng):
    """Conservative advancement relies on |dp| <= |dq| . LEVERS for every link point."""
    lower, upper = robot.joint_limits
    qa = rng.uniform(lower, upper, (2000, 5))
    qb = np.clip(qa + rng.normal(0, 0.05, (2000, 5)), lower, upper)
    ra, pa = robot.joint_frames(qa)
    rb, pb = robot.joint_frames(qb)
    bound = np.abs(qb - qa) @ LEVERS
    for i, geom in enumerate(LINK_GEOMETRY):
        if geom is None:
            continue
        kind, dims, offset = geom
        # Corners of the primitive's bounding box (rigidly attached, a superset of its points).
        half = {'box': lambda d: np.asarray(d) / 2,
                'cylinder': lambda d: np.array([d[0], d[0], d[1] / 2]),
                'sphere': lambda d: np.full(3, d[0])}[kind](dims)
        corners = offset + half * np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1)
                                            for z in (-1, 1)])
        moved = np.linalg.norm((pb[i][:, None] + np.einsum('nij,kj->nki', rb[i], corners)) -
                               (pa[i][:, None] + np.einsum('nij,kj->nki', ra[i], corners)),
                               axis=-1).max(axis=1)
        assert np.all(moved <= bound + 1e-12), (i, float((moved - bound).max()))


def test_checker_agrees_with_exact_fcl(robot, rng):
    entries = random_obstacles(rng, 8, [np.array([0.0, 0.35, 0.45]),
                                        np.array([0.2, 0.3, 0.35])])
    obstacles = [obstacle_from_dict(e, i) for i, e in enumerate(entries)]
    model = CollisionModel(robot, obstacles)
    checker = ValidityChecker(robot, obstacles, model)
    points = rng.uniform(WORKSPACE_BOX[0], WORKSPACE_BOX[1], (400, 3))
    q = robot.inverse_kinematics(points, check=False)
    inside_limits = robot.within_limits(q)
    expected = inside_limits.copy()
    expected[inside_limits] = model.clearance(q[inside_limits]) >= 0
    assert 20 < expected.sum() < 380          # both verdicts occur
    np.testing.assert_array_equal(checker.points_valid(points), expected)
    exact = model.clearance(q[inside_limits])
    np.testing.assert_allclose(checker.clearance(q[inside_limits]), exact, rtol=0, atol=1e-12)
    assert checker.min_clearance(q[inside_limits]) == pytest.approx(exact.min(), abs=1e-12)
    # With a margin, the verdict is clearance >= margin.
    strict = ValidityChecker(robot, obstacles, model, margin=0.02)
    expected = inside_limits.copy()
    expected[inside_limits] = model.clearance(q[inside_limits]) >= 0.02
    np.testing.assert_array_equal(strict.points_valid(points), expected)


def test_segment_check_matches_the_dense_check(robot, rng):
    obstacles = [obstacle_from_dict(e, i) for i, e in enumerate(
        random_obstacles(rng, 4, [np.array([0.0, 0.33, 0.40])]))]
    checker = ValidityChecker(robot, obstacles)
    agree = checked = 0
    while checked < 60:
        a, b = rng.uniform(WORKSPACE_BOX[0], WORKSPACE_BOX[1], (2, 3))
        if not checker.points_valid(np.array([a, b])).all():
            continue
        checked += 1
        # The planner's rule is at least as strict as the independent 5 mm check.
        if checker.segment_valid(a, b):
            assert dense_check(robot, obstacles, [a, b]) >= 0
            agree += 1
    assert 5 < agree < 60


# --- start and goal verdicts -----------------------------------------------------------------

def test_goal_in_the_thesis_shadow_but_free_is_planned(robot):
    sphere = {'id': 'ball', 'type': 'sphere', 'radius': 0.07, 'position': [0.0, 0.3724, 0.363]}
    start, goal = [-0.2, 0.3224, 0.363], [0.0, 0.47, 0.363]
    region = make_region(obstacle_from_dict(sphere))
    assert not region.admissible(np.array(goal), 0.0)              # in the shadow (Eq. 5.8)
    assert dense_check(robot, [obstacle_from_dict(sphere)], [goal, goal]) >= 0   # but free
    result = plan(request([start, goal], [sphere]), robot)
    assert result.ok, result.message
    points = np.asarray(result.path['points'])
    np.testing.assert_allclose(points[[0, -1]], [start, goal])
    assert dense_check(robot, [obstacle_from_dict(sphere)], points) >= 0
    assert result.path['method'] in ('straight', 'detour', 'sphere_stepping',
                                     'sphere_stepping+backtrack', 'ompl:RRTConnect')
    # The thesis planner no longer refuses it either (the geometry decides); it may fail.
    assert plan_path(robot, start, goal, [obstacle_from_dict(sphere)]).status.name != \
        'GOAL_IN_COLLISION'


@pytest.mark.parametrize('end', ['start', 'goal'])
def test_penetrating_end_is_refused_naming_obstacle_link_and_depth(robot, end):
    crate = {'id': 'crate', 'type': 'box', 'size': [0.12, 0.12, 0.12],
             'position': [0.15, 0.35, 0.40]}
    free, inside = [-0.2, 0.3, 0.4], [0.15, 0.35, 0.40]
    waypoints = [inside, free] if end == 'start' else [free, inside]
    result = plan(request(waypoints, [crate]), robot)
    assert result.status.name == f'{end.upper()}_IN_COLLISION'
    model = CollisionModel(robot, [obstacle_from_dict(crate)])
    depth = -float(model.clearance(robot.inverse_kinematics(np.array(inside))))
    assert depth > 0
    assert "'crate'" in result.message and f'{depth:.4f} m' in result.message
    assert 'tool' in result.message            # the tool reaches into the crate
    # plan_path (the thesis planner) gives the same verdict.
    res = plan_path(robot, *map(np.array, waypoints), [obstacle_from_dict(crate)])
    assert res.status.name == f'{end.upper()}_IN_COLLISION' and "'crate'" in res.message


def test_touching_is_not_a_collision(robot):
    """A goal whose tool is 1 mm from an obstacle is free: no collision verdict."""
    goal = np.array([0.1, 0.35, 0.40])
    q = robot.inverse_kinematics(goal)
    rots, poss = robot.joint_frames(q)
    tip = robot.tool_position(q)
    # A sphere beside the tool cylinder (radius 0.015 m), 1 mm away from its surface.
    centre = tip + np.array([0.015 + 0.03 + 0.001, 0.0, 0.05])
    sphere = {'id': 'near', 'type': 'sphere', 'radius': 0.03, 'position': centre.tolist()}
    clearance = CollisionModel(robot, [obstacle_from_dict(sphere)]).clearance(q)
    assert 0 < clearance < 0.002
    result = plan(request([[-0.2, 0.3, 0.4], goal], [sphere]), robot)
    assert result.ok, result.message


# --- completeness ----------------------------------------------------------------------------

def test_blocked_stepping_is_solved_by_the_fallback(robot, monkeypatch):
    obstacles = [obstacle_from_dict(e) for e in BLOCKED['obstacles']]
    start, goal = np.array(BLOCKED['start']), np.array(BLOCKED['goal'])
    thesis = plan_path(robot, start, goal, obstacles)
    assert thesis.status.name == 'PLANNING_FAILED' and 'no feasible point' in thesis.message
    checker = ValidityChecker(robot, obstacles)
    assert not checker.segment_valid(start, goal)
    assert detour(checker, start, goal, depth=1) is None       # no single via point either
    # Two via points do it (path_detour.detour's second level).
    result = plan(request([start, goal], BLOCKED['obstacles']), robot)
    assert result.ok and result.path['method'] == 'detour', result.message
    assert len(result.path['stepping_points'][0]) == 4
    assert dense_check(robot, obstacles, result.path['points']) >= 0
    # Without the detour search the complete fallback, OMPL, solves it.
    from rpc_planning.core.planning import path_search
    monkeypatch.setattr(path_search, 'detour', lambda *args, **kwargs: None)
    result = plan(request([start, goal], BLOCKED['obstacles']), robot)
    assert result.ok, result.message
    assert result.path['method'] == 'ompl:RRTConnect'
    timing = result.path['timing']
    assert timing['fallback_s'] > 0 and set(timing) == {'straight_s', 'detour_s', 'stepping_s',
                                                         'fallback_s', 'smoothing_s'}
    points = np.asarray(result.path['points'])
    assert len(points) >= 3 and dense_check(robot, obstacles, points) >= 0
    # Smoothed: no longer than the raw RRTConnect path.
    raw = np.asarray(result.path['stepping_points'][0])
    length = np.linalg.norm(np.diff(points, axis=0), axis=1).sum()
    assert length <= np.linalg.norm(np.diff(raw, axis=0), axis=1).sum() + 1e-9


def test_fallback_smoothing_keeps_every_segment_valid(robot):
    """
    Random scene 88 of bench_paths.py: an OMPL-simplified path is never returned invalid.

    OMPL's simplifier returned a path whose first piece fails the joint-space part of the
    rule; the planner re-checks it.
    """
    entries = [{'id': 'sphere_0', 'type': 'sphere', 'radius': 0.02409,
                    'position': [-0.27731, 0.30087, 0.43017]},
               {'id': 'box_1', 'type': 'box', 'size': [0.14505, 0.04678, 0.12629],
                    'position': [-0.18998, 0.28210, 0.35678]},
               {'id': 'box_2', 'type': 'box', 'size': [0.10371, 0.04881, 0.04030],
                    'position': [-0.25379, 0.30456, 0.44576]}]
    start, goal = [-0.35821, 0.32030, 0.43098], [-0.18088, 0.19770, 0.41355]
    obstacles = [obstacle_from_dict(e) for e in entries]
    for _ in range(3):                    # OMPL's generator moves on between calls
        result = plan(request([start, goal], entries), robot)
        assert result.ok, result.message
        assert dense_check(robot, obstacles, result.path['points']) >= 0


def test_ompl_simplified_path_keeps_only_the_vertices_its_segments_need(robot):
    """
    Scene repair_013 of bench_repairs.py at the node's 1 cm margin: a cube on the segment.

    The OMPL fallback plans it; OMPL's partial shortcut turned the 3-point smoothed path into
    13 points (0.528 -> 0.477 m), 12 intervals with no feasible start for the trajectory stage
    (0.9 s of PSO). ``ompl_simplify`` shortcuts its result again: 4 points, the plan OK and
    clear of the cube by the margin.
    """
    entries = [{'id': 'o0', 'type': 'cube', 'edge': 0.07397640074166267,
                'position': [-0.14839843921115178, 0.18826178987776737, 0.3523119075540095]}]
    start = [-0.23513545087577914, 0.14726326841615428, 0.3208719086874615]
    goal = [0.133016441914139, 0.3591489652332996, 0.355132059792029]
    result = plan({'waypoints': {'cartesian': [start, goal], 'tool_angles': [-np.pi / 2, 0.0]},
                   'obstacles': entries, 'options': {'seed': 0, 'safety_margin': 0.01}}, robot)
    assert result.ok, result.message
    assert result.path['method'] == 'ompl:RRTConnect'
    points = np.asarray(result.path['points'])
    assert 3 <= len(points) <= 5
    raw = np.asarray(result.path['stepping_points'][0])
    length = np.linalg.norm(np.diff(points, axis=0), axis=1).sum()
    assert length <= np.linalg.norm(np.diff(raw, axis=0), axis=1).sum() + 1e-9
    clearance = dense_check(robot, [obstacle_from_dict(e) for e in entries], points,
                            tool_angles=[-np.pi / 2, 0.0])
    assert clearance >= 0.01 - 1e-6, clearance


#: Scene repair_099 of bench_repairs.py: the start 3 mm below the workspace box (z 0.2100 <
#: 0.213), a cube and a cylinder in the way.
START_BELOW_THE_BOX = {
    'obstacles': [{'id': 'o0', 'type': 'cylinder', 'radius': 0.023300484355412102,
                   'height': 0.046600968710824205,
                   'position': [-0.014295747601408445, 0.3725923008320604, 0.3823421767243028]},
                  {'id': 'o1', 'type': 'cube', 'edge': 0.05423801882462675,
                   'position': [0.043835145575032944, 0.37862209765975074, 0.2982969436085937]}],
    'waypoints': {'cartesian': [[0.11230057979918079, 0.40241656419043703, 0.21001331392120123],
                                [-0.05744029098568089, 0.4001234370495367, 0.4755067235820848]],
                  'tool_angles': [-np.pi / 2, 0.0]}}


def test_a_start_outside_the_workspace_box_is_planned_from(robot):
    """
    The robot is where it is: a start 3 mm below the box plans (it was PLANNING_FAILED).

    Every state of the path stage was invalid at the start (outside the box), so stepping was
    "blocked" there and OMPL refused its start state at once. The checker's box grows to
    contain the start (``ValidityChecker.contain_start``, MoveIt's FixWorkspaceBounds); the
    path's other points lie in that box, the trajectory clears the grown obstacles.
    """
    start = np.asarray(START_BELOW_THE_BOX['waypoints']['cartesian'][0])
    assert start[2] < WORKSPACE_BOX[0, 2]
    request = dict(START_BELOW_THE_BOX, options={'seed': 0, 'safety_margin': 0.01})
    result = plan(request, robot)
    assert result.ok, result.message
    points = np.asarray(result.path['points'])
    np.testing.assert_allclose(points[0], start, atol=1e-12)
    grown = np.array([np.minimum(WORKSPACE_BOX[0], start), WORKSPACE_BOX[1]])
    assert np.all((points >= grown[0] - 1e-9) & (points <= grown[1] + 1e-9))
    clearance = dense_check(robot, [obstacle_from_dict(e) for e in request['obstacles']],
                            points, tool_angles=[-np.pi / 2, 0.0], box=grown)
    assert clearance >= 0.01 - 1e-6, clearance
    # Only the axis the start leaves the box on grows, to the start's coordinate.
    checker = ValidityChecker(robot, [])
    checker.contain_start(start)
    np.testing.assert_array_equal(checker.box, grown)
    checker.contain_start(WORKSPACE_BOX.mean(axis=0))     # inside: nothing grows
    np.testing.assert_array_equal(checker.box, grown)
    # A replan spliced on while the tool is still below the box reuses the path (the same
    # grown box in warm.reuse_path; it planned anew before).
    splice = 0.01
    state = result.spline.evaluate(np.array([[splice]]), 0)[0, 0, 0]
    assert robot.tool_position(state)[2] < WORKSPACE_BOX[0, 2]
    collision = CollisionModel(robot, [obstacle_from_dict(e) for e in request['obstacles']])
    assert reuse_path(robot, collision, warm_start_from(result, splice), state,
                      points[-1]) is not None
    # A goal between the start and the box is inside the grown box, but still outside the
    # thesis box: INVALID_GOAL, as before.
    gap = [0.25, 0.35, 0.5 * (start[2] + WORKSPACE_BOX[0, 2])]
    assert in_box(gap, grown)[0] and not in_box(gap)[0]
    refused = plan(dict(request, waypoints=dict(request['waypoints'], cartesian=[
        start.tolist(), gap])), robot)
    assert refused.status.name == 'INVALID_GOAL', refused.message
    assert 'outside the workspace box' in refused.message


def test_thesis_scenes_keep_the_thesis_stepping(robot):
    """
    In a full plan, stepping scenes keep their raw thesis points (before the detour search).

    A full plan constrains the trajectory by the thesis' joint-space ranges, so its path
    stage tries the thesis' sphere stepping first; the case 1 and 2 cubes step (Eq. 5.7:
    steps of R = 0.10 m). With path_only the geometry alone judges, and the detour comes
    first: shorter, valid, through a single via point.
    """
    from rpc_planning.core.io import scenarios as rpc_io
    import yaml
    for c in (1, 2):
        with open(rpc_io.scenario_path(f'case{c}_cube'), encoding='utf-8') as stream:
            req = yaml.safe_load(stream)
        obstacles = [obstacle_from_dict(o) for o in req['obstacles']]
        waypoints = {'cartesian': req['waypoints']['cartesian']}
        q_way = robot.inverse_kinematics(np.asarray(waypoints['cartesian']))
        options = {'step_radius': 0.10, 'd_rel': 0.10, 'seed': 0}
        checker = ValidityChecker(robot, obstacles)
        checker.use_joint_ranges(robot, obstacles)              # as pipeline's full plan
        path, _, failure = plan_waypoint_path(robot, checker, waypoints, q_way, obstacles,
                                              options)
        assert failure is None and path['method'] == 'sphere_stepping'
        raw = np.asarray(path['stepping_points'][0])
        np.testing.assert_allclose(np.linalg.norm(np.diff(raw, axis=0), axis=1)[:-1], 0.10,
                                   atol=1e-9)                          # Eq. 5.7
        assert dense_check(robot, obstacles, path['points']) >= 0
        req['options']['path_only'] = True
        short = plan(req, robot)
        assert short.ok and short.path['method'] == 'detour'
        assert dense_check(robot, obstacles, short.path['points']) >= 0
        length = [np.linalg.norm(np.diff(p, axis=0), axis=1).sum()
                  for p in (path['points'], short.path['points'])]
        assert length[1] < length[0]


def test_joint_space_request_with_obstacles_gets_a_collision_free_path(robot):
    q_a = robot.inverse_kinematics(np.array([-0.25, 0.33, 0.40]))
    q_b = robot.inverse_kinematics(np.array([0.25, 0.33, 0.40]))
    wall = {'id': 'wall', 'type': 'box', 'size': [0.06, 0.20, 0.35], 'position': [0.0, 0.36, 0.42]}
    obstacles = [obstacle_from_dict(wall)]
    assert dense_check(robot, obstacles, joint=[q_a, q_b]) < 0     # straight joint path hits
    req = {'waypoints': {'joint': [q_a.tolist(), q_b.tolist()]}, 'obstacles': [wall],
               'options': {'path_only': True}}
    result = plan(req, robot)
    assert result.ok, result.message
    assert result.path['method'] == 'ompl:RRTConnect'
    joint = np.asarray(result.path['joint'])
    np.testing.assert_allclose(joint[[0, -1]], [q_a, q_b])
    assert len(joint) >= 3 and dense_check(robot, obstacles, joint=joint) >= 0


def test_many_waypoints_and_64_obstacles_near_base_and_edges(robot):
    rng = np.random.default_rng(7)
    waypoints = np.array([[-0.35, 0.20, 0.30], [-0.10, 0.45, 0.48], [0.20, 0.40, 0.30],
                          [0.40, 0.25, 0.50], [0.05, 0.20, 0.45], [-0.30, 0.35, 0.25]])
    # Clutter on the legs, near the base axis and at the workspace box's faces.
    around = [a + s * (b - a) for a, b in zip(waypoints[:-1], waypoints[1:])
              for s in (0.3, 0.6)]
    around += [np.array([0.0, 0.15, 0.3]), np.array([0.1, 0.14, 0.5]),
               np.array([0.48, 0.3, 0.4]), np.array([-0.45, 0.5, 0.50]),
               np.array([0.0, 0.52, 0.22])]
    entries = []
    while len(entries) < 64:
        for e in random_obstacles(rng, 64, around, scale=0.5):
            e['id'] = f"{e['id']}_{len(entries)}"
            obstacle = obstacle_from_dict(e)
            free = CollisionModel(robot, [obstacle]).clearance(
                robot.inverse_kinematics(waypoints)).min() > 0
            if free and len(entries) < 64:
                entries.append(e)
    # 10 s for the fallback per leg: wall-clock budgets shrink on a loaded machine.
    result = plan(request(waypoints, entries, time_budget_s=10.0), robot)
    assert result.ok, result.message
    points = np.asarray(result.path['points'])
    for p in waypoints:                         # every waypoint is on the path, in order
        assert np.min(np.linalg.norm(points - p, axis=1)) < 1e-9
    obstacles = [obstacle_from_dict(e, i) for i, e in enumerate(entries)]
    assert dense_check(robot, obstacles, points) >= 0
    # No cycling: the path stays within a few times the waypoint polyline.
    polyline = np.linalg.norm(np.diff(waypoints, axis=0), axis=1).sum()
    assert np.linalg.norm(np.diff(points, axis=0), axis=1).sum() < 3 * polyline
    assert len(result.path['leg_methods']) == len(waypoints) - 1


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2 ** 31 - 1), n_obstacles=st.integers(1, 6))
@example(seed=2978, n_obstacles=4)     # sampled-valid segments that grazed between samples
@example(seed=61, n_obstacles=4)       # (validity_batch.continuous_valid)
def test_random_multi_obstacle_scenes_give_valid_paths_or_clear_refusals(robot, seed,
                                                                          n_obstacles):
    rng = np.random.default_rng(seed)
    while True:                           # reachable ends (obstacles may still cover them)
        start, goal = rng.uniform(WORKSPACE_BOX[0], WORKSPACE_BOX[1], (2, 3))
        if robot.within_limits(robot.inverse_kinematics(np.array([start, goal]),
                                                        check=False)).all():
            break
    entries = random_obstacles(rng, n_obstacles, [start + s * (goal - start)
                                                  for s in (0.3, 0.5, 0.7)])
    result = plan(request([start, goal], entries), robot)     # never raises
    obstacles = [obstacle_from_dict(e, i) for i, e in enumerate(entries)]
    q = robot.inverse_kinematics(np.array([start, goal]), check=False)
    event(result.status.name)
    if result.ok:
        points = np.asarray(result.path['points'])
        np.testing.assert_allclose(points[[0, -1]], [start, goal])
        assert dense_check(robot, obstacles, points) >= 0
    elif result.status.name in ('START_IN_COLLISION', 'GOAL_IN_COLLISION'):
        index = 0 if result.status.name == 'START_IN_COLLISION' else 1
        assert CollisionModel(robot, obstacles).clearance(q[index]) < 0      # never false
    else:
        assert result.status.name in ('UNREACHABLE', 'INVALID_GOAL', 'PLANNING_FAILED',
                                      'INVALID_INPUT'), result.message
        assert result.message
