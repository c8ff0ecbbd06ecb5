"""
Objective and constraints of the time-interval optimisation (thesis section 5.2.2).

For a batch of interval vectors ``h`` (n_cand, n_int) the evaluator builds the splines, samples
each one uniformly, computes the joint torques by inverse dynamics and the actuator forces
F = J tau (Eq. 5.50), and returns the objective and every constraint family separately.
The families are the objects of :mod:`constraints`: joint limits, velocity, acceleration,
jerk and Eq. 5.55 from the exact per-span extrema of the spline (independent of the samples),
torque and the joint-space collision ranges on the uniform samples plus the times of every
joint's acceleration extrema (where the inertial torque peaks).

Quadrature: each candidate is sampled at ``n_samples`` (odd) uniform instants over its own
duration T and integrals use the composite Simpson rule, error O((T / n)^4 max |f''''|).
With the optimiser's default 51 samples the T5 objective agrees with a 4001-sample Simpson
value to 2e-5 relative at the optimum and to 5e-4 on fast candidates (test_trajectory.py),
far inside the 1 % quality bound; the final trajectory is re-checked (verify.py) and its
objective recomputed on the published ``sample_period`` grid.
"""
import dataclasses

import numpy as np
from scipy.integrate import simpson

from rpc_planning.core.errors import InvalidInputError
from rpc_planning.core.planning.constraints import FAMILIES, TrajectorySamples, \
    default_constraints
from rpc_planning.core.planning.stribeck import stribeck_violation  # noqa: F401 (re-export)
from rpc_planning.core.planning.thesis_code import force_thesis_code, \
    force_thesis_code_intervals
from rpc_planning.core.planning.trajectory import interpolate

OBJECTIVES = ('force', 'force_inertial', 'time', 'time_jerk', 'force_thesis_code',
              'force_thesis_code_intervals')
CONSTRAINT_FAMILIES = FAMILIES


@dataclasses.dataclass
class Evaluation:
    """
    Result of evaluating a batch of candidates.

    Attributes
    ----------
    objective : ndarray, shape (n_cand,)
    violations : dict of str -> ndarray, shape (n_cand,)
        Normalised violation per constraint family (0 = satisfied): the largest relative
        excess over all joints and samples, e.g. max |v| / v_max - 1.
    total_violation : ndarray, shape (n_cand,)

    """

    objective: np.ndarray
    violations: dict
    total_violation: np.ndarray
    margins: dict = None


def gravity_torques(robot, q):
    """G(q), shape q.shape, through the compiled inverse dynamics (q' = q'' = 0)."""
    zeros = np.zeros_like(q)
    return robot.inverse_dynamics(q, zeros, zeros)


class TrajectoryEvaluator:
    """
    Evaluates candidate interval vectors for one set of joint-space waypoints.

    Parameters
    ----------
    robot : RpcRobot
    waypoints : ndarray, shape (n_wp, 5)
    degree : {5, 7}
    objective : str
        One of :data:`OBJECTIVES`.
    n_samples : int
        Odd number of uniform samples per candidate.
    collision_checks : list of callable, optional
        Each maps joint samples (n_cand, n_t, 5) to a violation (n_cand,) >= 0 (Eq. 5.52-5.54).
    start_derivatives, end_derivatives : ndarray, shape (3, 5), optional
        Boundary velocity, acceleration and jerk.
    time_weight : float
        Weight of total time in ``time_jerk`` (Gasparetto-Zanotto: w_T T + w_J int jerk^2).

    """

    def __init__(self, robot, waypoints, degree=5, objective='force', n_samples=51,
                 collision_checks=None, start_derivatives=None, end_derivatives=None,
                 time_weight=1.0, limits=None):
        if objective not in OBJECTIVES:
            raise InvalidInputError(f'unknown objective {objective!r}; use one of {OBJECTIVES}')
        if degree not in (5, 7):
            raise InvalidInputError(f'spline degree must be 5 or 7, got {degree}')
        self.robot = robot
        self.waypoints = np.asarray(waypoints, dtype=float)
        self.degree = degree
        self.objective_name = objective
        self.n_samples = int(n_samples) | 1
        self.collision_checks = list(collision_checks or [])
        self.start_derivatives = start_derivatives
        self.end_derivatives = end_derivatives
        self.time_weight = time_weight
        self.limits = limits or robot.limits
        self.constraints = default_constraints(robot, self.limits, self.collision_checks,
                                               self.waypoints)
        self.evaluations = 0

    # ------------------------------------------------------------------ bounds
    def interval_bounds(self):
        """
        Lateral bounds of the intervals (Eq. 5.51).

        Lower: h_i >= max_j |q_{j,i+1} - q_{j,i}| / v_max,j. Upper: the largest of the time to
        cover the gap at the Stribeck minimum velocity v_min, 10x the lower bound, and the
        jerk-limited time (60 |dq| / jerk_max)^(1/3) of the larger neighbouring gap (60 is
        the peak-jerk factor of a rest-to-rest quintic, 60 dq / T^3): a short interval next
        to a long one must leave the joint time to stop or turn within its jerk limit, which
        the v_min bound alone (a fraction of a second for a small gap) did not.

        Returns
        -------
        ndarray, shape (2, n_int)

        """
        gap = np.abs(np.diff(self.waypoints, axis=0))
        lower = np.max(gap / self.limits.velocity_max, axis=1)
        lower = np.maximum(lower, 1e-3)
        stribeck = np.max(gap / self.limits.velocity_min, axis=1)
        neighbour = gap.copy()
        neighbour[1:] = np.maximum(neighbour[1:], gap[:-1])
        neighbour[:-1] = np.maximum(neighbour[:-1], gap[1:])
        jerk_time = np.max((60.0 * neighbour / self.limits.jerk_max) ** (1.0 / 3.0), axis=1)
        upper = np.maximum.reduce([stribeck, 10.0 * lower, jerk_time])
        return np.stack((lower, upper))

    # ------------------------------------------------------------------ evaluation
    def splines(self, h):
        return interpolate(self.waypoints, h, self.degree, self.start_derivatives,
                           self.end_derivatives)

    def sample(self, h, n_samples=None):
        """
        Uniform samples of the candidates plus the times of the acceleration extrema.

        Returns
        -------
        TrajectorySamples
            ``t`` (n_cand, n_uniform + 2 n_joints): the uniform samples first, then the
            times of every joint's largest and smallest acceleration (exact extrema); states
            (4, n_cand, n_t, 5) q, qd, qdd, jerk; ``tau`` (n_cand, n_t, 5) the rigid-body
            torques/forces, gravity included; ``gravity`` its gravity part.

        """
        spline = self.splines(h)
        t, states = spline.sample(n_samples or self.n_samples)
        samples = TrajectorySamples(spline, t, states, None)
        acc = samples.extrema(2)
        rows = np.arange(t.shape[0])[:, None]
        cols = np.arange(acc.hi.shape[2])[None, :]
        t_hi = acc.t_hi[rows, np.argmax(acc.hi, axis=1), cols]
        t_lo = acc.t_lo[rows, np.argmin(acc.lo, axis=1), cols]
        t_extra = np.concatenate((t_hi, t_lo), axis=1)
        samples.n_uniform = t.shape[1]
        samples.t = np.concatenate((t, t_extra), axis=1)
        samples.states = np.concatenate((states, spline.evaluate(t_extra, 3)), axis=2)
        q, qd, qdd = samples.states[:3]
        samples.tau = self.robot.inverse_dynamics(q, qd, qdd)
        if self.objective_name == 'force_inertial':
            samples.gravity = gravity_torques(self.robot, q)
        return samples

    def __call__(self, h):
        """Evaluate a batch; ``h`` has shape (n_cand, n_int). Returns :class:`Evaluation`."""
        h = np.atleast_2d(np.asarray(h, dtype=float))
        self.evaluations += h.shape[0]
        samples = self.sample(h)
        n = samples.n_uniform
        objective = self.objective(samples.t[:, :n], samples.states[:, :, :n],
                                   samples.tau[:, :n], None if samples.gravity is None
                                   else samples.gravity[:, :n], spline=samples.spline)
        return self.evaluate_constraints(samples, objective, backoff=True)

    def evaluate_constraints(self, samples, objective, backoff=False):
        """
        Margins and violations of every family on ``samples`` (:class:`Evaluation`).

        ``backoff`` adds each family's optimiser back-off (the optimiser's view); the final
        check calls this without it.
        """
        margins = {c.name: c.margin(samples) + (c.backoff if backoff else 0.0)
                   for c in self.constraints}
        violations = {k: np.clip(m, 0.0, None) for k, m in margins.items()}
        total = np.sum(np.stack(list(violations.values())), axis=0)
        return Evaluation(objective=objective, violations=violations, total_violation=total,
                          margins=margins)

    def objective(self, t, states, tau, gravity=None, spline=None):
        """
        Objective per candidate from uniform samples (composite Simpson rule).

        ``force_thesis_code_intervals`` integrates each interval by Gauss-Legendre on
        ``spline`` instead (required for it).

        Parameters
        ----------
        t : ndarray, shape (n_cand, n_t)
            Uniform (odd count for Simpson's O(h^4)).
        states : ndarray, shape (4, n_cand, n_t, 5)
            q, qd, qdd, jerk.
        tau : ndarray, shape (n_cand, n_t, 5)
            Joint torques/forces, gravity included.
        gravity : ndarray, shape (n_cand, n_t, 5), optional
            Their gravity part (computed when needed and not given).
        spline : SplineBatch or T7MSpline, optional
            The candidates' curves (for ``force_thesis_code_intervals``).

        """
        q, jerk = states[0], states[3]
        robot = self.robot
        duration = t[:, -1] - t[:, 0]
        name = self.objective_name
        if name == 'force':
            force = robot.actuator_forces(tau)
            return simpson(np.sum(force ** 2, axis=-1), x=t, axis=1)   # Eq. 5.45
        if name == 'force_inertial':
            tau_in = tau - (gravity_torques(robot, q) if gravity is None else gravity)
            return simpson(np.sum(robot.actuator_forces(tau_in) ** 2, -1), x=t, axis=1)
        if name == 'force_thesis_code':   # Table 6.19 reconstruction (thesis_code.py)
            return force_thesis_code(robot, t, q, states[1], states[2])
        if name == 'force_thesis_code_intervals':   # the same, averaged per interval
            if spline is None:
                raise ValueError('force_thesis_code_intervals needs the spline')
            return force_thesis_code_intervals(robot, spline)
        if name == 'time':
            return duration.copy()
        # time_jerk: normalise jerk by its limit so the joints weigh alike
        jerk_sq = np.sum((jerk / self.limits.jerk_max) ** 2, axis=-1)
        return self.time_weight * duration + simpson(jerk_sq, x=t, axis=1)

    def problem(self):
        """Return the optimiser-facing callable: X (n_pop, n_int) -> (objective, violation)."""
        return IntervalProblem(self)


class IntervalProblem:
    """Adapter from :class:`TrajectoryEvaluator` to the optimiser contract (optim.base)."""

    def __init__(self, evaluator):
        self.evaluator = evaluator

    def __call__(self, x):
        ev = self.evaluator(x)
        return ev.objective, ev.total_violation

    def detailed(self, x):
        """Objective, violation and the margins of every family, shape (n, n_families)."""
        ev = self.evaluator(x)
        margins = np.stack([ev.margins[k] for k in CONSTRAINT_FAMILIES], axis=1)
        return ev.objective, ev.total_violation, margins


class LogScaledProblem:
    """
    Optimise u in [0, 1]^n with h = h_lower (h_upper / h_lower)^u.

    Durations act multiplicatively on the forces (F ~ 1/T^2), so a log scale gives the
    metaheuristics an even search over the ratio h_upper / h_lower instead of crowding the
    short, interesting end of a linear box.
    """

    def __init__(self, problem, bounds):
        self.problem = problem
        self.lower = np.asarray(bounds[0], float)
        self.ratio = np.log(np.asarray(bounds[1], float) / self.lower)
        self.bounds = (np.zeros_like(self.lower), np.ones_like(self.lower))

    def to_intervals(self, u):
        return self.lower * np.exp(np.asarray(u) * self.ratio)

    def to_unit(self, h):
        return np.log(np.asarray(h) / self.lower) / self.ratio

    def __call__(self, u):
        return self.problem(self.to_intervals(u))

    def detailed(self, u):
        return self.problem.detailed(self.to_intervals(u))
