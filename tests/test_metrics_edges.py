"""cosim/engine/metrics.py at the edges of its windows: samples exactly on 1, 2, 4 and 10 s,
values exactly on the band, runs too short for a metric, coarse steps, non-finite runs.

Each window of metrics.json is "from t on", inclusive, so a sample at exactly t belongs to
it; the tests put the only interesting sample there.  All values are exact sums of a few
samples, so they are compared to rounding.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.engine.metrics import METRIC_KEYS, centred_moving_average, compute_metrics, run_metrics, settle_time

H = 1e-3


def grid(t_end: float, h: float = H) -> np.ndarray:
    return np.arange(int(round(t_end / h)) + 1) * h


def zeros(t):
    return np.zeros_like(t)


def test_window_starts_include_their_first_sample():
    t = grid(12.0)
    k = {s: int(round(s / H)) for s in (2.0, 4.0, 10.0)}
    e_x, e_y, tau_R, tau_L = zeros(t), zeros(t), zeros(t), zeros(t)
    e_x[k[2.0]] = -0.3            # |e_x| after 2 s: only the sample at 2 s
    e_y[k[10.0]] = 0.4            # |e| after 10 s: only the sample at 10 s
    tau_R[k[4.0]] = -6.0          # |tau| after 4 s: only the sample at 4 s
    tau_L[k[2.0]] = 9.0           # in [2, 4): only the sample at 2 s
    m = compute_metrics(t, e_x, e_y, tau_R, tau_L, H)
    assert m["max_ex_after_2s_m"] == 0.3
    assert m["max_error_after_10s_m"] == 0.4
    assert m["peak_torque_after_4s_Nm"] == 6.0
    assert m["peak_torque_2_to_4s_Nm"] == 9.0
    # one sample later the windows would miss them: a guard that the samples are the first
    assert t[k[4.0]] == 4.0 and t[k[10.0]] == 10.0 and t[k[2.0]] == 2.0


def test_windows_end_where_they_say():
    """Values just inside each window, away from its start: found by the right window only."""
    t = grid(12.0)
    e_x, e_y, tau_R, tau_L = zeros(t), zeros(t), zeros(t), zeros(t)
    e_x[int(2.5 / H)] = 0.2       # after 2 s but before 3 s
    e_y[int(10.5 / H)] = 0.7      # after 10 s but before 11 s
    tau_R[int(4.5 / H)] = 3.0     # after 4 s but before 5 s
    tau_L[int(2.5 / H)] = -4.0    # in [2, 3) s
    m = compute_metrics(t, e_x, e_y, tau_R, tau_L, H)
    assert m["max_ex_after_2s_m"] == 0.2
    assert m["max_error_after_10s_m"] == 0.7
    assert m["peak_torque_after_4s_Nm"] == 3.0   # the -4 N.m is at 2.5 s, before 4 s
    assert m["peak_torque_2_to_4s_Nm"] == 4.0
    assert m["peak_torque_Nm"] == 4.0


def test_ripple_window_starts_at_4s_and_counts_its_first_sample():
    """A single spike at 4.000 s: its residual against the 51-sample average is counted from
    the sample at 4 s on (26 samples of the window after it are inside)."""
    t = grid(6.0)
    tau = zeros(t)
    k4 = int(round(4.0 / H))
    tau[k4] = 51.0
    m = compute_metrics(t, zeros(t), zeros(t), tau, zeros(t), H)
    resid = tau - centred_moving_average(tau, 51)
    sel = t >= 4.0
    want = math.sqrt(np.mean(resid[sel] ** 2))
    assert m["torque_ripple_rms_after_4s_Nm"] == pytest.approx(want, rel=1e-12)
    without_first = math.sqrt(np.mean(resid[t > 4.0] ** 2))
    assert abs(want - without_first) > 0.1 * want  # the first sample matters here
    # the spike in [4, 5) s is inside the window: the ripple is far from zero
    assert want > 1.0


def test_ripple_with_a_step_coarser_than_the_50ms_window():
    """At h = 0.1 s the window is one sample: the average is the signal, no ripple."""
    t = grid(10.0, 0.1)
    tau = np.where(np.arange(len(t)) % 2 == 0, 1.0, -1.0)
    m = compute_metrics(t, zeros(t), zeros(t), tau, tau, 0.1)
    assert m["torque_ripple_rms_after_4s_Nm"] == 0.0
    assert np.array_equal(centred_moving_average(tau, 1), tau)


def test_total_variation_window_starts_at_1s_and_needs_two_samples():
    t = np.array([0.0, 0.5, 1.0, 1.5])
    tau = np.array([0.0, 0.0, 2.0, -1.0])
    m = compute_metrics(t, zeros(t), zeros(t), tau, zeros(t), 0.5)
    # from the sample at 1 s: |(-1) - 2| = 3 N.m over 0.5 s
    assert m["torque_tv_per_s"] == pytest.approx(6.0, rel=1e-15)
    t2 = np.array([0.0, 0.5, 1.0])
    m2 = compute_metrics(t2, zeros(t2), zeros(t2), np.array([0.0, 5.0, 2.0]), zeros(t2), 0.5)
    assert m2["torque_tv_per_s"] is None  # one sample from 1 s on: no variation to speak of
    # a jump between 1.0 and 1.001 s is counted, a jump between 1.5 and 2.5 s too
    t3 = grid(3.0)
    tau3 = np.where(t3 > 1.0, 1.0, 0.0) + np.where(t3 > 1.5, 2.0, 0.0)
    m3 = compute_metrics(t3, zeros(t3), zeros(t3), tau3, zeros(t3), H)
    assert m3["torque_tv_per_s"] == pytest.approx(3.0 / 2.0, rel=1e-12)


def test_settle_time_counts_an_error_exactly_on_the_band_as_settled():
    t = grid(1.0)
    err = np.where(t < 0.5, 0.1, 0.05)
    assert settle_time(t, err, 0.05) == 0.5


def test_an_empty_run_has_no_metric():
    # (compute_metrics itself is not called on an empty run: settle_time would index t[0])
    e = np.zeros(0)
    assert run_metrics(e, e, e, e, e, H) == dict.fromkeys(METRIC_KEYS)


def test_run_metrics_gives_floats_and_all_none_for_a_diverged_run():
    t = grid(12.0)
    e_x = 0.01 * np.ones_like(t)
    tau = np.sin(t)
    out = run_metrics(t, e_x, zeros(t), tau, -tau, H)
    ref = compute_metrics(t, e_x, zeros(t), tau, -tau, H)
    assert list(out) == list(METRIC_KEYS)
    assert out == ref and all(type(v) is float for v in out.values())
    for bad in ("e_x", "e_y", "tau_R", "tau_L"):
        sig = {"e_x": e_x, "e_y": zeros(t), "tau_R": tau, "tau_L": -tau}
        sig[bad] = sig[bad].copy()
        sig[bad][5] = math.nan
        assert run_metrics(t, sig["e_x"], sig["e_y"], sig["tau_R"], sig["tau_L"], H) == \
            dict.fromkeys(METRIC_KEYS), bad
    # a metric that does not exist (a run shorter than 4 s) stays None among floats
    short = grid(3.0)
    out = run_metrics(short, 0.01 * np.ones_like(short), zeros(short), np.ones_like(short),
                      zeros(short), H)
    assert out["peak_torque_after_4s_Nm"] is None and out["peak_torque_Nm"] == 1.0


def test_run_metrics_maps_an_infinite_metric_to_none():
    """A finite run can still give an infinite figure: a torque of 1e308 N.m twice gives a
    total variation that overflows.  metrics.json has no inf: it becomes None."""
    t = grid(2.0)
    tau = np.where(np.arange(len(t)) % 2 == 0, 1e308, -1e308)
    with np.errstate(over="ignore"):
        out = run_metrics(t, zeros(t), zeros(t), tau, zeros(t), H)
    assert out["torque_tv_per_s"] is None
    assert out["peak_torque_Nm"] == 1e308


def test_saturated_fraction_counts_samples_where_either_torque_is_at_the_limit():
    # 8 samples; |tau_R| or |tau_L| >= 1.5 at samples 1 (tau_L = -2), 2 (tau_R = 2), 3 (exactly 1.5): 3/8
    t = np.arange(8) * 0.5
    tau_R = np.array([0.0, 1.0, 2.0, 1.5, 1.0, 0.0, 1.2, 0.0])
    tau_L = np.array([0.0, -2.0, 0.0, 0.0, -1.4, 1.0, 0.0, 0.0])
    e = zeros(t)
    assert compute_metrics(t, e, e, tau_R, tau_L, 0.5, tau_limit=1.5)["saturated_fraction"] == 3 / 8
    assert run_metrics(t, e, e, tau_R, tau_L, 0.5, tau_limit=1.5)["saturated_fraction"] == 3 / 8
    # at 1 N.m: samples 1-6 (1.0, -2, 2, 1.5, -1.4, 1.0 at or beyond it), not 0 and 7
    assert compute_metrics(t, e, e, tau_R, tau_L, 0.5, tau_limit=1.0)["saturated_fraction"] == 6 / 8
    # no limit given: none counted (1 N.m would count six)
    assert compute_metrics(t, e, e, tau_R, tau_L, 0.5)["saturated_fraction"] == 0.0
    assert run_metrics(t, e, e, tau_R, tau_L, 0.5)["saturated_fraction"] == 0.0
