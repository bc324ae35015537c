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
from typing import Dict, List, Optional, Sequence, Tuple

from cosim import scenarios as scn

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "lab-conditions.md"
CURVES = ("lab-circle", "lab-figure-eight")
STEP = 1e-3
OFF = {"tau_limit": 0.0, "sigma_pose": 0.0, "sigma_theta": 0.0, "sigma_vel": 0.0, "sigma_omega": 0.0,
       "sigma_acc": 0.0, "encoder_cpr": 0, "sensor_period": 0.0}
NOISE = ("sigma_pose", "sigma_theta", "sigma_vel", "sigma_omega", "sigma_acc")

# (label, controller period in s, plant parameters kept from the lab scenario; None = all)
CONDITIONS: Tuple[Tuple[str, Optional[float], Optional[Sequence[str]]], ...] = (
    ("ideal, Tc 1 ms", 0.001, ()),
    ("ideal, Tc 2 ms", 0.002, ()),
    ("ideal, Tc 5 ms", 0.005, ()),
    ("ideal, Tc 10 ms", 0.010, ()),
    ("sensor noise only, Tc 1 ms", 0.001, NOISE),
    ("encoders only (2048 cpr), Tc 1 ms", 0.001, ("encoder_cpr",)),
    ("torque limit 20 N.m only, Tc 1 ms", 0.001, ("tau_limit",)),
    ("all lab conditions, Tc 5 ms", None, None),
)
# (label, controller, whether the scenario's [<controller>] table applies)
VARIANTS: Tuple[Tuple[str, str, bool], ...] = (
    ("ASMC (paper)", "asmc", False),
    ("DOSM", "dosm", True),
)
FIGURES = (("err10 (m)", "max_error_after_10s_m", "{:.4f}"),
           ("ripple (N.m)", "torque_ripple_rms_after_4s_Nm", "{:.2f}"),
           ("peak (N.m)", "peak_torque_Nm", "{:.0f}"),
           ("sat", "saturated_fraction", "{:.2f}"))


def scenario_for(curve: str, condition, use_table: bool, controller: str) -> scn.Scenario:
    """The lab scenario ``curve`` with the condition's plant parameters only."""
    label, period, keep = condition
    sc = deepcopy(scn.load(curve))
    if keep is not None:
        for k, v in OFF.items():
            if k not in keep:
                sc.plant[k] = v
        sc.controller_period = period
        if keep and period is not None:
            sc.plant["sensor_period"] = period   # the sensors sample with the loop
    if not use_table:
        sc.per_controller.pop(controller, None)
    return sc


def _job(args) -> Dict:
    curve, ci, vi, fmu_dir = args
    from cosim.runner import run_one
    label, ctrl, use_table = VARIANTS[vi]
    sc = scenario_for(curve, CONDITIONS[ci], use_table, ctrl)
    res = run_one(sc, ctrl, step=STEP, stop_time=sc.stop_time, fmu_dir=Path(fmu_dir), out_dir=None)
    row = res.as_json()
    row.update(curve=curve, condition=CONDITIONS[ci][0], variant=label,
               controller_period_s=sc.controller_period or STEP)
    return row


def run_all(fmu_dir: Path, jobs: int) -> List[Dict]:
    work = [(c, ci, vi, str(fmu_dir)) for c in CURVES for ci in range(len(CONDITIONS))
            for vi in range(len(VARIANTS))]
    if jobs > 1:
        import multiprocessing
        with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("fork")) as pool:
            return list(pool.map(_job, work))
    return [_job(w) for w in work]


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
        for label, _, _ in CONDITIONS:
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


def render(rows: List[Dict]) -> str:
    lines = ["# The controllers under lab conditions", "",
             "Generated by `python cosim/lab_report.py` from FMU runs (1 ms plant step, 40 s, the paper's "
             "disturbance (27) and slips (28)); do not edit by hand. Each lab scenario "
             "(`cosim/scenarios/lab-*.toml`: controller period Tc 5 ms, `tau_limit` 20 N.m, `sigma_pose` "
             "0.002 m, `sigma_theta` 0.002 rad, `sigma_vel` 0.02 m/s, `sigma_omega` 0.01 rad/s, `sigma_acc` "
             "0.2 m/s2, `encoder_cpr` 2048, sensors sampled with the controller) is run with every condition "
             "switched off but one, then with all. \"ideal\" is perfect sensors and no torque limit.", "",
             "Figures: err10 = `max_error_after_10s_m` (true pose of M against the reference), ripple = "
             "`torque_ripple_rms_after_4s_Nm`, peak = `peak_torque_Nm` (commanded), sat = "
             "`saturated_fraction` (share of steps with a commanded torque at the 20 N.m limit).", "",
             "## Where the paper's ASMC stops working", ""]
    lines += [f"- {v}" for v in verdicts(rows)]
    by = {(r["curve"], r["condition"], r["variant"]): r for r in rows}
    for curve in CURVES:
        lines += ["", f"## {curve}", ""]
        head = ["condition", "controller"] + [f for f, _, _ in FIGURES]
        lines.append("| " + " | ".join(head) + " |")
        lines.append("|" + "---|" * len(head))
        for label, _, _ in CONDITIONS:
            for v, _, _ in VARIANTS:
                r = by.get((curve, label, v))
                if r is not None:
                    lines.append("| " + " | ".join([label, v] + [_fmt(r, key, fmt) for _, key, fmt in FIGURES])
                                 + " |")
    lines += ["", "Reproduce one row with `python cosim/run.py --scenario lab-circle` and `--set` / "
              "`--controller-period` to switch conditions off, e.g. the torque limit alone: "
              "`--controller-period 0.001 --set plant.sensor_period=0 --set plant.sigma_pose=0 ...`.", ""]
    return "\n".join(lines)


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="python cosim/lab_report.py", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, help="also write the runs' metrics.json into this folder")
    ap.add_argument("--doc", type=Path, default=DOC, help="document to write (default docs/lab-conditions.md)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="parallel processes")
    ap.add_argument("--fmu-dir", type=Path, help="FMU folder (default: build/fmus, built when stale)")
    args = ap.parse_args(argv)
    fmu_dir = args.fmu_dir
    if fmu_dir is None:
        from fmu_src.build import DEFAULT_OUT, ensure_fmus
        ensure_fmus(DEFAULT_OUT)
        fmu_dir = DEFAULT_OUT
    rows = run_all(fmu_dir, max(1, args.jobs))
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "metrics.json").write_text(json.dumps(rows, indent=2) + "\n")
    args.doc.write_text(render(rows))
    print(f"wrote {args.doc} ({len(rows)} runs)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
