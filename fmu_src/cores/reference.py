"""The ReferenceGenerator FMU's core: the reference of controller/paths."""
from __future__ import annotations

import math

from controller import common as ccommon
from controller import paths as cpaths
from fmu_src.core import AdapterCore


class ReferenceGeneratorCore(AdapterCore):
    """The reference of controller/paths: a sized built-in curve, or a waypoint/timed path file.

    Stateless given t: the outputs after the step ending at t are the reference at t, so a
    controller reading them at its sample t gets ref(t) in any ordering.  A relative
    path_file is looked up in the FMU's resources folder first, then the working directory.
    """

    PARAMS = cpaths.ReferenceParams
    STRING_PARAMS = (("path_file", "", "CSV path file (x,y[,stop] waypoints or t,x,y timed) for curve = "
                                       "0; relative: the FMU's resources folder, else the working directory"),)
    OUTPUTS = tuple((n, u, f"reference {n.replace('_ref', '')}: the controllers' input of this name")
                    for n, u in zip(ccommon.REF_NAMES, ccommon.REF_UNITS))
    DESCRIPTION = ("Reference trajectory for the WMR controllers (trajectory = 0, ref_heading = 1): "
                   "position with three derivatives and heading with two, from a sized built-in curve "
                   "or a smoothed and timed waypoint or timed path file (controller/paths)")

    def _make_model(self) -> str:
        try:
            return super()._make_model()
        except cpaths.PathError as exc:
            return f"invalid path: {exc}"

    def _resolve(self, name: str) -> str:
        import os
        if os.path.isabs(name):
            return name
        res = getattr(self, "resources", None)
        if res:
            cand = os.path.join(str(res), name)
            if os.path.exists(cand):
                return cand
        return name

    def _build(self, params) -> None:
        name = str(self._par.get("path_file", ""))
        if params.curve == cpaths.PATH:
            if not name:
                raise cpaths.PathError("curve = 0 (path) needs path_file, the name of a CSV path file")
            self._path = cpaths.make_path(params, file=self._resolve(name))
        else:
            if name:
                raise cpaths.PathError(f"path_file = {name!r} is read only with curve = 0 (path), "
                                       f"not curve = {params.curve}")
            self._path = cpaths.make_path(params)
        self._y = list(self._path.sample_full(self._t))

    def _step(self, t: float, h: float) -> str:
        y = self._path.sample_full(t + h)
        if not math.isfinite(sum(y)):
            return f"the reference is not finite at t = {t + h!r} s: {y!r}"
        self._y = list(y)
        return ""

    def _model_state(self):
        return {}     # stateless: time and parameters (saved by the base) determine the outputs

    def _set_model_state(self, st) -> None:
        pass
