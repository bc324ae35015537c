"""Wall time of the paper's case 1: in-process loop, master over the FMUs, with recording.

  python benchmarks/bench_cosim.py [--stop-time 40] [--steps 1e-3 1e-4] [--repeats 3] [--fmu-dir DIR]

Variants: (a) the closed loop in-process, (b) our master over the FMUs (Gauss-Seidel), (b')
the same in Jacobi order, (c) (b) with Rerun recording, (d) libcosim (libcosimpy, Jacobi)
running an SSP of the same FMUs, connections and parameters (written into a temporary folder).
The FMUs are build/fmus/, built when missing or stale, or those of ``--fmu-dir``.  Repeats are
interleaved (a, b, c, d, a, b, ...) so that the machine's noise hits all variants alike;
medians and ratios come from one run.  ``--long S`` also prints the peak resident memory
of an S-second run with recording, in a fresh process.
"""
from __future__ import annotations

import argparse
import functools
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

from cosim.engine.inprocess import run_closed_loop
from cosim.engine.runner import run_one
from cosim.scenarios import load
from cosim.interop.ssp import write_ssp
from fmu_src.build import DEFAULT_OUT, ensure_fmus

CASE1 = dict(x0=5.0, y0=-3.2, theta0=math.pi / 2)


def variant_a(stop, step, _):
    t = time.perf_counter()
    run_closed_loop("asmc", 1, stop, step, plant=CASE1)
    return time.perf_counter() - t


def variant_b(stop, step, _, fmu_dir=DEFAULT_OUT):
    t = time.perf_counter()
    r = run_one(load("paper-circle"), "asmc", step=step, stop_time=stop, fmu_dir=fmu_dir, out_dir=None)
    assert r.status == "ok", r.error
    return time.perf_counter() - t


def variant_c(stop, step, tmp, fmu_dir=DEFAULT_OUT):
    t = time.perf_counter()
    r = run_one(load("paper-circle"), "asmc", step=step, stop_time=stop, fmu_dir=fmu_dir, out_dir=tmp)
    assert r.status == "ok", r.error
    return time.perf_counter() - t


def variant_bj(stop, step, _, fmu_dir=DEFAULT_OUT):
    t = time.perf_counter()
    r = run_one(load("paper-circle"), "asmc", step=step, stop_time=stop, fmu_dir=fmu_dir, out_dir=None,
                order="jacobi")
    assert r.status == "ok", r.error
    return time.perf_counter() - t


def variant_d(stop, step, _, ssp):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    log_output_level(CosimLogLevel.ERROR)
    step_ns = int(round(step * 1e9))
    t = time.perf_counter()
    ex = CosimExecution.from_ssp_file(str(ssp), step_size=step_ns)
    try:
        assert ex.simulate_until(int(round(stop * 1e9))), ex.status()
    finally:
        ex.stop()
        del ex
    return time.perf_counter() - t


_PEAK = """
import resource, pathlib, tempfile
from cosim.engine.runner import run_one
from cosim.scenarios import load
with tempfile.TemporaryDirectory() as d:
    r = run_one(load("paper-circle"), "asmc", step={step}, stop_time={stop},
                fmu_dir=pathlib.Path({fmus!r}), out_dir=pathlib.Path(d))
    assert r.status == "ok", r.error
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
"""


def peak_memory_mb(stop: float, step: float, fmu_dir: Path = DEFAULT_OUT) -> float:
    import subprocess
    code = _PEAK.format(step=step, stop=stop, fmus=str(fmu_dir))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(out.stdout.split()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop-time", type=float, default=40.0)
    ap.add_argument("--steps", type=float, nargs="+", default=[1e-3, 1e-4])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--long", type=float, default=0.0, help="also measure peak memory of a run this long (s)")
    ap.add_argument("--no-libcosim", action="store_true")
    ap.add_argument("--fmu-dir", type=Path, default=DEFAULT_OUT,
                    help="the FMI 2.0 FMUs to run (default build/fmus, built when missing or stale)")
    args = ap.parse_args(argv)
    fmus = args.fmu_dir
    ensure_fmus(fmus, quiet=True)
    variants = {"a in-process": variant_a}
    for name, f in (("b master", variant_b), ("b' jacobi", variant_bj), ("c master+rrd", variant_c)):
        variants[name] = functools.partial(f, fmu_dir=fmus)
    with tempfile.TemporaryDirectory() as tmp:
        if not args.no_libcosim:
            try:
                import libcosimpy  # noqa: F401
                # (d)'s system from the FMUs just checked: fmu_src.build writes no SSP (cosim/build.py
                # does), and the FMU folder may be another process's (the test suite's)
                variants["d libcosim"] = functools.partial(
                    variant_d, ssp=write_ssp(fmus, Path(tmp) / "WmrClosedLoop.ssp"))
            except ImportError:
                print("libcosimpy is not installed (pip install -e '.[test]'): skipping (d)")
        for step in args.steps:
            n = round(args.stop_time / step)
            times = {k: [] for k in variants}
            cpus = {k: [] for k in variants}
            for _ in range(args.repeats):
                for k, f in variants.items():
                    c0 = time.process_time()
                    times[k].append(f(args.stop_time, step, Path(tmp)))
                    cpus[k].append(time.process_time() - c0)  # all threads of this process
            med = {k: statistics.median(v) for k, v in times.items()}
            cmed = {k: statistics.median(v) for k, v in cpus.items()}
            print(f"case 1, {args.stop_time:g} s at step {step:g} s ({n} steps), median of {args.repeats}:")
            for k, v in med.items():
                print(f"  {k:<14} {v:8.3f} s wall {cmed[k]:8.3f} s CPU {n / v:10.0f} steps/s")
            line = (f"  b/a = {med['b master'] / med['a in-process']:.2f}   "
                    f"c/b = {med['c master+rrd'] / med['b master']:.2f}")
            if "d libcosim" in med:
                bj = med["b' jacobi"]
                line += (f"   d/b = {med['d libcosim'] / med['b master']:.2f}   "
                         f"d/b' = {med['d libcosim'] / bj:.2f}")
            print(line)
            print(f"  CPU-time ratios (robust on a shared machine): b/a = {cmed['b master'] / cmed['a in-process']:.2f}"
                  f"   c/b = {cmed['c master+rrd'] / cmed['b master']:.2f}"
                  + (f"   d/b = {cmed['d libcosim'] / cmed['b master']:.2f}" if "d libcosim" in cmed else ""))
        if args.long:
            for stop in (args.long / 10, args.long):
                print(f"peak resident memory, {stop:g} s at {args.steps[0]:g} s with recording: "
                      f"{peak_memory_mb(stop, args.steps[0], fmus):.0f} MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
