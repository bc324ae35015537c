"""FMI 3.0 co-simulation glue (pythonfmu3) over the FMU kinds of fmu_src/cores/.

The same variables, units, ranges and behaviour as the FMI 2.0 FMUs (fmu_src/adapters.py):
both wrap fmu_src/cores/.  What FMI 3.0 changes here:

* types: Real -> Float64, Integer -> Int32; an independent variable ``time`` (s) comes
  first (value reference 0);
* pythonfmu3's wrapper does not pass fmi3EnterInitializationMode's start time on to
  Python: the status shim (fmu_src/status_shim3.c) sets it as ``time`` in initialization
  mode, the only time ``time`` can be set.  Without the shim (a build without a C
  compiler) the start time is that of the first doStep (the model is built again there,
  before anything is integrated; the outputs read before it are those of t = 0);
* every getter and setter of a type the FMUs have no variable of logs an error instead of
  raising (pythonfmu3's base class raises, which its wrapper makes fatal).
"""
from __future__ import annotations

import math
from typing import Dict
from xml.etree.ElementTree import Element

from pythonfmu3 import Fmi3Causality, Fmi3Slave, Fmi3Status, Fmi3Variability, Float64, Int32, String
from pythonfmu3.default_experiment import DefaultExperiment

from fmu_src import description, status
from fmu_src.cores import CORES
from fmu_src.status import RUNNING
from fmu_src.variables import INPUT, INTEGER, OUTPUT, PARAMETER, REAL, STRING

INDEPENDENT = "independent"
_CAUSALITY = {PARAMETER: Fmi3Causality.parameter, INPUT: Fmi3Causality.input,
              OUTPUT: Fmi3Causality.output, INDEPENDENT: Fmi3Causality.independent}
_VARIABILITY = {PARAMETER: Fmi3Variability.fixed, INPUT: Fmi3Variability.continuous,
                OUTPUT: Fmi3Variability.continuous, INDEPENDENT: Fmi3Variability.continuous}


class Fmi3Glue:
    """What an AdapterCore needs from Fmi3Slave: the first base of an adapter, before the core and
    Fmi3Slave (adapter() below), so that these methods come before both."""

    REAL_TYPE, INT_TYPE = "Float64", "Int32"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        start, stop, step = description.DEFAULT_EXPERIMENT
        self.default_experiment = DefaultExperiment(start_time=start, stop_time=stop, step_size=step)
        self._start_known = False

    def _declare_extra(self) -> None:
        self._register(REAL, INDEPENDENT, "time", "s", "simulation time", getter=lambda: self._t,
                       setter=self._set_start_time)

    def _set_start_time(self, value) -> None:
        """The start time, from the status shim's fmi3EnterInitializationMode (value reference 0)."""
        if self._phase != status.INITIALIZATION:
            self._error(f"time is the independent variable: it cannot be set (value {value!r} ignored)")
        elif not math.isfinite(value):
            self._error(f"enterInitializationMode: start time {value!r} s is not finite")
        else:
            self._t = float(value)
            self._start_known = True
            self._init_stale = True       # outputs read in Initialization Mode are at this time

    def _variable(self, kind, causality, name, doc, getter, setter):
        return {INTEGER: Int32, STRING: String}.get(kind, Float64)(
            name, causality=_CAUSALITY[causality], variability=_VARIABILITY[causality],
            description=doc, getter=getter, setter=setter)

    def _log_error(self, text: str) -> None:
        self.log(text, Fmi3Status.error)   # the FMI 3.0 logger takes text, not a format

    def _log_info(self, text: str) -> None:
        self.log(text, Fmi3Status.ok)

    # --- the start time -----------------------------------------------------------
    def do_step(self, current_time, step_size):
        if not self._start_known and self._phase == RUNNING:
            self._start_known = True
            if math.isfinite(current_time) and current_time != self._t:
                # no callback may raise (fmu_src/core.py): a model built at an absurd start
                # time (1e308 s) raised "math domain error", which the wrapper made fatal
                try:
                    self._t = float(current_time)
                    msg = self._make_model()   # at the start time: nothing integrated yet
                except Exception as exc:  # noqa: BLE001
                    msg = f"doStep at t = {current_time!r} s: the model cannot start there: {exc!r}"
                if msg:
                    self._error(msg)
                    self._phase = status.FAILED
                    return False
        return super().do_step(current_time, step_size)

    def _set_fmu_state(self, state):
        super()._set_fmu_state(state)
        self._start_known = True           # a saved state knows its time

    # --- value access -------------------------------------------------------------
    def get_float64(self, vrs):
        return self._get_reals(vrs)

    def set_float64(self, vrs, values):
        self._set_reals(vrs, values)

    def get_int32(self, vrs):
        return self._get_ints(vrs)

    def set_int32(self, vrs, values):
        self._set_ints(vrs, values)

    def get_int64(self, vrs):
        return self._none_of("getInt64", "Int64", vrs, 0)

    def set_int64(self, vrs, values):
        self._none_of("setInt64", "Int64", vrs, None)

    def get_uint64(self, vrs):
        return self._none_of("getUInt64", "UInt64", vrs, 0)

    def set_uint64(self, vrs, values):
        self._none_of("setUInt64", "UInt64", vrs, None)

    def get_boolean(self, vrs):
        return self._none_of("getBoolean", "Boolean", vrs, False)

    def set_boolean(self, vrs, values):
        self._none_of("setBoolean", "Boolean", vrs, None)

    def get_string(self, vrs):
        return self._get_strs(vrs)

    def set_string(self, vrs, values):
        self._set_strs(vrs, values)

    # --- modelDescription.xml: units, ranges, exact starts, no feedthrough ----------
    def to_xml(self, model_options: Dict[str, str] = dict()) -> Element:
        self.make_variables()
        root = super().to_xml(model_options)
        used = set()
        for typed in root.find("ModelVariables"):
            if typed.get("causality") != "independent":
                self._typed_xml(typed, typed.get("name"), typed.tag == "Float64", used)
            else:
                typed.set("unit", "s")
                used.add("s")
        pos = next(i for i, c in enumerate(list(root)) if c.tag == "CoSimulation") + 1
        root.insert(pos, description.unit_definitions(used))
        for out in root.find("ModelStructure").iter("Output"):
            out.set("dependencies", "")    # outputs change only in doStep
        if self.PYTHON:
            description.declare_python(root, self.PYTHON, fmi=3)
        return root


def adapter(model_id: str) -> type:
    """The FMI 3.0 slave class of one model."""
    behaviour = CORES[model_id]
    return type(f"{model_id}Adapter3", (Fmi3Glue, behaviour, Fmi3Slave), {"__doc__": behaviour.__doc__})


# model identifier -> adapter class: what fmu_src/build.py builds for FMI 3.0
ADAPTERS = {mid: adapter(mid) for mid in CORES}
