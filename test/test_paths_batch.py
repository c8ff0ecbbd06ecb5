"""
The compiled segment checks and distance bounds of the validity rule (issue 12).

``_validity_kernel`` settles most samples by lower bounds of the link-obstacle distances
(capsules, prisms, the obstacles' own solids) and sure contacts; these tests hold them
against python-fcl's exact distances, and the batched segment verdicts
(``validity_batch``) against the sample-by-sample check of ``ValidityChecker.configs_valid``.
"""
import numpy as np

from rpc_planning.core.planning.obstacles import CollisionModel, obstacle_from_dict
from rpc_planning.core.planning.path_detour import detour, tighten
from rpc_planning.core.planning.validity import LEVERS, WORKSPACE_BOX, ValidityChecker
from rpc_planning.core.planning.validity_batch import continuous_valid, first_valid_group, \
    path_clearances, segment_clearances, segments_valid
from test_paths import dense_check, random_obstacles

CENTRES = [np.array([0.0, 0.35, 0.45]), np.array([0.2, 0.3, 0.35]),
           np.array([-0.25, 0.25, 0.30])]


def test_bounds_never_exceed_the_fcl_distance(robot, rng):
    """Every bound <= FCL's signed distance; -inf (a sure contact) only where FCL < 0."""
    checked = contacts = tight = 0
    for trial in range(12):
        obstacles = [obstacle_from_dict(e, i) for i, e in
                     enumerate(random_obstacles(rng, 6, CENTRES))]
        checker = ValidityChecker(robot, obstacles)
        q = checker.ik(rng.uniform(WORKSPACE_BOX[0], WORKSPACE_BOX[1], (150, 3)))
        if trial % 2:            # other tool angles: capsules and tilted prisms as well
            q[:, 3:] = rng.uniform(robot.joint_limits[0][3:], robot.joint_limits[1][3:],
                                   (150, 2))
        rots, poss = checker.frames(q)
        # The verdicts' bounds (refined below the margin 0) and the clearances' (refined
        # below an upper estimate of the clearance, group_clearances) on alternate trials.
        bound = checker._lower_bounds(rots, poss, None if trial % 4 < 2 else 0.05)
        frames_rots, frames_poss = robot.joint_frames(q)
        for n, j, k in np.argwhere(bound < 0.03):
            exact = checker.collision.pair_distance(j, k, frames_rots[:, n], frames_poss[:, n])
            assert bound[n, j, k] <= exact + 1e-9, (n, j, k, bound[n, j, k], exact)
            if bound[n, j, k] == -np.inf:
                assert exact < 0
                contacts += 1
            elif exact > 0:
                tight += exact - bound[n, j, k] < 0.005
            checked += 1
    assert checked > 500 and contacts > 20 and tight > 100


def _reference_segment_valid(checker, a, b):
    """Check segment_valid's samples one by one (configs_valid), the reference verdict."""
    points = a + checker._samples(np.linalg.norm(b - a)) * (b - a)
    if not checker.inside_box(points).all():
        return False
    q_line = checker.ik(points)
    q = np.concatenate([q_line, checker.joint_samples(q_line[0], q_line[-1])])
    return bool(checker.configs_valid(q).all())


def test_batched_segment_verdicts_match_the_sample_by_sample_check(robot, rng):
    verdicts = []
    for _ in range(6):
        obstacles = [obstacle_from_dict(e, i) for i, e in
                     enumerate(random_obstacles(rng, 4, CENTRES))]
        checker = ValidityChecker(robot, obstacles)
        starts = rng.uniform(WORKSPACE_BOX[0], WORKSPACE_BOX[1], (40, 3))
        ends = starts + rng.normal(0, 0.12, (40, 3))
        expected = np.array([_reference_segment_valid(checker, a, b)
                             for a, b in zip(starts, ends)])
        np.testing.assert_array_equal(segments_valid(checker, starts, ends), expected)
        np.testing.assert_array_equal([checker.segment_valid(a, b) for a, b in
                                       zip(starts, ends)], expected)
        # The coarse pass only refutes: it never turns an invalid segment valid.
        coarse = segments_valid(checker, starts, ends, coarse=0.02)
        assert not np.any(coarse & ~expected)
        # Groups of two: the first whose segments are both valid.
        group = first_valid_group(checker, starts, ends, 2)
        pairs = expected.reshape(-1, 2).all(axis=1)
        assert group == (int(np.argmax(pairs)) if pairs.any() else -1)
        verdicts.extend(expected)
    assert 20 < sum(verdicts) < 220          # both verdicts occur


def test_report_clearances_are_exact_minima(robot, rng):
    obstacles = [obstacle_from_dict(e, i) for i, e in
                 enumerate(random_obstacles(rng, 4, CENTRES))]
    checker = ValidityChecker(robot, obstacles)
    model = CollisionModel(robot, obstacles)
    nodes = rng.uniform(WORKSPACE_BOX[0], WORKSPACE_BOX[1], (6, 3))
    s = np.linspace(0, 1, 11)[:, None]
    expected = []
    for a, b in zip(nodes[:-1], nodes[1:]):
        q = robot.inverse_kinematics(a + s * (b - a), check=False)
        expected.append(model.clearance(np.concatenate([q, q[0] + s * (q[-1] - q[0])])).min())
    np.testing.assert_allclose(segment_clearances(checker, nodes), expected, atol=1e-12)
    q = robot.inverse_kinematics(nodes, check=False)
    points, segments = path_clearances(checker, nodes)        # the report's, in one call
    np.testing.assert_allclose(points, model.clearance(q), atol=1e-12)
    np.testing.assert_allclose(segments, expected, atol=1e-12)
    np.testing.assert_allclose(checker.clearance(q), model.clearance(q), atol=1e-12)
    np.testing.assert_allclose(checker.min_clearance(q), model.clearance(q).min(), atol=1e-12)


def test_detour_and_tighten_give_valid_shorter_paths(robot, rng):
    """On random blocked legs a found detour is valid, and pulling it in keeps it valid."""
    found = 0
    while found < 5:
        a, b = rng.uniform(WORKSPACE_BOX[0], WORKSPACE_BOX[1], (2, 3))
        obstacles = [obstacle_from_dict(e, i) for i, e in enumerate(random_obstacles(
            rng, 2, [a + 0.4 * (b - a), a + 0.6 * (b - a)]))]
        checker = ValidityChecker(robot, obstacles)
        if np.linalg.norm(b - a) < 0.2 or not checker.points_valid(np.array([a, b])).all() \
                or checker.segment_valid(a, b):
            continue
        path = detour(checker, a, b)
        if path is None:
            continue
        found += 1
        assert len(path) == 3 and dense_check(robot, obstacles, path) >= 0
        for cut in (False, True):
            short = tighten(checker, path, cut=cut)
            np.testing.assert_allclose(short[[0, -1]], [a, b])
            assert dense_check(robot, obstacles, short) >= 0
            assert np.linalg.norm(np.diff(short, axis=0), axis=1).sum() <= \
                np.linalg.norm(np.diff(path, axis=0), axis=1).sum() + 1e-12


def test_detour_map_rows_match_the_geometry(robot, rng):
    """
    The detour map's rows (outermost_blocked) agree with the bounds, the reach and FCL.

    The point it names is blocked by the bounds; every point beyond it up to the first one
    out of reach is in reach and free by FCL (also those it skips by conservative
    advancement); and that one is out of reach.
    """
    blocked = 0
    for _ in range(6):
        obstacles = [obstacle_from_dict(e, i) for i, e in
                     enumerate(random_obstacles(rng, 3, CENTRES))]
        checker = ValidityChecker(robot, obstacles)
        model = CollisionModel(robot, obstacles)
        # Rows from near the obstacles outwards, in random directions (as the map's).
        bases = np.array(CENTRES)[rng.integers(len(CENTRES), size=(4, 5))]
        rows = (bases[:, :, None] + rng.normal(0, 0.05, (4, 5, 1, 3)) +
                np.linspace(0, 0.35, 9)[:, None] * rng.normal(0, 1, (4, 5, 1, 3)))
        last, outer = checker.outermost_blocked(rows)
        for d, s in np.ndindex(last.shape):
            points = rows[d, s]
            q = checker.ik(points)
            reach = checker.inside_box(points) & robot.within_limits(q)
            if last[d, s] >= 0:
                k = last[d, s]
                rots, poss = checker.frames(q[k:k + 1])
                assert reach[k] and checker._lower_bounds(rots, poss).min() < 0
                blocked += 1
            free = np.arange(last[d, s] + 1, outer[d, s])
            assert reach[free].all()
            assert (model.clearance(q[free]) >= 0).all() if len(free) else True
            assert outer[d, s] == len(points) or not reach[outer[d, s]]
    assert blocked > 10, blocked


def test_continuous_verdicts_hold_between_the_samples(robot, rng):
    """A segment continuous_valid accepts is clear at 0.5 mm too; sampled-valid ones may not be."""
    accepted = 0
    for _ in range(8):
        obstacles = [obstacle_from_dict(e, i) for i, e in
                     enumerate(random_obstacles(rng, 4, CENTRES))]
        checker = ValidityChecker(robot, obstacles)
        model = CollisionModel(robot, obstacles)
        for _ in range(6):
            centre = CENTRES[rng.integers(len(CENTRES))]
            a, b = centre + rng.normal(0, 0.08, (2, 3))
            if not checker.segment_valid(a, b) or not continuous_valid(checker, a, b):
                continue
            accepted += 1
            s = np.linspace(0, 1, int(np.ceil(np.linalg.norm(b - a) / 5e-4)) + 1)[:, None]
            q = robot.inverse_kinematics(a + s * (b - a), check=False)
            q_a, q_b = q[0], q[-1]
            travel = np.abs(q_b - q_a) @ LEVERS
            t = np.linspace(0, 1, int(np.ceil(travel / 5e-4)) + 1)[:, None]
            dense = np.concatenate([q, q_a + t * (q_b - q_a)])
            assert model.clearance(dense).min() >= -1e-9
    assert accepted > 10, accepted


def test_compiled_continuous_verdicts_are_the_numpy_loops(robot, rng):
    """
    continuous_valid's compiled halving gives the NumPy loop's verdict on every segment.

    Sampled-valid segments and the others (whose halving meets contacts: False verdicts,
    and midpoints whose bound needs FCL, where the NumPy loop takes over).
    """
    verdicts = []
    for _ in range(10):
        obstacles = [obstacle_from_dict(e, i) for i, e in
                     enumerate(random_obstacles(rng, 4, CENTRES))]
        checker = ValidityChecker(robot, obstacles)
        for _ in range(8):
            centre = CENTRES[rng.integers(len(CENTRES))]
            a, b = centre + rng.normal(0, 0.08, (2, 3))
            compiled = continuous_valid(checker, a, b)
            assert compiled == continuous_valid(checker, a, b, compiled=False), (a, b)
            verdicts.append(compiled)
    assert sum(verdicts) > 10 and len(verdicts) - sum(verdicts) > 0, verdicts
