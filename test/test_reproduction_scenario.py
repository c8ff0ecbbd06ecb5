"""The round trip of Table 6.19 through the public command (rpc-plan), and options.intervals."""
import json
import os
import sys

import numpy as np
import pytest

from rpc_planning.cli import plan as rpc_plan
from rpc_planning.core.errors import Status
from rpc_planning.core.io import scenarios as rpc_io
from rpc_planning.core.planning.pipeline import plan

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, 'tools'))

import thesis_analysis as ta  # noqa: E402
from thesis_data import TABLE_6_19  # noqa: E402

SCENARIO = 't5_roundtrip_table_6_19'


def test_rpc_plan_reproduces_the_table_6_19_peaks_within_1_percent(tmp_path):
    out = tmp_path / 'report.json'
    assert rpc_plan.main([SCENARIO, '--out', str(out)]) == 0
    report = json.loads(out.read_text(encoding='utf-8'))
    assert report['status'] == 'OK'                      # Eq. 5.55 included: no violated limit
    assert report['algorithm']['name'] == 'fixed_intervals'
    fma = TABLE_6_19['fma']
    assert report['trajectory']['motion_time_s'] == pytest.approx(fma['time'], abs=1e-3)
    for kind in ('velocity', 'acceleration', 'jerk'):
        ratio = np.array(report['peaks'][kind]) / np.array(fma[kind])
        assert np.all(np.abs(ratio - 1.0) < 0.01), (kind, ratio)
    # The objective is the Table 6.19 reconstruction, evaluated on the published trajectory.
    assert report['objective']['name'] == 'force_thesis_code'


def test_the_scenario_intervals_are_the_fit_to_table_6_19():
    request = rpc_io.load_scenario(rpc_io.scenario_path(SCENARIO))
    way = np.asarray(request['waypoints']['joint'], float)
    assert np.allclose(way, ta.roundtrip(ta.load_scenario('t5')['waypoints']['joint']),
                       atol=1e-4)
    from rpc_planning.core.model.robot import RpcRobot
    fma = TABLE_6_19['fma']
    h, err = ta.fit_intervals(way, ta.thesis_matrix(fma), 12, fma['time'],
                              v_min=RpcRobot.from_config().limits.velocity_min)
    assert np.allclose(request['options']['intervals'], h, rtol=1e-4, atol=1e-5)
    assert np.abs(err).max() < 0.01


def test_fixed_intervals_are_checked_and_explained():
    request = rpc_io.load_scenario(rpc_io.scenario_path(SCENARIO))
    short = dict(request, options=dict(request['options'], intervals=[1.0] * 5))
    result = plan(short)
    assert result.status is Status.INVALID_INPUT
    assert 'options.intervals needs 12 positive numbers' in result.message
    with pytest.raises(Exception, match='intervals'):
        rpc_io.validate(dict(request, options=dict(request['options'], intervals=[-1.0] * 12)),
                        'plan_request.schema.json')
    # Much faster than the published timing: the dense re-check reports what is violated.
    fast = dict(request, options=dict(request['options'],
                                      intervals=[0.05] * 12))
    result = plan(fast)
    assert result.status is Status.INFEASIBLE
    assert result.peaks['velocity'][0] > 5 * TABLE_6_19['fma']['velocity'][0]


def _hermite_reference(spline, t):
    """SciPy's piecewise Hermite polynomials through T7M's knot data, at times t (q, v, a, j)."""
    from scipy.interpolate import BPoly
    times = spline.times[0]
    derivs = spline.knot_derivatives[0]                 # (n_wp, 3, n_j): v, a, j per knot
    out = np.empty((4, t.size, derivs.shape[-1]))
    for j in range(derivs.shape[-1]):
        values = [[q, *d[:, j]] for q, d in zip(spline.evaluate(times[None], 0)[0, 0, :, j],
                                                 derivs)]
        curve = BPoly.from_derivatives(times, values, orders=7)
        out[:, :, j] = [curve(t, nu=m) for m in range(4)]
    return out


def test_t7m_is_a_trajectory_type_of_the_planner(tmp_path):
    from rpc_planning.core.planning.t7m import t7m_spline
    out = tmp_path / 'report.json'
    assert rpc_plan.main(['t7m_roundtrip', '--out', str(out)]) == 0
    report = json.loads(out.read_text(encoding='utf-8'))
    assert report['status'] == 'OK' and report['trajectory']['degree'] == 7
    traj = report['trajectory']
    times, way = np.array(traj['waypoint_times']), np.array(traj['waypoints'])
    assert times[-1] == pytest.approx(TABLE_6_19['fma']['time'], abs=1e-3)   # T5's knot times
    t = np.array(traj['t'])
    reference = _hermite_reference(t7m_spline(way, times), t)
    for m, key in enumerate(('positions', 'velocities', 'accelerations', 'jerks')):
        assert np.allclose(np.array(traj[key])[:-1], reference[m][:-1], atol=1e-7), key
    # Not the B-spline: T5 at the same knots differs by far more than that.
    t5 = ta.dense_states(way, np.diff(times))
    assert np.abs(np.interp(t, t5[0], t5[2][:, 1]) - reference[1][:, 1]).max() > 1e-3


def test_the_optimiser_times_a_t7m_trajectory():
    from rpc_planning.core.planning.gradients import CompiledEvaluation
    from rpc_planning.core.planning.t7m import T7MEvaluator, t7m_spline
    request = rpc_io.load_scenario(rpc_io.scenario_path('t5'))
    options = dict(request.get('options', {}), trajectory_type='t7m', algorithm='slsqp',
                   objective='force')
    result = plan(dict(request, options=options))
    assert result.status is Status.OK and result.trajectory['degree'] == 7
    times = np.array(result.trajectory['waypoint_times'])
    way = np.array(result.trajectory['waypoints'])
    t = np.array(result.trajectory['t'])
    reference = _hermite_reference(t7m_spline(way, times), t)
    assert np.allclose(np.array(result.trajectory['velocities'])[:-1], reference[1][:-1],
                       atol=1e-7)
    for kind in ('velocity', 'acceleration', 'jerk'):
        assert np.all(np.array(result.peaks[kind]) <= np.array(result.limits[kind]) * 1.0001)
    from rpc_planning.core.model.robot import RpcRobot
    evaluator = T7MEvaluator(RpcRobot.from_config(), way)
    assert not CompiledEvaluation.supported(evaluator)   # the B-spline kernel does not apply


def _interval_mean_reference(robot, way, h, n=2001):
    """(1/n_int) sum_i mean over interval i of sum_j F_j^2: SciPy Simpson on each interval."""
    from scipy.integrate import simpson

    from rpc_planning.core.planning.thesis_code import thesis_code_torques
    from rpc_planning.core.planning.trajectory import interpolate
    spline = interpolate(way, np.asarray(h)[None], 5)
    times = np.r_[0.0, np.cumsum(h)]
    means = []
    for a, b in zip(times[:-1], times[1:]):
        t = np.linspace(a, b, n)
        q, qd, qdd = spline.evaluate(t[None], 2)[:, 0]
        force = robot.actuator_forces(thesis_code_torques(robot, q, qd, qdd))
        means.append(simpson(np.sum(force ** 2, -1), x=t) / (b - a))
    return float(np.mean(means))


@pytest.mark.parametrize('row', ['fma', 'pso', 'ga'])
def test_force_thesis_code_intervals_reproduces_the_table_6_19_objective(row, tmp_path):
    # Each row at its own intervals: the fit to its 15 kinematic peaks at its published motion
    # time with Eq. 5.55 satisfied (no violated limit). The interval-averaged variant is within
    # 1 % of the printed objective in all three rows (measured +0.65, +0.93, +0.92 %); the
    # time average (force_thesis_code) is +6.2, +7.9, +7.1 % on the same intervals.
    from rpc_planning.core.model.robot import RpcRobot
    robot = RpcRobot.from_config()
    request = rpc_io.load_scenario(rpc_io.scenario_path(SCENARIO))
    way = np.asarray(request['waypoints']['joint'], float)
    data = TABLE_6_19[row]
    if row == 'fma':
        h = np.asarray(request['options']['intervals'], float)
    else:
        h, err = ta.fit_intervals(way, ta.thesis_matrix(data), 12, data['time'],
                                  v_min=robot.limits.velocity_min)
        assert np.abs(err).max() < 0.01
    options = dict(request['options'], intervals=h.tolist(),
                   objective='force_thesis_code_intervals')
    result = plan(dict(request, options=options), robot)
    assert result.status is Status.OK                    # Eq. 5.55 and every limit hold
    value = result.objective['value']
    assert value == pytest.approx(_interval_mean_reference(robot, way, h), rel=1e-6)
    assert value == pytest.approx(data['objective'], rel=0.015)
    time_average = plan(dict(request, options=dict(options, objective='force_thesis_code')),
                        robot).objective['value']
    assert time_average > 1.05 * data['objective']       # the reading it replaces: > 5 % off
