"""The rigid body on tyres: body velocities and wheel speeds as separate states.

State (12): ``(x, y, theta, phi_R, phi_L, phi_dot_R, phi_dot_L, u, v, w, tau_R, tau_L)``: the
pose of the axle centre M (m, m, rad), wheel angles (rad) and speeds (rad/s), the velocity of
M in the body frame, u forward and v to the left (m/s), the yaw rate w (rad/s), and the
torques the motors apply (N.m; they follow the commands through motor_lag, or are held).
Positive directions as plant/wmr.py: the right wheel R sits at y = -b of the body frame
(x forward, y left, z up), phi_dot > 0 rolls forward, theta counter-clockwise.

Newton-Euler about M of the platform and the wheels as one body (mass m = m_G + 2 m_w, centre
of mass x_c = m_G a / m ahead of M, yaw inertia I_M = I_G + m_G a^2 + 2 (I_D + m_w b^2), the
quantities of eq (3)), driven by the two tyre forces (plant/tyre.py) and the floor's slope;
each wheel spins on its own, I_s phi_ddot = tau - tau_d - r F_x, with the disturbance (27) on
the wheels as in the rolling plant.  I_s = I_w, plus m_w r^2 when m11_wheel_term = 0: the
extra term the printed m11 holds (docs/paper-notes.md), so that as the grip grows this plant
tends to the rolling one of the same parameters.  The caster is a frictionless swivel: it
carries load, no horizontal force.

Normal loads: statically determinate on three contacts, from the pitch and roll balance with
the centre of mass at h_G.  With the tyre law's force N times a function of slip, they are
the solution of a 2x2 linear system at each evaluation (no lag, no iteration); see
``loads``.  A caster that would pull on the floor (a wheelie) is set to 0: the body stays
planar then, its pitch is not modelled.

Plain floats and ``math`` only: this code runs inside the plant FMU at every step.
"""
from __future__ import annotations

import math
from typing import Tuple

from plant.disturbances import Disturbances, Pair
from plant.plant_params import PlantParams
from plant.robot import M11_WHEEL_PRINTED
from plant.tyre import brush_force, floor_mu

G_ACC = 9.80665   # m/s2, standard gravity

TState = Tuple[float, float, float, float, float, float, float, float, float, float, float, float]
# per evaluation, for the outputs: (u_dot, v_dot, w_dot, gx_R, gy_R, gx_L, gy_L, mu_R, mu_L, N_R, N_L)
Extra = Tuple[float, float, float, float, float, float, float, float, float, float, float]


class TyreModel(Disturbances):
    """The tyre plant's constants for one parameter set, as plain floats (C doubles when
    compiled), with those of the disturbance (27) (Disturbances)."""

    __slots__ = ("r", "b", "m", "x_c", "I_M", "I_c", "I_s", "inv_lag", "mu_R", "mu_L", "patch_mu",
                 "patch", "has_patch", "c_slip", "v_reg", "g_wx", "g_wy", "W0", "e_x", "k_y", "inv_d",
                 "W_z")

    def __init__(self, p: PlantParams):
        Disturbances.__init__(self, p)
        self.r: float = p.r
        self.b: float = p.b
        m = p.m_G + 2.0 * p.m_w
        self.m: float = m
        self.x_c: float = p.m_G * p.a / m
        self.I_M: float = p.I_G + p.m_G * p.a * p.a + 2.0 * (p.I_D + p.m_w * p.b * p.b)
        self.I_c: float = self.I_M - m * self.x_c * self.x_c
        self.I_s: float = p.I_w + (p.m_w * p.r * p.r if p.m11_wheel_term == M11_WHEEL_PRINTED else 0.0)
        self.inv_lag: float = 1.0 / p.motor_lag if p.motor_lag > 0.0 else 0.0
        self.mu_R: float = p.mu_R
        self.mu_L: float = p.mu_L
        self.patch_mu: float = p.patch_mu
        self.patch: Tuple[float, float, float, float] = (p.patch_x_min, p.patch_x_max, p.patch_y_min,
                                                         p.patch_y_max)
        self.has_patch: bool = p.patch_x_min < p.patch_x_max
        self.c_slip: float = p.tyre_c_slip
        self.v_reg: float = p.tyre_v_reg
        w_in = m * G_ACC * math.sin(p.slope)
        self.g_wx: float = w_in * math.cos(p.slope_dir)     # in-plane weight, world frame (N)
        self.g_wy: float = w_in * math.sin(p.slope_dir)
        self.W_z: float = m * G_ACC * math.cos(p.slope)     # weight normal to the floor (N)
        d = p.caster_x
        self.inv_d: float = 1.0 / d
        self.W0: float = self.W_z * (1.0 - self.x_c / d)    # both wheels' static load (N)
        self.e_x: float = (p.h_G - p.r) / d
        self.k_y: float = p.h_G / p.b


def loads(model: TyreModel, gxR: float, gyR: float, gxL: float, gyL: float, torque: float,
          w: float, spin: float) -> Pair:
    """Normal loads (N_R, N_L) (N) for tyre forces N g (g per newton, body frame).

    Pitch about the wheels' contact line and roll about the x axis through M, with the
    wheels' spin momentum I_s (phi_dot_R + phi_dot_L) about y:
      N_c d = x_c W_z - h_G sum F_x - I_s sum phi_ddot,  I_s phi_ddot = tau - tau_d - r F_x
      (N_L - N_R) b = -h_G sum F_y - w I_s sum phi_dot
    ``torque`` = sum (tau - tau_d) (N.m), ``spin`` = I_s sum phi_dot (N.m.s).
    """
    e, k = model.e_x, model.k_y
    a11 = 1.0 - e * gxR
    a12 = 1.0 - e * gxL
    b1 = model.W0 + torque * model.inv_d
    a21 = k * gyR - 1.0
    a22 = 1.0 + k * gyL
    b2 = -w * spin / model.b
    det = a11 * a22 - a12 * a21
    n_r = (b1 * a22 - a12 * b2) / det
    n_l = (a11 * b2 - a21 * b1) / det
    if n_r + n_l > model.W_z:
        # the caster lifts: the wheels carry the whole weight, the roll balance still holds
        b1 = model.W_z
        det = a22 - a21
        n_r = (b1 * a22 - b2) / det
        n_l = (b2 - a21 * b1) / det
    if n_r < 0.0:
        n_r = 0.0
    if n_l < 0.0:
        n_l = 0.0
    return n_r, n_l


def rhs(s: TState, tdr: float, tdl: float, u_R: float, u_L: float,
        model: TyreModel) -> Tuple[TState, Extra]:
    """ds/dt of the 12 states for commanded torques u (N.m) and the disturbance (27) td (N.m),
    and the quantities the outputs need (Extra)."""
    x, y, th, _, _, wr, wl, u, v, w, tr, tl = s
    r, b = model.r, model.b
    c, sn = math.cos(th), math.sin(th)
    # contact velocities (body frame): R at y = -b, L at y = +b
    vxr = u + b * w
    vxl = u - b * w
    rr, rl = r * wr, r * wl
    mu_r, mu_l = model.mu_R, model.mu_L
    if model.has_patch:
        mu_r = floor_mu(x + b * sn, y - b * c, mu_r, model.patch, model.patch_mu)
        mu_l = floor_mu(x - b * sn, y + b * c, mu_l, model.patch, model.patch_mu)
    gxr, gyr = brush_force(vxr - rr, v, rr, mu_r, model.c_slip, model.v_reg)
    gxl, gyl = brush_force(vxl - rl, v, rl, mu_l, model.c_slip, model.v_reg)
    qr, ql = tr - tdr, tl - tdl
    n_r, n_l = loads(model, gxr, gyr, gxl, gyl, qr + ql, w, model.I_s * (wr + wl))
    fxr, fyr, fxl, fyl = n_r * gxr, n_r * gyr, n_l * gxl, n_l * gyl
    # the in-plane weight in the body frame, acting at the centre of mass
    gbx = model.g_wx * c + model.g_wy * sn
    gby = model.g_wy * c - model.g_wx * sn
    m, x_c = model.m, model.x_c
    fx = fxr + fxl + gbx
    fy = fyr + fyl + gby
    mz = b * (fxr - fxl) + x_c * gby
    # m (u_dot - v w - x_c w^2) = F_x; m (v_dot + u w + x_c w_dot) = F_y;
    # I_M w_dot + m x_c (v_dot + u w) = M_z
    u_dot = fx / m + v * w + x_c * w * w
    a_y = fy - m * u * w
    w_dot = (mz - m * x_c * u * w - x_c * a_y) / model.I_c
    v_dot = a_y / m - x_c * w_dot
    inv_s = 1.0 / model.I_s
    ar = (qr - r * fxr) * inv_s
    al = (ql - r * fxl) * inv_s
    il = model.inv_lag
    ds = (u * c - v * sn, u * sn + v * c, w, wr, wl, ar, al, u_dot, v_dot, w_dot,
          (u_R - tr) * il, (u_L - tl) * il)
    return ds, (u_dot, v_dot, w_dot, gxr, gyr, gxl, gyl, mu_r, mu_l, n_r, n_l)


def _stage(s: TState, h: float, k: TState) -> TState:
    """s + h k over the 12 states."""
    return (s[0] + h * k[0], s[1] + h * k[1], s[2] + h * k[2], s[3] + h * k[3], s[4] + h * k[4],
            s[5] + h * k[5], s[6] + h * k[6], s[7] + h * k[7], s[8] + h * k[8], s[9] + h * k[9],
            s[10] + h * k[10], s[11] + h * k[11])


def rk4_step(t: float, s: TState, dt: float, u_R: float, u_L: float, model: TyreModel) -> TState:
    """One classical RK4 step of length dt (s), commands held; the two midpoints share one
    disturbance (27) value."""
    h2 = 0.5 * dt
    td = model.disturbance(t)
    k1 = rhs(s, td[0], td[1], u_R, u_L, model)[0]
    td = model.disturbance(t + h2)
    k2 = rhs(_stage(s, h2, k1), td[0], td[1], u_R, u_L, model)[0]
    k3 = rhs(_stage(s, h2, k2), td[0], td[1], u_R, u_L, model)[0]
    td = model.disturbance(t + dt)
    k4 = rhs(_stage(s, dt, k3), td[0], td[1], u_R, u_L, model)[0]
    w6 = dt / 6.0
    return (s[0] + w6 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
            s[1] + w6 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
            s[2] + w6 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
            s[3] + w6 * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
            s[4] + w6 * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
            s[5] + w6 * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
            s[6] + w6 * (k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6]),
            s[7] + w6 * (k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7]),
            s[8] + w6 * (k1[8] + 2.0 * k2[8] + 2.0 * k3[8] + k4[8]),
            s[9] + w6 * (k1[9] + 2.0 * k2[9] + 2.0 * k3[9] + k4[9]),
            s[10] + w6 * (k1[10] + 2.0 * k2[10] + 2.0 * k3[10] + k4[10]),
            s[11] + w6 * (k1[11] + 2.0 * k2[11] + 2.0 * k3[11] + k4[11]))
