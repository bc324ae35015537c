"""The MuJoCo plant's cost per master step against WmrPlant's (docs/mujoco.md, "Cost").

  python benchmarks/bench_mujoco.py [--seconds 5] [--repeats 3] [--fmu-dir build/fmus]

Rows: (a) the plant's step alone in-process, ideal sensors and the lab's (plant.step with the
torques of a closed loop replayed), (b) the closed loop with the ASMC through the FMUs and our
master (what one master step costs, controller included), on the scenario mujoco-circle and the
same case on WmrPlant.  Repeats are interleaved; medians in microseconds per 1 ms step.
"""
from __future__ import annotations

import argparse
import math
import statistics
import time
from pathlib import Path

from cosim.engine.inprocess import run_closed_loop
from cosim.engine.runner import run_one
from cosim.scenarios import load
from plant.mujoco.params import MujocoParams
from plant.mujoco.plant import MujocoPlant
from plant.wmr import Plant, PlantParams

CASE = dict(x0=5.0, y0=-3.2, theta0=math.pi / 2, dist_on=0, tau_limit=20.0)
LAB = dict(sigma_pose=0.002, sigma_theta=0.002, sigma_vel=0.02, sigma_omega=0.01, sigma_acc=0.2,
           encoder_cpr=2048, sensor_period=0.005, noise_seed=1)
H = 1e-3


def _torques(seconds: float):
    res = run_closed_loop("asmc", stop_time=seconds, plant=dict(CASE, slip_on=0), ctrl={"trajectory": 1})
    return list(zip(res["tau_R"].tolist(), res["tau_L"].tolist()))[:-1]


def plant_step(make, taus) -> float:
    """Microseconds per plant step over the replayed torques."""
    pl = make()
    t0 = time.perf_counter()
    for k, (a, b) in enumerate(taus):
        pl.step(k * H, H, a, b)
    return (time.perf_counter() - t0) / len(taus) * 1e6


def master_step(scenario, seconds: float, fmu_dir: Path, plant_model: str) -> float:
    sc = load(scenario)
    sc.plant_model = plant_model
    if plant_model == "wmr":
        sc.plant = dict(CASE, slip_on=0, m11_wheel_term=1)
    r = run_one(sc, "asmc", step=H, stop_time=seconds, fmu_dir=fmu_dir, out_dir=None)
    assert r.status == "ok", r.error
    return r.wall_s / r.steps * 1e6


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="simulated seconds per sample (default 5)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--fmu-dir", type=Path, default=None, help="FMUs to use (default: build/fmus, built if needed)")
    args = ap.parse_args(argv)
    fmu_dir = args.fmu_dir
    if fmu_dir is None:
        from fmu_src.build import DEFAULT_OUT, ensure_fmus
        ensure_fmus(DEFAULT_OUT, quiet=True)
        fmu_dir = DEFAULT_OUT
    taus = _torques(args.seconds)
    rows = {
        "(a) WmrPlant.step, ideal": lambda: plant_step(lambda: Plant(PlantParams(**CASE, slip_on=0)), taus),
        "(a) MujocoPlant.step, ideal": lambda: plant_step(lambda: MujocoPlant(MujocoParams(**CASE, mu_R=5.0, mu_L=5.0)), taus),
        "(a) WmrPlant.step, lab sensors": lambda: plant_step(lambda: Plant(PlantParams(**CASE, **LAB, slip_on=0)), taus),
        "(a) MujocoPlant.step, lab sensors": lambda: plant_step(
            lambda: MujocoPlant(MujocoParams(**CASE, **LAB, mu_R=5.0, mu_L=5.0)), taus),
        "(b) master step, ASMC + WmrPlant.fmu": lambda: master_step("mujoco-circle", args.seconds, fmu_dir, "wmr"),
        "(b) master step, ASMC + MujocoPlant.fmu": lambda: master_step("mujoco-circle", args.seconds, fmu_dir, "mujoco"),
    }
    got = {k: [] for k in rows}
    for _ in range(args.repeats):
        for k, fn in rows.items():
            got[k].append(fn())
    med = {k: statistics.median(v) for k, v in got.items()}
    print(f"{'variant':42} {'us/step':>9}  (median of {args.repeats}, {args.seconds:g} s of 1 ms steps)")
    for k, v in med.items():
        print(f"{k:42} {v:9.1f}")
    print(f"MuJoCo / WmrPlant: plant step x{med['(a) MujocoPlant.step, ideal'] / med['(a) WmrPlant.step, ideal']:.1f}, "
          f"master step x{med['(b) master step, ASMC + MujocoPlant.fmu'] / med['(b) master step, ASMC + WmrPlant.fmu']:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
