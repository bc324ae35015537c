"""Bit-for-bit check of runs against a reference: every float of metrics.json and every sample.

  python benchmarks/check_bitwise.py run OUT [--stop-time S]   # the check's runs, into OUT
  python benchmarks/check_bitwise.py compare REF OUT           # every float equal (==), or exit 1
  python benchmarks/check_bitwise.py inprocess OUT.npz [--stop-time S]  # in-process loop, every scenario
  python benchmarks/check_bitwise.py compare-arrays A.npz B.npz
  python benchmarks/check_bitwise.py options OUT.npz           # every ASMC option set, in-process

``options`` runs the ASMC under each of ``OPTION_SETS`` (every option of AsmcParams, alone
and combined, the estimator's too) on lab-circle's plant (4 s, 5 ms loop) and on case 1 (1.5 s,
1 ms), and AsmcLabController: the law's parts, which the scenarios' tables reach only in part;
a run that fails is saved as its error's text, so that it too must stay the same.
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


_PREV = {"switching": 1, "obs_ramp": 1, "accel_source": 1, "x2_source": 1, "eso_bw": 20.0, "a1": 60.0,
         "a2": 900.0, "t_pose_filter": 0.15, "tau_rate_max": 700.0, "anti_windup": 1, "tau_max": 20.0}
_EST = dict(switching=1, estimator=2, model_terms=1, anti_windup=1, tau_max=20.0)
OPTION_SETS = {
    "paper": {}, "deriv": dict(deriv_source=1), "deriv_t": dict(deriv_source=1, t_filter=0.01),
    "xi2zero": dict(xi2_init=1, k3=600.0), "implicit": dict(switching=1), "ramp": dict(obs_ramp=1),
    "eso": dict(accel_source=1), "eso_x2": dict(accel_source=1, x2_source=1), "x2only": dict(x2_source=1),
    "terms": dict(model_terms=1), "posef": dict(t_pose_filter=0.02), "slew": dict(tau_rate_max=2000.0, tau_max=20.0),
    "slew_only": dict(tau_rate_max=500.0), "aw": dict(anti_windup=1, tau_max=20.0), "sat": dict(tau_max=5.0),
    "prev": _PREV, "prev_deriv": dict(_PREV, deriv_source=1),
    "all": dict(_PREV, model_terms=1, deriv_source=1, t_filter=0.004),
    "eso_deriv": dict(accel_source=1, deriv_source=1),
    "est1": dict(estimator=1), "est2": dict(estimator=2), "est_lab": _EST,
    "est1_opts": dict(estimator=1, obs_ramp=1, tau_rate_max=900.0, anti_windup=1, tau_max=20.0, switching=1),
    "est2_lag": dict(_EST, motor_lag=0.03, lag_target=0.01), "est1_lag": dict(estimator=1, motor_lag=0.03),
    "est2_lag0": dict(_EST, motor_lag=0.03), "est1_noacc": dict(estimator=1, est_acc=0, dist_model=1),
    "est2_expl": dict(_EST, switching=0), "est2_slew": dict(_EST, tau_rate_max=700.0),
    "est_deriv": dict(_EST, deriv_source=1, accel_source=1, x2_source=1, t_pose_filter=0.1),
    "est2_terms0": dict(_EST, model_terms=0, q_dist=0.5),
}


def options(out: Path) -> int:
    """The ASMC under every option set of OPTION_SETS, in-process; one .npz of all output arrays."""
    import numpy as np
    import cosim
    from cosim import scenarios as scn
    from cosim.engine.inprocess import run_closed_loop
    arrays = {}
    lab = dict(scn.load("lab-circle").plant)
    case1 = dict(x0=5.0, y0=-3.2, theta0=math.pi / 2)
    for name, ctrl in OPTION_SETS.items():
        # the motor-lag sets on a plant with that lag (the controller is told it)
        for tag, plant, tc, stop in (("lab", dict(lab, motor_lag=0.03) if "lag" in name else lab, 0.005, 4.0),
                                     ("case1", case1, None, 1.5)):
            try:
                res = run_closed_loop("asmc", 1, stop, 1e-3, plant=plant, ctrl=dict(ctrl), controller_period=tc)
            except (OverflowError, ValueError, ZeroDivisionError) as exc:   # est1_lag on case 1 overflows
                res = {"error": np.frombuffer(repr(exc).encode(), dtype=np.uint8)}
            arrays.update({f"{name}/{tag}/{k}": v for k, v in res.items()})
    res = run_closed_loop("asmc_lab", 1, 4.0, 1e-3, plant=lab, controller_period=0.005)
    arrays.update({f"asmc_lab/lab/{k}": v for k, v in res.items()})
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
    o = sub.add_parser("options")
    o.add_argument("out", type=Path)
    ca = sub.add_parser("compare-arrays")
    ca.add_argument("a", type=Path)
    ca.add_argument("b", type=Path)
    a = ap.parse_args(argv)
    if a.cmd == "inprocess":
        return inprocess(a.out, a.stop_time)
    if a.cmd == "options":
        return options(a.out)
    if a.cmd == "compare-arrays":
        return compare_arrays(a.a, a.b)
    return run(a.out.resolve(), a.stop_time, a.fmu_dir) if a.cmd == "run" else compare(a.ref, a.out)


if __name__ == "__main__":
    raise SystemExit(main())
