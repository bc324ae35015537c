"""The lab conditions: torque limit and lag, sensor noise, encoders, multirate stepping.

Every check is against what the condition means physically (analytic step responses,
hand-computed counts, sample statistics), not against the code's own earlier output.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim import scenarios as scn
from cosim.engine.inprocess import run_closed_loop
from cosim.engine import FmuInstance, decimation_factor
from plant.sensors import NOISY, Sensors
from plant.wmr import N_MEASURED, OUTPUT_NAMES, Plant, PlantParams

IDX = {n: i for i, n in enumerate(OUTPUT_NAMES)}
# no slip, no disturbance: the only forces are the motors'
QUIET = dict(slip_on=0, dist_on=0, x0=0.0, y0=0.0, theta0=0.0)
ROOT = Path(__file__).resolve().parent.parent


# --- actuators ---------------------------------------------------------------------------
def test_torque_limit_clamps_the_applied_torque_each_wheel_and_sign():
    pl = Plant(PlantParams(**QUIET, tau_limit=20.0))
    pl.step(0.0, 1e-3, 50.0, -35.0)
    y = pl.outputs()
    assert (y[IDX["tau_applied_R"]], y[IDX["tau_applied_L"]]) == (20.0, -20.0)
    pl.step(1e-3, 1e-3, 5.0, -7.5)         # inside the limit: applied as commanded
    y = pl.outputs()
    assert (y[IDX["tau_applied_R"]], y[IDX["tau_applied_L"]]) == (5.0, -7.5)


def test_saturated_plant_moves_as_under_the_limited_command():
    a, b = Plant(PlantParams(**QUIET, tau_limit=20.0)), Plant(PlantParams(**QUIET))
    for k in range(200):
        a.step(k * 1e-3, 1e-3, 80.0, 60.0)
        b.step(k * 1e-3, 1e-3, 20.0, 20.0)
    assert a.state == b.state


@pytest.mark.parametrize("T", [0.01, 0.05])
def test_motor_lag_follows_the_first_order_step_response(T):
    """tau_a(t) = u (1 - exp(-t/T)) for a step u from rest; RK4 at h = 1 ms: error ~ (h/T)^4."""
    pl = Plant(PlantParams(**QUIET, motor_lag=T))
    h, u_R, u_L = 1e-3, 10.0, -4.0
    worst = 0.0
    for k in range(200):
        pl.step(k * h, h, u_R, u_L)
        t = (k + 1) * h
        y = pl.outputs()
        for u, name in ((u_R, "tau_applied_R"), (u_L, "tau_applied_L")):
            worst = max(worst, abs(y[IDX[name]] - u * (1.0 - math.exp(-t / T))) / abs(u))
    assert worst < 1e-6


def test_lag_after_the_limit_never_exceeds_it():
    pl = Plant(PlantParams(**QUIET, motor_lag=0.02, tau_limit=20.0))
    peak = 0.0
    for k in range(300):
        pl.step(k * 1e-3, 1e-3, 100.0, -100.0)
        y = pl.outputs()
        peak = max(peak, abs(y[IDX["tau_applied_R"]]), abs(y[IDX["tau_applied_L"]]))
    assert 19.9 < peak <= 20.0


# --- sensors -------------------------------------------------------------------------------
SIGMAS = dict(sigma_pose=0.002, sigma_theta=0.003, sigma_vel=0.02, sigma_omega=0.01, sigma_acc=0.2)


def test_noise_mean_and_standard_deviation_per_channel():
    """100 000 samples a channel: mean within 3 % of sigma of 0, std within 3 % of sigma."""
    p = PlantParams(**SIGMAS, noise_seed=7)
    s = Sensors(p)
    truth = [0.5 * i for i in range(len(OUTPUT_NAMES))]
    s.reset(truth)
    n = 100_000
    rows = np.array([s.measure(truth, 1e-3)[:N_MEASURED] for _ in range(n)])
    for name, i, field in NOISY:
        sigma = getattr(p, field)
        dev = rows[:, i] - truth[i]
        assert abs(dev.mean()) < 0.03 * sigma, name
        assert abs(dev.std() / sigma - 1.0) < 0.03, name
    for i in (3, 4, 5, 6):   # wheel angles and speeds take no noise
        assert np.all(rows[:, i] == truth[i])


def test_one_channel_switched_off_leaves_the_others_draws_alone():
    truth = [1.0] * len(OUTPUT_NAMES)
    both = Sensors(PlantParams(**SIGMAS, noise_seed=3))
    no_pose = Sensors(PlantParams(**{**SIGMAS, "sigma_pose": 0.0}, noise_seed=3))
    both.reset(truth)
    no_pose.reset(truth)
    a, b = both.measure(truth, 1e-3), no_pose.measure(truth, 1e-3)
    assert a[0] != 1.0 and b[0] == 1.0 and b[1] == 1.0
    assert a[2:] == b[2:]


def test_encoder_counts_and_speeds_by_hand():
    cpr = 2048
    q = 2.0 * math.pi / cpr
    s = Sensors(PlantParams(encoder_cpr=cpr))
    truth = [0.0] * len(OUTPUT_NAMES)
    truth[3], truth[4] = 0.0, 0.0
    s.reset(truth)
    # phi_R = 10.5 counts, phi_L = -2.25 counts: floor gives 10 and -3
    truth[3], truth[4] = 10.5 * q, -2.25 * q
    y = s.measure(truth, 0.005)
    assert y[3] == 10 * q and y[4] == -3 * q
    assert y[5] == pytest.approx(10 * q / 0.005, rel=1e-15)
    assert y[6] == pytest.approx(-3 * q / 0.005, rel=1e-15)
    truth[3] = 12.999 * q                    # 2 more counts on the right, none on the left
    y = s.measure(truth, 0.005)
    assert y[5] == pytest.approx(2 * q / 0.005, rel=1e-15) and y[6] == 0.0


def test_sensors_hold_between_samples_of_sensor_period():
    pl = Plant(PlantParams(**QUIET, sigma_pose=0.01, sensor_period=0.005, noise_seed=2))
    xs = []
    for k in range(10):
        pl.step(k * 1e-3, 1e-3, 1.0, 1.0)
        xs.append(pl.outputs()[0])
    assert len(set(xs[:4])) == 1 and xs[4] != xs[3] and len(set(xs[4:9])) == 1 and xs[9] != xs[8]


def test_ideal_sensors_report_the_truth_exactly():
    pl = Plant(PlantParams())
    for k in range(50):
        pl.step(k * 1e-3, 1e-3, 3.0, 2.0)
    y = pl.outputs()
    assert (y[IDX["x"]], y[IDX["y"]], y[IDX["theta"]]) == (y[IDX["x_true"]], y[IDX["y_true"]], y[IDX["theta_true"]])


def test_plant_state_restore_reproduces_the_noisy_rest_bit_for_bit():
    p = PlantParams(**SIGMAS, encoder_cpr=512, motor_lag=0.01, tau_limit=5.0, noise_seed=11,
                    sensor_period=0.002)
    a = Plant(p)
    for k in range(100):
        a.step(k * 1e-3, 1e-3, 8.0, -3.0)
    saved = json.loads(json.dumps(a.get_state()))
    rest_a = []
    for k in range(100, 300):
        a.step(k * 1e-3, 1e-3, 8.0, -3.0)
        rest_a.append(a.outputs())
    b = Plant(p)
    b.set_state(saved)
    rest_b = []
    for k in range(100, 300):
        b.step(k * 1e-3, 1e-3, 8.0, -3.0)
        rest_b.append(b.outputs())
    assert rest_a == rest_b


def test_seed_decides_the_noise():
    def run(seed):
        pl = Plant(PlantParams(sigma_pose=0.01, noise_seed=seed))
        for k in range(20):
            pl.step(k * 1e-3, 1e-3, 0.0, 0.0)
        return pl.outputs()[:3]
    assert run(5) == run(5) and run(5) != run(6)


@pytest.mark.parametrize("field, value, needle", [
    ("sigma_pose", -0.1, "sigma_pose = -0.1 is out of range"),
    ("encoder_cpr", -1, "encoder_cpr = -1 is out of range"),
    ("encoder_cpr", 2.5, "encoder_cpr = 2.5 is not an integer"),
    ("tau_limit", -5.0, "tau_limit = -5.0 is out of range"),
    ("motor_lag", math.nan, "motor_lag = nan is out of range"),
])
def test_invalid_lab_parameters_are_refused_by_name_and_range(field, value, needle):
    with pytest.raises(ValueError, match=re_escape(needle)) as exc:
        PlantParams(**{field: value})
    assert "[0.0, inf)" in str(exc.value) or "[0, " in str(exc.value)


def re_escape(s: str) -> str:
    import re
    return re.escape(s)


def test_controller_period_must_be_a_whole_multiple_of_the_step():
    assert decimation_factor(FmuInstance("c", Path("-"), period=0.005), 1e-3) == 5
    with pytest.raises(ValueError, match=r"period 0.0025 s is not a whole multiple .* 0.001"):
        decimation_factor(FmuInstance("c", Path("-"), period=0.0025), 1e-3)
    with pytest.raises(ValueError, match="positive"):
        decimation_factor(FmuInstance("c", Path("-"), period=-1.0), 1e-3)


def test_run_py_refuses_a_period_that_is_not_a_multiple(run_py, tmp_path):
    proc = run_py("--scenario", "paper-circle", "--controller-period", "0.0025", "--stop-time", "1",
                  "--out", tmp_path / "o")
    assert proc.returncode == 2 and "controller_period" in proc.stderr and "whole multiple" in proc.stderr
    assert "Traceback" not in proc.stderr and not (tmp_path / "o").exists()


# --- multirate -----------------------------------------------------------------------------
def test_inprocess_multirate_holds_the_torque_for_the_period():
    r = run_closed_loop("asmc", stop_time=0.2, step=1e-3, controller_period=0.005)
    tau = r["tau_R"][:-1]
    for k in range(0, 195, 5):
        assert np.all(tau[k:k + 5] == tau[k])
    assert len(set(tau[::5])) > 30


@pytest.mark.parametrize("scenario", ["paper-circle", "lab-circle"])
@pytest.mark.parametrize("controller", ["asmc", "dosm"])
def test_fmu_multirate_run_equals_the_inprocess_loop(fmu_dir, scenario, controller):
    from cosim.engine.runner import run_one
    sc = scn.load(scenario)
    sc.controller_period = 0.005
    r = run_one(sc, controller, step=1e-3, stop_time=1.0, fmu_dir=fmu_dir, out_dir=None, keep_arrays=True)
    assert r.status == "ok", r.error
    ip = run_closed_loop(controller, stop_time=1.0, step=1e-3, plant=sc.plant,
                         ctrl=sc.controller_params(controller), controller_period=0.005)
    for name in ("x_true", "y_true", "theta_true", "x", "tau_R", "tau_L", "tau_applied_R"):
        assert np.max(np.abs(r.arrays[name] - ip[name])) <= 1e-9, name
    # a plant without tyres: its tyre outputs (0 throughout) are not kept
    assert not {"slip_ratio_R", "grip_use_L"} & r.arrays.keys()


def test_metrics_judge_the_true_pose_and_count_saturation(fmu_dir):
    from cosim.engine.runner import run_one
    sc = scn.load("lab-circle")
    r = run_one(sc, "dosm", step=1e-3, stop_time=3.0, fmu_dir=fmu_dir, out_dir=None, keep_arrays=True)
    a = r.arrays
    from controller.reference import circle
    ref = np.array([circle(t)[:2] for t in a["time"]])
    err = np.hypot(ref[:, 0] - a["x_true"], ref[:, 1] - a["y_true"])
    assert r.metrics["max_ex_after_2s_m"] == pytest.approx(
        np.max(np.abs(ref[a["time"] >= 2.0, 0] - a["x_true"][a["time"] >= 2.0])), rel=1e-12)
    assert r.metrics["peak_torque_Nm"] >= 20.0
    sat = np.mean((np.abs(a["tau_R"]) >= 20.0) | (np.abs(a["tau_L"]) >= 20.0))
    assert r.metrics["saturated_fraction"] == pytest.approx(sat, abs=1e-15) and sat > 0.0
    assert np.max(np.abs(a["tau_applied_R"])) <= 20.0 and err[0] > 1.0


@pytest.mark.slow
def test_same_seed_same_recording_other_seed_another(run_py, tmp_path):
    env_ci = dict(__import__("os").environ, CI="1")
    rerun = str(Path(sys.executable).with_name("rerun"))
    outs = {}
    for tag, seed in (("a", 1), ("b", 1), ("c", 2)):
        out = tmp_path / tag
        proc = run_py("--scenario", "lab-circle", "--controller", "asmc", "--stop-time", "1",
                      "--set", f"plant.noise_seed={seed}", "--out", out)
        assert proc.returncode == 0, proc.stderr
        outs[tag] = out / "lab-circle-asmc.rrd"
    same = subprocess.run([rerun, "rrd", "compare", str(outs["a"]), str(outs["b"])],
                          capture_output=True, text=True, env=env_ci)
    other = subprocess.run([rerun, "rrd", "compare", str(outs["a"]), str(outs["c"])],
                           capture_output=True, text=True, env=env_ci)
    assert same.returncode == 0, same.stderr
    assert other.returncode != 0


def test_saturated_fraction_counts_steps_with_either_wheel_at_the_limit():
    from cosim.engine.metrics import saturated_fraction
    tau_R = np.array([20.0, -19.9, 5.0, -20.0, 0.0])
    tau_L = np.array([0.0, 0.0, -21.0, 0.0, 19.99])
    assert saturated_fraction(tau_R, tau_L, 20.0) == 3 / 5        # rows 0, 2, 3 (>= limit)
    assert saturated_fraction(tau_R, tau_L, 0.0) == 0.0           # no limit
    assert saturated_fraction(tau_R[:0], tau_L[:0], 20.0) == 0.0  # no samples
    assert saturated_fraction(tau_R, tau_L, 19.99) == 4 / 5


def test_true_error_is_the_reference_minus_the_true_position():
    from controller.reference import CIRCLE, circle
    from cosim.engine.metrics import true_error
    t = np.array([0.0, 1.25, 20000.5])                            # a block boundary is crossed below
    x, y = np.array([1.0, 2.0, -3.0]), np.array([0.5, -1.0, 4.0])
    ex, ey = true_error(t, x, y, CIRCLE)
    for k in range(3):
        assert (ex[k], ey[k]) == (circle(t[k])[0] - x[k], circle(t[k])[1] - y[k])
    tt = np.arange(20000) * 1e-3
    ex, ey = true_error(tt, np.zeros_like(tt), np.zeros_like(tt), CIRCLE)
    assert ex[-1] == circle(tt[-1])[0] and ey[9000] == circle(tt[9000])[1]


def test_a_restored_plant_keeps_its_sensor_sample_time_and_a_hand_written_state_starts_the_encoders():
    p = PlantParams(sensor_period=0.005, encoder_cpr=1024)
    a = Plant(p)
    for k in range(7):
        a.step(k * 1e-3, 1e-3, 2.0, 1.0)
    st = a.get_state()
    assert st["t_sample"] == pytest.approx(0.005) and a.t == pytest.approx(0.007)
    b = Plant(p)
    b.set_state(st)
    assert b.t_sample == a.t_sample and b.outputs() == a.outputs()
    c = Plant(p)
    c.set_state({"t": 1.0, "state": [0.0, 0.0, 0.0, 1.0, -2.0, 0.0, 0.0], "tau": [0.0, 0.0],
                 "impulse_done": True})
    q = 2 * math.pi / 1024
    y = c.outputs()
    assert c.t_sample == 1.0
    assert (y[3], y[4]) == (math.floor(1.0 / q) * q, math.floor(-2.0 / q) * q)


# --- the lab step against the paper step (Plant._step_lab) ---------------------------------------

def _lockstep(lab, ideal, t0, h, n, taus):
    """Step two plants side by side from t0; the states after each step."""
    out = []
    for pl in (lab, ideal):
        pl.reset(t0)
    for k in range(n):
        t = t0 + k * h
        lab.step(t, h, *taus)
        ideal.step(t, h, *taus)
        out.append((lab.state, ideal.state))
    return out


@pytest.mark.parametrize("onset, t0, h, n_sub", [(1, 1.994, 0.003, 3), (1, 1.5, 0.25, 1), (0, 1.5, 0.25, 1)])
def test_a_torque_limit_that_never_binds_gives_the_paper_step_substeps_slips_and_impulse(onset, t0, h, n_sub):
    """A limit of 100 N.m (never reached) puts the plant on its lab path; it must take the
    paper plant's substeps (h / n_substeps, at t + i h / n), its time-varying slips and
    disturbance, and the slip impulse (notes item 7) in the same substep: the first whose end
    passes slip_t_on = 2 s strictly.  At h = 0.25 s from 1.5 s a step ends exactly on the
    onset: the impulse comes with the next step, not this one."""
    kw = dict(x0=0.3, y0=-0.2, theta0=0.4, slip_onset=onset, n_substeps=n_sub)
    lab, ideal = Plant(PlantParams(**kw, tau_limit=100.0)), Plant(PlantParams(**kw))
    assert not lab.ideal and ideal.ideal
    steps = _lockstep(lab, ideal, t0, h, 4, (3.0, -1.0))
    for a, b in steps:
        assert a == b                         # the same floats
    assert lab.impulse_done and ideal.impulse_done
    coarse = Plant(PlantParams(**{**kw, "n_substeps": 1}, tau_limit=100.0))
    if n_sub > 1:
        coarse.reset(t0)
        for k in range(4):
            coarse.step(t0 + k * h, h, 3.0, -1.0)
        assert coarse.state != lab.state      # the substeps act


def test_the_impulse_comes_in_the_step_after_the_one_that_ends_on_the_onset():
    """slip_t_on = 2 s, steps of 0.25 s from 1.5 s: the step 1.75 -> 2.0 s ends on the onset
    and applies no impulse (eq (28) switches on after 2 s); the step from 2.0 s does."""
    pl = Plant(PlantParams(x0=0.0, y0=0.0, theta0=0.0, slip_onset=1, tau_limit=100.0))
    pl.reset(1.5)
    pl.step(1.5, 0.25, 0.0, 0.0)
    pl.step(1.75, 0.25, 0.0, 0.0)
    assert not pl.impulse_done
    pl.step(2.0, 0.25, 0.0, 0.0)
    assert pl.impulse_done


@pytest.mark.parametrize("period", [0.0, 0.005])
def test_encoder_speed_is_the_count_change_over_the_time_since_the_last_sample(period):
    """From t0 = 1 s, steps of 1 ms: the encoders report (counts now - counts at the last
    sample) q / (t - t_sample), the time since the last sample (1 ms, or 5 ms with
    sensor_period = 5 ms)."""
    cpr = 1024
    q = 2 * math.pi / cpr
    pl = Plant(PlantParams(**QUIET, encoder_cpr=cpr, sensor_period=period))
    pl.set_state({"t": 1.0, "state": [0.0, 0.0, 0.0, 1.0, -2.0, 12.0, -7.0], "tau": [0.0, 0.0],
                  "impulse_done": True})
    last = (math.floor(1.0 / q), math.floor(-2.0 / q))
    n = 5 if period else 1
    for k in range(n):
        pl.step(1.0 + k * 1e-3, 1e-3, 0.5, 0.5)
    now = (math.floor(pl.state[3] / q), math.floor(pl.state[4] / q))
    y = pl.outputs()
    dt = n * 1e-3
    assert now[0] - last[0] >= 1 and now[1] - last[1] <= -1     # counts moved both ways
    assert y[IDX["phi_dot_R"]] == pytest.approx((now[0] - last[0]) * q / dt, rel=1e-9)
    assert y[IDX["phi_dot_L"]] == pytest.approx((now[1] - last[1]) * q / dt, rel=1e-9)


def test_sensor_saturate_is_a_clamp_and_zero_is_no_limit():
    from plant.sensors import saturate
    assert saturate(3.0, 0.0) == 3.0 and saturate(-3.0, 0.0) == -3.0
    assert saturate(3.0, 2.0) == 2.0 and saturate(-3.0, 2.0) == -2.0 and saturate(1.5, 2.0) == 1.5


def test_a_fresh_plant_without_encoders_saves_zero_counts():
    """The sensors' saved state of a fresh plant (FMU state, a study's restart): no encoder,
    no count (the counts are read only with encoder_cpr > 0, and start at the pose then)."""
    assert Plant(PlantParams()).get_state()["sensors"]["counts"] == [0, 0]


def test_each_noisy_channel_adds_sigma_times_its_own_standard_normal_draw():
    """One N(0, 1) draw per channel of NOISY, in its order, from random.Random(noise_seed),
    scaled by the channel's sigma and added to the truth (channels with sigma 0 draw too and
    keep the truth: plant/sensors.py's docstring)."""
    import random
    p = PlantParams(sigma_pose=0.01, sigma_theta=0.0, sigma_vel=0.05, sigma_omega=0.02, sigma_acc=0.3,
                    noise_seed=11)
    s = Sensors(p)
    truth = [0.1 * (k + 1) for k in range(len(OUTPUT_NAMES))]
    s.reset(truth)
    rng = random.Random(11)
    draws = [rng.gauss(0.0, 1.0) for _ in NOISY]
    y = s.measure(truth, 1e-3)
    for (name, i, field), n in zip(NOISY, draws):
        assert y[i] == truth[i] + getattr(p, field) * n, name
    assert y[2] == truth[2]                                # sigma_theta = 0: the truth


def test_encoders_read_zero_speed_at_the_first_sample_and_count_from_the_pose_at_reset():
    """At the first sample (h None) there is no count difference yet: the speeds read 0.  The
    counts start at the wheel angles at reset (1 rad and -2 rad here), so a second reading at
    the same angles is 0 rad/s too."""
    cpr = 1024
    q = 2 * math.pi / cpr
    s = Sensors(PlantParams(encoder_cpr=cpr))
    truth = [0.0] * len(OUTPUT_NAMES)
    truth[IDX["phi_R"]], truth[IDX["phi_L"]], truth[IDX["phi_dot_R"]] = 1.0, -2.0, 7.0
    s.reset(truth)
    y = s.measure(truth, None)
    assert (y[IDX["phi_dot_R"]], y[IDX["phi_dot_L"]]) == (0.0, 0.0)
    assert (y[IDX["phi_R"]], y[IDX["phi_L"]]) == (math.floor(1.0 / q) * q, math.floor(-2.0 / q) * q)
    s.reset(truth)
    y = s.measure(truth, 1e-3)
    assert (y[IDX["phi_dot_R"]], y[IDX["phi_dot_L"]]) == (0.0, 0.0)


def test_ideal_sensors_with_a_sample_period_hold_the_truth_of_the_last_sample():
    """sensor_period = 5 ms with noise-free sensors is still a lab plant (any period > 0):
    between samples the outputs hold the truth of the last sample while the robot moves."""
    pl = Plant(PlantParams(**QUIET, sensor_period=0.005))
    assert not pl.ideal
    xs, truth = [], []
    for k in range(6):
        pl.step(k * 1e-3, 1e-3, 2.0, 2.0)
        xs.append(pl.outputs()[IDX["x"]])
        truth.append(pl.state[0])
    assert xs[:4] == [0.0] * 4 and truth[3] > 0.0          # held at the start's x = 0
    assert xs[4] == truth[4] and xs[5] == truth[4]          # the sample at 5 ms, then held


def test_recorded_d1_is_the_truth_s_and_equals_the_controller_s_under_perfect_sensors(fmu_dir, tmp_path):
    """D1_true = -lambda x1 of the plant's true pose (issue 32 item 5): with the paper's perfect
    sensors the P the law used is the true P, so it equals the controller's own D1; with the lab's
    sensors it does not, and xi2 - D1 is no longer 0 by construction."""
    from cosim.engine.runner import run_one
    from cosim.record import read_signals
    got = {}
    for name in ("paper-circle", "lab-circle"):
        r = run_one(scn.load(name), "asmc", step=1e-3, stop_time=0.3, fmu_dir=fmu_dir, out_dir=tmp_path)
        assert r.status == "ok", r.error
        _, got[name] = read_signals(tmp_path / r.recording)
        assert not {"slip_ratio_R", "grip_use_R"} & got[name].keys()
    # the last row holds the plant at the stop time and the controller's sample before it (no
    # step starts at the stop time): compared up to it
    paper, lab = ({n: v[:-1] for n, v in got[s].items()} for s in ("paper-circle", "lab-circle"))
    for k in (1, 2):
        np.testing.assert_allclose(paper[f"D1_true_{k}"], paper[f"D1_{k}"], rtol=0, atol=1e-9)
        np.testing.assert_allclose(paper[f"xi2_err_{k}"], paper[f"xi2_{k}"] - paper[f"D1_{k}"], rtol=0, atol=1e-9)
        assert np.max(np.abs(lab[f"D1_true_{k}"] - lab[f"D1_{k}"])) > 1e-4
