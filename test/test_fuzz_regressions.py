"""
Issue 14's red-team cases about what is published, each a regression test.

ROS messages, no executor.

What a controller executes is checked with the fuzz harness's independent oracle
(bench/fuzz_oracle.py): times, joint, velocity and acceleration limits and FCL penetration at
the points and on the quintic joint_trajectory_controller interpolates between them.
"""
import json
import os
import sys

import numpy as np
import pytest

from rpc_planning.core.errors import InvalidInputError, Status
from rpc_planning.core.io import scenarios as rpc_io
from rpc_planning.core.planning.obstacles import obstacle_from_dict
from rpc_planning.core.planning.pipeline import plan
from rpc_planning.ros.conversions import duration_to_seconds, trajectory_message
from rpc_planning.testing import load_scenario

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'bench'))
from fuzz_oracle import check_published  # noqa: E402

FIRST = {'start': 'first_waypoint'}


def planned(name, robot, **options):
    request = load_scenario(name)
    request['options'] = dict(FIRST, **options)
    return request, plan(request, robot)


def published(robot, request, result):
    return trajectory_message(robot, result.spline, request['options']['sample_period'])


@pytest.mark.parametrize('sample_period', [0.0204, 0.1, 0.0097])
def test_times_strictly_increase_to_the_end_whatever_sample_period(robot, sample_period):
    """A period that does not divide the motion time sent time_from_start back to 0."""
    request, result = planned('case1_cube', robot, sample_period=sample_period)
    assert result.ok, result.message
    msg = published(robot, request, result)
    t = np.array([duration_to_seconds(p.time_from_start) for p in msg.points])
    assert t[0] == 0.0 and np.all(np.diff(t) > 0)
    assert np.diff(t).max() <= sample_period + 1e-9
    assert t[-1] == pytest.approx(result.trajectory['motion_time_s'], abs=1e-9)
    goal = robot.tool_position(np.asarray(msg.points[-1].positions))
    np.testing.assert_allclose(goal, request['waypoints']['cartesian'][-1], atol=1e-6)
    obstacles = [obstacle_from_dict(o) for o in request['obstacles']]
    assert check_published(msg, robot, obstacles) == []


def test_coarse_sample_period_never_penetrates_between_points(robot):
    """
    sample_period 1.0 published 3 points whose interpolation went 1.5-4.4 cm into the obstacle.

    On case1_cube, case1_sphere and case2_sphere. The final check must run on the published
    points and between them (issue #17's grid); an OK plan must be executable as published.
    """
    ok = 0
    for scene in ('case1_cube', 'case1_sphere', 'case2_sphere'):
        request, result = planned(scene, robot, sample_period=1.0)
        assert result.status is not Status.PLANNING_FAILED or 'internal' not in result.message
        if result.ok:
            ok += 1
            obstacles = [obstacle_from_dict(o) for o in request['obstacles']]
            msg = published(robot, request, result)
            assert check_published(msg, robot, obstacles) == [], scene
    assert ok >= 2       # it plans: the check is not vacuous


@pytest.mark.parametrize('sample_period', [1e-5, 1e-6, 1e-9])
def test_tiny_sample_period_refused_with_the_cap(robot, sample_period):
    """1e-5 published 141,152 points; 1e-6 planned for 82 s at 2.6-3.8 GB; 1e-9 MemoryError."""
    _, result = planned('case1_cube', robot, sample_period=sample_period)
    assert result.status is Status.INVALID_INPUT, result.message
    assert 'sample_period' in result.message and 'MemoryError' not in result.message


@pytest.mark.parametrize('name', ['step_radius', 'd_rel', 'tol_cov', 'tol_fp', 'time_budget_s'])
@pytest.mark.parametrize('token', ['NaN', 'Infinity', '-Infinity'])
def test_schema_refuses_non_finite_options(name, token):
    """NaN passed the schema for these five options."""
    request = load_scenario('case1_cube')
    text = json.dumps(request)[:-1] + f', "options": {{"{name}": {token}}}}}'
    with pytest.raises(InvalidInputError, match=f'options/{name} is'):
        rpc_io.parse_request_json(text)


def limit_requests(robot, n=12, seed=3):
    """
    Return joint-space requests with waypoints on the joint limits, obstacles on the way.

    The issue's hypothesis search (waypoints at the joint limits, obstacles on the path, varied
    sampling) found OK results exceeding a limit between the samples, and one with d2 2 um
    below its limit with the default options.
    """
    rng = np.random.default_rng(seed)
    lower, upper = robot.joint_limits
    requests = []
    for _ in range(n):
        q = rng.uniform(lower + 0.05 * (upper - lower), upper - 0.05 * (upper - lower), (3, 5))
        q[:, 3] = -np.pi / 2       # tool down, as in the thesis scenes
        pinned = rng.choice(3, size=2, replace=False)
        q[pinned[0], 1] = lower[1]                 # d2 on its lower limit
        q[pinned[1], 2] = rng.choice([lower[2], upper[2]])
        middle = robot.tool_position(q[1])
        away = middle + 0.6 * (middle - np.array([0.0, 0.0, middle[2]])) / max(
            np.hypot(*middle[:2]), 1e-3)
        requests.append({'waypoints': {'joint': q.tolist()}, 'obstacles': [
            {'type': 'sphere', 'radius': 0.03, 'position': away.tolist()}],
            'options': dict(FIRST, sample_period=float(rng.choice([0.01, 0.05, 0.2])))})
    return requests


def test_ok_plans_at_the_joint_limits_are_executable(robot):
    checked = 0
    for request in limit_requests(robot):
        result = plan(request, robot)
        assert result.status is not Status.PLANNING_FAILED or 'internal' not in result.message
        if not result.ok:
            continue
        checked += 1
        obstacles = [obstacle_from_dict(o) for o in request['obstacles']]
        problems = check_published(published(robot, request, result), robot, obstacles)
        assert problems == [], (request, problems)
    assert checked >= 6      # the test plans, it does not only refuse
