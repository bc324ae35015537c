"""The controller FMUs' core: one FMU kind per entry of controller/registry.py, each the
shared ControllerCore with the entry's law, parameters and diagnostics."""
from __future__ import annotations

import math
import operator
from typing import Dict

from controller import common as ccommon
from controller import registry
from controller.reference import BUILTIN, FROM_INPUTS
from fmu_src.core import AdapterCore
from plant import wmr as pwmr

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


def controller_cores() -> Dict[str, type]:
    """model identifier -> core of every registered controller, in the registry's order."""
    return {c.model_id: controller_core(c) for c in registry.CONTROLLERS.values()}
