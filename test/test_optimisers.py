"""Metaheuristics, SLSQP and the T5 plan: quality, determinism, reports and the CLI."""
import copy
import json
import subprocess
import sys

import numpy as np
import pytest

from rpc_planning.core.io import scenarios as rpc_io
from rpc_planning.core.planning import budget, optim
from rpc_planning.core.planning.options import PlanOptions
from rpc_planning.core.planning.pipeline import plan
from rpc_planning.testing import SteppingClock, load_scenario


@pytest.fixture(scope='module')
def t5_request():
    return load_scenario('t5')


def sphere_problem(x):
    """Shifted sphere with a linear constraint sum(x) >= 1 (optimum 0.25 at x = 0.5, 0.5)."""
    f = np.sum((x - 0.5) ** 2, axis=1) + 0.25
    return f, np.clip(1.0 - x.sum(axis=1), 0, None)


@pytest.mark.parametrize('name', ['fma', 'pso', 'ga'])
def test_metaheuristics_solve_a_known_problem(name):
    bounds = (np.zeros(2), np.ones(2))
    result = optim.minimize(name, sphere_problem, bounds, seed=3)
    assert result.feasible
    assert result.objective == pytest.approx(0.25, abs=2e-3)


@pytest.mark.parametrize('name', optim.ALGORITHMS)
def test_same_seed_same_report(t5_request, name):
    request = copy.deepcopy(t5_request)
    request['options'].update(algorithm=name, seed=7, iterations=40)
    first, second = plan(request).report(), plan(copy.deepcopy(request)).report()
    for report in (first, second):
        report.pop('timing')
    assert json.dumps(first, sort_keys=True) == json.dumps(second, sort_keys=True)


@pytest.mark.parametrize('degree', [5, 7])
def test_t5_t7_algorithms_agree_with_slsqp(t5_request, degree):
    results = {}
    for name in ('fma', 'pso', 'ga', 'slsqp'):
        request = copy.deepcopy(t5_request)
        request['options'].update(algorithm=name, degree=degree, seed=0)
        result = plan(request)
        assert result.ok, result.message
        assert all(v == 0.0 for v in result.violations.values())
        results[name] = result.objective['value']
    best = results['slsqp']
    for name in ('fma', 'pso', 'ga'):
        assert results[name] <= 1.01 * best, (name, results)


def test_report_matches_schema_and_limits(t5_request):
    result = plan(copy.deepcopy(t5_request))
    report = result.report()
    rpc_io.validate(report, 'plan_report.schema.json')
    traj = report['trajectory']
    np.testing.assert_allclose(traj['positions'][0], traj['waypoints'][0], atol=1e-9)
    np.testing.assert_allclose(traj['positions'][-1], traj['waypoints'][-1], atol=1e-9)
    for key in ('velocity', 'acceleration', 'jerk', 'torque'):
        assert np.all(np.asarray(report['peaks'][key]) <= np.asarray(report['limits'][key]))
    assert report['error_code'] == 1


def test_cancel_and_time_budget(t5_request, monkeypatch):
    request = copy.deepcopy(t5_request)
    result = plan(request, should_stop=lambda: True)
    assert result.status.name == 'CANCELED' and result.status.error_code == -7
    # Time injected: every clock reading is 1 ms, so the FMA stops after the same iterations
    # on a quiet and on a loaded machine (a wall-clock 0.05 s ran out before the first
    # feasible point under load).
    monkeypatch.setattr(budget, 'clock', SteppingClock(1e-3))
    request['options'].update(time_budget_s=0.05, algorithm='fma')
    result = plan(request)
    assert result.ok    # the best feasible plan so far is returned
    assert result.algorithm['stop_reason'] == 'time budget'
    assert 0 < result.algorithm['iterations'] < PlanOptions().iterations   # stopped early


def test_rpc_plan_cli(tmp_path):
    out = tmp_path / 'report.json'
    plot = tmp_path / 'plot.png'
    proc = subprocess.run([sys.executable, '-m', 'rpc_planning.cli.plan', 't5', '--algorithm',
                           'hybrid', '--degree', '7', '--seed', '2', '--out', str(out),
                           '--plot', str(plot)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())
    rpc_io.validate(report, 'plan_report.schema.json')
    assert report['trajectory']['degree'] == 7 and report['algorithm']['name'] == 'hybrid'
    assert plot.stat().st_size > 20000
    bad = subprocess.run([sys.executable, '-m', 'rpc_planning.cli.plan', 'no_such_scenario'],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and 'no scenario file' in bad.stderr


class SphereProblem:
    """sphere_problem with the signed margins SLSQP reads (sum(x) >= 1 as 1 - sum(x) <= 0)."""

    def __call__(self, x):
        return sphere_problem(x)

    def detailed(self, x):
        f, v = sphere_problem(x)
        return f, v, (1.0 - x.sum(axis=1))[:, None]


@pytest.mark.parametrize('name', ['fma', 'pso', 'ga', 'slsqp', 'hybrid'])
def test_initial_member_is_kept_and_stop_reason_is_an_enum(name):
    # The optimum itself as the initial member: elitism keeps it, so the best is exact.
    bounds = (np.zeros(2), np.ones(2))
    settings = optim.settings_for(name, iterations=20, initial=np.array([[0.5, 0.5]]))
    result = optim.get(name)(SphereProblem(), bounds, np.random.default_rng(0), settings)
    assert result.feasible and result.objective == pytest.approx(0.25, abs=1e-9)
    assert isinstance(result.stop_reason, optim.StopReason)
    if name in ('slsqp', 'hybrid'):
        assert result.stop_reason in (optim.StopReason.LOCAL_OPTIMUM,
                                      optim.StopReason.CONVERGED), result.detail


def test_algorithm_settings_are_typed_and_used():
    bounds = (np.zeros(2), np.ones(2))
    runs = [optim.minimize('fma', sphere_problem, bounds, seed=1,
                           settings=optim.FireflySettings(iterations=5, alpha=alpha))
            for alpha in (0.02, 0.3)]
    assert runs[0].evaluations == runs[1].evaluations == 40 * 6
    assert not np.array_equal(runs[0].x, runs[1].x)      # alpha reaches the algorithm
    # A plain Settings gets the algorithm's thesis defaults; another algorithm's is an error.
    assert optim.SwarmSettings.coerce(optim.Settings(iterations=7)).omega == 0.7
    assert optim.settings_for('ga').population == 30
    assert optim.settings_for('fma').population == 40
    with pytest.raises(TypeError):
        optim.get('pso')(sphere_problem, bounds, np.random.default_rng(0),
                         optim.GeneticSettings())


def test_failure_reasons_are_values(t5_request, robot):
    from rpc_planning.core.planning.result import Failure
    request = copy.deepcopy(t5_request)
    start = np.asarray(request['waypoints']['joint'][0])
    request['obstacles'] = [{'type': 'sphere', 'radius': 0.02,
                             'position': robot.tool_position(start).tolist()}]
    result = plan(request)
    assert result.status.name == 'START_IN_COLLISION'
    assert result.failure is Failure.START_IN_COLLISION
    result = plan(copy.deepcopy(t5_request), should_stop=lambda: True)
    assert result.failure is Failure.CANCELED
    assert plan(copy.deepcopy(t5_request)).failure is None
