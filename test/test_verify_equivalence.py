"""
The final check after issue 15's speed-ups gives the verdicts of the check before them.

``reference_check.reference_verify`` is ``verify.verify`` as of main 4bae542 (the per-order
NumPy extrema, every sample's FCL clearance exact); the current ``verify`` computes the
extrema of every order in one compiled pass, reduces the controller quintics' ranges per joint
(skipping segments that cannot widen them), prunes FCL with golden-section capsule bounds and
locates the findings lazily. On 240 checks (five scenes: thesis scenes with their obstacles
and with obstacles grown so that the trajectory enters them, a random three-obstacle scene, T5
without obstacles; tightened torque limits; four timings from 0.5x to 2.5x the planned
intervals, randomly skewed; published grids from 3 ms to 1 s, the coarse ones with
controller-only violations; 59 pass, 181 fail, every family is violated somewhere, 10 only
between the points) they agree: the same verdict, the same violated families, the same
violations and peaks to round-off, the same minimum clearance, the same findings of the
violated families. One deliberate change since: the torque of the controller's quintics is
refined and polished at its peaks (``verify._jtc_torques``; an OK plan was 3.5e-5 over its
limit between 50 ms points), and the spline's largest torques are polished the same way, so
that family may come out higher than the reference's, by at
most 2e-2 of the limit (4e-3 seen, at 0.2 s points), never lower, and may then fail where
the reference passed. The same for clearance since: the controller's lowest minima are
refined (``verify._refined_quintic_minima``), so the minimum clearance may come out lower than the
reference's, by at most 1e-3 m when it is not negative (3.0e-6 m seen at 10 ms points,
1.7e-4 m at 1 s points), never higher. And a joint-range excess that only the controller's
interpolation has is located where the controller leaves the range (the reference quoted
the spline's finding, with a negative excess, in the refusal).
"""

import copy
import json
import os

import numpy as np
import pytest
import yaml

from rpc_planning.core.io import scenarios as rpc_io
from rpc_planning.core.model.robot import Limits
from rpc_planning.core.planning.evaluator import TrajectoryEvaluator
from rpc_planning.core.planning.extrema import derivative_coefficients, derivative_ranges, \
    joint_ranges, polynomial_range
from rpc_planning.core.planning.obstacles import CollisionModel, obstacle_from_dict
from rpc_planning.core.planning.pipeline import plan
from rpc_planning.core.planning.verify import TOLERANCE, jtc_at, jtc_quintics, \
    published_points, verify
from reference_check import reference_verify

#: How much higher the refined torque of the controller's quintics may come out (of the limit).
TORQUE_REFINED = 2e-2
#: How much lower the refined minimum clearance may come out (m).
CLEARANCE_POLISHED = 1e-3
SCENES = ['case1_cube', 'case2_cylinder', 'case3_sphere', 't5']
RANDOM_SCENE = {'waypoints': {'cartesian': [[-0.25, 0.30, 0.42], [0.22, 0.36, 0.38]],
                              'tool_angles': [-np.pi / 2, 0.0]},
                'obstacles': [{'id': 'a', 'type': 'cube', 'edge': 0.06,
                               'position': [0.0, 0.36, 0.46]},
                              {'id': 'b', 'type': 'cylinder', 'radius': 0.03, 'height': 0.08,
                               'position': [-0.1, 0.30, 0.30]},
                              {'id': 'c', 'type': 'sphere', 'radius': 0.04,
                               'position': [0.12, 0.42, 0.30]}],
                'options': {'seed': 0}}
PERIODS = (0.01, 0.003, 0.05, 0.2, 0.6, 1.0)
SCALES = (0.5, 0.8, 1.0, 2.5)


def _request(name):
    if name == 'random':
        return copy.deepcopy(RANDOM_SCENE)
    with open(rpc_io.scenario_path(name), encoding='utf-8') as stream:
        request = yaml.safe_load(stream)
    request['options'].pop('algorithm', None)
    return request


def _grown(obstacles, by):
    """Grow every extent of the obstacles by ``by`` (m), so that the planned motion enters them."""
    out = []
    for entry in copy.deepcopy(obstacles):
        for key in ('radius', 'edge'):
            if key in entry:
                entry[key] += by
        if 'height' in entry:
            entry['height'] += 2 * by
        out.append(entry)
    return out


def _cases(robot):
    """(label, evaluator, intervals, collision model) of every scene variant."""
    rng = np.random.default_rng(15)
    tight = Limits(velocity_min=robot.limits.velocity_min,
                   velocity_max=robot.limits.velocity_max,
                   acceleration_max=robot.limits.acceleration_max,
                   jerk_max=robot.limits.jerk_max, torque_max=robot.limits.torque_max * 0.6)
    for name in SCENES + ['random']:
        request = _request(name)
        result = plan(request, robot)
        assert result.ok, (name, result.message)
        waypoints = np.asarray(result.trajectory['waypoints'])
        h = np.diff(result.trajectory['waypoint_times'])
        obstacles = request.get('obstacles', [])
        variants = [(obstacles, robot.limits, 5)]
        if obstacles:
            variants.append((_grown(obstacles, 0.02), tight, 7))
        else:
            variants.append(([], tight, 7))
        for entries, limits, degree in variants:
            evaluator = TrajectoryEvaluator(robot, waypoints, degree=degree, limits=limits)
            collision = CollisionModel(robot, [obstacle_from_dict(e, i) for i, e in
                                               enumerate(entries)]) if entries else None
            for scale in SCALES:
                skew = np.exp(rng.normal(0.0, 0.2, h.size)) if scale != 1.0 else 1.0
                yield f'{name} x{scale} deg{degree}', evaluator, h * scale * skew, collision


def _same_finding(new, old):
    assert new.family == old.family
    assert new.joint == old.joint
    assert new.time == pytest.approx(old.time, abs=1e-9)
    assert new.value == pytest.approx(old.value, rel=1e-9, abs=1e-12)
    assert new.excess == pytest.approx(old.excess, rel=1e-9, abs=1e-12)


def test_current_check_gives_the_reference_verdicts(robot):
    verdicts = {True: 0, False: 0}
    violated = set()
    between = refinements = lowered = relocated = 0
    for label, evaluator, h, collision in _cases(robot):
        for period in PERIODS:
            spline = evaluator.splines(h[None])
            new = verify(evaluator, spline, period, collision)
            old = reference_verify(evaluator, spline, period, collision)
            what = f'{label} period {period}'
            refined = new.violations['torque'] - old.violations['torque']
            assert -1e-14 <= refined <= TORQUE_REFINED, what
            refined = refined > 1e-12 or not np.allclose(new.peaks['torque'],
                                                         old.peaks['torque'], rtol=1e-12,
                                                         atol=0.0)
            polished = collision is not None and new.min_clearance != old.min_clearance
            if polished:
                lower = old.min_clearance - new.min_clearance
                # (inside an obstacle FCL's depth is no smooth function; only lower counts)
                assert 0.0 < lower <= (CLEARANCE_POLISHED if old.min_clearance >= 0 else
                                       np.inf), what
                lowered += 1
            changed = {'torque': refined, 'collision': polished}
            if new.ok != old.ok:       # only a refined family may fail a passed check
                assert old.ok and changed.get(new.worst()), what
            if not (refined or polished):
                assert new.between_points_only() == old.between_points_only(), what
            assert set(new.violations) == set(old.violations), what
            for family, value in old.violations.items():
                bound = {'torque': TORQUE_REFINED, 'collision': CLEARANCE_POLISHED}.get(family)
                if changed.get(family):
                    for new_v, old_v in ((new.violations, old.violations),
                                         (new.spline_violations, old.spline_violations)):
                        assert -1e-14 <= new_v[family] - old_v[family] <= (
                            bound if family == 'torque' or old.min_clearance >= 0 else np.inf), \
                            (what, family)
                else:
                    assert new.violations[family] == pytest.approx(value, rel=1e-12,
                                                                   abs=1e-14), (what, family)
                    assert new.spline_violations[family] == pytest.approx(
                        old.spline_violations[family], rel=1e-12, abs=1e-14), (what, family)
                    if value > TOLERANCE and family == 'joint_limits' and \
                            new.findings[family].family.endswith('(controller interpolation)'):
                        # Deliberate: the controller's range excess is located where the
                        # controller leaves the range (the reference kept the spline's).
                        assert new.findings[family].excess == pytest.approx(value, rel=1e-9)
                        relocated += 1
                    elif value > TOLERANCE:
                        _same_finding(new.findings[family], old.findings[family])
                if value > TOLERANCE:
                    violated.add(family)
            for family, peaks in old.peaks.items():
                if family == 'torque' and refined:
                    limit = np.asarray(evaluator.limits.torque_max)
                    excess = (np.asarray(new.peaks[family]) - peaks) / limit
                    assert np.all((excess >= -1e-12) & (excess <= TORQUE_REFINED)), what
                    refinements += 1
                else:
                    np.testing.assert_allclose(new.peaks[family], peaks, rtol=1e-12, atol=0)
            if collision is None:
                assert new.min_clearance is None and old.min_clearance is None
            np.testing.assert_array_equal(new.points.positions, old.points.positions)
            verdicts[old.ok] += 1
            between += bool(old.between_points_only())
    # The cases cover passing and failing checks, every family and controller-only failures.
    assert verdicts[True] >= 30 and verdicts[False] >= 60, verdicts
    assert violated >= {'joint_limits', 'velocity', 'acceleration', 'jerk', 'torque',
                        'collision'}, violated
    assert between >= 5, between
    assert refinements > 0, refinements
    assert lowered > 0, lowered
    assert relocated > 0, relocated


def test_one_pass_ranges_are_the_per_order_ranges(robot, rng):
    """derivative_ranges / joint_ranges equal polynomial_range per order, bit for bit."""
    for deg in (3, 5, 7):
        coeffs = rng.normal(size=(deg + 1, 20, 6, 5)) * 10.0 ** rng.uniform(-3, 3, (deg + 1,
                                                                                   1, 1, 1))
        length = rng.uniform(1e-3, 2.0, (20, 6, 1))
        for m, got in zip(range(4), derivative_ranges(coeffs, length, range(4))):
            want = polynomial_range(derivative_coefficients(coeffs, m), length)
            for a, b in zip(got, want):
                np.testing.assert_array_equal(a, b)
    # The controller's quintics of a published T5 trajectory (smooth, tight Bernstein hulls:
    # most segments skip the roots) and of random data.
    evaluator = TrajectoryEvaluator(robot, np.asarray(_request('t5')['waypoints']['joint']))
    points = published_points(robot, evaluator.splines(np.full((1, 6), 0.35)), 0.01)
    quintics = [jtc_quintics(points), (rng.normal(size=(6, 150, 5)),
                                       rng.uniform(1e-3, 0.02, 150))]
    for coeffs, dt in quintics:
        for m, (lo, hi, s_lo, s_hi, x_lo, x_hi) in zip(range(4), joint_ranges(coeffs, dt,
                                                                              range(4))):
            r_lo, r_hi, rx_lo, rx_hi = polynomial_range(derivative_coefficients(coeffs, m),
                                                        dt[:, None])
            joints = np.arange(coeffs.shape[2])
            np.testing.assert_array_equal(lo, r_lo.min(axis=0))
            np.testing.assert_array_equal(hi, r_hi.max(axis=0))
            np.testing.assert_array_equal(s_lo, r_lo.argmin(axis=0))
            np.testing.assert_array_equal(s_hi, r_hi.argmax(axis=0))
            np.testing.assert_array_equal(x_lo, rx_lo[s_lo, joints])
            np.testing.assert_array_equal(x_hi, rx_hi[s_hi, joints])


def _brute_force_minimum(positions_at, duration, collision):
    """
    Smallest exact FCL clearance of ``positions_at(t)`` (n,) -> (n, 5) on [0, duration].

    A 0.1 ms grid (exact within 0.1 mm of its minimum), then 1 us around every sample within
    that 0.1 mm: independent of the final check's grids and refinements.
    """
    t = np.linspace(0.0, duration, int(np.ceil(duration / 1e-4)) + 1)
    c = collision.clearance(positions_at(t), band=1e-4)
    best = float(c.min())
    for t0 in t[c <= best + 1e-4]:
        fine = np.clip(np.linspace(t0 - 1e-4, t0 + 1e-4, 201), 0.0, duration)
        best = min(best, float(collision.clearance(positions_at(fine), band=0.0).min()))
    return best


def retimed_case(robot, name, scale, degree, period):
    """
    Plan scene ``name``, retime its spline by ``scale`` at ``degree``, check it at ``period``.

    Returns (spline, collision model, ``verify``'s Verification): sparse points and fast
    motions where the check's own refinement of the clearance matters.
    """
    request = _request(name)
    result = plan(request, robot)
    evaluator = TrajectoryEvaluator(robot, np.asarray(result.trajectory['waypoints']),
                                    degree=degree)
    collision = CollisionModel(robot, [obstacle_from_dict(e, i) for i, e in
                                       enumerate(request['obstacles'])])
    spline = evaluator.splines(scale * np.diff(result.trajectory['waypoint_times'])[None])
    return spline, collision, verify(evaluator, spline, period, collision)


@pytest.mark.parametrize('name,scale,degree,period', [
    ('case2_cylinder', 0.5, 5, 0.2), ('random', 0.5, 7, 0.2), ('random', 1.0, 7, 0.6),
    ('random', 0.5, 5, 1.0)])
def test_minimum_clearance_is_the_brute_force_minimum(robot, name, scale, degree, period):
    """
    The check's minimum clearance is the brute force's, to 0.1 um.

    Over the spline and the controller's quintics. Before the quintics' minima were refined
    (``verify._refined_quintic_minima``) it was 8.4, 1.8 and 6.5 um high in the first three
    cases, and in the last it reported +122 um where the controller's quintic between the two
    points enters an obstacle by 68 um. (FCL's distance jumps by up to ~3 um along a motion
    near some contacts, e.g. case3_sphere, so there a brute force and any check differ by
    that much.)
    """
    spline, collision, checked = retimed_case(robot, name, scale, degree, period)
    duration = float(spline.duration[0])
    coeffs, dt = jtc_quintics(checked.points)
    t_points = checked.points.t

    def spline_at(t):
        return spline.evaluate(t[None], 0)[0, 0]

    def quintics_at(t):
        return jtc_at(coeffs, dt, t_points, t)

    truth = min(_brute_force_minimum(spline_at, duration, collision),
                _brute_force_minimum(quintics_at, duration, collision))
    assert checked.min_clearance == pytest.approx(truth, abs=1e-7)
    assert (checked.violations['collision'] > 0) == (truth < 0)


#: A frozen trajectory with a sharp clearance minimum (test/data/; how it was made is in it).
SHARP_MINIMUM = os.path.join(os.path.dirname(__file__), 'data', 'sharp_clearance_minimum.json')


def sharp_minimum_case(robot):
    """
    Return the frozen sharp-minimum trajectory: (evaluator, spline, collision, period).

    Frozen, not planned: the plan of the same request differs between machines (0.54 mm
    from the cube on one, 0.76 mm on another), and the test is of the check, not the planner.
    """
    with open(SHARP_MINIMUM, encoding='utf-8') as stream:
        case = json.load(stream)
    evaluator = TrajectoryEvaluator(robot, np.asarray(case['waypoints']), degree=case['degree'])
    spline = evaluator.splines(np.asarray(case['intervals'])[None])
    collision = CollisionModel(robot, [obstacle_from_dict(e, i) for i, e in
                                       enumerate(case['obstacles'])])
    return evaluator, spline, collision, case['sample_period']


def test_a_sharp_clearance_minimum_is_polished(robot, monkeypatch):
    """
    A sharp, smooth clearance minimum is found to 0.1 um, not to the refinement's spacing.

    Table 6.1 case 2 with its cube grown to an edge of 0.19553 m, at degree 7 (frozen,
    :func:`sharp_minimum_case`): the motion passes the cube 0.47 mm away. Sampled 0.625 ms
    apart, the check's minimum is 3.9 um above the brute force's; the parabolic step of
    ``verify._polished_minima`` finds it (2 nm). (The red team's first case, 6.5 um high, was
    a plan that this machine no longer makes.)
    """
    from rpc_planning.core.planning import verify as verify_module
    evaluator, spline, collision, period = sharp_minimum_case(robot)
    checked = verify(evaluator, spline, period, collision)
    assert not any(checked.violations.values()), checked.violations
    coeffs, dt = jtc_quintics(checked.points)
    duration = float(spline.duration[0])
    truth = min(_brute_force_minimum(lambda t: spline.evaluate(t[None], 0)[0, 0],
                                     duration, collision),
                _brute_force_minimum(lambda t: jtc_at(coeffs, dt, checked.points.t, t),
                                     duration, collision))
    assert 4e-4 < truth < 5e-4
    assert checked.min_clearance == pytest.approx(truth, abs=1e-7)
    # Without the polish the sampled minimum is microns high: the test can fail.
    monkeypatch.setattr(verify_module, '_polished_minima',
                        lambda collision, sources: [(np.empty(0), np.empty(0))] * len(sources))
    unpolished = verify(evaluator, spline, period, collision).min_clearance
    assert unpolished - truth > 2e-6
