"""The FMI call-sequence fuzz at full size: random call sequences on every FMU, FMI 2.0 and 3.0,
through fmpy (tests/fmi_fuzz_child.py) and through the C host (tests/c_host/host.c --ops).

    python tools/fmi_fuzz.py                          # 10 000 sequences per FMU through fmpy, 300 through C
    python tools/fmi_fuzz.py --sequences 2000 --c-sequences 50 --jobs 1
    python tools/fmi_fuzz.py --models ReferenceGenerator --fmi 3

The same sequences as the test tier (tests/test_fuzz_fmi.py: the first WMR_FMI_FUZZ_SEQUENCES
of them), and the same checks.  Each FMU's sequences run in children of --chunk sequences,
--jobs at a time, at nice 10; the C host replays the first --c-sequences, recorded by an fmpy
child.  The FMUs are built into a temporary folder (or taken from --fmu-dir, with its FMI 3.0
twin DIR3 beside it).  Prints one line per FMU and exits 1 if any sequence found something.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

import fmi_fuzz_driver as driver  # noqa: E402


def models():
    from controller import registry
    return ["WmrPlant", *(c.model_id for c in registry.CONTROLLERS.values()), "ReferenceGenerator"]


def fmpy_task(fmu, fmi, folder, start, n, seed):
    job = driver.make_job(fmu, fmi, folder, n, start=start, seed=seed)
    t0 = time.perf_counter()
    report, last, proc = driver.run_fmpy(job)
    problems = driver.fmpy_problems(report, n)
    if report is None:
        problems = [f"the child died (exit {proc.returncode}) in sequence {last}; replay it with "
                    f"python {driver.CHILD} {job} --only {last}: {proc.stderr[-1500:]}"]
    return {"report": report or {}, "problems": problems, "wall": time.perf_counter() - t0}


def c_task(host, fmu, fmi, folder, n, seed):
    job = driver.make_job(fmu, fmi, folder, n, start=0, seed=seed)
    ops = folder / f"ops-fmi{fmi}-{fmu.stem}.txt"
    t0 = time.perf_counter()
    report, last, proc = driver.run_fmpy(job, record=ops)
    problems = driver.fmpy_problems(report, n)
    stats = {}
    if report is not None:
        c_problems, stats = driver.run_c(host, ops)
        problems += c_problems
    return {"problems": problems, "stats": stats, "wall": time.perf_counter() - t0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sequences", type=int, default=10_000, help="sequences per FMU through fmpy (10000)")
    ap.add_argument("--c-sequences", type=int, default=300, help="sequences per FMU through the C host (300)")
    ap.add_argument("--chunk", type=int, default=2500, help="sequences per fmpy child (2500)")
    ap.add_argument("--jobs", type=int, default=2, help="children at a time (2)")
    ap.add_argument("--fmi", type=int, nargs="+", default=[2, 3], choices=[2, 3])
    ap.add_argument("--models", nargs="+", default=None, help="model identifiers (default: all seven)")
    ap.add_argument("--fmu-dir", type=Path, default=None, help="FMI 2.0 FMUs (DIR3 beside it: FMI 3.0)")
    ap.add_argument("--seed", type=int, default=driver.SEED)
    ap.add_argument("--json", type=Path, default=None, help="write the per-FMU summary here too")
    a = ap.parse_args(argv)
    names = a.models or models()
    os.nice(10)                     # the children inherit it: the fuzz gives way to other work
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="wmr-fmi-fuzz-") as tmp:
        tmp = Path(tmp)
        fmu_dir = a.fmu_dir
        if fmu_dir is None:
            fmu_dir = tmp / "fmus"
            print(f"building the FMUs into {fmu_dir} ...", flush=True)
            subprocess.run([sys.executable, "-m", "cosim.build", "--out", str(fmu_dir)], cwd=ROOT, check=True,
                           stdout=subprocess.DEVNULL)
        host = driver.compile_c_host(tmp) if a.c_sequences else None
        if a.c_sequences and host is None:
            print("no C compiler (cc): the C host's part is skipped", file=sys.stderr)
        tasks = {}
        with ThreadPoolExecutor(max_workers=a.jobs) as pool:
            for fmi in a.fmi:
                for m in names:
                    fmu = (fmu_dir if fmi == 2 else Path(str(fmu_dir) + "3")) / f"{m}.fmu"
                    folder = tmp / f"fmi{fmi}-{m}"
                    folder.mkdir()
                    driver.make_job(fmu, fmi, folder, 0)     # extract once, before the children
                    if host is not None:
                        tasks[(fmi, m, "c")] = pool.submit(c_task, host, fmu, fmi, folder, a.c_sequences, a.seed)
                    for start in range(0, a.sequences, a.chunk):
                        n = min(a.chunk, a.sequences - start)
                        tasks[(fmi, m, start)] = pool.submit(fmpy_task, fmu, fmi, folder, start, n, a.seed)
            summary, failed = [], False
            print(f"{'FMU':28} {'seq':>6} {'calls':>8} {'inst':>6} {'viol':>4} {'child s':>8} | "
                  f"{'C seq':>5} {'C calls':>7} {'C prob':>6} {'C s':>6}", flush=True)
            for fmi in a.fmi:
                for m in names:
                    runs = [tasks[k].result() for k in tasks if k[:2] == (fmi, m) and k[2] != "c"]
                    reps = [r["report"] for r in runs]
                    row = {"fmi": fmi, "model": m,
                           "sequences": sum(r.get("sequences", 0) for r in reps),
                           "calls": sum(r.get("calls", 0) for r in reps),
                           "instances": sum(r.get("instances", 0) for r in reps),
                           "statuses": {k: sum(r.get("statuses", {}).get(k, 0) for r in reps) for k in "0123"},
                           "violations": [p for r in runs for p in r["problems"]],
                           "seconds": sum(r.get("seconds", 0.0) for r in reps),
                           "wall": sum(r["wall"] for r in runs)}
                    if (fmi, m, "c") in tasks:
                        c = tasks[(fmi, m, "c")].result()
                        row["c"] = {**c["stats"], "problems": c["problems"], "wall": c["wall"]}
                    cr = row.get("c", {})
                    print(f"FMI {fmi} {m:22} {row['sequences']:6} {row['calls']:8} {row['instances']:6} "
                          f"{len(row['violations']):4} {row['seconds']:8.1f} | {cr.get('sequences', 0):5} "
                          f"{cr.get('calls', 0):7} {len(cr.get('problems', [])):6} {cr.get('seconds', 0.0):6.1f}",
                          flush=True)
                    for p in row["violations"][:5] + cr.get("problems", [])[:5]:
                        print(f"    {p[:600]}", flush=True)
                    failed |= bool(row["violations"] or cr.get("problems"))
                    summary.append(row)
    wall = time.perf_counter() - t_start
    tot = {k: sum(r[k] for r in summary) for k in ("sequences", "calls", "instances")}
    c_tot = {k: sum(r.get("c", {}).get(k, 0) for r in summary) for k in ("sequences", "calls")}
    print(f"total: {tot['sequences']} sequences, {tot['calls']} calls, {tot['instances']} instances through "
          f"fmpy; {c_tot['sequences']} sequences, {c_tot['calls']} calls through the C host; "
          f"{'FOUND SOMETHING' if failed else 'nothing found'}; {wall:.0f} s wall, {a.jobs} children at a time",
          flush=True)
    if a.json:
        a.json.write_text(json.dumps({"rows": summary, "wall": wall, "jobs": a.jobs}, indent=1))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
