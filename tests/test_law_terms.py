"""The control laws term by term, inside ``step``, with every gain different from the others.

ASMC (controller/asmc.py), with the corrections of docs/paper-notes.md items 9-16:

    x1 = z_P - p_P,  x2 = x1_dot + lambda x1,  x2_dot = x1_ddot + lambda x1_dot        (8)
    xi2_dot = -a2 tanh(b (xi1 - x1)),  xi1_dot = xi2 - a1 (xi1 - x1) + x2               (16)
    s = x2_dot + k2 (x2 + xi2) + k1 x1 + xi2_dot                                         (19)
    tau1 = -P x2 - k2 (x2 + xi2) - k1 x1 - xi2_dot,  P = -h_w M^-1 B h_w^-1              (21)
    tau2_dot = -alpha tau2 - (eps + k3 + mu) sgn(s)                                      (22)
    tau = M h_w^-1 (tau1 + mean of tau2 over the period)                                 (20)

with h_w = -J, J the Jacobian of p_P = M + d [cos theta, sin theta] with respect to the
wheel speeds.  Every expected value is computed from these formulas and the circle of
eq (29) written out by hand in tests/hand_models.py, never by the law's helpers; the gains
are all distinct (k1 != k2 != lambda, a1 != a2, b != 1), so that a swapped gain or a
term taken from the wrong variable changes a number.

DOSM (controller/dosm.py): the Kanayama commands and the inner SMC
tau = M (v_d_dot + K_v s_v) + B v + K_s sgn(s_v), with v_d_dot checked against a
finite difference along the nominal error dynamics.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from controller.asmc import DERIV_FILTER, XI2_INIT_ZERO, Asmc, AsmcParams
from controller.common import Measurement
from controller.dosm import Dosm, DosmParams
from controller.reference import circle, figure_eight

import hand_models as hm
from hand_models import B_HALF, M, R, jacobian

H = 1e-3

GAINS = dict(d=0.12, lam=4.0, k1=7.0, k2=13.0, k3=200.0, alpha=60.0, mu=8.0, eps=3.0,
             a1=150.0, a2=3000.0, b_obs=0.7)
MEAS = Measurement(x=4.6, y=1.2, theta=1.9, x_dot=-0.3, y_dot=1.4, theta_dot=0.35,
                   x_ddot=-0.2, y_ddot=-0.1, theta_ddot=0.05, phi_dot_R=10.0, phi_dot_L=8.0)
T_S = 3.0
STATE = dict(xi1=(0.02, -0.05), xi2=(0.3, -0.4), tau2=(1.2, -0.8))


def expected_asmc(g, m, t, xi1, xi2, tau2, h=H, **kw):
    return hm.asmc(g, m, t, xi1, xi2, tau2, h, **kw)


def started_law(g=GAINS, state=STATE, **extra):
    """An ASMC past its first sample, with the observer and tau2 states given."""
    law = Asmc(AsmcParams(**g, **extra))
    st = law.get_state()
    st.update(started=True, xi1=list(state["xi1"]), xi2=list(state["xi2"]), tau2=list(state["tau2"]))
    law.set_state(st)
    return law


def test_gains_are_distinct():
    """Guard: the tests below only tell the terms apart because no two gains are equal."""
    vals = [GAINS[k] for k in ("lam", "k1", "k2", "a1", "a2")]
    assert len(set(vals)) == len(vals) and GAINS["b_obs"] != 1.0


def test_sliding_variable_is_eq19_with_the_observer_inside():
    law = started_law()
    tau = law.step(T_S, H, MEAS, circle(T_S))
    e = expected_asmc(GAINS, MEAS, T_S, **STATE)
    s = np.array([law.diag["s_1"], law.diag["s_2"]])
    assert s == pytest.approx(e["s"], abs=1e-9)  # |s| ~ 1e2 m/s2: rounding only
    # the observer term really matters here: without it s would differ by |xi2_dot| > 10
    assert np.min(np.abs(e["xi2d"])) > 10.0
    assert np.array(tau) == pytest.approx(e["tau"], abs=1e-9)  # eq (20)-(22), N.m


def test_torque_is_eq21_when_tau2_is_off():
    """eps = k3 = mu = 0 and tau2 = 0: tau = M h_w^-1 tau1 exactly, tau1 of eq (21)."""
    g = {**GAINS, "eps": 0.0, "k3": 0.0, "mu": 0.0}
    state = {**STATE, "tau2": (0.0, 0.0)}
    law = started_law(g, state)
    tau = np.array(law.step(T_S, H, MEAS, circle(T_S)))
    e = expected_asmc(g, MEAS, T_S, **state)
    assert e["tau2_mean"] == pytest.approx((0.0, 0.0), abs=0.0)
    tau1 = e["hw"] @ np.linalg.solve(M, tau)   # what the law used as tau1
    assert tau1 == pytest.approx(e["tau1"], abs=1e-9)  # rounding only
    # and term by term: removing each term of (21) moves tau1 by more than 1 m/s2
    terms = {"k2 (x2 + xi2)": g["k2"] * (e["x2"] + np.array(state["xi2"])),
             "k1 x1": g["k1"] * e["x1"], "xi2_dot": e["xi2d"]}
    for name, term in terms.items():
        assert np.max(np.abs(term)) > 1.0, name


DELTA = 1e-4


def _s_and_tau1(law_state=STATE, m=MEAS, g=GAINS):
    law = started_law({**g, "eps": 0.0, "k3": 0.0, "mu": 0.0}, {**law_state, "tau2": (0.0, 0.0)})
    tau = np.array(law.step(T_S, H, m, circle(T_S)))
    hw = -jacobian(m.theta, g["d"])
    return np.array([law.diag["s_1"], law.diag["s_2"]]), hw @ np.linalg.solve(M, tau)


def test_xi2_enters_s_and_tau1_through_k2():
    """ds/dxi2 = k2 I and dtau1/dxi2 = -k2 I: linear, so exact to rounding."""
    s0, t0 = _s_and_tau1()
    for i in (0, 1):
        xi2 = list(STATE["xi2"])
        xi2[i] += DELTA
        s1, t1 = _s_and_tau1({**STATE, "xi2": tuple(xi2)})
        unit = np.eye(2)[i]
        assert (s1 - s0) / DELTA == pytest.approx(GAINS["k2"] * unit, abs=1e-6)
        assert (t1 - t0) / DELTA == pytest.approx(-GAINS["k2"] * unit, abs=1e-6)


def test_xi1_enters_only_through_the_observer_rate_a2_tanh_b():
    """ds/dxi1 = dxi2_dot/dxi1 = -a2 b / cosh^2(b e1): the observer's a2 and b, not a1."""
    e = expected_asmc(GAINS, MEAS, T_S, **STATE)
    s0, t0 = _s_and_tau1()
    xi1 = np.array(STATE["xi1"])
    for i in (0, 1):
        shifted = xi1.copy()
        shifted[i] += DELTA
        s1, t1 = _s_and_tau1({**STATE, "xi1": tuple(shifted)})
        e1 = xi1 - e["x1"]
        exact = -GAINS["a2"] * (np.tanh(GAINS["b_obs"] * (e1 + DELTA * np.eye(2)[i]))
                                - np.tanh(GAINS["b_obs"] * e1))
        assert s1 - s0 == pytest.approx(exact, abs=1e-9)
        assert t1 - t0 == pytest.approx(-exact, abs=1e-9)  # xi2_dot is in tau1 with a minus
        assert abs(exact[i]) > 1e-3 * DELTA * GAINS["a2"]  # not a vanishing tanh slope


def test_velocity_enters_s_through_lambda_plus_k2_and_acceleration_with_unit_gain():
    """x1_dot = z_P_dot - p_P_dot: a change of the measured x_dot by delta changes x2 by
    -delta and x2_dot by -lambda delta, so s by -(lambda + k2) delta; x_ddot enters x2_dot
    (and s) with gain -1.  k1 does not appear: swapping k1 and k2 shows."""
    s0, _ = _s_and_tau1()
    lam, k2 = GAINS["lam"], GAINS["k2"]
    for field, i in (("x_dot", 0), ("y_dot", 1)):
        s1, _ = _s_and_tau1(m=MEAS._replace(**{field: getattr(MEAS, field) + DELTA}))
        assert (s1 - s0) / DELTA == pytest.approx(-(lam + k2) * np.eye(2)[i], abs=1e-6)
    for field, i in (("x_ddot", 0), ("y_ddot", 1)):
        s1, _ = _s_and_tau1(m=MEAS._replace(**{field: getattr(MEAS, field) + DELTA}))
        assert (s1 - s0) / DELTA == pytest.approx(-np.eye(2)[i], abs=1e-6)


def test_position_enters_s_through_k1_plus_lambda_k2_and_the_observer():
    """A change of the measured x by delta: x1 by -delta, x2 by -lambda delta, e1 by +delta:
    ds = -(k1 + lambda k2) delta - a2 (tanh(b (e1 + delta)) - tanh(b e1))."""
    e = expected_asmc(GAINS, MEAS, T_S, **STATE)
    s0, _ = _s_and_tau1()
    lam, k1, k2, a2, b = (GAINS[k] for k in ("lam", "k1", "k2", "a2", "b_obs"))
    e1 = np.array(STATE["xi1"]) - e["x1"]
    for field, i in (("x", 0), ("y", 1)):
        s1, _ = _s_and_tau1(m=MEAS._replace(**{field: getattr(MEAS, field) + DELTA}))
        unit = np.eye(2)[i]
        want = -(k1 + lam * k2) * DELTA * unit - a2 * (np.tanh(b * (e1 + DELTA * unit)) - np.tanh(b * e1))
        assert s1 - s0 == pytest.approx(want, abs=1e-9)


def test_tau2_mean_and_update_inside_step():
    """The torque uses the period's mean of the exact solution of (22), and tau2 is advanced
    to the end of the period; both with sgn(s) of this sample."""
    law = started_law()
    law.step(T_S, H, MEAS, circle(T_S))
    e = expected_asmc(GAINS, MEAS, T_S, **STATE)
    assert np.array(law.tau2) == pytest.approx(e["tau2_next"], abs=1e-12)
    # the mean differs from the start value by more than the test's tolerance
    assert np.min(np.abs(e["tau2_mean"] - np.array(STATE["tau2"]))) > 0.05
    # what the torque would be with tau2 held at its start value: clearly not the law's
    hw = e["hw"]
    start_value = M @ np.linalg.solve(hw, e["tau1"] + np.array(STATE["tau2"]))
    assert np.max(np.abs(start_value - e["tau"])) > 0.5


def test_diagnostics_are_the_values_used_at_the_sample():
    law = started_law()
    law.step(T_S, H, MEAS, circle(T_S))
    e = expected_asmc(GAINS, MEAS, T_S, **STATE)
    dg = law.diag
    z = hm.circle(T_S)[0]
    assert (dg["e_x"], dg["e_y"]) == pytest.approx((z[0] - MEAS.x, z[1] - MEAS.y), abs=1e-12)
    assert (dg["e_P_x"], dg["e_P_y"]) == pytest.approx(e["x1"], abs=1e-12)
    assert (dg["D1_1"], dg["D1_2"]) == pytest.approx(-GAINS["lam"] * e["x1"], abs=1e-12)
    assert (dg["xi1_1"], dg["xi1_2"]) == pytest.approx(STATE["xi1"], abs=0.0)  # before the advance
    assert (dg["xi2_1"], dg["xi2_2"]) == pytest.approx(STATE["xi2"], abs=0.0)
    assert (dg["tau2_1"], dg["tau2_2"]) == pytest.approx(STATE["tau2"], abs=0.0)


def test_observer_is_advanced_by_eq16_over_the_period():
    """After step: (xi1, xi2) is the solution of (16) over h with x1, x2 held, by RK4 (docs:
    'observer discretisation'); checked against RK4 by hand and against a fine integration."""
    law = started_law()
    law.step(T_S, H, MEAS, circle(T_S))
    e = expected_asmc(GAINS, MEAS, T_S, **STATE)
    z0 = np.concatenate((STATE["xi1"], STATE["xi2"]))

    def rk4(z, h):
        return np.concatenate(hm.observer_step(GAINS, z[:2], z[2:], e["x1"], e["x2"], h))
    got = np.concatenate((law.xi1, law.xi2))
    assert got == pytest.approx(rk4(z0, H), abs=1e-12)  # same method: rounding only
    fine = z0
    for _ in range(200):
        fine = rk4(fine, H / 200)
    # RK4 over one period against 200 substeps: 1.8e-5 measured (poles -16 and -134 1/s and
    # the tanh); a wrong stage weight or step gives errors of order h |z_dot| ~ 1e-2
    assert got == pytest.approx(fine, abs=1e-4)
    assert np.max(np.abs(got - z0)) > 1e-3  # the states really moved over the period


def test_first_sample_starts_the_observer_at_x1_and_minus_lambda_x1():
    """Notes item 12: xi1(0) = x1(0), xi2(0) = -lambda x1(0) (or 0 with xi2_init = 1)."""
    e = expected_asmc(GAINS, MEAS, T_S, **STATE)
    law = Asmc(AsmcParams(**GAINS))
    law.step(T_S, H, MEAS, circle(T_S))
    assert (law.diag["xi1_1"], law.diag["xi1_2"]) == pytest.approx(e["x1"], abs=1e-12)
    assert (law.diag["xi2_1"], law.diag["xi2_2"]) == pytest.approx(-GAINS["lam"] * e["x1"], abs=1e-12)
    law0 = Asmc(AsmcParams(**GAINS, xi2_init=XI2_INIT_ZERO))
    law0.step(T_S, H, MEAS, circle(T_S))
    assert (law0.diag["xi2_1"], law0.diag["xi2_2"]) == (0.0, 0.0)
    # the first sample starts tau2 at 0 and its s is eq (19) with these states
    e0 = expected_asmc(GAINS, MEAS, T_S, xi1=e["x1"], xi2=-GAINS["lam"] * e["x1"], tau2=(0.0, 0.0))
    assert (law.diag["s_1"], law.diag["s_2"]) == pytest.approx(e0["s"], abs=1e-9)
    assert (law.diag["tau2_1"], law.diag["tau2_2"]) == (0.0, 0.0)
    # reset() forgets it all: the next step is a first sample again
    law.reset()
    law.step(T_S, H, MEAS, circle(T_S))
    assert (law.diag["xi2_1"], law.diag["xi2_2"]) == pytest.approx(-GAINS["lam"] * e["x1"], abs=1e-12)


def test_filtered_derivatives_and_odometry_yaw_rate_with_deriv_source_1():
    """deriv_source = 1: P's velocity and acceleration come from the filter (advanced before
    use), omega from the wheel speeds, r (phi_dot_R - phi_dot_L)/(2b); not from the sensors."""
    law = started_law(deriv_source=DERIV_FILTER, t_filter=0.01)
    d = GAINS["d"]
    px, py = MEAS.x + d * math.cos(MEAS.theta), MEAS.y + d * math.sin(MEAS.theta)
    st = law.get_state()
    st["filt"] = [px - 0.01, py + 0.02, 0.4, -0.3, 0.2, 0.1]
    law.set_state(st)
    tau = law.step(T_S, H, MEAS, circle(T_S))
    vel, acc = law.source.filt[2:4], law.source.filt[4:6]
    assert abs(vel[0] - 0.4) > 1e-3  # the filter was advanced before use
    om = R * (MEAS.phi_dot_R - MEAS.phi_dot_L) / (2 * B_HALF)
    e = expected_asmc(GAINS, MEAS, T_S, **STATE, omega=om, vel=vel, acc=acc)
    assert (law.diag["s_1"], law.diag["s_2"]) == pytest.approx(e["s"], abs=1e-9)
    assert np.array(tau) == pytest.approx(e["tau"], abs=1e-9)
    assert om != MEAS.theta_dot  # the two yaw rates differ: 0.5 vs 0.35 rad/s


def test_first_sample_with_the_filter_starts_it_at_P_at_rest():
    law = Asmc(AsmcParams(**GAINS, deriv_source=DERIV_FILTER))
    law.step(T_S, H, MEAS, circle(T_S))
    d = GAINS["d"]
    want = (MEAS.x + d * math.cos(MEAS.theta), MEAS.y + d * math.sin(MEAS.theta), 0.0, 0.0, 0.0, 0.0)
    assert law.source.filt == pytest.approx(want, abs=1e-15)


def test_state_round_trip_continues_identically():
    a = started_law()
    a.step(T_S, H, MEAS, circle(T_S))
    b = Asmc(AsmcParams(**GAINS))
    b.set_state(a.get_state())
    m2 = MEAS._replace(x=MEAS.x + 0.01)
    assert b.step(T_S + H, H, m2, circle(T_S + H)) == a.step(T_S + H, H, m2, circle(T_S + H))
    assert b.get_state() == a.get_state()


# --- DOSM -------------------------------------------------------------------------------

DGAINS = dict(k_x=1.3, k_y=4.1, k_th=2.7, K_v=17.0, K_s=6.0)


@pytest.mark.parametrize("ref_fn, t", [(circle, 3.0), (figure_eight, 3.7), (figure_eight, 13.0)])
def test_dosm_inner_loop_is_the_smc_on_the_wheel_speed_commands(ref_fn, t):
    """tau = M (v_d_dot + K_v s_v) + B v + K_s sgn(s_v), s_v = v_d - phi_dot; v_d_dot is the
    derivative of the commands along the robot's own (odometry) motion, checked here by a
    central difference of the commands over +-1e-5 s."""
    g = DGAINS
    ref = ref_fn(t)
    x, y, th = ref[0] - 0.2, ref[1] + 0.15, 1.1 + (0.3 if ref_fn is circle else -2.0)
    vd, errs = hm.dosm_commands(x, y, th, ref_fn(t), g)  # the commands do not depend on phi_dot
    # wheel speeds off the commands by 0.8 and -0.6 rad/s: both s_v well away from 0
    m = Measurement(x=x, y=y, theta=th, x_dot=0.0, y_dot=0.0, theta_dot=0.0, x_ddot=0.0,
                    y_ddot=0.0, theta_ddot=0.0, phi_dot_R=vd[0] - 0.8, phi_dot_L=vd[1] + 0.6)
    law = Dosm(DosmParams(**g))
    tau = np.array(law.step(t, H, m, ref))
    want, vd2, _ = hm.dosm_torque(g, x, y, th, m.phi_dot_R, m.phi_dot_L, t, ref_fn)
    assert vd2 == pytest.approx(vd, abs=0.0)
    s_v = vd - np.array([m.phi_dot_R, m.phi_dot_L])
    assert (law.diag["phi_dot_R_cmd"], law.diag["phi_dot_L_cmd"]) == pytest.approx(vd, abs=1e-12)
    assert (law.diag["s_v_R"], law.diag["s_v_L"]) == pytest.approx(s_v, abs=1e-12)
    assert (law.diag["e_x_robot"], law.diag["e_y_robot"], law.diag["e_th"]) == pytest.approx(errs, abs=1e-12)
    assert (law.diag["e_x"], law.diag["e_y"]) == pytest.approx((0.2, -0.15), abs=1e-12)
    # central difference: dt^2 |vd'''| ~ 1e-10 plus rounding 1e-16 |vd| / dt ~ 1e-10 rad/s2
    assert tau == pytest.approx(want, abs=1e-6)
    # the feedforward M v_d_dot + B v is really exercised: > 0.05 N.m on both wheels
    ff = want - M @ (g["K_v"] * s_v) - g["K_s"] * np.sign(s_v)
    assert np.min(np.abs(ff)) > 0.05
    assert s_v == pytest.approx((0.8, -0.6), abs=1e-12)  # and so is the proportional one


def test_dosm_reads_only_odometry():
    """Changing the pose-rate sensors changes nothing: the DOSM is blind to slip."""
    ref = circle(3.0)
    m = Measurement(ref[0] - 0.2, ref[1] + 0.1, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 9.0, 6.5)
    a = Dosm(DosmParams(**DGAINS)).step(3.0, H, m, ref)
    m2 = m._replace(x_dot=3.0, y_dot=-1.0, theta_dot=2.0, x_ddot=5.0, y_ddot=1.0, theta_ddot=-4.0)
    assert Dosm(DosmParams(**DGAINS)).step(3.0, H, m2, ref) == a
