"""A fixed-step co-simulation master over fmpy's FMU2Slave.

Time is ``t0 + k h`` with an integer k (no drift).  Each step makes one setReal and
one getReal per FMU over preallocated arrays, and every FMI status is checked.

Orderings, and what each FMU sees at the communication point t_k:

* ``gauss-seidel`` (default): the FMUs step one after the other in the system's order;
  each reads the newest outputs of the others.  With [controller, plant], the
  controller samples the plant outputs at t_k and its torque tau_k, held over
  [t_k, t_k+1], drives the plant in the same step: a digital controller whose
  computation time is negligible next to its period.  This matches the in-process
  loop of cosim/engine/inprocess.py exactly.
* ``jacobi``: all FMUs read the outputs of t_k, then all step in parallel.  The plant
  integrates [t_k, t_k+1] with the torque computed at t_k-1: a controller whose
  output is ready one period after its sample (a full period of computation delay).
  This is what libcosim and fmpy's SSP runner do.

The recorded row at t_k holds what the last FMU in the order integrates over
[t_k, t_k+1] (the other FMUs' outputs as it reads them) and the last FMU's own
outputs at t_k.

Multirate: an instance with a ``period`` (s, a whole multiple m of the base step h)
steps only at the base steps k with k % m == 0, over m h, and its outputs hold in
between.  Gauss-Seidel: the others read its newest outputs at once (a digital
controller whose torque, computed from the sample at t_k, acts over [t_k, t_k + m h]).
Jacobi follows libcosim's fixed-step algorithm: a value crosses a connection only at the
base steps that are multiples of the lcm of both ends' factors, after both have stepped,
so a controller at period m h acts on its sample one period later.

FMI 3.0 co-simulation FMUs run too, alone or beside FMI 2.0 ones: ``Fmi3Unit`` (fmi.py) presents
fmpy's FMU3Slave with the FMI 2.0 calls the master makes (fmi3SetFloat64 as fmi2SetReal,
and so on), so the stepping code is the same for both.
"""
from __future__ import annotations

import ctypes
import math
import shutil
import tempfile
from pathlib import Path
from typing import Callable, Dict, Optional, Sequence

import numpy as np
from fmpy.fmi2 import fmi2Integer, fmi2Real, fmi2ValueReference

from cosim.engine.connections import Connection, FmuInstance, connect_by_name
from cosim.engine.fmi import CosimError, Fmi2Unit, Fmi3Unit, check_fmu_file, extracted
from cosim.engine.schedule import ORDERS, decimation_factor


class Master:
    """Fixed-step master. Use as a context manager, or call close() in a finally."""

    def __init__(self, instances: Sequence[FmuInstance], step: float, start: float = 0.0,
                 connections: Optional[Sequence[Connection]] = None, order: str = "gauss-seidel",
                 workdir: Optional[Path] = None):
        if order not in ORDERS:
            raise ValueError(f"order {order!r} is not one of {', '.join(ORDERS)}")
        if not (step > 0.0 and math.isfinite(step)):
            raise ValueError(f"step {step!r} must be a positive finite number of seconds")
        self.step, self.start, self.order = float(step), float(start), order
        self._tmp = Path(tempfile.mkdtemp(prefix="wmr_cosim_")) if workdir is None else Path(workdir)
        self._own_tmp = workdir is None
        self.units: Dict[str, Fmi2Unit] = {}
        self.k = 0
        self.factors = {inst.name: decimation_factor(inst, self.step) for inst in instances}
        try:
            descriptions = {}
            unzip = {}
            for inst in instances:
                path = Path(inst.path)
                md = check_fmu_file(path)
                d = extracted(path, self._tmp / inst.name)
                descriptions[inst.name], unzip[inst.name] = md, d
            self.connections = list(connections) if connections is not None else \
                connect_by_name(instances, descriptions)
            for inst in instances:
                md = descriptions[inst.name]
                unit = Fmi3Unit if md.fmiVersion.startswith("3") else Fmi2Unit
                self.units[inst.name] = unit(inst, md, unzip[inst.name])
            self._validate_connections()
        except Exception:
            self.close()
            raise

    # --- set-up ---------------------------------------------------------------
    def _validate_connections(self) -> None:
        for c in self.connections:
            for who, var, caus in ((c.src, c.src_var, "output"), (c.dst, c.dst_var, "input")):
                if who not in self.units:
                    raise ValueError(f"connection {c}: no FMU instance named {who!r}")
                v = self.units[who].vars.get(var)
                if v is None or v.causality != caus or v.type != "Real":
                    raise ValueError(f"connection {c}: {who} has no Real {caus} named {var!r}")

    def _fail(self, unit: Fmi2Unit, call: str, status, t=None, detail: str = ""):
        if isinstance(unit, Fmi3Unit):
            call = unit.CALL_NAMES.get(call, call.replace("fmi2", "fmi3"))
        raise CosimError(unit.name, call, t, status, unit.logger.messages, detail)

    def _raw(self, unit: Fmi2Unit, fname: str):
        if isinstance(unit, Fmi3Unit):
            return unit.functions[fname]
        fns = getattr(unit.slave, "_functions", None)
        return fns[fname] if fns and fname in fns else getattr(unit.slave, fname)

    def initialize(self) -> None:
        """Instantiate, set parameters and initialize every FMU; wire the step arrays."""
        for u in self.units.values():
            try:
                u.instantiate()
            except Exception as exc:  # noqa: BLE001
                self._fail(u, "fmi2Instantiate", "error", detail=str(exc))
            u.instantiated = True
            self._initialize_unit(u)
        self._wire()

    def _initialize_unit(self, u: Fmi2Unit) -> None:
        """setupExperiment, the parameters, and initialization mode of one instance."""
        c = u.slave.component
        self._call(u, "fmi2SetupExperiment", c, 0, 0.0, self.start, 0, 0.0)
        self._call(u, "fmi2EnterInitializationMode", c)
        self._set_parameters(u)
        self._call(u, "fmi2ExitInitializationMode", c)
        u.initialized = True
        self._check_log_errors(u, "fmi2ExitInitializationMode", self.start)

    def _check_log_errors(self, u: Fmi2Unit, call: str, t) -> None:
        # an FMU built without the status shim cannot return fmi2Error from initialization,
        # so an error it logged there is treated as the error it is
        errs = [m for m in u.logger.messages if m.startswith("[error]") or m.startswith("[fatal]")]
        if errs:
            self._fail(u, call, "error", t)

    def _set_parameters(self, u: Fmi2Unit) -> None:
        for name, value in u.inst.parameters.items():
            v = u.vars.get(name)
            if v is None or v.causality not in ("parameter", "input") and v.initial != "exact":
                import difflib
                params = [n for n, x in u.vars.items() if x.causality == "parameter"]
                close = difflib.get_close_matches(name, params, n=3)
                hint = f" (did you mean {', '.join(close)}?)" if close else ""
                raise ValueError(f"FMU '{u.name}' has no parameter {name!r}{hint}")
            vr = (fmi2ValueReference * 1)(v.valueReference)
            if v.type == "Real":
                self._call(u, "fmi2SetReal", u.slave.component, vr, 1, (fmi2Real * 1)(float(value)))
            elif v.type in ("Integer", "Enumeration"):
                if float(value) != int(value):
                    raise ValueError(f"FMU '{u.name}': parameter {name} is an Integer, got {value!r}")
                self._call(u, "fmi2SetInteger", u.slave.component, vr, 1, (fmi2Integer * 1)(int(value)))
            elif v.type == "String":
                if not isinstance(value, str):
                    raise ValueError(f"FMU '{u.name}': parameter {name} is a String, got {value!r}")
                self._call(u, "fmi2SetString", u.slave.component, vr, 1,
                           (ctypes.c_char_p * 1)(value.encode("utf-8")))
            else:
                raise ValueError(f"FMU '{u.name}': parameter {name} of type {v.type} is not supported")

    def _call(self, u: Fmi2Unit, fname: str, *args, t=None):
        st = self._raw(u, fname)(*args)
        if st > 1:
            self._fail(u, fname, st, t)
        return st

    def _wire(self) -> None:
        """One contiguous array of all outputs; per FMU, its input values and gather indices."""
        names = list(self.units)
        offs, n = {}, 0
        for nm in names:
            offs[nm] = n
            n += len(self.units[nm].outputs)
        self.signal_names = [f"{nm}.{o}" for nm in names for o in self.units[nm].outputs]
        self.values = np.zeros(n)
        base = self.values.ctypes.data
        conns_of = {}
        for nm in names:
            u = self.units[nm]
            conns_of[nm] = [c for c in self.connections if c.dst == nm]
            u.n_out = len(u.outputs)
            u.out_vr = (fmi2ValueReference * u.n_out)(*[u.vars[o].valueReference for o in u.outputs])
            u.out_ptr = ctypes.cast(base + 8 * offs[nm], ctypes.POINTER(fmi2Real))
            conns = [c for c in self.connections if c.dst == nm]
            u.inputs = [c.dst_var for c in conns]
            u.n_in = len(conns)
            u.in_vr = (fmi2ValueReference * u.n_in)(*[u.vars[c.dst_var].valueReference for c in conns])
            u.in_vals = (fmi2Real * u.n_in)()
            u.in_np = np.frombuffer(u.in_vals, dtype=np.float64) if u.n_in else np.zeros(0)
            u.gather = np.array([offs[c.src] + self.units[c.src].outputs.index(c.src_var) for c in conns],
                                dtype=np.intp)
            u.f_set = self._raw(u, "fmi2SetReal")
            u.f_get = self._raw(u, "fmi2GetReal")
            u.f_step = self._raw(u, "fmi2DoStep")
            u.comp = u.slave.component
        for u in self.units.values():
            self._get_outputs(u, self.start)
            u.every = self.factors[u.name]
            # lcm of both ends' factors per input connection: when Jacobi transfers it
            u.lcms = np.array([math.lcm(self.factors[c.src], u.every) for c in conns_of[u.name]],
                              dtype=np.int64)
        self.multirate = any(f != 1 for f in self.factors.values())
        self._order = list(self.units.values())  # the stepping order: the system's order
        self._latch_inputs(0)
        self.k = 0

    def _latch_inputs(self, k: int) -> None:
        """Jacobi: copy into each input the source outputs whose connection transfers at k."""
        vals = self.values
        for u in self.units.values():
            if not u.n_in:
                continue
            if not self.multirate:
                u.in_np[:] = vals[u.gather]
            else:
                due = (k % u.lcms) == 0
                u.in_np[due] = vals[u.gather[due]]

    def _get_outputs(self, u: Fmi2Unit, t: float) -> None:
        st = u.f_get(u.comp, u.out_vr, u.n_out, u.out_ptr)
        if st > 1:
            self._fail(u, "fmi2GetReal", st, t)

    def reset(self, parameters: Optional[Dict[str, Dict[str, float]]] = None) -> None:
        """fmi2Reset every instance and initialize again, with new parameters per instance name.

        Reuses the loaded FMUs: cheaper than a new Master for each case of a sweep.
        """
        for u in self.units.values():
            if parameters and u.name in parameters:
                u.inst.parameters = dict(parameters[u.name])
            del u.logger.messages[:]
            self._call(u, "fmi2Reset", u.slave.component)
            u.initialized = False
            self._initialize_unit(u)
        for u in self.units.values():
            self._get_outputs(u, self.start)
        self._latch_inputs(0)
        self.k = 0

    # --- stepping ---------------------------------------------------------------
    @property
    def time(self) -> float:
        return self.start + self.k * self.step

    def do_step(self, row: Optional[np.ndarray] = None) -> None:
        """Advance every FMU from t_k to t_k+1; copy the t_k row of all outputs into ``row``."""
        t = self.start + self.k * self.step
        h = self.step
        vals = self.values
        units = self._order
        if self.multirate:
            self._do_step_multirate(t, h, row)
        elif self.order == "jacobi":
            if row is not None:
                row[:] = vals
            for u in units:
                self._set_inputs(u, vals, t)
            for u in units:
                self._step_unit(u, t, h)
            for u in units:
                self._get_outputs(u, t + h)
        else:
            # the hot loop of every run: the calls are inlined, each status still checked
            last = units[-1]
            for u in units:
                if u.n_in:
                    u.in_np[:] = vals[u.gather]
                    st = u.f_set(u.comp, u.in_vr, u.n_in, u.in_vals)
                    if st > 1:
                        self._fail(u, "fmi2SetReal", st, t)
                if u is last and row is not None:
                    row[:] = vals
                st = u.f_step(u.comp, t, h, 1)
                if st > 1:
                    self._fail(u, "fmi2DoStep", st, t)
                st = u.f_get(u.comp, u.out_vr, u.n_out, u.out_ptr)
                if st > 1:
                    self._fail(u, "fmi2GetReal", st, t + h)
        self.k += 1

    def _do_step_multirate(self, t: float, h: float, row: Optional[np.ndarray]) -> None:
        """One base step with decimation factors (module docstring); k is not advanced here."""
        k, vals, units = self.k, self.values, self._order
        due = [u for u in units if k % u.every == 0]
        if self.order == "jacobi":
            if row is not None:
                row[:] = vals
            for u in due:
                if u.n_in:
                    st = u.f_set(u.comp, u.in_vr, u.n_in, u.in_vals)
                    if st > 1:
                        self._fail(u, "fmi2SetReal", st, t)
            for u in due:
                self._step_unit(u, t, u.every * h)
            for u in units:
                if (k + 1) % u.every == 0:
                    self._get_outputs(u, t + h)
            self._latch_inputs(k + 1)
            return
        last = units[-1]
        for u in units:
            if u is last and row is not None:
                row[:] = vals
            if k % u.every:
                continue
            self._set_inputs(u, vals, t)
            self._step_unit(u, t, u.every * h)
            self._get_outputs(u, t + u.every * h)

    def _set_inputs(self, u: Fmi2Unit, vals: np.ndarray, t: float) -> None:
        if u.n_in:
            u.in_np[:] = vals[u.gather]
            st = u.f_set(u.comp, u.in_vr, u.n_in, u.in_vals)
            if st > 1:
                self._fail(u, "fmi2SetReal", st, t)

    def _step_unit(self, u: Fmi2Unit, t: float, h: float) -> None:
        st = u.f_step(u.comp, t, h, 1)
        if st > 1:
            self._fail(u, "fmi2DoStep", st, t)

    def run(self, stop: float, on_block: Optional[Callable[[np.ndarray, np.ndarray], None]] = None,
            block: int = 500, should_stop: Optional[Callable[[], bool]] = None,
            on_progress: Optional[Callable[[float], None]] = None,
            on_time: Optional[Callable[[float], None]] = None) -> int:
        """Step until ``stop`` (s); hand blocks of (times, rows) to on_block; return steps done.

        The rows also include the final point t_N (outputs only, no step from it), so a
        run of N steps gives N + 1 rows.  A failed step still hands over the rows so far.
        Before every step ``on_time`` is told its start time (s), then ``should_stop`` asked.
        """
        n_total = int(round((stop - self.start) / self.step))
        if n_total < 1 or abs(self.start + n_total * self.step - stop) > 1e-9 * max(1.0, abs(stop)):
            raise ValueError(f"stop time {stop!r} s is not a whole number (>= 1) of steps "
                             f"of {self.step!r} s after the start {self.start!r} s")
        buf = np.empty((block, len(self.values)))
        times = np.empty(block)
        j = 0
        try:
            start, step = self.start, self.step
            while self.k < n_total:
                t = start + self.k * step      # self.time, without the property's call
                if on_time is not None:
                    on_time(t)
                if should_stop is not None and should_stop():
                    break
                times[j] = t
                self.do_step(buf[j])
                j += 1
                if j == block:
                    if on_block:
                        on_block(times, buf)
                    if on_progress:
                        on_progress(self.time)
                    j = 0
            if self.k == n_total:
                times[j] = self.time
                buf[j] = self.values
                j += 1
        finally:
            if j and on_block:
                on_block(times[:j], buf[:j])
        return self.k

    # --- teardown ---------------------------------------------------------------
    def close(self) -> None:
        """Terminate and free every instance; remove the extracted files. Safe to call twice."""
        for u in list(self.units.values()):
            try:
                if u.initialized:
                    self._raw(u, "fmi2Terminate")(u.slave.component)
                if u.instantiated:
                    self._raw(u, "fmi2FreeInstance")(u.slave.component)
                    u.slave.freeLibrary()
            except Exception:  # noqa: BLE001 - teardown goes on for the other FMUs
                pass
            u.initialized = u.instantiated = False
        self.units = {}
        if self._own_tmp:
            shutil.rmtree(self._tmp, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
