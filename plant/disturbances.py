"""The input disturbance (27) and the wheel slips (28) of the paper, as functions of time.

Plain floats and ``math`` only: this code runs inside the plant FMU at every step.
"""
from __future__ import annotations

import math
from typing import Tuple

from plant.plant_params import ONSET_SMOOTH, PlantParams

Pair = Tuple[float, float]
Slips = Tuple[float, float, float, float, float, float]

# Event times (slip onset, disturbance start) hold within EVENT_TOL s per s (docs/paper-notes.md):
# a host clock that sums its steps (1.9999999999998905 for 2.0) switches as an exact one does.
EVENT_TOL = 1e-9


def event_tol(t_event: float) -> float:
    """The tolerance (s) within which a time counts as the event time t_event (s)."""
    return EVENT_TOL * max(1.0, abs(t_event))


class Disturbances:
    """The constants of the disturbance (27) and the slips (28) of one parameter set, kept as
    plain floats (C doubles when compiled)."""

    __slots__ = ("dist_on", "dist_t_on", "dist_bias_R", "dist_bias_L", "dist_amp_R", "dist_amp_L",
                 "dist_freq", "slip_on", "slip_t_on", "slip_amp_R", "slip_amp_L", "slip_freq",
                 "eta_dot_slip", "slip_smooth", "slip_ramp_time", "dist_t_switch", "slip_t_switch",
                 "slip_t_due")

    def __init__(self, p: PlantParams):
        self.dist_on: bool = bool(p.dist_on)
        self.dist_t_on: float = p.dist_t_on
        self.dist_bias_R: float = p.dist_bias_R
        self.dist_bias_L: float = p.dist_bias_L
        self.dist_amp_R: float = p.dist_amp_R
        self.dist_amp_L: float = p.dist_amp_L
        self.dist_freq: float = p.dist_freq
        self.slip_on: bool = bool(p.slip_on)
        self.slip_t_on: float = p.slip_t_on
        self.slip_amp_R: float = p.slip_amp_R
        self.slip_amp_L: float = p.slip_amp_L
        self.slip_freq: float = p.slip_freq
        self.eta_dot_slip: float = p.eta_dot_slip
        self.slip_smooth: bool = p.slip_onset == ONSET_SMOOTH
        self.slip_ramp_time: float = p.slip_ramp_time
        # on from t_on - tol; the onset impulse in the first substep ending after t_on + tol
        self.dist_t_switch: float = p.dist_t_on - event_tol(p.dist_t_on)
        self.slip_t_switch: float = p.slip_t_on - event_tol(p.slip_t_on)
        self.slip_t_due: float = p.slip_t_on + event_tol(p.slip_t_on)

    def disturbance(self, t: float) -> Pair:
        """Input disturbance tau_d of eq (27), N.m."""
        if not self.dist_on or t < self.dist_t_switch:
            return 0.0, 0.0
        w = self.dist_freq * t
        return self.dist_bias_R + self.dist_amp_R * math.sin(w), self.dist_bias_L + self.dist_amp_L * math.cos(w)

    def slips(self, t: float) -> Slips:
        """Slip rates and their derivatives, eq (28) and notes item 7.

        Returns (gamma_dot_R, gamma_dot_L, eta_dot) in m/s and
        (gamma_ddot_R, gamma_ddot_L, eta_ddot) in m/s2.
        """
        if not self.slip_on or t < self.slip_t_switch:
            return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        w = self.slip_freq
        sw, cw = math.sin(w * t), math.cos(w * t)
        gr, gl, eta = self.slip_amp_R * sw, self.slip_amp_L * cw, self.eta_dot_slip
        grd, gld = self.slip_amp_R * w * cw, -self.slip_amp_L * w * sw
        if self.slip_smooth:
            u = (t - self.slip_t_on) / self.slip_ramp_time
            if u < 1.0:
                # C1 smoothstep: the Dirac of the step becomes a finite pulse of the same area
                sig = u * u * (3.0 - 2.0 * u)
                sig_dot = 6.0 * u * (1.0 - u) / self.slip_ramp_time
                return (sig * gr, sig * gl, sig * eta,
                        sig * grd + sig_dot * gr, sig * gld + sig_dot * gl, sig_dot * eta)
        return gr, gl, eta, grd, gld, 0.0


def disturbance(t: float, p: PlantParams) -> Pair:
    """Input disturbance tau_d of eq (27) of a parameter set, N.m (Disturbances.disturbance)."""
    return Disturbances(p).disturbance(t)


def slips(t: float, p: PlantParams) -> Slips:
    """Slip rates and their derivatives of eq (28) of a parameter set (Disturbances.slips)."""
    return Disturbances(p).slips(t)
