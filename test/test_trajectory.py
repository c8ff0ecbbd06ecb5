"""Clamped B-splines of degree 5 and 7 (section 5.2.1) against SciPy and their definitions."""
import numpy as np
import pytest
from scipy.interpolate import BSpline, make_interp_spline

from rpc_planning.testing import T5_KEY_POINTS
from rpc_planning.core.errors import InvalidInputError
from rpc_planning.core.planning.constraints import stribeck_violation
from rpc_planning.core.planning.evaluator import TrajectoryEvaluator
from rpc_planning.core.planning.trajectory import interpolate

INTERVALS = np.array([[0.9, 0.6, 1.2, 0.7, 1.1, 0.8], [0.3, 0.2, 0.25, 0.22, 0.2, 0.4]])


@pytest.mark.parametrize('degree', [5, 7])
def test_waypoints_hit_and_zero_boundary_derivatives(degree):
    spline = interpolate(T5_KEY_POINTS, INTERVALS, degree)
    states = spline.evaluate(spline.times, 3)
    np.testing.assert_allclose(states[0], np.broadcast_to(T5_KEY_POINTS, states[0].shape),
                               atol=1e-9, rtol=0)
    for k in (1, 2, 3):
        assert np.abs(states[k][:, [0, -1]]).max() <= 1e-9
    assert spline.control_points.shape[1] == len(T5_KEY_POINTS) + 6   # Eq. 5.20, 5.22


@pytest.mark.parametrize('degree', [5, 7])
def test_nonzero_boundary_derivatives(degree, rng):
    start = rng.normal(size=(3, 5))
    end = rng.normal(size=(3, 5))
    spline = interpolate(T5_KEY_POINTS, INTERVALS, degree, start, end)
    states = spline.evaluate(spline.times[:, [0, -1]], 3)
    for k in (1, 2, 3):
        np.testing.assert_allclose(states[k][:, 0], np.broadcast_to(start[k - 1], (2, 5)),
                                   rtol=1e-9, atol=1e-9 * np.abs(start).max())
        np.testing.assert_allclose(states[k][:, 1], np.broadcast_to(end[k - 1], (2, 5)),
                                   rtol=1e-9, atol=1e-9 * np.abs(end).max())


@pytest.mark.parametrize('degree', [5, 7])
def test_continuity_at_knots(degree):
    """C^(p-1): each span's polynomial, evaluated at its right knot, meets the next span's."""
    spline = interpolate(T5_KEY_POINTS, INTERVALS, degree)
    coeffs, starts = spline.taylor_coefficients()        # (p+1, n_cand, n_spans, n_j)
    width = np.diff(starts, axis=1)                        # (n_cand, n_spans - 1)
    factorial = np.cumprod(np.r_[1.0, np.arange(1, degree + 1)])
    for m in range(degree):                               # derivative orders 0 .. p-1
        left = sum(coeffs[k][:, :-1] * factorial[k] / factorial[k - m]
                   * width[..., None] ** (k - m) for k in range(m, degree + 1))
        right = coeffs[m][:, 1:] * factorial[m]
        scale = np.abs(right).max() + 1.0
        assert np.abs(left - right).max() <= 1e-9 * scale, m
    # ... and the p-th derivative does jump (it is piecewise constant).
    m = degree
    jump = np.abs(coeffs[m][:, 1:] - coeffs[m][:, :-1]).max()
    assert jump > 1e-6


def test_taylor_evaluation_matches_scipy_bspline():
    spline = interpolate(T5_KEY_POINTS, INTERVALS[:1], 5)
    ref = BSpline(spline.knots[0], spline.control_points[0], 5)
    t = np.linspace(0, spline.duration[0], 301)[None]
    ours = spline.evaluate(t, 3)[:, 0]
    for k in range(4):
        np.testing.assert_allclose(ours[k], ref(t[0], nu=k), atol=1e-9)


def test_degree7_equals_scipy_make_interp_spline():
    spline = interpolate(T5_KEY_POINTS, INTERVALS, 7)
    for c in range(2):
        bc = [(1, np.zeros(5)), (2, np.zeros(5)), (3, np.zeros(5))]
        ref = make_interp_spline(spline.times[c], T5_KEY_POINTS, k=7, bc_type=(bc, bc))
        t = np.linspace(0, spline.duration[c], 257)
        ours = spline.evaluate(np.tile(t, (2, 1)), 3)[:, c]
        for k in range(4):
            scale = np.abs(ref(t, nu=k)).max()
            np.testing.assert_allclose(ours[k], ref(t, nu=k), atol=1e-9 * max(scale, 1.0))


def test_degree5_imposes_jerk_conditions_scipy_k5_cannot():
    # SciPy's k=5 interpolant takes only (k - 1) / 2 = 2 conditions per end; with velocity
    # and acceleration zero its end jerk is free (non-zero), ours is zero.
    spline = interpolate(T5_KEY_POINTS, INTERVALS[:1], 5)
    bc = [(1, np.zeros(5)), (2, np.zeros(5))]
    ref = make_interp_spline(spline.times[0], T5_KEY_POINTS, k=5, bc_type=(bc, bc))
    assert np.abs(ref(spline.times[0][[0, -1]], nu=3)).max() > 1e-2
    with pytest.raises(ValueError):
        make_interp_spline(spline.times[0], T5_KEY_POINTS, k=5,
                           bc_type=(bc + [(3, np.zeros(5))], bc + [(3, np.zeros(5))]))
    jerk_ends = spline.evaluate(spline.times[:, [0, -1]], 3)[3]
    assert np.abs(jerk_ends).max() <= 1e-9


def test_bad_intervals_rejected():
    with pytest.raises(InvalidInputError, match='positive'):
        interpolate(T5_KEY_POINTS, np.array([[1, 1, 0, 1, 1, 1.0]]))
    with pytest.raises(InvalidInputError, match='degree'):
        interpolate(T5_KEY_POINTS, INTERVALS, 6)


def test_quadrature_converges(robot):
    ref = TrajectoryEvaluator(robot, T5_KEY_POINTS, n_samples=4001)(INTERVALS).objective
    coarse = TrajectoryEvaluator(robot, T5_KEY_POINTS, n_samples=51)(INTERVALS).objective
    np.testing.assert_allclose(coarse, ref, rtol=5e-4)


def test_force_objective_is_integral_of_squared_actuator_forces(robot):
    ev = TrajectoryEvaluator(robot, T5_KEY_POINTS, n_samples=2001)
    samples = ev.sample(INTERVALS[:1])
    t, tau = samples.t[:, :samples.n_uniform], samples.tau[:, :samples.n_uniform]
    force = tau[0] * robot.transmission
    expected = np.trapezoid(np.sum(force ** 2, -1), t[0])
    np.testing.assert_allclose(ev(INTERVALS[:1]).objective[0], expected, rtol=1e-5)
    # Gravity alone (g1 on joint 2) contributes about 145.35^2 T (digest section 11).
    inertial = TrajectoryEvaluator(robot, T5_KEY_POINTS, objective='force_inertial',
                                   n_samples=2001)(INTERVALS[:1]).objective[0]
    assert ev(INTERVALS[:1]).objective[0] - inertial > 0.9 * 145.35 ** 2 * t[0, -1]


def test_stribeck_rule_and_direction_change_exemption():
    t = np.linspace(0, 1, 201)
    v_min = np.array([0.1])
    reverse = np.cos(np.pi * t)[None, :, None]           # one reversal: exempt
    assert stribeck_violation(reverse, v_min)[0] == 0.0
    dip = (0.5 + 0.49 * np.cos(2 * np.pi * t))[None, :, None]   # slows to 0.01 > 0, no reversal
    # Reading of Eq. 5.55 (constraints.MinimumVelocity): min(v_min - m, m) / v_min, m = 0.01.
    assert stribeck_violation(dip, v_min)[0] == pytest.approx(0.01 / 0.1, rel=1e-3)
    ramp = np.sin(np.pi * t)[None, :, None]               # below v_min only before t1/after t2
    assert stribeck_violation(ramp, v_min)[0] == 0.0


def test_constraint_objects_are_the_families_in_order(robot):
    """Issue 11: one object per constraint family, in the order the kernel and reports use."""
    from rpc_planning.core.planning.constraints import FAMILIES, default_constraints
    evaluator = TrajectoryEvaluator(robot, T5_KEY_POINTS)
    assert [c.name for c in evaluator.constraints] == list(FAMILIES)
    assert [c.name for c in default_constraints(robot, robot.limits, [])] == list(FAMILIES)
    # Each margin is positive exactly when its own family is broken: a too-fast candidate
    # breaks velocity (and its consequences), not the joint range.
    h = evaluator.interval_bounds()[0][None] * 0.5
    ev = evaluator(h)
    assert ev.margins['velocity'][0] > 0 and ev.margins['joint_limits'][0] <= 0
