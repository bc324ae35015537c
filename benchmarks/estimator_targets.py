"""Every target row of issue 22 for an ASMC option set, in the in-process loop (equal to the FMUs).

    python benchmarks/estimator_targets.py                            # the estimator set of the lab scenarios
    python benchmarks/estimator_targets.py --set q_dist=0.5           # that set with a change
    python benchmarks/estimator_targets.py --base previous --rows 1,5 # the lab set before it, two rows

One run at a time (a shared machine): about 40 runs of 20-60 s simulated, a few minutes.
The lab-starts row draws the study's own 20 starts (cosim/studies/lab-starts.toml).
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cosim.report import lab_report                                         # noqa: E402
from cosim.engine.inprocess import run_closed_loop                          # noqa: E402
from cosim.engine.runner import metrics_of                                   # noqa: E402
from controller.asmc_lab import ESTIMATOR_FIELDS, lab_set                   # noqa: E402

STEP = 1e-3
NOISE = lab_report.NOISE
PREVIOUS_LAB_SET = lab_report.PREVIOUS_LAB_SET   # the lab scenarios' [asmc] table before issue 22
# The [asmc] table of the lab scenarios, from its one source, AsmcLabParams' defaults
# (controller/asmc_lab.py; tests/test_asmc_lab.py derives the scenarios' tables from it).
# What the robot is, as the controller is told it: tau_max = the motors' limit, motor_lag = their
# lag, sigma_* = the sensors' data sheet.  The rows below change the robot and tell the controller.
ESTIMATOR_SET = lab_set(ESTIMATOR_FIELDS)


def scenario(curve, period, keep, table):
    """lab_report's condition: the plant parameters in ``keep`` kept (None = all), the rest off."""
    sc = lab_report.scenario_for(curve, ("", period, keep), True if table is None else dict(table), "asmc")
    return sc


def run(sc, stop=None):
    ctrl = sc.controller_params("asmc")
    a = run_closed_loop("asmc", None, stop or sc.stop_time, STEP, plant=sc.plant, ctrl=ctrl,
                        controller_period=sc.controller_period)
    return metrics_of(a, ctrl["trajectory"], STEP, sc.plant)


def rows(table):
    """(row label, condition, [(metric, bound)], scenario) for every target row."""
    out = []

    def add(label, cond, checks, sc):
        out.append((label, cond, checks, sc))

    err, rip, pk, sat = ("max_error_after_10s_m", "torque_ripple_rms_after_4s_Nm", "peak_torque_2_to_4s_Nm",
                         "saturated_fraction")
    add("1 all lab conditions, Tc 5 ms", "lab-circle", [(err, 0.015), (rip, 1.0)],
        scenario("lab-circle", None, None, table))
    add("2 lab noise and encoders, no limit, Tc 5 ms", "lab-circle", [(err, 0.015), (rip, 1.0)],
        scenario("lab-circle", 0.005, NOISE + ("encoder_cpr",), table))
    for told in (True, False):
        sc = scenario("lab-circle", None, None, table)
        for k in NOISE:
            sc.plant[k] = 2.0 * sc.plant[k]
            if told:
                sc.per_controller["asmc"][k] = sc.plant[k]
        add(f"3 lab noise x2, Tc 5 ms ({'controller told' if told else 'controller not told'})", "lab-circle",
            [(err, 0.02), (rip, 2.0)], sc)
    for told in (True, False):
        sc = scenario("lab-circle", None, None, table)
        sc.plant["motor_lag"] = 0.03
        if told:
            sc.per_controller["asmc"]["motor_lag"] = 0.03
        add(f"4 all lab + motor lag 30 ms ({'controller told' if told else 'controller not told'})",
            "lab-circle", [(err, 0.03), (sat, 0.10)], sc)
    for tc in (0.001, 0.005):
        add(f"5 slip onset, perfect sensors, no limit, Tc {tc * 1e3:.0f} ms", "lab-circle", [(pk, 30.0)],
            scenario("lab-circle", tc, (), table))
    for tc in (0.001, 0.002, 0.005, 0.010):
        add(f"6 perfect sensors, Tc {tc * 1e3:.0f} ms", "lab-circle", [(err, 0.015), (rip, 0.1)],
            scenario("lab-circle", tc, (), table))
    for curve, bound in (("lab-trifolium", 0.041), ("lab-figure-eight", 0.041)):
        add(f"8 {curve}, all lab conditions", curve, [(err, bound)], scenario(curve, None, None, table))
    return out


def starts(table):
    """Row 7: the lab-starts study's 20 starts with this set; (settled, latest settling s)."""
    from cosim.sweeps.cases import expand
    from cosim.sweeps.study import load_study
    study = load_study(ROOT / "cosim" / "studies" / "lab-starts.toml")
    settled, latest = 0, 0.0
    cases = [c for c in expand(study) if c["controller"] == "asmc"]
    for c in cases:
        ctrl = dict(c["ctrl"]) if table is None else dict(study.scenario.controller, **table)
        a = run_closed_loop("asmc", None, study.stop_time, STEP, plant=c["plant"], ctrl=ctrl,
                            controller_period=study.scenario.controller_period)
        m = metrics_of(a, ctrl["trajectory"], STEP, c["plant"])
        ts = m["settle_time_5cm_s"]
        if ts is not None:
            settled += 1
            latest = max(latest, ts)
    return settled, len(cases), latest


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", choices=("estimator", "previous"), default="estimator",
                    help="the estimator set (the lab scenarios' table) or the lab set before it")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--rows", default="", help="comma-separated row numbers (default all)")
    args = ap.parse_args(argv)
    table = dict(PREVIOUS_LAB_SET if args.base == "previous" else ESTIMATOR_SET)
    for s in args.set:
        k, v = s.split("=", 1)
        table[k] = int(v) if v.lstrip("-").isdigit() else float(v)
    want = {int(r) for r in args.rows.split(",") if r}
    print(f"option set: {table}")
    print("| row | figure | target | measured | |")
    print("|---|---|---|---|---|")
    for label, _, checks, sc in rows(table):
        if want and int(label.split()[0]) not in want:
            continue
        t0 = time.time()
        m = run(sc)
        for key, bound in checks:
            v = m[key]
            ok = v is not None and math.isfinite(v) and v <= bound
            print(f"| {label} | {key} | <= {bound:g} | {'-' if v is None else f'{v:.4g}'} | "
                  f"{'met' if ok else '**missed**'} |", flush=True)
        print(f"<!-- {label}: {time.time() - t0:.1f} s wall -->", file=sys.stderr)
    if not want or 7 in want:
        n, total, latest = starts(table)
        print(f"| 7 lab-starts study | within 5 cm by 20 s | 20 of 20 | {n} of {total}, latest {latest:.2f} s | "
              f"{'met' if n == total else '**missed**'} |")


if __name__ == "__main__":
    main()
