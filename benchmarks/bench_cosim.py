"""Wall time of the paper's case 1: in-process loop, master over the FMUs, with recording.

  python benchmarks/bench_cosim.py [--stop-time 40] [--steps 1e-3 1e-4] [--repeats 3]

Repeats are interleaved (a, b, c, a, b, c, ...) so that the machine's noise hits all
variants alike; medians and ratios come from one run.  libcosim (d) is not measured yet.
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cosim.inprocess import run_closed_loop  # noqa: E402
from cosim.runner import run_one  # noqa: E402
from cosim.scenarios import load  # noqa: E402
from fmu_src.build import DEFAULT_OUT, ensure_fmus  # noqa: E402

CASE1 = dict(x0=5.0, y0=-3.2, theta0=math.pi / 2)


def variant_a(stop, step, _):
    t = time.perf_counter()
    run_closed_loop("asmc", 1, stop, step, plant=CASE1)
    return time.perf_counter() - t


def variant_b(stop, step, _):
    t = time.perf_counter()
    r = run_one(load("paper-circle"), "asmc", step=step, stop_time=stop, fmu_dir=DEFAULT_OUT, out_dir=None)
    assert r.status == "ok", r.error
    return time.perf_counter() - t


def variant_c(stop, step, tmp):
    t = time.perf_counter()
    r = run_one(load("paper-circle"), "asmc", step=step, stop_time=stop, fmu_dir=DEFAULT_OUT, out_dir=tmp)
    assert r.status == "ok", r.error
    return time.perf_counter() - t


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop-time", type=float, default=40.0)
    ap.add_argument("--steps", type=float, nargs="+", default=[1e-3, 1e-4])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    ensure_fmus(DEFAULT_OUT, quiet=True)
    variants = {"a in-process": variant_a, "b master": variant_b, "c master+rrd": variant_c}
    with tempfile.TemporaryDirectory() as tmp:
        for step in args.steps:
            n = round(args.stop_time / step)
            times = {k: [] for k in variants}
            for _ in range(args.repeats):
                for k, f in variants.items():
                    times[k].append(f(args.stop_time, step, Path(tmp)))
            med = {k: statistics.median(v) for k, v in times.items()}
            print(f"case 1, {args.stop_time:g} s at step {step:g} s ({n} steps), median of {args.repeats}:")
            for k, v in med.items():
                print(f"  {k:<14} {v:8.3f} s  {n / v:10.0f} steps/s")
            print(f"  b/a = {med['b master'] / med['a in-process']:.2f}   "
                  f"c/b = {med['c master+rrd'] / med['b master']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
