"""In-process closed loop (cosim/engine/inprocess.py): paper disturbances (27) and slips (28), h = 1 ms.

Each 40 s case is simulated once per module (the ``sim`` fixture caches it) and several
properties are asserted on it.  Reference values measured when these tests were written
(h = 1 ms, slip onset dropped): circle ASMC max error at M after 10 s 0.0241 m, ripple ASMC
4.24 vs DOSM 8.84 N.m; trifolium 0.0526 m, ripple 4.20 vs 9.32 N.m; figure eight 0.047 m.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from controller.asmc import DIAG_NAMES as ASMC_DIAG
from controller.reference import CIRCLE, FIGURE_EIGHT, LINE, TRIFOLIUM
from cosim.engine.inprocess import make_controller, run_closed_loop
from cosim.engine.metrics import compute_metrics
from plant.wmr import OUTPUT_NAMES

H = 1e-3
STOP = 40.0
CASES = {
    "circle": (CIRCLE, dict(x0=5.0, y0=-3.2, theta0=math.pi / 2)),          # paper case 1
    "trifolium": (TRIFOLIUM, dict(x0=5.1, y0=-1.2, theta0=math.pi / 2)),    # paper case 2 (rose)
    # figure eight starts at the origin heading atan2(2.5 pi/10, 5 pi/20) = pi/4
    "figure_eight": (FIGURE_EIGHT, dict(x0=0.0, y0=-0.3, theta0=math.pi / 4)),
    "line": (LINE, dict(x0=0.0, y0=-0.5, theta0=0.0)),                      # 0.5 m/s along +x
}


class _Runs:
    """Lazy cache: each (case, controller) is simulated at most once per module."""

    def __init__(self):
        self._cache = {}

    def __call__(self, case: str, controller: str, **plant):
        key = (case, controller, tuple(sorted(plant.items())))
        if key not in self._cache:
            traj, start = CASES[case]
            out = run_closed_loop(controller, traj, STOP, H, plant={**start, **plant})
            out["metrics"] = compute_metrics(out["time"], out["e_x"], out["e_y"], out["tau_R"],
                                             out["tau_L"], H)
            self._cache[key] = out
        return self._cache[key]


@pytest.fixture(scope="module")
def sim():
    return _Runs()


def after(out, name, t_from):
    return out[name][out["time"] >= t_from - 1e-12]


# --- fast checks of the harness ------------------------------------------------------------

def test_run_closed_loop_returns_every_signal_on_the_time_grid():
    out = run_closed_loop("asmc", CIRCLE, 0.1, H)
    n = 101
    assert out["time"] == pytest.approx(np.arange(n) * H, abs=1e-15)  # t_k = k h
    for name in (*OUTPUT_NAMES, "tau_R", "tau_L", *ASMC_DIAG):
        assert len(out[name]) == n
        assert np.all(np.isfinite(out[name]))
    # the first sample is the initial pose of PlantParams (paper case 1)
    assert (out["x"][0], out["y"][0], out["theta"][0]) == pytest.approx((5.0, -3.2, math.pi / 2), abs=1e-15)  # exact


def test_unknown_controller_and_parameter_are_rejected():
    with pytest.raises(ValueError, match="unknown controller"):
        make_controller("pid")
    with pytest.raises(ValueError, match=r"did you mean k3"):
        run_closed_loop("asmc", CIRCLE, 0.01, H, ctrl={"k_3": 1.0})
    with pytest.raises(ValueError, match=r"did you mean slip_on"):
        run_closed_loop("asmc", CIRCLE, 0.01, H, plant={"slip_of": 0})


@pytest.mark.parametrize("controller", ["asmc", "dosm"])
def test_undisturbed_line_started_on_the_path_stays_on_it(controller):
    out = run_closed_loop(controller, LINE, 10.0, H,
                          plant=dict(x0=0.0, y0=0.0, theta0=0.0, dist_on=0, slip_on=0))
    err = np.hypot(out["e_x"], out["e_y"])
    # starts at rest while the reference moves at 0.5 m/s: a few cm of lag at start-up only
    assert np.max(err) < 0.05
    assert np.max(after(out, "e_x", 5.0) ** 2 + after(out, "e_y", 5.0) ** 2) < (1e-3) ** 2  # < 1 mm
    assert np.max(np.abs(after(out, "theta", 5.0))) < 1e-3  # heading stays on the line's 0 rad


def test_the_tests_of_the_run_cache_share_one_xdist_group(request, sim):
    # tests/conftest.py: under -n the tests that share `sim` run on one worker, so that each
    # 40 s case is simulated once per test run
    if not request.config.pluginmanager.hasplugin("xdist"):
        pytest.skip("pytest-xdist is not loaded (-p no:xdist)")
    mark = request.node.get_closest_marker("xdist_group")
    assert mark is not None and mark.args == (f"{__name__}.sim",)


# --- the paper's cases, 40 s ---------------------------------------------------------------

@pytest.mark.slow
def test_circle_asmc_tracks_within_3cm(sim):
    out = sim("circle", "asmc")
    m = out["metrics"]
    assert m["max_error_after_10s_m"] <= 0.03  # issue's bound; measured 0.0241 m
    assert m["settle_time_5cm_s"] is not None and m["settle_time_5cm_s"] <= 10.0  # measured 6.6 s
    # the paper's disturbances really acted: eq (28) slips and eq (27) torque at 40 s
    assert out["eta_dot"][-1] == pytest.approx(0.2, abs=1e-15)  # eq (28), exact
    assert out["tau_d_R"][-1] == pytest.approx(2 + math.sin(4.0), abs=1e-12)  # eq (27), rounding


@pytest.mark.slow
def test_trifolium_asmc_tracks_within_6cm(sim):
    m = sim("trifolium", "asmc")["metrics"]
    assert m["max_error_after_10s_m"] <= 0.06  # issue's bound; measured 0.0526 m


@pytest.mark.slow
def test_figure_eight_asmc_stays_within_10cm(sim):
    m = sim("figure_eight", "asmc")["metrics"]
    assert m["max_error_after_10s_m"] <= 0.1  # issue's bound; measured 0.047 m


@pytest.mark.slow
@pytest.mark.parametrize("case", ["circle", "trifolium"])
def test_asmc_ripple_at_most_half_of_dosm(sim, case):
    a = sim(case, "asmc")["metrics"]["torque_ripple_rms_after_4s_Nm"]
    d = sim(case, "dosm")["metrics"]["torque_ripple_rms_after_4s_Nm"]
    assert a <= 0.5 * d  # issue's bound; measured 4.24 vs 8.84 (circle), 4.20 vs 9.32 (trifolium)
    assert d > 5.0  # the DOSM's sign function really chatters (K_s = 10 N.m: ~9 N.m RMS)


@pytest.mark.slow
@pytest.mark.parametrize("case", ["circle", "trifolium", "figure_eight"])
def test_asmc_more_accurate_than_dosm(sim, case):
    a = sim(case, "asmc")["metrics"]["max_error_after_10s_m"]
    d = sim(case, "dosm")["metrics"]["max_error_after_10s_m"]
    assert a <= 0.5 * d  # the paper's ordering; measured 0.024/0.18, 0.053/0.28, 0.047/0.39


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(CASES))
def test_asmc_internals_hold_after_start_up(sim, case):
    out = sim(case, "asmc")
    assert np.all(np.isfinite(out["tau_R"])) and np.all(np.isfinite(out["tau_L"]))
    # observer (16): xi2 tracks D1 = -lambda x1; measured <= 0.0034 m/s after 10 s
    for i in (1, 2):
        assert np.max(np.abs(after(out, f"xi2_{i}", 10.0) - after(out, f"D1_{i}", 10.0))) <= 0.01
    # sliding variable (19) held in the relay's band after start-up: per period the relay moves
    # tau2 by ~(eps+k3+mu) h = 0.5 m/s2; measured <= 0.75, and ~6 before 2 s
    for i in (1, 2):
        assert np.max(np.abs(after(out, f"s_{i}", 4.0))) <= 1.5
    # the controlled point P converges; measured <= 0.0162 m after 10 s
    assert np.max(np.hypot(after(out, "e_P_x", 10.0), after(out, "e_P_y", 10.0))) <= 0.025
    # torque after the start-up and slip-onset transients: measured <= 14.8 N.m
    assert out["metrics"]["peak_torque_after_4s_Nm"] <= 20.0
    # the slip onset at 2 s passes through E^-1 (notes: 41-60 N.m); bounded, measured <= 75 N.m
    sel = (out["time"] >= 1.9) & (out["time"] <= 2.5)
    assert np.max(np.abs(out["tau_R"][sel])) <= 100.0 and np.max(np.abs(out["tau_L"][sel])) <= 100.0


@pytest.mark.slow
def test_line_asmc_crabs_against_the_lateral_slip(sim):
    out = sim("line", "asmc")
    # to move along +x at 0.5 m/s with eta_dot = 0.2 across the axle, eq (2) needs
    # v sin th + eta cos th = 0 and v cos th - eta sin th = 0.5, i.e. sin th = -eta / 0.5
    th_eq = -math.asin(0.2 / 0.5)
    th = after(out, "theta", 10.0)
    assert np.mean(th) == pytest.approx(th_eq, abs=0.03)  # longitudinal slip wobbles it; measured 0.006
    assert np.max(np.hypot(after(out, "e_P_x", 10.0), after(out, "e_P_y", 10.0))) <= 0.025  # P tracked
    # M trails P by d: its error is about d |sin th| = 0.04 m (notes item 9); measured 0.053
    assert out["metrics"]["max_error_after_10s_m"] <= 0.07
    assert out["x"][-1] == pytest.approx(20.0, abs=0.1)  # it kept up with the 0.5 m/s reference


@pytest.mark.slow
@pytest.mark.parametrize("onset", [1, 2], ids=["impulse", "smooth"])
def test_circle_asmc_with_other_slip_onsets(sim, onset):
    """Notes item 7: the treatment of the slip step barely changes the result."""
    out = sim("circle", "asmc", slip_onset=onset)
    m = out["metrics"]
    base = sim("circle", "asmc")["metrics"]
    assert m["max_error_after_10s_m"] <= 0.03  # same bound as the default; measured 0.0240, 0.0243
    assert m["max_error_after_10s_m"] == pytest.approx(base["max_error_after_10s_m"], rel=0.05)  # measured 1 %
    sel = (out["time"] >= 1.9) & (out["time"] <= 2.5)
    # the onset spike stays bounded: measured 71 N.m (impulse), 78 N.m (smooth) vs 66 (drop)
    assert max(np.max(np.abs(out["tau_R"][sel])), np.max(np.abs(out["tau_L"][sel]))) <= 100.0
