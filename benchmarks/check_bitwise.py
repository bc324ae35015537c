"""Bit-for-bit check of runs against a reference: every float of metrics.json and every sample.

  python benchmarks/check_bitwise.py run OUT [--stop-time S]   # the check's runs, into OUT
  python benchmarks/check_bitwise.py compare REF OUT           # every float equal (==), or exit 1
  python benchmarks/check_bitwise.py inprocess OUT.npz [--stop-time S]  # in-process loop, every scenario
  python benchmarks/check_bitwise.py compare-arrays A.npz B.npz

``inprocess`` runs every scenario of cosim/scenarios/ with every controller in the loop of
cosim/engine/inprocess.py (5 s each by default) and saves every output array: run it with
``WMR_MODELS=pure`` and with the compiled models (fmu_src/compile.py), then
``compare-arrays``.  ``run`` runs paper-circle, paper-trifolium and lab-circle with ASMC and DOSM (run.py's
defaults otherwise) in this checkout.  ``compare`` compares two such folders: each
metrics.json value but wall time with ``==`` (None with None), and each recording's
signals sample by sample (NaN equal to NaN); signals the reference lacks are listed, not compared.  Run ``run`` in the checkout before a
change and in the one after, then ``compare``.  A reference metrics file on its own
(``/work/shared/hooks/paper-metrics.json``) is compared on the keys it has.
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

SCENARIOS = ("paper-circle", "paper-trifolium", "lab-circle")
CONTROLLERS = ("asmc", "dosm")
SKIP = {"wall_s"}


def run(out: Path, stop_time=None, fmu_dir=None) -> int:
    cmd = [sys.executable, "cosim/run.py", "--no-progress", "--out", str(out)]
    if fmu_dir:
        cmd += ["--fmu-dir", str(fmu_dir)]
    for s in SCENARIOS:
        cmd += ["--scenario", s]
    for c in CONTROLLERS:
        cmd += ["--controller", c]
    if stop_time:
        cmd += ["--stop-time", str(stop_time)]
    return subprocess.run(cmd, cwd=Path(__file__).resolve().parent.parent).returncode


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return type(a) is type(b) and a == b


def compare(ref: Path, out: Path) -> int:
    bad = []
    ref_file = ref if ref.is_file() else ref / "metrics.json"
    mine = {(r["scenario"], r["controller"]): r for r in json.loads((out / "metrics.json").read_text())}
    n = 0
    for r in json.loads(ref_file.read_text()):
        key = (r["scenario"], r["controller"])
        m = mine.get(key)
        if m is None:
            bad.append(f"{key}: missing")
            continue
        for k, v in r.items():
            if k in SKIP:
                continue
            n += 1
            if not _same(v, m.get(k)):
                bad.append(f"{key} {k}: {v!r} != {m.get(k)!r}")
    samples = 0
    if ref.is_dir():
        import numpy as np
        from cosim.record import read_signals
        for f in sorted(ref.glob("*.rrd")):
            if f.name.startswith("compare-"):
                continue
            t0, a = read_signals(f)
            t1, b = read_signals(out / f.name)
            missing = [n for n in a if n not in b]
            if not np.array_equal(t0, t1) or missing:
                bad.append(f"{f.name}: times differ or signals missing ({', '.join(missing)})")
                continue
            added = [n for n in b if n not in a]
            if added:
                # a new output (the tyre plant's on the plant FMU) is not a change of the run
                print(f"{f.name}: signals added, not compared: {', '.join(added)}")
            for name in a:
                samples += a[name].size
                if not np.array_equal(a[name], b[name], equal_nan=True):
                    bad.append(f"{f.name} {name}: differs from t = {t0[np.argmax(a[name] != b[name])]:.6g} s")
    for line in bad:
        print(line)
    print(f"{n} metric values, {samples} recorded samples compared: "
          f"{'all equal' if not bad else f'{len(bad)} differ'}")
    return 1 if bad else 0


def inprocess(out: Path, stop_time: float = 5.0) -> int:
    """Every scenario with every controller in-process; one .npz of all output arrays."""
    import numpy as np
    import cosim
    from controller import registry
    from cosim import scenarios as scn
    from cosim.engine.inprocess import run_closed_loop
    arrays = {}
    for name in scn.available():
        sc = scn.load(name)
        if sc.plant_model != "wmr":
            continue    # the MuJoCo plant's runs are not the base's: tests/test_mujoco*.py check them
        for c in registry.names():
            res = run_closed_loop(c, None, min(stop_time, sc.stop_time), sc.step or 1e-3, plant=sc.plant,
                                  ctrl=sc.controller_params(c), controller_period=sc.controller_period,
                                  reference=sc.reference_path())
            arrays.update({f"{name}/{c}/{k}": v for k, v in res.items()})
    np.savez(out, **arrays)
    print(f"{len(arrays)} arrays, models: {cosim.MODELS}")
    return 0


def compare_arrays(a: Path, b: Path) -> int:
    """Every array of two ``inprocess`` files equal with == (and the same names)."""
    import numpy as np
    with np.load(a) as x, np.load(b) as y:
        bad = sorted(set(x.files) ^ set(y.files))
        n = 0
        for k in sorted(set(x.files) & set(y.files)):
            n += x[k].size
            if not (x[k].shape == y[k].shape and bool(np.all(x[k] == y[k]))):
                bad.append(k)
    for k in bad:
        print(f"differs: {k}")
    print(f"{len(x.files)} arrays, {n} values compared: {'all equal' if not bad else f'{len(bad)} differ'}")
    return 1 if bad else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("out", type=Path)
    r.add_argument("--stop-time", type=float)
    r.add_argument("--fmu-dir", type=Path)
    c = sub.add_parser("compare")
    c.add_argument("ref", type=Path)
    c.add_argument("out", type=Path)
    i = sub.add_parser("inprocess")
    i.add_argument("out", type=Path)
    i.add_argument("--stop-time", type=float, default=5.0)
    ca = sub.add_parser("compare-arrays")
    ca.add_argument("a", type=Path)
    ca.add_argument("b", type=Path)
    a = ap.parse_args(argv)
    if a.cmd == "inprocess":
        return inprocess(a.out, a.stop_time)
    if a.cmd == "compare-arrays":
        return compare_arrays(a.a, a.b)
    return run(a.out.resolve(), a.stop_time, a.fmu_dir) if a.cmd == "run" else compare(a.ref, a.out)


if __name__ == "__main__":
    raise SystemExit(main())
