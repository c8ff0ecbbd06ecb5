"""
Issue 14: every number checked at every entry point, and budgets that hold (ROS-free).

Each red-team case of the issue that reaches ``plan()`` or the request parser is a row here;
the node-level cases are in test_planner_node.py, test_robustness.py and test_mock_robot.py.
"""
import copy
import json

import numpy as np
import pytest
import yaml

from rpc_planning.core import validation
from rpc_planning.core.errors import InvalidInputError, Status
from rpc_planning.core.io import scenarios as rpc_io
from rpc_planning.core.planning import budget, obstacles, pipeline
from rpc_planning.core.planning.pipeline import plan
from rpc_planning.testing import SteppingClock, wait_for

THESIS_SCENES = [f'case{c}_{o}' for c in (1, 2, 3) for o in ('cylinder', 'sphere', 'cube')]


def load(name):
    with open(rpc_io.scenario_path(name), encoding='utf-8') as stream:
        return yaml.safe_load(stream)


@pytest.fixture
def no_fcl(monkeypatch):
    """Any FCL model built during the test fails it: the checks must come first."""
    def refuse(*args, **kwargs):
        raise AssertionError('an FCL model was built before the input was checked')
    monkeypatch.setattr(obstacles.CollisionModel, '__init__', refuse)


@pytest.mark.parametrize('element', [0, 1])
@pytest.mark.parametrize('scene', THESIS_SCENES)
def test_nan_tool_angle_refused_before_fcl(robot, scene, element, no_fcl):
    """A NaN in either tool angle segfaulted FCL (exit -11) on every thesis scene."""
    request = load(scene)
    angles = [-np.pi / 2, 0.0]
    angles[element] = float('nan')
    request['waypoints']['tool_angles'] = angles
    result = plan(request, robot)
    assert result.status is Status.INVALID_INPUT
    assert 'tool_angles' in result.message and 'finite' in result.message


CASE = load('case1_cube')


def with_options(**options):
    request = copy.deepcopy(CASE)
    request.setdefault('options', {}).update(options)
    return request


def with_keys(**keys):
    request = copy.deepcopy(CASE)
    request.update(keys)
    return request


NAN, INF = float('nan'), float('inf')
BAD_PLAN_CALLS = [
    (with_options(iterations=0), 'options.iterations'),
    (with_options(iterations=-1), 'options.iterations'),
    (with_options(population=1), 'options.population'),
    (with_options(sample_period=-0.01), 'options.sample_period'),
    (with_options(sample_period=1e-9), 'options.sample_period'),
    (with_options(sample_period=1e-6), 'options.sample_period'),
    (with_options(n_samples=50), 'must be odd'),
    (with_options(population=1000, n_samples=10001), 'memory cap'),
    (with_options(algorithm='simplex'), 'options.algorithm'),
    (with_options(degree=True), 'options.degree'),
    (with_options(path_only='yes'), 'options.path_only'),
    (with_options(colour='red'), 'options.colour is not an option'),
    (with_keys(waypoints={}), 'waypoints is empty'),
    (with_keys(waypoints=[[0, 0.4, 0.4]]), 'waypoints must be an object'),
    (with_keys(obstacles=None), 'obstacles must be a list'),
    (with_keys(obstacles=[{'type': 'sphere', 'radius': 1e-300, 'position': [0, 0.4, 0.4]}]),
     'below 0.001 m'),
    (with_keys(waypoints=dict(CASE['waypoints'], joint=[[0, 0.2, 0.1, 0, 0]] * 2)),
     'both "joint" and "cartesian"'),
    (with_keys(waypoints=dict(CASE['waypoints'], tool_angles=[-1.57, 3.0])),
     'outside the limits of rpc_joint5'),
    (with_keys(waypoints={'cartesian': [[0, 0.4, 0.4], [0.1, 0.4, INF]]}),
     'waypoints.cartesian[1][2] is inf'),
    (with_keys(waypoints={'cartesian': [[0, 0.4, 0.4]] * 65}), 'send 2 to 64'),
    (with_keys(obstacles=[CASE['obstacles'][0]] * 65), 'at most 64'),
] + [(with_options(**{name: value}), f'options.{name}')
     for name in ('step_radius', 'd_rel', 'tol_cov', 'tol_fp', 'time_budget_s')
     for value in (NAN, INF, -INF, -1.0)]


@pytest.mark.parametrize('request_, words', BAD_PLAN_CALLS)
def test_plan_refuses_bad_numbers(robot, request_, words, no_fcl):
    result = plan(request_, robot)
    assert result.status is Status.INVALID_INPUT, result.message
    assert words in result.message, result.message
    assert 'internal error' not in result.message and 'KeyError' not in result.message


def test_plan_refuses_non_finite_start_state(robot, no_fcl):
    request = load('t5')
    state = {'q': [0.0, 0.25, 0.0172, NAN, 0.0], 'derivatives': np.zeros((3, 5))}
    result = plan(request, robot, start_state=state)
    assert result.status is Status.INVALID_INPUT and 'start_state' in result.message


def test_plan_refuses_non_dict_request(robot):
    result = plan(['waypoints'], robot)
    assert result.status is Status.INVALID_INPUT and 'must be an object' in result.message


@pytest.mark.parametrize('text, words', [
    ('{"waypoints": {"cartesian": [[0, 0.4, 0.4], [0.1, 0.4, 0.4]], '
     '"tool_angles": [NaN, 0]}}', 'waypoints/tool_angles/0 is nan'),
    ('{"waypoints": {"cartesian": [[0, 0.4, 0.4], [0.1, 0.4, 0.4]], '
     '"tool_angles": [0, -2.5]}}', 'outside the limits of rpc_joint5'),
    ('{"waypoints": {"cartesian": [[0, 0.4, 0.4], [0.1, 0.4, 0.4]]}, '
     '"options": {"n_samples": 50}}', 'n_samples must be odd'),
    ('{"waypoints": {"cartesian": [[0, 0.4, 0.4], [0.1, 0.4, 0.4]]}, '
     '"options": {"tol_fp": -Infinity}}', 'options/tol_fp is -inf'),
    ('{"waypoints": {"cartesian": [[0, 0.4, 0.4], [0.1, 0.4, 0.4]]}, "obstacles": null}',
     "None is not of type 'array'"),
    ('{"waypoints": {}}', 'waypoints is empty'),
])
def test_parser_refuses(text, words):
    with pytest.raises(InvalidInputError, match=words.replace('(', r'\(')):
        rpc_io.parse_request_json(text)


def test_even_n_samples_refused_on_topic_as_on_the_parameter():
    """Issue 14: an even n_samples passed on the topic but was refused as a parameter."""
    with pytest.raises(InvalidInputError, match='odd'):
        rpc_io.parse_request_json(json.dumps(with_options(n_samples=52)))
    rpc_io.parse_request_json(json.dumps(with_options(n_samples=53)))


def test_every_shipped_scenario_passes_the_checks(robot):
    for name in THESIS_SCENES + ['t5', 't7']:
        request = load(name)
        validation.check_request(request, robot)
        rpc_io.validate(request, 'plan_request.schema.json')


def zigzag(n=64, radius=0.012):
    points = [[0.1 * (k % 2), 0.35, 0.30 + 0.002 * k] for k in range(n)]
    return {'waypoints': {'cartesian': points},
                'obstacles': [{'type': 'sphere', 'radius': 0.03, 'position': [0.3, 0.1, 0.1]}],
                'options': {'step_radius': radius, 'time_budget_s': 5.0}}


def test_budget_holds_in_the_path_stage(robot, monkeypatch):
    """
    The 64-waypoint zigzag at R = 0.012 with a 5 s budget ran for 18-46 s.

    The path stage polls the deadline (every FCL call and every validity kernel call); from
    its start on, every reading is 10 s later. (A fixed step per reading made the test
    count the polls: the batched segment checks of issue 12 need fewer than 500 here.)
    """
    clock = SteppingClock(0.0)
    monkeypatch.setattr(budget, 'clock', clock)
    original = pipeline.plan_waypoint_path

    def slow_path_stage(*args, **kwargs):
        clock.step = 10.0
        return original(*args, **kwargs)
    monkeypatch.setattr(pipeline, 'plan_waypoint_path', slow_path_stage)
    result = plan(zigzag(), robot)
    assert result.status is Status.TIMED_OUT
    assert 'planning_time_budget of 5 s spent in the path stage' in result.message
    # 500 readings: the path stage completes and the budget ends inside one SLSQP run of the
    # trajectory stage (its 63 intervals took 10 s per run, and SLSQP did not read the clock).
    monkeypatch.setattr(budget, 'clock', SteppingClock(0.01))
    result = plan(zigzag(), robot)
    assert result.status is Status.TIMED_OUT
    assert 'planning_time_budget of 5 s spent in the trajectory stage' in result.message


def test_path_point_cap(robot, monkeypatch):
    monkeypatch.setattr(validation, 'MAX_PATH_POINTS', 3)
    result = plan(dict(zigzag(n=4), options={'step_radius': 0.012}), robot)
    assert result.status is Status.INVALID_INPUT and 'above the cap of 3' in result.message


def test_budget_covers_the_dense_recheck(robot, monkeypatch):
    """The dense re-check was not under the budget: time passes there, TIMED_OUT results."""
    clock = SteppingClock(0.0)
    monkeypatch.setattr(budget, 'clock', clock)
    original = pipeline._dense_check

    def slow_dense_check(*args):
        clock.step = 10.0   # every reading from here on is 10 s later
        return original(*args)
    monkeypatch.setattr(pipeline, '_dense_check', slow_dense_check)
    result = plan(with_options(time_budget_s=30.0), robot)
    assert result.status is Status.TIMED_OUT
    assert 'spent in the dense re-check' in result.message


def test_point_count_cap(robot, monkeypatch):
    monkeypatch.setattr(validation, 'MAX_TRAJECTORY_POINTS', 50)
    result = plan(with_options(sample_period=0.01), robot)
    assert result.status is Status.INVALID_INPUT
    assert 'above the cap of 50' in result.message and 'sample_period >=' in result.message


def test_iteration_work_cap(robot):
    joint = robot.inverse_kinematics(np.array([[0.1 * (k % 2), 0.35, 0.30 + 0.001 * k]
                                               for k in range(64)]))
    result = plan({'waypoints': {'joint': joint.tolist()}, 'options': {'population': 400}},
                  robot)
    assert result.status is Status.INVALID_INPUT and 'work per iteration' in result.message


def test_deadline_is_per_thread_and_nested():
    import threading
    seen = []
    with budget.deadline(1000.0):
        thread = threading.Thread(target=lambda: seen.append(budget.remaining()))
        thread.start()
        thread.join()
        assert budget.remaining() <= 1000.0
        with budget.deadline(None):
            assert budget.remaining() == float('inf')
        assert budget.remaining() <= 1000.0
    assert seen == [float('inf')] and budget.remaining() == float('inf')
    with budget.deadline(0.0):
        with pytest.raises(budget.BudgetExceeded, match='0 s spent in here'):
            budget.check('here')


def test_plan_queue_bounded_and_cancellable():
    import threading
    from rpc_planning.ros.plan_queue import PlanQueue
    release, ran = threading.Event(), []

    class Job:
        def __init__(self, name):
            self.name, self.cancel, self.done = name, threading.Event(), threading.Event()
            self.request = {}

    def run(job):
        ran.append(job.name)
        if job.name == 'a':
            release.wait(30)
        job.done.set()
    queue = PlanQueue(run, workers=1, max_pending=2)
    jobs = {name: Job(name) for name in 'abcd'}
    assert queue.idle.is_set()
    assert queue.submit(jobs['a'], 'a')
    assert not queue.idle.is_set()                     # busy from the submit on
    assert wait_for(lambda: ran == ['a'])
    assert queue.submit(jobs['b'], 'b') and queue.submit(jobs['c'], 'c')
    assert not queue.submit(jobs['d'], 'd')            # full: refused, not queued
    assert queue.find('d') is None and queue.find('b') is jobs['b']
    newer = Job('b2')
    jobs['c'].cancel.set()                             # a cancelled job frees its place
    assert queue.submit(newer, 'b') and jobs['b'].cancel.is_set()   # same key: stale cancelled
    assert not queue.idle.is_set()
    release.set()
    assert wait_for(lambda: newer.done.is_set())
    assert ran == ['a', 'b', 'c', 'b2']                # run() sees the cancel flags
    assert wait_for(queue.idle.is_set)                 # idle again once the last one ran
    # A queued job can be taken out before it starts (the node reports it CANCELED at once);
    # a running one cannot.
    release.clear()
    ran.clear()
    first, queued = Job('a'), Job('e')
    assert queue.submit(first, 'a') and wait_for(lambda: ran == ['a'])
    assert queue.submit(queued, 'e')
    assert queue.withdraw(queued) and queue.find('e') is None
    assert not queue.withdraw(queued) and not queue.withdraw(first)
    assert not queue.idle.is_set()                     # 'a' still runs
    release.set()
    assert wait_for(lambda: first.done.is_set())
    assert ran == ['a']                                # the withdrawn job never ran
    assert wait_for(queue.idle.is_set)
    queue.close()
