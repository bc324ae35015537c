"""Kanayama kinematic tracking law with PI wheel-speed loops: the deployed baseline.

Kanayama, Kimura, Miyazaki and Noguchi, "A stable tracking control method for an
autonomous mobile robot", ICRA 1990, its control rule (here "K90"): with the errors of the
reference posture in the robot frame (e_x, e_y, e_th),

    v_c = v_r cos e_th + k_x e_x,   w_c = w_r + v_r (k_y e_y + k_th sin e_th)

and the wheel-speed commands of the differential drive, phi_dot_c = T^-1 (v_c, w_c):
the structure of ROS 2's ``diff_drive_controller`` (velocity commands to the wheels),
whose motor drivers close a PI loop on each wheel speed (Astrom and Hagglund, "PID
Controllers: Theory, Design, and Tuning", 2nd ed., 1995, ch. 3; here "AH95"):

    tau = tau_ff + K_p e_v + K_i int e_v,   e_v = phi_dot_c - phi_dot

with an optional feed-forward tau_ff = M phi_ddot_c + B phi_dot of the nominal model
eq (3) and anti-windup under the torque limit.  The feed-forward is off by default: the
command's derivative is taken along the odometry, and under encoder quantization it added
ripple (lab-circle 4.9 -> 7.5 N.m) and did not lower the error (docs/baselines.md).
The kinematic law and its derivative are shared with the paper's DOSM (controller/dosm.py),
whose inner loop is an SMC instead.
Wheel speeds come from the encoders (odometry), so slip is invisible to the inner loop;
the outer loop sees it only through the measured pose.  Plain floats.
"""
from __future__ import annotations

import math
from collections import namedtuple
from dataclasses import dataclass
from typing import Tuple

from controller.common import ControllerParams, Measurement, float_pair, saturate, tracking_error
from controller.reference import Sample, heading, speed_rate
from controller.traction import TractionParams, traction_control
from plant.params import interpreted, param
from plant.robot import coriolis_gain, mass_matrix

AW_OFF = 0
AW_BACK_CALCULATION = 1
AW_CONDITIONAL = 2
ANTI_WINDUP_CHOICES = {AW_OFF: "off", AW_BACK_CALCULATION: "back-calculation",
                       AW_CONDITIONAL: "conditional integration"}

# The Kanayama command of one sample: robot-frame errors (m, m, rad), odometry speed and
# rate (m/s, rad/s), wheel-speed command (rad/s) and its derivative (rad/s2), right/left.
WheelCommand = namedtuple("WheelCommand", "e_x e_y e_th v w phi_dot_c phi_ddot_c")


def kinematic_errors(m: Measurement, ref: Sample) -> Tuple[float, float, float]:
    """(e_x, e_y, e_th): reference minus robot, in the robot frame: K90's error posture."""
    c, s = math.cos(m.theta), math.sin(m.theta)
    dx, dy = ref[0] - m.x, ref[1] - m.y
    th_r = heading(ref)[0]
    e_th = math.atan2(math.sin(th_r - m.theta), math.cos(th_r - m.theta))
    return c * dx + s * dy, -s * dx + c * dy, e_th


def lyapunov(e_x: float, e_y: float, e_th: float, k_y: float) -> float:
    """Kanayama's V = (e_x^2 + e_y^2)/2 + (1 - cos e_th)/k_y, K90's Lyapunov function, m2."""
    return 0.5 * (e_x * e_x + e_y * e_y) + (1.0 - math.cos(e_th)) / k_y


def wheel_command(p, m: Measurement, ref: Sample) -> WheelCommand:
    """Kanayama's (v_c, w_c), K90's control rule, as wheel speeds, and their derivative.

    ``p`` has r, b (the nominal model) and k_x, k_y, k_th.  The derivative is taken along
    the nominal error dynamics of K90 with the odometry speed and rate (no slip).
    """
    r, b = p.r, p.b
    th_r, w_r, w_r_dot, v_r = heading(ref)
    if len(ref) > 8:   # the heading comes with the reference (ref_heading = 1)
        v_r_dot = speed_rate(ref)
    else:
        v_r_dot = (ref[2] * ref[4] + ref[3] * ref[5]) / v_r if v_r > 0.0 else 0.0
    e_x, e_y, e_th = kinematic_errors(m, ref)
    # odometry: what the wheels say, blind to slip
    v = 0.5 * r * (m.phi_dot_R + m.phi_dot_L)
    w = r * (m.phi_dot_R - m.phi_dot_L) / (2.0 * b)
    ce, se = math.cos(e_th), math.sin(e_th)
    v_c = v_r * ce + p.k_x * e_x
    w_c = w_r + v_r * (p.k_y * e_y + p.k_th * se)
    # K90's error dynamics: e_x_dot = w e_y - v + v_r cos e_th, e_y_dot = -w e_x + v_r sin e_th, e_th_dot = w_r - w
    e_x_dot = w * e_y - v + v_r * ce
    e_y_dot = -w * e_x + v_r * se
    e_th_dot = w_r - w
    v_c_dot = v_r_dot * ce - v_r * se * e_th_dot + p.k_x * e_x_dot
    w_c_dot = (w_r_dot + v_r_dot * (p.k_y * e_y + p.k_th * se)
               + v_r * (p.k_y * e_y_dot + p.k_th * ce * e_th_dot))
    vd = ((v_c + b * w_c) / r, (v_c - b * w_c) / r)
    vd_dot = ((v_c_dot + b * w_c_dot) / r, (v_c_dot - b * w_c_dot) / r)
    return WheelCommand(e_x, e_y, e_th, v, w, vd, vd_dot)


@interpreted
@dataclass(frozen=True)
class KanayamaGains(ControllerParams):
    """Gains of the kinematic law and the wheel PI loops; the inherited fields are the nominal model.

    The defaults scored best on the tuning score of docs/baselines.md ("Tuning"): a stiff
    kinematic set that beat every draw of cosim/studies/tune-kanayama*.toml.
    """

    k_x: float = param(10.0, "1/s", "kinematic gain on the along-track error (K90 K_x)", lo=0.0)
    k_y: float = param(64.0, "1/m2", "kinematic gain on the cross-track error (K90 K_y)", lo=0.0, lo_open=True)
    k_th: float = param(16.0, "1/m", "kinematic gain on the heading error (K90 K_theta)", lo=0.0)
    K_p: float = param(10.0, "N.m.s/rad", "proportional gain of each wheel-speed PI loop", lo=0.0)
    K_i: float = param(50.0, "N.m/rad", "integral gain of each wheel-speed PI loop", lo=0.0)
    feedforward: int = param(0, "1",
                             "torque feed-forward of the nominal model for the commanded wheel "
                             "acceleration, M phi_ddot_c + B phi_dot: 0 off (PI alone), 1 on",
                             choices={0: "off", 1: "on"})
    tau_max: float = param(0.0, "N.m", "torque limit per wheel; 0 = no limit", lo=0.0)
    anti_windup: int = param(AW_BACK_CALCULATION, "1",
                             "wheel integrators under tau_max: 0 none, 1 back-calculation (the "
                             "integral becomes what the limited torque achieves), 2 conditional "
                             "integration (held while the wheel is at the limit)",
                             choices=ANTI_WINDUP_CHOICES)


@interpreted
@dataclass(frozen=True)
class KanayamaParams(TractionParams, KanayamaGains):
    """KanayamaGains with traction control on the wheel loops (controller/traction.py, off by
    default); its fields follow the gains (field order = FMU variables)."""


def pi_anti_windup(integral: float, e: float, h: float, tau_c: float, tau: float, k_i: float,
                   rest: float, mode: int) -> float:
    """The PI integral (rad) after one period of h (s), AH95 ch. 3 (integrator windup).

    ``tau_c`` is the unlimited command, ``tau`` the limited one, ``rest`` the part of the
    command that is not K_i * integral (N.m).  Back-calculation with the tracking time
    constant equal to the period: the integral is reset so that rest + K_i I = tau, then
    integrates the period's error.  Conditional integration: no integration while limited.
    """
    if tau == tau_c or mode == AW_OFF or k_i == 0.0:
        return integral + h * e
    if mode == AW_BACK_CALCULATION:
        return (tau - rest) / k_i + h * e
    return integral


class Kanayama:
    """Kanayama's kinematic law with a PI loop on each wheel speed, as a sampled controller."""

    def __init__(self, p: KanayamaParams = KanayamaParams()):
        self.p = p
        self.m11, self.m12 = mass_matrix(p)
        self.beta = coriolis_gain(p)
        self.traction = traction_control(p)
        self.reset()

    def reset(self) -> None:
        self.integral = (0.0, 0.0)
        self.tau = (0.0, 0.0)
        self.diag = dict.fromkeys(DIAG_NAMES, 0.0)

    def get_state(self):
        """All internal state: the wheel integrators (rad), the last output and diagnostics."""
        return {"integral": list(self.integral), "tau": list(self.tau), "diag": dict(self.diag)}

    def set_state(self, st) -> None:
        self.integral = float_pair(st["integral"])
        self.tau = float_pair(st["tau"])
        self.diag = {k: float(v) for k, v in st["diag"].items()}

    def feedforward(self, cmd: WheelCommand, m: Measurement) -> Tuple[float, float]:
        """tau_ff = M phi_ddot_c + B phi_dot, eq (3) without slip and disturbance (N.m)."""
        if not self.p.feedforward:
            return 0.0, 0.0
        a = cmd.phi_ddot_c
        bw = self.beta * cmd.w
        return (self.m11 * a[0] + self.m12 * a[1] + bw * m.phi_dot_L,
                self.m12 * a[0] + self.m11 * a[1] - bw * m.phi_dot_R)

    def step(self, t: float, h: float, m: Measurement, ref: Sample) -> Tuple[float, float]:
        """Torques (tau_R, tau_L) in N.m for the sample at t (s); integrates the wheel errors over h (s)."""
        p = self.p
        cmd = wheel_command(p, m, ref)
        e_v = (cmd.phi_dot_c[0] - m.phi_dot_R, cmd.phi_dot_c[1] - m.phi_dot_L)
        ff = self.feedforward(cmd, m)
        rest = (ff[0] + p.K_p * e_v[0], ff[1] + p.K_p * e_v[1])
        tau_c = (rest[0] + p.K_i * self.integral[0], rest[1] + p.K_i * self.integral[1])
        # traction control before the motors' clamp (which would turn the pair's direction);
        # the integrators see what both leave
        tau = saturate(self.traction.shape(tau_c, m), p.tau_max)
        self.integral = (pi_anti_windup(self.integral[0], e_v[0], h, tau_c[0], tau[0], p.K_i, rest[0], p.anti_windup),
                         pi_anti_windup(self.integral[1], e_v[1], h, tau_c[1], tau[1], p.K_i, rest[1], p.anti_windup))
        ex, ey = tracking_error(m, ref)
        dg = self.diag
        dg["e_x"], dg["e_y"] = ex, ey
        dg["e_x_robot"], dg["e_y_robot"], dg["e_th"] = cmd.e_x, cmd.e_y, cmd.e_th
        dg["e_v_R"], dg["e_v_L"] = e_v
        dg["phi_dot_R_cmd"], dg["phi_dot_L_cmd"] = cmd.phi_dot_c
        dg["tau_ff_R"], dg["tau_ff_L"] = ff
        dg["int_e_v_R"], dg["int_e_v_L"] = self.integral
        self.tau = tau
        return tau


DIAG_NAMES = ("e_x", "e_y", "e_x_robot", "e_y_robot", "e_th", "e_v_R", "e_v_L",
              "phi_dot_R_cmd", "phi_dot_L_cmd", "tau_ff_R", "tau_ff_L", "int_e_v_R", "int_e_v_L")
DIAG_UNITS = ("m", "m", "m", "m", "rad", "rad/s", "rad/s", "rad/s", "rad/s", "N.m", "N.m", "rad", "rad")
DIAG_DOCS = (
    "tracking error at M, x: reference minus M, world frame",
    "tracking error at M, y: reference minus M, world frame",
    "along-track error, robot frame (Kanayama)",
    "cross-track error, robot frame (Kanayama)",
    "heading error, reference minus robot",
    "wheel-speed error of the PI loop, right",
    "wheel-speed error of the PI loop, left",
    "commanded right wheel speed",
    "commanded left wheel speed",
    "model feed-forward torque, right (0 when feedforward = 0)",
    "model feed-forward torque, left (0 when feedforward = 0)",
    "integral of the right wheel-speed error after the step",
    "integral of the left wheel-speed error after the step",
)
