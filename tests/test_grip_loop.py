"""A closed loop that loses grip and recovers (issue 32): the ASMC's lab set on the tyre plant
starts on an icy patch (mu 0.15) with the disturbance (27) on, told a floor of mu 0.9; in-process."""
from __future__ import annotations

import numpy as np

from cosim.engine.inprocess import run_closed_loop
from cosim.report.grip_figures import grip_figures
from controller.asmc_lab import lab_set
from controller.reference import line

# at rest on the line (0.5 m/s along x from the origin, trajectory 4), on the ice up to x = 0.5 m
PLANT = dict(x0=0.0, y0=0.0, theta0=0.0, tyre_model=1, slip_on=0, tau_limit=20.0,
             patch_mu=0.15, patch_x_min=-1.0, patch_x_max=0.5, patch_y_min=-1.0, patch_y_max=1.0)
GRIP = dict(grip_mu=0.9, wheel_load=5.0, catch_up_speed=0.7)


def _run(ctrl):
    a = run_closed_loop("asmc", trajectory=4, stop_time=5.0, plant=PLANT, ctrl=dict(lab_set(), **ctrl),
                        controller_period=0.005)
    ref = np.array([line(t)[:2] for t in a["time"]])
    err = np.hypot(ref[:, 0] - a["x_true"], ref[:, 1] - a["y_true"])
    slip = np.maximum(np.abs(a["slip_ratio_R"]), np.abs(a["slip_ratio_L"]))
    return a["time"], err, slip, grip_figures(a, PLANT, err)


def test_loses_grip_on_the_ice_and_recovers():
    t, err, slip, f = _run(GRIP)
    (t_in, t_out), = f["patch_crossings"]
    assert t_in == 0.0 and 0.9 < t_out < 1.3
    # the start asks more than the ice gives: the tyres slide (|slip ratio| 0.39 in this run) ...
    assert slip[t <= t_out].max() > 0.2
    # ... the spin guard brings them back to grip while still on the ice (0.0 after 0.75 s here)
    assert slip[t > 0.75].max() < 0.2
    # and the robot stays near the path: 0.106 m at most here, back within 2 cm 0.94 s after the ice
    assert err.max() < 0.15
    assert f["runaway_ratio"] < 2.0 and f["recovery_s"] is not None and f["recovery_s"] < 3.0
    assert err[t >= t_out + 1.5].max() < 0.02


def test_without_traction_keeping_the_wheels_keep_sliding():
    """The checks above can fail: the lab set told nothing of the floor spins, then locks, its
    wheels on the ice (|slip ratio| 1.47 after 0.75 s in this run) and leaves the path by 0.34 m."""
    t, err, slip, f = _run({})
    assert slip[t > 0.75].max() > 0.2 and err.max() > 0.25
