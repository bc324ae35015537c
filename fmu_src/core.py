"""What the FMUs are, for FMI 2.0 and FMI 3.0 alike: variables, behaviour, state.

Each model's variables are declared once, here, from its parameter dataclass and name
tuples (PARAMS, INPUTS, OUTPUTS); the FMI glue of fmu_src/adapters.py (pythonfmu, FMI
2.0) and fmu_src/adapters3.py (pythonfmu3, FMI 3.0) only turns each declaration into a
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

import math
import operator
import sys
from typing import Dict, List, Sequence, Tuple
from xml.etree.ElementTree import Element, SubElement

from controller import common as ccommon
from controller import paths as cpaths
from controller import registry
from controller.reference import BUILTIN, FROM_INPUTS
from plant import wmr as pwmr

# SI base-unit exponents for UnitDefinitions (FMI 2.0 section 2.2.2, FMI 3.0 2.4.3).
UNITS: Dict[str, Dict[str, int]] = {
    "m": {"m": 1}, "s": {"s": 1}, "kg": {"kg": 1}, "rad": {"rad": 1},
    "1/s": {"s": -1}, "1/s2": {"s": -2}, "1/m": {"m": -1}, "1/m2": {"m": -2},
    "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2}, "m/s3": {"m": 1, "s": -3},
    "rad/s": {"rad": 1, "s": -1}, "rad/s2": {"rad": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2}, "N.m/s": {"kg": 1, "m": 2, "s": -3}, "kg.m2": {"kg": 1, "m": 2},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1}, "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    # noise intensities of the estimator (controller/estimator.py): variance rates
    "m2/s3": {"m": 2, "s": -3}, "m2/s5": {"m": 2, "s": -5}, "m2/s7": {"m": 2, "s": -7},
}

INSTANTIATED, INITIALIZATION, RUNNING, FAILED, TERMINATED = range(5)
_PHASE_NAMES = ("instantiated", "initialization mode", "running", "failed", "terminated")

TOOL_NAME = "wmr-asmc-cosim"          # the VendorAnnotations tool of our modelDescriptions
LIBPYTHON_ENV = "WMR_FMU_LIBPYTHON"    # fmu_src/status_shim.c: the libpython to load instead
DEFAULT_EXPERIMENT = (0.0, 40.0, 1e-3)  # start, stop, step (s)

# kinds of variables, as _declare and _variable receive them
REAL, INTEGER, STRING = "real", "integer", "string"
PARAMETER, INPUT, OUTPUT = "parameter", "input", "output"


_PARAM_ROWS: Dict[type, Tuple[tuple, ...]] = {}


def _param_rows(params_cls) -> Tuple[tuple, ...]:
    """(name, default, metadata, kind, unit, description) of every field of a parameter
    dataclass, made once per class: every instantiate and reset declares them again."""
    rows = _PARAM_ROWS.get(params_cls)
    if rows is None:
        made = []
        for name, default, meta in params_cls.describe():
            doc = meta["doc"]
            if meta.get("choices") and len(meta["choices"]) <= 8:
                doc += " [" + ", ".join(f"{k}: {v}" for k, v in meta["choices"].items()) + "]"
            made.append((name, default, meta, INTEGER if meta.get("integer") else REAL,
                         meta.get("unit", "1"), doc))
        rows = _PARAM_ROWS[params_cls] = tuple(made)
    return rows


class AdapterCore:
    """Common FMU behaviour: parameters, inputs and outputs as flat float lists, safe callbacks.

    An adapter is ``class X(Glue, Core, Slave)``: the FMI glue (``_variable``, ``_log_error``,
    REAL_TYPE, INT_TYPE, the wrapper's value accessors) first, then this behaviour, then the
    wrapper's slave class, whose defaults the behaviour replaces.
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
        # (kind, causality, name, doc, getter, setter) of every variable, in value-reference
        # order: the glue makes the wrapper's variable objects from them for the
        # modelDescription only (make_variables), as every value access goes through the
        # tables below; a reset at run time takes under half the time without them
        # (docs/performance.md, session 7)
        self._decls: List[tuple] = []
        self.description = self.DESCRIPTION
        self._phase = INSTANTIATED
        self._t = 0.0
        self._units: Dict[str, str] = {}
        self._meta: Dict[str, dict] = {}
        self._par: Dict[str, object] = {}
        self._u: List[float] = [0.0] * len(self.INPUTS)
        self._y: List[float] = [0.0] * len(self.OUTPUTS)
        self._rsetters, self._rgetters, self._isetters, self._igetters = {}, {}, {}, {}
        self._sgetters, self._ssetters = {}, {}
        self._in_index: Dict[int, int] = {}
        self._out_index: Dict[int, int] = {}
        self._plans: Dict[tuple, object] = {}
        self._last_plan = {False: (None, None), True: (None, None)}   # (vrs, plan) of the last call
        self._declare_extra()
        # the bundled package's __init__ of a --compiled build says whether its compiled models loaded
        models = getattr(sys.modules.get(__name__.partition(".")[0]), "MODELS", None)
        if models:
            self._log_info(f"models: {models}")
        for name, default, meta, kind, unit, doc in _param_rows(self.PARAMS):
            self._par[name] = default
            self._meta[name] = meta
            self._register(kind, PARAMETER, name, unit, doc, getter=lambda n=name: self._par[n],
                           setter=lambda v, n=name: self._set_param(n, v))
        for name, default, doc in self.STRING_PARAMS:
            self._par[name] = default
            self._register(STRING, PARAMETER, name, "", doc, getter=lambda n=name: self._par[n],
                           setter=lambda v, n=name: self._set_param(n, v))
        for i, (name, unit, doc) in enumerate(self.INPUTS):
            vr = self._register(REAL, INPUT, name, unit, doc,
                                getter=lambda i=i: self._u[i], setter=lambda v, i=i: self._set_input(i, v))
            self._in_index[vr] = i
        for i, (name, unit, doc) in enumerate(self.OUTPUTS):
            vr = self._register(REAL, OUTPUT, name, unit, doc, getter=lambda i=i: self._y[i])
            self._out_index[vr] = i

    # --- registration -------------------------------------------------------------
    def _declare_extra(self) -> None:
        """Variables an FMI version needs before the model's own (FMI 3.0: time)."""

    def _declare(self, kind: str, causality: str, name: str, doc: str, getter, setter) -> int:
        """Declare one variable; return its value reference (the wrapper numbers its variables
        0, 1, ... in the order they are registered: make_variables registers them so)."""
        self._decls.append((kind, causality, name, doc, getter, setter))
        return len(self._decls) - 1

    def make_variables(self) -> None:
        """Register every declared variable with the wrapper, once, before it writes the
        modelDescription (to_xml)."""
        if len(self.vars) == len(self._decls):
            return
        for vr, decl in enumerate(self._decls):
            var = self._variable(*decl)
            self.register_variable(var)
            if var.value_reference != vr:
                raise RuntimeError(f"{decl[2]}: the wrapper numbered it {var.value_reference}, not {vr}")

    def _variable(self, kind: str, causality: str, name: str, doc: str, getter, setter):
        """The wrapper's variable object of one declaration (FMI glue)."""
        raise NotImplementedError

    def _log_error(self, text: str) -> None:
        """Log text with status error through the wrapper (FMI glue)."""
        raise NotImplementedError

    def _log_info(self, text: str) -> None:
        """Log text with status ok through the wrapper (FMI glue)."""
        raise NotImplementedError

    def _register(self, kind, causality, name, unit, doc, getter, setter=None) -> int:
        vr = self._declare(kind, causality, name, doc, getter, setter)
        self._units[name] = unit
        if kind == INTEGER:
            self._igetters[vr], self._isetters[vr] = getter, setter
        elif kind == STRING:
            self._sgetters[vr], self._ssetters[vr] = getter, setter
        else:
            self._rgetters[vr] = getter
            if setter is not None:
                self._rsetters[vr] = setter
        return vr

    # --- logging and guards -------------------------------------------------------
    def _error(self, msg: str) -> None:
        self._log_error(f"{self.instance_name}: {msg}")

    def _set_param(self, name: str, value) -> None:
        if self._phase not in (INSTANTIATED, INITIALIZATION):
            self._error(f"parameter {name} is fixed: it cannot be set in {_PHASE_NAMES[self._phase]} "
                        f"(value {value!r} ignored)")
            return
        self._par[name] = value

    def _set_input(self, i: int, value: float) -> None:
        self._u[i] = value

    # --- value access: never raise into the wrapper --------------------------------
    def _get(self, table, vrs, kind, fill):
        out = []
        for vr in vrs:
            g = table.get(vr)
            if g is None:
                self._error(f"get{kind}: no {kind} variable has value reference {vr}")
                out.append(fill)
            else:
                out.append(g())
        return out

    def _set(self, table, vrs, values, kind) -> None:
        for vr, v in zip(vrs, values):
            s = table.get(vr)
            if s is None:
                self._error(f"set{kind}: no settable {kind} variable has value reference {vr}")
            else:
                s(v)

    def _plan(self, vrs, inputs: bool):
        """A fast accessor for a list of value references seen before, or None.

        A master reads and writes the same vr lists every step; for outputs (inputs)
        only, a slice or itemgetter over the value list replaces a lambda per variable.
        """
        last = self._last_plan[inputs]
        if vrs == last[0]:        # the same list as the last call: one C-level comparison
            return last[1]
        key = (inputs, tuple(vrs))
        plan = self._plans.get(key)
        if plan is None and key not in self._plans:
            table = self._in_index if inputs else self._out_index
            idx = [table.get(vr) for vr in vrs]
            if idx and None not in idx:
                if idx == list(range(idx[0], idx[0] + len(idx))):
                    plan = slice(idx[0], idx[0] + len(idx))
                else:
                    plan = idx
            self._plans[key] = plan
        self._last_plan[inputs] = (list(vrs), plan)
        return plan

    def _get_reals(self, vrs):
        try:
            plan = self._plan(vrs, False)
            if plan is not None:
                if type(plan) is slice:
                    return self._y[plan]
                y = self._y
                return [y[i] for i in plan]
            return self._get(self._rgetters, vrs, self.REAL_TYPE, math.nan)
        except Exception as exc:  # noqa: BLE001 - see module docstring
            self._error(f"get{self.REAL_TYPE} failed: {exc!r}")
            return [math.nan] * len(vrs)

    def _set_reals(self, vrs, values):
        try:
            if self._phase == TERMINATED and len(vrs):
                self._error(f"set{self.REAL_TYPE} called in terminated: ignored (value references {list(vrs)})")
                return
            plan = self._plan(vrs, True)
            if plan is not None:
                if type(plan) is slice:
                    self._u[plan] = values
                else:
                    u = self._u
                    for i, v in zip(plan, values):
                        u[i] = v
                return
            self._set(self._rsetters, vrs, values, self.REAL_TYPE)
        except Exception as exc:  # noqa: BLE001
            self._error(f"set{self.REAL_TYPE} failed: {exc!r}")

    def _get_ints(self, vrs):
        try:
            return [int(v) for v in self._get(self._igetters, vrs, self.INT_TYPE, 0)]
        except Exception as exc:  # noqa: BLE001
            self._error(f"get{self.INT_TYPE} failed: {exc!r}")
            return [0] * len(vrs)

    def _set_ints(self, vrs, values):
        try:
            if self._phase == TERMINATED and len(vrs):
                self._error(f"set{self.INT_TYPE} called in terminated: ignored (value references {list(vrs)})")
                return
            self._set(self._isetters, vrs, values, self.INT_TYPE)
        except Exception as exc:  # noqa: BLE001
            self._error(f"set{self.INT_TYPE} failed: {exc!r}")

    def _get_strs(self, vrs, kind: str = "String"):
        if not self._sgetters:
            return self._none_of(f"get{kind}", kind, vrs, "")
        try:
            return [str(v) for v in self._get(self._sgetters, vrs, kind, "")]
        except Exception as exc:  # noqa: BLE001
            self._error(f"get{kind} failed: {exc!r}")
            return [""] * len(vrs)

    def _set_strs(self, vrs, values, kind: str = "String"):
        if not self._ssetters:
            return self._none_of(f"set{kind}", kind, vrs, None)
        try:
            self._set(self._ssetters, vrs, [str(v) for v in values], kind)
        except Exception as exc:  # noqa: BLE001
            self._error(f"set{kind} failed: {exc!r}")

    def _none_of(self, call: str, kind: str, vrs, fill):
        """A getter (fill not None) or setter of a type this FMU has no variable of."""
        self._error(f"{call}: this FMU has no {kind} variables (value references {list(vrs)})")
        return None if fill is None else [fill] * len(vrs)

    # --- lifecycle ----------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        try:
            if self._phase != INSTANTIATED:
                self._error(f"setupExperiment called in {_PHASE_NAMES[self._phase]}: ignored "
                            "(FMI 2.0 allows it only before enterInitializationMode)")
                return
            if not math.isfinite(start_time):
                self._error(f"setupExperiment: start time {start_time!r} s is not finite")
                return
            self._t = float(start_time)
        except Exception as exc:  # noqa: BLE001
            self._error(f"setupExperiment failed: {exc!r}")

    def enter_initialization_mode(self):
        if self._phase != INSTANTIATED:
            self._error(f"enterInitializationMode called in {_PHASE_NAMES[self._phase]}")
            return
        self._phase = INITIALIZATION

    def exit_initialization_mode(self):
        try:
            if self._phase != INITIALIZATION:
                self._error(f"exitInitializationMode called in {_PHASE_NAMES[self._phase]}")
                self._phase = FAILED
                return
            msg = self._make_model()
            if msg:
                self._error(msg)
                self._phase = FAILED
                return
            self._phase = RUNNING
        except Exception as exc:  # noqa: BLE001
            self._error(f"exitInitializationMode failed: {exc!r}")
            self._phase = FAILED

    def _make_model(self) -> str:
        """Validate the parameters and build the model; return an error message or ''."""
        try:
            params = self.PARAMS.from_dict({k: v for k, v in self._par.items() if k not in self._strings()})
        except ValueError as exc:
            return f"invalid parameter: {exc}"
        self._build(params)
        return ""

    def do_step(self, current_time, step_size):
        try:
            if self._phase != RUNNING:
                self._error(f"doStep at t = {current_time!r} s refused: the FMU is in "
                            f"{_PHASE_NAMES[self._phase]}, not initialized and running")
                return False
            if not (step_size > 0.0) or not math.isfinite(step_size):
                self._error(f"doStep at t = {current_time!r} s: step size {step_size!r} must be > 0")
                return False
            if not math.isfinite(current_time) or abs(current_time - self._t) > 1e-9 * max(1.0, abs(self._t)):
                self._error(f"doStep at t = {current_time!r} s: the expected communication point "
                            f"is {self._t!r} s")
                return False
            if not math.isfinite(sum(self._u)):  # one check in the common case
                for (name, _, _), v in zip(self.INPUTS, self._u):
                    if not math.isfinite(v):
                        self._error(f"input {name} = {v!r} at t = {current_time!r} s is not finite")
                        return False
            msg = self._step(current_time, step_size)
            if msg:
                self._error(f"at t = {current_time!r} s: {msg}")
                self._phase = FAILED
                return False
            self._t = current_time + step_size
            return True
        except Exception as exc:  # noqa: BLE001
            self._error(f"doStep at t = {current_time!r} s failed: {exc!r}")
            self._phase = FAILED
            return False

    def terminate(self):
        if self._phase == TERMINATED:
            self._error("terminate called in terminated: ignored (FMI allows it once)")
        self._phase = TERMINATED

    # --- FMU state: every variable plus the model's internal state ------------------
    def _get_fmu_state(self):
        try:
            return {"phase": self._phase, "t": self._t, "par": dict(self._par), "u": list(self._u),
                    "y": list(self._y), "model": self._model_state() if self._phase == RUNNING else None}
        except Exception as exc:  # noqa: BLE001
            self._error(f"getFMUstate failed: {exc!r}")
            return {}

    def _set_fmu_state(self, state):
        try:
            keys = {"phase", "t", "par", "u", "y", "model"}
            if not isinstance(state, dict) or set(state) != keys:
                self._error("setFMUstate: the state does not come from this FMU")
                return
            self._par = dict(state["par"])
            self._u = [float(v) for v in state["u"]]
            self._t = float(state["t"])
            self._phase = int(state["phase"])
            if self._phase == RUNNING:
                msg = self._make_model()
                if msg:
                    self._error(f"setFMUstate: {msg}")
                    self._phase = FAILED
                    return
                self._set_model_state(state["model"])
            # last: building the model above resets the outputs
            self._y = [float(v) for v in state["y"]]
        except Exception as exc:  # noqa: BLE001
            self._error(f"setFMUstate failed: {exc!r}")
            self._phase = FAILED

    @staticmethod
    def _fmu_state_from_bytes(state: bytes):
        import json
        try:
            return json.loads(state.decode("utf-8"))
        except Exception:  # noqa: BLE001 - rejected by _set_fmu_state with a message
            return {}

    # --- hooks for the concrete models --------------------------------------------
    def _build(self, params) -> None:
        raise NotImplementedError

    def _step(self, t: float, h: float) -> str:
        raise NotImplementedError

    def _model_state(self):
        raise NotImplementedError

    def _set_model_state(self, st) -> None:
        raise NotImplementedError

    def _strings(self):
        return {n for n, _, _ in self.STRING_PARAMS}

    def _start_value(self, name: str, written: str) -> float:
        """The exact start value of a variable (the XML text the wrapper wrote is rounded)."""
        if name in self._par:
            return float(self._par[name])
        return float(written)

    def _typed_xml(self, typed: Element, name: str, is_real: bool, used: set) -> None:
        """Unit, exact start, min and max on a variable's typed XML element (both FMI versions)."""
        unit = self._units.get(name, "1")
        meta = self._meta.get(name, {})
        if is_real and unit in UNITS:
            typed.set("unit", unit)
            used.add(unit)
        if is_real and typed.get("start") is not None:
            # both wrappers write %.16g, which does not round-trip every double (pi/2)
            typed.set("start", repr(float(self._start_value(name, typed.get("start")))))
        if meta:
            lo, hi = closed_bounds(meta)
            if lo is not None:
                typed.set("min", _fmt(lo, not is_real))
            if hi is not None:
                typed.set("max", _fmt(hi, not is_real))


def unit_definitions(used) -> Element:
    """The UnitDefinitions element of the units in ``used`` (same schema in FMI 2.0 and 3.0)."""
    ud = Element("UnitDefinitions")
    for u in sorted(used):
        SubElement(SubElement(ud, "Unit", name=u), "BaseUnit", {k: str(v) for k, v in UNITS[u].items()})
    return ud


def declare_python(root: Element, py: Dict[str, str], fmi: int = 2) -> None:
    """Say which Python the FMU needs: in the description, and as a vendor annotation:
    FMI 2.0 ``VendorAnnotations/Tool`` before ModelVariables, FMI 3.0
    ``Annotations/Annotation`` last, as their schemas order them."""
    root.set("description", f"{root.get('description', '')}. Needs Python {py['version']} (built with "
                            f"{py['full_version']}): a Python host's own interpreter, or in any other "
                            f"host {py['soname']}, which the FMU loads itself (override: "
                            f"{LIBPYTHON_ENV})")
    python = {"version": py["version"], "builtWith": py["full_version"], "library": py["soname"],
              "libraryVariable": LIBPYTHON_ENV}
    if fmi == 2:
        va = Element("VendorAnnotations")
        SubElement(SubElement(va, "Tool", name=TOOL_NAME), "Python", python)
        pos = next(i for i, c in enumerate(list(root)) if c.tag == "ModelVariables")
        root.insert(pos, va)
    else:
        SubElement(SubElement(SubElement(root, "Annotations"), "Annotation", type=TOOL_NAME), "Python", python)


def closed_bounds(meta) -> Tuple:
    if meta.get("choices"):
        keys = sorted(meta["choices"])
        return keys[0], keys[-1]
    lo = meta.get("lo") if not meta.get("lo_open") else None
    hi = meta.get("hi") if not meta.get("hi_open") else None
    return lo, hi


def _fmt(v, integer: bool) -> str:
    return str(int(v)) if integer else repr(float(v))


def _named(names: Sequence[str], units: Sequence[str], docs: Sequence[str]) -> Tuple:
    return tuple(zip(names, units, docs))


class WmrPlantCore(AdapterCore):
    """The slip-disturbed WMR plant of plant/wmr.py."""

    PARAMS = pwmr.PlantParams
    INPUTS = (("tau_R", "N.m", "torque applied to the right wheel"),
              ("tau_L", "N.m", "torque applied to the left wheel"))
    OUTPUTS = _named(pwmr.OUTPUT_NAMES, pwmr.OUTPUT_UNITS, pwmr.OUTPUT_DOCS)
    DESCRIPTION = ("Differential-drive WMR with wheel slip and input torque disturbance, "
                   "eqs (1)-(3), (27), (28); RK4 with n_substeps per communication step")

    def _build(self, params) -> None:
        self._plant = pwmr.Plant(params)
        self._plant.reset(self._t)
        self._y = list(self._plant.outputs())

    def _step(self, t: float, h: float) -> str:
        pl = self._plant
        pl.step(t, h, self._u[0], self._u[1])
        y = pl.outputs()
        if not math.isfinite(sum(y)):
            for name, v in zip(pwmr.OUTPUT_NAMES, y):
                if not math.isfinite(v):
                    return f"the plant state diverged: output {name} = {v!r}"
        if abs(y[0]) > 1e6 or abs(y[1]) > 1e6:
            return f"the plant state diverged: pose ({y[0]!r}, {y[1]!r}) m is beyond 1e6 m"
        self._y = list(y)
        return ""

    def _model_state(self):
        return self._plant.get_state()

    def _set_model_state(self, st) -> None:
        self._plant.set_state(st)
        self._y = list(self._plant.outputs())


_MEAS_INPUT_DOCS = {
    "x": "measured x of M", "y": "measured y of M", "theta": "measured heading",
    "x_dot": "measured world-frame velocity of M, x", "y_dot": "measured world-frame velocity of M, y",
    "theta_dot": "measured yaw rate", "x_ddot": "measured world-frame acceleration of M, x",
    "y_ddot": "measured world-frame acceleration of M, y", "theta_ddot": "measured yaw acceleration",
    "phi_dot_R": "measured right wheel speed", "phi_dot_L": "measured left wheel speed",
}
_MEAS_UNITS = {n: u for n, u in zip(pwmr.OUTPUT_NAMES, pwmr.OUTPUT_UNITS)}
CONTROLLER_INPUTS = tuple((n, _MEAS_UNITS[n], _MEAS_INPUT_DOCS[n]) for n in ccommon.MEAS_NAMES) + tuple(
    (n, u, f"reference {n.replace('_ref', '')}, used when trajectory = 0"
     + (" and ref_heading = 1" if n.startswith("theta") else ""))
    for n, u in zip(ccommon.REF_NAMES, ccommon.REF_UNITS))
_TORQUE_OUTPUTS = (("tau_R", "N.m", "torque command to the right wheel, held over the step"),
                   ("tau_L", "N.m", "torque command to the left wheel, held over the step"),
                   ("x_Z", "m", "x of the target point Z in use, eq (6)"),
                   ("y_Z", "m", "y of the target point Z in use, eq (6)"))


class ControllerCore(AdapterCore):
    """Shared behaviour of the controllers: measurement in, reference, torques out."""

    LAW = None
    INPUTS = CONTROLLER_INPUTS
    _N_MEAS = len(ccommon.MEAS_NAMES)

    def _build(self, params) -> None:
        self._law = self.LAW(params)
        traj = params.trajectory
        self._ref_fn = None if traj == FROM_INPUTS else BUILTIN[traj]
        self._diag_names = tuple(n for n, _, _ in self.OUTPUTS[len(_TORQUE_OUTPUTS):])
        # the diagnostics in output order, by one C-level call per step
        names = self._diag_names
        self._diag_values = (operator.itemgetter(*names) if len(names) > 1 else
                             (lambda dg, n=names: tuple(dg[k] for k in n)))
        self._y = [0.0] * len(self.OUTPUTS)

    def _step(self, t: float, h: float) -> str:
        u = self._u
        n = self._N_MEAS
        m = ccommon.Measurement(*u[:n])
        ref = ccommon.reference_inputs(self._law.p, u[n:]) if self._ref_fn is None else self._ref_fn(t)
        tau = self._law.step(t, h, m, ref)
        if not (math.isfinite(tau[0]) and math.isfinite(tau[1])):
            return f"the control law gave non-finite torques {tau!r}"
        y = [tau[0], tau[1], ref[0], ref[1]]
        y += self._diag_values(self._law.diag)
        self._y = y
        return ""

    def _model_state(self):
        return self._law.get_state()

    def _set_model_state(self, st) -> None:
        self._law.set_state(st)


def controller_core(spec: registry.Controller) -> type:
    """The FMU behaviour of one registered controller."""
    return type(f"{spec.model_id}Core", (ControllerCore,), {
        "__doc__": f"{spec.title}: {spec.law.__module__}.{spec.law.__name__} as an FMU.",
        "PARAMS": spec.params, "LAW": spec.law, "DESCRIPTION": spec.description,
        "OUTPUTS": _TORQUE_OUTPUTS + tuple(spec.diagnostics)})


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


# model identifier -> behaviour: what fmu_src/build.py builds, for either FMI version
CORES = {"WmrPlant": WmrPlantCore,
         **{c.model_id: controller_core(c) for c in registry.CONTROLLERS.values()},
         "ReferenceGenerator": ReferenceGeneratorCore}
