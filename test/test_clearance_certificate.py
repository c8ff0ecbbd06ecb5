"""
A proof, not a sampling, that the published motion never comes closer than the report says.

``verify.verify`` samples the clearance and refines it around its minima; the brute force of
``test_verify_equivalence.py`` compares it with a 0.1 ms grid. Here a branch and bound over
time certifies, on every interval between its samples, a lower bound of the clearance of
both motions that are executed: the exact spline ``result.spline`` and the quintics that
joint_trajectory_controller interpolates between the published points.

Why the bound holds. Within the joint ranges no link point moves faster than
``LEVERS @ |dq/dt|`` (``validity.LEVERS``, checked by ``test_paths.py``). The signed
distance of two convex solids (negative: penetration depth) changes by at most the largest
displacement of their points (it is a maximum over directions of support-function gaps,
each 1-Lipschitz in that displacement), and so does its minimum over link-obstacle pairs.
With per-joint speed bounds V (exact ranges of the velocity polynomials on the interval)
the clearance is L-Lipschitz on [t1, t2] with L = LEVERS @ V, hence

    c(s) >= max(c(t1) - L (s - t1), c(t2) - L (t2 - s))  on [t1, t2],
    min c >= (c(t1) + c(t2) - L (t2 - t1)) / 2.

Intervals whose bound is below the target are halved (one exact FCL sample each, all of a
round in one ``collision.clearance`` call) until none is (certified), or a sample falls
below the target, or an interval gets shorter than :data:`SHORTEST_INTERVAL` (refuted).

What is left is FCL's own accuracy (:data:`TOL`).
"""
import dataclasses
import math
import types

import numpy as np
import pytest

from rpc_planning.core.planning.evaluator import TrajectoryEvaluator
from rpc_planning.core.planning.extrema import derivative_coefficients, polynomial_range
from rpc_planning.core.planning.obstacles import CollisionModel, obstacle_from_dict
from rpc_planning.core.planning.pipeline import plan
from rpc_planning.core.planning.validity import LEVERS
from rpc_planning.core.planning.verify import jtc_at, jtc_quintics, published_points, \
    sample_times, verify
from test_verify_equivalence import _request, retimed_case, sharp_minimum_case

#: How far (m) below the reported minimum the certificate's target lies: FCL's noise, not
#: slack. FCL's distance is not Lipschitz along a motion: it steps by 0.5-11 um within 1 us
#: near some contacts (cubes, cylinders, the case3_sphere pass), so a sample can sit below
#: the smooth curve the report's minimum lies on. Measured (branch and bound to 0.04 um on
#: 80 plans: the nine thesis scenes and the random one, degree 5 and 7, 0.01 to 1.0 s
#: points, both motions): the lowest FCL sample was 2.50 um below the report
#: (case3_sphere, degree 5, 1.0 s points), 2.34 um at 0.2 s, 1.05 um on case1_cube and
#: case1_cylinder, <= 0.8 um elsewhere, and each of these is at a step of FCL's distance
#: within 1 us, not at a smooth minimum that the check's sampling missed (a 1 us grid
#: around them shows the step). 3 um is the smallest round value above all of them.
TOL = 3e-6
#: Largest spacing (s) of the first samples; the branch and bound refines from there.
INITIAL_SPACING = 0.01
#: An interval still open below this length (s) refutes the target.
SHORTEST_INTERVAL = 1e-7
#: Give up (refuted) beyond this many FCL samples per motion: a flat clearance just at
#: the target would otherwise need ~duration / SHORTEST_INTERVAL of them.
MAX_SAMPLES = 1_000_000
#: Added to every speed bound (m/s, rad/s): the exact ranges' round-off (4e-14 seen against
#: 2,000 samples per interval), 1e-11 m over a 10 ms interval.
ROUND_OFF = 1e-9
#: The retimed splines of test_verify_equivalence.test_minimum_clearance_is_the_brute_force_
#: minimum (scene, scale of the planned intervals, degree, sample period), checked by
#: ``verify`` directly: sparse points, where the check's own refinement matters.
RETIMED = [('case2_cylinder', 0.5, 5, 0.2), ('random', 0.5, 7, 0.2), ('random', 1.0, 7, 0.6),
           ('random', 0.5, 5, 1.0)]
CASES = [(name, degree, period) for name in ('case1_cube', 'case2_cylinder', 'case3_sphere',
                                             'random')
         for degree in (5, 7) for period in (0.01, 0.2)] + [('case2_cube_sharp', 7, 0.01)]


@dataclasses.dataclass
class Certificate:
    """
    Outcome of :func:`certify_clearance` on one motion.

    Attributes
    ----------
    certified : bool
        Every interval's lower bound is at or above the target.
    lower_bound : float
        The smallest interval bound (m): a proven lower bound of the clearance on the whole
        motion when ``certified``; else the bound of the worst open interval.
    sampled_min : float
        Smallest exact FCL clearance sampled (m), at time ``sampled_at`` (s).
    sampled_at : float
    n_samples : int
        FCL samples used.
    rounds : int
        Rounds of halving.
    refuted_on : tuple of float or None
        (t1, t2, c1, c2) of the worst open interval when not certified.

    """

    certified: bool
    lower_bound: float
    sampled_min: float
    sampled_at: float
    n_samples: int
    rounds: int
    refuted_on: tuple = None


def _shifted(coeffs, x0):
    """
    Coefficients of p(x0 + y) in y, the Taylor shift of every piece to its own origin.

    Parameters
    ----------
    coeffs : ndarray, shape (deg + 1, n, n_joints)
        Ascending coefficients in x.
    x0 : ndarray, shape (n,)
        New origin of each piece, in its local x.

    Returns
    -------
    ndarray, shape (deg + 1, n, n_joints)

    """
    deg = coeffs.shape[0] - 1
    powers = x0[None, :, None] ** np.arange(deg + 1)[:, None, None]
    out = np.zeros_like(coeffs)
    for m in range(deg + 1):
        for k in range(m, deg + 1):
            out[m] += math.comb(k, m) * coeffs[k] * powers[k - m]
    return out


def _lipschitz(velocity, breaks, piece, t1, t2):
    """
    Largest speed (m/s) of any link point on each interval [t1, t2] of one piece.

    ``LEVERS @`` the per-joint max |dq/dt|, from the exact range (``polynomial_range``: the
    ends and every real root of the acceleration) of the velocity polynomial on the interval,
    plus :data:`ROUND_OFF`.

    Parameters
    ----------
    velocity : ndarray, shape (deg, n_pieces, n_joints)
        Ascending velocity coefficients of every piece in its local time.
    breaks : ndarray, shape (n_pieces + 1,)
        Start times of the pieces, then the end.
    piece, t1, t2 : ndarray, shape (n,)
        The piece that holds each interval, and the interval's ends.

    Returns
    -------
    ndarray, shape (n,)

    """
    local = _shifted(velocity[:, piece], t1 - breaks[piece])
    lo, hi, _, _ = polynomial_range(local, (t2 - t1)[:, None])
    return (np.maximum(-lo, hi) + ROUND_OFF) @ LEVERS


def certify_clearance(positions_at, breaks, coeffs, collision, target):
    """
    Certify by branch and bound that the clearance stays at or above ``target`` throughout.

    Parameters
    ----------
    positions_at : callable
        ``positions_at(t (k,)) -> (k, n_joints)``: the executed motion (the published
        evaluator, not a copy of it).
    breaks : ndarray, shape (n_pieces + 1,)
        Times between which the motion is one polynomial (empty pieces allowed).
    coeffs : ndarray, shape (deg + 1, n_pieces, n_joints)
        Ascending position coefficients of each piece in its local time t - breaks[piece].
    collision : CollisionModel
        FCL model of the links and the obstacles.
    target : float
        Clearance (m) to certify.

    Returns
    -------
    Certificate

    """
    velocity = derivative_coefficients(coeffs, 1)
    t1, t2, piece = [], [], []
    for k in np.flatnonzero(np.diff(breaks) > 0):
        # Every interval inside one piece, so that its velocity is one polynomial.
        n = max(1, int(np.ceil((breaks[k + 1] - breaks[k]) / INITIAL_SPACING)))
        grid = np.linspace(breaks[k], breaks[k + 1], n + 1)
        t1.append(grid[:-1])
        t2.append(grid[1:])
        piece.append(np.full(n, k))
    t1, t2, piece = np.concatenate(t1), np.concatenate(t2), np.concatenate(piece)
    # The pieces are what positions_at evaluates (the speed bounds are of the same motion).
    x = t1 - breaks[piece]
    mine = sum(coeffs[k, piece] * x[:, None] ** k for k in range(coeffs.shape[0]))
    np.testing.assert_allclose(mine, positions_at(t1), rtol=0, atol=1e-12)
    # Exact FCL clearance (band=None: every sample exact, not only the batch minimum).
    times = np.unique(np.concatenate((t1, t2)))
    sampled = collision.clearance(positions_at(times))
    c1, c2 = (sampled[np.searchsorted(times, t)] for t in (t1, t2))
    n_samples = times.size
    best = int(np.argmin(sampled))
    sampled_min, sampled_at = float(sampled[best]), float(times[best])
    certified_bound = np.inf
    rounds = 0
    while True:
        h = t2 - t1
        # Clamped to the samples themselves: FCL's steps can break the Lipschitz bound.
        bound = np.minimum(np.minimum(c1, c2),
                           0.5 * (c1 + c2 - _lipschitz(velocity, breaks, piece, t1, t2) * h))
        done = bound >= target
        if done.any():
            certified_bound = min(certified_bound, float(bound[done].min()))
        if done.all():
            return Certificate(True, certified_bound, sampled_min, sampled_at, n_samples,
                               rounds)
        t1, t2, c1, c2, piece, bound = (a[~done] for a in (t1, t2, c1, c2, piece, bound))
        if sampled_min < target or h[~done].min() < SHORTEST_INTERVAL or \
                n_samples + t1.size > MAX_SAMPLES:
            worst = int(np.argmin(bound))
            return Certificate(False, float(bound[worst]), sampled_min, sampled_at, n_samples,
                               rounds, (float(t1[worst]), float(t2[worst]), float(c1[worst]),
                                        float(c2[worst])))
        middle = 0.5 * (t1 + t2)
        c_mid = collision.clearance(positions_at(middle))
        n_samples += middle.size
        if c_mid.min() < sampled_min:
            sampled_min, sampled_at = float(c_mid.min()), float(middle[np.argmin(c_mid)])
        t1, t2 = np.concatenate((t1, middle)), np.concatenate((middle, t2))
        c1, c2 = np.concatenate((c1, c_mid)), np.concatenate((c_mid, c2))
        piece = np.concatenate((piece, piece))
        rounds += 1


def _spline_motion(spline):
    """(positions_at, breaks, coeffs) of the exact spline: its Taylor pieces on the spans."""
    coeffs, starts = spline.taylor_coefficients()
    breaks = np.concatenate((starts[0], spline.times[0, -1:]))
    return (lambda t: spline.evaluate(t[None], 0)[0, 0]), breaks, coeffs[:, 0]


def _controller_motion(points):
    """(positions_at, breaks, coeffs) of the controller's quintics between the points."""
    coeffs, dt = jtc_quintics(points)
    return (lambda t: jtc_at(coeffs, dt, points.t, t)), points.t, coeffs


def _assert_within_joint_limits(robot, breaks, coeffs):
    """LEVERS holds on the joint ranges: the motion's exact position range stays in them."""
    lower, upper = robot.joint_limits
    keep = np.diff(breaks) > 0
    lo, hi, _, _ = polynomial_range(coeffs[:, keep], np.diff(breaks)[keep][:, None])
    slack = 1e-9 * (upper - lower)          # verify.TOLERANCE, normalised by the range
    assert np.all(lo.min(axis=0) >= lower - slack), lo.min(axis=0)
    assert np.all(hi.max(axis=0) <= upper + slack), hi.max(axis=0)


def _assert_certified(robot, motions, collision, reported):
    """
    Certify ``reported - TOL`` on every motion; the lowest sample is within TOL above it.

    ``motions``: (positions_at, breaks, coeffs) of the spline and of the controller's
    quintics; ``reported``: the check's minimum clearance (m) over both.
    """
    lowest = np.inf
    for motion in motions:
        _assert_within_joint_limits(robot, *motion[1:])
        certificate = certify_clearance(*motion, collision, reported - TOL)
        assert certificate.certified, (reported, certificate)
        assert certificate.lower_bound >= reported - TOL
        lowest = min(lowest, certificate.sampled_min)
    # A real sample of one of the motions, so FCL finds it again (to its noise).
    assert lowest <= reported + TOL, (reported, lowest)


def _planned(robot, name, degree, period):
    """
    Plan a case (pipeline.plan, as published); return the result and its collision model.

    The sharp case is the frozen trajectory of ``test_verify_equivalence`` (its plan differs
    between machines), checked as published (``verify``), with the fields used here.
    """
    if name == 'case2_cube_sharp':
        evaluator, spline, collision, period = sharp_minimum_case(robot)
        checked = verify(evaluator, spline, period, collision)
        assert not any(checked.violations.values()), checked.violations
        return types.SimpleNamespace(spline=spline, points=checked.points,
                                     min_clearance_m=checked.min_clearance), collision
    request = _request(name)
    request['options'].update(degree=degree, sample_period=period)
    result = plan(request, robot)
    assert result.ok, result.message
    collision = CollisionModel(robot, [obstacle_from_dict(e, i) for i, e in
                                       enumerate(request['obstacles'])])
    return result, collision


@pytest.mark.parametrize('name,degree,period', CASES)
def test_published_clearance_is_certified(robot, name, degree, period):
    """
    Neither executed motion comes closer to an obstacle than the report, less :data:`TOL`.

    The certificate terminates certified against ``min_clearance_m - TOL`` on the spline and
    on the controller's quintics, and the report is no pessimistic bound either: FCL's
    lowest sample of the two is within :data:`TOL` above it.
    """
    result, collision = _planned(robot, name, degree, period)
    _assert_certified(robot, (_spline_motion(result.spline), _controller_motion(result.points)),
                      collision, result.min_clearance_m)


@pytest.mark.parametrize('name,scale,degree,period', RETIMED)
def test_checked_clearance_is_certified_on_retimed_splines(robot, name, scale, degree, period):
    """
    The same for ``verify``'s minimum on splines retimed off the plan, between sparse points.

    Here the check's refinement of the controller's minima and its polish carry the result:
    with both switched off (``verify._refined_quintic_minima`` keeping only its input
    samples, ``verify._polished_minima`` returning nothing) the certificate refutes three of
    the four cases, by 8.2, 6.5 and 192 um (the last: +123 um reported where the controller
    enters an obstacle by 68 um). A negative minimum (that case, now reported as -68 um) is
    certified as a depth the motion never exceeds.
    """
    spline, collision, checked = retimed_case(robot, name, scale, degree, period)
    _assert_certified(robot, (_spline_motion(spline), _controller_motion(checked.points)),
                      collision, checked.min_clearance)


def test_certificate_refutes_a_minimum_one_micrometre_too_high(robot):
    """
    The certificate is no formality: 1 um above the true minimum is refuted.

    On the sharp minimum (a clearance curvature of ~300 m/s**2, FCL smooth there), 1 um is
    below the first samples' resolution: the refinement must find a sample under the target.
    """
    result, collision = _planned(robot, 'case2_cube_sharp', 7, 0.01)
    reported = result.min_clearance_m
    certificate = certify_clearance(*_spline_motion(result.spline), collision, reported + 1e-6)
    assert not certificate.certified
    assert certificate.sampled_min < reported + 1e-6
    assert certificate.rounds > 0


def test_certificate_catches_the_controller_entering_an_obstacle_between_sparse_points(robot):
    """
    A minimum sampled only at the points is refuted; so is "no contact", by a sample inside.

    The random scene at half its planned intervals, degree 5, published 0.95 s apart (the
    last case of ``test_minimum_clearance_is_the_brute_force_minimum``): sampled at the
    published points and on the spline's 10 ms grid, the clearance looks like +19 mm, but
    the controller's quintic between the two points enters an obstacle by 68 um for ~4 ms.
    """
    request = _request('random')
    planned = plan(request, robot)
    evaluator = TrajectoryEvaluator(robot, np.asarray(planned.trajectory['waypoints']),
                                    degree=5)
    collision = CollisionModel(robot, [obstacle_from_dict(e, i) for i, e in
                                       enumerate(request['obstacles'])])
    spline = evaluator.splines(0.5 * np.diff(planned.trajectory['waypoint_times'])[None])
    points = published_points(robot, spline, 1.0)
    on_grid = sample_times(float(spline.duration[0]), 0.01)
    sampled_only = min(collision.clearance(points.positions).min(),
                       collision.clearance(spline.evaluate(on_grid[None], 0)[0, 0]).min())
    assert sampled_only > 0.01
    controller = _controller_motion(points)
    assert not certify_clearance(*controller, collision, sampled_only - TOL).certified
    # Against 0 the refinement goes on until it samples the penetration itself.
    contact = certify_clearance(*controller, collision, 0.0)
    assert not contact.certified
    assert contact.sampled_min < -5e-5
