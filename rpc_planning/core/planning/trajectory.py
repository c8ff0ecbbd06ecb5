"""
Clamped B-spline joint trajectories of degree 5 and 7 (thesis section 5.2.1, Annex B).

Everything is batched over candidates: a batch of time-interval vectors ``h`` of shape
``(n_cand, n_int)`` gives ``n_cand`` splines through the same ``n_int + 1`` waypoints. The
linear systems (Eq. 5.42-5.44) are assembled and solved for all candidates at once and the
evaluation uses the local-support algorithm A2.3 of Piegl & Tiller ("The NURBS Book"),
vectorised over candidates and samples.

Degree 7 (Liu et al. 2013): knots at the waypoint times, end knots repeated p + 1 times;
n_wp + 6 control points for n_wp interpolation and six boundary equations.
Degree 5 (Gasparetto & Zanotto 2007): two virtual knots at the midpoints of the first and the
last interval (Eq. 5.16-5.17) free the two extra degrees of freedom that the jerk conditions
need; again n_wp + 6 control points (Eq. 5.20).
"""
import dataclasses
import functools

import numpy as np

from rpc_planning.core.planning._spline_kernel import basis_derivatives_kernel, \
    taylor_evaluate_kernel
from rpc_planning.core.errors import InvalidInputError


def knot_vector(times, degree):
    """
    Clamped knot vector for waypoint times.

    Parameters
    ----------
    times : ndarray, shape (n_cand, n_wp)
        Waypoint times of each candidate.
    degree : {5, 7}
        Spline degree.

    Returns
    -------
    ndarray, shape (n_cand, n_knots)

    """
    start = np.repeat(times[:, :1], degree + 1, axis=1)
    end = np.repeat(times[:, -1:], degree + 1, axis=1)
    inner = times[:, 1:-1]
    if degree == 5:
        first_mid = 0.5 * (times[:, :1] + times[:, 1:2])
        last_mid = 0.5 * (times[:, -2:-1] + times[:, -1:])
        inner = np.concatenate((first_mid, inner, last_mid), axis=1)
    elif degree != 7:
        raise InvalidInputError(f'spline degree must be 5 or 7, got {degree}')
    return np.concatenate((start, inner, end), axis=1)


def basis_derivatives(knots, t, degree, n_deriv):
    """
    Non-zero basis functions and their derivatives (NURBS Book A2.3), vectorised.

    Parameters
    ----------
    knots : ndarray, shape (n_cand, n_knots)
        Knot vectors.
    t : ndarray, shape (n_cand, n_t)
        Evaluation times.
    degree : int
        Spline degree.
    n_deriv : int
        Highest derivative order.

    Returns
    -------
    span : ndarray of int, shape (n_cand, n_t)
    ders : ndarray, shape (n_deriv + 1, degree + 1, n_cand, n_t)
        ``ders[k, r]`` is the k-th derivative of N_{span - degree + r, degree} at t.

    """
    knots = np.ascontiguousarray(knots, dtype=float)
    t = np.ascontiguousarray(t, dtype=float)
    span = np.empty(t.shape, dtype=np.int64)
    ders = np.zeros((n_deriv + 1, degree + 1) + t.shape)
    basis_derivatives_kernel(knots, t, int(degree), int(n_deriv), span, ders)
    return span, ders


def _falling(k, m):
    """Falling factorial k (k-1) ... (k-m+1)."""
    out = 1.0
    for i in range(m):
        out *= k - i
    return out


@functools.lru_cache(maxsize=None)
def _falling_table(p, n_deriv):
    """_falling(k, m) for k <= p, m <= n_deriv, shape (p + 1, n_deriv + 1) (read-only)."""
    table = np.array([[_falling(k, m) for m in range(n_deriv + 1)] for k in range(p + 1)])
    table.flags.writeable = False
    return table


@dataclasses.dataclass
class SplineBatch:
    """
    A batch of clamped B-spline trajectories through the same waypoints.

    Attributes
    ----------
    degree : int
    knots : ndarray, shape (n_cand, n_knots)
    control_points : ndarray, shape (n_cand, n_ctrl, n_joints)
    times : ndarray, shape (n_cand, n_wp)
        Waypoint times (t_0 = 0).

    """

    degree: int
    knots: np.ndarray
    control_points: np.ndarray
    times: np.ndarray
    _taylor: tuple = dataclasses.field(default=None, repr=False)

    @property
    def duration(self):
        """Total motion time, shape (n_cand,)."""
        return self.times[:, -1] - self.times[:, 0]

    def evaluate(self, t, n_deriv=3):
        """
        Position and derivatives at times t.

        The spline is converted once to its piecewise-polynomial (Taylor) form on every knot
        span, q(t) = sum_k c_k (t - U_s)^k with c_k = q^(k)(U_s) / k!, from the basis
        derivatives at the span starts only; the samples are then evaluated by Horner's rule
        (compiled, ``_spline_kernel.taylor_evaluate_kernel``).

        Parameters
        ----------
        t : ndarray, shape (n_cand, n_t)
            Evaluation times (clipped to the spline's time span).
        n_deriv : int
            Highest derivative order.

        Returns
        -------
        ndarray, shape (n_deriv + 1, n_cand, n_t, n_joints)
            Position, velocity, acceleration, jerk (for n_deriv = 3).

        """
        t = np.ascontiguousarray(np.clip(t, self.times[:, :1], self.times[:, -1:]), float)
        coeffs, starts = self.taylor_coefficients()          # (p+1, n_cand, n_spans, n_j)
        out = np.empty((n_deriv + 1,) + t.shape + (coeffs.shape[-1],))
        taylor_evaluate_kernel(coeffs, starts, t, _falling_table(self.degree, n_deriv), out)
        return out

    def taylor_coefficients(self):
        """
        Per-span Taylor coefficients.

        Returns
        -------
        coeffs : ndarray, shape (p + 1, n_cand, n_spans, n_joints)
        starts : ndarray, shape (n_cand, n_spans)
            Left knot of every non-empty span.

        """
        if getattr(self, '_taylor', None) is None:
            p = self.degree
            n_ctrl = self.control_points.shape[1]
            starts = self.knots[:, p:n_ctrl]
            span, ders = basis_derivatives(self.knots, starts, p, p)
            rows = np.arange(starts.shape[0])[:, None]
            idx = span[..., None] - p + np.arange(p + 1)        # (n_cand, n_spans, p+1)
            ctrl = self.control_points[rows[..., None], idx]    # (n_cand, n_spans, p+1, n_j)
            values = np.einsum('krcs,csrj->kcsj', ders, ctrl)   # (p+1, n_cand, n_spans, n_j)
            factorial = np.cumprod(np.r_[1.0, np.arange(1, p + 1)])
            self._taylor = (values / factorial[:, None, None, None], starts)
        return self._taylor

    def sample(self, n_samples):
        """
        Uniform samples over each candidate's duration.

        Returns
        -------
        t : ndarray, shape (n_cand, n_samples)
        states : ndarray, shape (4, n_cand, n_samples, n_joints)

        """
        u = np.linspace(0.0, 1.0, n_samples)
        t = self.times[:, :1] + u[None, :] * self.duration[:, None]
        return t, self.evaluate(t, 3)


def interpolate(waypoints, intervals, degree=5, start_derivatives=None, end_derivatives=None):
    """
    Clamped B-spline interpolation for a batch of time-interval vectors.

    Parameters
    ----------
    waypoints : array_like, shape (n_wp, n_joints)
        Joint waypoints.
    intervals : array_like, shape (n_cand, n_wp - 1) or (n_wp - 1,)
        Positive time intervals h_i = t_{i+1} - t_i (Eq. 5.46).
    degree : {5, 7}
        Spline degree.
    start_derivatives, end_derivatives : array_like, shape (3, n_joints), optional
        Velocity, acceleration and jerk at the ends (zero by default).

    Returns
    -------
    SplineBatch

    """
    waypoints = np.asarray(waypoints, dtype=float)
    h = np.atleast_2d(np.asarray(intervals, dtype=float))
    n_wp, n_joints = waypoints.shape
    if n_wp < 2 or h.shape[1] != n_wp - 1:
        raise InvalidInputError(f'need >= 2 waypoints and one interval per gap; got {n_wp} '
                                f'waypoints and {h.shape[1]} intervals')
    if not np.all(h > 0):
        raise InvalidInputError('time intervals must be positive')
    zeros = np.zeros((3, n_joints))
    start = zeros if start_derivatives is None else np.asarray(start_derivatives, float)
    end = zeros if end_derivatives is None else np.asarray(end_derivatives, float)
    times = np.concatenate((np.zeros((h.shape[0], 1)), np.cumsum(h, axis=1)), axis=1)
    knots = knot_vector(times, degree)
    n_ctrl = knots.shape[1] - degree - 1
    if n_ctrl != n_wp + 6:
        raise AssertionError('control point count must be n_wp + 6 (Eq. 5.20, 5.22)')
    # Rows: interpolation at every waypoint time, then v, a, j at t_0 and at t_end.
    span, ders = basis_derivatives(knots, times, degree, 3)
    n_cand = h.shape[0]
    system = np.zeros((n_cand, n_ctrl, n_ctrl))
    cand = np.arange(n_cand)[:, None]
    for r in range(degree + 1):
        cols = span - degree + r                                        # (n_cand, n_wp)
        system[cand, np.arange(n_wp)[None, :], cols] = ders[0, r]
        for k in (1, 2, 3):
            system[cand[:, 0], n_wp + k - 1, cols[:, 0]] = ders[k, r][:, 0]
            system[cand[:, 0], n_wp + 2 + k, cols[:, -1]] = ders[k, r][:, -1]
    rhs = np.concatenate((waypoints, start, end), axis=0)
    control = np.linalg.solve(system, np.broadcast_to(rhs, (n_cand,) + rhs.shape))
    return SplineBatch(degree=degree, knots=knots, control_points=control, times=times)
