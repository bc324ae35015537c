"""The plant against the physics of eqs (1)-(3), (27), (28), not against its own output.

Every expected value here is written from the equations with the paper's numbers worked
out by hand (section 4: m_G 10 kg, m_w 2 kg, I_w 0.1, I_D 0.05, I_G 4 kg.m2, b 0.3 m,
r 0.15 m, a 0.2 m), so a wrong sign, a wrong wheel or a dropped term in plant/wmr.py
fails a test instead of moving a closed-loop error by a few millimetres:

* each term of eq (3), M phi_ddot = tau - B v - Q gamma_ddot - C eta_dot - G eta_ddot - tau_d
  (notes item 6), isolated and checked on the wheel where it acts;
* the kinetic energy T = 1/2 v^T M v, v = (phi_dot_R, phi_dot_L): B is skew-symmetric, so
  with slip and disturbance off dT/dt = tau . v exactly, and the Coriolis coupling only
  moves power from one wheel to the other; with them on, each wheel's share of the
  power of tau_d and of the slips is what eq (3) says;
* the kinematics of eqs (1) and (2) with slip, and the reported outputs of (27), (28).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from plant import robot
from plant.wmr import OUTPUT_NAMES, ONSET_SMOOTH, Plant, PlantParams, WmrModel, derivatives

IDX = {n: i for i, n in enumerate(OUTPUT_NAMES)}

# Paper section 4, worked out by hand (tests/test_plant.py checks the same literals
# against plant/robot.py; here they stand for the physics the plant must obey).
R, B_HALF = 0.15, 0.3
M11, M12 = 0.5275, -0.225        # kg.m2, m11 with the printed wheel term 2 m_w r^2
M = np.array([[M11, M12], [M12, M11]])
BETA = 0.075                     # m_G a r^2 / (2 b), kg.m2
Q1, Q2 = 2.25, -1.5              # Q of eq (3) with r / (4 b^2), kg.m
C_PRINTED = 0.75                 # m_G r / 2, kg.m
C_DERIVED = -1.05                # -(m_G + 2 m_w) r / 2, kg.m
G_LAT = 0.5                      # m_G a r / (2 b), kg.m

QUIET = dict(dist_on=0, slip_on=0)


def accel(p: PlantParams, t: float, state, tau=(0.0, 0.0)):
    """Wheel accelerations (phi_ddot_R, phi_ddot_L) of the plant's right-hand side, rad/s2."""
    ds = derivatives(t, tuple(state), tau[0], tau[1], WmrModel(p), p)[0]
    return np.array(ds[5:7])


def wheel_force(p: PlantParams, t: float, state, tau=(0.0, 0.0)):
    """M phi_ddot (N.m per wheel): the generalised force eq (3) must account for."""
    return M @ accel(p, t, state, tau)


def omega_of(wR, wL, gR=0.0, gL=0.0):
    """Yaw rate of eq (1) with the longitudinal slips, rad/s."""
    return (R * (wR - wL) + gR - gL) / (2 * B_HALF)


def state_with(wR, wL, theta=0.4):
    return (1.0, -2.0, theta, 0.3, -0.2, wR, wL)


def test_hand_constants_are_the_models():
    """The literals above are the paper robot's: guard against testing another robot."""
    m = WmrModel(PlantParams())
    assert (m.m11, m.m12, m.beta, m.q1, m.q2, m.c, m.g) == pytest.approx(
        (M11, M12, BETA, Q1, Q2, C_PRINTED, G_LAT), rel=1e-12)  # float rounding only
    assert WmrModel(PlantParams(c_term=robot.C_DERIVED)).c == pytest.approx(C_DERIVED, rel=1e-12)


# --- each term of eq (3), where it acts ------------------------------------------------------

@pytest.mark.parametrize("tau", [(1.0, 0.0), (0.0, 1.0), (0.7, -1.9)])
def test_torque_term_acts_on_its_own_wheel(tau):
    """At rest, no slip, no disturbance: M phi_ddot = tau, wheel by wheel."""
    f = wheel_force(PlantParams(**QUIET), 1.0, state_with(0.0, 0.0), tau)
    assert f == pytest.approx(tau, abs=1e-12)  # the solve by M^-1 and back: rounding only
    a = accel(PlantParams(**QUIET), 1.0, state_with(0.0, 0.0), tau)
    if tau == (1.0, 0.0):
        # M^-1 [1, 0] = [m11, -m12] / det: the right wheel gets 2.3x what the left gets
        det = M11 ** 2 - M12 ** 2
        assert a == pytest.approx((M11 / det, -M12 / det), rel=1e-12)  # = (2.3175, 0.9885) rad/s2


@pytest.mark.parametrize("wR, wL", [(6.0, 2.0), (-3.0, 5.0), (4.0, 4.0), (0.0, 7.0)])
def test_coriolis_term_couples_each_wheel_to_the_other(wR, wL):
    """B v = beta omega [phi_dot_L, -phi_dot_R] (notes item 3): the right wheel is pushed by
    -beta omega phi_dot_L, the left one by +beta omega phi_dot_R."""
    om = omega_of(wR, wL)
    f = wheel_force(PlantParams(**QUIET), 1.0, state_with(wR, wL))
    want = (-BETA * om * wL, BETA * om * wR)
    assert f == pytest.approx(want, abs=1e-12)  # rounding only
    # (6, 2): omega = 1 rad/s, f = (-0.15, +0.45) N.m: a sign error on either wheel shows
    if (wR, wL) == (6.0, 2.0):
        assert want == pytest.approx((-0.15, 0.45), abs=1e-15)


@pytest.mark.parametrize("t", [0.0, 5 * math.pi, 12.3, 37.0])
def test_input_disturbance_acts_on_the_wheel_it_is_named_for(t):
    """Eq (27): tau_d = [2 + sin(0.1 t), 1 + cos(0.1 t)] subtracts from each wheel's torque."""
    p = PlantParams(slip_on=0)
    f = wheel_force(p, t, state_with(0.0, 0.0), tau=(0.5, -0.25))
    want = (0.5 - (2 + math.sin(0.1 * t)), -0.25 - (1 + math.cos(0.1 * t)))
    assert f == pytest.approx(want, abs=1e-12)  # rounding only
    if t == 5 * math.pi:
        assert want == pytest.approx((0.5 - 3.0, -0.25 - 1.0), abs=1e-12)  # sin = 1, cos = 0


def test_input_disturbance_parameters_each_reach_their_wheel():
    """Bias and amplitude of each wheel changed alone move only that wheel's force."""
    t = 5 * math.pi  # sin(0.1 t) = 1, cos(0.1 t) = 0
    base = PlantParams(slip_on=0)
    f0 = wheel_force(base, t, state_with(0.0, 0.0))
    cases = {"dist_bias_R": (-0.5, 0.0), "dist_amp_R": (-0.5, 0.0),
             "dist_bias_L": (0.0, -0.5), "dist_amp_L": (0.0, 0.0)}  # cos = 0 hides amp_L here
    for name, delta in cases.items():
        f = wheel_force(base.replace(**{name: getattr(base, name) + 0.5}), t, state_with(0.0, 0.0))
        assert f - f0 == pytest.approx(delta, abs=1e-12), name  # rounding only
    # amp_L shows where the cosine is 1
    f_a = wheel_force(base.replace(dist_amp_L=1.5), 0.0, state_with(0.0, 0.0))
    assert f_a - wheel_force(base, 0.0, state_with(0.0, 0.0)) == pytest.approx((0.0, -0.5), abs=1e-12)


def _slip_only(**kw):
    """Slips on from t = 0, disturbance off, every slip amplitude zero unless given."""
    base = dict(dist_on=0, slip_on=1, slip_t_on=0.0, slip_amp_R=0.0, slip_amp_L=0.0,
                eta_dot_slip=0.0)
    return PlantParams(**{**base, **kw})


@pytest.mark.parametrize("t", [0.3, 1.1, 2.7])
def test_right_longitudinal_slip_acts_through_the_first_column_of_Q(t):
    """gamma_dot_R = 0.3 sin(2 t), gamma_ddot_R = 0.6 cos(2 t) (eq (28)):
    M phi_ddot = -Q [gamma_ddot_R, 0] = -gamma_ddot_R [Q1, Q2]; wheels at rest, eta = 0."""
    p = _slip_only(slip_amp_R=0.3)
    grd = 0.6 * math.cos(2 * t)
    f = wheel_force(p, t, state_with(0.0, 0.0))
    assert f == pytest.approx((-Q1 * grd, -Q2 * grd), abs=1e-12)  # rounding only


@pytest.mark.parametrize("t", [0.3, 1.1, 2.7])
def test_left_longitudinal_slip_acts_through_the_second_column_of_Q(t):
    """gamma_dot_L = 0.3 cos(2 t), gamma_ddot_L = -0.6 sin(2 t): -gamma_ddot_L [Q2, Q1]."""
    p = _slip_only(slip_amp_L=0.3)
    gld = -0.6 * math.sin(2 * t)
    f = wheel_force(p, t, state_with(0.0, 0.0))
    assert f == pytest.approx((-Q2 * gld, -Q1 * gld), abs=1e-12)  # rounding only


@pytest.mark.parametrize("c_term, c", [(robot.C_PRINTED, C_PRINTED), (robot.C_DERIVED, C_DERIVED)])
def test_lateral_slip_rate_acts_through_C_on_both_wheels_alike(c_term, c):
    """C eta_dot = c omega eta_dot [1, 1]: turning wheels, eta_dot = 0.2 m/s held (eta_ddot = 0)."""
    wR, wL = 6.0, 2.0
    p = _slip_only(eta_dot_slip=0.2, c_term=c_term)
    om = omega_of(wR, wL)
    f = wheel_force(p, 1.0, state_with(wR, wL))
    coriolis = np.array([-BETA * om * wL, BETA * om * wR])
    assert f - coriolis == pytest.approx((-c * om * 0.2, -c * om * 0.2), abs=1e-12)  # rounding
    # and nothing when the robot does not turn, whatever the wheels' common speed
    f_straight = wheel_force(p, 1.0, state_with(4.0, 4.0))
    assert f_straight == pytest.approx((0.0, 0.0), abs=1e-12)


def test_lateral_slip_acceleration_acts_through_G_with_opposite_signs():
    """G eta_ddot = g eta_ddot [1, -1]: during the smooth onset ramp (notes item 7) at
    u = 1/2, eta_ddot = 6 u (1 - u) / T * 0.2 = 6 m/s2; wheels at rest (omega = 0)."""
    p = PlantParams(dist_on=0, slip_on=1, slip_t_on=2.0, slip_amp_R=0.0, slip_amp_L=0.0,
                    eta_dot_slip=0.2, slip_onset=ONSET_SMOOTH, slip_ramp_time=0.05)
    f = wheel_force(p, 2.025, state_with(0.0, 0.0))
    assert f == pytest.approx((-G_LAT * 6.0, G_LAT * 6.0), rel=1e-9)  # u from t: rounding only


def test_world_accelerations_during_the_smooth_onset():
    """Eq (2) differentiated: x_ddot = v_dot cos - v omega sin - eta_ddot sin - eta_dot omega cos,
    y_ddot = v_dot sin + v omega cos + eta_ddot cos - eta_dot omega sin, with eta_ddot = 6 m/s2
    mid-ramp (the only time eta_ddot is not zero), wheels turning, heading 0.7 rad."""
    p = PlantParams(dist_on=0, slip_on=1, slip_t_on=2.0, slip_amp_R=0.0, slip_amp_L=0.0,
                    eta_dot_slip=0.2, slip_onset=ONSET_SMOOTH, slip_ramp_time=0.05)
    wR, wL, th, t = 6.0, 2.0, 0.7, 2.025
    tau = (0.4, -0.3)
    pl = Plant(p)
    pl.set_state({"t": t, "state": [0.0, 0.0, th, 0.0, 0.0, wR, wL], "tau": list(tau),
                  "impulse_done": True})
    y = pl.outputs()
    a = accel(p, t, state_with(wR, wL, th), tau)
    eta, etad = 0.1, 6.0   # half of 0.2 and 6 u (1 - u) / T * 0.2 at u = 1/2
    v, om = R * (wR + wL) / 2, omega_of(wR, wL)
    v_dot = R * (a[0] + a[1]) / 2
    c, s = math.cos(th), math.sin(th)
    assert y[IDX["eta_dot"]] == pytest.approx(eta, rel=1e-9)
    assert y[IDX["x_ddot"]] == pytest.approx(v_dot * c - v * om * s - etad * s - eta * om * c, rel=1e-9)
    assert y[IDX["y_ddot"]] == pytest.approx(v_dot * s + v * om * c + etad * c - eta * om * s, rel=1e-9)
    assert y[IDX["theta_ddot"]] == pytest.approx(R * (a[0] - a[1]) / (2 * B_HALF), rel=1e-9)
    assert abs(etad * s) > 1.0 and abs(etad * c) > 1.0  # the eta_ddot terms are not small here


def test_every_term_of_eq3_together_at_general_states():
    """All on (paper disturbances, slips after onset, torque, turning): M phi_ddot equals the
    sum of the terms of eq (3) at 40 random states, to rounding."""
    rng = np.random.default_rng(20240603)
    for c_term, c in ((robot.C_PRINTED, C_PRINTED), (robot.C_DERIVED, C_DERIVED)):
        p = PlantParams(c_term=c_term)
        for _ in range(20):
            t = float(rng.uniform(2.0, 40.0))
            wR, wL = rng.uniform(-10.0, 10.0, 2)
            tau = tuple(rng.uniform(-5.0, 5.0, 2))
            gR, gL = 0.3 * math.sin(2 * t), 0.3 * math.cos(2 * t)
            grd, gld = 0.6 * math.cos(2 * t), -0.6 * math.sin(2 * t)
            eta, etad = 0.2, 0.0
            tdR, tdL = 2 + math.sin(0.1 * t), 1 + math.cos(0.1 * t)
            om = omega_of(wR, wL, gR, gL)
            want = (tau[0] - BETA * om * wL - (Q1 * grd + Q2 * gld) - c * om * eta - G_LAT * etad - tdR,
                    tau[1] + BETA * om * wR - (Q2 * grd + Q1 * gld) - c * om * eta + G_LAT * etad - tdL)
            f = wheel_force(p, t, state_with(wR, wL, float(rng.uniform(-3, 3))), tau)
            assert f == pytest.approx(want, abs=1e-11)  # |terms| <= ~15 N.m: rounding only


# --- kinetic energy -----------------------------------------------------------------------------

def kinetic(wR, wL):
    """T = 1/2 v^T M v, J."""
    v = np.array([wR, wL])
    return 0.5 * float(v @ M @ v)


@pytest.mark.parametrize("wR, wL", [(8.0, 3.0), (-2.0, 9.0), (5.0, -5.0)])
def test_power_balance_at_a_state_without_slip_or_disturbance(wR, wL):
    """dT/dt = v^T M phi_ddot = tau . v: B is skew-symmetric, so it does no work, while each
    wheel's share of the Coriolis power (-beta omega phi_dot_L phi_dot_R, and its opposite)
    is not zero: it moves power between the wheels."""
    tau = (0.8, -0.5)
    p = PlantParams(**QUIET)
    f = wheel_force(p, 0.0, state_with(wR, wL), tau)
    v = np.array([wR, wL])
    assert float(v @ f) == pytest.approx(tau[0] * wR + tau[1] * wL, abs=1e-11)  # rounding only
    om = omega_of(wR, wL)
    # per wheel: P_R = phi_dot_R (tau_R - beta omega phi_dot_L), P_L = phi_dot_L (tau_L + beta omega phi_dot_R)
    assert wR * f[0] == pytest.approx(wR * (tau[0] - BETA * om * wL), abs=1e-11)
    assert wL * f[1] == pytest.approx(wL * (tau[1] + BETA * om * wR), abs=1e-11)
    assert abs(BETA * om * wR * wL) > 0.5  # the transferred power is not small here (W)


def _run(p: PlantParams, w0, tau, n, h=1e-3, t0=0.0):
    """Step a plant from wheel speeds w0 with torques held; return times and states."""
    pl = Plant(p)
    pl.set_state({"t": t0, "state": [0.0, 0.0, 0.2, 0.0, 0.0, w0[0], w0[1]], "tau": [0.0, 0.0],
                  "impulse_done": True})
    ts, states = [t0], [pl.state]
    for k in range(n):
        t = t0 + k * h
        pl.step(t, h, *(tau(t) if callable(tau) else tau))
        ts.append(t0 + (k + 1) * h)
        states.append(pl.state)
    return np.array(ts), np.array(states)


def test_kinetic_energy_is_conserved_while_turning_without_torque():
    """No torque, slip or disturbance: the robot coasts on a circle and T stays constant."""
    ts, s = _run(PlantParams(**QUIET), (8.0, 3.0), (0.0, 0.0), 500)
    T = np.array([kinetic(wR, wL) for wR, wL in s[:, 5:7]])
    assert T[0] == pytest.approx(0.5 * (M11 * 73 + 2 * M12 * 24), rel=1e-12)  # 13.85 J by hand
    # RK4 at h = 1 ms on dynamics with rates ~1/s: relative drift 5e-15 measured
    assert np.max(np.abs(T - T[0])) <= 1e-9 * T[0]
    assert abs(s[-1, 2] - s[0, 2]) > 0.5  # it really turned (omega = 1.25 rad/s for 0.5 s)
    # the wheel speeds changed (measured 8.1e-3 rad/s), far more than the energy drift allows:
    # the coupling moved energy between the wheels without creating any
    assert abs(s[-1, 5] - 8.0) > 5e-3


def test_work_of_the_torques_is_the_change_of_kinetic_energy():
    """dT/dt = tau . phi_dot: over a step with the torque held, the work is tau . delta phi
    exactly, so T(t) - T(0) = sum of tau . delta phi (to the integrator's error)."""
    def tau(t):
        return (0.8 + 0.5 * math.sin(7 * t), -0.5 + 0.3 * math.cos(5 * t))
    h = 1e-3
    ts, s = _run(PlantParams(**QUIET), (8.0, 3.0), tau, 500, h)
    T = np.array([kinetic(wR, wL) for wR, wL in s[:, 5:7]])
    dphi = np.diff(s[:, 3:5], axis=0)
    work = np.concatenate(([0.0], np.cumsum([np.dot(tau(t), d) for t, d in zip(ts[:-1], dphi)])))
    assert np.max(np.abs(T - T[0] - work)) <= 1e-9  # J; measured ~1e-13
    assert abs(work[-1]) > 1.0  # the torques did a few J of work


def test_energy_balance_with_the_input_disturbance_per_wheel():
    """dT/dt = (tau_R - tau_d_R) phi_dot_R + (tau_L - tau_d_L) phi_dot_L, eq (27) on each wheel:
    T(t) - T(0) = work of the torques - work of tau_d (trapezoid over each step)."""
    h, n = 1e-3, 500
    tau = (0.8, -0.5)
    t0 = 3.0
    ts, s = _run(PlantParams(slip_on=0), (8.0, 3.0), tau, n, h, t0=t0)
    T = np.array([kinetic(wR, wL) for wR, wL in s[:, 5:7]])
    w = s[:, 5:7]
    td = np.array([(2 + math.sin(0.1 * t), 1 + math.cos(0.1 * t)) for t in ts])
    work_tau = np.sum(np.diff(s[:, 3:5], axis=0) @ np.array(tau))
    p_d = np.sum(td * w, axis=1)
    work_d = float(np.sum(0.5 * h * (p_d[1:] + p_d[:-1])))
    # trapezoid error h^2/12 * 0.5 s * |d2(tau_d . v)/dt2|: 2.7e-8 J measured
    assert T[-1] - T[0] == pytest.approx(work_tau - work_d, abs=1e-6)
    # the disturbance on the wrong wheel would change the balance by
    # int (tau_d_R - tau_d_L)(phi_dot_R - phi_dot_L) dt, about 1 N.m * 4 rad/s * 0.5 s
    swapped = float(np.sum(0.5 * h * ((td[1:, ::-1] * w[1:]).sum(1) + (td[:-1, ::-1] * w[:-1]).sum(1))))
    assert abs(swapped - work_d) > 0.5


def test_energy_balance_with_slips_per_wheel():
    """With the slips of eq (28) on and the disturbance off, each wheel's power is
    phi_dot_i (tau_i - [B v]_i - [Q gamma_ddot]_i - c omega eta_dot - [G eta_ddot]_i),
    and the sum is dT/dt at every step (eta_ddot = 0 after the onset)."""
    h, n = 1e-3, 400
    tau = (0.8, -0.5)
    p = PlantParams(dist_on=0, slip_on=1, slip_t_on=0.0)
    ts, s = _run(p, (8.0, 3.0), tau, n, h, t0=0.5)
    T = np.array([kinetic(wR, wL) for wR, wL in s[:, 5:7]])
    pw = []
    for t, st in zip(ts, s):
        wR, wL = st[5], st[6]
        gR, gL = 0.3 * math.sin(2 * t), 0.3 * math.cos(2 * t)
        grd, gld = 0.6 * math.cos(2 * t), -0.6 * math.sin(2 * t)
        om = omega_of(wR, wL, gR, gL)
        pR = wR * (tau[0] - BETA * om * wL - (Q1 * grd + Q2 * gld) - C_PRINTED * om * 0.2)
        pL = wL * (tau[1] + BETA * om * wR - (Q2 * grd + Q1 * gld) - C_PRINTED * om * 0.2)
        pw.append(pR + pL)
    pw = np.array(pw)
    # Simpson over pairs of steps, error ~h^4: 5e-13 J measured
    simpson = np.sum(h / 3 * (pw[0:-1:2] + 4 * pw[1::2] + pw[2::2]))
    assert T[-1] - T[0] == pytest.approx(simpson, abs=1e-9)
    assert abs(T[-1] - T[0]) > 0.3  # the slips and torques did work: -0.585 J measured


# --- kinematics of eqs (1)-(2) and the reported disturbance and slips -------------------------

@pytest.mark.parametrize("t", [0.5, 2.0, 3.3, 17.0])
def test_kinematics_and_reported_signals_with_slip(t):
    """v = (r(phi_dot_R + phi_dot_L) + gamma_dot_R + gamma_dot_L)/2,
    omega = (r(phi_dot_R - phi_dot_L) + gamma_dot_R - gamma_dot_L)/(2b)      (1)
    x_dot = v cos theta - eta_dot sin theta, y_dot = v sin theta + eta_dot cos theta   (2)
    and the outputs tau_d_*, gamma_dot_*, eta_dot are (27), (28) at the output's time."""
    wR, wL, th = 6.0, 2.0, 0.7
    p = PlantParams()  # paper case: disturbance from 0 s, slips from 2 s
    pl = Plant(p)
    pl.set_state({"t": t, "state": [1.0, 2.0, th, 0.0, 0.0, wR, wL], "tau": [0.0, 0.0],
                  "impulse_done": True})
    y = pl.outputs()
    on = t >= 2.0
    gR, gL = (0.3 * math.sin(2 * t), 0.3 * math.cos(2 * t)) if on else (0.0, 0.0)
    eta = 0.2 if on else 0.0
    v = (R * (wR + wL) + gR + gL) / 2
    om = omega_of(wR, wL, gR, gL)
    assert y[IDX["gamma_dot_R"]] == pytest.approx(gR, abs=1e-15)
    assert y[IDX["gamma_dot_L"]] == pytest.approx(gL, abs=1e-15)
    assert y[IDX["eta_dot"]] == pytest.approx(eta, abs=1e-15)
    assert y[IDX["tau_d_R"]] == pytest.approx(2 + math.sin(0.1 * t), abs=1e-15)
    assert y[IDX["tau_d_L"]] == pytest.approx(1 + math.cos(0.1 * t), abs=1e-15)
    assert y[IDX["v"]] == pytest.approx(v, abs=1e-14)
    assert y[IDX["omega"]] == pytest.approx(om, abs=1e-14)
    assert y[IDX["theta_dot"]] == pytest.approx(om, abs=1e-14)
    assert y[IDX["x_dot"]] == pytest.approx(v * math.cos(th) - eta * math.sin(th), abs=1e-14)
    assert y[IDX["y_dot"]] == pytest.approx(v * math.sin(th) + eta * math.cos(th), abs=1e-14)
    assert y[IDX["phi_dot_R"]] == wR and y[IDX["phi_dot_L"]] == wL
