"""Adaptive sliding-mode controller with nonlinear disturbance observer, eqs (6)-(26).

Implemented as a digital controller: evaluated once per control period h from the
measurements at the sample, its torque held over the period, its states (xi1, xi2,
tau2 and those of its parts) advanced over h.  Corrections from docs/paper-notes.md:
the tracked point is P = M + d [cos theta, sin theta] with a world-frame error
(item 9), E^-1 = M h^-1 (item 16), xi2(0) = -lambda x1(0) (item 12), observer gains
and k3 as in items 13 and 17.

``Asmc.step`` is the law, once: eqs (19)-(22) at P.  Each option of AsmcParams is a part
with one job, chosen here when the law is made, never tested in the step:

- where the state of P comes from: the sensors, a derivative filter, a pose filter, an ESO
  (controller/asmc_state.py) or the Kalman estimator (controller/asmc_kalman.py);
- the known terms F of x2_dot: the paper's P x2 or the rigid body (controller/asmc_model.py);
- where D1 comes from: observer (16), held or ramped, or the estimator's x1
  (controller/asmc_observer.py);
- switching, the motors as the controller knows them, the torque limits and anti-windup
  (controller/asmc_torque.py).

Plain floats: this runs inside the controller FMU.
"""
from __future__ import annotations

import math
from typing import Optional, Tuple

from controller.asmc_kalman import Kalman, KalmanPoseVelocity, KnownMotors
from controller.asmc_model import PointModel, known_terms, mv
from controller.asmc_observer import d1_source
from controller.asmc_params import (ACCEL_ESO, ACCEL_SENSORS, DERIV_FILTER, DERIV_SENSORS, ESTIMATOR_KALMAN,
                                    ESTIMATOR_KALMAN_D1, ESTIMATOR_OFF, SWITCH_EXPLICIT, SWITCH_IMPLICIT,
                                    XI2_INIT_LAMBDA, XI2_INIT_ZERO, AsmcGains, AsmcParams, Pair, Quad)
from controller.asmc_state import DerivativeFilter, Eso, EsoX2, MeasuredD2, PointSource, PoseFilter, Sensors
from controller.asmc_torque import (BackCalculation, ExplicitSwitching, ImplicitSwitching, Motors, Switching, Windup,
                                    implicit_tau2, limits, slew_magnitude)
from controller.asmc_traction import kalman_on_tyres, surface, traction_parts
from controller.common import Measurement, float_pair
from controller.traction import SpinGuard
from controller.reference import Sample, offset_point

__all__ = ("ACCEL_ESO", "ACCEL_SENSORS", "DERIV_FILTER", "DERIV_SENSORS", "ESTIMATOR_KALMAN", "ESTIMATOR_KALMAN_D1",
           "ESTIMATOR_OFF", "SWITCH_EXPLICIT", "SWITCH_IMPLICIT", "XI2_INIT_LAMBDA", "XI2_INIT_ZERO", "AsmcGains",
           "AsmcParams", "Pair", "Quad", "Asmc", "implicit_tau2", "slew_magnitude",
           "paper_law", "point_source", "DIAG_NAMES", "DIAG_UNITS", "DIAG_DOCS")


def paper_law(p: AsmcParams) -> bool:
    """True when the options leave the paper's law (the derivative filter and xi2(0) aside)."""
    return (p.switching == SWITCH_EXPLICIT and not p.obs_ramp and p.accel_source == ACCEL_SENSORS
            and not p.model_terms and not p.x2_source and p.t_pose_filter == 0.0 and p.tau_rate_max == 0.0
            and not p.anti_windup and not p.estimator)


def point_source(p: AsmcParams, model: PointModel, guard: Optional[SpinGuard] = None) -> PointSource:
    """The part that gives the state of P, from ``estimator``, ``deriv_source``,
    ``t_pose_filter``, ``accel_source`` and ``x2_source`` (the estimator replaces the others).
    The measured sources form D2 only for the parts that read it: implicit switching and the ESO.
    ``guard``: the traction keeping's spin guard (grip_mu > 0), whose flags the estimator reads."""
    if p.estimator != ESTIMATOR_OFF:
        if guard is not None:
            return kalman_on_tyres(p, model, guard)
        return Kalman(p, model) if p.est_acc else KalmanPoseVelocity(p, model)
    src: PointSource = DerivativeFilter(p, model) if p.deriv_source == DERIV_FILTER else Sensors(p, model)
    if p.t_pose_filter > 0.0:
        src = PoseFilter(p, model, src)
    if p.switching == SWITCH_IMPLICIT or p.accel_source == ACCEL_ESO:
        src = MeasuredD2(p, model, src)
    if p.accel_source == ACCEL_ESO:
        src = EsoX2(p, model, src) if p.x2_source else Eso(p, model, src)
    return src


class Asmc:
    """The ASMC law with its observer, as a sampled controller."""

    def __init__(self, p: AsmcParams = AsmcParams()):
        self.p = p
        self.model = model = PointModel(p)
        self.m11, self.m12 = model.m11, model.m12
        self.d, self.lam, self.k1, self.k2 = p.d, p.lam, p.k1, p.k2
        self.paper = paper_law(p)
        # the traction keeping (issue 32, controller/asmc_traction.py): none at grip_mu = 0
        traction, grip = traction_parts(p)
        self.source = point_source(p, model, None if traction is None else traction.guard)
        src = self.source
        # the controller's model of its motors: the estimator's, or none (the command is the torque)
        self.motors: Motors = KnownMotors(src.est, p.lag_target) if isinstance(src, Kalman) else Motors()
        self.terms = known_terms(p, model)
        self.d1 = d1_source(p)
        self.switching: Switching = ImplicitSwitching(p) if p.switching == SWITCH_IMPLICIT else ExplicitSwitching(p)
        self.limits = limits(p, grip)
        self.surface = surface(p)
        self.windup: Windup = BackCalculation(model, self.motors) if p.anti_windup else Windup()
        self.reset()

    def reset(self) -> None:
        self.started = False
        self.xi1: Pair = (0.0, 0.0)
        self.xi2: Pair = (0.0, 0.0)
        self.tau2: Pair = (0.0, 0.0)
        self.tau: Pair = (0.0, 0.0)
        # the last sample's D2, x2 and tau1 (what the law used), for diagnosis and tests
        self.d2_hat: Pair = (0.0, 0.0)
        self.x2_used: Pair = (0.0, 0.0)
        self.tau1: Pair = (0.0, 0.0)
        self.diag = dict.fromkeys(DIAG_NAMES, 0.0)
        self.source.reset()

    def get_state(self):
        """All internal state, as plain JSON-able values."""
        st = {"started": self.started, "xi1": list(self.xi1), "xi2": list(self.xi2),
              "tau2": list(self.tau2), "tau": list(self.tau), "diag": dict(self.diag)}
        st.update(self.source.get_state())
        return st

    def set_state(self, st) -> None:
        self.started = bool(st["started"])
        self.xi1, self.xi2, self.tau2 = float_pair(st["xi1"]), float_pair(st["xi2"]), float_pair(st["tau2"])
        self.tau = float_pair(st["tau"])
        self.diag = {k: float(v) for k, v in st["diag"].items()}
        self.source.set_state(st)

    def step(self, t: float, h: float, m: Measurement, ref: Sample) -> Tuple[float, float]:
        """Torques (tau_R, tau_L) in N.m for the sample at t (s); advances the states over h (s)."""
        model, lam, k1, k2 = self.model, self.lam, self.k1, self.k2
        c, s = math.cos(m.theta), math.sin(m.theta)
        # h_w = -A(theta) T (notes item 9) and its inverse
        hm, hinv = model.h(c, s), model.h_inverse(c, s)
        first = not self.started
        # P's position and velocity (world frame) and the body rate, from the source
        pP, vP, omega = self.source.point(m, c, s, hm, hinv, h, first)
        # eqs (6)-(8) at P: x1 = e_w = z_P - p_P (notes item 9), x2 = x1_dot + lambda x1
        zp, zp_dot, zp_ddot = offset_point(ref, self.d)
        x1 = (zp[0] - pP[0], zp[1] - pP[1])
        x1d = (zp_dot[0] - vP[0], zp_dot[1] - vP[1])
        x2 = (x1d[0] + lam * x1[0], x1d[1] + lam * x1[1])
        if first:
            self.started = True
            self.xi1, self.xi2 = self.d1.start(x1)
        x1d, x2 = self.source.velocity(x1, x1d, x2, h, first)
        # x2_dot = F + E tau + D2 (notes items 10, 11): F the known terms, D2 the rest
        F = self.terms.known(c, s, omega, vP, x1d, zp_ddot, x2, hm, hinv)
        x2d, D2 = self.source.acceleration(m, c, s, zp_ddot, x1d, F, hm, self.tau)
        # xi1, xi2 (the estimate of D1) and the sliding variable s, eq (19)
        xi1, xi2, xi2d, sv = self.d1.surface(self.xi1, self.xi2, x1, x1d, x2, x2d)
        # x1 as the surface sees it: whole, or limited far from the path (catch_up_speed > 0)
        x1s, sv = self.surface.limit(x1, sv)
        # tau1, eq (21), with the known terms F in place of P x2
        tau1 = (-F[0] - k2 * (x2[0] + xi2[0]) - k1 * x1s[0] - xi2d[0],
                -F[1] - k2 * (x2[1] + xi2[1]) - k1 * x1s[1] - xi2d[1])
        # tau2, eq (22): over the period, and at its end
        t2, t2_next = self.switching.tau2(h, sv, D2, self.tau2)
        # eq (20): tau = E^-1 (tau1 + tau2), E^-1 = M h^-1 (item 16); then the motors and limits
        w = mv(hinv, (tau1[0] + t2[0], tau1[1] + t2[1]))
        m11, m12 = self.m11, self.m12
        tau_c = self.motors.lead((m11 * w[0] + m12 * w[1], m12 * w[0] + m11 * w[1]), h)
        tau = tau_c
        for part in self.limits:
            tau = part.limit(tau, self.tau, h, m)
        t2_next = self.windup.tau2_next(t2_next, tau_c, tau, tau1, hm, h)
        self.d2_hat, self.x2_used, self.tau1 = D2, x2, tau1
        self._record(m, ref, pP, x1, xi1, xi2, sv)
        self.tau2 = t2_next
        self.xi1, self.xi2 = self.d1.advance(h, xi1, xi2, x1, x1d, x2, x2d)
        self.source.advance(h, F, hm, tau)
        self.tau = tau
        return tau

    def _record(self, m: Measurement, ref: Sample, pP: Pair, x1: Pair, xi1: Pair, xi2: Pair, sv: Pair) -> None:
        lam = self.lam
        dg = self.diag
        dg["e_x"], dg["e_y"] = ref[0] - m.x, ref[1] - m.y   # controller.common.tracking_error
        dg["e_P_x"], dg["e_P_y"] = x1
        dg["s_1"], dg["s_2"] = sv
        dg["xi1_1"], dg["xi1_2"] = xi1
        dg["xi2_1"], dg["xi2_2"] = xi2
        dg["D1_1"], dg["D1_2"] = -lam * x1[0], -lam * x1[1]
        dg["tau2_1"], dg["tau2_2"] = self.tau2
        # the P it used: a recording compares D1 with the truth's (cosim/record/layout.py D1_true)
        dg["x_P"], dg["y_P"] = pP


DIAG_NAMES = ("e_x", "e_y", "e_P_x", "e_P_y", "s_1", "s_2", "xi1_1", "xi1_2", "xi2_1", "xi2_2",
              "D1_1", "D1_2", "tau2_1", "tau2_2", "x_P", "y_P")
DIAG_UNITS = ("m", "m", "m", "m", "m/s2", "m/s2", "m", "m", "m/s", "m/s", "m/s", "m/s",
              "m/s2", "m/s2", "m", "m")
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
    "mismatched disturbance D1 = -lambda x1 (notes item 12) of the controller's x1, first component",
    "mismatched disturbance D1 = -lambda x1 (notes item 12) of the controller's x1, second component",
    "adaptive term tau2, eq (22), first component",
    "adaptive term tau2, eq (22), second component",
    "position x of the control point P the law used (measured or estimated), world frame",
    "position y of the control point P the law used (measured or estimated), world frame",
)
