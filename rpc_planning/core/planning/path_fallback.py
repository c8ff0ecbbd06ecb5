"""
OMPL fallback and path smoothing of the path search (``path_search``).

When the sphere stepping of a Cartesian leg runs out of steps or backtracks, ``path_search``
plans the leg with OMPL's RRTConnect (``FALLBACK_PLANNER``) in the workspace box, with the
validity rule (``validity.ValidityChecker``) as state and motion validator
(:func:`ompl_path`). A joint-space leg that is not a valid straight segment is planned the
same way in the 5-D joint space (:func:`plan_joint_leg`).

Every path is smoothed by a greedy shortcut (:func:`shortcut`: keep the farthest valid
vertex), and an OMPL path additionally by OMPL's path simplifier, re-checked under the
validity rule and shortcut once more (:func:`ompl_simplify`). :class:`LegResult` is one
leg's path, as both the Cartesian legs of ``path_search`` and the joint-space legs here
return it.
"""
import dataclasses
import time

import numpy as np

from rpc_planning.core.errors import Status

FALLBACK_BUDGET_S = 1.0
FALLBACK_PLANNER = 'RRTConnect'


@dataclasses.dataclass
class LegResult:
    """
    One leg's path.

    Attributes
    ----------
    status : Status
    message : str
    points : ndarray, shape (n, 3) or (n, 5)
        Smoothed path, start and goal included (tool-tip points or configurations).
    method : str
        'straight', 'sphere_stepping', 'sphere_stepping+backtrack' or 'ompl:<planner>'.
    timing : dict
        Seconds per stage: straight_s, stepping_s, fallback_s, smoothing_s.
    raw_points : ndarray
        The path before smoothing.
    steps : list of dict
        The accepted stepping steps (as ``path.PathResult.steps``).

    """

    status: Status
    message: str
    points: np.ndarray = None
    method: str = None
    timing: dict = dataclasses.field(default_factory=dict)
    raw_points: np.ndarray = None
    steps: list = dataclasses.field(default_factory=list)
    evaluations: int = 0
    backtracks: int = 0

    @property
    def ok(self):
        return self.status is Status.OK


def path_length(points):
    return float(np.linalg.norm(np.diff(np.asarray(points), axis=0), axis=1).sum())


def shortcut(points, segment_valid):
    """
    Greedy simplification: keep jumping to the farthest vertex with a valid segment.

    The farthest later vertex whose segment is valid is found by bisection (assuming
    visibility shrinks with distance along the
    path, so a path of n vertices costs O(n log n) segment checks).

    Parameters
    ----------
    points : ndarray, shape (n, d)
        A valid path.
    segment_valid : callable
        (a, b) -> bool.

    Returns
    -------
    ndarray, shape (m, d), m <= n, same ends.

    """
    kept, i = [points[0]], 0
    last = len(points) - 1
    while i < last:
        if segment_valid(points[i], points[last]):
            j = last
        else:
            lo, hi = i + 1, last            # lo: an existing (valid) edge, hi: invalid
            while hi - lo > 1:
                mid = (lo + hi) // 2
                if segment_valid(points[i], points[mid]):
                    lo = mid
                else:
                    hi = mid
            j = lo
        kept.append(points[j])
        i = j
    return np.asarray(kept)


class _OmplSpace:
    """
    OMPL space information with ``checker`` as the state and the motion validator.

    Over the checker's box (tool-tip points) or the joint limits (configurations).
    """

    def __init__(self, checker, joint=False, motion='checker'):
        from ompl import base as ob, geometric as og, util as ou
        ou.setLogLevel(ou.LogLevel.LOG_NONE)
        self.og = og
        if joint:
            low, high = checker.robot.joint_limits
            state_ok = lambda x: bool(checker.configs_valid(x)[0])  # noqa: E731
            self.motion_ok = checker.joint_segment_valid
        else:
            low, high = checker.box   # the workspace box, grown to contain the start
            state_ok = lambda x: bool(checker.points_valid(x)[0])  # noqa: E731
            self.motion_ok = checker.segment_valid
        self.dim = dim = len(low)
        self.space = ob.RealVectorStateSpace(dim)
        bounds = ob.RealVectorBounds(dim)
        for i in range(dim):
            bounds.setLow(i, float(low[i]))
            bounds.setHigh(i, float(high[i]))
        self.space.setBounds(bounds)
        self.info = ob.SpaceInformation(self.space)
        motion_ok, as_array = self.motion_ok, self.as_array

        class Motion(ob.MotionValidator):
            def checkMotion(self, s1, s2, *_):
                return bool(motion_ok(as_array(s1), as_array(s2)))

        self.info.setStateValidityChecker(lambda st: state_ok(as_array(st)))
        if motion == 'checker':
            self._motion = Motion(self.info)   # kept alive with the space information
            self.info.setMotionValidator(self._motion)
        else:
            # OMPL's own discrete motion validator: states every RESOLUTION along the line.
            self.info.setStateValidityCheckingResolution(
                checker.resolution / self.space.getMaximumExtent())
        self.info.setup()

    def as_array(self, state):
        return np.array([state[i] for i in range(self.dim)])

    def state(self, x):
        state = self.space.allocState()
        for i in range(self.dim):
            state[i] = float(x[i])
        return state

    def to_array(self, path):
        return np.array([self.as_array(path.getState(i)) for i in range(path.getStateCount())])

    def simplify(self, points, budget=None, verify=True):
        """
        Run OMPL's PathSimplifier on a valid path (n, d).

        ``simplify`` (vertex reduction, shortcuts,
        B-spline smoothing, repeated) within ``budget`` seconds, or with ``budget`` None its
        partial shortcut alone (60 attempts, at most 20 in a row without gain; on the
        fallback scenes of bench_paths.py about as short as ``simplify`` with 1 s, at a
        quarter of the time). With ``verify`` (the default) the result is re-checked.
        """
        simplifier = self.og.PathSimplifier(self.info)
        # OMPL subdivides motions it has validated and takes the pieces as valid. Under this
        # package's rule a piece is not always valid (its joint-space interpolation differs
        # from the whole segment's), so the result is re-checked; two tries, else the input.
        for _ in range(2 if verify else 1):
            path = self.og.PathGeometric(self.info)
            for p in points:
                path.append(self.state(p))
            if budget is None:
                simplifier.partialShortcutPath(path, 60, 20)
            else:
                simplifier.simplify(path, float(budget))
            out = self.to_array(path)
            out[0], out[-1] = points[0], points[-1]
            if not verify or all(self.motion_ok(a, b) for a, b in zip(out[:-1], out[1:])):
                return out
        return np.asarray(points)


def ompl_path(checker, start, goal, budget=FALLBACK_BUDGET_S, seed=0, joint=False,
              planner=FALLBACK_PLANNER, simplify=True, smooth_first=True, motion='checker',
              verify=True):
    """
    Plan with an OMPL planner under ``checker`` (state and motion validity).

    Parameters
    ----------
    checker : ValidityChecker
        The validity rule.
    start : ndarray, shape (3,) or (5,)
        Tool-tip point, or configuration with ``joint``.
    goal : ndarray, shape (3,) or (5,)
        Likewise.
    budget : float
        Planning time (s) for the planner, and separately for the simplification.
    seed : int
        Seed of OMPL's generator (effective once per process, see docs/path_planning.md).
    joint : bool
        Plan in the 5-D joint space instead of the workspace box.
    planner : str
        An ``ompl.geometric`` planner class name.
    simplify : bool
        Run OMPL's path simplifier after the solve.
    smooth_first : bool
        Apply :func:`shortcut` before OMPL's simplifier.
    verify : bool
        Re-check the simplified path (see ``_OmplSpace.simplify``); False gives OMPL's
        result as it is (the benchmark's reference).
    motion : {'checker', 'discrete'}
        Motions checked by ``checker``'s segment test (the rule of this package), or by
        OMPL's discrete validator on the states every ``checker.resolution`` (OMPL's usual
        set-up; it does not see the joint-space interpolation between the states).

    Returns
    -------
    ndarray, shape (n, d) or None

    """
    from ompl import util as ou
    ou.RNG.setSeed(int(seed) + 1)
    omp = _OmplSpace(checker, joint, motion)
    setup = omp.og.SimpleSetup(omp.info)
    setup.setStartAndGoalStates(omp.state(start), omp.state(goal))
    setup.setPlanner(getattr(omp.og, planner)(omp.info))
    if not setup.solve(float(budget)) or not setup.haveExactSolutionPath():
        return None
    points = omp.to_array(setup.getSolutionPath())
    points[0], points[-1] = start, goal
    if smooth_first:
        points = shortcut(points, omp.motion_ok)
    if simplify and len(points) > 2:
        points = omp.simplify(points, budget, verify)
    return points


def ompl_simplify(checker, points, budget=None, joint=False):
    """
    Run OMPL's PathSimplifier on a valid path (n, d), then :func:`shortcut` again.

    See ``_OmplSpace.simplify`` for the simplifier and its re-check.

    The partial shortcut shortens a path by adding vertices: a 3-point path around an
    obstacle grown by a 0.01 m margin came back with 13 (0.528 -> 0.477 m, bench_repairs.py).
    Every vertex is a time interval of the trajectory stage, and 12 intervals had no feasible
    start there (Eq. 5.55's velocity floor on each), so the plan fell back to a 300-iteration
    PSO (~0.9 s). The greedy shortcut drops the vertices the straight segments do not need
    (3-4 points on that scene), and it only shortens the path.
    """
    space = _OmplSpace(checker, joint)
    return shortcut(space.simplify(points, budget), space.motion_ok)


def plan_joint_leg(checker, q_start, q_goal, seed=0, fallback_budget=FALLBACK_BUDGET_S):
    """
    Plan one joint-space leg.

    The straight joint-space segment when it is valid, else OMPL in the 5-D joint space
    (limits as bounds) with FCL validity, shortcut and simplified.

    Returns
    -------
    LegResult

    """
    timing = {'straight_s': 0.0, 'stepping_s': 0.0, 'fallback_s': 0.0, 'smoothing_s': 0.0}
    t0 = time.perf_counter()
    ends = np.array([q_start, q_goal], dtype=float)
    if checker.joint_segment_valid(ends[0], ends[1]):
        timing['straight_s'] = time.perf_counter() - t0
        return LegResult(Status.OK, 'straight joint-space segment', ends, 'straight', timing,
                         ends)
    timing['straight_s'] = time.perf_counter() - t0
    t0 = time.perf_counter()
    raw = ompl_path(checker, ends[0], ends[1], fallback_budget, seed, joint=True,
                    smooth_first=False, simplify=False)
    timing['fallback_s'] = time.perf_counter() - t0
    if raw is None:
        return LegResult(Status.PLANNING_FAILED, f'OMPL {FALLBACK_PLANNER} found no '
                         f'collision-free joint-space path within {fallback_budget} s; move '
                         'the waypoints or the obstacles', timing=timing)
    t0 = time.perf_counter()
    points = shortcut(raw, checker.joint_segment_valid)
    if len(points) > 2:
        points = ompl_simplify(checker, points, joint=True)
    timing['smoothing_s'] = time.perf_counter() - t0
    method = f'ompl:{FALLBACK_PLANNER}'
    return LegResult(Status.OK, f'{len(points) - 2} intermediate configurations ({method})',
                     points, method, timing, raw)
