"""The plant's parameters: the true robot (plant/robot.py), its disturbances (27)-(28), its
initial pose, its integrator and the lab's actuators and sensors, declared once with param().
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from plant.params import interpreted, param
from plant.robot import WmrParams

ONSET_DROP = 0
ONSET_IMPULSE = 1
ONSET_SMOOTH = 2

TYRE_ROLLING = 0
TYRE_BRUSH = 1


@interpreted
@dataclass(frozen=True)
class PlantParams(WmrParams):
    """The true robot, its disturbances, its initial pose and its integrator."""

    x0: float = param(5.0, "m", "initial x of M (paper case 1)")
    y0: float = param(-3.2, "m", "initial y of M (paper case 1)")
    theta0: float = param(math.pi / 2, "rad", "initial heading (paper case 1)")
    dist_on: int = param(1, "1", "input disturbance (27): 1 on, 0 off", choices={0: "off", 1: "on"})
    dist_t_on: float = param(0.0, "s", "time the input disturbance starts")
    dist_bias_R: float = param(2.0, "N.m", "constant part of tau_d on the right wheel, eq (27)")
    dist_bias_L: float = param(1.0, "N.m", "constant part of tau_d on the left wheel, eq (27)")
    dist_amp_R: float = param(1.0, "N.m", "amplitude of the sine on the right wheel, eq (27)")
    dist_amp_L: float = param(1.0, "N.m", "amplitude of the cosine on the left wheel, eq (27)")
    dist_freq: float = param(0.1, "rad/s", "angular frequency of tau_d, eq (27)")
    slip_on: int = param(1, "1", "wheel slips (28): 1 on, 0 off", choices={0: "off", 1: "on"})
    slip_t_on: float = param(2.0, "s", "onset time of the slips, eq (28) (notes item 8)")
    slip_amp_R: float = param(0.3, "m/s", "amplitude of gamma_dot_R = A sin(w t), eq (28)")
    slip_amp_L: float = param(0.3, "m/s", "amplitude of gamma_dot_L = A cos(w t), eq (28)")
    slip_freq: float = param(2.0, "rad/s", "angular frequency w of the longitudinal slips, eq (28)")
    eta_dot_slip: float = param(0.2, "m/s", "lateral slip rate eta_dot after onset, eq (28)")
    slip_onset: int = param(ONSET_DROP, "1",
                            "slip onset (notes item 7): 0 drop the Dirac, 1 momentum jump, 2 smooth ramp",
                            choices={0: "drop", 1: "impulse", 2: "smooth"})
    slip_ramp_time: float = param(0.05, "s", "ramp length when slip_onset = 2", lo=0.0, lo_open=True)
    n_substeps: int = param(1, "1", "RK4 substeps per communication step",
                            lo=1, hi=100000, integer=True)
    # --- the lab: actuators and sensors (plant/sensors.py); all off by default --------------
    tau_limit: float = param(0.0, "N.m", "limit of the applied torque per wheel; 0 = no limit", lo=0.0)
    motor_lag: float = param(0.0, "s", "time constant of the lag from commanded to applied torque; 0 = none",
                             lo=0.0)
    noise_seed: int = param(0, "1", "seed of the sensor noise (deterministic per seed)",
                            lo=0, hi=2 ** 31 - 1, integer=True)
    sigma_pose: float = param(0.0, "m", "standard deviation of the noise on the measured x, y", lo=0.0)
    sigma_theta: float = param(0.0, "rad", "standard deviation of the noise on the measured theta", lo=0.0)
    sigma_vel: float = param(0.0, "m/s", "standard deviation of the noise on x_dot, y_dot, v", lo=0.0)
    sigma_omega: float = param(0.0, "rad/s", "standard deviation of the noise on theta_dot, omega", lo=0.0)
    sigma_acc: float = param(0.0, "m/s2", "standard deviation of the noise on x_ddot, y_ddot (m/s2), "
                             "theta_ddot (rad/s2)", lo=0.0)
    encoder_cpr: int = param(0, "1", "encoder counts per wheel revolution; 0 = ideal wheel angles and speeds",
                             lo=0, hi=10 ** 9, integer=True)
    sensor_period: float = param(0.0, "s", "sample period of the sensors, which hold their values in "
                                 "between; 0 = every communication step", lo=0.0)
    # --- the tyre plant (plant/tyre*.py); off by default: the paper's rolling wheels ---------
    tyre_model: int = param(TYRE_ROLLING, "1",
                            "wheel-floor contact: 0 rolling wheels with the slips (28) (the paper), 1 tyres "
                            "with a friction-limited brush law (slip_on and the slips (28) then unused)",
                            choices={0: "rolling (paper)", 1: "brush tyres"})
    mu_R: float = param(0.9, "1", "friction coefficient of the right tyre on the floor", lo=0.0, lo_open=True)
    mu_L: float = param(0.9, "1", "friction coefficient of the left tyre on the floor", lo=0.0, lo_open=True)
    patch_mu: float = param(0.15, "1", "friction coefficient of either tyre on the floor patch", lo=0.0,
                            lo_open=True)
    patch_x_min: float = param(0.0, "m", "floor patch, world x from (no patch when patch_x_min >= patch_x_max)")
    patch_x_max: float = param(0.0, "m", "floor patch, world x to")
    patch_y_min: float = param(0.0, "m", "floor patch, world y from")
    patch_y_max: float = param(0.0, "m", "floor patch, world y to")
    slope: float = param(0.0, "rad", "inclination of the floor plane (x, y are coordinates in that plane)",
                         lo=0.0, hi=0.5)
    slope_dir: float = param(0.0, "rad", "world-frame direction in the floor plane towards which it falls")
    caster_x: float = param(0.5, "m", "distance from M forward to the caster's floor contact (frictionless "
                            "swivel caster); sets the normal loads with a and the masses", lo=0.0, lo_open=True)
    h_G: float = param(0.15, "m", "height of the centre of mass above the floor (load transfer)", lo=0.0)
    tyre_c_slip: float = param(10.0, "1", "slip stiffness of a tyre per newton of normal load (brush C/N, "
                               "longitudinal and lateral alike)", lo=0.0, lo_open=True)
    tyre_v_reg: float = param(0.2, "m/s", "rolling speed below which the slip is taken over this speed "
                              "(regularises the tyre law near standstill)", lo=0.0, lo_open=True)

    def check(self) -> None:
        WmrParams.check(self)
        if self.tyre_model == TYRE_BRUSH:
            x_c = self.m_G * self.a / (self.m_G + 2.0 * self.m_w)
            if not self.caster_x > x_c:
                raise ValueError(
                    f"{type(self).__name__}: caster_x = {self.caster_x!r} m must lie ahead of the centre of "
                    f"mass ({x_c:.6g} m ahead of M), or the robot tips over backwards")
