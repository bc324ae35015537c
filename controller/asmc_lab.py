"""The ASMC with the defaults for a real robot: the lab set (docs/your-robot.md).

The law is controller/asmc.py's, unchanged; only the defaults differ from the paper's:
implicit switching (Acary and Brogliato 2010), the Kalman estimator of P with D1 from it
(``estimator = 2``, docs/estimator.md), the rigid-body terms in tau1 (``model_terms = 1``)
and back-calculation anti-windup under the motors' limit ``tau_max``, with the estimator
told a lab robot's sensors (``sigma_*``) and the disturbance's process noise ``q_dist``.
AsmcLabParams' defaults are the one source of the lab set: ``lab_set()`` gives it by name, the
``[asmc]`` tables of the lab scenarios (cosim/scenarios/lab-*.toml) list it (tests/test_asmc_lab.py
derives each table from it), and benchmarks/estimator_targets.py and
cosim/report/baselines_runs.py take their ``ESTIMATOR_SET`` from ``lab_set(ESTIMATOR_FIELDS)``.

A user sets the nominal model to their robot (the WmrParams fields m_G, m_w, I_w, I_D,
I_G, r, b, a), ``tau_max`` to their motors' limit and ``sigma_*`` to their sensors.  The
gains stay: they act on P's acceleration (m/s2), and the law turns that into torque through
the nominal M (tau = M h^-1 (tau1 + tau2), eq (23) with notes item 16).
Plain floats: this runs inside the controller FMU.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from controller.asmc import ESTIMATOR_KALMAN_D1, SWITCH_IMPLICIT, AsmcParams
from plant.params import interpreted

# The lab robot's motors (plant.tau_limit of cosim/scenarios/lab-*.toml): a placeholder
# for the user's own motors' limit at the wheel.
LAB_TAU_MAX = 20.0


def relabel(name: str, default, note: str = ""):
    """AsmcParams' field ``name`` (unit, range, meaning) with another default; ``note`` is
    appended to its meaning."""
    meta = dict(AsmcParams.__dataclass_fields__[name].metadata)
    if note:
        meta["doc"] = f"{meta['doc']}; {note}"
    return field(default=default, metadata=meta)


@interpreted
@dataclass(frozen=True)
class AsmcLabParams(AsmcParams):
    """AsmcParams with the lab set as defaults; the fields (FMU variables) are AsmcParams', in
    its order."""

    tau_max: float = relabel("tau_max", LAB_TAU_MAX, "set it to your motors' limit at the wheel "
                             "(default the lab robot's 20 N.m)")
    switching: int = relabel("switching", SWITCH_IMPLICIT)
    model_terms: int = relabel("model_terms", 1)
    anti_windup: int = relabel("anti_windup", 1)
    sigma_pose: float = relabel("sigma_pose", 0.002, "set it to your sensor's")
    sigma_theta: float = relabel("sigma_theta", 0.002, "set it to your sensor's")
    sigma_vel: float = relabel("sigma_vel", 0.02, "set it to your sensor's")
    sigma_omega: float = relabel("sigma_omega", 0.01, "set it to your sensor's")
    sigma_acc: float = relabel("sigma_acc", 0.2, "set it to your sensor's")
    q_dist: float = relabel("q_dist", 0.03)
    estimator: int = relabel("estimator", ESTIMATOR_KALMAN_D1)


# The fields the lab set fixes: where it differs from the paper's law, and the estimator's
# sensor and process-noise values even where they equal AsmcParams' (lab-route's [asmc] lists them).
LAB_FIELDS = ("switching", "estimator", "model_terms", "anti_windup", "tau_max", "q_dist",
              "sigma_pose", "sigma_theta", "sigma_vel", "sigma_omega", "sigma_acc")


# LAB_FIELDS and the other knobs a user of the set sets to their robot, at the lab robot's value:
# the motors' lag, the disturbance model and the slew limit (lab-circle's [asmc] lists these too).
ESTIMATOR_FIELDS = ("switching", "estimator", "model_terms", "anti_windup", "tau_max", "motor_lag",
                    "dist_model", "q_dist", "tau_rate_max", "sigma_pose", "sigma_theta", "sigma_vel",
                    "sigma_omega", "sigma_acc")


def lab_set(names=LAB_FIELDS) -> dict:
    """The lab set by name (AsmcLabParams' defaults of ``names``): as an ``[asmc]`` table it gives
    AsmcController AsmcLabController's law."""
    p = AsmcLabParams()
    return {n: getattr(p, n) for n in names}
