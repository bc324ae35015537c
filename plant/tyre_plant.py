"""The tyre plant as a sampled system (tyre_model = 1): plant/tyre_body.py stepped with RK4
through the lab's actuators (plant/actuators.py) and reported through its sensors
(plant/sensors.py), with the outputs of the rolling plant meaning the same and the tyre
outputs appended (plant/outputs.py).

The slips (28) are the tyres' own here: gamma_dot_R is the right wheel centre's forward speed
less r phi_dot_R, eta_dot the lateral speed of M, so eqs (1)-(2) hold of the outputs as they
do of the rolling plant's.  slip_on and the slips' parameters are not used.

Plain floats and ``math`` only: this code runs inside the plant FMU at every step.
"""
from __future__ import annotations

import math
from typing import Tuple

from plant.actuators import saturate
from plant.outputs import OUTPUT_NAMES, TYRE_OUTPUT_NAMES
from plant.plant_params import PlantParams
from plant.sensors import Sensors
from plant.tyre import slip_ratio
from plant.tyre_body import TState, TyreModel, rhs, rk4_step

BState = Tuple[float, float, float, float, float, float, float, float, float, float]


ALL_OUTPUT_NAMES = OUTPUT_NAMES + TYRE_OUTPUT_NAMES


class TyrePlant:
    """step() over one communication step, outputs() after it; state (10) =
    (x, y, theta, phi_R, phi_L, phi_dot_R, phi_dot_L, u, v, w), tau = the applied torques."""

    def __init__(self, p: PlantParams):
        self.p = p
        self.output_names: Tuple[str, ...] = ALL_OUTPUT_NAMES
        self.model = TyreModel(p)
        self.sensors = Sensors(p)
        self.lag = p.motor_lag > 0.0
        self.reset()

    def reset(self, t0: float = 0.0) -> None:
        p = self.p
        self.t = t0
        self.state: BState = (p.x0, p.y0, p.theta0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self.tau: Tuple[float, float] = (0.0, 0.0)
        truth = self._truth()
        self.t_sample = t0
        self.y: Tuple[float, ...] = self.sensors.start(truth)

    def step(self, t: float, h: float, tau_R: float, tau_L: float) -> None:
        """Advance from t to t + h (s) with the commanded torques (N.m) held: RK4 with
        n_substeps; the motors apply them through tau_limit and motor_lag."""
        p = self.p
        lim = p.tau_limit
        u_r, u_l = saturate(tau_R, lim), saturate(tau_L, lim)
        tr, tl = self.tau if self.lag else (u_r, u_l)
        b = self.state
        s: TState = (b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7], b[8], b[9], tr, tl)
        n = p.n_substeps
        dt = h / n
        model = self.model
        for i in range(n):
            s = rk4_step(t + i * dt, s, dt, u_r, u_l, model)
        self.state = (s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8], s[9])
        self.tau = (s[10], s[11])
        self.t = t + h
        truth = self._truth()
        self.y, self.t_sample = self.sensors.sample(truth, self.t, self.t_sample, self.y)

    def _truth(self) -> Tuple[float, ...]:
        """True values now, in output_names order; accelerations with the torques applied
        over the last step (as the rolling plant)."""
        m = self.model
        x, y, th, pr, pl, wr, wl, u, v, w = self.state
        tr, tl = self.tau
        tdr, tdl = m.disturbance(self.t)
        ex = rhs((x, y, th, pr, pl, wr, wl, u, v, w, tr, tl), tdr, tdl, tr, tl, m)[1]
        u_dot, v_dot, w_dot, gxr, gyr, gxl, gyl, mu_r, mu_l = ex[0], ex[1], ex[2], ex[3], ex[4], ex[5], \
            ex[6], ex[7], ex[8]
        c, sn = math.cos(th), math.sin(th)
        r, b = m.r, m.b
        vxr, vxl = u + b * w, u - b * w
        return (x, y, th, pr, pl, wr, wl,
                u * c - v * sn, u * sn + v * c, w,
                u_dot * c - u * sn * w - v_dot * sn - v * c * w,
                u_dot * sn + u * c * w + v_dot * c - v * sn * w, w_dot,
                u, w, vxr - r * wr, vxl - r * wl, v, tdr, tdl, tr, tl, x, y, th,
                slip_ratio(vxr, r * wr), slip_ratio(vxl, r * wl),
                math.sqrt(gxr * gxr + gyr * gyr) / mu_r, math.sqrt(gxl * gxl + gyl * gyl) / mu_l)

    def outputs(self) -> Tuple[float, ...]:
        """Output values now, in output_names order (the first N_MEASURED as measured)."""
        return self.y

    def get_state(self):
        return {"t": self.t, "state": list(self.state), "tau": list(self.tau), "t_sample": self.t_sample,
                "y": list(self.y), "sensors": self.sensors.get_state()}

    def set_state(self, st) -> None:
        self.t = float(st["t"])
        x, y, th, pr, pl, wr, wl, u, v, w = (float(q) for q in st["state"])
        self.state = (x, y, th, pr, pl, wr, wl, u, v, w)
        tau_R, tau_L = (float(q) for q in st["tau"])
        self.tau = (tau_R, tau_L)
        self.t_sample = float(st.get("t_sample", self.t))
        if "sensors" in st:
            self.sensors.set_state(st["sensors"])
        if "y" in st:
            self.y = tuple(float(q) for q in st["y"])
        else:
            truth = self._truth()
            self.y = self.sensors.start(truth)
