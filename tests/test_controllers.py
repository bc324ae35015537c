"""Unit tests of the ASMC (eqs (6)-(26), notes items 9-17) and the DOSM cascade (item 19)."""
from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from controller.asmc import DERIV_FILTER, Asmc, AsmcParams
from controller.common import Measurement, saturate, sgn, tracking_error
from controller.dosm import Dosm, DosmParams, kinematic_errors, lyapunov
from controller.reference import circle, figure_eight, heading, line, trifolium, trifolium_printed

R, B = 0.15, 0.3  # paper wheel radius and half-track, m


def measurement(ref, e_x=0.0, e_y=0.0, e_th=0.0, vscale=1.0):
    """A robot whose Kanayama errors to ``ref`` are (e_x, e_y, e_th) (robot frame), moving with
    the reference's velocity scaled by ``vscale`` and its heading rate (sensors exact)."""
    th_r, thd, thdd, v_r = heading(ref)
    th = th_r - e_th
    c, s = math.cos(th), math.sin(th)
    x = ref[0] - (c * e_x - s * e_y)
    y = ref[1] - (s * e_x + c * e_y)
    w_R, w_L = (v_r + B * thd) / R, (v_r - B * thd) / R
    return Measurement(x, y, th, vscale * ref[2], vscale * ref[3], thd, ref[4], ref[5], thdd,
                       vscale * w_R, vscale * w_L)


REFS = [(circle, 3.0), (trifolium, 7.0), (trifolium, 15.0), (figure_eight, 11.0), (line, 2.0),
        (trifolium_printed, 15.0)]  # the last one is a cusp: zero reference speed
CONTROLLERS = [Asmc, Dosm]


# --- helpers of controller/common.py --------------------------------------------------------

def test_sgn_and_saturate():
    assert (sgn(2.0), sgn(-1e-300), sgn(0.0)) == (1.0, -1.0, 0.0)
    assert saturate((30.0, -40.0), 25.0) == (25.0, -25.0)
    assert saturate((30.0, -40.0), 0.0) == (30.0, -40.0)  # 0 = no limit


@pytest.mark.parametrize("law", [Asmc(AsmcParams(tau_max=5.0)), Dosm(DosmParams(tau_max=5.0))])
def test_torque_limit_is_applied(law):
    ref = circle(1.0)
    tau = law.step(1.0, 1e-3, measurement(ref, 2.0, -1.0, 0.5), ref)
    assert max(abs(tau[0]), abs(tau[1])) == pytest.approx(5.0, abs=1e-12)  # clamped exactly


# --- torques finite on a grid that includes zero tracking error (notes item 9) -------------

GRID_POS = (-3.0, -0.5, 0.0, 1e-9, 0.5, 3.0)
GRID_TH = (-math.pi + 0.01, -1.0, 0.0, 1e-9, 1.0, math.pi)


@pytest.mark.parametrize("law_cls", CONTROLLERS)
@pytest.mark.parametrize("fn, t", REFS)
def test_torques_finite_on_error_grid(law_cls, fn, t):
    ref = fn(t)
    worst = 0.0
    for ex, ey, eth in itertools.product(GRID_POS, GRID_POS, GRID_TH):
        for vscale in (1.0, 0.0, 2.0):
            law = law_cls()
            tau = law.step(t, 1e-3, measurement(ref, ex, ey, eth, vscale), ref)
            assert all(math.isfinite(q) for q in tau)
            worst = max(worst, abs(tau[0]), abs(tau[1]))
    # 3 m errors give a few hundred N.m; the paper-literal h^-1 reached 2e6 N.m (notes item 9)
    assert worst < 1e4


@pytest.mark.parametrize("law_cls", CONTROLLERS)
@pytest.mark.parametrize("fn, t", REFS)
def test_torque_bounded_and_lipschitz_near_zero_error(law_cls, fn, t):
    """At and near perfect tracking the law is regular: no 1/e_p1 blow-up (notes item 9)."""
    ref = fn(t)
    for direction in ((1, 0, 0), (0, 1, 0), (0, 0, 1), (1, -1, 1)):
        taus = []
        for eps in (0.0, 1e-9, 1e-6, 2e-6):
            tau = law_cls().step(t, 1e-3, measurement(ref, *(eps * d for d in direction)), ref)
            taus.append(np.array(tau))
            # relay (ASMC: E^-1 (eps+k3+mu)/alpha (1 - frac) ~ 5 N.m; DOSM: K_s = 10 N.m) plus
            # feedforward of about 1 N.m: 20 N.m bounds it; a singular law gives ~1/eps
            assert np.max(np.abs(tau)) < 20.0
        # between 1e-6 and 2e-6 m the sign of the sliding variables does not change, so the
        # torque is smooth: Lipschitz constant ~200 N.m/m measured, 1e3 allowed
        assert np.max(np.abs(taus[3] - taus[2])) <= 1e3 * 1e-6


# --- the offset-point input matrix h_w (notes item 9) ------------------------------------

@pytest.mark.parametrize("theta", np.linspace(-math.pi, math.pi, 13))
def test_offset_point_input_matrix_is_never_singular(theta):
    law = Asmc()
    c, s = math.cos(theta), math.sin(theta)
    H = np.array(law.model.h(c, s)).reshape(2, 2)
    Hinv = np.array(law.model.h_inverse(c, s)).reshape(2, 2)
    d = law.p.d
    assert np.linalg.det(H) == pytest.approx(-d * R ** 2 / (2 * B), rel=1e-12)  # constant, rounding
    assert H @ Hinv == pytest.approx(np.eye(2), abs=1e-12)  # closed-form inverse, rounding only


@pytest.mark.parametrize("theta", [0.0, 0.7, 2.5, -1.9])
def test_offset_point_input_matrix_matches_kinematics(theta):
    """Without slip, d/dt p_P = -h_w v for p_P = M + d [cos, sin] and eqs (1)-(2)."""
    law = Asmc()
    d = law.p.d
    wR, wL = 3.0, -1.0
    v = R * (wR + wL) / 2
    om = R * (wR - wL) / (2 * B)
    pdot = (v * math.cos(theta) - d * om * math.sin(theta), v * math.sin(theta) + d * om * math.cos(theta))
    H = np.array(law.model.h(math.cos(theta), math.sin(theta))).reshape(2, 2)
    assert -H @ np.array([wR, wL]) == pytest.approx(pdot, abs=1e-12)  # same kinematics, rounding


# --- observer (16): xi2 -> D1 at the designed rate (notes item 13) -------------------------

@pytest.mark.parametrize("D1", [(0.5, -0.8), (-0.05, 0.02)])
def test_observer_estimate_converges_to_constant_D1_at_designed_rate(D1):
    law = Asmc()  # a1 = 200, a2 = 1e4, b_obs = 1: s^2 + a1 s + a2 b = (s + 100)^2
    h = 1e-3
    x1 = (0.3, -0.2)                 # held constant: x1_dot = 0
    x2 = (-D1[0], -D1[1])            # so that x1_dot - x2 = D1
    law.xi1, law.xi2 = x1, (0.0, 0.0)
    ed0 = np.array(D1)
    for k in range(1, 101):
        law.xi1, law.xi2 = law.d1.advance(h, law.xi1, law.xi2, x1, (0.0, 0.0), x2, (0.0, 0.0))
        t = k * h
        ed = ed0 - np.array(law.xi2)
        # linearised error dynamics, e1(0) = 0: e_d(t) = e_d(0) (1 + 100 t) exp(-100 t).
        # RK4 at a1 h = 0.2 and tanh(b e1) with |e1| <= 3e-3 stay within 1e-3 of it; 1 % allowed
        want = ed0 * (1 + 100 * t) * math.exp(-100 * t)
        assert ed == pytest.approx(want, rel=1e-2, abs=1e-12)
    ratio = np.abs(ed) / np.abs(ed0)
    designed = 11.0 * math.exp(-10.0)  # (1 + 100*0.1) exp(-100*0.1) = 5.0e-4
    assert np.all(ratio <= 1.05 * designed)   # converges at least as fast as designed (5 % margin)
    assert np.all(ratio >= 0.5 * designed)    # and not much faster than designed
    assert law.xi1 == pytest.approx(x1, abs=1e-5)  # xi1 -> x1; e1 ~ ed0 t e^{-100 t} = 4e-6 at 0.1 s


def test_observer_rate_follows_its_gains():
    """Guard: with a1 = 20, a2 = 100 (poles at -10) the same 0.1 s leaves most of the error."""
    law = Asmc(AsmcParams(a1=20.0, a2=100.0))
    law.xi1, law.xi2 = (0.0, 0.0), (0.0, 0.0)
    for _ in range(100):
        law.xi1, law.xi2 = law.d1.advance(1e-3, law.xi1, law.xi2, (0.0, 0.0), (0.0, 0.0), (-0.5, 0.0), (0.0, 0.0))
    # e_d(0.1)/e_d(0) = (1 + 10*0.1) exp(-1) = 0.736
    assert (0.5 - law.xi2[0]) / 0.5 == pytest.approx(2 * math.exp(-1), rel=1e-2)  # RK4 at a1 h=0.02


# --- reaching law (22): V = s^T s / 2 decreases off the surface ----------------------------

def D2(t):
    """A bounded, slowly varying disturbance: |D2| <= 4 < (eps+k3+mu)/alpha = 5, |D2_dot| < eps."""
    return (3.0 + math.sin(2 * t), -2.5 + 0.8 * math.cos(3 * t))


def simulate_reaching(params: AsmcParams, h: float, T: float):
    law = Asmc(params)
    law.tau2 = (0.0, 0.0)
    ts, ss = [], []
    for k in range(int(round(T / h))):
        t = k * h
        d = D2(t)
        s = (law.tau2[0] + d[0], law.tau2[1] + d[1])  # eq (24): s = tau2 + D2
        ts.append(t)
        ss.append(s)
        law.tau2 = law.switching.tau2(h, s, s, law.tau2)[1]  # (22) exactly over h with sgn(s) held
    return np.array(ts), np.array(ss)


def test_reaching_law_decreases_V_until_near_the_surface():
    p = AsmcParams()
    h = 1e-4
    K, alpha = p.eps + p.k3 + p.mu, p.alpha
    t, s = simulate_reaching(p, h, 2.0)
    V = 0.5 * np.sum(s ** 2, axis=1)
    # per-step change of s near the surface: h (K + alpha |tau2| + |D2_dot|) <= h (500+500+3)
    band = h * (K + alpha * K / alpha + 3.0)
    margin = K - alpha * 4.0   # K - alpha sup|D2| = 100 m/s3
    for i in range(2):
        si = np.abs(s[:, i])
        first_in = int(np.argmax(si <= band))
        assert si[first_in] <= band  # the surface is reached
        # strictly decreasing in |s_i| (hence in V's component) every step until then
        assert np.all(np.diff(si[:first_in + 1]) < 0)
        # reaching time bound from s_dot <= -alpha s - margin: ln(1 + alpha |s0| / margin) / alpha
        t_bound = math.log(1 + alpha * si[0] / margin) / alpha
        assert t[first_in] <= t_bound + h  # one sample of slack
        # then held: |s_i| stays within one step's change of zero
        assert np.max(si[first_in:]) <= band
    assert V[0] > 5.0  # it started well off the surface (s0 = (3, -1.7))
    assert np.max(V[t >= 0.02]) <= band ** 2  # both components within the band: V <= band^2


def test_reaching_fails_when_gain_below_disturbance():
    """Guard: with k3 = 0, (eps+k3+mu)/alpha = 0.15 < |D2| and the surface is never reached."""
    t, s = simulate_reaching(AsmcParams(k3=0.0), 1e-4, 2.0)
    # s settles near D2 - 0.15 sgn: |s_1| >= 2 - 0.15, |s_2| >= 1.7 - 0.15 (minus one step's change)
    assert np.min(np.abs(s[:, 0])) > 1.5
    assert np.min(np.abs(s[:, 1])) > 1.0


def test_tau2_update_and_mean_are_the_exact_solution_of_22():
    p = AsmcParams()
    K, alpha, h = p.eps + p.k3 + p.mu, p.alpha, 1e-3
    law = Asmc(p)
    law.tau2 = (1.5, -0.7)
    sv = (2.0, -3.0)
    mean, _ = law.switching.tau2(h, sv, sv, law.tau2)
    # fine closed-form samples of tau2(t) = -K/alpha sgn + (tau2_0 + K/alpha sgn) e^{-alpha t}
    ts = np.linspace(0.0, h, 20001)
    for i, t20 in enumerate((1.5, -0.7)):
        sg = sgn(sv[i])
        traj = -K / alpha * sg + (t20 + K / alpha * sg) * np.exp(-alpha * ts)
        assert mean[i] == pytest.approx(np.trapezoid(traj, ts) / h, abs=1e-9)  # trapezoid h^2 error
        law2 = Asmc(p)
        law2.tau2 = (1.5, -0.7)
        law2.tau2 = law2.switching.tau2(h, sv, sv, law2.tau2)[1]
        assert law2.tau2[i] == pytest.approx(traj[-1], abs=1e-12)  # exact exponential, rounding


# --- the derivative filter (deriv_source = 1) ---------------------------------------------

def test_derivative_filter_is_exact_for_a_held_input():
    p = AsmcParams(deriv_source=DERIV_FILTER, t_filter=0.005)
    filt = Asmc(p).source
    filt.filt = (0.0,) * 6
    wf, h = 1.0 / p.t_filter, 1e-3
    u = (1.0, -2.0)
    for k in range(1, 31):
        filt.advance_filter(u[0], u[1], h, False)
        t = k * h
        e = math.exp(-wf * t)
        for i in range(2):
            # critically damped step response: y = u (1 - (1 + wf t) e), y' = u wf^2 t e
            y = u[i] * (1 - (1 + wf * t) * e)
            v = u[i] * wf * wf * t * e
            a = wf * wf * (u[i] - y) - 2 * wf * v
            assert filt.filt[i] == pytest.approx(y, abs=1e-12)  # closed form, rounding only
            assert filt.filt[2 + i] == pytest.approx(v, abs=1e-9)  # rounding of wf^2 = 4e4 terms
            assert filt.filt[4 + i] == pytest.approx(a, abs=1e-6)  # rounding of wf^2 * (u - y)


# --- DOSM: kinematic Lyapunov function decreases under perfect velocity tracking ------------

def test_kinematic_errors_recover_the_constructed_errors():
    ref = trifolium(4.0)
    for ex, ey, eth in [(0.3, -0.2, 0.4), (-1.0, 2.0, -2.9), (0.0, 0.0, 0.0)]:
        got = kinematic_errors(measurement(ref, ex, ey, eth), ref)
        assert got == pytest.approx((ex, ey, eth), abs=1e-12)  # exact inverse, rounding only


def test_lyapunov_is_positive_definite():
    assert lyapunov(0.0, 0.0, 0.0, 5.0) == 0.0
    for e in [(1e-3, 0, 0), (0, -1e-3, 0), (0, 0, 1e-3), (1, 1, math.pi)]:
        assert lyapunov(*e, 5.0) > 0.0
    # (1 - cos pi)/k_y = 2/5 plus (1 + 1)/2
    assert lyapunov(1, 1, math.pi, 5.0) == pytest.approx(1.4, rel=1e-12)  # rounding only


@pytest.mark.parametrize("fn, t", [(circle, 3.0), (trifolium, 7.0), (figure_eight, 11.0), (line, 5.0)])
def test_dosm_kinematic_lyapunov_decreases(fn, t):
    law = Dosm()
    p = law.p
    ref = fn(t)
    th_r, w_r, _, v_r = heading(ref)
    assert v_r > 0.1  # Kanayama's law needs a moving reference
    delta = 1e-6
    n_neg = 0
    for ex, ey, eth in itertools.product((-2.0, -0.3, 0.0, 0.3, 2.0), (-2.0, -0.3, 0.0, 0.3, 2.0),
                                         (-3.0, -1.0, -0.2, 0.0, 0.2, 1.0, 3.0)):
        law.step(t, 1e-3, measurement(ref, ex, ey, eth), ref)
        vdR, vdL = law.diag["phi_dot_R_cmd"], law.diag["phi_dot_L_cmd"]
        v = R * (vdR + vdL) / 2           # perfect velocity tracking: v = v_c, w = w_c
        w = R * (vdR - vdL) / (2 * B)
        # Kanayama error dynamics
        f = np.array([w * ey - v + v_r * math.cos(eth), -w * ex + v_r * math.sin(eth), w_r - w])
        e = np.array([ex, ey, eth])
        Vp = lyapunov(*(e + delta * f), p.k_y)
        Vm = lyapunov(*(e - delta * f), p.k_y)
        V_dot = (Vp - Vm) / (2 * delta)
        analytic = -p.k_x * ex ** 2 - v_r * p.k_th * math.sin(eth) ** 2 / p.k_y
        # central difference: delta^2 |f|^2 |V'''| ~ 1e-10 and rounding eps |V| / delta ~ 1e-9
        assert V_dot <= 1e-7
        assert V_dot == pytest.approx(analytic, abs=1e-7)
        n_neg += V_dot < -1e-3
    assert n_neg > 100  # strictly decreasing on most of the grid (not vacuously zero)


def test_tracking_error_is_reference_minus_M():
    m = measurement(circle(0.0), 0.0, 0.0, 0.0)._replace(x=4.0, y=1.0)
    assert tracking_error(m, circle(0.0)) == pytest.approx((1.0, -1.0), abs=1e-15)  # 5-4, 0-1
