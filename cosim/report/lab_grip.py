"""The grip rows of docs/lab-conditions.md (issue 32): every controller on the tyre scenarios.

Each scenario (cosim/scenarios/lab-grip.toml, lab-ice, lab-slope, lab-route-grip,
lab-lane-change-grip: the tyre plant, lab sensors at 200 Hz, 40 s, from its own start) runs
with every controller's table, through the FMUs as ``python cosim/run.py`` runs them; the
figures of issue 32's Done-when table come from the run's arrays (cosim/report/grip_figures.py).
"""
from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Optional

from cosim import scenarios as scn
from cosim.report.grip_figures import grip_figures

SCENARIOS = ("lab-grip", "lab-ice", "lab-slope", "lab-route-grip", "lab-lane-change-grip")
# (label, controller): each with its scenario table, the traction keeping it holds
VARIANTS = (("ASMC (lab set)", "asmc"), ("DOSM", "dosm"), ("CT-PID", "ctpid"), ("Kanayama-PI", "kanayama"))
ERR, RIPPLE = "max_error_after_10s_m", "torque_ripple_rms_after_4s_Nm"
# scenario -> [(figure key, bound, how it reads)], issue 32's Done-when table
TARGETS = {
    "lab-grip": [(ERR, 0.015, "err10 <= 0.015 m"), (RIPPLE, 1.0, "ripple <= 1 N.m"),
                 ("slip_share_after_4s", 0.02, "slip ratio > 0.2 in <= 2 % of the steps after 4 s")],
    "lab-ice": [("runaway_ratio", 2.0, "each wheel within 2x its ground speed from 1 s after the patch"),
                ("recovery_s", 3.0, "back within 2 cm within 3 s after the patch"),
                ("err10_outside_m", 0.03, "err10 outside the patch and those 3 s <= 0.03 m")],
    "lab-slope": [(ERR, 0.02, "err10 <= 0.02 m")],
    "lab-route-grip": [(ERR, 0.02, "err10 <= 0.02 m")],
    "lab-lane-change-grip": [(ERR, 0.02, "err10 <= 0.02 m")],
}
STEP = 1e-3


def job(name: str, label: str, controller: str, fmu_dir: Path, gains: Optional[Dict] = None,
        plant: str = "wmr") -> Dict:
    """One run's row: the run's metrics and the grip figures; ``gains`` over the controller's table;
    ``plant`` "wmr" (the tyre plant) or "mujoco" (as ``--plant mujoco``: its contacts replace the tyre law)."""
    import numpy as np
    from cosim.engine.metrics import true_error
    from cosim.engine.reference import sampler
    from cosim.engine.runner import run_one
    from controller.common import ControllerParams
    from cosim.engine.plants import apply_plant
    sc = scn.load(name)
    if plant != sc.plant_model:
        apply_plant([sc], plant)
    if gains:
        sc.per_controller[controller] = {**sc.per_controller.get(controller, {}), **gains}
    res = run_one(sc, controller, step=STEP, stop_time=sc.stop_time, fmu_dir=Path(fmu_dir), out_dir=None,
                  keep_arrays=True)
    row = res.as_json()
    row.update(curve=name, condition="on tyres", plant=plant, variant=label, controller_period_s=sc.controller_period or STEP,
               kind="grip")
    arrays = getattr(res, "arrays", None)
    if res.status == "ok" and arrays is not None:
        traj = int(sc.controller_params(controller).get("trajectory", ControllerParams().trajectory))
        fn = sampler(traj, sc.reference_path())
        e_x, e_y = true_error(arrays["time"], arrays["x_true"], arrays["y_true"], fn)
        plant = sc.plant
        row.update(grip_figures(arrays, plant, np.hypot(e_x, e_y), r=float(plant.get("r", 0.15)),
                                b=float(plant.get("b", 0.3))))
    return row


def jobs() -> List[tuple]:
    return [(name, label, ctrl) for name in SCENARIOS for label, ctrl in VARIANTS]


def _fmt(v) -> str:
    if v is None:
        return "never"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def section(rows: List[Dict]) -> List[str]:
    """The document's grip section: the targets, then every figure of every run."""
    grip = [r for r in rows if r.get("kind") == "grip"]
    if not grip:
        return []
    by = {(r["curve"], r["variant"]): r for r in grip}
    labels = [v for v, _ in VARIANTS]
    lines = ["", "## On tyres (issue 32)", "",
             "The tyre plant (`tyre_model = 1`: body velocities and wheel speeds as states, a "
             "friction-limited tyre law, mu 0.9) under all lab conditions, 200 Hz, 40 s, each scenario "
             "from its own start (`cosim/scenarios/lab-grip.toml`, `lab-ice`, `lab-slope`, "
             "`lab-route-grip`, `lab-lane-change-grip`; cosim/report/lab_grip.py). Every controller "
             "runs its scenario table: the ASMC's lab set with its traction keeping (`grip_mu`, "
             "`wheel_load`, `catch_up_speed`: controller/traction.py, docs/your-robot.md \"Grip\"), "
             "CT-PID and Kanayama-PI with traction control on their wheel torques (the same grip "
             "parameters), DOSM with the motors' limit. \"met\" and \"missed\" judge the ASMC. On "
             "lab-ice the patch is crossed twice (t = 2-6 s near the start, and a lap later); the "
             "figures are the worse crossing's.", "",
             "| scenario | target | " + " | ".join(labels) + " |", "|" + "---|" * (2 + len(labels))]
    for name in SCENARIOS:
        for key, bound, text in TARGETS[name]:
            cells = []
            for label in labels:
                r = by.get((name, label))
                if r is None:
                    cells.append("-")
                    continue
                if r["status"] != "ok":
                    cells.append(r["status"])
                    continue
                v = r.get(key)
                cell = _fmt(v)
                if label == labels[0]:
                    ok = v is not None and v <= bound
                    cell += " met" if ok else " **missed**"
                cells.append(cell)
            lines.append(f"| {name} | {text} | " + " | ".join(cells) + " |")
    lines += ["", "| scenario | controller | err10 (m) | ripple (N.m) | peak (N.m) | sat | slip > 0.2 after 4 s | "
              "patch crossings (s) | recoveries (s) | peak error per crossing (m) |",
              "|" + "---|" * 10]
    for name in SCENARIOS:
        for label in labels:
            r = by.get((name, label))
            if r is None:
                continue
            if r["status"] != "ok":
                lines.append(f"| {name} | {label} | {r['status']} |" + " |" * 7)
                continue
            cross = r.get("patch_crossings")
            lines.append(f"| {name} | {label} | {_fmt(r.get(ERR))} | {_fmt(r.get(RIPPLE))} | "
                         f"{_fmt(r.get('peak_torque_Nm'))} | {_fmt(r.get('saturated_fraction'))} | "
                         f"{_fmt(r.get('slip_share_after_4s'))} | "
                         f"{'-' if not cross else ', '.join(f'{a:.2f}-{c:.2f}' for a, c in cross)} | "
                         f"{'-' if not cross else ', '.join(_fmt(v) for v in r.get('recoveries_s', []))} | "
                         f"{'-' if not cross else ', '.join(_fmt(v) for v in r.get('patch_peak_error_m', []))} |")
    lines += ["", "Reproduce a row: `python cosim/run.py --scenario lab-grip --controller asmc` (the other "
              "scenarios and controllers likewise)."]
    return lines


def run_rows(fmu_dir: Path, pool=None) -> List[Dict]:
    """Every grip run's row, in a pool's map if given."""
    work = [(n, lab, c, str(fmu_dir)) for n, lab, c in jobs()]
    if pool is not None:
        return list(pool.map(_job_args, work))
    return [_job_args(w) for w in work]


def _job_args(args) -> Dict:
    name, label, ctrl, fmu_dir = args
    return job(name, label, ctrl, Path(fmu_dir))


def only_grip(rows: Optional[List[Dict]]) -> List[Dict]:
    return [r for r in rows or [] if r.get("kind") == "grip"]
