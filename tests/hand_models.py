"""The paper's equations written out again for the tests, apart from plant/ and controller/.

Nothing here imports the models: these are the formulas the models must agree with, with
the paper robot's constants worked out by hand (section 4: m_G 10 kg, m_w 2 kg, I_w 0.1,
I_D 0.05, I_G 4 kg.m2, b 0.3 m, r 0.15 m, a 0.2 m; tests/test_physics.py checks them
against plant/robot.py once).  Used by tests/test_law_terms.py, tests/test_fmu_outputs.py
and tests/test_orderings.py.
"""
from __future__ import annotations

import math

import numpy as np

R, B_HALF = 0.15, 0.3                                 # m
M = np.array([[0.5275, -0.225], [-0.225, 0.5275]])    # kg.m2, printed wheel term
BETA = 0.075                                          # kg.m2, B of eq (3)
Q = np.array([[2.25, -1.5], [-1.5, 2.25]])            # kg.m, Q of eq (3)
C_PRINTED = 0.75                                      # kg.m, C of eq (3) as printed
G_LAT = 0.5                                           # kg.m, G of eq (3)


# --- the plant, eqs (1)-(3), (27), (28) --------------------------------------------------

def disturbance(t, bias=(2.0, 1.0), amp=(1.0, 1.0), freq=0.1):
    """Eq (27): (tau_d_R, tau_d_L) = (2 + sin(0.1 t), 1 + cos(0.1 t)), N.m."""
    return np.array([bias[0] + amp[0] * math.sin(freq * t), bias[1] + amp[1] * math.cos(freq * t)])


def slips(t, t_on=2.0, amp=(0.3, 0.3), w=2.0, eta=0.2):
    """Eq (28) with the Dirac dropped: (gamma_dot_R, gamma_dot_L, eta_dot) and their rates."""
    if t < t_on:
        return np.zeros(3), np.zeros(3)
    s, c = math.sin(w * t), math.cos(w * t)
    return np.array([amp[0] * s, amp[1] * c, eta]), np.array([amp[0] * w * c, -amp[1] * w * s, 0.0])


def body_rates(wR, wL, gR=0.0, gL=0.0):
    """Eq (1): forward speed v (m/s) and yaw rate omega (rad/s) with the longitudinal slips."""
    return (R * (wR + wL) + gR + gL) / 2, (R * (wR - wL) + gR - gL) / (2 * B_HALF)


def wheel_accelerations(wR, wL, tau, rates, accels, tau_d):
    """Eq (3) solved for phi_ddot: M^-1 (tau - B v - Q gamma_ddot - C eta_dot - G eta_ddot - tau_d)."""
    gR, gL, eta = rates
    _, om = body_rates(wR, wL, gR, gL)
    f = (np.asarray(tau, float) - BETA * om * np.array([wL, -wR]) - Q @ accels[:2]
         - C_PRINTED * om * eta * np.ones(2) - G_LAT * accels[2] * np.array([1.0, -1.0]) - tau_d)
    return np.linalg.solve(M, f)


# --- references ------------------------------------------------------------------------

def circle(t):
    """Eq (29) and its heading: z, z_dot, z_ddot, theta_ref = w t + pi/2 with rate w."""
    w, rad = math.pi / 10, 5.0
    c, s = math.cos(w * t), math.sin(w * t)
    return (np.array([rad * c, rad * s]), rad * w * np.array([-s, c]),
            -rad * w * w * np.array([c, s]), w)


def offset_reference(t, d):
    """z_P = z + d t_hat on the circle and its two derivatives (t_hat' = w n, n = (-c, -s))."""
    z, zd, zdd, w = circle(t)
    c, s = math.cos(w * t), math.sin(w * t)
    that = np.array([-s, c])
    return z + d * that, zd + d * w * np.array([-c, -s]), zdd - d * w * w * that


# --- the ASMC, eqs (8), (16), (19)-(22), notes items 9-16 ---------------------------------

def jacobian(theta, d):
    """J with p_P_dot = J [phi_dot_R, phi_dot_L] for P = M + d [cos theta, sin theta]; h_w = -J."""
    c, s = math.cos(theta), math.sin(theta)
    k = R / (2 * B_HALF)
    return np.array([[c * R / 2 - d * s * k, c * R / 2 + d * s * k],
                     [s * R / 2 + d * c * k, s * R / 2 - d * c * k]])


def point_P(m, d, vel=None, acc=None):
    """p_P and (unless given) its velocity and acceleration from the pose-rate sensors."""
    c, s = math.cos(m.theta), math.sin(m.theta)
    w, wd = m.theta_dot, m.theta_ddot
    p = np.array([m.x + d * c, m.y + d * s])
    if vel is None:
        vel = np.array([m.x_dot - d * s * w, m.y_dot + d * c * w])
        acc = np.array([m.x_ddot - d * (c * w * w + s * wd), m.y_ddot - d * (s * w * w - c * wd)])
    return p, np.asarray(vel), np.asarray(acc)


def asmc(g, m, t, xi1, xi2, tau2, h, omega=None, vel=None, acc=None):
    """Everything the ASMC computes at one sample on the circle, by hand.

    ``g``: the gains by AsmcParams name; ``m``: a measurement with the fields of
    controller.common.MEAS_NAMES; (xi1, xi2, tau2): the states at the sample.
    """
    d, lam = g["d"], g["lam"]
    zp, zpd, zpdd = offset_reference(t, d)
    p, pv, pa = point_P(m, d, vel, acc)
    x1, x1d, x1dd = zp - p, zpd - pv, zpdd - pa
    x2 = x1d + lam * x1
    x2d = x1dd + lam * x1d
    xi1, xi2, tau2 = np.asarray(xi1, float), np.asarray(xi2, float), np.asarray(tau2, float)
    xi2d = -g["a2"] * np.tanh(g["b_obs"] * (xi1 - x1))
    s = x2d + g["k2"] * (x2 + xi2) + g["k1"] * x1 + xi2d
    hw = -jacobian(m.theta, d)
    om = m.theta_dot if omega is None else omega
    Bm = BETA * om * np.array([[0.0, 1.0], [-1.0, 0.0]])
    P = -hw @ np.linalg.solve(M, Bm @ np.linalg.inv(hw))
    tau1 = -P @ x2 - g["k2"] * (x2 + xi2) - g["k1"] * x1 - xi2d
    K, alpha = g["eps"] + g["k3"] + g["mu"], g["alpha"]
    frac = (1 - math.exp(-alpha * h)) / (alpha * h)
    tau2_mean = frac * tau2 - K / alpha * (1 - frac) * np.sign(s)
    tau = M @ np.linalg.solve(hw, tau1 + tau2_mean)
    tau2_next = math.exp(-alpha * h) * tau2 - (1 - math.exp(-alpha * h)) * K / alpha * np.sign(s)
    return dict(x1=x1, x2=x2, x2d=x2d, xi2d=xi2d, s=s, tau1=tau1, tau2_mean=tau2_mean, tau=tau,
                tau2_next=tau2_next, hw=hw)


def observer_step(g, xi1, xi2, x1, x2, h):
    """(16) over h with x1, x2 held, by classical RK4: xi1' = xi2 - a1 e1 + x2, xi2' = -a2 tanh(b e1)."""
    def f(z):
        e1 = z[:2] - x1
        return np.concatenate((z[2:] - g["a1"] * e1 + x2, -g["a2"] * np.tanh(g["b_obs"] * e1)))
    z = np.concatenate((xi1, xi2)).astype(float)
    k1 = f(z)
    k2 = f(z + h / 2 * k1)
    k3 = f(z + h / 2 * k2)
    k4 = f(z + h * k3)
    z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return z[:2], z[2:]


# --- the law beyond the paper: the rigid-body acceleration of P, the slew limit, the observer's ramp

def dj_dtheta(theta, d):
    """d J / d theta of jacobian, differentiated by hand."""
    c, s = math.cos(theta), math.sin(theta)
    k = R / (2 * B_HALF)
    return np.array([[-s * R / 2 - d * c * k, -s * R / 2 + d * c * k],
                     [c * R / 2 - d * s * k, c * R / 2 + d * s * k]])


def a_P(theta, omega, vP, tau, d):
    """Rigid-body acceleration of P under the wheel torques tau, no slip, no disturbance."""
    J = jacobian(theta, d)
    phi = np.linalg.solve(J, vP)
    B_phi = BETA * omega * np.array([phi[1], -phi[0]])
    return J @ np.linalg.solve(M, np.asarray(tau, float) - B_phi) + omega * dj_dtheta(theta, d) @ phi


def slew(u, prev, step):
    """u with the growth of |u| over one period limited to step; a fall is free; through zero
    the growth counts from zero (docs/paper-notes.md, "Beyond the paper")."""
    if u * prev < 0:
        return min(max(u, -step), step)
    if abs(u) <= abs(prev):
        return u
    return min(u, prev + step) if u > prev else max(u, prev - step)


def observer_ramp(g, xi1, xi2, x1, x2, x1d, x2d, h):
    """(16) over h by classical RK4 with x1, x2 moving at slopes x1d, x2d (0 = held)."""
    def f(z, tau):
        e1 = z[:2] - (x1 + x1d * tau)
        return np.concatenate((z[2:] - g["a1"] * e1 + x2 + x2d * tau, -g["a2"] * np.tanh(g["b_obs"] * e1)))
    z = np.concatenate((xi1, xi2)).astype(float)
    k1 = f(z, 0.0)
    k2 = f(z + h / 2 * k1, h / 2)
    k3 = f(z + h / 2 * k2, h / 2)
    k4 = f(z + h * k3, h)
    z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return z[:2], z[2:]


# --- the DOSM (notes item 19) ----------------------------------------------------------

def dosm_commands(x, y, th, ref, g):
    """Kanayama's commands and the wheel-speed commands from the pose and a reference sample
    (x, y, x_dot, y_dot, x_ddot, y_ddot, ...): returns (v_d, (e_x, e_y, e_th))."""
    xd, yd, xdd, ydd = ref[2], ref[3], ref[4], ref[5]
    v_r = math.hypot(xd, yd)
    th_r = math.atan2(yd, xd)
    w_r = (xd * ydd - yd * xdd) / (v_r * v_r)
    dx, dy = ref[0] - x, ref[1] - y
    c, s = math.cos(th), math.sin(th)
    e_x, e_y = c * dx + s * dy, -s * dx + c * dy
    e_th = math.atan2(math.sin(th_r - th), math.cos(th_r - th))
    v_c = v_r * math.cos(e_th) + g["k_x"] * e_x
    w_c = w_r + v_r * (g["k_y"] * e_y + g["k_th"] * math.sin(e_th))
    return np.array([(v_c + B_HALF * w_c) / R, (v_c - B_HALF * w_c) / R]), (e_x, e_y, e_th)


def dosm_torque(g, x, y, th, wR, wL, t, ref_fn, dt=1e-5):
    """tau = M (v_d_dot + K_v s_v) + B v + K_s sgn(s_v), v_d_dot by a central difference of the
    commands along the robot's odometry motion (a unicycle arc).  Returns (tau, v_d, errors)."""
    vd, errs = dosm_commands(x, y, th, ref_fn(t), g)
    v, w = body_rates(wR, wL)

    def moved(tau_):
        th1 = th + w * tau_
        if abs(w) > 1e-9:
            x1 = x + v / w * (math.sin(th1) - math.sin(th))
            y1 = y - v / w * (math.cos(th1) - math.cos(th))
        else:
            x1, y1 = x + v * math.cos(th) * tau_, y + v * math.sin(th) * tau_
        return dosm_commands(x1, y1, th1, ref_fn(t + tau_), g)[0]
    vd_dot = (moved(dt) - moved(-dt)) / (2 * dt)
    s_v = vd - np.array([wR, wL])
    tau = M @ (vd_dot + g["K_v"] * s_v) + BETA * w * np.array([wL, -wR]) + g["K_s"] * np.sign(s_v)
    return tau, vd, errs
