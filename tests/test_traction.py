"""The traction-keeping parts (controller/traction.py) on hand cases, and the baselines with them off."""
from __future__ import annotations

import math

import pytest

from controller import traction as tr
from controller.common import Measurement
from controller.ctpid import Ctpid, CtpidParams
from controller.kanayama import Kanayama, KanayamaParams
from controller.reference import circle
from plant.robot import mass_matrix

# the traction fields with a nominal robot: any controller that has them
ON = KanayamaParams(grip_mu=0.9, wheel_load=60.0 / 9.81)   # 60 N


def _rolling_forces(p, tau, phi_dot, omega):
    """F_i = (tau_i - I_w phi_ddot_i) / r with phi_ddot = M^-1 (tau - B phi_dot), written out."""
    m11, m12 = mass_matrix(p)
    beta = p.m_G * p.a * p.r * p.r / (2.0 * p.b)
    f = (tau[0] - beta * omega * phi_dot[1], tau[1] + beta * omega * phi_dot[0])
    det = m11 * m11 - m12 * m12
    a = ((m11 * f[0] - m12 * f[1]) / det, (m11 * f[1] - m12 * f[0]) / det)
    return (tau[0] - p.I_w * a[0]) / p.r, (tau[1] - p.I_w * a[1]) / p.r


def test_defaults_are_off():
    assert tr.TractionParams().grip_mu == 0.0
    p = KanayamaParams()
    assert isinstance(tr.traction_control(p), tr.NoTraction)
    assert math.isinf(tr.accel_limits(p, 0.0)[1])


def test_wheel_load_default_is_half_the_nominal_weight():
    p = KanayamaParams(grip_mu=0.9)
    assert tr.wheel_load(p) == pytest.approx(0.5 * (10.0 + 4.0) * 9.81, rel=1e-12)
    assert tr.wheel_load(ON) == pytest.approx(60.0, rel=1e-12)


def test_grip_torque_reaches_mu_n_with_the_wheels_inertia():
    # both wheels alike from rest: each tyre's force at the grip torque is mu N exactly
    t = tr.grip_torque(ON)
    f = _rolling_forces(ON, (t, t), (0.0, 0.0), 0.0)
    assert f[0] == pytest.approx(0.9 * 60.0, rel=1e-12)
    assert f[1] == pytest.approx(0.9 * 60.0, rel=1e-12)
    # the reflected inertia makes it more than r mu N (I_w = 0.1 kg.m2 takes a third)
    assert t > 1.4 * ON.r * 0.9 * 60.0


def test_accel_limits_lesser_of_motors_and_grip():
    a_m, a_g = tr.accel_limits(ON, 20.0)
    m11, m12 = mass_matrix(ON)
    assert a_m == pytest.approx(ON.r * 20.0 / (m11 + m12), rel=1e-12)
    assert a_g == pytest.approx(ON.r * 0.8 * tr.grip_torque(ON) / (m11 + m12), rel=1e-12)
    assert a_g < a_m            # the lab robot's 20 N.m motors can out-pull mu 0.9 tyres
    assert tr.accel_limits(ON.replace(grip_mu=5.0), 20.0)[1] > a_m


def test_surface_limit_caps_the_approach_speed():
    from controller.asmc import AsmcParams
    lim = tr.SurfaceLimit(AsmcParams(catch_up_speed=1.5, k1=10.0, k2=5.0))
    assert lim.e_max == pytest.approx(0.75, rel=1e-12)       # k1 e_max / k2 = 1.5 m/s
    assert lim.limit((0.3, -0.4)) == (0.3, -0.4)
    out = lim.limit((3.0, -4.0))
    assert math.hypot(*out) == pytest.approx(0.75, rel=1e-12) and out[0] * -4.0 == pytest.approx(out[1] * 3.0)


def test_grip_limit_keeps_forces_in_the_friction_circle_and_the_direction():
    g = tr.GripLimit(ON)
    f_max = 0.8 * 0.9 * 60.0
    for tau, phi_dot, v, w in (((20.0, 20.0), (0.0, 0.0), 0.0, 0.0), ((20.0, -20.0), (3.0, -3.0), 0.0, 1.0),
                               ((15.0, 5.0), (10.0, 8.0), 1.35, 0.6), ((-20.0, 3.0), (6.0, 6.0), 0.9, 0.0)):
        out = g.limit(tau, phi_dot, v, w)
        lat = 0.5 * 14.0 * v * w
        fx = math.sqrt(f_max ** 2 - lat ** 2)
        f = _rolling_forces(ON, out, phi_dot, w)
        assert max(abs(f[0]), abs(f[1])) == pytest.approx(fx, rel=1e-9)   # at the edge, not inside
        assert out[0] * tau[1] == pytest.approx(out[1] * tau[0], abs=1e-12)  # direction kept
        assert abs(out[0]) < abs(tau[0])


def test_grip_limit_passes_what_the_tyres_can_give():
    g = tr.GripLimit(ON)
    tau = (2.0, 1.5)
    assert g.limit(tau, (8.0, 7.0), 1.1, 0.3) is tau


def test_spin_detection_against_the_ground_speed():
    # v = 1 m/s, omega = 0.5 rad/s: right contact 1.15 m/s, left 0.85 m/s (R at -b, b = 0.3 m)
    vc = tr.ground_speeds(ON, 1.0, 0.5)
    assert vc == pytest.approx((1.15, 0.85), rel=1e-12)
    r = ON.r
    rolling = (vc[0] / r, vc[1] / r)
    assert tr.spinning(ON, rolling, vc) == (False, False)
    assert tr.spinning(ON, (1.5 * vc[0] / r, vc[1] / r), vc) == (True, False)
    assert tr.spinning(ON, (vc[0] / r, 0.0), vc) == (False, True)            # locked left wheel
    # near rest only the slip speed counts: 0.15 m/s of rim speed is not a spin
    assert tr.spinning(ON, (1.0, 1.0), (0.0, 0.0)) == (False, False)
    assert tr.spinning(ON, (2.0, -2.0), (0.0, 0.0)) == (True, True)


def test_spin_guard_cuts_the_spinning_wheel_only():
    guard = tr.SpinGuard(ON)
    r, lim = ON.r, ON.r * 0.9 * 60.0
    # right wheel's rim at 3 m/s on a robot moving at 1 m/s straight: slip speed 2 m/s
    out = guard.recover((20.0, 20.0), (3.0 / r, 1.0 / r), 1.0, 0.0)
    assert guard.spin == (True, False)
    assert out[0] == pytest.approx(lim - ON.I_w / (r * ON.spin_time) * 2.0, rel=1e-12)
    assert out[1] == 20.0
    # a command already below the cap is kept; a locked wheel (slip < 0) is never braked harder
    assert guard.recover((-20.0, 0.0), (1.2 / r, 1.0 / r), 1.0, 0.0)[0] == -20.0
    out = guard.recover((-20.0, 0.0), (0.0, 1.0 / r), 1.0, 0.0)
    assert out[0] == pytest.approx(-lim + ON.I_w / (r * ON.spin_time) * 1.0, rel=1e-12)
    # what the floor passes on of a spinning wheel's torque: r mu N at most
    guard.recover((20.0, 20.0), (3.0 / r, 1.0 / r), 1.0, 0.0)
    assert guard.transmitted((20.0, 20.0)) == (lim, 20.0)


def test_spin_guard_recovery_brings_the_wheel_back():
    """A spinning wheel on its own axis, I_w phi_ddot = tau - r mu N sgn(s), under the recovery
    torque: the slip speed falls to the detection band within a few spin_time."""
    guard = tr.SpinGuard(ON)
    r, h, v = ON.r, 1e-3, 1.0
    phi_dot, t = 4.0 / r, 0.0
    while tr.spinning(ON, (phi_dot, v / r), (v, v))[0] and t < 1.0:
        tau = guard.recover((20.0, 0.0), (phi_dot, v / r), v, 0.0)[0]
        phi_dot += h * (tau - r * 0.9 * 60.0) / ON.I_w
        t += h
    assert t < 5 * ON.spin_time * math.log(3.0 / 0.2)


def _measurement(t, v_scale=1.0):
    s = circle(t)
    th = math.atan2(s[3], s[2])
    w = math.pi / 10.0
    v = 5.0 * w
    return Measurement(s[0], s[1], th, v_scale * s[2], v_scale * s[3], w, s[4], s[5], 0.0,
                       (v + 0.3 * w) / 0.15, (v - 0.3 * w) / 0.15)


@pytest.mark.parametrize("cls,params", [(Kanayama, KanayamaParams), (Ctpid, CtpidParams)])
def test_baselines_traction_off_is_the_old_law_and_on_acts(cls, params):
    off = cls(params(tau_max=20.0))
    on = cls(params(tau_max=20.0, grip_mu=0.9, wheel_load=60.0 / 9.81, grip_use=0.2))
    assert isinstance(off.traction, tr.NoTraction)
    m = _measurement(0.0)
    ref = tuple(v + 0.5 for v in circle(0.0)[:2]) + tuple(circle(0.0)[2:])
    a = off.step(0.0, 0.005, m, ref)
    b = on.step(0.0, 0.005, m, ref)
    lim = 0.2 * 0.9 * 60.0
    f = tr.GripLimit(on.p).forces(b, (m.phi_dot_R, m.phi_dot_L), m.theta_dot)
    assert max(abs(f[0]), abs(f[1])) <= lim * (1 + 1e-9)
    assert max(abs(a[0]), abs(a[1])) > max(abs(b[0]), abs(b[1]))
