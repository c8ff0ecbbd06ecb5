"""
The objective and torque experiments behind docs/reproduction.md, Table 6.19.

Which reading of Eq. 5.45 gives Table 6.19's objective and torque peaks (the inverse problem
of issue 16), how well the peaks determine the objective (interval identifiability), whether
the thesis' intervals are optimal under the ``force_thesis_code`` variant, and which models of
joints 4 and 5 give their torque peaks.
"""
import numpy as np
from scipy.integrate import simpson
from scipy.optimize import brentq, least_squares, minimize

from rpc_planning.core.planning.constraints import stribeck_violation
from rpc_planning.core.planning.thesis_code import force_thesis_code, \
    force_thesis_code_intervals, thesis_code_torques
from rpc_planning.core.planning.trajectory import interpolate
from thesis_analysis import symmetric


def objective_interpretations(robot, t, q, qd, qdd):
    """
    Eq. 5.45 under the readings tried so far and the thesis-code variant.

    Returns
    -------
    list of (name, objective, torque peaks (5,))

    """
    duration = t[-1] - t[0]
    tau_in = robot.inverse_dynamics(q, qd, qdd, gravity=False)
    grav = robot.gravity(q)
    tau = tau_in + grav
    jmat = robot.transmission

    def integral(force):
        return float(simpson(np.sum(force ** 2, -1), x=t))

    joint3_gravity = tau.copy()
    joint3_gravity[:, 2] += robot.config.published_dynamics.h33 * robot.gravity_acceleration
    hqdd = np.einsum('nij,nj->ni', robot.mass_matrix(q), qdd)
    tc = thesis_code_torques(robot, q, qd, qdd)
    return [
        ('Eq. 5.45 with gravity (printed model, our `force`)', integral(jmat * tau), tau),
        ('without gravity (our `force_inertial`)', integral(jmat * tau_in), tau_in),
        ("F = J H q'' only", integral(jmat * hqdd), hqdd),
        ('time average of the first', integral(jmat * tau) / duration, tau),
        ('gravity also on joint 3 (h33 g)', integral(jmat * joint3_gravity), joint3_gravity),
        ('thesis-code loads, integral', integral(jmat * tc), tc),
        ('thesis-code loads, time average (`force_thesis_code`)',
         float(force_thesis_code(robot, t[None], q[None], qd[None], qdd[None])[0]), tc),
    ]


def optimal_shape(robot, way, h_ref, degree=5, n=401, objective='force_thesis_code',
                  v_min=None):
    """
    Minimise an objective over the symmetric interval shape at the duration of h_ref.

    ``objective``: 'force_thesis_code', 'force_thesis_code_intervals' or 'force_inertial'
    (Eq. 5.45 without gravity). Returns the optimal intervals (n_int,). SLSQP from the
    reference shape and from uniform; with ``v_min`` also subject to Eq. 5.55 (our reading,
    2001 samples, 0.2 % margin).
    """
    n_int = len(h_ref)
    n_free = (n_int + 1) // 2
    total = float(np.sum(h_ref))

    def cost(x):
        h = symmetric(x, n_int)
        spline = interpolate(way, h[None], degree)
        if objective == 'force_thesis_code_intervals':
            return float(force_thesis_code_intervals(robot, spline)[0])
        t, states = spline.sample(n)
        if objective == 'force_inertial':
            tau = robot.inverse_dynamics(states[0], states[1], states[2], gravity=False)
            return float(simpson(np.sum(robot.actuator_forces(tau) ** 2, -1), x=t, axis=1)[0])
        return float(force_thesis_code(robot, t, states[0], states[1], states[2])[0])

    cons = [{'type': 'eq', 'fun': lambda x: np.sum(symmetric(x, n_int)) - total}]
    if v_min is not None:
        def stribeck_margin(x):
            t, states = interpolate(way, symmetric(x, n_int)[None], degree).sample(2001)
            return -stribeck_violation(states[1], 1.002 * v_min)

        cons.append({'type': 'ineq', 'fun': stribeck_margin})
    best = None
    for x0 in (h_ref[:n_free], np.full(n_free, total / n_int)):
        sol = minimize(cost, x0, method='SLSQP', constraints=cons,
                       bounds=[(0.05, total)] * n_free, options={'ftol': 1e-10, 'maxiter': 300})
        if best is None or sol.fun < best.fun:
            best = sol
    return symmetric(best.x, n_int)


def stribeck_scale(robot, way, h, degree=5, joint=0):
    """
    Smallest slow-down s >= 1 at which ``joint`` violates Eq. 5.55 (its Stribeck minimum).

    The thesis' reading (section 5.2.2.3: t1, t2 are the instants the joint reaches the
    Stribeck velocity) makes the minimum speed binding once the motion is slow enough.
    """
    v_min = robot.limits.velocity_min[joint:joint + 1]

    def violation(scale):
        t, states = interpolate(way, (scale * np.asarray(h))[None], degree).sample(4001)
        v = states[1][..., joint:joint + 1]
        never = float(np.abs(v).max() < v_min[0])
        return max(float(stribeck_violation(v, v_min)[0]), never)

    grid = np.linspace(0.9, 1.3, 81)
    values = np.array([violation(s) for s in grid])
    bad = np.nonzero(values > 0)[0]
    if bad.size == 0:
        return None, values
    first = bad[bad > 0][0] if np.any(bad > 0) else bad[0]
    if first == 0:
        return float(grid[0]), values
    return float(brentq(lambda s: violation(s) - 1e-9, grid[first - 1], grid[first])), values


def gravity_tilt_fit(robot, q, qd, qdd, torque):
    """Best single tilted gravity vector for the first three torque peaks (rejected variant)."""
    masses = np.array([b.mass for b in robot.bodies])
    basis = np.empty(q.shape + (3,))
    eps = 1e-6
    for j in range(5):
        dq = np.zeros(5)
        dq[j] = eps
        diff = robot.body_com_positions(q + dq) - robot.body_com_positions(q - dq)
        basis[:, j] = np.einsum('b,bnk->nk', masses, diff / (2 * eps))
    tau_in = robot.inverse_dynamics(q, qd, qdd, gravity=False)

    def peaks(acc):
        return np.abs(tau_in - basis @ acc).max(0)

    sol = least_squares(lambda a: np.log(peaks(a)[:3] / np.asarray(torque[:3])),
                        np.array([0.0, 0.0, -9.81]))
    return sol.x, peaks(sol.x)


def joint1_forms(robot, q, qd, qdd, torque, loads):
    """
    Objective (time average, Eq. 5.45) for one-parameter joint-1 loads fitted to its peak.

    Joints 2 and 3 keep ``loads``; joint 1 carries -k f(q) with k from the joint-1 peak.

    Returns
    -------
    list of (form, k, objective)

    """
    tau_in = robot.inverse_dynamics(q, qd, qdd, gravity=False)
    t = np.linspace(0.0, 1.0, len(q))
    out = []
    for name, shape in (('-k sin(theta1)', np.sin(q[:, 0])), ('-k theta1', q[:, 0])):
        k = brentq(lambda k: np.abs(tau_in[:, 0] - k * shape).max() - torque[0], 0.0, 200.0)
        tau = tau_in.copy()
        tau[:, 0] -= k * shape
        tau[:, 1] += loads['joint2']
        tau[:, 2] += loads['joint3']
        out.append((name, k, float(simpson(np.sum(robot.actuator_forces(tau) ** 2, -1), x=t))))
    return out


def free_optimum(robot, way, objective_joints=(0, 1, 2, 4), seed=0):
    """
    PSO on ``force_thesis_code`` over the six free intervals, the duration free.

    The Stribeck rule of Eq. 5.55 applies on the given joints, and every moving joint must
    reach v_min.

    Returns
    -------
    h : ndarray, shape (12,)

    """
    from rpc_planning.core.planning import optim
    v_min = robot.limits.velocity_min

    def problem(x):
        h = symmetric_batch(np.exp(x))
        t, states = interpolate(way, h, 5).sample(201)
        value = force_thesis_code(robot, t, states[0], states[1], states[2])
        violation = np.zeros(len(x))
        for j in objective_joints:
            v = states[1][..., j:j + 1]
            never = np.maximum(0.0, 1.0 - np.abs(v).max(axis=(1, 2)) / v_min[j])
            violation = np.maximum(violation, np.maximum(
                stribeck_violation(v, v_min[j:j + 1]), never))
        return value, violation

    bounds = (np.full(6, np.log(0.1)), np.full(6, np.log(5.0)))
    result = optim.minimize('pso', problem, bounds, seed=seed,
                            settings=optim.Settings(population=30, iterations=300))
    return symmetric(np.exp(result.x), 12)


def symmetric_batch(half):
    """(n, k) halves -> (n, 2k) round-trip interval vectors."""
    return np.concatenate((half, half[:, ::-1]), axis=1)


def _objective(robot, way, h, n, name='force_thesis_code'):
    spline = interpolate(way, np.asarray(h)[None], 5)
    if name == 'force_thesis_code_intervals':
        return float(force_thesis_code_intervals(robot, spline)[0])
    t, states = spline.sample(n)
    return float(force_thesis_code(robot, t, states[0], states[1], states[2])[0])


def objective_range(robot, way, target, duration, starts, tol=0.01, v_min=None,
                    stribeck_samples=None, extremes=('min', 'max'),
                    objective='force_thesis_code'):
    """
    Lowest and highest ``force_thesis_code`` over the intervals that reproduce the peaks.

    Over the symmetric intervals with the motion time ``duration`` and all 15 kinematic peaks
    within ``tol`` of ``target`` (3, 5) (and, with ``v_min``, Eq. 5.55 in our reading), SLSQP
    from each of ``starts`` (free halves, (k, 6)); the optimiser samples 2001 points, the
    result is re-measured at 4001 and kept only when it meets the peak tolerance there.
    A zero entry of ``v_min`` exempts that joint from Eq. 5.55. With ``stribeck_samples``
    Eq. 5.55 is read off that many uniform samples only (both ends included), as a code that
    checks its constraints at a coarse time grid would (``stribeck_at_samples``).
    ``objective``: 'force_thesis_code' or 'force_thesis_code_intervals'.

    Returns
    -------
    dict
        'min' and 'max': (objective, h (12,), worst peak error) or None when none was found.

    """
    def full(x):
        return symmetric(x, 12)

    def peaks_margin(x):
        t, states = interpolate(way, full(x)[None], 5).sample(2001)
        peaks = np.abs(states[1:4, 0]).max(axis=1)
        return 0.99 * tol - np.abs(np.log(peaks / target)).ravel()

    constraints = [{'type': 'eq', 'fun': lambda x: full(x).sum() - duration},
                   {'type': 'ineq', 'fun': peaks_margin}]

    def stribeck(h, n, scale=1.0):
        if stribeck_samples is not None:
            return stribeck_at_samples(way, h, scale * v_min, stribeck_samples)
        t, states = interpolate(way, h[None], 5).sample(n)
        return float(stribeck_violation(states[1], scale * v_min)[0])

    if v_min is not None:
        constraints.append({'type': 'ineq',
                            'fun': lambda x: -stribeck(full(x), 2001, 1.002)})
    out = {}
    for key, sign in (('min', 1.0), ('max', -1.0)):
        if key not in extremes:
            continue
        best = None
        for x0 in starts:
            sol = minimize(lambda x: sign * _objective(robot, way, full(x), 1001,
                                                       objective) / 6.67e4,
                           np.asarray(x0, float), method='SLSQP', constraints=constraints,
                           bounds=[(0.1, 5.0)] * 6, options={'maxiter': 200, 'ftol': 1e-10})
            h = full(sol.x)
            t, states = interpolate(way, h[None], 5).sample(4001)
            worst = float(np.abs(np.abs(states[1:4, 0]).max(axis=1) / target - 1).max())
            feasible = v_min is None or stribeck(h, 4001) <= 0
            if worst > tol or not feasible:
                continue
            value = _objective(robot, way, h, 4001, objective)
            if best is None or sign * value < sign * best[0]:
                best = (value, h, worst)
        out[key] = best
    return out


def knot_span_average(robot, way, h):
    """
    Average the mean squared force over the knot spans instead of the intervals.

    The degree-5 virtual knots (Eq. 5.16, 5.17) split the first and the last interval at
    their midpoints: 14 spans for 12 intervals.
    """
    nodes, weights = np.polynomial.legendre.leggauss(16)
    spline = interpolate(way, np.asarray(h)[None], 5)
    times = np.r_[0.0, np.cumsum(h)]
    edges = np.r_[times[0], 0.5 * (times[0] + times[1]), times[1:-1],
                  0.5 * (times[-2] + times[-1]), times[-1]]
    means = []
    for a, b in zip(edges[:-1], edges[1:]):
        q, qd, qdd = spline.evaluate((a + 0.5 * (b - a) * (nodes + 1.0))[None], 2)[:, 0]
        force = robot.actuator_forces(thesis_code_torques(robot, q, qd, qdd))
        means.append(0.5 * np.sum(force ** 2, -1) @ weights)
    return float(np.mean(means))


def stribeck_at_samples(way, h, v_min, n):
    """
    Eq. 5.55 (our reading) on ``n`` uniform samples of the spline only (both ends).

    ``n = 'knots'``: at the waypoint times only (the knots of Eq. 5.14).
    """
    spline = interpolate(way, np.asarray(h)[None], 5)
    if n == 'knots':
        velocity = spline.evaluate(np.r_[0.0, np.cumsum(h)][None], 1)[1]
    else:
        velocity = spline.sample(n)[1][1]
    return float(stribeck_violation(velocity, v_min)[0])


def own_joint_torques(q_dot, q_ddot, inertia=None, viscous=None):
    """
    Joints 4 and 5 driven only by their own motion: tau = I q'' + b q' (shape (n, 2)).

    Table 6.14 prints zero torques on joints 4 and 5 while joints 1-3 move and the tool is
    held still, so the thesis' joint-4/5 torques carry no gravity and no coupling from the
    other joints; these one-parameter models are what is left.
    """
    tau = np.zeros_like(q_dot)
    if inertia is not None:
        tau = tau + np.asarray(inertia) * q_ddot
    if viscous is not None:
        tau = tau + np.asarray(viscous) * q_dot
    return tau


def joint45_models(robot, states_by_row, table, masses, lugre):
    """
    Joint-4/5 torque peaks of Table 6.19 under candidate models.

    Parameters
    ----------
    robot : RpcRobot
        The printed model (for the first two models) and the transmission J.
    states_by_row : dict
        row -> (q, qd, qdd), each (n, 5), at that row's fitted intervals.
    table : dict
        Table 6.19 rows (their 'torque' peaks).
    masses : sequence of float
        Table 6.2's equivalent masses M_i (Eq. 4.36-4.41).
    lugre : LugreParams-like
        Table 6.3 friction (``robot.config.lugre``: f_coulomb, f_static, sigma2, v_stribeck).

    Returns
    -------
    list of (name, parameters text, {row: peaks (2,)})
        One-parameter models are fitted on the FMA row; PSO and GA are predictions.

    """
    jmat = robot.transmission[3:5]
    q, qd, qdd = states_by_row['fma']
    fma = np.asarray(table['fma']['torque'][3:5])
    inertia = fma / np.abs(qdd[:, 3:5]).max(0)
    viscous = fma / np.abs(qd[:, 3:5]).max(0)
    equivalent = np.asarray(masses[3:5]) / jmat ** 2      # M_i on the piston, Eq. 4.38-4.41

    def lugre_torque(v):
        y_dot = v / jmat
        fc, fs = np.asarray(lugre.f_coulomb[3:5]), np.asarray(lugre.f_static[3:5])
        g = fc + (fs - fc) * np.exp(-(y_dot / np.asarray(lugre.v_stribeck[3:5])) ** 2)
        return (np.sign(y_dot) * g + np.asarray(lugre.sigma2[3:5]) * y_dot) / jmat

    models = [
        ('printed model with gravity (Eq. 4.32, our `force`)', '',
         lambda q, qd, qdd: robot.inverse_dynamics(q, qd, qdd)[:, 3:5]),
        ('printed model without gravity (`force_thesis_code`)', '',
         lambda q, qd, qdd: robot.inverse_dynamics(q, qd, qdd, gravity=False)[:, 3:5]),
        ("equivalent mass on the piston, M_i q'' / J_i² (Table 6.2)",
         f'I = {equivalent[0]:.4g}, {equivalent[1]:.4g} kg m²',
         lambda q, qd, qdd: own_joint_torques(qd[:, 3:5], qdd[:, 3:5], equivalent)),
        ('LuGre steady-state friction (Table 6.3)', '',
         lambda q, qd, qdd: lugre_torque(qd[:, 3:5])),
        ("own inertia I q'', fitted on FMA", f'I = {inertia[0]:.4g}, {inertia[1]:.4g} kg m²',
         lambda q, qd, qdd: own_joint_torques(qd[:, 3:5], qdd[:, 3:5], inertia)),
        ("own viscous b q', fitted on FMA", f'b = {viscous[0]:.4g}, {viscous[1]:.4g} N m s',
         lambda q, qd, qdd: own_joint_torques(qd[:, 3:5], qdd[:, 3:5], None, viscous)),
    ]
    return [(name, text, {row: np.abs(model(*s)).max(0) for row, s in states_by_row.items()})
            for name, text, model in models]
