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

from controller.common import ControllerParams, Measurement, float_pair, saturate, sgn, tracking_error
from controller.estimator import EstimatorParams, PointEstimator
from controller.reference import Sample, offset_point
from plant.params import interpreted, param
from plant.robot import coriolis_gain, mass_matrix

DERIV_SENSORS = 0
DERIV_FILTER = 1
XI2_INIT_LAMBDA = 0
XI2_INIT_ZERO = 1
SWITCH_EXPLICIT = 0
SWITCH_IMPLICIT = 1
ACCEL_SENSORS = 0
ACCEL_ESO = 1
ESTIMATOR_OFF = 0
ESTIMATOR_KALMAN = 1
ESTIMATOR_KALMAN_D1 = 2

# Fixed-length tuples of floats: a compiled law (fmu_src/compile.py) keeps them as C doubles.
Pair = Tuple[float, float]
Quad = Tuple[float, float, float, float]


@interpreted
@dataclass(frozen=True)
class AsmcGains(ControllerParams):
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
    # --- beyond the paper (docs/paper-notes.md, "Beyond the paper"); the defaults are the paper's law
    switching: int = param(SWITCH_EXPLICIT, "1",
                           "sgn of eq (22): 0 held over the period (paper), 1 implicit (backward Euler)",
                           choices={0: "explicit", 1: "implicit"})
    obs_ramp: int = param(0, "1",
                          "observer (16) over the period: 0 x1, x2 held (paper), 1 moving with their slopes",
                          choices={0: "held", 1: "ramp"})
    accel_source: int = param(ACCEL_SENSORS, "1",
                              "x2_dot from: 0 acceleration sensors (paper), 1 extended state observer "
                              "on the applied torque (reads no acceleration)",
                              choices={0: "sensors", 1: "ESO"})
    eso_bw: float = param(100.0, "rad/s", "bandwidth (double pole) of the ESO (accel_source = 1)",
                          lo=0.0, hi=1.0e4, lo_open=True)
    x2_source: int = param(0, "1",
                           "x2 the law acts on: 0 measured (paper), 1 the ESO's estimate, filtered by "
                           "the model (accel_source = 1)", choices={0: "measured", 1: "ESO"})
    model_terms: int = param(0, "1",
                             "known terms in tau1: 0 the paper's P x2 (the rest lumped into D2), "
                             "1 the full rigid-body terms of x2_dot (reference, lambda x1_dot, h_dot, B)",
                             choices={0: "paper P x2", 1: "rigid body"})
    t_pose_filter: float = param(0.0, "s",
                                 "time constant of the predictor-corrector filter of the measured "
                                 "position of P; 0 = none", lo=0.0, hi=10.0)
    tau_rate_max: float = param(0.0, "N.m/s", "slew-rate limit of each wheel torque; 0 = none", lo=0.0)
    anti_windup: int = param(0, "1",
                             "under torque limits: 0 none (paper), 1 tau2 tracks what the limited "
                             "torque achieves (back-calculation)", choices={0: "off", 1: "back-calculation"})


@interpreted
@dataclass(frozen=True)
class AsmcParams(EstimatorParams, AsmcGains):
    """Gains of the ASMC, its observer and its estimator; the inherited fields are its nominal
    model and reference.  The estimator's fields follow the gains (field order = FMU variables)."""

    estimator: int = param(ESTIMATOR_OFF, "1",
                           "state and disturbance of P from: 0 the options above (paper), 1 a Kalman "
                           "filter of pose, velocity, gyro and accelerometer on the applied torque "
                           "(controller/estimator.py; replaces deriv_source, accel_source, x2_source, "
                           "t_pose_filter), observer (16) on its x1, x2; 2 the same filter, D1 = -lambda x1 "
                           "of its x1 in place of observer (16)",
                           choices={0: "off", 1: "Kalman + observer (16)", 2: "Kalman, D1 from it"})
    motor_lag: float = param(0.0, "s", "time constant of the motors' first-order lag as the controller "
                             "knows it (estimator = 1); 0 = none", lo=0.0, hi=10.0)
    lag_target: float = param(0.0, "s", "time constant the lead term gives the lagged torque "
                              "(estimator = 1, motor_lag > 0); 0 = the desired torque at the period's end",
                              lo=0.0, hi=10.0)


def sliding_variable(p: "AsmcParams", x1: Pair, x2: Pair, x2d: Pair, xi1: Pair,
                     xi2: Pair) -> Tuple[Pair, Pair]:
    """Observer (16)'s xi2_dot at the sample and the sliding variable s of eq (19), both 2-tuples.

    xi2_dot = -a2 tanh(b (xi1 - x1)) (m/s2); s = x2_dot + k2 (x2 + xi2) + k1 x1 + xi2_dot (m/s2).
    """
    k1, k2 = p.k1, p.k2
    xi2d = (-p.a2 * math.tanh(p.b_obs * (xi1[0] - x1[0])), -p.a2 * math.tanh(p.b_obs * (xi1[1] - x1[1])))
    sv = (x2d[0] + k2 * (x2[0] + xi2[0]) + k1 * x1[0] + xi2d[0],
          x2d[1] + k2 * (x2[1] + xi2[1]) + k1 * x1[1] + xi2d[1])
    return xi2d, sv


class Asmc:
    """The ASMC law with its observer, as a sampled controller."""

    def __init__(self, p: AsmcParams = AsmcParams()):
        self.p = p
        self.m11, self.m12 = mass_matrix(p)
        self.beta = coriolis_gain(p)
        self.paper = (p.switching == SWITCH_EXPLICIT and not p.obs_ramp and p.accel_source == ACCEL_SENSORS
                      and not p.model_terms and not p.x2_source and p.t_pose_filter == 0.0 and p.tau_rate_max == 0.0
                      and not p.anti_windup and not p.estimator)
        self.est = PointEstimator(p)
        self.reset()

    def reset(self) -> None:
        self.started = False
        self.xi1 = (0.0, 0.0)
        self.xi2 = (0.0, 0.0)
        self.tau2 = (0.0, 0.0)
        self.filt = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # (p, p_dot) filter of P: px, py, vx, vy, ax, ay
        self.tau = (0.0, 0.0)
        self.eso = (0.0, 0.0, 0.0, 0.0)    # ESO: predicted x2 (2), D2 estimate (2)
        self.pose_f = (0.0, 0.0, 0.0, 0.0)  # pose filter of P: position (2), velocity used to predict (2)
        self.diag = dict.fromkeys(DIAG_NAMES, 0.0)
        self.est.reset()

    def get_state(self):
        """All internal state, as plain JSON-able values."""
        st = {"started": self.started, "xi1": list(self.xi1), "xi2": list(self.xi2),
              "tau2": list(self.tau2), "filt": list(self.filt), "tau": list(self.tau),
              "eso": list(self.eso), "pose_f": list(self.pose_f), "diag": dict(self.diag)}
        if self.p.estimator:
            st["est"] = self.est.get_state()
        return st

    def set_state(self, st) -> None:
        self.started = bool(st["started"])
        self.xi1, self.xi2, self.tau2 = float_pair(st["xi1"]), float_pair(st["xi2"]), float_pair(st["tau2"])
        f0, f1, f2, f3, f4, f5 = (float(v) for v in st["filt"])
        self.filt = (f0, f1, f2, f3, f4, f5)
        self.tau = float_pair(st["tau"])
        self.eso = _quad(st.get("eso", (0.0,) * 4))
        self.pose_f = _quad(st.get("pose_f", (0.0,) * 4))
        self.diag = {k: float(v) for k, v in st["diag"].items()}
        if "est" in st:
            self.est.set_state(st["est"])

    # --- the pieces of the law --------------------------------------------------
    def _pose_derivatives(self, m: Measurement, h: float) -> Tuple[Pair, Pair, Pair]:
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
        if not self.paper:
            return self._step_variant(t, h, m, ref)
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
        xi2d, sv = sliding_variable(p, x1, x2, x2d, xi1, xi2)
        k1, k2 = p.k1, p.k2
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

    def _tau2_mean(self, h: float, sv: Pair) -> Pair:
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

    def _advance(self, h: float, x1: Pair, x2: Pair, sv: Pair) -> None:
        """tau2 by (22) exactly over h (sgn held); observer (16) by RK4 with x1, x2 held."""
        p = self.p
        K = p.eps + p.k3 + p.mu
        ea = math.exp(-p.alpha * h)
        g = -math.expm1(-p.alpha * h) / p.alpha * K
        self.tau2 = (ea * self.tau2[0] - g * sgn(sv[0]), ea * self.tau2[1] - g * sgn(sv[1]))
        a1, a2, bo = p.a1, p.a2, p.b_obs
        xi1, xi2 = self.xi1, self.xi2
        r0 = _observer_rk4(xi1[0], xi2[0], x1[0], x2[0], h, a1, a2, bo)
        r1 = _observer_rk4(xi1[1], xi2[1], x1[1], x2[1], h, a1, a2, bo)
        self.xi1 = (r0[0], r1[0])
        self.xi2 = (r0[1], r1[1])

    # --- the law beyond the paper (docs/paper-notes.md, "Beyond the paper") -----------------
    def _step_variant(self, t: float, h: float, m: Measurement, ref: Sample) -> Tuple[float, float]:
        """The law with the options of AsmcParams after tau_max; same structure as step()."""
        p = self.p
        if p.estimator:
            return self._step_estimated(t, h, m, ref)
        d, lam = p.d, p.lam
        c, sn = math.cos(m.theta), math.sin(m.theta)
        if p.deriv_source == DERIV_FILTER:
            self._advance_filter(m.x + d * c, m.y + d * sn, h)
            vP = self.filt[2:4]
            omega = p.r * (m.phi_dot_R - m.phi_dot_L) / (2.0 * p.b)
        else:
            w = m.theta_dot
            vP = (m.x_dot - d * sn * w, m.y_dot + d * c * w)
            omega = w
        pP = self._filter_pose((m.x + d * c, m.y + d * sn), vP, h)
        zp_ddot, x1, x1d, x2, first = self._errors_of_p(ref, pP, vP)
        if first:
            self.eso = (x2[0], x2[1], 0.0, 0.0)
        self.x2_meas = x2
        if p.accel_source == ACCEL_ESO:
            D2 = self._eso_correct(x2, h)
            if p.x2_source:
                x2 = self.eso[0:2]
                x1d = (x2[0] - lam * x1[0], x2[1] - lam * x1[1])
        hm = self._h(m.theta)
        hinv = self._h_inverse(m.theta)
        # E tau_prev = h M^-1 tau of the torque held over the last period (item 16)
        Etau = _mv(hm, self._solve_m(self.tau))
        F = self._known_terms(m.theta, omega, vP, x1d, zp_ddot, x2, hm, hinv)
        # D2 as the accelerometers see it; the ESO variant computes it for diagnosis only
        if p.deriv_source == DERIV_FILTER:
            aP = self.filt[4:6]
        else:
            w, wd = m.theta_dot, m.theta_ddot
            aP = (m.x_ddot - d * (c * w * w + sn * wd), m.y_ddot - d * (sn * w * w - c * wd))
        x2d_meas = (zp_ddot[0] - aP[0] + lam * x1d[0], zp_ddot[1] - aP[1] + lam * x1d[1])
        self.d2_meas = (x2d_meas[0] - F[0] - Etau[0], x2d_meas[1] - F[1] - Etau[1])
        if p.accel_source == ACCEL_SENSORS:
            x2d = x2d_meas
            D2 = self.d2_meas
        else:
            x2d = (F[0] + Etau[0] + D2[0], F[1] + Etau[1] + D2[1])
        xi1, xi2 = self.xi1, self.xi2
        xi2d, sv = sliding_variable(p, x1, x2, x2d, xi1, xi2)
        k1, k2 = p.k1, p.k2
        # tau1 (21) with the known terms F in place of P x2
        tau1 = (-F[0] - k2 * (x2[0] + xi2[0]) - k1 * x1[0] - xi2d[0],
                -F[1] - k2 * (x2[1] + xi2[1]) - k1 * x1[1] - xi2d[1])
        self.d2_hat, self.x2_used, self.tau1 = D2, x2, tau1
        tau_c, t2_next = self._reaching_torque(h, sv, D2, tau1, hinv)
        tau = tau_c
        if p.tau_rate_max > 0.0:
            tau = (slew_magnitude(tau[0], self.tau[0], p.tau_rate_max * h),
                   slew_magnitude(tau[1], self.tau[1], p.tau_rate_max * h))
        tau = saturate(tau, p.tau_max)
        if p.anti_windup and tau != tau_c:
            # back-calculation: tau2 is what the limited torque achieves beyond tau1
            Eap = _mv(hm, self._solve_m(tau))
            t2_next = (Eap[0] - tau1[0], Eap[1] - tau1[1])
        self._record(m, ref, x1, xi1, xi2, sv, tau)
        self.tau2 = t2_next
        self._advance_observer(h, x1, x2, x1d if p.obs_ramp else (0.0, 0.0),
                               x2d if p.obs_ramp else (0.0, 0.0))
        if p.accel_source == ACCEL_ESO:
            Eap = _mv(hm, self._solve_m(tau))
            self._eso_predict(h, (F[0] + Eap[0], F[1] + Eap[1]))
        self.tau = tau
        return tau

    def _errors_of_p(self, ref: Sample, pP: Pair, vP: Pair) -> Tuple[Pair, Pair, Pair, Pair, bool]:
        """(z_P_ddot, x1, x1_dot, x2, first) of eqs (6)-(8) at P from its position and velocity
        (m, m/s); on the first sample the observer (16) starts at x1 with xi2(0) of notes item 12."""
        p = self.p
        lam = p.lam
        zp, zp_dot, zp_ddot = offset_point(ref, p.d)
        x1 = (zp[0] - pP[0], zp[1] - pP[1])
        x1d = (zp_dot[0] - vP[0], zp_dot[1] - vP[1])
        x2 = (x1d[0] + lam * x1[0], x1d[1] + lam * x1[1])
        first = not self.started
        if first:
            self.started = True
            self.xi1 = x1
            self.xi2 = (-lam * x1[0], -lam * x1[1]) if p.xi2_init == XI2_INIT_LAMBDA else (0.0, 0.0)
        return zp_ddot, x1, x1d, x2, first

    def _reaching_torque(self, h: float, sv: Pair, D2: Pair, tau1: Pair, hinv: Quad) -> Tuple[Pair, Pair]:
        """tau2 of eq (22) over the period and the torque of eq (20), M h^-1 (tau1 + tau2), N.m;
        returns (torque, tau2 for the next period).

        Explicit switching (paper) integrates (22) with sgn(s) held; implicit solves it by
        backward Euler on s over the period = tau2 + D2 (tau1 cancels the rest).
        """
        p = self.p
        K = p.eps + p.k3 + p.mu
        ea = math.exp(-p.alpha * h)
        g = -math.expm1(-p.alpha * h) / p.alpha * K
        if p.switching == SWITCH_IMPLICIT:
            t2 = (implicit_tau2(self.tau2[0], D2[0], ea, g), implicit_tau2(self.tau2[1], D2[1], ea, g))
            t2_next = t2
        else:
            t2 = self._tau2_mean(h, sv)
            t2_next = (ea * self.tau2[0] - g * sgn(sv[0]), ea * self.tau2[1] - g * sgn(sv[1]))
        wv = _mv(hinv, (tau1[0] + t2[0], tau1[1] + t2[1]))
        return (self.m11 * wv[0] + self.m12 * wv[1], self.m12 * wv[0] + self.m11 * wv[1]), t2_next

    def _step_estimated(self, t: float, h: float, m: Measurement, ref: Sample) -> Tuple[float, float]:
        """The law on the Kalman estimates of P (controller/estimator.py, docs/estimator.md).

        x1, x2 from the filtered position and velocity of P; x2_dot = F + E tau_a + D2 with
        D2 = zp_ddot + lambda x1_dot - K - D - F, where a_P = K + D - h M^-1 tau_a is the
        filter's model of P's acceleration (so D2 does not depend on the torque); the torque
        the law wants applied passes the lead term of the known motor lag.
        """
        p = self.p
        d, lam = p.d, p.lam
        est = self.est
        th, w = m.theta, m.theta_dot
        c, sn = math.cos(th), math.sin(th)
        hm = self._h(th)
        hinv = self._h_inverse(th)
        pm = (m.x + d * c, m.y + d * sn)
        vm = (m.x_dot - d * sn * w, m.y_dot + d * c * w)
        if not est.started:
            est.start(pm, vm)
        else:
            dist = None
            if p.est_acc:
                wd = m.theta_ddot
                am = (m.x_ddot - d * (c * w * w + sn * wd), m.y_ddot - d * (sn * w * w - c * wd))
                # the accelerometer has seen the torque applied now, not the one about to be commanded
                ua = self._accel_model(th, w, est.velocity, est.tau_a, hm, hinv)
                dist = (am[0] - ua[0], am[1] - ua[1])
            est.correct(pm, vm, dist, w)
        pP, vP, Dw = est.position, est.velocity, est.disturbance
        zp_ddot, x1, x1d, x2, _ = self._errors_of_p(ref, pP, vP)
        F = self._known_terms(th, w, vP, x1d, zp_ddot, x2, hm, hinv)
        K = self._accel_model(th, w, vP, (0.0, 0.0), hm, hinv)
        D2 = (zp_ddot[0] + lam * x1d[0] - K[0] - Dw[0] - F[0], zp_ddot[1] + lam * x1d[1] - K[1] - Dw[1] - F[1])
        Eta = _mv(hm, self._solve_m(est.tau_a))
        x2d = (F[0] + Eta[0] + D2[0], F[1] + Eta[1] + D2[1])
        self.x2_meas, self.d2_meas = x2, D2
        k1, k2 = p.k1, p.k2
        if p.estimator == ESTIMATOR_KALMAN_D1:
            # D1 = x1_dot - x2 = -lambda x1 (notes item 12) is known once x1 and x1_dot are
            # estimated: the observer's converged values, without its a2 tanh(b e1) feedthrough
            # of x1's noise (a gain of a2 b, 900 1/s2 in the lab set, against k1 = 10)
            self.xi1 = xi1 = x1
            self.xi2 = xi2 = (-lam * x1[0], -lam * x1[1])
            xi2d = (-lam * x1d[0], -lam * x1d[1])
            sv = (x2d[0] + k2 * (x2[0] + xi2[0]) + k1 * x1[0] + xi2d[0],
                  x2d[1] + k2 * (x2[1] + xi2[1]) + k1 * x1[1] + xi2d[1])
        else:
            xi1, xi2 = self.xi1, self.xi2
            xi2d, sv = sliding_variable(p, x1, x2, x2d, xi1, xi2)
        tau1 = (-F[0] - k2 * (x2[0] + xi2[0]) - k1 * x1[0] - xi2d[0],
                -F[1] - k2 * (x2[1] + xi2[1]) - k1 * x1[1] - xi2d[1])
        self.d2_hat, self.x2_used, self.tau1 = D2, x2, tau1
        tau_des, t2_next = self._reaching_torque(h, sv, D2, tau1, hinv)
        tau_c = est.lead(tau_des, h, p.lag_target)
        tau = tau_c
        if p.tau_rate_max > 0.0:
            tau = (slew_magnitude(tau[0], self.tau[0], p.tau_rate_max * h),
                   slew_magnitude(tau[1], self.tau[1], p.tau_rate_max * h))
        tau = saturate(tau, p.tau_max)
        tau_mean = est.applied_mean(tau, h)
        if p.anti_windup and tau != tau_c:
            # back-calculation on what the limited command achieves through the motors
            Eap = _mv(hm, self._solve_m(tau_mean))
            t2_next = (Eap[0] - tau1[0], Eap[1] - tau1[1])
        self._record(m, ref, x1, xi1, xi2, sv, tau)
        self.tau2 = t2_next
        if p.estimator != ESTIMATOR_KALMAN_D1:
            self._advance_observer(h, x1, x2, x1d if p.obs_ramp else (0.0, 0.0),
                                   x2d if p.obs_ramp else (0.0, 0.0))
        Gt = _mv(hm, self._solve_m(tau_mean))
        est.predict(h, (K[0] - Gt[0], K[1] - Gt[1]))
        est.advance_torque(tau, h)
        self.tau = tau
        return tau

    def _accel_model(self, theta: float, omega: float, vP: Pair, tau_a: Pair, hm: Quad, hinv: Quad) -> Pair:
        """a_P without the disturbance: -omega (dh/dtheta) phi_dot + h M^-1 (B phi_dot - tau_a)
        with phi_dot = -h^-1 v_P (rigid body, no slip; the derivative of notes item 9)."""
        phi = _mv(hinv, vP)
        phi = (-phi[0], -phi[1])
        f = (self.beta * omega * phi[1] - tau_a[0], -self.beta * omega * phi[0] - tau_a[1])
        hb = _mv(hm, self._solve_m(f))
        hdp = _mv(self._h_dtheta(theta), phi)
        return (hb[0] - omega * hdp[0], hb[1] - omega * hdp[1])

    def _filter_pose(self, pP: Pair, vP: Pair, h: float) -> Pair:
        """Position of P: predicted with the measured velocity, corrected toward the measurement."""
        if self.p.t_pose_filter <= 0.0:
            return pP
        if not self.started:
            self.pose_f = (pP[0], pP[1], vP[0], vP[1])
            return pP
        kf = -math.expm1(-h / self.p.t_pose_filter)
        fx, fy, vx, vy = self.pose_f
        # the prediction uses the mean of the velocities at both ends of the period
        px = fx + 0.5 * h * (vx + vP[0])
        py = fy + 0.5 * h * (vy + vP[1])
        px += kf * (pP[0] - px)
        py += kf * (pP[1] - py)
        self.pose_f = (px, py, vP[0], vP[1])
        return px, py

    def _known_terms(self, theta: float, omega: float, vP: Pair, x1d: Pair, zp_ddot: Pair, x2: Pair, hm: Quad,
                     hinv: Quad) -> Pair:
        """F in x2_dot = F + E tau + D2: the paper's P x2 (item 11) or the rigid-body terms.

        Rigid body without slip: p_P_dot = -h phi_dot, so phi_dot = -h^-1 p_P_dot and
        x2_dot = zp_ddot + lambda x1_dot + h_dot phi_dot - h M^-1 B phi_dot + h M^-1 tau.
        """
        if not self.p.model_terms:
            u = _mv(hinv, x2)
            bu = (self.beta * omega * u[1], -self.beta * omega * u[0])
            hx = _mv(hm, self._solve_m(bu))
            return (-hx[0], -hx[1])  # P x2 = -h M^-1 B h^-1 x2
        phi = _mv(hinv, vP)
        phi = (-phi[0], -phi[1])
        bphi = (self.beta * omega * phi[1], -self.beta * omega * phi[0])
        hb = _mv(hm, self._solve_m(bphi))
        hdp = _mv(self._h_dtheta(theta), phi)
        lam = self.p.lam
        return (zp_ddot[0] + lam * x1d[0] + omega * hdp[0] - hb[0],
                zp_ddot[1] + lam * x1d[1] + omega * hdp[1] - hb[1])

    def _h_dtheta(self, theta: float) -> Quad:
        """d h_w / d theta, row-major 4-tuple."""
        p = self.p
        c, s = math.cos(theta), math.sin(theta)
        r2, rb = 0.5 * p.r, p.r / (2.0 * p.b)
        d = p.d
        return (s * r2 + d * c * rb, s * r2 - d * c * rb,
                -(c * r2 - d * s * rb), -(c * r2 + d * s * rb))

    def _eso_gains(self, h: float) -> Pair:
        """(L1, L2) of the discrete ESO with both poles at z = exp(-eso_bw h)."""
        z = math.exp(-self.p.eso_bw * h)
        return 1.0 - z * z, (1.0 - z) * (1.0 - z) / h

    def _eso_correct(self, x2: Pair, h: float) -> Pair:
        """Correct the ESO with the measured x2; returns the D2 estimate (m/s2)."""
        l1, l2 = self._eso_gains(h)
        xp, yp, dx, dy = self.eso
        ex, ey = x2[0] - xp, x2[1] - yp
        self.eso = (xp + l1 * ex, yp + l1 * ey, dx + l2 * ex, dy + l2 * ey)
        return self.eso[2], self.eso[3]

    def _eso_predict(self, h: float, known: Pair) -> None:
        """x2 at the next sample from x2_dot = F + E tau_applied + D2, all held over h."""
        xh, yh, dx, dy = self.eso
        self.eso = (xh + h * (known[0] + dx), yh + h * (known[1] + dy), dx, dy)

    def _advance_observer(self, h: float, x1: Pair, x2: Pair, x1d: Pair, x2d: Pair) -> None:
        """Observer (16) by RK4 over h with x1, x2 moving at slopes x1d, x2d (0 = held)."""
        p = self.p
        a1, a2, bo = p.a1, p.a2, p.b_obs
        new1, new2 = [], []
        for i in (0, 1):
            z1, z2, xs, vs, xsd, vsd = self.xi1[i], self.xi2[i], x1[i], x2[i], x1d[i], x2d[i]

            def f(u1, u2, tau):
                xa = xs + xsd * tau
                return u2 - a1 * (u1 - xa) + vs + vsd * tau, -a2 * math.tanh(bo * (u1 - xa))
            k1a, k1b = f(z1, z2, 0.0)
            k2a, k2b = f(z1 + 0.5 * h * k1a, z2 + 0.5 * h * k1b, 0.5 * h)
            k3a, k3b = f(z1 + 0.5 * h * k2a, z2 + 0.5 * h * k2b, 0.5 * h)
            k4a, k4b = f(z1 + h * k3a, z2 + h * k3b, h)
            new1.append(z1 + h / 6.0 * (k1a + 2.0 * k2a + 2.0 * k3a + k4a))
            new2.append(z2 + h / 6.0 * (k1b + 2.0 * k2b + 2.0 * k3b + k4b))
        self.xi1 = (new1[0], new1[1])
        self.xi2 = (new2[0], new2[1])

    def _h(self, theta: float) -> Quad:
        """h_w = -A(theta) T, eq (7) for the offset point (notes item 9), row-major 4-tuple."""
        p = self.p
        c, s = math.cos(theta), math.sin(theta)
        r2, rb = 0.5 * p.r, p.r / (2.0 * p.b)
        d = p.d
        return (-(c * r2 - d * s * rb), -(c * r2 + d * s * rb),
                -(s * r2 + d * c * rb), -(s * r2 - d * c * rb))

    def _h_inverse(self, theta: float) -> Quad:
        """h_w^-1 = -T^-1 A^-1 in closed form; det h_w = -d r^2/(2b), never zero."""
        p = self.p
        c, s = math.cos(theta), math.sin(theta)
        r, b, d = p.r, p.b, p.d
        return (-(c / r - b * s / (r * d)), -(s / r + b * c / (r * d)),
                -(c / r + b * s / (r * d)), -(s / r - b * c / (r * d)))

    def _solve_m(self, f: Pair) -> Pair:
        det = self.m11 * self.m11 - self.m12 * self.m12
        return ((self.m11 * f[0] - self.m12 * f[1]) / det, (self.m11 * f[1] - self.m12 * f[0]) / det)

    def _record(self, m: Measurement, ref: Sample, x1: Pair, xi1: Pair, xi2: Pair, sv: Pair, tau: Pair) -> None:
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


def slew_magnitude(u: float, prev: float, step: float) -> float:
    """u with the growth of |u| over one period limited to step (N.m); falls are free.

    Limiting the fall too puts a rate limiter into the loop, which at large errors and
    without a torque limit turned into a growing oscillation (docs/paper-notes.md).
    """
    if u * prev < 0.0:
        return min(max(u, -step), step)
    if abs(u) <= abs(prev):
        return u
    return min(u, prev + step) if u > prev else max(u, prev - step)


def implicit_tau2(tau2: float, d2: float, ea: float, g: float) -> float:
    """tau2 after one period of (22) by backward Euler, sgn taken at the period's end.

    With s = tau2_next + d2: tau2_next = ea tau2 - g sigma, sigma in Sgn(s_next).  When
    |ea tau2 + d2| <= g the reaching term can reach s = 0 within the period and does,
    exactly (sigma = (ea tau2 + d2)/g); otherwise sigma = sgn(ea tau2 + d2).
    Acary and Brogliato (2010).
    """
    z = ea * tau2 + d2
    if abs(z) <= g:
        return -d2
    return ea * tau2 - g * (1.0 if z > 0.0 else -1.0)


def _observer_rk4(z1: float, z2: float, xs: float, vs: float, h: float, a1: float, a2: float,
                  bo: float) -> Tuple[float, float]:
    """One RK4 step of observer (16) for one component, x1 = xs and x2 = vs held over h (s):
    xi1_dot = xi2 - a1 (xi1 - x1) + x2, xi2_dot = -a2 tanh(b (xi1 - x1)).  (xi1, xi2) after h."""
    tanh = math.tanh
    hh = 0.5 * h
    k1a, k1b = z2 - a1 * (z1 - xs) + vs, -a2 * tanh(bo * (z1 - xs))
    u1, u2 = z1 + hh * k1a, z2 + hh * k1b
    k2a, k2b = u2 - a1 * (u1 - xs) + vs, -a2 * tanh(bo * (u1 - xs))
    u1, u2 = z1 + hh * k2a, z2 + hh * k2b
    k3a, k3b = u2 - a1 * (u1 - xs) + vs, -a2 * tanh(bo * (u1 - xs))
    u1, u2 = z1 + h * k3a, z2 + h * k3b
    k4a, k4b = u2 - a1 * (u1 - xs) + vs, -a2 * tanh(bo * (u1 - xs))
    h6 = h / 6.0
    return z1 + h6 * (k1a + 2.0 * k2a + 2.0 * k3a + k4a), z2 + h6 * (k1b + 2.0 * k2b + 2.0 * k3b + k4b)


def _quad(v) -> Quad:
    """Four floats of a saved state (fixed length: a compiled law keeps them as C doubles)."""
    a, b, c, d = v
    return float(a), float(b), float(c), float(d)


def _mv(a: Quad, v: Pair) -> Pair:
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
