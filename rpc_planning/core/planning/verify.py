"""
The published trajectory and its final check (issue #17; issue #14 item 3; issue #11).

One grid, :func:`sample_times`, gives the JointTrajectory points; :func:`published_points`
evaluates the spline there and is what ``ros/conversions.trajectory_message`` sends and what
the report's trajectory and peaks are made of. :func:`verify` then checks

1. the exact spline: joint limits, velocity, acceleration, jerk and Eq. 5.55 from the exact
   per-span extrema (the same constraint objects and numbers as the optimiser), torque on the
   published points, the acceleration-extremum times and a dense local refinement around every
   active sample, and FCL clearance on the points, refined the same way;
2. what joint_trajectory_controller executes between the points: with positions, velocities
   and accelerations given it interpolates each segment by the quintic that matches them at
   both ends. Its position..jerk extrema are found exactly (same root finder), torque and FCL
   clearance at interior points of every segment near an active sample.

The result (:class:`Verification`) holds, per family, the normalised violation (max over 1
and 2), a :class:`constraints.Finding` (where and by how much) and the peaks.
"""
import collections.abc
import dataclasses

import numpy as np

from rpc_planning.core import validation
from rpc_planning.core.errors import InvalidInputError
from rpc_planning.core.planning.constraints import TrajectorySamples
from rpc_planning.core.planning.evaluator import gravity_torques
from rpc_planning.core.planning.extrema import derivative_coefficients, joint_ranges, \
    spline_extrema

#: Tolerance on a normalised violation (and 1 nm on clearance): round-off, not slack.
TOLERANCE = 1e-9
#: Samples per interval in the local refinement of torque and clearance.
REFINE = 16
#: Relative level (of the limit) above which a torque sample is active and refined.
ACTIVE_TORQUE = 0.9
#: Clearance band (m) above the minimum within which samples are refined.
ACTIVE_CLEARANCE = 0.01
#: Largest spacing (s) of the sampled torque and clearance checks, whatever sample_period is.
CHECK_PERIOD = 0.01
#: The quintics' clearance minima within this (m) of their lowest sample, per ms of the
#: sample spacing, are refined (_refined_quintic_minima): the most a sampled minimum can hide
#: below itself at 2 m/s on both sides.
MINIMUM_BAND_PER_MS = 1e-3


def sample_times(duration, sample_period):
    """
    Return the one sampling grid of a trajectory: published points, report, final check.

    ``n = ceil(duration / sample_period)`` equal intervals (spacing <= sample_period), the
    times rounded to the nanosecond of ``builtin_interfaces/Duration``. The first point is
    at 0, the last exactly at ``duration`` (rounded), and the times strictly increase
    whatever ``sample_period`` is.

    Parameters
    ----------
    duration : float
        Motion time (s).
    sample_period : float
        Largest spacing of the points (s).

    Returns
    -------
    ndarray, shape (n + 1,)

    """
    if not (np.isfinite(duration) and duration > 0):
        raise InvalidInputError(f'trajectory duration must be positive, got {duration}')
    if not (np.isfinite(sample_period) and sample_period > 0):
        raise InvalidInputError(f'sample_period must be positive, got {sample_period}')
    n = max(int(np.ceil(duration / sample_period - 1e-9)), 1)
    validation.check_point_count(duration, sample_period)   # the documented cap (issue 14)
    t = np.round(np.linspace(0.0, duration, n + 1) * 1e9) * 1e-9
    if np.any(np.diff(t) <= 0):
        raise InvalidInputError(f'sample_period {sample_period} s is below the nanosecond '
                                'resolution of time_from_start for this trajectory; use a '
                                'larger one')
    return t


def published_times(duration, sample_period, t_from=0.0):
    """
    Return the published times still ahead at ``t_from``: ``t_from``, then later points.

    What the controller executes from ``t_from`` on (the replanner's remaining-trajectory
    checks and the brake table use it, so they check the published grid itself).

    Returns
    -------
    ndarray, shape (n,)
        Strictly increasing, last = the end of :func:`sample_times`.

    """
    t = sample_times(duration, sample_period)
    t_from = min(max(float(t_from), 0.0), float(t[-1]))
    return np.concatenate(([t_from], t[t > t_from]))


@dataclasses.dataclass
class PublishedTrajectory:
    """The points of the JointTrajectory, arrays of shape (n,) and (n, n_joints)."""

    t: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    jerks: np.ndarray
    efforts: np.ndarray


def published_points(robot, spline, sample_period, index=0):
    """
    Evaluate the published points of candidate ``index`` on :func:`sample_times`.

    At the end the spline is at rest; its ~1e-13 residual velocity and acceleration are set
    to exactly 0 so the controller holds the goal.
    """
    t = sample_times(float(spline.duration[index]), float(sample_period))
    n_cand = len(spline.duration)    # a SplineBatch, or any trajectory with its interface
    states = spline.evaluate(np.broadcast_to(t, (n_cand, t.size)), 3)[:, index]
    states = states.copy()
    for m in (1, 2, 3):
        tail = states[m][-1]
        tail[np.abs(tail) < 1e-9] = 0.0
    efforts = robot.inverse_dynamics(states[0], states[1], states[2])
    return PublishedTrajectory(t=t, positions=states[0], velocities=states[1],
                               accelerations=states[2], jerks=states[3], efforts=efforts)


def jtc_quintics(points):
    """
    Quintic segments joint_trajectory_controller interpolates between the points.

    Each segment matches position, velocity and acceleration at both of its ends.

    Returns
    -------
    coeffs : ndarray, shape (6, n - 1, n_joints)
        Ascending coefficients in the local time x in [0, dt].
    dt : ndarray, shape (n - 1,)

    """
    t = points.t
    dt = np.diff(t)[:, None]
    p0, p1 = points.positions[:-1], points.positions[1:]
    v0, v1 = points.velocities[:-1], points.velocities[1:]
    a0, a1 = points.accelerations[:-1], points.accelerations[1:]
    dp = p1 - p0
    c3 = (20 * dp - (8 * v1 + 12 * v0) * dt - (3 * a0 - a1) * dt ** 2) / (2 * dt ** 3)
    c4 = (-30 * dp + (14 * v1 + 16 * v0) * dt + (3 * a0 - 2 * a1) * dt ** 2) / (2 * dt ** 4)
    c5 = (12 * dp - 6 * (v1 + v0) * dt - (a0 - a1) * dt ** 2) / (2 * dt ** 5)
    return np.stack((p0, v0, a0 / 2, c3, c4, c5)), dt[:, 0]


def jtc_evaluate(coeffs, dt, t_seg, x, order):
    """Evaluate derivative ``order`` of the JTC quintics at local times x, (n_seg, n_x, n_j)."""
    d = derivative_coefficients(coeffs, order)           # (6 - order, n_seg, n_j)
    out = np.broadcast_to(d[-1][:, None, :], x.shape + (d.shape[-1],)).copy()
    for k in range(d.shape[0] - 2, -1, -1):
        out *= x[..., None]
        out += d[k][:, None, :]
    return out


def jtc_at(coeffs, dt, t, times, order=0):
    """
    Evaluate derivative ``order`` of the controller's quintics at absolute times.

    ``coeffs``, ``dt`` from :func:`jtc_quintics` of points at times ``t`` (n,); ``times``
    (k,) in [t[0], t[-1]]. Returns shape (k, n_joints).
    """
    k = np.clip(np.searchsorted(t, times, side='right') - 1, 0, dt.size - 1)
    return jtc_evaluate(coeffs[:, k], dt[k], t[k], (times - t[k])[:, None], order)[:, 0]


@dataclasses.dataclass
class Verification:
    """
    Outcome of :func:`verify` for one trajectory.

    Attributes
    ----------
    points : PublishedTrajectory
    violations : dict of str -> float
        Normalised violation per family (0 = satisfied), the max over the exact spline and the
        JTC interpolation; collision in metres of penetration.
    findings : Mapping of str -> Finding
        Where each family is worst (spline or JTC, whichever is worse); located when first
        read (the repairs and messages read only the violated families).
    peaks : dict of str -> list of float
        max |.| per joint of velocity, acceleration, jerk, torque over everything checked.
    min_clearance : float or None
        Smallest FCL clearance (m) over everything checked.
    samples : TrajectorySamples
        The spline samples of the check (for the repairs' time scales).
    spline_violations : dict of str -> float
        The same on the exact spline alone (1.), without the controller's interpolation.

    """

    points: PublishedTrajectory
    violations: dict
    findings: dict
    peaks: dict
    min_clearance: float
    samples: TrajectorySamples
    spline_violations: dict = dataclasses.field(default_factory=dict)

    def between_points_only(self):
        """Families violated only by the controller's interpolation between the points."""
        return [k for k, v in self.violations.items()
                if v > TOLERANCE and self.spline_violations.get(k, 0.0) <= TOLERANCE]

    @property
    def ok(self):
        return all(v <= TOLERANCE for v in self.violations.values())

    def worst(self):
        return max(self.violations, key=self.violations.get)


class _Findings(collections.abc.Mapping):
    """The families' :class:`constraints.Finding`, each located when first read."""

    def __init__(self, constraints, samples):
        self._constraints = {c.name: c for c in constraints}
        self._samples = samples
        self._found = {}
        self._worse = {}          # family -> Finding fields of the controller's interpolation

    def worse_between_points(self, name, **fields):
        """Record that the controller's interpolation is worse than the spline for ``name``."""
        self._worse[name] = fields
        self._found.pop(name, None)

    def __getitem__(self, name):
        if name not in self._found:
            finding = self._constraints[name].locate(self._samples)
            if name in self._worse:
                finding = dataclasses.replace(finding, **self._worse[name])
            self._found[name] = finding
        return self._found[name]

    def __iter__(self):
        return iter(self._constraints)

    def __len__(self):
        return len(self._constraints)


def _refine_times(t_grid, active, n=REFINE):
    """Return a dense grid on the intervals on both sides of every active sample."""
    k = np.flatnonzero(active)
    if k.size == 0:
        return np.empty(0)
    lo = t_grid[np.clip(k - 1, 0, t_grid.size - 1)]
    hi = t_grid[np.clip(k + 1, 0, t_grid.size - 1)]
    u = np.linspace(0.0, 1.0, 2 * n + 1)[1:-1]
    return np.unique((lo[:, None] + u[None, :] * (hi - lo)[:, None]).ravel())


def _local_peaks(values, level):
    """
    Mark the samples that are local maxima of ``values`` at or above ``level``.

    ``values`` (n,) or (n, k) (then per column along axis 0, ``level`` (k,)).
    """
    edge = np.full((1,) + values.shape[1:], -np.inf)
    left = np.concatenate((edge, values[:-1]))
    right = np.concatenate((values[1:], edge))
    return (values >= left) & (values >= right) & (values >= level)


def verify(evaluator, spline, sample_period, collision=None, index=0):
    """
    Check candidate ``index`` of ``spline`` as it will be published.

    Parameters
    ----------
    evaluator : TrajectoryEvaluator
        Gives the robot, the limits and the constraint objects.
    spline : SplineBatch
        The trajectory (one candidate is checked).
    sample_period : float
        Spacing of the published points.
    collision : CollisionModel, optional
        FCL model for the clearance; None without obstacles.
    index : int
        Candidate of the batch.

    Returns
    -------
    Verification

    """
    robot = evaluator.robot
    if spline.times.shape[0] != 1:
        spline = _select(spline, index)
    points = published_points(robot, spline, sample_period)
    t = points.t
    lim = evaluator.limits

    # --- 1. the exact spline ------------------------------------------------------------
    # Torque and clearance are sampled: on the published points, or, when they are sparser
    # than CHECK_PERIOD, on a CHECK_PERIOD grid (the same rule), refined around the peaks.
    if float(sample_period) <= CHECK_PERIOD:
        t_check, check = t, (points.positions, points.velocities, points.accelerations,
                             points.jerks, points.efforts)
    else:
        t_check = sample_times(float(spline.duration[0]), CHECK_PERIOD)
        ev = spline.evaluate(t_check[None], 3)[:, 0]
        check = (*ev, robot.inverse_dynamics(ev[0], ev[1], ev[2]))
    n_check = t_check.size
    ratio = np.abs(check[4]) / lim.torque_max
    active = _local_peaks(ratio, ACTIVE_TORQUE * ratio.max(axis=0)).any(axis=1)
    probe = TrajectorySamples(spline, t[None], None, None)
    probe._extrema = spline_extrema(spline)           # every order in one compiled pass
    acc = probe.extrema(2)
    t_acc = np.concatenate((acc.t_hi.ravel(), acc.t_lo.ravel()))
    extra = np.concatenate((_refine_times(t_check, active), t_acc))
    clearance, t_near, near = None, np.empty(0), None
    if collision is not None:
        clearance = collision.clearance(check[0], band=ACTIVE_CLEARANCE)
        near = _local_peaks(-clearance, -(clearance.min() + ACTIVE_CLEARANCE))
        t_near = _refine_times(t_check, near)
    # t_all = the check samples, then the torque refinement and acceleration extrema, then
    # the clearance refinement.
    t_all = np.concatenate((t_check, extra, t_near))[None]
    states = np.concatenate((np.stack(check[:4])[:, None],
                             spline.evaluate(t_all[:, n_check:], 3)), axis=2)
    q, qd, qdd = states[0, 0], states[1, 0], states[2, 0]
    tau = np.concatenate((check[4], robot.inverse_dynamics(q[n_check:], qd[n_check:],
                                                           qdd[n_check:])))
    # Each joint's largest torque, polished by a parabolic step through its neighbours in time
    # (as the controller's quintics': _jtc_torques); the polished samples join the torque and
    # acceleration samples.
    n_torque = n_check + extra.size
    t_polish = _polished_peak_times(t_all[0, :n_torque],
                                    np.abs(tau[:n_torque]) / lim.torque_max)
    polish = spline.evaluate(t_polish[None], 3)
    extra = np.concatenate((extra, t_polish))
    t_all = np.concatenate((t_all[:, :n_torque], t_polish[None], t_all[:, n_torque:]), axis=1)
    states = np.concatenate((states[:, :, :n_torque], polish, states[:, :, n_torque:]), axis=2)
    tau = np.concatenate((tau[:n_torque], robot.inverse_dynamics(
        polish[0, 0], polish[1, 0], polish[2, 0]), tau[n_torque:]))
    q, qd, qdd = states[0, 0], states[1, 0], states[2, 0]
    gravity = gravity_torques(robot, q)
    # The controller's quintics (part 2), and the segments whose interior points are checked
    # for torque and clearance: next to an active point; every segment, at <= CHECK_PERIOD,
    # when the points are sparser than that.
    coeffs, dt = jtc_quintics(points)
    if n_check == t.size:
        seg = np.flatnonzero(active[:-1] | active[1:])
        seg_c = None if collision is None else np.flatnonzero(near[:-1] | near[1:])
        n_sub = 4
    else:
        seg = seg_c = np.arange(dt.size)
        n_sub = max(4, int(np.ceil(dt.max() / CHECK_PERIOD)))
    x = np.linspace(0.0, 1.0, n_sub + 2)[1:-1][None, :] * dt[:, None]
    clear_all = c_j = None
    t_jv = c_jv = np.empty(0)
    if collision is not None:
        # The clearance refinement of the spline and the quintics' interior points: each
        # exact at its own minimum (band 0), one bound pass for both.
        q_near = q[n_check + extra.size:]
        q_c = jtc_evaluate(coeffs[:, seg_c], dt[seg_c], t[seg_c], x[seg_c], 0) \
            if seg_c.size else np.empty((0, n_sub, q.shape[1]))
        both = collision.clearance(np.concatenate((q_near, q_c.reshape(-1, q.shape[1]))),
                                   band=0.0, groups=(len(q_near), q_c.size // q.shape[1]))
        c_j = both[len(q_near):].reshape(q_c.shape[:-1])
        clear_all = np.concatenate((clearance, np.full(extra.size, np.inf),
                                    both[:len(q_near)]))[None]
        dense = n_check == t.size
        if seg_c.size:
            t_jv, c_jv = _refined_quintic_minima(collision, coeffs, dt, t, seg_c, x, c_j,
                                                 clearance if dense else None)
        # Then the lowest minimum of each, polished by a parabolic step through it and its
        # neighbours in time, all three exact: 0.625 ms apart, a sharp minimum (300 m/s**2
        # past a cube) was sampled 6.5 um high (the red team of docs/reliability.md).

        def on_spline(times):
            return spline.evaluate(times[None], 0)[0, 0]

        def on_quintics(times):
            return jtc_at(coeffs, dt, t, times)

        sources = [(on_spline, np.concatenate((t_check, t_all[0, n_check + extra.size:])),
                    np.concatenate((clearance, both[:len(q_near)])))]
        if seg_c.size:
            sources.append((on_quintics, t_jv, c_jv))
        (t_sp, c_sp), *quintics = _polished_minima(collision, sources)
        polish = spline.evaluate(t_sp[None], 3)
        t_all = np.concatenate((t_all, t_sp[None]), axis=1)
        states = np.concatenate((states, polish), axis=2)
        tau = np.concatenate((tau, robot.inverse_dynamics(polish[0, 0], polish[1, 0],
                                                          polish[2, 0])))
        gravity = np.concatenate((gravity, gravity_torques(robot, polish[0, 0])))
        clear_all = np.concatenate((clear_all[0], c_sp))[None]
        if quintics:
            t_jv, c_jv = np.concatenate((t_jv, quintics[0][0])), \
                np.concatenate((c_jv, quintics[0][1]))
    samples = TrajectorySamples(spline, t_all, states, tau[None], gravity=gravity[None],
                                clearance=clear_all)
    samples._extrema = probe._extrema
    spline_ev = {c.name: float(c.margin(samples)[0]) for c in evaluator.constraints}
    findings = _Findings(evaluator.constraints, samples)
    if collision is None:
        spline_ev['collision'] = 0.0

    # --- 2. what the controller interpolates between the points -------------------------
    peaks_jtc = {}
    jtc_ev = {}
    lower, upper = robot.joint_limits
    # Per joint, the exact range over all segments (a segment that cannot widen it skips
    # the root finding).
    ranges = joint_ranges(coeffs, dt, (0, 1, 2, 3))
    lo, hi = ranges[0][:2]
    over = np.maximum((hi - upper) / (upper - lower), (lower - lo) / (upper - lower))
    jtc_ev['joint_limits'] = float(over.max())
    if jtc_ev['joint_limits'] > spline_ev['joint_limits']:
        # Where the controller leaves the range (the spline's finding would be quoted, with a
        # negative excess, in the refusal: red team, docs/reliability.md).
        j = int(np.argmax(over))
        s_lo, s_hi, x_lo, x_hi = ranges[0][2:]
        above = hi[j] - upper[j] >= lower[j] - lo[j]
        k, xk = (s_hi[j], x_hi[j]) if above else (s_lo[j], x_lo[j])
        findings.worse_between_points(
            'joint_limits', excess=jtc_ev['joint_limits'], joint=j, time=float(t[k] + xk),
            value=float(hi[j] if above else lo[j]),
            limit=float(upper[j] if above else lower[j]),
            family='joint_limits (controller interpolation)')
    for (lo, hi, s_lo, s_hi, x_lo, x_hi), (name, limit) in zip(ranges[1:], (
            ('velocity', lim.velocity_max), ('acceleration', lim.acceleration_max),
            ('jerk', lim.jerk_max))):
        peak = np.maximum(-lo, hi)                             # (n_j,)
        peaks_jtc[name] = peak
        jtc_ev[name] = float((peak / limit).max() - 1.0)
        if jtc_ev[name] > spline_ev[name]:
            j = int(np.argmax(peak / limit))
            k, xk = (s_hi[j], x_hi[j]) if hi[j] >= -lo[j] else (s_lo[j], x_lo[j])
            findings.worse_between_points(
                name, excess=jtc_ev[name], joint=j, time=float(t[k] + xk),
                value=float(peak[j]), family=f'{name} (controller interpolation)')
    # Torque and clearance of the quintic at interior points of the segments (seg, seg_c).
    if seg.size:
        t_j, tau_j = _jtc_torques(robot, coeffs, dt, t, seg, x[seg], lim.torque_max)
        r = np.abs(tau_j) / lim.torque_max
        jtc_ev['torque'] = float(r.max() - 1.0)
        peaks_jtc['torque'] = np.abs(tau_j).max(axis=0)
        if jtc_ev['torque'] > spline_ev['torque']:
            k, j = np.unravel_index(np.argmax(r), r.shape)
            findings.worse_between_points(
                'torque', excess=jtc_ev['torque'], joint=int(j), time=float(t_j[k]),
                value=float(tau_j[k, j]), family='torque (controller interpolation)')
    min_clearance = None
    if collision is not None:
        min_clearance = float(np.min(clear_all))
        if seg_c.size:
            lowest = min(float(c_j.min()), float(c_jv.min()) if c_jv.size else np.inf)
            jtc_ev['collision'] = -lowest
            if -lowest > spline_ev['collision']:
                if c_jv.size and c_jv.min() < c_j.min():
                    when = float(t_jv[np.argmin(c_jv)])
                else:
                    s, i = np.unravel_index(np.argmin(c_j), c_j.shape)
                    when = float(t[seg_c[s]] + x[seg_c[s], i])
                findings.worse_between_points(
                    'collision', excess=-lowest, time=when, value=lowest,
                    family='collision (controller interpolation)')
            min_clearance = min(min_clearance, lowest)

    violations = {k: max(0.0, v, jtc_ev.get(k, -np.inf)) for k, v in spline_ev.items()}
    peaks = {}
    for order, name in ((1, 'velocity'), (2, 'acceleration'), (3, 'jerk')):
        exact = samples.extrema(order).peak_abs()[0][0]
        peaks[name] = np.maximum(exact, peaks_jtc[name]).tolist()
    torque_peak = np.abs(tau).max(axis=0)
    if 'torque' in peaks_jtc:
        torque_peak = np.maximum(torque_peak, peaks_jtc['torque'])
    peaks['torque'] = torque_peak.tolist()
    return Verification(points=points, violations=violations, findings=findings, peaks=peaks,
                        min_clearance=min_clearance, samples=samples,
                        spline_violations={k: max(0.0, v) for k, v in spline_ev.items()})


def _parabolic_vertex(x_m, x_0, x_p, y_m, y_0, y_p):
    """
    Abscissa of the vertex of the parabola through three samples (arrays of one shape).

    Clamped to [x_m, x_p]; x_0 where the three are collinear or two coincide.
    """
    a, b = x_0 - x_m, x_0 - x_p
    num = a * a * (y_0 - y_p) - b * b * (y_0 - y_m)
    den = a * (y_0 - y_p) - b * (y_0 - y_m)
    ok = den != 0.0
    vertex = x_0 - 0.5 * num / np.where(ok, den, 1.0)
    return np.clip(np.where(ok, vertex, x_0), x_m, x_p)


def _polished_peak_times(t, ratio):
    """
    Return when each joint's ``ratio`` (n, n_j), sampled at times ``t`` (n,), peaks (polished).

    The parabolic vertex through the largest sample and its neighbours in time; shape (n_j,).
    """
    order = np.argsort(t, kind='stable')
    ts, rs = t[order], ratio[order]
    if ts.size < 3:
        return np.empty(0)
    k = np.clip(np.argmax(rs, axis=0), 1, ts.size - 2)
    j = np.arange(rs.shape[1])
    return _parabolic_vertex(ts[k - 1], ts[k], ts[k + 1], rs[k - 1, j], rs[k, j], rs[k + 1, j])


def _polished_minima(collision, sources):
    """
    Polish the lowest clearance minimum of each sampled motion by one parabolic step.

    Each source is ``(positions_at, t, values)``: ``positions_at(times (k,)) -> (k, n_j)``
    and its clearance samples at ``t`` (n,), exact at their minimum. The minimum's
    neighbours in time are computed exactly (one FCL pass for all sources), then the vertex
    of the parabola through the three (another).

    Returns
    -------
    list of (t, c) per source: the neighbours and the vertex, each (3,) (empty with fewer
    than 3 distinct times), true samples of the motion.

    """
    picks = []
    for positions_at, t, values in sources:
        ts, first = np.unique(t, return_index=True)
        if ts.size < 3:
            picks.append(None)
            continue
        vs = np.asarray(values)[first]
        k = int(np.clip(np.argmin(vs), 1, ts.size - 2))
        picks.append((positions_at, ts[k - 1:k + 2], vs[k]))
    live = [pick for pick in picks if pick is not None]
    out = [(np.empty(0), np.empty(0))] * len(sources)
    if not live:
        return out
    sides = collision.clearance(np.concatenate(
        [at(times[[0, 2]]) for at, times, _ in live])).reshape(-1, 2)
    vertex = np.array([_parabolic_vertex(times[0], times[1], times[2], -side[0], -v_0,
                                         -side[1])
                       for (_, times, v_0), side in zip(live, sides)])
    at_vertex = collision.clearance(np.concatenate(
        [at(vertex[i:i + 1]) for i, (at, _, _) in enumerate(live)]))
    i = 0
    for n, pick in enumerate(picks):
        if pick is not None:
            times = pick[1]
            out[n] = (np.array([times[0], times[2], vertex[i]]),
                      np.array([sides[i, 0], sides[i, 1], at_vertex[i]]))
            i += 1
    return out


def _refined_quintic_minima(collision, coeffs, dt, t, seg, x, sampled, at_points=None):
    """
    Clearance of the controller's quintics refined around their lowest sampled minima.

    The quintics of segments ``seg`` were sampled at the local times ``x`` (n_seg, n_sub),
    giving ``sampled`` (n_seg, n_sub); ``at_points`` (n,) is the clearance at the points
    themselves (through which the quintics pass) when known. Every local minimum in time
    within :data:`MINIMUM_BAND_PER_MS` per ms of spacing of the lowest gets samples on both
    sides as fine as the spline's refinement, exact at their minimum: 2 ms between
    interior samples missed a minimum by 3 um (10 ms, on sparse points, missed a 68 um
    penetration that lasted 4 ms).

    Returns
    -------
    t : ndarray, shape (m,)
        Every sample of the quintics: the given ones, the points (when known), the refined.
    clearance : ndarray, shape (m,)

    """
    times = (t[seg][:, None] + x[seg]).ravel()
    values = sampled.ravel()
    if at_points is not None:
        times, values = np.concatenate((times, t)), np.concatenate((values, at_points))
    order = np.argsort(times, kind='stable')
    times, values = times[order], values[order]
    spacing = float(np.max(x[seg, 0]))
    minima = _local_peaks(-values, -(values.min() + MINIMUM_BAND_PER_MS * 1e3 * spacing))
    # As fine as the spline's refinement (CHECK_PERIOD / REFINE), not finer: each sample
    # near a minimum costs an FCL call or two.
    t_fine = _refine_times(times, minima, n=int(np.ceil(spacing * REFINE / CHECK_PERIOD)))
    return (np.concatenate((times, t_fine)), np.concatenate(
        (values, collision.clearance(jtc_at(coeffs, dt, t, t_fine), band=0.0))))


def _jtc_torques(robot, coeffs, dt, t, seg, x, torque_max):
    """
    Torques of the controller's quintics inside segments ``seg``, refined at their peaks.

    First at the local times ``x`` (n_seg, n_sub); then, as for the spline, :data:`REFINE`
    points on both sides of every interior sample that is a local maximum of some joint's
    ratio at or above :data:`ACTIVE_TORQUE` of that joint's largest (5 samples per 50 ms
    segment missed a peak 3.5e-5 over the limit).

    Returns
    -------
    t : ndarray, shape (n,)
        Times of the samples.
    tau : ndarray, shape (n, n_joints)

    """
    def torques(segments, local):
        qs = [jtc_evaluate(coeffs[:, segments], dt[segments], t[segments], local, m)
              for m in range(3)]
        return robot.inverse_dynamics(qs[0], qs[1], qs[2])      # (n_seg, n_x, n_j)

    tau = torques(seg, x)
    ratio = np.abs(tau) / torque_max
    level = ACTIVE_TORQUE * ratio.reshape(-1, ratio.shape[-1]).max(axis=0)
    edge = np.full(ratio.shape[:1] + (1,) + ratio.shape[2:], -np.inf)
    left = np.concatenate((edge, ratio[:, :-1]), axis=1)
    right = np.concatenate((ratio[:, 1:], edge), axis=1)
    s_idx, i_idx = np.nonzero(((ratio >= left) & (ratio >= right) & (ratio >= level))
                              .any(axis=2))
    times = [(t[seg][:, None] + x).ravel()]
    values = [tau.reshape(-1, tau.shape[-1])]
    if s_idx.size:
        # The neighbours of sample i: x[i - 1] and x[i + 1], the segment's ends beyond.
        grid = np.concatenate((np.zeros((len(seg), 1)), x, dt[seg][:, None]), axis=1)
        lo, hi = grid[s_idx, i_idx], grid[s_idx, i_idx + 2]
        u = np.linspace(0.0, 1.0, 2 * REFINE + 1)[1:-1]
        local = lo[:, None] + u[None, :] * (hi - lo)[:, None]
        refined = torques(seg[s_idx], local)
        times.append((t[seg[s_idx]][:, None] + local).ravel())
        values.append(refined.reshape(-1, refined.shape[-1]))
        # Then one parabolic step per peak and joint, through the best refined sample and
        # its neighbours: the 0.5 ms spacing alone still left 5e-7 of the limit unseen.
        ratio_r = np.abs(refined) / torque_max                       # (n_act, n_r, n_j)
        best = np.clip(np.argmax(ratio_r, axis=1), 1, local.shape[1] - 2)   # (n_act, n_j)
        rows, cols = np.arange(len(s_idx))[:, None], np.arange(ratio_r.shape[2])[None, :]
        vertex = _parabolic_vertex(*(local[rows, best + d] for d in (-1, 0, 1)),
                                   *(ratio_r[rows, best + d, cols] for d in (-1, 0, 1)))
        polished = torques(seg[s_idx], vertex)                        # (n_act, n_j, n_j)
        times.append((t[seg[s_idx]][:, None] + vertex).ravel())
        values.append(polished.reshape(-1, polished.shape[-1]))
    return np.concatenate(times), np.concatenate(values)


def _select(spline, index):
    """Candidate ``index`` of a batch as a batch of one."""
    return type(spline)(degree=spline.degree, knots=spline.knots[index:index + 1],
                        control_points=spline.control_points[index:index + 1],
                        times=spline.times[index:index + 1])
