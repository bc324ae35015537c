"""The lab's actuators: the torque limit and the motor lag (plant/sensors.py has the sensors).

The commanded torque is first saturated to +-tau_limit, then passes a first-order lag of time
constant motor_lag, integrated with the body: the applied torque never exceeds the limit and
the lag cannot wind up.  Both are off by default (docs/lab-conditions.md).
Plain floats and ``math`` only: this code runs inside the plant FMU at every step.
"""
from __future__ import annotations

from typing import Tuple

from plant.body import WmrModel, _body, derivatives
from plant.plant_params import PlantParams


def saturate(u: float, limit: float) -> float:
    """u clamped to +-limit (N.m); limit 0 means no limit."""
    if limit <= 0.0:
        return u
    return -limit if u < -limit else (limit if u > limit else u)


def lag_derivatives(t: float, s: Tuple[float, ...], u_R: float, u_L: float, model: WmrModel,
                    p: PlantParams) -> Tuple[float, ...]:
    """The body of eqs (1)-(3) driven by the lag states s[7:9], the applied torques (N.m),
    which follow the saturated commands u with time constant motor_lag."""
    ds = derivatives(t, _body(s), s[7], s[8], model, p)[0]
    T = p.motor_lag
    return ds + ((u_R - s[7]) / T, (u_L - s[8]) / T)


def rk4_lag_step(t: float, s: Tuple[float, ...], dt: float, u_R: float, u_L: float, model: WmrModel,
                 p: PlantParams) -> Tuple[float, ...]:
    """One RK4 step of the body with the motor lag states appended (9 states)."""
    k1 = lag_derivatives(t, s, u_R, u_L, model, p)
    h2 = 0.5 * dt
    k2 = lag_derivatives(t + h2, tuple(si + h2 * ki for si, ki in zip(s, k1)), u_R, u_L, model, p)
    k3 = lag_derivatives(t + h2, tuple(si + h2 * ki for si, ki in zip(s, k2)), u_R, u_L, model, p)
    k4 = lag_derivatives(t + dt, tuple(si + dt * ki for si, ki in zip(s, k3)), u_R, u_L, model, p)
    w = dt / 6.0
    return tuple(si + w * (a + 2.0 * b_ + 2.0 * c + d)
                 for si, a, b_, c, d in zip(s, k1, k2, k3, k4))
