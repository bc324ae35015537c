"""The figures of issue 32's Done-when table, from a run's arrays on the tyre plant.

``grip_figures(arrays, scenario)`` takes the arrays of a run (``run_one(..., keep_arrays=True)``:
time, the true pose, the wheel speeds, the torques and the tyre outputs ``slip_ratio_R``,
``slip_ratio_L``) and the scenario it ran, and returns:

- ``slip_share_after_4s``: the share of the steps after 4 s in which a tyre's |slip ratio| is
  over 0.2 (lab-grip: at most 2 %);
- on a scenario with a patch (``patch_x_min < patch_x_max``), each crossing of it by either
  contact point, from the true pose: ``patch_crossings`` [(t_in, t_out)], ``runaway_ratio``
  (the largest |r phi_dot| / |v_c| of a wheel from 1 s after each crossing to the next, v_c its
  contact point's ground speed from the true pose, over the steps where |v_c| > 0.1 m/s; at most
  2), ``recovery_s`` (the longest time after a crossing until the error is back within 2 cm; at
  most 3 s, None = never; ``recoveries_s`` each crossing's, ``patch_peak_error_m`` each one's
  largest error from entry to 3 s after the exit), ``err10_outside_m`` (the largest error after 10 s outside the
  crossings and the 3 s after each; at most 0.03 m).

The error is the true pose of M against the reference, as the runs' ``max_error_after_10s_m``.
"""
from __future__ import annotations

from typing import Dict, List, Optional, Tuple

import numpy as np

SLIP_RATIO_LIMIT = 0.2
RUNAWAY_AFTER_S = 1.0
RECOVERY_BAND_M = 0.02
RECOVERY_WINDOW_S = 3.0
GROUND_SPEED_FLOOR = 0.1


def patch_of(plant: Dict) -> Optional[Tuple[float, float, float, float]]:
    """(x_min, x_max, y_min, y_max) of the scenario's patch, or None without one."""
    x0, x1 = float(plant.get("patch_x_min", 0.0)), float(plant.get("patch_x_max", 0.0))
    if not x0 < x1:
        return None
    return x0, x1, float(plant.get("patch_y_min", 0.0)), float(plant.get("patch_y_max", 0.0))


def contact_points(x: np.ndarray, y: np.ndarray, th: np.ndarray, b: float):
    """((x_R, y_R), (x_L, y_L)): the right wheel at -b along the robot's y axis, the left at +b."""
    s, c = np.sin(th), np.cos(th)
    return (x + b * s, y - b * c), (x - b * s, y + b * c)


def crossings(t: np.ndarray, inside: np.ndarray) -> List[Tuple[float, float]]:
    """[(t_in, t_out)] of the runs of True in ``inside`` (t_out = the last time if still inside)."""
    out = []
    edges = np.flatnonzero(np.diff(inside.astype(np.int8)))
    state, start = bool(inside[0]), float(t[0])
    for i in edges:
        if state:
            out.append((start, float(t[i])))
        else:
            start = float(t[i + 1])
        state = not state
    if state:
        out.append((start, float(t[-1])))
    return out


def grip_figures(arrays: Dict[str, np.ndarray], plant: Dict, error: np.ndarray, r: float = 0.15,
                 b: float = 0.3) -> Dict[str, object]:
    """The Done-when figures of one run (see the module's docstring); ``error`` is |e| at M (m)
    at the arrays' times, ``r``, ``b`` the plant's wheel radius and half-track (m)."""
    t = arrays["time"]
    out: Dict[str, object] = {}
    if "slip_ratio_R" in arrays:
        late = t >= 4.0
        bad = (np.abs(arrays["slip_ratio_R"]) > SLIP_RATIO_LIMIT) | (np.abs(arrays["slip_ratio_L"]) > SLIP_RATIO_LIMIT)
        out["slip_share_after_4s"] = float(np.mean(bad[late])) if late.any() else None
    patch = patch_of(plant)
    if patch is None or "x_true" not in arrays:
        return out
    x, y, th = arrays["x_true"], arrays["y_true"], arrays["theta_true"]
    x0, x1, y0, y1 = patch
    (xr, yr), (xl, yl) = contact_points(x, y, th, b)
    inside = ((xr >= x0) & (xr <= x1) & (yr >= y0) & (yr <= y1)) | ((xl >= x0) & (xl <= x1) & (yl >= y0) & (yl <= y1))
    cross = crossings(t, inside)
    out["patch_crossings"] = [(round(a, 3), round(c, 3)) for a, c in cross]
    # ground speed of each contact point from the true pose (central differences)
    vx, vy, w = np.gradient(x, t), np.gradient(y, t), np.gradient(np.unwrap(th), t)
    v = np.cos(th) * vx + np.sin(th) * vy
    vc = (v + b * w, v - b * w)
    rim = (r * arrays["phi_dot_R"], r * arrays["phi_dot_L"])
    worst, recovery = 0.0, 0.0
    recoveries, peaks = [], []
    excluded = np.zeros_like(inside)
    for k, (a, c) in enumerate(cross):
        nxt = cross[k + 1][0] if k + 1 < len(cross) else float(t[-1]) + 1.0
        after = (t >= c + RUNAWAY_AFTER_S) & (t < nxt)
        for i in (0, 1):
            m = after & (np.abs(vc[i]) > GROUND_SPEED_FLOOR)
            if m.any():
                worst = max(worst, float(np.max(np.abs(rim[i][m]) / np.abs(vc[i][m]))))
        back = np.flatnonzero((t >= c) & (error <= RECOVERY_BAND_M))
        rec = float(t[back[0]]) - c if back.size else None
        recovery = None if rec is None or recovery is None else max(recovery, rec)
        recoveries.append(None if rec is None else round(rec, 3))
        peaks.append(round(float(np.max(error[(t >= a) & (t <= c + RECOVERY_WINDOW_S)])), 4))
        excluded |= (t >= a) & (t <= c + RECOVERY_WINDOW_S)
    out["runaway_ratio"] = worst
    out["recovery_s"] = recovery
    out["recoveries_s"] = recoveries
    out["patch_peak_error_m"] = peaks
    keep = (t >= 10.0) & ~excluded
    out["err10_outside_m"] = float(np.max(error[keep])) if keep.any() else None
    return out
