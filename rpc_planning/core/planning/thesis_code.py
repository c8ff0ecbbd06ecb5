"""
``force_thesis_code``: the objective variant that reproduces Table 6.19 (thesis section 6.3.3).

Eq. 5.45 with the printed model (Eq. 5.50, gravity G of Annex A) cannot give Table 6.19:
joint 2 alone holds g1 = 145.353 N for the whole motion, so the integral exceeds 2.1e5 N^2 s
at the thesis' 9.94 s, three times the published 6.674e4, and its optimum is ~2 s, not 10 s.
``docs/reproduction.md`` ("The objective behind Table 6.19") solves the inverse problem on the
round-trip T5 whose intervals reproduce the 15 kinematic peaks of the FMA row. What fits:

* **time-normalised objective**: (1/T) * integral of sum_i F_i^2 dt, i.e. the mean squared
  actuator force (the thesis prints the objective in "N"). A constant load then costs the
  same at any duration, the inertial part falls with T, and the optimum is the slowest motion
  the Stribeck minimum velocity of joint 1 (Eq. 5.55, Table 6.4) allows: 9.94 s.
* **loads, fitted to the FMA torque peaks** (one constant per joint, everything else is the
  printed model without gravity): joint 2 carries 140.75 N (14.35 kg x 9.81, below g1: at rest
  at t = 0, the printed model already gives 145.35 N > 143.41), joint 3, horizontal, carries
  124.35 N (12.68 kg x 9.81, between Table 4.4's m3 + m4 + m5 = 12.745 kg and h33 = 13.057 kg),
  joint 1 a gravity-like -32.87 sin(theta1) N m; joints 4 and 5 none (the printed g2 cos(theta4)
  = 1.28 N m on joint 4 is 30 times the published 0.0409 N m peak).

The three loads are fitted (three numbers for three peaks); the objective value, the PSO and GA
rows and the interval optimality are predictions, measured in ``docs/reproduction.md``.
The time average is 2-8 % above Table 6.19 (depending on the intervals, which the peaks leave
loose); ``force_thesis_code_intervals`` averages the same forces per interval (each interval
sampled alike, as a code that evaluates the spline interval by interval and averages all its
samples would) and is within 1 % of all three rows with every constraint satisfied. This
is a reconstruction of what the thesis' code evidently computed, not a physical model: use it
to reproduce Table 6.19, not to plan for the real robot.
"""
import numpy as np
from scipy.integrate import simpson

# Fitted by tools/reproduce.py (section "variant") to the Table 6.19 FMA torque peaks on the
# round-trip T5 (config/scenarios/t5_roundtrip.yaml); test_reproduce.py checks the refit.
THESIS_CODE_LOADS = {'joint1_sin_theta1': -32.869, 'joint2': 140.752, 'joint3': 124.349}


def thesis_code_torques(robot, q, qd, qdd, loads=None):
    """
    Joint efforts as the thesis' code evidently computed them.

    Parameters
    ----------
    robot : RpcRobot
        The printed model (inertia and Coriolis terms).
    q : ndarray, shape (..., 5)
        Joint positions.
    qd : ndarray, shape (..., 5)
        Joint velocities.
    qdd : ndarray, shape (..., 5)
        Joint accelerations.
    loads : dict, optional
        Overrides :data:`THESIS_CODE_LOADS`.

    Returns
    -------
    ndarray, shape (..., 5)
        H q'' + C q' (printed model, no gravity) plus the fitted loads.

    """
    loads = THESIS_CODE_LOADS if loads is None else loads
    tau = robot.inverse_dynamics(q, qd, qdd, gravity=False)
    tau[..., 0] += loads['joint1_sin_theta1'] * np.sin(q[..., 0])
    tau[..., 1] += loads['joint2']
    tau[..., 2] += loads['joint3']
    return tau


def force_thesis_code(robot, t, q, qd, qdd, loads=None):
    """
    Mean squared actuator force (1/T) int sum_i (J tau_tc)_i^2 dt (Eq. 5.45, 5.50 variant).

    Parameters
    ----------
    robot : RpcRobot
        The printed model and its transmission J.
    t : ndarray, shape (n_cand, n_t)
        Uniform sample times per candidate.
    q : ndarray, shape (n_cand, n_t, 5)
        Joint positions.
    qd : ndarray, shape (n_cand, n_t, 5)
        Joint velocities.
    qdd : ndarray, shape (n_cand, n_t, 5)
        Joint accelerations.
    loads : dict, optional
        Overrides :data:`THESIS_CODE_LOADS`.

    Returns
    -------
    ndarray, shape (n_cand,)

    """
    force = robot.actuator_forces(thesis_code_torques(robot, q, qd, qdd, loads))
    duration = t[:, -1] - t[:, 0]
    return simpson(np.sum(force ** 2, axis=-1), x=t, axis=1) / duration


_GAUSS = np.polynomial.legendre.leggauss(16)


def force_thesis_code_intervals(robot, spline, loads=None):
    """
    Mean over the time intervals of each interval's mean squared actuator force.

    (1/n) sum_i (1/h_i) int_{t_i}^{t_i+1} sum_j (J tau_tc)_j^2 dt, n the number of
    intervals h_i (Eq. 5.46) and tau_tc as in :func:`force_thesis_code`. This is what a code
    computes that samples every interval h_i with the same number of points, whatever its
    length, and averages all samples (the B-spline parameter normalised per interval, where
    :func:`force_thesis_code` normalises the whole motion): short intervals weigh more.
    docs/reproduction.md ("The objective behind Table 6.19") measures it against Table 6.19.
    Each interval is integrated by 16-point Gauss-Legendre.

    Parameters
    ----------
    robot : RpcRobot
        The printed model and its transmission J.
    spline : SplineBatch or T7MSpline
        Its ``times`` (n_cand, n_wp) are the waypoint times.
    loads : dict, optional
        Overrides :data:`THESIS_CODE_LOADS`.

    Returns
    -------
    ndarray, shape (n_cand,)

    """
    nodes, weights = _GAUSS
    start, stop = spline.times[:, :-1, None], spline.times[:, 1:, None]
    t = start + 0.5 * (stop - start) * (nodes + 1.0)                 # (n_cand, n_int, 16)
    n_cand, n_int = t.shape[:2]
    states = spline.evaluate(t.reshape(n_cand, -1), 2)
    force = robot.actuator_forces(thesis_code_torques(robot, states[0], states[1], states[2],
                                                      loads))
    square = np.sum(force ** 2, axis=-1).reshape(n_cand, n_int, nodes.size)
    return 0.5 * np.mean(square @ weights, axis=1)
