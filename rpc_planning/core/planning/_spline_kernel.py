"""
Numba kernel of the B-spline basis derivatives (Piegl & Tiller, The NURBS Book, A2.1/A2.3).

Scalar per evaluation point, looped over candidates and points;
``core/planning/trajectory.py`` documents the shapes. ``NUMBA_DISABLE_JIT=1`` runs it as Python.
"""
import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def basis_derivatives_kernel(knots, t, p, n_deriv, span_out, ders_out):
    """Fill span_out (n_cand, n_t) and ders_out (n_deriv + 1, p + 1, n_cand, n_t)."""
    n_cand, n_t = t.shape
    n_knots = knots.shape[1]
    n_ctrl = n_knots - p - 1
    left = np.empty(p + 1)
    right = np.empty(p + 1)
    ndu = np.empty((p + 1, p + 1))
    a = np.empty((2, p + 1))
    for c in range(n_cand):
        for m in range(n_t):
            u = t[c, m]
            # A2.1 (find span), clamped to [p, n_ctrl - 1] so u = U_end uses the last span.
            span = p
            for k in range(n_knots):
                if knots[c, k] <= u:
                    span = k
            span = min(max(span, p), n_ctrl - 1)
            span_out[c, m] = span
            ndu[0, 0] = 1.0
            for j in range(1, p + 1):
                left[j] = u - knots[c, span + 1 - j]
                right[j] = knots[c, span + j] - u
                saved = 0.0
                for r in range(j):
                    ndu[j, r] = right[r + 1] + left[j - r]
                    temp = ndu[r, j - 1] / ndu[j, r]
                    ndu[r, j] = saved + right[r + 1] * temp
                    saved = left[j - r] * temp
                ndu[j, j] = saved
            for j in range(p + 1):
                ders_out[0, j, c, m] = ndu[j, p]
            for r in range(p + 1):
                s1, s2 = 0, 1
                a[:, :] = 0.0
                a[0, 0] = 1.0
                for k in range(1, n_deriv + 1):
                    d = 0.0
                    rk, pk = r - k, p - k
                    if r >= k:
                        a[s2, 0] = a[s1, 0] / ndu[pk + 1, rk]
                        d = a[s2, 0] * ndu[rk, pk]
                    j1 = 1 if rk >= -1 else -rk
                    j2 = k - 1 if r - 1 <= pk else p - r
                    for j in range(j1, j2 + 1):
                        a[s2, j] = (a[s1, j] - a[s1, j - 1]) / ndu[pk + 1, rk + j]
                        d += a[s2, j] * ndu[rk + j, pk]
                    if r <= pk:
                        a[s2, k] = -a[s1, k - 1] / ndu[pk + 1, r]
                        d += a[s2, k] * ndu[r, pk]
                    ders_out[k, r, c, m] = d
                    s1, s2 = s2, s1
            factor = float(p)
            for k in range(1, n_deriv + 1):
                for j in range(p + 1):
                    ders_out[k, j, c, m] *= factor
                factor *= p - k


@numba.njit(cache=True, nogil=True)
def taylor_evaluate_kernel(coeffs, starts, t, falling, out):
    """
    Evaluate per-span Taylor polynomials and their derivatives at times t.

    ``coeffs`` (p + 1, n_cand, n_spans, n_j), ``starts`` (n_cand, n_spans), ``t`` (n_cand,
    n_t) (inside the spline's time span), ``falling[k, m]`` = k! / (k - m)!; fills ``out``
    (n_deriv + 1, n_cand, n_t, n_j) by Horner's rule on the span of each time (the last span
    whose start is <= t), the operations of ``SplineBatch.evaluate``'s NumPy form in the same
    order (so bit for bit the same numbers).
    """
    p = coeffs.shape[0] - 1
    n_cand, n_spans = starts.shape
    n_t = t.shape[1]
    n_j = coeffs.shape[3]
    for c in range(n_cand):
        for i in range(n_t):
            u = t[c, i]
            count = 0
            for s in range(n_spans):
                if starts[c, s] <= u:
                    count += 1
            s = min(max(count - 1, 0), n_spans - 1)
            x = u - starts[c, s]
            for m in range(out.shape[0]):
                for j in range(n_j):
                    poly = coeffs[p, c, s, j] * falling[p, m]
                    for k in range(p - 1, m - 1, -1):
                        poly *= x
                        if m:
                            poly += coeffs[k, c, s, j] * falling[k, m]
                        else:
                            poly += coeffs[k, c, s, j]
                    out[m, c, i, j] = poly
