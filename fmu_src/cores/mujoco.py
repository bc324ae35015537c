"""The MuJoCo plant as an FMU, MujocoPlant: plant/mujoco behind the common AdapterCore.

Its variables are WmrPlant's inputs and outputs (with the tyre outputs after them), the
numbers of plant/mujoco/params.py MujocoParams and the texts of MjcfNames as String
parameters.  The shipped MJCF travels in the FMU's resources (RESOURCES, which
fmu_src/build.py adds: resources/paper_robot/...); a relative ``mjcf`` is looked up there first.

mujoco itself is not bundled: the FMU imports it from the host's Python, at exit of
Initialization Mode, and reports through the FMI logger, with status error, when that
Python has no mujoco (docs/mujoco.md).  Its state (getFMUstate, serialize) is MuJoCo's
integration state as floats, which JSON writes and reads back bit for bit.
"""
from __future__ import annotations

import math

from fmu_src.core import AdapterCore, named
from fmu_src.cores.plant import WmrPlantCore, divergence
from plant.mujoco import MujocoUnavailable
from plant.mujoco import plant as mplant
from plant.mujoco.loader import MjcfError
from plant.mujoco.params import MODEL_DIR, MjcfNames, MujocoParams


class MujocoPlantCore(AdapterCore):
    """The robot of an MJCF in MuJoCo, with the inputs, outputs and sensors of WmrPlant."""

    PARAMS = MujocoParams
    STRING_PARAMS = MjcfNames.describe()
    INPUTS = WmrPlantCore.INPUTS
    OUTPUTS = named(mplant.MUJOCO_OUTPUT_NAMES, mplant.MUJOCO_OUTPUT_UNITS, mplant.MUJOCO_OUTPUT_DOCS)
    # (file, name in the FMU) of the shipped MJCF: in the FMU's own resources, as its bundled code
    # may run from another FMU's folder (equal package names); empty inside an FMU
    RESOURCES = tuple((f, f"resources/{f.relative_to(MODEL_DIR).as_posix()}")
                      for f in sorted(MODEL_DIR.rglob("*.xml")))
    DESCRIPTION = ("Differential-drive WMR in MuJoCo (contact friction under each tyre), from the shipped "
                   "MJCF of the paper robot or the String parameter mjcf; the same inputs, outputs and "
                   "sensor model as WmrPlant. Needs the mujoco package in the host's Python")

    def _make_model(self) -> str:
        try:
            return super()._make_model()
        except MujocoUnavailable as exc:
            return str(exc)
        except (MjcfError, ValueError) as exc:
            return f"invalid model: {exc}"

    def _build(self, params) -> None:
        names = MjcfNames(**{n: str(self._par[n]) for n, _, _ in self.STRING_PARAMS})
        key = (params, names)
        pl = getattr(self, "_plant", None)
        if pl is None or self._plant_key != key:
            # compiled once per parameter set: a master's every setFMUstate rebuilds the model
            pl = self._plant = mplant.MujocoPlant(params, names, getattr(self, "resources", None))
            self._plant_key = key
        pl.reset(self._t)
        self._y = list(pl.outputs())

    def _step(self, t: float, h: float) -> str:
        pl = self._plant
        pl.step(t, h, self._u[0], self._u[1])
        y = pl.outputs()
        if not math.isfinite(sum(y)) or abs(y[0]) > 1e6 or abs(y[1]) > 1e6:
            return divergence("the MuJoCo state", mplant.MUJOCO_OUTPUT_NAMES, y)
        self._y = list(y)
        return ""

    def _model_state(self):
        return self._plant.get_state()

    def _set_model_state(self, st) -> None:
        self._plant.set_state(st)
        self._y = list(self._plant.outputs())

