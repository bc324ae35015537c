"""The ASMC lab set keeps lab-grip's traction on the MuJoCo plant (issue 34: the traction rows of
issue 32 on a second physics), in-process over the catch-up from lab-circle's start.

The 40 s FMU runs of docs/lab-conditions.md ("On tyres ... on both plants") hold the Done-when
figures; this checks the claim on MuJoCo's contacts in CI: lab-grip as ``--plant mujoco`` runs it
(the tyre law dropped, mu 0.9 kept), the scenario's [asmc] table, 5 s.
"""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

from cosim import scenarios as scn  # noqa: E402
from cosim.engine.inprocess import run_closed_loop  # noqa: E402
from cosim.engine.metrics import true_error  # noqa: E402
from cosim.engine.plants import apply_plant  # noqa: E402
from cosim.engine.reference import sampler  # noqa: E402


def _catch_up(**ctrl):
    sc = scn.load("lab-grip")
    apply_plant([sc], "mujoco")
    assert sc.plant["mu_R"] == sc.plant["mu_L"] == 0.9 and "tyre_model" not in sc.plant
    a = run_closed_loop("asmc", stop_time=5.0, plant=sc.plant, ctrl={**sc.controller_params("asmc"), **ctrl},
                        controller_period=sc.controller_period, plant_model="mujoco")
    t = a["time"]
    e_x, e_y = true_error(t, a["x_true"], a["y_true"], sampler(1, None))
    err = np.hypot(e_x, e_y)
    slip = np.maximum(np.abs(a["slip_ratio_R"]), np.abs(a["slip_ratio_L"]))
    return t, err, slip


@pytest.mark.slow
def test_the_lab_set_keeps_the_tyres_gripping_through_lab_grips_catch_up_on_mujoco():
    t, err, slip = _catch_up()
    # no wheel spins: |slip ratio| 0.107 at most in this run (issue 32's bound is 0.2)
    assert slip.max() < 0.2
    # the 3.2 m error closes steadily, at the catch-up speed: 3.36, 2.67, 1.98, 1.29, 0.60 m at 1..5 s
    at = [err[np.searchsorted(t, s)] for s in (1.0, 2.0, 3.0, 4.0, 5.0)]
    assert all(b < a - 0.5 for a, b in zip(at, at[1:])), at
    assert at[-1] < 0.8


@pytest.mark.slow
def test_told_nothing_of_the_grip_the_lab_set_spins_its_wheels_on_mujoco():
    """The checks above can fail: with grip_mu = 0 the catch-up asks 20 N.m, the tyres slide
    (|slip ratio| > 0.2 in 98 % of the steps in this run) and the error stops closing."""
    t, err, slip = _catch_up(grip_mu=0.0)
    assert np.mean(slip > 0.2) > 0.5
    assert err[np.searchsorted(t, 5.0)] > 1.0
