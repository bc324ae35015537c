"""The state of P from the Kalman estimator (``estimator = 1, 2``), and the motors it models.

The law on the estimates of P (controller/estimator.py, docs/estimator.md): x1, x2 from the
filtered position and velocity of P; x2_dot = F + E tau_a + D2 with
D2 = zp_ddot + lambda x1_dot - K - D - F, where a_P = K + D - h M^-1 tau_a is the filter's
model of P's acceleration (so D2 does not depend on the torque).  The torque the law wants
applied passes the lead term of the known motor lag (``KnownMotors``).
Plain floats: this runs inside the controller FMU.
"""
from __future__ import annotations

from typing import Optional, Tuple

from controller.asmc_model import PointModel
from controller.asmc_params import AsmcParams, Pair, Quad
from controller.asmc_state import PointSource
from controller.asmc_torque import Motors
from controller.common import Measurement
from controller.estimator import PointEstimator


class Kalman(PointSource):
    """P's position, velocity and disturbance from the filter of pose, velocity, gyro and
    accelerometer (``est_acc = 1``), driven by the torque the motors apply."""

    def __init__(self, p: AsmcParams, model: PointModel):
        super().__init__(p, model)
        self.est = PointEstimator(p)
        self.K: Pair = (0.0, 0.0)   # P's acceleration without disturbance and torque (m/s2)

    def reset(self) -> None:
        self.est.reset()

    def get_state(self) -> dict:
        return {"est": self.est.get_state()}

    def set_state(self, st: dict) -> None:
        if "est" in st:
            self.est.set_state(st["est"])

    def reading(self, m: Measurement, c: float, s: float, hm: Quad, hinv: Quad) -> Optional[Pair]:
        """The accelerometer's disturbance reading a_meas - (model of a_P without it), m/s2."""
        d, w, wd = self.d, m.theta_dot, m.theta_ddot
        est = self.est
        am = (m.x_ddot - d * (c * w * w + s * wd), m.y_ddot - d * (s * w * w - c * wd))
        # the accelerometer has seen the torque applied now, not the one about to be commanded
        ua = self.model.accel_free(c, s, w, est.velocity, est.tau_a, hm, hinv)
        return (am[0] - ua[0], am[1] - ua[1])

    def point(self, m: Measurement, c: float, s: float, hm: Quad, hinv: Quad, h: float,
              first: bool) -> Tuple[Pair, Pair, float]:
        d, w = self.d, m.theta_dot
        est = self.est
        pm = (m.x + d * c, m.y + d * s)
        vm = (m.x_dot - d * s * w, m.y_dot + d * c * w)
        if not est.started:
            est.start(pm, vm)
        else:
            est.correct(pm, vm, self.reading(m, c, s, hm, hinv), w)
        vP = est.velocity
        self.K = self.model.accel_free(c, s, w, vP, (0.0, 0.0), hm, hinv)
        return est.position, vP, w

    def acceleration(self, m: Measurement, c: float, s: float, zp_ddot: Pair, x1d: Pair, F: Pair,
                     hm: Quad, tau_prev: Pair) -> Tuple[Pair, Pair]:
        lam, K = self.lam, self.K
        Dw = self.est.disturbance
        D2 = (zp_ddot[0] + lam * x1d[0] - K[0] - Dw[0] - F[0], zp_ddot[1] + lam * x1d[1] - K[1] - Dw[1] - F[1])
        Eta = self.model.e_tau(hm, self.est.tau_a)
        return (F[0] + Eta[0] + D2[0], F[1] + Eta[1] + D2[1]), D2

    def advance(self, h: float, F: Pair, hm: Quad, tau: Pair) -> None:
        est, K = self.est, self.K
        Gt = self.model.e_tau(hm, est.applied_mean(tau, h))
        est.predict(h, (K[0] - Gt[0], K[1] - Gt[1]))
        est.advance_torque(tau, h)


class KalmanPoseVelocity(Kalman):
    """The filter without the accelerometer (``est_acc = 0``): D from pose and velocity only."""

    def reading(self, m: Measurement, c: float, s: float, hm: Quad, hinv: Quad) -> Optional[Pair]:
        return None


class KnownMotors(Motors):
    """The motors as the estimator models them: clamped to tau_max, then the lag motor_lag;
    the lead makes the lagged torque approach the law's with time constant lag_target."""

    def __init__(self, est: PointEstimator, lag_target: float):
        self.est = est
        self.lag_target = lag_target

    def lead(self, tau_des: Pair, h: float) -> Pair:
        return self.est.lead(tau_des, h, self.lag_target)

    def applied(self, tau: Pair, h: float) -> Pair:
        return self.est.applied_mean(tau, h)
