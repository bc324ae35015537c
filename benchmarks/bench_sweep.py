"""Throughput of cosim/sweep.py: cases per second in one process, and on 1 and 2 dask workers.

  python benchmarks/bench_sweep.py [--cases 24] [--stop-time 5] [--short-cases 200] [--short-stop-time 0.2]
                                   [--fmu-dir DIR] [--old DIR]

Every variant runs the same cases (paper-circle, ASMC and DOSM alternating, plant mass
drawn in +-30 %) through the sweep's own engines: in this process (``--workers 1``), and
an embedded LocalCluster of 1 and 2 worker processes.  The cluster's start-up is timed
apart; the rate counts from the first task to the last result, so it includes each
worker's first FMU load.  First, the start-up of a case process (spawn to ready), the
fixed cost a worker thread pays once for its cases' timeouts.  A second block runs short cases to show what batching buys:
one case per task against the default batches.  Variants are interleaved over --repeats
rounds (a, b, c, a, b, c, ...) so that other load on the machine hits them alike; the
table gives the median and the best rate.  With ``--old DIR`` (a worktree of an older commit,
with its own .venv) one round of that tree's own bench_sweep.py runs before or after each
round here, alternating, and the new/old ratio of every variant's rate is printed last.
Not a test: figures depend on the machine.
"""
from __future__ import annotations

import argparse
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cosim  # noqa: I001 -- first: loads the compiled models, if any, before plant/controller
from controller import registry
from cosim import sweeps

SPEC = """
scenario = "paper-circle"
controllers = ["asmc", "dosm"]
stop_time = {stop}
step = {step}
seed = 1
samples = {samples}
[random.mass]
targets = ["plant.m_G"]
scale = true
dist = "uniform"
low = 0.7
high = 1.3
"""


def study(tmp: Path, stop: float, step: float, cases: int):
    p = tmp / f"bench-{stop}.toml"
    p.write_text(SPEC.format(stop=stop, step=step, samples=max(1, cases // 2)))
    return sweeps.load_study(p)


def measure(st, fmus, workers: int, batch):
    """(start-up s, run s, cases) for one engine; workers 0 = in this process."""
    job = st.job
    rows = []
    steps = int(round(st.stop_time / st.step))
    bsize = sweeps.batch_size(len(st.cases), max(workers, 1), steps, batch)
    batches = [st.cases[i:i + bsize] for i in range(0, len(st.cases), bsize)]
    t0 = time.perf_counter()
    cluster = client = None
    try:
        if workers:
            cluster, client = sweeps.start_local_cluster(workers)
        t1 = time.perf_counter()
        if workers:
            sweeps.run_dask(client, job, fmus, batches, rows.extend, lambda: False, lambda m: None, embedded=True)
        else:
            sweeps.run_inprocess(job, fmus, batches, rows.extend, lambda: False)
        t2 = time.perf_counter()
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    bad = [r for r in rows if r["status"] != "ok"]
    assert len(rows) == len(st.cases) and not bad, bad[:1]
    return t1 - t0, t2 - t1, len(rows), bsize


def case_process_startup(repeats: int):
    """(wall s, CPU s) medians from starting a case process (cosim/sweeps/caseproc.py, one per
    worker thread, reused for every case) to its "ready": the child's imports."""
    from cosim.sweeps.caseproc import CaseProcess
    walls, cpus = [], []
    for _ in range(repeats):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        cp = CaseProcess()
        cp.spawn()
        assert cp._reply(300.0) == "ready"
        walls.append(time.perf_counter() - t0)
        cp.stop()                    # waits for the child, so its CPU time is counted
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
    return statistics.median(walls), statistics.median(cpus)


_ROW = re.compile(r"^(?P<name>\S.*?)\s+(?P<batch>\d+)\s+(?P<start>[\d.]+)\s+(?P<run>[\d.]+)"
                  r"\s+(?P<rate>[\d.]+)\s+(?P<best>[\d.]+)\s+[\d.]+$")


def old_rates(old: Path, argv: list) -> dict:
    """{(block, variant): cases/s} of one round of ``old``'s own bench_sweep.py, run with its
    .venv's Python when it has one (its engines, its FMUs, its defaults for what is not given)."""
    py = old / ".venv" / "bin" / "python"
    cmd = [str(py if py.exists() else sys.executable), "benchmarks/bench_sweep.py", *argv, "--repeats", "1"]
    out = subprocess.run(cmd, cwd=old, capture_output=True, text=True, check=True).stdout
    rates, block = {}, -1
    for line in out.splitlines():
        if " cases of " in line:
            block += 1
        m = _ROW.match(line)
        if m and block >= 0:
            rates[(block, m["name"].strip())] = float(m["rate"])
    return rates


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=24, help="cases per variant (default 24)")
    ap.add_argument("--stop-time", type=float, default=5.0, help="simulated s per case (default 5)")
    ap.add_argument("--short-stop-time", type=float, default=0.2,
                    help="simulated s per case of the batching block (default 0.2; 0 skips it)")
    ap.add_argument("--short-cases", type=int, default=200, help="cases of the batching block (default 200)")
    ap.add_argument("--step", type=float, default=1e-3, help="communication step in s (default 1e-3)")
    ap.add_argument("--repeats", type=int, default=3, help="interleaved rounds (default 3)")
    ap.add_argument("--fmu-dir", type=Path, help="the FMUs in this folder (default: build/fmus, built if stale)")
    ap.add_argument("--old", type=Path, metavar="DIR",
                    help="another checkout (a git worktree of an older commit): one round of its own "
                         "bench_sweep.py before or after each round here, alternating, then new/old rates")
    args = ap.parse_args()
    fmus = sweeps.study_fmus(args.fmu_dir, registry.names())
    print(f"{os.cpu_count()} cores; load average before: {os.getloadavg()[0]:.2f}")
    wall, cpu = case_process_startup(max(3, args.repeats))
    print(f"case process start-up (spawn to ready, once per worker thread): {wall:.2f} s wall, "
          f"{cpu:.2f} s CPU (median of {max(3, args.repeats)})")
    old_argv = ["--cases", str(args.cases), "--stop-time", repr(args.stop_time), "--short-stop-time",
                repr(args.short_stop_time), "--short-cases", str(args.short_cases), "--step", repr(args.step)]
    old = []
    with tempfile.TemporaryDirectory() as tmp:
        blocks = [(args.stop_time, [("in-process (--workers 1)", 0, None),
                                    ("LocalCluster, 1 worker", 1, None),
                                    ("LocalCluster, 2 workers", 2, None)])]
        if args.short_stop_time > 0:
            blocks.append((args.short_stop_time, [("LocalCluster, 2 workers, 1 case per task", 2, 1),
                                                  ("LocalCluster, 2 workers, default batches", 2, None),
                                                  ("in-process (--workers 1)", 0, None)]))
        studies = [study(Path(tmp), stop, args.step, args.cases if k == 0 else args.short_cases)
                   for k, (stop, _) in enumerate(blocks)]
        res = [{name: [] for name, _, _ in variants} for _, variants in blocks]
        for r in range(args.repeats):
            # the old tree first in even rounds, last in odd ones: a drift in the machine's load
            # falls on both alike
            if args.old and r % 2 == 0:
                old.append(old_rates(args.old, old_argv))
            for k, (_, variants) in enumerate(blocks):
                for name, workers, batch in variants:
                    res[k][name].append(measure(studies[k], fmus, workers, batch))
            if args.old and r % 2 == 1:
                old.append(old_rates(args.old, old_argv))
        rates = {}
        for k, (stop, variants) in enumerate(blocks):
            st = studies[k]
            n_steps = int(round(stop / args.step))
            print(f"\n{len(st.cases)} cases of {stop:g} s at {args.step:g} s ({n_steps} steps each)")
            print(f"{'variant':<44}{'batch':>6}{'start s':>9}{'run s':>8}{'cases/s':>9}{'best':>8}{'x':>7}")
            base = None
            for name, _, _ in variants:
                ups = [r[0] for r in res[k][name]]
                runs = [r[1] for r in res[k][name]]
                n, bsize = res[k][name][0][2], res[k][name][0][3]
                rate = rates[(k, name)] = n / statistics.median(runs)
                base = base or rate
                print(f"{name:<44}{bsize:>6}{statistics.median(ups):>9.2f}{statistics.median(runs):>8.2f}"
                      f"{rate:>9.2f}{n / min(runs):>8.2f}{rate / base:>7.2f}")
    if old:
        print(f"\nagainst {args.old} (its own bench_sweep.py, {len(old)} rounds, medians; ratio first)")
        print(f"{'new/old':>8}{'new':>9}{'old':>9}  variant")
        for (k, name), rate in rates.items():
            got = [o[(k, name)] for o in old if (k, name) in o]
            if got:
                o = statistics.median(got)
                print(f"{rate / o:>8.2f}{rate:>9.2f}{o:>9.2f}  {blocks[k][0]:g} s cases, {name}")
    print(f"\nload average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
