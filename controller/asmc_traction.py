"""The ASMC's traction keeping (issue 32 item 3): controller/traction.py's parts in the law.

Chosen when the law is made (controller/asmc.py), all off at ``grip_mu = 0``:

- ``GripTorque``: a torque limit (controller/asmc_torque.py) that goes **before** the motors'
  clamp: the grip limit (the torque pair scaled, direction kept, until no tyre is asked more
  than grip_use mu N) and the spin guard (a wheel whose rim outruns its contact point's ground
  speed has its torque cut toward the sliding friction's).  With ``anti_windup = 1`` tau2 then
  tracks what the limited torque achieves, so the law's demand is the grip's.
- ``SurfaceLimit``: x1 in the sliding surface limited to catch_up_speed k2 / k1
  (``catch_up_speed > 0``): far from the path the surface asks to close the error at most that
  fast, a speed the grip can stop.
- ``KalmanOnTyres``: the estimator (``estimator = 1, 2``) takes what the floor passes on of the
  torque of a spinning wheel, r mu N, as what moves P, not the whole torque (which spins the
  wheel), in its model of P's acceleration and in its accelerometer reading.

Plain floats: this runs inside the controller FMU.
"""
from __future__ import annotations

from typing import Optional, Tuple

from controller.asmc_kalman import Kalman
from controller.asmc_model import PointModel
from controller.asmc_params import AsmcParams, Pair, Quad
from controller.asmc_torque import TorqueLimit
from controller.common import Measurement
from controller.traction import SpinGuard, SurfaceLimit, TractionControl


class GripTorque(TorqueLimit):
    """The grip limit and the spin guard on the command (N.m), from the measurement."""

    def __init__(self, traction: TractionControl) -> None:
        self.traction = traction

    def limit(self, tau: Pair, prev: Pair, h: float, m: Measurement) -> Pair:
        return self.traction.shape(tau, m)


class Surface:
    """x1 as the sliding surface (19) sees it: whole (the paper's)."""

    def limit(self, x1: Pair, sv: Pair) -> Tuple[Pair, Pair]:
        """(x1 for k1 x1 of eqs (19) and (21), m; the sliding variable s with it, m/s2)."""
        return x1, sv


class LimitedSurface(Surface):
    """x1 limited to catch_up_speed k2 / k1 in the surface (``catch_up_speed > 0``)."""

    def __init__(self, p: AsmcParams) -> None:
        self.part = SurfaceLimit(p)
        self.k1 = p.k1

    def limit(self, x1: Pair, sv: Pair) -> Tuple[Pair, Pair]:
        x1s = self.part.limit(x1)
        k1 = self.k1
        return x1s, (sv[0] - k1 * (x1[0] - x1s[0]), sv[1] - k1 * (x1[1] - x1s[1]))


def surface(p: AsmcParams) -> Surface:
    return LimitedSurface(p) if p.grip_mu > 0.0 and p.catch_up_speed > 0.0 else Surface()


class KalmanOnTyres(Kalman):
    """The Kalman source with a spinning wheel's torque passed on only up to r mu N."""

    def __init__(self, p: AsmcParams, model: PointModel, guard: SpinGuard) -> None:
        super().__init__(p, model)
        self.guard = guard

    def reading(self, m: Measurement, c: float, s: float, hm: Quad, hinv: Quad) -> Optional[Pair]:
        d, w, wd = self.d, m.theta_dot, m.theta_ddot
        est = self.est
        am = (m.x_ddot - d * (c * w * w + s * wd), m.y_ddot - d * (s * w * w - c * wd))
        ua = self.model.accel_free(c, s, w, est.velocity, self.guard.transmitted(est.tau_a), hm, hinv)
        return (am[0] - ua[0], am[1] - ua[1])

    def advance(self, h: float, F: Pair, hm: Quad, tau: Pair) -> None:
        est, K = self.est, self.K
        Gt = self.model.e_tau(hm, self.guard.transmitted(est.applied_mean(tau, h)))
        est.predict(h, (K[0] - Gt[0], K[1] - Gt[1]))
        est.advance_torque(tau, h)


class KalmanPoseVelocityOnTyres(KalmanOnTyres):
    """KalmanOnTyres without the accelerometer (``est_acc = 0``)."""

    def reading(self, m: Measurement, c: float, s: float, hm: Quad, hinv: Quad) -> Optional[Pair]:
        return None


def traction_parts(p: AsmcParams) -> Tuple[Optional[TractionControl], Tuple[TorqueLimit, ...]]:
    """(the traction control, the torque limits it adds before the motors' clamp)."""
    if p.grip_mu <= 0.0:
        return None, ()
    tc = TractionControl(p)
    return tc, (GripTorque(tc),)


def kalman_on_tyres(p: AsmcParams, model: PointModel, guard: SpinGuard) -> Kalman:
    return KalmanOnTyres(p, model, guard) if p.est_acc else KalmanPoseVelocityOnTyres(p, model, guard)


__all__ = ("GripTorque", "KalmanOnTyres", "KalmanPoseVelocityOnTyres", "LimitedSurface", "Surface", "kalman_on_tyres",
           "surface", "traction_parts")
