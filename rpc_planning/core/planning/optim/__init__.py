"""
Optimisers behind one interface: ``minimize(problem, bounds, rng, settings) -> Result``.

``get(name)`` is the factory: 'fma', 'pso', 'ga' (the thesis' metaheuristics), 'slsqp' (SciPy,
from a feasible start), 'hybrid' (a metaheuristic, then SLSQP from its best point) and
'gradient' (the online default: SLSQP with batched derivatives from a few starts or a warm
start, ``core/planning/gradients.py``).
``settings_for(name, ...)`` builds the algorithm's own settings dataclass.
"""
import dataclasses
from typing import Dict, Optional, Type

import numpy as np

from rpc_planning.core.errors import InvalidInputError
from rpc_planning.core.planning.optim import fma, ga, pso, slsqp
from rpc_planning.core.planning.optim.base import Cancelled, Result, Settings, StopReason, \
    TOL_COV, TOL_FP
from rpc_planning.core.planning.optim.fma import FireflySettings
from rpc_planning.core.planning.optim.ga import GeneticSettings
from rpc_planning.core.planning.optim.pso import SwarmSettings
from rpc_planning.core.planning.optim.slsqp import SlsqpSettings

ALGORITHMS = ('fma', 'pso', 'ga', 'slsqp', 'hybrid', 'gradient')
METAHEURISTICS: Dict[str, Type[Settings]] = {'fma': FireflySettings, 'pso': SwarmSettings,
                                             'ga': GeneticSettings}


@dataclasses.dataclass
class HybridSettings(SlsqpSettings):
    """A short metaheuristic run, then SLSQP (``maxiter``, ``ftol``) from its best point."""

    population: int = SwarmSettings.population
    first: str = 'pso'             # the metaheuristic of the first stage
    first_iterations: int = 60
    first_tol_cov: float = 1e-2    # looser than tol.cov: SLSQP finishes the job


@dataclasses.dataclass
class GradientSettings(Settings):
    """
    SLSQP with batched derivatives (``core/planning/gradients.py``).

    ``warm_start`` (n_var,), unit coordinates, replaces the multi-start by one run from that
    point (replans); ``starts`` is the number of cold starts (with a warm start: those after
    it, default 1), ``maxiter`` SLSQP's limit per start; ``search_if_warm_fails`` runs the
    seeded PSO also when the warm start ends infeasible (the repairs' re-optimisation);
    ``strict_warm_start`` (a replan's): the warm start must satisfy this problem and its run
    end feasible and converged within ``gradients.WARM_MAXITER`` iterations, or
    ``gradients.WarmStartFailed`` is raised and the pipeline plans again cold (a repair starts
    infeasible on purpose and keeps any feasible end).
    """

    warm_start: Optional[np.ndarray] = None
    starts: Optional[int] = None     # None: gradients.STARTS (3)
    maxiter: Optional[int] = None    # None: gradients.MAXITER (60)
    search_if_warm_fails: bool = False
    strict_warm_start: bool = False


SETTINGS: Dict[str, Type[Settings]] = {**METAHEURISTICS, 'slsqp': SlsqpSettings,
                                       'hybrid': HybridSettings, 'gradient': GradientSettings}
DEFAULT_POPULATION = {name: cls.population for name, cls in METAHEURISTICS.items()}


def hybrid(problem, bounds, rng, settings):
    """Run a short metaheuristic (PSO, 60 iterations unless told), then SLSQP from its best."""
    settings = HybridSettings.coerce(settings)
    common = {f.name: getattr(settings, f.name) for f in dataclasses.fields(Settings)}
    common.update(population=settings.population or DEFAULT_POPULATION[settings.first],
                  iterations=settings.first_iterations, tol_cov=settings.first_tol_cov)
    result = get(settings.first)(problem, bounds, rng, METAHEURISTICS[settings.first](**common))
    refined = slsqp.minimize(problem, bounds, rng, settings, x0=result.x)
    refined.evaluations += result.evaluations
    refined.iterations += result.iterations
    if not refined.feasible or (result.feasible and result.objective < refined.objective):
        result.evaluations = refined.evaluations
        return result
    return refined


def gradient(problem, bounds, rng, settings):
    """SLSQP with batched derivatives (core/planning/gradients.py)."""
    from rpc_planning.core.planning import gradients   # imports optim.base: no cycle at load
    return gradients.minimize(problem, bounds, rng, GradientSettings.coerce(settings))


def get(name):
    """Return the ``minimize`` function of algorithm ``name`` (one of :data:`ALGORITHMS`)."""
    table = {'fma': fma.minimize, 'pso': pso.minimize, 'ga': ga.minimize,
             'slsqp': slsqp.minimize, 'hybrid': hybrid, 'gradient': gradient}
    if name not in table:
        raise InvalidInputError(f'unknown algorithm {name!r}; use one of {ALGORITHMS}')
    return table[name]


def settings_for(name, population=None, **fields):
    """
    Build the settings dataclass of algorithm ``name``.

    ``population=None`` keeps the algorithm's thesis default.

    ``fields`` are common :class:`Settings` fields or the algorithm's own.
    """
    if name not in SETTINGS:
        raise InvalidInputError(f'unknown algorithm {name!r}; use one of {ALGORITHMS}')
    if population is not None:
        fields['population'] = int(population)
    return SETTINGS[name](**fields)


def minimize(name, problem, bounds, seed=0, settings=None):
    """Run optimiser ``name`` with a generator seeded by ``seed``."""
    settings = settings or settings_for(name)
    return get(name)(problem, bounds, np.random.default_rng(seed), settings)


__all__ = ['ALGORITHMS', 'Cancelled', 'FireflySettings', 'GeneticSettings', 'GradientSettings',
           'HybridSettings',
           'Result', 'Settings', 'SlsqpSettings', 'StopReason', 'SwarmSettings', 'TOL_COV',
           'TOL_FP', 'get', 'minimize', 'settings_for']
