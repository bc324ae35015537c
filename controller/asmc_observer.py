"""Where the ASMC's mismatched disturbance D1 comes from: observer (16), or the estimator's x1.

One part each, chosen when the law is made.  A part answers, per sample, xi1, xi2 (the
estimate of D1), xi2_dot and the sliding variable s of eq (19); then it advances its
states over the period.  The law keeps xi1 and xi2 (its state), the parts keep none.
Plain floats: this runs inside the controller FMU.
"""
from __future__ import annotations

import math
from typing import Tuple

from controller.asmc_params import ESTIMATOR_KALMAN_D1, XI2_INIT_LAMBDA, AsmcParams, Pair

Four = Tuple[Pair, Pair, Pair, Pair]


class Xi2Start:
    """xi2(0): -lambda x1(0) (notes item 12; the observer then starts on D1's value)."""

    def __init__(self, lam: float):
        self.lam = lam

    def xi2_0(self, x1: Pair) -> Pair:
        return (-self.lam * x1[0], -self.lam * x1[1])


class Xi2Zero(Xi2Start):
    """xi2(0) = 0 (``xi2_init = 1``: the paper's form, which diverges, notes item 12)."""

    def xi2_0(self, x1: Pair) -> Pair:
        return (0.0, 0.0)


class D1Source:
    """xi1, xi2 ~ D1, xi2_dot and s of eq (19) (base: what every D1 part answers)."""

    def __init__(self, p: AsmcParams):
        self.p = p
        self.lam, self.k1, self.k2 = p.lam, p.k1, p.k2
        self.xi2_start = Xi2Zero(p.lam) if p.xi2_init != XI2_INIT_LAMBDA else Xi2Start(p.lam)

    def start(self, x1: Pair) -> Tuple[Pair, Pair]:
        """(xi1, xi2) on the first sample: xi1(0) = x1(0)."""
        return x1, self.xi2_start.xi2_0(x1)

    def surface(self, xi1: Pair, xi2: Pair, x1: Pair, x1d: Pair, x2: Pair, x2d: Pair) -> Four:
        """(xi1, xi2, xi2_dot, s) at the sample from the law's xi1, xi2."""
        raise NotImplementedError

    def advance(self, h: float, xi1: Pair, xi2: Pair, x1: Pair, x1d: Pair, x2: Pair,
                x2d: Pair) -> Tuple[Pair, Pair]:
        """(xi1, xi2) at the end of the period."""
        raise NotImplementedError


class Observer16(D1Source):
    """Observer (16) with x1, x2 held over the period (the paper), by RK4."""

    def __init__(self, p: AsmcParams):
        super().__init__(p)
        self.a1, self.a2, self.b_obs = p.a1, p.a2, p.b_obs

    def surface(self, xi1: Pair, xi2: Pair, x1: Pair, x1d: Pair, x2: Pair, x2d: Pair) -> Four:
        """xi2_dot = -a2 tanh(b (xi1 - x1)) of (16) at the sample (m/s2) and
        s = x2_dot + k2 (x2 + xi2) + k1 x1 + xi2_dot of eq (19) (m/s2)."""
        k1, k2, a2, b = self.k1, self.k2, self.a2, self.b_obs
        xi2d = (-a2 * math.tanh(b * (xi1[0] - x1[0])), -a2 * math.tanh(b * (xi1[1] - x1[1])))
        sv = (x2d[0] + k2 * (x2[0] + xi2[0]) + k1 * x1[0] + xi2d[0],
              x2d[1] + k2 * (x2[1] + xi2[1]) + k1 * x1[1] + xi2d[1])
        return xi1, xi2, xi2d, sv

    def advance(self, h: float, xi1: Pair, xi2: Pair, x1: Pair, x1d: Pair, x2: Pair,
                x2d: Pair) -> Tuple[Pair, Pair]:
        a1, a2, bo = self.a1, self.a2, self.b_obs
        r0 = observer_rk4(xi1[0], xi2[0], x1[0], x2[0], h, a1, a2, bo)
        r1 = observer_rk4(xi1[1], xi2[1], x1[1], x2[1], h, a1, a2, bo)
        return (r0[0], r1[0]), (r0[1], r1[1])


class Observer16Ramp(Observer16):
    """Observer (16) with x1, x2 moving at their slopes over the period (``obs_ramp = 1``)."""

    def advance(self, h: float, xi1: Pair, xi2: Pair, x1: Pair, x1d: Pair, x2: Pair,
                x2d: Pair) -> Tuple[Pair, Pair]:
        a1, a2, bo = self.a1, self.a2, self.b_obs
        new1, new2 = [], []
        for i in (0, 1):
            z1, z2, xs, vs, xsd, vsd = xi1[i], xi2[i], x1[i], x2[i], x1d[i], x2d[i]

            def f(u1: float, u2: float, tau: float) -> Tuple[float, float]:
                xa = xs + xsd * tau
                return u2 - a1 * (u1 - xa) + vs + vsd * tau, -a2 * math.tanh(bo * (u1 - xa))
            k1a, k1b = f(z1, z2, 0.0)
            k2a, k2b = f(z1 + 0.5 * h * k1a, z2 + 0.5 * h * k1b, 0.5 * h)
            k3a, k3b = f(z1 + 0.5 * h * k2a, z2 + 0.5 * h * k2b, 0.5 * h)
            k4a, k4b = f(z1 + h * k3a, z2 + h * k3b, h)
            new1.append(z1 + h / 6.0 * (k1a + 2.0 * k2a + 2.0 * k3a + k4a))
            new2.append(z2 + h / 6.0 * (k1b + 2.0 * k2b + 2.0 * k3b + k4b))
        return (new1[0], new1[1]), (new2[0], new2[1])


class EstimatorD1(D1Source):
    """D1 = x1_dot - x2 = -lambda x1 (notes item 12), known once x1 and x1_dot are estimated
    (``estimator = 2``): the observer's converged values, without its a2 tanh(b e1)
    feedthrough of x1's noise (a gain of a2 b, 900 1/s2 in the lab set, against k1 = 10)."""

    def surface(self, xi1: Pair, xi2: Pair, x1: Pair, x1d: Pair, x2: Pair, x2d: Pair) -> Four:
        lam, k1, k2 = self.lam, self.k1, self.k2
        xi2 = (-lam * x1[0], -lam * x1[1])
        xi2d = (-lam * x1d[0], -lam * x1d[1])
        sv = (x2d[0] + k2 * (x2[0] + xi2[0]) + k1 * x1[0] + xi2d[0],
              x2d[1] + k2 * (x2[1] + xi2[1]) + k1 * x1[1] + xi2d[1])
        return x1, xi2, xi2d, sv

    def advance(self, h: float, xi1: Pair, xi2: Pair, x1: Pair, x1d: Pair, x2: Pair,
                x2d: Pair) -> Tuple[Pair, Pair]:
        return xi1, xi2


def observer_rk4(z1: float, z2: float, xs: float, vs: float, h: float, a1: float, a2: float,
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


def d1_source(p: AsmcParams) -> D1Source:
    """The part of ``estimator`` (2: the estimator's) and ``obs_ramp``."""
    if p.estimator == ESTIMATOR_KALMAN_D1:
        return EstimatorD1(p)
    return Observer16Ramp(p) if p.obs_ramp else Observer16(p)
