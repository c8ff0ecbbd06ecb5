"""
Braking along the executing trajectory: the stop of a replan (issue 13).

ROS-free; the planner node stops the robot with it when the remaining trajectory comes too
close to a changed obstacle set (docs/ros_interface.md, "Replanning"; the check is
``replan.first_contact``).

* :class:`WarpedTrajectory` is a planned spline q(tau) followed along a time warp tau = sigma(t);
  :class:`BrakingWarp` is the warp that follows the old trajectory unchanged up to a braking
  time and then brakes to rest *along the same path* (sigma' goes from 1 to 0 by a quintic
  smoothstep, so velocity, acceleration and jerk are continuous and zero at the end).
* :func:`shortest_brake` is the shortest braking time from a braking start that keeps
  velocity, acceleration, jerk and torque within the robot's limits (Tables 4.2, 6.1);
  :class:`BrakeTable` tabulates it along a trajectory.
* :func:`plan_stop` picks the latest braking start that still comes to rest with the
  required clearance before the first contact, with that braking time; :func:`restart_stop`
  starts the same stop later.

A WarpedTrajectory has the ``duration`` / ``evaluate`` interface of a one-candidate
``SplineBatch``, so ``ros.conversions.trajectory_message`` publishes it as it is.
"""
import dataclasses

import numpy as np

from rpc_planning.core.planning.replan import first_contact
from rpc_planning.core.planning.verify import published_times


# Braking durations tried, shortest first [s]: 10 ms to 8 s, 12 % apart.
BRAKE_TIMES = np.geomspace(0.01, 8.0, 60)


@dataclasses.dataclass
class BrakingWarp:
    """
    tau = sigma(t): follow from ``tau_start`` at rate 1 until ``t_brake``, then brake.

    Braking over ``brake_s`` with u = (t - t_brake) / brake_s in [0, 1]:
    sigma' = 1 - S(u), S = 10 u^3 - 15 u^4 + 6 u^5 (S', S'' vanish at both ends), so
    sigma = tau_start + t_brake + brake_s (u - 2.5 u^4 + 3 u^5 - u^6): the braking distance
    in tau is brake_s / 2, and sigma'' and sigma''' are zero at both ends of the brake.
    """

    tau_start: float
    t_brake: float
    brake_s: float

    @property
    def duration(self):
        return self.t_brake + self.brake_s

    @property
    def tau_end(self):
        """Old-trajectory time at which the robot comes to rest."""
        return self.tau_start + self.t_brake + 0.5 * self.brake_s

    def derivatives(self, t):
        """Sigma and its first three derivatives at t (n,): array (4, n)."""
        t = np.asarray(t, float)
        out = np.zeros((4,) + t.shape)
        cruise = t <= self.t_brake
        out[0] = self.tau_start + np.minimum(t, self.t_brake)
        out[1] = np.where(cruise, 1.0, 0.0)
        if self.brake_s > 0:
            u = np.clip((t - self.t_brake) / self.brake_s, 0.0, 1.0)
            braking = ~cruise
            integral = u - (2.5 * u ** 4 - 3.0 * u ** 5 + u ** 6)
            smooth = 10 * u ** 3 - 15 * u ** 4 + 6 * u ** 5
            out[0] = np.where(braking, self.tau_start + self.t_brake + self.brake_s * integral,
                              out[0])
            out[1] = np.where(braking, 1.0 - smooth, out[1])
            out[2] = np.where(braking, -(30 * u ** 2 - 60 * u ** 3 + 30 * u ** 4) / self.brake_s,
                              0.0)
            out[3] = np.where(braking, -(60 * u - 180 * u ** 2 + 120 * u ** 3)
                              / self.brake_s ** 2, 0.0)
        return out


class WarpedTrajectory:
    """
    A one-candidate spline ``base`` followed along a time warp (``BrakingWarp``).

    Parameters
    ----------
    base : SplineBatch
        One candidate (shape (1, ...)).
    warp : BrakingWarp

    """

    def __init__(self, base, warp):
        self.base = base
        self.warp = warp

    @property
    def duration(self):
        """Shape (1,), as ``SplineBatch.duration``."""
        return np.array([self.warp.duration])

    def evaluate(self, t, n_deriv=3):
        """
        Position and derivatives at t (1, n): array (n_deriv + 1, 1, n, 5).

        Chain rule (Faa di Bruno) of q(sigma(t)): q' s1, q'' s1^2 + q' s2,
        q''' s1^3 + 3 q'' s1 s2 + q' s3.
        """
        t = np.clip(np.asarray(t, float), 0.0, self.warp.duration)
        s = self.warp.derivatives(t[0])[:, None, :, None]         # (4, 1, n, 1)
        q = self.base.evaluate(s[0, :, :, 0], 3)                  # (4, 1, n, 5)
        out = np.empty((4,) + q.shape[1:])
        out[0] = q[0]
        out[1] = q[1] * s[1]
        out[2] = q[2] * s[1] ** 2 + q[1] * s[2]
        out[3] = q[3] * s[1] ** 3 + 3 * q[2] * s[1] * s[2] + q[1] * s[3]
        return out[:n_deriv + 1]


def shortest_brake(robot, spline, tau_brake, n_u=31):
    """
    Shortest braking time from old-trajectory time ``tau_brake`` within the limits.

    Every time in BRAKE_TIMES is tried at once: the brake is scale-free in u = t / brake_s,
    so one evaluation of the old spline at (n_brake, n_u) points and one inverse-dynamics
    call decide them all.

    Returns
    -------
    float or None
        None when no braking time keeps every limit (or the old trajectory ends first).

    """
    u = np.linspace(0.0, 1.0, n_u)
    brake = BRAKE_TIMES[:, None]
    integral = u - (2.5 * u ** 4 - 3.0 * u ** 5 + u ** 6)
    s1 = 1.0 - (10 * u ** 3 - 15 * u ** 4 + 6 * u ** 5)
    s2 = -(30 * u ** 2 - 60 * u ** 3 + 30 * u ** 4) / brake
    s3 = -(60 * u - 180 * u ** 2 + 120 * u ** 3) / brake ** 2
    sigma = tau_brake + brake * integral                              # (n_brake, n_u)
    q = spline.evaluate(sigma.reshape(1, -1), 3)[:, 0].reshape(4, len(BRAKE_TIMES), n_u, 5)
    s1, s2, s3 = s1[None, :, None], s2[..., None], s3[..., None]
    states = np.stack((q[0], q[1] * s1, q[2] * s1 ** 2 + q[1] * s2,
                       q[3] * s1 ** 3 + 3 * q[2] * s1 * s2 + q[1] * s3))
    tau = robot.inverse_dynamics(states[0], states[1], states[2])
    lim, slack = robot.limits, 1 + 1e-9
    ok = ((np.abs(states[1]) <= lim.velocity_max * slack).all(axis=(1, 2))
          & (np.abs(states[2]) <= lim.acceleration_max * slack).all(axis=(1, 2))
          & (np.abs(states[3]) <= lim.jerk_max * slack).all(axis=(1, 2))
          & (np.abs(tau) <= lim.torque_max * slack).all(axis=(1, 2)))
    ok &= tau_brake + 0.5 * BRAKE_TIMES <= float(spline.duration[0])
    return float(BRAKE_TIMES[np.argmax(ok)]) if ok.any() else None


@dataclasses.dataclass
class StopPlan:
    """A stop along the old path: ``trajectory`` starts at old time ``tau_start``."""

    trajectory: WarpedTrajectory
    tau_start: float
    tau_brake: float
    brake_s: float
    rest_q: np.ndarray          # (5,) where the robot comes to rest
    rest_clearance: float       # clearance of the whole stop to the obstacles [m]
    before_contact: bool        # False: even braking at once does not stop before contact


def plan_stop(robot, spline, collision, tau_start, tau_contact, period, clearance,
              brake_time=None, profile=None, verify=True):
    """
    Latest brake on the old path that rests before ``tau_contact``.

    The stop traces the old path itself, only slower, so it keeps the clearance the old
    trajectory has before ``tau_contact`` (the first sample closer than ``clearance``, from
    :func:`first_contact`).

    Parameters
    ----------
    robot : RpcRobot
        The robot model.
    spline : SplineBatch or WarpedTrajectory
        The trajectory being executed (time tau).
    collision : CollisionModel
        The changed obstacles.
    tau_start : float
        Old time at which the stop trajectory starts (now plus the transport margin).
    tau_contact : float
        Old time of the first sample closer than ``clearance``.
    period : float
        Sample spacing (the published grid).
    clearance : float
        Required distance [m].
    brake_time : callable, optional
        tau -> braking time estimate (a :class:`BrakeTable`); the chosen brake is checked
        with :func:`shortest_brake` all the same, unless ``verify`` is False (a first pick
        among several clearances; check the chosen one).
    profile : (t, gaps), optional
        The old trajectory's :func:`clearance_profile`: the stop's clearance is read from it
        (the stop's path is the old path up to its rest point) instead of FCL calls.
    verify : bool
        Check the brake picked with ``brake_time`` by :func:`shortest_brake`.

    Returns
    -------
    StopPlan
        The stop starts at ``tau_start`` and follows the old trajectory until ``tau_brake``.
        ``before_contact`` is False when even braking at ``tau_start`` runs past the contact
        (it then brakes at once, as hard as the limits allow).

    """
    exact = lambda tau: shortest_brake(robot, spline, tau)   # noqa: E731
    tau_brake, brake_s, ok = _latest_brake(brake_time or exact, tau_start, tau_contact, period)
    if brake_time is not None and verify:
        check = exact(tau_brake)
        if check is None or check > brake_s + 1e-12:
            tau_brake, brake_s, ok = _latest_brake(exact, tau_start, tau_contact, period)
    brake_s = brake_s if brake_s is not None else float(BRAKE_TIMES[-1])
    trajectory = WarpedTrajectory(spline, BrakingWarp(tau_start, tau_brake - tau_start, brake_s))
    rest = trajectory.evaluate(np.array([[trajectory.warp.duration]]), 0)[0, 0, 0]
    if profile is not None:
        # The old path's samples from the start to the rest point, and the rest point itself
        # (the next sample lies beyond it: the first one closer than ``clearance``).
        t, gaps = profile
        inside = (t >= tau_start - 1e-9) & (t <= trajectory.warp.tau_end + 1e-9)
        gap = min(float(gaps[inside].min()) if inside.any() else float('inf'),
                  float(collision.clearance(rest[None])[0]))
    else:
        # Up to the brake it is the old trajectory, checked by first_contact; check the brake.
        _, gap = first_contact(trajectory, collision, tau_brake - tau_start, period, clearance)
    return StopPlan(trajectory=trajectory, tau_start=tau_start, tau_brake=tau_brake,
                    brake_s=brake_s, rest_q=rest, rest_clearance=gap,
                    before_contact=ok and gap >= clearance)


def _latest_brake(brake_time, tau_start, tau_contact, period):
    """
    Latest tau_brake >= tau_start with tau_brake + brake_time / 2 < tau_contact - period.

    A fixed-point iteration (the shortest brake changes slowly with the braking start).
    Returns (tau_brake, brake_s or None, found).
    """
    tau_brake, brake_s = tau_contact - period, None
    for _ in range(30):
        tau_brake = max(tau_brake, tau_start)
        brake_s = brake_time(tau_brake)
        if brake_s is None:
            if tau_brake <= tau_start:
                return tau_brake, None, False
            tau_brake -= period
            continue
        latest = tau_contact - 0.5 * brake_s - period
        if tau_brake <= latest + 1e-12:
            return tau_brake, brake_s, True
        if tau_brake <= tau_start:
            return tau_brake, brake_s, False
        tau_brake = latest
    return tau_brake, brake_s, False


class BrakeTable:
    """
    Shortest braking times along a trajectory, computed once, looked up when it matters.

    ``at(tau)`` is the larger of the two neighbouring grid values (braking times vary
    slowly); :func:`plan_stop` re-checks its choice exactly. ``pause()``, when given, is
    called before each grid point (the node waits there while it reacts to an obstacle).
    """

    def __init__(self, robot, spline, step=0.05, pause=None):
        self.taus = published_times(float(spline.duration[0]), step)
        values = []
        for tau in self.taus:
            if pause is not None:
                pause()   # lets a reaction in progress have the CPU (the GIL) to itself
            values.append(shortest_brake(robot, spline, float(tau)))
        self.values = np.array([np.inf if v is None else v for v in values])

    def at(self, tau):
        k = int(np.clip(np.searchsorted(self.taus, tau), 1, len(self.taus) - 1))
        value = max(self.values[k - 1], self.values[k])
        return None if not np.isfinite(value) else float(value)


def restart_stop(stop, spline, tau_start):
    """
    Start the same stop (braking point and time) later, at old time ``tau_start``.

    The braking point and time do not depend on when the stop trajectory starts, so a
    stop computed ahead is re-anchored at the last moment without a new search; None when
    ``tau_start`` is past its braking point.
    """
    if tau_start > stop.tau_brake:
        return None
    warp = BrakingWarp(tau_start, stop.tau_brake - tau_start, stop.brake_s)
    return dataclasses.replace(stop, trajectory=WarpedTrajectory(spline, warp),
                               tau_start=tau_start)
