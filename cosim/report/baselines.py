"""Write docs/baselines.md and its figures from runs: ``python cosim/baselines_report.py``.

One command: it runs the five fair-tuning studies (cosim/studies/fair-*.toml) into
runs/<study>/ unless they are there already, then every controller variant
(cosim/report/baselines_runs.py) on the paper's cases at 1 ms, the lab scenarios at 5 ms, each
lab condition alone, the lab-starts and mismatch-slip studies' cases, the noise and slip
levels, through the FMUs and the master as ``python cosim/run.py`` runs them, and writes the
document and docs/images/baselines-*.png. The runs' rows are cached in ``--out`` (rows.json):
a second call renders without running. Nothing in the document is typed by hand but the prose.
"""
from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
from typing import Dict, List, Optional, Sequence

from cosim.report import baselines_figures as figs
from cosim.report import baselines_grip
from cosim.report import baselines_runs as br
from cosim.report.baselines_runs import ERR, LAB_LABELS, LABELS, RIPPLE, score, select, tune_score as current_score
from cosim.report.baselines_text import LAWS, PROCEDURE
from cosim.report.baselines_summary import summary_lines

ROOT = br.ROOT
DOC = ROOT / "docs" / "baselines.md"
RUNS = ROOT / "runs"
FIGURES = (("err10 (m)", ERR, "{:.4f}"),
           ("max e_x after 2 s (m)", "max_ex_after_2s_m", "{:.4f}"),
           ("settle 5 cm (s)", "settle_time_5cm_s", "{:.2f}"),
           ("ripple (N.m)", RIPPLE, "{:.3f}"),
           ("peak (N.m)", "peak_torque_Nm", "{:.0f}"),
           ("peak 2-4 s (N.m)", "peak_torque_2_to_4s_Nm", "{:.1f}"),
           ("sat", "saturated_fraction", "{:.2f}"))


# --- tuning studies ------------------------------------------------------------------------------

def score_draws(rows: List[dict], gains: Sequence[str], err_unit: float = 0.01,
                ripple_unit: float = 1.0) -> List[dict]:
    """One row per random draw of a tuning study, best first.

    J = mean over the draw's cases (its noise seeds) of err10 / err_unit + ripple / ripple_unit;
    a draw with any case not ok scores infinity.
    """
    by: Dict[int, List[dict]] = {}
    for r in rows:
        by.setdefault(int(r["sample"]), []).append(r)
    out = []
    for sample, g in sorted(by.items()):
        ok = all(r["status"] == "ok" and r[ERR] is not None and r[RIPPLE] is not None for r in g)
        row = {k: float(g[0][k]) for k in gains}
        row.update(sample=sample, cases=len(g), err10_mean=math.nan, err10_max=math.nan,
                   ripple_mean=math.nan, score=math.inf)
        if ok:
            errs, rips = [r[ERR] for r in g], [r[RIPPLE] for r in g]
            row.update(err10_mean=sum(errs) / len(g), err10_max=max(errs), ripple_mean=sum(rips) / len(g),
                       score=sum(e / err_unit + q / ripple_unit for e, q in zip(errs, rips)) / len(g))
        out.append(row)
    return sorted(out, key=lambda r: (r["score"], r["sample"]))


def read_study(study_dir: Path):
    """(study.json, result rows, the gain columns: the random factors) of a tuning study."""
    from cosim.sweeps.results import read_results
    study = json.loads((Path(study_dir) / "study.json").read_text())
    rows = read_results(Path(study_dir))
    gains = [c for c in study["cases"][0]["factors"] if len({r[c] for r in rows}) > 2]
    return study, rows, gains


def _cell(v) -> str:
    if isinstance(v, float):
        return "inf" if math.isinf(v) else ("-" if math.isnan(v) else f"{v:.4g}")
    return str(v)


def table_lines(table: List[dict], top: int) -> List[str]:
    cols = list(table[0])
    return (["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
            + ["| " + " | ".join(_cell(r[c]) for c in cols) + " |" for r in table[:top]])


def _relative(spec: str) -> str:
    """A study's spec as the document names it: relative to the checkout when inside it (the
    sweep records the absolute path it was given)."""
    try:
        return Path(spec).resolve().relative_to(br.ROOT).as_posix()
    except (ValueError, OSError):
        return spec


def grip_best(runs: Path) -> Dict[str, Optional[Dict]]:
    """Each grip-tuning study's best draw (cosim/report/baselines_grip.py), None where not run."""
    out: Dict[str, Optional[Dict]] = {}
    for _, _, name in baselines_grip.CONTROLLERS:
        d = runs / name
        if (d / "results.parquet").is_file():
            _, srows, gains = read_study(d)
            out[name] = baselines_grip.best_draw(srows, gains, score_draws)
        else:
            out[name] = None
    return out


def run_tuning(names: Sequence[str], runs: Path, fmu_dir: Optional[Path]) -> None:
    """Run (or complete) each fair-tuning study into runs/<name>, one case at a time."""
    from cosim.sweeps.driver import run_main
    for name in names:
        out = runs / name
        if (out / "results.parquet").is_file():
            continue
        argv = ["--spec", str(br.STUDIES / f"{name}.toml"), "--out", str(out), "--workers", "1", "--no-progress"]
        argv += ["--resume"] if (out / "study.json").is_file() else []
        argv += ["--fmu-dir", str(fmu_dir)] if fmu_dir else []
        if run_main(argv) not in (0,):
            raise SystemExit(f"the tuning study {name} did not finish: see {out}")


def tuning_lines(rows: Sequence[Dict], runs: Path, top: int = 3) -> List[str]:
    out = ["| controller | study | gains searched | current set: err10 / ripple / J | best draw: err10 / ripple / J "
           "| best draw's gains | verdict |", "|---|---|---|---|---|---|---|"]
    details: List[str] = []
    for label, name in br.TUNING.items():
        cur = current_score(rows, label)
        d = runs / name
        if not (d / "results.parquet").is_file():
            out.append(f"| {label} | {name} | (not run) | {cur['err']:.4f} / {cur['ripple']:.2f} / {cur['J']:.2f} "
                       "| - | - | - |")
            continue
        study, srows, gains = read_study(d)
        table = score_draws(srows, gains)
        b = table[0]
        ctrl = study["controllers"][0]
        best = ", ".join(f"{g} {b[g]:.3g}" for g in gains)
        if math.isinf(cur["J"]):
            verdict = "current set not run"
        elif b["score"] < cur["J"]:
            verdict = f"search better by {cur['J'] - b['score']:.2f} ({100 * (1 - b['score'] / cur['J']):.0f} %)"
        else:
            verdict = f"current set better by {b['score'] - cur['J']:.2f}"
        failed = sum(math.isinf(r["score"]) for r in table)
        tuned = br.TUNED.get(label)
        if tuned:
            t = current_score(rows, tuned)
            gains_t = br.variant(tuned)[3]
            verdict += (f"; rounded ({', '.join(f'{k} {v:g}' for k, v in gains_t.items())}): **{tuned}**, "
                        f"{t['err']:.4f} / {t['ripple']:.2f} / {t['J']:.2f}")
        failed = sum(math.isinf(r["score"]) for r in table)
        out.append(f"| {label} | `{name}` | {', '.join(gains)} | {cur['err']:.4f} / {cur['ripple']:.2f} / "
                   f"{cur['J']:.2f} | {b['err10_mean']:.4f} / {b['ripple_mean']:.2f} / {b['score']:.2f} | {best} "
                   f"| {verdict}{f'; {failed} draws failed' if failed else ''} |")
        details += [f"**{name}** (`{_relative(study['spec'])}`, `{ctrl}`): {len(table)} draws x "
                    f"{len(srows) // max(len(table), 1)} noise seeds, "
                    f"{sum(r['status'] == 'ok' for r in srows)} of {len(srows)} cases ok; best {top}:", ""]
        details += table_lines(table, top) + [""]
    out.append("")
    return out + details


# --- the tables -----------------------------------------------------------------------------------

def _fmt(row: Optional[Dict], key: str, fmt: str) -> str:
    if row is None:
        return "-"
    if row["status"] != "ok":
        return row["status"]
    v = row.get(key)
    return "never" if v is None and key.startswith("settle") else ("-" if v is None else fmt.format(v))


def _pair(row: Optional[Dict]) -> str:
    """err10 / ripple of a run, as a table cell."""
    if row is None:
        return "-"
    if row["status"] != "ok" or row.get(ERR) is None:
        return row["status"]
    return f"{row[ERR]:.4f} / {row[RIPPLE]:.2f}"


def case_lines(rows: Sequence[Dict]) -> List[str]:
    out = []
    for name in br.SCENARIOS:
        mine = select(rows, kind="case", base=name)
        tc = f"Tc {1000 * mine[0]['controller_period_s']:g} ms, " if mine else ""
        stop = f"{mine[0]['stop_time_s']:g} s" if mine else ""
        out += [f"### {name} ({tc}{stop})", ""]
        head = ["controller"] + [f for f, _, _ in FIGURES] + ["J"]
        out += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for v in LABELS:
            r = next(iter(select(mine, variant=v)), None)
            j = "-" if r is None or r["status"] != "ok" else f"{score(r.get(ERR), r.get(RIPPLE)):.1f}"
            out.append("| " + " | ".join([v] + [_fmt(r, k, f) for _, k, f in FIGURES] + [j]) + " |")
        out.append("")
    return out


def grid_lines(rows: Sequence[Dict], kind: str, key: str, keys: Sequence, labels: Sequence[str],
               name: str) -> List[str]:
    """A table with a row per ``key`` value and a column per variant, cells err10 / ripple."""
    out = ["| " + " | ".join([name] + list(labels)) + " |", "|" + "---|" * (len(labels) + 1)]
    for k in keys:
        cells = []
        for v in labels:
            kk = "noise" if (kind == "slip" and k == 1.0) else kind
            cells.append(_pair(next(iter(select(rows, kind=kk, variant=v, **{key: k})), None)))
        out.append("| " + " | ".join([f"{k:g}x" if isinstance(k, float) else str(k)] + cells) + " |")
    return out


def starts_lines(rows: Sequence[Dict]) -> List[str]:
    out = ["| controller | starts | within 5 cm by 20 s | latest settling (s) | worst err10 (m) | median err10 (m) "
           "| mean ripple (N.m) | failed runs |", "|---|---|---|---|---|---|---|---|"]
    for v in LAB_LABELS:
        mine = select(rows, kind="starts", variant=v)
        ok = [r for r in mine if r["status"] == "ok" and r.get(ERR) is not None]
        settled = [r["settle_time_5cm_s"] for r in ok if r.get("settle_time_5cm_s") is not None]
        errs = sorted(r[ERR] for r in ok)
        med = errs[len(errs) // 2] if errs else math.nan
        rip = sum(r[RIPPLE] for r in ok) / len(ok) if ok else math.nan
        latest = f"{max(settled):.2f}" if settled else "-"
        worst = f"{max(errs):.4f} | {med:.4f} | {rip:.2f}" if errs else "- | - | -"
        out.append(f"| {v} | {len(mine)} | {len(settled)} of {len(mine)} | {latest} | {worst} | "
                   f"{len(mine) - len(ok)} |")
    return out


def mismatch_lines(rows: Sequence[Dict]) -> List[str]:
    """Worst err10 and mean ripple over the mass/inertia draws, per slip level and variant."""
    out = ["| slip | " + " | ".join(LABELS) + " |", "|" + "---|" * (len(LABELS) + 1)]
    for lv in br.SLIP_LEVELS:
        cells = []
        for v in LABELS:
            mine = select(rows, kind="mismatch", variant=v, level=lv)
            ok = [r for r in mine if r["status"] == "ok" and r.get(ERR) is not None]
            if not mine:
                cells.append("-")
            elif len(ok) < len(mine):
                cells.append(f"{len(mine) - len(ok)} failed")
            else:
                cells.append(f"{max(r[ERR] for r in ok):.4f} / {sum(r[RIPPLE] for r in ok) / len(ok):.2f}")
        out.append(f"| {lv:g}x | " + " | ".join(cells) + " |")
    return out


def render(rows: Sequence[Dict], runs: Path = RUNS) -> str:
    lines = ["# Baselines: every controller, tuned by one procedure, beside the ASMC", "",
             "Generated by `python cosim/baselines_report.py` (cosim/report/baselines.py) from FMU runs and the "
             "fair-tuning studies; do not edit by hand. Issue 23: is the ASMC worth its complexity against the "
             "controllers the field uses? The variants: **ASMC (paper)**, the paper's law and gains; **ASMC (lab "
             "set)**, the `[asmc]` table of `cosim/scenarios/lab-circle.toml` as it is when this runs; **ASMC "
             "(estimator set)**, the Kalman-estimator set of docs/estimator.md (`ESTIMATOR_SET` in "
             "`benchmarks/estimator_targets.py`); **DOSM (paper)**, the paper's baseline with its gains; **DOSM "
             "(tuned)**, its best fair-tuning draw; **CT-PID** and **Kanayama-PI**, their defaults plus the "
             "scenario's table; a **(tuned)** variant of a controller has its best fair-tuning draw over its "
             "set (section \"Fair tuning\"). Without a torque limit in the plant every law's `tau_max` is 0.", "",
             "err10 = `max_error_after_10s_m` (the true pose of M against the reference), ripple = "
             "`torque_ripple_rms_after_4s_Nm`, J = err10 / 1 cm + ripple / 1 N.m (the tuning score); a cell "
             "\"a / b\" is err10 (m) / ripple (N.m).", "",
             "## Summary for the README", ""]
    lines += summary_lines(rows) + [""]
    lines += [LAWS.rstrip("\n"), "", "## Fair tuning", "", PROCEDURE, ""]
    lines += tuning_lines(rows, runs)
    lines += ["## The paper's cases at 1 ms and the lab scenarios at 5 ms", "",
              "FMU runs, 1 ms plant step, the scenarios' stop times, the paper's disturbance (27) and slips (28), "
              "noise seed 1 in the lab scenarios.", ""]
    lines += case_lines(rows)
    lines += ["## Each lab condition alone (lab-circle, 20 s)", "",
              "`cosim/report/lab_report.py`'s conditions: every lab condition switched off but one (the sensors "
              "sample with the loop). All of them together is the lab-circle table above. Cells: err10 (m) / "
              "ripple (N.m).", ""]
    lines += grid_lines(rows, "condition", "condition", [c[0] for c in br.CONDITIONS], LABELS, "condition")
    lines += ["", "## Random starts (`cosim/studies/lab-starts.toml`)", "",
              "The study's 20 seeded start poses (x0, y0 uniform in [-7, 7] m, heading uniform), all lab "
              "conditions, 20 s, each controller from every start.", ""]
    lines += starts_lines(rows)
    lines += ["", "## Mass and inertia mismatch with slip (`cosim/studies/mismatch-slip.toml`, shrunk)", "",
              f"paper-circle (1 ms, perfect sensors, no torque limit), 20 s; the study's 5 slip levels x its first "
              f"{br.MISMATCH_SAMPLES} of 6 mass/inertia draws (+-30 %, the controllers keep the nominal model): the "
              f"budget shrunk from 6 draws to {br.MISMATCH_SAMPLES}. Cells: worst err10 over the draws (m) / mean "
              "ripple (N.m).", ""]
    lines += mismatch_lines(rows)
    lines += ["", "## Error against sensor noise and against slip (lab-circle, 20 s)", "",
              "All lab conditions, noise seed 1, 20 s; the noise level scales `sigma_pose`, `sigma_theta`, "
              "`sigma_vel`, `sigma_omega` and `sigma_acc` together (the controllers are not told: the estimator "
              "set keeps its sensor sigmas), the slip level scales `slip_amp_R`, `slip_amp_L` and "
              "`eta_dot_slip` of eq (28) together. The paper's ASMC is left out (it saturates under lab "
              "conditions).", "",
              f"![err10 and ripple against the sensor noise level](images/{figs.NOISE_PNG})", ""]
    lines += grid_lines(rows, "noise", "level", br.NOISE_LEVELS, LAB_LABELS, "noise")
    lines += ["", f"![err10 and ripple against the slip amplitude](images/{figs.SLIP_PNG})", ""]
    lines += grid_lines(rows, "slip", "level", br.SLIP_LEVELS, LAB_LABELS, "slip")
    lines += baselines_grip.section([r for r in rows if r.get("kind") == "grip"], grip_best(runs))
    lines += ["", "Reproduce a row: `python cosim/run.py --scenario lab-circle --controller ctpid --no-progress "
              "--out /tmp/y` (metrics in /tmp/y/metrics.json); a tuned variant with its gains as `--set`, e.g. "
              "DOSM (tuned): `--controller dosm` "
              + " ".join(f"`--set dosm.{k}={v:g}`" for k, v in br.DOSM_TUNED.items()) + ".", ""]
    return "\n".join(lines)


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="python cosim/baselines_report.py", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=RUNS / "baselines",
                    help="folder of the runs' cache rows.json (default runs/baselines)")
    ap.add_argument("--runs", type=Path, default=RUNS, help="folder of the tuning studies' results (default runs)")
    ap.add_argument("--doc", type=Path, default=DOC, help="document to write (default docs/baselines.md)")
    ap.add_argument("--images", type=Path, default=figs.IMAGES, help="folder of the figures (default docs/images)")
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1), help="parallel processes (default 2)")
    ap.add_argument("--fmu-dir", type=Path, help="FMU folder (default: build/fmus, built when stale)")
    ap.add_argument("--no-tuning", action="store_true", help="do not run missing tuning studies")
    ap.add_argument("--only", metavar="KIND", action="append",
                    help="run only jobs of this kind (case, condition, tune_seed, noise, slip, starts, mismatch, grip)")
    ap.add_argument("--render-only", action="store_true", help="render from the cache without running")
    args = ap.parse_args(argv)
    fmu_dir = args.fmu_dir
    if fmu_dir is None and not args.render_only:
        from fmu_src.build import DEFAULT_OUT, ensure_fmus
        ensure_fmus(DEFAULT_OUT)
        fmu_dir = DEFAULT_OUT
    if not (args.no_tuning or args.render_only):
        run_tuning(list(br.TUNING.values()) + [c[2] for c in baselines_grip.CONTROLLERS], args.runs, fmu_dir)
    args.out.mkdir(parents=True, exist_ok=True)
    cache = args.out / "rows.json"
    if args.render_only:
        rows = json.loads(cache.read_text()) if cache.is_file() else []
        grip_cache = args.out / "grip-rows.json"
        rows += json.loads(grip_cache.read_text()) if grip_cache.is_file() else []
    else:
        only = None if not args.only else (lambda key: key.split("|")[0] in args.only)
        rows = br.run_all(fmu_dir, max(1, args.jobs), cache, only)
        grip_cache = args.out / "grip-rows.json"
        if only is None or "grip" in args.only:
            grip = baselines_grip.run_rows(grip_best(args.runs), fmu_dir)
            grip_cache.write_text(json.dumps(grip, indent=1) + "\n")
        rows += json.loads(grip_cache.read_text()) if grip_cache.is_file() else []
    from cosim.record.safe_io import write_atomic
    write_atomic(args.doc, render(rows, args.runs))
    paths = figs.draw_all(rows, args.images)
    print(f"wrote {args.doc} and {', '.join(str(p) for p in paths)} ({len(rows)} runs)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
