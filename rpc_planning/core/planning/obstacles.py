"""
Obstacle primitives in the base frame and exact robot-obstacle distance with python-fcl.

Obstacles (thesis section 4.2): cylinders (vertical axis), spheres, cubes and boxes, static,
SI units, poses as a centre position (axis-aligned boxes). Each link of the RPC is an FCL
primitive placed by forward kinematics; sizes are in ``LINK_GEOMETRY`` and documented in
docs/robot_model.md.
"""
import dataclasses
import math

import numpy as np

from rpc_planning.core.errors import InvalidInputError
from rpc_planning.core.planning import budget
from rpc_planning.core.planning._collision_kernel import BALL, BOX, CYLINDER, pair_bounds

OBSTACLE_TYPES = ('cylinder', 'sphere', 'cube', 'box')
MAX_EXTENT = 100.0   # m: anything farther or larger is a unit error, not an obstacle
# m: below 1 mm an obstacle is float noise or a unit error (mm sent as m); FCL's signed
# distance also loses its precision there (a 1e-300 m sphere read as a collision).
MIN_EXTENT = 1e-3


@dataclasses.dataclass(frozen=True)
class Obstacle:
    """
    One obstacle.

    Attributes
    ----------
    kind : str
        'cylinder', 'sphere', 'cube' or 'box'.
    position : ndarray, shape (3,)
        Centre in the base frame rpc_base (m).
    size : ndarray, shape (3,)
        Full extents along x, y, z (m): a cylinder is (2r, 2r, h), a sphere (2r, 2r, 2r).
    ident : str

    """

    kind: str
    position: np.ndarray
    size: np.ndarray
    ident: str = ''

    @property
    def radius(self):
        """Footprint radius: cylinder/sphere radius, or the circumscribed sphere's for boxes."""
        if self.kind in ('cylinder', 'sphere'):
            return float(self.size[0] / 2)
        return float(np.linalg.norm(self.size) / 2)

    @property
    def leaves_base_axis(self):
        """True when the footprint (``radius``) leaves x = y = 0 free: the RPC can go around."""
        return float(np.hypot(*self.position[:2])) > self.radius

    @property
    def z_range(self):
        return (float(self.position[2] - self.size[2] / 2),
                float(self.position[2] + self.size[2] / 2))

    def to_dict(self):
        out = {'id': self.ident, 'type': self.kind, 'position': self.position.tolist()}
        if self.kind == 'cylinder':
            out.update(radius=float(self.size[0] / 2), height=float(self.size[2]))
        elif self.kind == 'sphere':
            out.update(radius=float(self.size[0] / 2))
        elif self.kind == 'cube':
            out.update(edge=float(self.size[0]))
        else:
            out.update(size=self.size.tolist())
        return out

    def contains(self, points):
        """Mask of points (..., 3) strictly inside the obstacle volume."""
        d = np.asarray(points, float) - self.position
        if self.kind == 'sphere':
            return np.sum(d ** 2, -1) < (self.size[0] / 2) ** 2
        if self.kind == 'cylinder':
            return (np.sum(d[..., :2] ** 2, -1) < (self.size[0] / 2) ** 2) & \
                (np.abs(d[..., 2]) < self.size[2] / 2)
        return np.all(np.abs(d) < self.size / 2, axis=-1)


def _positive(value, what, ident):
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InvalidInputError(f'obstacle {ident!r}: {what} must be a number, got {value!r}') \
            from None
    if not math.isfinite(number) or number <= 0 or number > MAX_EXTENT:
        raise InvalidInputError(f'obstacle {ident!r}: {what} must be a finite positive length '
                                f'in metres (at most {MAX_EXTENT:g}), got {value!r}')
    if number < MIN_EXTENT:
        raise InvalidInputError(f'obstacle {ident!r}: {what} = {number:.3g} m is below '
                                f'{MIN_EXTENT:g} m; send metres (not mm), or drop the obstacle')
    return number


def obstacle_from_dict(data, index=0):
    """Build and validate an :class:`Obstacle` from a scenario/request entry."""
    if not isinstance(data, dict):
        raise InvalidInputError(f'obstacle #{index} must be an object, got {type(data).__name__}')
    ident = str(data.get('id', f'obstacle_{index}'))
    kind = data.get('type')
    if kind not in OBSTACLE_TYPES:
        raise InvalidInputError(f'obstacle {ident!r}: unknown type {kind!r}; use one of '
                                f'{", ".join(OBSTACLE_TYPES)}')
    try:
        position = np.asarray(data.get('position', ()), dtype=float).reshape(-1)
    except (TypeError, ValueError):
        position = np.zeros(0)
    if position.shape != (3,) or not np.all(np.isfinite(position)):
        raise InvalidInputError(f'obstacle {ident!r}: position must be 3 finite numbers (m)')
    if np.abs(position).max() > MAX_EXTENT:
        raise InvalidInputError(f'obstacle {ident!r}: position {position.tolist()} is more than '
                                f'{MAX_EXTENT:g} m from the base; send metres in the rpc_base '
                                'frame')
    if kind == 'cylinder':
        radius = _positive(data.get('radius'), 'radius', ident)
        size = np.array([2 * radius, 2 * radius, _positive(data.get('height'), 'height', ident)])
    elif kind == 'sphere':
        size = np.full(3, 2 * _positive(data.get('radius'), 'radius', ident))
    elif kind == 'cube':
        size = np.full(3, _positive(data.get('edge'), 'edge', ident))
    else:
        raw = data.get('size')
        if not isinstance(raw, (list, tuple)) or len(raw) != 3:
            raise InvalidInputError(f'obstacle {ident!r}: box size must be 3 edge lengths (m)')
        size = np.array([_positive(v, 'box edge', ident) for v in raw])
    return Obstacle(kind=kind, position=position, size=size, ident=ident)


# Link primitives, in the joint frame J_i of core/model/robot.py (see docs/robot_model.md).
# (kind, dimensions, offset in J_i): cylinders are (radius, length) along the frame's z.
LINK_NAMES = ('column', 'carriage', 'arm', 'wrist', 'tool')
LINK_GEOMETRY = (
    None,                                             # base column: inside the sector origin
    ('box', (0.10, 0.08, 0.10), (0.0, -0.02, 0.0)),   # vertical carriage around the column
    ('box', (0.05, 0.05, 0.43), (0.0, 0.0, -0.035)),  # radial arm, along e_r, to the wrist
    ('sphere', (0.03,), (0.0, 0.0, 0.0)),             # compact wrist (pitch) housing
    ('cylinder', (0.015, 0.16), (0.0, 0.0, 0.10)),    # tool, along its roll axis
)


def _cross_section_radius(geometry):
    """Circumscribed radius of a link primitive's section across its frame's z axis, m."""
    kind, dims, _ = geometry
    return math.hypot(dims[0], dims[1]) / 2 if kind == 'box' else dims[0]


# Half-width of the links that sweep over obstacles (arm, wrist, tool: links 3-5), by which the
# joint-space collision ranges are inflated to be conservative against this geometry: the
# largest circumscribed section radius, the arm's hypot(0.05, 0.05) / 2 = 0.0354 m, rounded
# up to the millimetre (0.036 m).
LINK_HALF_WIDTH = math.ceil(1000 * max(map(_cross_section_radius, LINK_GEOMETRY[2:]))) / 1000


class CollisionModel:
    """
    FCL model of the robot links and a set of obstacles.

    Parameters
    ----------
    robot : RpcRobot
    obstacles : list of Obstacle

    """

    def __init__(self, robot, obstacles):
        import fcl  # heavy optional import, only where distances are computed
        self._fcl = fcl
        self.robot = robot
        self.obstacles = list(obstacles)
        self.links = []
        for i, geom in enumerate(LINK_GEOMETRY):
            if geom is None:
                continue
            kind, dims, offset = geom
            shape = {'box': fcl.Box, 'cylinder': fcl.Cylinder, 'sphere': fcl.Sphere}[kind](*dims)
            self.links.append((i, fcl.CollisionObject(shape, fcl.Transform()),
                               np.asarray(offset, float)))
        self._request = fcl.DistanceRequest(enable_signed_distance=True)
        self._frame_tables = None   # link_frames' inputs, on first use (_joint_frames)
        self.obstacle_objects = []
        for obs in self.obstacles:
            if obs.kind == 'sphere':
                shape = fcl.Sphere(obs.size[0] / 2)
            elif obs.kind == 'cylinder':
                shape = fcl.Cylinder(obs.size[0] / 2, obs.size[2])
            else:
                shape = fcl.Box(*obs.size)
            self.obstacle_objects.append(
                fcl.CollisionObject(shape, fcl.Transform(obs.position.astype(float))))
        # Enclosing capsules of the links (half-length along the frame's z, radius) and
        # spheres of the obstacles, for the lower bounds of _pair_bounds.
        half_lengths, radii = [], []
        for i, _, _ in self.links:
            kind, dims, _ = LINK_GEOMETRY[i]
            if kind == 'box':
                half_lengths.append(dims[2] / 2)
                radii.append(float(np.hypot(dims[0], dims[1]) / 2))
            elif kind == 'cylinder':
                half_lengths.append(dims[1] / 2)
                radii.append(dims[0])
            else:
                half_lengths.append(0.0)
                radii.append(dims[0])
        self._half_lengths = np.array(half_lengths)
        self._link_radii = np.array(radii)
        # The obstacles themselves (ball, axis-aligned box, vertical cylinder) for the bounds.
        self._obstacle_centres = np.array([o.position for o in self.obstacles],
                                          dtype=float).reshape(-1, 3)
        self._obstacle_halves = np.array([o.size / 2 for o in self.obstacles],
                                         dtype=float).reshape(-1, 3)
        # Sphere link against ball obstacle: the exact distance of the centres less both radii.
        self._ball_pairs = np.array([[LINK_GEOMETRY[i][0] == 'sphere' and o.kind == 'sphere'
                                      for o in self.obstacles] for i, _, _ in self.links],
                                    dtype=bool).reshape(len(self.links), -1)
        self._ball_radii = np.array([[LINK_GEOMETRY[i][1][0] + o.size[0] / 2
                                      for o in self.obstacles] for i, _, _ in self.links],
                                    dtype=float).reshape(len(self.links), -1)
        self._obstacle_kinds = np.array([{'sphere': BALL, 'cylinder': CYLINDER}.get(o.kind, BOX)
                                         for o in self.obstacles], dtype=np.int64)

    def clearance(self, q, band=None, groups=None):
        """
        Signed distance between the robot and the nearest obstacle.

        Exact (python-fcl) but pruned: a link-obstacle pair is sent to FCL only when a lower
        bound of its distance (between capsules/spheres enclosing both shapes, see
        :meth:`_pair_bounds`) is below the smallest distance found so far for that
        configuration, so the minimum is unchanged and most FCL calls are skipped.

        Parameters
        ----------
        q : array_like, shape (..., 5)
            Joint configurations.
        band : float, optional
            Only the samples whose lower bound is within ``band`` of the batch minimum are
            computed exactly; every other sample gets its lower bound, which is then at or
            above ``minimum + band``. The minimum, its argument and every sample within
            ``band`` of it stay exact (what the final check needs: its minimum, and the local
            minima near it to refine), for a few FCL calls instead of one per sample.
            None: every sample exact.
        groups : sequence of int, optional
            With ``band``: the flattened samples are consecutive batches of these sizes, each
            with its own minimum (the same as one call per batch, with one bound pass).

        Returns
        -------
        ndarray, shape (...)
            Minimum over links and obstacles; negative (penetration depth) when colliding,
            +inf without obstacles.

        """
        q = np.asarray(q, float)
        flat = q.reshape(-1, 5)
        out = np.full(flat.shape[0], np.inf)
        if not self.obstacle_objects or not flat.shape[0]:
            return out.reshape(q.shape[:-1])
        bounds, centres, rots = self._pair_bounds(flat)
        rows = range(flat.shape[0])
        known = {}          # (sample, pair) -> FCL distance already computed
        if band is not None:
            out = bounds.min(axis=1)
            level = np.empty(flat.shape[0])
            edges = np.cumsum([0] + list(groups if groups is not None else [flat.shape[0]]))
            for a, b in zip(edges[:-1], edges[1:]):
                if b > a:
                    level[a:b] = self._batch_minimum(bounds[a:b], centres[:, a:b],
                                                     rots[:, a:b], known=known,
                                                     offset=a) + float(band)
            rows = np.flatnonzero(out < level)
        n_obs = len(self.obstacles)
        for count, n in enumerate(rows):
            if count % 32 == 0:
                budget.check('the collision checks')
            best = np.inf
            for pair in np.argsort(bounds[n]):
                if bounds[n, pair] >= best:
                    break
                distance = known.get((int(n), int(pair)))
                if distance is None:
                    link, k = divmod(int(pair), n_obs)
                    distance = self._distance(link, k, rots[link, n], centres[link, n])
                best = min(best, distance)
            out[n] = best
        return out.reshape(q.shape[:-1])

    def min_clearance(self, q, threshold=None):
        """
        Smallest :meth:`clearance` over a batch of configurations (..., 5), as a float.

        Pruned over the whole batch (a pair is checked only when its lower bound is below the
        batch minimum so far): the exact minimum with a handful of FCL calls for a segment or
        a densely sampled trajectory.

        With ``threshold`` only the answer to "is the minimum below it?" is exact: pairs whose
        lower bound is at or above it are never checked, the search stops at the first
        distance below it (returned), and ``threshold`` itself is returned when none is.
        """
        flat = np.asarray(q, float).reshape(-1, 5)
        if not self.obstacle_objects or not flat.shape[0]:
            return np.inf
        return self._batch_minimum(*self._pair_bounds(flat), threshold=threshold)

    def _batch_minimum(self, bounds, centres, rots, threshold=None, known=None, offset=0):
        """
        Return the pruned batch minimum of :meth:`min_clearance` from :meth:`_pair_bounds`.

        ``known``: a dict that receives every FCL distance computed, keyed (offset + sample,
        pair).
        """
        n_obs = len(self.obstacles)
        best = np.inf if threshold is None else float(threshold)
        order = np.argsort(bounds, axis=None)
        ranked = bounds.reshape(-1)[order]
        for index, bound in zip(order, ranked):
            if bound >= best:
                break
            n, pair = divmod(int(index), bounds.shape[1])
            link, k = divmod(pair, n_obs)
            distance = self._distance(link, k, rots[link, n], centres[link, n])
            if known is not None:
                known[(offset + n, pair)] = distance
            best = min(best, distance)
            if threshold is not None and best < threshold:
                break
        return float(best)

    def _pair_bounds(self, flat):
        """
        Bound every link-obstacle distance from below, shape (n, n_links * n_obs).

        Also returns the links' centres (n_links, n, 3) and rotations (n_links, n, 3, 3).

        Each link is enclosed in a capsule along its frame's z (the arm box and the tool
        cylinder) or a sphere (half-length 0), each obstacle is its exact solid;
        ``_collision_kernel.pair_bounds`` documents why the bound holds.
        """
        rots, poss = self._joint_frames(flat)
        centres, link_rots = [], []
        for i, _, offset in self.links:
            rot = rots[i]
            centres.append(poss[i] + rot @ offset)
            link_rots.append(rot)
        centres, link_rots = np.stack(centres), np.stack(link_rots)
        bounds = np.empty((flat.shape[0], len(self.links) * len(self.obstacles)))
        pair_bounds(np.ascontiguousarray(centres), np.ascontiguousarray(link_rots[..., :, 2]),
                    self._half_lengths, self._link_radii, self._obstacle_centres,
                    self._obstacle_halves, self._obstacle_kinds, bounds)
        return bounds, centres, link_rots

    def _joint_frames(self, flat):
        """
        Joint frames J_1 .. J_5 of flat (n, 5), as ``RpcRobot.joint_frames`` (its first five).

        By the validity checker's Numba kernel: the NumPy version spends most of the final
        check's clearance time in small-array overhead (issue 15).
        """
        from rpc_planning.core.planning._validity_kernel import frame_tables, joint_frames
        if self._frame_tables is None:
            self._frame_tables = frame_tables(self.robot)
        return joint_frames(flat, self._frame_tables)

    def pair_distance(self, link, k, rots, poss):
        """
        Signed FCL distance (m, negative = penetration depth) of one link to one obstacle.

        Parameters
        ----------
        link : int
            Index into ``self.links``.
        k : int
            Obstacle index.
        rots, poss : ndarray, shape (6, 3, 3), (6, 3)
            One configuration's joint frames (``RpcRobot.joint_frames``).

        """
        i, _, offset = self.links[link]
        return self._distance(link, k, rots[i], poss[i] + rots[i] @ offset)

    def _distance(self, link, k, rot, centre):
        """FCL signed distance between link ``link`` (index into self.links) and obstacle k."""
        budget.check('the collision checks')   # the planning budget reaches every FCL call
        fcl = self._fcl
        obj = self.links[link][1]
        gap = centre - self._obstacle_centres[k]
        if self._ball_pairs[link, k]:
            # Exact, and FCL's signed distance hangs for concentric shapes.
            return float(math.sqrt(gap.dot(gap)) - self._ball_radii[link, k])
        if gap.dot(gap) < 1e-14:   # FCL hangs on coincident centres
            centre = centre + np.array([1e-7, 0.0, 0.0])
        obj.setTransform(fcl.Transform(rot, centre))
        return float(fcl.distance(obj, self.obstacle_objects[k], self._request,
                                  fcl.DistanceResult()))

    def segment_clearance(self, q_a, q_b, n=11):
        """Minimum clearance along the joint-space segment from q_a to q_b (n samples)."""
        s = np.linspace(0.0, 1.0, n)[:, None]
        return self.min_clearance(q_a + s * (np.asarray(q_b) - q_a))
