"""
Issue #17: every objective holds every limit, checked independently at <= 1 ms.

The default algorithm plans each thesis scene (Table 6.1) and T5/T7 with each objective; the
published trajectory is re-checked by ``dense_check`` (SciPy's BSpline on the spline, SciPy's
BPoly for what the controller interpolates between the published points, FCL clearance), not
by the optimiser's or the final check's code. ``make test`` runs a reduced set, ``make
test-all`` all 44 plans; ``bench/bench_trajectory_stage.py`` runs them with the random scenes.
Also: the one publication grid and coarse sample periods.
"""
import numpy as np
import pytest
import yaml

from rpc_planning.core.io import scenarios as rpc_io
from rpc_planning.core.model.robot import RpcRobot
from rpc_planning.core.planning import replan
from rpc_planning.core.planning.dense_check import dense_check
from rpc_planning.core.planning.obstacles import CollisionModel, obstacle_from_dict
from rpc_planning.core.planning.pipeline import plan
from rpc_planning.core.planning.verify import published_points, published_times, sample_times

OBJECTIVES = ('force', 'force_inertial', 'time', 'time_jerk')
SCENES = [f'case{c}_{o}' for c in (1, 2, 3) for o in ('cylinder', 'sphere', 'cube')] + \
    ['t5', 't7']
REDUCED = ('case1_cube', 'case2_sphere', 't5')


@pytest.fixture(scope='module')
def robot():
    return RpcRobot.from_config()


def scenario(name, **options):
    with open(rpc_io.scenario_path(name), encoding='utf-8') as stream:
        request = yaml.safe_load(stream)
    request['options'].pop('algorithm', None)      # the default algorithm
    request['options'].update(options)
    return request


def obstacles_of(request):
    return [obstacle_from_dict(o, i) for i, o in enumerate(request.get('obstacles', []))]


def check_objective(robot, name, objective):
    request = scenario(name, objective=objective)
    result = plan(request, robot)
    assert result.ok, (name, objective, result.message)
    assert result.algorithm['name'] == 'gradient'
    check = dense_check(robot, result.spline, result.trajectory, obstacles_of(request),
                        period=1e-3)
    assert not check['violated'], (name, objective, check['worst'])
    # The check really is dense: at most 1 ms between samples on the spline.
    assert check['n_samples'] >= result.trajectory['motion_time_s'] / 1e-3
    if request.get('obstacles'):
        assert check['clearance'] > 0.0
    return result, check


@pytest.mark.parametrize('objective', OBJECTIVES)
@pytest.mark.parametrize('name', REDUCED)
def test_every_objective_holds_every_limit(robot, name, objective):
    result, check = check_objective(robot, name, objective)
    if objective == 'time':
        # The minimum-time plan presses on a limit (torque or jerk) within 2 %.
        assert max(check['peaks'].values()) > 98.0, check['peaks']


@pytest.mark.slow
@pytest.mark.parametrize('objective', OBJECTIVES)
@pytest.mark.parametrize('name', SCENES)
def test_every_objective_holds_every_limit_on_every_scene(robot, name, objective):
    check_objective(robot, name, objective)


@pytest.mark.parametrize('period', [0.0204, 0.1, 0.0097, 1.0, 0.01])
@pytest.mark.parametrize('duration', [1.5623, 0.9, 13.0])
def test_one_grid_strictly_increasing_to_the_end(duration, period):
    """sample_times: strictly increasing, spacing <= period, the last point is the end."""
    t = sample_times(duration, period)
    assert t[0] == 0.0 and np.all(np.diff(t) > 0)
    assert np.diff(t).max() <= period + 1e-9
    assert t[-1] == pytest.approx(duration, abs=5e-10)
    # What is still ahead at any instant: that instant, then the same points.
    for t_from in (0.0, 0.3 * duration, t[len(t) // 2], duration):
        ahead = published_times(duration, period, t_from)
        assert ahead[0] == pytest.approx(t_from, abs=5e-10) and np.all(np.diff(ahead) > 0)
        np.testing.assert_array_equal(ahead[1:], t[t > ahead[0]])


def test_replanner_checks_the_published_points(robot):
    """replan.first_contact checks exactly the published points ahead (the one grid)."""
    request = scenario('case1_cube', sample_period=0.0204)
    result = plan(request, robot)
    assert result.ok
    spline = result.spline
    points = published_points(robot, spline, 0.0204)
    np.testing.assert_array_equal(points.t, np.asarray(result.trajectory['t']))
    collision = CollisionModel(robot, obstacles_of(request))
    profile_t, gaps = replan.clearance_profile(spline, collision, 0.0, 0.0204, 0.05)
    np.testing.assert_array_equal(profile_t, points.t)
    t_from = float(points.t[7]) + 1e-3
    profile_t, _ = replan.clearance_profile(spline, collision, t_from, 0.0204, 0.05)
    np.testing.assert_array_equal(profile_t[1:], points.t[points.t > t_from])
    # The clearance of the published points (exact below clearance + 2 cm).
    exact = collision.clearance(points.positions)
    near = exact < 0.05
    np.testing.assert_allclose(gaps[near], exact[near], atol=1e-9)


@pytest.mark.parametrize('name', ['case1_cube', 'case1_sphere', 'case2_sphere'])
def test_coarse_sample_period_never_ok_with_penetration_between_points(robot, name):
    """
    Check a plan published every 1 s.

    The final check runs on the published points and on the controller's quintics between
    them: it is either OK and clean by the independent 1 ms check, or refused with a
    sample_period that works.
    """
    request = scenario(name, sample_period=1.0)
    result = plan(request, robot)
    if result.ok:
        t = np.asarray(result.trajectory['t'])
        assert np.diff(t).max() <= 1.0 and t[-1] == pytest.approx(
            result.trajectory['motion_time_s'], abs=5e-10)
        check = dense_check(robot, result.spline, result.trajectory, obstacles_of(request))
        assert not check['violated'], check['worst']
        assert check['clearance'] > 0.0
    else:
        assert 'sample_period <=' in result.message, result.message
