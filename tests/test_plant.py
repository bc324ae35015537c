"""Unit tests of the plant: parameters, eq (3) matrices, disturbance (27), slips (28), RK4."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import plant.robot as robot
from plant.robot import WmrParams, coriolis_gain, mass_matrix, slip_gains
from plant.wmr import (OUTPUT_NAMES, ONSET_DROP, ONSET_IMPULSE, ONSET_SMOOTH, Plant,
                       PlantParams, WmrModel, disturbance, rk4_step, slips)

# Paper section 4 values, written out again so the hand computations do not read the code.
mG, mw, Iw, ID, IG, b, r, a = 10.0, 2.0, 0.1, 0.05, 4.0, 0.3, 0.15, 0.2

QUIET = dict(dist_on=0, slip_on=0)
IDX = {n: i for i, n in enumerate(OUTPUT_NAMES)}


def simulate(p: PlantParams, t_end: float, h: float, tau=(0.0, 0.0), t0: float = 0.0,
             record=None):
    """Step a fresh plant from t0 to t_end with constant torques; optionally record outputs."""
    pl = Plant(p)
    pl.reset(t0)
    n = int(round((t_end - t0) / h))
    rows = {}
    for k in range(n):
        t = t0 + k * h
        if record is not None and any(abs(t - tr) < 0.5 * h for tr in record):
            rows[round(t, 9)] = (pl.outputs(), pl.state)
        pl.step(t, h, tau[0], tau[1])
    return pl, rows


# --- eq (3) matrices ----------------------------------------------------------------------

def hand_m11(wheel_factor: float) -> float:
    """m11 of eq (3) with a^2 in the m_G term (notes item 2); wheel_factor 2 printed, 1 derived."""
    return (mG * (r ** 2 / 4 + a ** 2 * r ** 2 / (4 * b ** 2)) + r ** 2 / (4 * b ** 2) * (IG + 2 * ID)
            + wheel_factor * mw * r ** 2 + Iw)


def test_mass_matrix_printed_matches_hand_computation():
    m11, m12 = mass_matrix(WmrParams())
    # by hand: 10*(0.005625+0.0025) + 0.0625*4.1 + 2*2*0.0225 + 0.1 = 0.5275
    assert m11 == pytest.approx(hand_m11(2.0), rel=1e-12)  # same formula, float rounding only
    assert m11 == pytest.approx(0.5275, rel=1e-12)  # literal hand value, float rounding only
    # m12 = 10*(0.005625-0.0025) - 0.0625*4.1 = -0.225
    hand_m12 = mG * (r ** 2 / 4 - a ** 2 * r ** 2 / (4 * b ** 2)) - r ** 2 / (4 * b ** 2) * (IG + 2 * ID)
    assert m12 == pytest.approx(hand_m12, rel=1e-12)  # float rounding only
    assert m12 == pytest.approx(-0.225, rel=1e-12)  # literal hand value, float rounding only


def test_mass_matrix_derived_wheel_term():
    m11, m12 = mass_matrix(WmrParams(m11_wheel_term=robot.M11_WHEEL_DERIVED))
    assert m11 == pytest.approx(hand_m11(1.0), rel=1e-12)  # float rounding only
    assert m11 == pytest.approx(0.4825, rel=1e-12)  # 0.5275 - m_w r^2 = 0.5275 - 0.045
    assert m12 == pytest.approx(-0.225, rel=1e-12)  # m12 has no wheel-mass term


def test_coriolis_and_slip_gains_match_hand_computation():
    p = WmrParams()
    # B = m_G a r^2/(2b) omega [[0,1],[-1,0]] (notes item 3): 10*0.2*0.0225/0.6
    assert coriolis_gain(p) == pytest.approx(0.075, rel=1e-12)  # float rounding only
    q1, q2, c, g = slip_gains(p)
    k = mG * r / 4
    assert q1 == pytest.approx(k * (1 + a ** 2 / b ** 2) + r / (4 * b ** 2) * (IG + 2 * ID), rel=1e-12)  # rounding
    assert q2 == pytest.approx(k * (1 - a ** 2 / b ** 2) - r / (4 * b ** 2) * (IG + 2 * ID), rel=1e-12)  # rounding
    assert q2 == pytest.approx(mass_matrix(p)[1] / r, rel=1e-12)  # notes item 4: Q2 = m12 / r exactly
    assert c == pytest.approx(mG * r / 2, rel=1e-12)  # printed C, float rounding only
    assert g == pytest.approx(mG * a * r / (2 * b), rel=1e-12)  # G of eq (3), float rounding only
    c_derived = slip_gains(WmrParams(c_term=robot.C_DERIVED))[2]
    assert c_derived == pytest.approx(-(mG + 2 * mw) * r / 2, rel=1e-12)  # notes item 5, rounding only


pos = st.floats(min_value=1e-2, max_value=1e2, allow_nan=False, allow_infinity=False)


@settings(max_examples=200, deadline=None)
@given(m_G=pos, m_w=pos, I_w=pos, I_D=pos, I_G=pos, b_=pos, r_=pos,
       a_=st.floats(min_value=0.0, max_value=1e2), wheel=st.sampled_from([0, 1]))
def test_mass_matrix_is_positive_definite_for_any_positive_parameters(m_G, m_w, I_w, I_D, I_G, b_, r_,
                                                                      a_, wheel):
    """m11 +- m12 are sums of positive terms, so WmrParams.check can only fire on overflow."""
    p = WmrParams(m_G=m_G, m_w=m_w, I_w=I_w, I_D=I_D, I_G=I_G, b=b_, r=r_, a=a_, m11_wheel_term=wheel)
    m11, m12 = mass_matrix(p)
    kw = (2.0 if wheel == 0 else 1.0) * m_w * r_ ** 2
    plus = m_G * r_ ** 2 / 2 + kw + I_w
    minus = m_G * a_ ** 2 * r_ ** 2 / (2 * b_ ** 2) + r_ ** 2 / (2 * b_ ** 2) * (I_G + 2 * I_D) + kw + I_w
    # m11 + m12 cancels the large a^2/b^2 and inertia terms: rounding is relative to |m11| + |m12|
    scale = 1e-12 * (abs(m11) + abs(m12))
    assert m11 + m12 == pytest.approx(plus, rel=1e-12, abs=scale)
    assert m11 - m12 == pytest.approx(minus, rel=1e-12, abs=scale)  # same rounding bound
    assert m11 > abs(m12)


# --- parameter validation -----------------------------------------------------------------

@pytest.mark.parametrize("field, value", [
    ("r", 0.0), ("r", -0.15), ("b", 0.0), ("m_G", -10.0), ("m_w", -2.0), ("I_G", float("nan")),
    ("I_w", float("inf")), ("x0", float("nan")), ("slip_ramp_time", 0.0),
    ("n_substeps", 0), ("n_substeps", 2.5), ("n_substeps", 100001),
    ("slip_onset", 3), ("dist_on", 2), ("dist_on", True), ("m11_wheel_term", 0.5), ("a", -0.1),
])
def test_invalid_parameter_raises_naming_field(field, value):
    with pytest.raises(ValueError, match=rf"\b{field} = "):
        PlantParams(**{field: value})


@pytest.mark.parametrize("overrides", [dict(a=1e160), dict(m_G=1e300, r=1e155)])
def test_overflowing_mass_matrix_is_rejected_as_not_positive_definite(overrides):
    # each field is finite and in range, but m11, m12 overflow to inf/nan: only check() catches it
    with pytest.raises(ValueError, match="positive definite"):
        WmrParams(**overrides)


def test_non_positive_definite_mass_matrix_is_rejected(monkeypatch):
    # no finite positive parameter set gives a non-PD M (see the hypothesis test above), so the
    # cross-field check is exercised with a mass_matrix returning a singular M
    monkeypatch.setattr(robot, "mass_matrix", lambda p: (0.3, -0.3))
    with pytest.raises(ValueError, match="positive definite"):
        WmrParams()
    with pytest.raises(ValueError, match="positive definite"):
        PlantParams()


def test_unknown_parameter_from_dict_suggests_close_name():
    with pytest.raises(ValueError, match=r"unknown parameter 'slip_onest' \(did you mean slip_onset"):
        PlantParams.from_dict({"slip_onest": 1})
    with pytest.raises(ValueError, match="unknown parameter 'zzzz'"):
        PlantParams.from_dict({"zzzz": 1.0})


def test_from_dict_valid_and_int_stored_as_float():
    p = PlantParams.from_dict({"m_G": 12, "n_substeps": 3})
    assert isinstance(p.m_G, float) and p.m_G == 12.0
    assert isinstance(p.n_substeps, int) and p.n_substeps == 3


# --- disturbance (27) and slips (28) ------------------------------------------------------

@pytest.mark.parametrize("t", [0.0, 1.0, 5 * math.pi, 10 * math.pi, 37.3])
def test_disturbance_values(t):
    got = disturbance(t, PlantParams())
    # eq (27): tau_d = [2 + sin(0.1 t), 1 + cos(0.1 t)]; same formula, rounding only
    assert got == pytest.approx((2 + math.sin(0.1 * t), 1 + math.cos(0.1 * t)), abs=1e-12)


def test_disturbance_special_values_and_switches():
    p = PlantParams()
    assert disturbance(0.0, p) == pytest.approx((2.0, 2.0), abs=1e-15)  # sin 0 = 0, cos 0 = 1
    assert disturbance(5 * math.pi, p) == pytest.approx((3.0, 1.0), abs=1e-12)  # 0.1 t = pi/2
    assert disturbance(7.0, PlantParams(dist_on=0)) == (0.0, 0.0)
    late = PlantParams(dist_t_on=3.0)
    assert disturbance(2.999, late) == (0.0, 0.0)
    assert disturbance(3.0, late) == pytest.approx((2 + math.sin(0.3), 1 + math.cos(0.3)), abs=1e-12)  # rounding


@pytest.mark.parametrize("onset", [ONSET_DROP, ONSET_IMPULSE, ONSET_SMOOTH])
def test_slips_off_before_onset_and_when_disabled(onset):
    p = PlantParams(slip_onset=onset)
    for t in (0.0, 1.0, 1.999999):
        assert slips(t, p) == (0.0,) * 6
    assert slips(10.0, PlantParams(slip_on=0, slip_onset=onset)) == (0.0,) * 6


@pytest.mark.parametrize("t", [2.0, 3.0, 7.7, 40.0])
def test_slip_values_after_onset(t):
    got = slips(t, PlantParams())
    # eq (28) and notes item 7: rates and their derivatives; same formula, rounding only
    want = (0.3 * math.sin(2 * t), 0.3 * math.cos(2 * t), 0.2,
            0.6 * math.cos(2 * t), -0.6 * math.sin(2 * t), 0.0)
    assert got == pytest.approx(want, abs=1e-12)


def test_smooth_onset_mid_ramp_value():
    p = PlantParams(slip_onset=ONSET_SMOOTH)  # ramp 50 ms from t = 2 s
    t = 2.025  # u = 1/2: smoothstep 1/2, its rate 6 u (1 - u) / T = 30 1/s
    gr, gl, eta, grd, gld, etad = slips(t, p)
    assert eta == pytest.approx(0.1, rel=1e-9)  # half of 0.2; u computed from t, rounding only
    assert etad == pytest.approx(30.0 * 0.2, rel=1e-9)  # rounding only
    assert gr == pytest.approx(0.5 * 0.3 * math.sin(2 * t), rel=1e-9)  # rounding only
    assert grd == pytest.approx(0.5 * 0.6 * math.cos(2 * t) + 30.0 * 0.3 * math.sin(2 * t), rel=1e-9)  # rounding


def _integrate_slip_accelerations(p, t_a, t_b, n):
    ts = np.linspace(t_a, t_b, n + 1)
    acc = np.array([slips(t, p)[3:] for t in ts])
    return np.trapezoid(acc, ts, axis=0)


def test_smooth_ramp_integrates_to_the_slip_velocity_after_the_ramp():
    p = PlantParams(slip_onset=ONSET_SMOOTH)
    # grid 1.9 .. 2.2 s with nodes on 2.0 and 2.05 (the ramp's ends); 1 us spacing
    integral = _integrate_slip_accelerations(p, 1.9, 2.2, 300000)
    after = np.array(slips(2.2, p)[:3])
    # trapezoid error ~ dt^2/12 * int|f''| with f'' <= 12*0.3/T^3 ~ 3e4 over 0.05 s: ~1e-10
    assert integral == pytest.approx(after, abs=1e-8)
    # the dropped Dirac of ONSET_DROP loses exactly the step at t = 2 s
    drop = _integrate_slip_accelerations(PlantParams(), 1.9, 2.2, 300000)
    step = np.array(slips(2.0, PlantParams())[:3])
    # trapezoid across the jump of gamma_ddot at the node t = 2: dt/2 * |0.6 cos 4| < 3e-7
    assert drop == pytest.approx(after - step, abs=3e-7 + 1e-8)
    assert abs(step[2]) == pytest.approx(0.2, abs=1e-15)  # the missing lateral step is not small


# --- integration of eqs (1)-(3) -----------------------------------------------------------

def test_at_rest_stays_at_rest_without_torque_slip_or_disturbance():
    p = PlantParams(x0=1.0, y0=-2.0, theta0=0.7, **QUIET)
    pl, _ = simulate(p, 5.0, 1e-3)
    # every term of the right-hand side is a product with a zero speed, torque or slip: exact
    assert pl.state == pytest.approx((1.0, -2.0, 0.7, 0.0, 0.0, 0.0, 0.0), abs=1e-15)
    y = pl.outputs()
    for name in ("x_dot", "y_dot", "theta_dot", "x_ddot", "y_ddot", "theta_ddot", "v", "omega"):
        assert y[IDX[name]] == pytest.approx(0.0, abs=1e-15)  # exact zero, as above


def test_disturbance_alone_moves_the_robot():
    """Guard for the test above: with dist_on the same robot does move."""
    pl, _ = simulate(PlantParams(slip_on=0), 1.0, 1e-3)
    assert max(abs(pl.state[5]), abs(pl.state[6])) > 0.1  # ~|M^-1 tau_d| * 1 s is several rad/s


@pytest.mark.parametrize("wheel", [robot.M11_WHEEL_PRINTED, robot.M11_WHEEL_DERIVED])
@pytest.mark.parametrize("tau", [0.4, -1.3])
def test_equal_torques_drive_a_straight_line_with_the_1d_dynamics(wheel, tau):
    th0 = 0.3
    p = PlantParams(x0=1.0, y0=2.0, theta0=th0, m11_wheel_term=wheel, **QUIET)
    T = 2.0
    pl, _ = simulate(p, T, 1e-3, tau=(tau, tau))
    m11, m12 = mass_matrix(p)
    phi_ddot = tau / (m11 + m12)  # (m11 + m12) phi_ddot = tau with omega = 0
    v = r * phi_ddot * T
    dist = 0.5 * r * phi_ddot * T ** 2
    x, y, th, pR, pL, wR, wL = pl.state
    # the solution is a polynomial of degree 2, which RK4 integrates exactly: rounding only
    assert wR == pytest.approx(phi_ddot * T, rel=1e-10)
    assert wL == pytest.approx(wR, rel=1e-12)  # symmetric: both wheels the same
    assert pR == pytest.approx(0.5 * phi_ddot * T ** 2, rel=1e-10)  # rounding only
    assert th == pytest.approx(th0, abs=1e-12)  # omega stays exactly 0
    assert x == pytest.approx(1.0 + dist * math.cos(th0), rel=1e-10)  # rounding only
    assert y == pytest.approx(2.0 + dist * math.sin(th0), rel=1e-10)  # rounding only
    out = pl.outputs()
    assert out[IDX["v"]] == pytest.approx(v, rel=1e-10)  # v = r phi_dot, rounding only
    assert out[IDX["omega"]] == pytest.approx(0.0, abs=1e-12)  # exact zero up to rounding
    assert out[IDX["x_ddot"]] == pytest.approx(r * phi_ddot * math.cos(th0), rel=1e-10)  # rounding


def test_pure_lateral_slip_drifts_at_eta_dot_perpendicular_to_heading():
    th0, eta = 0.9, 0.2
    h, t_on = 1e-3, 1.0
    p = PlantParams(x0=0.5, y0=-0.5, theta0=th0, dist_on=0, slip_on=1, slip_amp_R=0.0,
                    slip_amp_L=0.0, eta_dot_slip=eta, slip_t_on=t_on)
    _, rows = simulate(p, 3.5, h, record=(t_on, 3.0))
    (_, s1), (y3, s3) = rows[round(t_on, 9)], rows[3.0]
    # before onset only the k4 stage of the step ending at t_on sees the slip: <= eta h / 6
    assert math.hypot(s1[0] - 0.5, s1[1] + 0.5) <= eta * h / 6 * 1.001
    dx, dy = s3[0] - s1[0], s3[1] - s1[1]
    along = dx * math.cos(th0) + dy * math.sin(th0)
    across = -dx * math.sin(th0) + dy * math.cos(th0)
    assert across == pytest.approx(eta * 2.0, rel=1e-10)  # constant rate, exact for RK4: rounding
    assert along == pytest.approx(0.0, abs=1e-12)  # no forward motion, rounding only
    assert s3[2] == pytest.approx(th0, abs=1e-12)  # no rotation: C omega eta = 0 when omega = 0
    assert s3[5:] == pytest.approx((0.0, 0.0), abs=1e-12)  # wheels stay at rest
    assert y3[IDX["eta_dot"]] == pytest.approx(eta, abs=1e-15)  # reported slip rate, exact
    assert y3[IDX["x_dot"]] == pytest.approx(-eta * math.sin(th0), rel=1e-12)  # eq (2), rounding


def _run_substeps(n, T=2.0):
    p = PlantParams(slip_on=0, dist_on=1, n_substeps=n, x0=0.0, y0=0.0, theta0=0.3)
    pl = Plant(p)
    pl.step(0.0, T, 3.0, -2.0)  # one communication step of T, torques unequal: the robot turns
    return np.array(pl.state)


def test_rk4_error_falls_16x_when_the_step_halves():
    ref = _run_substeps(4000)
    assert abs(ref[2] - 0.3) > 1.0  # sanity: the case really rotates (> 1 rad in 2 s)
    errs = [np.max(np.abs(_run_substeps(n) - ref)) for n in (10, 20, 40)]
    assert errs[2] > 1e-9  # well above the reference's own error (~errs[2] / 1e6) and rounding
    for coarse, fine in zip(errs, errs[1:]):
        assert 12.0 <= coarse / fine <= 20.0  # 2^4 = 16 for a 4th-order method, +-25 %


def test_rk4_step_matches_plant_step():
    p = PlantParams(n_substeps=1)
    pl = Plant(p)
    pl.reset(3.0)
    s0 = pl.state
    pl.step(3.0, 1e-3, 1.0, 2.0)
    direct = rk4_step(3.0, s0, 1e-3, 1.0, 2.0, WmrModel(p), p)
    assert pl.state == pytest.approx(direct, abs=0.0)  # same arithmetic, bit for bit


def test_output_accelerations_match_finite_differences_of_velocities():
    """x_ddot, y_ddot, theta_ddot of outputs() (hand-derived in derivatives()) vs FD."""
    h = 1e-3
    p = PlantParams(slip_on=1, dist_on=1, x0=0.0, y0=0.0, theta0=0.2)
    times = (3.0 - h, 3.0, 3.0 + h)
    _, rows = simulate(p, 3.1, h, tau=(2.0, 1.0), record=times)
    ym, y0, yp = (rows[round(t, 9)][0] for t in times)
    for vel, acc in (("x_dot", "x_ddot"), ("y_dot", "y_ddot"), ("theta_dot", "theta_ddot")):
        fd = (yp[IDX[vel]] - ym[IDX[vel]]) / (2 * h)
        # central difference error h^2/6 |jerk| with jerk of a few m/s3: ~1e-6; 1e-4 is ample
        assert y0[IDX[acc]] == pytest.approx(fd, abs=1e-4)
    assert abs(y0[IDX["x_ddot"]]) + abs(y0[IDX["y_ddot"]]) > 0.1  # not a trivially-zero case


# --- the slip onset: impulse (momentum jump) and smooth ramp ------------------------------

def hand_jump():
    """M dv = -(Q d(gamma_dot) + G d(eta_dot)) at t = 2 s, with the paper's numbers."""
    m11, m12 = 0.5275, -0.225
    q1, q2, g = 2.25, -1.5, 0.5   # Q1, Q2 of eq (3) with r/(4 b^2); G = m_G a r / (2 b)
    dgr, dgl, deta = 0.3 * math.sin(4.0), 0.3 * math.cos(4.0), 0.2
    f = np.array([-(q1 * dgr + q2 * dgl) - g * deta, -(q2 * dgr + q1 * dgl) + g * deta])
    return np.linalg.solve(np.array([[m11, m12], [m12, m11]]), f)


def test_hand_jump_constants_are_the_models():
    m = WmrModel(PlantParams())
    assert (m.m11, m.m12, m.q1, m.q2, m.g) == pytest.approx((0.5275, -0.225, 2.25, -1.5, 0.5), rel=1e-12)  # rounding


def test_impulse_onset_applies_the_momentum_jump_once():
    h = 1e-3
    rec = (1.999, 2.001, 2.002, 2.1)
    quiet_slip = dict(dist_on=0, slip_on=1)
    _, imp = simulate(PlantParams(slip_onset=ONSET_IMPULSE, **quiet_slip), 2.2, h, record=rec)
    _, drop = simulate(PlantParams(slip_onset=ONSET_DROP, **quiet_slip), 2.2, h, record=rec)
    assert imp[1.999][1][5:] == pytest.approx((0.0, 0.0), abs=1e-15)  # at rest before onset
    jump = np.array(imp[2.001][1][5:]) - np.array(drop[2.001][1][5:])
    # the two runs differ over the 1 ms after the jump only through the omega-dependent B and C
    # terms: beta*omega*phi_dot/m ~ 0.1 rad/s2 over 1e-3 s, so 1e-3 rad/s is a generous bound
    assert jump == pytest.approx(hand_jump(), abs=1e-3)
    assert np.min(np.abs(hand_jump())) > 0.4  # the jump itself is large compared with the bound
    # once only: the next steps change the wheel speeds by ~accel*h (a few rad/s2 * 1 ms)
    after = np.array(imp[2.002][1][5:]) - np.array(imp[2.001][1][5:])
    assert np.max(np.abs(after)) < 0.02  # far below the 0.47..0.58 rad/s jump
    later = np.array(imp[2.1][1][5:]) - np.array(drop[2.1][1][5:])
    assert later == pytest.approx(hand_jump(), abs=0.05)  # no second jump; coupling drift 0.1 s


def test_impulse_not_applied_when_starting_after_onset():
    pl = Plant(PlantParams(slip_onset=ONSET_IMPULSE, dist_on=0))
    pl.reset(2.5)
    assert pl.impulse_done
    pl.step(2.5, 1e-3, 0.0, 0.0)
    assert max(abs(pl.state[5]), abs(pl.state[6])) < 0.01  # only accel*h, no 0.5 rad/s jump


def test_smooth_onset_reaches_the_same_wheel_speeds_as_the_impulse():
    h = 1e-3
    rec = (2.1, 2.2)
    quiet_slip = dict(dist_on=0, slip_on=1)
    _, imp = simulate(PlantParams(slip_onset=ONSET_IMPULSE, **quiet_slip), 2.3, h, record=rec)
    _, smo = simulate(PlantParams(slip_onset=ONSET_SMOOTH, **quiet_slip), 2.3, h, record=rec)
    _, drop = simulate(PlantParams(slip_onset=ONSET_DROP, **quiet_slip), 2.3, h, record=rec)
    for t in rec:
        wi, ws, wd = (np.array(x[t][1][5:]) for x in (imp, smo, drop))
        # same momentum, shifted by ~T/2 = 25 ms: the omega-coupling (~0.6 rad/s2) over 25 ms
        assert ws == pytest.approx(wi, abs=0.02)
        assert np.max(np.abs(wd - wi)) > 0.4  # while dropping the Dirac misses the whole jump


def _lagged_and_plain(kw, t0, h, tau, n):
    """A plant with a 30 ms motor lag whose lag state starts at the command ``tau`` (N.m),
    and the same plant without lag, both stepped n times by h (s) from t0 (s) under ``tau``."""
    lagged, plain = Plant(PlantParams(**kw, motor_lag=0.03)), Plant(PlantParams(**kw))
    for pl in (lagged, plain):
        pl.reset(t0)
    lagged.tau = tau
    for k in range(n):
        lagged.step(t0 + k * h, h, *tau)
        plain.step(t0 + k * h, h, *tau)
    return lagged, plain


def test_a_lag_at_its_command_is_invisible_and_a_lag_step_is_rk4_accurate():
    """The motor lag's RK4 (9 states) at t = 3 s, slips and tau_d acting, unequal wheels: a lag
    state already at the command moves the body exactly as the plant without lag does; from
    elsewhere the applied torque follows u + (tau0 - u) exp(-h / T) to RK4's accuracy."""
    lagged, plain = _lagged_and_plain(dict(x0=0.0, y0=0.0, theta0=0.4), 3.0, 0.002, (4.0, -2.0), 3)
    assert lagged.tau == (4.0, -2.0)
    assert lagged.state == pytest.approx(plain.state, rel=1e-13, abs=1e-13)
    lagged.tau = (1.0, -0.5)
    lagged.step(3.006, 0.002, 4.0, -2.0)
    e = math.exp(-0.002 / 0.03)            # RK4's error on exp(-x), x = 1/15: x^5 / 120 = 1e-8
    assert lagged.tau == pytest.approx((4.0 + (1.0 - 4.0) * e, -2.0 + (-0.5 + 2.0) * e), abs=1e-7)


def test_a_motor_lag_at_its_command_crosses_the_slip_impulse_as_the_plain_plant():
    """The lag path (9 states) takes the impulse on the body's 7 and keeps the lag states:
    with the lag at its command the body moves as without lag, through the onset."""
    kw = dict(x0=0.3, y0=-0.2, theta0=0.4, slip_onset=1)
    lagged, plain = _lagged_and_plain(kw, 1.994, 0.003, (3.0, -1.0), 4)
    assert lagged.impulse_done and plain.impulse_done and lagged.tau == (3.0, -1.0)
    assert lagged.state == pytest.approx(plain.state, rel=1e-13, abs=1e-13)
    # the impulse changed the wheel speeds (by ~0.1 rad/s, notes item 7): the check above sees it
    no_jump = Plant(PlantParams(**{**kw, "slip_onset": 0}))
    no_jump.reset(1.994)
    for k in range(4):
        no_jump.step(1.994 + k * 0.003, 0.003, 3.0, -1.0)
    assert abs(no_jump.state[5] - plain.state[5]) > 1e-3
