"""FMI 2.0 co-simulation glue (pythonfmu) over the FMU kinds of fmu_src/cores/.

The variables, their units, ranges and meanings come from the cores (fmu_src/variables.py
reads the models' parameter dataclasses and name tuples); this module only makes them
pythonfmu variables and writes the FMI 2.0 modelDescription details pythonfmu leaves out (units,
ranges, exact start values, InitialUnknowns).  pythonfmu's wrapper hands log text on as
a printf format, so '%' is doubled here.
"""
from __future__ import annotations

from typing import Dict
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

from fmu_src import description
from fmu_src.cores import CORES
from fmu_src.variables import INPUT, INTEGER, OUTPUT, PARAMETER, STRING

_CAUSALITY = {PARAMETER: Fmi2Causality.parameter, INPUT: Fmi2Causality.input,
              OUTPUT: Fmi2Causality.output}
_VARIABILITY = {PARAMETER: Fmi2Variability.fixed, INPUT: Fmi2Variability.continuous,
                OUTPUT: Fmi2Variability.continuous}


class Fmi2Glue:
    """What an AdapterCore needs from Fmi2Slave: the first base of an adapter, before the core and
    Fmi2Slave (adapter() below), so that these methods come before both."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        start, stop, step = description.DEFAULT_EXPERIMENT
        self.default_experiment = DefaultExperiment(start_time=start, stop_time=stop, step_size=step)

    def _variable(self, kind, causality, name, doc, getter, setter):
        return {INTEGER: Integer, STRING: String}.get(kind, Real)(
            name, causality=_CAUSALITY[causality], variability=_VARIABILITY[causality],
            description=doc, getter=getter, setter=setter)

    def _log_error(self, text: str) -> None:
        # pythonfmu's wrapper hands the text on as a printf format: a '%' from the host's
        # instance name or a value would make the logger read arguments that do not exist
        self.log(text.replace("%", "%%"), Fmi2Status.error)

    def _log_info(self, text: str) -> None:
        self.log(text.replace("%", "%%"), Fmi2Status.ok)

    def get_real(self, vrs):
        return self._get_reals(vrs)

    def set_real(self, vrs, values):
        self._set_reals(vrs, values)

    def get_integer(self, vrs):
        return self._get_ints(vrs)

    def set_integer(self, vrs, values):
        self._set_ints(vrs, values)

    def get_boolean(self, vrs):
        return self._none_of("getBoolean", "Boolean", vrs, False)

    def set_boolean(self, vrs, values):
        self._none_of("setBoolean", "Boolean", vrs, None)

    def get_string(self, vrs):
        return self._get_strs(vrs)

    def set_string(self, vrs, values):
        self._set_strs(vrs, values)

    # --- modelDescription.xml: units, ranges and InitialUnknowns --------------------
    def to_xml(self, model_options: Dict[str, str] = dict()) -> Element:
        self.make_variables()
        root = super().to_xml(model_options)
        used = set()
        for sv in root.iter("ScalarVariable"):
            real = sv.find("Real")
            typed = real if real is not None else sv.find("Integer")
            if typed is not None:
                self._typed_xml(typed, sv.get("name"), real is not None, used)
        if used:
            pos = next(i for i, c in enumerate(list(root)) if c.tag == "CoSimulation") + 1
            root.insert(pos, description.unit_definitions(used))
        if self.PYTHON:
            description.declare_python(root, self.PYTHON)
        structure = root.find("ModelStructure")
        outputs = structure.find("Outputs")
        if outputs is not None:
            # outputs change only in doStep: no direct feedthrough from inputs
            for unk in outputs:
                unk.set("dependencies", "")
            init = SubElement(structure, "InitialUnknowns")
            for unk in outputs:
                SubElement(init, "Unknown", index=unk.get("index"))
        return root


def adapter(model_id: str) -> type:
    """The FMI 2.0 slave class of one model."""
    behaviour = CORES[model_id]
    return type(f"{model_id}Adapter", (Fmi2Glue, behaviour, Fmi2Slave), {"__doc__": behaviour.__doc__})


# model identifier -> adapter class: what fmu_src/build.py builds
ADAPTERS = {mid: adapter(mid) for mid in CORES}
