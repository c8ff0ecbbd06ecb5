"""
T7M: the 7th-degree spline of Missiaggia (2014) after Simon (2004), thesis section 6.3.2.

The thesis compares its B-splines T5/T7 with "T7M", the trajectory of Missiaggia's dissertation:
piecewise polynomials of degree 7 (Simon's "eighth-order algebraic splines") that interpolate
the key points with continuous position, velocity, acceleration and jerk (thesis section 4.1:
"garante a continuidade da função em posição e das suas três primeiras derivadas"), whose free
parameters are chosen to minimise jerk, acceleration or velocity (section 4.1, item Missiaggia).

Construction used here (Simon 2004 with the jerk weight only, knot error zero):

* every segment [t_i, t_{i+1}] is the degree-7 Hermite polynomial fixed by q, v, a, j at both
  ends (8 conditions, 8 coefficients), so C3 continuity holds by construction;
* v, a, j at the ends are the boundary derivatives, zero by default (the thesis' rest-to-rest
  conditions, section 5.2.1);
* v, a, j at the interior knots are the minimisers of the integral of the squared jerk, a
  linear least-squares problem solved exactly (the integral of a polynomial is exact).

Missiaggia's own timing is not published in the thesis. As a trajectory type of the planner
(``options.trajectory_type: t7m``) the knot intervals are optimised like the B-spline's
(:class:`T7MEvaluator`); the reproduction passes the T5 times (:func:`t7m_spline`), so the
three references share one time law. Everything is batched over candidates, like
:class:`~rpc_planning.core.planning.trajectory.SplineBatch`, whose interface
(``times``, ``duration``, ``evaluate``, ``sample``, ``taylor_coefficients``) it shares.
"""
import dataclasses
from math import factorial

import numpy as np

from rpc_planning.core.errors import InvalidInputError
from rpc_planning.core.planning.evaluator import TrajectoryEvaluator

DEGREE = 7
N_COEFF = DEGREE + 1


def _hermite_matrix():
    """
    M (8, 8) with c = M @ [q0, v0, a0, j0, q1, v1, a1, j1] on the unit interval s in [0, 1].

    q(s) = sum_k c_k s^k; derivative data are in s-units (multiply by h^m for t-units).
    """
    rows = []
    for s in (0.0, 1.0):
        for m in range(4):
            row = np.zeros(N_COEFF)
            for k in range(m, N_COEFF):
                row[k] = factorial(k) / factorial(k - m) * (s ** (k - m) if k > m else 1.0)
            rows.append(row)
    return np.linalg.inv(np.array(rows))


def _jerk_gram():
    """G (8, 8): integral over [0, 1] of (d^3 s^k/ds^3)(d^3 s^l/ds^3)."""
    gram = np.zeros((N_COEFF, N_COEFF))
    for k in range(3, N_COEFF):
        for m in range(3, N_COEFF):
            ck = factorial(k) / factorial(k - 3)
            cm = factorial(m) / factorial(m - 3)
            gram[k, m] = ck * cm / (k + m - 5)
    return gram


_HERMITE = _hermite_matrix()
_GRAM = _jerk_gram()
_FALLING = np.array([[factorial(k) / factorial(k - m) if k >= m else 0.0
                      for k in range(N_COEFF)] for m in range(4)])   # d^m s^k = _FALLING s^(k-m)


@dataclasses.dataclass
class SepticSpline:
    """
    A batch of C3 piecewise degree-7 trajectories through the same waypoints.

    Attributes
    ----------
    times : ndarray, shape (n_cand, n_wp)
        Knot times (t_0 = 0).
    coefficients : ndarray, shape (n_cand, n_seg, 8, n_joints)
        Per-segment coefficients in the local variable s = (t - t_i) / h_i.
    knot_derivatives : ndarray, shape (n_cand, n_wp, 3, n_joints)
        v, a, j at every knot.

    """

    times: np.ndarray
    coefficients: np.ndarray
    knot_derivatives: np.ndarray
    degree: int = DEGREE

    @property
    def duration(self):
        """Total motion time, shape (n_cand,)."""
        return self.times[:, -1] - self.times[:, 0]

    def evaluate(self, t, n_deriv=3):
        """
        Position and derivatives at times ``t``.

        Parameters
        ----------
        t : ndarray, shape (n_cand, n_t)
            Times (clipped to each candidate's knot range).
        n_deriv : int
            Highest derivative returned (3: position, velocity, acceleration, jerk).

        Returns
        -------
        ndarray, shape (n_deriv + 1, n_cand, n_t, n_joints)

        """
        knots = self.times
        t = np.clip(np.asarray(t, dtype=float), knots[:, :1], knots[:, -1:])
        n_seg = knots.shape[1] - 1
        seg = np.clip(np.sum(knots[:, None, 1:-1] <= t[:, :, None], axis=2), 0, n_seg - 1)
        rows = np.arange(t.shape[0])[:, None]
        h = (knots[:, 1:] - knots[:, :-1])[rows, seg]                  # (n_cand, n_t)
        s = ((t - knots[rows, seg]) / h)[..., None]
        coeff = self.coefficients[rows, seg]                           # (n_cand, n_t, 8, n_j)
        out = np.empty((n_deriv + 1,) + t.shape + (coeff.shape[-1],))
        for m in range(n_deriv + 1):
            poly = coeff[:, :, N_COEFF - 1] * _FALLING[m, N_COEFF - 1]
            for k in range(N_COEFF - 2, m - 1, -1):
                poly = poly * s + coeff[:, :, k] * _FALLING[m, k]
            out[m] = poly / h[..., None] ** m
        return out

    def sample(self, n_samples):
        """Uniform samples: t (n_cand, n) and states (4, n_cand, n, n_joints)."""
        u = np.linspace(0.0, 1.0, n_samples)
        t = self.times[:, :1] + u[None, :] * self.duration[:, None]
        return t, self.evaluate(t, 3)

    def taylor_coefficients(self):
        """
        Per-segment Taylor coefficients, as :meth:`SplineBatch.taylor_coefficients`.

        Returns
        -------
        coeffs : ndarray, shape (8, n_cand, n_seg, n_joints)
            q(t) = sum_k coeffs[k] (t - t_i)^k on segment i.
        starts : ndarray, shape (n_cand, n_seg)

        """
        h = np.diff(self.times, axis=1)                                # (n_cand, n_seg)
        powers = h[..., None] ** np.arange(N_COEFF)                    # (n_cand, n_seg, 8)
        coeffs = self.coefficients / powers[..., None]
        return np.moveaxis(coeffs, 2, 0), self.times[:, :-1]


def _segment_operator(h):
    """
    Coefficients of segments as a linear map of their t-unit knot data.

    ``h`` of any shape; returns shape h.shape + (8, 8).
    """
    h = np.asarray(h, dtype=float)[..., None]
    scale = np.concatenate([h ** 0, h, h ** 2, h ** 3] * 2, axis=-1)    # (..., 8)
    return _HERMITE * scale[..., None, :]


def interpolate_t7m(waypoints, intervals, start_derivatives=None, end_derivatives=None):
    """
    Missiaggia/Simon C3 septic splines for a batch of time-interval vectors.

    Parameters
    ----------
    waypoints : array_like, shape (n_wp, n_joints)
        Key points, one row per knot.
    intervals : array_like, shape (n_cand, n_wp - 1) or (n_wp - 1,)
        Positive time intervals h_i = t_{i+1} - t_i (Eq. 5.46).
    start_derivatives, end_derivatives : array_like, shape (3, n_joints), optional
        Velocity, acceleration and jerk at the ends (zero by default).

    Returns
    -------
    SepticSpline

    """
    q = np.asarray(waypoints, dtype=float)
    h = np.atleast_2d(np.asarray(intervals, dtype=float))
    n_wp, n_j = q.shape
    if n_wp < 2 or h.shape[1] != n_wp - 1:
        raise InvalidInputError(f'T7M needs >= 2 waypoints and one interval per gap; got {n_wp} '
                                f'waypoints and {h.shape[1]} intervals')
    if not np.all(h > 0):
        raise InvalidInputError('T7M needs strictly increasing times (positive intervals)')
    n_cand = h.shape[0]
    zeros = np.zeros((3, n_j))
    derivs = np.zeros((n_cand, n_wp, 3, n_j))
    derivs[:, 0] = zeros if start_derivatives is None else np.asarray(start_derivatives, float)
    derivs[:, -1] = zeros if end_derivatives is None else np.asarray(end_derivatives, float)
    n_int = n_wp - 2
    n_free = 3 * n_int                       # v, a, j at every interior knot
    # Jerk integral = sum_i (1 / h_i^5) c_i^T G c_i, c_i = S_i d_i; d_i linear in the free x.
    ops = _segment_operator(h)                                         # (n_cand, n_seg, 8, 8)
    quad = np.zeros((n_cand, n_free, n_free))
    lin = np.zeros((n_cand, n_free, n_j))
    for i in range(n_wp - 1):
        op = ops[:, i]
        weight = np.swapaxes(op, 1, 2) @ _GRAM @ op / h[:, i, None, None] ** 5
        fixed = np.zeros((n_cand, 8, n_j))     # positions and boundary derivatives
        fixed[:, 0], fixed[:, 4] = q[i], q[i + 1]
        cols, idx = [], []
        for end, knot in ((0, i), (1, i + 1)):
            if 1 <= knot <= n_wp - 2:
                cols += [4 * end + 1 + m for m in range(3)]
                idx += [3 * (knot - 1) + m for m in range(3)]
            else:
                fixed[:, 4 * end + 1:4 * end + 4] = derivs[:, knot]
        if not cols:
            continue
        cols, idx = np.array(cols), np.array(idx)
        quad[:, idx[:, None], idx[None, :]] += weight[:, cols[:, None], cols[None, :]]
        lin[:, idx] += weight[:, cols] @ fixed
    if n_free:
        derivs[:, 1:-1] = np.linalg.solve(quad, -lin).reshape(n_cand, n_int, 3, n_j)
    data = np.concatenate((np.broadcast_to(q[None, :-1, None], (n_cand, n_wp - 1, 1, n_j)),
                           derivs[:, :-1],
                           np.broadcast_to(q[None, 1:, None], (n_cand, n_wp - 1, 1, n_j)),
                           derivs[:, 1:]), axis=2)                     # (n_cand, n_seg, 8, n_j)
    times = np.concatenate((np.zeros((n_cand, 1)), np.cumsum(h, axis=1)), axis=1)
    return SepticSpline(times=times, coefficients=ops @ data, knot_derivatives=derivs)


def t7m_spline(waypoints, times):
    """
    One T7M through ``waypoints`` at knot ``times`` (shape (n_wp,)); a batch of one.

    Raises
    ------
    InvalidInputError
        Unless there is one strictly increasing time per waypoint.

    """
    times = np.asarray(times, dtype=float)
    if times.shape != (np.shape(waypoints)[0],):
        raise InvalidInputError('T7M needs one strictly increasing time per waypoint')
    spline = interpolate_t7m(waypoints, np.diff(times))
    spline.times = spline.times + times[0]
    return spline


class T7MEvaluator(TrajectoryEvaluator):
    """
    :class:`TrajectoryEvaluator` whose candidates are T7M splines (``trajectory_type: t7m``).

    The objective, the constraints and the interval bounds are the B-spline's; only the curve
    through the waypoints differs. The compiled B-spline kernel of ``gradients`` does not
    apply (``compiled_kernel = False``): the batched NumPy evaluation gives the derivatives.
    """

    compiled_kernel = False

    def __init__(self, robot, waypoints, degree=DEGREE, **kwargs):
        super().__init__(robot, waypoints, degree=DEGREE, **kwargs)

    def splines(self, h):
        return interpolate_t7m(self.waypoints, h, self.start_derivatives, self.end_derivatives)
