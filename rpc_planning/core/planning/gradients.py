"""
Derivatives of the interval optimisation and the online default optimiser built on them.

The objective and constraints of the interval optimisation with their derivatives w.r.t.
the log-intervals, and the optimiser of algorithm ``'gradient'``.

The variables are those of ``evaluator.LogScaledProblem``: u in [0, 1]^n with
h = h_lower (h_upper / h_lower)^u. :class:`DerivativeProblem` returns, for one u, the objective,
the margin of every constraint family (``evaluator.CONSTRAINT_FAMILIES``, <= 0 satisfied) and
their Jacobians by forward differences evaluated in one batch of n + 1 candidates. With a
:class:`~rpc_planning.core.planning.evaluator.TrajectoryEvaluator` behind the problem, that batch
goes through the compiled kernel ``_trajectory_kernel.evaluate_batch`` (the constraint
objects' margins, exact extrema included);
any other problem goes through its own batched ``detailed`` call. Either way one derivative
costs about one evaluation call, not n + 1 of them.

:func:`minimize` is SLSQP (SciPy) with those derivatives, from the best feasible points of the
uniform time-scaling ray (Eq. 5.51 bounds) and of a small space-filling batch, a few starts in
all (multi-start: the Stribeck rule of Eq. 5.55 splits the feasible set into islands), or from
a warm start (``GradientSettings.warm_start``, unit coordinates) for replans. It keeps the
optimiser contract of ``optim.base``.
"""
import functools

import numpy as np
from scipy.optimize import minimize as scipy_minimize

from rpc_planning.core.planning import budget
from rpc_planning.core.planning.evaluator import CONSTRAINT_FAMILIES
from rpc_planning.core.planning.optim.base import Cancelled, Result, StopReason

#: Forward-difference step in the unit (log-interval) coordinates.
STEP = 1e-7
#: SLSQP iteration limit per start and the number of starts.
MAXITER = 60
#: Iterations of every cold start's first stage; only the starts that end it unconverged and
#: below the best converged feasible objective go on to MAXITER (T5: two of its three starts
#: zig-zag for 60 iterations at 1.5-4x the optimum another reaches in 16; with the
#: abandonment below 136 -> 44 iterations, the same optimum on bench_online's 61 scenes at 20,
#: 25 and 35; issue 15's p95).
STAGE = 20
#: A later cold start whose objective is still ABANDON_ABOVE times the best converged
#: feasible one after ABANDON_AFTER iterations is abandoned (T5's third start: 2-6x the
#: optimum from its third iteration to its 35th).
ABANDON_AFTER = 8
ABANDON_ABOVE = 1.25
#: SLSQP's relative objective tolerance from a warm start: 1e-6 of the objective, far
#: inside the 1 % objective bound of issue 15, and a few iterations instead of tens.
WARM_FTOL = 1e-6
#: Relative objective agreement of two feasible multi-start ends taken as the optimum.
AGREE = 1e-6
STARTS = 3
#: The solution is re-checked on FINE x (n_samples - 1) + 1 samples and must keep SLACK there
#: (relative margin); where a sampled family (torque, collision) does not, its constraint is
#: tightened by what the optimiser's samples missed and SLSQP resumes from the solution (at
#: most REFINE rounds). The other families are exact extrema and need no refinement.
FINE = 16
SLACK = 1e-5
REFINE = 3
#: The families evaluated on samples (the others are exact per-span extrema).
TIGHTENABLE = np.array([k in ('torque', 'collision') for k in CONSTRAINT_FAMILIES])


class CompiledEvaluation:
    """
    The evaluator's objective and margins from the compiled kernel.

    Parameters
    ----------
    evaluator : TrajectoryEvaluator
        Its collision checks must all be ``regions.JointSpaceCollision`` (see
        :meth:`supported`).

    """

    def __init__(self, evaluator):
        from rpc_planning.core.planning import _trajectory_kernel as kernel
        self.kernel = kernel
        self.evaluator = evaluator
        robot = evaluator.robot
        lim = evaluator.limits
        n_j = evaluator.waypoints.shape[1]
        zeros = np.zeros((3, n_j))
        start = zeros if evaluator.start_derivatives is None else evaluator.start_derivatives
        end = zeros if evaluator.end_derivatives is None else evaluator.end_derivatives
        self.args = (
            np.ascontiguousarray(evaluator.waypoints, dtype=float), int(evaluator.degree),
            np.ascontiguousarray(start, dtype=float), np.ascontiguousarray(end, dtype=float),
            int(evaluator.n_samples), *robot.dynamics.kernel_arguments(),
            np.asarray(robot.transmission, float),
            np.asarray(robot.joint_limits[0], float), np.asarray(robot.joint_limits[1], float),
            np.asarray(lim.velocity_max, float), np.asarray(lim.velocity_min, float),
            np.asarray(lim.acceleration_max, float), np.asarray(lim.jerk_max, float),
            np.asarray(lim.torque_max, float))
        self.objective_code = kernel.OBJECTIVE_CODES[evaluator.objective_name]
        self.time_weight = float(evaluator.time_weight)
        collision = evaluator.constraints[CONSTRAINT_FAMILIES.index('collision')]
        self.checks = np.array([collision_row(c) + [allowed] for c, allowed in
                                zip(evaluator.collision_checks, collision.allowance)],
                               dtype=float).reshape(-1, 9)

    @staticmethod
    def supported(evaluator):
        """
        Tell whether the kernel reproduces this evaluator.

        True for closed-form dynamics, Numba, one of its objectives, joint-space collision
        ranges only; otherwise the batched NumPy evaluator gives the derivatives.
        """
        from rpc_planning.core.model import dynamics
        from rpc_planning.core.planning.regions import JointSpaceCollision
        from rpc_planning.core.planning._trajectory_kernel import OBJECTIVE_CODES
        return (evaluator.robot.dynamics.closed_form and dynamics._numba_kernel() is not None
                and evaluator.objective_name in OBJECTIVE_CODES
                and all(type(c) is JointSpaceCollision for c in evaluator.collision_checks)
                and getattr(evaluator, 'compiled_kernel', True))

    def __call__(self, h, n_samples=None, per_joint=False):
        """
        Evaluate the objective (n,) and margins (n, 7) of intervals h (n, n_int).

        The margins of the evaluator's constraint objects, back-offs included (what
        ``TrajectoryEvaluator.__call__`` returns), on the evaluator's samples or on
        ``n_samples`` (odd) uniform samples (only torque and collision depend on them). With
        ``per_joint`` the margins are (n, 6 n_joints + 1): families 0-5 per joint, then
        collision (:data:`FAMILY_OF_COLUMN` maps them back), whose maximum per family is the
        family margin.
        """
        h = np.ascontiguousarray(np.atleast_2d(h), dtype=float)
        objective = np.empty(h.shape[0])
        margins = np.empty((h.shape[0], self.kernel.N_FAMILIES))
        n_j = self.args[0].shape[1]
        joints = np.empty((h.shape[0], self.kernel.N_FAMILIES - 1, n_j))
        a = self.args
        n_t = a[4] if n_samples is None else int(n_samples) | 1
        self.kernel.evaluate_batch(a[0], h, a[1], a[2], a[3], n_t, a[5], a[6], a[7], a[8],
                                   a[9], a[10], a[11], a[12], a[13], a[14], a[15], a[16],
                                   self.objective_code, self.time_weight, self.checks,
                                   objective, margins, joints)
        self.evaluator.evaluations += h.shape[0]
        # The optimiser's back-offs, read at every call: the repairs raise them in place.
        backoff = np.array([c.backoff for c in self.evaluator.constraints])
        if per_joint:
            margins = np.concatenate((joints.reshape(h.shape[0], -1), margins[:, -1:]), axis=1)
            return objective, margins + backoff[family_of_column(n_j)]
        return objective, margins + backoff


@functools.lru_cache(maxsize=None)
def family_of_column(n_joints):
    """Family index of every per-joint margin column (CompiledEvaluation, per_joint)."""
    out = np.r_[np.repeat(np.arange(len(CONSTRAINT_FAMILIES) - 1), n_joints),
                len(CONSTRAINT_FAMILIES) - 1]
    out.flags.writeable = False      # shared by every call (cached)
    return out


def collision_row(check):
    """Return the kernel's parameter row of a ``JointSpaceCollision`` (see ``_penetration``)."""
    sector = check.sector
    region = check.region
    return [0.5 * (sector[1] + sector[0]), 0.5 * (sector[1] - sector[0]),
            0.5 * (check.d2_max + check.d2_min), 0.5 * (check.d2_max - check.d2_min),
            region.axis_angle, region.distance, check.rho, check.tool_radius]


class DerivativeProblem:
    """
    Values and forward-difference Jacobians w.r.t. u in one batched evaluation.

    Parameters
    ----------
    problem : LogScaledProblem or callable
        Anything with ``detailed(X) -> (objective, violation, margins)`` over a batch X of
        unit coordinates; a ``LogScaledProblem`` over a ``TrajectoryEvaluator`` that
        :meth:`CompiledEvaluation.supported` accepts uses the compiled kernel.
    lower, upper : ndarray, shape (n,)
        Box of the variables (the optimiser's bounds).

    """

    def __init__(self, problem, lower, upper):
        self.problem = problem
        self.lower, self.upper = np.asarray(lower, float), np.asarray(upper, float)
        self.compiled = None
        evaluator = getattr(getattr(problem, 'problem', None), 'evaluator', None)
        if evaluator is not None and hasattr(problem, 'to_intervals') and \
                CompiledEvaluation.supported(evaluator):
            self.compiled = CompiledEvaluation(evaluator)
        self.evaluations = 0
        #: Family of every constraint column: with the kernel one column per family and joint
        #: (the maximum over joints is a kink SLSQP stalls on when two joints are active).
        self.family = np.arange(len(CONSTRAINT_FAMILIES)) if self.compiled is None else \
            family_of_column(self.compiled.args[0].shape[1])
        self.tightenable = TIGHTENABLE[self.family]
        #: Added to the margins: tightening found by :meth:`fine_margins` (one per column).
        self.offset = 0.0

    def margins(self, x):
        """Objective (n,) and constraint margins (n, n_columns) of a batch x (n, n_var)."""
        x = np.atleast_2d(x)
        self.evaluations += x.shape[0]
        if self.compiled is not None:
            objective, margins = self.compiled(self.problem.to_intervals(x), per_joint=True)
        else:
            objective, _, margins = self.problem.detailed(x)
        return np.asarray(objective, float), np.asarray(margins, float) + self.offset

    def fine_margins(self, x):
        """Margins (n_columns,) of one point on the FINE grid (None without the kernel)."""
        if self.compiled is None:
            return None
        self.evaluations += 1
        n_fine = FINE * (self.compiled.args[4] - 1) + 1
        return self.compiled(self.problem.to_intervals(np.atleast_2d(x)), n_fine,
                             per_joint=True)[1][0]

    def with_jacobian(self, x):
        """
        F (), margins (m,), df/dx (n,), dmargins/dx (m, n) at one point x (n,).

        The step goes inwards at the upper bound so every candidate stays in the box.
        """
        x = np.asarray(x, float)
        n = x.size
        step = np.where(x + STEP <= self.upper, STEP, -STEP)
        batch = np.repeat(x[None], n + 1, axis=0)
        batch[1 + np.arange(n), np.arange(n)] += step
        f, g = self.margins(batch)
        return f[0], g[0], (f[1:] - f[0]) / step, ((g[1:] - g[0]) / step[:, None]).T


def _starts(derivatives, lower, upper, rng, n_ray=24, n_random=128):
    """
    Pick the starting points: the best feasible members of the time-scaling ray and a batch.

    The random batch is drawn in [lower, upper]; best first (at most STARTS, at least one:
    the least violating when none is feasible). Returns the points (k, n) and their
    objectives/violations.
    """
    scales = np.linspace(0.0, 1.0, n_ray)[:, None]
    ray = lower + scales * (upper - lower)
    random = lower + rng.random((n_random, lower.size)) * (upper - lower)
    points = np.concatenate((ray, random))
    f, g = derivatives.margins(points)
    violation = np.clip(g, 0.0, None).sum(axis=1)
    feasible = np.flatnonzero(violation <= 0)
    if feasible.size == 0:
        return points[[int(np.argmin(violation))]]
    order = feasible[np.argsort(f[feasible])]
    return points[order[:STARTS]]


def _slsqp(derivatives, x0, maxiter, ftol=1e-10, abandon_above=None):
    """
    One SLSQP run from x0; returns (x, f, violation, iterations, f0, violation0, converged).

    ``ftol`` is SLSQP's tolerance on the objective scaled by its value at x0 (a relative
    change): :data:`WARM_FTOL` for a warm start, which begins near its optimum.

    Values and Jacobians are cached per point: a line-search point costs one candidate, a
    Jacobian n + 1 in one batch (the base point included). f0, violation0 are the values at
    the start (clipped to the box); ``converged`` is False when the run stopped at
    ``maxiter`` or was abandoned: with ``abandon_above`` (an objective value) the run stops
    when its iterate is still above it after :data:`ABANDON_AFTER` iterations.
    """
    values, jacobians = {}, {}

    def clipped(x):
        return np.clip(x, derivatives.lower, derivatives.upper)

    def value(x):
        budget.check('the trajectory stage')   # one SLSQP run can take seconds (64 waypoints)
        key = x.tobytes()
        if key not in values:
            if len(values) > 64:
                values.clear()
            f, g = derivatives.margins(clipped(x)[None])
            values[key] = (f[0], g[0])
        return values[key]

    def jacobian(x):
        budget.check('the trajectory stage')
        key = x.tobytes()
        if key not in jacobians:
            if len(jacobians) > 64:
                jacobians.clear()
            f, g, df, dg = derivatives.with_jacobian(clipped(x))
            values.setdefault(key, (f, g))
            jacobians[key] = (df, dg)
        return jacobians[key]

    f0, g0 = value(x0)
    scale = abs(f0) if f0 and np.isfinite(f0) else 1.0
    done = [0]

    def abandon(intermediate_result):
        done[0] += 1
        if done[0] >= ABANDON_AFTER and value(intermediate_result.x)[0] > abandon_above:
            raise StopIteration      # SciPy ends the run with status 99

    result = scipy_minimize(
        lambda x: value(x)[0] / scale, x0, jac=lambda x: jacobian(x)[0] / scale,
        method='SLSQP', bounds=list(zip(derivatives.lower, derivatives.upper)),
        constraints=[{'type': 'ineq', 'fun': lambda x: -value(x)[1],
                      'jac': lambda x: -jacobian(x)[1]}],
        options={'maxiter': maxiter, 'ftol': ftol},
        callback=None if abandon_above is None else abandon)
    x = clipped(result.x)
    f, g = value(x)
    v = float(np.clip(g, 0.0, None).sum())
    if v > 0 and value(x0)[1].max() <= 0:
        # SLSQP often ends a hair outside an active constraint (violation ~1e-8, e.g. the
        # Stribeck rule, whose margin is 0 when satisfied): take the feasible point nearest to
        # it on the segment from the feasible start, all candidates in one batch.
        steps = 1.0 - np.concatenate((np.logspace(-9, -1, 17), np.linspace(0.15, 1.0, 18)))
        batch = x0 + steps[:, None] * (x - x0)
        fs, gs = derivatives.margins(batch)
        ok = np.flatnonzero(np.clip(gs, 0.0, None).sum(axis=1) <= 0)
        if ok.size:
            x, f, v = batch[ok[0]], fs[ok[0]], 0.0
    return (x, float(f), v, int(result.nit), float(f0), float(np.clip(g0, 0.0, None).sum()),
            result.status not in (9, 99))    # 9: the iteration limit; 99: abandoned


#: SLSQP iterations a replan's warm start gets (``strict_warm_start``): near its optimum it
#: converges in 3-13 (bench_online's replans); one that needs more is no good start.
WARM_MAXITER = 20


class WarmStartFailed(Exception):
    """A replan's warm start ended infeasible or unconverged: plan again without it."""


def minimize(problem, bounds, rng, settings):
    """
    SLSQP with batched derivatives from a few starts, or from a warm start.

    ``settings`` is an ``optim.GradientSettings``: ``warm_start`` (unit coordinates, shape
    (n,)) replaces the multi-start by one run from that point (replans); ``starts`` and
    ``maxiter`` (None: :data:`STARTS`, :data:`MAXITER`). ``settings.should_stop`` is polled
    between starts.
    """
    lower, upper = (np.asarray(b, float) for b in bounds)
    derivatives = DerivativeProblem(problem, lower, upper)
    maxiter = int(settings.maxiter or MAXITER)
    warm = settings.warm_start
    if warm is not None:
        warm = np.clip(np.asarray(warm, float), lower, upper)
        if settings.strict_warm_start and derivatives.margins(warm[None])[1].max() > 0:
            # The old times violate this problem (a moved obstacle's ranges, a new limit):
            # the old motion is no start, and its path may be none either.
            raise WarmStartFailed('the warm start violates the new problem')
        starts = warm[None]
    else:
        starts = _starts(derivatives, lower, upper, rng)[:int(settings.starts or STARTS)]
    best = None
    iterations = 0
    warm_failed, warm_end = False, None
    # Cold starts run in two stages: STAGE iterations each, then the unconverged ones that
    # are still below the best converged feasible end resume (_resume).
    first_stage = min(STAGE, maxiter) if warm is None else \
        min(WARM_MAXITER, maxiter) if settings.strict_warm_start else maxiter
    unconverged, converged_best = [], None
    for x0 in starts:
        if settings.should_stop is not None and settings.should_stop():
            raise Cancelled()
        x, f, v, nit, f0, v0, converged = _slsqp(
            derivatives, x0, first_stage, WARM_FTOL if warm is not None else 1e-10,
            abandon_above=None if converged_best is None else ABANDON_ABOVE * converged_best)
        iterations += nit
        # SLSQP may end worse than where it started (e.g. an infeasible step at its limit).
        for cand in ((x, f, v), (x0, f0, v0)):
            if best is None or _better(cand[1], cand[2], best[1], best[2]):
                best = cand
        if warm is not None and settings.strict_warm_start and not (converged and v <= 0):
            # A replan's warm start that ends infeasible or does not converge within
            # WARM_MAXITER iterations is no start near an optimum (red-team: stuck at 1.9x the
            # cold objective for 60 iterations); the plan is made again cold.
            ending = 'infeasible' if v > 0 else 'unconverged'
            raise WarmStartFailed(f'the warm start ended {ending} after {nit} SLSQP iterations')
        if not converged and first_stage < maxiter:
            unconverged.append((x, f, v))     # an abandoned end is above the best: dropped
            continue
        confirmed, converged_best = _converged_end(converged_best, f, v)
        if confirmed:
            # Two starts ended feasible at the same optimum: a further start would find it
            # again (T5/T7: one start in three saved, the p95 of issue 15).
            break
        if warm is not None:
            if best[2] <= 0:
                # A replan's warm start sits next to its optimum (the old intervals, the
                # obstacles moved a little): a converged feasible end is the answer; the
                # cold multi-start would double a replan's time for a ratio of ~1.0
                # (issue 15). (A repair takes any feasible end.)
                break
            # Infeasible from the warm start: it may sit in another island of the Stribeck
            # rule than a feasible point, so cold starts as well (one unless
            # ``settings.starts`` says more).
            warm_failed, warm_end = True, x
            warm = None
            starts = _starts(derivatives, lower, upper, rng)[:int(settings.starts or 1)]
            for x0 in starts:
                x, f, v, nit = _slsqp(derivatives, x0, maxiter)[:4]
                iterations += nit
                if _better(f, v, best[1], best[2]):
                    best = (x, f, v)
            break
    else:
        best, more = _resume(derivatives, unconverged, best, converged_best,
                             maxiter - first_stage, settings)
        iterations += more
    if best[2] > 0 or (warm_failed and settings.search_if_warm_fails):
        # No start led to a feasible point (a small island of the Stribeck rule, e.g. a replan
        # from a moving state), or the warm start of a repair did not (the cold starts may
        # only have found a poor island): the thesis' PSO searches globally, seeded with the
        # best point, and SLSQP polishes what it finds.
        from rpc_planning.core.planning.optim import pso
        seeded = pso.SwarmSettings(iterations=settings.iterations, tol_cov=settings.tol_cov,
                                   tol_fp=settings.tol_fp,
                                   initial=np.stack((best[0], warm_end)) if warm_failed
                                   else best[0][None],
                                   should_stop=settings.should_stop,
                                   time_budget_s=settings.time_budget_s)
        found = pso.minimize(lambda x: _penalised(derivatives, x), (lower, upper), rng, seeded)
        iterations += found.iterations
        if found.x is not None and found.violation <= 0 and \
                _better(found.objective, found.violation, best[1], best[2]):
            best = (found.x, found.objective, found.violation)
            x, f, v, nit = _slsqp(derivatives, found.x, maxiter)[:4]
            iterations += nit
            if _better(f, v, best[1], best[2]):
                best = (x, f, v)
    # Torque and collision peaks between the optimiser's samples (the other families are
    # exact): re-check on the fine grid, tighten what the samples missed and resume.
    for _ in range(REFINE):
        if best[2] > 0:
            break
        fine = derivatives.fine_margins(best[0])
        if fine is None:
            break
        coarse = derivatives.margins(best[0][None])[1][0] - derivatives.offset
        short = derivatives.tightenable & (fine > -SLACK) & (fine > coarse)
        if not np.any(short):
            break
        derivatives.offset = np.maximum(derivatives.offset, np.where(
            short, fine - coarse + 2 * SLACK, 0.0))
        x, f, v, nit = _slsqp(derivatives, best[0], maxiter)[:4]
        iterations += nit
        if v > 0:
            x, f, v = _slow_down(derivatives, best[0])
        if v > 0:
            break
        best = (x, f, v)
    return Result(x=best[0], objective=best[1], violation=best[2], iterations=iterations,
                  evaluations=derivatives.evaluations,
                  stop_reason=StopReason.LOCAL_OPTIMUM,
                  detail=f'SLSQP from {len(starts)} start(s)')


def _converged_end(converged_best, f, v):
    """
    Take a converged SLSQP end (objective f, violation v) into the best converged objective.

    Returns (confirmed, best): confirmed when the end is feasible and agrees with the best so
    far within :data:`AGREE`; best is the lowest converged feasible objective (None: none yet).
    """
    if v > 0:
        return False, converged_best
    if converged_best is None:
        return False, f
    return abs(f - converged_best) <= AGREE * abs(converged_best), min(converged_best, f)


def _resume(derivatives, unconverged, best, converged_best, iterations_left, settings):
    """
    Run the second stage of the cold starts: continue the unconverged first-stage ends.

    An end at or above the best converged feasible objective is dropped: SLSQP from there
    zig-zags (T5) or descends to an optimum no better. The others, lowest first, resume for
    ``iterations_left``; an end that confirms the best optimum (:func:`_converged_end`)
    stops the stage. Returns the best (x, f, violation) and the iterations spent.
    """
    spent = 0
    for x, f, v in sorted(unconverged, key=lambda end: (end[2] > 0, end[1])):
        if converged_best is not None and f >= converged_best:
            continue
        if settings.should_stop is not None and settings.should_stop():
            raise Cancelled()
        x, f, v, nit = _slsqp(derivatives, x, iterations_left)[:4]
        spent += nit
        if _better(f, v, best[1], best[2]):
            best = (x, f, v)
        confirmed, converged_best = _converged_end(converged_best, f, v)
        if confirmed:
            break
    return best, spent


def _slow_down(derivatives, x):
    """
    Find the least uniform slow-down h -> s h (1 < s <= 1.1) of x that is feasible.

    In one batch (velocity, acceleration, jerk fall as 1/s, 1/s^2, 1/s^3); returns
    (x, f, violation).
    """
    ratio = getattr(derivatives.problem, 'ratio', None)
    if ratio is None:
        return x, np.inf, np.inf
    scales = np.geomspace(1.0 + 1e-4, 1.1, 24)
    batch = np.clip(x[None] + np.log(scales)[:, None] / ratio[None], derivatives.lower,
                    derivatives.upper)
    f, g = derivatives.margins(batch)
    ok = np.flatnonzero(np.clip(g, 0.0, None).sum(axis=1) <= 0)
    if not ok.size:
        return x, np.inf, np.inf
    return batch[ok[0]], float(f[ok[0]]), 0.0


def _penalised(derivatives, x):
    """(objective, violation) of a population, the metaheuristics' contract."""
    f, g = derivatives.margins(x)
    return f, np.clip(g, 0.0, None).sum(axis=1)


def _better(f, v, f_best, v_best):
    if (v <= 0) != (v_best <= 0):
        return v <= 0
    return f < f_best if v <= 0 else v < v_best
