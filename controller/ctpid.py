"""Computed-torque control with PID action on the offset point P: the model-based baseline.

Feedback linearisation of the same nominal model as the ASMC, eq (3) without slip and
disturbance (M phi_ddot + B phi_dot = tau, notes items 2-3), on the same point
P = M + d [cos theta, sin theta] (notes item 9).  Sources:

- the look-ahead point of a differential drive and its input-output linearisation:
  Yun and Yamamoto, "Internal dynamics of a wheeled mobile robot", IROS 1993, and
  Fierro and Lewis, "Control of a nonholonomic mobile robot: backstepping kinematics
  into dynamics", J. Robotic Systems 14(3), 1997 ("FL97"): p_P_dot = A(theta) (v, w)
  with A = [[c, -d s], [s, d c]], det A = d;
- computed torque with PID outer loop: Lewis, Dawson and Abdallah, "Robot Manipulator
  Control: Theory and Practice", 2nd ed., 2004, ch. 3 ("LDA04", PID outer loop): with e = z_P - p_P,

      a = z_P_ddot + K_d e_dot + K_p e + K_i int e,   p_P_ddot = a,

  so that e''' + K_d e'' + K_p e' + K_i e = 0 in the nominal loop.  The gains place its
  poles at (s + omega_i)(s^2 + 2 zeta omega_n s + omega_n^2).

Then (v_dot, w_dot) = A^-1 (a - A_dot (v, w)), phi_ddot = T^-1 (v_dot, w_dot) and
tau = M phi_ddot + B phi_dot.  The slip terms of eq (3) (Q gamma_ddot, C, G) and the
input disturbance are not measurable; the integral takes their slow part.  Reads no
acceleration.  Plain floats.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Tuple

from controller.common import ControllerParams, Measurement, float_pair, saturate, tracking_error
from controller.kanayama import ANTI_WINDUP_CHOICES, AW_BACK_CALCULATION, AW_OFF
from controller.reference import Sample, offset_point
from controller.traction import TractionParams, traction_control
from plant.params import interpreted, param
from plant.robot import coriolis_gain, mass_matrix

VEL_SENSORS = 0
VEL_ODOMETRY = 1


@interpreted
@dataclass(frozen=True)
class CtpidGains(ControllerParams):
    """Gains of the computed-torque PID; the inherited fields are its nominal model and reference.

    The default gains are the best draw of cosim/studies/tune-ctpid.toml, rounded (docs/baselines.md).
    """

    d: float = param(0.1, "m", "distance of the control point P ahead of the axle (notes item 9)",
                     lo=0.0, lo_open=True)
    omega_n: float = param(6.0, "rad/s", "natural frequency of the error's complex pole pair",
                           lo=0.0, lo_open=True)
    zeta: float = param(0.6, "1", "damping ratio of the error's complex pole pair", lo=0.0, lo_open=True)
    omega_i: float = param(3.5, "rad/s", "real pole of the integral action; 0 = PD, no integral", lo=0.0)
    vel_source: int = param(VEL_SENSORS, "1",
                            "velocity of M and yaw rate from: 0 the velocity sensors (x_dot, y_dot, "
                            "theta_dot, as the ASMC), 1 wheel odometry (blind to slip)",
                            choices={0: "sensors", 1: "odometry"})
    tau_max: float = param(0.0, "N.m", "torque limit per wheel; 0 = no limit", lo=0.0)
    anti_windup: int = param(AW_BACK_CALCULATION, "1",
                             "integrator under tau_max: 0 none, 1 back-calculation (the integral "
                             "becomes what the limited torque achieves), 2 conditional integration "
                             "(held while a wheel is at the limit)", choices=ANTI_WINDUP_CHOICES)


@interpreted
@dataclass(frozen=True)
class CtpidParams(TractionParams, CtpidGains):
    """CtpidGains with traction control on the wheel torques (controller/traction.py, off by
    default); its fields follow the gains (field order = FMU variables)."""


def pid_gains(omega_n: float, zeta: float, omega_i: float) -> Tuple[float, float, float]:
    """(K_p, K_d, K_i) in 1/s2, 1/s, 1/s3 with s^3 + K_d s^2 + K_p s + K_i
    = (s + omega_i)(s^2 + 2 zeta omega_n s + omega_n^2), the LDA04 PID error dynamics."""
    k_d = 2.0 * zeta * omega_n + omega_i
    k_p = omega_n * omega_n + 2.0 * zeta * omega_n * omega_i
    k_i = omega_i * omega_n * omega_n
    return k_p, k_d, k_i


def body_rates_for(a, theta: float, v: float, w: float, d: float) -> Tuple[float, float]:
    """(v_dot, w_dot) giving p_P_ddot = a: A^-1 (a - A_dot (v, w)), FL97 / Yun-Yamamoto.

    A^-1 A_dot (v, w) = (-d w^2, v w / d), so v_dot = c a_x + s a_y + d w^2 and
    w_dot = (-s a_x + c a_y - v w) / d; m/s2 and rad/s2.
    """
    c, s = math.cos(theta), math.sin(theta)
    return c * a[0] + s * a[1] + d * w * w, (-s * a[0] + c * a[1] - v * w) / d


def point_acceleration(vw_dot, theta: float, v: float, w: float, d: float) -> Tuple[float, float]:
    """p_P_ddot = A (v_dot, w_dot) + A_dot (v, w), the inverse of body_rates_for (m/s2)."""
    c, s = math.cos(theta), math.sin(theta)
    u1 = vw_dot[0] - d * w * w
    u2 = d * vw_dot[1] + v * w
    return c * u1 - s * u2, s * u1 + c * u2


class Ctpid:
    """Computed torque on P with PID action, as a sampled controller."""

    def __init__(self, p: CtpidParams = CtpidParams()):
        self.p = p
        self.m11, self.m12 = mass_matrix(p)
        self.beta = coriolis_gain(p)
        self.k_p, self.k_d, self.k_i = pid_gains(p.omega_n, p.zeta, p.omega_i)
        self.traction = traction_control(p)
        self.reset()

    def reset(self) -> None:
        self.integral = (0.0, 0.0)
        self.tau = (0.0, 0.0)
        self.diag = dict.fromkeys(DIAG_NAMES, 0.0)

    def get_state(self):
        """All internal state: the integral of e (m.s), the last output and diagnostics."""
        return {"integral": list(self.integral), "tau": list(self.tau), "diag": dict(self.diag)}

    def set_state(self, st) -> None:
        self.integral = float_pair(st["integral"])
        self.tau = float_pair(st["tau"])
        self.diag = {k: float(v) for k, v in st["diag"].items()}

    def body_velocity(self, m: Measurement) -> Tuple[float, float]:
        """(v, w) of M: forward speed (m/s) and yaw rate (rad/s) from the chosen sensors."""
        p = self.p
        if p.vel_source == VEL_SENSORS:
            return math.cos(m.theta) * m.x_dot + math.sin(m.theta) * m.y_dot, m.theta_dot
        return 0.5 * p.r * (m.phi_dot_R + m.phi_dot_L), p.r * (m.phi_dot_R - m.phi_dot_L) / (2.0 * p.b)

    def torque(self, phi_ddot, w: float, m: Measurement) -> Tuple[float, float]:
        """tau = M phi_ddot + B phi_dot, eq (3) without slip (notes items 2-3), N.m."""
        bw = self.beta * w
        return (self.m11 * phi_ddot[0] + self.m12 * phi_ddot[1] + bw * m.phi_dot_L,
                self.m12 * phi_ddot[0] + self.m11 * phi_ddot[1] - bw * m.phi_dot_R)

    def achieved(self, tau, w: float, m: Measurement) -> Tuple[float, float]:
        """phi_ddot = M^-1 (tau - B phi_dot) of the nominal model, rad/s2."""
        bw = self.beta * w
        f = (tau[0] - bw * m.phi_dot_L, tau[1] + bw * m.phi_dot_R)
        det = self.m11 * self.m11 - self.m12 * self.m12
        return (self.m11 * f[0] - self.m12 * f[1]) / det, (self.m11 * f[1] - self.m12 * f[0]) / det

    def step(self, t: float, h: float, m: Measurement, ref: Sample) -> Tuple[float, float]:
        """Torques (tau_R, tau_L) in N.m for the sample at t (s); integrates e over h (s)."""
        p = self.p
        d, r, b = p.d, p.r, p.b
        c, s = math.cos(m.theta), math.sin(m.theta)
        v, w = self.body_velocity(m)
        # p_P and p_P_dot = A (v, w) (FL97); e = z_P - p_P, world frame (notes item 9)
        pP = (m.x + d * c, m.y + d * s)
        vP = (c * v - d * s * w, s * v + d * c * w)
        zp, zp_dot, zp_ddot = offset_point(ref, d)
        e = (zp[0] - pP[0], zp[1] - pP[1])
        e_dot = (zp_dot[0] - vP[0], zp_dot[1] - vP[1])
        ig = self.integral
        # LDA04: the PD part plus the reference acceleration; the integral separately
        pd = (zp_ddot[0] + self.k_d * e_dot[0] + self.k_p * e[0],
              zp_ddot[1] + self.k_d * e_dot[1] + self.k_p * e[1])
        a = (pd[0] + self.k_i * ig[0], pd[1] + self.k_i * ig[1])
        vw_dot = body_rates_for(a, m.theta, v, w, d)
        # phi_ddot = T^-1 (v_dot, w_dot), T = [[r/2, r/2], [r/(2b), -r/(2b)]] (notes item 9)
        phi_ddot = ((vw_dot[0] + b * vw_dot[1]) / r, (vw_dot[0] - b * vw_dot[1]) / r)
        tau_c = self.torque(phi_ddot, w, m)
        # traction control before the motors' clamp (which would turn the pair's direction);
        # the anti-windup sees what both leave
        tau = saturate(self.traction.shape(tau_c, m), p.tau_max)
        self.integral = self._integrate(h, e, tau_c, tau, pd, m, v, w)
        ex, ey = tracking_error(m, ref)
        dg = self.diag
        dg["e_x"], dg["e_y"] = ex, ey
        dg["e_P_x"], dg["e_P_y"] = e
        dg["a_x"], dg["a_y"] = a
        dg["int_e_P_x"], dg["int_e_P_y"] = self.integral
        self.tau = tau
        return tau

    def _integrate(self, h, e, tau_c, tau, pd, m, v, w) -> Tuple[float, float]:
        """int e after one period (m.s), forward Euler, with the anti-windup of AH95 ch. 3 (integrator windup).

        Back-calculation (tracking time constant = the period): the integral becomes the
        one for which the unlimited law would ask for what the limited torque achieves,
        a_lim = A (T M^-1 (tau - B phi_dot)) + A_dot (v, w); then it integrates e.
        """
        p, ig = self.p, self.integral
        if tau == tau_c or p.anti_windup == AW_OFF or self.k_i == 0.0:
            return ig[0] + h * e[0], ig[1] + h * e[1]
        if p.anti_windup != AW_BACK_CALCULATION:   # conditional integration
            return ig
        ph = self.achieved(tau, w, m)
        vw = (0.5 * p.r * (ph[0] + ph[1]), p.r * (ph[0] - ph[1]) / (2.0 * p.b))
        a_lim = point_acceleration(vw, m.theta, v, w, p.d)
        return ((a_lim[0] - pd[0]) / self.k_i + h * e[0], (a_lim[1] - pd[1]) / self.k_i + h * e[1])


DIAG_NAMES = ("e_x", "e_y", "e_P_x", "e_P_y", "a_x", "a_y", "int_e_P_x", "int_e_P_y")
DIAG_UNITS = ("m", "m", "m", "m", "m/s2", "m/s2", "m.s", "m.s")
DIAG_DOCS = (
    "tracking error at M, x: reference minus M, world frame",
    "tracking error at M, y: reference minus M, world frame",
    "error e at the control point P, x (notes item 9)",
    "error e at the control point P, y (notes item 9)",
    "commanded acceleration of P (PID outer loop), x",
    "commanded acceleration of P (PID outer loop), y",
    "integral of e at P after the step, x",
    "integral of e at P after the step, y",
)
