"""
The fuzz harness's independent check of a published JointTrajectory (issue 14).

It shares nothing with the planner's own final check but the robot model (limits, forward
kinematics) and the FCL wrapper (``CollisionModel``): times, limits and clearance are
re-derived here from the message's points, and between the points from the quintic
(position, velocity, acceleration) interpolation joint_trajectory_controller runs.
"""
import numpy as np

from rpc_planning.core.planning.obstacles import CollisionModel

#: Largest distance [m] of any point of the robot from a revolute joint's axis, an upper bound
#: (the arm reaches d3 + d4 + d5 < 0.8 m from the column, Table 4.2-4.3): a joint change of
#: dq moves every point of the robot by at most LEVER * |dq| (1 m per m for prismatic joints).
LEVER = 1.5


def quintic(p0, v0, a0, p1, v1, a1, duration, s):
    """
    Evaluate quintic Hermite segments (JTC's interpolation with accelerations given).

    Parameters
    ----------
    p0, v0, a0, p1, v1, a1 : ndarray, shape (n, 5)
        Boundary positions, velocities, accelerations of n segments.
    duration : ndarray, shape (n,)
        Segment lengths [s].
    s : ndarray, shape (m,)
        Fractions of a segment.

    Returns
    -------
    tuple of ndarray, each shape (n, m, 5)
        Positions, velocities, accelerations.

    """
    T = np.asarray(duration, dtype=float)[:, None, None]
    t = s[None, :, None] * T
    c0, c1, c2 = (x[:, None] for x in (p0, v0, a0 / 2))
    d = p1[:, None] - (c0 + c1 * T + c2 * T ** 2)
    e = v1[:, None] - (c1 + 2 * c2 * T)
    f = a1[:, None] - 2 * c2
    c3 = (10 * d - 4 * e * T + f * T ** 2 / 2) / T ** 3
    c4 = (-15 * d + 7 * e * T - f * T ** 2) / T ** 4
    c5 = (6 * d - 3 * e * T + f * T ** 2 / 2) / T ** 5
    q = c0 + c1 * t + c2 * t ** 2 + c3 * t ** 3 + c4 * t ** 4 + c5 * t ** 5
    qd = c1 + 2 * c2 * t + 3 * c3 * t ** 2 + 4 * c4 * t ** 3 + 5 * c5 * t ** 4
    qdd = 2 * c2 + 6 * c3 * t + 12 * c4 * t ** 2 + 20 * c5 * t ** 3
    return q, qd, qdd


def _interpolated(q, qd, qdd, t, sub):
    """Return the quintics' interior samples, shape (n - 1, sub - 1, 5) each."""
    s = np.linspace(0.0, 1.0, sub + 1)[1:-1]
    return quintic(q[:-1], qd[:-1], qdd[:-1], q[1:], qd[1:], qdd[1:], np.diff(t), s)


def _clearance_problem(q, dense_q, obstacles, robot):
    """
    Penetration at the points or on the interpolation; '' when clear.

    FCL runs on every point, and on the interior samples of the segments that could reach an
    obstacle: a segment whose end clearance exceeds LEVER times its largest joint excursion
    (L1) from that end cannot touch one (clearance is 1-Lipschitz in the robot's points).
    """
    model = CollisionModel(robot, obstacles)
    at_points = model.clearance(q)
    excursion = np.minimum(np.abs(dense_q - q[:-1, None]).sum(-1).max(-1),
                           np.abs(dense_q - q[1:, None]).sum(-1).max(-1))
    near = np.minimum(at_points[:-1], at_points[1:]) <= LEVER * excursion + 1e-6
    worst = float(at_points.min())
    if np.any(near):
        worst = min(worst, float(model.clearance(dense_q[near]).min()))
    return f'penetrates an obstacle by {-worst * 1000:.2f} mm' if worst < -1e-6 else ''


def check_published(msg, robot, obstacles, sub=8):
    """
    Problems of a published JointTrajectory (empty list: valid).

    Parameters
    ----------
    msg : JointTrajectory
        As published (trajectory_msgs).
    robot : RpcRobot
        Limits (Tables 4.2, 6.4-6.5) and geometry.
    obstacles : list of Obstacle
        The scene the trajectory must clear.
    sub : int
        Sub-intervals per segment of the interpolation checked.

    """
    pts = msg.points
    if len(pts) < 2:
        return [f'{len(pts)} points']
    t = np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in pts])
    problems = []
    if t[0] != 0.0:
        problems.append(f'first time {t[0]}')
    if np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0))
        problems.append(f'times not increasing at point {k + 1}: {t[k]:.6f} -> {t[k + 1]:.6f}')
        return problems
    try:
        q, qd, qdd = (np.array([getattr(p, f) for p in pts], dtype=float).reshape(len(pts), 5)
                      for f in ('positions', 'velocities', 'accelerations'))
    except ValueError:
        return ['positions, velocities and accelerations must have 5 values at every point']
    dense_q, dense_qd, dense_qdd = _interpolated(q, qd, qdd, t, sub)
    every_q = np.vstack((q, dense_q.reshape(-1, 5)))
    lower, upper = robot.joint_limits
    over = float(np.max(np.maximum(lower - every_q, every_q - upper)))
    if over > 1e-6:
        problems.append(f'joint limit exceeded by {over:.3g} (points or interpolation)')
    lim = robot.limits
    v_over = float(np.max(np.abs(np.vstack((qd, dense_qd.reshape(-1, 5)))) / lim.velocity_max))
    a_over = float(np.max(np.abs(np.vstack((qdd, dense_qdd.reshape(-1, 5))))
                          / lim.acceleration_max))
    if v_over > 1 + 1e-3:
        problems.append(f'velocity {v_over:.4f} x its limit')
    if a_over > 1 + 1e-3:
        problems.append(f'acceleration {a_over:.4f} x its limit')
    if obstacles:
        problem = _clearance_problem(q, dense_q, obstacles, robot)
        if problem:
            problems.append(problem)
    return problems
