"""Write docs/lab-conditions.md from runs: ``python cosim/lab_report.py [--out DIR] [--jobs N]``.

Each controller runs the lab scenarios (cosim/scenarios/lab-*.toml) with every condition
switched off but one, then with all of them, through the FMUs and the master as
``python cosim/run.py`` runs them.  The figures in the document are these runs' metrics;
nothing in it is typed by hand.  ``--out`` keeps the runs' metrics.json.
"""
from __future__ import annotations

import argparse
import json
import os
from concurrent.futures import ProcessPoolExecutor
from copy import deepcopy
from pathlib import Path
from typing import Dict, List, NamedTuple, Optional, Sequence, Tuple

from cosim import scenarios as scn
from cosim.report import lab_grip, lab_targets

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "lab-conditions.md"
CURVES = ("lab-circle", "lab-trifolium", "lab-figure-eight")
STEP = 1e-3
OFF = {"tau_limit": 0.0, "sigma_pose": 0.0, "sigma_theta": 0.0, "sigma_vel": 0.0, "sigma_omega": 0.0,
       "sigma_acc": 0.0, "encoder_cpr": 0, "sensor_period": 0.0}
NOISE = ("sigma_pose", "sigma_theta", "sigma_vel", "sigma_omega", "sigma_acc")


class Condition(NamedTuple):
    """A lab condition: the controller period (s; None = the scenario's), the plant parameters
    kept from the lab scenario (None = all, the rest switched off by OFF), every plant sigma
    times ``noise_scale``, and ``changes`` {"plant.<name>" or "<controller>.<name>": value}
    (a controller's entries apply to that controller only)."""
    label: str
    period: Optional[float]
    keep: Optional[Sequence[str]]
    noise_scale: float = 1.0
    changes: Tuple[Tuple[str, float], ...] = ()


CONDITIONS: Tuple[Condition, ...] = (
    Condition("ideal, Tc 1 ms", 0.001, ()),
    Condition("ideal, Tc 2 ms", 0.002, ()),
    Condition("ideal, Tc 5 ms", 0.005, ()),
    Condition("ideal, Tc 10 ms", 0.010, ()),
    Condition("sensor noise only, Tc 1 ms", 0.001, NOISE),
    Condition("encoders only (2048 cpr), Tc 1 ms", 0.001, ("encoder_cpr",)),
    Condition("torque limit 20 N.m only, Tc 1 ms", 0.001, ("tau_limit",)),
    Condition("sensor noise and encoders, Tc 5 ms", 0.005, NOISE + ("encoder_cpr",)),
    Condition("all lab conditions, Tc 5 ms", None, None),
    # the controller is not told: its sigma_* stay the data sheet's (the lab's)
    Condition("lab noise x2, Tc 5 ms", None, None, noise_scale=2.0),
    # the ASMC is told the lag (only the estimator uses it); DOSM has no such parameter
    Condition("all lab conditions + motor lag 30 ms", None, None,
              changes=(("plant.motor_lag", 0.03), ("asmc.motor_lag", 0.03))),
)
# The lab scenarios' [asmc] table before issue 22 (docs/paper-notes.md, "Beyond the paper"):
# implicit switching, observer (16) ramped over the period with slowed gains, an ESO on the
# applied torque in place of the accelerometer (also giving x2), a 0.15 s pose filter, a slew
# limit and anti-windup under the motors' limit.  Kept to compare with, and for the tests of
# those options.
PREVIOUS_LAB_SET: Dict[str, float] = {
    "switching": 1, "obs_ramp": 1, "accel_source": 1, "x2_source": 1, "eso_bw": 20.0, "a1": 60.0, "a2": 900.0,
    "t_pose_filter": 0.15, "tau_rate_max": 700.0, "anti_windup": 1, "tau_max": 20.0,
}
# (label, controller, its parameters: True = the scenario's [<controller>] table, False = the
# defaults (the paper's law), a dict = these values instead of the table)
PAPER, PREVIOUS, ESTIMATOR = "ASMC (paper)", "ASMC (previous lab options)", "ASMC (estimator)"
VARIANTS: Tuple[Tuple[str, str, object], ...] = (
    (PAPER, "asmc", False),
    (PREVIOUS, "asmc", PREVIOUS_LAB_SET),
    (ESTIMATOR, "asmc", True),
    ("DOSM", "dosm", True),
)
FIGURES = (("err10 (m)", "max_error_after_10s_m", "{:.4f}"),
           ("ripple (N.m)", "torque_ripple_rms_after_4s_Nm", "{:.3f}"),
           ("peak (N.m)", "peak_torque_Nm", "{:.0f}"),
           ("peak 2-4 s (N.m)", "peak_torque_2_to_4s_Nm", "{:.1f}"),
           ("sat", "saturated_fraction", "{:.2f}"))


def scenario_for(curve: str, condition, table, controller: str) -> scn.Scenario:
    """The lab scenario ``curve`` under ``condition`` (a Condition, or its first three fields),
    with the controller's parameters as ``table`` says (see VARIANTS)."""
    cond = Condition(*condition)
    sc = deepcopy(scn.load(curve))
    if table is False:
        sc.per_controller.pop(controller, None)
    elif isinstance(table, dict):
        sc.per_controller[controller] = dict(table)
    keep, period = cond.keep, cond.period
    if keep is not None:
        for k, v in OFF.items():
            if k not in keep:
                sc.plant[k] = v
        sc.controller_period = period
        if keep and period is not None:
            sc.plant["sensor_period"] = period   # the sensors sample with the loop
        if "tau_limit" not in keep:              # no motor limit: the controller's own goes too
            for values in sc.per_controller.values():
                if "tau_max" in values:
                    values["tau_max"] = 0.0
    if cond.noise_scale != 1.0:
        for k in NOISE:
            sc.plant[k] = cond.noise_scale * sc.plant.get(k, 0.0)
    for target, value in cond.changes:
        table_name, name = target.split(".", 1)
        if table_name == "plant":
            sc.plant[name] = value
        elif table_name == controller:
            sc.per_controller.setdefault(controller, {})[name] = value
    return sc


def _job(args) -> Dict:
    curve, ci, vi, fmu_dir = args
    from cosim.engine.runner import run_one
    label, ctrl, table = VARIANTS[vi]
    sc = scenario_for(curve, CONDITIONS[ci], table, ctrl)
    res = run_one(sc, ctrl, step=STEP, stop_time=sc.stop_time, fmu_dir=Path(fmu_dir), out_dir=None)
    row = res.as_json()
    row.update(curve=curve, condition=CONDITIONS[ci][0], variant=label,
               controller_period_s=sc.controller_period or STEP)
    return row


def run_all(fmu_dir: Path, jobs: int, grip: bool = True) -> List[Dict]:
    """Every lab run's row, then (``grip``) the tyre scenarios' (cosim/report/lab_grip.py)."""
    work = [(c, ci, vi, str(fmu_dir)) for c in CURVES for ci in range(len(CONDITIONS))
            for vi in range(len(VARIANTS))]
    if jobs > 1:
        import multiprocessing
        with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("fork")) as pool:
            rows = list(pool.map(_job, work))
            return rows + (lab_grip.run_rows(fmu_dir, pool) if grip else [])
    return [_job(w) for w in work] + (lab_grip.run_rows(fmu_dir) if grip else [])


def grip_rows(fmu_dir: Path, jobs: int) -> List[Dict]:
    """The tyre scenarios' rows alone (cosim/report/lab_grip.py), in ``jobs`` processes."""
    if jobs > 1:
        import multiprocessing
        with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("fork")) as pool:
            return lab_grip.run_rows(fmu_dir, pool)
    return lab_grip.run_rows(fmu_dir)


def _fmt(row: Dict, key: str, fmt: str) -> str:
    if row["status"] != "ok":
        return row["status"]
    v = row.get(key)
    return "never" if v is None and key.startswith("settle") else ("-" if v is None else fmt.format(v))


def verdicts(rows: List[Dict]) -> List[str]:
    """Plain sentences: where the paper's ASMC stops working, judged against DOSM and 5 cm."""
    by = {(r["curve"], r["condition"], r["variant"]): r for r in rows}
    paper = VARIANTS[0][0]
    fails, worse, loose = [], [], []
    for curve in CURVES:
        name = curve.replace("lab-", "")
        for label in (c.label for c in CONDITIONS):
            a, d = by.get((curve, label, paper)), by.get((curve, label, "DOSM"))
            if a is None or d is None:
                continue
            ea, ed = a.get("max_error_after_10s_m"), d.get("max_error_after_10s_m")
            where = f"{name}, {label}"
            if a["status"] != "ok" or ea is None:
                fails.append(f"{where}: {a['status']} ({a['error'][:100]})")
            elif (a.get("saturated_fraction") or 0.0) > 0.5:
                fails.append(f"{where}: {ea:.3f} m after 10 s (DOSM {ed:.3f} m), the torque at its "
                             f"limit {a['saturated_fraction']:.0%} of the time")
            elif a["torque_ripple_rms_after_4s_Nm"] > 5.0 * d["torque_ripple_rms_after_4s_Nm"]:
                fails.append(f"{where}: {ea:.3f} m (DOSM {ed:.3f} m) with a torque no motor gives: "
                             f"ripple {a['torque_ripple_rms_after_4s_Nm']:.0f} N.m RMS (DOSM "
                             f"{d['torque_ripple_rms_after_4s_Nm']:.1f}), peak {a['peak_torque_Nm']:.0f} N.m")
            elif ed is not None and ea > ed:
                worse.append(f"{where}: {ea:.3f} m against DOSM's {ed:.3f} m, torque ripple "
                             f"{a['torque_ripple_rms_after_4s_Nm']:.1f} N.m")
            elif ea > 0.05:
                r = a["torque_ripple_rms_after_4s_Nm"]
                loose.append(f"{where}: {ea:.3f} m (DOSM {ed:.3f} m), ripple {r:.1f} N.m, peak "
                             f"{a['peak_torque_Nm']:.0f} N.m")
    out = []
    if fails:
        out.append("**It fails** (no convergence, or a torque no motor gives): " + "; ".join(fails) + ".")
    if worse:
        out.append("**It is worse than the DOSM baseline**: " + "; ".join(worse) + ".")
    if loose:
        out.append("**It leaves the 5 cm band** (still better than DOSM): " + "; ".join(loose) + ".")
    return out or ["The paper's ASMC tracks within 5 cm and better than DOSM under every condition."]


def render(rows: List[Dict], study_dir: Optional[Path] = None) -> str:
    study = lab_targets.read_study(study_dir)
    lines = ["# The controllers under lab conditions", "",
             "Generated by `python cosim/lab_report.py` from FMU runs (1 ms plant step, 40 s, 60 s on the "
             "trifolium, the paper's disturbance (27) and slips (28)); do not edit by hand. Each lab scenario "
             "(`cosim/scenarios/lab-*.toml`: controller period Tc 5 ms, `tau_limit` 20 N.m, `sigma_pose` "
             "0.002 m, `sigma_theta` 0.002 rad, `sigma_vel` 0.02 m/s, `sigma_omega` 0.01 rad/s, `sigma_acc` "
             "0.2 m/s2, `encoder_cpr` 2048, sensors sampled with the controller) is run with every condition "
             "switched off but one, then with all. \"ideal\" is perfect sensors and no torque limit. "
             "\"lab noise x2\" doubles every plant sigma with all other lab conditions on; the controllers "
             "are not told (the estimator's `sigma_*` stay the lab's). \"motor lag 30 ms\" adds "
             "`plant.motor_lag = 0.03` to all lab conditions, and the ASMC is told: `asmc.motor_lag = 0.03` "
             "(only the estimator uses it; the paper's law and the previous lab options ignore it, DOSM has "
             "no such parameter).", "",
             "Figures: err10 = `max_error_after_10s_m` (true pose of M against the reference), ripple = "
             "`torque_ripple_rms_after_4s_Nm`, peak = `peak_torque_Nm` (commanded), sat = "
             "`saturated_fraction` (share of steps with a commanded torque at the 20 N.m limit).", "",
             "The controllers: **ASMC (paper)** is the paper's law (the defaults of `AsmcParams`); **ASMC "
             "(estimator)** is the `[asmc]` table of the lab scenarios, the estimator set of issue 22 "
             "(`switching = 1, estimator = 2, model_terms = 1, anti_windup = 1, tau_max = 20, dist_model = 0, "
             "q_dist = 0.03, tau_rate_max = 0`, the lab's `sigma_*`, section \"The estimator\" below); "
             "**ASMC (previous lab options)** is that table before issue 22, `PREVIOUS_LAB_SET` in "
             "`cosim/report/lab_report.py` (implicit switching, observer (16) ramped with `a1 = 60`, "
             "`a2 = 900`, an ESO of 20 rad/s in place of the accelerometer, a 0.15 s pose filter, a "
             "700 N.m/s slew limit, anti-windup: docs/paper-notes.md, \"Beyond the paper\"); **DOSM** the "
             "cascade baseline.", "",
             "## Where the paper's ASMC stops working", ""]
    lines += [f"- {v}" for v in verdicts(rows)]
    lines += ["", "## The targets of issue 22", "",
              "Every figure, met or not (\"met\" and \"missed\" judge the two ASMC sets beyond the paper). "
              "Row 8's bound is the previous lab options' own figure in the same runs. Row 7 is the "
              "`lab-starts` study below, run with the scenario's `[asmc]` table (the estimator set).", ""]
    robust = [v for v, _, t in VARIANTS if v.startswith("ASMC") and t is not False]
    robust.sort(key=lambda v: v != ESTIMATOR)
    lines += lab_targets.target_lines(rows, robust, [PAPER, "DOSM"], PREVIOUS, study,
                                      {"asmc": ESTIMATOR, "dosm": "DOSM"})
    lines += ["", "Random starts (`cosim/studies/lab-starts.toml`: 20 seeded poses, x0 and y0 uniform in "
              "[-7, 7] m, heading uniform, all lab conditions, 20 s; target: 20 of 20 within 5 cm by 20 s, "
              "the ASMC with the scenario's `[asmc]` table, the estimator set):", ""]
    lines += lab_targets.study_lines(study)
    by = {(r["curve"], r["condition"], r["variant"]): r for r in rows}
    for curve in CURVES:
        lines += ["", f"## {curve}", ""]
        head = ["condition", "controller"] + [f for f, _, _ in FIGURES]
        lines.append("| " + " | ".join(head) + " |")
        lines.append("|" + "---|" * len(head))
        for label in (c.label for c in CONDITIONS):
            for v, _, _ in VARIANTS:
                r = by.get((curve, label, v))
                if r is not None:
                    lines.append("| " + " | ".join([label, v] + [_fmt(r, key, fmt) for _, key, fmt in FIGURES])
                                 + " |")
    lines += ["", "Reproduce one row with `python cosim/run.py --scenario lab-circle` and `--set` / "
              "`--controller-period` to switch conditions off, e.g. the torque limit alone: "
              "`--controller-period 0.001 --set plant.sensor_period=0 --set plant.sigma_pose=0 ...`; the "
              "previous lab options with `--set asmc.estimator=0 --set asmc.obs_ramp=1 ...` (the values of "
              "`PREVIOUS_LAB_SET`).", ""]
    lines += lab_targets.estimator_section()
    lines += lab_grip.section(rows) + [""]
    return "\n".join(lines)


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="python cosim/lab_report.py", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, help="also write the runs' metrics.json into this folder")
    ap.add_argument("--doc", type=Path, default=DOC, help="document to write (default docs/lab-conditions.md)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="parallel processes")
    ap.add_argument("--fmu-dir", type=Path, help="FMU folder (default: build/fmus, built when stale)")
    ap.add_argument("--study", type=Path, help="results folder of the lab-starts study to report")
    ap.add_argument("--from-runs", type=Path, metavar="METRICS_JSON",
                    help="render from a metrics.json this command wrote with --out, without running")
    ap.add_argument("--grip-only", action="store_true",
                    help="run the tyre scenarios (both plants) again and keep the other rows: those of "
                         "--from-runs, else the document's own text before its grip section")
    args = ap.parse_args(argv)
    if args.grip_only and args.from_runs is None:
        return _grip_section_only(args)
    if args.from_runs is not None:
        rows = json.loads(args.from_runs.read_text())
        if args.grip_only:
            rows = [r for r in rows if r.get("kind") != "grip"] + grip_rows(_fmu_dir(args), max(1, args.jobs))
    else:
        rows = run_all(_fmu_dir(args), max(1, args.jobs))
    _save_runs(args, rows)
    args.doc.write_text(render(rows, args.study))
    print(f"wrote {args.doc} ({len(rows)} runs)")
    return 0


def _fmu_dir(args) -> Path:
    """--fmu-dir, else build/fmus (built when stale)."""
    if args.fmu_dir is not None:
        return args.fmu_dir
    from cosim.engine.checks import default_fmu_dir
    return default_fmu_dir()


def _save_runs(args, rows: List[Dict]) -> None:
    """--out: the runs' metrics.json there."""
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "metrics.json").write_text(json.dumps(rows, indent=2) + "\n")


def _grip_section_only(args) -> int:
    """--grip-only without --from-runs: the document as it is, its grip section from new runs."""
    text = args.doc.read_text()
    cut = text.find(lab_grip.SECTION_START)
    if cut < 0:
        raise SystemExit(f"error: {args.doc} has no grip section ({lab_grip.SECTION_START.strip()!r})")
    rows = grip_rows(_fmu_dir(args), max(1, args.jobs))
    _save_runs(args, rows)
    args.doc.write_text(text[:cut] + "\n" + "\n".join(lab_grip.section(rows) + [""]))
    print(f"wrote the grip section of {args.doc} ({len(rows)} runs)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
