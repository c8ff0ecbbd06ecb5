"""
Numba kernels of the exact span extrema (core/planning/extrema.py documents the maths).

Real roots on [0, 1] by isolation along the derivative chain: the roots of p' split [0, 1]
into intervals on which p is monotone, so each holds at most one root of p, found to machine
precision (Newton's method inside the bracket, bisection as the fallback) when p changes sign
across it. No root is missed, whatever its
multiplicity: a root without a sign change (even multiplicity) of p' is an inflection of p, not
an extremum, and so not needed. ``NUMBA_DISABLE_JIT=1`` runs it as Python.
"""
import numba
import numpy as np

MAX_DEGREE = 8


@numba.njit(cache=True, nogil=True, inline='always')
def _horner(c, n, x):
    v = c[n]
    for k in range(n - 1, -1, -1):
        v = v * x + c[k]
    return v


@numba.njit(cache=True, nogil=True)
def _solve(c, n, dc, a, b, fa):
    """
    Find the root of c (degree n) in [a, b], where c is monotone and changes sign.

    Newton's method on the derivative dc (degree n - 1), kept inside the bracket, bisecting
    when a step leaves it.
    """
    x = 0.5 * (a + b)
    for _ in range(100):
        fx = _horner(c, n, x)
        if fx == 0.0:
            return x
        if (fx > 0.0) == (fa > 0.0):
            a, fa = x, fx
        else:
            b = x
        dfx = _horner(dc, n - 1, x) if n > 0 else 0.0
        step_ok = False
        if dfx != 0.0:
            xn = x - fx / dfx
            if a < xn < b:
                if abs(xn - x) <= 1e-15 * max(1.0, abs(x)):
                    return xn
                x = xn
                step_ok = True
        if not step_ok:
            xn = 0.5 * (a + b)
            if xn <= a or xn >= b:
                return xn
            x = xn
        if b - a <= 4e-16:
            return 0.5 * (a + b)
    return x


@numba.njit(cache=True, nogil=True)
def unit_roots_chain(c, n, chain, roots, counts):
    """
    Real roots in [0, 1] of the polynomial c[0..n] (ascending) and of its derivatives.

    chain : (MAX_DEGREE + 1, MAX_DEGREE + 1) scratch; roots : (MAX_DEGREE + 1, MAX_DEGREE)
    out, roots[k, :counts[k]] are the sorted roots of the derivative of degree k.
    Returns the number of roots of c itself (roots[n, :counts[n]]).
    """
    for k in range(n + 1):
        chain[n, k] = c[k]
    for d in range(n - 1, -1, -1):              # chain[d] = derivative of chain[d + 1]
        for k in range(d + 1):
            chain[d, k] = (k + 1) * chain[d + 1, k + 1]
    counts[0] = 0
    for d in range(1, n + 1):
        cnt = 0
        a = 0.0
        fa = _horner(chain[d], d, a)
        for i in range(counts[d - 1] + 1):
            b = roots[d - 1, i] if i < counts[d - 1] else 1.0
            fb = _horner(chain[d], d, b)
            if fa == 0.0:
                if cnt == 0 or roots[d, cnt - 1] != a:
                    roots[d, cnt] = a
                    cnt += 1
            elif fb != 0.0 and (fa > 0.0) != (fb > 0.0):
                roots[d, cnt] = _solve(chain[d], d, chain[d - 1], a, b, fa)
                cnt += 1
            a, fa = b, fb
        if fa == 0.0 and (cnt == 0 or roots[d, cnt - 1] != a):
            roots[d, cnt] = a
            cnt += 1
        counts[d] = cnt
    return counts[n]


@numba.njit(cache=True, nogil=True)
def pascal(n):
    """Binomial coefficients C(i, k), i, k <= n, shape (n + 1, n + 1) (0 above the diagonal)."""
    binom = np.zeros((n + 1, n + 1))
    for i in range(n + 1):
        binom[i, 0] = 1.0
        for k in range(1, i + 1):
            binom[i, k] = binom[i - 1, k - 1] + binom[i - 1, k]
    return binom


@numba.njit(cache=True, nogil=True)
def _hull(c, deg, binom):
    """Smallest and largest Bernstein coefficient of c (degree deg) on [0, 1]."""
    b_lo, b_hi = np.inf, -np.inf
    for i in range(deg + 1):
        s = 0.0
        for k in range(i + 1):
            s += binom[i, k] / binom[deg, k] * c[k]
        b_lo = min(b_lo, s)
        b_hi = max(b_hi, s)
    return b_lo, b_hi


@numba.njit(cache=True, nogil=True)
def column_range(c, deg, band_lo, band_hi, binom, d, chain, roots, counts):
    """
    Exact (lo, hi, u_lo, u_hi) of one polynomial c[0..deg] (ascending in u) on [0, 1].

    If its Bernstein hull lies strictly inside (band_lo, band_hi) the hull is returned.
    ``d``, ``chain``, ``roots``, ``counts`` are scratch (see :func:`unit_roots_chain`).
    """
    v0 = c[0]
    v1 = 0.0
    for k in range(deg + 1):
        v1 += c[k]
    if v0 <= v1:
        lo, u_lo, hi, u_hi = v0, 0.0, v1, 1.0
    else:
        lo, u_lo, hi, u_hi = v1, 1.0, v0, 0.0
    if deg < 2:
        return lo, hi, u_lo, u_hi
    b_lo, b_hi = _hull(c, deg, binom)
    if b_lo > band_lo and b_hi < band_hi:
        return b_lo, b_hi, u_lo, u_hi
    if b_lo >= lo and b_hi <= hi:
        return lo, hi, u_lo, u_hi
    for k in range(deg):
        d[k] = (k + 1) * c[k + 1]
    n_r = unit_roots_chain(d, deg - 1, chain, roots, counts)
    for r in range(n_r):
        u = roots[deg - 1, r]
        v = _horner(c, deg, u)
        if v < lo:
            lo, u_lo = v, u
        if v > hi:
            hi, u_hi = v, u
    return lo, hi, u_lo, u_hi


@numba.njit(cache=True, nogil=True)
def range_kernel(scaled, band_lo, band_hi, lo, hi, u_lo, u_hi):
    """
    Exact min/max on [0, 1] of each column of ``scaled`` (deg + 1, N), ascending in u.

    Columns whose Bernstein hull lies strictly inside (band_lo, band_hi) report the hull.
    """
    deg = scaled.shape[0] - 1
    c = np.empty(deg + 1)
    d = np.empty(deg + 1)
    chain = np.zeros((MAX_DEGREE + 1, MAX_DEGREE + 1))
    roots = np.zeros((MAX_DEGREE + 1, MAX_DEGREE))
    counts = np.zeros(MAX_DEGREE + 1, np.int64)
    binom = pascal(deg)
    for col in range(scaled.shape[1]):
        for k in range(deg + 1):
            c[k] = scaled[k, col]
        lo[col], hi[col], u_lo[col], u_hi[col] = column_range(
            c, deg, band_lo[col], band_hi[col], binom, d, chain, roots, counts)


@numba.njit(cache=True, nogil=True)
def column_critical(c, deg, band, binom, d, chain, roots, counts, u_out, value_out, curv_out):
    """
    Critical points in [0, 1] of one polynomial c[0..deg] (ascending in u).

    Skipped (all NaN) when its Bernstein hull stays outside (-band, band). Writes the roots
    of the derivative to u_out (>= deg + 1 entries, NaN-padded), the value there and the
    second derivative (in u).
    """
    for r in range(u_out.shape[0]):
        u_out[r] = np.nan
        value_out[r] = np.nan
        curv_out[r] = np.nan
    b_lo, b_hi = _hull(c, deg, binom)
    if b_lo >= band or b_hi <= -band or deg < 2:
        return
    for k in range(deg):
        d[k] = (k + 1) * c[k + 1]
    n_r = unit_roots_chain(d, deg - 1, chain, roots, counts)
    # A root at a span end (a knot) may lose its sign change to round-off across the two
    # spans: take an end where the derivative vanishes to round-off as a root too.
    scale = 0.0
    for k in range(deg):
        scale = max(scale, abs(d[k]))
    tol = 1e-12 * scale
    d1 = _horner(d, deg - 1, 1.0)
    if abs(d[0]) <= tol and (n_r == 0 or roots[deg - 1, 0] != 0.0) and n_r < u_out.shape[0]:
        for r in range(n_r, 0, -1):
            roots[deg - 1, r] = roots[deg - 1, r - 1]
        roots[deg - 1, 0] = 0.0
        n_r += 1
    if abs(d1) <= tol and (n_r == 0 or roots[deg - 1, n_r - 1] != 1.0) and \
            n_r < u_out.shape[0]:
        roots[deg - 1, n_r] = 1.0
        n_r += 1
    for r in range(n_r):
        u = roots[deg - 1, r]
        u_out[r] = u
        value_out[r] = _horner(c, deg, u)
        dd = 0.0
        for k in range(deg - 1, 0, -1):
            dd = dd * u + k * d[k]
        curv_out[r] = dd


@numba.njit(cache=True, nogil=True)
def critical_kernel(scaled, band, u_out, value_out, curv_out):
    """
    Critical points in [0, 1] of each column of ``scaled`` (deg + 1, N), ascending in u.

    Columns whose Bernstein hull stays outside (-band, band) are skipped. Writes the roots of
    the derivative to u_out (N, >= deg + 1) (NaN-padded), the value there and the second
    derivative (in u).
    """
    deg = scaled.shape[0] - 1
    c = np.empty(deg + 1)
    d = np.empty(deg + 1)
    chain = np.zeros((MAX_DEGREE + 1, MAX_DEGREE + 1))
    roots = np.zeros((MAX_DEGREE + 1, MAX_DEGREE))
    counts = np.zeros(MAX_DEGREE + 1, np.int64)
    binom = pascal(deg)
    for col in range(scaled.shape[1]):
        for k in range(deg + 1):
            c[k] = scaled[k, col]
        column_critical(c, deg, band[col], binom, d, chain, roots, counts, u_out[col],
                        value_out[col], curv_out[col])


@numba.njit(cache=True, nogil=True)
def _scratch(deg):
    """Work arrays of :func:`column_range` for polynomials up to degree ``deg``."""
    return (np.empty(deg + 1), np.empty(deg + 1), np.zeros((MAX_DEGREE + 1, MAX_DEGREE + 1)),
            np.zeros((MAX_DEGREE + 1, MAX_DEGREE)), np.zeros(MAX_DEGREE + 1, np.int64))


@numba.njit(cache=True, nogil=True)
def _falling(n, m):
    """(k + m)! / k! for k = 0..n: the factors of the m-th derivative's coefficients."""
    out = np.empty(n + 1)
    for k in range(n + 1):
        f = 1.0
        for r in range(m):
            f *= k + m - r
        out[k] = f
    return out


@numba.njit(cache=True, nogil=True)
def derivative_range_kernel(coeffs, length, powers, orders, lo, hi, x_lo, x_hi):
    """
    Exact min/max on [0, length] of derivatives ``orders`` of each column of ``coeffs``.

    ``coeffs`` (deg + 1, N) ascending in the local x, ``length`` (N,), ``powers`` (deg + 1, N)
    = length ** k (by NumPy, whose pow the reference uses); writes (len(orders), N)
    arrays: the range of d^m/dx^m and where it is reached (local x). The same arithmetic as
    ``extrema.polynomial_range(derivative_coefficients(coeffs, m), length)`` (the derivative's
    coefficients, scaled to u = x / length, then :func:`column_range`), one pass for every
    order instead of one NumPy round trip per order (the final check, issue 15).
    """
    deg = coeffs.shape[0] - 1
    c, d, chain, roots, counts = _scratch(deg)
    for i in range(orders.shape[0]):
        m = orders[i]
        n = deg - m
        binom = pascal(n)
        falling = _falling(n, m)
        for col in range(coeffs.shape[1]):
            L = length[col]
            for k in range(n + 1):
                c[k] = coeffs[k + m, col] * falling[k] * powers[k, col]
            a, b, ua, ub = column_range(c, n, np.inf, -np.inf, binom, d, chain, roots, counts)
            lo[i, col], hi[i, col] = a, b
            x_lo[i, col], x_hi[i, col] = ua * L, ub * L


@numba.njit(cache=True, nogil=True)
def joint_range_kernel(coeffs, length, powers, orders, lo, hi, seg_lo, seg_hi, x_lo, x_hi):
    """
    Exact min/max over every segment of derivatives ``orders``, per joint.

    ``coeffs`` (deg + 1, n_seg, n_j) ascending in the local x of each segment, ``length`` and
    ``powers`` as in :func:`derivative_range_kernel` per segment ((n_seg,), (deg + 1, n_seg));
    writes (len(orders), n_j) arrays: the range over all segments, the segment and local x
    where it is reached (first segment on ties). A segment that provably stays inside the range
    already reached (p(0) +- sum |c_k|, else its Bernstein hull) cannot widen it and skips the
    root finding, so the range stays exact (the per-segment ranges of
    :func:`derivative_range_kernel`, reduced).
    """
    deg = coeffs.shape[0] - 1
    n_seg, n_j = coeffs.shape[1], coeffs.shape[2]
    c, d, chain, roots, counts = _scratch(deg)
    for i in range(orders.shape[0]):
        m = orders[i]
        n = deg - m
        binom = pascal(n)
        falling = _falling(n, m)
        for j in range(n_j):
            g_lo, g_hi = np.inf, -np.inf
            s_lo = s_hi = 0
            u_lo = u_hi = 0.0
            for s in range(n_seg):
                for k in range(n + 1):
                    c[k] = coeffs[k + m, s, j] * falling[k] * powers[k, s]
                if s > 0 and n >= 2:
                    # |p(u) - p(0)| <= sum |c_k| on [0, 1] (cheap), then the Bernstein hull.
                    spread = 0.0
                    for k in range(1, n + 1):
                        spread += abs(c[k])
                    if c[0] - spread >= g_lo and c[0] + spread <= g_hi:
                        continue
                    b_lo, b_hi = _hull(c, n, binom)
                    if b_lo >= g_lo and b_hi <= g_hi:
                        continue
                a, b, ua, ub = column_range(c, n, np.inf, -np.inf, binom, d, chain, roots,
                                            counts)
                if a < g_lo:
                    g_lo, s_lo, u_lo = a, s, ua * length[s]
                if b > g_hi:
                    g_hi, s_hi, u_hi = b, s, ub * length[s]
            lo[i, j], hi[i, j] = g_lo, g_hi
            seg_lo[i, j], seg_hi[i, j] = s_lo, s_hi
            x_lo[i, j], x_hi[i, j] = u_lo, u_hi
