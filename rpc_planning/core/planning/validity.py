"""
Geometric validity, the one truth for start, goal and path (issue 12).

A tool-tip point is valid when it lies inside the workspace box (Eq. 5.3-5.5; grown to
contain the start, :meth:`ValidityChecker.contain_start`), its inverse
kinematics (fixed tool angles, tool pointing down by default) is within the joint limits
(Table 4.2) and the FCL clearance of the link geometry (``obstacles.LINK_GEOMETRY``) to every
obstacle is >= ``margin``. A configuration (joint-space request) is valid when it is within the
limits and clear. A segment is valid when its samples, no farther apart than ``resolution``
(5 mm) along the straight tool-tip line and along the joint-space interpolation between its
end configurations, are all valid.

The thesis regions (Eq. 5.8) are not part of this rule: they are the stepping heuristic of
``path.plan_path``. Cost: each link is bounded by a capsule (and, with a vertical or
horizontal axis, a prism) and each obstacle by its circumscribed sphere and its own solid
(``_validity_kernel``); FCL distances are computed only for the pairs whose bound is below the
margin, so a check far from every obstacle needs none. Segments are checked by one compiled
kernel (sampling, IK, bounds, conservative advancement) and FCL for what it leaves open
(``validity_batch``).
"""
import numpy as np

from rpc_planning.core.planning import budget
from rpc_planning.core.planning._validity_kernel import BOX, CYLINDER, SPHERE, \
    check_segments, frame_tables, joint_frames, lower_bounds, outermost_blocked
from rpc_planning.core.planning.obstacles import LINK_GEOMETRY, LINK_NAMES, CollisionModel
from rpc_planning.core.thesis_tables import thesis_tables

# Eq. 5.3-5.5 (Fig. 5.2), in m: rows lower, upper corner (config/thesis_tables.yaml).
WORKSPACE_BOX = thesis_tables().workspace_box
RESOLUTION = 0.005   # m: the densest spacing the issue asks for (<= 5 mm)
# Farthest a link point lies from the base axis (m): the tool at full reach, d3_max + d4 +
# tool (Table 4.2/4.3; 0.675 m over the joint ranges), bounding how far a theta1 change moves
# any link point.
LINK_REACH = 0.70
# Largest displacement of any link point per unit change of each joint (m/rad, m/m): theta1
# through LINK_REACH, d2 and d3 one to one, theta4 and theta5 through the tool (0.181 m
# from the theta4 axis, 0.015 m from the theta5 axis). test_paths.py checks these levers.
LEVERS = np.array([LINK_REACH, 1.0, 1.0, 0.2, 0.2])


def _capsules():
    """
    Return (link index, half length, radius) of a capsule around each link primitive.

    The capsule runs along the joint frame's z axis through the primitive's centre.
    """
    out = []
    for i, geom in enumerate(LINK_GEOMETRY):
        if geom is None:
            continue
        kind, dims, _ = geom
        if kind == 'box':
            out.append((i, dims[2] / 2, float(np.hypot(dims[0], dims[1]) / 2)))
        elif kind == 'cylinder':
            out.append((i, dims[1] / 2, dims[0]))
        else:
            out.append((i, 0.0, dims[0]))
    return out


def _link_tables():
    """
    Build the capsules' tables of the kernels, fixed by LINK_GEOMETRY (once, shared).

    Offsets (L, 3) of the capsule centres in their frames, frame indices (L,), half lengths
    and radii (L,), half extents (L, 2) of each link's section across its axis (0: a
    sphere, no prism).
    """
    capsules = _capsules()
    tables = (np.array([LINK_GEOMETRY[i][2] for i, _, _ in capsules], dtype=float),
              np.array([i for i, _, _ in capsules]),
              np.array([h for _, h, _ in capsules], dtype=float),
              np.array([r for _, _, r in capsules], dtype=float),
              np.array([(0.0, 0.0) if LINK_GEOMETRY[i][0] == 'sphere' else
                        np.asarray(LINK_GEOMETRY[i][1][:2]) / 2
                        if LINK_GEOMETRY[i][0] == 'box' else
                        (LINK_GEOMETRY[i][1][0],) * 2 for i, _, _ in capsules], dtype=float))
    return tables


_LINK_TABLES = _link_tables()


def in_box(points, box=WORKSPACE_BOX):
    """Mask (n,) of the points (n, 3) inside ``box`` (2, 3), with 1 nm of round-off (m)."""
    points = np.atleast_2d(points)
    return np.all((points >= box[0] - 1e-9) & (points <= box[1] + 1e-9), axis=-1)


def box_containing(point, box=WORKSPACE_BOX):
    """
    Return the smallest axis-aligned box (2, 3) containing ``box`` (2, 3) and point (3,) (m).

    The path stage's valid region for a start outside the workspace box
    (:meth:`ValidityChecker.contain_start`, ``warm.reuse_path``).
    """
    point = np.asarray(point, dtype=float)
    return np.array([np.minimum(box[0], point), np.maximum(box[1], point)])


class ValidityChecker:
    """
    Validity of points, configurations and segments against one obstacle set.

    Parameters
    ----------
    robot : RpcRobot
    obstacles : list of Obstacle
    collision : CollisionModel, optional
        Reused when given (built from ``obstacles`` otherwise).
    tool_angles : (float, float), optional
        (theta4, theta5) for Cartesian points; (-pi/2, 0), tool pointing down, by default.
    margin : float
        Required clearance (m); 0 accepts touching.
    resolution : float
        Largest spacing of the samples along a segment (m).

    Attributes
    ----------
    box : ndarray, shape (2, 3)
        Lower and upper corner of the valid tool-tip region (m): the workspace box, grown by
        :meth:`contain_start` to contain a start outside it.

    """

    def __init__(self, robot, obstacles, collision=None, tool_angles=None, margin=0.0,
                 resolution=RESOLUTION):
        self.robot = robot
        self.obstacles = list(obstacles)
        self.collision = collision if collision is not None else (
            CollisionModel(robot, self.obstacles) if self.obstacles else None)
        self.tool_angles = tool_angles
        self.margin = float(margin)
        self.resolution = float(resolution)
        self.capsules = _capsules()
        self.offsets, self._frames, self._halves, self._radii, self._sections = _LINK_TABLES
        self.centres = np.array([o.position for o in self.obstacles]).reshape(-1, 3)
        # Circumscribed sphere of each obstacle (m).
        self.bounds = np.array([o.size[0] / 2 if o.kind == 'sphere' else
                                np.hypot(o.size[0] / 2, o.size[2] / 2) if o.kind == 'cylinder'
                                else np.linalg.norm(o.size) / 2 for o in self.obstacles])
        self.kinds = np.array([{'sphere': SPHERE, 'cylinder': CYLINDER}.get(o.kind, BOX)
                               for o in self.obstacles], dtype=np.int64)
        self.extents = np.array([o.size / 2 for o in self.obstacles]).reshape(-1, 3)
        self._frame_tables = frame_tables(robot)
        self._fixed_rot, self._fixed_pos, self._revolute = self._frame_tables
        self._angles = np.broadcast_to(np.asarray((-np.pi / 2, 0.0) if tool_angles is None
                                                  else tool_angles, float), (2,))
        self._d5_sin = robot.d5 * np.sin(self._angles[0])
        self._d5_cos = robot.d5 * np.cos(self._angles[0])
        self._ik_params = np.array([robot.d1, robot.d4, self._d5_sin, self._d5_cos,
                                    *self._angles])
        self.fcl_calls = 0
        self.joint_ranges = []
        self.box = np.array(WORKSPACE_BOX, dtype=float)

    def contain_start(self, point):
        """
        Grow :attr:`box` to contain the start tool-tip point (3,).

        The robot is where it is: a measured or splice state a few millimetres outside the
        box (tracking error at its edge) must be planned from, not refused. MoveIt's
        FixStartStateBounds adapter instead moves a start up to start_state_max_bounds_error
        beyond a joint bound onto it; moving the start here would be a jump, so the bounds
        grow to the start. The box grows only along the axes the start leaves it on, to the
        start's coordinate; goals and via points are still judged by the thesis box
        (``waypoint_verdicts``), and the joint limits and the clearance hold everywhere. The
        checker serves every leg of the request, so the slab between the box and the start is
        valid for all of them; the trajectory stage does not constrain the box at all (only
        the joint limits and the clearance), as before.
        """
        self.box = box_containing(point, self.box)

    # --- configurations -----------------------------------------------------------------

    def frames(self, q):
        """
        Compute the joint frames J_1 .. J_5 of q (n, 5) as ``RpcRobot.joint_frames``.

        Rotations (5, n, 3, 3), positions (5, n, 3), by a Numba kernel.
        """
        return joint_frames(q, self._frame_tables)

    def _lower_bounds(self, rots, poss, margin=None):
        """
        Link-obstacle distance lower bounds, shape (n, n_links, n_obstacles), -inf: contact.

        The kernel refines a pair's bound (prism, then capsule against the solid) only while
        it is below ``margin`` (the checker's by default): enough for a verdict.
        """
        budget.check('the collision checks')     # every kernel call polls the deadline
        out = np.empty((rots.shape[1], len(self.capsules), len(self.obstacles)))
        lower_bounds(rots, poss, self._frames, self.offsets, self._halves, self._radii,
                     self._sections, self.centres, self.bounds, self.kinds, self.extents,
                     self.margin if margin is None else float(margin), out)
        return out

    def bound_segments(self, starts, ends, spacing=None):
        """
        Settle tool-tip segments (K, 3) -> (K, 3) by the bounds (``_validity_kernel``).

        Returns status (K,): 0 valid, 1 refuted, 2 FCL needed at the returned
        configurations (m, 5), whose segments are the returned indices (m,).
        """
        budget.check('the collision checks')
        return check_segments(
            np.ascontiguousarray(starts, dtype=float), np.ascontiguousarray(ends, dtype=float),
            float(spacing or self.resolution), self._ik_params, self.box,
            self.robot.joint_limits, LEVERS, self.margin, self._fixed_rot, self._fixed_pos,
            self._revolute, self._frames, self.offsets, self._halves, self._radii,
            self._sections, self.centres, self.bounds, self.kinds, self.extents)

    def outermost_blocked(self, grid):
        """
        Index of the outermost point blocked by the bounds in each row of grid (D, S, O, 3).

        -1 where none is; see ``_validity_kernel.outermost_blocked`` (the detour map).
        """
        budget.check('the collision checks')
        return outermost_blocked(
            np.ascontiguousarray(grid, dtype=float), self._ik_params, self.box,
            self.robot.joint_limits, LEVERS, self.margin, self._fixed_rot, self._fixed_pos,
            self._revolute, self._frames, self.offsets, self._halves, self._radii,
            self._sections, self.centres, self.bounds, self.kinds, self.extents)

    def clearance(self, q):
        """
        Compute the exact clearance (m) of configurations.

        Parameters
        ----------
        q : array_like, shape (n, 5)
            Configurations.

        Returns
        -------
        ndarray, shape (n,)
            Negative = penetration depth; +inf without obstacles.

        """
        q = np.atleast_2d(np.asarray(q, float))
        if not self.obstacles:
            return np.full(len(q), np.inf)
        return self.group_clearances(q, len(q))

    def group_clearances(self, q, groups):
        """
        Compute the exact smallest clearance (m) of each group of configurations.

        Branch and bound over the sample-pairs of each group: FCL pairs by increasing
        bound, until the next bound exceeds the smallest distance found. The bounds are
        refined (prism, capsule against the solid) up to an upper estimate of the minima,
        the FCL distance of each group's lowest pair, so that a vertical tool's pairs with
        a box or a cylinder, whose prism bound is their distance, need no FCL call. A pair
        of a configuration met before (the same floats: a path's vertex is also the end of
        its segments' lines) reuses that FCL distance.

        Parameters
        ----------
        q : ndarray, shape (n, 5)
            Configurations.
        groups : int or sequence of int
            Number of consecutive groups of n / groups configurations each, or the sizes
            of the consecutive groups (summing to n).

        Returns
        -------
        ndarray, shape (number of groups,)
            Negative = penetration depth.

        """
        q = np.ascontiguousarray(q, dtype=float)
        rots, poss = self.frames(q)
        per_sample = len(self.capsules) * len(self.obstacles)
        sizes = np.full(groups, len(q) // groups) if np.isscalar(groups) else \
            np.asarray(groups, int)
        firsts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        bound = self._lower_bounds(rots, poss).reshape(-1)
        spans = [slice(f * per_sample, (f + n) * per_sample) for f, n in zip(firsts, sizes)]
        seeds = [int(np.argmin(bound[span])) for span in spans]
        known = {}                      # (configuration's bytes, pair) -> FCL distance

        def distance(first, flat):
            n, pair = divmod(flat, per_sample)
            key = (q[first + n].tobytes(), pair)
            if key not in known:
                known[key] = self._pair_distance(first, flat, rots, poss, per_sample)
            return known[key]

        best = np.array([distance(f, flat) for f, flat in zip(firsts, seeds)])
        # Refine each group's bounds only up to its own estimate (a pair bounded above it
        # cannot be the group's minimum; the largest estimate as one threshold refined far
        # more pairs than the search visits). A single configuration's few pairs are left
        # to FCL unrefined.
        for g in np.flatnonzero((sizes > 1) & (best > self.margin)):
            rows = slice(firsts[g], firsts[g] + sizes[g])
            bound[spans[g]] = self._lower_bounds(np.ascontiguousarray(rots[:, rows]),
                                                 np.ascontiguousarray(poss[:, rows]),
                                                 best[g]).reshape(-1)
        for g, span in enumerate(spans):
            group = bound[span]
            for flat in np.argsort(group):
                if group[flat] >= best[g]:
                    break
                if flat != seeds[g]:
                    best[g] = min(best[g], distance(firsts[g], int(flat)))
        return best

    def _pair_distance(self, first, flat, rots, poss, per_sample):
        """FCL distance of sample-pair ``flat`` of the group starting at sample ``first``."""
        self.fcl_calls += 1
        n, pair = divmod(flat, per_sample)
        link, obstacle = divmod(pair, len(self.obstacles))
        return self.collision.pair_distance(link, obstacle, rots[:, first + n],
                                            poss[:, first + n])

    def _exact_clearance(self, bound, rots, poss, best=np.inf, stop_below=-np.inf):
        """
        Return one configuration's exact clearance: FCL pairs by increasing capsule bound.

        The pairs are visited until the bound exceeds the smallest distance found.

        Parameters
        ----------
        bound : ndarray, shape (n_links * n_obstacles,)
            Lower bounds of every link-obstacle pair's distance.
        rots, poss : ndarray, shape (n_links, 3, 3) and (n_links, 3)
            The configuration's link frames.
        best : float
            A clearance already known: pairs bounded above it are skipped.
        stop_below : float
            Stop as soon as the clearance is below this.

        """
        for pair in np.argsort(bound):
            if bound[pair] >= best:
                break
            self.fcl_calls += 1
            link, obstacle = divmod(int(pair), len(self.obstacles))
            best = min(best, self.collision.pair_distance(link, obstacle, rots, poss))
            if best < stop_below:
                break
        return best

    def min_clearance(self, q):
        """
        Compute the exact smallest clearance (m) over configurations (n, 5).

        FCL pairs of all samples by increasing bound, until the next bound exceeds the
        smallest distance found (branch and bound over every sample-pair).
        """
        q = np.atleast_2d(np.asarray(q, float))
        if not self.obstacles:
            return np.inf
        return float(self.group_clearances(q, 1)[0])

    def segment_clearance(self, a, b, n=21):
        """
        Compute the exact clearance (m) along a segment, n samples (the report's value).

        Along the tool-tip segment a-b and the joint-space segment between their
        configurations, at n samples each.
        """
        s = np.linspace(0.0, 1.0, n)[:, None]
        q = self.ik(np.asarray(a, float) + s * (np.asarray(b, float) - a))
        return self.min_clearance(np.concatenate([q, q[0] + s * (q[-1] - q[0])]))

    def configs_valid(self, q, stop_early=False):
        """
        Mask (n,) of configurations within the joint limits and clear by ``margin``.

        Exact FCL distances are computed only where the capsule-sphere bound is below the
        margin, and a configuration with exact clearance c certifies every other one whose
        link points move less than c - margin from it (``LEVERS``, conservative advancement),
        so a segment near an obstacle costs a few FCL calls, not one per sample. With
        ``stop_early`` (segment checks) the mask is all False as soon as one configuration
        fails, and the coarse samples (every 8th) are visited first.
        """
        q = np.atleast_2d(np.asarray(q, float))
        ok = self.robot.within_limits(q)
        if stop_early and not ok.all():
            return np.zeros(len(q), bool)
        if not self.obstacles or not ok.any():
            return ok
        idx = np.flatnonzero(ok)
        sub = q[idx]
        rots, poss = self.frames(sub)
        bound = self._lower_bounds(rots, poss).reshape(len(idx), -1)
        lowest = bound.min(axis=1)
        contact = lowest == -np.inf        # an axis point inside an obstacle: no FCL needed
        if stop_early and contact.any():
            return np.zeros(len(q), bool)
        uncertain = np.flatnonzero((lowest < self.margin) & ~contact)
        if stop_early:
            uncertain = uncertain[np.argsort(uncertain % 8 != 0, kind='stable')]
        certified = np.zeros(len(idx), bool)
        valid = ~contact
        for n in uncertain:
            if certified[n]:
                continue
            clear = self._exact_clearance(bound[n], rots[:, n], poss[:, n],
                                          stop_below=self.margin)
            if clear < self.margin:
                if stop_early:
                    return np.zeros(len(q), bool)
                valid[n] = False
                continue
            moved = np.abs(sub[uncertain] - sub[n]) @ LEVERS
            certified[uncertain[moved < clear - self.margin]] = True
        ok[idx] = valid
        return ok

    def worst_contact(self, q):
        """
        Find the deepest link-obstacle penetration of one configuration.

        Returns (depth, obstacle id, link name), or None when nothing penetrates
        (clearance >= 0, touching allowed).
        """
        if not self.obstacles:
            return None
        rots, poss = self.frames(np.asarray(q, float)[None])
        bound = self._lower_bounds(rots, poss)[0]
        worst = None
        for j, (i, _, _) in enumerate(self.capsules):
            for k, obs in enumerate(self.obstacles):
                if bound[j, k] >= 0:       # a bound: this pair cannot penetrate
                    continue
                dist = self.collision.pair_distance(j, k, rots[:, 0], poss[:, 0])
                if dist < 0 and (worst is None or -dist > worst[0]):
                    worst = (-dist, obs.ident, LINK_NAMES[i])
        return worst

    # --- Cartesian points ---------------------------------------------------------------

    def inside_box(self, points):
        return in_box(points, self.box)

    def ik(self, points):
        """
        Solve the IK of tool-tip points (n, 3) with the fixed tool angles, shape (n, 5).

        ``RpcRobot.inverse_kinematics`` without its checks (Eq. 4.27-4.31).
        """
        points = np.atleast_2d(np.asarray(points, float))
        q = np.empty((len(points), 5))
        q[:, 0] = np.arctan2(-points[:, 0], points[:, 1])
        q[:, 1] = points[:, 2] - self._d5_sin - self.robot.d1
        q[:, 2] = np.hypot(points[:, 0], points[:, 1]) - self.robot.d4 - self._d5_cos
        q[:, 3:] = self._angles
        return q

    def points_valid(self, points, stop_early=False):
        """Mask (n,) of valid tool-tip points (box, joint limits, clearance)."""
        points = np.atleast_2d(np.asarray(points, float))
        ok = self.inside_box(points)
        if stop_early and not ok.all():
            return np.zeros(len(points), bool)
        if ok.any():
            sub = self.configs_valid(self.ik(points[ok]), stop_early)
            if stop_early and not sub.all():
                return np.zeros(len(points), bool)
            ok[ok] = sub
        return ok

    def _samples(self, length):
        return np.linspace(0.0, 1.0, max(2, int(np.ceil(length / self.resolution)) + 1))[:, None]

    def joint_samples(self, q_a, q_b):
        """
        Sample the joint-space segment q_a-q_b, shape (m, 5).

        No link point moves more than ``resolution`` between neighbours (``LEVERS``).
        """
        travel = np.abs(np.asarray(q_b, float) - q_a) @ LEVERS
        return q_a + self._samples(travel) * (np.asarray(q_b, float) - q_a)

    def segment_valid(self, a, b):
        """
        Check a segment: True when valid at every sample.

        Both the tool-tip segment a-b (m) and the joint-space segment between their
        configurations.
        """
        from rpc_planning.core.planning.validity_batch import segments_valid
        return bool(segments_valid(self, a, b)[0])

    def use_joint_ranges(self, robot, obstacles):
        """
        Also test the thesis' joint-space collision ranges in :meth:`segment_compatible`.

        These are the ranges of Eq. 5.52-5.54 that the trajectory stage constrains
        (``regions.JointSpaceCollision``, thesis form, one per obstacle with a sector).
        """
        from rpc_planning.core.planning.regions import JointSpaceCollision
        self.joint_ranges = [JointSpaceCollision(robot, o) for o in obstacles
                             if np.hypot(*o.position[:2]) > o.radius]

    def segment_compatible(self, a, b, n=21):
        """
        Check a tool-tip segment against the thesis' joint-space ranges: True when clear.

        The trajectory stage constrains its samples to lie outside these ranges, so a path
        inside them can be valid and still have no feasible trajectory. n samples along the
        tool-tip line and along the joint-space interpolation.
        """
        if not self.joint_ranges:
            return True
        s = np.linspace(0.0, 1.0, n)[:, None]
        q = self.ik(np.asarray(a, float) + s * (np.asarray(b, float) - a))
        q = np.concatenate([q, q[0] + s * (q[-1] - q[0])])
        return all(float(np.max(r.penetration(q))) <= 0 for r in self.joint_ranges)

    def joint_segment_valid(self, q_a, q_b):
        """Check the joint-space segment q_a-q_b: True when valid at every sample."""
        return bool(self.configs_valid(self.joint_samples(q_a, q_b), stop_early=True).all())
