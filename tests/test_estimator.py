"""The Kalman estimator of P (controller/estimator.py) and the ASMC on its estimates.

The filter is checked against what a Kalman filter promises on the linear model it is built
on (its own covariance, seeded Monte Carlo), against the scalar random-walk design for the
disturbance's time constant, and in the closed loop against the plant's truth.
"""
from __future__ import annotations

import json
import math
import random

import numpy as np
import pytest

from controller.asmc import Asmc, AsmcParams
from controller.asmc_lab import lab_set
from controller.common import MEAS_NAMES, Measurement
from controller.estimator import (EstimatorParams, PointEstimator, initial_covariance, noise_variances,
                                  predict_axis, process_noise, transition, update_axis)
from controller.reference import BUILTIN, CIRCLE
from cosim import scenarios
from cosim.engine.inprocess import run_closed_loop
from cosim.engine.runner import run_one
from plant.wmr import OUTPUT_NAMES, Plant, PlantParams

H = 0.005
# the lab sensors, and the recommended set, from its one source (controller/asmc_lab.py)
LAB_SIGMAS = lab_set(("sigma_pose", "sigma_theta", "sigma_vel", "sigma_omega", "sigma_acc"))
EST_SET = lab_set(("switching", "estimator", "model_terms", "anti_windup", "tau_max", "dist_model", "q_dist",
                   *LAB_SIGMAS))
_IDX = tuple(OUTPUT_NAMES.index(n) for n in MEAS_NAMES)


def _chol(a, n):
    L = [[0.0] * n for _ in range(n)]
    for j in range(n):
        L[j][j] = math.sqrt(a[j * n + j] - sum(L[j][k] ** 2 for k in range(j)))
        for i in range(j + 1, n):
            L[i][j] = (a[i * n + j] - sum(L[i][k] * L[j][k] for k in range(j))) / L[j][j]
    return L


def _true_step(x, h, u, L, rng, F):
    """The linear model the filter assumes, x+ = F x + G u + w, with w drawn from its Q
    (the state part of predict_axis, written out: the truth needs no covariance)."""
    n = len(x)
    w = [rng.gauss(0.0, 1.0) for _ in range(n)]
    xn = [sum(F[i * n + k] * x[k] for k in range(i, n)) for i in range(n)]
    xn[0] += 0.5 * h * h * u
    xn[1] += h * u
    return tuple(xn[i] + sum(L[i][k] * w[k] for k in range(i + 1)) for i in range(n))


@pytest.mark.slow
@pytest.mark.parametrize("dist_model", [0, 1])
def test_steady_state_error_covariance_matches_the_filters_own_within_10_percent(dist_model):
    p = EstimatorParams(**LAB_SIGMAS, dist_model=dist_model, q_dist=0.03, q_dist_rate=1.0, q_acc=1e-4)
    n = 4 if dist_model else 3
    r_pos, r_vel, r_acc = noise_variances(p)
    Q = process_noise(p, H)
    L = _chol(Q, n)
    rng = random.Random(20261217)
    F = transition(n, H)
    x_true = (0.0,) * n
    x, P = x_true, initial_covariance(p)
    errs = []
    for k in range(100_000):
        u = math.sin(0.3 * k * H)
        z = (x_true[0] + rng.gauss(0.0, math.sqrt(r_pos)), x_true[1] + rng.gauss(0.0, math.sqrt(r_vel)),
             x_true[2] + rng.gauss(0.0, math.sqrt(r_acc)))
        for j, r in ((0, r_pos), (1, r_vel), (2, r_acc)):
            x, P = update_axis(x, P, j, z[j], r)
        if k >= 2000:     # after the start-up transient of P
            errs.append([a - b for a, b in zip(x, x_true)])
        x, P = predict_axis(x, P, H, u, Q, F)
        x_true = _true_step(x_true, H, u, L, rng, F)
    # P of the last posterior is the steady one (P does not depend on the data)
    x, P = update_axis(*update_axis(*update_axis(x, P, 0, 0.0, r_pos), 1, 0.0, r_vel), 2, 0.0, r_acc)
    sample = np.var(np.array(errs), axis=0)
    predicted = np.array([P[i * n + i] for i in range(n)])
    np.testing.assert_allclose(sample, predicted, rtol=0.10)


def _scalar_time_constant(q, r, h):
    """Time constant (s) of the random-walk estimate from a direct measurement alone: the
    steady scalar Riccati P- = (qh + sqrt((qh)^2 + 4 qh r)) / 2, K = P- / (P- + r)."""
    qh = q * h
    pm = 0.5 * (qh + math.sqrt(qh * qh + 4.0 * qh * r))
    k = pm / (pm + r)
    return -h / math.log(1.0 - k)


def test_a_step_disturbance_is_estimated_within_the_designed_time():
    """From the accelerometer alone the design gives tau_D; with pose and velocity as well
    the filter can only be faster: within 5 % of the step by 3 tau_D, and not before
    0.3 tau_D (it does not simply trust the accelerometer)."""
    p = EstimatorParams(**LAB_SIGMAS, q_dist=0.03)
    r_pos, r_vel, r_acc = noise_variances(p)
    tau_d = _scalar_time_constant(p.q_dist, r_acc, H)
    assert 0.05 < tau_d < 0.2          # the documented ~0.08 s at the lab's 5 ms
    Q = process_noise(p, H)
    x_true, x, P = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), initial_covariance(p)
    k_step, hit, early = 4000, None, None
    for k in range(k_step + int(5 * tau_d / H)):
        dist = 1.0 if k >= k_step else 0.0
        x_true = (x_true[0], x_true[1], dist)
        for j, r in ((0, r_pos), (1, r_vel), (2, r_acc)):
            x, P = update_axis(x, P, j, x_true[j], r)
        if k >= k_step:
            t = (k - k_step) * H
            if early is None and abs(x[2] - 1.0) < 0.05:
                early = t
            if hit is None and t >= 3.0 * tau_d:
                hit = abs(x[2] - 1.0)
        x, P = predict_axis(x, P, H, 0.0, Q)
        zero = [0.0] * 9
        x_true, _ = predict_axis(x_true, zero, H, 0.0, zero)
    assert hit < 0.05
    assert early > 0.3 * tau_d


def test_noise_free_measurements_of_the_model_give_the_true_state_exactly():
    p = EstimatorParams(**LAB_SIGMAS)
    est = PointEstimator(p)
    zero = [0.0] * 9
    truth = [(1.0, -0.5, 0.0), (2.0, 0.3, 0.0)]
    est.start((truth[0][0], truth[1][0]), (truth[0][1], truth[1][1]))
    worst = 0.0
    for k in range(2000):
        est.correct((truth[0][0], truth[1][0]), (truth[0][1], truth[1][1]), (0.0, 0.0), 0.5)
        for i in (0, 1):
            worst = max(worst, max(abs(a - b) for a, b in zip(est.x[i], truth[i])))
        u = (math.sin(0.01 * k), math.cos(0.02 * k))
        est.predict(H, u)
        truth = [predict_axis(truth[i], zero, H, u[i], zero)[0] for i in (0, 1)]
    assert worst < 1e-9


def test_with_perfect_sensors_and_no_disturbance_the_loop_estimates_the_truth():
    """Closed loop, ideal sensors, no slip or disturbance: P and its velocity as the plant
    has them; the disturbance estimate only the ZOH model error of a turning robot."""
    pl = Plant(PlantParams(x0=5.0, y0=-3.2, theta0=math.pi / 2, dist_on=0, slip_on=0))
    pl.reset(0.0)
    law = Asmc(AsmcParams(**EST_SET))
    ref = BUILTIN[CIRCLE]
    d = law.p.d
    worst_p = worst_d = 0.0
    for k in range(2000):
        t = k * H
        y = pl.outputs()
        tau = law.step(t, H, Measurement(*[y[i] for i in _IDX]), ref(t))
        for j in range(5):
            pl.step(t + j * 1e-3, 1e-3, tau[0], tau[1])
        if t >= 5.0:
            # after step() the filter holds its prediction for the next sample
            y = pl.outputs()
            th = y[OUTPUT_NAMES.index("theta_true")]
            px = y[OUTPUT_NAMES.index("x_true")] + d * math.cos(th)
            py = y[OUTPUT_NAMES.index("y_true")] + d * math.sin(th)
            worst_p = max(worst_p, math.hypot(law.source.est.position[0] - px, law.source.est.position[1] - py))
            worst_d = max(worst_d, math.hypot(*law.source.est.disturbance))
    assert worst_p < 1e-4
    assert worst_d < 0.05


def test_lead_term_reaches_the_desired_torque_through_the_known_lag():
    p = AsmcParams(estimator=2, motor_lag=0.03)     # no limit: the lead is not clamped
    est = PointEstimator(p)
    est.tau_a = (2.0, -1.0)
    c = est.lead((5.0, -4.0), H, 0.0)
    assert abs(c[0]) > 5.0                  # a lead: beyond the target, toward it
    est.advance_torque(c, H)
    assert est.tau_a == pytest.approx((5.0, -4.0), abs=1e-12)
    # lag_target 10 ms: one period of exp(-t / 10 ms) toward the target
    est.tau_a = (0.0, 0.0)
    est.advance_torque(est.lead((10.0, 0.0), H, 0.01), H)
    assert est.tau_a[0] == pytest.approx(10.0 * -math.expm1(-H / 0.01), rel=1e-12)


def test_the_controllers_torque_model_follows_the_plants_applied_torque():
    """Limit then lag, as the plant applies them (RK4 of the lag at 1 ms: ~(h/T)^4)."""
    pp = PlantParams(x0=5.0, y0=-3.2, theta0=math.pi / 2, tau_limit=20.0, motor_lag=0.03)
    pl = Plant(pp)
    pl.reset(0.0)
    law = Asmc(AsmcParams(**dict(EST_SET, motor_lag=0.03)))
    ref = BUILTIN[CIRCLE]
    worst, saturated = 0.0, 0
    for k in range(1000):
        t = k * H
        y = pl.outputs()
        tau = law.step(t, H, Measurement(*[y[i] for i in _IDX]), ref(t))
        saturated += max(abs(tau[0]), abs(tau[1])) >= 20.0
        for j in range(5):
            pl.step(t + j * 1e-3, 1e-3, tau[0], tau[1])
        ya = pl.outputs()
        applied = (ya[OUTPUT_NAMES.index("tau_applied_R")], ya[OUTPUT_NAMES.index("tau_applied_L")])
        worst = max(worst, abs(applied[0] - law.source.est.tau_a[0]), abs(applied[1] - law.source.est.tau_a[1]))
    assert saturated > 0                    # the limit was met, and modelled
    assert worst < 1e-5


def test_state_restore_mid_run_continues_bit_for_bit():
    s = scenarios.load("lab-circle")
    plant = dict(s.plant, motor_lag=0.03)
    ctrl = dict(EST_SET, trajectory=CIRCLE, motor_lag=0.03)
    pp = PlantParams.from_dict(plant)
    pl, law = Plant(pp), Asmc(AsmcParams.from_dict(ctrl))
    pl.reset(0.0)
    ref = BUILTIN[CIRCLE]

    def run(pl, law, k0, k1):
        out = []
        for k in range(k0, k1):
            t = k * H
            y = pl.outputs()
            tau = law.step(t, H, Measurement(*[y[i] for i in _IDX]), ref(t))
            out.append((tau, law.source.est.disturbance))
            for j in range(5):
                pl.step(t + j * 1e-3, 1e-3, tau[0], tau[1])
        return out
    run(pl, law, 0, 500)
    snap_law = json.loads(json.dumps(law.get_state()))
    snap_pl = json.loads(json.dumps(pl.get_state()))
    assert "est" in snap_law
    rest = run(pl, law, 500, 800)
    pl2, law2 = Plant(pp), Asmc(AsmcParams.from_dict(ctrl))
    pl2.reset(0.0)
    pl2.set_state(snap_pl)
    law2.set_state(snap_law)
    assert run(pl2, law2, 500, 800) == rest


@pytest.mark.parametrize("name, value", [("sigma_pose", -0.001), ("sigma_acc", float("nan")),
                                         ("q_dist", -1.0), ("sigma_vel", float("inf"))])
def test_bad_noise_parameters_are_refused_with_their_range(name, value):
    with pytest.raises(ValueError) as err:
        AsmcParams(estimator=2, **{name: value})
    assert str(err.value) == (f"AsmcParams: {name} = {value!r} is out of range: must be a finite number in "
                              f"[0.0, {'1000000000.0]' if name == 'q_dist' else 'inf)'}")


@pytest.mark.parametrize("values, names", [
    (dict(sigma_pose=0.0, sigma_theta=0.0), "sigma_pose and sigma_theta cannot both be 0"),
    (dict(sigma_vel=0.0, sigma_omega=0.0), "sigma_vel and sigma_omega cannot both be 0"),
    (dict(sigma_acc=0.0), "sigma_acc must be > 0, or est_acc = 0"),
    (dict(q_dist=0.0), "q_dist must be > 0"),
    (dict(dist_model=1, q_dist_rate=0.0), "q_dist_rate must be > 0"),
    (dict(sigma_dist0=0.0), "sigma_dist0 = 0.0"),
])
def test_a_covariance_that_is_not_positive_definite_is_refused(values, names):
    with pytest.raises(ValueError) as err:
        AsmcParams(estimator=1, **values)
    assert str(err.value).startswith("AsmcParams: covariance not positive definite: ")
    assert names in str(err.value)
    AsmcParams(estimator=0, **values)       # the paper's law does not use them
    if "sigma_acc" in values:
        AsmcParams(estimator=1, est_acc=0, **values)


def test_the_default_law_is_the_papers_and_ignores_the_estimator():
    a, b = Asmc(AsmcParams()), Asmc(AsmcParams(sigma_pose=0.5, q_dist=7.0, motor_lag=0.03))
    assert a.paper and b.paper
    assert "est" not in a.get_state()


@pytest.mark.slow
def test_fmu_loop_equals_the_inprocess_loop_with_the_estimator(fmu_dir):
    s = scenarios.load("lab-circle")
    s.plant["motor_lag"] = 0.03
    s.per_controller["asmc"] = dict(EST_SET, motor_lag=0.03)
    res = run_one(s, "asmc", step=1e-3, stop_time=3.0, fmu_dir=fmu_dir, out_dir=None, keep_arrays=True)
    assert res.status == "ok"
    ref = run_closed_loop("asmc", None, 3.0, 1e-3, plant=s.plant, ctrl=s.controller_params("asmc"),
                          controller_period=s.controller_period)
    for name in ("tau_R", "tau_L", "x_true", "y_true"):
        np.testing.assert_allclose(res.arrays[name], ref[name], rtol=0, atol=1e-9)


def _lag_mean_and_end(ta, u, T, h, n=20000):
    """The first-order lag tau' = (u - tau) / T from ta over h, by RK4 at h/n: (mean, end)."""
    tau, dt, area = ta, h / n, 0.0
    f = lambda x: (u - x) / T                              # noqa: E731
    for _ in range(n):
        k1 = f(tau)
        k2 = f(tau + 0.5 * dt * k1)
        k3 = f(tau + 0.5 * dt * k2)
        k4 = f(tau + dt * k3)
        new = tau + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        area += 0.5 * dt * (tau + new)                     # trapezoid: O(dt^2) over the period
        tau = new
    return area / h, tau


@pytest.mark.parametrize("T", [0.5, 0.02])
def test_applied_torque_mean_and_end_of_the_period_follow_the_clamped_command_through_the_lag(T):
    p = AsmcParams(estimator=2, motor_lag=T, tau_max=20.0)
    est = PointEstimator(p)
    est.tau_a = (1.0, -2.0)
    cmd, h = (30.0, 4.0), 0.01                  # the right wheel's command is clamped to 20
    mean = est.applied_mean(cmd, h)
    for i, (ta, u) in enumerate(((1.0, 20.0), (-2.0, 4.0))):
        m, end = _lag_mean_and_end(ta, u, T, h)
        assert mean[i] == pytest.approx(m, rel=1e-9, abs=1e-9)
    est.advance_torque(cmd, h)
    assert est.tau_a == pytest.approx((_lag_mean_and_end(1.0, 20.0, T, h)[1],
                                       _lag_mean_and_end(-2.0, 4.0, T, h)[1]), rel=1e-12)
    none = PointEstimator(AsmcParams(estimator=2, tau_max=20.0))        # no lag: the clamped command
    none.tau_a = (1.0, -2.0)
    assert none.applied_mean(cmd, h) == (20.0, 4.0)


def test_the_laws_filter_corrects_after_its_first_sample_and_reads_the_accelerometer_only_when_told():
    """From the second sample the filter is corrected (its position variance falls below the
    pose sensor's), not restarted; without the accelerometer its D variance stays larger."""
    m = Measurement(4.0, 1.0, 2.0, 0.1, 0.2, 0.3, 0.5, -0.4, 0.1, 5.0, 4.0)
    laws = {}
    for acc in (0, 1):
        law = Asmc(AsmcParams(**dict(EST_SET, est_acc=acc)))
        for k in range(5):
            law.step(k * H, H, m, BUILTIN[CIRCLE](k * H))
        laws[acc] = law
    r_pos = noise_variances(laws[1].p)[0]
    for law in laws.values():
        assert law.source.est.P[0][0] < 0.6 * r_pos and law.source.est.P[1][0] < 0.6 * r_pos
    assert laws[0].source.est.P[0][8] > 2.0 * laws[1].source.est.P[0][8]


def test_the_filter_starts_at_the_first_sample_and_reads_no_disturbance_on_the_nominal_plant():
    """The nominal plant (no slip, no tau_d), wheels turning unequally: the first sample
    starts the filter at the measured P (then one prediction); at the second the
    accelerometer, less the model of P's acceleration under the applied torque, reads 0."""
    pl = Plant(PlantParams(slip_on=0, dist_on=0, x0=1.0, y0=2.0, theta0=0.7))
    pl.reset(0.0)
    pl.set_state({"t": 0.0, "state": [1.0, 2.0, 0.7, 0.0, 0.0, 6.0, 3.0], "tau": [0.0, 0.0],
                  "impulse_done": True})
    law = Asmc(AsmcParams(estimator=1, **LAB_SIGMAS))
    r_pos = noise_variances(law.p)[0]
    for k in range(2):
        y = pl.outputs()
        m = Measurement(*[y[i] for i in _IDX])
        tau = law.step(k * H, H, m, BUILTIN[CIRCLE](k * H))
        if k == 0:
            d, c, s = 0.1, math.cos(0.7), math.sin(0.7)
            pm = (m.x + d * c, m.y + d * s)
            vm = (m.x_dot - d * s * m.theta_dot, m.y_dot + d * c * m.theta_dot)
            # started at (pm, vm), predicted over H: within H^2/2 |u| of pm + H vm
            assert law.source.est.position == pytest.approx((pm[0] + H * vm[0], pm[1] + H * vm[1]), abs=1e-3)
            assert law.source.est.P[0][0] >= r_pos and law.source.est.P[1][0] >= r_pos
        assert abs(m.theta_ddot) > 0.1 and abs(m.theta_dot) > 0.1   # the accelerometer's rotation terms act
        pl.step(k * H, H, *tau)
    # 1e-3: the model reads the estimated velocity of P, one prediction old; a sign slip in
    # the accelerometer's 2 d theta_ddot terms gives 2e-2
    assert law.source.est.disturbance == pytest.approx((0.0, 0.0), abs=3e-3)


def test_with_the_rigid_body_terms_the_nominal_plant_leaves_no_d2():
    """model_terms = 1 on the nominal plant (no slip, no tau_d): F holds every term of
    x2_dot, so D2 = zp_ddot + lambda x1_dot - (K + D - h M^-1 tau_a) - F is ~0."""
    pl = Plant(PlantParams(slip_on=0, dist_on=0, x0=1.0, y0=2.0, theta0=0.7))
    pl.set_state({"t": 0.0, "state": [1.0, 2.0, 0.7, 0.0, 0.0, 6.0, 3.0], "tau": [0.0, 0.0],
                  "impulse_done": True})
    law = Asmc(AsmcParams(estimator=1, model_terms=1, **LAB_SIGMAS))
    for k in range(3):
        y = pl.outputs()
        tau = law.step(k * H, H, Measurement(*[y[i] for i in _IDX]), BUILTIN[CIRCLE](k * H))
        pl.step(k * H, H, *tau)
    # 1e-2: the filter's one-prediction-old velocity of P; F, K and zp_ddot are ~1-10 m/s2
    assert law.d2_hat == pytest.approx((0.0, 0.0), abs=1e-2)


def test_with_the_rigid_body_terms_d2_is_minus_the_filters_disturbance():
    """model_terms = 1: F = zp_ddot + lambda x1_dot - K, so D2 = ... - K - D - F = -D, the
    filter's disturbance of P, exactly; here under a constant tau_d the filter has found."""
    pl = Plant(PlantParams(slip_on=0, dist_amp_R=0.0, dist_amp_L=0.0, x0=1.0, y0=2.0, theta0=0.7))
    law = Asmc(AsmcParams(estimator=1, model_terms=1, **LAB_SIGMAS))
    for k in range(40):
        y = pl.outputs()
        tau = law.step(k * H, H, Measurement(*[y[i] for i in _IDX]), BUILTIN[CIRCLE](k * H))
        D = law.source.est.disturbance          # the predict after the law leaves D as it was
        assert law.d2_hat == pytest.approx((-D[0], -D[1]), rel=1e-9, abs=1e-12)
        for j in range(5):
            pl.step(k * H + j * 1e-3, 1e-3, *tau)
    assert min(abs(D[0]), abs(D[1]), abs(D[0] - D[1])) > 0.05      # found, and not the same on both axes


# --- the law on the estimates, term by term (Asmc.step with the Kalman source) ------------------
#
# Every expected value below is computed from the equations, written out with numpy in
# _hand_estimated (the robot's matrices and the circle from tests/hand_models.py), never
# by the law's helpers.  The filter is started at the measured P (position and velocity)
# with est_acc = 0, so its correction moves nothing (innovation 0) and its state is the
# one given: P = p_m, v_P = v_m, D = EST_D.  Per docs/estimator.md and the docstring of
# Asmc.step with the Kalman source (controller/asmc_kalman.py):
#
#   x1 = z_P - p_P, x1_dot = z_P_dot - v_P, x2 = x1_dot + lambda x1                   (8)
#   a_P(tau) = J M^-1 (tau - B phi_dot) + omega dJ/dtheta phi_dot, phi_dot = J^-1 v_P  (3), item 9
#   x2_dot = z_P_ddot - (a_P(tau_a) + D) + lambda x1_dot    (the filter's acceleration of P)
#   D2 = z_P_ddot + lambda x1_dot - a_P(0) - D - F,  F = P x2 (item 11)
#   estimator = 2: xi1 = x1, xi2 = D1 = -lambda x1, xi2_dot = -lambda x1_dot (notes item 12)
#   estimator = 1: xi2_dot = -a2 tanh(b (xi1 - x1)) with the observer's state        (16)
#   s = x2_dot + k2 (x2 + xi2) + k1 x1 + xi2_dot                                      (19)
#   tau1 = -F - k2 (x2 + xi2) - k1 x1 - xi2_dot                                       (21)
#   tau_des = M h_w^-1 (tau1 + tau2 over the period), h_w = -J                  (20), item 16
#   lead: tau_c = tau_a + g (tau_des - tau_a), g = (1 - e^(-h/T_target)) / (1 - e^(-h/T))
#   then the slew limit on |tau| growth, the torque limit, and the applied mean of the lag.

import hand_models as hmod                                   # noqa: E402
from controller.asmc import SWITCH_EXPLICIT, SWITCH_IMPLICIT  # noqa: E402

EG = dict(d=0.12, lam=4.0, k1=7.0, k2=13.0, k3=200.0, alpha=60.0, mu=8.0, eps=3.0,
          a1=150.0, a2=3000.0, b_obs=0.7, est_acc=0, **LAB_SIGMAS)
EM = Measurement(x=2.9, y=3.95, theta=2.4, x_dot=-1.2, y_dot=0.95, theta_dot=0.35,
                 x_ddot=-0.2, y_ddot=-0.1, theta_ddot=0.05, phi_dot_R=10.0, phi_dot_L=8.0)
ET, EH = 3.0, 1e-3
EST_D = (0.7, -1.1)                  # the filter's disturbance of P, m/s2
EST_TAU_A = (2.0, -1.5)              # the applied torque as the filter knows it, N.m
EST_XI = dict(xi1=(0.035, 0.08), xi2=(-0.1, -0.3), tau2=(1.2, -0.8))


def _hand_estimated(o, xi1, xi2, tau2, tau_prev, h=EH, t=ET, m=EM):
    """Everything Asmc.step computes at one sample on the estimator, by hand (the header above)."""
    g = {**EG, **o}
    d, lam, k1, k2 = g["d"], g["lam"], g["k1"], g["k2"]
    th, w = m.theta, m.theta_dot
    pm, vm, _ = hmod.point_P(m, d)
    zp, zpd, zpdd = hmod.offset_reference(t, d)
    x1, x1d = zp - pm, zpd - vm
    x2 = x1d + lam * x1
    J = hmod.jacobian(th, d)
    hw = -J
    Bm = hmod.BETA * w * np.array([[0.0, 1.0], [-1.0, 0.0]])
    F = -hw @ np.linalg.solve(hmod.M, Bm @ np.linalg.inv(hw)) @ x2
    D = np.array(EST_D)
    ta = np.array(EST_TAU_A)
    D2 = zpdd + lam * x1d - hmod.a_P(th, w, vm, (0.0, 0.0), d) - D - F
    x2d = zpdd - (hmod.a_P(th, w, vm, ta, d) + D) + lam * x1d
    xi1, xi2 = np.array(xi1, float), np.array(xi2, float)
    if g.get("estimator") == 2:
        xi1, xi2, xi2d = x1, -lam * x1, -lam * x1d
    else:
        xi2d = -g["a2"] * np.tanh(g["b_obs"] * (xi1 - x1))
    s = x2d + k2 * (x2 + xi2) + k1 * x1 + xi2d
    tau1 = -F - k2 * (x2 + xi2) - k1 * x1 - xi2d
    K, alpha = g["eps"] + g["k3"] + g["mu"], g["alpha"]
    ea = math.exp(-alpha * h)
    gg = (1 - ea) * K / alpha
    tau2 = np.array(tau2, float)
    if g.get("switching", 0) == SWITCH_IMPLICIT:
        z = ea * tau2 + D2
        t2 = np.where(np.abs(z) <= gg, -D2, ea * tau2 - gg * np.sign(z))
        t2_next = t2
    else:
        frac = (1 - ea) / (alpha * h)
        t2 = frac * tau2 - K / alpha * (1 - frac) * np.sign(s)
        t2_next = ea * tau2 - gg * np.sign(s)
    tau_des = hmod.M @ np.linalg.solve(hw, tau1 + t2)
    T, lt = g.get("motor_lag", 0.0), g.get("lag_target", 0.0)
    tau_c = tau_des
    if T > 0 and lt < T:
        gl = (1.0 if lt <= 0 else 1 - math.exp(-h / lt)) / (1 - math.exp(-h / T))
        tau_c = ta + gl * (tau_des - ta)
    tau = tau_c.copy()
    rate = g.get("tau_rate_max", 0.0)
    if rate > 0:
        tau = np.array([hmod.slew(tau[i], tau_prev[i], rate * h) for i in (0, 1)])
    lim = g.get("tau_max", 0.0)
    if lim > 0:
        tau = np.clip(tau, -lim, lim)
    u = np.clip(tau, -lim, lim) if lim > 0 else tau
    tau_mean = u if T <= 0 else u + (ta - u) * (1 - math.exp(-h / T)) * T / h
    tau_a_next = u if T <= 0 else u + (ta - u) * math.exp(-h / T)
    if g.get("anti_windup") and np.any(tau != tau_c):
        t2_next = hw @ np.linalg.solve(hmod.M, tau_mean) - tau1
    # the filter's prediction over h with the known acceleration a_P(tau_mean) held
    acc = hmod.a_P(th, w, vm, tau_mean, d) + D
    est_p, est_v = pm + h * vm + 0.5 * h * h * acc, vm + h * acc
    return dict(x1=x1, x1d=x1d, x2=x2, x2d=x2d, D2=D2, xi1=xi1, xi2=xi2, s=s, tau1=tau1,
                tau_des=tau_des, tau_c=tau_c, tau=tau, t2_next=t2_next, tau_a_next=tau_a_next,
                est_p=est_p, est_v=est_v)


def _estimated_law(o, xi1, xi2, tau2, tau_prev):
    """An Asmc on the estimator past its first sample: the observer, tau2 and last torque given,
    the filter at the measured P with the disturbance EST_D and the applied torque EST_TAU_A."""
    law = Asmc(AsmcParams(**{**EG, **o}))
    pm, vm, _ = hmod.point_P(EM, EG["d"])
    st = law.get_state()
    st.update(started=True, xi1=list(xi1), xi2=list(xi2), tau2=list(tau2), tau=list(tau_prev))
    st["est"].update(started=True, tau_a=list(EST_TAU_A),
                     x=[[pm[0], vm[0], EST_D[0]], [pm[1], vm[1], EST_D[1]]])
    law.set_state(st)
    return law


def _check_step(o, tau_prev=(0.0, 0.0), state=EST_XI):
    law = _estimated_law(o, tau_prev=tau_prev, **state)
    e = _hand_estimated(o, tau_prev=tau_prev, **state)
    tau = law.step(ET, EH, EM, circle_ref(ET))
    # tolerances: rounding of terms of 1e1..1e3 (m/s2, N.m)
    assert np.array(law.x2_used) == pytest.approx(e["x2"], rel=1e-12, abs=1e-12)
    assert np.array(law.d2_hat) == pytest.approx(e["D2"], rel=1e-9, abs=1e-9)
    assert np.array([law.diag["s_1"], law.diag["s_2"]]) == pytest.approx(e["s"], rel=1e-9, abs=1e-9)
    assert np.array([law.diag["xi2_1"], law.diag["xi2_2"]]) == pytest.approx(e["xi2"], rel=1e-12, abs=1e-12)
    assert np.array(law.tau1) == pytest.approx(e["tau1"], rel=1e-9, abs=1e-9)
    assert np.array(tau) == pytest.approx(e["tau"], rel=1e-9, abs=1e-9)
    assert np.array(law.tau2) == pytest.approx(e["t2_next"], rel=1e-9, abs=1e-9)
    assert np.array(law.source.est.tau_a) == pytest.approx(e["tau_a_next"], rel=1e-12, abs=1e-12)
    assert np.array(law.source.est.position) == pytest.approx(e["est_p"], rel=1e-12, abs=1e-12)
    assert np.array(law.source.est.velocity) == pytest.approx(e["est_v"], rel=1e-12, abs=1e-12)
    return law, e, tau


def circle_ref(t):
    return BUILTIN[CIRCLE](t)


@pytest.mark.parametrize("switching", [SWITCH_EXPLICIT, SWITCH_IMPLICIT])
def test_estimated_law_with_d1_from_x1_is_eqs_19_to_22_by_hand(switching):
    """estimator = 2: the observer is replaced by D1 = -lambda x1 (notes item 12), so xi1 = x1,
    xi2 = -lambda x1 and xi2_dot = -lambda x1_dot; s, tau1, the torque and tau2 by hand, and
    the observer is not advanced (xi1, xi2 stay the values used)."""
    law, e, _ = _check_step(dict(estimator=2, switching=switching))
    assert np.array(law.xi1) == pytest.approx(e["x1"], rel=1e-12)
    assert np.array(law.xi2) == pytest.approx(-EG["lam"] * e["x1"], rel=1e-12)
    # the terms the test tells apart: s's x2_dot (the filter's acceleration) and xi2_dot are
    # of the size of s itself, and both components of every vector differ
    assert np.min(np.abs(e["x2d"])) > 0.5 and np.min(np.abs(EG["lam"] * e["x1d"])) > 0.1
    assert abs(e["s"][0] - e["s"][1]) > 1.0


@pytest.mark.parametrize("obs_ramp", [0, 1])
def test_estimated_law_with_observer_16_advances_it_held_or_on_the_ramp(obs_ramp):
    """estimator = 1: observer (16) on the filter's x1, x2, its xi2_dot in s and tau1; after the
    sample it is advanced over h by RK4, with x1, x2 held (obs_ramp = 0) or moving at the slopes
    x1_dot and x2_dot of the sample (obs_ramp = 1)."""
    o = dict(estimator=1, obs_ramp=obs_ramp)
    law, e, _ = _check_step(o)
    zero = np.zeros(2)
    slopes = (e["x1d"], e["x2d"]) if obs_ramp else (zero, zero)
    xi1, xi2 = hmod.observer_ramp({**EG, **o}, np.array(EST_XI["xi1"]), np.array(EST_XI["xi2"]),
                              e["x1"], e["x2"], *slopes, EH)
    assert np.array(law.xi1) == pytest.approx(xi1, rel=1e-12, abs=1e-15)
    assert np.array(law.xi2) == pytest.approx(xi2, rel=1e-12, abs=1e-15)
    # the ramp moves the observer by more than the tolerance: the two cases differ
    other = hmod.observer_ramp({**EG, **o}, np.array(EST_XI["xi1"]), np.array(EST_XI["xi2"]), e["x1"], e["x2"],
                           *((zero, zero) if obs_ramp else (e["x1d"], e["x2d"])), EH)
    assert np.min(np.abs(other[0] - xi1)) > 1e-9 and np.min(np.abs(other[1] - xi2)) > 1e-7


def test_estimated_law_leads_the_known_lag_and_limits_the_torques_growth():
    """motor_lag 50 ms, lag_target 20 ms: the command leads the lag (eq in the header); the
    slew limit 0.5 N.m/s (below 1: a limit of any size acts) then holds each wheel's growth to
    0.5 h from the last torque, which here is half the command on each wheel, with its sign."""
    o = dict(estimator=2, motor_lag=0.05, lag_target=0.02, tau_rate_max=0.5)
    tau_c = _hand_estimated(o, tau_prev=(0.0, 0.0), **EST_XI)["tau_c"]
    prev = (0.5 * tau_c[0], 0.25 * tau_c[1])
    law, e, tau = _check_step(o, tau_prev=prev)
    step = 0.5 * EH
    assert np.array(tau) == pytest.approx((prev[0] + math.copysign(step, prev[0]),
                                           prev[1] + math.copysign(step, prev[1])), rel=1e-12)
    # the lead is not the desired torque: the lag's own time constant is slower than the target
    assert np.min(np.abs(e["tau_c"] - e["tau_des"])) > 1.0


@pytest.mark.parametrize("anti_windup, tau_max", [(1, 2.0), (0, 2.0), (1, 0.0)])
def test_estimated_law_back_calculates_tau2_only_when_the_torque_is_limited(anti_windup, tau_max):
    """Under the torque limit with anti_windup = 1, tau2 becomes what the applied mean of the
    limited command achieves beyond tau1: h_w M^-1 tau_mean - tau1 (through the lag of 30 ms);
    without the limit, or without anti-windup, tau2 follows (22) (explicit switching)."""
    o = dict(estimator=2, motor_lag=0.03, tau_max=tau_max, anti_windup=anti_windup)
    law, e, tau = _check_step(o)
    limited = bool(np.any(e["tau"] != e["tau_c"]))
    assert limited == (tau_max > 0)
    ea = math.exp(-EG["alpha"] * EH)
    K = EG["eps"] + EG["k3"] + EG["mu"]
    by_22 = ea * np.array(EST_XI["tau2"]) - (1 - ea) * K / EG["alpha"] * np.sign(e["s"])
    if anti_windup and limited:
        assert np.min(np.abs(np.array(law.tau2) - by_22)) > 1e-3
    else:
        assert np.array(law.tau2) == pytest.approx(by_22, rel=1e-12)


def test_lead_is_the_desired_torque_when_the_target_is_not_faster_than_the_lag():
    """lag_target >= motor_lag: no lead (a slower target would need a lag, not a lead): the
    desired torque, to the bit, at lag_target = motor_lag and beyond; motor_lag = 0: always."""
    est = PointEstimator(AsmcParams(estimator=2, motor_lag=0.05))
    est.tau_a = (0.7, 1.9)
    want = (2.9, -0.3)
    # tau_a + 1.0 (want - tau_a) is not want in floats here: a lead of gain 1 would show
    assert 0.7 + (2.9 - 0.7) != 2.9 and 1.9 + (-0.3 - 1.9) != -0.3
    for target in (0.05, 0.1):
        assert est.lead(want, EH, target) == want
    assert est.lead(want, EH, 0.02) != want
    none = PointEstimator(AsmcParams(estimator=2))
    none.tau_a = (0.7, 1.9)
    assert none.lead(want, EH, 0.0) == want and none.lead(want, EH, 0.02) == want


# --- the filter's pieces by hand (Bar-Shalom, Li and Kirubarajan 2001, sec. 6.2) ----------------

from controller.estimator import chain_noise, check_covariances, is_positive_definite  # noqa: E402


def test_transition_is_the_integrator_chain_with_zeros_below_the_diagonal():
    h = 0.1
    assert transition(3, h) == pytest.approx([1.0, h, h * h / 2, 0.0, 1.0, h, 0.0, 0.0, 1.0], rel=1e-15)
    F4 = transition(4, h)
    assert F4[3] == pytest.approx(h ** 3 / 6, rel=1e-15)
    assert [F4[i * 4 + j] for i in range(4) for j in range(i)] == [0.0] * 6


@pytest.mark.parametrize("dist_model", [0, 1])
def test_process_noise_adds_each_chain_in_its_corner_by_hand(dist_model):
    """Q of (p, v, D[, D_dot]) over h: white acceleration q_acc on the (p, v) chain,
    white jerk q_dist on (p, v, D), and (dist_model = 1) q_dist_rate on all four; the
    chains overlap and add (sec. 6.2: Q_ij = q h^(a+b+1) / (a! b! (a+b+1)))."""
    qa, qd, qr, h = 0.3, 0.05, 2.0, 0.1
    p = EstimatorParams(q_acc=qa, q_dist=qd, q_dist_rate=qr, dist_model=dist_model)
    wna = np.array([[h ** 3 / 3, h ** 2 / 2], [h ** 2 / 2, h]])
    wnj = np.array([[h ** 5 / 20, h ** 4 / 8, h ** 3 / 6], [h ** 4 / 8, h ** 3 / 3, h ** 2 / 2],
                    [h ** 3 / 6, h ** 2 / 2, h]])
    n = 4 if dist_model else 3
    want = np.zeros((n, n))
    want[:2, :2] += qa * wna
    want[:3, :3] += qd * wnj
    if dist_model:
        want += qr * np.array([[h ** 7 / 252, h ** 6 / 72, h ** 5 / 30, h ** 4 / 24],
                               [h ** 6 / 72, h ** 5 / 20, h ** 4 / 8, h ** 3 / 6],
                               [h ** 5 / 30, h ** 4 / 8, h ** 3 / 3, h ** 2 / 2],
                               [h ** 4 / 24, h ** 3 / 6, h ** 2 / 2, h]])
    assert np.array(process_noise(p, h)).reshape(n, n) == pytest.approx(want, rel=1e-12, abs=0.0)
    assert chain_noise(2, 1.0, h) == pytest.approx(wna.ravel().tolist(), rel=1e-15)


def test_predict_axis_is_f_x_plus_g_u_and_f_p_f_transposed_plus_q():
    h, u = 0.1, 0.7
    x = (1.0, -0.5, 0.25)
    P = np.array([[0.4, 0.1, -0.05], [0.1, 0.3, 0.02], [-0.05, 0.02, 0.2]])
    Q = np.array([[1e-3, 2e-4, 3e-5], [2e-4, 5e-3, 4e-4], [3e-5, 4e-4, 6e-3]])
    F = np.array([[1.0, h, h * h / 2], [0.0, 1.0, h], [0.0, 0.0, 1.0]])
    G = np.array([h * h / 2, h, 0.0])
    xn, Pn = predict_axis(x, P.ravel().tolist(), h, u, Q.ravel().tolist())
    assert np.array(xn) == pytest.approx(F @ np.array(x) + G * u, rel=1e-15)
    assert np.array(Pn).reshape(3, 3) == pytest.approx(F @ P @ F.T + Q, rel=1e-14)


def test_the_integrated_disturbance_model_starts_and_predicts_four_states():
    """dist_model = 1: (p, v, D, D_dot) per axis; the start sets D = D_dot = 0 and a
    prediction carries D_dot into D (D_dot = D'), x+ = F x + G u with F of 4 states."""
    est = PointEstimator(EstimatorParams(dist_model=1))
    est.start((1.0, 2.0), (0.5, -0.25))
    assert est.x == [(1.0, 0.5, 0.0, 0.0), (2.0, -0.25, 0.0, 0.0)]
    est.x = [(1.0, 0.5, 0.4, 2.0), (2.0, -0.25, 0.0, -1.0)]
    h, u = 0.1, (0.3, 0.0)
    est.predict(h, u)
    for i, (p0, v0, D, R) in enumerate(((1.0, 0.5, 0.4, 2.0), (2.0, -0.25, 0.0, -1.0))):
        want = (p0 + h * v0 + h * h / 2 * (D + u[i]) + h ** 3 / 6 * R, v0 + h * (D + u[i]) + h * h / 2 * R,
                D + h * R, R)
        assert est.x[i] == pytest.approx(want, rel=1e-14)


def test_the_accelerometers_variance_holds_the_gyro_noise_of_the_centripetal_term():
    """r_acc = sigma_acc^2 (1 + d^2) + (2 d omega sigma_omega)^2: correct() weighs the D reading
    with the omega of the sample.  From the diagonal P0 the D update is scalar:
    P_DD+ = P_DD r / (P_DD + r), D+ = P_DD / (P_DD + r) z."""
    p = AsmcParams(estimator=1, **LAB_SIGMAS)
    d, om = p.d, 5.0
    r = p.sigma_acc ** 2 * (1 + d * d) + (2 * d * om * p.sigma_omega) ** 2
    assert (2 * d * om * p.sigma_omega) ** 2 > 1e-3 * r        # the term weighs
    est = PointEstimator(p)
    est.start((1.0, 2.0), (0.5, -0.25))
    est.correct((1.0, 2.0), (0.5, -0.25), (0.8, -0.6), om)
    P_DD = p.sigma_dist0 ** 2
    assert est.P[0][8] == pytest.approx(P_DD * r / (P_DD + r), rel=1e-12)
    assert est.disturbance == pytest.approx((P_DD / (P_DD + r) * 0.8, P_DD / (P_DD + r) * -0.6), rel=1e-12)


def test_the_torque_model_clamps_at_a_limit_below_one_newton_metre():
    est = PointEstimator(AsmcParams(estimator=2, tau_max=0.5))
    assert est.applied_mean((0.8, -0.9), EH) == (0.5, -0.5)
    est.advance_torque((0.8, 0.3), EH)
    assert est.tau_a == (0.5, 0.3)


def _spd_edge(n):
    """A = L L^T with a last pivot of 1e-2 (PD), and A minus 2e-4 at its last diagonal entry
    (last pivot 1e-4 - 2e-4 < 0: not PD); L's entries mixed in sign and size."""
    L = np.array([[1.5, 0.0, 0.0, 0.0], [-0.7, 0.8, 0.0, 0.0], [0.4, 1.3, 0.6, 0.0],
                  [-1.1, 0.5, -0.9, 0.01]])[:n, :n].copy()
    L[n - 1, n - 1] = 0.01
    A = L @ L.T
    B = A.copy()
    B[n - 1, n - 1] -= 2e-4
    return A.ravel().tolist(), B.ravel().tolist()


@pytest.mark.parametrize("n", [2, 3, 4])
def test_is_positive_definite_tells_a_matrix_from_one_just_past_the_edge(n):
    pd, not_pd = _spd_edge(n)
    assert is_positive_definite(pd) and not is_positive_definite(not_pd)
    # an indefinite one with a positive diagonal (only the off-diagonal terms tell)
    assert not is_positive_definite([1.0, -2.0, -2.0, 1.0]) and not is_positive_definite([1.0, 2.0, 2.0, 1.0])


def test_covariance_refusal_message_whole():
    """Every reason, joined by '; ', after the class's name: the message as the user reads it
    (the reasons' own words are checked one by one above)."""
    with pytest.raises(ValueError) as err:
        check_covariances(EstimatorParams(sigma_pose=0.0, sigma_theta=0.0, sigma_vel=0.0, sigma_omega=0.0,
                                          sigma_acc=0.0, q_dist=0.0, q_acc=0.0))
    assert str(err.value) == (
        "EstimatorParams: covariance not positive definite: "
        "the position variance sigma_pose^2 + d^2 sigma_theta^2 = 0.0 m2 is not positive "
        "(sigma_pose and sigma_theta cannot both be 0: a perfect pose leaves the filter nothing to weigh); "
        "the velocity variance sigma_vel^2 + d^2 sigma_omega^2 = 0.0 m2/s2 is not positive "
        "(sigma_vel and sigma_omega cannot both be 0); "
        "the acceleration variance sigma_acc^2 (1 + d^2) = 0.0 m2/s4 is not positive "
        "(sigma_acc must be > 0, or est_acc = 0); "
        "the process covariance Q with q_dist = 0.0, q_dist_rate = 1.0, q_acc = 0.0 is not positive definite "
        "(q_dist must be > 0: a disturbance state without process noise is never re-estimated)")
    # P0 holds the first measurement's variances as well (initial_covariance), refused above in
    # their own words: P0's own parameters are blamed when, and only when, they are a cause
    with pytest.raises(ValueError) as err:
        check_covariances(EstimatorParams(sigma_dist0=0.0, sigma_pose=0.0, sigma_theta=0.0))
    assert str(err.value) == (
        "EstimatorParams: covariance not positive definite: "
        "the position variance sigma_pose^2 + d^2 sigma_theta^2 = 0.0 m2 is not positive "
        "(sigma_pose and sigma_theta cannot both be 0: a perfect pose leaves the filter nothing to weigh); "
        "the initial covariance P0 with sigma_dist0 = 0.0, sigma_dist_rate0 = 5.0 is not positive definite "
        "(both must be > 0)")
    # sigma_dist_rate0 counts only with the integrated disturbance model's fourth state
    check_covariances(EstimatorParams(sigma_dist_rate0=0.0))
    with pytest.raises(ValueError, match=r"sigma_dist_rate0 = 0.0 is not positive definite"):
        check_covariances(EstimatorParams(dist_model=1, sigma_dist_rate0=0.0))
    # any positive prior will do, however small: variances of 0.25 N.m^2 and below pass
    check_covariances(EstimatorParams(dist_model=1, sigma_dist0=0.5, sigma_dist_rate0=1e-3))


def test_noise_variances_of_p_by_hand():
    """P = M + d [cos, sin]: r_pos = s_pose^2 + (d s_theta)^2, r_vel = s_vel^2 + (d s_omega)^2,
    r_acc = s_acc^2 (1 + d^2) + (2 d omega s_omega)^2; without a d (the filter's own
    parameters) the point is M itself."""
    kw = dict(sigma_pose=0.003, sigma_theta=0.02, sigma_vel=0.05, sigma_omega=0.4, sigma_acc=0.2)
    p = AsmcParams(estimator=1, d=0.5, **kw)
    assert noise_variances(p, 3.0) == pytest.approx((0.003 ** 2 + 0.01 ** 2, 0.05 ** 2 + 0.2 ** 2,
                                                     0.04 * 1.25 + 1.2 ** 2), rel=1e-12)
    assert noise_variances(EstimatorParams(**kw), 3.0) == pytest.approx((0.003 ** 2, 0.05 ** 2, 0.04), rel=1e-12)


def test_initial_covariance_of_the_integrated_disturbance_by_hand():
    p = EstimatorParams(dist_model=1, sigma_dist0=2.0, sigma_dist_rate0=3.0, **LAB_SIGMAS)
    r_pos, r_vel, _ = noise_variances(p)
    want = np.diag([r_pos, r_vel, 4.0, 9.0])
    assert np.array(initial_covariance(p)).reshape(4, 4) == pytest.approx(want, rel=1e-15)


def test_a_fresh_estimator_saves_the_zero_state_of_its_own_size():
    """Before the first sample (reset): not started, a zero state of 4 per axis with the
    integrated disturbance model, P0 = diag(R_pos, R_vel, sigma_dist0^2, sigma_dist_rate0^2)
    on both axes (d = 0 here: R_pos = sigma_pose^2, R_vel = sigma_vel^2) and no torque applied.
    This is the state an FMU saves when a host asks for it before its first step."""
    est = PointEstimator(EstimatorParams(dist_model=1, sigma_pose=0.003, sigma_vel=0.05,
                                         sigma_dist0=2.0, sigma_dist_rate0=0.5))
    p0 = [0.0] * 16
    for i, v in enumerate([0.003 ** 2, 0.05 ** 2, 4.0, 0.25]):
        p0[i * 4 + i] = v
    assert est.get_state() == {"started": False, "x": [[0.0] * 4, [0.0] * 4], "P": [p0, p0],
                               "tau_a": [0.0, 0.0]}


def test_an_estimator_on_parameters_without_motors_knows_no_lag_and_no_limit():
    """Bare EstimatorParams carry no motor_lag and no tau_max: the command leads nothing
    (lead returns tau_des) and the applied torque is the command, unclamped."""
    est = PointEstimator(EstimatorParams())
    assert est.lead((3.0, -2.0), 1e-3, 0.0) == (3.0, -2.0)
    assert est.applied_mean((250.0, -400.0), 1e-3) == (250.0, -400.0)


def test_bare_estimator_parameters_check_their_covariances():
    """EstimatorParams.check refuses what check_covariances refuses (a perfect pose sensor)."""
    with pytest.raises(ValueError, match="sigma_pose and sigma_theta cannot both be 0"):
        EstimatorParams(sigma_pose=0.0, sigma_theta=0.0).check()
    EstimatorParams().check()
