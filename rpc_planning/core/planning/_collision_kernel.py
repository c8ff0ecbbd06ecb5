"""
Numba kernel of the lower bounds that prune the FCL queries of ``obstacles.CollisionModel``.

Each link is enclosed in a capsule (a segment along its frame's z, half-length ``half``, and
a radius; half = 0 for a sphere); each obstacle is its own convex solid (ball, axis-aligned
box, vertical cylinder), whose distance to a point is exact. For a capsule of radius r whose axis
segment S lies at distance d >= 0 from a convex obstacle enclosure B:
signed_distance(link, obstacle) >= d - r, also when negative (translating the capsule by
r - d along the closest-point direction separates it from B, so the penetration depth is at
most r - d, and the link inside the capsule penetrates no deeper). When the axis enters the
obstacle (d = 0) no bound is used (-inf: the pair is always checked).
"""
import math

import numba
import numpy as np

BALL, BOX, CYLINDER = 0, 1, 2
#: 1 / golden ratio, and the golden-section steps of the segment-to-obstacle distance.
INV_PHI = (math.sqrt(5.0) - 1.0) / 2.0
GOLDEN = 24


@numba.njit(cache=True, nogil=True)
def _box_distance(px, py, pz, ox, oy, oz, ex, ey, ez):
    dx = max(abs(px - ox) - ex, 0.0)
    dy = max(abs(py - oy) - ey, 0.0)
    dz = max(abs(pz - oz) - ez, 0.0)
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@numba.njit(cache=True, nogil=True)
def _cylinder_distance(px, py, pz, ox, oy, oz, radius, half_height):
    """Distance from a point to a solid vertical cylinder (0 inside)."""
    dr = max(math.hypot(px - ox, py - oy) - radius, 0.0)
    dz = max(abs(pz - oz) - half_height, 0.0)
    return math.hypot(dr, dz)


@numba.njit(cache=True, nogil=True)
def _enclosure_distance(kind, px, py, pz, ox, oy, oz, ex, ey, ez):
    if kind == CYLINDER:
        return _cylinder_distance(px, py, pz, ox, oy, oz, ex, ez)
    return _box_distance(px, py, pz, ox, oy, oz, ex, ey, ez)


@numba.njit(cache=True, nogil=True)
def pair_bounds(centres, axes, half, radius, obs_pos, obs_half, obs_kind, out):
    """
    out[n, l * K + k]: lower bound of the distance of link l to obstacle k in sample n.

    centres, axes : (L, N, 3); half, radius : (L,); obs_pos, obs_half : (K, 3);
    obs_kind : (K,) int, BALL (obs_half[k, 0] = radius), BOX or CYLINDER (obs_half = (r, r,
    h / 2)).
    """
    n_links, n_samples = centres.shape[0], centres.shape[1]
    n_obs = obs_pos.shape[0]
    for n in range(n_samples):
        for link in range(n_links):
            cx, cy, cz = centres[link, n, 0], centres[link, n, 1], centres[link, n, 2]
            ax, ay, az = axes[link, n, 0], axes[link, n, 1], axes[link, n, 2]
            h = half[link]
            for k in range(n_obs):
                ox, oy, oz = obs_pos[k, 0], obs_pos[k, 1], obs_pos[k, 2]
                if obs_kind[k] == BALL:
                    t = (ox - cx) * ax + (oy - cy) * ay + (oz - cz) * az
                    t = min(max(t, -h), h)
                    d = math.sqrt((cx + t * ax - ox) ** 2 + (cy + t * ay - oy) ** 2 +
                                  (cz + t * az - oz) ** 2)
                    bound = d - radius[link] - obs_half[k, 0]
                else:
                    ex, ey, ez = obs_half[k, 0], obs_half[k, 1], obs_half[k, 2]
                    kind = obs_kind[k]
                    # The distance to a convex set along a segment is convex: golden-section
                    # search (one evaluation per step, GOLDEN steps shrink the bracket to
                    # 0.618^GOLDEN of the segment, ~1e-5 m for the arm), then subtract the
                    # final bracket (the distance is 1-Lipschitz in t and its minimiser stays
                    # in the bracket). A sphere link (h = 0) needs one evaluation.
                    if h > 0.0:
                        lo, hi = -h, h
                        t1 = hi - INV_PHI * (hi - lo)
                        t2 = lo + INV_PHI * (hi - lo)
                        f1 = _enclosure_distance(kind, cx + t1 * ax, cy + t1 * ay,
                                                 cz + t1 * az, ox, oy, oz, ex, ey, ez)
                        f2 = _enclosure_distance(kind, cx + t2 * ax, cy + t2 * ay,
                                                 cz + t2 * az, ox, oy, oz, ex, ey, ez)
                        for _ in range(GOLDEN):
                            if f1 <= f2:
                                hi, t2, f2 = t2, t1, f1
                                t1 = hi - INV_PHI * (hi - lo)
                                f1 = _enclosure_distance(kind, cx + t1 * ax, cy + t1 * ay,
                                                         cz + t1 * az, ox, oy, oz, ex, ey, ez)
                            else:
                                lo, t1, f1 = t1, t2, f2
                                t2 = lo + INV_PHI * (hi - lo)
                                f2 = _enclosure_distance(kind, cx + t2 * ax, cy + t2 * ay,
                                                         cz + t2 * az, ox, oy, oz, ex, ey, ez)
                        d = min(f1, f2) - (hi - lo)
                    else:
                        d = _enclosure_distance(kind, cx, cy, cz, ox, oy, oz, ex, ey, ez)
                    bound = d - radius[link] if d > 0.0 else -np.inf
                # Margin for FCL's own tolerance (GJK/EPA): never prune a pair FCL puts lower.
                out[n, link * n_obs + k] = bound - 1e-6
