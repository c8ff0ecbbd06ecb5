"""
``rpc-demo [--scenario NAME] [--out DIR]``: the closed loop, recorded, then reported.

Planner, mock robot and recorder run in this one process on one executor (launch-free).
The demo publishes the scenario's obstacles and waypoints (default: thesis case 1 with the
cube), calls ``~/plan``, lets the robot execute, moves to P0 of Table 6.16 and runs T5 through
``plan_request``, then finishes the recording and writes the report.
"""
import argparse
import json
import os
import shutil
import sys
import time

import numpy as np


def _wait(predicate, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def run_demo(scenario='case1_cube', out='out', then_t5=True, log=print):
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    import rclpy
    import yaml
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.node import Node
    from std_msgs.msg import String
    from std_srvs.srv import Trigger

    from rpc_planning.core.io import scenarios as rpc_io
    from rpc_planning.core.io.report import write_report
    from rpc_planning.core.model.robot import RpcRobot
    from rpc_planning.ros.mock_robot_node import MockRobotNode
    from rpc_planning.ros.node_main import SpinThread
    from rpc_planning.ros.planner_node import LATCHED, PlannerNode
    from rpc_planning.ros.recorder_node import RecorderNode
    from geometry_msgs.msg import PoseArray
    from visualization_msgs.msg import MarkerArray
    from rpc_planning.ros.conversions import obstacles_to_markers, points_to_pose_array

    with open(rpc_io.scenario_path(scenario), encoding='utf-8') as stream:
        request = yaml.safe_load(stream)
    robot = RpcRobot.from_config()
    cartesian = request['waypoints'].get('cartesian')
    q0 = robot.inverse_kinematics(np.asarray(cartesian[0])) if cartesian else \
        np.asarray(request['waypoints']['joint'][0])
    bag_dir = os.path.join(out, 'rpc_demo_bag')
    if os.path.exists(bag_dir):
        shutil.rmtree(bag_dir)
    os.makedirs(out, exist_ok=True)
    context = rclpy.Context()
    rclpy.init(context=context)
    from rclpy.parameter import Parameter
    planner = PlannerNode(context=context)
    robot_node = MockRobotNode(context=context, parameter_overrides=[
        Parameter('initial_configuration', value=q0.tolist())])
    recorder = RecorderNode(output=bag_dir, context=context)
    client = Node('rpc_demo', context=context)
    errors, reports = [], []
    client.create_subscription(String, '/rpc_mock_robot/tracking_error',
                               lambda m: errors.append(json.loads(m.data)), LATCHED)
    client.create_subscription(String, '/rpc_planner/report',
                               lambda m: reports.append(json.loads(m.data)), 20)
    obstacles_pub = client.create_publisher(MarkerArray, 'obstacles', LATCHED)
    waypoints_pub = client.create_publisher(PoseArray, 'waypoints', LATCHED)
    request_pub = client.create_publisher(String, 'plan_request', 10)
    plan_client = client.create_client(Trigger, '/rpc_planner/plan')
    executor = MultiThreadedExecutor(num_threads=6, context=context)
    for node in (planner, robot_node, recorder, client):
        executor.add_node(node)
    spinner = SpinThread(executor)
    summary = {'scenario': scenario, 'plans': [], 'tracking': []}
    try:
        time.sleep(1.0)
        _wait(lambda: planner.joint_state is not None, 120)   # it plans from the robot's state
        obstacles_pub.publish(obstacles_to_markers(request.get('obstacles', [])))
        if cartesian:
            waypoints_pub.publish(points_to_pose_array(cartesian))
        time.sleep(0.5)
        log(f'[demo] planning {scenario} through ~/plan ...')
        assert plan_client.wait_for_service(timeout_sec=10)
        future = plan_client.call_async(Trigger.Request())
        _wait(future.done, 120)
        result = json.loads(future.result().message)
        summary['plans'].append(result)
        log(f"[demo]   {result['status']}: {result['message']} "
            f"(planning {result['timing']['total_s']:.2f} s, motion "
            f"{result.get('motion_time_s') or 0:.2f} s)")
        if result['status'] == 'OK':
            _wait(lambda: len(errors) >= 1, 120)
        if then_t5:
            with open(rpc_io.scenario_path('t5'), encoding='utf-8') as stream:
                t5 = yaml.safe_load(stream)
            with robot_node.lock:
                here = robot_node.state.q.tolist()
            move = {'request_id': 'move_to_P0',
                    'waypoints': {'joint': [here, t5['waypoints']['joint'][0]]},
                    'options': {'algorithm': 'hybrid'}}
            n = len(errors)
            request_pub.publish(String(data=json.dumps(move)))
            _wait(lambda: len(errors) > n, 120)
            t5['request_id'] = 'T5'
            n = len(errors)
            log('[demo] planning T5 (Table 6.16) through plan_request ...')
            request_pub.publish(String(data=json.dumps(t5)))
            _wait(lambda: len(errors) > n, 120)
            keys = ('request_id', 'status', 'message', 'timing', 'objective')
            summary['plans'] += [
                {**{k: r.get(k) for k in keys},
                 'motion_time_s': (r.get('trajectory') or {}).get('motion_time_s')}
                for r in reports if r.get('request_id') in ('T5',)]
        summary['tracking'] = errors
        summary['peaks'] = [r.get('peaks') for r in reports if r.get('status') == 'OK']
        summary['limits'] = next((r.get('limits') for r in reports if r.get('limits')), None)
    finally:
        spinner.stop(timeout=5.0)
        for node in (client, recorder, robot_node, planner):
            node.destroy_node()
        rclpy.shutdown(context=context)
    report = write_report(bag_dir, out)
    summary['mcap'] = recorder.writer.path
    summary['metadata'] = os.path.join(bag_dir, 'metadata.yaml')
    summary['figures'] = report['figures']
    with open(os.path.join(out, 'summary.json'), 'w', encoding='utf-8') as stream:
        json.dump(summary, stream, indent=1)
    return summary


def print_summary(summary):
    print('\n==== rpc-demo summary ====')
    for plan in summary['plans']:
        timing = plan.get('timing') or {}
        print(f"plan {plan.get('request_id') or summary['scenario']}: {plan['status']} - "
              f"{plan['message']}; planning {timing.get('total_s', 0):.2f} s, motion "
              f"{plan.get('motion_time_s') or 0:.3f} s")
    if summary.get('peaks') and summary.get('limits'):
        for peaks in summary['peaks'][-1:]:
            for key in ('velocity', 'acceleration', 'jerk', 'torque'):
                use = np.abs(peaks[key]) / np.asarray(summary['limits'][key]) * 100
                print(f'  peak {key:12s} % of limit: ' + ', '.join(f'{u:5.1f}' for u in use))
    for k, row in enumerate(summary['tracking']):
        print(f'tracking #{k}: max ' + ', '.join(f'{v:.4f}' for v in row['max_abs_error']) +
              ' | mean ' + ', '.join(f'{v:.4f}' for v in row['mean_abs_error']))
    print(f"MCAP:      {summary['mcap']}\nmetadata:  {summary['metadata']}")
    for name, path in summary['figures'].items():
        print(f'figure:    {path} ({name})')


def main(argv=None):
    parser = argparse.ArgumentParser(prog='rpc-demo', description=__doc__)
    parser.add_argument('--scenario', default='case1_cube')
    parser.add_argument('--out', default='out')
    parser.add_argument('--no-t5', action='store_true', help='skip the T5 run')
    args = parser.parse_args(argv)
    started = time.monotonic()
    summary = run_demo(args.scenario, args.out, then_t5=not args.no_t5)
    print_summary(summary)
    print(f'demo wall time: {time.monotonic() - started:.1f} s')
    return 0 if all(p['status'] == 'OK' for p in summary['plans']) else 1


if __name__ == '__main__':
    sys.exit(main())
