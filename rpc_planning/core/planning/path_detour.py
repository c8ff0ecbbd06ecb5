"""
Detour search: a short valid path through one or two via points, then pulled in (issue 12).

Beyond the thesis. For a leg a -> b whose straight segment is not valid, a map of blocked
tool-tip points is made around the segment: at fractions ``FRACTIONS`` of it, offsets
``OFFSETS`` across it, in ``DIRECTIONS`` directions (up first), classified by the distance
bounds alone in one kernel call. From it, each direction and via fraction gives the offset
a via point needs for both of its segments to clear the map (:func:`via_candidates`). The
shortest ``TRIES`` candidates are checked under the full validity rule (both segments of
every candidate at once, ``validity_batch.first_valid_group``: most are settled by the
bounds, FCL runs only up to the first valid one). The map sees the tool-tip lines only;
the full check also covers the joint-space interpolation. When no single via point does,
two are tried (:func:`detour`).

:func:`tighten` then shortens a valid path (this detour, a stepping or an OMPL path) under
the same rule: each interior vertex is pulled towards the chord of its neighbours as far as
valid (the largest of ``PULLS`` of the way), and optionally each corner cut (one vertex
replaced by two on its segments), all trial cuts of one vertex checked in one call. Every
move keeps every segment valid, so the result is valid and no longer than the input.
"""
import math

import numpy as np

from rpc_planning.core.planning.validity_batch import first_valid_group

DIRECTIONS = 8                             # across the segment, 45 degrees apart, up first
FRACTIONS = np.arange(1, 8) / 8            # along it
OFFSETS = np.array([0.0, 0.02, 0.04, 0.07, 0.1, 0.14, 0.19, 0.25, 0.32])   # m, across it
INFLATE = ((1.1, 0.01), (1.5, 0.03))       # the needed offset times a, plus b (m): two tries
TRIES = 6                                  # candidates fully checked per try
NESTED = 3                                 # first vias a second one is searched from
LONGEST = 1.5                              # longest two-via detour, times the straight line
COARSE = None                              # no refuting pre-pass (the full pass stops early)
PULLS = (0.5, 0.25, 0.125)     # fractions of the way to the neighbours' chord (not 1: see _pull)
CUTS = (0.5, 0.3, 0.18, 0.1, 0.05)         # corner cuts, fractions of the adjacent segments


_ANGLE = np.arange(DIRECTIONS) * 2 * np.pi / DIRECTIONS
_COS, _SIN = np.cos(_ANGLE)[:, None], np.sin(_ANGLE)[:, None]
# _RATIO[v, j]: the offset at fraction j per unit offset at the via fraction v.
_S = FRACTIONS
_RATIO = np.where(_S[None, :] <= _S[:, None], _S[None, :] / _S[:, None],
                  (1 - _S[None, :]) / (1 - _S[:, None]))
_NEEDED = np.append(OFFSETS, np.inf)        # by the outermost blocked index + 1
_VIA_FRACTIONS = np.tile(FRACTIONS, DIRECTIONS)   # s_v of each (direction, fraction) row
_UPPER = np.concatenate([[0.0], 0.5 * (OFFSETS[:-1] + OFFSETS[1:]), [np.inf]])  # by outer


def _across(direction):
    """Two unit vectors across ``direction`` (3,): the vertical's part first, then the side."""
    up = np.array([0.0, 0.0, 1.0]) - direction[2] * direction
    if math.sqrt(up @ up) < 0.1:           # a near-vertical segment: start along x
        up = np.array([1.0, 0.0, 0.0]) - direction[0] * direction
    up /= math.sqrt(up @ up)
    d, u = direction, up                   # d x u, written out (np.cross is slow on (3,))
    return up, np.array([d[1] * u[2] - d[2] * u[1], d[2] * u[0] - d[0] * u[2],
                         d[0] * u[1] - d[1] * u[0]])


def via_candidates(checker, a, b):
    """
    Candidate via points for the leg a -> b, from a map of the blocked points.

    The points a + s (b - a) + o e (s in FRACTIONS, o in OFFSETS, e one of DIRECTIONS
    across the segment) are classified blocked or not by the distance bounds alone, in one
    kernel call that scans each direction and fraction from the largest offset inwards
    (``ValidityChecker.outermost_blocked``). m(s) is the offset beyond the outermost
    blocked one. A via point at fraction s_v and offset o puts the segment a -> v
    at offset o s / s_v at fraction s (and v -> b at o (1 - s) / (1 - s_v)), so it clears the
    map when o >= max over s of m(s) s_v / s (likewise beyond s_v). Those offsets, per
    direction and s_v, give the candidates. Points out of reach (outside the box or the
    joint limits) beyond the blocked ones bound the offset from above in the same way: u(s),
    halfway to the first of them, gives o <= min over s of u(s) s_v / s; a candidate whose
    interval is empty is dropped (on bench_paths.py's blocked legs, most of the first
    candidates that failed did so on the joint limits before). The map sees the tool-tip
    lines only, not the joint-space interpolation, so every candidate is still checked in
    full.

    Returns
    -------
    directions : ndarray, shape (n, 3)
        Unit offset directions; n <= DIRECTIONS x len(FRACTIONS) (those with a finite offset).
    offsets : ndarray, shape (n,)
        The offsets (m) the map asks for.
    fractions : ndarray, shape (n,)
        The via fractions s_v. The via point is a + s_v (b - a) + offset x direction;
        :func:`detour` inflates the offsets (at most halfway to the limits) and sorts by
        path length.
    limits : ndarray, shape (n,)
        The largest offsets (m) the points out of reach allow.

    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    direction = (b - a) / math.sqrt((b - a) @ (b - a))
    up, side = _across(direction)
    ring = _COS * up + _SIN * side                                             # (D, 3)
    grid = ((a + FRACTIONS[:, None] * (b - a))[None, :, None] +
            OFFSETS[None, None, :, None] * ring[:, None, None])                 # (D, S, O, 3)
    # m(s): the offset after the outermost blocked one (inf when that is the last); u(s):
    # halfway from the last reachable offset beyond it to the first one out of reach.
    if checker.obstacles:
        last, outer = checker.outermost_blocked(grid)
    else:
        last, outer = np.full(grid.shape[:2], -1), np.full(grid.shape[:2], len(OFFSETS))
    needed, upper = _NEEDED[last + 1], _UPPER[outer]                            # (D, S)
    offset = np.max(needed[:, None, :] / _RATIO[None], axis=2).reshape(-1)     # (D V,)
    limit = np.min(upper[:, None, :] / _RATIO[None], axis=2).reshape(-1)
    keep = np.isfinite(offset) & (offset < limit)
    return (np.repeat(ring, len(FRACTIONS), axis=0)[keep], offset[keep],
            _VIA_FRACTIONS[keep], limit[keep])


def _first_path(checker, paths, extra):
    """Index of the first valid path among paths (n, m, 3) (``extra`` on every segment)."""
    size = paths.shape[1] - 1
    accept = None if extra is None else (
        lambda g: all(extra(p, q) for p, q in zip(paths[g, :-1], paths[g, 1:])))
    return first_valid_group(checker, paths[:, :-1].reshape(-1, 3),
                             paths[:, 1:].reshape(-1, 3), size, accept, COARSE)


def detour(checker, a, b, extra=None, depth=2):
    """
    Find a short valid path a -> v -> b through one via point, else through two.

    One via: :func:`via_candidates`, the shortest first. Two vias (``depth`` 2): for the
    first ``NESTED`` candidates of the last try one of whose segments is valid, a one-via
    detour of the other segment (for a goal behind two obstacles, where a single via
    point sees neither end past both); the shortest of them, if it is shorter than
    ``LONGEST`` times the straight segment (a longer one goes round the obstacles, and the
    stepping or OMPL do better).

    Parameters
    ----------
    checker : ValidityChecker
        The validity rule.
    a, b : ndarray, shape (3,)
        Valid leg ends (m).
    extra : callable, optional
        (p, q) -> bool, a further test every segment must pass (the trajectory stage's
        joint-space ranges in full plans).
    depth : int
        1: one via point only.

    Returns
    -------
    ndarray, shape (3, 3) or (4, 3), or None

    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    dirs, offsets, fractions, limits = via_candidates(checker, a, b)
    vias = np.empty((0, 3))
    for scale, add in INFLATE:
        inflated = np.minimum(offsets * scale + add, 0.5 * (offsets + limits))
        vias = a + fractions[:, None] * (b - a) + inflated[:, None] * dirs
        vias = vias[checker.inside_box(vias)]
        length = np.linalg.norm(vias - a, axis=1) + np.linalg.norm(b - vias, axis=1)
        vias = vias[np.argsort(length, kind='stable')[:TRIES]]
        paths = np.stack([np.repeat(a[None], len(vias), 0), vias,
                          np.repeat(b[None], len(vias), 0)], axis=1)
        found = _first_path(checker, paths, extra) if len(paths) else -1
        if found >= 0:
            return paths[found]
    if depth < 2:
        return None

    def valid(p, q):
        return checker.segment_valid(p, q) and (extra is None or extra(p, q))

    nested, best, shortest = 0, None, LONGEST * np.linalg.norm(b - a)
    for via in vias:
        if nested == NESTED:
            break
        path = None
        if valid(a, via):
            nested += 1
            rest = detour(checker, via, b, extra, depth - 1)
            path = None if rest is None else np.vstack([a[None], rest])
        elif valid(via, b):
            nested += 1
            front = detour(checker, a, via, extra, depth - 1)
            path = None if front is None else np.vstack([front, b[None]])
        if path is not None and _length(path) < shortest:
            best, shortest = path, _length(path)
    return best


def _length(path):
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def _pull(checker, points, i, extra):
    """
    Move vertex i (in place) towards its neighbours' chord as far as valid; True if moved.

    The largest of ``PULLS`` that keeps both segments valid: the trial paths in one call, the
    largest pull first (the full check stops at the first valid one; on bench_paths.py's
    scenes the largest is valid in half the pulls, so this makes fewer checks than a
    bisection, and needs no monotonicity).
    The chord itself is not tried: for a detour it is the refuted straight segment, and after
    the shortcut it is not valid either (else the vertex would be gone).
    """
    before, here, after = points[i - 1], points[i], points[i + 1]
    chord = after - before
    s = np.clip(np.dot(here - before, chord) / np.dot(chord, chord), 0.0, 1.0)
    target = before + s * chord
    if np.linalg.norm(target - here) < 1e-4:
        return False
    trials = here + np.array(PULLS)[:, None] * (target - here)
    n = len(PULLS)
    found = _first_path(checker, np.stack([np.repeat(before[None], n, 0), trials,
                                           np.repeat(after[None], n, 0)], axis=1), extra)
    if found < 0:
        return False
    points[i] = trials[found]
    return True


def _cut(checker, points, i, extra):
    """Replace vertex i by two points on its segments, as far from it as valid."""
    before, here, after = points[i - 1], points[i], points[i + 1]
    cuts = np.array(CUTS)[:, None]
    first, second = here + cuts * (before - here), here + cuts * (after - here)
    n = len(cuts)
    found = _first_path(checker, np.stack([np.repeat(before[None], n, 0), first, second,
                                           np.repeat(after[None], n, 0)], axis=1), extra)
    if found < 0:
        return None
    return np.concatenate([points[:i], [first[found], second[found]], points[i + 1:]])


def tighten(checker, points, extra=None, cut=False, max_vertices=8):
    """
    Shorten a valid path (n, 3): pull each vertex in, and optionally cut its corners.

    Parameters
    ----------
    checker : ValidityChecker
        The validity rule.
    points : ndarray, shape (n, 3)
        A valid path, ends included.
    extra : callable, optional
        As in :func:`detour`.
    cut : bool
        Then also cut each corner once (while the path has fewer than ``max_vertices``).
        On bench_paths.py's scenes the pull alone already gives paths shorter than OMPL's
        simplified ones; the cut shortens them by another 1-2 % at about the cost of the
        detour search itself.
    max_vertices : int
        See ``cut``.

    Returns
    -------
    ndarray, shape (m, 3), same ends, valid, no longer than ``points``.

    """
    points = np.array(points, float)
    for i in range(1, len(points) - 1):
        _pull(checker, points, i, extra)
    i = 1
    while cut and i < len(points) - 1 and len(points) < max_vertices:
        shorter = _cut(checker, points, i, extra)
        if shorter is not None:
            points = shorter
            i += 1
        i += 1
    return points
