"""The variable table of an FMU and every get and set through it.

Each model's variables are declared once, from its parameter dataclass and name tuples
(PARAMS, STRING_PARAMS, INPUTS, OUTPUTS of fmu_src/core.py's AdapterCore), in value-reference
order.  Every value access of the FMI glue goes through the tables made here; no accessor
raises into the wrapper (fmu_src/core.py's docstring says why): a bad value reference is
logged with status error and answered with a fill value.
"""
from __future__ import annotations

import math
from typing import Dict, List, Tuple

from fmu_src.status import INITIALIZATION, INSTANTIATED, TERMINATED, phase_name

# kinds of variables, as _declare and _variable receive them
REAL, INTEGER, STRING = "real", "integer", "string"
PARAMETER, INPUT, OUTPUT = "parameter", "input", "output"

_PARAM_ROWS: Dict[type, Tuple[tuple, ...]] = {}


def param_rows(params_cls) -> Tuple[tuple, ...]:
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


class VariableTable:
    """Parameters, inputs and outputs as flat lists and tables by value reference."""

    def _init_variables(self) -> None:
        # (kind, causality, name, doc, getter, setter) of every variable, in value-reference
        # order: the glue makes the wrapper's variable objects from them for the
        # modelDescription only (make_variables), as every value access goes through the
        # tables below; a reset at run time takes under half the time without them
        # (docs/performance.md, session 7)
        self._decls: List[tuple] = []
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
        self._last_out = self._last_in = (None, None)   # (vrs, plan) of the last call

    def _declare_model_variables(self) -> None:
        for name, default, meta, kind, unit, doc in param_rows(self.PARAMS):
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

    def _set_param(self, name: str, value) -> None:
        if self._phase not in (INSTANTIATED, INITIALIZATION):
            self._error(f"parameter {name} is fixed: it cannot be set in {phase_name(self._phase)} "
                        f"(value {value!r} ignored)")
            return
        self._par[name] = value
        self._init_stale = True          # outputs read in Initialization Mode are made again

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
        The callers first compare vrs with the last call's list (one C-level comparison).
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
        if inputs:
            self._last_in = (list(vrs), plan)
        else:
            self._last_out = (list(vrs), plan)
        return plan

    def _get_reals(self, vrs):
        try:
            last = self._last_out
            plan = last[1] if vrs == last[0] else self._plan(vrs, False)
            if plan is not None:
                if type(plan) is slice:
                    return self._y[plan]
                y = self._y
                return [y[i] for i in plan]
            return self._get(self._rgetters, vrs, self.REAL_TYPE, math.nan)
        except Exception as exc:  # noqa: BLE001 - see fmu_src/core.py's docstring
            self._error(f"get{self.REAL_TYPE} failed: {exc!r}")
            return [math.nan] * len(vrs)

    def _set_reals(self, vrs, values):
        try:
            if self._phase == TERMINATED and len(vrs):
                self._error(f"set{self.REAL_TYPE} called in terminated: ignored (value references {list(vrs)})")
                return
            last = self._last_in
            plan = last[1] if vrs == last[0] else self._plan(vrs, True)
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
        """A getter (fill not None) or setter of a type this FMU has no variable of: of no
        value reference it is OK (it asks nothing; PyFMI's master makes that call), else an error."""
        if len(vrs):
            self._error(f"{call}: this FMU has no {kind} variables (value references {list(vrs)})")
        return None if fill is None else [fill] * len(vrs)
