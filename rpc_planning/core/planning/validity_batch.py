"""
Many segments checked at once under the validity rule (issue 12, ``validity``).

``ValidityChecker.segment_valid`` checks one segment per call: its samples along the tool-tip
line and along the joint-space interpolation, link frames and distance bounds by Numba
kernels, FCL where a bound is not conclusive. Searching for a detour asks the same question
for dozens of candidate segments. :func:`segments_valid` samples all of them, computes their
frames and bounds in one kernel call each, and settles most segments from the bounds alone:
a sample outside the box or the limits, or a link axis point inside an obstacle (a sure
contact, ``_validity_kernel.lower_bounds``), refutes a segment; all bounds above the margin
prove it. Only the rest get exact FCL distances, with the same conservative advancement as
``ValidityChecker.configs_valid``, in the caller's order, and optionally only until the first
valid one.

The verdict of every segment is the one ``segment_valid`` gives (same samples, same rule);
test_paths.py checks that.
"""
import numpy as np

from rpc_planning.core.planning import budget
from rpc_planning.core.planning._validity_kernel import continuous_clear
from rpc_planning.core.planning.validity import LEVERS, RESOLUTION


def segments_valid(checker, starts, ends, first_only=False, coarse=None):
    """
    Check tool-tip segments starts[k] -> ends[k], as ``checker.segment_valid`` each.

    Parameters
    ----------
    checker : ValidityChecker
        The validity rule.
    starts, ends : array_like, shape (K, 3)
        Segment ends (m).
    first_only : bool
        Stop at the first valid segment in the given order (the others left unsettled are
        reported False).
    coarse : float, optional
        Sample spacing (m) of a cheaper pass that only refutes: segments it refutes (a
        sample outside the box or limits, or a sure contact) are skipped by the full check.

    Returns
    -------
    ndarray, shape (K,)
        True where the segment is valid.

    """
    starts = np.atleast_2d(np.asarray(starts, float))
    ends = np.atleast_2d(np.asarray(ends, float))
    valid = np.zeros(len(starts), bool)
    index = np.arange(len(starts))
    if coarse is not None and len(starts) > 1:
        index = index[checker.bound_segments(starts, ends, coarse)[0] != 1]
    if not len(index):
        return valid
    status, uncertain, owner = checker.bound_segments(starts[index], ends[index])
    for k in range(len(index)):
        if status[k] == 1:
            continue
        if status[k] == 0 or _settle(checker, uncertain[owner == k]):
            valid[index[k]] = True
            if first_only:
                break
    return valid


def _settle(checker, q):
    """Return True when every configuration (n, 5) is clear, by FCL and advancement."""
    rots, poss = checker.frames(q)
    bound = checker._lower_bounds(rots, poss).reshape(len(q), -1)
    order = np.argsort(np.arange(len(q)) % 8 != 0, kind='stable')   # coarse ones first
    certified = np.zeros(len(q), bool)
    for n in order:
        if certified[n]:
            continue
        clear = checker._exact_clearance(bound[n], rots[:, n], poss[:, n],
                                         stop_below=checker.margin)
        if clear < checker.margin:
            return False
        certified |= np.abs(q - q[n]) @ LEVERS < clear - checker.margin
    return True


def first_valid_group(checker, starts, ends, size, accept=None, coarse=None):
    """
    Find the first group of ``size`` consecutive segments that are all valid.

    Parameters
    ----------
    checker : ValidityChecker
        The validity rule.
    starts, ends : array_like, shape (G * size, 3)
        Segment ends (m), group g being segments g * size .. (g + 1) * size - 1.
    size : int
        Segments per group (the pieces of one candidate path).
    accept : callable, optional
        g -> bool, a further test of a group whose segments are valid.
    coarse : float, optional
        As in :func:`segments_valid`.

    Returns
    -------
    int
        The group's index, or -1. The full check runs only for the groups up to that one.

    """
    starts = np.atleast_2d(np.asarray(starts, float))
    ends = np.atleast_2d(np.asarray(ends, float))
    groups = np.arange(len(starts) // size)
    if coarse is not None:
        refuted = checker.bound_segments(starts, ends, coarse)[0] == 1
        groups = groups[~refuted.reshape(-1, size).any(axis=1)]
    # The full pass group by group: the first valid one is often among the first.
    for g in groups:
        pieces = slice(g * size, (g + 1) * size)
        status, uncertain, owner = checker.bound_segments(starts[pieces], ends[pieces])
        if (status == 1).any():
            continue
        if all(status[s] == 0 or _settle(checker, uncertain[owner == s])
               for s in range(size)) and (accept is None or accept(g)):
            return int(g)
    return -1


def segment_clearances(checker, nodes, joint=False, n=11):
    """
    Exact clearance (m) of each segment of a path, at n samples per line (the report's value).

    Parameters
    ----------
    checker : ValidityChecker
        The validity rule.
    nodes : ndarray, shape (m, 3) or (m, 5)
        Tool-tip points, or configurations with ``joint``.
    joint : bool
        Configurations: the joint-space line only; else the tool-tip line and the joint-space
        line between their configurations (as ``ValidityChecker.segment_clearance``).
    n : int
        Samples per line.

    Returns
    -------
    list of float, m - 1 values; +inf without obstacles.

    """
    return path_clearances(checker, nodes, joint, n)[1]


def path_clearances(checker, nodes, joint=False, n=11, q_nodes=None):
    """
    Exact clearances (m) of a path's vertices and segments, in one branch and bound.

    As ``checker.clearance`` of the vertices' configurations (``q_nodes``, their IK by
    default) and :func:`segment_clearances` (same arguments).

    Returns
    -------
    (list of float, m values; list of float, m - 1 values), +inf without obstacles.

    """
    nodes = np.asarray(nodes, float)
    q_nodes = (nodes if joint else checker.ik(nodes)) if q_nodes is None else \
        np.asarray(q_nodes, float)
    if not checker.obstacles:
        return [np.inf] * len(nodes), [np.inf] * (len(nodes) - 1)
    if len(nodes) < 2:
        return [float(c) for c in checker.clearance(q_nodes)], []
    s = np.linspace(0.0, 1.0, n)[None, :, None]
    line_q = nodes if joint else checker.ik(nodes)
    # Each line ends exactly at the next vertex (a + 1 * (b - a) may differ from b in the
    # last bit), so that group_clearances reuses the vertices' FCL distances.
    parts = [line_q[:-1, None] + s * (line_q[1:] - line_q[:-1])[:, None]]
    parts[0][:, -1] = line_q[1:]
    if not joint:
        line = nodes[:-1, None] + s * (nodes[1:] - nodes[:-1])[:, None]
        line[:, -1] = nodes[1:]
        parts.append(checker.ik(line.reshape(-1, 3)).reshape(len(nodes) - 1, n, 5))
    q = np.concatenate(parts, axis=1)                           # (m - 1, samples, 5)
    sizes = [1] * len(nodes) + [q.shape[1]] * len(q)
    values = checker.group_clearances(np.concatenate([q_nodes, q.reshape(-1, 5)]), sizes)
    return [float(c) for c in values[:len(nodes)]], [float(c) for c in values[len(nodes):]]


def _clearance_floor(checker, q):
    """Lower bounds (n,) of the clearance of configurations, exact by FCL where below 0."""
    rots, poss = checker.frames(q)
    bound = checker._lower_bounds(rots, poss, RESOLUTION).reshape(len(q), -1)
    low = bound.min(axis=1)
    for n in np.flatnonzero(low < checker.margin):
        low[n] = checker._exact_clearance(bound[n], rots[:, n], poss[:, n])
    return low


def continuous_valid(checker, a, b, floor=1e-6, compiled=True):
    """
    Check a valid segment between its samples: True when no link can touch there.

    The rule checks samples at most ``RESOLUTION`` apart. Between two samples with
    clearances c_i and c_j (beyond the margin) every configuration is clear when
    c_i + c_j >= the largest link-point motion between them (``LEVERS``: clearance is
    1-Lipschitz in it). Intervals where that fails are halved, level by level (the
    midpoints of the tool-tip line solved by IK, of the joint-space line interpolated),
    until they hold, a midpoint is not clear (False), or the motion is below ``floor``
    (m). Bounds first, FCL only where a bound is below the margin.

    Along the tool-tip line the configurations are not on a line: theta1 and d2 change
    monotonically, d3 (the distance from the base axis) need not, so its part of the motion
    is bounded by the horizontal distance of the two tool-tip points (d3 is 1-Lipschitz in
    it), which makes the motion to and from any point between at most the bound used.

    ``compiled``: first ``_validity_kernel.continuous_clear`` (the same samples, those
    within the clearance of an earlier one skipped by conservative advancement, the
    halving depth first; bounds only), and the NumPy loops below only where a sample or a
    midpoint needs FCL; False: the NumPy loops always (the reference, test_paths_batch.py).
    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    if not checker.obstacles:
        return True
    if compiled:
        budget.check('the collision checks')
        verdict = continuous_clear(
            np.ascontiguousarray(a), np.ascontiguousarray(b), float(floor), checker._ik_params,
            LEVERS, checker.margin, RESOLUTION,
            checker._fixed_rot, checker._fixed_pos, checker._revolute, checker._frames,
            checker.offsets, checker._halves, checker._radii, checker._sections,
            checker.centres, checker.bounds, checker.kinds, checker.extents)
        if verdict != 2:
            return bool(verdict)
    q_a, q_b = checker.ik(np.array([a, b]))
    lines = [(checker.ik(a + checker._samples(np.linalg.norm(b - a)) * (b - a)), True),
             (checker.joint_samples(q_a, q_b), False)]
    levers = LEVERS.copy()
    levers[2] = 0.0                     # tool-tip line: d3's part by the horizontal distance
    horizontal = float(np.hypot(*(b - a)[:2]))
    for q, cartesian in lines:
        s = np.linspace(0.0, 1.0, len(q))
        low = _clearance_floor(checker, q) - checker.margin
        left, right = s[:-1], s[1:]
        q_left, q_right, c_left, c_right = q[:-1], q[1:], low[:-1], low[1:]
        while len(left):
            moved = np.abs(q_right - q_left) @ levers + (right - left) * horizontal * \
                LEVERS[2] if cartesian else np.abs(q_right - q_left) @ LEVERS
            open_ = (c_left + c_right < moved) & (moved > floor)
            if not open_.any():
                break
            left, right = left[open_], right[open_]
            q_left, q_right = q_left[open_], q_right[open_]
            c_left, c_right = c_left[open_], c_right[open_]
            mid = 0.5 * (left + right)
            q_mid = checker.ik(a + mid[:, None] * (b - a)) if cartesian else \
                q_a + mid[:, None] * (q_b - q_a)
            c_mid = _clearance_floor(checker, q_mid) - checker.margin
            if (c_mid < 0).any():
                return False
            left, right = np.concatenate([left, mid]), np.concatenate([mid, right])
            q_left, q_right = np.concatenate([q_left, q_mid]), np.concatenate([q_mid, q_right])
            c_left, c_right = np.concatenate([c_left, c_mid]), np.concatenate([c_mid, c_right])
    return True
