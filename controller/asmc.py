"""Adaptive sliding-mode controller with nonlinear disturbance observer, eqs (6)-(26).

Implemented as a digital controller: evaluated once per control period h from the
measurements at the sample, its torque held over the period, its states (xi1, xi2,
tau2 and the derivative filter) advanced over h.  Corrections from docs/paper-notes.md:
the tracked point is P = M + d [cos theta, sin theta] with a world-frame error
(item 9), E^-1 = M h^-1 (item 16), xi2(0) = -lambda x1(0) (item 12), observer gains
and k3 as in items 13 and 17.  Plain floats: this runs inside the controller FMU.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Tuple

from controller.common import ControllerParams, Measurement, saturate, sgn, tracking_error
from controller.reference import Sample, offset_point
from plant.params import param
from plant.robot import coriolis_gain, mass_matrix

DERIV_SENSORS = 0
DERIV_FILTER = 1
XI2_INIT_LAMBDA = 0
XI2_INIT_ZERO = 1


@dataclass(frozen=True)
class AsmcParams(ControllerParams):
    """Gains of the ASMC and its observer; the inherited fields are its nominal model and reference."""

    d: float = param(0.1, "m", "distance of the control point P ahead of the axle (notes item 9)",
                     lo=0.0, lo_open=True)
    lam: float = param(10.0, "1/s", "lambda of x2 = x1_dot + lambda x1, eq (8)", lo=0.0, lo_open=True)
    k1: float = param(10.0, "1/s2", "sliding-surface gain k1, eq (19)", lo=0.0, lo_open=True)
    k2: float = param(10.0, "1/s", "sliding-surface gain k2, eq (19)", lo=0.0, lo_open=True)
    k3: float = param(485.0, "m/s3", "reaching gain k3, eq (22) (notes item 17)", lo=0.0)
    alpha: float = param(100.0, "1/s", "tau2 filter pole alpha, eq (22)", lo=0.0, lo_open=True)
    mu: float = param(10.0, "m/s3", "reaching gain mu, eq (22)", lo=0.0)
    eps: float = param(5.0, "m/s3", "reaching gain epsilon, eq (22)", lo=0.0)
    a1: float = param(200.0, "1/s", "observer gain a1, eq (16) (notes item 13)", lo=0.0, lo_open=True)
    a2: float = param(1.0e4, "m/s2", "observer gain a2, eq (16) (notes item 13)", lo=0.0, lo_open=True)
    b_obs: float = param(1.0, "1/m", "observer tanh slope b, eq (16) (notes item 13)",
                         lo=0.0, lo_open=True)
    xi2_init: int = param(XI2_INIT_LAMBDA, "1",
                          "xi2(0): 0 = -lambda x1(0) (notes item 12), 1 = 0 (diverges in the paper form)",
                          choices={0: "-lambda x1(0)", 1: "zero"})
    deriv_source: int = param(DERIV_SENSORS, "1",
                              "x2 and x2_dot from: 0 velocity/acceleration sensors, 1 filtered pose derivative",
                              choices={0: "sensors", 1: "filtered derivative"})
    t_filter: float = param(0.005, "s", "time constant of the derivative filter (deriv_source = 1)",
                            lo=0.0, lo_open=True)
    tau_max: float = param(0.0, "N.m", "torque limit per wheel; 0 = no limit (as in the paper)", lo=0.0)


class Asmc:
    """The ASMC law with its observer, as a sampled controller."""

    def __init__(self, p: AsmcParams = AsmcParams()):
        self.p = p
        self.m11, self.m12 = mass_matrix(p)
        self.beta = coriolis_gain(p)
        self.reset()

    def reset(self) -> None:
        self.started = False
        self.xi1 = (0.0, 0.0)
        self.xi2 = (0.0, 0.0)
        self.tau2 = (0.0, 0.0)
        self.filt = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # (p, p_dot) filter of P: px, py, vx, vy, ax, ay
        self.tau = (0.0, 0.0)
        self.diag = dict.fromkeys(DIAG_NAMES, 0.0)

    def get_state(self):
        """All internal state, as plain JSON-able values."""
        return {"started": self.started, "xi1": list(self.xi1), "xi2": list(self.xi2),
                "tau2": list(self.tau2), "filt": list(self.filt), "tau": list(self.tau),
                "diag": dict(self.diag)}

    def set_state(self, st) -> None:
        self.started = bool(st["started"])
        self.xi1, self.xi2, self.tau2 = (tuple(float(v) for v in st[k]) for k in ("xi1", "xi2", "tau2"))
        self.filt = tuple(float(v) for v in st["filt"])
        self.tau = tuple(float(v) for v in st["tau"])
        self.diag = {k: float(v) for k, v in st["diag"].items()}

    # --- the pieces of the law --------------------------------------------------
    def _pose_derivatives(self, m: Measurement, h: float):
        """Position, velocity and acceleration of P (world frame) from the chosen sensors."""
        d = self.p.d
        c, s = math.cos(m.theta), math.sin(m.theta)
        px, py = m.x + d * c, m.y + d * s
        if self.p.deriv_source == DERIV_SENSORS:
            w, wd = m.theta_dot, m.theta_ddot
            vx, vy = m.x_dot - d * s * w, m.y_dot + d * c * w
            ax = m.x_ddot - d * (c * w * w + s * wd)
            ay = m.y_ddot - d * (s * w * w - c * wd)
            return (px, py), (vx, vy), (ax, ay)
        return (px, py), self.filt[2:4], self.filt[4:6]

    def _advance_filter(self, px: float, py: float, h: float) -> None:
        """Critically damped second-order state-variable filter of P, exact for held input."""
        if not self.started:
            self.filt = (px, py, 0.0, 0.0, 0.0, 0.0)
            return
        wf = 1.0 / self.p.t_filter
        fx, fy, vx, vy, _, _ = self.filt
        e = math.exp(-wf * h)
        out = []
        for y0, v0, u in ((fx, vx, px), (fy, vy, py)):
            # y'' = wf^2 (u - y) - 2 wf y', solved in closed form over h with u held
            z0 = y0 - u
            c1 = v0 + wf * z0
            z = (z0 + c1 * h) * e
            v = (c1 - wf * (z0 + c1 * h)) * e
            a = wf * wf * (-z) - 2.0 * wf * v
            out.append((z + u, v, a))
        self.filt = (out[0][0], out[1][0], out[0][1], out[1][1], out[0][2], out[1][2])

    def step(self, t: float, h: float, m: Measurement, ref: Sample) -> Tuple[float, float]:
        """Torques (tau_R, tau_L) in N.m for the sample at t (s); advances the states over h (s)."""
        p = self.p
        if p.deriv_source == DERIV_FILTER:
            # filter first so that the derivative reflects the newest sample
            c0, s0 = math.cos(m.theta), math.sin(m.theta)
            self._advance_filter(m.x + p.d * c0, m.y + p.d * s0, h)
        pP, vP, aP = self._pose_derivatives(m, h)
        zp, zp_dot, zp_ddot = offset_point(ref, p.d)
        # x1 = e_w = z_P - p_P (notes item 9), x2 = x1_dot + lambda x1, x2_dot per item 10
        x1 = (zp[0] - pP[0], zp[1] - pP[1])
        x1d = (zp_dot[0] - vP[0], zp_dot[1] - vP[1])
        x1dd = (zp_ddot[0] - aP[0], zp_ddot[1] - aP[1])
        lam = p.lam
        x2 = (x1d[0] + lam * x1[0], x1d[1] + lam * x1[1])
        x2d = (x1dd[0] + lam * x1d[0], x1dd[1] + lam * x1d[1])
        if not self.started:
            self.started = True
            self.xi1 = x1
            self.xi2 = (-lam * x1[0], -lam * x1[1]) if p.xi2_init == XI2_INIT_LAMBDA else (0.0, 0.0)
        xi1, xi2 = self.xi1, self.xi2
        # observer (16): xi2_dot at the sample
        e1 = (xi1[0] - x1[0], xi1[1] - x1[1])
        xi2d = (-p.a2 * math.tanh(p.b_obs * e1[0]), -p.a2 * math.tanh(p.b_obs * e1[1]))
        # sliding variable (19)
        k1, k2 = p.k1, p.k2
        sv = (x2d[0] + k2 * (x2[0] + xi2[0]) + k1 * x1[0] + xi2d[0],
              x2d[1] + k2 * (x2[1] + xi2[1]) + k1 * x1[1] + xi2d[1])
        # h_w = -A(theta) T (notes item 9), its inverse, and P = -h M^-1 B h^-1 (item 11)
        hinv = self._h_inverse(m.theta)
        hm = self._h(m.theta)
        omega = m.theta_dot if p.deriv_source == DERIV_SENSORS else \
            p.r * (m.phi_dot_R - m.phi_dot_L) / (2.0 * p.b)
        u = _mv(hinv, x2)
        bu = (self.beta * omega * u[1], -self.beta * omega * u[0])
        mb = self._solve_m(bu)
        hx = _mv(hm, mb)
        Px2 = (-hx[0], -hx[1])
        # tau1 (21) and tau = E^-1 (tau1 + tau2), E^-1 = M h^-1 (item 16)
        tau1 = (-Px2[0] - k2 * (x2[0] + xi2[0]) - k1 * x1[0] - xi2d[0],
                -Px2[1] - k2 * (x2[1] + xi2[1]) - k1 * x1[1] - xi2d[1])
        t2 = self._tau2_mean(h, sv)
        w = _mv(hinv, (tau1[0] + t2[0], tau1[1] + t2[1]))
        tau = (self.m11 * w[0] + self.m12 * w[1], self.m12 * w[0] + self.m11 * w[1])
        tau = saturate(tau, p.tau_max)
        self._record(m, ref, x1, xi1, xi2, sv, tau)
        self._advance(h, x1, x2, sv)
        self.tau = tau
        return tau

    def _tau2_mean(self, h: float, sv) -> Tuple[float, float]:
        """Mean of tau2(t) over [t, t + h] by the exact solution of (22) with sgn(s) held.

        The torque held over the period is the period's mean of the continuous law.
        Using tau2 at the start of the period instead adds a period of delay to the
        relay loop and raised the ripple from 4.2 to 7.3 N.m at h = 1 ms.
        """
        p = self.p
        ah = p.alpha * h
        frac = -math.expm1(-ah) / ah
        kk = (p.eps + p.k3 + p.mu) / p.alpha * (1.0 - frac)
        return (frac * self.tau2[0] - kk * sgn(sv[0]), frac * self.tau2[1] - kk * sgn(sv[1]))

    def _advance(self, h: float, x1, x2, sv) -> None:
        """tau2 by (22) exactly over h (sgn held); observer (16) by RK4 with x1, x2 held."""
        p = self.p
        K = p.eps + p.k3 + p.mu
        ea = math.exp(-p.alpha * h)
        g = -math.expm1(-p.alpha * h) / p.alpha * K
        self.tau2 = (ea * self.tau2[0] - g * sgn(sv[0]), ea * self.tau2[1] - g * sgn(sv[1]))
        a1, a2, bo = p.a1, p.a2, p.b_obs
        new1, new2 = [], []
        for i in (0, 1):
            z1, z2, xs, vs = self.xi1[i], self.xi2[i], x1[i], x2[i]

            def f(u1, u2):
                return u2 - a1 * (u1 - xs) + vs, -a2 * math.tanh(bo * (u1 - xs))
            k1a, k1b = f(z1, z2)
            k2a, k2b = f(z1 + 0.5 * h * k1a, z2 + 0.5 * h * k1b)
            k3a, k3b = f(z1 + 0.5 * h * k2a, z2 + 0.5 * h * k2b)
            k4a, k4b = f(z1 + h * k3a, z2 + h * k3b)
            new1.append(z1 + h / 6.0 * (k1a + 2.0 * k2a + 2.0 * k3a + k4a))
            new2.append(z2 + h / 6.0 * (k1b + 2.0 * k2b + 2.0 * k3b + k4b))
        self.xi1 = (new1[0], new1[1])
        self.xi2 = (new2[0], new2[1])

    def _h(self, theta: float):
        """h_w = -A(theta) T, eq (7) for the offset point (notes item 9), row-major 4-tuple."""
        p = self.p
        c, s = math.cos(theta), math.sin(theta)
        r2, rb = 0.5 * p.r, p.r / (2.0 * p.b)
        d = p.d
        return (-(c * r2 - d * s * rb), -(c * r2 + d * s * rb),
                -(s * r2 + d * c * rb), -(s * r2 - d * c * rb))

    def _h_inverse(self, theta: float):
        """h_w^-1 = -T^-1 A^-1 in closed form; det h_w = -d r^2/(2b), never zero."""
        p = self.p
        c, s = math.cos(theta), math.sin(theta)
        r, b, d = p.r, p.b, p.d
        return (-(c / r - b * s / (r * d)), -(s / r + b * c / (r * d)),
                -(c / r + b * s / (r * d)), -(s / r - b * c / (r * d)))

    def _solve_m(self, f):
        det = self.m11 * self.m11 - self.m12 * self.m12
        return ((self.m11 * f[0] - self.m12 * f[1]) / det, (self.m11 * f[1] - self.m12 * f[0]) / det)

    def _record(self, m, ref, x1, xi1, xi2, sv, tau) -> None:
        ex, ey = tracking_error(m, ref)
        lam = self.p.lam
        dg = self.diag
        dg["e_x"], dg["e_y"] = ex, ey
        dg["e_P_x"], dg["e_P_y"] = x1
        dg["s_1"], dg["s_2"] = sv
        dg["xi1_1"], dg["xi1_2"] = xi1
        dg["xi2_1"], dg["xi2_2"] = xi2
        dg["D1_1"], dg["D1_2"] = -lam * x1[0], -lam * x1[1]
        dg["tau2_1"], dg["tau2_2"] = self.tau2


def _mv(a, v):
    return (a[0] * v[0] + a[1] * v[1], a[2] * v[0] + a[3] * v[1])


DIAG_NAMES = ("e_x", "e_y", "e_P_x", "e_P_y", "s_1", "s_2", "xi1_1", "xi1_2", "xi2_1", "xi2_2",
              "D1_1", "D1_2", "tau2_1", "tau2_2")
DIAG_UNITS = ("m", "m", "m", "m", "m/s2", "m/s2", "m", "m", "m/s", "m/s", "m/s", "m/s",
              "m/s2", "m/s2")
DIAG_DOCS = (
    "tracking error at M, x: reference minus M, world frame",
    "tracking error at M, y: reference minus M, world frame",
    "error x1 at the control point P, x (notes item 9)",
    "error x1 at the control point P, y (notes item 9)",
    "sliding variable s, eq (19), first component",
    "sliding variable s, eq (19), second component",
    "observer estimate xi1 of x1, eq (16), first component",
    "observer estimate xi1 of x1, eq (16), second component",
    "observer estimate xi2 of D1, eq (16), first component",
    "observer estimate xi2 of D1, eq (16), second component",
    "true mismatched disturbance D1 = -lambda x1 (notes item 12), first component",
    "true mismatched disturbance D1 = -lambda x1 (notes item 12), second component",
    "adaptive term tau2, eq (22), first component",
    "adaptive term tau2, eq (22), second component",
)
