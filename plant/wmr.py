"""The slip-disturbed WMR plant: eqs (1)-(3) with input disturbance (27) and slips (28).

State ``(x, y, theta, phi_R, phi_L, phi_dot_R, phi_dot_L)``: pose of the axle centre M
(m, m, rad), wheel angles (rad) and wheel speeds (rad/s).  Inputs tau_R, tau_L (N.m).
Plain floats and ``math`` only: this code runs inside the plant FMU at every step.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence, Tuple

from plant.params import interpreted, param
from plant.robot import WmrParams, coriolis_gain, mass_matrix, slip_gains
from plant.sensors import Sensors, saturate

ONSET_DROP = 0
ONSET_IMPULSE = 1
ONSET_SMOOTH = 2

# Event times (slip onset, disturbance start) hold within EVENT_TOL s per s (docs/paper-notes.md):
# a host clock that sums its steps (1.9999999999998905 for 2.0) switches as an exact one does.
EVENT_TOL = 1e-9


def event_tol(t_event: float) -> float:
    """The tolerance (s) within which a time counts as the event time t_event (s)."""
    return EVENT_TOL * max(1.0, abs(t_event))

# Order of Plant.outputs(); the FMU, the controllers' inputs and the recordings use these names.
OUTPUT_NAMES = (
    "x", "y", "theta", "phi_R", "phi_L", "phi_dot_R", "phi_dot_L",
    "x_dot", "y_dot", "theta_dot", "x_ddot", "y_ddot", "theta_ddot",
    "v", "omega",
    "gamma_dot_R", "gamma_dot_L", "eta_dot", "tau_d_R", "tau_d_L",
    "tau_applied_R", "tau_applied_L", "x_true", "y_true", "theta_true",
)
# The measured outputs (the first 15) go through plant/sensors.py; the rest are the truth.
N_MEASURED = 15
OUTPUT_UNITS = (
    "m", "m", "rad", "rad", "rad", "rad/s", "rad/s",
    "m/s", "m/s", "rad/s", "m/s2", "m/s2", "rad/s2",
    "m/s", "rad/s",
    "m/s", "m/s", "m/s", "N.m", "N.m",
    "N.m", "N.m", "m", "m", "rad",
)
OUTPUT_DOCS = (
    "x of the axle centre M, world frame", "y of the axle centre M, world frame", "heading",
    "right wheel angle", "left wheel angle", "right wheel speed", "left wheel speed",
    "world-frame velocity of M, x", "world-frame velocity of M, y", "yaw rate",
    "world-frame acceleration of M, x", "world-frame acceleration of M, y", "yaw acceleration",
    "forward speed of M including slip, eq (1)", "yaw rate including slip, eq (1)",
    "longitudinal slip rate acting on the right wheel, eq (28)",
    "longitudinal slip rate acting on the left wheel, eq (28)",
    "lateral slip rate acting along the axle, eq (28)",
    "input disturbance torque acting on the right wheel, eq (27)",
    "input disturbance torque acting on the left wheel, eq (27)",
    "torque the right motor applies (after tau_limit and motor_lag)",
    "torque the left motor applies (after tau_limit and motor_lag)",
    "true x of M (x is what the pose sensor reports)",
    "true y of M (y is what the pose sensor reports)",
    "true heading (theta is what the heading sensor reports)",
)


@interpreted
@dataclass(frozen=True)
class PlantParams(WmrParams):
    """The true robot, its disturbances, its initial pose and its integrator."""

    x0: float = param(5.0, "m", "initial x of M (paper case 1)")
    y0: float = param(-3.2, "m", "initial y of M (paper case 1)")
    theta0: float = param(math.pi / 2, "rad", "initial heading (paper case 1)")
    dist_on: int = param(1, "1", "input disturbance (27): 1 on, 0 off", choices={0: "off", 1: "on"})
    dist_t_on: float = param(0.0, "s", "time the input disturbance starts")
    dist_bias_R: float = param(2.0, "N.m", "constant part of tau_d on the right wheel, eq (27)")
    dist_bias_L: float = param(1.0, "N.m", "constant part of tau_d on the left wheel, eq (27)")
    dist_amp_R: float = param(1.0, "N.m", "amplitude of the sine on the right wheel, eq (27)")
    dist_amp_L: float = param(1.0, "N.m", "amplitude of the cosine on the left wheel, eq (27)")
    dist_freq: float = param(0.1, "rad/s", "angular frequency of tau_d, eq (27)")
    slip_on: int = param(1, "1", "wheel slips (28): 1 on, 0 off", choices={0: "off", 1: "on"})
    slip_t_on: float = param(2.0, "s", "onset time of the slips, eq (28) (notes item 8)")
    slip_amp_R: float = param(0.3, "m/s", "amplitude of gamma_dot_R = A sin(w t), eq (28)")
    slip_amp_L: float = param(0.3, "m/s", "amplitude of gamma_dot_L = A cos(w t), eq (28)")
    slip_freq: float = param(2.0, "rad/s", "angular frequency w of the longitudinal slips, eq (28)")
    eta_dot_slip: float = param(0.2, "m/s", "lateral slip rate eta_dot after onset, eq (28)")
    slip_onset: int = param(ONSET_DROP, "1",
                            "slip onset (notes item 7): 0 drop the Dirac, 1 momentum jump, 2 smooth ramp",
                            choices={0: "drop", 1: "impulse", 2: "smooth"})
    slip_ramp_time: float = param(0.05, "s", "ramp length when slip_onset = 2", lo=0.0, lo_open=True)
    n_substeps: int = param(1, "1", "RK4 substeps per communication step",
                            lo=1, hi=100000, integer=True)
    # --- the lab: actuators and sensors (plant/sensors.py); all off by default --------------
    tau_limit: float = param(0.0, "N.m", "limit of the applied torque per wheel; 0 = no limit", lo=0.0)
    motor_lag: float = param(0.0, "s", "time constant of the lag from commanded to applied torque; 0 = none",
                             lo=0.0)
    noise_seed: int = param(0, "1", "seed of the sensor noise (deterministic per seed)",
                            lo=0, hi=2 ** 31 - 1, integer=True)
    sigma_pose: float = param(0.0, "m", "standard deviation of the noise on the measured x, y", lo=0.0)
    sigma_theta: float = param(0.0, "rad", "standard deviation of the noise on the measured theta", lo=0.0)
    sigma_vel: float = param(0.0, "m/s", "standard deviation of the noise on x_dot, y_dot, v", lo=0.0)
    sigma_omega: float = param(0.0, "rad/s", "standard deviation of the noise on theta_dot, omega", lo=0.0)
    sigma_acc: float = param(0.0, "m/s2", "standard deviation of the noise on x_ddot, y_ddot (m/s2), "
                             "theta_ddot (rad/s2)", lo=0.0)
    encoder_cpr: int = param(0, "1", "encoder counts per wheel revolution; 0 = ideal wheel angles and speeds",
                             lo=0, hi=10 ** 9, integer=True)
    sensor_period: float = param(0.0, "s", "sample period of the sensors, which hold their values in "
                                 "between; 0 = every communication step", lo=0.0)


# Fixed-length tuples of floats: a compiled plant (fmu_src/compile.py) keeps them as C doubles.
State = Tuple[float, float, float, float, float, float, float]
Pair = Tuple[float, float]
Triple = Tuple[float, float, float]
Slips = Tuple[float, float, float, float, float, float]


class WmrModel:
    """Precomputed constants of eq (3) for one parameter set, and the constants of the
    disturbance (27) and the slips (28), kept as plain floats (C doubles when compiled)."""

    __slots__ = ("p", "r", "b", "m11", "m12", "det", "beta", "q1", "q2", "c", "g",
                 "dist_on", "dist_t_on", "dist_bias_R", "dist_bias_L", "dist_amp_R", "dist_amp_L", "dist_freq",
                 "slip_on", "slip_t_on", "slip_amp_R", "slip_amp_L", "slip_freq", "eta_dot_slip",
                 "slip_smooth", "slip_ramp_time", "dist_t_switch", "slip_t_switch", "slip_t_due")

    def __init__(self, p: PlantParams):
        self.p = p
        self.r: float = p.r
        self.b: float = p.b
        m11, m12 = mass_matrix(p)
        self.m11: float = m11
        self.m12: float = m12
        self.det: float = self.m11 * self.m11 - self.m12 * self.m12
        self.beta: float = coriolis_gain(p)
        q1, q2, c, g = slip_gains(p)
        self.q1: float = q1
        self.q2: float = q2
        self.c: float = c
        self.g: float = g
        self.dist_on: bool = bool(p.dist_on)
        self.dist_t_on: float = p.dist_t_on
        self.dist_bias_R: float = p.dist_bias_R
        self.dist_bias_L: float = p.dist_bias_L
        self.dist_amp_R: float = p.dist_amp_R
        self.dist_amp_L: float = p.dist_amp_L
        self.dist_freq: float = p.dist_freq
        self.slip_on: bool = bool(p.slip_on)
        self.slip_t_on: float = p.slip_t_on
        self.slip_amp_R: float = p.slip_amp_R
        self.slip_amp_L: float = p.slip_amp_L
        self.slip_freq: float = p.slip_freq
        self.eta_dot_slip: float = p.eta_dot_slip
        self.slip_smooth: bool = p.slip_onset == ONSET_SMOOTH
        self.slip_ramp_time: float = p.slip_ramp_time
        # on from t_on - tol; the onset impulse in the first substep ending after t_on + tol
        self.dist_t_switch: float = p.dist_t_on - event_tol(p.dist_t_on)
        self.slip_t_switch: float = p.slip_t_on - event_tol(p.slip_t_on)
        self.slip_t_due: float = p.slip_t_on + event_tol(p.slip_t_on)

    def solve_m(self, f_r: float, f_l: float) -> Pair:
        """M^-1 [f_r, f_l] for the symmetric M of eq (3)."""
        inv = 1.0 / self.det
        return ((self.m11 * f_r - self.m12 * f_l) * inv, (self.m11 * f_l - self.m12 * f_r) * inv)

    def disturbance(self, t: float) -> Pair:
        """Input disturbance tau_d of eq (27), N.m."""
        if not self.dist_on or t < self.dist_t_switch:
            return 0.0, 0.0
        w = self.dist_freq * t
        return self.dist_bias_R + self.dist_amp_R * math.sin(w), self.dist_bias_L + self.dist_amp_L * math.cos(w)

    def slips(self, t: float) -> Slips:
        """Slip rates and their derivatives, eq (28) and notes item 7.

        Returns (gamma_dot_R, gamma_dot_L, eta_dot) in m/s and
        (gamma_ddot_R, gamma_ddot_L, eta_ddot) in m/s2.
        """
        if not self.slip_on or t < self.slip_t_switch:
            return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        w = self.slip_freq
        sw, cw = math.sin(w * t), math.cos(w * t)
        gr, gl, eta = self.slip_amp_R * sw, self.slip_amp_L * cw, self.eta_dot_slip
        grd, gld = self.slip_amp_R * w * cw, -self.slip_amp_L * w * sw
        if self.slip_smooth:
            u = (t - self.slip_t_on) / self.slip_ramp_time
            if u < 1.0:
                # C1 smoothstep: the Dirac of the step becomes a finite pulse of the same area
                sig = u * u * (3.0 - 2.0 * u)
                sig_dot = 6.0 * u * (1.0 - u) / self.slip_ramp_time
                return (sig * gr, sig * gl, sig * eta,
                        sig * grd + sig_dot * gr, sig * gld + sig_dot * gl, sig_dot * eta)
        return gr, gl, eta, grd, gld, 0.0


def disturbance(t: float, p: PlantParams) -> Pair:
    """Input disturbance tau_d of eq (27) of a parameter set, N.m (WmrModel.disturbance)."""
    return WmrModel(p).disturbance(t)


def slips(t: float, p: PlantParams) -> Slips:
    """Slip rates and their derivatives of eq (28) of a parameter set (WmrModel.slips)."""
    return WmrModel(p).slips(t)


def derivatives(t: float, s: State, tau_R: float, tau_L: float, model: WmrModel,
                p: PlantParams) -> Tuple[State, Triple, Pair, Triple, Pair]:
    """Right-hand side of eqs (1)-(3): ds/dt and the world-frame acceleration of M.

    Returns (ds, (x_ddot, y_ddot, theta_ddot), (v, omega), slip tuple, tau_d tuple).
    """
    sl = model.slips(t)
    td = model.disturbance(t)
    ds, acc, vw = _rhs(s, tau_R, tau_L, model, sl, td)
    return ds, acc, vw, (sl[0], sl[1], sl[2]), td


def _rhs(s: State, tau_R: float, tau_L: float, model: WmrModel, sl: Slips,
         td: Pair) -> Tuple[State, Triple, Pair]:
    """Eqs (1)-(3) given the slips (28) ``sl`` and the disturbance (27) ``td`` at the same time:
    (ds, (x_ddot, y_ddot, theta_ddot), (v, omega)).  RK4's two midpoints share one ``sl``, ``td``."""
    x, y, th, _, _, wr, wl = s
    gr, gl, eta, grd, gld, etad = sl
    tdr, tdl = td
    r, b = model.r, model.b
    v = 0.5 * (r * (wr + wl) + gr + gl)                     # eq (1)
    om = (r * (wr - wl) + gr - gl) / (2.0 * b)              # eq (1)
    c, sn = math.cos(th), math.sin(th)
    # eq (3) with notes items 3-6: M v_dot = tau - B v - Q gamma_ddot - C eta_dot - G eta_ddot - tau_d
    bw = model.beta * om
    ceta = model.c * om * eta
    fr = tau_R - bw * wl - (model.q1 * grd + model.q2 * gld) - ceta - model.g * etad - tdr
    fl = tau_L + bw * wr - (model.q2 * grd + model.q1 * gld) - ceta + model.g * etad - tdl
    # M^-1 [fr, fl] (WmrModel.solve_m, inlined: this runs four times per step)
    inv = 1.0 / model.det
    m11, m12 = model.m11, model.m12
    ar, al = (m11 * fr - m12 * fl) * inv, (m11 * fl - m12 * fr) * inv
    v_dot = 0.5 * (r * (ar + al) + grd + gld)
    om_dot = (r * (ar - al) + grd - gld) / (2.0 * b)
    x_dot = v * c - eta * sn                                # eq (2)
    y_dot = v * sn + eta * c
    x_ddot = v_dot * c - v * sn * om - etad * sn - eta * c * om
    y_ddot = v_dot * sn + v * c * om + etad * c - eta * sn * om
    ds = (x_dot, y_dot, om, wr, wl, ar, al)
    return ds, (x_ddot, y_ddot, om_dot), (v, om)


def _body(s: Tuple[float, ...]) -> State:
    """The 7 body states of a state with the motor lag's appended."""
    return s[0], s[1], s[2], s[3], s[4], s[5], s[6]


def lag_derivatives(t: float, s: Tuple[float, ...], u_R: float, u_L: float, model: WmrModel,
                    p: PlantParams) -> Tuple[float, ...]:
    """The body of eqs (1)-(3) driven by the lag states s[7:9], the applied torques (N.m),
    which follow the saturated commands u with time constant motor_lag."""
    ds = derivatives(t, _body(s), s[7], s[8], model, p)[0]
    T = p.motor_lag
    return ds + ((u_R - s[7]) / T, (u_L - s[8]) / T)


def rk4_lag_step(t: float, s: Tuple[float, ...], dt: float, u_R: float, u_L: float, model: WmrModel,
                 p: PlantParams) -> Tuple[float, ...]:
    """One RK4 step of the body with the motor lag states appended (9 states)."""
    k1 = lag_derivatives(t, s, u_R, u_L, model, p)
    h2 = 0.5 * dt
    k2 = lag_derivatives(t + h2, tuple(si + h2 * ki for si, ki in zip(s, k1)), u_R, u_L, model, p)
    k3 = lag_derivatives(t + h2, tuple(si + h2 * ki for si, ki in zip(s, k2)), u_R, u_L, model, p)
    k4 = lag_derivatives(t + dt, tuple(si + dt * ki for si, ki in zip(s, k3)), u_R, u_L, model, p)
    w = dt / 6.0
    return tuple(si + w * (a + 2.0 * b_ + 2.0 * c + d)
                 for si, a, b_, c, d in zip(s, k1, k2, k3, k4))


def rk4_step(t: float, s: State, dt: float, tau_R: float, tau_L: float, model: WmrModel,
             p: PlantParams) -> State:
    """One classical RK4 step of length dt (s) with the torques held.

    Written out over the 7 states: the same operations in the same order as the loop form
    (s + h k, then s + dt/6 (k1 + 2 k2 + 2 k3 + k4)), so the same floats, bit for bit.
    """
    h2 = 0.5 * dt
    sl, td = model.slips(t), model.disturbance(t)
    a0, a1, a2, a3, a4, a5, a6 = _rhs(s, tau_R, tau_L, model, sl, td)[0]
    x, y, th, pr, pl, wr, wl = s
    sl, td = model.slips(t + h2), model.disturbance(t + h2)
    b0, b1, b2, b3, b4, b5, b6 = _rhs((x + h2 * a0, y + h2 * a1, th + h2 * a2, pr + h2 * a3, pl + h2 * a4,
                                       wr + h2 * a5, wl + h2 * a6), tau_R, tau_L, model, sl, td)[0]
    c0, c1, c2, c3, c4, c5, c6 = _rhs((x + h2 * b0, y + h2 * b1, th + h2 * b2, pr + h2 * b3, pl + h2 * b4,
                                       wr + h2 * b5, wl + h2 * b6), tau_R, tau_L, model, sl, td)[0]
    sl, td = model.slips(t + dt), model.disturbance(t + dt)
    d0, d1, d2, d3, d4, d5, d6 = _rhs((x + dt * c0, y + dt * c1, th + dt * c2, pr + dt * c3, pl + dt * c4,
                                       wr + dt * c5, wl + dt * c6), tau_R, tau_L, model, sl, td)[0]
    w = dt / 6.0
    return (x + w * (a0 + 2.0 * b0 + 2.0 * c0 + d0), y + w * (a1 + 2.0 * b1 + 2.0 * c1 + d1),
            th + w * (a2 + 2.0 * b2 + 2.0 * c2 + d2), pr + w * (a3 + 2.0 * b3 + 2.0 * c3 + d3),
            pl + w * (a4 + 2.0 * b4 + 2.0 * c4 + d4), wr + w * (a5 + 2.0 * b5 + 2.0 * c5 + d5),
            wl + w * (a6 + 2.0 * b6 + 2.0 * c6 + d6))


class Plant:
    """The plant as a sampled system: step() over one communication step, outputs() after it."""

    def __init__(self, p: PlantParams = PlantParams()):
        self.p = p
        self.model = WmrModel(p)
        self.sensors = Sensors(p)
        # chosen once: with the lab's actuators and sensors off, the step is the paper's plant
        # and none of their tests sit on the path that runs every step
        self.ideal = (p.tau_limit <= 0.0 and p.motor_lag <= 0.0 and self.sensors.ideal
                      and p.sensor_period <= 0.0)
        self.reset()

    def reset(self, t0: float = 0.0) -> None:
        p = self.p
        self.t = t0
        self.state = (p.x0, p.y0, p.theta0, 0.0, 0.0, 0.0, 0.0)
        self.tau = (0.0, 0.0)        # applied torques (N.m): held input, or the lag states
        # the onset impulse (notes item 7) is applied once, when a substep first reaches slip_t_on
        self.impulse_done = not (p.slip_on and p.slip_onset == ONSET_IMPULSE) or t0 > self.model.slip_t_due
        truth = self._truth()
        self.sensors.reset(truth)
        self.t_sample = t0
        self.y = tuple(self.sensors.measure(truth, None)[:N_MEASURED]) + truth[N_MEASURED:]

    def _apply_impulse(self) -> None:
        """Momentum jump M dv = -(Q d(gamma_dot) + G d(eta_dot)) of the slip step (notes item 7)."""
        p, m = self.p, self.model
        w = p.slip_freq * p.slip_t_on
        dgr, dgl, deta = p.slip_amp_R * math.sin(w), p.slip_amp_L * math.cos(w), p.eta_dot_slip
        fr = -(m.q1 * dgr + m.q2 * dgl) - m.g * deta
        fl = -(m.q2 * dgr + m.q1 * dgl) + m.g * deta
        ar, al = m.solve_m(fr, fl)
        x, y, th, pr, pl, wr, wl = self.state
        self.state = (x, y, th, pr, pl, wr + ar, wl + al)
        self.impulse_done = True

    def step(self, t: float, h: float, tau_R: float, tau_L: float) -> None:
        """Advance from t to t + h (s) with the commanded torques (N.m) held, RK4 with
        n_substeps; the motors apply them through tau_limit and motor_lag.

        With no torque limit, no motor lag and ideal sensors sampled every step (``ideal``,
        chosen in __init__) the outputs are the truth: the same floats _step_lab gives then,
        without its tests on the path that runs every step."""
        if not self.ideal:
            self._step_lab(t, h, tau_R, tau_L)
            return
        p = self.p
        n = p.n_substeps
        dt = h / n
        s = self.state
        for i in range(n):
            ti = t + i * dt
            if not self.impulse_done and ti + dt > self.model.slip_t_due:
                self.state = s
                self._apply_impulse()
                s = self.state
            s = rk4_step(ti, s, dt, tau_R, tau_L, self.model, p)
        self.state = s
        self.t = self.t_sample = t + h
        self.tau = (tau_R, tau_L)
        self.y = self._truth()

    def _step_lab(self, t: float, h: float, tau_R: float, tau_L: float) -> None:
        p = self.p
        n = p.n_substeps
        dt = h / n
        s: Tuple[float, ...] = self.state
        if p.tau_limit > 0.0:
            tau_R, tau_L = saturate(tau_R, p.tau_limit), saturate(tau_L, p.tau_limit)
        lag = p.motor_lag > 0.0
        if lag:
            s = s + self.tau
        for i in range(n):
            ti = t + i * dt
            if not self.impulse_done and ti + dt > self.model.slip_t_due:
                self.state = _body(s)
                self._apply_impulse()
                s = self.state + s[7:]
            if lag:
                s = rk4_lag_step(ti, s, dt, tau_R, tau_L, self.model, p)
            else:
                s = rk4_step(ti, _body(s), dt, tau_R, tau_L, self.model, p)
        self.state = _body(s)
        self.t = t + h
        self.tau = (s[7], s[8]) if lag else (tau_R, tau_L)
        truth = self._truth()
        meas: Sequence[float]
        if p.sensor_period <= 0.0 or self.t - self.t_sample >= p.sensor_period * (1.0 - 1e-9):
            meas = self.sensors.measure(truth, self.t - self.t_sample)[:N_MEASURED]
            self.t_sample = self.t
        else:
            meas = self.y[:N_MEASURED]   # the sensors hold their last sample
        self.y = tuple(meas) + truth[N_MEASURED:]

    def _truth(self) -> Tuple[float, ...]:
        """True values at the current time, in OUTPUT_NAMES order.

        Accelerations use the torques applied over the last step: an accelerometer read at
        the sample has not yet seen the torque the controller is about to apply.
        """
        ds, acc, vw, sl, td = derivatives(self.t, self.state, self.tau[0], self.tau[1],
                                          self.model, self.p)
        x, y, th, pr, pl, wr, wl = self.state
        return (x, y, th, pr, pl, wr, wl, ds[0], ds[1], ds[2], acc[0], acc[1], acc[2],
                vw[0], vw[1], sl[0], sl[1], sl[2], td[0], td[1], self.tau[0], self.tau[1], x, y, th)

    def outputs(self) -> Tuple[float, ...]:
        """Output values at the current time, in OUTPUT_NAMES order: the first N_MEASURED
        as the sensors report them (equal to the truth with ideal sensors), then the truth."""
        return self.y

    def get_state(self):
        return {"t": self.t, "state": list(self.state), "tau": list(self.tau),
                "impulse_done": self.impulse_done, "t_sample": self.t_sample, "y": list(self.y),
                "sensors": self.sensors.get_state()}

    def set_state(self, st) -> None:
        self.t = float(st["t"])
        x, y, th, pr, pl, wr, wl = (float(v) for v in st["state"])
        self.state = (x, y, th, pr, pl, wr, wl)
        tau_R, tau_L = (float(v) for v in st["tau"])
        self.tau = (tau_R, tau_L)
        self.impulse_done = bool(st["impulse_done"])
        # a state from get_state() has all below; one written by hand (t, state, tau,
        # impulse_done) starts the sensors afresh at this pose
        self.t_sample = float(st.get("t_sample", self.t))
        if "sensors" in st:
            self.sensors.set_state(st["sensors"])
        if "y" in st:
            self.y = tuple(float(v) for v in st["y"])
        else:
            truth = self._truth()
            self.sensors.reset(truth)
            self.y = tuple(self.sensors.measure(truth, None)[:N_MEASURED]) + truth[N_MEASURED:]
