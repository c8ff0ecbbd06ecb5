"""
Tests of the online default optimiser ('gradient').

Compiled kernel against the NumPy evaluator, derivatives, objective quality, safety between
samples, warm starts, pruned FCL and the warm-up.
"""
import copy

import numpy as np
import pytest
import yaml

from rpc_planning.core.io import scenarios as rpc_io
from rpc_planning.core.model.robot import RpcRobot
from rpc_planning.core.planning import gradients
from rpc_planning.core.planning.dense_check import dense_check
from rpc_planning.core.planning.evaluator import CONSTRAINT_FAMILIES, LogScaledProblem, \
    TrajectoryEvaluator
from rpc_planning.core.planning.obstacles import CollisionModel, obstacle_from_dict
from rpc_planning.core.planning.pipeline import plan
from rpc_planning.core.planning.regions import JointSpaceCollision
from rpc_planning.core.planning.warm import reuse_path, warm_start_from

THESIS = [f'case{c}_{o}' for c in (1, 2, 3) for o in ('cylinder', 'sphere', 'cube')] + \
    ['t5', 't7']


@pytest.fixture(scope='module')
def robot():
    return RpcRobot.from_config()


def scenario(name, algorithm=None, **options):
    with open(rpc_io.scenario_path(name), encoding='utf-8') as stream:
        request = yaml.safe_load(stream)
    request['options'].pop('algorithm', None)
    if algorithm is not None:
        request['options']['algorithm'] = algorithm
    request['options'].update(options)
    return request


@pytest.fixture(scope='module')
def default_plans(robot):
    return {name: plan(scenario(name), robot) for name in THESIS}


@pytest.mark.parametrize('name', ['t5', 'case1_cube', 'case2_cylinder', 'case3_sphere'])
@pytest.mark.parametrize('degree', [5, 7])
@pytest.mark.parametrize('objective', ['force', 'force_inertial', 'time', 'time_jerk'])
def test_kernel_equals_numpy_evaluator(robot, default_plans, name, degree, objective):
    """
    Check the compiled kernel against the NumPy evaluator.

    Objective and every family margin of the compiled kernel equal the evaluator's
    (NumPy, SciPy's simpson) on 100 random candidates, collision ranges and boundary
    derivatives included.
    """
    q = np.asarray(default_plans[name].path['joint'])
    obstacles = [obstacle_from_dict(o) for o in scenario(name).get('obstacles', [])]
    rng = np.random.default_rng(degree)
    evaluator = TrajectoryEvaluator(
        robot, q, degree=degree, objective=objective,
        collision_checks=[JointSpaceCollision(robot, o, inflate=0.02) for o in obstacles],
        start_derivatives=rng.normal(size=(3, 5)) * 0.02)
    bounds = evaluator.interval_bounds()
    h = rng.uniform(0.7 * bounds[0], bounds[1], (100, bounds.shape[1]))
    reference = evaluator(h)
    objective_k, margins_k = gradients.CompiledEvaluation(evaluator)(h)
    np.testing.assert_allclose(objective_k, reference.objective, rtol=1e-11)
    margins = np.stack([reference.margins[k] for k in CONSTRAINT_FAMILIES], axis=1)
    np.testing.assert_allclose(margins_k, margins, rtol=1e-10, atol=1e-12)
    if obstacles:
        assert np.any(margins[:, -1] > 0)     # the collision family is exercised


def test_jacobian_matches_central_differences(robot, default_plans):
    """
    Check the batched forward-difference Jacobian against central differences.

    The batched forward-difference Jacobian of the objective agrees with central
    differences of the NumPy evaluator (step 1e-4) to 1e-4 relative.
    """
    q = np.asarray(default_plans['t5'].path['joint'])
    evaluator = TrajectoryEvaluator(robot, q)
    problem = LogScaledProblem(evaluator.problem(), evaluator.interval_bounds())
    derivatives = gradients.DerivativeProblem(problem, *problem.bounds)
    assert derivatives.compiled is not None
    x = np.full(q.shape[0] - 1, 0.3)
    f, _, grad, jac = derivatives.with_jacobian(x)
    eye = np.eye(x.size) * 1e-4
    central = (problem(x + eye)[0] - problem(x - eye)[0]) / 2e-4
    np.testing.assert_allclose(grad, central, rtol=1e-4)
    # One constraint column per family and joint (collision: one), whose maximum per family is
    # the evaluator's margin (the constraint objects, back-offs included).
    n_j = q.shape[1]
    assert jac.shape == ((len(CONSTRAINT_FAMILIES) - 1) * n_j + 1, x.size)
    reference = evaluator(problem.to_intervals(x)[None]).margins
    _, g0 = derivatives.margins(x[None])
    for k, name in enumerate(CONSTRAINT_FAMILIES):
        assert g0[0][derivatives.family == k].max() == pytest.approx(reference[name][0],
                                                                     abs=1e-12)
    # The constraint Jacobian agrees with central differences of the NumPy evaluator's
    # per-joint margins (exact extrema, Eq. 5.55, torque) at a point away from the kinks of
    # the maxima (x = 0.3 everywhere is one: T5's symmetric peaks tie there).
    x = np.random.default_rng(9).random(x.size)
    jac = derivatives.with_jacobian(x)[3]

    def per_joint(xs):
        out = []
        for u in xs:
            samples = evaluator.sample(problem.to_intervals(u)[None])
            cols = []
            for c in evaluator.constraints[:-1]:
                if c.name == 'velocity_min':
                    cols.append(c._dips(samples)[0][0].max(axis=1))
                elif c.name == 'torque':
                    cols.append((np.abs(samples.tau[0]) / c.limit).max(axis=0) - 1 + c.backoff)
                elif c.name == 'joint_limits':
                    ex = samples.extrema(0)
                    cols.append(np.maximum((ex.hi[0] - c.upper) / c.range,
                                           (c.lower - ex.lo[0]) / c.range).max(axis=0))
                else:
                    cols.append(samples.extrema(c.order).peak_abs()[0][0] / c.limit - 1)
            out.append(np.concatenate(cols))
        return np.array(out)
    central_g = (per_joint(x + eye) - per_joint(x - eye)) / 2e-4     # (n_var, 6 n_j)
    np.testing.assert_allclose(jac[:-1], central_g.T, rtol=1e-3, atol=1e-6)
    assert np.any(per_joint(x[None])[0, 2 * n_j:3 * n_j] > 0)   # Eq. 5.55 is exercised
    assert np.abs(jac[:-1]).max() > 0.1


def test_default_is_within_one_percent_of_the_best(robot, default_plans):
    """
    Check that the default's objective is within 1 % of the best.

    On every thesis scene the default's objective is within 1 % of the best of PSO (the
    old default), SLSQP and 'gradient' with ten starts on the same waypoints.
    """
    planned = 0
    for name, result in default_plans.items():
        if not result.ok and not plan(scenario(name, 'pso'), robot).ok:
            continue      # the scene itself fails (path stage), for the old default too
        assert result.ok, (name, result.message)
        assert result.algorithm['name'] == 'gradient'
        planned += 1
        joint = {'waypoints': {'joint': result.path['joint']},
                 'obstacles': scenario(name).get('obstacles', []), 'options': {}}
        values = []
        for algorithm in ('pso', 'slsqp'):
            other = plan(dict(copy.deepcopy(joint), options={'algorithm': algorithm}), robot)
            if other.ok:
                values.append(other.objective['value'])
        assert values, name
        assert result.objective['value'] <= 1.01 * min(values), (name, result.objective,
                                                                  values)
    assert planned >= 9


@pytest.mark.parametrize('name', ['t5', 't7', 'case2_cube'])
def test_two_stage_starts_keep_the_optimum_for_fewer_iterations(robot, monkeypatch, name):
    """
    Check the cold starts' two stages and abandonment against one stage of MAXITER.

    ``gradients.STAGE`` and ``ABANDON_ABOVE`` against every start run to MAXITER: the same
    optimum (relative 1e-9) with at most as many SLSQP iterations; on T5, whose two
    zig-zagging starts the first stage cuts off and whose third start is abandoned, at least
    60 fewer. A wrong pruning rule (dropping the start that finds the optimum) fails the
    first assertion.
    """
    defaults = plan(scenario(name), robot)
    monkeypatch.setattr(gradients, 'STAGE', gradients.MAXITER)
    monkeypatch.setattr(gradients, 'ABANDON_ABOVE', np.inf)
    one_stage = plan(scenario(name), robot)
    assert defaults.ok and one_stage.ok, (defaults.message, one_stage.message)
    assert defaults.objective['value'] == pytest.approx(one_stage.objective['value'], rel=1e-9)
    assert defaults.algorithm['iterations'] <= one_stage.algorithm['iterations']
    if name == 't5':
        assert defaults.algorithm['iterations'] <= one_stage.algorithm['iterations'] - 60, \
            (one_stage.algorithm, defaults.algorithm)


def test_report_timing_parts_add_up(robot, default_plans):
    """
    Check the report's stage times (plan_report.schema.json ``timing``).

    The optimiser and the final check are disjoint parts of the trajectory stage, and the
    path and trajectory stages disjoint parts of the total (exact inequalities: each time is
    a difference of the same clock's readings, so machine load cannot break them).
    """
    for name, result in default_plans.items():
        t = result.timing
        assert 0 < t['optimiser_s'] and 0 < t['check_s'], (name, t)
        assert t['optimiser_s'] + t['check_s'] <= t['trajectory_s'], (name, t)
        assert t['path_s'] + t['trajectory_s'] <= t['total_s'], (name, t)


def dense_violations(robot, result, obstacles, period=1e-4):
    """
    Violated families and the FCL clearance by the independent dense check (0.1 ms grid).

    SciPy's BSpline on the published spline and BPoly on what the controller interpolates
    between the published points (``dense_check``), not the optimiser's or the final
    check's code.
    """
    check = dense_check(robot, result.spline, result.trajectory, obstacles, period)
    clearance = np.inf if check['clearance'] is None else check['clearance']
    return {k: check['worst'][k] for k in check['violated']}, clearance


@pytest.mark.parametrize('name', THESIS)
def test_default_plan_never_violates_between_samples(robot, default_plans, name):
    """
    Check that the default plan keeps every limit between samples.

    The published trajectory of the default keeps every limit (velocity, Stribeck minimum
    speed, acceleration, jerk, torque, joint range) and a positive FCL clearance on a 0.1 ms
    grid, 100x denser than the dense re-check and ~200x denser than the optimiser; and the
    report's minimum clearance is that grid's to 1 um. (Either may be the lower: the final
    check polishes its minima between the grid's samples, and FCL's distance itself jumps by
    7.5 um along case1_cube's motion, so the two can land on opposite sides of a jump.)
    """
    result = default_plans[name]
    if not result.ok:
        assert not plan(scenario(name, 'pso'), robot).ok    # the scene fails for PSO too
        return
    obstacles = [obstacle_from_dict(o, i) for i, o in enumerate(scenario(name).get(
        'obstacles', []))]
    violations, clearance = dense_violations(robot, result, obstacles)
    assert not violations, violations
    assert clearance > 0.0
    if obstacles:
        assert result.min_clearance_m == pytest.approx(clearance, abs=1e-6)


def test_fine_recheck_tightens_active_limits(robot):
    """
    Check that the fine re-check tightens active limits.

    With the time objective (limits active: torque, jerk) 'gradient' plans OK and the plan
    holds on the 0.1 ms grid: the fine re-check tightened what the 51 samples missed.
    """
    for name in ('case1_cube', 'case1_sphere', 'case2_cylinder', 't7'):
        result = plan(scenario(name, objective='time'), robot)
        assert result.ok, (name, result.message)
        obstacles = [obstacle_from_dict(o, i) for i, o in enumerate(scenario(name).get(
            'obstacles', []))]
        violations, clearance = dense_violations(robot, result, obstacles)
        assert not violations, (name, violations)
        assert clearance > 0.0


def test_warm_replan_reuses_the_path_and_stays_safe(robot, default_plans):
    """
    Check that a warm replan reuses the path and stays safe.

    A replan from the state at 30 % of the motion with the cube moved 1 cm keeps the old
    path, starts from the old times, is OK, within 5 % of the cold replan's objective, and
    clears the moved obstacle on the 0.1 ms grid.
    """
    first = default_plans['case1_cube']
    splice = 0.3 * first.trajectory['motion_time_s']
    states = first.spline.evaluate(np.array([[splice]]), 3)[:, 0, 0]
    start_state = {'q': states[0], 'derivatives': states[1:4]}
    moved = scenario('case1_cube')
    moved['obstacles'][0]['position'][0] += 0.01
    warm = warm_start_from(first, splice)
    hot = plan(copy.deepcopy(moved), robot, start_state=start_state, warm_start=warm)
    cold = plan(copy.deepcopy(moved), robot, start_state=start_state)
    assert hot.ok and cold.ok, (hot.message, cold.message)
    assert hot.path.get('reused') is True
    assert hot.algorithm['evaluations'] < cold.algorithm['evaluations']
    np.testing.assert_allclose(hot.trajectory['positions'][0], states[0], atol=1e-9)
    # Reusing the path trades a little objective for latency (docs/benchmarks.md: <= 7 %);
    # on the reused path itself the warm start finds the optimum of PSO and SLSQP.
    assert hot.objective['value'] <= 1.07 * cold.objective['value']
    same_path = {'waypoints': {'joint': hot.path['joint']}, 'obstacles': moved['obstacles']}
    best = min(plan(dict(copy.deepcopy(same_path), options={'algorithm': algorithm}), robot,
                    start_state=start_state).objective['value'] for algorithm in ('pso', 'slsqp'))
    assert hot.objective['value'] <= 1.001 * best
    obstacles = [obstacle_from_dict(o, i) for i, o in enumerate(moved['obstacles'])]
    violations, clearance = dense_violations(robot, hot, obstacles)
    assert not violations and clearance > 0


def test_path_is_not_reused_through_a_new_obstacle(robot, default_plans):
    """
    Check that the path is not reused through a new obstacle.

    An obstacle put on the old path's next segment forbids the reuse; the replan then
    plans a new path and the result clears the obstacle.
    """
    first = default_plans['case1_cube']
    splice = 0.1 * first.trajectory['motion_time_s']
    states = first.spline.evaluate(np.array([[splice]]), 3)[:, 0, 0]
    warm = warm_start_from(first, splice)
    request = scenario('case1_cube')
    points = np.asarray(first.path['points'])
    middle = 0.5 * (points[-2] + points[-1])
    request['obstacles'].append({'id': 'new', 'type': 'sphere', 'radius': 0.02,
                                 'position': middle.tolist()})
    obstacles = [obstacle_from_dict(o, i) for i, o in enumerate(request['obstacles'])]
    collision = CollisionModel(robot, obstacles)
    assert reuse_path(robot, collision, warm, states[0], points[-1]) is None
    result = plan(request, robot, start_state={'q': states[0], 'derivatives': states[1:4]},
                  warm_start=warm)
    if result.ok:
        assert not result.path.get('reused')
        assert result.min_clearance_m > 0


def test_warm_replan_blocked_on_the_remaining_motion_is_the_cold_replan(robot,
                                                                         default_plans):
    """
    Check that a warm start is dropped when a new obstacle blocks the motion still ahead.

    A 2 cm sphere on the tool's path at 60 % of case1_cube's motion: the path polyline
    clears it, the spline through it does not. The old path and the old times are not
    reused, and the warm replan is the cold replan (same objective): kept on the old path
    it ended at 2.44x that objective (issue 15).
    """
    first = default_plans['case1_cube']
    duration = first.trajectory['motion_time_s']
    splice = 0.3 * duration
    states = first.spline.evaluate(np.array([[splice]]), 3)[:, 0, 0]
    start_state = {'q': states[0], 'derivatives': states[1:4]}
    q_ahead = first.spline.evaluate(np.array([[0.6 * duration]]), 0)[0, 0, 0]
    request = scenario('case1_cube')
    request['obstacles'].append({'id': 'new', 'type': 'sphere', 'radius': 0.02,
                                 'position': robot.tool_position(q_ahead).tolist()})
    warm = warm_start_from(first, splice)
    collision = CollisionModel(robot, [obstacle_from_dict(o, i)
                                       for i, o in enumerate(request['obstacles'])])
    points = np.asarray(first.path['points'])
    without_motion = {k: v for k, v in warm.items() if k != 'remaining'}
    assert reuse_path(robot, collision, without_motion, states[0], points[-1]) is not None
    assert reuse_path(robot, collision, warm, states[0], points[-1]) is None
    hot = plan(copy.deepcopy(request), robot, start_state=start_state, warm_start=warm)
    cold = plan(copy.deepcopy(request), robot, start_state=start_state)
    assert hot.ok and cold.ok, (hot.message, cold.message)
    assert not hot.path.get('reused')
    assert hot.objective['value'] == pytest.approx(cold.objective['value'], rel=1e-9)
    assert hot.min_clearance_m > 0


def test_a_replans_warm_start_is_strict(robot, default_plans):
    """
    Check ``strict_warm_start``: a replan's warm start is used only when it is a good one.

    T5's intervals at their lower bounds (the acceleration far over) raise WarmStartFailed
    (the pipeline plans again cold); a repair (not strict) starts there and ends elsewhere.
    From the cold optimum the strict warm start converges at once to the same objective.
    """
    from rpc_planning.core.planning import optim
    q = np.asarray(default_plans['t5'].path['joint'])
    evaluator = TrajectoryEvaluator(robot, q)
    problem = LogScaledProblem(evaluator.problem(), evaluator.interval_bounds())
    lower = np.asarray(problem.bounds[0], float)
    derivatives = gradients.DerivativeProblem(problem, *problem.bounds)
    assert derivatives.margins(lower[None])[1].max() > 0         # infeasible

    def run(**extra):
        return gradients.minimize(problem, problem.bounds, np.random.default_rng(3),
                                  optim.settings_for('gradient', **extra))
    cold = run()
    with pytest.raises(gradients.WarmStartFailed, match='violates'):
        run(warm_start=lower, strict_warm_start=True)
    assert run(warm_start=lower).iterations != cold.iterations
    again = run(warm_start=cold.x, strict_warm_start=True)
    assert again.objective == pytest.approx(cold.objective, rel=1e-9)
    assert again.iterations <= gradients.WARM_MAXITER < cold.iterations


def _replan_inputs(robot, first, fraction=None, splice=None):
    splice = fraction * first.trajectory['motion_time_s'] if splice is None else splice
    states = first.spline.evaluate(np.array([[splice]]), 3)[:, 0, 0]
    return {'q': states[0], 'derivatives': states[1:4]}, warm_start_from(first, splice)


def test_warm_replan_spliced_just_before_a_waypoint(robot, default_plans):
    """
    Check a splice 1e-5 s before an old waypoint's time (red-team D1).

    The waypoint counts as passed (warm.MIN_LEAD_S): the warm replan is OK on the old path
    (it was INFEASIBLE with a first interval of 1e-5 s clipped to 1e-3 s, the cold one OK).
    """
    first = default_plans['case3_cylinder']
    start_state, warm = _replan_inputs(robot, first,
                                       splice=first.trajectory['waypoint_times'][1] - 1e-5)
    request = scenario('case3_cylinder')
    request['obstacles'][0]['position'][0] += 0.001
    hot = plan(copy.deepcopy(request), robot, start_state=start_state, warm_start=warm)
    cold = plan(copy.deepcopy(request), robot, start_state=start_state)
    assert hot.ok and cold.ok, (hot.message, cold.message)
    assert hot.path.get('reused') and len(hot.trajectory['waypoints']) == \
        len(first.trajectory['waypoints']) - 1
    assert hot.objective['value'] <= 1.07 * cold.objective['value']


def test_reuse_needs_the_same_via_points_and_tool_angles(robot, default_plans):
    """A moved via point or other tool angles forbid the reuse (red-team D2: ignored)."""
    first = default_plans['case1_cube']
    start_state, warm = _replan_inputs(robot, first, 0.1)
    collision = CollisionModel(robot, [obstacle_from_dict(o, i) for i, o in
                                       enumerate(scenario('case1_cube')['obstacles'])])
    points = np.asarray(first.path['points'])
    angles = scenario('case1_cube')['waypoints'].get('tool_angles')
    assert reuse_path(robot, collision, warm, start_state['q'], points[-1], angles,
                      via=points[2:3]) is not None
    assert reuse_path(robot, collision, warm, start_state['q'], points[-1], angles,
                      via=points[2:3] + [0.0, 0.0, 0.04]) is None
    turned = [angles[0], angles[1] + 0.6] if angles else [-np.pi / 2, 0.6]
    assert reuse_path(robot, collision, warm, start_state['q'], points[-1], turned) is None


def test_a_failed_warm_replan_is_planned_again_cold(robot, default_plans, monkeypatch):
    """
    Check plan()'s fallback: a warm replan that fails is the cold replan (red-team D3, D4).

    With WARM_MAXITER = 1 no warm start converges: the result is the cold replan's, and the
    report says the warm start was dropped.
    """
    first = default_plans['case1_cube']
    start_state, warm = _replan_inputs(robot, first, 0.3)
    request = scenario('case1_cube')
    request['obstacles'][0]['position'][0] += 0.01
    cold = plan(copy.deepcopy(request), robot, start_state=start_state)
    monkeypatch.setattr(gradients, 'WARM_MAXITER', 1)
    hot = plan(copy.deepcopy(request), robot, start_state=start_state, warm_start=warm)
    assert hot.ok and cold.ok
    assert hot.objective['value'] == pytest.approx(cold.objective['value'], rel=1e-12)
    assert hot.algorithm['repairs'][0].startswith('warm start dropped: the warm replan ended '
                                                  'INFEASIBLE (the warm start ended')


def _with_time(warm, index, value):
    times = np.array(warm['waypoint_times'])
    times[index] = value
    return dict(warm, waypoint_times=times)


@pytest.mark.parametrize('broken, words', [
    (lambda warm: {}, 'must be a dict'),
    (lambda warm: _with_time(warm, 1, np.nan), 'NaN'),
    (lambda warm: dict(warm, waypoints=warm['waypoints'][:1],
                       waypoint_times=warm['waypoint_times'][:1]), 'n >= 2'),
    (lambda warm: dict(warm, splice_s=float('nan')), 'NaN'),
    (lambda warm: _with_time(warm, 2, warm['waypoint_times'][1]), 'strictly increasing'),
])
def test_a_bad_warm_start_is_refused_with_a_message(robot, default_plans, broken, words):
    """plan(warm_start=...) is validated like start_state (red-team D7: LinAlgError, KeyError)."""
    start_state, warm = _replan_inputs(robot, default_plans['t5'], 0.3)
    result = plan(scenario('t5'), robot, start_state=start_state, warm_start=broken(warm))
    assert result.status.name == 'INVALID_INPUT' and 'warm_start' in result.message
    assert words in result.message


def test_a_replan_from_the_goal_says_so(robot, default_plans):
    """A start state at the goal is refused with what is wrong (red-team D8)."""
    first = default_plans['case1_cube']
    start_state, _ = _replan_inputs(robot, first, 1.0)
    result = plan(scenario('case1_cube'), robot, start_state=start_state)
    assert result.status.name == 'INVALID_INPUT'
    assert 'already at waypoint 1' in result.message


def test_on_old_path(default_plans):
    """The old times are the old motion only on the splice state + consecutive old waypoints."""
    from rpc_planning.core.planning.warm import on_old_path
    first = default_plans['case1_cube']
    warm = warm_start_from(first, 0.3 * first.trajectory['motion_time_s'])
    old = warm['waypoints']
    start = 0.5 * (old[0] + old[1])
    assert on_old_path(warm, np.vstack((start, old[1:])))
    assert on_old_path(warm, np.vstack((start, old[2:])))
    assert not on_old_path(warm, np.vstack((start, old[1:][::-1])))      # not consecutive
    assert not on_old_path(warm, np.vstack((start, old[1] + 1e-3, old[2:])))   # a new point
    assert not on_old_path(warm, start[None])


def test_pruned_clearance_is_exact(robot):
    """
    Check that the pruned clearance is exact.

    The pruned clearance and min_clearance equal the minimum over every link-obstacle FCL
    pair (no pruning) on 300 random configurations and four obstacle kinds.
    """
    entries = [{'type': 'cube', 'edge': 0.1, 'position': [0.0, 0.3724, 0.363]},
               {'type': 'cylinder', 'radius': 0.05, 'height': 0.3, 'position': [0.2, 0.3, 0.4]},
               {'type': 'sphere', 'radius': 0.06, 'position': [-0.2, 0.35, 0.45]},
               {'type': 'box', 'size': [0.3, 0.05, 0.1], 'position': [0.0, 0.5, 0.3]}]
    model = CollisionModel(robot, [obstacle_from_dict(e, i) for i, e in enumerate(entries)])
    lower, upper = robot.joint_limits
    q = lower + np.random.default_rng(5).random((300, 5)) * (upper - lower)
    # The compiled frames are the robot's (the bounds' input; brute below uses them too).
    for compiled, reference in zip(model._joint_frames(q), robot.joint_frames(q)):
        np.testing.assert_allclose(compiled, reference[:5], atol=1e-12)
    bounds, centres, rots = model._pair_bounds(q)
    pairs = np.array([[model._distance(link, k, rots[link, n], centres[link, n])
                       for link in range(len(model.links)) for k in range(len(entries))]
                      for n in range(len(q))])
    # Every pruning bound (golden-section capsule distances) is at or below its FCL pair.
    assert np.all(bounds <= pairs)
    assert np.mean(pairs - bounds < 0.02) > 0.5          # and tight enough to prune
    brute = pairs.min(axis=1)
    assert np.any(brute < 0) and np.any(brute > 0)
    np.testing.assert_array_equal(model.clearance(q), brute)
    assert model.min_clearance(q) == brute.min()
    assert model.min_clearance(q[brute > 0], threshold=0.0) == 0.0
    assert model.min_clearance(q, threshold=0.0) < 0.0
    # With a band: exact within it of the minimum (so the minimum and its argument), a lower
    # bound at or above minimum + band elsewhere.
    for band in (0.0, 0.01, 0.05):
        banded = model.clearance(q, band=band)
        near = brute <= brute.min() + band
        np.testing.assert_array_equal(banded[near], brute[near])
        assert np.all(banded[~near] <= brute[~near])
        assert np.all(banded[~near] >= brute.min() + band)
        assert np.argmin(banded) == np.argmin(brute)
        # Batches with their own minima in one call: the same as one call per batch.
        grouped = model.clearance(q, band=band, groups=(120, 0, 180))
        np.testing.assert_array_equal(grouped, np.concatenate((
            model.clearance(q[:120], band=band), model.clearance(q[120:], band=band))))


#: Run in a fresh interpreter (this process has long compiled everything): warm up, then
#: plan what users send, and list every Numba kernel that gained a signature (compiled or
#: loaded from the cache) after the warm-up.
_AFTER_WARM_UP = r"""
import copy, json, sys
import numpy as np
from numba.core.registry import CPUDispatcher
from rpc_planning.core.model.robot import RpcRobot
from rpc_planning.core.planning.pipeline import plan
from rpc_planning.core.planning.warm import warm_start_from
from rpc_planning.core.planning.warmup import warm_up
import gc

def signatures():
    return {f'{o.py_func.__module__}.{o.py_func.__name__}': len(o.signatures)
            for o in gc.get_objects() if isinstance(o, CPUDispatcher)}

robot = RpcRobot.from_config()
warm_up(robot)
before = signatures()
statuses = []
for request in json.loads(sys.argv[1]):
    result = plan(request, robot)
    replan = None
    if result.ok and result.spline is not None and request.get('obstacles'):
        splice = 0.3 * result.trajectory['motion_time_s']
        states = result.spline.evaluate(np.array([[splice]]), 3)[:, 0, 0]
        moved = copy.deepcopy(request)
        moved['obstacles'][0]['position'][0] += 0.01
        replan = plan(moved, robot, start_state={'q': states[0], 'derivatives': states[1:4]},
                      warm_start=warm_start_from(result, splice)).status.name
    statuses.append([result.status.name, replan])
after = signatures()
print(json.dumps({'new': sorted(k for k, v in after.items() if v != before.get(k, 0)),
                  'statuses': statuses}))
"""


def test_warm_up_leaves_nothing_to_compile(robot):
    """
    After warm_up, no plan compiles or loads a kernel: "ready" means ready (issue 15).

    Before the path-only plan was part of it, the detour map's kernel was compiled inside the
    first path-only request of a fresh install (5 s, past that request's 2 s budget: the one
    hang of the issue-14 fuzz run on 4bae542).
    """
    import json
    import subprocess
    import sys
    requests = []
    for name in ('case1_cube', 'case2_sphere', 't5'):
        requests += [scenario(name), scenario(name, path_only=True),
                     scenario(name, degree=7, algorithm='pso', iterations=2)]
    joint = scenario('case1_cube')
    joint['waypoints'] = {'joint': robot.inverse_kinematics(
        np.asarray(joint['waypoints']['cartesian'])).tolist()}
    requests.append(joint)
    out = subprocess.run([sys.executable, '-c', _AFTER_WARM_UP, json.dumps(requests)],
                         capture_output=True, text=True, timeout=900, check=True).stdout
    report = json.loads(out.strip().splitlines()[-1])
    # Every request planned to the end (so its kernels ran), and the replans too.
    assert [first for first, _ in report['statuses']] == ['OK'] * len(requests), report
    replans = [again for _, again in report['statuses'] if again is not None]
    assert replans and set(replans) == {'OK'}, report
    assert report['new'] == [], f'kernels first used after the warm-up: {report["new"]}'


@pytest.mark.parametrize('name', THESIS[:9])
def test_compiled_path_pso_equals_python(robot, monkeypatch, name):
    """
    Check the compiled path PSO against the Python one.

    The compiled step search gives the very points, iterations and evaluations of
    optim.pso driven from Python (same random stream, same rules).
    """
    from rpc_planning.core.planning import optim, path
    request = scenario(name)
    obstacles = [obstacle_from_dict(o) for o in request['obstacles']]
    start, goal = np.asarray(request['waypoints']['cartesian'])
    compiled = path.plan_path(robot, start, goal, obstacles)
    monkeypatch.setattr(path, '_search', lambda problem, bounds, rng, settings, algorithm:
                        optim.get(algorithm)(problem, bounds, rng, settings))
    python = path.plan_path(robot, start, goal, obstacles)
    assert compiled.ok and python.ok
    np.testing.assert_array_equal(compiled.points, python.points)
    assert [s['iterations'] for s in compiled.steps] == [s['iterations'] for s in python.steps]
    assert compiled.evaluations == python.evaluations
