"""
Intermediate-point path planner: the sphere-stepping method of thesis section 5.1.

From the start u_0, step i chooses u_i on the sphere of radius R around u_{i-1} (Eq. 5.7)
minimising G = |P_f - u_i| (Eq. 5.2), subject to the workspace box (Eq. 5.3-5.5), inverse
kinematics within the joint limits (tool pointing down) and the region test d2 >= d1 + d_rel
of every obstacle (Eq. 5.8, 5.9). It stops when |u_i - P_f| <= R (Eq. 5.6) and appends the
goal. The sphere is parametrised by azimuth and polar angle, so Eq. 5.7 holds exactly.

Beyond the thesis, every point and every straight tool-tip segment (21 samples) is verified
with python-fcl against the link geometry, inside the box and the joint limits; a step whose
point or segment touches an obstacle is repeated with a larger d_rel (up to three times)
before the plan fails with a message. Start and goal are refused only when the link geometry
penetrates an obstacle (``validity.check_waypoints``); a goal in an obstacle's shadow
(Eq. 5.8) that the links reach freely is attempted, and the stepping may then end at the
step limit (``path_search`` completes such cases).
"""
import dataclasses

import numpy as np

from rpc_planning.core.planning import optim
from rpc_planning.core.planning._path_kernel import pso_search, step_evaluate
from rpc_planning.core.errors import Status
from rpc_planning.core.planning.regions import make_region
from rpc_planning.core.planning.validity import WORKSPACE_BOX, ValidityChecker, in_box
from rpc_planning.core.planning.waypoint_verdicts import check_waypoints

# Tables 6.11-6.13: path-planning populations (300 iterations, tol.cov 1e-3, tol.FP 1e-1).
PATH_POPULATION = {'fma': 40, 'pso': 20, 'ga': 30}
MAX_STEPS = 60


@dataclasses.dataclass
class PathResult:
    """
    Outcome of :func:`plan_path`.

    Attributes
    ----------
    status : Status
    message : str
    points : ndarray, shape (n, 3)
        Start, intermediate points, goal (m).
    steps : list of dict
        Per step: objective (|P_f - u_i|), step_length, d1, d2, clearance_point_m,
        clearance_segment_m, iterations, evaluations.

    """

    status: Status
    message: str
    points: np.ndarray = None
    steps: list = dataclasses.field(default_factory=list)
    evaluations: int = 0

    @property
    def ok(self):
        return self.status is Status.OK

    def to_dict(self):
        return {'points': None if self.points is None else self.points.tolist(),
                'steps': self.steps, 'status': self.status.name, 'message': self.message,
                'evaluations': self.evaluations}


class StepProblem:
    """
    One step's optimisation over (azimuth, polar angle) on the sphere around ``centre``.

    Objective G = |P_f - u| (Eq. 5.2). Violation: the workspace box, the joint limits (1 mm /
    1 mrad inside them, because a chord between samples bulges towards the base axis where
    d3 = r - d4 is smallest) and the region tests at 3 samples of the segment from the centre
    to u: the thesis' d2 >= d1 + d_rel at u (Eq. 5.9), the region proper (d_rel = 0) along
    the way (the start itself may lie closer than d_rel; case 1 does). Evaluated by the
    Numba kernel ``_path_kernel.step_evaluate``.
    """

    def __init__(self, robot, centre, goal, radius, regions, d_rel, tool_angles):
        self.robot, self.centre, self.goal, self.radius = robot, centre, goal, radius
        self.regions, self.d_rel = regions, d_rel
        self.tool_angles = (-np.pi / 2, 0.0) if tool_angles is None else tuple(tool_angles)
        self.packed = pack_regions(regions)
        self.lower = robot.joint_limits[0] + 1e-3
        self.upper = robot.joint_limits[1] - 1e-3

    def points(self, x):
        azimuth, polar = x[:, 0], x[:, 1]
        offset = np.stack((np.sin(polar) * np.cos(azimuth), np.sin(polar) * np.sin(azimuth),
                           np.cos(polar)), axis=1)
        return self.centre + self.radius * offset

    def __call__(self, x):
        x = np.ascontiguousarray(x, dtype=float)
        objective, violation = np.empty(len(x)), np.empty(len(x))
        r = self.robot
        step_evaluate(x, np.asarray(self.centre, float), np.asarray(self.goal, float),
                      float(self.radius), self.packed, float(self.d_rel), WORKSPACE_BOX[0],
                      WORKSPACE_BOX[1], self.lower, self.upper, r.d1, r.d4, r.d5,
                      float(self.tool_angles[0]), float(self.tool_angles[1]), 3, objective,
                      violation)
        return objective, violation


def _search(problem, bounds, rng, settings, algorithm):
    """
    Run one step's optimisation.

    PSO (the default) runs compiled (``_path_kernel.pso_search``:
    the same algorithm, stopping rules and random stream as ``optim.pso``, without the
    per-iteration Python overhead that was 70 % of the path stage); cancellation is then
    polled once per step.
    """
    if algorithm != 'pso' or settings.progress is not None or settings.topology != 'global' \
            or settings.initial is not None or settings.time_budget_s is not None:
        return optim.get(algorithm)(problem, bounds, rng, settings)
    if settings.should_stop is not None and settings.should_stop():
        raise optim.Cancelled()
    r = problem.robot
    args = (np.asarray(problem.centre, float), np.asarray(problem.goal, float),
            float(problem.radius), problem.packed, float(problem.d_rel), WORKSPACE_BOX[0],
            WORKSPACE_BOX[1], problem.lower, problem.upper, r.d1, r.d4, r.d5,
            float(problem.tool_angles[0]), float(problem.tool_angles[1]), 3)
    x, f, v, iterations, evaluations, converged = pso_search(
        rng, np.asarray(bounds[0], float), np.asarray(bounds[1], float),
        int(settings.population), int(settings.iterations), float(settings.omega),
        float(settings.c1), float(settings.c2), float(settings.tol_cov), float(settings.tol_fp),
        args)
    return optim.Result(x=x, objective=float(f), violation=float(v), iterations=int(iterations),
                        evaluations=int(evaluations),
                        stop_reason=optim.StopReason.CONVERGED if converged else
                        optim.StopReason.ITERATION_LIMIT)


def pack_regions(regions):
    """Region parameters as rows for the kernel (see ``_path_kernel.region_margin``)."""
    rows = []
    for reg in regions:
        obs = reg.obstacle
        c = obs.position
        e_y = np.array([c[0], c[1]]) / reg.distance
        e_x = np.array([e_y[1], -e_y[0]])
        z1, z2 = obs.z_range
        kind = {'sphere': 0, 'cylinder': 1}.get(obs.kind, 2)
        rows.append([kind, *c, *obs.size, *e_x, *e_y, reg.vertex_distance, reg.focal_length,
                     z1, z2])
    return np.array(rows, dtype=float).reshape(-1, 15)


def segment_clearance(robot, collision, a, b, tool_angles=None, n=21):
    """
    Smallest FCL clearance along the tool-tip segment a-b and its joint-space segment.

    The straight tool-tip segment and the joint-space segment between the configurations
    of a and b, n samples each; -inf where a tool-tip sample leaves the workspace box or
    needs a joint outside its limits.
    """
    s = np.linspace(0.0, 1.0, n)[:, None]
    points = a + s * (np.asarray(b) - a)
    inside = in_box(points).all()
    q = robot.inverse_kinematics(points, tool_angles=tool_angles, check=False)
    if not inside or not robot.within_limits(q).all():
        return -np.inf
    # ... and the joint-space interpolation between the two configurations, which is closer
    # to what the trajectory does between waypoints.
    return float(min(collision.min_clearance(q),
                     collision.segment_clearance(q[0], q[-1], n)))


def _nearest_d1_d2(regions, point, d_rel):
    if not regions:
        return None, None
    margins = [float(np.min(r.margin(point[None], d_rel))) for r in regions]
    reg = regions[int(np.argmin(margins))]
    d1, d2 = reg.focus_directrix_distances(point)
    return float(d1), float(d2)


def plan_path(robot, start, goal, obstacles, algorithm='pso', radius=0.10, d_rel=0.10,
              seed=0, collision=None, tool_angles=None, iterations=300, should_stop=None):
    """
    Plan intermediate points from ``start`` to ``goal`` (tool-tip positions, m).

    Parameters
    ----------
    robot : RpcRobot
        The robot model.
    start : array_like, shape (3,)
        Start tool-tip position.
    goal : array_like, shape (3,)
        Goal tool-tip position.
    obstacles : list of Obstacle
        The obstacles to plan around.
    algorithm : {'fma', 'pso', 'ga'}
        Optimiser of each step.
    radius : float
        Step radius R (Table 6.1: 0.10 m).
    d_rel : float
        Relative distance of Eq. 5.9 (Table 6.1: 0.10 m).
    seed : int
        Seed of the random number generator.
    collision : CollisionModel, optional
        FCL model for the verification; built from ``obstacles`` when omitted.
    tool_angles : sequence of float, optional
        Tool angles of the inverse kinematics (the tool pointing down by default).
    iterations : int
        Iteration limit of each step's optimiser.
    should_stop : callable, optional
        Polled by the optimiser; planning is cancelled when it returns True.

    Returns
    -------
    PathResult

    """
    from rpc_planning.core.planning.obstacles import CollisionModel
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    regions = [make_region(o) for o in obstacles]
    collision = collision or CollisionModel(robot, obstacles)
    q_start = robot.inverse_kinematics(start, tool_angles=tool_angles, check=False)
    q_goal = robot.inverse_kinematics(goal, tool_angles=tool_angles, check=False)
    # The link geometry decides (issue 12): refused only when a link penetrates an obstacle.
    checker = ValidityChecker(robot, obstacles, collision, tool_angles=tool_angles)
    refusal = check_waypoints(checker, np.array([q_start, q_goal]), np.array([start, goal]))
    if refusal is not None:
        return PathResult(*refusal)
    rng = np.random.default_rng(seed)
    points, steps = [start], []
    evaluations = 0
    bounds = (np.array([-np.pi, 0.0]), np.array([np.pi, np.pi]))
    population = PATH_POPULATION.get(algorithm, 30)
    # Eq. 5.6, with a 1e-3 relative tolerance (0.1 mm at R = 10 cm) for the optimiser's
    # precision on the active step before the goal.
    while np.linalg.norm(goal - points[-1]) > radius * (1 + 1e-3):
        if len(points) > MAX_STEPS:
            return PathResult(Status.PLANNING_FAILED, f'no path within {MAX_STEPS} steps of '
                              f'R = {radius} m; check that the goal is reachable around the '
                              'obstacles', np.array(points), steps, evaluations)
        step = None
        for attempt in range(4):
            problem = StepProblem(robot, points[-1], goal, radius, regions,
                                  d_rel + 0.05 * attempt, tool_angles)
            # The 2-variable step problem is near-unimodal: the global-best swarm converges
            # (tol.cov) in far fewer iterations than the ring used for the trajectories.
            settings = optim.settings_for(algorithm, population=population,
                                          iterations=iterations, should_stop=should_stop)
            if isinstance(settings, optim.SwarmSettings):
                settings.topology = 'global'
            result = _search(problem, bounds, rng, settings, algorithm)
            evaluations += result.evaluations
            if not result.feasible:
                break
            u = problem.points(result.x[None])[0]
            q_u = robot.inverse_kinematics(u, tool_angles=tool_angles, check=False)
            point_clear = float(collision.clearance(q_u))
            segment_clear = segment_clearance(robot, collision, points[-1], u, tool_angles)
            if point_clear >= 0 and segment_clear >= 0:
                d1, d2 = _nearest_d1_d2(regions, u, d_rel)
                step = {'objective': float(result.objective),
                        'step_length': float(np.linalg.norm(u - points[-1])),
                        'd1': d1, 'd2': d2, 'clearance_point_m': point_clear,
                        'clearance_segment_m': segment_clear,
                        'iterations': int(result.iterations),
                        'evaluations': int(result.evaluations),
                        'd_rel_used': d_rel + 0.05 * attempt}
                break
        if step is None:
            return PathResult(Status.PLANNING_FAILED, f'step {len(points)}: no feasible point on '
                              f'the sphere of R = {radius} m around {np.round(points[-1], 4)} '
                              'clears the obstacles inside the workspace and joint limits; '
                              'reduce d_rel or move the start', np.array(points), steps,
                              evaluations)
        points.append(u)
        steps.append(step)
    final_clear = segment_clearance(robot, collision, points[-1], goal, tool_angles)
    points.append(goal)
    d1_goal, d2_goal = _nearest_d1_d2(regions, goal, d_rel)
    steps.append({'objective': 0.0, 'step_length': float(np.linalg.norm(goal - points[-2])),
                  'd1': d1_goal, 'd2': d2_goal,
                  'clearance_point_m': float(collision.clearance(q_goal)),
                  'clearance_segment_m': final_clear, 'iterations': 0, 'evaluations': 0,
                  'd_rel_used': None, 'goal': True})
    if final_clear < 0:
        return PathResult(Status.PLANNING_FAILED, 'the last segment into the goal touches an '
                          'obstacle; move the goal away from it', np.array(points), steps,
                          evaluations)
    return PathResult(Status.OK, f'{len(points) - 2} intermediate points', np.array(points),
                      steps, evaluations)
