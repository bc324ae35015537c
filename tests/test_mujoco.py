"""The MuJoCo plant in-process (plant/mujoco): the shipped MJCF against the paper's robot,
rolling, the floor, the state, the checks of a user's MJCF, and how runs choose it.

docs/mujoco.md states the figures these tests hold.  The FMU's tests are in
tests/test_mujoco_fmu.py.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

mujoco = pytest.importorskip("mujoco")

from plant.mujoco.loader import MjcfError, load  # noqa: E402
from plant.mujoco.params import DEFAULT_MJCF, MjcfNames, MujocoParams  # noqa: E402
from plant.mujoco.plant import MUJOCO_OUTPUT_NAMES, MujocoPlant  # noqa: E402
from plant.robot import M11_WHEEL_DERIVED, WmrParams, mass_matrix  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
PAPER = WmrParams()
FLAT = dict(x0=0.0, y0=0.0, theta0=0.0, dist_on=0)


def _plant(**kw) -> MujocoPlant:
    return MujocoPlant(MujocoParams(**{**FLAT, **kw}))


def _run(pl: MujocoPlant, seconds: float, tau_R: float, tau_L: float, h: float = 1e-3):
    t = pl.t
    for k in range(int(round(seconds / h))):
        pl.step(t + k * h, h, tau_R, tau_L)
    return dict(zip(MUJOCO_OUTPUT_NAMES, pl.outputs()))


# --- the shipped MJCF is the paper's robot --------------------------------------------------

def test_shipped_mjcf_has_the_papers_masses_inertias_and_geometry():
    lo = load()
    m = lo.model
    wheel_R = m.jnt_bodyid[lo.R.joint]
    assert m.body_mass[lo.base] == PAPER.m_G
    assert m.body_mass[wheel_R] == PAPER.m_w
    # G a = 0.2 m ahead of M (the base's origin), I_G about the vertical through G
    assert tuple(m.body_ipos[lo.base][:2]) == (PAPER.a, 0.0)
    assert lo.m_offset == (0.0, 0.0, 0.0)
    assert m.body_inertia[lo.base][2] == PAPER.I_G
    # about the axle: the wheel body's inertia plus the gearbox's reflection (armature) = I_w
    assert m.body_inertia[wheel_R][1] + m.dof_armature[lo.R.dadr] == pytest.approx(PAPER.I_w, abs=1e-15)
    assert m.body_inertia[wheel_R][2] == PAPER.I_D
    assert (lo.radius, lo.half_track) == (PAPER.r, pytest.approx(PAPER.b, abs=1e-15))
    assert lo.R.limit == lo.L.limit == 20.0          # the lab's motors
    assert all(m.geom_friction[g][0] == 0.0 and m.geom_condim[g] == 1
               for g in range(m.ngeom) if m.geom_bodyid[g] == lo.base and m.geom_contype[g])  # casters


def test_the_mjcf_mass_matrix_in_wheel_speeds_is_eq_3_with_the_rigid_wheel_term():
    """J^T M J, J the rolling map from (phi_dot_R, phi_dot_L) to MuJoCo's velocities, is the
    M of eq (3) with m11's wheel term m_w r^2 (m11_wheel_term = 1), to rounding."""
    import numpy as np
    lo = load()
    m, d = lo.model, mujoco.MjData(lo.model)
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    r, b = lo.radius, lo.half_track
    J = np.zeros((m.nv, 2))
    for col, (wr, wl) in enumerate(((1.0, 0.0), (0.0, 1.0))):
        v, om = r * (wr + wl) / 2, r * (wr - wl) / (2 * b)
        J[lo.dadr, col] = v                # heading 0: along world x
        J[lo.dadr + 5, col] = om           # yaw, body frame
        J[lo.R.dadr, col], J[lo.L.dadr, col] = wr, wl
    got = J.T @ full @ J
    m11, m12 = mass_matrix(WmrParams(m11_wheel_term=M11_WHEEL_DERIVED))
    assert got[0, 0] == pytest.approx(m11, rel=1e-12) and got[1, 1] == pytest.approx(m11, rel=1e-12)
    assert got[0, 1] == pytest.approx(m12, rel=1e-12)
    assert mass_matrix(PAPER)[0] - m11 == pytest.approx(PAPER.m_w * r * r)   # the printed term's excess


# --- rolling, the floor ----------------------------------------------------------------------

def test_equal_torques_drive_straight_at_r_times_the_mean_wheel_speed():
    y = _run(_plant(), 1.0, 2.0, 2.0)
    assert abs(y["y"]) < 1e-9 and abs(y["theta"]) < 1e-9           # straight
    v_roll = PAPER.r * (y["phi_dot_R"] + y["phi_dot_L"]) / 2
    assert y["v"] == pytest.approx(v_roll, rel=1e-3)               # gripping: contact creep < 0.1 %
    assert y["x_dot"] == pytest.approx(y["v"], rel=1e-12)
    m11, m12 = mass_matrix(WmrParams(m11_wheel_term=M11_WHEEL_DERIVED))
    assert y["x_ddot"] == pytest.approx(PAPER.r * 2.0 / (m11 + m12), rel=2e-3)   # eq (3), rolling
    assert 0.0 < y["grip_use_R"] < 0.3 and abs(y["slip_ratio_R"]) < 1e-3


def test_free_wheels_roll_down_a_slope_with_the_rolling_acceleration():
    """No torque on a slope descending along +y: a = g sin(s) m / (m + 2 I_w / r^2)."""
    s = 0.05
    y = _run(_plant(slope=s, slope_dir=math.pi / 2, theta0=math.pi / 2), 0.5, 0.0, 0.0)
    mass = PAPER.m_G + 2 * PAPER.m_w
    a = 9.81 * math.sin(s) * mass / (mass + 2 * PAPER.I_w / PAPER.r ** 2)
    assert y["y_ddot"] == pytest.approx(a, rel=0.01)
    assert abs(y["x"]) < 1e-6


def test_a_patch_without_grip_spins_the_wheels_and_grip_returns_after_it():
    pl = _plant(patch_mu=0.01, patch_x_min=0.2, patch_x_max=0.6, patch_y_min=-1.0, patch_y_max=1.0)
    y = _run(pl, 0.55, 3.0, 3.0)                  # about 0.25 m: on the patch
    assert 0.2 < y["x"] < 0.6
    on = _run(pl, 0.2, 3.0, 3.0)
    assert on["slip_ratio_R"] > 0.2 and on["x_ddot"] < 0.05 * PAPER.r * 3.0 / 0.2575   # no traction
    after = _run(pl, 1.0, 0.0, 0.0)              # coasts off the patch: the tyres grip again
    assert after["x"] > 0.6 and abs(after["slip_ratio_R"]) < 0.01


def test_at_the_grip_limit_the_acceleration_is_mu_times_the_wheels_load():
    """Both wheels spinning (8 N.m, mu 0.3): a = mu N_w / m, N_w = m g - N_c the wheels' share of
    the weight with the load transfer of the moment balance about the wheels' contact line:
    N_c L = m g x_c - m z_c a - 2 I_b alpha, I_b the wheel body's axle inertia (MuJoCo's armature
    reflects a rotor without a reaction on the chassis), alpha = (tau - F r / 2) / I_w."""
    y0 = _run(pl := _plant(mu_R=0.3, mu_L=0.3), 0.2, 8.0, 8.0)
    y1 = _run(pl, 0.8, 8.0, 8.0)
    a_sim = (y1["v"] - y0["v"]) / 0.8
    assert y1["slip_ratio_R"] > 0.5                      # spinning
    m, g, L, mu, tau, r = PAPER.m_G + 2 * PAPER.m_w, 9.81, 0.45, 0.3, 8.0, PAPER.r
    x_c = PAPER.m_G * PAPER.a / m
    z_c = (PAPER.m_G * (r - 0.08) + 2 * PAPER.m_w * r) / m       # G 0.08 m below the axle
    I_b = PAPER.I_w - float(load().model.dof_armature[load().R.dadr])
    a = mu * g
    for _ in range(100):
        alpha = (tau - m * a / 2 * r) / PAPER.I_w
        n_c = (m * g * x_c - m * z_c * a - 2 * I_b * alpha) / L
        a = mu * (m * g - n_c) / m
    assert n_c > 0.0                                     # the front caster stays down
    assert a_sim == pytest.approx(a, rel=0.01)


def test_at_the_grip_limit_mujoco_accelerates_as_the_tyre_plant_with_the_axle_inertia_in_the_wheel(tmp_path):
    """Issue 34's 10 % at the grip limit: both wheels spinning (8 N.m and 5 N.m on mu 0.3). The
    tyre plant (WmrPlant, tyre_model = 1, its caster and CoM height set to the MJCF's) counts the
    whole I_w's spin-up against the chassis; with I_w in the wheel body (no armature) MuJoCo gives
    its acceleration within 0.7 %. The shipped MJCF's armature has no chassis reaction (the test
    above): its figure is 15 % lower at 8 N.m, and what it misses is that reaction."""
    from plant.wmr import Plant, PlantParams
    robot = (DEFAULT_MJCF.parent / "robot.xml").read_text()
    moved = robot.replace('armature="0.0775"', 'armature="0"').replace('diaginertia="0.05 0.0225 0.05"',
                                                                     'diaginertia="0.05 0.1 0.05"')
    assert moved.count('"0.05 0.1 0.05"') == 2
    (tmp_path / "robot.xml").write_text(moved)
    (tmp_path / "scene.xml").write_text(DEFAULT_MJCF.read_text())
    z_c = (PAPER.m_G * (PAPER.r - 0.08) + 2 * PAPER.m_w * PAPER.r) / (PAPER.m_G + 2 * PAPER.m_w)

    def accel(pl, tau):
        names = pl.output_names
        for k in range(300):
            pl.step(k * 1e-3, 1e-3, tau, tau)
        v0 = pl.outputs()[names.index("v")]
        for k in range(300, 1000):
            pl.step(k * 1e-3, 1e-3, tau, tau)
        y = dict(zip(names, pl.outputs()))
        assert y["slip_ratio_R"] > 0.3                   # spinning: at the grip limit
        return (y["v"] - v0) / 0.7

    for tau in (8.0, 5.0):
        tyre = accel(Plant(PlantParams(**FLAT, slip_on=0, tyre_model=1, mu_R=0.3, mu_L=0.3, caster_x=0.45,
                                       h_G=z_c, m11_wheel_term=M11_WHEEL_DERIVED)), tau)
        moved_pl = MujocoPlant(MujocoParams(**FLAT, mu_R=0.3, mu_L=0.3), MjcfNames(mjcf=str(tmp_path / "scene.xml")))
        assert accel(moved_pl, tau) == pytest.approx(tyre, rel=0.008)
        assert accel(_plant(mu_R=0.3, mu_L=0.3), tau) < tyre


@pytest.mark.parametrize("mu, v_lat", [(0.9, 1.0), (0.9, 2.0), (0.15, 0.4)])
def test_a_robot_sliding_sideways_gets_the_coulomb_friction_of_its_wheels(mu, v_lat):
    """Across the tyre no motor drives the contact: the sliding friction reference (1 s) alone gave
    a nearly viscous force there (1.7 m/s2 from 1 m/s on mu 0.9, 29 % of Coulomb), so the switch to
    it waits until mu g tau / 2. Coulomb: mu g N_w / (m g), the wheels' share of the weight (measured
    6.5, 6.4, 1.05 m/s2 over the first 0.1 s)."""
    pl = _plant(mu_R=mu, mu_L=mu)
    _run(pl, 0.2, 0.0, 0.0)
    n_R, n_L, _ = pl.normal_forces()                      # at rest: the wheels' share of the weight
    pl.data.qvel[pl.lo.dadr + 1] = v_lat                 # the base's world y: across the heading
    _run(pl, 0.1, 0.0, 0.0)
    m = PAPER.m_G + 2 * PAPER.m_w
    coulomb = mu * (n_R + n_L) / m
    y = dict(zip(MUJOCO_OUTPUT_NAMES, pl.outputs()))
    assert (v_lat - y["y_dot"]) / 0.1 > 0.95 * coulomb


def test_a_tyre_sliding_at_tens_of_metres_per_second_stays_on_the_floor():
    pl = _plant(mu_R=0.3, mu_L=0.3)
    lo, rise = pl.lo, 0.0
    for k in range(2000):
        pl.step(k * 1e-3, 1e-3, 20.0, 20.0)
        rise = max(rise, float(pl.data.xanchor[lo.R.joint][2]) - PAPER.r)
    y = dict(zip(MUJOCO_OUTPUT_NAMES, pl.outputs()))
    assert PAPER.r * y["phi_dot_R"] - y["v"] > 40.0      # m/s of slip at the end
    assert rise < 5e-4                                   # 35 mm with MuJoCo's default friction reference


# --- state ------------------------------------------------------------------------------------

def test_get_and_set_state_through_json_replay_bit_for_bit():
    lab = dict(sigma_pose=0.002, sigma_vel=0.02, encoder_cpr=2048, tau_limit=20.0, motor_lag=0.01,
               sensor_period=0.002, dist_on=1, patch_x_min=0.1, patch_x_max=0.3, patch_y_min=-1.0, patch_y_max=1.0,
               patch_mu=0.3)
    pl = _plant(**lab)
    _run(pl, 0.3, 4.0, 3.0)
    saved = json.loads(json.dumps(pl.get_state()))
    first = [(_run(pl, 0.001, 4.0 - k * 1e-3, 3.0), pl.outputs())[1] for k in range(100)]
    fresh = _plant(**lab)
    fresh.set_state(saved)
    again = [(_run(fresh, 0.001, 4.0 - k * 1e-3, 3.0), fresh.outputs())[1] for k in range(100)]
    assert again == first
    assert first[-1][0] != first[-1][MUJOCO_OUTPUT_NAMES.index("x_true")]   # noisy, as asked


# --- a user's MJCF: every check names the element --------------------------------------------

def _mjcf(tmp_path, edit=lambda s: s) -> str:
    robot = (DEFAULT_MJCF.parent / "robot.xml").read_text()
    scene = DEFAULT_MJCF.read_text().replace('<include file="robot.xml"/>', robot.split("-->", 1)[1]
                                             .replace('<mujoco model="paper_robot">', "").replace("</mujoco>", ""))
    path = tmp_path / "robot.xml"
    path.write_text(edit(scene))
    return str(path)


def test_a_user_mjcf_that_is_the_shipped_one_loads(tmp_path):
    assert load(MjcfNames(mjcf=_mjcf(tmp_path))).radius == PAPER.r


@pytest.mark.parametrize("edit, names, message", [
    (None, {"mjcf": "/no/such/robot.xml"}, "no such file"),
    (lambda s: s.replace("</worldbody>", "<worldbody>", 1), {}, "cannot be loaded"),
    (lambda s: s, {"base_body": "chassis"}, "no body named 'chassis' (base_body)"),
    (lambda s: s, {"wheel_L_joint": "wheel_left"}, "no joint named 'wheel_left' (wheel_L_joint)"),
    (lambda s: s.replace('<motor name="motor_R" joint="wheel_R" gear="1"',
                         '<position name="motor_R" joint="wheel_R" kp="10"'), {}, "'motor_R' (motor_R) is not a torque motor"),
    (lambda s: s, {"motor_R": "motor_L", "motor_L": "motor_R"}, "does not act on joint 'wheel_R'"),
    (lambda s: s, {"wheel_R_joint": "wheel_L", "wheel_L_joint": "wheel_R", "motor_R": "motor_L",
                   "motor_L": "motor_R"}, "is not on the right of the heading"),
    (lambda s: s.replace('<freejoint name="base_free"/>', ""), {}, "has no free joint"),
    (lambda s: s.replace('axis="0 1 0"', 'axis="0 -1 0"'), {}, "a positive wheel speed does not drive forward"),
])
def test_a_bad_mjcf_is_refused_naming_the_element(tmp_path, edit, names, message):
    given = dict(names)
    if edit is not None:
        given.setdefault("mjcf", _mjcf(tmp_path, edit))
    with pytest.raises(MjcfError, match=message.replace("(", r"\(").replace(")", r"\)")):
        load(MjcfNames(**given))


# --- how runs choose it -----------------------------------------------------------------------

def test_the_default_run_path_never_imports_mujoco():
    code = ("import sys; import cosim.run, cosim.engine.inprocess, cosim.engine.runner, fmu_src.adapters, "
            "fmu_src.adapters3, plant.mujoco.plant, fmu_src.cores.mujoco\n"
            "from cosim.engine.inprocess import run_closed_loop\n"
            "run_closed_loop('asmc', stop_time=0.01)\n"
            "from cosim import scenarios; scenarios.load('paper-circle')\n"
            "assert 'mujoco' not in sys.modules, 'mujoco was imported'")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_without_mujoco_a_mujoco_run_names_the_extra_exits_2_and_writes_nothing(tmp_path):
    blocker = tmp_path / "blocked"
    blocker.mkdir()
    (blocker / "mujoco.py").write_text("raise ImportError('No module named mujoco')\n")
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(blocker)}
    proc = subprocess.run([sys.executable, "cosim/run.py", "--plant", "mujoco", "--out", str(out)],
                          cwd=ROOT, capture_output=True, text=True, env=env)
    assert proc.returncode == 2, proc.stderr
    assert 'pip install -e ".[mujoco]"' in proc.stderr and proc.stderr.count("error:") == 1
    assert not out.exists()


def test_a_scenario_sets_the_plant_model_and_checks_its_table(tmp_path):
    from cosim import scenarios as scn
    good = tmp_path / "mj.toml"
    (tmp_path / "my.xml").write_text("<mujoco/>")
    good.write_text('[plant]\nmodel = "mujoco"\nmu_R = 0.5\nmjcf = "my.xml"\n')
    sc = scn.load(str(good))
    assert sc.plant_model == "mujoco" and sc.plant["mu_R"] == 0.5
    assert sc.plant["mjcf"] == str((tmp_path / "my.xml").resolve())   # beside the scenario
    bad = tmp_path / "bad.toml"
    bad.write_text('[plant]\nmodel = "wmr"\nphysics_step = 0.001\n')   # not a WmrPlant parameter
    with pytest.raises(scn.ScenarioError, match="no parameter 'physics_step'"):
        scn.load(str(bad))
    bad.write_text('[plant]\nmodel = "gazebo"\n')
    with pytest.raises(scn.ScenarioError, match="'gazebo' is not a plant"):
        scn.load(str(bad))


def test_a_wmr_scenario_on_the_mujoco_plant_drops_only_the_contact_laws(capsys):
    from cosim import scenarios as scn
    from cosim.engine.checks import UsageError
    from cosim.engine.plants import apply_plant
    sc = scn.Scenario(name="s", path=Path("s.toml"), plant={"x0": 1.0, "tyre_model": 1, "slip_on": 0, "mu_R": 0.5})
    apply_plant([sc], "mujoco")
    assert sc.plant_model == "mujoco" and sc.plant == {"x0": 1.0, "mu_R": 0.5}
    assert "tyre_model" in capsys.readouterr().err
    body = scn.Scenario(name="b", path=Path("b.toml"), plant={"m_G": 12.0})     # the MJCF is the body
    with pytest.raises(UsageError, match="no parameter 'm_G'"):
        apply_plant([body], "mujoco")
