"""
Numba kernels of the validity checker (core/planning/validity.py documents the maths).

``link_frames`` is ``RpcRobot.joint_frames`` for the five joint frames, written out per
sample (the NumPy version spends its time in small-array overhead at the 10-200 samples of a
segment check); test_paths.py checks that both agree.
"""
import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def link_frames(q, fixed_rot, fixed_pos, revolute, rots, poss):
    """
    Fill rots (5, n, 3, 3) and poss (5, n, 3) with the joint frames J_1 .. J_5 of q (n, 5).

    fixed_rot (5, 3, 3), fixed_pos (5, 3): the fixed transforms F_0 = identity, F_1 .. F_4
    placing each joint frame in its parent (``RpcRobot.fixed_transforms`` shifted by one).
    """
    rot = np.empty((3, 3))
    tmp = np.empty((3, 3))
    pos = np.empty(3)
    for n in range(q.shape[0]):
        rot[:] = 0.0
        rot[0, 0] = rot[1, 1] = rot[2, 2] = 1.0
        pos[:] = 0.0
        for i in range(5):
            for r in range(3):
                pos[r] += rot[r, 0] * fixed_pos[i, 0] + rot[r, 1] * fixed_pos[i, 1] + \
                    rot[r, 2] * fixed_pos[i, 2]
            for r in range(3):
                for c in range(3):
                    tmp[r, c] = rot[r, 0] * fixed_rot[i, 0, c] + rot[r, 1] * fixed_rot[i, 1, c] + \
                        rot[r, 2] * fixed_rot[i, 2, c]
            if revolute[i]:
                cq, sq = math.cos(q[n, i]), math.sin(q[n, i])
                for r in range(3):
                    a, b = tmp[r, 0], tmp[r, 1]
                    rot[r, 0] = a * cq + b * sq
                    rot[r, 1] = -a * sq + b * cq
                    rot[r, 2] = tmp[r, 2]
            else:
                rot[:] = tmp
                for r in range(3):
                    pos[r] += rot[r, 2] * q[n, i]
            rots[i, n] = rot
            poss[i, n] = pos


def frame_tables(robot):
    """
    Return the constant inputs of :func:`link_frames` for ``robot``.

    fixed_rot (5, 3, 3), fixed_pos (5, 3): F_0 = identity, then ``RpcRobot.fixed_transforms``
    F_1 .. F_4 (see its joint_frames); revolute (5,) bool.
    """
    from rpc_planning.core.model.kinematics import REVOLUTE
    fixed = [(np.eye(3), np.zeros(3))] + list(robot.fixed_transforms[:4])
    return (np.array([f[0] for f in fixed], dtype=float),
            np.array([f[1] for f in fixed], dtype=float),
            np.asarray(REVOLUTE, dtype=bool))


def joint_frames(q, tables):
    """Joint frames J_1 .. J_5 of q (n, 5): rotations (5, n, 3, 3), positions (5, n, 3)."""
    q = np.ascontiguousarray(q, dtype=float)
    rots, poss = np.empty((5, len(q), 3, 3)), np.empty((5, len(q), 3))
    link_frames(q, *tables, rots, poss)
    return rots, poss


SPHERE, BOX, CYLINDER = 0, 1, 2   # obstacle kinds of ``lower_bounds`` (cubes are boxes)
INSIDE = 1e-5       # m: a link axis point this deep inside an obstacle is a sure contact
FCL_TOLERANCE = 1e-6   # m: never certify a pair that FCL's GJK/EPA may put lower
GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
SEARCH_STEPS = 16      # golden-section steps: the bracket shrinks to 0.618^16 = 4.6e-4 of 2 h


@numba.njit(cache=True, nogil=True)
def _solid_gap(kind, px, py, pz, centre, extent):
    """Return a point's distance to a box or vertical cylinder (0 inside), and if INSIDE in."""
    dx, dy, dz = px - centre[0], py - centre[1], pz - centre[2]
    if kind == CYLINDER:
        radial = math.hypot(dx, dy)
        gap = math.hypot(max(radial - extent[0], 0.0), max(abs(dz) - extent[2], 0.0))
        inside = radial < extent[0] - INSIDE and abs(dz) < extent[2] - INSIDE
    else:
        ex, ey, ez = abs(dx) - extent[0], abs(dy) - extent[1], abs(dz) - extent[2]
        gap = math.sqrt(max(ex, 0.0) ** 2 + max(ey, 0.0) ** 2 + max(ez, 0.0) ** 2)
        inside = ex < -INSIDE and ey < -INSIDE and ez < -INSIDE
    return gap, inside


@numba.njit(cache=True, nogil=True)
def _footprint_gap(kind, px, py, centre, extent):
    """Return the horizontal distance of (px, py) to an obstacle's footprint (0 inside)."""
    dx, dy = px - centre[0], py - centre[1]
    if kind == BOX:
        return math.hypot(max(abs(dx) - extent[0], 0.0), max(abs(dy) - extent[1], 0.0))
    if kind == CYLINDER:
        return max(math.hypot(dx, dy) - extent[0], 0.0)
    return math.hypot(dx, dy)          # a sphere: its centre's footprint, a point


@numba.njit(cache=True, nogil=True)
def _prism_bound(kind, c0, c1, c2, ux, uy, half, width, height, centre, extent, radius):
    """
    Lower bound of the distance of a prism to an obstacle, or -inf if none is found.

    The prism: the horizontal 2-D capsule (centre (c0, c1), unit direction (ux, uy), half
    length ``half``, radius ``width``) times the vertical interval c2 +- ``height``. A link
    whose axis is vertical (a cylinder of the capsule's radius and half length) or
    horizontal (its section's horizontal and vertical half extents) lies inside it. Against
    a box or vertical cylinder, which are prisms too, the distance of two prisms is
    hypot(horizontal gap, vertical gap): a bound when positive. Against a sphere, the
    distance of its centre minus ``radius``, also when negative.
    """
    lo, hi = -half, half
    t1, t2 = hi - GOLDEN * (hi - lo), lo + GOLDEN * (hi - lo)
    g1 = _footprint_gap(kind, c0 + t1 * ux, c1 + t1 * uy, centre, extent)
    g2 = _footprint_gap(kind, c0 + t2 * ux, c1 + t2 * uy, centre, extent)
    for _ in range(SEARCH_STEPS if half > 0.0 else 0):
        if g1 <= g2:
            hi, t2, g2 = t2, t1, g1
            t1 = hi - GOLDEN * (hi - lo)
            g1 = _footprint_gap(kind, c0 + t1 * ux, c1 + t1 * uy, centre, extent)
        else:
            lo, t1, g1 = t1, t2, g2
            t2 = lo + GOLDEN * (hi - lo)
            g2 = _footprint_gap(kind, c0 + t2 * ux, c1 + t2 * uy, centre, extent)
    t = 0.5 * (lo + hi)
    horizontal = _footprint_gap(kind, c0 + t * ux, c1 + t * uy, centre, extent) - \
        (hi - lo) - width
    vertical = abs(c2 - centre[2]) - height - (0.0 if kind == SPHERE else extent[2])
    gap = math.hypot(max(horizontal, 0.0), max(vertical, 0.0))
    if kind == SPHERE:
        return gap - radius if gap > 0.0 else -np.inf
    return gap if gap > 0.0 else -np.inf


@numba.njit(cache=True, nogil=True)
def _capsule_bound(kind, c0, c1, c2, ax, ay, az, h, radius, centre, extent, value):
    """
    Improve a bound ``value`` by the capsule against a box or cylinder solid, or -inf.

    Golden-section search (one new evaluation per iteration) of the axis' distance to the
    solid; -inf when the axis point found lies deeper than INSIDE in it.
    """
    lo, hi = -h, h
    t1, t2 = hi - GOLDEN * (hi - lo), lo + GOLDEN * (hi - lo)
    g1, _ = _solid_gap(kind, c0 + t1 * ax, c1 + t1 * ay, c2 + t1 * az, centre, extent)
    g2, _ = _solid_gap(kind, c0 + t2 * ax, c1 + t2 * ay, c2 + t2 * az, centre, extent)
    for _ in range(SEARCH_STEPS if h > 0.0 else 0):
        if g1 <= g2:
            hi, t2, g2 = t2, t1, g1
            t1 = hi - GOLDEN * (hi - lo)
            g1, _ = _solid_gap(kind, c0 + t1 * ax, c1 + t1 * ay, c2 + t1 * az, centre, extent)
        else:
            lo, t1, g1 = t1, t2, g2
            t2 = lo + GOLDEN * (hi - lo)
            g2, _ = _solid_gap(kind, c0 + t2 * ax, c1 + t2 * ay, c2 + t2 * az, centre, extent)
    t = 0.5 * (lo + hi)
    gap, inside = _solid_gap(kind, c0 + t * ax, c1 + t * ay, c2 + t * az, centre, extent)
    if inside:
        return -np.inf
    if gap > hi - lo:        # (else the axis may enter: keep the bound given)
        return max(value, gap - (hi - lo) - radius)
    return value


@numba.njit(cache=True, nogil=True)
def lower_bounds(rots, poss, frames, offsets, halves, radii, sections, centres, bounds, kinds,
                 extents, margin, out):
    """
    Fill out (n, L, K) with lower bounds of the link-obstacle distances, -inf for sure contacts.

    Each link is enclosed in a capsule (frame ``frames[j]``, centre at ``offsets[j]`` in it,
    axis its z, half length ``halves[j]``, radius ``radii[j]``). First the capsule against
    the obstacle's circumscribed sphere (``centres[k]``, ``bounds[k]``); where that is below
    ``margin``, the capsule against the obstacle's own solid (``kinds[k]``, half extents
    ``extents[k]``; a sphere's is its circumscribed one): the distance to a convex solid along
    the axis segment is convex, so a golden-section search gives its minimum d up to the final
    bracket (1-Lipschitz), and for d > 0, d - radius is a bound, also when negative
    (translating the capsule by radius - d separates it). An axis point deeper than INSIDE in
    the solid is a contact for sure (a point of the link's solid inside the obstacle's
    interior): -inf. Where the bound is
    still below ``margin`` and the capsule's axis is vertical or horizontal (the tool
    pointing down, the arm), the link's enclosing prism (``_prism_bound``; ``sections[j]``:
    the half extents of a box link's section along its frame's x and y, a cylinder's radius
    twice, 0 for a sphere link) may give a closer one.
    """
    for n in range(rots.shape[1]):
        for j in range(frames.shape[0]):
            f = frames[j]
            o0, o1, o2 = offsets[j, 0], offsets[j, 1], offsets[j, 2]
            c0 = poss[f, n, 0] + rots[f, n, 0, 0] * o0 + rots[f, n, 0, 1] * o1 + \
                rots[f, n, 0, 2] * o2
            c1 = poss[f, n, 1] + rots[f, n, 1, 0] * o0 + rots[f, n, 1, 1] * o1 + \
                rots[f, n, 1, 2] * o2
            c2 = poss[f, n, 2] + rots[f, n, 2, 0] * o0 + rots[f, n, 2, 1] * o1 + \
                rots[f, n, 2, 2] * o2
            ax, ay, az = rots[f, n, 0, 2], rots[f, n, 1, 2], rots[f, n, 2, 2]
            h = halves[j]
            for k in range(centres.shape[0]):
                dx, dy, dz = centres[k, 0] - c0, centres[k, 1] - c1, centres[k, 2] - c2
                along = min(max(dx * ax + dy * ay + dz * az, -h), h)
                ex, ey, ez = dx - along * ax, dy - along * ay, dz - along * az
                axis_gap = math.sqrt(ex * ex + ey * ey + ez * ez)
                value = axis_gap - radii[j] - bounds[k]
                if kinds[k] == SPHERE and axis_gap < bounds[k] - INSIDE:
                    value = -np.inf
                # The prism first (cheap, and exact for the tool pointing down), then the
                # capsule against the solid (which also finds sure contacts).
                if margin > value > -np.inf and sections[j, 0] > 0.0:
                    if abs(az) > 1.0 - 1e-9:       # vertical axis: a cylinder around it
                        value = max(value, _prism_bound(
                            kinds[k], c0, c1, c2, 1.0, 0.0, 0.0, radii[j], h, centres[k],
                            extents[k], bounds[k]))
                    elif abs(az) < 1e-9:           # horizontal axis
                        norm = math.hypot(ax, ay)
                        ux, uy = ax / norm, ay / norm
                        # The section's half extents across the axis, horizontally and
                        # vertically (its frame's x and y columns).
                        xs, ys = sections[j, 0], sections[j, 1]
                        width = abs(-uy * rots[f, n, 0, 0] + ux * rots[f, n, 1, 0]) * xs + \
                            abs(-uy * rots[f, n, 0, 1] + ux * rots[f, n, 1, 1]) * ys
                        height = abs(rots[f, n, 2, 0]) * xs + abs(rots[f, n, 2, 1]) * ys
                        value = max(value, _prism_bound(
                            kinds[k], c0, c1, c2, ux, uy, h, width, height, centres[k],
                            extents[k], bounds[k]))
                if margin > value > -np.inf and kinds[k] != SPHERE:
                    value = _capsule_bound(kinds[k], c0, c1, c2, ax, ay, az, h, radii[j],
                                           centres[k], extents[k], value)
                out[n, j, k] = value - FCL_TOLERANCE


@numba.njit(cache=True, nogil=True)
def _ik(point, ik, out):
    """
    Solve the IK of one tool-tip point (Eq. 4.27-4.31), as ``ValidityChecker.ik``.

    ik = (d1, d4, d5 sin theta4, d5 cos theta4, theta4, theta5).
    """
    out[0] = math.atan2(-point[0], point[1])
    out[1] = point[2] - ik[2] - ik[0]
    out[2] = math.hypot(point[0], point[1]) - ik[1] - ik[3]
    out[3] = ik[4]
    out[4] = ik[5]


@numba.njit(cache=True, nogil=True)
def check_segments(starts, ends, spacing, ik, box, limits, levers, margin, fixed_rot,
                   fixed_pos, revolute, frames, offsets, halves, radii, sections, centres,
                   bounds, kinds, extents):
    """
    Check tool-tip segments starts[k] -> ends[k] (K, 3) by the box, the limits and the bounds.

    The samples of ``ValidityChecker.segment_valid``: np.linspace steps no longer than
    ``spacing`` along the tool-tip line and, between the ends' configurations, along the
    joint-space line (``levers``). A sample outside the box (1e-9 m) or the limits (box[0],
    box[1]; limits[0], limits[1]; 1e-9) or with a sure contact refutes the segment
    (status 1). Along each line, a sample with bound b >= ``margin`` certifies the later
    samples that move less than b - margin from it (conservative advancement, skipped);
    samples with a smaller bound are returned for FCL (status 2). Status 0: all clear.

    Returns
    -------
    status : (K,) int64
    uncertain : (m, 5) configurations for FCL, and their segment (m,) int64

    """
    n_seg = starts.shape[0]
    status = np.zeros(n_seg, np.int64)
    capacity = 64
    unc = np.empty((capacity, 5))
    unc_seg = np.empty(capacity, np.int64)
    count = 0
    rots = np.empty((5, 1, 3, 3))
    poss = np.empty((5, 1, 3))
    out = np.empty((1, frames.shape[0], centres.shape[0]))
    q = np.empty((1, 5))
    q_a = np.empty(5)
    q_b = np.empty(5)
    last_q = np.empty(5)
    point = np.empty(3)
    for k in range(n_seg):
        first_unc = count
        _ik(starts[k], ik, q_a)
        _ik(ends[k], ik, q_b)
        length = 0.0
        travel = 0.0
        for d in range(3):
            length += (ends[k, d] - starts[k, d]) ** 2
        for d in range(5):
            travel += abs(q_b[d] - q_a[d]) * levers[d]
        for line in range(2):
            n = int(math.ceil((math.sqrt(length) if line == 0 else travel) / spacing)) + 1
            n = max(n, 2)
            certified_below = -1.0      # the current certificate: radius, around last_q
            i = 0
            while i < n and status[k] != 1:
                s = i / (n - 1.0)
                if line == 0:
                    for d in range(3):
                        point[d] = starts[k, d] + s * (ends[k, d] - starts[k, d])
                        if point[d] < box[0, d] - 1e-9 or point[d] > box[1, d] + 1e-9:
                            status[k] = 1
                    _ik(point, ik, q[0])
                else:
                    for d in range(5):
                        q[0, d] = q_a[d] + s * (q_b[d] - q_a[d])
                for d in range(5):
                    if q[0, d] < limits[0, d] - 1e-9 or q[0, d] > limits[1, d] + 1e-9:
                        status[k] = 1
                if status[k] == 1 or centres.shape[0] == 0:
                    i += 1
                    continue
                if certified_below > 0.0:
                    moved = 0.0
                    for d in range(5):
                        moved += abs(q[0, d] - last_q[d]) * levers[d]
                    if moved < certified_below:
                        i += 1
                        continue
                link_frames(q, fixed_rot, fixed_pos, revolute, rots, poss)
                lower_bounds(rots, poss, frames, offsets, halves, radii, sections, centres,
                             bounds, kinds, extents, margin, out)
                low = np.inf
                for j in range(frames.shape[0]):
                    for o in range(centres.shape[0]):
                        low = min(low, out[0, j, o])
                if low == -np.inf:
                    status[k] = 1
                elif low < margin:
                    status[k] = 2
                    if count == capacity:
                        capacity *= 2
                        unc = np.concatenate((unc, np.empty((capacity - count, 5))))
                        unc_seg = np.concatenate((unc_seg, np.empty(capacity - count,
                                                                    np.int64)))
                    unc[count] = q[0]
                    unc_seg[count] = k
                    count += 1
                    certified_below = -1.0
                else:
                    certified_below = low - margin
                    last_q[:] = q[0]
                i += 1
        if status[k] == 1:
            count = first_unc          # refuted: its uncertain samples are not needed
    return status, unc[:count], unc_seg[:count]


@numba.njit(cache=True, nogil=True)
def outermost_blocked(grid, ik, box, limits, levers, margin, fixed_rot, fixed_pos, revolute,
                      frames, offsets, halves, radii, sections, centres, bounds, kinds,
                      extents):
    """
    Scan each row of grid (D, S, O, 3) inwards for its outermost blocked point.

    A tool-tip point is blocked when it is inside the box and its IK within the limits
    (1e-9, as ``check_segments``) and one of its link bounds is below ``margin``; it is out
    of reach when it is outside the box or the limits. Each row (the offsets of one
    direction and fraction, increasing) is scanned from its last point inwards and stops at
    the first blocked one: the detour map (``path_detour``) needs only that index, and the
    innermost point out of reach beyond it. A point with bound b >= margin certifies the
    next ones of its row whose link points move less than b - margin from it (``levers``,
    conservative advancement).

    Returns
    -------
    last : (D, S) int64
        Index of the outermost blocked point, -1 if none.
    outer : (D, S) int64
        Index of the innermost point out of reach beyond ``last``, O if none.

    """
    n_dir, n_frac, n_off = grid.shape[0], grid.shape[1], grid.shape[2]
    last = np.full((n_dir, n_frac), -1, np.int64)
    outer = np.full((n_dir, n_frac), n_off, np.int64)
    rots = np.empty((5, 1, 3, 3))
    poss = np.empty((5, 1, 3))
    out = np.empty((1, frames.shape[0], centres.shape[0]))
    q = np.empty((1, 5))
    last_q = np.empty(5)
    for d in range(n_dir):
        for s in range(n_frac):
            certified_below = -1.0
            for o in range(n_off - 1, -1, -1):
                reach = True
                for c in range(3):
                    if grid[d, s, o, c] < box[0, c] - 1e-9 or grid[d, s, o, c] > box[1, c] + 1e-9:
                        reach = False
                if reach:
                    _ik(grid[d, s, o], ik, q[0])
                    for c in range(5):
                        if q[0, c] < limits[0, c] - 1e-9 or q[0, c] > limits[1, c] + 1e-9:
                            reach = False
                if not reach:
                    outer[d, s] = o
                    certified_below = -1.0
                    continue
                if certified_below > 0.0:
                    moved = 0.0
                    for c in range(5):
                        moved += abs(q[0, c] - last_q[c]) * levers[c]
                    if moved < certified_below:
                        continue
                link_frames(q, fixed_rot, fixed_pos, revolute, rots, poss)
                lower_bounds(rots, poss, frames, offsets, halves, radii, sections, centres,
                             bounds, kinds, extents, margin, out)
                low = np.inf
                for j in range(frames.shape[0]):
                    for k in range(centres.shape[0]):
                        low = min(low, out[0, j, k])
                if low < margin:
                    last[d, s] = o
                    break
                certified_below = low - margin
                last_q[:] = q[0]
    return last, outer


@numba.njit(cache=True, nogil=True)
def bisect_clear(s, q, low, todo, cartesian, a, b, horizontal, floor, ik, levers, margin,
                 resolution, fixed_rot, fixed_pos, revolute, frames, offsets, halves, radii,
                 sections, centres, bounds, kinds, extents):
    """
    Halve the intervals between samples q (m, 5) at s (m,) of one line until they are clear.

    ``validity_batch.continuous_valid``'s loop for one line (the tool-tip line a-b (3,)
    when ``cartesian``, else the joint-space line a-b (5,)), depth first instead of level by
    level: the same intervals are halved, so the same verdict. low (m,): the samples'
    clearance floors minus the margin; todo (m - 1,): the intervals to check (the others
    are known to be clear). An interval (s_i, s_j) is clear when
    c_i + c_j >= the link-point motion between its ends (``levers``; along the tool-tip
    line levers[2] is replaced by the horizontal distance ``horizontal`` times s_j - s_i)
    or that motion is at most ``floor``; else its midpoint's floor is computed from the
    bounds (refined up to ``resolution``, as ``_clearance_floor``).

    Returns
    -------
    int
        1 clear, 0 a midpoint has a sure contact (a bound of -inf: not clear), 2 a
        midpoint's bound is below ``margin`` (its exact clearance needs FCL: the caller
        decides).

    """
    m = q.shape[0]
    capacity = 64 if m < 32 else 2 * m
    s_l = np.empty(capacity)
    s_r = np.empty(capacity)
    q_l = np.empty((capacity, 5))
    q_r = np.empty((capacity, 5))
    c_l = np.empty(capacity)
    c_r = np.empty(capacity)
    top = 0
    for i in range(m - 1, 0, -1):          # the first interval on top
        if not todo[i - 1]:
            continue
        s_l[top], s_r[top] = s[i - 1], s[i]
        q_l[top], q_r[top] = q[i - 1], q[i]
        c_l[top], c_r[top] = low[i - 1], low[i]
        top += 1
    rots = np.empty((5, 1, 3, 3))
    poss = np.empty((5, 1, 3))
    out = np.empty((1, frames.shape[0], centres.shape[0]))
    q_mid = np.empty((1, 5))
    point = np.empty(3)
    while top > 0:
        top -= 1
        moved = 0.0
        for d in range(5):
            if not (cartesian and d == 2):
                moved += abs(q_r[top, d] - q_l[top, d]) * levers[d]
        if cartesian:
            moved += (s_r[top] - s_l[top]) * horizontal * levers[2]
        if c_l[top] + c_r[top] >= moved or moved <= floor:
            continue
        mid = 0.5 * (s_l[top] + s_r[top])
        if cartesian:
            for d in range(3):
                point[d] = a[d] + mid * (b[d] - a[d])
            _ik(point, ik, q_mid[0])
        else:
            for d in range(5):
                q_mid[0, d] = a[d] + mid * (b[d] - a[d])
        link_frames(q_mid, fixed_rot, fixed_pos, revolute, rots, poss)
        lower_bounds(rots, poss, frames, offsets, halves, radii, sections, centres, bounds,
                     kinds, extents, resolution, out)
        c_mid = np.inf
        for j in range(frames.shape[0]):
            for k in range(centres.shape[0]):
                c_mid = min(c_mid, out[0, j, k])
        if c_mid < margin:
            return 0 if c_mid == -np.inf else 2
        c_mid -= margin
        if top + 2 > capacity:
            capacity *= 2
            s_l = np.concatenate((s_l, np.empty(capacity - s_l.shape[0])))
            s_r = np.concatenate((s_r, np.empty(capacity - s_r.shape[0])))
            c_l = np.concatenate((c_l, np.empty(capacity - c_l.shape[0])))
            c_r = np.concatenate((c_r, np.empty(capacity - c_r.shape[0])))
            q_l = np.concatenate((q_l, np.empty((capacity - q_l.shape[0], 5))))
            q_r = np.concatenate((q_r, np.empty((capacity - q_r.shape[0], 5))))
        # the right half pushed above, the left half in place
        s_l[top + 1], s_r[top + 1], c_l[top + 1], c_r[top + 1] = mid, s_r[top], c_mid, c_r[top]
        q_l[top + 1], q_r[top + 1] = q_mid[0], q_r[top]
        s_r[top], c_r[top] = mid, c_mid
        q_r[top] = q_mid[0]
        top += 2
    return 1


@numba.njit(cache=True, nogil=True)
def _motion(q, s, i, j, cartesian, horizontal, levers):
    """Largest link-point motion between samples i and j of a line (``bisect_clear``)."""
    moved = 0.0
    for d in range(5):
        if not (cartesian and d == 2):
            moved += abs(q[j, d] - q[i, d]) * levers[d]
    if cartesian:
        moved += (s[j] - s[i]) * horizontal * levers[2]
    return moved


@numba.njit(cache=True, nogil=True)
def _floor_at(q, i, margin, resolution, fixed_rot, fixed_pos, revolute, frames, offsets,
              halves, radii, sections, centres, bounds, kinds, extents):
    """Smallest link-obstacle bound of sample i of q (refined up to ``resolution``)."""
    rots = np.empty((5, 1, 3, 3))
    poss = np.empty((5, 1, 3))
    out = np.empty((1, frames.shape[0], centres.shape[0]))
    link_frames(q[i:i + 1], fixed_rot, fixed_pos, revolute, rots, poss)
    lower_bounds(rots, poss, frames, offsets, halves, radii, sections, centres, bounds, kinds,
                 extents, resolution, out)
    c = np.inf
    for j in range(frames.shape[0]):
        for k in range(centres.shape[0]):
            c = min(c, out[0, j, k])
    return c


@numba.njit(cache=True, nogil=True)
def continuous_clear(a, b, floor, ik, levers, margin, resolution, fixed_rot, fixed_pos,
                     revolute, frames, offsets, halves, radii, sections, centres, bounds,
                     kinds, extents):
    """
    ``validity_batch.continuous_valid`` by the bounds alone, for the tool-tip segment a-b.

    The samples of both lines as ``ValidityChecker`` takes them (np.linspace steps no
    longer than ``resolution`` along the tool-tip line, and along the joint-space line by
    ``levers``), their clearance floors from the bounds (refined up to ``resolution``) where
    conservative advancement does not already clear them, then ``bisect_clear`` on the
    intervals left. 1 clear, 0 not clear, 2 a sample's or a midpoint's bound is below
    ``margin`` (FCL needed: the caller decides). Every clear verdict is one of the rule
    (clearance is 1-Lipschitz in the motion bound), so it never accepts what the NumPy
    loops refute; test_paths_batch.py checks that the verdicts agree.
    """
    q_a = np.empty(5)
    q_b = np.empty(5)
    _ik(a, ik, q_a)
    _ik(b, ik, q_b)
    length = 0.0
    travel = 0.0
    for d in range(3):
        length += (b[d] - a[d]) ** 2
    for d in range(5):
        travel += abs(q_b[d] - q_a[d]) * levers[d]
    horizontal = math.hypot(b[0] - a[0], b[1] - a[1])
    point = np.empty(3)
    for line in range(2):
        n = max(2, int(math.ceil((math.sqrt(length) if line == 0 else travel) /
                                 resolution)) + 1)
        s = np.empty(n)
        q = np.empty((n, 5))
        step = 1.0 / (n - 1)
        for i in range(n):                  # np.linspace(0, 1, n)
            s[i] = i * step if i < n - 1 else 1.0
            if line == 0:
                for d in range(3):
                    point[d] = a[d] + s[i] * (b[d] - a[d])
                _ik(point, ik, q[i])
            else:
                for d in range(5):
                    q[i, d] = q_a[d] + s[i] * (q_b[d] - q_a[d])
        # Conservative advancement: a sample with floor c (beyond the margin) clears every
        # configuration that moves less than c from it, up to the farthest such sample
        # (along the tool-tip line the motion to a point between is bounded as in the
        # halving); the next floor is computed there. Only intervals it leaves open go to
        # the halving, with both ends' floors.
        low = np.full(n, np.nan)
        todo = np.zeros(n - 1, np.bool_)
        c = _floor_at(q, 0, margin, resolution, fixed_rot, fixed_pos, revolute, frames,
                      offsets, halves, radii, sections, centres, bounds, kinds, extents)
        if c < margin:
            return 2
        low[0] = c - margin
        i = 0
        while i < n - 1:
            j = i + 1
            while j < n and _motion(q, s, i, j, line == 0, horizontal, levers) <= low[i]:
                j += 1
            if j == n:
                break
            i_next = j - 1 if j > i + 1 else j
            c = _floor_at(q, i_next, margin, resolution, fixed_rot, fixed_pos, revolute,
                          frames, offsets, halves, radii, sections, centres, bounds, kinds,
                          extents)
            if c < margin:
                return 2
            low[i_next] = c - margin
            if i_next == i + 1:
                todo[i] = True
            i = i_next
        verdict = bisect_clear(s, q, low, todo, line == 0, a if line == 0 else q_a,
                               b if line == 0 else q_b, horizontal, floor, ik, levers,
                               margin, resolution, fixed_rot, fixed_pos, revolute, frames,
                               offsets, halves, radii, sections, centres, bounds, kinds,
                               extents)
        if verdict != 1:
            return verdict
    return 1
