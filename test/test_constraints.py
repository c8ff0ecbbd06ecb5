"""
Tests of the trajectory stage's constraints and final check (issue #17).

Exact extrema, the constraint objects, Eq. 5.55, the publication grid, the final check on
the controller's quintics, and the repair of every constraint family.
"""
import numpy as np
import pytest
from numpy.polynomial import polynomial as P
from scipy.interpolate import BSpline

from rpc_planning.core.errors import InvalidInputError
from rpc_planning.core.model.robot import Limits
from rpc_planning.core.planning.constraints import MinimumVelocity, TrajectorySamples
from rpc_planning.core.planning.evaluator import TrajectoryEvaluator, stribeck_violation
from rpc_planning.core.planning.extrema import polynomial_range, spline_extrema
from rpc_planning.core.planning.repair import check_and_repair
from rpc_planning.core.planning.trajectory import interpolate
from rpc_planning.core.planning.verify import jtc_evaluate, jtc_quintics, published_points, \
    sample_times, verify

T5 = np.array([[-0.7854, 0.3831, 0.2380, -0.7854, -1.5707963267948966],
               [-0.5880, 0.3441, 0.1232, -0.5236, -0.7853981633974483],
               [-0.3218, 0.2987, 0.0453, -0.2618, -0.5235987755982988],
               [0.0, 0.2500, 0.0172, 0.0, 0.0],
               [0.3218, 0.2013, 0.0453, 0.2618, 0.5235987755982988],
               [0.5880, 0.1559, 0.1232, 0.5236, 0.7853981633974483],
               [0.7854, 0.1169, 0.2380, 0.7854, 1.5707963267948966]])


def test_polynomial_range_matches_numpy_roots(rng):
    """Exact min/max on [0, L] against numpy.polynomial's roots of the derivative."""
    coeffs = rng.normal(size=(6, 400))
    length = rng.uniform(0.1, 3.0, 400)
    lo, hi, x_lo, x_hi = polynomial_range(coeffs, length)
    for i in range(400):
        c = coeffs[:, i]
        roots = P.polyroots(P.polyder(c))
        real = roots[np.abs(roots.imag) < 1e-9].real
        x = np.r_[0.0, length[i], real[(real > 0) & (real < length[i])]]
        values = P.polyval(x, c)
        assert hi[i] == pytest.approx(values.max(), rel=1e-9, abs=1e-12)
        assert lo[i] == pytest.approx(values.min(), rel=1e-9, abs=1e-12)
        assert P.polyval(x_hi[i], c) == pytest.approx(hi[i], rel=1e-9, abs=1e-12)


@pytest.mark.parametrize('degree', [5, 7])
def test_exact_extrema_bound_dense_sampling(degree, rng):
    """
    Bound position..jerk from SciPy's dense samples.

    The exact extrema are never below the samples and exceed them by no more than the
    sampling error max|f'| dt / 2 (a sample lies within dt/2).
    """
    h = rng.uniform(0.1, 0.6, (6, 6))
    spline = interpolate(T5, h, degree)
    extrema = spline_extrema(spline)
    for c in range(h.shape[0]):
        curve = BSpline(spline.knots[c], spline.control_points[c], degree)
        t = np.linspace(0.0, spline.duration[c], 100001)
        dt = t[1] - t[0]
        for order in range(4):
            values = curve.derivative(order)(t) if order else curve(t)
            slope = np.abs(curve.derivative(order + 1)(t)).max(axis=0)
            hi = extrema[order].hi[c].max(axis=0)
            lo = extrema[order].lo[c].min(axis=0)
            assert np.all(hi >= values.max(axis=0) - 1e-12)
            assert np.all(lo <= values.min(axis=0) + 1e-12)
            assert np.all(hi - values.max(axis=0) <= slope * dt / 2 + 1e-12)
            assert np.all(values.min(axis=0) - lo <= slope * dt / 2 + 1e-12)


def test_banded_extrema_exact_near_limits(robot, rng):
    """The optimiser's banded extrema equal the exact ones wherever within 5 % of a limit."""
    ev = TrajectoryEvaluator(robot, T5)
    h = rng.uniform(0.1, 0.6, (20, 6))
    banded = ev.sample(h)
    exact = spline_extrema(banded.spline)
    for order in (1, 2, 3):
        peak_b, _ = banded.extrema(order).peak_abs()
        peak_e, _ = exact[order].peak_abs()
        limit = [None, robot.limits.velocity_max, robot.limits.acceleration_max,
                 robot.limits.jerk_max][order]
        near = peak_e >= 0.95 * limit
        np.testing.assert_allclose(peak_b[near], peak_e[near], rtol=1e-12)
        assert np.all(peak_b >= peak_e - 1e-12)      # a hull elsewhere: never optimistic


def _velocity_spline(velocity_points, duration=1.0):
    """Build a spline whose velocity roughly follows the given values (Eq. 5.55 tests)."""
    q = np.zeros((len(velocity_points), 5))
    t = np.linspace(0.0, duration, len(velocity_points))
    q[:, 0] = np.r_[0.0, np.cumsum(0.5 * (velocity_points[1:] + velocity_points[:-1])
                                   * np.diff(t))]
    q[:, 1:] = np.linspace(0.2, 0.3, len(velocity_points))[:, None]
    return interpolate(q, np.diff(t)[None], 5)


def test_minimum_velocity_exact_matches_sampled_rule():
    """
    Match the exact Eq. 5.55 dips with the sample-based rule at 10 us.

    Splines that slow down without reversing, and one that reverses.
    """
    v_min = np.array([0.3272, 1e-9, 1e-9, 1e-9, 1e-9])
    rule = MinimumVelocity(v_min)
    for dip in (0.25, 0.1, 0.01):
        spline = _velocity_spline(np.array([0.0, 1.0, dip, 1.0, 0.0]))
        t = np.linspace(0.0, 1.0, 100001)[None]
        states = spline.evaluate(t, 1)
        sampled = stribeck_violation(states[1][..., :1], v_min[:1])[0]
        exact = rule.margin(TrajectorySamples(spline, t, states, None))[0]
        assert exact == pytest.approx(sampled, abs=1e-4)
        m = np.abs(states[1][0, 40000:60000, 0]).min()
        if dip > 0:       # slows to m > 0 without reversing: min(v_min - m, m) / v_min
            assert exact == pytest.approx(min(v_min[0] - m, m) / v_min[0], abs=1e-4)
    # A reversal (forward, then back): exempt, by both.
    q = np.zeros((3, 5))
    q[:, 0] = [0.0, 0.5, 0.0]
    q[:, 1:] = np.linspace(0.2, 0.3, 3)[:, None]
    spline = interpolate(q, np.array([[0.5, 0.5]]), 5)
    t = np.linspace(0.0, 1.0, 100001)[None]
    states = spline.evaluate(t, 1)
    assert rule.margin(TrajectorySamples(spline, t, states, None))[0] == 0.0
    assert stribeck_violation(states[1][..., :1], v_min[:1])[0] == 0.0


def test_minimum_velocity_margin_is_continuous_where_the_thesis_test_jumps():
    """The dip's violation goes to 0 as the dip reaches zero (the optimiser can meet it)."""
    v_min = np.array([0.3272, 1e-9, 1e-9, 1e-9, 1e-9])
    values = []
    for dip in np.linspace(0.2, -0.02, 23):
        spline = _velocity_spline(np.array([0.0, 1.0, dip, 1.0, 0.0]))
        samples = TrajectorySamples(spline, np.zeros((1, 1)), None, None)
        values.append(MinimumVelocity(v_min).margin(samples)[0])
    assert np.max(np.abs(np.diff(values))) < 0.1
    assert max(values) > 0.1


def test_stribeck_sampled_rule():
    t = np.linspace(0, 1, 201)
    v_min = np.array([0.1])
    reverse = np.cos(np.pi * t)[None, :, None]           # one reversal: exempt
    assert stribeck_violation(reverse, v_min)[0] == 0.0
    dip = (0.5 + 0.45 * np.cos(2 * np.pi * t))[None, :, None]   # slows to 0.05 > 0
    assert stribeck_violation(dip, v_min)[0] == pytest.approx(0.05 / 0.1, rel=1e-3)
    overshoot = (0.5 + 0.52 * np.cos(2 * np.pi * t))[None, :, None]   # reverses twice
    assert stribeck_violation(overshoot, v_min)[0] == 0.0
    ramp = np.sin(np.pi * t)[None, :, None]               # below v_min only before t1/after t2
    assert stribeck_violation(ramp, v_min)[0] == 0.0


@pytest.mark.parametrize('duration', [1.0, 1.2345678, 0.0101, 2.0 - 1e-10])
@pytest.mark.parametrize('period', [0.01, 0.003, 0.7, 5.0])
def test_sample_times_strict_and_end_exact(duration, period):
    t = sample_times(duration, period)
    assert t[0] == 0.0
    assert t[-1] == pytest.approx(duration, abs=5e-10)
    assert np.all(np.diff(t) > 0)
    assert np.diff(t).max() <= period + 1e-9
    assert np.all(np.abs(t * 1e9 - np.round(t * 1e9)) < 1e-3)     # whole nanoseconds


def test_sample_times_rejects_bad_periods():
    with pytest.raises(InvalidInputError):
        sample_times(1.0, 0.0)
    with pytest.raises(InvalidInputError):
        sample_times(1.0, 1e-12)


def test_jtc_quintics_match_points_and_equal_the_spline_inside_a_span(robot):
    """
    Match the controller's quintics with the points and, inside a span, with the spline.

    A quintic matches pos/vel/acc at both ends; inside a knot span the degree-5 spline is
    itself that quintic, so they agree there.
    """
    spline = interpolate(T5, np.full((1, 6), 0.3), 5)
    points = published_points(robot, spline, 0.01)
    coeffs, dt = jtc_quintics(points)
    ends = np.stack((np.zeros_like(dt), dt), axis=1)
    for order, key in ((0, 'positions'), (1, 'velocities'), (2, 'accelerations')):
        at = jtc_evaluate(coeffs, dt, points.t[:-1], ends, order)
        np.testing.assert_allclose(at[:, 0], getattr(points, key)[:-1], atol=1e-9)
        np.testing.assert_allclose(at[:, 1], getattr(points, key)[1:], atol=1e-7)
    knots = spline.knots[0]
    seg = [k for k in range(dt.size) if not np.any((knots > points.t[k] + 1e-12)
                                                   & (knots < points.t[k + 1] - 1e-12))]
    x = np.full((len(seg), 1), 0.5) * dt[seg][:, None]
    mid = jtc_evaluate(coeffs[:, seg], dt[seg], points.t[seg], x, 0)[:, 0]
    exact = spline.evaluate((points.t[seg] + x[:, 0])[None], 0)[0, 0]
    np.testing.assert_allclose(mid, exact, atol=1e-10)


def test_published_points_are_what_is_checked(robot):
    ev = TrajectoryEvaluator(robot, T5)
    spline = ev.splines(np.full((1, 6), 0.4))
    ver = verify(ev, spline, 0.0137)
    points = published_points(robot, spline, 0.0137)
    np.testing.assert_array_equal(ver.points.t, points.t)
    np.testing.assert_array_equal(ver.points.positions, points.positions)
    assert ver.points.t[-1] == pytest.approx(float(spline.duration[0]), abs=5e-10)
    assert np.all(ver.points.velocities[-1] == 0.0)


# ---------------------------------------------------------------- repairs, one per family

def _uniform(ev, scale):
    """Intervals s * h_lower, h_lower of Eq. 5.51 at the robot's own velocity limits."""
    return TrajectoryEvaluator(ev.robot, ev.waypoints).interval_bounds()[0] * scale


def _only(robot, family=None, v_min=1e-9):
    """Relax every limit but ``family``'s (so that one family is tested)."""
    lim = robot.limits
    keep = {'velocity': 'velocity_max', 'acceleration': 'acceleration_max', 'jerk': 'jerk_max',
            'torque': 'torque_max'}.get(family)
    return Limits(velocity_min=np.full(5, v_min),
                  **{f: getattr(lim, f) * (1.0 if f == keep else 1e3)
                     for f in ('velocity_max', 'acceleration_max', 'jerk_max', 'torque_max')})


@pytest.mark.parametrize('family', ['velocity', 'acceleration', 'jerk', 'torque'])
def test_time_scaling_repairs_kinematic_and_torque_families(robot, family):
    """Start 3 % beyond the family's limit: the repair slows down just enough."""
    ev = TrajectoryEvaluator(robot, T5, limits=_only(robot, family))
    lo, hi = 0.2, 30.0
    for _ in range(60):      # bisection on the uniform scale for 3 % over the limit
        mid = np.sqrt(lo * hi)
        v = verify(ev, ev.splines(_uniform(ev, mid)[None]), 0.01).violations[family]
        lo, hi = (mid, hi) if v > 0.03 else (lo, mid)
    h = _uniform(ev, hi)
    before = verify(ev, ev.splines(h[None]), 0.01)
    assert before.violations[family] == pytest.approx(0.03, rel=0.05)
    outcome = check_and_repair(ev, h, 0.01)
    assert outcome.ok, outcome.message
    assert outcome.repairs and 'slowed down' in outcome.repairs[0]
    assert all(v <= 1e-9 for v in outcome.verification.violations.values())
    stretch = outcome.h.sum() / h.sum()
    k = {'velocity': 1, 'acceleration': 2, 'jerk': 3, 'torque': 2}[family]
    assert 1.0 < stretch <= 1.03 ** (1 / k) * 1.02


def _problem(ev):
    from rpc_planning.core.planning.evaluator import LogScaledProblem
    return LogScaledProblem(ev.problem(), ev.interval_bounds())


#: T5 with a short third interval: d3 overshoots its reversal at 17.2 mm to -5 mm, below
#: its lower joint limit 0 (Table 4.2).
SKEWED = np.array([1.0, 1.0, 0.24, 1.2, 1.0, 1.0])


def test_joint_limit_overshoot_repaired_by_reoptimising(robot):
    """The back-off and a local re-optimisation find intervals that do not overshoot."""
    from rpc_planning.core.planning.pipeline import _reoptimiser
    lower = robot.joint_limits[0]
    ev = TrajectoryEvaluator(robot, T5)
    before = verify(ev, ev.splines(SKEWED[None]), 0.01)
    assert before.violations['joint_limits'] > 0.01
    outcome = check_and_repair(ev, SKEWED, 0.01,
                               reoptimise=_reoptimiser(_problem(ev), 0))
    assert outcome.ok, outcome.message
    assert any('joint_limits' in r for r in outcome.repairs)
    t = np.linspace(0, outcome.h.sum(), 100001)[None]
    d3 = ev.splines(outcome.h[None]).evaluate(t, 0)[0, 0, :, 2]
    assert d3.min() >= lower[2]


def test_infeasible_names_constraint_where_and_how_much(robot):
    """Name the constraint, the joint, the time and the amount when no repair is feasible."""
    ev = TrajectoryEvaluator(robot, T5)
    outcome = check_and_repair(ev, SKEWED, 0.01, reoptimise=lambda h: None)
    assert not outcome.ok
    finding = outcome.verification.findings['joint_limits']
    assert finding.joint == 2 and finding.value < 0 and finding.limit == 0.0
    assert 2.24 < finding.time < 3.44     # after the reversal at waypoint 3 (t = 2.24 s)
    assert 'joint_limits by' in outcome.message
    assert robot.joint_names[2] in outcome.message and 't = ' in outcome.message


def test_minimum_velocity_repaired_by_reoptimising(robot):
    """
    Repair Eq. 5.55 by re-optimising the intervals.

    T5 slowed uniformly to 2.0 s dips joint 5 below v_min; no dip may remain.
    """
    from rpc_planning.core.planning.pipeline import _reoptimiser
    ev = TrajectoryEvaluator(robot, T5)
    problem = _problem(ev)
    h = problem.to_intervals(np.full(6, 10 / 23))      # 2.0 s: only Eq. 5.55 is violated
    before = verify(ev, ev.splines(h[None]), 0.01)
    assert before.violations['velocity_min'] > 0.05
    outcome = check_and_repair(ev, h, 0.01, reoptimise=_reoptimiser(problem, 0))
    assert outcome.ok, outcome.message
    dense = ev.splines(outcome.h[None]).evaluate(
        np.linspace(0, outcome.h.sum(), 20001)[None], 1)[1]
    assert stribeck_violation(dense, robot.limits.velocity_min)[0] <= 1e-4


class _Region:
    """A joint-space 'obstacle' below d3 = 10 mm (the optimiser's view), normalised by 5 cm."""

    def penetration(self, q):
        return (0.010 - q[..., 2]) / 0.05


class _TrueGeometry:
    """The check's 'FCL': 4 mm stricter than the optimiser's region."""

    def clearance(self, q, band=None, groups=None):   # exact everywhere (speed hints)
        return np.asarray(q)[..., 2] - 0.014


def test_collision_repaired_by_backoff(robot):
    """
    Repair a collision the optimiser's ranges miss by backing off and re-optimising.

    The optimiser's ranges miss 4 mm of the true geometry; the true clearance must end > 0.
    """
    from rpc_planning.core.planning.pipeline import _reoptimiser
    ev = TrajectoryEvaluator(robot, T5, collision_checks=[_Region()], limits=_only(robot))
    h = np.array([0.9, 0.9, 0.4, 1.0, 0.9, 0.9])     # d3 down to 11.3 mm: 2.7 mm in
    geometry = _TrueGeometry()
    before = verify(ev, ev.splines(h[None]), 0.01, collision=geometry)
    assert before.violations['collision'] > 0
    outcome = check_and_repair(ev, h, 0.01, collision=geometry,
                               reoptimise=_reoptimiser(_problem(ev), 0))
    assert outcome.ok, outcome.message
    assert outcome.verification.min_clearance > 0
    assert any('collision' in r for r in outcome.repairs)
    t = np.linspace(0, outcome.h.sum(), 100001)[None]
    assert geometry.clearance(ev.splines(outcome.h[None]).evaluate(t, 0)[0, 0]).min() > 0


def test_re_optimisations_that_deepen_the_contact_end_the_repairs(robot):
    """
    Stop backing off after two re-optimisations in a row that leave the contact no shallower.

    From 2.7 mm into the true geometry, re-optimisations that return SKEWED (d3 overshoots
    to -5 mm: 19 mm in) must end the repairs after the second (repair.STALLED_ROUNDS) with
    the first, least violating trajectory, and say why (the pipeline then adds via points).
    """
    ev = TrajectoryEvaluator(robot, T5, collision_checks=[_Region()], limits=_only(robot))
    h = np.array([0.9, 0.9, 0.4, 1.0, 0.9, 0.9])
    geometry = _TrueGeometry()
    calls = []

    def deeper(h_now):
        calls.append(h_now.copy())
        return SKEWED

    outcome = check_and_repair(ev, h, 0.01, collision=geometry, reoptimise=deeper)
    assert len(calls) == 2
    assert not outcome.ok
    np.testing.assert_array_equal(outcome.h, h)
    assert outcome.verification.violations['collision'] == pytest.approx(0.0027, abs=3e-4)
    assert 'repairs stopped' in outcome.message and 'collision' in outcome.message
    skewed = verify(ev, ev.splines(SKEWED[None]), 0.01, collision=geometry)
    assert skewed.violations['collision'] > 0.015          # the ones it stopped at are deeper


def test_one_re_optimisation_that_deepens_the_contact_does_not_end_the_repairs(robot):
    """After one deeper round the next re-optimisation still runs, and its fix is kept."""
    from rpc_planning.core.planning.pipeline import _reoptimiser
    ev = TrajectoryEvaluator(robot, T5, collision_checks=[_Region()], limits=_only(robot))
    h = np.array([0.9, 0.9, 0.4, 1.0, 0.9, 0.9])
    geometry = _TrueGeometry()
    local = _reoptimiser(_problem(ev), 0)
    calls = []

    def deeper_once(h_now):
        calls.append(h_now.copy())
        return SKEWED if len(calls) == 1 else local(h_now)

    outcome = check_and_repair(ev, h, 0.01, collision=geometry, reoptimise=deeper_once)
    assert len(calls) >= 2
    assert outcome.ok, outcome.message
    assert outcome.verification.min_clearance > 0


def _scripted_check(sequence, between=()):
    """
    Return a final check that gives the listed violations in turn (at the 0.01 s period).

    ``between``: indices of the checks whose violations lie only between the published
    points; at a smaller sample_period (the refusal's search) the check passes.
    """
    from types import SimpleNamespace
    calls = []

    def check(evaluator, h, period, collision):
        if period < 0.01:
            return SimpleNamespace(ok=True)
        index = len(calls)
        calls.append(index)
        violations = dict(sequence[min(index, len(sequence) - 1)])
        spline_violations = {} if index in between else violations
        finding = SimpleNamespace(family='tool', time=0.5, describe=lambda names: 'd3 low')
        return SimpleNamespace(
            ok=False, samples=SimpleNamespace(spline=None), violations=violations,
            spline_violations=spline_violations, findings=dict.fromkeys(violations, finding),
            between_points_only=lambda: [k for k in violations
                                         if spline_violations.get(k, 0.0) <= 1e-9])
    return check, calls


def test_repairs_judge_each_geometric_family_on_its_own(robot):
    """
    A re-optimisation that halves the collision while a joint range starts failing is progress.

    The sum of the two (4 -> 6 mm-equivalent) grew, and the summed rule stopped after two
    re-optimisations; family by family the collision was cut by half, so only the next two,
    which cut nothing by a quarter, stop the repairs (repair.STALLED), with the least
    violating check, the first.
    """
    ev = TrajectoryEvaluator(robot, T5, collision_checks=[_Region()], limits=_only(robot))
    h = np.array([0.9, 0.9, 0.4, 1.0, 0.9, 0.9])
    check, calls = _scripted_check([{'collision': 0.004},
                                    {'collision': 0.002, 'joint_limits': 0.004},
                                    {'collision': 0.0019, 'joint_limits': 0.0039},
                                    {'collision': 0.0018, 'joint_limits': 0.0038}])
    reoptimised = []
    outcome = check_and_repair(ev, h, 0.01, reoptimise=lambda x: reoptimised.append(1) or x,
                               check=check)
    assert len(reoptimised) == 3 and len(calls) == 4
    assert not outcome.ok and 'repairs stopped' in outcome.message
    assert outcome.verification.violations == {'collision': 0.004}


def test_a_stalled_check_that_fails_only_between_the_points_gets_the_sample_period_advice(
        robot):
    """The stall does not hide a check whose violation is only the controller's interpolation."""
    ev = TrajectoryEvaluator(robot, T5, collision_checks=[_Region()], limits=_only(robot))
    h = np.array([0.9, 0.9, 0.4, 1.0, 0.9, 0.9])
    check, calls = _scripted_check([{'collision': 0.004}, {'collision': 0.005},
                                    {'collision': 0.006}], between=(2,))
    outcome = check_and_repair(ev, h, 0.01, reoptimise=lambda x: x, check=check)
    assert len(calls) == 3
    assert outcome.between_points and 'sample_period <= 0.005' in outcome.message


class _FlagsAWaypoint:
    """A joint-space range that flags T5's waypoint 3 (d3 = 17.2 mm < 20 mm)."""

    def penetration(self, q):
        return (0.020 - q[..., 2]) / 0.05


def test_collision_range_allows_the_depth_of_its_waypoints(robot):
    """A range that flags a verified waypoint allows that depth, and no deeper."""
    ev = TrajectoryEvaluator(robot, T5, collision_checks=[_FlagsAWaypoint()])
    collision = ev.constraints[-1]
    assert collision.allowance[0] == pytest.approx((0.020 - 0.0172) / 0.05)
    even = ev.sample(np.full((1, 6), 0.9))          # symmetric: d3 rests at 17.2 mm
    skewed = ev.sample(SKEWED[None])                # overshoots to -5 mm
    assert collision.margin(even)[0] <= 1e-9
    assert collision.margin(skewed)[0] == pytest.approx((0.0172 + 0.00531) / 0.05, rel=1e-2)


def test_violation_only_between_points_is_refused_with_a_sample_period(robot):
    """
    Refuse a trajectory that only the controller's interpolation takes past a bound.

    The check below reports a joint-range excess between the published points (the spline
    itself clean) for periods above 50 ms: no timing of the spline helps, so the repair refuses
    at once and names the halved sample_period that passes.
    """
    import dataclasses
    ev = TrajectoryEvaluator(robot, T5)
    h = np.array([0.5, 0.4, 0.35, 0.35, 0.4, 0.5])
    periods = []

    def check(evaluator, h, period, collision):
        periods.append(period)
        ver = verify(evaluator, evaluator.splines(h[None]), period, collision)
        assert ver.ok                              # the spline and its fine points are clean
        if period > 0.05:
            ver = dataclasses.replace(ver, violations=dict(ver.violations, joint_limits=0.01))
        return ver

    outcome = check_and_repair(ev, h, 0.2, reoptimise=lambda h: h, check=check)
    assert not outcome.ok and outcome.between_points
    assert outcome.verification.between_points_only() == ['joint_limits']
    assert 'sample_period <= 0.05 s' in outcome.message, outcome.message
    assert periods == [0.2, 0.1, 0.05]            # no re-optimisation was tried


def test_controller_range_excess_is_located_where_the_controller_leaves_the_range(robot):
    """
    A refusal for the controller's joint range names the controller's excess, not the spline's.

    A random scene of the session-8 red team at 0.5 s points: the quintic joint_trajectory_
    controller interpolates takes d3 below its lower limit 0 between two points, while the
    spline stays inside. The refusal quoted the spline's finding (an excess of -9.45e-11 %
    at the wrong time); now the finding is the quintics' own lowest d3, which a 10 us
    sampling of them confirms.
    """
    from rpc_planning.core.errors import Status
    from rpc_planning.core.planning.obstacles import CollisionModel, obstacle_from_dict
    from rpc_planning.core.planning.pipeline import plan
    from rpc_planning.core.planning.verify import jtc_at, jtc_quintics
    request = {'waypoints': {'cartesian': [[0.181147, 0.266254, 0.307469],
                                           [-0.441738, 0.219355, 0.451585]],
                             'tool_angles': [-np.pi / 2, 0.0]},
               'obstacles': [
                   {'id': 'o0', 'type': 'cube', 'position': [-0.072142, 0.259118, 0.306356],
                    'edge': 0.051321},
                   {'id': 'o1', 'type': 'sphere', 'position': [-0.269353, 0.318547, 0.466641],
                    'radius': 0.052885},
                   {'id': 'o2', 'type': 'cylinder', 'position': [0.076602, 0.304022, 0.406905],
                    'radius': 0.060764, 'height': 0.151911}],
               'options': {'seed': 0, 'degree': 5, 'sample_period': 0.5}}
    result = plan(request, robot)
    assert result.status is Status.INFEASIBLE
    assert 'joint_limits (controller interpolation) by 0.' in result.message, result.message
    evaluator = TrajectoryEvaluator(robot, np.asarray(result.trajectory['waypoints']))
    collision = CollisionModel(robot, [obstacle_from_dict(e, i) for i, e in
                                       enumerate(request['obstacles'])])
    found = verify(evaluator, result.spline, 0.5, collision).findings['joint_limits']
    coeffs, dt = jtc_quintics(result.points)
    t_points = result.points.t
    t = np.linspace(0.0, t_points[-1], int(t_points[-1] / 1e-5) + 1)
    d3 = jtc_at(coeffs, dt, t_points, t)[:, 2]
    lower, upper = robot.joint_limits
    assert found.joint == 2 and found.limit == lower[2]
    assert found.value == pytest.approx(d3.min(), abs=1e-10)
    assert found.time == pytest.approx(t[np.argmin(d3)], abs=1e-4)
    assert found.excess == pytest.approx((lower[2] - d3.min()) / (upper[2] - lower[2]),
                                         rel=1e-6)


class _FlagsASegment:
    """A joint-space range around theta1 = -0.45, between T5's waypoints 1 and 2."""

    def penetration(self, q):
        return (0.1 - np.abs(q[..., 0] + 0.45)) / 0.1


def test_collision_range_allows_the_depth_of_the_waypoint_segments(robot):
    """
    Allow the deepest point of the joint-space segments, not only of the waypoints.

    The path stage verifies the joint-space segment between two waypoints with FCL
    (path.segment_clearance); a range that this segment crosses deeper than either waypoint
    allows that depth, which the trajectory cannot avoid (else the optimiser has no feasible
    point, as on random scene 7 of the benchmark).
    """
    check = _FlagsASegment()
    ev = TrajectoryEvaluator(robot, T5, collision_checks=[check])
    allowance = ev.constraints[-1].allowance[0]
    assert check.penetration(T5).max() < -0.2            # every waypoint is clear of it
    assert allowance > 0.9                                # the segment crosses its centre
    samples = ev.sample(np.full((1, 6), 0.9))
    assert ev.constraints[-1].margin(samples)[0] <= check.penetration(
        samples.states[0]).max() - allowance + 1e-12


def _polyline_distance(q_way, points):
    """Distance (rad, joint space) of every point (n, 5) to the polyline through q_way."""
    a, b = q_way[:-1], q_way[1:]
    d = b - a
    u = np.clip(np.einsum('nsj,sj->ns', points[:, None] - a[None], d) / (d * d).sum(1), 0, 1)
    nearest = a[None] + u[..., None] * d[None]
    return np.linalg.norm(points[:, None] - nearest, axis=2).min(axis=1)


def test_via_points_around_a_contact_hug_the_verified_polyline(robot, monkeypatch):
    """
    Repair a contact the final check still finds with via points (pipeline._via_points).

    The segment holding the contact and its two neighbours are halved at their midpoints,
    which lie on the FCL-verified joint-space polyline; the spline through the denser points
    (every halved interval split evenly) deviates less from that polyline there. The planner
    retries with them at most VIA_ROUNDS times and lists them among the repairs.
    """
    from rpc_planning.core.planning import pipeline
    from rpc_planning.core.planning.result import Failure, PlanResult
    from rpc_planning.core.errors import Status
    h = np.array([0.9, 0.9, 0.4, 1.0, 0.9, 0.9])
    times = np.r_[0.0, np.cumsum(h)]
    contact = times[3] + 0.3                      # inside segment 3
    denser, added = pipeline._via_points(T5, times, contact)
    assert added == 3 and denser.shape == (10, 5)
    np.testing.assert_array_equal(denser[[0, 1, 2, 4, 6, 8, 9]], T5)
    np.testing.assert_allclose(denser[[3, 5, 7]], 0.5 * (T5[2:5] + T5[3:6]), atol=0)
    assert _polyline_distance(T5, denser).max() < 1e-12
    h_denser = np.r_[h[:2], np.repeat(h[2:5] / 2, 2), h[5:]]
    t = np.linspace(times[2], times[5], 3001)[None]
    before = interpolate(T5, h[None], 5).evaluate(t, 0)[0, 0]
    after = interpolate(denser, h_denser[None], 5).evaluate(t, 0)[0, 0]
    assert _polyline_distance(T5, after).max() < 0.5 * _polyline_distance(T5, before).max()
    # The planner's loop: a contact, then the retry with the denser waypoints succeeds.
    seen = []

    def optimise(context):
        seen.append(len(context.waypoints))
        if len(seen) == 1:
            failed = PlanResult(Status.PLANNING_FAILED, 'contact', failure=Failure.DENSE_COLLISION,
                                trajectory={'waypoint_times': times.tolist()},
                                algorithm={'repairs': []})
            failed.contact_time = contact
            return failed
        return PlanResult(Status.OK, 'trajectory planned', algorithm={'repairs': []})

    monkeypatch.setattr(pipeline, '_optimise_with_ranges', optimise)
    result = pipeline.plan({'waypoints': {'joint': T5.tolist()}, 'options': {}}, robot)
    assert result.ok and seen == [7, 10]
    assert result.algorithm['repairs'][0].startswith('3 via points')


@pytest.mark.parametrize('name', ['case2_cylinder', 't5'])
def test_controller_torque_peak_is_found_between_sparse_points(robot, name):
    """
    Check the final check's torque of the controller's quintics at sparse points (50 ms).

    The red-team found an OK plan 3.5e-5 over a torque limit between the points: 5 samples
    per segment missed the peak. Refined and polished at its peaks, the check's maximum
    (verify._jtc_torques) is the 4,000-sample brute force's to 1e-8; the 5 samples alone
    miss it by more than 1e-4.
    """
    import yaml
    from rpc_planning.core.io import scenarios as rpc_io
    from rpc_planning.core.planning.pipeline import plan
    from rpc_planning.core.planning.verify import CHECK_PERIOD, _jtc_torques
    with open(rpc_io.scenario_path(name), encoding='utf-8') as stream:
        request = yaml.safe_load(stream)
    request['options'] = {'objective': 'time', 'sample_period': 0.05}
    result = plan(request, robot)
    assert result.ok, result.message
    points, torque_max = result.points, robot.limits.torque_max
    coeffs, dt = jtc_quintics(points)
    n_sub = max(4, int(np.ceil(dt.max() / CHECK_PERIOD)))
    x = np.linspace(0.0, 1.0, n_sub + 2)[1:-1][None, :] * dt[:, None]
    _, tau = _jtc_torques(robot, coeffs, dt, points.t, np.arange(dt.size), x, torque_max)

    def peak(local):
        qs = [jtc_evaluate(coeffs, dt, points.t, local, m) for m in range(3)]
        return float((np.abs(robot.inverse_dynamics(*qs)) / torque_max).max())
    brute = peak(np.linspace(0.0, 1.0, 4001)[None, :] * dt[:, None])
    found = float((np.abs(tau) / torque_max).max())
    assert found == pytest.approx(brute, abs=1e-8)
    assert brute - peak(x) > 1e-4
    assert found <= 1.0 + 1e-9           # and the plan keeps the limit there


def test_spline_torque_peak_is_polished(robot):
    """
    Check the final check's torque on the spline itself (T5, objective time, 10 ms points).

    Each joint's largest sampled torque is polished by a parabolic step (verify's
    _polished_peak_times): the check's maximum is a 200,001-sample brute force's to 1e-9.
    Sampled only, it was 5.2e-7 low.
    """
    import yaml
    from rpc_planning.core.io import scenarios as rpc_io
    from rpc_planning.core.planning.pipeline import plan
    with open(rpc_io.scenario_path('t5'), encoding='utf-8') as stream:
        request = yaml.safe_load(stream)
    request['options'] = {'objective': 'time', 'sample_period': 0.01}
    result = plan(request, robot)
    assert result.ok, result.message
    t = np.linspace(0.0, float(result.spline.duration[0]), 200001)[None]
    states = result.spline.evaluate(t, 2)[:, 0]
    brute = np.abs(robot.inverse_dynamics(*states)).max(axis=0) / robot.limits.torque_max
    reported = np.asarray(result.peaks['torque']) / robot.limits.torque_max
    j = int(np.argmax(brute))
    assert reported[j] == pytest.approx(brute[j], abs=1e-9)
