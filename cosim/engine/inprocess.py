"""The closed loop called in-process: the models' functions directly, no FMI.

The reference for tests and benchmarks: the FMU co-simulation must reproduce it.
Order per step k (t_k = t0 + k h), the same as the master's Gauss-Seidel order:
the controller samples the plant outputs at t_k and computes tau_k, then the plant
integrates [t_k, t_k+1] with tau_k held.  With a controller period of m steps the
controller samples only when k % m == 0 and tau holds for m plant steps.
"""
from __future__ import annotations

from itertools import chain
from operator import itemgetter
from typing import Dict, Optional

import numpy as np

from controller import registry
from controller.common import MEAS_NAMES, Measurement, reference_inputs
from controller.reference import BUILTIN
from plant.wmr import OUTPUT_NAMES, Plant, PlantParams

_MEAS_IDX = tuple(OUTPUT_NAMES.index(n) for n in MEAS_NAMES)
_measured = itemgetter(*_MEAS_IDX)    # the controller's inputs of the plant outputs, one C call


def _array(rows, width: int) -> np.ndarray:
    """(len(rows), width) float array of equal-length tuples (fromiter: 10x np.array's speed here)."""
    return np.fromiter(chain.from_iterable(rows), dtype=float, count=len(rows) * width).reshape(len(rows), width)


def make_controller(kind: str, overrides: Optional[Dict] = None):
    """A law instance of a registered controller from its name and parameter overrides."""
    return registry.make(kind, overrides)


def run_closed_loop(controller: str = "asmc", trajectory: Optional[int] = None, stop_time: float = 40.0,
                    step: float = 1e-3, plant: Optional[Dict] = None,
                    ctrl: Optional[Dict] = None, t0: float = 0.0,
                    controller_period: Optional[float] = None,
                    reference=None, plant_model: str = "wmr") -> Dict[str, np.ndarray]:
    """Simulate and return arrays: time, plant outputs, tau_R, tau_L and the diagnostics.

    ``trajectory`` (a built-in curve id) overrides the controller's own ``trajectory``.
    ``controller_period`` (s, a multiple of step): the controller samples every that
    many seconds and its torque holds in between, the master's multirate schedule.
    ``reference``: a controller.paths Path fed as the reference inputs (as from the
    ReferenceGenerator FMU, the controller at trajectory = 0) instead of a built-in curve.
    ``plant_model``: "wmr" (plant/wmr.py) or "mujoco" (plant/mujoco, ``plant`` its parameters).
    """
    if plant_model == "mujoco":
        from plant.mujoco.plant import make_plant
        pl = make_plant(plant or {})
    else:
        pl = Plant(PlantParams.from_dict(plant or {}))
    pl.reset(t0)
    law = make_controller(controller, ctrl)
    if reference is not None:
        def ref_fn(t, _p=law.p):
            return reference_inputs(_p, reference.sample_full(t))
    else:
        ref_fn = BUILTIN[law.p.trajectory if trajectory is None else trajectory]
    n = int(round((stop_time - t0) / step))
    every = 1 if controller_period is None else int(round(controller_period / step))
    diag_names = tuple(law.diag)
    diag_of = itemgetter(*diag_names) if len(diag_names) > 1 else (lambda dg: tuple(dg[k] for k in diag_names))
    # rows as tuples, made arrays once at the end: the same floats, without a numpy
    # conversion per row (a third of the step once the models are compiled)
    rows, taus, diags = [], [], []
    plant_step = pl.step
    for k in range(n + 1):
        t = t0 + k * step
        y = pl.outputs()
        if k < n and k % every == 0:
            # no sample at the final point: the torque of the last period is shown, as the master does
            tau = law.step(t, every * step, Measurement(*_measured(y)), ref_fn(t))
        rows.append(y)
        taus.append(tau)
        diags.append(diag_of(law.diag))
        if k < n:
            plant_step(t, step, tau[0], tau[1])
    names = pl.output_names      # OUTPUT_NAMES, and the tyre outputs after them for a tyre plant
    rows_np = _array(rows, len(names))
    taus_np = _array(taus, 2)
    diags_np = _array(diags, len(diag_names))
    out = {"time": t0 + step * np.arange(n + 1)}
    out.update({nm: rows_np[:, i] for i, nm in enumerate(names)})
    out["tau_R"], out["tau_L"] = taus_np[:, 0], taus_np[:, 1]
    out.update({nm: diags_np[:, i] for i, nm in enumerate(diag_names)})
    return out
