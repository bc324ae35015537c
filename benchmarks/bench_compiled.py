"""The compiled models (mypyc) against their source, and where the time of a step goes.

  python benchmarks/bench_compiled.py [--stop-time 20] [--repeats 3] [--long 40]

(a) the closed loop in-process (case 1, ASMC, 1 ms), in child processes with the host's
compiled models (build/compiled, ``python fmu_src/compile.py``) and with ``WMR_MODELS=pure``;
(b) our master over the FMUs, pure (build/fmus) and compiled (build/fmus-compiled, built
``--compiled``), in this process.  Repeats interleaved, medians, CPU time beside wall time;
stepping only (``Master.run``, after instantiate and initialize) for (b).  Then ``--long``
seconds of the paper circle through the compiled FMUs, and the floors of one step of (b):
each FMI call of the master timed alone on the compiled FMUs, doStep also with the model's
step replaced by a no-op (the pythonfmu wrapper, fmpy's ctypes call and the adapter only).
Builds whatever is missing first (minutes: mypyc compiles each package once).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cosim import MODELS  # noqa: E402  -- first: loads the host's compiled models, if any
from cosim.engine.master import Master  # noqa: E402
from cosim.engine.system import closed_loop  # noqa: E402
from fmu_src import build as fmu_build  # noqa: E402
from fmu_src import compile as fmu_compile  # noqa: E402

PURE_FMUS = fmu_build.DEFAULT_OUT
COMPILED_FMUS = ROOT / "build" / "fmus-compiled"
CASE1 = dict(x0=5.0, y0=-3.2, theta0=math.pi / 2)

_CHILD_A = """
import json, math, sys, time
import cosim
from cosim.engine.inprocess import run_closed_loop
stop = float(sys.argv[1])
run_closed_loop("asmc", 1, 0.05, 1e-3, plant=dict(x0=5.0, y0=-3.2, theta0=math.pi / 2))
c, w = time.process_time(), time.perf_counter()
run_closed_loop("asmc", 1, stop, 1e-3, plant=dict(x0=5.0, y0=-3.2, theta0=math.pi / 2))
print(json.dumps({"cpu": time.process_time() - c, "wall": time.perf_counter() - w, "models": cosim.MODELS}))
"""


def variant_a(stop: float, pure: bool) -> dict:
    env = dict(os.environ, WMR_MODELS="pure" if pure else "")
    out = subprocess.run([sys.executable, "-c", _CHILD_A, str(stop)], cwd=ROOT, env=env, capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout.splitlines()[-1])


def master_for(fmu_dir: Path, step: float = 1e-3) -> Master:
    inst, conns = closed_loop("asmc", fmu_dir, dict(CASE1), {"trajectory": 1})
    m = Master(inst, step, connections=conns)
    m.initialize()
    return m


def variant_b(stop: float, fmu_dir: Path) -> dict:
    with master_for(fmu_dir) as m:
        c, w = time.process_time(), time.perf_counter()
        m.run(stop)
        return {"cpu": time.process_time() - c, "wall": time.perf_counter() - w}


def _per_call(f, n: int) -> float:
    t = time.perf_counter()
    for _ in range(n):
        f()
    return (time.perf_counter() - t) / n * 1e6


def floors(n: int = 20000) -> None:
    """us per step of each FMI call the master makes, on the compiled FMUs."""
    with master_for(COMPILED_FMUS) as m:
        m.run(2.5)       # past the slip onset
        t, h = m.time, m.step
        total_calls = 0.0
        for u in m._order:
            get = _per_call(lambda: u.f_get(u.comp, u.out_vr, u.n_out, u.out_ptr), n)
            set_ = _per_call(lambda: u.f_set(u.comp, u.in_vr, u.n_in, u.in_vals), n) if u.n_in else 0.0
            null = _null_do_step(u, t, h, n)
            total_calls += get + set_
            print(f"  {u.name:<12} fmi2GetReal {get:5.2f} us ({u.n_out} values)  fmi2SetReal {set_:5.2f} us "
                  f"({u.n_in} values)  fmi2DoStep of a no-op model {null:5.2f} us")
        n_steps = 20000
        c = time.perf_counter()
        m.run(m.time + n_steps * h)
        step_us = (time.perf_counter() - c) / n_steps * 1e6
        print(f"  one master step (compiled FMUs): {step_us:.2f} us; of which the get/set calls {total_calls:.2f} us")
        _python_side(m, n)
    import ctypes
    libc = ctypes.CDLL(None)
    buf = ctypes.create_string_buffer(8)
    print(f"  a bare ctypes call (libc memset, 3 arguments): {_per_call(lambda: libc.memset(buf, 0, 0), n):.2f} us")


def _python_side(m: Master, n: int) -> None:
    """The FMUs' Python side alone: each adapter called directly, as pythonfmu's wrapper calls it."""
    for u in m._order:
        pkg = next(k for k in sys.modules if k.startswith("_wmr_") and k.endswith(".fmu_src.adapters")
                   and str(getattr(sys.modules[k.split(".")[0]], "MODELS", "")).startswith("compiled models"))
        model_id = u.md.coSimulation.modelIdentifier
        slave = sys.modules[pkg].ADAPTERS[model_id](instance_name="bench", resources=None)
        slave.setup_experiment(0.0)
        slave.enter_initialization_mode()
        slave.exit_initialization_mode()
        out_vrs, in_vrs = list(u.out_vr), list(u.in_vr)
        vals = [0.0] * len(in_vrs)
        get = _per_call(lambda: slave.get_real(out_vrs), n)
        set_ = _per_call(lambda: slave.set_real(in_vrs, vals), n) if in_vrs else 0.0
        t = [0.0]

        def step():
            slave.do_step(t[0], 1e-3)
            t[0] += 1e-3
        st = _per_call(step, n)
        print(f"  {u.name:<12} its adapter alone (Python): get_real {get:5.2f} us  set_real {set_:5.2f} us  "
              f"do_step {st:5.2f} us (model and glue)")


def _null_do_step(u, t: float, h: float, n: int) -> float:
    """fmi2DoStep through the whole path with the FMU's do_step method replaced by a no-op."""
    # every bundled copy of fmu_src/status.py in this process (the FMUs run in its interpreter)
    classes = [sys.modules[k].Status for k in list(sys.modules)
               if k.startswith("_wmr") and k.endswith(".fmu_src.status")]
    saved = {cls: cls.__dict__["do_step"] for cls in classes}
    try:
        for cls in saved:
            cls.do_step = lambda self, current_time, step_size: True
        return _per_call(lambda: u.f_step(u.comp, t, h, 1), n)
    finally:
        for cls, f in saved.items():
            cls.do_step = f


def _ensure_builds() -> None:
    fmu_build.ensure_fmus(PURE_FMUS, quiet=True)
    if not MODELS.startswith("compiled models"):   # none, stale or not loadable: compile afresh
        print("compiling the host's models (python fmu_src/compile.py) ...", file=sys.stderr)
        fmu_compile.compile_tree(ROOT, fmu_compile.DEFAULT_OUT)
    hf = COMPILED_FMUS / fmu_build.HASH_FILE
    if not hf.is_file() or hf.read_text().strip() != fmu_build.source_hash(2, compiled=True):
        print(f"building compiled FMUs into {COMPILED_FMUS} ...", file=sys.stderr)
        subprocess.run([sys.executable, "-m", "fmu_src.build", "--compiled", "--fmi", "2", "--out",
                        str(COMPILED_FMUS)], cwd=ROOT, check=True, stdout=subprocess.DEVNULL)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop-time", type=float, default=20.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--long", type=float, default=40.0, help="seconds of the paper circle through the compiled FMUs")
    args = ap.parse_args(argv)
    _ensure_builds()
    print(f"this process: {MODELS}")
    runs = {k: [] for k in ("a pure", "a compiled", "b pure", "b compiled")}
    for _ in range(args.repeats):
        runs["a pure"].append(variant_a(args.stop_time, True))
        runs["a compiled"].append(variant_a(args.stop_time, False))
        runs["b pure"].append(variant_b(args.stop_time, PURE_FMUS))
        runs["b compiled"].append(variant_b(args.stop_time, COMPILED_FMUS))
    assert "compiled models" in runs["a compiled"][0]["models"], runs["a compiled"][0]["models"]
    n = round(args.stop_time / 1e-3)
    med = {k: {q: statistics.median(r[q] for r in v) for q in ("cpu", "wall")} for k, v in runs.items()}
    print(f"case 1, ASMC, {args.stop_time:g} s at 1 ms ({n} steps), medians of {args.repeats} interleaved:")
    for k, v in med.items():
        print(f"  {k:<11} {v['wall']:7.3f} s wall {v['cpu']:7.3f} s CPU {v['cpu'] / n * 1e6:7.2f} us/step")
    for x in ("a", "b"):
        print(f"  {x}: pure/compiled = {med[x + ' pure']['wall'] / med[x + ' compiled']['wall']:.2f} wall, "
              f"{med[x + ' pure']['cpu'] / med[x + ' compiled']['cpu']:.2f} CPU")
    longs = [variant_b(args.long, COMPILED_FMUS) for _ in range(args.repeats)]
    print(f"{args.long:g} s of the paper circle through the compiled FMUs: stepping "
          f"{statistics.median(r['wall'] for r in longs):.3f} s wall, {statistics.median(r['cpu'] for r in longs):.3f} s CPU"
          f" (median of {args.repeats})")
    print("floors of one step of (b), compiled FMUs:")
    floors()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
