"""The tyre plant (tyre_model = 1, plant/tyre*.py): the brush law on hand cases, the loads,
symmetry, the limit of high grip, energy and stability at a 1 ms step near standstill."""
from __future__ import annotations

import math
import random

import pytest

from plant.outputs import OUTPUT_NAMES, TYRE_OUTPUT_NAMES
from plant.tyre import brush_force, floor_mu, slip_ratio
from plant.tyre_body import G_ACC, TyreModel, rhs
from plant.wmr import Plant, PlantParams

TYRE = dict(tyre_model=1)
IX = {n: i for i, n in enumerate(OUTPUT_NAMES + TYRE_OUTPUT_NAMES)}


def _run(p: PlantParams, torques, T: float, h: float = 1e-3):
    pl = Plant(p)
    t = 0.0
    for _ in range(int(round(T / h))):
        pl.step(t, h, *torques(t))
        t += h
    return pl


def _wavy(t):
    return 3.0 + 2.0 * math.sin(3.0 * t), 2.0 - 2.0 * math.cos(2.0 * t)


@pytest.mark.parametrize("v_roll", [0.0, 0.05, 1.0, -2.0])
def test_pure_rolling_gives_zero_force(v_roll):
    assert brush_force(0.0, 0.0, v_roll, 0.9, 10.0, 0.2) == (0.0, 0.0)
    # the whole plant rolling straight at 1 m/s on the flat: no tyre force, so no acceleration
    p = PlantParams(**TYRE, dist_on=0)
    m = TyreModel(p)
    w = 1.0 / p.r
    ds, ex = rhs((0.0, 0.0, 0.3, 0.0, 0.0, w, w, 1.0, 0.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, 0.0, m)
    assert ex[3:7] == (0.0, 0.0, 0.0, 0.0)
    assert ds[5:10] == (0.0, 0.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("vsx, vsy", [(0.5, 0.0), (2.0, 0.0), (-1.0, 0.0), (0.3, 0.4), (0.0, -0.1)])
def test_a_locked_wheel_slides_at_mu_n_against_the_motion(vsx, vsy):
    # locked: rolling speed 0, the slip velocity is the wheel centre's; full sliding from
    # |V_s| >= 3 mu v_reg / C = 0.054 m/s on
    gx, gy = brush_force(vsx, vsy, 0.0, 0.9, 10.0, 0.2)
    s = math.hypot(vsx, vsy)
    assert gx == pytest.approx(-0.9 * vsx / s, abs=1e-12)
    assert gy == pytest.approx(-0.9 * vsy / s, abs=1e-12)
    # and in the plant: both wheels locked (0 rad/s), robot sliding forward at 1 m/s
    p = PlantParams(**TYRE, dist_on=0)
    ds, ex = rhs((0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, 0.0,
                 TyreModel(p))
    n_r, n_l = ex[9], ex[10]
    assert ex[3] * n_r == pytest.approx(-0.9 * n_r, rel=1e-12) and ex[5] * n_l == pytest.approx(-0.9 * n_l, rel=1e-12)


def test_slip_ratio_and_grip_use_on_hand_cases():
    assert slip_ratio(1.0, 1.0) == 0.0
    assert slip_ratio(0.0, 0.0) == 0.0                # at rest
    assert slip_ratio(1.0, 0.0) == -1.0               # locked
    assert slip_ratio(1.0, 1.25) == pytest.approx(0.2, abs=1e-15)     # spinning 25 % fast
    assert slip_ratio(-1.0, -1.25) == pytest.approx(-0.2, abs=1e-15)  # the same, backwards
    assert slip_ratio(0.0, 0.01) == pytest.approx(0.2, abs=1e-15)     # the floor at standstill
    # small slip: the brush's slope is the stiffness C (per newton): F/N = -C sigma
    gx, _ = brush_force(-1e-4, 0.0, 1.0, 0.9, 10.0, 0.2)
    assert gx == pytest.approx(1e-3, rel=1e-3)
    patch = (1.0, 2.0, -1.0, 1.0)
    assert floor_mu(1.5, 0.0, 0.9, patch, 0.15) == 0.15 and floor_mu(2.5, 0.0, 0.9, patch, 0.15) == 0.9


def test_static_loads_follow_the_geometry_and_the_torque_moves_them():
    # the paper robot: 14 kg, G 0.2 m ahead of M, caster 0.5 m ahead: 49 N on each driving wheel
    # (docs: about 50 N, mu 0.9 -> 6.6 N.m at r = 0.15 m); the motors' reaction lifts the caster
    p = PlantParams(**TYRE, dist_on=0)
    m = TyreModel(p)
    rest = (0.0,) * 12
    n_r, n_l = rhs(rest, 0.0, 0.0, 0.0, 0.0, m)[1][9:11]
    w0 = 14.0 * G_ACC * (1.0 - (10.0 * 0.2 / 14.0) / 0.5)
    assert n_r == pytest.approx(w0 / 2, rel=1e-12) and n_l == pytest.approx(w0 / 2, rel=1e-12)
    assert n_r == pytest.approx(49.0, abs=0.1)
    held = rest[:10] + (5.0, 5.0)          # 5 N.m on each wheel from rest (in the linear regime)
    n_r5, n_l5 = rhs(held, 0.0, 0.0, 5.0, 5.0, m)[1][9:11]
    assert n_r5 + n_l5 > w0 + 10.0 / 0.5 * 0.9      # +20 N, less the little the forces take back
    big = rest[:10] + (20.0, 20.0)         # the caster lifts: the wheels carry all the weight
    n_r20, n_l20 = rhs(big, 0.0, 0.0, 20.0, 20.0, m)[1][9:11]
    assert n_r20 + n_l20 == pytest.approx(14.0 * G_ACC, rel=1e-12)


def test_left_and_right_are_symmetric():
    for vsx, vsy, vr in ((0.1, 0.02, 0.5), (-0.3, 0.5, 0.0), (0.01, -0.2, -1.0)):
        gx, gy = brush_force(vsx, vsy, vr, 0.9, 10.0, 0.2)
        mx, my = brush_force(vsx, -vsy, vr, 0.9, 10.0, 0.2)
        assert (mx, my) == (gx, -gy)
    # the mirrored run (tau_R <-> tau_L) is the mirror image: y, theta, v, w change sign, R <-> L
    base = dict(TYRE, dist_on=0, x0=0.0, y0=0.0, theta0=0.0)
    a = _run(PlantParams(**base), _wavy, 0.5).outputs()
    b = _run(PlantParams(**base), lambda t: _wavy(t)[::-1], 0.5).outputs()
    for name, sign, other in (("x", 1, "x"), ("y", -1, "y"), ("theta", -1, "theta"), ("phi_R", 1, "phi_L"),
                              ("phi_dot_R", 1, "phi_dot_L"), ("eta_dot", -1, "eta_dot"),
                              ("slip_ratio_R", 1, "slip_ratio_L"), ("grip_use_R", 1, "grip_use_L")):
        assert a[IX[name]] == pytest.approx(sign * b[IX[other]], rel=1e-9, abs=1e-12), name


def test_the_tyre_plant_tends_to_the_rolling_plant_as_the_grip_grows():
    # mu 100 (never sliding) and the slip stiffness C/N 100 and 1000: the pose error to the
    # rolling plant (no slips (28), the same disturbance (27)) is O(1/C); the step is cut with C
    # (the tyre's time constant m_eff v_reg / C)
    ref = _run(PlantParams(slip_on=0), _wavy, 0.5).outputs()
    errs = []
    for c, n in ((100.0, 4), (1000.0, 30)):
        y = _run(PlantParams(**TYRE, mu_R=100.0, mu_L=100.0, tyre_c_slip=c, n_substeps=n), _wavy, 0.5).outputs()
        errs.append((math.hypot(y[0] - ref[0], y[1] - ref[1]), abs(y[2] - ref[2]), abs(y[5] - ref[5])))
    (p100, th100, w100), (p1000, th1000, w1000) = errs
    assert p100 < 1e-4 and th100 < 3e-4 and w100 < 6e-3          # m, rad, rad/s
    assert p1000 < 1e-5 and th1000 < 3e-5 and w1000 < 6e-4
    assert p1000 < p100 / 5 and w1000 < w100 / 5


def _contact_power(p: PlantParams, s) -> float:
    """Power of the two tyre forces at their contacts (W): F . V_s."""
    m = TyreModel(p)
    ex = rhs(s, 0.0, 0.0, s[10], s[11], m)[1]
    _, _, _, _, _, wr, wl, u, v, w, _, _ = s
    gxr, gyr, gxl, gyl, n_r, n_l = ex[3], ex[4], ex[5], ex[6], ex[9], ex[10]
    return (n_r * (gxr * (u + p.b * w - p.r * wr) + gyr * v)
            + n_l * (gxl * (u - p.b * w - p.r * wl) + gyl * v))


def test_friction_never_adds_energy():
    rng = random.Random(7)
    p = PlantParams(**TYRE, dist_on=0, patch_x_min=-1.0, patch_x_max=1.0, patch_y_min=-1.0, patch_y_max=1.0)
    for _ in range(2000):
        s = (rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-4, 4), 0.0, 0.0, rng.uniform(-30, 30),
             rng.uniform(-30, 30), rng.uniform(-3, 3), rng.uniform(-1, 1), rng.uniform(-3, 3),
             rng.uniform(-20, 20), rng.uniform(-20, 20))
        assert _contact_power(p, s) <= 0.0
    # coasting with no torque on the flat, wheels spinning against the body's motion: the
    # kinetic energy only falls (to the integration error, 1e-9 J a step)
    p = PlantParams(**TYRE, dist_on=0)
    pl = Plant(p)
    st = pl.get_state()
    st["state"] = [0.0, 0.0, 0.0, 0.0, 0.0, 20.0, -5.0, 0.5, 0.3, 1.0]
    pl.set_state(st)
    m = pl.tyre.model

    def energy(b):
        u, v, w = b[7], b[8], b[9]
        return (0.5 * m.m * (u * u + v * v) + m.m * m.x_c * v * w + 0.5 * m.I_M * w * w
                + 0.5 * m.I_s * (b[5] ** 2 + b[6] ** 2))
    e, t = energy(pl.tyre.state), 0.0
    e0 = e
    for _ in range(1500):
        pl.step(t, 1e-3, 0.0, 0.0)
        t += 1e-3
        e1 = energy(pl.tyre.state)
        assert e1 <= e + 1e-9
        e = e1
    assert e < 0.7 * e0          # the slide ends (40 % gone), then it rolls on: no rolling resistance


def test_stable_at_1_ms_near_standstill():
    # torques that reverse the robot through zero speed every 0.5 s, on a 3 degree slope with
    # the disturbance (27) on: the 1 ms run is the 0.1 ms run to 1e-6 (no numerical ringing;
    # 6e-9 here, 2e-4 with tyre_v_reg = 0.02 m/s, where the tyre's mode is beyond RK4's reach)
    def torques(t):
        a = 1.5 * math.sin(2.0 * math.pi * t)
        return a, a

    base = dict(TYRE, slope=math.radians(3.0), slope_dir=math.pi / 2)
    a = _run(PlantParams(**base), torques, 2.0)
    b = _run(PlantParams(**base, n_substeps=10), torques, 2.0)
    for i in range(10):
        assert a.tyre.state[i] == pytest.approx(b.tyre.state[i], abs=1e-6), i
    # at rest on the flat with no torque and no disturbance: exactly at rest
    c = _run(PlantParams(**TYRE, dist_on=0), lambda t: (0.0, 0.0), 0.5)
    assert c.tyre.state == (5.0, -3.2, math.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def test_the_default_plant_has_no_tyres_and_the_tyre_plant_keeps_its_state():
    assert Plant().tyre is None and Plant().output_names == OUTPUT_NAMES
    p = PlantParams(**TYRE, motor_lag=0.02, tau_limit=5.0)
    a = _run(p, _wavy, 0.2)
    assert len(a.outputs()) == len(OUTPUT_NAMES) + 4
    assert a.outputs()[IX["tau_applied_R"]] <= 5.0
    b = Plant(p)
    b.set_state(a.get_state())
    t = 0.2
    for _ in range(50):
        a.step(t, 1e-3, 4.0, 1.0)
        b.step(t, 1e-3, 4.0, 1.0)
        t += 1e-3
    assert a.outputs() == b.outputs()
