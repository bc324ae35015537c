"""The measured tables of docs/your-robot.md: ``python cosim/your_robot.py [--jobs N] [--out DIR]``.

Three robots (the paper's, a small 4 kg one, a 30 kg one) on the three shipped user paths
(cosim/scenarios/lab-route.toml, lab-rest-to-rest.toml, lab-lane-change.toml), each under
the lab conditions of those scenarios at 200 Hz, the ASMC's lab set (``asmc_lab``,
AsmcLabController) beside DOSM.  Each run is an FMU run through
cosim.engine.runner.run_one, as ``python cosim/run.py`` makes it, with the robot's data in
the plant (the true robot) and in the controller's nominal model.  The document's prose is
hand-written; this module rewrites only the blocks between ``<!-- your_robot:NAME -->`` and
``<!-- /your_robot -->``.
"""
from __future__ import annotations

import argparse
import json
import os
import re
from concurrent.futures import ProcessPoolExecutor
from copy import deepcopy
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

from controller.asmc_lab import AsmcLabParams
from cosim import scenarios as scn
from cosim.record.safe_io import write_atomic
from plant.robot import WmrParams, mass_matrix
from plant.wmr import PlantParams

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "your-robot.md"
PATHS = ("lab-route", "lab-rest-to-rest", "lab-lane-change")
CONTROLLERS = (("ASMC (lab set)", "asmc_lab"), ("DOSM", "dosm"))
STEP = 1e-3
LAB_TAU = 20.0        # N.m, the lab scenarios' motors; the paper's disturbance (27) is sized for them
DIST_KEYS = ("dist_bias_R", "dist_bias_L", "dist_amp_R", "dist_amp_L")


def wheel_inertias(m_w: float, r: float, width: float) -> Tuple[float, float]:
    """(I_w, I_D) in kg.m2 of a wheel taken as a uniform solid cylinder of mass m_w (kg),
    radius r and width (m): I_w = m r^2 / 2 about its axle, I_D = m r^2 / 4 + m w^2 / 12
    about a diameter (any dynamics text, e.g. Meriam and Kraige, Dynamics, table D/4)."""
    return 0.5 * m_w * r * r, 0.25 * m_w * r * r + m_w * width * width / 12.0


def box_inertia(m: float, length: float, width: float) -> float:
    """I_G in kg.m2 of a platform taken as a uniform box of mass m (kg), length and width (m),
    about the vertical axis through its centre: m (l^2 + w^2) / 12."""
    return m * (length * length + width * width) / 12.0


def _robot(label: str, how: str, tau_max: float, m_G: float, m_w: float, r: float, b: float, a: float,
           wheel_width: float, length: float, width: float) -> Dict:
    I_w, I_D = wheel_inertias(m_w, r, wheel_width)
    return {"label": label, "how": how, "tau_max": tau_max,
            "model": {"m_G": m_G, "m_w": m_w, "I_w": I_w, "I_D": I_D,
                      "I_G": box_inertia(m_G, length, width), "r": r, "b": b, "a": a}}


_P = WmrParams()
ROBOTS: Tuple[Dict, ...] = (
    {"label": "paper", "how": "the paper's section 4 (its inertias as printed)", "tau_max": LAB_TAU,
     "model": {k: getattr(_P, k) for k in ("m_G", "m_w", "I_w", "I_D", "I_G", "r", "b", "a")}},
    _robot("4 kg", "3.4 kg box 0.35 m x 0.30 m, 0.3 kg wheels 3 cm wide, CoM 3 cm ahead of the axle",
           3.0, m_G=3.4, m_w=0.3, r=0.05, b=0.15, a=0.03, wheel_width=0.03, length=0.35, width=0.30),
    _robot("30 kg", "26 kg box 0.70 m x 0.50 m, 2 kg wheels 5 cm wide, r = 0.1 m, b = 0.25 m, CoM 0.1 m ahead",
           40.0, m_G=26.0, m_w=2.0, r=0.10, b=0.25, a=0.10, wheel_width=0.05, length=0.70, width=0.50),
)


def authority(robot: Dict) -> Tuple[float, float]:
    """(straight-line acceleration, yaw acceleration) the motors' limit gives the robot at rest,
    m/s2 and rad/s2: eq (3) with both torques +tau_max, then +-tau_max, on (m11 +- m12)."""
    p = WmrParams(**robot["model"])
    m11, m12 = mass_matrix(p)
    t = robot["tau_max"]
    return p.r * t / (m11 + m12), p.r * t / (p.b * (m11 - m12))


def scenario_for(path: str, robot: Dict, controller: str) -> scn.Scenario:
    """Shipped scenario ``path`` with ``robot`` as the plant and as the controller's nominal model.

    The plant's torque limit is the robot's motors', the disturbance (27) is scaled by
    tau_max / 20 N.m (the share of the motors' torque it has on the lab robot), and the lab
    set and DOSM are told the limit (tau_max); DOSM keeps the scenario's gains, as in lab-route.
    """
    sc = deepcopy(scn.load(path))
    model, tau = dict(robot["model"]), robot["tau_max"]
    sc.plant.update(model, tau_limit=tau)
    base = PlantParams()
    for k in DIST_KEYS:
        sc.plant[k] = getattr(base, k) * tau / LAB_TAU
    table = dict(sc.per_controller.get(controller, {}))
    table.update(model)
    if controller in ("asmc_lab", "dosm"):
        table["tau_max"] = tau
    sc.per_controller[controller] = table
    return sc


def q_dist_for(robot: Dict) -> float:
    """The lab set's q_dist (m2/s5) scaled by the square of the robot's acceleration authority
    against the lab robot's: a load torque that is a fixed share of the motors' is an
    acceleration D in proportion to a_max, and the world-frame D turns with the robot in a
    corner at a rate |D| omega, whose square the intensity q_dist of D_dot follows."""
    return round(AsmcLabParams().q_dist * (authority(robot)[0] / authority(ROBOTS[0])[0]) ** 2, 3)


# What a user changes first, one at a time, on the paper's robot on lab-route (the ASMC's lab
# set): (label, controller period s, lab-set values, plant values, robot index).  The estimator's
# disturbance time constant tau_D = sqrt(h R_acc / q_dist) (docs/estimator.md, to first order)
# stays 0.08 s at another period h with q_dist = 0.03 h / 5 ms.
VARIATIONS: Tuple[Tuple[str, float, Dict, Dict, int], ...] = (
    ("200 Hz (the table above)", 0.005, {}, {}, 0),
    ("100 Hz, q_dist 0.03", 0.010, {}, {}, 0),
    ("100 Hz, q_dist 0.06 (= 0.03 h / 5 ms)", 0.010, {"q_dist": 0.06}, {}, 0),
    ("500 Hz, q_dist 0.03", 0.002, {}, {}, 0),
    ("500 Hz, q_dist 0.012 (= 0.03 h / 5 ms)", 0.002, {"q_dist": 0.012}, {}, 0),
    ("no accelerometer (est_acc = 0)", 0.005, {"est_acc": 0}, {}, 0),
    ("nominal m_G and I_G 30 % low (the robot is heavier)", 0.005, {"m_G": 7.0, "I_G": 2.8}, {}, 0),
    ("sensor noise twice what sigma_* says", 0.005, {},
     {"sigma_pose": 0.004, "sigma_theta": 0.004, "sigma_vel": 0.04, "sigma_omega": 0.02, "sigma_acc": 0.4}, 0),
    ("4 kg robot, the paper's disturbance unscaled (up to 3 N.m on 3 N.m motors)", 0.005, {},
     {"dist_bias_R": 2.0, "dist_bias_L": 1.0, "dist_amp_R": 1.0, "dist_amp_L": 1.0}, 1),
    ("4 kg robot, q_dist = 0.03 (a_max / 9.9)^2 = %g" % q_dist_for(ROBOTS[1]), 0.005,
     {"q_dist": q_dist_for(ROBOTS[1])}, {}, 1),
    ("4 kg robot, q_dist = 0.3", 0.005, {"q_dist": 0.3}, {}, 1),
    ("30 kg robot, q_dist = 0.03 (a_max / 9.9)^2 = %g" % q_dist_for(ROBOTS[2]), 0.005,
     {"q_dist": q_dist_for(ROBOTS[2])}, {}, 2),
    ("30 kg robot, q_dist = 0.3", 0.005, {"q_dist": 0.3}, {}, 2),
    # DOSM's switching gain is a torque: on 3 N.m motors its 10 N.m relay is always at the limit
    ("4 kg robot, DOSM with K_s = 1.5 N.m (its 10 N.m x 3/20)", 0.005, {"K_s": 1.5}, {}, 1),
)
VARIATION_PATH = "lab-route"


def variation_scenario(i: int) -> scn.Scenario:
    """The scenario of VARIATIONS[i] (the lab set on lab-route, one thing changed)."""
    label, period, ctrl, plant, ri = VARIATIONS[i]
    sc = scenario_for(VARIATION_PATH, ROBOTS[ri], variation_controller(i))
    sc.controller_period = period
    sc.plant.update(plant, sensor_period=period)      # the sensors sample with the loop
    sc.per_controller[variation_controller(i)].update(ctrl)
    return sc


def variation_controller(i: int) -> str:
    """The controller of VARIATIONS[i]: DOSM where its own gain changes, else the lab set."""
    return "dosm" if "K_s" in VARIATIONS[i][2] else "asmc_lab"


def _job(args) -> Dict:
    """One run: ("table", path, robot index, controller, fmu_dir) or ("variation", index, fmu_dir)."""
    from cosim.engine.runner import run_one
    if args[0] == "variation":
        _, i, fmu_dir = args
        sc, controller, tags = variation_scenario(i), variation_controller(i), {"variation": VARIATIONS[i][0]}
    else:
        _, path, ri, controller, fmu_dir = args
        sc, tags = scenario_for(path, ROBOTS[ri], controller), {"path": path, "robot": ROBOTS[ri]["label"]}
    res = run_one(sc, controller, step=STEP, stop_time=sc.stop_time, fmu_dir=Path(fmu_dir), out_dir=None)
    row = res.as_json()
    row.update(tags)
    return row


def run_all(fmu_dir: Path, jobs: int, variations: bool = True) -> List[Dict]:
    """The runs of the main table (robots x paths x controllers) and of the variations, as rows."""
    work = [("table", p, ri, c, str(fmu_dir)) for ri in range(len(ROBOTS)) for p in PATHS for _, c in CONTROLLERS]
    if variations:      # the first is a row of the main table
        work += [("variation", i, str(fmu_dir)) for i in range(1, len(VARIATIONS))]
    if jobs > 1:
        import multiprocessing
        with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("fork")) as pool:
            return list(pool.map(_job, work))
    return [_job(w) for w in work]


# --- the tables ------------------------------------------------------------------------------
FIGURES = (("err10 (m)", "max_error_after_10s_m", "{:.4f}"),
           ("ripple (N.m)", "torque_ripple_rms_after_4s_Nm", "{:.3f}"),
           ("peak (N.m)", "peak_torque_Nm", "{:.1f}"),
           ("sat", "saturated_fraction", "{:.3f}"))


def robots_table() -> List[str]:
    """The robots' data (SI), as set in [plant] and in both controllers' tables."""
    keys = ("m_G", "m_w", "I_w", "I_D", "I_G", "r", "b", "a")
    out = ["| robot | " + " | ".join(keys) + " | tau_max (N.m) | a_max (m/s2) | yaw acc. max (rad/s2) | "
           "disturbance (27) | how the inertias were chosen |",
           "|" + "---|" * (len(keys) + 6)]
    for rb in ROBOTS:
        acc, yaw = authority(rb)
        s = rb["tau_max"] / LAB_TAU
        dist = "as printed" if s == 1.0 else f"x {s:g}"
        out.append("| " + " | ".join([rb["label"]] + [f"{rb['model'][k]:.4g}" for k in keys]
                                     + [f"{rb['tau_max']:g}", f"{acc:.1f}", f"{yaw:.0f}", dist, rb["how"]]) + " |")
    return out


def _cell(row: Optional[Dict], key: str, fmt: str) -> str:
    if row is None:
        return "-"
    if row["status"] != "ok":
        return row["status"]
    v = row.get(key)
    return "-" if v is None else fmt.format(v)


def results_table(rows: List[Dict]) -> List[str]:
    """err10, ripple, peak torque and saturated share of every robot x path, ASMC beside DOSM."""
    by = {(r["robot"], r["path"], r["controller"]): r for r in rows if "robot" in r}
    head = ["robot", "path"] + [f"{t} {f}" for t, _ in CONTROLLERS for f, _, _ in FIGURES]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for rb in ROBOTS:
        for path in PATHS:
            cells = [rb["label"], path]
            for _, c in CONTROLLERS:
                r = by.get((rb["label"], path, c))
                cells += [_cell(r, key, fmt) for _, key, fmt in FIGURES]
            out.append("| " + " | ".join(cells) + " |")
    return out


def variations_table(rows: List[Dict]) -> List[str]:
    """The VARIATIONS, the ASMC's lab set on lab-route; the first is the main table's row."""
    by = {r["variation"]: r for r in rows if "variation" in r}
    first = next((r for r in rows if r.get("robot") == ROBOTS[0]["label"] and r.get("path") == VARIATION_PATH
                  and r["controller"] == "asmc_lab"), None)
    head = ["what changed (the paper's robot unless named, lab-route, ASMC lab set unless named)"] + [
        f for f, _, _ in FIGURES]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for i, (label, *_rest) in enumerate(VARIATIONS):
        r = first if i == 0 else by.get(label)
        out.append("| " + " | ".join([label] + [_cell(r, key, fmt) for _, key, fmt in FIGURES]) + " |")
    return out


def summary_lines(rows: List[Dict]) -> List[str]:
    """One sentence per controller: its worst err10 over every robot and path."""
    out = []
    for title, c in CONTROLLERS:
        mine = [r for r in rows if r["controller"] == c and "robot" in r]
        bad = [r for r in mine if r["status"] != "ok" or r.get("max_error_after_10s_m") is None]
        ok = [r for r in mine if r not in bad]
        if ok:
            w = max(ok, key=lambda r: r["max_error_after_10s_m"])
            sat = max(r.get("saturated_fraction") or 0.0 for r in ok)
            out.append(f"- {title}: worst err10 {w['max_error_after_10s_m']:.4f} m ({w['robot']}, {w['path']}) "
                       f"over {len(ok)} runs, saturated at most {sat:.1%} of the steps"
                       + (f"; {len(bad)} runs failed" if bad else "") + ".")
        elif bad:
            out.append(f"- {title}: all {len(bad)} runs failed.")
    return out


BLOCK = re.compile(r"(<!-- your_robot:(\w+) -->\n).*?(<!-- /your_robot -->)", re.S)


def render_into(text: str, rows: Optional[List[Dict]]) -> str:
    """``text`` with its generated blocks replaced; the results blocks only when rows are given."""
    blocks = {"robots": robots_table}
    if rows is not None:
        blocks.update(results=lambda: results_table(rows), summary=lambda: summary_lines(rows),
                      variations=lambda: variations_table(rows))

    def sub(m):
        name = m.group(2)
        if name not in blocks:
            if name in ("results", "summary", "variations"):
                return m.group(0)
            raise ValueError(f"{DOC.name}: unknown generated block {name!r}")
        return m.group(1) + "\n".join(blocks[name]()) + "\n" + m.group(3)

    return BLOCK.sub(sub, text)


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="python cosim/your_robot.py", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, help="also write the runs' metrics.json into this folder")
    ap.add_argument("--doc", type=Path, default=DOC, help="document to update (default docs/your-robot.md)")
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1),
                    help="parallel processes (default 2)")
    ap.add_argument("--fmu-dir", type=Path, help="FMU folder (default: build/fmus, built when stale)")
    ap.add_argument("--from-runs", type=Path, metavar="METRICS_JSON",
                    help="render from a metrics.json this command wrote with --out, without running")
    ap.add_argument("--no-variations", action="store_true", help="run the main table's 18 runs only")
    ap.add_argument("--tables-only", action="store_true",
                    help="rewrite the robots' data table only (no runs; the measured tables stay)")
    args = ap.parse_args(argv)
    rows = None
    if args.from_runs is not None:
        rows = json.loads(args.from_runs.read_text())
    elif not args.tables_only:
        fmu_dir = args.fmu_dir
        if fmu_dir is None:
            from fmu_src.build import DEFAULT_OUT, ensure_fmus
            ensure_fmus(DEFAULT_OUT)
            fmu_dir = DEFAULT_OUT
        rows = run_all(fmu_dir, max(1, args.jobs), variations=not args.no_variations)
    if args.out and rows is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        write_atomic(args.out / "metrics.json", json.dumps(rows, indent=2) + "\n")
    write_atomic(args.doc, render_into(args.doc.read_text(), rows))
    print(f"wrote {args.doc}" + (f" ({len(rows)} runs)" if rows is not None else " (robots table)"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
