"""Simulated pneumatic RPC: rigid body + LuGre friction + pneumatic actuators + controller.

ROS-free. ``step(state, command, dt)`` advances the plant by one control period; ``run``
drives it with the controller along a reference trajectory. See docs/simulator.md for the
equations, the parameters and which of them are assumed.

Plant (per control period, ``substeps`` sub-steps of length h):

* rigid body H(q) qdd + C(q, qd) qd + G(q) = tau_act - tau_f  (Eq. 4.32);
* LuGre friction per actuator (Table 6.3), tau_f = F_f / J, with the bristle state z advanced
  *exactly* for the velocity frozen over the sub-step: dz/dt = v - a z, a = |v| sigma0 / g(v),
  so z(t + h) = v / a + (z - v / a) exp(-a h). This exponential step is unconditionally stable
  for any sigma0 (up to 1.4e5 N/m here), where an explicit step would need h < 2 / a;
* actuator force F = A (p_a - p_b), limited to +-A (p_sup - p_atm) (section 6.1.2.1); with
  ``pressure_dynamics`` the chamber pressures follow valve mass flows and the adiabatic energy
  balance of each chamber (Richer & Hurmuzlu 2000), otherwise F follows the command at once;
* mechanics by a semi-implicit (symplectic) Euler step on (q, qd), second order overall with
  the friction split; halving h shows the expected convergence (test_sim.py).
"""
import dataclasses

import numpy as np

# Pneumatic constants (assumed; docs/simulator.md): air, 20 degC.
GAS_R = 287.0          # J/(kg K)
GAS_T = 293.15         # K
GAMMA = 1.4
VALVE_AREA = 1.2e-5    # m^2, maximum orifice area of a 1/8" proportional valve (assumed)
DEAD_VOLUME = 5.0e-6   # m^3, per chamber (assumed)
DISCHARGE = 0.8        # discharge coefficient C_d (assumed)
CRITICAL = 0.528       # critical pressure ratio of air


@dataclasses.dataclass
class SimState:
    """Plant state. All arrays have shape (5,); pressures are None without pressure dynamics."""

    t: float
    q: np.ndarray
    qd: np.ndarray
    z: np.ndarray
    p_a: np.ndarray = None
    p_b: np.ndarray = None
    force: np.ndarray = None    # actuator forces being applied (N)

    def copy(self):
        return SimState(self.t, self.q.copy(), self.qd.copy(), self.z.copy(),
                        None if self.p_a is None else self.p_a.copy(),
                        None if self.p_b is None else self.p_b.copy(),
                        None if self.force is None else self.force.copy())


@dataclasses.dataclass
class SimConfig:
    """Simulator options."""

    friction: bool = True
    pressure_dynamics: bool = False
    substeps: int = 2
    position_noise: float = 0.0        # std of additive sensor noise (joint units)
    position_quantum: float = 0.0      # encoder quantisation step (joint units), 0 = off
    seed: int = 0


def _orifice_flow(p_up, p_down, area):
    """Mass flow through an orifice (kg/s), choked or subsonic (ISO 6358 form)."""
    ratio = np.clip(p_down / p_up, 0.0, 1.0)
    subsonic = np.sqrt(np.clip(1 - ((ratio - CRITICAL) / (1 - CRITICAL)) ** 2, 0, None))
    psi = np.where(ratio <= CRITICAL, 1.0, subsonic)
    return DISCHARGE * area * p_up * np.sqrt(GAMMA / (GAS_R * GAS_T)) * \
        (2 / (GAMMA + 1)) ** ((GAMMA + 1) / (2 * (GAMMA - 1))) * psi


class Simulator:
    """The plant. ``robot`` is an :class:`RpcRobot`."""

    def __init__(self, robot, config=None):
        self.robot = robot
        self.config = config or SimConfig()
        self.rng = np.random.default_rng(self.config.seed)
        self.force_limit = robot.actuator_force_capacity()
        lower, upper = robot.joint_limits
        self.y_min = lower / robot.transmission
        self.stroke = (upper - lower) / robot.transmission

    def initial_state(self, q0):
        q0 = np.asarray(q0, dtype=float)
        state = SimState(0.0, q0.copy(), np.zeros(5), np.zeros(5), force=np.zeros(5))
        if self.config.pressure_dynamics:
            # Pressures that hold the initial gravity load.
            force = self.robot.actuator_forces(self.robot.gravity(q0))
            mid = 0.5 * (self.robot.p_supply + self.robot.p_atm)
            dp = force / self.robot.actuator_area
            state.p_a, state.p_b = mid + dp / 2, mid - dp / 2
            state.force = force
        return state

    def mass_and_bias(self, q, qd):
        """H(q) and C(q, qd) qd + G(q) from one closed-form inverse-dynamics call (7 rows)."""
        rows_q = np.broadcast_to(q, (7, 5))
        rows_qd = np.zeros((7, 5))
        rows_qd[5] = qd
        rows_qdd = np.zeros((7, 5))
        rows_qdd[:5] = np.eye(5)
        tau = self.robot.inverse_dynamics(rows_q, rows_qd, rows_qdd)
        gravity = tau[6]
        return (tau[:5] - gravity).T, tau[5]

    # ------------------------------------------------------------------ plant pieces
    def friction_z_step(self, z, v, h):
        """Exact bristle update for frozen actuator velocity v over h (Eq. 4.14)."""
        lugre = self.robot.lugre
        a = np.abs(v) * lugre.sigma0 / lugre.g(v)
        decay = np.exp(-a * h)
        with np.errstate(divide='ignore', invalid='ignore'):
            z_ss = np.where(a > 0, v / np.where(a > 0, a, 1.0), z)
        z_new = np.where(a > 0, z_ss + (z - z_ss) * decay, z)
        z_dot = (z_new - z) / h
        return z_new, z_dot

    def pressure_step(self, state, command_force, v, h):
        """Chamber pressure dynamics: valve flows and the adiabatic energy balance.

        The valve spool u in [-1, 1] comes from a proportional force loop (the controller's
        pneumatic stage), u = (F_cmd - F) / F_max * K_valve; chamber a fills from the supply
        for u > 0 and exhausts for u < 0, chamber b the opposite.
        """
        r = self.robot
        area = r.actuator_area
        y = state.q / r.transmission - self.y_min
        vol_a = DEAD_VOLUME + area * y
        vol_b = DEAD_VOLUME + area * (self.stroke - y)
        force = area * (state.p_a - state.p_b)
        u = np.clip(8.0 * (command_force - force) / self.force_limit, -1.0, 1.0)
        orifice = np.abs(u) * VALVE_AREA
        supply, atm = r.p_supply, r.p_atm
        fill_a = _orifice_flow(supply, state.p_a, orifice)
        vent_a = _orifice_flow(state.p_a, atm, orifice)
        fill_b = _orifice_flow(supply, state.p_b, orifice)
        vent_b = _orifice_flow(state.p_b, atm, orifice)
        m_a = np.where(u > 0, fill_a, -vent_a)
        m_b = np.where(u > 0, -vent_b, fill_b)
        # Richer & Hurmuzlu: dp/dt = gamma R T m / V - gamma p A dy/dt / V (per chamber)
        dpa = GAMMA * (GAS_R * GAS_T * m_a - state.p_a * area * v) / vol_a
        dpb = GAMMA * (GAS_R * GAS_T * m_b + state.p_b * area * v) / vol_b
        state.p_a = np.clip(state.p_a + h * dpa, atm, supply)
        state.p_b = np.clip(state.p_b + h * dpb, atm, supply)
        return area * (state.p_a - state.p_b)

    def step(self, state, command, dt):
        """Advance the plant by dt under a commanded joint torque vector.

        Parameters
        ----------
        state : SimState
        command : ndarray, shape (5,)
            Commanded joint torques/forces (the controller output, before saturation).
        dt : float

        Returns
        -------
        SimState
            A new state (the input is not modified).
        """
        r = self.robot
        cfg = self.config
        s = state.copy()
        h = dt / cfg.substeps
        command_force = np.clip(r.actuator_forces(np.asarray(command, float)),
                                -self.force_limit, self.force_limit)
        for _ in range(cfg.substeps):
            v = s.qd / r.transmission
            if cfg.pressure_dynamics:
                force = self.pressure_step(s, command_force, v, h)
            else:
                force = command_force
            s.force = force
            tau = force / r.transmission
            if cfg.friction:
                s.z, z_dot = self.friction_z_step(s.z, v, h)
                friction = r.lugre.sigma0 * s.z + r.lugre.sigma1 * z_dot + r.lugre.sigma2 * v
                tau = tau - friction / r.transmission
            h_mat, bias = self.mass_and_bias(s.q, s.qd)
            qdd = np.linalg.solve(h_mat, tau - bias)
            s.qd = s.qd + h * qdd
            s.q = s.q + h * s.qd
            # Mechanical end stops of the cylinders: stop at the stroke ends.
            lower, upper = r.joint_limits
            hit = (s.q < lower) | (s.q > upper)
            s.q = np.clip(s.q, lower, upper)
            s.qd = np.where(hit, 0.0, s.qd)
        s.t = state.t + dt
        return s

    def measure(self, state):
        """Sensor model: noise then quantisation of the joint positions."""
        q = state.q
        if self.config.position_noise > 0:
            q = q + self.rng.normal(scale=self.config.position_noise, size=5)
        if self.config.position_quantum > 0:
            q = np.round(q / self.config.position_quantum) * self.config.position_quantum
        return q


@dataclasses.dataclass
class Gains:
    """Computed-torque (TCCA) gains per joint, Table 6.15. Arrays of shape (5,).

    How each enters (docs/simulator.md): lam builds the sliding surface s = de + lam e and the
    reference velocity qd_r = qd_d - lam e; kd is the damping on s in the mechanical law
    tau = H qdd_r + C qd_r + G + tau_f_hat - kd s. ka and kt are the gains of the real
    controller's pneumatic (force) stage; the simulator's valve closes its own proportional
    force loop (``Simulator.pressure_step``), so ka and kt are carried but not used.
    """

    ka: np.ndarray
    kt: np.ndarray
    lam: np.ndarray
    kd: np.ndarray

    @classmethod
    def table_6_15(cls):
        return cls(ka=np.array([2.0, 300.0, 40.0, 30.0, 70.0]),
                   kt=np.array([150.0, 1000.0, 1000.0, 20.0, 6.0]),
                   lam=np.array([30.0, 30.0, 30.0, 30.0, 70.0]),
                   kd=np.array([30.0, 200.0, 190.0, 0.5, 0.088]))


class Controller:
    """Computed torque with friction compensation (the thesis' TCCA, section 6.4)."""

    def __init__(self, robot, gains=None, friction_compensation=True):
        self.robot = robot
        self.gains = gains or Gains.table_6_15()
        self.friction_compensation = friction_compensation

    def command(self, q, qd, q_ref, qd_ref, qdd_ref, effort_ref=None):
        """Joint torque command, shape (5,)."""
        g = self.gains
        e = q - q_ref
        de = qd - qd_ref
        s = de + g.lam * e
        qd_r = qd_ref - g.lam * e
        qdd_r = qdd_ref - g.lam * de
        r = self.robot
        # Slotine-Li form with C evaluated at (q, qd_r) in place of C(q, qd) qd_r: the same to
        # first order in the error and one inverse-dynamics call instead of a Christoffel sum.
        tau = r.inverse_dynamics(q, qd_r, qdd_r) - g.kd * s
        if self.friction_compensation:
            # Steady-state LuGre of the reference velocity (Eq. 4.16), mapped to the joint.
            tau = tau + r.lugre.steady_state_force(qd_ref / r.transmission) / r.transmission
        return tau


@dataclasses.dataclass
class Reference:
    """A reference trajectory sampled at times t: arrays (n,) and (n, 5)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    effort: np.ndarray = None

    def at(self, time):
        """Linear interpolation of the samples; holds the last point after the end."""
        time = float(np.clip(time, self.t[0], self.t[-1]))
        k = int(np.clip(np.searchsorted(self.t, time) - 1, 0, len(self.t) - 2))
        w = (time - self.t[k]) / (self.t[k + 1] - self.t[k])
        blend = [None if a is None else (1 - w) * a[k] + w * a[k + 1]
                 for a in (self.q, self.qd, self.qdd, self.effort)]
        return tuple(blend)


def run(simulator, controller, reference, dt=1e-3, state=None, duration=None, progress=None):
    """Closed loop along ``reference``.

    Returns
    -------
    dict
        ``t`` (n,), ``q``, ``qd``, ``q_ref``, ``force``, ``command`` (n, 5) and ``final`` state.
    """
    state = state or simulator.initial_state(reference.q[0])
    duration = duration if duration is not None else float(reference.t[-1] - reference.t[0])
    n = int(round(duration / dt))
    log = {k: np.zeros((n + 1, 5)) for k in ('q', 'qd', 'q_ref', 'force', 'command')}
    log['t'] = np.zeros(n + 1)
    for k in range(n + 1):
        q_ref, qd_ref, qdd_ref, effort = reference.at(reference.t[0] + state.t)
        q_meas = simulator.measure(state)
        cmd = controller.command(q_meas, state.qd, q_ref, qd_ref, qdd_ref, effort)
        log['t'][k], log['q'][k], log['qd'][k], log['q_ref'][k] = state.t, state.q, state.qd, \
            q_ref
        log['force'][k], log['command'][k] = state.force, cmd
        if k < n:
            state = simulator.step(state, cmd, dt)
        if progress is not None and k % 1000 == 0:
            progress(k, n)
    log['final'] = state
    return log


def tracking_errors(log):
    """Per-joint max and mean absolute tracking error and the time of the max (Tables 6.17,
    6.18)."""
    err = np.abs(log['q'] - log['q_ref'])
    i = np.argmax(err, axis=0)
    return dict(max=err.max(0).tolist(), mean=err.mean(0).tolist(),
                time_of_max=log['t'][i].tolist())
