"""
An independent dense check of a planned trajectory (issue #17, Done-when item 1).

Independent of the optimiser's and the final check's code (``extrema``, ``verify``,
``constraints``): SciPy's ``BSpline`` evaluates the returned knots and control points every
``period`` (<= 1 ms), and SciPy's ``BPoly.from_derivatives`` builds what
joint_trajectory_controller interpolates between the published points (the quintic matching
position, velocity and acceleration at both ends of every segment), sampled at the same
spacing. On both: joint limits, |v|, |a|, |jerk| against Tables 6.4-6.7, torque by inverse
dynamics against Eq. 5.71, Eq. 5.55 by the sample rule (:func:`stribeck.stribeck_violation`,
counted beyond its sampling bound) and FCL clearance at every sample.
"""
import numpy as np
from scipy.interpolate import BPoly, BSpline

from rpc_planning.core.planning.obstacles import CollisionModel
from rpc_planning.core.planning.stribeck import stribeck_violation

#: Default spacing of the check (s): the issue's <= 1 ms.
PERIOD = 1e-3
#: A normalised excess above this counts as a violation (round-off of the final check).
TOLERANCE = 1e-9


def _controller_samples(t_points, positions, velocities, accelerations, period):
    """q..jerk of the controller's quintics between the points, sampled <= period apart."""
    data = np.stack((positions, velocities, accelerations), axis=1)    # (n, 3, n_j)
    dt = np.diff(t_points)
    n_sub = max(int(np.ceil(dt.max() / period)), 1)
    u = np.linspace(0.0, 1.0, n_sub + 1)[None, :]
    t = np.unique(np.clip((t_points[:-1, None] + u * dt[:, None]).ravel(), t_points[0],
                          t_points[-1]))
    out = np.empty((4, t.size, positions.shape[1]))
    for j in range(positions.shape[1]):
        poly = BPoly.from_derivatives(t_points, data[:, :, j])
        for m in range(4):
            out[m, :, j] = poly(t, nu=m)
    return out


def dense_check(robot, spline, published, obstacles=(), period=PERIOD, index=0):
    """
    Check one planned trajectory densely and independently.

    Parameters
    ----------
    robot : RpcRobot
        Model and limits (``robot.limits``).
    spline : SplineBatch
        The planned spline (candidate ``index`` is checked).
    published : dict or PublishedTrajectory
        The published points: ``t`` (n,), ``positions``, ``velocities``, ``accelerations``
        (n, 5) (a report's ``trajectory`` dict or ``verify.published_points``).
    obstacles : sequence of Obstacle
        For the FCL clearance (none: no clearance check).
    period : float
        Largest spacing of the samples (s).
    index : int
        Candidate of the batch.

    Returns
    -------
    dict
        ``worst`` per family (normalised excess, > TOLERANCE violated; collision: metres of
        penetration), ``violated`` (the families above TOLERANCE), ``peaks`` (% of the limit
        of joint_range, velocity, acceleration, jerk, torque), ``clearance`` (m or None),
        ``n_samples``.

    """
    get = published.get if isinstance(published, dict) else \
        (lambda key: getattr(published, key))
    t_pts = np.asarray(get('t'), float)
    curve = BSpline(spline.knots[index], spline.control_points[index], spline.degree)
    duration = float(spline.duration[index])
    t = np.linspace(0.0, duration, int(np.ceil(duration / period)) + 1)
    on_spline = [curve(t, nu=m) for m in range(4)]
    between = _controller_samples(t_pts, np.asarray(get('positions'), float),
                                  np.asarray(get('velocities'), float),
                                  np.asarray(get('accelerations'), float), period)
    q, qd, qdd, jerk = (np.concatenate((a, b)) for a, b in zip(on_spline, between))
    tau = robot.inverse_dynamics(q, qd, qdd)
    lim = robot.limits
    lower, upper = robot.joint_limits
    span = upper - lower
    worst = {'joint_limits': float(np.max(np.maximum(q - upper, lower - q) / span))}
    # How far into its range a joint goes, 100 % = at a bound.
    peaks = {'joint_range': 100.0 * float(np.max(np.maximum(q - lower, upper - q) / span))}
    for name, value, limit in (('velocity', qd, lim.velocity_max),
                               ('acceleration', qdd, lim.acceleration_max),
                               ('jerk', jerk, lim.jerk_max), ('torque', tau, lim.torque_max)):
        ratio = float((np.abs(value) / limit).max())
        peaks[name] = 100.0 * ratio
        worst[name] = ratio - 1.0
    # Eq. 5.55 on the uniform spline samples. The sample rule over-estimates a dip by up to
    # max|a| dt / 2 (|v| is Lipschitz with max|a|): a dip the optimiser brought to rest
    # (speed 0) reads <= max|a| dt / 2; only an excess beyond that bound counts.
    v, a = on_spline[1], on_spline[2]
    sampled = np.array([stribeck_violation(v[None, :, j:j + 1], lim.velocity_min[j:j + 1])[0]
                        for j in range(v.shape[1])])
    bound = np.abs(a).max(axis=0) * (t[1] - t[0]) / 2.0 / lim.velocity_min
    worst['velocity_min'] = float(np.max(sampled - bound))
    clearance = None
    worst['collision'] = -np.inf
    if len(obstacles):
        clearance = float(CollisionModel(robot, list(obstacles)).clearance(q).min())
        worst['collision'] = -clearance
    return {'worst': worst, 'violated': sorted(k for k, w in worst.items() if w > TOLERANCE),
            'peaks': peaks, 'clearance': clearance, 'n_samples': int(q.shape[0]),
            'velocity_min_sampled': float(sampled.max())}
