"""Where the ASMC's state of P comes from: the sensors, a derivative filter, a pose filter, an ESO.

One part per source (the Kalman estimator's is controller/asmc_kalman.py), chosen when the
law is made.  Each answers, per sample:

- ``point``: P's position (m) and velocity (m/s) in the world frame, and the body rate omega
  (rad/s) of the known terms;
- ``velocity``: the x1_dot, x2 of eq (8) the law acts on (the measured ones, or an ESO's);
- ``acceleration``: x2_dot of eq (19) and the lumped D2 of x2_dot = F + E tau + D2
  (notes item 11), given the known terms F and the torque held over the last period;
- ``advance``: its own states over the period, once the torque is known.

Not in the paper but the sensors (docs/paper-notes.md, "Beyond the paper").
Plain floats: this runs inside the controller FMU.
"""
from __future__ import annotations

import math
from typing import Tuple

from controller.asmc_model import PointModel
from controller.asmc_params import AsmcParams, Pair, Quad
from controller.common import Measurement

Six = Tuple[float, float, float, float, float, float]


class PointSource:
    """The state of P from the measurements (base: what every source answers)."""

    def __init__(self, p: AsmcParams, model: PointModel):
        self.model = model
        self.d = p.d
        self.lam = p.lam

    def reset(self) -> None:
        pass

    def get_state(self) -> dict:
        return {}

    def set_state(self, st: dict) -> None:
        pass

    def point(self, m: Measurement, c: float, s: float, hm: Quad, hinv: Quad, h: float,
              first: bool) -> Tuple[Pair, Pair, float]:
        """(p_P, v_P, omega) at the sample; ``first`` on the first sample after a reset."""
        raise NotImplementedError

    def velocity(self, x1: Pair, x1d: Pair, x2: Pair, h: float, first: bool) -> Tuple[Pair, Pair]:
        """(x1_dot, x2) the law acts on: the measured ones."""
        return x1d, x2

    def acceleration(self, m: Measurement, c: float, s: float, zp_ddot: Pair, x1d: Pair, F: Pair,
                     hm: Quad, tau_prev: Pair) -> Tuple[Pair, Pair]:
        """(x2_dot, D2) in m/s2; tau_prev is the torque held over the last period (N.m)."""
        raise NotImplementedError

    def advance(self, h: float, F: Pair, hm: Quad, tau: Pair) -> None:
        """The source's states over the period with the torque tau held."""


# D2 not formed: the paper's law (explicit switching) never reads it
NO_D2: Pair = (math.nan, math.nan)


def measured_x2_dot(aP: Pair, zp_ddot: Pair, x1d: Pair, lam: float) -> Pair:
    """x2_dot = z_P_ddot - a_P + lambda x1_dot (notes item 10) from P's measured acceleration."""
    return (zp_ddot[0] - aP[0] + lam * x1d[0], zp_ddot[1] - aP[1] + lam * x1d[1])


class Sensors(PointSource):
    """P's position (m), velocity (m/s) and acceleration (m/s2) from the pose, velocity and
    acceleration sensors (the paper): rigid-body kinematics of the offset point (notes item 9)."""

    def point(self, m: Measurement, c: float, s: float, hm: Quad, hinv: Quad, h: float,
              first: bool) -> Tuple[Pair, Pair, float]:
        d, w = self.d, m.theta_dot
        return (m.x + d * c, m.y + d * s), (m.x_dot - d * s * w, m.y_dot + d * c * w), w

    def acceleration(self, m: Measurement, c: float, s: float, zp_ddot: Pair, x1d: Pair, F: Pair,
                     hm: Quad, tau_prev: Pair) -> Tuple[Pair, Pair]:
        d, w, wd = self.d, m.theta_dot, m.theta_ddot
        lam = self.lam
        aP = (m.x_ddot - d * (c * w * w + s * wd), m.y_ddot - d * (s * w * w - c * wd))
        return (zp_ddot[0] - aP[0] + lam * x1d[0], zp_ddot[1] - aP[1] + lam * x1d[1]), NO_D2


class DerivativeFilter(PointSource):
    """P's velocity and acceleration from a critically damped second-order filter of its
    measured position (``deriv_source = 1``); omega from the wheel speeds."""

    def __init__(self, p: AsmcParams, model: PointModel):
        super().__init__(p, model)
        self.wf = 1.0 / p.t_filter
        self.r = p.r
        self.b2 = 2.0 * p.b
        self.filt: Six = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # px, py, vx, vy, ax, ay

    def reset(self) -> None:
        self.filt = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def get_state(self) -> dict:
        return {"filt": list(self.filt)}

    def set_state(self, st: dict) -> None:
        f0, f1, f2, f3, f4, f5 = (float(v) for v in st.get("filt", (0.0,) * 6))
        self.filt = (f0, f1, f2, f3, f4, f5)

    def advance_filter(self, px: float, py: float, h: float, first: bool) -> None:
        """The filter over h with the measured position held: exact (closed form)."""
        if first:
            self.filt = (px, py, 0.0, 0.0, 0.0, 0.0)
            return
        wf = self.wf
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

    def point(self, m: Measurement, c: float, s: float, hm: Quad, hinv: Quad, h: float,
              first: bool) -> Tuple[Pair, Pair, float]:
        d = self.d
        px, py = m.x + d * c, m.y + d * s
        # filter first so that the derivative reflects the newest sample
        self.advance_filter(px, py, h, first)
        return (px, py), (self.filt[2], self.filt[3]), self.r * (m.phi_dot_R - m.phi_dot_L) / self.b2

    def acceleration(self, m: Measurement, c: float, s: float, zp_ddot: Pair, x1d: Pair, F: Pair,
                     hm: Quad, tau_prev: Pair) -> Tuple[Pair, Pair]:
        return measured_x2_dot((self.filt[4], self.filt[5]), zp_ddot, x1d, self.lam), NO_D2


class Wrapped(PointSource):
    """A source that refines another's answers (pose filter, ESO); the rest is the inner one's."""

    def __init__(self, p: AsmcParams, model: PointModel, inner: PointSource):
        super().__init__(p, model)
        self.inner = inner

    def reset(self) -> None:
        self.inner.reset()

    def get_state(self) -> dict:
        return self.inner.get_state()

    def set_state(self, st: dict) -> None:
        self.inner.set_state(st)

    def point(self, m: Measurement, c: float, s: float, hm: Quad, hinv: Quad, h: float,
              first: bool) -> Tuple[Pair, Pair, float]:
        return self.inner.point(m, c, s, hm, hinv, h, first)

    def acceleration(self, m: Measurement, c: float, s: float, zp_ddot: Pair, x1d: Pair, F: Pair,
                     hm: Quad, tau_prev: Pair) -> Tuple[Pair, Pair]:
        return self.inner.acceleration(m, c, s, zp_ddot, x1d, F, hm, tau_prev)

    def advance(self, h: float, F: Pair, hm: Quad, tau: Pair) -> None:
        self.inner.advance(h, F, hm, tau)


class MeasuredD2(Wrapped):
    """D2 as the measured x2_dot shows it, x2_dot - F - E tau_prev (E tau_prev of the torque
    held over the last period): formed for the parts that read it (implicit switching, the ESO's
    ``d2_meas``)."""

    def acceleration(self, m: Measurement, c: float, s: float, zp_ddot: Pair, x1d: Pair, F: Pair,
                     hm: Quad, tau_prev: Pair) -> Tuple[Pair, Pair]:
        x2d, _ = self.inner.acceleration(m, c, s, zp_ddot, x1d, F, hm, tau_prev)
        Etau = self.model.e_tau(hm, tau_prev)
        return x2d, (x2d[0] - F[0] - Etau[0], x2d[1] - F[1] - Etau[1])


class PoseFilter(Wrapped):
    """P's position predicted with the measured velocity and corrected toward the measurement
    (``t_pose_filter > 0``)."""

    def __init__(self, p: AsmcParams, model: PointModel, inner: PointSource):
        super().__init__(p, model, inner)
        self.t_pose_filter = p.t_pose_filter
        self.pose_f: Quad = (0.0, 0.0, 0.0, 0.0)  # position (2), velocity used to predict (2)

    def reset(self) -> None:
        self.inner.reset()
        self.pose_f = (0.0, 0.0, 0.0, 0.0)

    def get_state(self) -> dict:
        st = self.inner.get_state()
        st["pose_f"] = list(self.pose_f)
        return st

    def set_state(self, st: dict) -> None:
        self.inner.set_state(st)
        self.pose_f = quad(st.get("pose_f", (0.0,) * 4))   # a state saved before the pose filter: zero

    def filter_pose(self, pP: Pair, vP: Pair, h: float, first: bool) -> Pair:
        """Position of P (m): predicted with the mean velocity, corrected toward the measurement."""
        if first:
            self.pose_f = (pP[0], pP[1], vP[0], vP[1])
            return pP
        kf = -math.expm1(-h / self.t_pose_filter)
        fx, fy, vx, vy = self.pose_f
        # the prediction uses the mean of the velocities at both ends of the period
        px = fx + 0.5 * h * (vx + vP[0])
        py = fy + 0.5 * h * (vy + vP[1])
        px += kf * (pP[0] - px)
        py += kf * (pP[1] - py)
        self.pose_f = (px, py, vP[0], vP[1])
        return px, py

    def point(self, m: Measurement, c: float, s: float, hm: Quad, hinv: Quad, h: float,
              first: bool) -> Tuple[Pair, Pair, float]:
        pP, vP, omega = self.inner.point(m, c, s, hm, hinv, h, first)
        return self.filter_pose(pP, vP, h, first), vP, omega


class Eso(Wrapped):
    """x2_dot without the accelerometer (``accel_source = 1``): an extended state observer of
    x2 and D2 driven by the applied torque, x2_dot = F + E tau + D2, both poles at
    z = exp(-eso_bw h).  The inner source's accelerations give ``d2_meas``, for diagnosis only."""

    def __init__(self, p: AsmcParams, model: PointModel, inner: PointSource):
        super().__init__(p, model, inner)
        self.eso_bw = p.eso_bw
        self.x2_meas: Pair = (0.0, 0.0)
        self.d2_meas: Pair = (0.0, 0.0)
        self.eso: Quad = (0.0, 0.0, 0.0, 0.0)   # predicted x2 (2), D2 estimate (2)

    def reset(self) -> None:
        self.inner.reset()
        self.eso = (0.0, 0.0, 0.0, 0.0)

    def get_state(self) -> dict:
        st = self.inner.get_state()
        st["eso"] = list(self.eso)
        return st

    def set_state(self, st: dict) -> None:
        self.inner.set_state(st)
        self.eso = quad(st.get("eso", (0.0,) * 4))   # a state saved before the ESO: zero

    def gains(self, h: float) -> Pair:
        """(L1, L2) of the discrete ESO with both poles at z = exp(-eso_bw h)."""
        z = math.exp(-self.eso_bw * h)
        return 1.0 - z * z, (1.0 - z) * (1.0 - z) / h

    def correct(self, x2: Pair, h: float) -> None:
        """Correct the ESO with the measured x2 (m/s)."""
        l1, l2 = self.gains(h)
        xp, yp, dx, dy = self.eso
        ex, ey = x2[0] - xp, x2[1] - yp
        self.eso = (xp + l1 * ex, yp + l1 * ey, dx + l2 * ex, dy + l2 * ey)

    def predict(self, h: float, known: Pair) -> None:
        """x2 at the next sample from x2_dot = F + E tau_applied + D2, all held over h."""
        xh, yh, dx, dy = self.eso
        self.eso = (xh + h * (known[0] + dx), yh + h * (known[1] + dy), dx, dy)

    def velocity(self, x1: Pair, x1d: Pair, x2: Pair, h: float, first: bool) -> Tuple[Pair, Pair]:
        if first:
            self.eso = (x2[0], x2[1], 0.0, 0.0)
        self.x2_meas = x2
        self.correct(x2, h)
        return x1d, x2

    def acceleration(self, m: Measurement, c: float, s: float, zp_ddot: Pair, x1d: Pair, F: Pair,
                     hm: Quad, tau_prev: Pair) -> Tuple[Pair, Pair]:
        _, self.d2_meas = self.inner.acceleration(m, c, s, zp_ddot, x1d, F, hm, tau_prev)
        D2 = (self.eso[2], self.eso[3])
        Etau = self.model.e_tau(hm, tau_prev)
        return (F[0] + Etau[0] + D2[0], F[1] + Etau[1] + D2[1]), D2

    def advance(self, h: float, F: Pair, hm: Quad, tau: Pair) -> None:
        Eap = self.model.e_tau(hm, tau)
        self.predict(h, (F[0] + Eap[0], F[1] + Eap[1]))
        self.inner.advance(h, F, hm, tau)


class EsoX2(Eso):
    """The ESO, and the law acts on its x2, filtered by the model (``x2_source = 1``)."""

    def velocity(self, x1: Pair, x1d: Pair, x2: Pair, h: float, first: bool) -> Tuple[Pair, Pair]:
        super().velocity(x1, x1d, x2, h, first)
        x2 = (self.eso[0], self.eso[1])
        lam = self.lam
        return (x2[0] - lam * x1[0], x2[1] - lam * x1[1]), x2


def quad(v) -> Quad:
    """Four floats of a saved state (fixed length: a compiled law keeps them as C doubles)."""
    a, b, c, d = v
    return float(a), float(b), float(c), float(d)
