"""The plant's output names, units and meanings, in the order of Plant.outputs().

The first N_MEASURED go through plant/sensors.py; the rest are the truth.  The tyre plant
(tyre_model = 1) appends TYRE_OUTPUT_NAMES; the plant FMU declares all of them (the rolling
plant reports 0 for the tyre outputs there).
"""
from __future__ import annotations

# Order of Plant.outputs(); the FMU, the controllers' inputs and the recordings use these names.
OUTPUT_NAMES = (
    "x", "y", "theta", "phi_R", "phi_L", "phi_dot_R", "phi_dot_L",
    "x_dot", "y_dot", "theta_dot", "x_ddot", "y_ddot", "theta_ddot",
    "v", "omega",
    "gamma_dot_R", "gamma_dot_L", "eta_dot", "tau_d_R", "tau_d_L",
    "tau_applied_R", "tau_applied_L", "x_true", "y_true", "theta_true",
)
# The measured outputs (the first 15) go through plant/sensors.py; the rest are the truth.
N_MEASURED = 15
OUTPUT_UNITS = (
    "m", "m", "rad", "rad", "rad", "rad/s", "rad/s",
    "m/s", "m/s", "rad/s", "m/s2", "m/s2", "rad/s2",
    "m/s", "rad/s",
    "m/s", "m/s", "m/s", "N.m", "N.m",
    "N.m", "N.m", "m", "m", "rad",
)
OUTPUT_DOCS = (
    "x of the axle centre M, world frame", "y of the axle centre M, world frame", "heading",
    "right wheel angle", "left wheel angle", "right wheel speed", "left wheel speed",
    "world-frame velocity of M, x", "world-frame velocity of M, y", "yaw rate",
    "world-frame acceleration of M, x", "world-frame acceleration of M, y", "yaw acceleration",
    "forward speed of M including slip, eq (1)", "yaw rate including slip, eq (1)",
    "longitudinal slip rate acting on the right wheel, eq (28)",
    "longitudinal slip rate acting on the left wheel, eq (28)",
    "lateral slip rate acting along the axle, eq (28)",
    "input disturbance torque acting on the right wheel, eq (27)",
    "input disturbance torque acting on the left wheel, eq (27)",
    "torque the right motor applies (after tau_limit and motor_lag)",
    "torque the left motor applies (after tau_limit and motor_lag)",
    "true x of M (x is what the pose sensor reports)",
    "true y of M (y is what the pose sensor reports)",
    "true heading (theta is what the heading sensor reports)",
)

# The tyre plant's outputs, after the truth above (plant/tyre_plant.py)
TYRE_OUTPUT_NAMES = ("slip_ratio_R", "slip_ratio_L", "grip_use_R", "grip_use_L")
TYRE_OUTPUT_UNITS = ("1", "1", "1", "1")
TYRE_OUTPUT_DOCS = (
    "longitudinal slip ratio of the right tyre, (r phi_dot_R - V) / max(|r phi_dot_R|, |V|, 0.05 m/s), "
    "V the forward speed of its wheel centre; 0 for rolling wheels",
    "longitudinal slip ratio of the left tyre (as slip_ratio_R); 0 for rolling wheels",
    "share of its grip the right tyre uses, |F| / (mu N); 0 for rolling wheels",
    "share of its grip the left tyre uses, |F| / (mu N); 0 for rolling wheels",
)
