"""The status of an FMU instance: its phase in the FMI state machine, the calls that move
it, the outputs read in Initialization Mode, the model's clock, its saved state (get/set FMU
state), and the log through which errors reach the host.

No call raises into the wrapper (fmu_src/core.py's docstring says why): an error is logged
with status error (``_error``), and the FMU's binary, the status shim (fmu_src/status_shim.c,
status_shim3.c), turns a call that logged an error into an error status.
"""
from __future__ import annotations

import math

INSTANTIATED, INITIALIZATION, RUNNING, FAILED, TERMINATED = range(5)
_PHASE_NAMES = ("instantiated", "initialization mode", "running", "failed", "terminated")


def phase_name(phase: int) -> str:
    return _PHASE_NAMES[phase]


class Status:
    """The phase, the lifecycle calls and the FMU state of an AdapterCore."""

    # --- the log ------------------------------------------------------------------
    def _log_error(self, text: str) -> None:
        """Log text with status error through the wrapper (FMI glue)."""
        raise NotImplementedError

    def _log_info(self, text: str) -> None:
        """Log text with status ok through the wrapper (FMI glue)."""
        raise NotImplementedError

    def _error(self, msg: str) -> None:
        self._log_error(f"{self.instance_name}: {msg}")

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
        self._init_outputs()

    # --- outputs in Initialization Mode ---------------------------------------------
    # FMI 2.0 section 4.2.4 and FMI 3.0 section 4.2.2: an output listed as an initial unknown
    # can be read in Initialization Mode, and holds what the parameters, the start time and
    # the inputs set so far give.  So a read there builds the model first (once per change),
    # as exitInitializationMode will, and reads its outputs at the start time: the plant's
    # from its initial state (the measured ones through the sensor model), the generator's
    # the reference at the start time, a controller's what it holds before its first step.
    # The getter is swapped for the mode, so the running path has no test of it.
    def _init_outputs(self) -> None:
        self._init_stale = True
        self._get_reals = self._get_reals_in_init     # an instance attribute: Initialization Mode only

    def _running_outputs(self) -> None:
        self.__dict__.pop("_get_reals", None)

    def _get_reals_in_init(self, vrs):
        if self._init_stale and any(vr in self._out_index for vr in vrs):
            try:
                msg = self._make_model()
            except Exception as exc:  # noqa: BLE001
                msg = f"the model cannot be built: {exc!r}"
            if msg:
                self._error(f"get{self.REAL_TYPE} of outputs in initialization mode: {msg}")
            else:
                self._init_stale = False
        return type(self)._get_reals(self, vrs)

    def exit_initialization_mode(self):
        self._running_outputs()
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
            self._start_clock()
            self._phase = RUNNING
        except Exception as exc:  # noqa: BLE001
            self._error(f"exitInitializationMode failed: {exc!r}")
            self._phase = FAILED

    def do_step(self, current_time, step_size):
        try:
            # the common case: the next point of the clock's grid, after a step on it (_clock);
            # the three checks below hold there, and the clock gives the time as it comes
            on_grid = current_time == self._t_next and step_size == self._grid_h and self._phase == RUNNING
            if not on_grid:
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
            if on_grid:
                n = self._grid_n + 1
                self._grid_n = n
                self._t_next = self._grid_t0 + n * step_size
                msg = self._step(current_time, step_size)
            else:
                msg = self._step(self._clock(current_time, step_size), step_size)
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

    # --- the model's clock ------------------------------------------------------------
    # A host may pass the time as a running sum of its steps (ecos: 2000 steps of 1 ms sum to
    # 1.9999999999998905 s), which drifts off t0 + k h by ~1e-12 s over 20 s; the slips and the
    # reference, evaluated at that time, then move the run by 5e-12 m.  The model steps from
    # the grid t0 + n h of the host's first time and step instead, once the host's time is more
    # than _GRID_ULPS ulp off it; our masters' times (t0 + k h; a multirate unit's k a multiple
    # of its period) are within 2 ulp of it, so they are used as they come, bit for bit.  A
    # step of another size ends the grid: from then on the host's time, as it comes.  A time
    # off the grid by more than rounding (_GRID_SLACK of a step: a host that moved its clock)
    # is taken as it comes and starts a new grid there: the grid only ever removes rounding.
    _GRID_ULPS = 8.0
    _GRID_SLACK = 1e-6

    # _t_next is the host's next time for do_step's common case: the next grid point, once
    # a step came within _GRID_ULPS of the grid (there it passes every check of do_step:
    # the last step ended within rounding of it); NaN, which equals nothing, otherwise.
    def _start_clock(self) -> None:
        self._grid_t0, self._grid_h, self._grid_n = 0.0, 0.0, -1     # no step yet
        self._t_next = math.nan

    def _clock(self, t: float, h: float) -> float:
        n = self._grid_n
        self._t_next = math.nan
        if n > 0 and h == self._grid_h:
            self._grid_n = n + 1
            g = self._grid_t0 + n * h
            if t == g or abs(t - g) <= self._GRID_ULPS * math.ulp(g):
                self._t_next = self._grid_t0 + (n + 1) * h
                return t
            if abs(t - g) <= self._GRID_SLACK * h:
                return g
            self._grid_t0, self._grid_n = t, 1
            self._t_next = t + h
            return t
        if n < 0:
            self._grid_t0, self._grid_h, self._grid_n = t, h, 1
            self._t_next = t + h
        elif n > 0:
            self._grid_n = 0                    # another step size: the host's time from now on
        return t

    def terminate(self):
        if self._phase == TERMINATED:
            self._error("terminate called in terminated: ignored (FMI allows it once)")
        self._phase = TERMINATED
        self._running_outputs()

    # --- FMU state: every variable plus the model's internal state ------------------
    def _get_fmu_state(self):
        try:
            return {"phase": self._phase, "t": self._t, "par": dict(self._par), "u": list(self._u),
                    "y": list(self._y), "model": self._model_state() if self._phase == RUNNING else None,
                    "clock": [self._grid_t0, self._grid_h, self._grid_n]}
        except Exception as exc:  # noqa: BLE001
            self._error(f"getFMUstate failed: {exc!r}")
            return {}

    def _set_fmu_state(self, state):
        try:
            keys = {"phase", "t", "par", "u", "y", "model", "clock"}
            if not isinstance(state, dict) or set(state) != keys:
                self._error("setFMUstate: the state does not come from this FMU")
                return
            self._par = dict(state["par"])
            self._u = [float(v) for v in state["u"]]
            self._t = float(state["t"])
            self._phase = int(state["phase"])
            t0, h, n = state["clock"]
            self._grid_t0, self._grid_h, self._grid_n = float(t0), float(h), int(n)
            self._t_next = math.nan            # the next step takes the checks and the clock
            if self._phase == INITIALIZATION:
                self._init_outputs()
            else:
                self._running_outputs()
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
