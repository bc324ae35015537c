"""The ASMC options beyond the paper (docs/paper-notes.md, "Beyond the paper").

Each option has a test that fails when its sign, wheel or gain is wrong; the closed-loop
figures use the in-process loop (the FMU loop equals it, last test).
"""
from __future__ import annotations

import json
import math
import random

import numpy as np
import pytest

from controller.asmc import Asmc, AsmcParams, implicit_tau2
from controller.asmc_state import Eso
from controller.common import MEAS_NAMES, Measurement
from controller.reference import BUILTIN, CIRCLE
from cosim import scenarios
from cosim.engine.inprocess import run_closed_loop
from cosim.engine.runner import metrics_of, run_one
from cosim.report.lab_report import PREVIOUS_LAB_SET
from plant.wmr import OUTPUT_NAMES, Plant, PlantParams

CASE1 = dict(x0=5.0, y0=-3.2, theta0=math.pi / 2)
PERFECT_VARIANT = dict(switching=1, obs_ramp=1, accel_source=1)
_IDX = tuple(OUTPUT_NAMES.index(n) for n in MEAS_NAMES)


def lab(name="lab-circle"):
    """The lab scenario with the ASMC options these tests are about: the lab set before the
    estimator (the scenario's [asmc] table is now the estimator set, tests/test_estimator.py)."""
    s = scenarios.load(name)
    s.per_controller["asmc"] = dict(PREVIOUS_LAB_SET)
    return s, dict(s.plant), s.controller_params("asmc")


def metrics(ctrl, tc, stop=20.0, plant=None, kind="asmc"):
    pl = dict(CASE1) if plant is None else plant
    a = run_closed_loop(kind, CIRCLE, stop, 1e-3, plant=pl, ctrl=ctrl, controller_period=tc)
    return metrics_of(a, CIRCLE, 1e-3, pl), a


def measured(law):
    """(x2, D2) as measured: the ESO's inputs, or else what the law used."""
    src = law.source
    return (src.x2_meas, src.d2_meas) if isinstance(src, Eso) else (law.x2_used, law.d2_hat)


class _Snap:
    """What a test reads of the law after one sample (the law object itself moves on)."""

    def __init__(self, law):
        self.d2_hat, self.x2_used = law.d2_hat, law.x2_used
        self.x2_meas, self.d2_meas = measured(law)
        self.tau1, self.tau2 = law.tau1, law.tau2
        self.eso = law.source.eso if isinstance(law.source, Eso) else None
        self.model = law.model


def law_in_loop(ctrl, n, tc=0.005, plant=None, meas_hook=None):
    """Run law and plant for n controller samples; yields (k, measurement, tau) per sample."""
    pl = Plant(PlantParams.from_dict(plant or CASE1))
    pl.reset(0.0)
    law = Asmc(AsmcParams.from_dict(ctrl))
    every = int(round(tc / 1e-3))
    out = []
    for k in range(n):
        t = k * tc
        y = pl.outputs()
        m = Measurement(*[y[i] for i in _IDX])
        tau = law.step(t, tc, m, BUILTIN[CIRCLE](t))
        out.append((m, tau, _Snap(law)))
        for j in range(every):
            pl.step(t + j * 1e-3, 1e-3, tau[0], tau[1])
    return out


# --- implicit switching -------------------------------------------------------------------

def test_implicit_switching_reaches_s_zero_in_one_step_within_its_reach():
    ea, g = math.exp(-100.0 * 0.005), 1.97
    for tau2, d2 in ((0.0, 1.5), (0.7, -2.3), (-3.0, 1.0)):
        new = implicit_tau2(tau2, d2, ea, g)
        assert abs(ea * tau2 + d2) <= g
        assert new + d2 == 0.0          # s over the period = tau2 + D2: exactly zero
    # out of reach: one full reaching step toward s = 0, in the right direction
    new = implicit_tau2(0.0, 5.0, ea, g)
    assert new == pytest.approx(-g, abs=0.0) and abs(new + 5.0) < 5.0
    new = implicit_tau2(0.0, -5.0, ea, g)
    assert new == pytest.approx(g, abs=0.0)


def test_implicit_switching_at_the_edge_of_its_reach_still_lands_on_s_zero():
    """|ea tau2 + d2| = g exactly: the reaching term reaches s = 0 within the period (sigma =
    +-1 at the edge of Sgn), so tau2_next + d2 is exactly 0 (Acary and Brogliato 2010), not
    the rounding of ea tau2 - g sgn: with tau2 = 0.1, d2 = 0.2, ea = 1, 0.1 - (0.1 + 0.2) is
    -0.20000000000000004."""
    g = 0.1 + 0.2
    assert 0.1 - g != -0.2
    assert implicit_tau2(0.1, 0.2, 1.0, g) + 0.2 == 0.0
    assert implicit_tau2(-0.1, -0.2, 1.0, g) - 0.2 == 0.0


def test_implicit_law_removes_the_discretization_chattering():
    """Paper circle at Tc = 10 ms: the paper law 0.94 m / 58 N.m; implicit + observer ramp."""
    m, _ = metrics(dict(switching=1, obs_ramp=1), 0.010, stop=20.0)
    assert m["max_error_after_10s_m"] <= 0.015
    assert m["torque_ripple_rms_after_4s_Nm"] <= 0.1


def test_observer_ramp_halves_the_error_of_the_held_observer():
    """The paper's sgn law at 5 ms: 0.246 m held, 0.047 m with x1, x2 moving (sign check)."""
    held, _ = metrics({}, 0.005, stop=20.0)
    ramp, _ = metrics(dict(obs_ramp=1), 0.005, stop=20.0)
    assert ramp["max_error_after_10s_m"] < 0.06 < held["max_error_after_10s_m"]


# --- ESO: no acceleration input -----------------------------------------------------------

@pytest.mark.parametrize("bw,h", [(20.0, 0.005), (100.0, 0.001), (60.0, 0.01)])
def test_eso_error_decays_at_its_designed_rate(bw, h):
    eso = Asmc(AsmcParams(accel_source=1, eso_bw=bw)).source
    # the error map of one correct + predict cycle on x2_dot = D2 (constant), probed linearly
    d2 = (1.3, -0.4)
    cols = []
    for e0 in ((1e-3, 0.0), (0.0, 1e-3)):
        x2 = 0.0
        eso.eso = (x2 - e0[0], 0.0, d2[0] - e0[1], 0.0)   # errors: x2 - x2hat, D2 - D2hat
        eso.correct((x2, 0.0), h)
        eso.predict(h, (0.0, 0.0))
        x2n = x2 + h * d2[0]
        cols.append(((x2n - eso.eso[0]) / 1e-3, (d2[0] - eso.eso[2]) / 1e-3))
    A = np.array(cols).T
    z = math.exp(-bw * h)
    assert np.trace(A) == pytest.approx(2 * z, rel=1e-9)
    assert np.linalg.det(A) == pytest.approx(z * z, rel=1e-9)
    # and on a long run the D2 estimate converges like k z^k
    eso.eso = (0.0, 0.0, 0.0, 0.0)
    x2 = 0.0
    for k in range(1, 200):
        eso.correct((x2, 0.0), h)
        eso.predict(h, (0.0, 0.0))
        x2 += h * d2[0]
    assert abs(eso.eso[2] - d2[0]) <= 1e-9 + 5 * 200 * z ** 199 * abs(d2[0])


def test_eso_estimate_equals_the_measured_disturbance():
    """Perfect sensors: the ESO's D2 (driven by the applied torque) matches D2 from the
    accelerometers; a wrong sign or wheel of E tau makes them differ by tens of m/s2."""
    ctrl = dict(PERFECT_VARIANT, eso_bw=100.0)
    steps = law_in_loop(ctrl, 1200, tc=0.005)
    errs = []
    for m, tau, law in steps[600:]:
        errs.append(abs(law.d2_hat[0] - law.d2_meas[0]) + abs(law.d2_hat[1] - law.d2_meas[1]))
    assert max(errs) < 0.1     # m/s2; D2 itself swings over +-1.3 m/s2 here


def test_variant_torque_ignores_the_acceleration_inputs():
    ctrl = dict(PERFECT_VARIANT, model_terms=1, x2_source=1)
    pl = Plant(PlantParams.from_dict(CASE1))
    pl.reset(0.0)
    a, b = Asmc(AsmcParams.from_dict(ctrl)), Asmc(AsmcParams.from_dict(ctrl))
    rng = random.Random(3)
    for k in range(400):
        t = k * 0.005
        y = pl.outputs()
        m = Measurement(*[y[i] for i in _IDX])
        junk = m._replace(x_ddot=rng.uniform(-1e3, 1e3), y_ddot=rng.uniform(-1e3, 1e3),
                          theta_ddot=rng.uniform(-1e3, 1e3))
        ta = a.step(t, 0.005, m, BUILTIN[CIRCLE](t))
        tb = b.step(t, 0.005, junk, BUILTIN[CIRCLE](t))
        assert ta == tb
        for j in range(5):
            pl.step(t + j * 1e-3, 1e-3, ta[0], ta[1])


@pytest.mark.parametrize("tc", [0.001, 0.005, 0.010])
def test_acceleration_free_variant_meets_the_perfect_sensor_target(tc):
    m, _ = metrics(PERFECT_VARIANT, tc, stop=20.0)
    assert m["max_error_after_10s_m"] <= 0.015
    assert m["torque_ripple_rms_after_4s_Nm"] <= 0.1


def test_eso_x2_is_the_measured_x2_when_the_sensors_are_perfect():
    steps = law_in_loop(dict(PERFECT_VARIANT, x2_source=1, eso_bw=20.0), 1200)
    d = [max(abs(law.x2_used[i] - law.x2_meas[i]) for i in (0, 1)) for _, _, law in steps[1000:]]  # after the slip onset transient
    assert max(d) < 0.02      # m/s; a wrong sign of the prediction gives > 1


# --- known rigid-body terms ---------------------------------------------------------------

def test_rigid_body_terms_leave_no_disturbance_without_slip():
    """No slip, no disturbance torque: x2_dot = F + E tau exactly up to the sampling, so the
    D2 the accelerometers see is ~0; the paper's P x2 leaves the reference terms in it."""
    plant = dict(CASE1, slip_on=0, dist_on=0)
    worst = {}
    for mt in (0, 1):
        steps = law_in_loop(dict(switching=1, obs_ramp=1, model_terms=mt), 600, tc=0.001, plant=plant)
        worst[mt] = max(max(abs(v) for v in law.d2_meas) for _, _, law in steps[100:])
    assert worst[1] < 1e-2 and worst[0] > 0.5


# --- pose filter --------------------------------------------------------------------------

def test_pose_filter_has_no_lag_at_constant_velocity_and_reduces_noise():
    pose = Asmc(AsmcParams(t_pose_filter=0.1)).source
    h, v = 0.005, (1.2, -0.7)
    rng = random.Random(5)
    est = []
    for k in range(2000):
        true = (3.0 + v[0] * k * h, -1.0 + v[1] * k * h)
        meas = (true[0] + rng.gauss(0, 0.002), true[1] + rng.gauss(0, 0.002))
        out = pose.filter_pose(meas, v, h, k == 0)
        est.append((out[0] - true[0], out[1] - true[1]))
    e = np.array(est[500:])
    assert abs(e.mean(axis=0)).max() < 3e-4          # no lag (a wrong sign lags by v h / kf)
    assert e.std(axis=0).max() < 0.002 / 3           # and the noise is down by > 3


# --- limits --------------------------------------------------------------------------------

def test_slew_and_saturation_limits_hold_at_every_step():
    s, plant, ctrl = lab()
    ctrl = dict(ctrl, tau_rate_max=700.0, tau_max=20.0)
    a = run_closed_loop("asmc", CIRCLE, 6.0, 1e-3, plant=plant, ctrl=ctrl, controller_period=0.005)
    tau = np.vstack([a["tau_R"], a["tau_L"]])
    assert np.abs(tau).max() <= 20.0
    assert np.abs(tau).max() == 20.0                  # the limit was reached
    # |tau| grows by at most tau_rate_max Tc per period (falls are free); across a sign
    # change it starts again from zero
    prev, new = tau[:, :-1:5], tau[:, 5::5]      # held values of consecutive periods
    same = prev * new >= 0.0
    growth = np.where(same, np.abs(new) - np.abs(prev), np.abs(new))
    dt = 700.0 * 0.005
    assert growth.max() <= dt * (1 + 1e-12)
    assert growth.max() >= 0.99 * dt                 # and the slew was active
    assert (-growth).max() > 1.5 * dt                # falls are not limited


def test_anti_windup_tau2_is_what_the_limited_torque_achieves():
    ctrl = dict(PERFECT_VARIANT, tau_max=8.0, anti_windup=1)
    steps = law_in_loop(ctrl, 300)
    n_sat = 0
    for m, tau, law in steps:
        if max(abs(tau[0]), abs(tau[1])) >= 8.0:
            n_sat += 1
            hm = law.model.h(math.cos(m.theta), math.sin(m.theta))
            e = law.model.solve_m(tau)
            Et = (hm[0] * e[0] + hm[1] * e[1], hm[2] * e[0] + hm[3] * e[1])
            for i in (0, 1):
                assert law.tau2[i] == pytest.approx(Et[i] - law.tau1[i], abs=1e-9)
    assert n_sat > 10


def test_slew_limit_lowers_the_slip_onset_peak():
    free, _ = metrics(PERFECT_VARIANT, 0.005, stop=12.0)
    slew, _ = metrics(dict(PERFECT_VARIANT, tau_rate_max=700.0), 0.005, stop=12.0)
    assert slew["peak_torque_2_to_4s_Nm"] <= 30.0 < free["peak_torque_2_to_4s_Nm"]
    assert slew["max_error_after_10s_m"] <= 0.015


# --- state and FMU ------------------------------------------------------------------------

def test_state_restore_mid_run_reproduces_the_rest_bit_for_bit():
    s, plant, ctrl = lab()
    ctrl = dict(ctrl, trajectory=CIRCLE)
    pp = PlantParams.from_dict(plant)
    pl, law = Plant(pp), Asmc(AsmcParams.from_dict(ctrl))
    pl.reset(0.0)
    ref = BUILTIN[CIRCLE]

    def run(pl, law, k0, k1):
        out = []
        for k in range(k0, k1):
            t = k * 0.005
            y = pl.outputs()
            tau = law.step(t, 0.005, Measurement(*[y[i] for i in _IDX]), ref(t))
            out.append(tau)
            for j in range(5):
                pl.step(t + j * 1e-3, 1e-3, tau[0], tau[1])
        return out
    run(pl, law, 0, 500)
    snap_law = json.loads(json.dumps(law.get_state()))
    snap_pl = json.loads(json.dumps(pl.get_state()))
    rest = run(pl, law, 500, 800)
    pl2, law2 = Plant(pp), Asmc(AsmcParams.from_dict(ctrl))
    pl2.reset(0.0)
    pl2.set_state(snap_pl)
    law2.set_state(snap_law)
    assert run(pl2, law2, 500, 800) == rest


@pytest.mark.slow
def test_fmu_loop_equals_the_inprocess_loop_under_lab_conditions(fmu_dir):
    s, _, _ = lab()
    res = run_one(s, "asmc", step=1e-3, stop_time=3.0, fmu_dir=fmu_dir, out_dir=None, keep_arrays=True)
    assert res.status == "ok"
    ref = run_closed_loop("asmc", None, 3.0, 1e-3, plant=s.plant, ctrl=s.controller_params("asmc"),
                          controller_period=s.controller_period)
    for name in ("tau_R", "tau_L", "x_true", "y_true"):
        np.testing.assert_allclose(res.arrays[name], ref[name], rtol=0, atol=1e-9)


def test_a_state_saved_without_the_eso_and_pose_filter_restores_them_at_zero():
    """A state written before the ESO and the pose filter existed (no "eso", "pose_f")."""
    law = Asmc(AsmcParams(accel_source=1, t_pose_filter=0.01))
    law.step(1.0, 1e-3, Measurement(4.0, 1.0, 2.0, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 5.0, 4.0), BUILTIN[CIRCLE](1.0))
    st = law.get_state()
    assert st["eso"] != [0.0] * 4 and st["pose_f"] != [0.0] * 4
    old = {k: v for k, v in st.items() if k not in ("eso", "pose_f")}
    law.set_state(old)
    eso = law.source
    assert eso.eso == (0.0, 0.0, 0.0, 0.0) and eso.inner.inner.pose_f == (0.0, 0.0, 0.0, 0.0)
    assert law.xi1 == tuple(st["xi1"]) and law.tau == tuple(st["tau"])


def test_slew_magnitude_by_hand():
    from controller.asmc import slew_magnitude
    assert slew_magnitude(0.5, 0.4, 0.01) == pytest.approx(0.41)      # growth limited to one step
    assert slew_magnitude(-0.5, -0.4, 0.01) == pytest.approx(-0.41)
    assert slew_magnitude(0.3, 0.4, 0.01) == 0.3                       # a fall is free
    assert slew_magnitude(-2.0, 0.4, 0.01) == -0.01                    # through zero: from zero
    assert slew_magnitude(2.0, 0.0, 0.01) == 0.01


@pytest.mark.parametrize("deriv_source", [0, 1])
def test_options_that_never_act_give_the_papers_law_on_either_derivative_source(deriv_source):
    """The law with the parts of options that cannot act here (a slew limit of 1e6 N.m/s:
    5e3 N.m per 5 ms, anti-windup without a torque limit) is the paper's law of
    docs/paper-notes.md items 9-16: the same torques, sliding variables, observer and tau2
    over 8 samples of a moving robot, from the velocity/acceleration sensors
    (deriv_source = 0) or from the pose through the derivative filter and the odometry's
    yaw rate (deriv_source = 1).  Bit for bit: one step, only the parts differ."""
    g = dict(deriv_source=deriv_source, d=0.12, lam=4.0, k1=7.0, k2=13.0, a1=150.0, a2=3000.0, b_obs=0.7)
    paper, variant = Asmc(AsmcParams(**g)), Asmc(AsmcParams(**g, tau_rate_max=1e6, anti_windup=1))
    assert paper.paper and not variant.paper
    h = 0.005
    for k in range(8):
        t = 1.0 + k * h
        # a robot moving along a slow arc, its sensors consistent with it, the wheels unequal
        th = 1.7 + 0.3 * t
        m = Measurement(4.6 + 0.2 * t, 1.2 - 0.1 * t * t, th, 0.2, -0.2 * t, 0.3, 0.01, -0.2, 0.05,
                        9.0 + t, 8.0 - t)
        ta, tb = paper.step(t, h, m, BUILTIN[CIRCLE](t)), variant.step(t, h, m, BUILTIN[CIRCLE](t))
        assert tb == ta
        assert max(abs(ta[0]), abs(ta[1])) < 5e3                     # the slew limit never acts
        assert variant.diag == paper.diag and variant.get_state() == paper.get_state()


# --- the acceleration-free variant term by term (Asmc.step with the ESO, accel_source = 1) -------
#
# Expected values from the equations (docs/paper-notes.md "Beyond the paper"), with numpy and
# tests/hand_models.py, never the law's helpers:
#   ESO of x2 (both poles at z = e^(-bw h)): e = x2 - x2_hat, x2_hat += (1 - z^2) e,
#   D2_hat += (1 - z)^2 / h e; x2_dot = F + E tau_prev + D2_hat, E tau = h_w M^-1 tau;
#   after the torque: x2_hat += h (F + E tau + D2_hat).  F = P x2 (notes item 11).

import hand_models as hmod  # noqa: E402

VG = dict(d=0.12, lam=4.0, k1=7.0, k2=13.0, k3=200.0, alpha=60.0, mu=8.0, eps=3.0,
          a1=150.0, a2=3000.0, b_obs=0.7, eso_bw=80.0)
VM = Measurement(x=2.9, y=3.95, theta=2.4, x_dot=-1.2, y_dot=0.95, theta_dot=0.35,
                 x_ddot=-0.2, y_ddot=-0.1, theta_ddot=0.05, phi_dot_R=10.0, phi_dot_L=8.0)
VT, VH = 3.0, 2e-3
V_STATE = dict(xi1=(0.035, 0.08), xi2=(-0.1, -0.3), tau2=(1.2, -0.8), tau=(3.0, 2.5),
               eso=(0.25, 0.3, -0.6, 0.9))


def _hand_variant(o, st=V_STATE, m=VM, t=VT, h=VH):
    g = {**VG, **o}
    d, lam, k1, k2 = g["d"], g["lam"], g["k1"], g["k2"]
    pm, vm, _ = hmod.point_P(m, d)
    zp, zpd, _ = hmod.offset_reference(t, d)
    x1, x1d = zp - pm, zpd - vm
    x2 = x2_meas = x1d + lam * x1
    z = math.exp(-g["eso_bw"] * h)
    e = x2 - np.array(st["eso"][:2])
    x2_hat = np.array(st["eso"][:2]) + (1 - z * z) * e
    D2 = np.array(st["eso"][2:]) + (1 - z) ** 2 / h * e
    if g.get("x2_source"):
        x2 = x2_hat
        x1d = x2 - lam * x1
    hw = -hmod.jacobian(m.theta, d)
    Bm = hmod.BETA * m.theta_dot * np.array([[0.0, 1.0], [-1.0, 0.0]])
    F = -hw @ np.linalg.solve(hmod.M, Bm @ np.linalg.inv(hw)) @ x2
    x2d = F + hw @ np.linalg.solve(hmod.M, np.array(st["tau"])) + D2
    xi1, xi2 = np.array(st["xi1"]), np.array(st["xi2"])
    xi2d = -g["a2"] * np.tanh(g["b_obs"] * (xi1 - x1))
    s = x2d + k2 * (x2 + xi2) + k1 * x1 + xi2d
    tau1 = -F - k2 * (x2 + xi2) - k1 * x1 - xi2d
    K, alpha = g["eps"] + g["k3"] + g["mu"], g["alpha"]
    ea = math.exp(-alpha * h)
    frac = (1 - ea) / (alpha * h)
    t2 = frac * np.array(st["tau2"]) - K / alpha * (1 - frac) * np.sign(s)
    t2_next = ea * np.array(st["tau2"]) - (1 - ea) * K / alpha * np.sign(s)
    tau_c = hmod.M @ np.linalg.solve(hw, tau1 + t2)
    rate = g.get("tau_rate_max", 0.0)
    tau = np.array([hmod.slew(tau_c[i], st["tau"][i], rate * h) for i in (0, 1)]) if rate > 0 else tau_c
    slopes = (x1d, x2d) if g.get("obs_ramp") else (np.zeros(2), np.zeros(2))
    xi1n, xi2n = hmod.observer_ramp(g, xi1, xi2, x1, x2, *slopes, h)
    x2_hat_next = x2_hat + h * (F + hw @ np.linalg.solve(hmod.M, tau) + D2)
    return dict(x1=x1, x2=x2, x2_meas=x2_meas, D2=D2, s=s, tau1=tau1, tau_c=tau_c, tau=tau, t2_next=t2_next,
                xi1=xi1n, xi2=xi2n, eso=np.concatenate((x2_hat_next, D2)))


def _variant_law(o, st=V_STATE):
    law = Asmc(AsmcParams(**VG, accel_source=1, **o))
    s = law.get_state()
    s.update(started=True, **{k: list(v) for k, v in st.items()})
    law.set_state(s)
    return law


@pytest.mark.parametrize("x2_source", [0, 1])
def test_eso_variant_by_hand_with_slew_limit_and_observer_ramp(x2_source):
    """accel_source = 1 (x2_dot from the ESO: no accelerometer read), the observer on the ramp,
    the slew limit 0.5 N.m/s (below 1: a limit of any size acts) from a last torque of
    (3, 2.5) N.m; x2_source = 1 acts on the ESO's x2.  Tolerance: rounding."""
    o = dict(obs_ramp=1, tau_rate_max=0.5, x2_source=x2_source)
    law = _variant_law(o)
    e = _hand_variant(o)
    tau = law.step(VT, VH, VM, BUILTIN[CIRCLE](VT))
    assert np.array(law.d2_hat) == pytest.approx(e["D2"], rel=1e-12)
    assert np.array(law.x2_used) == pytest.approx(e["x2"], rel=1e-12)
    assert np.array(law.source.x2_meas) == pytest.approx(e["x2_meas"], rel=1e-12)
    assert np.array([law.diag["s_1"], law.diag["s_2"]]) == pytest.approx(e["s"], rel=1e-9)
    assert np.array(law.tau1) == pytest.approx(e["tau1"], rel=1e-9)
    assert np.array(tau) == pytest.approx(e["tau"], rel=1e-12)
    assert np.all(np.abs(e["tau"] - e["tau_c"]) > 1e-3)            # the slew limit acted on both
    assert np.array(law.tau2) == pytest.approx(e["t2_next"], rel=1e-12)
    assert np.array(law.xi1) == pytest.approx(e["xi1"], rel=1e-12)
    assert np.array(law.xi2) == pytest.approx(e["xi2"], rel=1e-12)
    assert np.array(law.source.eso) == pytest.approx(e["eso"], rel=1e-12)
    # the accelerometer is not read: another acceleration gives the same torque
    other = _variant_law(o)
    assert other.step(VT, VH, VM._replace(x_ddot=5.0, y_ddot=-4.0, theta_ddot=3.0), BUILTIN[CIRCLE](VT)) == tau


def test_eso_variant_first_sample_starts_the_eso_at_x2_with_no_disturbance_and_xi2_at_zero():
    """First sample: x2_hat = x2, D2_hat = 0 (so x2_dot = F + E tau_prev = F, tau_prev = 0), the
    observer at xi1 = x1 and, with xi2_init = 1, xi2 = 0; after the torque the ESO predicts
    x2_hat + h (F + E tau)."""
    law = Asmc(AsmcParams(**VG, accel_source=1, xi2_init=1))
    st = dict(V_STATE, tau=(0.0, 0.0), xi2=(0.0, 0.0), tau2=(0.0, 0.0))
    pm, vm, _ = hmod.point_P(VM, VG["d"])
    zp, zpd, _ = hmod.offset_reference(VT, VG["d"])
    x1 = zp - pm
    x2 = zpd - vm + VG["lam"] * x1
    st.update(xi1=tuple(x1), eso=(x2[0], x2[1], 0.0, 0.0))
    e = _hand_variant({}, st=st)
    tau = law.step(VT, VH, VM, BUILTIN[CIRCLE](VT))
    assert law.d2_hat == (0.0, 0.0)
    assert (law.diag["xi2_1"], law.diag["xi2_2"]) == (0.0, 0.0)
    assert np.array(tau) == pytest.approx(e["tau"], rel=1e-12)
    assert np.array(law.source.eso) == pytest.approx(e["eso"], rel=1e-12)


def test_pose_filter_predicts_with_the_mean_velocity_and_corrects_toward_the_measurement():
    """t_pose_filter = 20 ms: the first sample starts the filter at the measured P; the next
    predicts p + h (v_prev + v)/2 and moves toward the measurement by 1 - e^(-h/T)."""
    law = Asmc(AsmcParams(**VG, t_pose_filter=0.02))
    d, h = VG["d"], 0.005
    m0 = VM
    m1 = VM._replace(x=VM.x + 0.01, y=VM.y - 0.004, x_dot=-1.1, theta=2.41)
    p0, v0, _ = hmod.point_P(m0, d)
    p1, v1, _ = hmod.point_P(m1, d)
    for k, m in enumerate((m0, m1)):
        law.step(VT + k * h, h, m, BUILTIN[CIRCLE](VT + k * h))
        zp = hmod.offset_reference(VT + k * h, d)[0]
        used = zp - np.array([law.diag["e_P_x"], law.diag["e_P_y"]])
        if k == 0:
            assert used == pytest.approx(p0, rel=1e-12)
    pred = p0 + 0.5 * h * (v0 + v1)
    want = pred + (1 - math.exp(-h / 0.02)) * (p1 - pred)
    assert used == pytest.approx(want, rel=1e-12)
    assert np.min(np.abs(want - p1)) > 1e-4                 # the filter is not the measurement


# --- one law, options as parts (issue 35) ---------------------------------------------------

def test_the_step_tests_no_option():
    """Asmc.step is eqs (19)-(22) once: its only branch is the first sample's, it reads no
    parameter (every option was turned into a part by the constructor)."""
    import ast
    import inspect
    import textwrap
    tree = ast.parse(textwrap.dedent(inspect.getsource(Asmc.step)))
    ifs = [n for n in ast.walk(tree) if isinstance(n, (ast.If, ast.IfExp))]
    assert [ast.unparse(n.test) for n in ifs] == ["first"]
    reads = {ast.unparse(n) for n in ast.walk(tree) if isinstance(n, ast.Attribute)}
    assert not any(r.startswith("self.p.") or r == "self.p" for r in reads), sorted(reads)


def test_the_papers_law_is_made_of_the_papers_parts_only():
    from controller.asmc_model import PaperTerms, RigidBodyTerms
    from controller.asmc_observer import EstimatorD1, Observer16, Observer16Ramp
    from controller.asmc_state import MeasuredD2, Sensors
    from controller.asmc_torque import BackCalculation, ExplicitSwitching, ImplicitSwitching, Motors, Windup
    law = Asmc()
    assert (type(law.source), type(law.terms), type(law.d1), type(law.switching), type(law.motors),
            type(law.windup), law.limits) == (Sensors, PaperTerms, Observer16, ExplicitSwitching, Motors, Windup, ())
    lab = Asmc(AsmcParams(**PREVIOUS_LAB_SET, model_terms=1))
    assert (type(lab.terms), type(lab.d1), type(lab.switching), type(lab.windup)) == \
        (RigidBodyTerms, Observer16Ramp, ImplicitSwitching, BackCalculation)
    assert isinstance(lab.source, Eso) and isinstance(lab.source.inner, MeasuredD2)
    assert [type(x).__name__ for x in lab.limits] == ["SlewLimit", "Saturation"]
    assert type(Asmc(AsmcParams(estimator=2)).d1) is EstimatorD1


def test_a_new_torque_limit_needs_no_change_to_the_step_and_the_anti_windup_sees_it():
    """A limit appended to the chain (as a traction limit would be, issue 32) acts on the
    command and the back-calculation makes tau2 what the limited torque achieves.  The extra
    limit is a second Saturation: a part subclassed here would not be compiled with the law
    (fmu_src/compile.py: a class derived from a compiled one must be compiled too)."""
    from controller.asmc_torque import Saturation
    ctrl = dict(PERFECT_VARIANT, tau_max=1e3, anti_windup=1)
    ref, law = Asmc(AsmcParams(**ctrl)), Asmc(AsmcParams(**ctrl))
    law.limits = law.limits + (Saturation(2.0),)
    m = Measurement(4.9, -3.0, 1.6, 0.1, 0.3, 0.05, 0.0, 0.0, 0.0, 2.0, 1.9)
    ta = ref.step(0.0, 0.005, m, BUILTIN[CIRCLE](0.0))
    tb = law.step(0.0, 0.005, m, BUILTIN[CIRCLE](0.0))
    assert min(abs(ta[0]), abs(ta[1])) > 2.0 and max(abs(ta[0]), abs(ta[1])) < 1e3
    assert tb == (math.copysign(2.0, ta[0]), math.copysign(2.0, ta[1]))
    hm = law.model.h(math.cos(m.theta), math.sin(m.theta))
    Et = law.model.e_tau(hm, tb)
    assert law.tau2 == pytest.approx((Et[0] - law.tau1[0], Et[1] - law.tau1[1]), rel=1e-12)
    assert ref.tau2 != pytest.approx(law.tau2, rel=1e-3)        # without the limit, (22) as it is


def test_d2_is_formed_only_where_a_part_reads_it():
    """The paper's law (explicit switching, sensors) never forms D2 (NaN, read by nothing: no
    output carries it); implicit switching reads the measured D2 = x2_dot - F - E tau_prev."""
    m = Measurement(4.9, -3.0, 1.6, 0.1, 0.3, 0.05, 0.02, -0.01, 0.0, 2.0, 1.9)
    paper, implicit = Asmc(), Asmc(AsmcParams(switching=1))
    for law in (paper, implicit):
        law.step(0.0, 0.001, m, BUILTIN[CIRCLE](0.0))
    assert all(math.isnan(v) for v in paper.d2_hat)
    assert all(math.isfinite(v) for v in paper.diag.values())
    assert all(math.isfinite(v) for v in implicit.d2_hat) and max(map(abs, implicit.d2_hat)) > 1e-3
