"""The WmrPlant FMU's core: the slip-disturbed WMR plant of plant/wmr.py, rolling or on tyres.

Its parameters and outputs come from plant/wmr.py (PlantParams, OUTPUT_NAMES, ...): a plant
option added there (the tyre model's parameters and outputs) reaches the FMU unchanged here.
"""
from __future__ import annotations

import math

from fmu_src.core import AdapterCore, named
from plant import wmr as pwmr


def divergence(what: str, names, y) -> str:
    """Why outputs ``y`` (named ``names``, the pose x, y first) end a plant's run: the first
    non-finite output, else the pose beyond 1e6 m; "" when neither."""
    for name, v in zip(names, y):
        if not math.isfinite(v):
            return f"{what} diverged: output {name} = {v!r}"
    if abs(y[0]) > 1e6 or abs(y[1]) > 1e6:
        return f"{what} diverged: pose ({y[0]!r}, {y[1]!r}) m is beyond 1e6 m"
    return ""


class WmrPlantCore(AdapterCore):
    """The slip-disturbed WMR plant of plant/wmr.py."""

    PARAMS = pwmr.PlantParams
    INPUTS = (("tau_R", "N.m", "torque applied to the right wheel"),
              ("tau_L", "N.m", "torque applied to the left wheel"))
    # the tyre plant's outputs after the rolling plant's: an FMU's outputs are fixed, so the
    # rolling plant (tyre_model = 0) reports 0 there, written once at _build and never again
    OUTPUTS = named(pwmr.OUTPUT_NAMES + pwmr.TYRE_OUTPUT_NAMES, pwmr.OUTPUT_UNITS + pwmr.TYRE_OUTPUT_UNITS,
                    pwmr.OUTPUT_DOCS + pwmr.TYRE_OUTPUT_DOCS)
    DESCRIPTION = ("Differential-drive WMR with wheel slip and input torque disturbance, "
                   "eqs (1)-(3), (27), (28), or on brush tyres (tyre_model = 1); RK4 with n_substeps "
                   "per communication step")

    def _build(self, params) -> None:
        self._plant = pwmr.Plant(params)
        self._plant.reset(self._t)
        self._n = len(self._plant.output_names)
        self._y = [0.0] * len(self.OUTPUTS)
        self._y[:self._n] = self._plant.outputs()

    def _step(self, t: float, h: float) -> str:
        pl = self._plant
        pl.step(t, h, self._u[0], self._u[1])
        y = pl.outputs()
        if not math.isfinite(sum(y)) or abs(y[0]) > 1e6 or abs(y[1]) > 1e6:
            return divergence("the plant state", pl.output_names, y)
        self._y[:self._n] = y
        return ""

    def _model_state(self):
        return self._plant.get_state()

    def _set_model_state(self, st) -> None:
        self._plant.set_state(st)
        self._y[:self._n] = self._plant.outputs()
