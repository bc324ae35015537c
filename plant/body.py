"""The rigid body of eqs (1)-(3), stepped: the WMR's state derivatives and one RK4 step.

State ``(x, y, theta, phi_R, phi_L, phi_dot_R, phi_dot_L)``: pose of the axle centre M
(m, m, rad), wheel angles (rad) and wheel speeds (rad/s).  Inputs tau_R, tau_L (N.m).
Plain floats and ``math`` only: this code runs inside the plant FMU at every step.
"""
from __future__ import annotations

import math
from typing import Tuple

from plant.disturbances import Disturbances, Pair, Slips
from plant.plant_params import PlantParams
from plant.robot import coriolis_gain, mass_matrix, slip_gains

# Fixed-length tuples of floats: a compiled plant (fmu_src/compile.py) keeps them as C doubles.
State = Tuple[float, float, float, float, float, float, float]
Triple = Tuple[float, float, float]


class WmrModel(Disturbances):
    """Precomputed constants of eq (3) for one parameter set, with those of the
    disturbance (27) and the slips (28) (Disturbances), kept as plain floats (C doubles when compiled)."""

    __slots__ = ("p", "r", "b", "m11", "m12", "det", "beta", "q1", "q2", "c", "g")

    def __init__(self, p: PlantParams):
        Disturbances.__init__(self, p)
        self.p = p
        self.r: float = p.r
        self.b: float = p.b
        m11, m12 = mass_matrix(p)
        self.m11: float = m11
        self.m12: float = m12
        self.det: float = self.m11 * self.m11 - self.m12 * self.m12
        self.beta: float = coriolis_gain(p)
        q1, q2, c, g = slip_gains(p)
        self.q1: float = q1
        self.q2: float = q2
        self.c: float = c
        self.g: float = g

    def solve_m(self, f_r: float, f_l: float) -> Pair:
        """M^-1 [f_r, f_l] for the symmetric M of eq (3)."""
        inv = 1.0 / self.det
        return ((self.m11 * f_r - self.m12 * f_l) * inv, (self.m11 * f_l - self.m12 * f_r) * inv)


def derivatives(t: float, s: State, tau_R: float, tau_L: float, model: WmrModel,
                p: PlantParams) -> Tuple[State, Triple, Pair, Triple, Pair]:
    """Right-hand side of eqs (1)-(3): ds/dt and the world-frame acceleration of M.

    Returns (ds, (x_ddot, y_ddot, theta_ddot), (v, omega), slip tuple, tau_d tuple).
    """
    sl = model.slips(t)
    td = model.disturbance(t)
    ds, acc, vw = _rhs(s, tau_R, tau_L, model, sl, td)
    return ds, acc, vw, (sl[0], sl[1], sl[2]), td


def _rhs(s: State, tau_R: float, tau_L: float, model: WmrModel, sl: Slips,
         td: Pair) -> Tuple[State, Triple, Pair]:
    """Eqs (1)-(3) given the slips (28) ``sl`` and the disturbance (27) ``td`` at the same time:
    (ds, (x_ddot, y_ddot, theta_ddot), (v, omega)).  RK4's two midpoints share one ``sl``, ``td``."""
    x, y, th, _, _, wr, wl = s
    gr, gl, eta, grd, gld, etad = sl
    tdr, tdl = td
    r, b = model.r, model.b
    v = 0.5 * (r * (wr + wl) + gr + gl)                     # eq (1)
    om = (r * (wr - wl) + gr - gl) / (2.0 * b)              # eq (1)
    c, sn = math.cos(th), math.sin(th)
    # eq (3) with notes items 3-6: M v_dot = tau - B v - Q gamma_ddot - C eta_dot - G eta_ddot - tau_d
    bw = model.beta * om
    ceta = model.c * om * eta
    fr = tau_R - bw * wl - (model.q1 * grd + model.q2 * gld) - ceta - model.g * etad - tdr
    fl = tau_L + bw * wr - (model.q2 * grd + model.q1 * gld) - ceta + model.g * etad - tdl
    # M^-1 [fr, fl] (WmrModel.solve_m, inlined: this runs four times per step)
    inv = 1.0 / model.det
    m11, m12 = model.m11, model.m12
    ar, al = (m11 * fr - m12 * fl) * inv, (m11 * fl - m12 * fr) * inv
    v_dot = 0.5 * (r * (ar + al) + grd + gld)
    om_dot = (r * (ar - al) + grd - gld) / (2.0 * b)
    x_dot = v * c - eta * sn                                # eq (2)
    y_dot = v * sn + eta * c
    x_ddot = v_dot * c - v * sn * om - etad * sn - eta * c * om
    y_ddot = v_dot * sn + v * c * om + etad * c - eta * sn * om
    ds = (x_dot, y_dot, om, wr, wl, ar, al)
    return ds, (x_ddot, y_ddot, om_dot), (v, om)


def _body(s: Tuple[float, ...]) -> State:
    """The 7 body states of a state with the motor lag's appended."""
    return s[0], s[1], s[2], s[3], s[4], s[5], s[6]


def rk4_step(t: float, s: State, dt: float, tau_R: float, tau_L: float, model: WmrModel,
             p: PlantParams) -> State:
    """One classical RK4 step of length dt (s) with the torques held.

    Written out over the 7 states: the same operations in the same order as the loop form
    (s + h k, then s + dt/6 (k1 + 2 k2 + 2 k3 + k4)), so the same floats, bit for bit.
    """
    h2 = 0.5 * dt
    sl, td = model.slips(t), model.disturbance(t)
    a0, a1, a2, a3, a4, a5, a6 = _rhs(s, tau_R, tau_L, model, sl, td)[0]
    x, y, th, pr, pl, wr, wl = s
    sl, td = model.slips(t + h2), model.disturbance(t + h2)
    b0, b1, b2, b3, b4, b5, b6 = _rhs((x + h2 * a0, y + h2 * a1, th + h2 * a2, pr + h2 * a3, pl + h2 * a4,
                                       wr + h2 * a5, wl + h2 * a6), tau_R, tau_L, model, sl, td)[0]
    c0, c1, c2, c3, c4, c5, c6 = _rhs((x + h2 * b0, y + h2 * b1, th + h2 * b2, pr + h2 * b3, pl + h2 * b4,
                                       wr + h2 * b5, wl + h2 * b6), tau_R, tau_L, model, sl, td)[0]
    sl, td = model.slips(t + dt), model.disturbance(t + dt)
    d0, d1, d2, d3, d4, d5, d6 = _rhs((x + dt * c0, y + dt * c1, th + dt * c2, pr + dt * c3, pl + dt * c4,
                                       wr + dt * c5, wl + dt * c6), tau_R, tau_L, model, sl, td)[0]
    w = dt / 6.0
    return (x + w * (a0 + 2.0 * b0 + 2.0 * c0 + d0), y + w * (a1 + 2.0 * b1 + 2.0 * c1 + d1),
            th + w * (a2 + 2.0 * b2 + 2.0 * c2 + d2), pr + w * (a3 + 2.0 * b3 + 2.0 * c3 + d3),
            pl + w * (a4 + 2.0 * b4 + 2.0 * c4 + d4), wr + w * (a5 + 2.0 * b5 + 2.0 * c5 + d5),
            wl + w * (a6 + 2.0 * b6 + 2.0 * c6 + d6))
