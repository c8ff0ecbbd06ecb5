"""
Replanning against a changed obstacle set: remaining-trajectory check, splice.

ROS-free; the planner node calls it when the obstacle set changes while a trajectory executes
(docs/ros_interface.md, "Replanning").

* :func:`first_contact` checks the remaining trajectory, on the published sample grid, against
  the links' FCL geometry (``CollisionModel``).
* The stop, when the remaining trajectory comes too close, is in ``braking`` (``plan_stop``,
  ``BrakeTable``, ``restart_stop``).
* :func:`start_from`, :func:`remaining_waypoints` and :func:`state_at` set up the replan
  (its start state and the waypoints still ahead), :func:`grown` the margin it keeps from
  the new obstacles, :class:`PlanningTimeEstimate` the planning time reserved before a
  splice.
"""
import math

import numpy as np

from rpc_planning.core.planning.obstacles import LINK_GEOMETRY
from rpc_planning.core.planning.verify import published_times


def _link_capsule(geom):
    """Capsule around a link primitive: (axis (3,) in its frame, half-length, radius)."""
    kind, dims, _ = geom
    if kind == 'sphere':
        return np.zeros(3), 0.0, float(dims[0])
    if kind == 'cylinder':   # (radius, length) along z
        return np.array([0.0, 0.0, 1.0]), 0.5 * float(dims[1]), float(dims[0])
    long = int(np.argmax(dims))
    axis = np.eye(3)[long]
    others = [float(d) for k, d in enumerate(dims) if k != long]
    return axis, 0.5 * float(dims[long]), 0.5 * float(np.hypot(*others))


def distance_bound(robot, collision, q):
    """
    Bound the links' distance to the obstacles from below, by bounding capsules.

    Each link is inside a capsule along its longest axis, each obstacle inside its
    circumscribed sphere; the capsule-to-sphere distance is never more than the FCL distance,
    so samples with a large bound need no FCL call.

    Parameters
    ----------
    robot : RpcRobot
        The robot model.
    collision : CollisionModel
        The obstacles (their positions and sizes).
    q : ndarray, shape (n, 5)
        Joint configurations.

    Returns
    -------
    ndarray, shape (n,)
        Lower bound of each configuration's distance [m].

    """
    rots, poss = robot.joint_frames(q)
    bound = np.full(q.shape[0], np.inf)
    for i, geom in enumerate(LINK_GEOMETRY):
        if geom is None:
            continue
        axis, half, radius = _link_capsule(geom)
        centre = poss[i] + rots[i] @ np.asarray(geom[2], float)       # (n, 3)
        direction = rots[i] @ axis                                    # (n, 3)
        for obstacle in collision.obstacles:
            rel = obstacle.position - centre
            along = np.clip(np.einsum('nk,nk->n', rel, direction), -half, half)
            gap = np.linalg.norm(rel - along[:, None] * direction, axis=-1)
            bound = np.minimum(bound, gap - radius - 0.5 * float(np.linalg.norm(obstacle.size)))
    return bound


def clearance_along(robot, collision, q, clearance, first_only=False, chunk=8,
                    stop_below=None):
    """
    Clearance of configurations q (n, 5) in order, exact wherever it decides.

    FCL where the bound is below ``clearance`` + 2 cm, the (smaller) bound elsewhere.

    With ``first_only`` the FCL calls stop at the first configuration below ``stop_below``
    (default ``clearance``); later ones keep their bound.
    """
    stop_below = clearance if stop_below is None else stop_below
    gaps = distance_bound(robot, collision, q)
    near = np.flatnonzero(gaps < clearance + 0.02)
    for k in range(0, near.size, chunk if first_only else max(near.size, 1)):
        index = near[k:k + (chunk if first_only else near.size)]
        gaps[index] = collision.clearance(q[index])
        if first_only and np.any(gaps[index] < stop_below):
            break
    return gaps


def clearance_profile(trajectory, collision, t_from, period, clearance, stop_below=None):
    """
    Clearance of the remaining trajectory on the sample grid: (t (n,), gaps (n,)).

    Exact (FCL) wherever it is below ``clearance`` + 2 cm, a lower bound elsewhere; with
    ``stop_below`` the FCL calls end after the first sample below it (the rest keep their
    bound: only the part before a contact matters to a stop).
    """
    end = float(trajectory.duration[0])
    t = published_times(end, period, t_from)
    q = trajectory.evaluate(t[None], 0)[0, 0]
    return t, clearance_along(collision.robot, collision, q, clearance,
                              first_only=stop_below is not None, stop_below=stop_below)


def contact_in(profile, clearance):
    """First time of a clearance profile below ``clearance``, or None."""
    t, gaps = profile
    below = np.flatnonzero(gaps < clearance)
    return float(t[below[0]]) if below.size else None


def first_contact(trajectory, collision, t_from, period, clearance=0.0):
    """
    First time >= t_from at which the trajectory comes closer than ``clearance``.

    Parameters
    ----------
    trajectory : SplineBatch or WarpedTrajectory (one candidate)
        The trajectory to check.
    collision : CollisionModel
        The links' FCL geometry against the obstacles to check.
    t_from : float
        Time from which on it is checked.
    period : float
        Sample spacing (the published grid: what the controller interpolates between).
    clearance : float
        Required distance [m].

    Returns
    -------
    (t_contact or None, min_clearance)
        ``t_contact`` is the first sample below ``clearance``; None when the rest is clear.
        ``min_clearance`` is a lower bound of the clearance up to the contact (exact below
        ``clearance`` + 2 cm).

    """
    end = float(trajectory.duration[0])
    t = published_times(end, period, t_from)
    q = trajectory.evaluate(t[None], 0)[0, 0]
    gaps = clearance_along(collision.robot, collision, q, clearance, first_only=True)
    below = np.flatnonzero(gaps < clearance)
    return (float(t[below[0]]) if below.size else None), float(gaps.min())


def state_at(trajectory, t):
    """Boundary state at time t: dict(q (5,), derivatives (3, 5)) for ``plan(start_state=)``."""
    states = trajectory.evaluate(np.array([[float(t)]]), 3)[:, 0, 0]
    return {'q': states[0], 'derivatives': states[1:4]}


class PlanningTimeEstimate:
    """
    Planning time to reserve before a splice, from the measured planning times.

    The estimate is ``factor`` times the largest of the last ``window`` measurements (in the
    node's clock, so sim time under ``use_sim_time``), at least ``floor``. Replans (from a
    splice or a rest state, ``kind`` 'route' or 'rest') are estimated from replans once one
    has been measured: a replan starts from a known path and plans in a fraction of a full
    plan's time (docs/benchmarks.md, "Replan latency"), so full plans would reserve too much
    and leave no route before the braking point. Until then, from every plan. Routes are
    estimated from the routes among the last :data:`ROUTE_MEMORY` replans: a route from a
    moving state took 0.08 to 1.3 s where a plan from rest took 0.1 s (docs/loop.md), and a
    plan from rest that took 16 s under load had kept every route from being tried for the
    next five reactions. With no route among them, from the replans again: one slow route
    made an estimate so long that no route was tried, so none was measured, and the estimate
    stayed (red team, docs/reliability.md). An estimate too short costs a route that misses
    its splice, and the stop runs on.
    """

    REPLAN_KINDS = ('route', 'rest')
    #: Replans a route's measurement counts for.
    ROUTE_MEMORY = 10

    def __init__(self, initial, factor=1.5, window=5, floor=0.05):
        self.samples = []
        self.replans = []            # (kind, seconds) of the last replans, oldest first
        self.initial = float(initial)
        self.factor = float(factor)
        self.window = int(window)
        self.floor = float(floor)

    @property
    def replan_samples(self):
        """The last ``window`` replans' times (s)."""
        return [seconds for _, seconds in self.replans[-self.window:]]

    @property
    def route_samples(self):
        """The times (s) of the last ``window`` routes among the last ROUTE_MEMORY replans."""
        return [seconds for kind, seconds in self.replans[-self.ROUTE_MEMORY:]
                if kind == 'route'][-self.window:]

    def add(self, seconds, kind='plan'):
        self.samples = (self.samples + [float(seconds)])[-self.window:]
        if kind in self.REPLAN_KINDS:
            memory = max(self.window, self.ROUTE_MEMORY)
            self.replans = (self.replans + [(kind, float(seconds))])[-memory:]

    def value(self, kind='plan'):
        choices = [self.route_samples if kind == 'route' else [],
                   self.replan_samples if kind in self.REPLAN_KINDS else [], self.samples]
        samples = next((c for c in choices if c), [])
        base = max(samples) if samples else self.initial
        return max(self.floor, self.factor * base)


def start_from(robot, request, q_now, tolerance):
    """
    Plan the request from the current state ``q_now`` (MoveIt's current-state start).

    The trajectory starts exactly at ``q_now`` (``plan(start_state=)`` replaces the first
    waypoint), or on a joint limit that ``q_now`` is past by at most ``tolerance`` (the
    report's ``start.clamped``, per joint). If the first waypoint is farther than
    ``tolerance`` from it (largest joint difference, rad or m), a transfer is prepended:
    ``q_now`` becomes a new first waypoint, so the transfer is planned, collision-checked and
    optimised with the rest, in one trajectory.

    Returns
    -------
    (request, start_state, info)
        A copy of the request, the ``start_state`` dict for ``plan`` and the report's
        ``start`` block (``distance`` per joint, ``transfer``).

    """
    q_now = np.asarray(q_now, float)
    waypoints = dict(request['waypoints'])
    info = {'mode': 'current', 'q': q_now.tolist(), 'tolerance': float(tolerance),
            'transfer': False, 'distance': None}
    # A measured state a little past a joint limit (a real robot's encoders report one; the
    # mock robot's plant stops at its limits) starts on the limit, as MoveIt's
    # FixStartStateBounds does within start_state_max_bounds_error: the robot takes a first
    # point within start_tolerance of where it rests. Farther out, plan() refuses the start
    # (START_STATE_INVALID) at once; before, the path stage failed after 3 s of OMPL.
    lower, upper = robot.joint_limits
    inside = np.clip(q_now, lower, upper)
    if np.any(inside != q_now) and np.abs(inside - q_now).max() <= tolerance:
        info['clamped'] = (inside - q_now).tolist()
        q_now = inside
    from rpc_planning.core.planning.pipeline import resolve_waypoints
    first = dict(waypoints)
    key = 'joint' if 'joint' in waypoints else 'cartesian'
    first[key] = list(waypoints[key])[:2]
    try:
        q_first = resolve_waypoints(robot, first)[0]
    except Exception:   # plan() reports the bad waypoint with its own status
        q_first = None
    if q_first is not None:
        distance = np.abs(q_first - q_now)
        info['distance'] = distance.tolist()
        if distance.max() > tolerance:
            info['transfer'] = True
            head = q_now.tolist() if key == 'joint' else robot.tool_position(q_now).tolist()
            waypoints[key] = [head] + [list(p) for p in waypoints[key]]
    out = dict(request, waypoints=waypoints)
    return out, {'q': q_now, 'derivatives': np.zeros((3, 5))}, info


def grown(obstacle, margin):
    """
    Return an obstacle entry (request dict) grown by ``margin`` [m] on every side.

    Sphere and cylinder radii grow by ``margin``, edges and the cylinder's height by twice
    it: a superset of the points within ``margin`` of the obstacle.
    """
    out = dict(obstacle)
    if margin <= 0:
        return out
    kind = out.get('type')
    if kind in ('sphere', 'cylinder'):
        out['radius'] = float(out['radius']) + margin
    if kind == 'cylinder':
        out['height'] = float(out['height']) + 2 * margin
    elif kind == 'cube':
        out['edge'] = float(out['edge']) + 2 * margin
    elif kind == 'box':
        out['size'] = [float(v) + 2 * margin for v in out['size']]
    return out


#: Clearance [m] a replan's start and goal keep from the grown new obstacles (replan_margin).
MARGIN_FLOOR = 1e-3


def replan_margin(robot, new_obstacles, configurations, wanted):
    """
    Return how far [m] a replan may grow its new obstacles (``grown``), at most ``wanted``.

    Every configuration (the start, the goal; shape (k, 5)) stays :data:`MARGIN_FLOOR` clear
    of the grown obstacles, and none of them comes to cover the base axis. Growing a cube's
    faces by m moves its edges by up to sqrt(2) m, so the start's clearance to the plain cube
    is not enough: a start 6.0 mm from a cube was inside it grown by 5.0 mm, and a goal
    3.6 mm from a new sphere inside it grown by 1 cm (red team: the robot parked although a
    route existed). The margin is halved until the grown set passes (FCL), at most 8 times.
    """
    if not new_obstacles or wanted <= 0:
        return 0.0
    return _fitting_margin(robot, new_obstacles, configurations, wanted)


def _fitting_margin(robot, entries, configurations, wanted, reach=None):
    """
    Return the largest of ``wanted`` and its halvings (at most 8) ``entries`` may grow by.

    Grown by it, the obstacles (request dicts) keep every configuration (k, 5)
    :data:`MARGIN_FLOOR` clear (FCL) and leave the base axis; 0.0 when none does. It starts at
    the configurations' clearance to the plain obstacles less MARGIN_FLOOR when that is
    smaller. With ``reach`` (:data:`GROWTH_REACH` of a single obstacle) a margin whose bound
    ``plain - reach * margin`` already keeps MARGIN_FLOOR skips the FCL check.
    """
    from rpc_planning.core.planning.obstacles import CollisionModel, obstacle_from_dict
    configurations = np.atleast_2d(np.asarray(configurations, float))
    plain = float(CollisionModel(robot, [obstacle_from_dict(o, i) for i, o in
                                         enumerate(entries)]).clearance(configurations).min())
    margin = min(float(wanted), plain - MARGIN_FLOOR)
    for _ in range(8):
        if margin <= 0.0:
            return 0.0
        bigger = [obstacle_from_dict(grown(o, margin), i) for i, o in enumerate(entries)]
        if all(o.leaves_base_axis for o in bigger) and (
                (reach is not None and plain - reach * margin >= MARGIN_FLOOR) or float(
                    CollisionModel(robot, bigger).clearance(configurations).min())
                >= MARGIN_FLOOR):
            return margin
        margin *= 0.5
    return 0.0


#: How far growing an obstacle by m moves its farthest surface point: a cube's corner by
#: sqrt(3) m (:func:`grown` moves the faces by m), a cylinder's rim by sqrt(2) m, a
#: sphere's surface by m.
GROWTH_REACH = {'cube': math.sqrt(3.0), 'box': math.sqrt(3.0), 'cylinder': math.sqrt(2.0),
                'sphere': 1.0}


def obstacle_margins(robot, obstacles, configurations, wanted):
    """
    Return how far [m] each obstacle may be grown (``grown``), each at most ``wanted``.

    The request's safety margin (``options.safety_margin``): every configuration (start,
    waypoints, goal; shape (k, 5)) stays :data:`MARGIN_FLOOR` clear of each grown obstacle
    and no grown obstacle covers the base axis; an obstacle closer than that to one of them
    gets a margin halved until it is (at most 8 times, then 0), the others keep ``wanted``.
    Per obstacle, not one margin for all as :func:`replan_margin`: a waypoint next to one
    obstacle takes no room from the others.

    Returns
    -------
    list of float, one per obstacle (request order)

    """
    if wanted <= 0:
        return [0.0] * len(obstacles)
    # Each one alone, so its FCL check is skipped where the growth bound already clears.
    return [_fitting_margin(robot, [entry], configurations, wanted,
                            reach=GROWTH_REACH.get(entry.get('type'), math.sqrt(3.0)))
            for entry in obstacles]


def remaining_waypoints(robot, trajectory, waypoints, t_from, period=0.01):
    """
    Keep the request's waypoints still ahead at ``t_from``.

    The first one stays (``plan`` replaces it by the start state), so a replan does not go
    back to a passed via point.

    A via point's pass time is where the trajectory comes closest to it (tool point for
    Cartesian waypoints, largest joint difference for joint ones), searched in order after
    the previous one's; the goal is always kept.

    Parameters
    ----------
    robot : RpcRobot
        The robot model.
    trajectory : SplineBatch or WarpedTrajectory
        The trajectory being executed.
    waypoints : dict
        The request's ``waypoints`` entry.
    t_from : float
        Time of the replan's start on ``trajectory``.
    period : float
        Sample spacing of the pass-time search.

    Returns
    -------
    dict
        A copy of ``waypoints`` without the via points passed before ``t_from``.

    """
    key = 'joint' if 'joint' in waypoints else 'cartesian'
    points = [list(p) for p in waypoints[key]]
    if len(points) <= 2:
        return dict(waypoints)
    t = published_times(float(trajectory.duration[0]), period)
    q = trajectory.evaluate(t[None], 0)[0, 0]
    here = q if key == 'joint' else robot.tool_position(q)
    kept, first = [], 0
    for point in points[1:-1]:
        gap = np.abs(here[first:] - np.asarray(point)).max(axis=1) if key == 'joint' else \
            np.linalg.norm(here[first:] - np.asarray(point), axis=1)
        first += int(np.argmin(gap))
        if t[first] > t_from:
            kept.append(point)
    return dict(waypoints, **{key: [points[0]] + kept + [points[-1]]})
