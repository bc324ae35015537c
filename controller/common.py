"""What both controllers share: the measurement they read and small helpers."""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple, Tuple

from controller.reference import CIRCLE, TRAJECTORY_NAMES
from plant.params import interpreted, param
from plant.robot import WmrParams



class Measurement(NamedTuple):
    """The plant outputs a controller reads, by the plant's names (plant/wmr.py OUTPUT_NAMES).

    Declared with types so that a compiled law (fmu_src/compile.py) reads them as C doubles."""

    x: float
    y: float
    theta: float
    x_dot: float
    y_dot: float
    theta_dot: float
    x_ddot: float
    y_ddot: float
    theta_ddot: float
    phi_dot_R: float
    phi_dot_L: float


MEAS_NAMES = Measurement._fields

# Reference inputs used when the controller's trajectory parameter is 0 (FROM_INPUTS): the
# position and its first three derivatives, then the heading and its first two derivatives
# (read only with ref_heading = 1; the ReferenceGenerator FMU outputs all of them by these names).
REF_NAMES = ("x_ref", "y_ref", "x_ref_dot", "y_ref_dot", "x_ref_ddot", "y_ref_ddot",
             "x_ref_dddot", "y_ref_dddot", "theta_ref", "theta_ref_dot", "theta_ref_ddot")
REF_UNITS = ("m", "m", "m/s", "m/s", "m/s2", "m/s2", "m/s3", "m/s3", "rad", "rad/s", "rad/s2")
N_REF_POSITION = 8   # x_ref .. y_ref_dddot
HEADING_FROM_DERIVATIVES = 0
HEADING_FROM_INPUTS = 1


@interpreted
@dataclass(frozen=True)
class ControllerParams(WmrParams):
    """What every controller has: its nominal robot model (WmrParams) and its reference."""

    trajectory: int = param(CIRCLE, "1", "reference: 0 = the x_ref.. inputs, or a built-in curve",
                            choices=TRAJECTORY_NAMES)
    ref_heading: int = param(HEADING_FROM_DERIVATIVES, "1",
                             "reference heading (trajectory = 0): 0 = from x_ref_dot.. (undefined at "
                             "rest), 1 = the theta_ref inputs (paths that stop or turn on the spot)",
                             choices={0: "derivatives", 1: "inputs"})


def reference_inputs(p: ControllerParams, values):
    """The reference sample a law reads from the reference inputs (REF_NAMES order): the first
    8 (position and derivatives), or all 11 with the heading when p.ref_heading = 1."""
    return tuple(values[:N_REF_POSITION] if p.ref_heading == HEADING_FROM_DERIVATIVES else values[:11])


def float_pair(values) -> Tuple[float, float]:
    """Two floats of a saved state, as a pair of fixed length (a compiled law keeps C doubles)."""
    a, b = values
    return float(a), float(b)


def sgn(v: float) -> float:
    """Sign with sgn(0) = 0, as in eq (22)."""
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


def saturate(tau: Tuple[float, float], tau_max: float) -> Tuple[float, float]:
    """Clamp each wheel torque to +-tau_max (N.m); tau_max = 0 means no limit."""
    if tau_max <= 0.0:
        return tau
    return (min(max(tau[0], -tau_max), tau_max), min(max(tau[1], -tau_max), tau_max))


def tracking_error(m: Measurement, ref: Tuple[float, ...]) -> Tuple[float, float]:
    """e at M in the world frame: reference minus M (m)."""
    return ref[0] - m.x, ref[1] - m.y
