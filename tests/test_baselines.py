"""The two baseline controllers: computed-torque PID on P (controller/ctpid.py) and Kanayama's
kinematic law with PI wheel-speed loops (controller/kanayama.py).

Each law term by term against its source's equations on hand-computed cases (tolerance:
rounding, rel 1e-12), the feedback linearisation against the plant's own eq (3), anti-windup
at the torque limit, state restore bit for bit, convergence on the paper's circle and the
FMUs against the in-process loop (1e-9, the issue's tolerance).
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from controller import registry
from controller.common import MEAS_NAMES, Measurement
from controller.ctpid import (Ctpid, CtpidParams, body_rates_for, pid_gains, point_acceleration)
from controller.kanayama import (AW_BACK_CALCULATION, AW_CONDITIONAL, AW_OFF, Kanayama, KanayamaParams,
                                 pi_anti_windup, wheel_command)
from controller.reference import CIRCLE, circle, line
from cosim.engine.inprocess import run_closed_loop
from plant.robot import mass_matrix
from plant.wmr import OUTPUT_NAMES, Plant, PlantParams, WmrModel, derivatives

R, B = 0.15, 0.3          # paper wheel radius and half-track, m
M11, M12 = 0.5275, -0.225  # eq (3) with the paper's values (notes item 2), kg.m2, by hand
CASE1 = {"x0": 5.0, "y0": -3.2, "theta0": math.pi / 2}
BASELINES = ("ctpid", "kanayama")
MEAS_IDX = tuple(OUTPUT_NAMES.index(n) for n in MEAS_NAMES)


def meas(x=0.0, y=0.0, th=0.0, xd=0.0, yd=0.0, thd=0.0, wR=0.0, wL=0.0):
    return Measurement(x, y, th, xd, yd, thd, 0.0, 0.0, 0.0, wR, wL)


def test_hand_values_of_the_mass_matrix():
    assert mass_matrix(CtpidParams()) == pytest.approx((M11, M12), rel=1e-12)


# --- computed torque (LDA04 PID outer loop, FL97 / Yun-Yamamoto look-ahead point) ----------

def test_pid_gains_place_the_three_poles():
    k_p, k_d, k_i = pid_gains(2.0, 0.5, 3.0)
    assert (k_p, k_d, k_i) == pytest.approx((10.0, 5.0, 12.0), rel=1e-15)  # by hand
    roots = sorted(np.roots([1.0, k_d, k_p, k_i]), key=lambda z: z.imag)
    assert roots[0] == pytest.approx(complex(-1.0, -math.sqrt(3.0)), abs=1e-9)
    assert roots[1] == pytest.approx(-3.0, abs=1e-9)
    assert roots[2] == pytest.approx(complex(-1.0, math.sqrt(3.0)), abs=1e-9)


def test_body_rates_by_hand_and_inverse():
    # theta = 0: v_dot = a_x + d w^2, w_dot = (a_y - v w) / d
    assert body_rates_for((1.0, 2.0), 0.0, 0.5, 0.2, 0.1) == pytest.approx((1.004, 19.0), rel=1e-12)
    for th in (-2.0, 0.3, 1.7):
        vw = body_rates_for((0.7, -1.3), th, 0.8, -0.4, 0.25)
        assert point_acceleration(vw, th, 0.8, -0.4, 0.25) == pytest.approx((0.7, -1.3), rel=1e-12)


def test_body_rates_give_the_commanded_acceleration_of_p():
    """p_P_dot = A(theta) (v, w) (FL97), differentiated numerically along v_dot, w_dot."""
    th0, v0, w0, d, a = 0.9, 0.6, -0.7, 0.1, (0.4, -2.0)
    vd, wd = body_rates_for(a, th0, v0, w0, d)

    def p_dot(t):
        th, v, w = th0 + w0 * t + 0.5 * wd * t * t, v0 + vd * t, w0 + wd * t
        c, s = math.cos(th), math.sin(th)
        return np.array([c * v - d * s * w, s * v + d * c * w])
    dt = 1e-5
    assert (p_dot(dt) - p_dot(-dt)) / (2 * dt) == pytest.approx(a, abs=1e-6)  # m/s2, O(dt^2)


def test_ctpid_step_by_hand_on_the_line():
    """Robot at rest at (0, -0.2), heading 0; reference the line (0.5 t, 0) at t = 0.

    z_P = (d, 0), z_P_dot = (0.5, 0): e = (0, 0.2) m, e_dot = (0.5, 0) m/s; defaults
    omega_n 4, zeta 1, omega_i 1 give K_d = 9, K_p = 24: a = (4.5, 4.8) m/s2, v_dot = 4.5,
    w_dot = 48, phi_ddot = (126, -66) rad/s2, tau = M phi_ddot (B phi_dot = 0 at rest).
    """
    law = Ctpid(CtpidParams(omega_n=4.0, zeta=1.0, omega_i=1.0))  # not the defaults: round numbers
    tau = law.step(0.0, 1e-3, meas(y=-0.2), line(0.0))
    assert tau == pytest.approx((M11 * 126 - M12 * 66, M12 * 126 - M11 * 66), rel=1e-12)
    assert tau == pytest.approx((81.315, -63.165), rel=1e-12)
    assert (law.diag["a_x"], law.diag["a_y"]) == pytest.approx((4.5, 4.8), rel=1e-12)
    assert law.integral == pytest.approx((0.0, 2e-4), abs=1e-18)     # h e, m.s
    tau2 = law.step(1e-3, 1e-3, meas(y=-0.2), line(0.0))
    # the integral adds K_i int e = 16 * 2e-4 to a_y, i.e. w_dot + 0.032 rad/s2
    dphi = B * 0.032 / R
    assert tau2[0] - tau[0] == pytest.approx((M11 - M12) * dphi, rel=1e-9)


@pytest.mark.parametrize("vel_source", [0, 1])
def test_ctpid_torque_gives_the_commanded_acceleration_in_the_nominal_plant(vel_source):
    """Feedback linearisation: the plant's eq (3) (no slip, no disturbance) driven by the
    law's torque accelerates P by exactly the commanded a."""
    pp = PlantParams(slip_on=0, dist_on=0)
    model = WmrModel(pp)
    th, wR, wL = 0.7, 6.0, 3.0
    v, w = 0.5 * R * (wR + wL), R * (wR - wL) / (2 * B)
    c, s = math.cos(th), math.sin(th)
    m = meas(1.0, 2.0, th, v * c, v * s, w, wR, wL)
    law = Ctpid(CtpidParams(vel_source=vel_source))
    law.step(3.0, 1e-3, m, circle(3.0))
    state = (1.0, 2.0, th, 0.0, 0.0, wR, wL)
    _, (xdd, ydd, wd), _, _, _ = derivatives(3.0, state, *law.tau, model, pp)
    d = law.p.d
    a_P = (xdd - d * (c * w * w + s * wd), ydd - d * (s * w * w - c * wd))
    assert a_P == pytest.approx((law.diag["a_x"], law.diag["a_y"]), rel=1e-9, abs=1e-9)


# --- Kanayama (K90) and the PI loops (AH95) --------------------------------------------------

GAINS = dict(k_x=1.0, k_y=5.0, k_th=4.5, K_p=10.0, K_i=50.0)


def test_kanayama_command_by_hand():
    """Robot at the origin, heading 0; reference posture (0.1, 0.05, 0) moving at 0.5 m/s:
    e = (0.1, 0.05, 0); v_c = 0.5 + 1 * 0.1 = 0.6, w_c = 0.5 * 5 * 0.05 = 0.125;
    phi_dot_c = ((0.6 + 0.3 * 0.125) / 0.15, (0.6 - 0.3 * 0.125) / 0.15) = (4.25, 3.75)."""
    ref = (0.1, 0.05, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0)
    cmd = wheel_command(KanayamaParams(**GAINS), meas(), ref)
    assert (cmd.e_x, cmd.e_y, cmd.e_th) == pytest.approx((0.1, 0.05, 0.0), abs=1e-15)
    assert cmd.phi_dot_c == pytest.approx((4.25, 3.75), rel=1e-12)


def test_kanayama_command_derivative_along_the_nominal_motion():
    """phi_ddot_c is the time derivative of phi_dot_c while robot (no slip) and reference move."""
    p = KanayamaParams(**GAINS)
    t0, wR, wL = 4.0, 9.0, 7.0
    th0 = 1.9
    ref0 = circle(t0)
    x0, y0 = ref0[0] + 0.3, ref0[1] - 0.2
    v, w = 0.5 * R * (wR + wL), R * (wR - wL) / (2 * B)

    def phi_c(dt):
        th = th0 + w * dt
        # exact unicycle motion at constant v, w
        x = x0 + v / w * (math.sin(th) - math.sin(th0))
        y = y0 - v / w * (math.cos(th) - math.cos(th0))
        return np.array(wheel_command(p, meas(x, y, th, wR=wR, wL=wL), circle(t0 + dt)).phi_dot_c)
    cmd = wheel_command(p, meas(x0, y0, th0, wR=wR, wL=wL), ref0)
    dt = 1e-5
    assert (phi_c(dt) - phi_c(-dt)) / (2 * dt) == pytest.approx(cmd.phi_ddot_c, rel=1e-6, abs=1e-6)


def test_kanayama_pi_by_hand():
    ref = (0.1, 0.05, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0)
    law = Kanayama(KanayamaParams(**GAINS, feedforward=0))
    m = meas(wR=4.0, wL=4.0)
    assert law.step(0.0, 1e-3, m, ref) == pytest.approx((2.5, -2.5), rel=1e-12)   # K_p e_v
    assert law.integral == pytest.approx((2.5e-4, -2.5e-4), rel=1e-12)              # h e_v
    assert law.step(1e-3, 1e-3, m, ref) == pytest.approx((2.5125, -2.5125), rel=1e-12)  # + K_i int


def test_kanayama_feedforward_is_the_nominal_model_torque():
    ref, m = circle(2.0), meas(1.0, 4.0, 2.5, wR=8.0, wL=6.0)
    on = Kanayama(KanayamaParams(**GAINS, feedforward=1))
    off = Kanayama(KanayamaParams(**GAINS, feedforward=0))
    t_on, t_off = on.step(2.0, 1e-3, m, ref), off.step(2.0, 1e-3, m, ref)
    cmd = wheel_command(on.p, m, ref)
    a, w = cmd.phi_ddot_c, R * 2.0 / (2 * B)
    beta = 10.0 * 0.2 * R * R / (2 * B)          # notes item 3, by hand
    ff = (M11 * a[0] + M12 * a[1] + beta * w * 6.0, M12 * a[0] + M11 * a[1] - beta * w * 8.0)
    assert (t_on[0] - t_off[0], t_on[1] - t_off[1]) == pytest.approx(ff, rel=1e-9)
    assert (on.diag["tau_ff_R"], off.diag["tau_ff_R"]) == (pytest.approx(ff[0], rel=1e-9), 0.0)


# --- anti-windup ------------------------------------------------------------------------------

def test_pi_anti_windup_by_hand():
    # unlimited: plain integration; limited: back-calculation resets, conditional holds
    assert pi_anti_windup(1.0, 2.0, 0.01, 5.0, 5.0, 10.0, 3.0, AW_BACK_CALCULATION) == pytest.approx(1.02)
    assert pi_anti_windup(1.0, 2.0, 0.01, 13.0, 4.0, 10.0, 3.0, AW_OFF) == pytest.approx(1.02)
    assert pi_anti_windup(1.0, 2.0, 0.01, 13.0, 4.0, 10.0, 3.0, AW_BACK_CALCULATION) == pytest.approx(0.12)
    assert pi_anti_windup(1.0, 2.0, 0.01, 13.0, 4.0, 10.0, 3.0, AW_CONDITIONAL) == 1.0


def _held(law, n, m, ref, h=5e-3):
    """n steps of the law on one frozen measurement (the robot stuck): the integral's history."""
    out = []
    for k in range(n):
        law.step(k * h, h, m, ref)
        out.append(np.array(law.integral))
    return np.array(out)


@pytest.mark.parametrize("name, limited", [
    ("ctpid", dict(tau_max=2.0)), ("kanayama", dict(tau_max=2.0, **GAINS))])
def test_anti_windup_keeps_the_integrator_bounded_at_the_limit(name, limited):
    """A robot that cannot move (frozen measurement, 0.5 m behind the reference) for 10 s:
    without anti-windup the integral grows linearly; with it, it stays bounded."""
    ref, m = circle(1.0), meas(*circle(1.0)[:2], th=math.pi / 2 + math.pi / 10 + 0.3)
    m = m._replace(x=m.x + 0.5)
    runs = {aw: _held(registry.make(name, {**limited, "anti_windup": aw}), 2000, m, ref)
            for aw in (AW_OFF, AW_BACK_CALCULATION, AW_CONDITIONAL)}
    off = np.abs(runs[AW_OFF]).max(axis=1)
    assert off[-1] == pytest.approx(2.0 * off[999], rel=1e-9) and off[-1] > 1.0   # linear growth
    # back-calculation: what the limited torque achieves, the same every step; conditional: held at 0
    assert np.abs(runs[AW_BACK_CALCULATION] - runs[AW_BACK_CALCULATION][1]).max() <= 1e-12
    assert np.abs(runs[AW_BACK_CALCULATION][-1]).max() < 0.7 * off[-1]
    assert np.all(runs[AW_CONDITIONAL] == 0.0)
    # and the torque really is at the limit there
    law = registry.make(name, {**limited, "anti_windup": AW_BACK_CALCULATION})
    tau = law.step(0.0, 5e-3, m, ref)
    assert max(abs(tau[0]), abs(tau[1])) == 2.0


# --- state, convergence ------------------------------------------------------------------------

@pytest.mark.parametrize("name", BASELINES)
def test_state_restore_is_bit_for_bit(name):
    """get_state mid-run (through JSON, as the FMU stores it), set_state on a fresh law, continue:
    the same torques to the last bit."""
    pp = PlantParams.from_dict({**CASE1, "tau_limit": 20.0, "sigma_pose": 0.002, "sigma_vel": 0.02,
                                "encoder_cpr": 2048, "noise_seed": 4})
    ctrl = {"tau_max": 20.0}

    def run(plant, law, k0, k1, h=1e-3):
        taus = []
        for k in range(k0, k1):
            y = plant.outputs()
            tau = law.step(k * h, h, Measurement(*[y[i] for i in MEAS_IDX]), circle(k * h))
            plant.step(k * h, h, *tau)
            taus.append(tau)
        return taus
    pl, law = Plant(pp), registry.make(name, ctrl)
    pl.reset(0.0)
    run(pl, law, 0, 700)
    saved_law, saved_plant = json.dumps(law.get_state()), pl.get_state()
    first = run(pl, law, 700, 1400)
    law2 = registry.make(name, ctrl)
    law2.set_state(json.loads(saved_law))
    pl.set_state(saved_plant)
    assert run(pl, law2, 700, 1400) == first
    assert law2.get_state() == law.get_state()


@pytest.mark.slow
@pytest.mark.parametrize("name, bound", [("ctpid", 0.03), ("kanayama", 0.05)])
def test_converges_on_the_paper_circle_from_the_paper_start(name, bound):
    """Paper case 1 (disturbance (27), slips (28)), default gains, 20 s in-process:
    max |e| at M for t >= 10 s under the bound (m), and within 5 cm by 5 s."""
    out = run_closed_loop(name, CIRCLE, 20.0, 1e-3, plant=dict(CASE1))
    t = out["time"]
    ref = np.array([circle(tt)[:2] for tt in t])
    err = np.hypot(ref[:, 0] - out["x_true"], ref[:, 1] - out["y_true"])
    assert err[0] > 3.0                       # it started 3.2 m off
    assert err[t >= 10.0].max() < bound
    assert err[t >= 5.0].max() < 0.05


# --- the FMUs ------------------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["paper-circle", "lab-circle"])
@pytest.mark.parametrize("name", BASELINES)
def test_fmu_run_equals_the_inprocess_loop(fmu_dir, name, scenario):
    from cosim import scenarios as scn
    from cosim.engine.runner import run_one
    sc = scn.load(scenario)
    r = run_one(sc, name, step=1e-3, stop_time=2.0, fmu_dir=fmu_dir, out_dir=None, keep_arrays=True)
    assert r.status == "ok", r.error
    ip = run_closed_loop(name, stop_time=2.0, step=1e-3, plant=sc.plant, ctrl=sc.controller_params(name),
                         controller_period=sc.controller_period)
    for sig in ("x_true", "y_true", "theta_true", "tau_R", "tau_L", "e_x", "e_y"):
        assert np.max(np.abs(r.arrays[sig] - ip[sig])) <= 1e-9, sig
    assert np.max(np.abs(ip["tau_R"])) > 1.0          # the law acted (N.m)


# --- the laws term by term at a general pose (mutation testing, docs/testing.md) ------------

from controller.ctpid import DIAG_NAMES as CTPID_DIAG  # noqa: E402


def _general_pose(slip=True):
    """A robot at (1, 2), heading 0.7, wheels at 6 and 3 rad/s; with ``slip`` its velocity
    sensors read 0.9 m/s along the heading and 0.3 rad/s, not what the wheels say."""
    th, wR, wL = 0.7, 6.0, 3.0
    v_o, w_o = 0.5 * R * (wR + wL), R * (wR - wL) / (2 * B)       # 0.675 m/s, 0.75 rad/s
    v_s, w_s = (0.9, 0.3) if slip else (v_o, w_o)
    c, s = math.cos(th), math.sin(th)
    return meas(1.0, 2.0, th, v_s * c, v_s * s, w_s, wR, wL), (v_s, w_s), (v_o, w_o)


@pytest.mark.parametrize("vel_source", [0, 1])
def test_ctpid_errors_acceleration_and_integral_by_hand_at_a_general_pose(vel_source):
    """LDA04 on P at a pose where sensors and odometry disagree: e, e_dot at P from the
    chosen (v, w), a = z_P_ddot + K_d e_dot + K_p e + K_i int e, int e += h e."""
    from controller.reference import offset_point
    m, sens, odo = _general_pose()
    v, w = sens if vel_source == 0 else odo
    law = Ctpid(CtpidParams(omega_n=4.0, zeta=1.0, omega_i=1.0, vel_source=vel_source))  # K_d 9, K_p 24, K_i 16
    law.integral = (0.01, -0.02)
    d, th, h, ref = 0.1, 0.7, 2e-3, circle(3.0)
    c, s = math.cos(th), math.sin(th)
    pP = (1.0 + d * c, 2.0 + d * s)
    vP = (v * c - d * w * s, v * s + d * w * c)       # p_P_dot = A(theta) (v, w), FL97
    zp, zpd, zpdd = offset_point(ref, d)
    e = (zp[0] - pP[0], zp[1] - pP[1])
    ed = (zpd[0] - vP[0], zpd[1] - vP[1])
    a = (zpdd[0] + 9.0 * ed[0] + 24.0 * e[0] + 16.0 * 0.01, zpdd[1] + 9.0 * ed[1] + 24.0 * e[1] - 16.0 * 0.02)
    law.step(3.0, h, m, ref)
    dg = law.diag
    assert set(dg) == set(CTPID_DIAG)
    assert (dg["e_P_x"], dg["e_P_y"]) == pytest.approx(e, rel=1e-12)
    assert (dg["a_x"], dg["a_y"]) == pytest.approx(a, rel=1e-12)
    assert (dg["int_e_P_x"], dg["int_e_P_y"]) == pytest.approx((0.01 + h * e[0], -0.02 + h * e[1]), rel=1e-12)
    assert (dg["e_x"], dg["e_y"]) == pytest.approx((ref[0] - 1.0, ref[1] - 2.0), rel=1e-12)
    # (v_dot, w_dot) = A^-1 (a - A_dot (v, w)) (FL97), phi_ddot = T^-1 (v_dot, w_dot), tau = M phi_ddot + B phi_dot
    vd = c * a[0] + s * a[1] + d * w * w
    wd = (-s * a[0] + c * a[1] - v * w) / d
    ph = ((vd + B * wd) / R, (vd - B * wd) / R)
    beta = 10.0 * 0.2 * R * R / (2 * B)          # notes item 3, by hand
    tau = (M11 * ph[0] + M12 * ph[1] + beta * w * 3.0, M12 * ph[0] + M11 * ph[1] - beta * w * 6.0)
    assert law.tau == pytest.approx(tau, rel=1e-12)


@pytest.mark.parametrize("omega_n, zeta, omega_i", [(4.0, 1.0, 1.0), (1.0, 0.5, 1.0)])   # K_i = 16, 1
def test_ctpid_back_calculation_by_hand_is_what_the_limited_torque_achieves(omega_n, zeta, omega_i):
    """Limited: int e = (a_lim - a_PD) / K_i + h e, a_lim the acceleration of P that the
    limited torque gives in the nominal plant's eq (3) (its own code, plant/wmr.py)."""
    m, _, (v, w) = _general_pose(slip=False)
    k_i = omega_i * omega_n ** 2
    law = Ctpid(CtpidParams(omega_n=omega_n, zeta=zeta, omega_i=omega_i, tau_max=0.5))
    law.integral = (0.3, -0.2)
    h = 2e-3
    tau = law.step(3.0, h, m, circle(3.0))
    assert max(abs(tau[0]), abs(tau[1])) == 0.5
    pd = (law.diag["a_x"] - k_i * 0.3, law.diag["a_y"] + k_i * 0.2)     # the PD part
    pp = PlantParams(slip_on=0, dist_on=0)
    th = 0.7
    _, (xdd, ydd, wd), _, _, _ = derivatives(3.0, (1.0, 2.0, th, 0.0, 0.0, 6.0, 3.0), *tau, WmrModel(pp), pp)
    c, s, d = math.cos(th), math.sin(th), 0.1
    a_lim = (xdd - d * (c * w * w + s * wd), ydd - d * (s * w * w - c * wd))
    e = (law.diag["e_P_x"], law.diag["e_P_y"])
    want = ((a_lim[0] - pd[0]) / k_i + h * e[0], (a_lim[1] - pd[1]) / k_i + h * e[1])
    assert law.integral == pytest.approx(want, rel=1e-9)


def test_ctpid_without_integral_action_integrates_plainly_under_the_limit():
    m, _, _ = _general_pose(slip=False)
    law = Ctpid(CtpidParams(omega_i=0.0, tau_max=0.5))         # K_i = 0: nothing to back-calculate
    law.integral = (0.3, -0.2)
    law.step(3.0, 2e-3, m, circle(3.0))
    e = (law.diag["e_P_x"], law.diag["e_P_y"])
    assert law.integral == pytest.approx((0.3 + 2e-3 * e[0], -0.2 + 2e-3 * e[1]), rel=1e-12)


def test_pi_anti_windup_at_unit_and_zero_integral_gain():
    # K_i = 1: back-calculation (4 - 3) / 1 + 0.02; K_i = 0: plain integration 0.5 + 0.02
    assert pi_anti_windup(0.5, 2.0, 0.01, 13.0, 4.0, 1.0, 3.0, AW_BACK_CALCULATION) == pytest.approx(1.02)
    assert pi_anti_windup(0.5, 2.0, 0.01, 13.0, 4.0, 0.0, 3.0, AW_BACK_CALCULATION) == pytest.approx(0.52)


@pytest.mark.parametrize("name", BASELINES)
def test_a_fresh_or_reset_law_is_zero_and_its_state_round_trips(name):
    spec = registry.get(name)
    names = [sg.name for sg in spec.diagnostics if sg.name not in ("tau_R", "tau_L", "x_Z", "y_Z")]
    law = registry.make(name)
    zero = {"integral": [0.0, 0.0], "tau": [0.0, 0.0], "diag": dict.fromkeys(names, 0.0)}
    assert law.get_state() == zero and all(type(v) is float for v in law.diag.values())
    m, _, _ = _general_pose()
    law.step(3.0, 1e-3, m, circle(3.0))
    assert set(law.diag) == set(names)
    st = json.loads(json.dumps(law.get_state()))
    other = registry.make(name)
    other.set_state(st)
    assert other.get_state() == st and other.tau == law.tau
    law.reset()
    assert law.get_state() == zero and law.tau == (0.0, 0.0)


def test_kanayama_command_derivative_with_the_heading_given_by_the_reference():
    """ref_heading = 1 (11 values): v_r_dot along the given heading (speed_rate); phi_ddot_c is
    the time derivative of phi_dot_c while robot and reference move (a waypoint path speeding up)."""
    from controller.paths import ReferenceParams, make_path
    path = make_path(ReferenceParams(curve=0), waypoints=[[0.0, 0.0], [6.0, 0.0], [6.0, 4.0]])
    p = KanayamaParams(**GAINS)
    t0, wR, wL, th0 = 1.5, 5.0, 4.0, 0.3          # the path accelerates along +x at 1.5 s
    assert 0.0 < path.sample(t0)[2] < 0.5 and path.sample(t0)[4] > 0.05
    v, w = 0.5 * R * (wR + wL), R * (wR - wL) / (2 * B)

    def phi_c(dt):
        th = th0 + w * dt
        x = 0.2 + v / w * (math.sin(th) - math.sin(th0))
        y = -0.1 - v / w * (math.cos(th) - math.cos(th0))
        return np.array(wheel_command(p, meas(x, y, th, wR=wR, wL=wL), path.sample_full(t0 + dt)).phi_dot_c)
    cmd = wheel_command(p, meas(0.2, -0.1, th0, wR=wR, wL=wL), path.sample_full(t0))
    dt = 1e-5
    assert (phi_c(dt) - phi_c(-dt)) / (2 * dt) == pytest.approx(cmd.phi_ddot_c, rel=1e-6, abs=1e-6)


def test_kanayama_command_carries_the_odometry_speed_and_rate():
    m, _, (v, w) = _general_pose()
    cmd = wheel_command(KanayamaParams(**GAINS), m, circle(3.0))
    assert (cmd.v, cmd.w) == pytest.approx((0.675, 0.75), rel=1e-12) and (cmd.v, cmd.w) == pytest.approx((v, w))


def test_kanayama_unlimited_integrator_is_forward_euler_to_the_last_bit():
    """No limit: int e_v += h e_v exactly (no back-calculation and its rounding)."""
    law = Kanayama(KanayamaParams(**GAINS))
    m, _, _ = _general_pose()
    for k in range(20):
        before = law.integral
        law.step(k * 1e-3, 1e-3, m._replace(phi_dot_R=6.0 + 0.1 * k, phi_dot_L=3.0 - 0.05 * k), circle(k * 1e-3))
        e_v = (law.diag["e_v_R"], law.diag["e_v_L"])
        assert law.integral == (before[0] + 1e-3 * e_v[0], before[1] + 1e-3 * e_v[1])


@pytest.mark.parametrize("aw, want", [(AW_BACK_CALCULATION, ((2.0 - 40.0) / 50.0 + 4e-3, (-2.0 + 10.0) / 50.0 - 1e-3)),
                                      (AW_CONDITIONAL, (0.1, -0.3)),
                                      (AW_OFF, (0.1 + 4e-3, -0.3 - 1e-3))])
def test_kanayama_anti_windup_inside_step_on_both_wheels_by_hand(aw, want):
    """The command of test_kanayama_command_by_hand, phi_dot_c = (4.25, 3.75), wheels at
    (0.25, 4.75) rad/s: e_v = (4, -1), K_p e_v = (40, -10); with the integral (0.1, -0.3)
    tau_c = (45, -25), both beyond the 2 N.m limit.  Back-calculation (AH95 ch. 3): each wheel's
    integral becomes (tau - K_p e_v) / K_i + h e_v with its own limited torque and error;
    conditional integration holds both; off integrates both."""
    ref = (0.1, 0.05, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0)
    law = Kanayama(KanayamaParams(**GAINS, feedforward=0, tau_max=2.0, anti_windup=aw))
    law.set_state({"integral": [0.1, -0.3], "tau": [0.0, 0.0], "diag": law.get_state()["diag"]})
    assert law.step(0.0, 1e-3, meas(wR=0.25, wL=4.75), ref) == (2.0, -2.0)
    assert law.integral == pytest.approx(want, rel=1e-12)
