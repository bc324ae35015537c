"""Parameters of the MuJoCo plant: numbers (MujocoParams) and the MJCF's names (MjcfNames).

The start pose, the disturbance (27), the tyres' friction and the floor (patch, slope), the
lab's actuators and sensors are the fields of plant/wmr.py PlantParams of the same name,
declared there once and copied here with their unit, meaning and range (``_same``): a
scenario's [plant] table means the same on both plants.  The rigid body comes from the MJCF.
"""
from __future__ import annotations

from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path
from typing import Tuple

from plant.params import Params, interpreted, param
from plant.wmr import PlantParams

MODEL_DIR = Path(__file__).resolve().parent / "models"
DEFAULT_MJCF = MODEL_DIR / "paper_robot" / "scene.xml"   # the shipped paper robot on a flat floor
DEFAULT_MJCF_NAME = "paper_robot/scene.xml"              # its name under models/ (and in the FMU)

# PlantParams fields the MuJoCo plant has too, with the same meaning
SHARED = ("x0", "y0", "theta0", "mu_R", "mu_L", "patch_mu", "patch_x_min", "patch_x_max", "patch_y_min",
          "patch_y_max", "slope", "slope_dir",
          "dist_on", "dist_t_on", "dist_bias_R", "dist_bias_L", "dist_amp_R", "dist_amp_L", "dist_freq",
          "tau_limit", "motor_lag", "noise_seed", "sigma_pose", "sigma_theta", "sigma_vel", "sigma_omega",
          "sigma_acc", "encoder_cpr", "sensor_period")
_PLANT_FIELDS = {f.name: f for f in fields(PlantParams)}


def _same(name: str, default=MISSING):
    """A field declared as PlantParams declares ``name`` (its default unless given)."""
    f = _PLANT_FIELDS[name]
    m = f.metadata
    return param(f.default if default is MISSING else default, m["unit"], m["doc"], lo=m["lo"], hi=m["hi"],
                 lo_open=m["lo_open"], hi_open=m["hi_open"], choices=m["choices"], integer=m["integer"])


@interpreted
@dataclass(frozen=True)
class MujocoParams(Params):
    """The MuJoCo plant: start pose, tyres and floor, physics step, disturbance, lab sensors."""

    x0: float = _same("x0")
    y0: float = _same("y0")
    theta0: float = _same("theta0")
    # --- tyres and floor, as the tyre plant of WmrPlant (issue 32) has them ---------------
    mu_R: float = _same("mu_R")
    mu_L: float = _same("mu_L")
    patch_mu: float = _same("patch_mu")
    patch_x_min: float = _same("patch_x_min")
    patch_x_max: float = _same("patch_x_max")
    patch_y_min: float = _same("patch_y_min")
    patch_y_max: float = _same("patch_y_max")
    slope: float = _same("slope")
    slope_dir: float = _same("slope_dir")
    # --- the physics engine ----------------------------------------------------------------
    physics_step: float = param(5e-4, "s", "longest MuJoCo time step; a communication step is cut into "
                                "equal steps no longer than this (docs/mujoco.md)", lo=0.0, hi=0.1,
                                lo_open=True)
    n_substeps: int = param(0, "1", "MuJoCo steps per communication step; 0 = as few as physics_step "
                            "allows", lo=0, hi=100000, integer=True)
    # --- the disturbance (27) and the lab's actuators and sensors, as in WmrPlant ------------
    dist_on: int = _same("dist_on")
    dist_t_on: float = _same("dist_t_on")
    dist_bias_R: float = _same("dist_bias_R")
    dist_bias_L: float = _same("dist_bias_L")
    dist_amp_R: float = _same("dist_amp_R")
    dist_amp_L: float = _same("dist_amp_L")
    dist_freq: float = _same("dist_freq")
    tau_limit: float = _same("tau_limit")
    motor_lag: float = _same("motor_lag")
    noise_seed: int = _same("noise_seed")
    sigma_pose: float = _same("sigma_pose")
    sigma_theta: float = _same("sigma_theta")
    sigma_vel: float = _same("sigma_vel")
    sigma_omega: float = _same("sigma_omega")
    sigma_acc: float = _same("sigma_acc")
    encoder_cpr: int = _same("encoder_cpr")
    sensor_period: float = _same("sensor_period")

    @property
    def has_patch(self) -> bool:
        return self.patch_x_min < self.patch_x_max      # as the tyre plant: y bounds it at run time

    def disturbance_params(self) -> PlantParams:
        """A PlantParams with this disturbance (27) and nothing else: its WmrModel computes tau_d."""
        return PlantParams(slip_on=0, **{n: getattr(self, n) for n in SHARED if n.startswith("dist_")})


def text(default: str, doc: str):
    """Declare a String parameter (an FMU String variable, a scenario's text value)."""
    return field(default=default, metadata={"unit": "", "doc": doc})


@dataclass(frozen=True)
class MjcfNames:
    """Which MJCF the MuJoCo plant loads and the names of the parts it drives and reads."""

    mjcf: str = text("", "MJCF file of the robot and its floor; empty = the shipped paper robot "
                         f"({DEFAULT_MJCF_NAME}); a relative name is looked up in the FMU's resources "
                         "first, then the working directory")
    base_body: str = text("base", "the robot's body with the free joint; its x axis is the heading")
    wheel_R_joint: str = text("wheel_R", "hinge joint of the right wheel (right of the heading)")
    wheel_L_joint: str = text("wheel_L", "hinge joint of the left wheel")
    motor_R: str = text("motor_R", "torque motor (<motor>) on the right wheel joint")
    motor_L: str = text("motor_L", "torque motor (<motor>) on the left wheel joint")

    @classmethod
    def describe(cls) -> Tuple[Tuple[str, str, str], ...]:
        """(name, default, doc) of every field, in declaration order."""
        return tuple((f.name, f.default, f.metadata["doc"]) for f in fields(cls))

    @classmethod
    def from_dict(cls, values) -> "MjcfNames":
        known = {f.name for f in fields(cls)}
        bad = [k for k in values if k not in known]
        if bad:
            raise ValueError(f"MjcfNames: unknown name {', '.join(map(repr, bad))}; known: {', '.join(sorted(known))}")
        for k, v in values.items():
            if not isinstance(v, str):
                raise ValueError(f"MjcfNames: {k} = {v!r} must be a text")
        return cls(**values)
