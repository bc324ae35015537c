"""Thin pythonfmu adapters over the plain-Python models.

Variables come from the models' parameter dataclasses and name tuples, so the FMU
interface is declared nowhere else.  Two rules learnt from pythonfmu 0.7's wrapper:

* a Python exception in any callback makes the wrapper free the Python instance and
  report fmi2Fatal; the host's next call then crashes.  So no callback here raises:
  errors are logged through the FMI logger with status error, and the FMU's binary,
  the status shim of fmu_src/status_shim.c, turns a call that logged an error into
  fmi2Error (the wrapper alone can return only OK, Discard or Fatal);
* the wrapper finds the slave class by the literal text ``class X(Fmi2Slave):`` in the
  entry script, which fmu_src/build.py generates.
Standard library only: these FMUs run in any host that provides a Python 3.
"""
from __future__ import annotations

import math
from typing import Dict, List, Sequence, Tuple
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

from controller import common as ccommon
from controller import registry
from controller.reference import BUILTIN, FROM_INPUTS
from plant import wmr as pwmr

# SI base-unit exponents for UnitDefinitions (FMI 2.0 section 2.2.2).
UNITS: Dict[str, Dict[str, int]] = {
    "m": {"m": 1}, "s": {"s": 1}, "kg": {"kg": 1}, "rad": {"rad": 1},
    "1/s": {"s": -1}, "1/s2": {"s": -2}, "1/m": {"m": -1}, "1/m2": {"m": -2},
    "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2}, "m/s3": {"m": 1, "s": -3},
    "rad/s": {"rad": 1, "s": -1}, "rad/s2": {"rad": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2}, "N.m/s": {"kg": 1, "m": 2, "s": -3}, "kg.m2": {"kg": 1, "m": 2},
}

INSTANTIATED, INITIALIZATION, RUNNING, FAILED, TERMINATED = range(5)
_PHASE_NAMES = ("instantiated", "initialization mode", "running", "failed", "terminated")


class ModelAdapter(Fmi2Slave):
    """Common FMU glue: parameters, inputs and outputs as flat float lists, safe callbacks."""

    PARAMS = None                 # the model's frozen parameter dataclass
    INPUTS: Tuple = ()            # (name, unit, doc)
    OUTPUTS: Tuple = ()           # (name, unit, doc)
    DESCRIPTION = ""
    # the Python that built the FMU ({"version": "3.11", "full_version", "soname"}): set in the
    # entry script by fmu_src/build.py, declared in the modelDescription (to_xml)
    PYTHON: Dict[str, str] = {}

    author = "wmr-asmc-cosim"
    license = "MIT"
    version = "0.1.0"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.description = self.DESCRIPTION
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=40.0, step_size=1e-3)
        self._phase = INSTANTIATED
        self._t = 0.0
        self._units: Dict[str, str] = {}
        self._meta: Dict[str, dict] = {}
        self._par: Dict[str, object] = {}
        self._u: List[float] = [0.0] * len(self.INPUTS)
        self._y: List[float] = [0.0] * len(self.OUTPUTS)
        self._rsetters, self._rgetters, self._isetters, self._igetters = {}, {}, {}, {}
        self._in_index: Dict[int, int] = {}
        self._out_index: Dict[int, int] = {}
        self._plans: Dict[tuple, object] = {}
        for name, default, meta in self.PARAMS.describe():
            self._add_param(name, default, meta)
        for i, (name, unit, doc) in enumerate(self.INPUTS):
            var = Real(name, causality=Fmi2Causality.input, description=doc,
                       variability=Fmi2Variability.continuous,
                       getter=lambda i=i: self._u[i], setter=lambda v, i=i: self._set_input(i, v))
            self._register(var, unit)
            self._in_index[var.value_reference] = i
        for i, (name, unit, doc) in enumerate(self.OUTPUTS):
            var = Real(name, causality=Fmi2Causality.output, description=doc,
                       variability=Fmi2Variability.continuous, getter=lambda i=i: self._y[i])
            self._register(var, unit)
            self._out_index[var.value_reference] = i

    # --- registration -------------------------------------------------------------
    def _add_param(self, name: str, default, meta: dict) -> None:
        self._par[name] = default
        self._meta[name] = meta
        kind = Integer if meta.get("integer") else Real
        doc = meta["doc"]
        if meta.get("choices") and len(meta["choices"]) <= 8:
            doc += " [" + ", ".join(f"{k}: {v}" for k, v in meta["choices"].items()) + "]"
        var = kind(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                   description=doc, getter=lambda n=name: self._par[n],
                   setter=lambda v, n=name: self._set_param(n, v))
        self._register(var, meta.get("unit", "1"))

    def _register(self, var, unit: str) -> None:
        self.register_variable(var)
        vr = var.value_reference
        self._units[var.name] = unit
        if isinstance(var, Integer):
            self._igetters[vr], self._isetters[vr] = var.getter, var.setter
        else:
            self._rgetters[vr] = var.getter
            if var.setter is not None:
                self._rsetters[vr] = var.setter

    # --- logging and guards -------------------------------------------------------
    def _error(self, msg: str) -> None:
        # pythonfmu's wrapper hands the text on as a printf format: a '%' from the host's
        # instance name or a value would make the logger read arguments that do not exist
        self.log(f"{self.instance_name}: {msg}".replace("%", "%%"), Fmi2Status.error)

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
        return plan

    def get_real(self, vrs):
        try:
            plan = self._plan(vrs, False)
            if plan is not None:
                if type(plan) is slice:
                    return self._y[plan]
                y = self._y
                return [y[i] for i in plan]
            return self._get(self._rgetters, vrs, "Real", math.nan)
        except Exception as exc:  # noqa: BLE001 - see module docstring
            self._error(f"getReal failed: {exc!r}")
            return [math.nan] * len(vrs)

    def set_real(self, vrs, values):
        try:
            plan = self._plan(vrs, True)
            if plan is not None:
                if type(plan) is slice:
                    self._u[plan] = values
                else:
                    u = self._u
                    for i, v in zip(plan, values):
                        u[i] = v
                return
            self._set(self._rsetters, vrs, values, "Real")
        except Exception as exc:  # noqa: BLE001
            self._error(f"setReal failed: {exc!r}")

    def get_integer(self, vrs):
        try:
            return [int(v) for v in self._get(self._igetters, vrs, "Integer", 0)]
        except Exception as exc:  # noqa: BLE001
            self._error(f"getInteger failed: {exc!r}")
            return [0] * len(vrs)

    def set_integer(self, vrs, values):
        try:
            self._set(self._isetters, vrs, values, "Integer")
        except Exception as exc:  # noqa: BLE001
            self._error(f"setInteger failed: {exc!r}")

    def get_boolean(self, vrs):
        self._error(f"getBoolean: this FMU has no Boolean variables (value references {list(vrs)})")
        return [False] * len(vrs)

    def set_boolean(self, vrs, values):
        self._error(f"setBoolean: this FMU has no Boolean variables (value references {list(vrs)})")

    def get_string(self, vrs):
        self._error(f"getString: this FMU has no String variables (value references {list(vrs)})")
        return [""] * len(vrs)

    def set_string(self, vrs, values):
        self._error(f"setString: this FMU has no String variables (value references {list(vrs)})")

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
            params = self.PARAMS.from_dict(self._par)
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

    def _start_value(self, name: str, written: str) -> float:
        """The exact start value of a variable (the XML text pythonfmu wrote is rounded)."""
        if name in self._par:
            return float(self._par[name])
        return float(written)

    # --- modelDescription.xml: units, ranges and InitialUnknowns --------------------
    def to_xml(self, model_options: Dict[str, str] = dict()) -> Element:
        root = super().to_xml(model_options)
        used = set()
        for sv in root.iter("ScalarVariable"):
            name = sv.get("name")
            unit = self._units.get(name, "1")
            meta = self._meta.get(name, {})
            real = sv.find("Real")
            typed = real if real is not None else sv.find("Integer")
            if real is not None and unit in UNITS:
                real.set("unit", unit)
                used.add(unit)
            if real is not None and real.get("start") is not None:
                # pythonfmu writes %.16g, which does not round-trip every double (pi/2)
                real.set("start", repr(float(self._start_value(name, real.get("start")))))
            if typed is not None and meta:
                lo, hi = _closed_bounds(meta)
                if lo is not None:
                    typed.set("min", _fmt(lo, real is None))
                if hi is not None:
                    typed.set("max", _fmt(hi, real is None))
        if used:
            ud = Element("UnitDefinitions")
            for u in sorted(used):
                SubElement(SubElement(ud, "Unit", name=u), "BaseUnit",
                           {k: str(v) for k, v in UNITS[u].items()})
            children = list(root)
            pos = next(i for i, c in enumerate(children) if c.tag == "CoSimulation") + 1
            root.insert(pos, ud)
        if self.PYTHON:
            _declare_python(root, self.PYTHON)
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


TOOL_NAME = "wmr-asmc-cosim"          # the VendorAnnotations tool of our modelDescriptions
LIBPYTHON_ENV = "WMR_FMU_LIBPYTHON"    # fmu_src/status_shim.c: the libpython to load instead


def _declare_python(root: Element, py: Dict[str, str]) -> None:
    """Say which Python the FMU needs: in the description, and as a vendor annotation
    (before ModelVariables, as the FMI 2.0 and 3.0 schemas order it)."""
    root.set("description", f"{root.get('description', '')}. Needs Python {py['version']} (built with "
                            f"{py['full_version']}): a Python host's own interpreter, or in any other "
                            f"host {py['soname']}, which the FMU loads itself (override: "
                            f"{LIBPYTHON_ENV})")
    va = Element("VendorAnnotations")
    SubElement(SubElement(va, "Tool", name=TOOL_NAME), "Python", {
        "version": py["version"], "builtWith": py["full_version"], "library": py["soname"],
        "libraryVariable": LIBPYTHON_ENV})
    pos = next(i for i, c in enumerate(list(root)) if c.tag == "ModelVariables")
    root.insert(pos, va)


def _closed_bounds(meta) -> Tuple:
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


class WmrPlantAdapter(ModelAdapter):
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
    (n, u, f"reference {n.replace('_ref', '')}, used when trajectory = 0")
    for n, u in zip(ccommon.REF_NAMES, ccommon.REF_UNITS))
_TORQUE_OUTPUTS = (("tau_R", "N.m", "torque command to the right wheel, held over the step"),
                   ("tau_L", "N.m", "torque command to the left wheel, held over the step"),
                   ("x_Z", "m", "x of the target point Z in use, eq (6)"),
                   ("y_Z", "m", "y of the target point Z in use, eq (6)"))


class _ControllerAdapter(ModelAdapter):
    """Shared glue of the two controllers: measurement in, reference, torques out."""

    LAW = None
    INPUTS = CONTROLLER_INPUTS
    _N_MEAS = len(ccommon.MEAS_NAMES)

    def _build(self, params) -> None:
        self._law = self.LAW(params)
        traj = params.trajectory
        self._ref_fn = None if traj == FROM_INPUTS else BUILTIN[traj]
        self._diag_names = tuple(n for n, _, _ in self.OUTPUTS[len(_TORQUE_OUTPUTS):])
        self._y = [0.0] * len(self.OUTPUTS)

    def _step(self, t: float, h: float) -> str:
        u = self._u
        n = self._N_MEAS
        m = ccommon.Measurement(*u[:n])
        ref = tuple(u[n:]) if self._ref_fn is None else self._ref_fn(t)
        tau = self._law.step(t, h, m, ref)
        if not (math.isfinite(tau[0]) and math.isfinite(tau[1])):
            return f"the control law gave non-finite torques {tau!r}"
        dg = self._law.diag
        self._y = [tau[0], tau[1], ref[0], ref[1]] + [dg[k] for k in self._diag_names]
        return ""

    def _model_state(self):
        return self._law.get_state()

    def _set_model_state(self, st) -> None:
        self._law.set_state(st)


def controller_adapter(spec: registry.Controller) -> type:
    """The FMU adapter class of one registered controller."""
    return type(f"{spec.model_id}Adapter", (_ControllerAdapter,), {
        "__doc__": f"{spec.title}: {spec.law.__module__}.{spec.law.__name__} as an FMU.",
        "PARAMS": spec.params, "LAW": spec.law, "DESCRIPTION": spec.description,
        "OUTPUTS": _TORQUE_OUTPUTS + tuple(spec.diagnostics)})


# model identifier -> adapter class: what fmu_src/build.py builds
ADAPTERS = {"WmrPlant": WmrPlantAdapter,
            **{c.model_id: controller_adapter(c) for c in registry.CONTROLLERS.values()}}
