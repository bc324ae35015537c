"""The status of an FMU instance: its phase in the FMI state machine, the calls that move
it, its saved state (get/set FMU state), and the log through which errors reach the host.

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
