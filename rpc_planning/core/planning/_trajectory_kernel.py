"""
Numba kernel: the whole trajectory-stage evaluation of a batch of interval vectors.

One compiled pass per candidate does what ``trajectory.interpolate``, the evaluator's
``sample`` (uniform samples plus every joint's acceleration-extremum times),
``RpcRobot.inverse_dynamics`` and the constraint objects of ``constraints.py`` do in NumPy:
clamped B-spline interpolation (Eq. 5.42-5.44, knots of Eq. 5.16-5.17 for degree 5), the
Simpson objective (Eq. 5.45, 5.50) and the margin of every constraint family with the same
semantics: joint limits, velocity, acceleration and jerk from the exact per-span extrema
(``_extrema_kernel.column_range``, the very function behind ``extrema.polynomial_range``),
Eq. 5.55 from the critical points of the velocity (``column_critical``, the reading of
``constraints.MinimumVelocity``), torque and the joint-space collision ranges (less each
range's waypoint allowance) on the samples. The NumPy path is the reference:
``test_gradients.py`` checks this kernel against it to 1e-9 on every scene, and the final
trajectory is always re-checked as published (``verify.verify``).

Margins are in the order of ``evaluator.CONSTRAINT_FAMILIES``: joint_limits, velocity,
velocity_min, acceleration, jerk, torque, collision; the optimiser's back-offs are added by
the caller (``gradients.CompiledEvaluation``).
"""
import math

import numba
import numpy as np

from rpc_planning.core.model._dynamics_kernel import rnea_kernel
from rpc_planning.core.planning._extrema_kernel import MAX_DEGREE, column_critical, \
    column_range, pascal
from rpc_planning.core.planning._spline_kernel import basis_derivatives_kernel

OBJECTIVE_CODES = {'force': 0, 'force_inertial': 1, 'time': 2, 'time_jerk': 3}
N_FAMILIES = 7
#: Family row (in FAMILIES order) of the derivative orders 0-3: joint_limits, velocity,
#: acceleration, jerk.
FAMILY_OF_ORDER = (0, 1, 3, 4)


@numba.njit(cache=True, nogil=True)
def _spline(waypoints, h, p, start, end):
    """Knots, Taylor coefficients (p + 1, n_spans, n_j) and span starts of one candidate."""
    n_wp, n_j = waypoints.shape
    times = np.zeros((1, n_wp))
    for i in range(n_wp - 1):
        times[0, i + 1] = times[0, i] + h[i]
    total = times[0, n_wp - 1]
    n_inner = n_wp - 2 + (2 if p == 5 else 0)
    n_knots = 2 * (p + 1) + n_inner
    knots = np.empty((1, n_knots))
    for k in range(p + 1):
        knots[0, k] = 0.0
        knots[0, n_knots - 1 - k] = total
    m = p + 1
    if p == 5:
        knots[0, m] = 0.5 * (times[0, 0] + times[0, 1])
        m += 1
    for i in range(1, n_wp - 1):
        knots[0, m] = times[0, i]
        m += 1
    if p == 5:
        knots[0, m] = 0.5 * (times[0, n_wp - 2] + times[0, n_wp - 1])
    n_ctrl = n_knots - p - 1
    span = np.empty((1, n_wp), dtype=np.int64)
    ders = np.zeros((4, p + 1, 1, n_wp))
    basis_derivatives_kernel(knots, times, p, 3, span, ders)
    system = np.zeros((n_ctrl, n_ctrl))
    for r in range(p + 1):
        for i in range(n_wp):
            system[i, span[0, i] - p + r] = ders[0, r, 0, i]
        for k in range(1, 4):
            system[n_wp + k - 1, span[0, 0] - p + r] = ders[k, r, 0, 0]
            system[n_wp + 2 + k, span[0, n_wp - 1] - p + r] = ders[k, r, 0, n_wp - 1]
    rhs = np.empty((n_ctrl, n_j))
    rhs[:n_wp] = waypoints
    rhs[n_wp:n_wp + 3] = start
    rhs[n_wp + 3:n_wp + 6] = end
    control = np.linalg.solve(system, rhs)
    n_spans = n_ctrl - p
    starts = np.empty((1, n_spans))
    starts[0] = knots[0, p:n_ctrl]
    sspan = np.empty((1, n_spans), dtype=np.int64)
    sders = np.zeros((p + 1, p + 1, 1, n_spans))
    basis_derivatives_kernel(knots, starts, p, p, sspan, sders)
    coeffs = np.zeros((p + 1, n_spans, n_j))
    factorial = 1.0
    for k in range(p + 1):
        if k > 0:
            factorial *= k
        for s in range(n_spans):
            for r in range(p + 1):
                row = sspan[0, s] - p + r
                w = sders[k, r, 0, s] / factorial
                for j in range(n_j):
                    coeffs[k, s, j] += w * control[row, j]
    return total, coeffs, starts[0]


@numba.njit(cache=True, nogil=True)
def _derivative_coefficients(coeffs, p):
    """Taylor coefficients of derivatives 0..3, c_k k! / (k - d)!: (4, p + 1, n_spans, n_j)."""
    n_spans, n_j = coeffs.shape[1], coeffs.shape[2]
    deriv = np.zeros((4, p + 1, n_spans, n_j))
    for d in range(4):
        for k in range(d, p + 1):
            fall = 1.0
            for i in range(d):
                fall *= k - i
            for s in range(n_spans):
                for j in range(n_j):
                    deriv[d, k, s, j] = coeffs[k, s, j] * fall
    return deriv


@numba.njit(cache=True, nogil=True)
def _evaluate(deriv, starts, p, t, s, m, states):
    """Fill states[:, m, :] with q..jerk at time t on span s (Horner's rule)."""
    x = t - starts[s]
    for d in range(4):
        for j in range(deriv.shape[3]):
            acc = deriv[d, p, s, j]
            for k in range(p - 1, d - 1, -1):
                acc = acc * x + deriv[d, k, s, j]
            states[d, m, j] = acc


@numba.njit(cache=True, nogil=True)
def _sample(deriv, starts, total, n_t, p, states):
    """Fill states[:, :n_t]: q, qd, qdd, jerk at n_t uniform instants of [0, total]."""
    n_spans = starts.shape[0]
    s = 0
    for m in range(n_t):
        t = total * m / (n_t - 1)
        while s + 1 < n_spans and starts[s + 1] <= t:   # samples increase: walk forward
            s += 1
        _evaluate(deriv, starts, p, t, s, m, states)


@numba.njit(cache=True, nogil=True)
def _span_of(starts, t):
    """Index of the last span starting at or before t."""
    s = 0
    while s + 1 < starts.shape[0] and starts[s + 1] <= t:
        s += 1
    return s


@numba.njit(cache=True, nogil=True)
def _simpson(values, dx):
    """Composite Simpson rule on an odd number of uniform samples (SciPy's simpson)."""
    n = values.shape[0]
    acc = values[0] + values[n - 1]
    for m in range(1, n - 1):
        acc += (4.0 if m % 2 == 1 else 2.0) * values[m]
    return acc * dx / 3.0


@numba.njit(cache=True, nogil=True)
def _penetration(q, row, d4):
    """
    ``regions.JointSpaceCollision.penetration`` for one configuration.

    row = [sector_centre, sector_half, d2_mid, d2_band, axis_angle, distance, rho,
    tool_radius].
    """
    centre, half, mid, band, axis, dist, rho, tool = row[0], row[1], row[2], row[3], row[4], \
        row[5], row[6], row[7]
    in_sector = (half - abs(q[0] - centre)) / half
    in_height = (band - abs(q[1] - mid)) / band
    delta = q[0] - axis
    disc = rho * rho - (dist * math.sin(delta)) ** 2
    if disc >= 0 and math.cos(delta) > 0:
        entry = dist * math.cos(delta) - math.sqrt(max(disc, 0.0))
        in_reach = (q[2] + d4 + tool - entry) / rho
    else:
        in_reach = -1.0
    return min(min(in_sector, in_height), in_reach)


@numba.njit(cache=True, nogil=True)
def _stribeck_dips(coeffs, deriv, starts, total, p, v_min, scratch, crit, out):
    """
    Eq. 5.55 as ``constraints.MinimumVelocity`` reads it, for one candidate: out (n_j,).

    Every local minimum of |v| at a critical point t* of the velocity (a root of the
    acceleration) with first fast instant < t* < last fast instant violates the rule by
    min(v_min - |v(t*)|, |v(t*)|) / v_min; fast instants are the knots and critical points
    with |v| >= v_min. ``crit`` is scratch (3, n_spans * p).
    """
    binom, c, d, chain, roots, counts = scratch
    n_spans, n_j = starts.shape[0], coeffs.shape[2]
    deg = p - 1
    for j in range(n_j):
        worst = 0.0
        first, last = np.inf, -np.inf
        for s in range(n_spans):
            length = (starts[s + 1] if s + 1 < n_spans else total) - starts[s]
            scale = 1.0
            for k in range(deg + 1):
                c[k] = deriv[1, k + 1, s, j] * scale
                scale *= length
            if abs(coeffs[1, s, j]) >= v_min[j]:
                first = min(first, starts[s])
                last = max(last, starts[s])
            base = s * p
            column_critical(c, deg, v_min[j], binom, d, chain, roots, counts,
                            crit[0, base:base + p], crit[1, base:base + p],
                            crit[2, base:base + p])
            for r in range(base, base + p):
                if not np.isnan(crit[0, r]):
                    crit[0, r] = starts[s] + crit[0, r] * length
                    if abs(crit[1, r]) >= v_min[j]:
                        first = min(first, crit[0, r])
                        last = max(last, crit[0, r])
        # Velocity at the end of the motion (the last knot).
        s = n_spans - 1
        x = total - starts[s]
        v_end = deriv[1, p, s, j]
        for k in range(p - 1, 0, -1):
            v_end = v_end * x + deriv[1, k, s, j]
        if abs(v_end) >= v_min[j]:
            first = min(first, total)
            last = max(last, total)
        for r in range(n_spans * p):
            t_c, v_c, curv = crit[0, r], crit[1, r], crit[2, r]
            if np.isnan(t_c) or not ((v_c > 0 and curv > 0) or (v_c < 0 and curv < 0)):
                continue          # not a local minimum of |v|
            if first < t_c < last:
                speed = abs(v_c)
                worst = max(worst, max(min(v_min[j] - speed, speed), 0.0) / v_min[j])
        out[j] = worst


@numba.njit(cache=True, nogil=True)
def evaluate_batch(waypoints, intervals, p, start, end, n_t, dyn_params, d1, d4, g,
                   transmission, lower, upper, v_max, v_min, a_max, j_max, tau_max,
                   objective_code, time_weight, checks, objective_out, margins_out,
                   joint_out):
    """
    Objective (n_cand,) and margins (n_cand, 7) of candidate intervals (n_cand, n_int).

    ``checks`` (n_obstacles, 9): the :func:`_penetration` row of each collision range and
    its waypoint allowance (``constraints.Collision``). ``joint_out`` (n_cand, 6, n_j): the
    margins of families 0-5 per joint (the family margin is their maximum), which the
    gradient optimiser gives SLSQP as separate, smoother constraints.
    """
    n_j = waypoints.shape[1]
    n_all = n_t + 2 * n_j        # uniform samples, then the acceleration-extremum times
    states = np.empty((4, n_all, n_j))
    tau = np.empty((n_all, n_j))
    rest = np.zeros((n_t, n_j))
    tau_g = np.empty((n_t, n_j))
    integrand = np.empty(n_t)
    scratch = (pascal(p), np.empty(p + 1), np.empty(p + 1),
               np.zeros((MAX_DEGREE + 1, MAX_DEGREE + 1)), np.zeros((MAX_DEGREE + 1, MAX_DEGREE)),
               np.zeros(MAX_DEGREE + 1, np.int64))
    binom, c, d, chain, roots, counts = scratch
    t_acc = np.empty(2 * n_j)
    for cand in range(intervals.shape[0]):
        total, coeffs, starts = _spline(waypoints, intervals[cand], p, start, end)
        n_spans = starts.shape[0]
        deriv = _derivative_coefficients(coeffs, p)
        _sample(deriv, starts, total, n_t, p, states)
        # Exact per-span extrema of q, qd, qdd, jerk (the polynomial families), per joint.
        jm = joint_out[cand]
        jm[:] = -np.inf
        limit = (v_max, a_max, j_max)
        for j in range(n_j):
            rng = upper[j] - lower[j]
            a_hi, a_lo = -np.inf, np.inf
            for s in range(n_spans):
                length = (starts[s + 1] if s + 1 < n_spans else total) - starts[s]
                for m in range(4):
                    deg = p - m
                    scale = 1.0
                    for k in range(deg + 1):
                        c[k] = deriv[m, k + m, s, j] * scale
                        scale *= length
                    # A span whose Bernstein hull lies inside what the earlier spans reached
                    # cannot raise the maximum: it skips the root finding (exact all the same).
                    row = FAMILY_OF_ORDER[m]
                    if m == 0:
                        band_lo = lower[j] - jm[0, j] * rng
                        band_hi = upper[j] + jm[0, j] * rng
                    elif m == 2:
                        band_lo, band_hi = a_lo, a_hi
                    else:
                        band_hi = (jm[row, j] + 1.0) * limit[m - 1][j]
                        band_lo = -band_hi
                    lo, hi, u_lo, u_hi = column_range(c, deg, band_lo, band_hi, binom, d,
                                                      chain, roots, counts)
                    if m == 0:
                        jm[0, j] = max(jm[0, j], max((hi - upper[j]) / rng,
                                                     (lower[j] - lo) / rng))
                        continue
                    jm[row, j] = max(jm[row, j], max(-lo, hi) / limit[m - 1][j] - 1.0)
                    if m == 2:
                        if hi > a_hi:
                            a_hi, t_acc[j] = hi, starts[s] + u_hi * length
                        if lo < a_lo:
                            a_lo, t_acc[n_j + j] = lo, starts[s] + u_lo * length
        for k in range(2 * n_j):
            _evaluate(deriv, starts, p, t_acc[k], _span_of(starts, t_acc[k]), n_t + k, states)
        q, qd, qdd, jerk = states[0], states[1], states[2], states[3]
        rnea_kernel(q, qd, qdd, dyn_params, d1, d4, g, tau)
        dx = total / (n_t - 1)
        if objective_code == 0 or objective_code == 1:
            if objective_code == 1:
                rnea_kernel(q[:n_t], rest, rest, dyn_params, d1, d4, g, tau_g)
            for m in range(n_t):
                acc = 0.0
                for j in range(n_j):
                    f = tau[m, j] - (tau_g[m, j] if objective_code == 1 else 0.0)
                    f *= transmission[j]
                    acc += f * f
                integrand[m] = acc
            objective_out[cand] = _simpson(integrand, dx)
        elif objective_code == 2:
            objective_out[cand] = total
        else:
            for m in range(n_t):
                acc = 0.0
                for j in range(n_j):
                    acc += (jerk[m, j] / j_max[j]) ** 2
                integrand[m] = acc
            objective_out[cand] = time_weight * total + _simpson(integrand, dx)
        for m in range(n_all):
            for j in range(n_j):
                jm[5, j] = max(jm[5, j], abs(tau[m, j]) / tau_max[j] - 1.0)
        collision = -1.0 if checks.shape[0] == 0 else -np.inf
        for k in range(checks.shape[0]):
            deepest = -np.inf
            for m in range(n_all):
                deepest = max(deepest, _penetration(q[m], checks[k], d4))
            collision = max(collision, deepest - checks[k, 8])
        crit = np.empty((3, n_spans * p))
        _stribeck_dips(coeffs, deriv, starts, total, p, v_min, scratch, crit, jm[2])
        for f in range(6):
            worst = -np.inf
            for j in range(n_j):
                worst = max(worst, jm[f, j])
            margins_out[cand, f] = worst
        margins_out[cand, 6] = collision
