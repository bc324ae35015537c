"""Traction keeping: what a controller may ask of tyres that can lose grip (issue 32 item 3).

Not in the paper: its robot rolls whatever the torque.  A tyre gives at most mu N of
force; a motor that asks more spins its wheel, and a spinning wheel gives mu N of sliding
friction whatever the torque.  The parts, each chosen at construction (``traction_control`` for
the baselines, controller/asmc_traction.py for the ASMC) so that a controller without them
runs its old code path:

- ``GripLimit``: never demand more traction than the tyres have.  The forces the torques
  ask of the tyres under rolling, from the nominal model of eq (3):
  phi_ddot = M^-1 (tau - B phi_dot), and each wheel's own axis I_w phi_ddot = tau - r F,
  so F = (tau - I_w phi_ddot) / r (the wheel's reflected inertia: part of the torque
  spins the wheel up and never reaches the floor).  The torque pair is scaled, direction
  kept, until each |F| is within the friction circle left by the turn's lateral force.
  It acts on the law's torque before the motors' clamp: the clamp of one wheel changes the
  pair's direction (a turn without its braking), the scaling does not.  Since the law's
  torque is linear in the acceleration of P it asks for (tau = M h^-1 (tau1 + tau2)), the
  scaling is that demand's, limited to what the grip gives in its direction; with the
  anti-windup (tau2 tracks what the limited torque achieves) it is the lab set's limit of
  what the sliding surface asks for.  An isotropic limit of that acceleration at a_max
  (``accel_limits``) was tried: a sideways acceleration of P costs b/d times more wheel
  torque than a forward one, so it did not keep the torque within the grip.
- ``SurfaceLimit``: when the error is large, do not ask to close it faster than the grip
  can stop: the error x1 of P in the sliding surface (19), s = x2_dot + k2 (x2 + xi2) +
  k1 x1 + xi2_dot, is limited to ``catch_up_speed`` k2 / k1, so that the approach speed the
  surface asks, k1 |x1| / k2 on s = 0 with D1 known, is at most ``catch_up_speed``.
- ``SpinGuard``: detect a spinning (or locked) wheel by comparing its rim speed r phi_dot
  with the ground speed of its contact point, v +- b omega, and recover: the torque is cut
  toward the torque of the sliding friction, less what brings the rim back to the ground
  speed within ``spin_time``.
- ``transmitted``: what the floor passes on of a spinning wheel's torque, for an estimator
  whose model turns the applied torque into motion of P (controller/estimator.py).

Friction-circle tyre model: Pacejka, "Tire and Vehicle Dynamics", 3rd ed., 2012, ch. 1
(the combined-slip force bounded by mu F_z).  Traction control by wheel-speed comparison
and torque reduction: Bosch, "Automotive Handbook", 9th ed., 2014 ("traction control
system"); Kiencke and Nielsen, "Automotive Control Systems", 2nd ed., 2005, ch. 7.
Plain floats: this runs inside the controller FMU.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Tuple

from plant.params import Params, interpreted, param
from plant.robot import coriolis_gain, mass_matrix

GRAVITY = 9.81
Pair = Tuple[float, float]
Flags = Tuple[bool, bool]


@interpreted
@dataclass(frozen=True)
class TractionParams(Params):
    """What the user knows of the floor and the tyres; ``grip_mu = 0`` switches every part off."""

    grip_mu: float = param(0.0, "1", "friction coefficient of the tyres on the floor as the controller "
                           "knows it; 0 = traction keeping off (the tyres never slip)", lo=0.0, hi=5.0)
    wheel_load: float = param(0.0, "kg", "load on each driven wheel as a scale under it reads it (its normal "
                              "force / g) as the controller knows it; 0 = half the nominal mass m_G + 2 m_w "
                              "(no caster share)", lo=0.0)
    grip_use: float = param(0.8, "1", "share of mu N the controller may ask of a tyre (the rest is "
                            "margin for what it does not know: slope, load transfer, a wetter floor)",
                            lo=0.0, hi=1.0, lo_open=True)
    spin_slip: float = param(0.1, "1", "slip ratio |r phi_dot - v_c| / |v_c| over which a wheel counts as "
                             "spinning (or locked)", lo=0.0, lo_open=True)
    spin_speed: float = param(0.2, "m/s", "slip speed |r phi_dot - v_c| under which a wheel never counts as "
                              "spinning (encoder quantisation, sensor noise, rest)", lo=0.0)
    spin_time: float = param(0.01, "s", "time constant in which a spinning wheel's rim speed is brought "
                             "back to its contact point's ground speed (at least the controller "
                             "period)", lo=0.0, lo_open=True)


@interpreted
@dataclass(frozen=True)
class SurfaceParams(TractionParams):
    """TractionParams with the sliding surface's limit (the ASMC's)."""

    catch_up_speed: float = param(0.0, "m/s", "fastest approach to the reference the sliding surface asks "
                                  "for when the error is large; 0 = no limit", lo=0.0)


def wheel_load(p: Any) -> float:
    """Normal force on each driven wheel (N): ``wheel_load`` g, or half the nominal weight."""
    n = float(getattr(p, "wheel_load", 0.0))
    return (n if n > 0.0 else 0.5 * (p.m_G + 2.0 * p.m_w)) * GRAVITY


def grip_torque(p: Any) -> float:
    """The torque per wheel (N.m) at which both wheels, pushing alike from rest, reach mu N.

    With omega = 0, (m11 + m12) phi_ddot = tau and F = (tau - I_w phi_ddot) / r, so
    tau = r mu N / (1 - I_w / (m11 + m12)): the wheel's own inertia takes its share first.
    """
    m11, m12 = mass_matrix(p)
    return p.r * p.grip_mu * wheel_load(p) / (1.0 - p.I_w / (m11 + m12))


def accel_limits(p: Any, tau_max: float) -> Tuple[float, float]:
    """(a_motors, a_grip) in m/s2: the forward acceleration of M the motors (tau_max per
    wheel; 0 = unlimited, inf) and the tyres (grip_use mu N each) give, both wheels alike.

    v_dot = r phi_ddot = r tau / (m11 + m12) (eq (3) at omega = 0); a_max is the lesser:
    a torque the tyres cannot pass spins the wheels, a grip the motors cannot use is idle.
    """
    m11, m12 = mass_matrix(p)
    a_motors = p.r * tau_max / (m11 + m12) if tau_max > 0.0 else math.inf
    a_grip = p.r * p.grip_use * grip_torque(p) / (m11 + m12) if p.grip_mu > 0.0 else math.inf
    return a_motors, a_grip


def ground_speeds(p: Any, v: float, omega: float) -> Pair:
    """Ground speed of the right and left contact points (m/s): v + b omega, v - b omega
    (R is the wheel at -b along the robot's y axis, so a left turn, omega > 0, speeds it up)."""
    return v + p.b * omega, v - p.b * omega


def spinning(p: Any, phi_dot: Pair, vc: Pair) -> Flags:
    """Whether each wheel (R, L) spins or is locked: its slip speed r phi_dot - v_c beyond
    both spin_speed and spin_slip |v_c|."""
    sR = p.r * phi_dot[0] - vc[0]
    sL = p.r * phi_dot[1] - vc[1]
    return (abs(sR) > max(p.spin_speed, p.spin_slip * abs(vc[0])),
            abs(sL) > max(p.spin_speed, p.spin_slip * abs(vc[1])))


class GripLimit:
    """The torque pair scaled so that no tyre is asked more than grip_use mu N (rolling model)."""

    def __init__(self, p: Any) -> None:
        m11, m12 = mass_matrix(p)
        det = m11 * m11 - m12 * m12
        self.i11: float = m11 / det         # M^-1 = [[i11, i12], [i12, i11]]
        self.i12: float = -m12 / det
        self.beta: float = coriolis_gain(p)
        self.I_w: float = p.I_w
        self.r: float = p.r
        self.f_max: float = p.grip_use * p.grip_mu * wheel_load(p)
        self.half_mass: float = 0.5 * (p.m_G + 2.0 * p.m_w)

    def forces(self, tau: Pair, phi_dot: Pair, omega: float) -> Pair:
        """Longitudinal force (N) each tyre must give for the torques to roll the wheels:
        F = (tau - I_w M^-1 (tau - B phi_dot)) / r, eq (3) with each wheel's own axis."""
        bw = self.beta * omega
        fR, fL = tau[0] - bw * phi_dot[1], tau[1] + bw * phi_dot[0]
        aR = self.i11 * fR + self.i12 * fL
        aL = self.i12 * fR + self.i11 * fL
        return (tau[0] - self.I_w * aR) / self.r, (tau[1] - self.I_w * aL) / self.r

    def limit(self, tau: Pair, phi_dot: Pair, v: float, omega: float) -> Pair:
        """tau (N.m) scaled by the largest k in [0, 1] with every |F_i(k tau)| within the
        friction circle, the turn's centripetal force m v omega shared by the two tyres."""
        lat = self.half_mass * v * omega
        room = self.f_max * self.f_max - lat * lat
        fx = math.sqrt(room) if room > 0.0 else 0.0
        # F(k tau) = k A tau + c: A tau the torque's share, c that of the Coriolis term
        c = self.forces((0.0, 0.0), phi_dot, omega)
        f = self.forces(tau, phi_dot, omega)
        k = min(_scale(f[0] - c[0], c[0], fx), _scale(f[1] - c[1], c[1], fx))
        if k >= 1.0:
            return tau
        return k * tau[0], k * tau[1]


def _scale(a: float, c: float, bound: float) -> float:
    """Largest k in [0, 1] with |k a + c| <= bound; when c alone is beyond it, the k in [0, 1]
    that brings k a + c nearest the bound (0 when the torque's share only adds to c)."""
    if abs(a + c) <= bound:
        return 1.0
    if abs(c) <= bound:
        return ((bound if a > 0.0 else -bound) - c) / a
    if a * c >= 0.0:
        return 0.0
    return min(((bound if c > 0.0 else -bound) - c) / a, 1.0)


class SurfaceLimit:
    """The error x1 of P (m, world frame) the sliding surface sees, limited to e_max."""

    def __init__(self, p: Any) -> None:
        self.e_max: float = p.catch_up_speed * p.k2 / p.k1

    def limit(self, x1: Pair) -> Pair:
        n = math.hypot(x1[0], x1[1])
        if n <= self.e_max:
            return x1
        k = self.e_max / n
        return k * x1[0], k * x1[1]


class SpinGuard:
    """Spin detection on the wheel speeds against the ground speeds, and recovery."""

    def __init__(self, p: Any) -> None:
        self.p = p
        self.r: float = p.r
        self.b: float = p.b
        self.tau_slide: float = p.r * p.grip_mu * wheel_load(p)   # the sliding tyre's torque, r mu N
        self.brake: float = p.I_w / (p.r * p.spin_time)           # N.m per m/s of slip speed
        self.spin: Flags = (False, False)

    def recover(self, tau: Pair, phi_dot: Pair, v: float, omega: float) -> Pair:
        """tau (N.m) with each spinning wheel's torque cut to at most r mu N sgn(s) - I_w s / (r T),
        s = r phi_dot - v_c its slip speed (m/s), T = spin_time: the wheel's own axis,
        I_w phi_ddot = tau - r mu N sgn(s), then brings s to 0 with time constant T."""
        vc = ground_speeds(self.p, v, omega)
        self.spin = spin = spinning(self.p, phi_dot, vc)
        if not (spin[0] or spin[1]):
            return tau
        out = [tau[0], tau[1]]
        for i in (0, 1):
            if spin[i]:
                s = self.r * phi_dot[i] - vc[i]
                cap = (self.tau_slide if s > 0.0 else -self.tau_slide) - self.brake * s
                out[i] = min(tau[i], cap) if s > 0.0 else max(tau[i], cap)
        return out[0], out[1]

    def transmitted(self, tau: Pair) -> Pair:
        """What the floor passes on of the torque (N.m) at the last ``recover``'s flags: a
        spinning wheel's clamped to +-r mu N (sliding friction), a gripping wheel's whole."""
        spin, lim = self.spin, self.tau_slide
        return (min(max(tau[0], -lim), lim) if spin[0] else tau[0],
                min(max(tau[1], -lim), lim) if spin[1] else tau[1])


class TractionControl:
    """Grip limit and spin guard on a wheel-torque pair, with the velocity sensors' ground speed:
    the traction control a user adds to a baseline's wheel loops."""

    def __init__(self, p: Any) -> None:
        self.grip = GripLimit(p)
        self.guard = SpinGuard(p)

    def shape(self, tau: Pair, m: Any) -> Pair:
        """tau (N.m) for the measurement m (controller.common.Measurement)."""
        v = math.cos(m.theta) * m.x_dot + math.sin(m.theta) * m.y_dot
        w = m.theta_dot
        phi_dot = (m.phi_dot_R, m.phi_dot_L)
        return self.guard.recover(self.grip.limit(tau, phi_dot, v, w), phi_dot, v, w)


class NoTraction:
    """The part when grip_mu = 0: the torque as it is."""

    def shape(self, tau: Pair, m: Any) -> Pair:
        return tau


def traction_control(p: Any) -> Any:
    """The torque-shaping part of a baseline: TractionControl when grip_mu > 0, else NoTraction."""
    return TractionControl(p) if p.grip_mu > 0.0 else NoTraction()
