"""
Analyses behind docs/reproduction.md (used by tools/reproduce.py and test_reproduce.py).

The thesis data (chapter 6 tables) and the experiments that explain our differences from them:
the round-trip T5 fit (Table 6.19, section 6.3.2 item 7), an independent SciPy B-spline check,
the objective-variant search and the case-3 path conventions (Table 6.10).
"""
import numpy as np
import yaml
from scipy.interpolate import BSpline
from scipy.optimize import brentq, least_squares

from rpc_planning.core.io import scenarios as rpc_io
from rpc_planning.core.planning.constraints import stribeck_violation
from rpc_planning.core.planning.trajectory import interpolate
from thesis_data import KINDS, TABLE_6_14, TABLE_6_17, TABLE_6_18, TABLE_6_19, \
    TABLE_PATH_FMA  # noqa: F401 (re-exported for reproduce.py and the tests)

# Margin on v_min for the Eq. 5.55-feasible fits: the dense re-check of rpc-plan samples the
# spline more finely than the fit (1001 samples), and must still find it feasible.
STRIBECK_MARGIN = 1.004


def load_scenario(name):
    with open(rpc_io.scenario_path(name), encoding='utf-8') as stream:
        return yaml.safe_load(stream)


def thesis_matrix(row):
    """Velocity, acceleration and jerk peaks of a Table 6.19 row, shape (3, 5)."""
    return np.array([row[k] for k in KINDS[:3]])


def roundtrip(points, out_and_back=True, theta5_double=True):
    """
    Table 6.16 key points as the thesis' experiment used them (section 6.3.2, item 7).

    Parameters
    ----------
    points : ndarray, shape (7, 5)
        P0..P6 as printed.
    out_and_back : bool
        P0 -> P6 -> P0 (13 points, "ida e volta") instead of P0 -> P6.
    theta5_double : bool
        theta5 = 2 theta4 at every point (changes only P1 and P5: -pi/3, pi/3 for the
        printed -pi/4, pi/4).

    """
    way = np.array(points, dtype=float)
    if theta5_double:
        way[:, 4] = 2.0 * way[:, 3]
    if out_and_back:
        way = np.vstack((way, way[-2::-1]))
    return way


def symmetric(half, n_int):
    """Full interval vector from its free half (a round trip retraces its way back)."""
    half = np.asarray(half, float)
    if n_int == half.size:
        return half
    return np.r_[half, half[::-1]]


def spline_peaks(way, h, degree=5, n=4001):
    """|v|, |a|, |jerk| maxima of the project's B-spline, shape (3, 5)."""
    t, states = interpolate(way, np.asarray(h)[None], degree).sample(n)
    return np.abs(states[1:4, 0]).max(axis=1)


def fit_intervals(way, target, n_int, duration=None, degree=5, v_min=None):
    """
    Least-squares fit of the (symmetric) intervals to the 15 kinematic peaks.

    Residuals are log(ours / thesis); with ``duration`` the total time is pinned (weight 10).
    Several uniform starts; the best is returned. With ``v_min`` (5,) the fit also satisfies
    the Stribeck minimum velocity of Eq. 5.55 (our reading, ``constraints.stribeck_violation``)
    with a 0.4 % margin (weight 30 on the violation), starting from the unconstrained fit: the
    thesis reports no violated limit.

    Returns
    -------
    h : ndarray, shape (n_int,)
    relative_error : ndarray, shape (3, 5)

    """
    n_free = (n_int + 1) // 2 if n_int == len(way) - 1 and np.allclose(way, way[::-1]) \
        else n_int

    def full(x):
        return symmetric(np.exp(x), n_int)

    def residual(x, stribeck=False):
        h = full(x)
        t, states = interpolate(way, h[None], degree).sample(1001)
        r = np.log(np.abs(states[1:4, 0]).max(axis=1) / target).ravel()
        if duration is not None:
            r = np.r_[r, 10.0 * np.log(h.sum() / duration)]
        if stribeck:
            r = np.r_[r, 30.0 * stribeck_violation(states[1], STRIBECK_MARGIN * v_min)]
        return r

    starts = [np.log(np.full(n_free, total / n_int)) for total in (4.0, 8.0, 10.0, 12.0)]
    best = None
    for x0 in starts:
        sol = least_squares(residual, x0, bounds=(np.log(0.05), np.log(20.0)))
        if best is None or sol.cost < best.cost:
            best = sol
    if v_min is not None:
        free, best = best, None
        # The free fit's long interior intervals are what lets theta4 dip below v_min; the
        # same fit with its interior intervals made equal is the second start.
        even = free.x.copy()
        even[1:] = np.log(np.mean(np.exp(free.x[1:])))
        for x0 in (free.x, even):
            sol = least_squares(residual, x0, bounds=(np.log(0.05), np.log(20.0)),
                                kwargs={'stribeck': True})
            if best is None or sol.cost < best.cost:
                best = sol
    h = full(best.x)
    return h, spline_peaks(way, h, degree) / target - 1.0


def scipy_peaks(way, h, degree=5, n=4001):
    """
    Independent peaks: SciPy's BSpline (de Boor) with the thesis' knots and conditions.

    Knots (Eq. 5.14): clamped, interior knots at the waypoint times; degree 5 adds the two
    virtual knots at the midpoints of the first and last interval (Eq. 5.16-5.17). The
    n_wp + 6 control points solve interpolation plus v = a = j = 0 at both ends.
    """
    times = np.r_[0.0, np.cumsum(h)]
    inner = times[1:-1]
    if degree == 5:
        inner = np.r_[0.5 * (times[0] + times[1]), inner, 0.5 * (times[-2] + times[-1])]
    knots = np.r_[[times[0]] * (degree + 1), inner, [times[-1]] * (degree + 1)]
    n_ctrl = len(knots) - degree - 1
    basis = BSpline(knots, np.eye(n_ctrl), degree)
    rows = [basis(times)]
    for end in (times[0], times[-1]):
        rows.append(np.stack([basis.derivative(m)(end) for m in (1, 2, 3)]))
    system = np.vstack(rows)
    rhs = np.vstack((way, np.zeros((6, way.shape[1]))))
    spline = BSpline(knots, np.linalg.solve(system, rhs), degree)
    t = np.linspace(times[0], times[-1], n)
    return np.stack([np.abs(spline.derivative(m)(t)).max(0) for m in (1, 2, 3)])


def dense_states(way, h, degree=5, n=4001):
    """T (n,), q, qd, qdd, jerk (n, 5) of the project's spline."""
    t, states = interpolate(way, np.asarray(h)[None], degree).sample(n)
    return t[0], states[0, 0], states[1, 0], states[2, 0], states[3, 0]


def fit_loads(robot, q, qd, qdd, torque):
    """Refit the three thesis-code loads to torque peaks (brentq per joint)."""
    tau_in = robot.inverse_dynamics(q, qd, qdd, gravity=False)

    def root(signal, shape, peak, lo, hi):
        return brentq(lambda k: np.abs(signal + k * shape).max() - peak, lo, hi)

    s1 = np.sin(q[:, 0])
    return {'joint1_sin_theta1': root(tau_in[:, 0], s1, torque[0], -200.0, 0.0),
                'joint2': root(tau_in[:, 1], 1.0, torque[1], 0.0, 300.0),
                'joint3': root(tau_in[:, 2], 1.0, torque[2], 0.0, 300.0)}
