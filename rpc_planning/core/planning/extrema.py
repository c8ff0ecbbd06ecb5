"""
Exact extrema of a piecewise-polynomial trajectory (issue #17, item 1).

On every knot span a B-spline of degree p is a polynomial, so position, velocity, acceleration
and jerk (degrees p, p - 1, p - 2, p - 3) reach their extrema on a span at its two ends or at a
real root of their derivative inside it. The roots are isolated along the derivative chain
(the roots of p'' split the span into pieces on which p' is monotone, and so on) and found by
bisection to machine precision, in a Numba kernel looped over candidates, spans and joints
(``_extrema_kernel.py``). Every root with a sign change is found, so the maximum is exact to
round-off: never below the true one, and never above, since it is a value the polynomial takes.
Spans whose Bernstein hull already decides the answer skip the root finding.

Shapes: ``coeffs`` are ascending Taylor coefficients per span, (deg + 1, ...) in the local
variable x = t - U_s, x in [0, L].
"""
import dataclasses

import numpy as np

from rpc_planning.core.planning._extrema_kernel import critical_kernel, \
    derivative_range_kernel, joint_range_kernel, range_kernel


def _falling(k, m):
    out = 1.0
    for i in range(m):
        out *= k - i
    return out


def derivative_coefficients(coeffs, order):
    """Taylor coefficients of the ``order``-th derivative, ascending, (deg + 1 - order, ...)."""
    deg = coeffs.shape[0] - 1
    return np.stack([coeffs[k] * _falling(k, order) for k in range(order, deg + 1)])


def polynomial_range(coeffs, length, band=None):
    """
    Exact minimum and maximum of polynomials on [0, length].

    Parameters
    ----------
    coeffs : ndarray, shape (deg + 1, ...)
        Ascending coefficients in x.
    length : ndarray, broadcastable to ``coeffs.shape[1:]``
        Span lengths L.
    band : tuple of ndarray, optional
        (low, high), broadcastable to ``coeffs.shape[1:]``: entries whose Bernstein hull (the
        convex hull of the Bernstein coefficients, which contains the polynomial) lies strictly
        inside (low, high) skip the root finding and return the hull, a bound from outside
        that is still inside the band. Exact wherever the range reaches the band.

    Returns
    -------
    lo, hi : ndarray, shape coeffs.shape[1:]
    x_lo, x_hi : ndarray, same shape
        Where they are reached (local x).

    """
    shape = coeffs.shape[1:]
    length = np.broadcast_to(length, shape)
    deg = coeffs.shape[0] - 1
    powers = length[None] ** np.arange(deg + 1).reshape((-1,) + (1,) * length.ndim)
    scaled = np.ascontiguousarray((coeffs * powers).reshape(deg + 1, -1))
    n = scaled.shape[1]
    if band is None:
        band_lo, band_hi = np.full(n, np.inf), np.full(n, -np.inf)
    else:
        band_lo = np.ascontiguousarray(np.broadcast_to(band[0], shape), float).ravel()
        band_hi = np.ascontiguousarray(np.broadcast_to(band[1], shape), float).ravel()
    lo, hi, u_lo, u_hi = (np.empty(n) for _ in range(4))
    range_kernel(scaled, band_lo, band_hi, lo, hi, u_lo, u_hi)
    return (lo.reshape(shape), hi.reshape(shape), u_lo.reshape(shape) * length,
            u_hi.reshape(shape) * length)


def derivative_ranges(coeffs, length, orders):
    """
    :func:`polynomial_range` of several derivatives of the same polynomials, in one pass.

    ``derivative_ranges(c, L, orders)[i]`` equals ``polynomial_range(
    derivative_coefficients(c, orders[i]), L)`` (no band): one compiled call for every order.

    Returns
    -------
    list of (lo, hi, x_lo, x_hi), one per order, each of shape ``coeffs.shape[1:]``

    """
    shape = coeffs.shape[1:]
    deg = coeffs.shape[0] - 1
    flat = np.ascontiguousarray(np.asarray(coeffs, float).reshape(deg + 1, -1))
    length = np.ascontiguousarray(np.broadcast_to(length, shape), float).ravel()
    orders = np.asarray(orders, np.int64)
    powers = length[None] ** np.arange(deg + 1)[:, None]
    out = [np.empty((orders.size, flat.shape[1])) for _ in range(4)]
    derivative_range_kernel(flat, length, powers, orders, *out)
    return [tuple(a[i].reshape(shape) for a in out) for i in range(orders.size)]


def joint_ranges(coeffs, length, orders):
    """
    Exact range over all segments of several derivatives, per joint, in one compiled pass.

    Parameters
    ----------
    coeffs : ndarray, shape (deg + 1, n_seg, n_joints)
        Ascending coefficients in each segment's local x.
    length : ndarray, shape (n_seg,)
        Segment lengths.
    orders : sequence of int
        Derivative orders (0 = the polynomials themselves).

    Returns
    -------
    list of (lo, hi, seg_lo, seg_hi, x_lo, x_hi), one per order, each of shape (n_joints,):
    the min and max of :func:`polynomial_range` over the segments, and the segment and local
    x where they are reached.

    """
    deg = coeffs.shape[0] - 1
    coeffs = np.ascontiguousarray(coeffs, float)
    length = np.ascontiguousarray(length, float)
    powers = length[None] ** np.arange(deg + 1)[:, None]
    orders = np.asarray(orders, np.int64)
    shape = (orders.size, coeffs.shape[2])
    lo, hi, x_lo, x_hi = (np.empty(shape) for _ in range(4))
    seg_lo, seg_hi = (np.empty(shape, np.int64) for _ in range(2))
    joint_range_kernel(coeffs, length, powers, orders, lo, hi, seg_lo, seg_hi, x_lo, x_hi)
    return [(lo[i], hi[i], seg_lo[i], seg_hi[i], x_lo[i], x_hi[i]) for i in range(orders.size)]


@dataclasses.dataclass
class SpanExtrema:
    """
    Exact per-span extrema of one derivative order of a spline batch.

    Attributes
    ----------
    lo, hi : ndarray, shape (n_cand, n_spans, n_joints)
    t_lo, t_hi : ndarray, shape (n_cand, n_spans, n_joints)
        Absolute times of the extrema.

    """

    lo: np.ndarray
    hi: np.ndarray
    t_lo: np.ndarray
    t_hi: np.ndarray

    def peak_abs(self):
        """Max |value| per candidate and joint, (n_cand, n_joints), and its time."""
        absval = np.maximum(-self.lo, self.hi)
        t = np.where(-self.lo > self.hi, self.t_lo, self.t_hi)
        i = np.argmax(absval, axis=1)[:, None]
        take = np.take_along_axis
        return take(absval, i, 1)[:, 0], take(t, i, 1)[:, 0]


def span_lengths(spline):
    """Span starts (n_cand, n_spans) and lengths (n_cand, n_spans) of a SplineBatch."""
    _, starts = spline.taylor_coefficients()
    ends = np.concatenate((starts[:, 1:], spline.times[:, -1:]), axis=1)
    return starts, ends - starts


def spline_extrema(spline, orders=(0, 1, 2, 3), band=None):
    """
    Exact extrema of the spline's derivatives of the given orders.

    Parameters
    ----------
    spline : SplineBatch
        The trajectories.
    orders : iterable of int
        0 position, 1 velocity, 2 acceleration, 3 jerk.
    band : (ndarray, ndarray), optional
        Per-joint (low, high) of :func:`polynomial_range`.

    Returns
    -------
    dict of int -> SpanExtrema

    """
    coeffs, _ = spline.taylor_coefficients()            # (p+1, n_cand, n_spans, n_j)
    starts, lengths = span_lengths(spline)
    orders = list(orders)
    if band is None:
        ranges = derivative_ranges(coeffs, lengths[..., None], orders)
    else:
        ranges = [polynomial_range(derivative_coefficients(coeffs, m), lengths[..., None],
                                   band=band) for m in orders]
    return {m: SpanExtrema(lo, hi, starts[..., None] + x_lo, starts[..., None] + x_hi)
            for m, (lo, hi, x_lo, x_hi) in zip(orders, ranges)}


def critical_points(spline, order, band=None):
    """
    Interior real critical points of the ``order``-th derivative on every span.

    Parameters
    ----------
    spline : SplineBatch
        The trajectories.
    order : int
        Derivative whose critical points are wanted (1: velocity).
    band : ndarray, shape (n_joints,), optional
        Only critical points with |value| < band are wanted: spans whose Bernstein hull stays
        outside (-band, band) skip the root finding (reported as no root).

    Returns
    -------
    t : ndarray, shape (n_cand, n_spans, n_joints, n_roots)
        Absolute times, NaN where there is no real root in the (closed) span.
    value, curvature : ndarray, same shape
        The derivative of ``order`` and of ``order + 2`` there (the sign of the latter tells a
        minimum, > 0, from a maximum).

    """
    coeffs, _ = spline.taylor_coefficients()
    starts, lengths = span_lengths(spline)
    base = derivative_coefficients(coeffs, order)
    deg = base.shape[0] - 1
    shape = base.shape[1:]
    length = np.broadcast_to(lengths[..., None], shape)
    powers = length[None] ** np.arange(deg + 1).reshape((-1, 1, 1, 1))
    scaled = np.ascontiguousarray((base * powers).reshape(deg + 1, -1))
    n = scaled.shape[1]
    width = np.ascontiguousarray(np.broadcast_to(np.inf if band is None else band, shape),
                                 float).ravel()
    u, value, curvature = (np.empty((n, deg + 1)) for _ in range(3))
    critical_kernel(scaled, width, u, value, curvature)
    u = u.reshape(shape + (-1,))
    t = np.broadcast_to(starts[..., None, None], u.shape) + u * length[..., None]
    # A zero-length span (the double knot of a degree-5 spline through two waypoints) has no
    # interior: its curvature stays NaN (no critical point to report).
    span = np.broadcast_to(length[..., None], u.shape)
    curvature = np.divide(curvature.reshape(u.shape), span ** 2,
                          out=np.full(u.shape, np.nan), where=span > 0)
    return t, value.reshape(u.shape), curvature
