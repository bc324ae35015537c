"""The comparison method "DOSM" of the paper's results (notes item 19).

The cascade of its reference [6]: a kinematic Lyapunov (Kanayama-type) tracking law
gives wheel-speed commands; an SMC with a sign function tracks them:

    v_c = v_r cos e_th + k_x e_x,  w_c = w_r + v_r (k_y e_y + k_th sin e_th)
    tau = M (v_d_dot + K_v s_v) + B v + K_s sgn(s_v),  s_v = v_d - v

It reads wheel speeds only (odometry), so slip is invisible to it. The kinematic law is
Kanayama's, shared with controller/kanayama.py (``wheel_command``). Plain floats.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

from controller.common import ControllerParams, Measurement, float_pair, saturate, sgn, tracking_error
from controller.kanayama import kinematic_errors, lyapunov, wheel_command  # noqa: F401 (shared)
from controller.reference import Sample
from plant.params import interpreted, param
from plant.robot import coriolis_gain, mass_matrix


@interpreted
@dataclass(frozen=True)
class DosmParams(ControllerParams):
    """Gains of the cascade SMC; the inherited fields are its nominal model and reference."""

    k_x: float = param(1.0, "1/s", "kinematic gain on the along-track error", lo=0.0)
    k_y: float = param(5.0, "1/m2", "kinematic gain on the cross-track error", lo=0.0)
    k_th: float = param(4.5, "1/m", "kinematic gain on the heading error", lo=0.0)
    K_v: float = param(20.0, "1/s", "inner-loop proportional gain on the wheel-speed error", lo=0.0)
    K_s: float = param(10.0, "N.m", "inner-loop switching gain (sign function)", lo=0.0)
    tau_max: float = param(0.0, "N.m", "torque limit per wheel; 0 = no limit (as in the paper)", lo=0.0)


class Dosm:
    """The cascade kinematic + wheel-speed SMC, as a sampled controller."""

    def __init__(self, p: DosmParams = DosmParams()):
        self.p = p
        self.m11, self.m12 = mass_matrix(p)
        self.beta = coriolis_gain(p)
        self.reset()

    def reset(self) -> None:
        self.tau = (0.0, 0.0)
        self.diag = dict.fromkeys(DIAG_NAMES, 0.0)

    def get_state(self):
        """All internal state (the law is static; the last output and diagnostics)."""
        return {"tau": list(self.tau), "diag": dict(self.diag)}

    def set_state(self, st) -> None:
        self.tau = float_pair(st["tau"])
        self.diag = {k: float(v) for k, v in st["diag"].items()}

    def step(self, t: float, h: float, m: Measurement, ref: Sample) -> Tuple[float, float]:
        """Torques (tau_R, tau_L) in N.m for the sample at t (s); the law has no state."""
        p = self.p
        cmd = wheel_command(p, m, ref)
        e_x, e_y, e_th, w = cmd.e_x, cmd.e_y, cmd.e_th, cmd.w
        vd, vd_dot = cmd.phi_dot_c, cmd.phi_ddot_c
        s_v = (vd[0] - m.phi_dot_R, vd[1] - m.phi_dot_L)
        a = (vd_dot[0] + p.K_v * s_v[0], vd_dot[1] + p.K_v * s_v[1])
        bw = self.beta * w
        tau = (self.m11 * a[0] + self.m12 * a[1] + bw * m.phi_dot_L + p.K_s * sgn(s_v[0]),
               self.m12 * a[0] + self.m11 * a[1] - bw * m.phi_dot_R + p.K_s * sgn(s_v[1]))
        tau = saturate(tau, p.tau_max)
        ex, ey = tracking_error(m, ref)
        dg = self.diag
        dg["e_x"], dg["e_y"] = ex, ey
        dg["e_x_robot"], dg["e_y_robot"], dg["e_th"] = e_x, e_y, e_th
        dg["s_v_R"], dg["s_v_L"] = s_v
        dg["phi_dot_R_cmd"], dg["phi_dot_L_cmd"] = vd
        self.tau = tau
        return tau


DIAG_NAMES = ("e_x", "e_y", "e_x_robot", "e_y_robot", "e_th", "s_v_R", "s_v_L",
              "phi_dot_R_cmd", "phi_dot_L_cmd")
DIAG_UNITS = ("m", "m", "m", "m", "rad", "rad/s", "rad/s", "rad/s", "rad/s")
DIAG_DOCS = (
    "tracking error at M, x: reference minus M, world frame",
    "tracking error at M, y: reference minus M, world frame",
    "along-track error, robot frame",
    "cross-track error, robot frame",
    "heading error, reference minus robot",
    "wheel-speed sliding variable, right",
    "wheel-speed sliding variable, left",
    "commanded right wheel speed",
    "commanded left wheel speed",
)
