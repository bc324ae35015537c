"""The Done-when figures of issue 32 (cosim/report/grip_figures.py) on hand-made runs."""
from __future__ import annotations

import numpy as np
import pytest

from cosim.report.grip_figures import crossings, grip_figures


def test_crossings_of_a_boolean_run():
    t = np.arange(10.0)
    inside = np.array([0, 1, 1, 0, 0, 1, 0, 0, 1, 1], bool)
    assert crossings(t, inside) == [(1.0, 2.0), (5.0, 5.0), (8.0, 9.0)]


def test_figures_of_a_straight_run_across_a_patch():
    # along x at 1 m/s, heading 0; the patch covers x in [3, 5]: the right contact (y = -0.3)
    # enters at t = 3 s and leaves at t = 5 s
    t = np.arange(0.0, 20.0, 0.001)
    x, y, th = t.copy(), np.zeros_like(t), np.zeros_like(t)
    rim = np.where((t > 5.0) & (t < 6.5), 3.0, 1.0)        # the right wheel spins for 1.5 s after it
    err = np.where((t > 3.0) & (t < 7.2), 0.5, 0.005)       # back within 2 cm 2.2 s after the patch
    err[t > 15.0] = 0.04                                     # an error outside the patch
    slip = np.where(t > 16.0, 0.5, 0.0)                      # a quarter of the steps after 4 s
    arrays = dict(time=t, x_true=x, y_true=y, theta_true=th, phi_dot_R=rim / 0.15,
                  phi_dot_L=np.ones_like(t) / 0.15, slip_ratio_R=slip, slip_ratio_L=np.zeros_like(t))
    plant = dict(patch_x_min=3.0, patch_x_max=5.0, patch_y_min=-1.0, patch_y_max=1.0)
    f = grip_figures(arrays, plant, err)
    assert f["patch_crossings"] == [(3.0, 5.0)]
    assert f["runaway_ratio"] == pytest.approx(3.0, rel=1e-3)     # 3 m/s rim on 1 m/s ground after 6 s
    assert f["recovery_s"] == pytest.approx(2.2, abs=2e-3)
    assert f["err10_outside_m"] == pytest.approx(0.04)
    assert f["slip_share_after_4s"] == pytest.approx(4.0 / 16.0, abs=1e-3)


def test_the_grip_section_shows_every_controller_on_both_plants_and_judges_the_asmc():
    from cosim.report import lab_grip
    rows = []
    for name, label, ctrl, plant in lab_grip.jobs():
        # the ASMC misses lab-grip's err10 on MuJoCo only; the others' figures are not judged
        err = 0.02 if (name, ctrl, plant) == ("lab-grip", "asmc", "mujoco") else 0.01
        rows.append(dict(kind="grip", curve=name, variant=label, plant=plant, status="ok",
                         max_error_after_10s_m=err, torque_ripple_rms_after_4s_Nm=0.4, slip_share_after_4s=0.0,
                         rest_load_kg=[4.75, 4.75, 4.5] if plant == "mujoco" else None))
    assert {(r["plant"], r["variant"]) for r in rows} == {(p, v) for _, p in lab_grip.PLANTS for v, _ in lab_grip.VARIANTS}
    text = "\n".join(lab_grip.section(rows))
    assert ("text before\n" + text).startswith("text before" + lab_grip.SECTION_START)  # as the document joins it
    assert "| lab-grip | err10 <= 0.015 m | tyre plant | 0.01 met | 0.01 | 0.01 | 0.01 |" in text
    assert "| lab-grip | err10 <= 0.015 m | MuJoCo | 0.02 **missed** | 0.01 | 0.01 | 0.01 |" in text
    assert "rests 4.750 kg on each tyre" in text and "overrate the grip by 5.3 %" in text
    for name in lab_grip.LAB_ON_MUJOCO:
        assert f"| {name} | Kanayama-PI | 0.01 |" in text
