"""The ASMC's switching (tau2 of eq (22)) and what shapes its torque: motors, limits, anti-windup.

Parts, chosen when the law is made (controller/asmc.py ``Asmc.__init__``):

- switching: tau2 over the period and at its end, explicit (the paper: sgn(s) held) or
  implicit (backward Euler, Acary and Brogliato 2010);
- the motors as the controller knows them: the lead that makes a known lag reach the torque
  the law wants, and the mean torque they apply (ideal: the command itself);
- torque limits, applied in order to the command, each given the sample's measurement: the
  slew limit, the traction keeping of issue 32 (controller/asmc_traction.py: it reads the
  wheel speeds and the body's velocity from the measurement, and goes before the saturation
  because it scales the pair: the clamp of one wheel turns the pair, a scaling does not), and
  the saturation at tau_max.  Whatever the chain, the anti-windup sees it all as what the
  motors can give;
- anti-windup: none, or back-calculation of tau2 from what the limited torque achieves.

Plain floats: this runs inside the controller FMU.
"""
from __future__ import annotations

import math
from typing import Tuple

from controller.asmc_model import PointModel
from controller.asmc_params import AsmcParams, Pair, Quad
from controller.common import Measurement, saturate, sgn


class Switching:
    """tau2 of eq (22), tau2_dot = -alpha tau2 - (eps + k3 + mu) sgn(s), over one period."""

    def __init__(self, p: AsmcParams):
        self.alpha = p.alpha
        self.K = p.eps + p.k3 + p.mu
        self.h = -1.0            # the period the coefficients below are for
        self.frac = self.kk = self.ea = self.g = 0.0

    def period(self, h: float) -> None:
        """The coefficients of the exact solution over h (s); called when h changes."""
        alpha = self.alpha
        ah = alpha * h
        self.frac = -math.expm1(-ah) / ah
        self.kk = self.K / alpha * (1.0 - self.frac)
        self.ea = math.exp(-alpha * h)
        self.g = -math.expm1(-alpha * h) / alpha * self.K
        self.h = h

    def tau2(self, h: float, sv: Pair, D2: Pair, tau2: Pair) -> Tuple[Pair, Pair]:
        """(tau2 for the torque of this period, tau2 at its end), m/s2, from tau2 at its start."""
        raise NotImplementedError


class ExplicitSwitching(Switching):
    """The paper: (22) solved exactly over the period with sgn(s) held.

    The torque held over the period is the period's mean of the continuous law.  Using tau2
    at the start of the period instead adds a period of delay to the relay loop and raised
    the ripple from 4.2 to 7.3 N.m at h = 1 ms.
    """

    def tau2(self, h: float, sv: Pair, D2: Pair, tau2: Pair) -> Tuple[Pair, Pair]:
        if h != self.h:
            self.period(h)
        frac, kk, ea, g = self.frac, self.kk, self.ea, self.g
        s0, s1 = sgn(sv[0]), sgn(sv[1])
        t2 = (frac * tau2[0] - kk * s0, frac * tau2[1] - kk * s1)
        return t2, (ea * tau2[0] - g * s0, ea * tau2[1] - g * s1)


class ImplicitSwitching(Switching):
    """(22) by backward Euler on s over the period = tau2 + D2 (tau1 cancels the rest):
    ``switching = 1``; tau2 is then the same over the period and at its end."""

    def tau2(self, h: float, sv: Pair, D2: Pair, tau2: Pair) -> Tuple[Pair, Pair]:
        if h != self.h:
            self.period(h)
        ea, g = self.ea, self.g
        t2 = (implicit_tau2(tau2[0], D2[0], ea, g), implicit_tau2(tau2[1], D2[1], ea, g))
        return t2, t2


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


class Motors:
    """The motors as the controller knows them: ideal, the command is the torque (N.m)."""

    def lead(self, tau_des: Pair, h: float) -> Pair:
        """The command that makes the applied torque what the law wants."""
        return tau_des

    def applied(self, tau: Pair, h: float) -> Pair:
        """The mean torque applied over the period for the command tau held."""
        return tau


class TorqueLimit:
    """One limit on the command (N.m), given the command of the last period and the sample's
    measurement (wheel speeds, body rate: what a traction limit reads)."""

    def limit(self, tau: Pair, prev: Pair, h: float, m: Measurement) -> Pair:
        raise NotImplementedError


class SlewLimit(TorqueLimit):
    """The growth of each |tau| limited to tau_rate_max h per period (``tau_rate_max > 0``)."""

    def __init__(self, rate: float):
        self.rate = rate

    def limit(self, tau: Pair, prev: Pair, h: float, m: Measurement) -> Pair:
        step = self.rate * h
        return slew_magnitude(tau[0], prev[0], step), slew_magnitude(tau[1], prev[1], step)


class Saturation(TorqueLimit):
    """Each wheel torque clamped to +-tau_max, the motors' limit (``tau_max > 0``)."""

    def __init__(self, tau_max: float):
        self.tau_max = tau_max

    def limit(self, tau: Pair, prev: Pair, h: float, m: Measurement) -> Pair:
        return saturate(tau, self.tau_max)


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


class Windup:
    """tau2 for the next period when the limits acted: left as (22) gives it (no anti-windup)."""

    def tau2_next(self, t2_next: Pair, tau_c: Pair, tau: Pair, tau1: Pair, hm: Quad, h: float) -> Pair:
        return t2_next


class BackCalculation(Windup):
    """``anti_windup = 1``: when a limit acted, tau2 becomes what the limited torque achieves
    through the motors beyond tau1, E tau_applied - tau1 (eq (20) solved for tau2)."""

    def __init__(self, model: PointModel, motors: Motors):
        self.model = model
        self.motors = motors

    def tau2_next(self, t2_next: Pair, tau_c: Pair, tau: Pair, tau1: Pair, hm: Quad, h: float) -> Pair:
        if tau == tau_c:
            return t2_next
        Eap = self.model.e_tau(hm, self.motors.applied(tau, h))
        return (Eap[0] - tau1[0], Eap[1] - tau1[1])


def limits(p: AsmcParams, traction: Tuple[TorqueLimit, ...] = ()) -> Tuple[TorqueLimit, ...]:
    """The limits of ``tau_rate_max``, the traction keeping's (``traction``: controller/asmc_traction.py,
    off at grip_mu = 0) and ``tau_max``, in the order they act (a new limit: one more line here,
    off when its parameter is at its default)."""
    parts: Tuple[TorqueLimit, ...] = ()
    if p.tau_rate_max > 0.0:
        parts += (SlewLimit(p.tau_rate_max),)
    parts += traction
    if p.tau_max > 0.0:
        parts += (Saturation(p.tau_max),)
    return parts
