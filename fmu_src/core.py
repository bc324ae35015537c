"""What an FMU is, for FMI 2.0 and FMI 3.0 alike: AdapterCore, the behaviour every FMU kind
shares, made of the variable table (fmu_src/variables.py), the status and log
(fmu_src/status.py) and the modelDescription details (fmu_src/description.py).  Each FMU
kind's core (fmu_src/cores/) subclasses it; the FMI glue of fmu_src/adapters.py (pythonfmu,
FMI 2.0) and fmu_src/adapters3.py (pythonfmu3, FMI 3.0) only turns each declaration into a
variable of its FMI version, through ``_variable``, when the modelDescription is written.
Two rules learnt from both wrappers:

* a Python exception in any callback makes the wrapper release the Python instance and
  report fatal; the host's next call then crashes.  So no callback here raises: errors
  are logged through the FMI logger with status error, and the FMU's binary, the status
  shim (fmu_src/status_shim.c, status_shim3.c), turns a call that logged an error into an
  error status (the wrappers alone return OK for every call but doStep);
* the wrapper finds the slave class by the literal text ``class X(Fmi2Slave):`` (or
  ``Fmi3Slave``) in the entry script, which fmu_src/build.py generates.
Standard library only: these FMUs run in any host that provides a Python 3.
"""
from __future__ import annotations

import sys
from typing import Dict, Sequence, Tuple

from fmu_src.description import Description
from fmu_src.status import INSTANTIATED, Status
from fmu_src.variables import VariableTable


class AdapterCore(Status, VariableTable, Description):
    """Common FMU behaviour: parameters, inputs and outputs as flat float lists, safe callbacks.

    An adapter is ``class X(Glue, Core, Slave)``: the FMI glue (``_variable``, ``_log_error``,
    REAL_TYPE, INT_TYPE, the wrapper's value accessors) first, then this behaviour, then the
    wrapper's slave class, whose defaults the behaviour replaces.  A kind's core sets the
    class attributes below and the hooks at the end.
    """

    PARAMS = None                 # the model's frozen parameter dataclass
    INPUTS: Tuple = ()            # (name, unit, doc)
    OUTPUTS: Tuple = ()           # (name, unit, doc)
    STRING_PARAMS: Tuple = ()     # (name, default, doc): String parameters beside PARAMS
    DESCRIPTION = ""
    # the Python that built the FMU ({"version": "3.11", "full_version", "soname"}): set in the
    # entry script by fmu_src/build.py, declared in the modelDescription (declare_python)
    PYTHON: Dict[str, str] = {}
    REAL_TYPE, INT_TYPE = "Real", "Integer"   # how the FMI version calls them, for messages

    author = "wmr-asmc-cosim"
    license = "MIT"
    version = "0.1.0"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.description = self.DESCRIPTION
        self._phase = INSTANTIATED
        self._t = 0.0
        self._init_stale = True           # fmu_src/status.py: outputs in Initialization Mode
        self._start_clock()
        self._init_variables()
        self._declare_extra()
        # the bundled package's __init__ of a --compiled build says whether its compiled models loaded
        models = getattr(sys.modules.get(__name__.partition(".")[0]), "MODELS", None)
        if models:
            self._log_info(f"models: {models}")
        self._declare_model_variables()

    def _make_model(self) -> str:
        """Validate the parameters and build the model; return an error message or ''."""
        try:
            params = self.PARAMS.from_dict({k: v for k, v in self._par.items() if k not in self._strings()})
        except ValueError as exc:
            return f"invalid parameter: {exc}"
        self._build(params)
        return ""

    def _strings(self):
        return {n for n, _, _ in self.STRING_PARAMS}

    # --- hooks for the concrete models (fmu_src/cores/) ----------------------------
    def _build(self, params) -> None:
        """Make the model from validated parameters at time self._t and set self._y."""
        raise NotImplementedError

    def _step(self, t: float, h: float) -> str:
        """Advance the model from t to t + h and set self._y; return an error message or ''."""
        raise NotImplementedError

    def _model_state(self):
        raise NotImplementedError

    def _set_model_state(self, st) -> None:
        raise NotImplementedError


def named(names: Sequence[str], units: Sequence[str], docs: Sequence[str]) -> Tuple:
    """(name, unit, doc) rows of INPUTS or OUTPUTS from a model's parallel name tuples."""
    return tuple(zip(names, units, docs))
