"""The grip rows of docs/lab-conditions.md (issues 32, 34): every controller on both plants.

Each scenario (cosim/scenarios/lab-grip.toml, lab-ice, lab-slope, lab-route-grip,
lab-lane-change-grip: the tyre plant, lab sensors at 200 Hz, 40 s, from its own start) runs
with every controller's table, through the FMUs as ``python cosim/run.py`` runs them, on the
tyre plant and on the MuJoCo plant (``--plant mujoco``: its contacts replace the tyre law, mu,
patch and slope carry over); the figures of issue 32's Done-when table come from the run's
arrays (cosim/report/grip_figures.py).  The lab scenarios (lab-circle, lab-trifolium,
lab-figure-eight, all lab conditions) run on the MuJoCo plant too.
"""
from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Optional, Tuple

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
# (label, plant model of cosim/run.py --plant)
PLANTS = (("tyre plant", "wmr"), ("MuJoCo", "mujoco"))
# the lab scenarios as they are (all lab conditions), on the MuJoCo plant
LAB_ON_MUJOCO = ("lab-circle", "lab-trifolium", "lab-figure-eight")
MUJOCO_LAB = "all lab conditions, on MuJoCo"
# where the grip section begins in the document (lab_report --grip-only keeps the text before it)
SECTION_START = "\n\n## On tyres (issue 32)"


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
    row.update(curve=name, condition="on tyres" if name in SCENARIOS else MUJOCO_LAB, plant=plant, variant=label, controller_period_s=sc.controller_period or STEP,
               kind="grip")
    if plant == "mujoco":
        row["rest_load_kg"] = [round(v, 4) for v in mujoco_wheel_loads()]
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
    """(scenario, label, controller, plant) of every run: the tyre scenarios on both plants, then
    the lab scenarios on the MuJoCo plant; the slow MuJoCo runs first, so a pool ends evenly."""
    grip = [(name, label, ctrl, plant) for _, plant in reversed(PLANTS) for name in SCENARIOS
            for label, ctrl in VARIANTS]
    return [(name, label, ctrl, "mujoco") for name in LAB_ON_MUJOCO for label, ctrl in VARIANTS] + grip


def mujoco_wheel_loads(settle_s: float = 0.5) -> Tuple[float, float, float]:
    """What scales under the MuJoCo robot (the shipped MJCF) read at rest (kg): right tyre, left
    tyre, casters."""
    from plant.mujoco.plant import make_plant
    from controller.traction import GRAVITY
    pl = make_plant({"dist_on": 0})
    pl.reset(0.0)
    for _ in range(int(round(settle_s / STEP))):
        pl.step(pl.t, STEP, 0.0, 0.0)
    n_R, n_L, n_c = pl.normal_forces()
    return n_R / GRAVITY, n_L / GRAVITY, n_c / GRAVITY


def _fmt(v) -> str:
    if v is None:
        return "never"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _cell(r: Optional[Dict], key: str, bound: Optional[float]) -> str:
    """A figure of a run's row; with ``bound``, judged ("met" / "missed")."""
    if r is None:
        return "-"
    if r["status"] != "ok":
        return r["status"]
    v = r.get(key)
    if bound is None:
        return _fmt(v)
    return _fmt(v) + (" met" if v is not None and v <= bound else " **missed**")


def section(rows: List[Dict]) -> List[str]:
    """The document's grip section: the targets on both plants, then every figure of every run,
    then the lab scenarios on the MuJoCo plant."""
    grip = [r for r in rows if r.get("kind") == "grip"]
    if not grip:
        return []
    loads = next((r["rest_load_kg"] for r in grip if r.get("rest_load_kg")), None)
    by = {(r["curve"], r["variant"], r.get("plant", "wmr")): r for r in grip}
    labels = [v for v, _ in VARIANTS]
    plants = [(t, m) for t, m in PLANTS if any(r.get("plant", "wmr") == m for r in grip)]
    lines = ["", SECTION_START.strip() + ", on both plants (issue 34)", "",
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
             "The same scenarios run on the MuJoCo plant (docs/mujoco.md; `--plant mujoco`): its contacts "
             "replace the tyre law (`tyre_model` and the slips (28) are dropped), the floor's `mu_R`, "
             "`mu_L`, the patch and the slope carry over, and the controllers' tables stay as they are: "
             "what the user knows of the floor is the same floor."]
    if loads is not None:
        lines[-1] += (f" The MuJoCo robot (the shipped MJCF, front caster 0.45 m ahead of M) rests "
                      f"{loads[0]:.3f} kg on each tyre and {loads[2]:.3f} kg on its caster; the scenarios' "
                      f"`wheel_load = 5.0` kg is the tyre plant's (caster 0.5 m ahead), so on MuJoCo the "
                      f"controllers overrate the grip by {100.0 * (5.0 / loads[0] - 1.0):.1f} %, within "
                      f"`grip_use = 0.8`'s margin.")
    lines += ["", "| scenario | target | plant | " + " | ".join(labels) + " |", "|" + "---|" * (3 + len(labels))]
    for name in SCENARIOS:
        for key, bound, text in TARGETS[name]:
            for ptext, plant in plants:
                cells = [_cell(by.get((name, label, plant)), key, bound if label == labels[0] else None)
                         for label in labels]
                lines.append(f"| {name} | {text} | {ptext} | " + " | ".join(cells) + " |")
    lines += ["", "| scenario | plant | controller | err10 (m) | ripple (N.m) | peak (N.m) | sat | "
              "slip > 0.2 after 4 s | patch crossings (s) | recoveries (s) | peak error per crossing (m) |",
              "|" + "---|" * 11]
    for name in SCENARIOS:
        for ptext, plant in plants:
            for label in labels:
                r = by.get((name, label, plant))
                if r is None:
                    continue
                if r["status"] != "ok":
                    lines.append(f"| {name} | {ptext} | {label} | {r['status']} |" + " |" * 7)
                    continue
                cross = r.get("patch_crossings")
                lines.append(f"| {name} | {ptext} | {label} | {_fmt(r.get(ERR))} | {_fmt(r.get(RIPPLE))} | "
                             f"{_fmt(r.get('peak_torque_Nm'))} | {_fmt(r.get('saturated_fraction'))} | "
                             f"{_fmt(r.get('slip_share_after_4s'))} | "
                             f"{'-' if not cross else ', '.join(f'{a:.2f}-{c:.2f}' for a, c in cross)} | "
                             f"{'-' if not cross else ', '.join(_fmt(v) for v in r.get('recoveries_s', []))} | "
                             f"{'-' if not cross else ', '.join(_fmt(v) for v in r.get('patch_peak_error_m', []))} |")
    lines += ["", "Reproduce a row: `python cosim/run.py --scenario lab-grip --controller asmc` (the other "
              "scenarios and controllers likewise), on MuJoCo with `--plant mujoco`."]
    lab = [n for n in LAB_ON_MUJOCO if any((n, label, "mujoco") in by for label in labels)]
    if lab:
        lines += ["", "### The lab scenarios on the MuJoCo plant", "",
                  "`lab-circle`, `lab-trifolium`, `lab-figure-eight` as they are (all lab conditions, "
                  "Tc 5 ms, mu 0.9 on MuJoCo, the disturbance (27); the slips (28) dropped: the contacts "
                  "slip of themselves), each controller with its scenario table. These tables do not tell "
                  "the controllers the grip (`grip_mu = 0`): from lab-circle's start the catch-up asks for "
                  "more traction than the tyres have (issue 32); the tables above are the same robot "
                  "told its floor.", "",
                  "| scenario | controller | err10 (m) | ripple (N.m) | peak (N.m) | sat | slip > 0.2 after 4 s |",
                  "|" + "---|" * 7]
        for name in lab:
            for label in labels:
                r = by.get((name, label, "mujoco"))
                if r is None:
                    continue
                if r["status"] != "ok":
                    lines.append(f"| {name} | {label} | {r['status']} |" + " |" * 4)
                    continue
                lines.append(f"| {name} | {label} | {_fmt(r.get(ERR))} | {_fmt(r.get(RIPPLE))} | "
                             f"{_fmt(r.get('peak_torque_Nm'))} | {_fmt(r.get('saturated_fraction'))} | "
                             f"{_fmt(r.get('slip_share_after_4s'))} |")
        lines += ["", "Reproduce a row: `python cosim/run.py --scenario lab-circle --controller asmc --plant mujoco`."]
    return lines


def run_rows(fmu_dir: Path, pool=None) -> List[Dict]:
    """Every grip run's row (both plants), in a pool's map if given."""
    work = [(n, lab, c, str(fmu_dir), plant) for n, lab, c, plant in jobs()]
    if pool is not None:
        return list(pool.map(_job_args, work))
    return [_job_args(w) for w in work]


def _job_args(args) -> Dict:
    name, label, ctrl, fmu_dir, plant = args
    return job(name, label, ctrl, Path(fmu_dir), plant=plant)


def only_grip(rows: Optional[List[Dict]]) -> List[Dict]:
    return [r for r in rows or [] if r.get("kind") == "grip"]
