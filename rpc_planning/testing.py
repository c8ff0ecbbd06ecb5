"""
Helpers shared by ``test/`` and ``bench/`` (ROS-free; the node harness is ros/testing.py).

pytest fixtures stay in ``test/conftest.py``; what lives here is plain functions and data, so
benchmark scripts use them without putting ``test/`` on ``sys.path``.
"""
import subprocess
import sys
import time
from typing import Callable

import numpy as np

from rpc_planning.core.io import scenarios as rpc_io
from rpc_planning.core.thesis_tables import thesis_tables

# Table 6.16: joint-space key points of trajectories T5/T7, shape (7, 5).
T5_KEY_POINTS = thesis_tables().t5_key_points

# bench_online.random_scene's scene 1014 (the red team's trials, docs/reliability.md): its
# first waypoint is 0.3 mm from cylinder o0. test_safety_margin's margin reduction and
# bench_slow_cases' slow plan from rest.
RED_TEAM_SCENE_1014 = {
    'waypoints': {'cartesian': [[0.11839075986011716, 0.3774166042698369, 0.2140514142590238],
                                [-0.39483851562617334, 0.15795850533383787, 0.5037245753935831]],
                  'tool_angles': [-np.pi / 2, 0.0]},
    'obstacles': [
        {'id': 'o0', 'type': 'cylinder', 'radius': 0.052147781436000226,
         'height': 0.13036945359000057,
         'position': [0.07991675311077462, 0.41836469821733313, 0.49751543559632416]},
        {'id': 'o1', 'type': 'cube', 'edge': 0.08352580073988844,
         'position': [0.04854827172767229, 0.40096150976733685, 0.48068032981272446]},
        {'id': 'o2', 'type': 'sphere', 'radius': 0.04602491070030477,
         'position': [-0.041982551862347006, 0.40791288689260097, 0.33798850376611356]}]}


def random_configurations(robot, rng: np.random.Generator, n: int, margin: float = 0.0):
    """
    Draw n configurations (n, 5) uniform inside the joint limits.

    The limits are shrunk by ``margin`` of each joint's range at both ends.
    """
    lower, upper = robot.joint_limits
    span = upper - lower
    return rng.uniform(lower + margin * span, upper - margin * span, (n, 5))


def published_clearance(robot, result, obstacles, period: float = 1e-3) -> np.ndarray:
    """
    Clearance (m) of what ``result`` publishes to each obstacle as given, shape (k,).

    The points, and the quintics joint_trajectory_controller interpolates between them,
    sampled every ``period`` s: the motion the robot is told to follow, not the optimiser's
    samples. ``obstacles`` are request entries (dicts); FCL on the links.
    """
    from rpc_planning.core.planning.obstacles import CollisionModel, obstacle_from_dict
    from rpc_planning.core.planning.verify import jtc_at, jtc_quintics
    points = result.points
    coeffs, dt = jtc_quintics(points)
    end = float(points.t[-1])
    t_fine = np.linspace(0.0, end, int(np.ceil(end / period)) + 1)
    q = np.concatenate((points.positions, jtc_at(coeffs, dt, points.t, t_fine)))
    return np.array([CollisionModel(robot, [obstacle_from_dict(o, i)]).clearance(q).min()
                     for i, o in enumerate(obstacles)])


def load_scenario(name: str) -> dict:
    """Load a shipped scenario (``t5``, ``case1_cube`` ...) or scenario file as a request dict."""
    return rpc_io.load_scenario(rpc_io.scenario_path(name))


def wait_for(predicate: Callable[[], bool], timeout: float = 30.0, step: float = 0.02) -> bool:
    """Poll ``predicate`` until it is true (True) or ``timeout`` seconds pass (False)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(step)
    return False


def rss_kib(pid='self') -> int:
    """Resident memory of a process (KiB), from /proc."""
    with open(f'/proc/{pid}/status', encoding='ascii') as stream:
        for line in stream:
            if line.startswith('VmRSS:'):
                return int(line.split()[1])
    return 0


def planner_process() -> subprocess.Popen:
    """Start a planner_node in its own process (no replan, warnings only), for soak and fuzz."""
    return subprocess.Popen([sys.executable, '-m', 'rpc_planning.ros.planner_node',
                             '--ros-args', '-p', 'replan_on_change:=false',
                             '-p', 'start:=first_waypoint', '--log-level', 'warn'])


class SteppingClock:
    """
    A clock that advances by ``step`` on every reading: time injected, not measured.

    Install it as ``budget.clock`` (``monkeypatch.setattr(budget, 'clock', SteppingClock(s))``)
    and the planning budget and the optimisers' time budgets count readings, not seconds, so
    a budget test gives the same result on a quiet and on a loaded machine.
    """

    def __init__(self, step: float):
        self.now, self.step = 0.0, float(step)

    def __call__(self) -> float:
        self.now += self.step
        return self.now
