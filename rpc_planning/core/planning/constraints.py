"""
Constraint families of the trajectory stage, one object each behind one interface.

Every family (thesis section 5.2.2.3) is a :class:`Constraint`:

- ``margin(samples)`` -> (n_cand,): the normalised excess over the limit, > 0 violated and
  <= 0 satisfied, unclipped so that a gradient method sees the distance to the boundary. The
  optimiser and the final check call the same method; they differ only in the
  :class:`TrajectorySamples` they pass (the optimiser's few samples, the final check's
  published grid with local refinement). For the polynomial families (joint limits, velocity,
  acceleration, jerk, Eq. 5.55) the margin comes from the exact per-span extrema
  (:mod:`extrema`) and does not depend on the samples at all, so what the optimiser enforces
  is exactly what the check verifies.
- ``locate(samples, index)`` -> :class:`Finding`: which joint, when and by how much (for the
  messages).
- ``time_scale(samples)`` -> (n_cand,) or None: the factor s >= 1 on every interval (h -> s h)
  that removes the violation, for the families a slower traversal fixes (velocity 1/s,
  acceleration 1/s^2, jerk 1/s^3, torque minus gravity 1/s^2); None for the geometric ones
  (joint limits, Eq. 5.55, collision), which need the intervals re-optimised.
- ``backoff``: a normalised tightening the *optimiser* adds to the margin (0 by default; the
  final check never adds it); the repair raises it when the final check finds a violation
  the optimiser's samples could not see (torque, collision).
"""
import dataclasses

import numpy as np

from rpc_planning.core.planning.extrema import critical_points, spline_extrema
from rpc_planning.core.planning.stribeck import stribeck_violation  # noqa: F401 (re-export)

#: Default optimiser back-off of the sampled torque family (normalised).
TORQUE_BACKOFF = 0.005
FAMILIES = ('joint_limits', 'velocity', 'velocity_min', 'acceleration', 'jerk', 'torque',
            'collision')


class TrajectorySamples:
    """
    A spline batch with samples, torques and lazily computed exact extrema.

    Parameters
    ----------
    spline : SplineBatch
    t : ndarray, shape (n_cand, n_t)
        Sample times (any order: the margins are maxima).
    states : ndarray, shape (4, n_cand, n_t, n_joints)
        q, qd, qdd, jerk at ``t``.
    tau : ndarray, shape (n_cand, n_t, n_joints)
        Joint torques/forces (rigid-body model, gravity included).
    gravity : ndarray, shape (n_cand, n_t, n_joints), optional
        The gravity part of ``tau`` (for the torque repair).
    clearance : ndarray, shape (n_cand, n_t), optional
        Signed FCL clearance at the samples (final check only).
    bands : dict of int -> (ndarray, ndarray), optional
        Per derivative order, (low, high) per joint: spans whose Bernstein hull lies inside
        (low, high) report the hull instead of the exact extremum (the optimiser's speed-up,
        exact wherever a margin is within the band of its limit; the final check passes
        none and is exact everywhere).

    """

    def __init__(self, spline, t, states, tau, gravity=None, clearance=None, bands=None):
        self.spline = spline
        self.bands = bands or {}
        self.t = t
        self.states = states
        self.tau = tau
        self.gravity = gravity
        self.clearance = clearance
        self._extrema = None
        self._critical = None
        self.v_band = None       # |v| band of interest for the velocity critical points

    def extrema(self, order):
        """Exact extrema of derivative ``order`` (:class:`extrema.SpanExtrema`)."""
        if self._extrema is None:
            self._extrema = {}
        if order not in self._extrema:
            self._extrema[order] = spline_extrema(self.spline, (order,),
                                                  band=self.bands.get(order))[order]
        return self._extrema[order]

    def velocity_critical_points(self):
        """Interior critical points of the velocity (t, value, curvature), see extrema."""
        if self._critical is None:
            self._critical = critical_points(self.spline, 1, band=self.v_band)
        return self._critical


@dataclasses.dataclass
class Finding:
    """Where a family is worst on one candidate (for messages and reports)."""

    family: str
    excess: float          # normalised margin, > 0 violated
    joint: int
    time: float
    value: float
    limit: float

    def describe(self, joint_names):
        name = joint_names[self.joint] if self.joint is not None and self.joint >= 0 else '-'
        return (f'{self.family} by {100 * self.excess:.3g} % at t = {self.time:.4f} s '
                f'(joint {name}: {self.value:.6g} against the limit {self.limit:.6g})')


class Constraint:
    """Interface of one constraint family (see the module docstring)."""

    name = None
    backoff = 0.0
    #: k in "the family scales as 1/s^k under h -> s h" (None: time scaling does not help).
    scale_order = None
    #: False when the margin is never negative (no slack to keep): a back-off cannot be met.
    has_slack = True

    def margin(self, samples):
        raise NotImplementedError

    def locate(self, samples, index=0):
        raise NotImplementedError

    def time_scale(self, samples):
        return None


def _per_joint_worst(excess, times, values, limits, name, index):
    j = int(np.argmax(excess[index]))
    return Finding(name, float(excess[index, j]), j, float(times[index, j]),
                   float(values[index, j]), float(np.broadcast_to(limits, excess.shape[1:])[j]))


class JointLimits(Constraint):
    """Joint ranges (Table 4.2) on the exact position extrema; normalised by the range."""

    name = 'joint_limits'

    def __init__(self, lower, upper):
        self.lower, self.upper = np.asarray(lower, float), np.asarray(upper, float)
        self.range = self.upper - self.lower

    def _excess(self, samples):
        ex = samples.extrema(0)
        over = (ex.hi - self.upper) / self.range           # (n_cand, n_spans, n_j)
        under = (self.lower - ex.lo) / self.range
        return over, under, ex

    def margin(self, samples):
        over, under, _ = self._excess(samples)
        return np.maximum(over, under).max(axis=(1, 2))

    def locate(self, samples, index=0):
        over, under, ex = self._excess(samples)
        o, u = over[index], under[index]
        if o.max() >= u.max():
            s, j = np.unravel_index(np.argmax(o), o.shape)
            return Finding(self.name, float(o[s, j]), int(j), float(ex.t_hi[index, s, j]),
                           float(ex.hi[index, s, j]), float(self.upper[j]))
        s, j = np.unravel_index(np.argmax(u), u.shape)
        return Finding(self.name, float(u[s, j]), int(j), float(ex.t_lo[index, s, j]),
                       float(ex.lo[index, s, j]), float(self.lower[j]))


class DerivativeLimit(Constraint):
    """
    |d^m q / dt^m| <= limit on the exact extrema (velocity m = 1, acceleration 2, jerk 3).

    Limits of Tables 6.4-6.7 (velocity Eq. 5.55, acceleration Eq. 5.63-5.64, jerk
    Eq. 5.69-5.70).
    """

    def __init__(self, name, order, limit):
        self.name, self.order, self.limit = name, int(order), np.asarray(limit, float)
        self.scale_order = self.order

    def _ratio(self, samples):
        peak, t = samples.extrema(self.order).peak_abs()     # (n_cand, n_j)
        return peak / self.limit, peak, t

    def margin(self, samples):
        return self._ratio(samples)[0].max(axis=1) - 1.0

    def locate(self, samples, index=0):
        ratio, peak, t = self._ratio(samples)
        return _per_joint_worst(ratio - 1.0, t, peak, self.limit, self.name, index)

    def time_scale(self, samples):
        ratio = self._ratio(samples)[0].max(axis=1) * (1.0)
        return np.maximum(ratio, 1.0) ** (1.0 / self.order)


class MinimumVelocity(Constraint):
    """
    The Stribeck minimum-velocity rule of Eq. 5.55 (Fig. 5.10), on the exact velocity.

    Reading (documented in docs/trajectory.md): between t1 and t2, the first and the last
    instant at which a joint's speed reaches v_min, the joint must not *linger* at a speed
    in (0, v_min): either it keeps |v| >= v_min or it passes through rest (a reversal, or a
    momentary stop), which crosses the Stribeck zone in an instant like the direction change
    the thesis exempts. Where |v| can drop below v_min without passing through zero, it has
    a local minimum of |v| that is a critical point of v (a root of the acceleration) with
    0 < |v(t*)| < v_min. Every such dip inside (t1, t2) violates the rule by

        min(v_min - |v(t*)|, |v(t*)|) / v_min,

    its normalised distance to the nearest admissible behaviour (speed up to v_min, or come
    to rest). The margin is continuous in the intervals (zero at both ends of the forbidden
    band), so an optimiser can meet it; the thesis' sample test (any sample below v_min
    that is not in a reversal) jumps from 0 to 1 as a dip touches zero.
    """

    name = 'velocity_min'
    has_slack = False

    def __init__(self, v_min):
        self.v_min = np.asarray(v_min, float)

    def _dips(self, samples):
        samples.v_band = self.v_min
        t_c, v_c, curv = samples.velocity_critical_points()   # (n_cand, n_spans, n_j, n_r)
        n_cand, n_j = t_c.shape[0], t_c.shape[2]
        t_c = np.moveaxis(t_c, 2, 1).reshape(n_cand, n_j, -1)
        v_c = np.moveaxis(v_c, 2, 1).reshape(n_cand, n_j, -1)
        curv = np.moveaxis(curv, 2, 1).reshape(n_cand, n_j, -1)
        speed = np.abs(v_c)
        dip = np.isfinite(t_c) & (np.sign(v_c) * curv > 0)    # local minimum of |v|
        # t1 < t* < t2: the speed reaches v_min somewhere before and somewhere after the dip.
        # The maximum of |v| on [0, t*] is at a critical point or at a span end, so compare
        # with those points only: (n_cand, n_j, n_points).
        coeffs, starts = samples.spline.taylor_coefficients()
        v_knots = np.concatenate((coeffs[1], samples.spline.evaluate(
            samples.spline.times[:, -1:], 1)[1]), axis=1)             # (n_cand, n_spans+1, n_j)
        t_knots = np.concatenate((starts, samples.spline.times[:, -1:]), axis=1)
        t_pts = np.concatenate((np.broadcast_to(t_knots[:, None, :], (n_cand, n_j,
                                                                      t_knots.shape[1])),
                                t_c), axis=2)
        fast_pts = np.concatenate((np.abs(np.moveaxis(v_knots, 2, 1)), speed), axis=2) \
            >= self.v_min[None, :, None]
        fast_pts &= np.isfinite(t_pts)
        # A fast point before the dip <=> the first fast point is before it (and after).
        first = np.where(fast_pts, t_pts, np.inf).min(axis=2)[..., None]
        last = np.where(fast_pts, t_pts, -np.inf).max(axis=2)[..., None]
        inside = dip & (first < t_c) & (last > t_c)
        vmin = self.v_min[None, :, None]
        excess = np.where(inside, np.clip(np.minimum(vmin - speed, speed), 0, None) / vmin,
                          0.0)
        return excess, t_c, speed

    def margin(self, samples):
        excess = self._dips(samples)[0]
        # No dip: 0 (the rule has no slack to report).
        return excess.max(axis=(1, 2)) if excess.shape[2] else np.zeros(excess.shape[0])

    def locate(self, samples, index=0):
        excess, t_c, speed = self._dips(samples)
        e = excess[index]
        if e.size == 0:
            return Finding(self.name, 0.0, 0, 0.0, 0.0, float(self.v_min[0]))
        j, r = np.unravel_index(np.argmax(e), e.shape)
        return Finding(self.name, float(e[j, r]), int(j), float(np.nan_to_num(t_c[index, j, r])),
                       float(np.nan_to_num(speed[index, j, r])), float(self.v_min[j]))


class Torque(Constraint):
    """
    |tau| <= tau_max (Eq. 5.71, Table 6.7) on the samples (state dependent, not exact).

    The optimiser's samples include the times of every joint's acceleration extrema, where
    the inertial part peaks; the final check refines around the active samples.
    """

    name = 'torque'
    scale_order = 2

    def __init__(self, limit):
        self.limit = np.asarray(limit, float)

    def margin(self, samples):
        return (np.abs(samples.tau) / self.limit).max(axis=(1, 2)) - 1.0

    def locate(self, samples, index=0):
        ratio = np.abs(samples.tau[index]) / self.limit               # (n_t, n_j)
        k, j = np.unravel_index(np.argmax(ratio), ratio.shape)
        return Finding(self.name, float(ratio[k, j] - 1.0), int(j), float(samples.t[index, k]),
                       float(samples.tau[index, k, j]), float(self.limit[j]))

    def time_scale(self, samples):
        """H -> s h scales tau - G by 1/s^2: |G| + |tau - G| / s^2 <= tau_max (conservative)."""
        if samples.gravity is None:
            return None
        grav = np.abs(samples.gravity)
        room = self.limit - grav
        if np.any(room <= 0):
            return None            # gravity alone exceeds the limit: no slower timing helps
        need = np.abs(samples.tau - samples.gravity) / room
        return np.maximum(need.max(axis=(1, 2)), 1.0) ** 0.5


class Collision(Constraint):
    """
    Joint-space collision ranges of Eq. 5.52-5.54 for the optimiser, FCL for the check.

    ``margin`` is the largest (unclipped) normalised penetration of the thesis ranges over the
    samples (regions.JointSpaceCollision.penetration), or, when the samples carry an FCL
    ``clearance`` (the final check), the penetration depth in metres (-clearance).

    The ranges are a proxy (tool pointing down, theta5 ignored) and can flag a waypoint, or a
    stretch of the joint-space segment between two waypoints, that the path stage has verified
    with FCL (``path.segment_clearance`` checks both); no timing can then move the trajectory
    out of the range. So each range allows the depth of the deepest point of the waypoints'
    joint-space polyline (``waypoints``, SEGMENT_SAMPLES per segment as the path stage): the
    trajectory must not go deeper than that, and the FCL final check (with the back-off of
    the repairs) decides the rest.
    """

    name = 'collision'
    #: Samples per waypoint segment of the allowance (path.segment_clearance's n).
    SEGMENT_SAMPLES = 21

    def __init__(self, checks, waypoints=None):
        self.checks = list(checks)
        polyline = None
        if waypoints is not None:
            way = np.asarray(waypoints, float)
            u = np.linspace(0.0, 1.0, self.SEGMENT_SAMPLES)[None, :, None]
            polyline = (way[:-1, None] + u * (way[1:] - way[:-1])[:, None]).reshape(-1,
                                                                                  way.shape[1])
        self.allowance = [0.0 if polyline is None else
                          max(0.0, float(np.max(c.penetration(polyline)))) for c in self.checks]

    def margin(self, samples):
        if samples.clearance is not None:
            return -samples.clearance.min(axis=1)
        q = samples.states[0]
        if not self.checks:
            return np.full(q.shape[0], -1.0)
        out = np.full(q.shape[0], -np.inf)
        for check, allowed in zip(self.checks, self.allowance):
            out = np.maximum(out, check.penetration(q).max(axis=-1) - allowed)
        return out

    def locate(self, samples, index=0):
        if samples.clearance is not None:
            k = int(np.argmin(samples.clearance[index]))
            return Finding(self.name, float(-samples.clearance[index, k]), -1,
                           float(samples.t[index, k]), float(samples.clearance[index, k]), 0.0)
        q = samples.states[0][index:index + 1]
        pen = np.max([c.penetration(q)[0] - a for c, a in zip(self.checks, self.allowance)],
                     axis=0) if self.checks else np.zeros(q.shape[1])
        k = int(np.argmax(pen))
        return Finding(self.name, float(pen[k]), -1, float(samples.t[index, k]), float(pen[k]),
                       0.0)


def default_constraints(robot, limits, collision_checks=(), waypoints=None):
    """Build the seven families, in :data:`FAMILIES` order, for a robot and its limits."""
    lower, upper = robot.joint_limits
    torque = Torque(limits.torque_max)
    # Torque is sampled, not exact: between the optimiser's samples it rose by up to 0.23 %
    # on the thesis scenes, so the optimiser keeps 0.5 % away (the final check and the
    # time-scaling repair catch the rest).
    torque.backoff = TORQUE_BACKOFF
    return [JointLimits(lower, upper),
            DerivativeLimit('velocity', 1, limits.velocity_max),
            MinimumVelocity(limits.velocity_min),
            DerivativeLimit('acceleration', 2, limits.acceleration_max),
            DerivativeLimit('jerk', 3, limits.jerk_max),
            torque,
            Collision(collision_checks, waypoints)]
