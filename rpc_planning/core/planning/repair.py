"""
Repair or back-off after the final check, for every constraint family (issue #17, item 3).

:func:`check_and_repair` verifies the trajectory as published (:func:`verify.verify`) and,
while a family is violated:

- velocity, acceleration, jerk, torque: stretch every interval by the factor the family's
  ``time_scale`` gives (v ~ 1/s, a ~ 1/s^2, j ~ 1/s^3, tau - G ~ 1/s^2), at least
  (1 + violation)^(1 / k) for what the controller's interpolation adds, and keep that
  violation as the family's optimiser back-off;
- joint limits, Eq. 5.55, collision (geometric: a slower traversal of the same path does not
  help): raise the family's optimiser back-off (joint limits by twice the violation;
  collision by 0.05 of the normalised joint-space penetration, a few mm at the thesis'
  obstacle sizes, per round; Eq. 5.55 has no slack and keeps 0) and re-optimise the
  intervals from the current ones (``reoptimise``), until two in a row cut none of the
  geometric violations by a quarter (:data:`STALLED`).

It ends OK when the check passes, or with the findings (family, joint, time, amount) when the
rounds are used up or no re-optimised feasible point exists.
"""
import dataclasses

import numpy as np

from rpc_planning.core.planning.verify import TOLERANCE, verify

MAX_ROUNDS = 8
COLLISION_BACKOFF_STEP = 0.05
#: STALLED_ROUNDS re-optimisations in a row whose checks each leave more than STALLED times
#: every geometric violation (collision, the joint range, Eq. 5.55; family by family, a
#: family the check before did not have does not count as progress) of the check before
#: end the repairs, with the least violating check seen (the sum of the geometric
#: violations: m of penetration, fractions of a range or of v_min, of one order here; a
#: check that only fails between the published points goes to that refusal instead, with
#: its sample_period advice). When MAX_ROUNDS run out first, the last check is the answer.
#: The back-off is not what such a contact needs, via points are (pipeline._plan). A
#: re-optimisation under a raised back-off starts infeasible and searches again (cold
#: starts, PSO), so it may land anywhere: the slow plan of bench_slow_cases.py went 3.9 mm
#: in, then 8.2, 8.4, 10.4, 10.1, 10.1, 9.9, 9.9 over seven re-optimisations of 1.5-1.9 s
#: each (12 s of a 22 s plan). One bad round is not enough to stop: test_safety_margin's
#: scene went 3.3 mm, 5.5, 3.7, 1.9, then clear.
STALLED = 0.75
STALLED_ROUNDS = 2


@dataclasses.dataclass
class CheckOutcome:
    """
    Result of :func:`check_and_repair`.

    Attributes
    ----------
    h : ndarray, shape (n_int,)
        Final intervals.
    spline : SplineBatch
        Their spline (a batch of one).
    verification : Verification
    repairs : list of str
        What was done, in order (empty when the first check passed).
    ok : bool
    message : str
        ``'trajectory planned'`` or which constraints fail, where and by how much.
    between_points : bool
        The refusal is only about the controller's interpolation between the published
        points (the spline itself holds): the message names a sample_period that works.

    """

    h: np.ndarray
    spline: object
    verification: object
    repairs: list
    ok: bool
    message: str
    between_points: bool = False


def describe(verification, joint_names, families=None):
    """One sentence per violated family: constraint, where and by how much."""
    parts = []
    for name in families or verification.violations:
        if verification.violations[name] > TOLERANCE:
            finding = verification.findings[name]
            if name == 'collision':
                parts.append(f'{finding.family}: {verification.violations[name]:.4f} m into '
                             f'an obstacle at t = {finding.time:.4f} s')
            else:
                parts.append(finding.describe(joint_names))
    return '; '.join(parts)


def _verify_intervals(evaluator, h, sample_period, collision):
    return verify(evaluator, evaluator.splines(h[None]), sample_period, collision)


def check_and_repair(evaluator, h, sample_period, collision=None, reoptimise=None,
                     max_rounds=MAX_ROUNDS, check=_verify_intervals):
    """
    Check the trajectory as published and repair it; see the module docstring.

    Parameters
    ----------
    evaluator : TrajectoryEvaluator
        Its constraint objects' ``backoff`` values are raised in place.
    h : ndarray, shape (n_int,)
        Intervals the optimiser returned.
    sample_period : float
        Spacing of the published points (verify.sample_times).
    collision : CollisionModel, optional
        FCL model for the clearance; None without obstacles.
    reoptimise : callable, optional
        ``reoptimise(h) -> h_new or None``: a local re-optimisation from h under the current
        back-offs (None: no feasible point found). Without it, geometric violations end the
        repair.
    max_rounds : int
        Repairs tried before giving up.
    check : callable
        ``check(evaluator, h, sample_period, collision) -> Verification``; verify.verify on
        the spline of h by default (the pipeline passes its ``_dense_check``).

    Returns
    -------
    CheckOutcome

    """
    h = np.asarray(h, float).copy()
    repairs = []
    names = list(evaluator.robot.joint_names)
    by_name = {c.name: c for c in evaluator.constraints}
    # The geometric violations before the last re-optimisation ({family: amount}), the
    # re-optimisations in a row that cut none of them by a quarter (STALLED), and the least
    # violating check seen (the sum of its geometric violations, h, spline, check).
    before_reoptimising, stalls, least = None, 0, None
    for _ in range(max_rounds):
        ver = check(evaluator, h, sample_period, collision)
        spline = ver.samples.spline
        if ver.ok:
            return CheckOutcome(h, spline, ver, repairs, True, 'trajectory planned')
        bad = [by_name[k] for k, v in ver.violations.items() if v > TOLERANCE]
        geometric = [c for c in bad if c.scale_order is None]
        now = {c.name: ver.violations[c.name] for c in geometric}
        if geometric and (least is None or sum(now.values()) < least[0]):
            least = (sum(now.values()), h, spline, ver)
        if geometric and before_reoptimising is not None:
            progressed = any(now.get(name, 0.0) < STALLED * amount
                             for name, amount in before_reoptimising.items())
            stalls = 0 if progressed else stalls + 1
        between_only = bool(geometric) and all(c.name in ver.between_points_only()
                                               for c in geometric)
        if stalls >= STALLED_ROUNDS and not between_only:
            last = ', '.join(f'{k} {v:.3g}' for k, v in now.items())
            earlier = ', '.join(f'{k} {v:.3g}' for k, v in before_reoptimising.items())
            _, h, spline, ver = least
            return CheckOutcome(h, spline, ver, repairs, False,
                                f'the repairs stopped: {STALLED_ROUNDS} re-optimisations in a '
                                f'row cut no geometric violation by a quarter (the last left '
                                f'{last}; {earlier} before it); the least: '
                                f'{describe(ver, names)}')
        if not geometric:
            scale = 1.0
            for c in bad:
                violation = ver.violations[c.name]
                need = (1.0 + violation) ** (1.0 / c.scale_order)
                exact = c.time_scale(ver.samples)
                if exact is not None:
                    need = max(need, float(exact[0]))
                scale = max(scale, need)
                c.backoff = max(c.backoff, violation)
            scale *= 1.0 + 1e-6
            repairs.append(f'slowed down by {100 * (scale - 1):.3g} % for '
                           + ', '.join(c.name for c in bad))
            h = h * scale
            continue
        if reoptimise is None:
            break
        if between_only:
            # Only the controller's interpolation between the points leaves the joint range
            # or enters an obstacle: no timing of the spline fixes that, denser points do.
            return _refuse_between_points(evaluator, h, sample_period, collision, check, ver,
                                          repairs)
        for c in bad:
            if c.has_slack:
                c.backoff += COLLISION_BACKOFF_STEP if c.name == 'collision' else \
                    2.0 * ver.violations[c.name] + 1e-6
        repairs.append('re-optimised with back-off on ' + ', '.join(
            f'{c.name} ({c.backoff:.3g})' for c in bad))
        before_reoptimising = now
        h_new = reoptimise(h)
        if h_new is None:
            message = describe(ver, names)
            return CheckOutcome(h, spline, ver, repairs, False,
                                f'no trajectory meets every limit after the repairs: '
                                f'{message}')
        h = np.asarray(h_new, float)
    ver = check(evaluator, h, sample_period, collision)
    spline = ver.samples.spline
    if ver.ok:
        return CheckOutcome(h, spline, ver, repairs, True, 'trajectory planned')
    if set(ver.between_points_only()) == {k for k, v in ver.violations.items()
                                          if v > TOLERANCE}:
        return _refuse_between_points(evaluator, h, sample_period, collision, check, ver,
                                      repairs)
    return CheckOutcome(h, spline, ver, repairs, False,
                        f'the final check of the trajectory fails after {len(repairs)} '
                        f'repairs: {describe(ver, names)}')


def _refuse_between_points(evaluator, h, sample_period, collision, check, ver, repairs):
    """
    Refuse a trajectory that breaks a limit only between its published points.

    Names the largest sample_period (halving, down to 1/128 of the requested one) at which
    the same trajectory passes the check.
    """
    period, works = float(sample_period), None
    for _ in range(7):
        period /= 2.0
        if check(evaluator, h, period, collision).ok:
            works = period
            break
    advice = f'use sample_period <= {works:.3g} s' if works is not None else \
        'use a much smaller sample_period'
    families = ver.between_points_only()
    message = (f'joint_trajectory_controller interpolates between the published points '
               f'({float(sample_period):g} s apart) outside the limits: '
               f'{describe(ver, list(evaluator.robot.joint_names), families)}; {advice}')
    return CheckOutcome(h, ver.samples.spline, ver, repairs, False, message,
                        between_points=True)


def describe_candidate(evaluator, h):
    """
    Say which families the optimiser's candidate h violates, where and by how much.

    Returns
    -------
    text : str
        The violated families (and those within their back-off), for the refusal.
    worst_time : float or None
        When the largest violation happens (s from the start) of a family that slowing down
        does not fix (joint range, collision: ``scale_order`` None), else of any; None when
        the evaluator's samples violate nothing.

    """
    samples = evaluator.sample(np.atleast_2d(h))
    names = list(evaluator.robot.joint_names)
    parts, backed_off, worst = [], [], None
    for c in evaluator.constraints:
        margin = float(c.margin(samples)[0])
        if margin > TOLERANCE:
            finding = c.locate(samples)
            parts.append(finding.describe(names))
            rank = (c.scale_order is None, finding.excess)
            if worst is None or rank > worst[0]:
                worst = rank, finding
        elif margin + c.backoff > TOLERANCE:
            backed_off.append(f'{c.name} (within {100 * c.backoff:.2g} % of its limit, the '
                              "optimiser's back-off)")
    worst_time = None if worst is None else float(worst[1].time)
    if parts or backed_off:
        return '; '.join(parts + backed_off), worst_time
    # The compiled optimiser samples more finely than the evaluator (red-team: "violates none
    # violated" for a torque the kernel saw 0.45 % over).
    return ("a limit between the evaluator's samples (the optimiser's finer samples found "
            'it)'), None
