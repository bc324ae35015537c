"""The ASMC's parameters: its gains and observer (eqs (16)-(22)), the options beyond the paper
and the estimator's (controller/estimator.py); the defaults are the paper's law.

Every option is chosen once, when the law is made (controller/asmc.py picks its parts).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

from controller.common import ControllerParams
from controller.estimator import EstimatorParams
from controller.traction import SurfaceParams
from plant.params import interpreted, param

DERIV_SENSORS = 0
DERIV_FILTER = 1
XI2_INIT_LAMBDA = 0
XI2_INIT_ZERO = 1
SWITCH_EXPLICIT = 0
SWITCH_IMPLICIT = 1
ACCEL_SENSORS = 0
ACCEL_ESO = 1
ESTIMATOR_OFF = 0
ESTIMATOR_KALMAN = 1
ESTIMATOR_KALMAN_D1 = 2

# Fixed-length tuples of floats: a compiled law (fmu_src/compile.py) keeps them as C doubles.
Pair = Tuple[float, float]
Quad = Tuple[float, float, float, float]


@interpreted
@dataclass(frozen=True)
class AsmcGains(ControllerParams):
    """Gains of the ASMC and its observer; the inherited fields are its nominal model and reference."""

    d: float = param(0.1, "m", "distance of the control point P ahead of the axle (notes item 9)",
                     lo=0.0, lo_open=True)
    lam: float = param(10.0, "1/s", "lambda of x2 = x1_dot + lambda x1, eq (8)", lo=0.0, lo_open=True)
    k1: float = param(10.0, "1/s2", "sliding-surface gain k1, eq (19)", lo=0.0, lo_open=True)
    k2: float = param(10.0, "1/s", "sliding-surface gain k2, eq (19)", lo=0.0, lo_open=True)
    k3: float = param(485.0, "m/s3", "reaching gain k3, eq (22) (notes item 17)", lo=0.0)
    alpha: float = param(100.0, "1/s", "tau2 filter pole alpha, eq (22)", lo=0.0, lo_open=True)
    mu: float = param(10.0, "m/s3", "reaching gain mu, eq (22)", lo=0.0)
    eps: float = param(5.0, "m/s3", "reaching gain epsilon, eq (22)", lo=0.0)
    a1: float = param(200.0, "1/s", "observer gain a1, eq (16) (notes item 13)", lo=0.0, lo_open=True)
    a2: float = param(1.0e4, "m/s2", "observer gain a2, eq (16) (notes item 13)", lo=0.0, lo_open=True)
    b_obs: float = param(1.0, "1/m", "observer tanh slope b, eq (16) (notes item 13)",
                         lo=0.0, lo_open=True)
    xi2_init: int = param(XI2_INIT_LAMBDA, "1",
                          "xi2(0): 0 = -lambda x1(0) (notes item 12), 1 = 0 (diverges in the paper form)",
                          choices={0: "-lambda x1(0)", 1: "zero"})
    deriv_source: int = param(DERIV_SENSORS, "1",
                              "x2 and x2_dot from: 0 velocity/acceleration sensors, 1 filtered pose derivative",
                              choices={0: "sensors", 1: "filtered derivative"})
    t_filter: float = param(0.005, "s", "time constant of the derivative filter (deriv_source = 1)",
                            lo=0.0, lo_open=True)
    tau_max: float = param(0.0, "N.m", "torque limit per wheel; 0 = no limit (as in the paper)", lo=0.0)
    # --- beyond the paper (docs/paper-notes.md, "Beyond the paper"); the defaults are the paper's law
    switching: int = param(SWITCH_EXPLICIT, "1",
                           "sgn of eq (22): 0 held over the period (paper), 1 implicit (backward Euler)",
                           choices={0: "explicit", 1: "implicit"})
    obs_ramp: int = param(0, "1",
                          "observer (16) over the period: 0 x1, x2 held (paper), 1 moving with their slopes",
                          choices={0: "held", 1: "ramp"})
    accel_source: int = param(ACCEL_SENSORS, "1",
                              "x2_dot from: 0 acceleration sensors (paper), 1 extended state observer "
                              "on the applied torque (reads no acceleration)",
                              choices={0: "sensors", 1: "ESO"})
    eso_bw: float = param(100.0, "rad/s", "bandwidth (double pole) of the ESO (accel_source = 1)",
                          lo=0.0, hi=1.0e4, lo_open=True)
    x2_source: int = param(0, "1",
                           "x2 the law acts on: 0 measured (paper), 1 the ESO's estimate, filtered by "
                           "the model (accel_source = 1)", choices={0: "measured", 1: "ESO"})
    model_terms: int = param(0, "1",
                             "known terms in tau1: 0 the paper's P x2 (the rest lumped into D2), "
                             "1 the full rigid-body terms of x2_dot (reference, lambda x1_dot, h_dot, B)",
                             choices={0: "paper P x2", 1: "rigid body"})
    t_pose_filter: float = param(0.0, "s",
                                 "time constant of the predictor-corrector filter of the measured "
                                 "position of P; 0 = none", lo=0.0, hi=10.0)
    tau_rate_max: float = param(0.0, "N.m/s", "slew-rate limit of each wheel torque; 0 = none", lo=0.0)
    anti_windup: int = param(0, "1",
                             "under torque limits: 0 none (paper), 1 tau2 tracks what the limited "
                             "torque achieves (back-calculation)", choices={0: "off", 1: "back-calculation"})


@interpreted
@dataclass(frozen=True)
class AsmcParams(SurfaceParams, EstimatorParams, AsmcGains):
    """Gains of the ASMC, its observer, its estimator and its traction keeping; the inherited
    fields are its nominal model and reference.  The estimator's fields follow the gains, the
    traction keeping's (controller/traction.py) follow those (field order = FMU variables)."""

    estimator: int = param(ESTIMATOR_OFF, "1",
                           "state and disturbance of P from: 0 the options above (paper), 1 a Kalman "
                           "filter of pose, velocity, gyro and accelerometer on the applied torque "
                           "(controller/estimator.py; replaces deriv_source, accel_source, x2_source, "
                           "t_pose_filter), observer (16) on its x1, x2; 2 the same filter, D1 = -lambda x1 "
                           "of its x1 in place of observer (16)",
                           choices={0: "off", 1: "Kalman + observer (16)", 2: "Kalman, D1 from it"})
    motor_lag: float = param(0.0, "s", "time constant of the motors' first-order lag as the controller "
                             "knows it (estimator = 1); 0 = none", lo=0.0, hi=10.0)
    lag_target: float = param(0.0, "s", "time constant the lead term gives the lagged torque "
                              "(estimator = 1, motor_lag > 0); 0 = the desired torque at the period's end",
                              lo=0.0, hi=10.0)
