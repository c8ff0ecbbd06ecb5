"""
Case generators of the fuzz harness (bench/fuzz_entry_points.py), one per entry point.

Each takes a ``random.Random`` seeded per case (``fuzz_entry_points.case_rng``), so every case
can be replayed alone (``--case K``).
"""
import copy
import functools

import yaml

from rpc_planning.core.io import scenarios as rpc_io

SCENES = ['case1_sphere', 'case2_cube', 'case3_cylinder', 'case1_cube', 'case2_sphere']
SPECIALS = [float('nan'), float('inf'), float('-inf'), 1e300, -1e300, 1e-300, 0.0, -1.0,
            1e6, -1e6, 1e-9, 10 ** 30, -(10 ** 30)]
WRONG_TYPES = ['x', '', [], {}, None, True, False, [1, 2], {'a': 1}]


@functools.lru_cache(maxsize=None)
def _load(name):
    with open(rpc_io.scenario_path(name), encoding='utf-8') as stream:
        return yaml.safe_load(stream)


def load(name):
    """Return a fresh copy of a shipped scenario (parsed once per process)."""
    return copy.deepcopy(_load(name))


def leaves(value, path=()):
    """Every leaf path of a JSON value (lists and dicts are walked)."""
    if isinstance(value, dict):
        for key, item in value.items():
            yield from leaves(item, path + (key,))
        yield path
    elif isinstance(value, list):
        for i, item in enumerate(value):
            yield from leaves(item, path + (i,))
        yield path
    else:
        yield path


def set_path(root, path, value, delete=False):
    """Set (or delete) the leaf at ``path``; returns the root."""
    if not path:
        return value
    target = root
    for key in path[:-1]:
        target = target[key]
    if delete:
        if isinstance(target, dict):
            target.pop(path[-1], None)
        else:
            del target[path[-1]]
    else:
        target[path[-1]] = value
    return root


def get_path(root, path):
    """Return the leaf at ``path``."""
    for key in path:
        root = root[key]
    return root


def mutate_value(rng, old):
    """Return a special number, a wrong type, a scaled or lengthened or a plausible value."""
    roll = rng.random()
    if roll < 0.5:
        return rng.choice(SPECIALS)
    if roll < 0.7:
        # A copy: a later mutation of the same request may write into it (into the shared
        # constant, it made the next cases differ from a replay and once made a cycle).
        return copy.deepcopy(rng.choice(WRONG_TYPES))
    if roll < 0.85 and isinstance(old, (int, float)) and not isinstance(old, bool):
        scale = rng.choice([0.5, 0.9, 1.1, 2.0, 10.0, -1.0, 1e3])
        value = old * scale
        return int(value) if isinstance(old, int) and abs(value) < 1e18 else value
    if roll < 0.93 and isinstance(old, list):
        return old * rng.choice([0, 2, 40]) if old else [old]
    return rng.choice([0.02, 0.5, 5.0, 11, 51, 1001, 100000, -3, 'pso', 'ga', 7, 6])


OPTION_NAMES = ['algorithm', 'degree', 'objective', 'seed', 'population', 'iterations',
                'tol_cov', 'tol_fp', 'n_samples', 'sample_period', 'time_budget_s',
                'step_radius', 'd_rel', 'path_only']


def base_request(rng):
    """Return a shipped scene with 0 to 2 options drawn from their plausible values."""
    request = load(rng.choice(SCENES))
    request['options'] = {'iterations': 30, 'seed': rng.randrange(100)}
    for name in rng.sample(OPTION_NAMES, rng.randrange(0, 3)):
        request['options'][name] = {
            'algorithm': rng.choice(['pso', 'fma', 'ga', 'slsqp', 'hybrid']),
            'degree': rng.choice([5, 7]), 'objective': rng.choice(['force', 'time']),
            'seed': rng.randrange(10), 'population': rng.choice([2, 10, 30]),
            'iterations': rng.choice([1, 10, 30]), 'tol_cov': 1e-3, 'tol_fp': 0.1,
            'n_samples': rng.choice([11, 51, 101]),
            'sample_period': rng.choice([0.001, 0.0097, 0.0204, 0.01, 0.1, 0.5, 1.0]),
            'time_budget_s': rng.choice([0.1, 1.0, 2.0]), 'step_radius': rng.choice([0.05, 0.1]),
            'd_rel': rng.choice([0.0, 0.1]), 'path_only': rng.random() < 0.2}[name]
    return request


def mutated_request(rng, k):
    """Return a plan_request: 1 to 3 leaves mutated, or (35 %) numbers moved <= 20 %."""
    request = base_request(rng)
    if rng.random() < 0.35:
        # Plausible numbers: a numeric leaf moved by up to 20 % (most of these plan, so the
        # published-trajectory oracle gets work).
        numeric = [p for p in leaves(request) if p and isinstance(get_path(request, p), float)]
        for path in rng.sample(numeric, min(len(numeric), rng.randint(1, 3))):
            set_path(request, path, get_path(request, path) * rng.uniform(0.8, 1.2))
        request['request_id'] = f'fuzz-{k}'
        return request
    for _ in range(rng.randint(1, 3)):
        paths = [p for p in leaves(request) if p]
        path = rng.choice(paths)
        if rng.random() < 0.1:
            set_path(request, path, None, delete=True)
        else:
            set_path(request, path, mutate_value(rng, get_path(request, path)))
    if isinstance(request, dict):
        request['request_id'] = f'fuzz-{k}'
    return request


def special_or(rng, value, p=0.5):
    """Return a special number with probability ``p``, else ``value``."""
    return rng.choice(SPECIALS + [0.0, 1.0, -0.5, 0.3]) if rng.random() < p else value


def mutate_markers(rng, msg):
    """Mutate 1 to 3 fields of every marker of a MarkerArray in place."""
    for m in msg.markers:
        for _ in range(rng.randint(1, 3)):
            field = rng.choice(['type', 'action', 'scale', 'position', 'orientation', 'frame',
                                'ns', 'noise'])
            if field == 'type':
                m.type = rng.choice([-1, 0, 1, 2, 3, 4, 7, 11, 99, 2 ** 31 - 1])
            elif field == 'action':
                m.action = rng.choice([0, 1, 2, 3, 5, -1])
            elif field == 'scale':
                for axis in 'xyz':
                    setattr(m.scale, axis, float(special_or(rng, getattr(m.scale, axis))))
            elif field == 'position':
                for axis in 'xyz':
                    setattr(m.pose.position, axis,
                            float(special_or(rng, getattr(m.pose.position, axis), 0.3)))
            elif field == 'orientation':
                for axis in 'xyzw':
                    setattr(m.pose.orientation, axis,
                            float(special_or(rng, getattr(m.pose.orientation, axis), 0.4)))
            elif field == 'frame':
                m.header.frame_id = rng.choice(['world', '', 'rpc_base', 'x' * 300])
            elif field == 'ns':
                m.ns, m.id = rng.choice(['', 'a', 'scene']), rng.randint(-5, 5)
            else:   # float noise on the orientation, within and beyond 1e-6
                m.pose.orientation.x = rng.choice([1e-8, 1e-7, 9e-7, 2e-6, 1e-4])


def mutate_poses(rng, msg):
    """Multiply, insert, re-frame or mutate the poses of a PoseArray in place."""
    from geometry_msgs.msg import Pose
    roll = rng.random()
    if roll < 0.1:
        msg.poses = msg.poses * rng.choice([0, 1, 40, 600])
    elif roll < 0.2:
        extra = Pose()
        extra.position.x, extra.position.y, extra.position.z = 0.05, 0.35, 0.35
        extra.orientation.w = 0.0
        msg.poses.insert(1, extra)
    if rng.random() < 0.1:
        msg.header.frame_id = rng.choice(['world', 'x'])
    for pose in msg.poses[:64]:
        if rng.random() < 0.5:
            continue
        for axis in 'xyz':
            if rng.random() < 0.4:
                setattr(pose.position, axis, float(special_or(rng, getattr(pose.position,
                                                                           axis), 0.4)))
        if rng.random() < 0.3:
            for axis in 'xyzw':
                setattr(pose.orientation, axis, float(special_or(rng, rng.uniform(-1, 1),
                                                                 0.2)))


def mutate_trajectory(rng, msg, now_ns):
    """Mutate 1 to 3 things of a JointTrajectory in place (``now_ns``: the robot's time)."""
    for _ in range(rng.randint(1, 3)):
        kind = rng.choice(['value', 'time', 'size', 'names', 'stamp', 'field', 'retime'])
        if not msg.points and kind in ('value', 'time', 'field'):
            continue
        if kind == 'value':
            p = rng.choice(msg.points)
            field = rng.choice(['positions', 'velocities', 'accelerations', 'effort'])
            values = list(getattr(p, field)) or [0.0] * 5
            j = rng.randrange(len(values))
            values[j] = float(special_or(rng, values[j] * rng.choice([1.001, 1.5, 10]), 0.6))
            setattr(p, field, values)
        elif kind == 'time':
            p = rng.choice(msg.points)
            p.time_from_start.sec = rng.choice([-1, 0, 1, 2 ** 31 - 1, -(2 ** 31)])
            p.time_from_start.nanosec = rng.choice([0, 999_999_999, 1_000_000_000,
                                                    2 ** 32 - 1])
        elif kind == 'size':
            n = rng.choice([0, 1, 2, 5, 30000])
            if n <= len(msg.points) or not msg.points:
                msg.points = msg.points[:n]
            else:
                last = msg.points[-1]
                msg.points = msg.points + [copy.deepcopy(last) for _ in range(n -
                                                                             len(msg.points))]
        elif kind == 'names':
            names = list(msg.joint_names)
            rng.shuffle(names)
            msg.joint_names = names if rng.random() < 0.5 else names[:4] + ['x']
        elif kind == 'retime':
            # Faster or slower in time only: near the limits, or past them (velocities and
            # the mean velocity between points disagree).
            factor = rng.choice([0.5, 0.9, 0.97, 1.03, 1.5])
            for p in msg.points:
                ns = int((p.time_from_start.sec * 10 ** 9 + p.time_from_start.nanosec) * factor)
                p.time_from_start.sec, p.time_from_start.nanosec = divmod(ns, 10 ** 9)
        elif kind == 'stamp':
            msg.header.stamp.sec = int((now_ns + rng.choice([-1e9, 0.0, 5e8, 1e12])) // 1e9)
            msg.header.stamp.nanosec = 0
        else:
            p = rng.choice(msg.points)
            setattr(p, rng.choice(['velocities', 'accelerations', 'effort']),
                    [0.0] * rng.choice([0, 3, 6]))
