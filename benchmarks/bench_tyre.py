"""The tyre plant's step cost against the rolling plant's (issue 32).

  python benchmarks/bench_tyre.py [--steps 20000] [--repeats 5]

Times ``Plant.step`` alone (1 ms steps, torques varying, the paper's disturbance on) for the
rolling plant (the paper's, tyre_model = 0) and the tyre plant (tyre_model = 1, the default
floor; and with a floor patch and a slope), in child processes with the host's compiled
models (build/compiled, ``python fmu_src/compile.py``) and with ``WMR_MODELS=pure``.
Repeats interleaved, medians of CPU time per step.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CASES = {
    "rolling (paper)": {},
    "tyres": {"tyre_model": 1},
    "tyres, patch + slope": {"tyre_model": 1, "patch_x_min": 4.0, "patch_x_max": 6.0, "patch_y_min": -4.0,
                             "patch_y_max": 4.0, "slope": 0.05, "slope_dir": 1.0},
}

_CHILD = """
import json, math, sys, time
import cosim
from plant.wmr import Plant, PlantParams
n, kw = int(sys.argv[1]), json.loads(sys.argv[2])
pl = Plant(PlantParams(**kw))
sin, cos = math.sin, math.cos
t, h = 0.0, 1e-3
for k in range(200):
    pl.step(t, h, 3.0 + 2.0 * sin(3.0 * t), 2.0 - 2.0 * cos(2.0 * t)); t += h
tq = [(3.0 + 2.0 * sin(3.0 * k * h), 2.0 - 2.0 * cos(2.0 * k * h)) for k in range(n)]
step = pl.step
c = time.process_time()
for a, b in tq:
    step(t, h, a, b); t += h
print(json.dumps({"us": (time.process_time() - c) / n * 1e6, "models": cosim.MODELS}))
"""


def one(case: dict, steps: int, pure: bool) -> dict:
    env = dict(os.environ, WMR_MODELS="pure" if pure else "")
    out = subprocess.run([sys.executable, "-c", _CHILD, str(steps), json.dumps(case)], cwd=ROOT, env=env,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args(argv)
    times = {(name, pure): [] for name in CASES for pure in (True, False)}
    models = {}
    for _ in range(a.repeats):
        for name, case in CASES.items():
            for pure in (True, False):
                r = one(case, a.steps, pure)
                times[(name, pure)].append(r["us"])
                models[pure] = r["models"]
    print(f"Plant.step, 1 ms, {a.steps} steps, median of {a.repeats} (CPU us per step)")
    print(f"  pure:     {models[True]}\n  compiled: {models[False]}")
    base = {pure: statistics.median(times[("rolling (paper)", pure)]) for pure in (True, False)}
    print(f"{'plant':24s} {'pure':>9s} {'x rolling':>10s} {'compiled':>9s} {'x rolling':>10s}")
    for name in CASES:
        p, c = statistics.median(times[(name, True)]), statistics.median(times[(name, False)])
        print(f"{name:24s} {p:9.2f} {p / base[True]:10.2f} {c:9.2f} {c / base[False]:10.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
