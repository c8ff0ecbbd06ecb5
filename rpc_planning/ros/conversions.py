"""Message <-> core conversions for the nodes (no logic beyond the mapping and its checks)."""
import math
from typing import NamedTuple, Optional

import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, Pose, PoseStamped
from nav_msgs.msg import Path
from std_msgs.msg import ColorRGBA
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from rpc_planning.core.errors import InvalidInputError
from rpc_planning.core.model.rotations import quaternion_to_matrix
from rpc_planning.core.planning.verify import published_points, sample_times

BASE_FRAME = 'rpc_base'
ORIENTATION_TOLERANCE = 1e-6   # |x|, |y|, |z| of a unit quaternion read as the identity
MAX_POSES = 64                 # waypoints per PoseArray, as the request schema


def seconds_to_duration(seconds):
    # Round the total to whole nanoseconds first: splitting before rounding turned
    # 1.9999999999 s into 1 s + (1e9 ns mod 1e9) = 1 s, a time that jumps back (issue 14).
    total_ns = int(round(seconds * 1e9))
    return Duration(sec=total_ns // 1000000000, nanosec=total_ns % 1000000000)


def duration_to_seconds(duration):
    return duration.sec + duration.nanosec * 1e-9


def time_to_ns(stamp):
    return stamp.sec * 1000000000 + stamp.nanosec


def ns_to_time(ns):
    return Time(sec=int(ns // 1000000000), nanosec=int(ns % 1000000000))


def _check_frame(frame_id, what):
    if frame_id not in ('', BASE_FRAME):
        raise InvalidInputError(f'{what} is in frame {frame_id!r}; send it in {BASE_FRAME!r} '
                                '(no TF lookup is done)')


def _finite(values, what):
    if not all(math.isfinite(v) for v in values):
        raise InvalidInputError(f'{what} contains NaN or infinite values')


def marker_to_obstacle_dict(marker):
    """One CUBE/SPHERE/CYLINDER marker -> an obstacle entry of the request format."""
    ident = f'{marker.ns}/{marker.id}'
    _check_frame(marker.header.frame_id, f'marker {ident}')
    p, o, s = marker.pose.position, marker.pose.orientation, marker.scale
    _finite((p.x, p.y, p.z, o.x, o.y, o.z, o.w, s.x, s.y, s.z), f'marker {ident}')
    # Float noise up to 1e-6 (of the normalised quaternion) is the identity; a zero
    # quaternion is read as the identity, as RViz does.
    norm = math.sqrt(o.x * o.x + o.y * o.y + o.z * o.z + o.w * o.w) or 1.0
    if max(abs(o.x), abs(o.y), abs(o.z)) / norm > ORIENTATION_TOLERANCE:
        raise InvalidInputError(f'marker {ident}: rotated obstacles are not supported '
                                f'(orientation {(o.x, o.y, o.z, o.w)}); send an identity '
                                'orientation (vertical cylinders, axis-aligned boxes)')
    position = [p.x, p.y, p.z]
    if marker.type == Marker.SPHERE:
        if not (abs(s.x - s.y) < 1e-9 and abs(s.x - s.z) < 1e-9):
            raise InvalidInputError(f'marker {ident}: a SPHERE needs equal scale x, y, z '
                                    '(its diameter)')
        return {'id': ident, 'type': 'sphere', 'radius': s.x / 2, 'position': position}
    if marker.type == Marker.CYLINDER:
        if abs(s.x - s.y) > 1e-9:
            raise InvalidInputError(f'marker {ident}: a CYLINDER needs scale x = y (diameter)')
        return {'id': ident, 'type': 'cylinder', 'radius': s.x / 2, 'height': s.z,
                'position': position}
    if marker.type == Marker.CUBE:
        if abs(s.x - s.y) < 1e-12 and abs(s.x - s.z) < 1e-12:
            return {'id': ident, 'type': 'cube', 'edge': s.x, 'position': position}
        return {'id': ident, 'type': 'box', 'size': [s.x, s.y, s.z], 'position': position}
    raise InvalidInputError(f'marker {ident}: type {marker.type} is not an obstacle; use CUBE '
                            f'({Marker.CUBE}), SPHERE ({Marker.SPHERE}) or CYLINDER '
                            f'({Marker.CYLINDER})')


def apply_marker_array(store, msg, validate, unreadable=None):
    """
    Apply ADD/MODIFY, DELETE and DELETEALL of a MarkerArray to ``store`` (ns/id -> dict).

    ``validate(entry)`` raises InvalidInputError for a bad obstacle. Returns the list of
    error messages; good markers are applied even when others in the array are bad. A bad
    ADD never silently drops out of the scene: its old entry is removed from ``store`` and
    the reason is kept in ``unreadable`` (ns/id -> message) until the marker is sent again
    readable, deleted or cleared, and the planner refuses to plan meanwhile.
    """
    errors = []
    unreadable = {} if unreadable is None else unreadable
    for marker in msg.markers:
        ident = f'{marker.ns}/{marker.id}'
        if marker.action == Marker.DELETEALL:
            store.clear()
            unreadable.clear()
        elif marker.action == Marker.DELETE:
            store.pop(ident, None)
            unreadable.pop(ident, None)
        elif marker.action == Marker.ADD:   # ADD == MODIFY == 0
            try:
                entry = marker_to_obstacle_dict(marker)
                validate(entry)
                store[ident] = entry
                unreadable.pop(ident, None)
            except InvalidInputError as exc:
                store.pop(ident, None)
                unreadable[ident] = str(exc)
                errors.append(str(exc))
        else:
            store.pop(ident, None)
            unreadable[ident] = f'marker {ident}: unknown action {marker.action}'
            errors.append(unreadable[ident])
    return errors


def pose_array_to_waypoints(msg, robot, default_tool_angles):
    """
    PoseArray -> the request's ``waypoints`` entry.

    All orientations zero (the "default tool orientation" convention): Cartesian waypoints
    with the default tool angles, so the path planner runs around obstacles. Otherwise every
    pose is solved by inverse kinematics and sent as joint waypoints.
    """
    _check_frame(msg.header.frame_id, 'the waypoints PoseArray')
    if len(msg.poses) < 2:
        raise InvalidInputError(f'waypoints need at least a start and a goal; got '
                                f'{len(msg.poses)} pose(s)')
    if len(msg.poses) > MAX_POSES:
        raise InvalidInputError(f'waypoints: {len(msg.poses)} poses; at most {MAX_POSES} are '
                                'accepted (as in plan_request)')
    positions, rotations = [], []
    for i, pose in enumerate(msg.poses):
        p, o = pose.position, pose.orientation
        _finite((p.x, p.y, p.z, o.x, o.y, o.z, o.w), f'waypoint {i}')
        positions.append([p.x, p.y, p.z])
        rotations.append(quaternion_to_matrix((o.x, o.y, o.z, o.w)))
    if all(r is None for r in rotations):
        return {'cartesian': positions, 'tool_angles': list(default_tool_angles)}
    joints = []
    for i, (pos, rot) in enumerate(zip(positions, rotations)):
        if rot is None:
            q = robot.inverse_kinematics(np.array(pos), tool_angles=default_tool_angles)
        else:
            pose = np.eye(4)
            pose[:3, :3], pose[:3, 3] = rot, pos
            q = robot.inverse_kinematics(pose)
        joints.append(q.tolist())
    return {'joint': joints}


def trajectory_message(robot, spline, sample_period, stamp=None, points=None):
    """
    JointTrajectory of a planned spline on the one grid (core.planning.verify).

    The points are :func:`verify.published_points`, the same samples the final check and the
    report use: ``time_from_start`` strictly increases, the last point is the end of the
    motion at rest. ``points``: those samples as the final check had them
    (``PlanResult.points``); used when they are on this grid, evaluated again otherwise.
    """
    if points is None or not np.array_equal(
            points.t, sample_times(float(spline.duration[0]), float(sample_period))):
        points = published_points(robot, spline, sample_period)
    msg = JointTrajectory()
    msg.header.frame_id = BASE_FRAME
    if stamp is not None:
        msg.header.stamp = stamp
    msg.joint_names = list(robot.joint_names)
    for k in range(points.t.size):
        point = JointTrajectoryPoint()
        point.positions = points.positions[k].tolist()
        point.velocities = points.velocities[k].tolist()
        point.accelerations = points.accelerations[k].tolist()
        point.effort = points.efforts[k].tolist()
        point.time_from_start = seconds_to_duration(float(points.t[k]))
        msg.points.append(point)
    return msg


def path_message(points, stamp):
    msg = Path()
    msg.header.frame_id = BASE_FRAME
    msg.header.stamp = stamp
    for p in points:
        pose = PoseStamped()
        pose.header = msg.header
        pose.pose = Pose()
        pose.pose.position = Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))
        pose.pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg


def _color(r, g, b, a=1.0):
    return ColorRGBA(r=float(r), g=float(g), b=float(b), a=float(a))


def planning_markers(obstacles, regions, path_points, tool_trace, stamp):
    """MarkerArray: obstacles, their collision regions, the path and the tool-tip trace."""
    out = MarkerArray()
    clear = Marker(action=Marker.DELETEALL)
    clear.header.frame_id = BASE_FRAME
    out.markers.append(clear)

    def base(ns, ident, kind):
        m = Marker(ns=ns, id=ident, type=kind, action=Marker.ADD)
        m.header.frame_id = BASE_FRAME
        m.header.stamp = stamp
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = 0.005
        return m

    for i, obs in enumerate(obstacles):
        kind = {'sphere': Marker.SPHERE, 'cylinder': Marker.CYLINDER}.get(obs.kind, Marker.CUBE)
        m = base('obstacles', i, kind)
        m.pose.position = Point(x=float(obs.position[0]), y=float(obs.position[1]),
                                z=float(obs.position[2]))
        m.scale.x, m.scale.y, m.scale.z = (float(v) for v in obs.size)
        m.color = _color(0.8, 0.2, 0.2, 0.6)
        out.markers.append(m)
    for i, reg in enumerate(regions):
        # The bounding parabola in the horizontal plane through the obstacle centre.
        m = base('collision_regions', i, Marker.LINE_STRIP)
        c = reg.obstacle.position
        e_y = np.array([c[0], c[1], 0.0]) / reg.distance
        e_x = np.array([e_y[1], -e_y[0], 0.0])
        x = np.linspace(-0.15, 0.15, 41)
        y = reg.vertex_distance + x ** 2 / (4 * reg.focal_length)
        for xi, yi in zip(x, y):
            p = xi * e_x + yi * e_y
            m.points.append(Point(x=float(p[0]), y=float(p[1]), z=float(c[2])))
        m.color = _color(1.0, 0.6, 0.0, 0.9)
        out.markers.append(m)
    if path_points is not None and len(path_points):
        line = base('path', 0, Marker.LINE_STRIP)
        dots = base('path', 1, Marker.SPHERE_LIST)
        dots.scale.x = dots.scale.y = dots.scale.z = 0.015
        for p in path_points:
            pt = Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))
            line.points.append(pt)
            dots.points.append(pt)
        line.color = dots.color = _color(0.1, 0.4, 1.0)
        out.markers.extend([line, dots])
    if tool_trace is not None and len(tool_trace):
        trace = base('tool_trace', 0, Marker.LINE_STRIP)
        for p in tool_trace:
            trace.points.append(Point(x=float(p[0]), y=float(p[1]), z=float(p[2])))
        trace.color = _color(0.1, 0.8, 0.2)
        out.markers.append(trace)
    return out


def obstacles_to_markers(obstacles, ns='scene'):
    """Request-format obstacle dicts -> the MarkerArray the planner subscribes to."""
    msg = MarkerArray()
    for i, obs in enumerate(obstacles):
        m = Marker(ns=ns, id=i, action=Marker.ADD)
        m.header.frame_id = BASE_FRAME
        m.pose.position = Point(x=float(obs['position'][0]), y=float(obs['position'][1]),
                                z=float(obs['position'][2]))
        m.pose.orientation.w = 1.0
        if obs['type'] == 'cube':
            m.type = Marker.CUBE
            m.scale.x = m.scale.y = m.scale.z = float(obs['edge'])
        elif obs['type'] == 'box':
            m.type = Marker.CUBE
            m.scale.x, m.scale.y, m.scale.z = (float(v) for v in obs['size'])
        elif obs['type'] == 'sphere':
            m.type = Marker.SPHERE
            m.scale.x = m.scale.y = m.scale.z = 2 * float(obs['radius'])
        else:
            m.type = Marker.CYLINDER
            m.scale.x = m.scale.y = 2 * float(obs['radius'])
            m.scale.z = float(obs['height'])
        msg.markers.append(m)
    return msg


def points_to_pose_array(points):
    """Tool-tip points -> PoseArray with zero quaternions (default tool orientation)."""
    from geometry_msgs.msg import PoseArray
    msg = PoseArray()
    msg.header.frame_id = BASE_FRAME
    for p in points:
        pose = Pose()
        pose.position = Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))
        pose.orientation.w = 0.0
        msg.poses.append(pose)
    return msg


class TrajectoryRejected(InvalidInputError):
    """A JointTrajectory that joint_trajectory_controller would refuse; the message says why."""


class TrajectorySamples(NamedTuple):
    """
    A JointTrajectory as arrays in the robot's joint order.

    ``start_ns`` is None for "start now" (header stamp zero); ``t`` (n,), the others (n, 5),
    velocities and accelerations zero and ``effort`` None when the message leaves them empty.
    """

    start_ns: Optional[int]
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    effort: Optional[np.ndarray]


def joint_trajectory_to_samples(msg, joint_names, now_ns):
    """
    JointTrajectory -> :class:`TrajectorySamples`, checked as joint_trajectory_controller does.

    Raises :class:`TrajectoryRejected` for mismatched joint names, no points, non-increasing
    ``time_from_start``, wrongly sized or non-finite fields, or a header stamp in the past
    (more than 1 ms before ``now_ns``).
    """
    names = list(msg.joint_names)
    if sorted(names) != sorted(joint_names) or len(set(names)) != len(names):
        raise TrajectoryRejected(f'joint names {names} do not match {list(joint_names)}')
    if not msg.points:
        raise TrajectoryRejected('trajectory has no points')
    order = [names.index(n) for n in joint_names]
    t = np.array([duration_to_seconds(p.time_from_start) for p in msg.points])
    if np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0))
        raise TrajectoryRejected(f'time_from_start must strictly increase (points {k} and '
                                 f'{k + 1}: {t[k]:.6f} s, {t[k + 1]:.6f} s)')
    fields = {}
    for field in ('positions', 'velocities', 'accelerations', 'effort'):
        sizes = {len(getattr(p, field)) for p in msg.points}
        if field == 'positions' and sizes != {len(names)}:
            raise TrajectoryRejected(f'every point needs {len(names)} positions')
        if sizes not in ({0}, {len(names)}):
            raise TrajectoryRejected(f'{field} must be empty or have {len(names)} values in '
                                     'every point')
        if sizes == {0}:
            fields[field] = None
            continue
        values = np.array([getattr(p, field) for p in msg.points], dtype=float)[:, order]
        if not np.all(np.isfinite(values)):
            raise TrajectoryRejected(f'{field} contain NaN or infinite values')
        fields[field] = values
    stamp = time_to_ns(msg.header.stamp)
    if stamp == 0:
        start = None
    else:
        # As joint_trajectory_controller: a start in the past is sampled at "now" (a late
        # message joins its own timeline); only a trajectory that has already ended is refused.
        if stamp + int(t[-1] * 1e9) < now_ns - 1_000_000:   # 1 ms of slack for transport
            raise TrajectoryRejected(f'header stamp is {(now_ns - stamp) * 1e-9:.3f} s in the '
                                     'past and the trajectory has ended; send stamp 0 to start '
                                     'now, or a future time')
        start = stamp
    zeros = np.zeros_like(fields['positions'])
    return TrajectorySamples(
        start, t, fields['positions'],
        zeros if fields['velocities'] is None else fields['velocities'],
        zeros if fields['accelerations'] is None else fields['accelerations'],
        fields['effort'])
