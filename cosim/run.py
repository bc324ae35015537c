"""Run the paper's scenarios through the FMUs and report how the controllers did.

Examples:
  python cosim/run.py                                  # both paper scenarios x ASMC and DOSM, 1 ms
  python cosim/run.py --scenario paper-circle --controller asmc --step 1e-4
  python cosim/run.py --scenario my-case.toml --set plant.m_G=12 --set asmc.k3=600
  python cosim/run.py --stop-time 5 --out runs/quick --order jacobi
  python cosim/run.py --list                           # scenarios and parameters
  python cosim/run.py --ssp build/WmrClosedLoop.ssp    # an SSP's system, with its parameter bindings
  python cosim/run.py --fmi 3                          # the FMI 3.0 FMUs (build/fmus3, pythonfmu3)
  python cosim/run.py --plant mujoco --set plant.mu_R=0.5   # the robot in MuJoCo (docs/mujoco.md)
  rerun runs/latest/compare-paper-circle.rrd           # look at a comparison
  python cosim/run.py --repair runs/latest/paper-circle-asmc.rrd   # a recording cut by a kill
"""
from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import List, Optional, Sequence

import cosim  # noqa: I001 -- first: loads the compiled models, if any, before plant/controller
from controller import registry
from cosim import scenarios as scn
from cosim.engine.checks import (UsageError, check_controller_period, check_controllers, check_fmu_dir,
                                 check_out_dir, check_step_count, interrupted_exit_code, usage_error)
from cosim.engine.fmi import unpacked
from cosim.engine.metrics import METRIC_ROWS
from cosim.engine.plants import apply_plant, apply_sets, check_mujoco_plants
from cosim.engine.runner import RunResult, install_signal_handlers, stop_signal
from cosim.engine.schedule import ORDERS
from cosim.engine.watchdog import DEFAULT_RUN_TIMEOUT_S, run_jobs
from cosim.record.safe_io import WriteError, write_atomic

TABLE_ROWS = METRIC_ROWS + (
    ("steps", "steps", "{:d}"),
    ("wall time (s)", "wall_s", "{:.2f}"),
)


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python cosim/run.py", description=__doc__.split("\n\n")[0],
        epilog="Examples:\n" + __doc__.split("Examples:\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", action="append", metavar="NAME|FILE.toml",
                    help=f"scenario to run (repeatable; default: {', '.join(scn.DEFAULT_SCENARIOS)})")
    ap.add_argument("--controller", action="append", metavar="NAME",
                    help=f"controller: {', '.join(registry.names())} (repeatable; default: "
                         f"{' and '.join(registry.default_names())})")
    ap.add_argument("--step", type=float, default=None,
                    help="communication step in s (default 1e-3; with --ssp, the SSP's step)")
    ap.add_argument("--stop-time", type=float, help="stop time in s (default: the scenario's)")
    ap.add_argument("--controller-period", type=float, metavar="S",
                    help="controller period in s, a whole multiple of --step (default: the "
                         "scenario's controller_period, else the step)")
    ap.add_argument("--out", type=Path, default=Path("runs/latest"), help="output folder (default runs/latest)")
    ap.add_argument("--order", choices=ORDERS, default="gauss-seidel",
                    help="master ordering (default gauss-seidel; see cosim/engine/master.py)")
    ap.add_argument("--set", action="append", default=[], metavar="TABLE.NAME=VALUE",
                    help="override a parameter: plant.m_G=12, asmc.k3=600, controller.d=0.2 (repeatable)")
    ap.add_argument("--plant", choices=scn.PLANT_MODELS, default=None,
                    help="the plant: wmr (plant/wmr.py, the paper's model) or mujoco (MujocoPlant, needs "
                         "pip install -e '.[mujoco]'); default: each scenario's [plant] model, else wmr")
    ap.add_argument("--fmu-dir", type=Path, help="use the FMUs in this folder instead of building build/fmus")
    ap.add_argument("--fmi", type=int, choices=(2, 3), default=2,
                    help="FMI version of the FMUs (default 2: build/fmus; 3: build/fmus3, built with pythonfmu3)")
    ap.add_argument("--jobs", type=int, default=0, help="parallel processes (default: one per core, at most one per run)")
    ap.add_argument("--connect", metavar="URL",
                    help="also stream to a running Rerun viewer, e.g. rerun+http://127.0.0.1:9876/proxy")
    ap.add_argument("--timeout", type=float, default=DEFAULT_RUN_TIMEOUT_S, metavar="SECONDS",
                    help=f"wall time a run may take before its process is killed and it is recorded "
                         f"as timeout (default {DEFAULT_RUN_TIMEOUT_S:g})")
    ap.add_argument("--repair", type=Path, metavar="FILE.rrd",
                    help="write FILE.repaired.rrd: a verified copy of a recording cut by a kill, with "
                         "every block it holds; then exit")
    ap.add_argument("--no-progress", action="store_true", help="no progress bars")
    ap.add_argument("-v", "--verbose", action="store_true", help="say whether the host runs compiled models")
    ap.add_argument("--list", action="store_true", help="list scenarios and parameters, then exit")
    ap.add_argument("--ssp", type=Path, metavar="FILE.ssp",
                    help="run the system of an SSP file (its FMUs, connections, ParameterBindings, "
                         "step and stop time) instead of scenarios; libcosim's order is --order jacobi")
    return ap


_apply_sets = apply_sets   # the name tests/test_fuzz_inputs.py and test_hostile_input.py call


def _check_times(step: float, stop: float, where: str) -> None:
    if not (math.isfinite(step) and step > 0):
        raise UsageError(f"--step {step!r} must be a positive number of seconds (e.g. 1e-3)")
    if not (math.isfinite(stop) and stop > 0):
        raise UsageError(f"stop time {stop!r} s of {where} must be after the start time 0 s")
    if step > stop:
        raise UsageError(f"--step {step!r} s is larger than the run ({where}: stop time {stop!r} s)")
    n = check_step_count(step, stop, "--step")
    if abs(n * step - stop) > 1e-9 * max(1.0, stop):
        raise UsageError(f"stop time {stop!r} s of {where} is not a whole number of steps of {step!r} s")


def _check_timeout(timeout: float) -> None:
    if not (math.isfinite(timeout) and timeout > 0):
        raise UsageError(f"--timeout {timeout!r} must be a positive number of seconds of wall time")


def _check_fmu_versions(fmu_dir: Path, controllers: Sequence[str], fmi: int, plants) -> None:
    """UsageError unless every FMU the run needs in ``fmu_dir`` is of FMI version ``fmi``."""
    from cosim.engine.fmi import check_fmu_file
    from cosim.engine.system import fmu_paths
    for path in {p: None for plant in plants for p in fmu_paths(fmu_dir, controllers, plant).values()}:
        version = check_fmu_file(path).fmiVersion
        if not version.startswith(str(fmi)):
            raise UsageError(f"{path} is an FMI {version} FMU, not FMI {fmi}.0: give --fmi "
                             f"{version[0]} or another --fmu-dir")


def _list() -> int:
    print("scenarios (cosim/scenarios/*.toml, or any .toml file):")
    for name in scn.available():
        sc = scn.load(name)
        print(f"  {name:<20} {sc.stop_time:>5.0f} s  {sc.description}")
    for table, title, model in (("plant", "plant", "wmr"), ("plant", 'plant] model = "mujoco" [--plant mujoco', "mujoco"),
                                *((c, f"{c} (and controller.)", "wmr") for c in registry.names())):
        print(f"\n[{title}] parameters:")
        for name, meta in scn.param_meta(table, model).items():
            print(f"  {name:<16} {meta.get('unit', ''):<7} {meta['doc']}")
    return 0


def _write_failed(exc: WriteError) -> int:
    """The one paragraph of a file that could not be written; exit status 1."""
    print(f"error: {exc}. The files written before are complete; the run stopped here.",
          file=sys.stderr)
    return 1


def _repair(path: Path) -> int:
    from cosim.record.rrd_io import repair
    if not path.is_file():
        return usage_error(UsageError(f"--repair {path}: no such file"))
    try:
        out = repair(path)
    except WriteError as exc:
        return _write_failed(exc)
    except (OSError, RuntimeError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(f"{out}: a verified copy of {path} with every block it holds")
    return 0


def _route_lines(scenarios, stop_time: Optional[float]) -> List[str]:
    """One line per scenario on a user path: what the ReferenceGenerator played."""
    import numpy as np
    from cosim.engine.reference import needs_generator
    lines = []
    for sc in scenarios:
        if not needs_generator(sc.reference):
            continue
        path = sc.reference_path()
        stop = stop_time if stop_time is not None else sc.stop_time
        xy = np.array([path.sample(t)[:2] for t in np.linspace(0.0, stop, 4001)])
        length = float(np.hypot(*np.diff(xy, axis=0).T).sum())
        src = sc.reference.get("file") or (f"{len(sc.reference['waypoints'])} waypoints"
                                           if "waypoints" in sc.reference else "a sized curve")
        rest = f", at rest from {path.t_end:.1f} s" if math.isfinite(path.t_end) else ""
        lines.append(f"route of {sc.name}: {path.kind} path from {src}, smoothed and timed by the "
                     f"ReferenceGenerator FMU: {length:.1f} m in {stop:g} s{rest}")
    return lines


def _fmu_files(fmu_dir: Path, scenarios, controllers) -> List[Path]:
    """The FMU files the runs of scenarios x controllers open."""
    from cosim.engine.reference import REFERENCE, needs_generator
    from cosim.engine.system import PLANT, fmu_file
    return [Path(fmu_dir) / fmu_file(kind, sc.plant_model) for sc in scenarios
            for kind in (PLANT, *controllers, *([REFERENCE] if needs_generator(sc.reference) else []))]


def _table(results: List[RunResult]) -> str:
    cols = [(r.scenario, r.controller) for r in results]
    head = ["metric"] + [f"{s}/{c}" for s, c in cols]
    rows = [head]
    for label, key, fmt in TABLE_ROWS:
        row = [label]
        for r in results:
            v = getattr(r, key) if key in ("steps", "wall_s") else r.metrics.get(key)
            row.append("-" if v is None else (fmt.format(v) if r.status != "failed" or key == "steps" else "-"))
        rows.append(row)
    rows.append(["status"] + [r.status for r in results])
    widths = [max(len(r[i]) for r in rows) for i in range(len(head))]
    lines = ["  ".join(c.ljust(widths[0]) if i == 0 else c.rjust(widths[i]) for i, c in enumerate(row))
             for row in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _run_ssp(args) -> int:
    """--ssp FILE: the SSP's system through our master; <out>/<stem>.rrd and metrics.json."""
    from cosim.scenarios import Scenario
    from cosim.interop.ssp_reader import SspError, read_ssp
    try:
        if args.scenario or args.controller or args.set or args.fmu_dir or args.fmi != 2:
            raise UsageError("--ssp runs the system the SSP file describes: it does not combine with "
                             "--scenario, --controller, --set, --fmu-dir or --fmi (change the SSP's "
                             "bindings)")
        try:
            sy = read_ssp(args.ssp)
        except (SspError, OSError) as exc:
            raise UsageError(str(exc)) from None
    except UsageError as exc:
        return usage_error(exc)
    with sy:
        try:
            step = args.step if args.step is not None else sy.step
            if step is None:
                raise UsageError(f"{args.ssp} has no osp:FixedStepAlgorithm baseStepSize; give --step")
            stop = args.stop_time if args.stop_time is not None else sy.stop
            if stop is None:
                raise UsageError(f"{args.ssp} has no DefaultExperiment stopTime; give --stop-time")
            if sy.start != 0.0:
                raise UsageError(f"{args.ssp} starts at {sy.start} s; only start time 0 is supported")
            _check_times(step, stop, str(args.ssp))
            _check_timeout(args.timeout)
            check_out_dir(args.out)
        except UsageError as exc:
            return usage_error(exc)
        from cosim.engine.system import PLANT, kind_of_fmu

        def kind(inst):
            try:
                return kind_of_fmu(inst.path)
            except KeyError:
                return None
        ctrl = next((i for i in sy.instances if kind(i) not in (None, PLANT)), None)
        plant = next((i for i in sy.instances if kind(i) == PLANT), None)
        sc = Scenario(name=args.ssp.stem, path=args.ssp, stop_time=stop,
                      plant=dict(plant.parameters) if plant else {},
                      controller=dict(ctrl.parameters) if ctrl else {})
        args.out.mkdir(parents=True, exist_ok=True)
        import multiprocessing
        shared_stop = multiprocessing.get_context("fork").Value("i", 0)
        install_signal_handlers(shared_stop)
        job = dict(scenario=sc, controller=kind(ctrl) if ctrl else "-", step=step, stop_time=stop,
                   fmu_dir=sy.workdir, out_dir=args.out, order=args.order,
                   progress=not args.no_progress and sys.stderr.isatty(), connect=args.connect,
                   instances=sy.instances, connections=sy.connections, run_name=args.ssp.stem)
        [res] = run_jobs([job], 1, args.timeout, shared_stop)
    try:
        write_atomic(args.out / "metrics.json", json.dumps([res.as_json()], indent=2) + "\n")
    except WriteError as exc:
        return _write_failed(exc)
    print(_table([res]))
    if res.status != "ok":
        print(f"\n{res.scenario} {res.status}: {res.error}", file=sys.stderr)
    print(f"\n{args.ssp} ({args.order}) in {res.wall_s:.1f} s wall time; {res.recording} and "
          f"metrics.json in {args.out}/")
    if res.status == "interrupted":
        return interrupted_exit_code(stop_signal())
    return 1 if res.status in ("failed", "timeout") else 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = _parser().parse_args(argv)
    if args.verbose or cosim.MODELS_NOTE:
        print(f"models: {cosim.MODELS}", file=sys.stderr)
    if args.list:
        return _list()
    if args.repair is not None:
        return _repair(args.repair)
    if args.ssp is not None:
        return _run_ssp(args)
    if args.step is None:
        args.step = 1e-3
    try:
        names = args.scenario or list(scn.DEFAULT_SCENARIOS)
        try:
            scenarios = [scn.load(n) for n in names]
        except scn.ScenarioError as exc:
            raise UsageError(str(exc)) from None
        controllers = args.controller or list(registry.default_names())
        check_controllers(controllers)
        apply_plant(scenarios, args.plant)
        apply_sets(scenarios, args.set)
        for sc in scenarios:
            step = args.step
            stop = args.stop_time if args.stop_time is not None else sc.stop_time
            _check_times(step, stop, f"scenario {sc.name}")
            if args.controller_period is not None:
                sc.controller_period = args.controller_period
            check_controller_period(sc.controller_period, step, f"scenario {sc.name}")
        check_out_dir(args.out)
        if args.fmu_dir is not None:
            from cosim.engine.reference import REFERENCE, needs_generator
            user_path = any(needs_generator(sc.reference) for sc in scenarios)
            plants = sorted({sc.plant_model for sc in scenarios})
            for plant in plants:
                check_fmu_dir(args.fmu_dir, controllers + ([REFERENCE] if user_path else []), plant)
            _check_fmu_versions(args.fmu_dir, controllers, args.fmi, plants)
        _check_timeout(args.timeout)
        check_mujoco_plants(scenarios)
        if args.jobs < 0:
            raise UsageError(f"--jobs {args.jobs} must be 0 (automatic) or a positive number")
    except UsageError as exc:
        return usage_error(exc)

    fmu_dir = args.fmu_dir
    from fmu_src.build import Fmi3Unavailable, default_out, ensure_fmus, wrapper
    try:
        # FMI 3.0 FMUs run pythonfmu3 in this interpreter, whoever built them: check it first
        wrapper(args.fmi)
        if fmu_dir is None:
            fmu_dir = default_out(args.fmi)
            ensure_fmus(fmu_dir, fmi=args.fmi)
    except Fmi3Unavailable as exc:
        print(f"error: --fmi 3: {exc}", file=sys.stderr)
        return 2
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    import multiprocessing
    shared_stop = multiprocessing.get_context("fork").Value("i", 0)
    install_signal_handlers(shared_stop)
    progress = not args.no_progress and sys.stderr.isatty()
    jobs = []
    for sc in scenarios:
        stop = args.stop_time if args.stop_time is not None else sc.stop_time
        compare = len(set(controllers)) > 1   # a comparison recording needs the arrays
        for c in controllers:
            jobs.append(dict(scenario=sc, controller=c, step=args.step, stop_time=stop, fmu_dir=fmu_dir,
                             out_dir=out, order=args.order, keep_arrays=compare, progress=progress,
                             connect=args.connect))
    n_workers = args.jobs or min(len(jobs), os.cpu_count() or 1)
    # every run records: rerun's import (0.4 s) is made once here, before the runs' processes
    # fork, not once in each (rerun's fork handler makes a fork after its import safe; a live
    # viewer too gets every sample: tests/test_machine_faults.py test_connect_still_streams...)
    importlib.import_module("cosim.record.writer")
    t0 = time.perf_counter()
    # each run in its own process, killed past --timeout (a hung FMU cannot be stopped otherwise);
    # the FMUs extracted once for all of them
    with unpacked(_fmu_files(fmu_dir, scenarios, controllers)):
        results = run_jobs(jobs, n_workers, args.timeout, shared_stop)
    total = time.perf_counter() - t0

    try:
        write_atomic(out / "metrics.json", json.dumps([r.as_json() for r in results], indent=2) + "\n")
        for sc in scenarios:
            pair = {r.controller: r for r in results if r.scenario == sc.name and r.arrays is not None}
            if len(pair) > 1:
                # rerun is imported only here: a run without a comparison does not pay its import
                from cosim.record import write_comparison
                from cosim.engine.reference import builtin_only, needs_generator
                from cosim.engine.runner import reference_path
                first = next(iter(pair))
                traj = registry.get(first).params.from_dict(sc.controller_params(first)).trajectory
                traj = builtin_only(sc.reference) or traj
                path = sc.reference_path() if needs_generator(sc.reference) else None
                stop = args.stop_time if args.stop_time is not None else sc.stop_time
                write_comparison(out / f"compare-{sc.name}.rrd", recording_id=f"compare-{sc.name}",
                                 runs={c: r.arrays for c, r in pair.items()}, robot=sc.plant,
                                 constants={c: r.constants for c, r in pair.items()},
                                 reference_xy=reference_path(traj, 0.0, stop, path=path))
    except WriteError as exc:
        for r in results:
            if r.status != "ok":
                print(f"{r.scenario}/{r.controller} {r.status}: {r.error}", file=sys.stderr)
        return _write_failed(exc)
    for line in _route_lines(scenarios, args.stop_time):
        print(line)
    print(_table(results))
    for r in results:
        if r.status != "ok":
            print(f"\n{r.scenario}/{r.controller} {r.status}: {r.error}", file=sys.stderr)
    print(f"\n{len(results)} runs in {total:.1f} s wall time ({n_workers} process"
          f"{'es' if n_workers > 1 else ''}); recordings and metrics.json in {out}/")
    sig = stop_signal()
    if sig is not None or any(r.status == "interrupted" for r in results):
        for r in results:
            print(f"  {r.scenario}/{r.controller}: reached t = {r.simulated_s:.3f} s of {r.stop_time_s:g} s",
                  file=sys.stderr)
        print("interrupted: every FMU was closed and the recordings hold everything up to the stop",
              file=sys.stderr)
        return interrupted_exit_code(sig)
    return 1 if any(r.status in ("failed", "timeout") for r in results) else 0


if __name__ == "__main__":
    raise SystemExit(main())
