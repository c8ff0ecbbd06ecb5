"""
Eq. 5.55 (the Stribeck minimum velocity) on samples: the independent, sample-based version.

The exact rule the optimiser and the final check use is :class:`constraints.MinimumVelocity`
(critical points of the velocity); this module's :func:`stribeck_violation` reads the same
rule off uniform samples, for the independent dense checks (``dense_check``, the benchmark,
the tests) and the thesis analysis (``tools/thesis_analysis.py``).
"""
import numpy as np


def stribeck_violation(velocity, v_min):
    """
    Eq. 5.55 on samples, in the reading of :class:`constraints.MinimumVelocity`.

    An independent, sample-based version of the exact rule (used by the benchmark's dense
    check and the tests): between t1 (the first sample with |v| >= v_min) and t2 (the last),
    every low-speed run (consecutive samples with |v| < v_min) in which the joint does not
    pass through rest (no sign change inside or across it, no sample at exactly zero)
    violates the rule by
    min(v_min - m, m) / v_min, m the smallest speed in the run.

    Parameters
    ----------
    velocity : ndarray, shape (n_cand, n_t, n_j)
        Uniformly sampled joint velocities.
    v_min : ndarray, shape (n_j,)
        Stribeck minimum velocities (Tables 6.4-6.7).

    Returns
    -------
    ndarray, shape (n_cand,)

    """
    speed = np.abs(velocity)
    n_t = velocity.shape[1]
    fast = speed >= v_min
    idx = np.arange(n_t)[None, :, None]
    big = n_t + 1
    prev_fast = np.maximum.accumulate(np.where(fast, idx, -1), axis=1)
    next_fast = np.flip(np.minimum.accumulate(np.flip(np.where(fast, idx, big), 1), 1), 1)
    inside = (prev_fast >= 0) & (next_fast < big) & ~fast
    # A run is identified by its previous fast sample; it rests if the sign changes across it.
    sign = np.sign(velocity)
    take = np.take_along_axis
    s_before = take(sign, np.clip(prev_fast, 0, n_t - 1), axis=1)
    s_after = take(sign, np.clip(next_fast, 0, n_t - 1), axis=1)
    rest = (s_before != s_after)
    # A sign change or a zero sample inside the run is a pass through rest (one reversal,
    # an overshoot that reverses twice, or a momentary stop).
    flip = np.concatenate((np.zeros_like(sign[:, :1], dtype=bool),
                           sign[:, 1:] * sign[:, :-1] <= 0), axis=1)
    zero = inside & ((speed == 0.0) | flip)
    run_id = np.where(inside, prev_fast, -1)
    out = np.zeros(velocity.shape[0])
    for c in range(velocity.shape[0]):
        for j in range(velocity.shape[2]):
            ids = run_id[c, :, j]
            mask = ids >= 0
            if not mask.any():
                continue
            runs, inverse = np.unique(ids[mask], return_inverse=True)
            m = np.full(runs.size, np.inf)
            np.minimum.at(m, inverse, speed[c, mask, j])
            stops = np.zeros(runs.size, bool)
            np.logical_or.at(stops, inverse, zero[c, mask, j] | rest[c, mask, j])
            vm = v_min[j]
            excess = np.where(stops, 0.0, np.clip(np.minimum(vm - m, m), 0, None) / vm)
            out[c] = max(out[c], float(excess.max()))
    return out
