"""Memory of the sweep's driver over a long study: flat while cases run, whatever their number.

  python benchmarks/bench_sweep_memory.py [--cases 2000] [--stop-time 0.01] [--batch 0] [--fmu-dir DIR]
                                          [--source DIR]

Runs ``python cosim/sweep.py --workers 1`` on a study of --cases short cases (paper-circle,
ASMC, plant mass drawn in +-30 %) and samples the resident memory (RSS) of the driver
process alone (not of its case process) every 0.1 s, against the number of cases saved so
far (rows in parts/).  Prints the RSS at 10 %, 50 % and 100 % of the cases, the growth
from 10 % to 100 %, and the peak (which includes reading the rows back for
results.parquet and the summary at the end).  --source runs the sweep of another checkout
(e.g. the code before this change) for comparison.  Not a test: figures depend on the machine.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil
import pyarrow.parquet as pq

ROOT = Path(__file__).resolve().parent.parent
SPEC = """
scenario = "paper-circle"
controllers = ["asmc"]
stop_time = {stop}
seed = 1
samples = {samples}
[random.mass]
targets = ["plant.m_G"]
scale = true
dist = "uniform"
low = 0.7
high = 1.3
"""


def _saved(parts: Path) -> int:
    n = 0
    for p in parts.glob("part-*.parquet"):
        try:
            n += pq.read_metadata(p).num_rows
        except Exception:  # noqa: BLE001 - being renamed into place
            pass
    return n


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", type=int, default=2000)
    ap.add_argument("--stop-time", type=float, default=0.01)
    ap.add_argument("--batch", type=int, default=0, help="cases per batch (0: the sweep's default)")
    ap.add_argument("--fmu-dir", type=Path, default=ROOT / "build" / "fmus")
    ap.add_argument("--source", type=Path, default=ROOT, help="checkout whose cosim/sweep.py runs")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_sweep_mem_") as tmp:
        spec = Path(tmp) / "long.toml"
        spec.write_text(SPEC.format(stop=args.stop_time, samples=args.cases))
        out = Path(tmp) / "out"
        cmd = [sys.executable, str(args.source / "cosim" / "sweep.py"), "--spec", str(spec), "--out", str(out),
               "--workers", "1", "--no-progress", "--fmu-dir", str(args.fmu_dir)]
        if args.batch:
            cmd += ["--batch", str(args.batch)]
        env = {**os.environ, "PYTHONPATH": str(args.source)}
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
        me = psutil.Process(proc.pid)
        samples = []           # (cases saved, driver RSS in MB)
        peak = 0.0
        while proc.poll() is None:
            try:
                rss = me.memory_info().rss / 2**20
            except psutil.Error:
                break
            peak = max(peak, rss)
            samples.append((_saved(out / "parts"), rss))
            time.sleep(0.1)
        err = proc.communicate()[1]
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            print(err, file=sys.stderr)
            return 1
        n = args.cases

        def at(frac):
            return next((rss for done, rss in samples if done >= frac * n), samples[-1][1])

        r10, r50, r100 = at(0.1), at(0.5), at(1.0)
        curve = "  ".join(f"{f:.0%} {at(f):.1f}" for f in (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0))
        print(f"{n} cases of {args.stop_time:g} s in {wall:.1f} s ({args.source}):")
        print(f"  driver RSS at 10 % of the cases {r10:7.1f} MB, at 50 % {r50:7.1f} MB, at 100 % {r100:7.1f} MB")
        print(f"  RSS (MB) by share of cases saved: {curve}")
        print(f"  growth from 10 % to 100 %: {r100 - r10:+.1f} MB; peak {peak:.1f} MB (with the final summary)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
