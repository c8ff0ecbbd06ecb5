"""
Common contract of the optimisers: ``minimize(problem, bounds, rng, settings) -> Result``.

``problem(X)`` takes a population X of shape (n_pop, n_var) and returns
``(objective, violation)``, both (n_pop,), violation >= 0 (0 = feasible). Every algorithm ranks
candidates by the same penalised fitness (thesis: penalty factor FP), so that any feasible
candidate beats any infeasible one and infeasible ones are ranked by how much they violate.
"""
import dataclasses
import enum
from typing import Callable, Optional

import numpy as np

from rpc_planning.core.planning import budget

# Thesis stopping tolerances (Tables 6.20-6.22).
TOL_COV = 1e-3
TOL_FP = 1e-1


class Cancelled(Exception):
    """Raised inside an optimiser when its ``should_stop`` callback says so."""


class StopReason(enum.Enum):
    """Why an optimiser stopped; the value is the report's ``algorithm.stop_reason`` text."""

    CONVERGED = 'converged (tol.cov, tol.FP)'   # thesis stopping rule, Tables 6.20-6.22
    TIME_BUDGET = 'time budget'
    ITERATION_LIMIT = 'iteration limit'
    LOCAL_OPTIMUM = 'local optimum (SLSQP)'     # SciPy SLSQP exit mode 0
    SOLVER_STOPPED = 'solver stopped (SLSQP)'   # any other SLSQP exit mode; see Result.detail


@dataclasses.dataclass
class Result:
    """Outcome of one optimisation run."""

    x: np.ndarray
    objective: float
    violation: float
    iterations: int
    evaluations: int
    stop_reason: StopReason
    history: list = dataclasses.field(default_factory=list)
    detail: str = ''    # the solver's own message (SciPy), for logs

    @property
    def feasible(self) -> bool:
        """True when the best point violates no constraint."""
        return self.violation <= 0.0


@dataclasses.dataclass
class Settings:
    """
    Settings every algorithm shares; each algorithm subclasses it with its own parameters.

    ``initial`` (n_init, n_var) seeds the first ``n_init`` members of a population (SLSQP
    starts from its first row). ``should_stop`` is polled once per iteration (cancellation);
    ``progress`` is called as progress(iteration, best_objective, best_violation).
    """

    population: int = 40
    iterations: int = 300
    tol_cov: float = TOL_COV
    tol_fp: float = TOL_FP
    initial: Optional[np.ndarray] = None
    should_stop: Optional[Callable[[], bool]] = None
    progress: Optional[Callable[[int, float, float], None]] = None
    time_budget_s: Optional[float] = None

    @classmethod
    def coerce(cls, settings):
        """
        Return ``settings`` as a ``cls``: common fields copied, the others at their defaults.

        Raises
        ------
        TypeError
            When ``settings`` belongs to another algorithm (a programming error).

        """
        if settings is None:
            return cls()
        if isinstance(settings, cls):
            return settings
        if type(settings) is not Settings:
            raise TypeError(f'{type(settings).__name__} given to an algorithm that takes '
                            f'{cls.__name__}')
        common = {f.name: getattr(settings, f.name) for f in dataclasses.fields(Settings)}
        return cls(**common)

    def seed_population(self, x):
        """Overwrite the first members of population ``x`` (n_pop, n_var) with ``initial``."""
        if self.initial is not None:
            initial = np.atleast_2d(self.initial)
            x[:len(initial)] = initial
        return x


class Tracker:
    """Keeps the best candidate, the stopping rules and the evaluation count."""

    def __init__(self, problem, bounds, settings):
        self.problem = problem
        self.lower, self.upper = np.asarray(bounds[0], float), np.asarray(bounds[1], float)
        self.settings = settings
        self.evaluations = 0
        self.best_x = None
        self.best_f = np.inf
        self.best_v = np.inf
        self.scale = None
        self.started = budget.clock()   # the planning budget's clock (tests inject one)
        self.history = []

    def fitness(self, objective, violation):
        """Penalised fitness: f for feasible, a large offset plus the violation otherwise."""
        if self.scale is None:
            finite = objective[np.isfinite(objective)]
            self.scale = max(float(np.median(np.abs(finite))) if finite.size else 1.0, 1e-12)
        penalty = 1e6 * self.scale * (1.0 + violation)
        return np.where(violation > 0.0, penalty, objective)

    def evaluate(self, x):
        x = np.clip(x, self.lower, self.upper)
        objective, violation = self.problem(x)
        objective = np.where(np.isfinite(objective), objective, np.inf)
        self.evaluations += x.shape[0]
        fit = self.fitness(objective, violation)
        i = int(np.argmin(fit))
        if self._better(objective[i], violation[i]):
            self.best_x, self.best_f, self.best_v = x[i].copy(), float(objective[i]), \
                float(violation[i])
        return x, objective, violation, fit

    def _better(self, f, v):
        if (v <= 0) != (self.best_v <= 0):
            return v <= 0
        return f < self.best_f if v <= 0 else v < self.best_v

    def converged(self, objective, violation):
        """
        Tell whether the population meets the thesis' stopping rule.

        The coefficient of variation of the population's objective is <= tol.cov and
        the penalty of the best <= tol.FP; we also require the best to be feasible. Members at
        the constraint boundary may be infeasible: a swarm converged onto an active
        constraint straddles it.
        """
        if not (self.best_v <= 0.0) or not np.all(np.isfinite(objective)):
            return False
        mean = np.mean(objective)
        cov = np.std(objective) / abs(mean) if mean != 0 else np.inf
        return cov <= self.settings.tol_cov and self.best_v <= self.settings.tol_fp

    def should_stop(self):
        s = self.settings
        if s.should_stop is not None and s.should_stop():
            raise Cancelled()
        if s.time_budget_s is not None and budget.clock() - self.started > s.time_budget_s:
            return True
        return False

    def report(self, iteration):
        self.history.append((iteration, self.best_f, self.best_v))
        if self.settings.progress is not None:
            self.settings.progress(iteration, self.best_f, self.best_v)

    def result(self, iterations, reason):
        return Result(x=self.best_x, objective=self.best_f, violation=self.best_v,
                      iterations=iterations, evaluations=self.evaluations, stop_reason=reason,
                      history=self.history)


def run_loop(tracker, init, step):
    """
    Drive an algorithm: ``state = init()``, then ``state = step(state)`` per iteration.

    Each state is a tuple whose entries 1 and 2 are the population's objective and violation.
    """
    state = init()
    settings = tracker.settings
    for iteration in range(1, settings.iterations + 1):
        if tracker.converged(state[1], state[2]):
            return tracker.result(iteration - 1, StopReason.CONVERGED)
        if tracker.should_stop():
            return tracker.result(iteration - 1, StopReason.TIME_BUDGET)
        state = step(state, iteration)
        tracker.report(iteration)
    return tracker.result(settings.iterations, StopReason.ITERATION_LIMIT)


def uniform_population(rng, lower, upper, n):
    return lower + rng.random((n, lower.size)) * (upper - lower)
