"""
The final check as it was before issue 15's speed-ups (main 4bae542), kept as a reference.

``reference_verify`` is ``verify.verify`` of that commit with one change: every FCL clearance
is exact at every sample (``band=None``), not only near the minimum. It uses the per-order
NumPy path of the exact extrema (``polynomial_range`` per span and derivative, per
controller segment), a fresh :class:`TrajectorySamples` whose extrema are computed lazily,
the spline evaluated at every sample and every finding located at once.
``test_verify_equivalence.py`` holds the current check to it.
"""
import dataclasses

import numpy as np

from rpc_planning.core.planning.constraints import TrajectorySamples
from rpc_planning.core.planning.evaluator import gravity_torques
from rpc_planning.core.planning.extrema import derivative_coefficients, polynomial_range
from rpc_planning.core.planning.verify import ACTIVE_CLEARANCE, ACTIVE_TORQUE, CHECK_PERIOD, \
    Verification, _local_peaks, _refine_times, _select, jtc_evaluate, jtc_quintics, \
    published_points, sample_times


def reference_verify(evaluator, spline, sample_period, collision=None, index=0):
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
    active = np.zeros(n_check, bool)
    for j in range(ratio.shape[1]):
        active |= _local_peaks(ratio[:, j], ACTIVE_TORQUE * ratio[:, j].max())
    probe = TrajectorySamples(spline, t[None], None, None)
    acc = probe.extrema(2)
    t_acc = np.concatenate((acc.t_hi.ravel(), acc.t_lo.ravel()))
    extra = np.concatenate((_refine_times(t_check, active), t_acc))
    clearance, t_near, near = None, np.empty(0), None
    if collision is not None:
        clearance = collision.clearance(check[0])
        near = _local_peaks(-clearance, -(clearance.min() + ACTIVE_CLEARANCE))
        t_near = _refine_times(t_check, near)
    # t_all = the check samples, then the torque refinement and acceleration extrema, then
    # the clearance refinement.
    t_all = np.concatenate((t_check, extra, t_near))[None]
    states = spline.evaluate(t_all, 3)
    states[:, 0, :n_check] = np.stack(check[:4])
    q, qd, qdd = states[0, 0], states[1, 0], states[2, 0]
    tau = np.concatenate((check[4], robot.inverse_dynamics(q[n_check:], qd[n_check:],
                                                           qdd[n_check:])))
    gravity = gravity_torques(robot, q)
    clear_all = None
    if collision is not None:
        clear_all = np.concatenate((clearance, np.full(extra.size, np.inf),
                                    collision.clearance(q[n_check + extra.size:])))[None]
    samples = TrajectorySamples(spline, t_all, states, tau[None], gravity=gravity[None],
                                clearance=clear_all)
    samples._extrema = probe._extrema
    spline_ev = {c.name: float(c.margin(samples)[0]) for c in evaluator.constraints}
    findings = {c.name: c.locate(samples) for c in evaluator.constraints}
    if collision is None:
        spline_ev['collision'] = 0.0

    # --- 2. what the controller interpolates between the points -------------------------
    coeffs, dt = jtc_quintics(points)
    peaks_jtc = {}
    jtc_ev = {}
    lower, upper = robot.joint_limits
    lo, hi, x_lo, x_hi = polynomial_range(coeffs, dt[:, None])
    over = np.maximum((hi - upper) / (upper - lower), (lower - lo) / (upper - lower))
    jtc_ev['joint_limits'] = float(over.max())
    for order, name, limit in ((1, 'velocity', lim.velocity_max),
                               (2, 'acceleration', lim.acceleration_max),
                               (3, 'jerk', lim.jerk_max)):
        lo, hi, x_lo, x_hi = polynomial_range(derivative_coefficients(coeffs, order),
                                              dt[:, None])
        peak = np.maximum(-lo, hi)                             # (n_seg, n_j)
        peaks_jtc[name] = peak.max(axis=0)
        jtc_ev[name] = float((peak / limit).max() - 1.0)
        k, j = np.unravel_index(np.argmax(peak / limit), peak.shape)
        if jtc_ev[name] > spline_ev[name]:
            xk = x_hi[k, j] if hi[k, j] >= -lo[k, j] else x_lo[k, j]
            findings[name] = dataclasses.replace(
                findings[name], excess=jtc_ev[name], joint=int(j), time=float(t[k] + xk),
                value=float(peak[k, j]), family=f'{name} (controller interpolation)')
    # Torque and clearance of the quintic at interior points of the segments next to an active
    # point; every segment, at <= CHECK_PERIOD, when the points are sparser than that.
    if n_check == t.size:
        seg = np.flatnonzero(active[:-1] | active[1:])
        seg_c = None if collision is None else np.flatnonzero(near[:-1] | near[1:])
        n_sub = 4
    else:
        seg = seg_c = np.arange(dt.size)
        n_sub = max(4, int(np.ceil(dt.max() / CHECK_PERIOD)))
    x = np.linspace(0.0, 1.0, n_sub + 2)[1:-1][None, :] * dt[:, None]
    if seg.size:
        qs = [jtc_evaluate(coeffs[:, seg], dt[seg], t[seg], x[seg], m) for m in range(3)]
        tau_j = robot.inverse_dynamics(qs[0], qs[1], qs[2])
        r = np.abs(tau_j) / lim.torque_max
        jtc_ev['torque'] = float(r.max() - 1.0)
        peaks_jtc['torque'] = np.abs(tau_j).reshape(-1, tau_j.shape[-1]).max(axis=0)
        if jtc_ev['torque'] > spline_ev['torque']:
            s, i, j = np.unravel_index(np.argmax(r), r.shape)
            findings['torque'] = dataclasses.replace(
                findings['torque'], excess=jtc_ev['torque'], joint=int(j),
                time=float(t[seg[s]] + x[seg[s], i]), value=float(tau_j[s, i, j]),
                family='torque (controller interpolation)')
    min_clearance = None
    if collision is not None:
        min_clearance = float(np.min(clear_all))
        if seg_c.size:
            q_c = jtc_evaluate(coeffs[:, seg_c], dt[seg_c], t[seg_c], x[seg_c], 0)
            c_j = collision.clearance(q_c)
            jtc_ev['collision'] = float(-c_j.min())
            if -c_j.min() > spline_ev['collision']:
                s, i = np.unravel_index(np.argmin(c_j), c_j.shape)
                findings['collision'] = dataclasses.replace(
                    findings['collision'], excess=float(-c_j.min()),
                    time=float(t[seg_c[s]] + x[seg_c[s], i]), value=float(c_j.min()),
                    family='collision (controller interpolation)')
            min_clearance = min(min_clearance, float(c_j.min()))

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
