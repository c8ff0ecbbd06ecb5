"""
Robustness of the running nodes: wire fuzzing, soak, faults and concurrency (issue 8).

Short versions here; the long runs are ``bench/fuzz_wire.py`` and ``bench/soak.py``.
"""
import json
import os
import random
import subprocess
import sys
import time

import numpy as np
import pytest
from std_msgs.msg import String

from rpc_planning.ros.testing import Harness, fuzz_messages, load_scenario, planner_alone, \
    publish_scene, rss_kib, send, wait_for

pytestmark = pytest.mark.ros


@pytest.fixture(scope='module')
def harness():
    h = Harness(planner_alone)
    yield h
    h.close()


def responsive(h):
    scenario = load_scenario('case3_cube')
    publish_scene(h, scenario, h.nodes[0])     # DELETEALL first: the fuzz markers go
    response = h.call(h.plan_client, timeout=30)
    return json.loads(response.message)['status'] == 'OK'


def test_wire_fuzz_each_answered_and_still_serving(harness):
    rng = random.Random(8)
    for family, kind, payload in fuzz_messages(rng):
        n = len(harness.reports)
        send(harness, kind, payload)
        assert wait_for(lambda: len(harness.reports) > n, 30), family
        report = harness.reports[-1]
        assert report['error_code'] == -100 and report['message'], (family, report)
    assert responsive(harness)


def test_memory_does_not_grow_under_fuzz(harness):
    rng = random.Random(9)
    sizes = []
    for round_ in range(6):
        for family, kind, payload in fuzz_messages(rng, big=False):
            n = len(harness.reports)
            send(harness, kind, payload)
            wait_for(lambda: len(harness.reports) > n, 30)
        harness.reports.clear()
        sizes.append(rss_kib())
    # After the first round has warmed the caches, resident memory stays flat (< 10 %).
    assert max(sizes[1:]) <= 1.10 * sizes[1], sizes
    assert responsive(harness)


def test_short_soak(harness):
    scenes = [f'case{c}_{o}' for c in (1, 2, 3) for o in ('cylinder', 'sphere', 'cube')]
    latencies, failures = [], []
    for k in range(27):
        s = load_scenario(scenes[k % 9])
        publish_scene(harness, s, harness.nodes[0])
        t0 = time.monotonic()
        response = harness.call(harness.plan_client, timeout=60)
        latencies.append(time.monotonic() - t0)
        summary = json.loads(response.message)
        failures.append(summary) if summary['status'] != 'OK' else None
    assert not failures, failures
    assert np.median(latencies) < 2.0


def test_two_clients_concurrently_and_independent_cancel(harness):
    a = load_scenario('case2_cube')
    b = load_scenario('case3_sphere')
    a['request_id'], b['request_id'] = 'client-a', 'client-b'
    harness.request_pub.publish(String(data=json.dumps(a)))
    harness.request_pub.publish(String(data=json.dumps(b)))
    assert wait_for(lambda: {'client-a', 'client-b'} <= {r.get('request_id') for r in
                                                          harness.reports if r['status'] == 'OK'},
                    60)
    ok = {r['request_id']: r for r in harness.reports if r.get('request_id') in
          ('client-a', 'client-b') and r['status'] == 'OK'}
    # Each answer is the plan of its own request.
    np.testing.assert_allclose(ok['client-a']['path']['points'][0],
                               a['waypoints']['cartesian'][0], atol=1e-12)
    np.testing.assert_allclose(ok['client-b']['path']['points'][0],
                               b['waypoints']['cartesian'][0], atol=1e-12)
    # Cancelling one leaves the other alone.
    slow = load_scenario('t5')
    slow['options'].update(algorithm='fma', iterations=100000, tol_cov=1e-12)
    slow['request_id'] = 'client-slow'
    fast = load_scenario('case1_sphere')
    fast['request_id'] = 'client-fast'
    harness.request_pub.publish(String(data=json.dumps(slow)))
    assert wait_for(lambda: (lambda j: j is not None and j.started_at is not None)(
        harness.nodes[0].queue.find(('request', 'client-slow'))), 30)
    harness.request_pub.publish(String(data=json.dumps(fast)))
    harness.request_pub.publish(String(data=json.dumps({'request_id': 'client-slow',
                                                        'cancel': True})))
    assert wait_for(lambda: any(r.get('request_id') == 'client-slow' and
                                r['status'] == 'CANCELED' for r in harness.reports), 30)
    assert wait_for(lambda: any(r.get('request_id') == 'client-fast' and r['status'] == 'OK'
                                for r in harness.reports), 60)


def test_burst_of_requests_every_one_reported(harness):
    """
    Check that every request of a burst is reported.

    Issue 14: of a burst of 20 plan_requests, 10 were never planned nor reported, and a
    cancel of one of them answered "no plan in progress".
    """
    node = harness.nodes[0]
    burst_pub = harness.client.create_publisher(String, 'plan_request', 100)
    assert wait_for(lambda: burst_pub.get_subscription_count() > 0, 10)
    original = node.queue.max_pending
    node.queue.max_pending = 6
    ids = [f'burst-{k}' for k in range(20)]
    try:
        slow = load_scenario('t5')
        slow['options'].update(algorithm='fma', iterations=100000, tol_cov=1e-12)
        for k, rid in enumerate(ids):
            request = dict(slow, request_id=rid)
            if k % 5 == 4:
                request['waypoints'] = {'joint': [[0, 0, 0, 0, 0]]}   # invalid
            burst_pub.publish(String(data=json.dumps(request)))
        # A cancel of a queued (not yet started) request finds it.
        burst_pub.publish(String(data=json.dumps({'request_id': 'burst-3', 'cancel': True})))

        def reported():
            return {r.get('request_id') for r in harness.reports}

        def settled():   # every request reported, or still queued or planning
            waiting = {j.key[1] for j in node.queue.active()}
            return reported() | waiting >= set(ids)
        assert wait_for(settled, 30)
        assert wait_for(lambda: 'burst-3' in reported(), 30)
        harness.call(harness.cancel_client)    # stop the long ones still queued or planning
        assert wait_for(lambda: reported() >= set(ids), 60), set(ids) - reported()
    finally:
        node.queue.max_pending = original
        harness.destroy(burst_pub)
    statuses = {}
    for r in harness.reports:
        if r.get('request_id') in ids:
            statuses.setdefault(r['request_id'], []).append(r['status'])
    assert all(len(v) == 1 for v in statuses.values()), statuses     # one report each
    flat = [v[0] for v in statuses.values()]
    assert flat.count('INVALID_INPUT') == 4, statuses
    # The two that planned end CANCELED (or OK, if their 30 s budget ran out first).
    assert 'QUEUE_FULL' in flat and set(flat) <= {'INVALID_INPUT', 'QUEUE_FULL', 'CANCELED', 'OK'}
    assert statuses['burst-3'] == ['CANCELED']
    full = [r for r in harness.reports if r['status'] == 'QUEUE_FULL'][0]
    assert full['error_code'] == -102 and 'max_queued_requests' in full['message']


def cpu_seconds(pid):
    """User + system CPU time of a process, from /proc (a condition to wait on)."""
    with open(f'/proc/{pid}/stat', encoding='ascii') as stream:
        fields = stream.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def test_planner_killed_mid_plan_then_restarted(tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str((int(os.environ.get('ROS_DOMAIN_ID', '5')) + 20)
                                              % 101 + 1))
    code = f"""
import json, sys, subprocess, os, signal
sys.path.insert(0, {os.path.dirname(__file__)!r})
from rpc_planning.ros.testing import (Harness, call_until_answered, load_scenario,
                                      publish_scene, wait_for)
from test_robustness import cpu_seconds
from std_srvs.srv import Trigger
def start():
    return subprocess.Popen([sys.executable, '-m', 'rpc_planning.ros.planner_node', '--ros-args',
                             '-p', 'algorithm:=fma', '-p', 'iterations:=100000',
                             '-p', 'tol_cov:=1e-9', '-p', 'start:=first_waypoint'])
node = start()
h = Harness()
try:
    s = load_scenario('case1_cube')
    assert h.plan_client.wait_for_service(timeout_sec=30)
    publish_scene(h, s)
    assert wait_for(lambda: h.waypoint_pub.get_subscription_count() > 0, 30)
    # The latched scene has arrived when ~/plan no longer answers "no waypoints yet"; the
    # first call that plans is the one that is killed.
    future = None
    while future is None:
        cpu0 = cpu_seconds(node.pid)
        candidate = h.plan_client.call_async(Trigger.Request())
        # Mid-plan: the node spends a second of CPU on this call (a condition, no sleep).
        busy = wait_for(lambda: candidate.done() or cpu_seconds(node.pid) > cpu0 + 1.0, 60)
        assert busy
        if not candidate.done():
            future = candidate
    node.send_signal(signal.SIGKILL); node.wait()
    timed_out = not wait_for(future.done, 5.0)
    print('TIMEOUT', timed_out, flush=True)
    node = subprocess.Popen([sys.executable, '-m', 'rpc_planning.ros.planner_node',
                             '--ros-args', '-p', 'start:=first_waypoint'])
    # The killed server can still be in the graph: retry until the new node answers, and
    # until it has the latched (transient local) obstacles and waypoints by itself.
    answer = None
    for _ in range(50):
        answer = call_until_answered(h.plan_client, per_call=30.0, total=60.0)
        if answer is not None and 'no waypoints' not in answer.message:
            break
    print('RESTARTED', answer is not None and json.loads(answer.message)['status'], flush=True)
finally:
    node.send_signal(signal.SIGINT)
    node.wait(timeout=20)
    h.close()
"""
    out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True, text=True,
                         timeout=240)
    assert 'TIMEOUT True' in out.stdout, out.stdout + out.stderr
    assert 'RESTARTED OK' in out.stdout, out.stdout + out.stderr


def test_stale_trajectory_mid_execution_is_rejected_and_current_continues(robot):
    from rpc_planning.ros.testing import Harness as H
    from rpc_planning.core.planning.pipeline import plan
    from rpc_planning.ros.conversions import ns_to_time, trajectory_message
    from rpc_planning.ros.mock_robot_node import MockRobotNode
    import yaml
    from rpc_planning.core.io import scenarios as rpc_io
    from trajectory_msgs.msg import JointTrajectory
    from rpc_planning.ros.planner_node import LATCHED
    # A domain of its own: the module's planner (same domain otherwise) delivers its last
    # latched trajectory to this robot, whose refusal ("... in the past") raced this test's.
    h = H(lambda ctx: MockRobotNode(context=ctx), domain_offset=50)
    try:
        pub = h.client.create_publisher(JointTrajectory, 'joint_trajectory', LATCHED)
        with open(rpc_io.scenario_path('t5'), encoding='utf-8') as stream:
            result = plan(yaml.safe_load(stream), robot)
        node = h.nodes[0]
        with node.lock:
            t_now = node.state.t
            node.state = node.sim.initial_state(result.trajectory['positions'][0])
            node.state.t = t_now
            node.hold = node.state.q.copy()   # else the start is a jump, and refused
        pub.publish(trajectory_message(robot, result.spline, 0.01))
        assert wait_for(lambda: node.active is not None, 10)
        # Half a second into the motion, in sim time (no sleep).
        assert wait_for(lambda: node.active is not None and
                        node.state.t - node.active['start_s'] > 0.5, 30)
        with node.lock:
            active = node.active
            stale = node.sim_now_ns() - 200_000_000
        n = len(node.rejections)
        pub.publish(trajectory_message(robot, result.spline, 0.01, stamp=ns_to_time(stale)))
        # Refused: as in joint_trajectory_controller, a stamp in the past that has not ended
        # joins its own timeline, and its point at the stamp (its first) is 0.2 s of motion
        # away from the reference there, beyond start_tolerance. (With the module's planner in
        # the same domain, its ended latched trajectory's "in the past" refusal used to be
        # taken for this one.)
        assert wait_for(lambda: len(node.rejections) > n, 30)
        assert any(words in node.rejections[n] for words in ('in the past', 'first point')), \
            node.rejections[n]
        with node.lock:
            assert node.active is active and node.pending is None
            log = np.array(active['log']['q_ref'])
        # The reference keeps running smoothly: no jump between consecutive control periods.
        assert np.abs(np.diff(log, axis=0)).max() < 0.01
    finally:
        h.close()


def test_harness_stops_its_spin_thread_before_the_executor():
    """
    Nothing spins while the harness destroys an entity or the executor (node_main.SpinThread).

    rclpy's Executor.shutdown() destroys its guard condition, and destroy_publisher /
    destroy_subscription the entity's event handlers, under a thread that may be building
    its wait set from them; that thread died ("'NoneType' object has no attribute 'handle'",
    InvalidHandle). Destroying or shutting down under the spinning thread, as the harness and
    three tests did, fails here; after a destroy the harness spins again (a message arrives).
    """
    h = Harness(domain_offset=61)
    alive = []
    for owner, name in ((h.executor, 'shutdown'), (h.client, 'destroy_publisher')):
        original = getattr(owner, name)

        def recording(*args, _original=original, _name=name, **kwargs):
            alive.append((_name, h.spinner.thread.is_alive()))
            return _original(*args, **kwargs)

        setattr(owner, name, recording)
    received = []
    h.client.create_subscription(String, 'spin_check', received.append, 10)
    pub = h.client.create_publisher(String, 'spin_check', 10)
    h.destroy(pub)
    other = h.client.create_publisher(String, 'spin_check', 10)
    assert wait_for(lambda: other.get_subscription_count() > 0, 10)
    other.publish(String(data='after destroy'))
    assert wait_for(lambda: received, 10), 'the harness stopped spinning after destroy()'
    h.close()
    # destroy(), then close(): shutdown and the client's own destroy_node (its publishers).
    assert alive[0] == ('destroy_publisher', False) and ('shutdown', False) in alive, alive
    assert not any(spinning for _, spinning in alive), alive
