"""The slip-disturbed WMR plant: eqs (1)-(3) with input disturbance (27) and slips (28).

The Plant class steps the body (plant/body.py) under the disturbances (plant/disturbances.py)
through the actuators (plant/actuators.py) and reports through the sensors (plant/sensors.py);
its parameters are plant/plant_params.py's PlantParams.  Its outputs are named here.
Plain floats and ``math`` only: this code runs inside the plant FMU at every step.
"""
from __future__ import annotations

import math
from typing import Optional, Tuple

from plant.actuators import rk4_lag_step, saturate
from plant.body import State, WmrModel, _body, derivatives, rk4_step
from plant.disturbances import disturbance, slips
from plant.plant_params import ONSET_DROP, ONSET_IMPULSE, ONSET_SMOOTH, TYRE_BRUSH, TYRE_ROLLING, PlantParams
from plant.outputs import (N_MEASURED, OUTPUT_DOCS, OUTPUT_NAMES, OUTPUT_UNITS, TYRE_OUTPUT_DOCS,
                           TYRE_OUTPUT_NAMES, TYRE_OUTPUT_UNITS)
from plant.sensors import Sensors
from plant.tyre_plant import TyrePlant

# the names the tree imports from here (tests, cosim/, fmu_src/, benchmarks/)
__all__ = ("OUTPUT_NAMES", "OUTPUT_UNITS", "OUTPUT_DOCS", "N_MEASURED", "Plant", "PlantParams",
           "WmrModel", "State", "derivatives", "rk4_step", "disturbance", "slips",
           "ONSET_DROP", "ONSET_IMPULSE", "ONSET_SMOOTH", "TYRE_ROLLING", "TYRE_BRUSH", "TyrePlant",
           "TYRE_OUTPUT_NAMES", "TYRE_OUTPUT_UNITS", "TYRE_OUTPUT_DOCS")

class Plant:
    """The plant as a sampled system: step() over one communication step, outputs() after it.

    With tyre_model = 1 it is the tyre plant (plant/tyre_plant.py, ``self.tyre``, whose
    ``state`` has the body velocities): step, outputs and the state go there, and the
    outputs are ``output_names`` = OUTPUT_NAMES + TYRE_OUTPUT_NAMES."""

    def __init__(self, p: PlantParams = PlantParams()):
        self.p = p
        self.model = WmrModel(p)
        self.sensors = Sensors(p)
        self.tyre: Optional[TyrePlant] = TyrePlant(p) if p.tyre_model == TYRE_BRUSH else None
        self.output_names: Tuple[str, ...] = OUTPUT_NAMES if self.tyre is None else self.tyre.output_names
        # chosen once: with the lab's actuators and sensors off, the step is the paper's plant
        # and none of their tests sit on the path that runs every step
        self.ideal = (p.tau_limit <= 0.0 and p.motor_lag <= 0.0 and self.sensors.ideal
                      and p.sensor_period <= 0.0 and self.tyre is None)
        self.reset()

    def reset(self, t0: float = 0.0) -> None:
        p = self.p
        if self.tyre is not None:
            self.tyre.reset(t0)
            self._from_tyre(self.tyre)
            return
        self.t = t0
        self.state = (p.x0, p.y0, p.theta0, 0.0, 0.0, 0.0, 0.0)
        self.tau = (0.0, 0.0)        # applied torques (N.m): held input, or the lag states
        # the onset impulse (notes item 7) is applied once, when a substep first reaches slip_t_on
        self.impulse_done = not (p.slip_on and p.slip_onset == ONSET_IMPULSE) or t0 > self.model.slip_t_due
        truth = self._truth()
        self.t_sample = t0
        self.y = self.sensors.start(truth)

    def _apply_impulse(self) -> None:
        """Momentum jump M dv = -(Q d(gamma_dot) + G d(eta_dot)) of the slip step (notes item 7)."""
        p, m = self.p, self.model
        w = p.slip_freq * p.slip_t_on
        dgr, dgl, deta = p.slip_amp_R * math.sin(w), p.slip_amp_L * math.cos(w), p.eta_dot_slip
        fr = -(m.q1 * dgr + m.q2 * dgl) - m.g * deta
        fl = -(m.q2 * dgr + m.q1 * dgl) + m.g * deta
        ar, al = m.solve_m(fr, fl)
        x, y, th, pr, pl, wr, wl = self.state
        self.state = (x, y, th, pr, pl, wr + ar, wl + al)
        self.impulse_done = True

    def step(self, t: float, h: float, tau_R: float, tau_L: float) -> None:
        """Advance from t to t + h (s) with the commanded torques (N.m) held, RK4 with
        n_substeps; the motors apply them through tau_limit and motor_lag.

        With no torque limit, no motor lag and ideal sensors sampled every step (``ideal``,
        chosen in __init__) the outputs are the truth: the same floats _step_lab gives then,
        without its tests on the path that runs every step."""
        if not self.ideal:
            self._step_lab(t, h, tau_R, tau_L)
            return
        p = self.p
        n = p.n_substeps
        dt = h / n
        s = self.state
        for i in range(n):
            ti = t + i * dt
            if not self.impulse_done and ti + dt > self.model.slip_t_due:
                self.state = s
                self._apply_impulse()
                s = self.state
            s = rk4_step(ti, s, dt, tau_R, tau_L, self.model, p)
        self.state = s
        self.t = self.t_sample = t + h
        self.tau = (tau_R, tau_L)
        self.y = self._truth()

    def _from_tyre(self, ty: TyrePlant) -> None:
        """The tyre plant's time, outputs and torques, and the states that mean the same in
        both plants (pose, wheel angles and speeds)."""
        b = ty.state
        self.state = (b[0], b[1], b[2], b[3], b[4], b[5], b[6])
        self.impulse_done = True
        self.t = self.t_sample = ty.t
        self.tau = ty.tau
        self.y = ty.y

    def _step_lab(self, t: float, h: float, tau_R: float, tau_L: float) -> None:
        if self.tyre is not None:
            self.tyre.step(t, h, tau_R, tau_L)
            self._from_tyre(self.tyre)
            return
        p = self.p
        n = p.n_substeps
        dt = h / n
        s: Tuple[float, ...] = self.state
        if p.tau_limit > 0.0:
            tau_R, tau_L = saturate(tau_R, p.tau_limit), saturate(tau_L, p.tau_limit)
        lag = p.motor_lag > 0.0
        if lag:
            s = s + self.tau
        for i in range(n):
            ti = t + i * dt
            if not self.impulse_done and ti + dt > self.model.slip_t_due:
                self.state = _body(s)
                self._apply_impulse()
                s = self.state + s[7:]
            if lag:
                s = rk4_lag_step(ti, s, dt, tau_R, tau_L, self.model, p)
            else:
                s = rk4_step(ti, _body(s), dt, tau_R, tau_L, self.model, p)
        self.state = _body(s)
        self.t = t + h
        self.tau = (s[7], s[8]) if lag else (tau_R, tau_L)
        truth = self._truth()
        self.y, self.t_sample = self.sensors.sample(truth, self.t, self.t_sample, self.y)

    def _truth(self) -> Tuple[float, ...]:
        """True values at the current time, in OUTPUT_NAMES order.

        Accelerations use the torques applied over the last step: an accelerometer read at
        the sample has not yet seen the torque the controller is about to apply.
        """
        ds, acc, vw, sl, td = derivatives(self.t, self.state, self.tau[0], self.tau[1],
                                          self.model, self.p)
        x, y, th, pr, pl, wr, wl = self.state
        return (x, y, th, pr, pl, wr, wl, ds[0], ds[1], ds[2], acc[0], acc[1], acc[2],
                vw[0], vw[1], sl[0], sl[1], sl[2], td[0], td[1], self.tau[0], self.tau[1], x, y, th)

    def outputs(self) -> Tuple[float, ...]:
        """Output values at the current time, in OUTPUT_NAMES order: the first N_MEASURED
        as the sensors report them (equal to the truth with ideal sensors), then the truth."""
        return self.y

    def get_state(self):
        if self.tyre is not None:
            return self.tyre.get_state()
        return {"t": self.t, "state": list(self.state), "tau": list(self.tau),
                "impulse_done": self.impulse_done, "t_sample": self.t_sample, "y": list(self.y),
                "sensors": self.sensors.get_state()}

    def set_state(self, st) -> None:
        if self.tyre is not None:
            self.tyre.set_state(st)
            self._from_tyre(self.tyre)
            return
        self.t = float(st["t"])
        x, y, th, pr, pl, wr, wl = (float(v) for v in st["state"])
        self.state = (x, y, th, pr, pl, wr, wl)
        tau_R, tau_L = (float(v) for v in st["tau"])
        self.tau = (tau_R, tau_L)
        self.impulse_done = bool(st["impulse_done"])
        # a state from get_state() has all below; one written by hand (t, state, tau,
        # impulse_done) starts the sensors afresh at this pose
        self.t_sample = float(st.get("t_sample", self.t))
        if "sensors" in st:
            self.sensors.set_state(st["sensors"])
        if "y" in st:
            self.y = tuple(float(v) for v in st["y"])
        else:
            truth = self._truth()
            self.y = self.sensors.start(truth)
