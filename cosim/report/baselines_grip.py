"""The grip rows of docs/baselines.md (issue 32): every controller on tyres, tuned by one procedure.

The fair tuning of docs/baselines.md ("Fair tuning": 24 seeded draws over a factor of 4 either
side of the controller's set, the noise seeds 2 and 3, 20 s, J = err10 / 1 cm + ripple / 1 N.m)
run on lab-grip (cosim/studies/grip-<controller>.toml) in place of lab-circle; then each
controller at its scenario table and at its best grip draw on the tyre scenarios, 40 s, seed 1.
Every controller has its scenario table's traction keeping (controller/traction.py): the ASMC's
parts, traction control on the CT-PID's and Kanayama-PI's wheel torques, the motors' limit for DOSM.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

# (label, controller, grip-tuning study)
CONTROLLERS: Tuple[Tuple[str, str, str], ...] = (
    ("ASMC (lab set)", "asmc", "grip-asmc"), ("DOSM", "dosm", "grip-dosm"),
    ("CT-PID", "ctpid", "grip-ctpid"), ("Kanayama-PI", "kanayama", "grip-kanayama"))
SCENARIOS = ("lab-grip", "lab-ice", "lab-slope", "lab-route-grip", "lab-lane-change-grip")
ERR, RIPPLE = "max_error_after_10s_m", "torque_ripple_rms_after_4s_Nm"


def best_draw(study_rows: Optional[List[Dict]], gains: Sequence[str], score_draws) -> Optional[Dict]:
    """The lowest-J draw of a grip study's rows, scored by ``score_draws`` (cosim/report/baselines.py):
    {"J", "err", "ripple", "gains": {name: value rounded to 2 digits}}; None when it was not run."""
    if not study_rows:
        return None
    table = score_draws(study_rows, gains)
    if not table or not math.isfinite(table[0]["score"]):
        return None
    best = table[0]
    return {"J": best["score"], "err": best["err10_mean"], "ripple": best["ripple_mean"],
            "gains": {g: float(f"{best[g]:.2g}") for g in gains}}   # 2 digits, as the fair tuning's sets


def jobs(best: Dict[str, Optional[Dict]]) -> List[Tuple[str, str, str, Dict]]:
    """(scenario, label, controller, gains over its table) of every grip run: each controller at
    its table, and at its best grip draw (``best``: study -> best_draw) when its study ran."""
    out = []
    for label, ctrl, study in CONTROLLERS:
        best_of = best.get(study)
        for name in SCENARIOS:
            out.append((name, label, ctrl, {}))
            if best_of is not None:
                out.append((name, f"{label} (grip-tuned)", ctrl, dict(best_of["gains"])))
    return out


def run_rows(best: Dict[str, Optional[Dict]], fmu_dir: Path) -> List[Dict]:
    """Every grip run's row (FMU runs, cosim/report/lab_grip.py's figures)."""
    from cosim.report import lab_grip
    rows = []
    for name, label, ctrl, gains in jobs(best):
        rows.append(lab_grip.job(name, label, ctrl, fmu_dir, gains))
    return rows


def _fmt(v, spec: str = "{:.4g}") -> str:
    if v is None:
        return "-"
    return spec.format(v) if isinstance(v, float) else str(v)


def section(rows: Sequence[Dict], best: Dict[str, Optional[Dict]]) -> List[str]:
    """The document's grip section: the grip tuning, then every run on the tyre scenarios."""
    lines = ["", "## On tyres (issue 32)", "",
             "The tyre plant (`tyre_model = 1`, mu 0.9; docs/lab-conditions.md \"On tyres\") under all lab "
             "conditions. The same tuning procedure as above, on `lab-grip` in place of `lab-circle` "
             "(`cosim/studies/grip-<controller>.toml`: the same 24 draws over the same ranges, the noise "
             "seeds 2 and 3, 20 s, the same J); every controller with its scenario table's traction "
             "keeping (controller/traction.py: the ASMC's parts; traction control on CT-PID's and "
             "Kanayama-PI's wheel torques with the same `grip_mu` and `wheel_load`; DOSM told the "
             "motors' limit).", "",
             "| controller | study | scenario table: J on lab-grip, seed 1, 40 s | best grip draw: err10 / ripple / J "
             "(seeds 2, 3, 20 s) | its gains |", "|---|---|---|---|---|"]
    by = {(r["curve"], r["variant"]): r for r in rows}
    for label, ctrl, study in CONTROLLERS:
        best_of = best.get(study)
        own = by.get(("lab-grip", label))
        j_own = "-" if own is None or own.get(ERR) is None else \
            f"{own[ERR]:.4f} / {own[RIPPLE]:.2f} / {own[ERR] / 0.01 + own[RIPPLE]:.2f}"
        if best_of is None:
            lines.append(f"| {label} | {study} | {j_own} | (not run) | - |")
            continue
        gains = ", ".join(f"{k} = {v:g}" for k, v in best_of["gains"].items())
        lines.append(f"| {label} | {study} | {j_own} | {best_of['err']:.4f} / {best_of['ripple']:.2f} / "
                     f"{best_of['J']:.2f} | {gains} |")
    labels = []
    for label, _, _ in CONTROLLERS:
        labels += [label, f"{label} (grip-tuned)"]
    lines += ["", "Each scenario from its own start, 40 s, noise seed 1 (err10 m / ripple N.m; lab-ice: the "
              "worse crossing's recovery to 2 cm, s, and err10 outside the patch and those 3 s, m):", "",
              "| controller | " + " | ".join(SCENARIOS) + " |", "|" + "---|" * (1 + len(SCENARIOS))]
    for label in labels:
        cells = []
        for name in SCENARIOS:
            r = by.get((name, label))
            if r is None:
                cells.append("-")
            elif r["status"] != "ok":
                cells.append(r["status"])
            elif name == "lab-ice":
                rec = r.get("recovery_s")
                cells.append(f"{_fmt(r.get(ERR), '{:.3f}')} / {_fmt(r.get(RIPPLE), '{:.2f}')}; "
                             f"{'never' if rec is None else f'{rec:.2f} s'}, {_fmt(r.get('err10_outside_m'), '{:.3f}')}")
            else:
                cells.append(f"{_fmt(r.get(ERR), '{:.4f}')} / {_fmt(r.get(RIPPLE), '{:.2f}')}")
        if any(c != "-" for c in cells):
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += ["", "Reproduce: `python cosim/sweep.py --spec cosim/studies/grip-ctpid.toml --out runs/grip-ctpid "
              "--workers 1`, `python benchmarks/tune_baselines.py runs/grip-ctpid`; a run: `python cosim/run.py "
              "--scenario lab-grip --controller ctpid --set ctpid.omega_n=4.4 ...`."]
    return lines
