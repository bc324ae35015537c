"""One co-simulation run: the FMUs of a scenario through the master, recorded and measured."""
from __future__ import annotations

import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional, Tuple

import numpy as np

from controller import registry
from controller.common import ControllerParams
from cosim.engine.connections import Connection, FmuInstance
from cosim.engine.fmi import CosimError
from cosim.engine.master import Master
from cosim.engine.metrics import METRIC_KEYS, METRIC_SIGNALS, run_metrics, true_error
from cosim.engine.reference import builtin_only, needs_generator, sample_xy, sampler
from cosim.record.safe_io import WriteError
from cosim.scenarios import Scenario
from cosim.engine.system import CONTROLLER, PLANT, closed_loop
from plant.outputs import TYRE_OUTPUT_NAMES

_stop_requested = {"signal": None, "event": None}


def request_stop(signum, frame) -> None:
    """Signal handler: finish the current step, then stop cleanly (and tell the workers)."""
    _stop_requested["signal"] = signum
    if _stop_requested["event"] is not None:
        _stop_requested["event"].value = signum


def install_signal_handlers(shared=None) -> None:
    """SIGINT and SIGTERM stop runs after the current step; ``shared`` (a multiprocessing
    Value) carries the stop to worker processes that the signal did not reach."""
    if shared is not None:
        # read without its lock (an aligned C int) by stop_signal, which runs before every step
        _stop_requested["event"] = shared.get_obj() if hasattr(shared, "get_obj") else shared
    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)


def stop_signal() -> Optional[int]:
    ev = _stop_requested["event"]
    if _stop_requested["signal"] is None and ev is not None and ev.value:
        _stop_requested["signal"] = ev.value
    return _stop_requested["signal"]


def stop_requested() -> bool:
    """Whether SIGINT or SIGTERM came since install_signal_handlers."""
    return stop_signal() is not None


@dataclass
class RunResult:
    scenario: str
    controller: str
    step_s: float
    stop_time_s: float
    status: str = "ok"            # ok | failed | diverged | interrupted | timeout
    error: str = ""
    steps: int = 0
    wall_s: float = 0.0
    simulated_s: float = 0.0
    metrics: Dict[str, Optional[float]] = field(default_factory=dict)
    recording: str = ""
    arrays: Optional[Dict[str, np.ndarray]] = None
    constants: Dict[str, float] = field(default_factory=dict)   # design_constants()

    def as_json(self) -> Dict:
        d = {"scenario": self.scenario, "controller": self.controller, "step_s": self.step_s,
             "stop_time_s": self.stop_time_s, "steps": self.steps, "wall_s": round(self.wall_s, 3),
             "simulated_s": self.simulated_s, "status": self.status, "error": self.error,
             "recording": self.recording}
        d.update(self.metrics)
        return d


def reference_path(trajectory: int, t0: float, t1: float, n: int = 2000, path=None) -> Optional[np.ndarray]:
    """The reference curve sampled for drawing, (n, 2) in m; None when it comes from inputs
    nobody described.  ``path``: a user path (controller.paths.Path), drawn instead."""
    fn = sampler(trajectory, path)
    return None if fn is None else sample_xy(fn, t0, t1, n)


# the controller's design constants that derived recorded signals need (cosim/record/layout.py)
DESIGN_CONSTANTS = ("lam", "d")


def design_constants(controller: str, ctrl_params: Dict) -> Dict[str, float]:
    """The controller's values of DESIGN_CONSTANTS it has (lam in 1/s, d in m), overrides of
    the scenario included."""
    p = registry.get(controller).params.from_dict(ctrl_params)
    return {k: float(getattr(p, k)) for k in DESIGN_CONSTANTS if hasattr(p, k)}


def idle_signals(names, plant_params: Dict, plant_model: str = "wmr") -> Tuple[str, ...]:
    """Outputs that hold no information in this run: the tyre outputs of WmrPlant without
    tyres (0 throughout). Recordings and kept arrays leave them out, so a rolling run shows
    no empty tyre plots. The MuJoCo plant's tyres always carry them."""
    if plant_model == "wmr" and int(plant_params.get("tyre_model", 0)) == 0:
        return tuple(n for n in TYRE_OUTPUT_NAMES if n in names)
    return ()


def metric_signals(names, trajectory: int, path=None) -> List[str]:
    """The signals metrics_of needs of a run with outputs ``names``: the torques and the true
    pose, or, without the truth or a described reference, the reference output and measured
    pose.  (A run keeps these whole in memory: 4 columns, 32 MB for 600 s at 1 ms.)"""
    truth = sampler(trajectory, path) is not None and {"x_true", "y_true"} <= set(names)
    keep = ("tau_R", "tau_L") + (("x_true", "y_true") if truth else ("x_Z", "y_Z", "x", "y"))
    return [n for n in METRIC_SIGNALS if n in keep and n in names]


def metrics_of(arrays: Dict[str, np.ndarray], trajectory: int, step: float,
               plant_params: Dict, path=None) -> Dict[str, Optional[float]]:
    """Every metric of a run's arrays: the error of the TRUE pose against the reference
    when the plant outputs it and the reference is described (a built-in curve, or the user
    ``path`` the ReferenceGenerator played; else the controller's reference output x_Z, y_Z
    minus the pose it measured), and the saturation share against the plant's tau_limit."""
    fn = sampler(trajectory, path)
    if fn is not None and "x_true" in arrays:
        e_x, e_y = true_error(arrays["time"], arrays["x_true"], arrays["y_true"], fn)
    else:
        e_x, e_y = arrays["x_Z"] - arrays["x"], arrays["y_Z"] - arrays["y"]
    return run_metrics(arrays["time"], e_x, e_y, arrays["tau_R"], arrays["tau_L"], step,
                       float(plant_params.get("tau_limit", 0.0)))


def error_text(exc: BaseException) -> str:
    """The ``error`` of a failed run: the message of the errors we raise, else with the type."""
    if isinstance(exc, (CosimError, ValueError, OSError)):
        return str(exc)
    return f"{type(exc).__name__}: {exc}"


def run_one(scenario: Scenario, controller: str, *, step: float, stop_time: float,
            fmu_dir: Path, out_dir: Optional[Path], order: str = "gauss-seidel",
            keep_arrays: bool = False, progress: bool = False, block: int = 8000,
            connect: Optional[str] = None, instances: Optional[List[FmuInstance]] = None,
            connections: Optional[List[Connection]] = None, run_name: Optional[str] = None,
            masters: Optional[Dict[tuple, Master]] = None,
            should_stop: Optional[Callable[[], bool]] = None,
            on_time: Optional[Callable[[float], None]] = None) -> RunResult:
    """Co-simulate scenario x controller; write <out>/<run_name>.rrd if out_dir.

    The one code path of a run, for run.py, the sweep's workers and replay.
    ``instances``/``connections`` (e.g. from an SSP) replace the scenario's FMUs and the
    connections by name; ``run_name`` defaults to <scenario>-<controller>.
    ``masters``: initialised Masters the caller keeps between runs (a sweep worker), by
    (controller, fmu_dir, step, order).  A run finds its system there and resets it with
    the scenario's parameters (Master.reset) instead of loading the FMUs again, and leaves
    it there for the next; a failed run closes it and drops it (its FMUs may be in any
    state).  ``should_stop`` is asked before every step (default: whether SIGINT or
    SIGTERM came, see install_signal_handlers).  ``on_time`` is told the simulated time
    (s) before every step: a watchdog that kills a hung run knows how far it got.
    """
    res = RunResult(scenario.name, controller, step, stop_time)
    plant_params = dict(scenario.plant)
    ctrl_params = scenario.controller_params(controller)
    res.constants = design_constants(controller, ctrl_params)
    trajectory = int(ctrl_params.get("trajectory", ControllerParams().trajectory))
    ref_path = scenario.reference_path() if needs_generator(scenario.reference) else None
    if builtin_only(scenario.reference) is not None:
        trajectory = builtin_only(scenario.reference)
    should_stop = should_stop or stop_requested
    # the controller's period is the Master's, not an FMU parameter: part of the key
    key = (controller, str(fmu_dir), step, order, scenario.controller_period, scenario.plant_model)
    cols: Dict[str, np.ndarray] = {}
    filled = [0]
    recorder = None
    bar = None
    t_wall = time.perf_counter()
    master = masters.get(key) if masters is not None else None
    running = False
    try:
        if master is not None:
            master.reset(parameters={CONTROLLER: ctrl_params, PLANT: plant_params})
        else:
            if instances is None:
                # the system description of cosim/engine/system.py, also behind the SSP
                instances, connections = closed_loop(controller, fmu_dir, plant_params, ctrl_params,
                                                     controller_period=scenario.controller_period,
                                                     reference=scenario.reference,
                                                     plant_model=scenario.plant_model)
            master = Master(instances, step, order=order, connections=connections)
            if masters is not None:
                masters[key] = master
            master.initialize()
        names = [s.split(".", 1)[1] for s in master.signal_names]
        idle = idle_signals(names, plant_params, scenario.plant_model)
        wanted = [n for n in names if n not in idle] if keep_arrays else metric_signals(names, trajectory, ref_path)
        idx = {n: names.index(n) for n in wanted}
        if out_dir is not None:
            from cosim.record import RunRecorder, robot_geometry
            run_name = run_name or f"{scenario.name}-{controller}"
            path = Path(out_dir) / f"{run_name}.rrd"
            recorder = RunRecorder(path, recording_id=run_name, constants=res.constants, omit=idle,
                                   signal_names=names, robot=robot_geometry(scenario.plant),
                                   reference_xy=reference_path(trajectory, 0.0, stop_time, path=ref_path),
                                   title=f"{scenario.name} / {controller}", connect=connect)
            res.recording = path.name  # relative to the output folder
        # preallocated for the whole run: no list of blocks to concatenate (twice the memory)
        n_rows = int(round(stop_time / step)) + 1
        cols = {n: np.empty(n_rows) for n in ["time", *wanted]}

        def on_block(times, rows):
            j, k = filled[0], filled[0] + len(times)
            cols["time"][j:k] = times
            filled[0] = k
            for n, i in idx.items():
                cols[n][j:k] = rows[:, i]
            if recorder is not None:
                recorder.log_block(times, rows)

        if progress:
            from tqdm import tqdm
            bar = tqdm(total=round(stop_time, 6), unit="s", desc=f"{scenario.name}/{controller}",
                       leave=False, bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.0f} s "
                       "sim [{elapsed}<{remaining}, {postfix}]", file=sys.stderr)

        def on_progress(t):
            if bar is not None:
                el = time.perf_counter() - t_wall
                bar.n = round(t, 6)
                bar.set_postfix_str(f"{t / el:.1f}x real time" if el > 0 else "")

        running = True
        res.steps = master.run(stop_time, on_block=on_block, block=block, should_stop=should_stop,
                               on_progress=on_progress, on_time=on_time)
        res.simulated_s = master.time
        if recorder is not None:
            recorder.close()    # the footer: a write error here fails the run too
        if res.steps < int(round(stop_time / step)):
            sig = stop_signal()
            res.status = "interrupted"
            res.error = (f"interrupted{f' by signal {sig}' if sig is not None else ''} "
                         f"at t = {master.time:.6g} s")
    except Exception as exc:  # noqa: BLE001 - a failed run is a result; the caller goes on
        res.status, res.error = "failed", error_text(exc)
        if running:
            res.steps, res.simulated_s = master.k, master.time
            if isinstance(exc, WriteError):
                res.error += (f"; the run stopped at t = {master.time:.6g} s (its recording holds the "
                              f"blocks before: python cosim/run.py --repair FILE.rrd makes a verified copy)")
    finally:
        if bar is not None:
            bar.close()
        if recorder is not None:
            try:
                recorder.close()
            except OSError:
                pass    # a run that failed already: its error is the first one
        if master is not None and (masters is None or res.status == "failed"):
            if masters is not None and masters.get(key) is master:
                del masters[key]
            master.close()
        res.wall_s = time.perf_counter() - t_wall
    if filled[0]:
        arrays = {n: v[:filled[0]] for n, v in cols.items()}
        if res.simulated_s == 0.0:
            res.simulated_s = float(arrays["time"][-1])
        present = [n for n in METRIC_SIGNALS if n in arrays]
        finite = np.all(np.isfinite(np.column_stack([arrays[n] for n in present])), axis=1)
        if res.status == "ok" and not finite.all():
            res.status = "diverged"
            res.error = (f"non-finite {'/'.join(present)} from t = "
                         f"{arrays['time'][np.argmin(finite)]:.6g} s on")
        res.metrics = metrics_of(arrays, trajectory, step, plant_params, ref_path)
        if keep_arrays:
            res.arrays = arrays
    else:
        res.metrics = dict.fromkeys(METRIC_KEYS)
    return res
