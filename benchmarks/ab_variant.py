"""One variant of bench_cosim.py in this interpreter, for paired A/B runs across checkouts.

  python benchmarks/ab_variant.py {a,b,c} STOP STEP    # prints: wall_s cpu_s of the run

Works with this tree's layout (cosim.engine) and the older flat one (cosim.runner,
cosim.inprocess), so that benchmarks/bench_ab.py can run it with another checkout's
Python.  The time is the run alone, after the imports and (b, c) the FMU build check.
"""
from __future__ import annotations

import math
import sys
import tempfile
import time
from pathlib import Path


def main(argv=None) -> int:
    variant, stop, step = (argv or sys.argv[1:])[:3]
    stop, step = float(stop), float(step)
    from fmu_src.build import DEFAULT_OUT, ensure_fmus
    from cosim.scenarios import load
    try:
        from cosim.engine.inprocess import run_closed_loop
        from cosim.engine.runner import run_one
    except ImportError:      # the layout before cosim/engine/
        from cosim.inprocess import run_closed_loop
        from cosim.runner import run_one
    if variant != "a":       # (a) is the in-process loop: no FMU to build
        ensure_fmus(DEFAULT_OUT, quiet=True)
    with tempfile.TemporaryDirectory() as tmp:
        c0, t0 = time.process_time(), time.perf_counter()
        if variant == "a":
            run_closed_loop("asmc", 1, stop, step, plant=dict(x0=5.0, y0=-3.2, theta0=math.pi / 2))
        else:
            r = run_one(load("paper-circle"), "asmc", step=step, stop_time=stop, fmu_dir=DEFAULT_OUT,
                        out_dir=Path(tmp) if variant == "c" else None)
            assert r.status == "ok", r.error
        print(f"{time.perf_counter() - t0:.6f} {time.process_time() - c0:.6f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
