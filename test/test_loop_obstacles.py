"""
A new obstacle on the remaining path during motion, in the closed loop on sim time (#13).

Scene: Table 6.1's case 2 (start, goal and its 10 cm cube, a JSON obstacle of the request),
planned with the online default optimiser. A 2 cm sphere is published on ``obstacles`` while
the trajectory executes, 3.5 cm above where the wrist will be some time later; the links
reach it earlier. Every trial checks the measured joint states against the sphere and the
cube (FCL, the links), the position and velocity continuity wherever a new trajectory takes
over (the stop from the executing one, a route from the stop, a plan from the rest state),
and that the goal is reached unless no route exists (the planner itself, without a time
limit, finds none from where the robot rests). All times are sim time; every wait is on a
condition (the robot's clock, a report, a message), never a sleep.
"""
import json
import time

import numpy as np
import pytest
from rclpy.parameter import Parameter
from std_msgs.msg import String
from visualization_msgs.msg import Marker, MarkerArray

from loop_harness import T5_THESIS_MAX, module_loop, old_spline, place_robot, \
    splice_jumps, wait_sim
from ros_helpers import load_scenario, obstacle_markers, wait_for
from rpc_planning.core.planning.obstacles import CollisionModel, obstacle_from_dict
from rpc_planning.core.planning.pipeline import plan
from rpc_planning.ros.conversions import duration_to_seconds, time_to_ns
from rpc_planning.ros.replanning import ReplanningMixin

pytestmark = pytest.mark.ros
RESULTS = {}     # measured numbers, printed at the end of the module (pytest -s)
AHEAD = 0.7      # s: the sphere sits where the wrist will be this long after the message
# Ten delays after the start (sim s): with AHEAD the spheres lie on case2's path between
# 0.7 and 1.1 s of its 1.68 s, where neither the start nor the goal touches them.
DELAYS = np.linspace(0.0, 0.4, 10)
JUMP_Q, JUMP_QD = 1e-5, 1e-4     # rad or m, rad/s or m/s: continuity at a splice
# Sim s per wall s. The trials run in real time, as the robot does: the plant's 1 kHz loop
# shares the process (and the GIL) with the planner, so faster than real time every wall
# second the planner waits for the CPU costs the robot 1.5 s of motion; at a load average
# of 11 to 15 that took stops past their braking points (a measured state 1 to 15 mm inside
# the sphere, docs/loop.md). test_loop.py runs faster than real time.
OBSTACLE_TIME_SCALE = 1.0
ROUTE_TIME_SCALE = 0.1           # the route test (its docstring)
ROUTE_REPLAN_S = 0.4             # sim s: the replan time the route test's planner has measured


@pytest.fixture(scope='module')
def loop():
    yield from module_loop(RESULTS, 'test_loop_obstacles', OBSTACLE_TIME_SCALE)
    print(markdown_table(RESULTS.get('obstacle trials', []) + [
        RESULTS[k] for k in ('route trial', 'stop trial') if k in RESULTS]))


def markdown_table(trials):
    """Return the trials as the latency table of docs/loop.md (sim s, m)."""
    rows = ['| trial | delay | warning | latency | latency / warning | latency wall | heard '
            '| stop computed | outcome | rest attempts | min clearance sphere '
            '| min clearance all | goal |',
            '|---' * 13 + '|']
    for t in trials:
        rows.append(f"| {t['rid']} | {t['delay_s']:.3f} | {t['warning_s']:.3f} | "
                    f"{t['latency_s']:.3f} | {t['latency_s'] / t['warning_s']:.2f} | "
                    f"{t['latency_wall_s']:.3f} | "
                    f"{t['heard_s']} | {t['computed_s']} | {t['outcome']} "
                    f"({t['outcome_status']}) | {t['attempts']} | {t['min_clearance_m']:.4f} | "
                    f"{t['min_clearance_all_m']:.4f} | "
                    f"{'reached' if t['reached'] else 'no route'} |")
    return '\n'.join(rows)


def scene():
    """Case 2 with its cube; the online default optimiser (the file names the thesis' PSO)."""
    request = load_scenario('case2_cube')
    request['options'].pop('algorithm')
    return request


def sphere_at(robot, spline, tau):
    """Return a 2 cm sphere 3.5 cm above the wrist at time tau of the trajectory."""
    wrist = robot.joint_frames(spline.evaluate(np.array([[tau]]), 0)[0, 0, 0])[1][3]
    return {'type': 'sphere', 'radius': 0.02, 'position': (wrist + [0.0, 0.0, 0.035]).tolist()}


def wait_until_run(h, stamp_ns):
    """Wait (sim time) until the trajectory stamped ``stamp_ns`` has run to its end + 0.3 s."""
    assert wait_for(lambda: any(time_to_ns(m.header.stamp) == stamp_ns
                                for _, m in h.received), 10)
    last = next(m for _, m in h.received if time_to_ns(m.header.stamp) == stamp_ns)
    end_ns = stamp_ns + int(duration_to_seconds(last.points[-1].time_from_start) * 1e9)
    assert wait_sim(h, end_ns + int(0.3e9), 60)


def run_trial(h, robot, rid, delay, ahead=AHEAD, tau=None):
    """
    Run case 2 and publish a sphere ``delay`` s after the start; return what was measured.

    The sphere is placed from the time actually reached when it is published: ``ahead`` s
    later on the trajectory, or at ``tau`` of it.
    """
    request = scene()
    start, goal = np.asarray(request['waypoints']['cartesian'])[[0, -1]]
    place_robot(h, robot.inverse_kinematics(start))
    request['request_id'] = rid
    n_traj, n_rep = len(h.received), len(h.reports)
    h.request_pub.publish(String(data=json.dumps(request)))
    assert wait_for(lambda: any(r.get('request_id') == rid and 'replan' not in r
                                for r in h.reports[n_rep:]), 60)
    first = next(r for r in h.reports[n_rep:] if r.get('request_id') == rid)
    assert first['status'] == 'OK', first['message']
    assert wait_for(lambda: len(h.received) > n_traj, 10)
    start_ns = first['start_time_ns']
    assert start_ns == time_to_ns(h.received[-1][1].header.stamp)   # both know the start
    states_from, n_rejected = len(h.states), len(h.robot_node.rejections)
    n_err = len(h.errors)
    assert wait_sim(h, start_ns + int(delay * 1e9))
    n_traj = len(h.received)
    spline = old_spline(first)
    sent_ns = h.robot_node.sim_now_ns()
    elapsed = (sent_ns - start_ns) * 1e-9
    obstacle = sphere_at(robot, spline, elapsed + ahead if tau is None else tau)
    sent_wall = time.monotonic()
    h.obstacle_pub.publish(obstacle_markers([obstacle], ns='loop'))
    # The warning: from the message to the old trajectory's first FCL contact.
    model = CollisionModel(robot, [obstacle_from_dict(obstacle)])
    t_old = np.arange(max(elapsed, 0.0), float(spline.duration[0]), 0.002)
    gaps = model.clearance(spline.evaluate(t_old[None], 0)[0, 0])
    assert gaps.min() < 0, 'the obstacle is not on the remaining path'
    warning = float(t_old[np.argmax(gaps < 0)]) - elapsed
    assert wait_for(lambda: len(h.received) > n_traj, 20), 'no reaction'
    latency = (h.received[n_traj][0] - sent_ns) * 1e-9
    latency_wall = h.received_wall[n_traj] - sent_wall
    # The outcome: a route (kind route) or a stop (-3) then a plan from rest (kind rest).
    mine = lambda: [r for r in h.reports[n_rep:] if r.get('request_id') == rid]   # noqa: E731
    assert wait_for(lambda: any(r.get('replan', {}).get('kind') in ('route', 'rest')
                                for r in mine()), 90), [r['message'] for r in mine()]
    outcome = [r for r in mine() if r.get('replan', {}).get('kind') in ('route', 'rest')][-1]
    if outcome['status'] == 'OK':
        wait_until_run(h, outcome['start_time_ns'])     # the robot reaches the goal
    else:
        assert wait_for(lambda: h.robot_node.active is None and h.robot_node.pending is None,
                        30)
    # Measured joint states against the new sphere and the request's own cube (FCL), up to
    # the robot's time now.
    now_ns = h.robot_node.sim_now_ns()
    assert wait_for(lambda: h.states[states_from:] and time_to_ns(
        h.states[-1].header.stamp) >= now_ns, 10), 'joint_states did not arrive'
    after = [m for m in h.states[states_from:] if time_to_ns(m.header.stamp) >= start_ns]
    measured = np.array([list(m.position) for m in after])
    every = CollisionModel(robot, [obstacle_from_dict(obstacle)]
                           + [obstacle_from_dict(o) for o in request['obstacles']])
    with h.robot_node.lock:
        here = h.robot_node.state.q.copy()
    reached = bool(np.linalg.norm(robot.tool_position(here) - goal) < 0.01)
    offline = None
    if not reached:
        # Only acceptable when no route exists: the planner itself (no time limit) finds none.
        result = plan(dict(request, obstacles=request['obstacles'] + [obstacle]), robot,
                      start_state={'q': here, 'derivatives': np.zeros((3, 5))})
        offline = {'exists': result.ok, 'status': result.status.name}
    reaction = next((r['replan'] for r in mine() if 'stop' in r.get('replan', {})), None)
    # Every trajectory of the trial in the order sent: the plan, then the reaction's.
    messages = [m for _, m in h.received[n_traj - 1:]]
    arrivals = [t for t, _ in h.received[n_traj - 1:]]
    jumps = splice_jumps(messages)
    with h.planner._lock:
        kept = h.planner.executing.request['obstacles']
    trial = {
        'rid': rid, 'delay_s': round(elapsed, 3), 'warning_s': round(warning, 3),
        'latency_s': round(latency, 4), 'latency_wall_s': round(latency_wall, 4),
        'heard_s': None if reaction is None else round((reaction['detected_ns'] - sent_ns)
                                                       * 1e-9, 4),
        'computed_s': None if reaction is None else round(
            (reaction['stop']['sent_ns'] - reaction['detected_ns']) * 1e-9, 4),
        'estimate_s': None if reaction is None else reaction.get('planning_estimate_s'),
        'wall_s': None if reaction is None else reaction.get('wall_s'),
        'braking_at_s': None if reaction is None else reaction['stop']['braking_at_s'],
        'outcome': outcome['replan']['kind'], 'outcome_status': outcome['status'],
        'attempts': outcome['replan'].get('attempt', 1),
        'outcome_message': outcome['message'][:120],
        'reports': [(r.get('replan', {}).get('kind'), r['status']) for r in mine()],
        'obstacle': obstacle['position'],
        'splice_s': outcome['replan'].get('splice_s'),
        'stopped': any(r['error_code'] == -3 for r in mine()),
        'why_stopped': next((r['message'][:160] for r in mine() if r['error_code'] == -3), None),
        'route_attempt': next((r['replan'].get('route') for r in mine()
                               if r['error_code'] == -3), None),
        'reached': reached, 'offline': offline,
        'sent': len(messages) - 1,
        'stamps_s': [round((time_to_ns(m.header.stamp) - start_ns) * 1e-9, 3) for m in messages],
        'ends_s': [round((time_to_ns(m.header.stamp) - start_ns) * 1e-9 + duration_to_seconds(
            m.points[-1].time_from_start), 3) for m in messages],
        'received_s': [round((t - start_ns) * 1e-9, 3) for t in arrivals],
        'tracking': [(round(((e['start_stamp_ns'] or 0) - start_ns) * 1e-9, 3), e['preempted'],
                      np.round(e['max_abs_error'], 4).tolist()) for e in h.errors[n_err:]],
        'worst_s': round((time_to_ns(after[int(np.argmin(every.clearance(measured)))].header.stamp)
                          - start_ns) * 1e-9, 3),
        'jumps': [(round(a, 7), round(b, 6)) for a, b in jumps],
        'min_clearance_m': round(float(model.clearance(measured).min()), 4),
        'min_clearance_all_m': round(float(every.clearance(measured).min()), 4),
        'rejected': list(h.robot_node.rejections[n_rejected:]),
        'kept_obstacles': len(kept), 'request_obstacle_kept': request['obstacles'][0] in kept,
        'final_tool_error_m': round(float(np.linalg.norm(robot.tool_position(here) - goal)), 4)}
    h.obstacle_pub.publish(MarkerArray(markers=[Marker(action=Marker.DELETEALL)]))
    assert wait_for(lambda: not h.planner.queue.active(), 60)   # settled before the next trial
    return trial


def check_trial(trial):
    """Check what every trial must show, whatever its outcome."""
    assert trial['warning_s'] >= 0.5, trial
    assert trial['min_clearance_all_m'] >= 0.0, trial             # no state inside
    assert not trial['rejected'], trial                          # the robot took every one
    assert trial['request_obstacle_kept'] and trial['kept_obstacles'] == 2, trial
    assert all(dq <= JUMP_Q and dqd <= JUMP_QD for dq, dqd in trial['jumps']), trial
    assert trial['reached'] or not trial['offline']['exists'], trial


@pytest.mark.parametrize('k', range(len(DELAYS)))
def test_obstacle_on_the_remaining_path(loop, robot, k):
    """Ten delays across the trajectory, each at least 0.5 s before the first contact."""
    trial = run_trial(loop, robot, f'obstacle-{k}', float(DELAYS[k]))
    RESULTS.setdefault('obstacle trials', []).append(trial)
    check_trial(trial)


def test_reaction_latency_summary(loop):
    """
    Every trial ran, and the goal was reached wherever a route exists; latencies recorded.

    The latency is timing, so it is reported here (pytest -s) and checked against a third of
    the warning by bench/bench_loop.py (docs/loop.md), not asserted.
    """
    trials = RESULTS.get('obstacle trials', [])
    assert len(trials) == len(DELAYS)
    latency = float(np.median([t['latency_s'] for t in trials]))
    warning = float(np.median([t['warning_s'] for t in trials]))
    RESULTS['median latency / median warning'] = (round(latency, 4), round(warning, 3))
    RESULTS['outcomes'] = [t['outcome'] for t in trials]
    assert sum(t['reached'] for t in trials) == sum(
        t['offline'] is None or t['offline']['exists'] for t in trials)


def test_route_spliced_onto_the_executing_trajectory(loop, robot):
    """
    With time to plan before the stop comes to rest, a route takes over from the splice state.

    The sphere comes before the motion starts, far ahead (1.1 s into the trajectory): the
    stop sent at once is replaced from the splice on by a route around the sphere and the
    cube, continuous in position and velocity. Whether a route makes it is planning time
    against the stop's duration, both in sim time. A route from a moving state takes longer
    than the plans from rest the trials above measured (0.08 to 1.3 s wall unloaded, 3.3 s
    at a load average of 12, against 0.1 s from rest), so the test gives it time: the
    robot runs at ``ROUTE_TIME_SCALE`` of real time, and the planner's route history holds
    five 0.4 s (sim) routes, so the splice is 0.7 s ahead and the route has 6 s wall. The ten
    trials above run at ``OBSTACLE_TIME_SCALE`` on the planner's own measurements.
    """
    for _ in range(loop.planner.planning_time.window):   # the last five routes measured
        loop.planner.planning_time.add(ROUTE_REPLAN_S, 'route')
    loop.robot_node.set_parameters([Parameter('time_scale', value=ROUTE_TIME_SCALE)])
    try:
        trial = run_trial(loop, robot, 'route', -0.25, tau=1.1)
    finally:
        loop.robot_node.set_parameters([Parameter('time_scale', value=OBSTACLE_TIME_SCALE)])
    RESULTS['route trial'] = trial
    check_trial(trial)
    assert trial['outcome'] == 'route' and trial['outcome_status'] == 'OK', trial
    assert not trial['stopped'] and trial['reached'], trial
    assert trial['sent'] == 2, trial                              # the stop, then the route
    stop_end = trial['ends_s'][1] - trial['stamps_s'][1]
    assert trial['splice_s'] < stop_end, trial                    # before it came to rest


def test_stop_when_no_route_exists(loop, robot):
    """
    With no route (the sphere makes the goal unreachable), the stop brakes to rest before it.

    The robot brakes along its path, rests clear of the sphere, and the planner reports
    MOTION_PLAN_INVALIDATED_BY_ENVIRONMENT_CHANGE (-3); the plan from rest finds the goal in
    collision.
    """
    request = scene()
    goal = robot.inverse_kinematics(np.asarray(request['waypoints']['cartesian'][-1]))
    trial = run_trial(loop, robot, 'stop', 0.3, tau=1.63)
    RESULTS['stop trial'] = trial
    check_trial(trial)
    assert trial['stopped'] and trial['outcome'] == 'rest', trial
    assert trial['outcome_status'] == 'GOAL_IN_COLLISION', trial
    assert not trial['reached'] and trial['offline'] == {
        'exists': False, 'status': 'GOAL_IN_COLLISION'}, trial
    assert trial['sent'] == 1, trial                              # the stop alone
    sphere = CollisionModel(robot, [obstacle_from_dict(sphere_at(
        robot, old_spline(next(r for r in loop.reports if r.get('request_id') == 'stop')),
        1.63))])
    assert sphere.clearance(goal[None])[0] < 0                     # no route exists
    stop = next(r['replan']['stop'] for r in loop.reports
                if r.get('request_id') == 'stop' and 'stop' in r.get('replan', {}))
    with loop.robot_node.lock:                                     # holds the stop's rest
        np.testing.assert_allclose(loop.robot_node.hold, stop['rest_positions'], atol=1e-9)
        # ... within the controller's accuracy at rest (Table 6.17's T5 row as the bound).
        assert np.all(np.abs(loop.robot_node.state.q - loop.robot_node.hold) <= T5_THESIS_MAX)


def test_an_unreadable_marker_does_not_switch_off_the_stop(loop, robot):
    """
    A marker that cannot be read refuses new plans, not the reaction to the readable ones.

    Red team: after a NaN marker the node answered a sphere on the path with "replan refused"
    and no stop, and the robot drove 16 mm into the sphere. Now the stop is sent and the robot
    rests clear of the sphere; the route waits (report "replan refused") until the marker is
    deleted, and then the robot plans on from its rest and reaches the goal.
    """
    request = scene()
    start, goal = np.asarray(request['waypoints']['cartesian'])[[0, -1]]
    place_robot(loop, robot.inverse_kinematics(start))
    bad = Marker(ns='bad', id=0, type=Marker.SPHERE, action=Marker.ADD)
    bad.header.frame_id = 'rpc_base'
    bad.pose.position.x, bad.pose.position.y, bad.pose.position.z = 0.8, 0.8, float('nan')
    bad.pose.orientation.w = 1.0
    bad.scale.x = bad.scale.y = bad.scale.z = 0.04
    request['request_id'] = rid = 'unreadable'
    n_traj, n_rep, states_from = len(loop.received), len(loop.reports), len(loop.states)
    loop.request_pub.publish(String(data=json.dumps(request)))
    assert wait_for(lambda: any(r.get('request_id') == rid for r in loop.reports[n_rep:]), 60)
    first = next(r for r in loop.reports[n_rep:] if r.get('request_id') == rid)
    assert first['status'] == 'OK', first['message']
    assert wait_for(lambda: len(loop.received) > n_traj, 10)
    loop.obstacle_pub.publish(MarkerArray(markers=[bad]))
    assert wait_for(lambda: 'bad/0' in loop.planner.unreadable, 10)
    start_ns = first['start_time_ns']
    assert wait_sim(loop, start_ns + int(0.1e9))
    spline = old_spline(first)
    elapsed = (loop.robot_node.sim_now_ns() - start_ns) * 1e-9
    sphere = sphere_at(robot, spline, elapsed + AHEAD)
    n_traj = len(loop.received)
    loop.obstacle_pub.publish(obstacle_markers([sphere], ns='loop'))
    assert wait_for(lambda: len(loop.received) > n_traj, 20), 'no stop'
    mine = lambda: [r for r in loop.reports[n_rep:] if r.get('request_id') == rid]   # noqa: E731
    assert wait_for(lambda: any('replan refused' in r['message'] for r in mine()), 20)
    assert wait_for(lambda: loop.robot_node.active is None and loop.robot_node.pending is None,
                    30)
    assert len(loop.received) == n_traj + 1                   # the stop only
    # Deleting the unreadable marker lifts the refusal: a plan from the rest state.
    delete = Marker(ns='bad', id=0, action=Marker.DELETE)
    loop.obstacle_pub.publish(MarkerArray(markers=[delete]))
    assert wait_for(lambda: any(r.get('replan', {}).get('kind') in ('route', 'rest')
                                and r['status'] == 'OK' for r in mine()), 60), \
        [r['message'] for r in mine()]
    outcome = [r for r in mine() if r.get('replan', {}).get('kind') in ('route', 'rest')][-1]
    wait_until_run(loop, outcome['start_time_ns'])
    now_ns = loop.robot_node.sim_now_ns()
    assert wait_for(lambda: time_to_ns(loop.states[-1].header.stamp) >= now_ns, 10)
    measured = np.array([list(m.position) for m in loop.states[states_from:]])
    model = CollisionModel(robot, [obstacle_from_dict(sphere)])
    assert model.clearance(measured).min() >= 0.0
    with loop.robot_node.lock:
        here = loop.robot_node.state.q.copy()
    assert np.linalg.norm(robot.tool_position(here) - goal) < 0.01
    loop.obstacle_pub.publish(MarkerArray(markers=[Marker(action=Marker.DELETEALL)]))
    assert wait_for(lambda: not loop.planner.queue.active(), 60)


class _StopPlanner(ReplanningMixin):
    """The replanning mixin with an injected clock and the node's default parameters."""

    def __init__(self, robot, now_ns):
        from rpc_planning.ros.parameters import NodeOptions
        self.robot, self._now_ns, self.reactions = robot, now_ns, []
        self._defaults = NodeOptions()

    def param(self, name):
        return getattr(self._defaults, name)

    def now_ns(self):
        return self._now_ns

    def _message(self, trajectory, request):
        return None


def test_a_stop_that_cannot_wait_brakes_at_once(robot):
    """
    A stop that cannot rest before the contact from its usual start brakes at once.

    Its usual start is now + reaction_margin + the reaction time; at once is the next sample.
    Red team: a 2 cm sphere 0.2 s ahead of the tool's motion (case 2); the stop waited
    0.12 s before braking and went 8-11 mm into the sphere, where braking at once rests
    clear. Deterministic: the node's ``_plan_stop`` on the planned case-2 trajectory with
    its clock injected, the message heard 0.2 s before the first contact.
    """
    from rpc_planning.core.planning.braking import plan_stop
    from rpc_planning.core.planning.replan import clearance_profile, contact_in
    from rpc_planning.ros.executing import Executing
    first = plan(scene(), robot)
    assert first.ok, first.message
    spline = first.spline
    heard = 0.4
    sphere = sphere_at(robot, spline, heard + 0.35)
    collision = CollisionModel(robot, [obstacle_from_dict(sphere)])
    node = _StopPlanner(robot, int(heard * 1e9))
    clearance, keep = node.param('replan_clearance'), node.param('stop_clearance')
    profile = clearance_profile(spline, collision, heard, 0.01, keep, stop_below=clearance)
    contact = contact_in(profile, 0.0)
    assert 0.1 < contact - heard < 0.3, contact - heard          # a short warning
    ex = Executing(spline, 0, scene(), [], set())
    stop, _, tau_start, _ = node._plan_stop(ex, collision, profile, 0.01,
                                            node.param('reaction_margin'), clearance, scene())
    assert stop.rest_clearance > 0.0, stop.rest_clearance
    assert tau_start <= heard + 0.01 + 1e-9                      # braking from the next sample
    # The stop that waits (the old rule) goes into the sphere: the test can fail.
    waiting = plan_stop(robot, spline, collision, heard + node.param('reaction_margin')
                        + node.reaction_time, contact_in(profile, clearance), 0.01, clearance,
                        profile=profile)
    assert waiting.rest_clearance < 0.0, waiting.rest_clearance


def test_an_obstacle_before_the_route_starts_is_checked(loop, robot):
    """
    An obstacle on the motion the robot runs before a route's splice is checked, and stopped for.

    The route test's set-up (the robot at ``ROUTE_TIME_SCALE``, the route on the wire long
    before its splice). Once the route is sent, a 1 cm sphere appears on the stop's motion
    between now and the splice, clear of the route and of the robot. Red team: only the route
    was checked ("kept, no replan needed") and the robot drove 4 mm into the sphere, 3 runs of
    3. Now the stop is replaced by one that rests clear of it.
    """
    for _ in range(loop.planner.planning_time.window):
        loop.planner.planning_time.add(ROUTE_REPLAN_S, 'route')
    loop.robot_node.set_parameters([Parameter('time_scale', value=ROUTE_TIME_SCALE)])
    try:
        request = scene()
        place_robot(loop, robot.inverse_kinematics(
            np.asarray(request['waypoints']['cartesian'][0])))
        request['request_id'] = rid = 'before-route'
        n_rep, states_from = len(loop.reports), len(loop.states)
        loop.request_pub.publish(String(data=json.dumps(request)))
        assert wait_for(lambda: any(r.get('request_id') == rid for r in loop.reports[n_rep:]),
                        60)
        first = next(r for r in loop.reports[n_rep:] if r.get('request_id') == rid)
        assert first['status'] == 'OK', first['message']
        start_ns = first['start_time_ns']
        assert wait_sim(loop, start_ns - int(0.25e9))
        blocking = sphere_at(robot, old_spline(first), 1.1)
        loop.obstacle_pub.publish(obstacle_markers([blocking], ns='route'))
        mine = lambda: [r for r in loop.reports[n_rep:]   # noqa: E731
                        if r.get('request_id') == rid]
        assert wait_for(lambda: loop.planner.executing is not None
                        and loop.planner.executing.kind == 'route', 30), \
            [r['message'] for r in mine()]
        with loop.planner._lock:
            route = loop.planner.executing
            stop = route.previous
        assert stop is not None and stop.kind == 'stop'
        now_ns = loop.robot_node.sim_now_ns()
        assert route.start_ns - now_ns > int(0.4e9)                # the splice is ahead
        # A point of the stop's motion between now and the splice, clear of the route.
        route_q = route.trajectory.evaluate(np.linspace(
            0.0, float(route.trajectory.duration[0]), 400)[None], 0)[0, 0]
        with loop.robot_node.lock:
            here = loop.robot_node.state.q.copy()
        sphere = None
        # In the stop's own time, at least 0.3 s (sim) from now, before the route's splice.
        earliest = max(0.0, (now_ns - stop.start_ns) * 1e-9) + 0.3
        for tau in np.linspace(earliest, (route.start_ns - stop.start_ns) * 1e-9 - 0.05, 12):
            q_tau = stop.trajectory.evaluate(np.array([[tau]]), 0)[0, 0, 0]
            candidate = {'type': 'sphere', 'radius': 0.01,
                         'position': robot.tool_position(q_tau).tolist()}
            model = CollisionModel(robot, [obstacle_from_dict(candidate)])
            if model.clearance(route_q).min() > 0.012 and model.clearance(here[None])[0] > 0.02:
                sphere = candidate
                break
        assert sphere is not None, 'no place for the sphere in this set-up'
        n_traj = len(loop.received)
        loop.obstacle_pub.publish(obstacle_markers([sphere], ns='before'))
        assert wait_for(lambda: any(r.get('replan', {}).get('before_the_next')
                                    for r in mine()), 30), [r['message'] for r in mine()]
        assert wait_for(lambda: len(loop.received) > n_traj, 10)  # the new stop
        assert wait_for(lambda: loop.robot_node.active is None
                        and loop.robot_node.pending is None, 120)
        now_ns = loop.robot_node.sim_now_ns()
        assert wait_for(lambda: time_to_ns(loop.states[-1].header.stamp) >= now_ns, 10)
        measured = np.array([list(m.position) for m in loop.states[states_from:]])
        model = CollisionModel(robot, [obstacle_from_dict(sphere)])
        assert model.clearance(measured).min() >= 0.0
    finally:
        loop.robot_node.set_parameters([Parameter('time_scale', value=OBSTACLE_TIME_SCALE)])
        loop.obstacle_pub.publish(MarkerArray(markers=[Marker(action=Marker.DELETEALL)]))
        assert wait_for(lambda: not loop.planner.queue.active(), 60)


def test_the_request_obstacles_keep_room_for_the_tracking_error(loop, robot):
    """
    The measured motion stays outside the request's own obstacles, by most of the margin.

    Red team: scene 1022 from where its trial left the robot, planned at clearance 0 from
    the request's obstacles, came 0.46 mm to sphere o0 and the measured joint states went
    2.19 mm into it (the tracking error). The node plans with ``safety_margin`` (1 cm): the
    report says every obstacle got it, and the measured states keep at least half of it
    from each obstacle as given (FCL on the links).
    """
    from test_safety_margin import GRAZED
    start_q = [1.0808570808959324, 0.40422815156331415, 0.11909889114610404,
               -1.5707963267948966, 0.0]
    request = {'request_id': 'tracking-room', 'obstacles': GRAZED['obstacles'],
               'waypoints': dict(GRAZED['waypoints'],
                                 cartesian=GRAZED['waypoints']['cartesian'][1:])}
    margin = float(loop.planner.param('safety_margin'))    # the node's default
    assert margin > 0
    loop.obstacle_pub.publish(MarkerArray(markers=[Marker(action=Marker.DELETEALL)]))
    assert wait_for(lambda: not loop.planner.obstacles, 10)
    place_robot(loop, start_q)
    n_rep, states_from = len(loop.reports), len(loop.states)
    loop.request_pub.publish(String(data=json.dumps(request)))
    assert wait_for(lambda: any(r.get('request_id') == 'tracking-room'
                                for r in loop.reports[n_rep:]), 60)
    report = next(r for r in loop.reports[n_rep:] if r.get('request_id') == 'tracking-room')
    assert report['status'] == 'OK', report['message']
    assert report['start']['transfer'] and report['safety_margins_m'] == [margin] * 3
    wait_until_run(loop, report['start_time_ns'])
    now_ns = loop.robot_node.sim_now_ns()
    assert wait_for(lambda: time_to_ns(loop.states[-1].header.stamp) >= now_ns, 10)
    measured = np.array([list(m.position) for m in loop.states[states_from:]
                         if time_to_ns(m.header.stamp) >= report['start_time_ns']])
    gaps = [float(CollisionModel(robot, [obstacle_from_dict(o)]).clearance(measured).min())
            for o in request['obstacles']]
    RESULTS['tracking room: measured clearance per obstacle [m]'] = np.round(gaps, 4).tolist()
    assert min(gaps) >= 0.5 * margin, gaps
