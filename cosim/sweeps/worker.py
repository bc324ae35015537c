"""One case in a worker process: the study's FMU files there, the Masters kept between
cases, and the result row of a case.  No dask here: a case process imports this module
(the plugin that ships the FMUs to dask workers is in cluster.py).

A case runs through cosim.engine.runner.run_one, the code path of run.py, on this thread's kept
Masters: the first case of a controller loads its FMUs, every further case resets them
(Master.reset) with its own parameters.  The FMU files are staged once per process in a
folder named after their digests (fmu_set_name), so a kept Master never outlives the
FMU files it was loaded from, and workers need no shared file system.
"""
from __future__ import annotations

import atexit
import hashlib
import os
import shutil
import socket
import tempfile
import threading
import time
from pathlib import Path
from typing import Callable, Dict, List, Optional

from cosim.engine.metrics import METRIC_KEYS
from cosim.engine.runner import RunResult, run_one
from cosim.scenarios import Scenario
from cosim.sweeps.cases import BASE_COLUMNS
from cosim.sweeps.study import DEFAULT_CASE_TIMEOUT_S
from cosim.engine.system import fmu_file

_local = threading.local()          # per thread: its kept Masters (FMU instances are not thread-safe)
_all_masters: List[dict] = []       # every thread's, to close at exit
_all_procs: list = []               # every thread's case process, to stop at exit
_files_lock = threading.Lock()
_fmu_root: Dict[str, Path] = {}     # "dir": this process's folder of staged FMU sets
_staged: Dict[str, Path] = {}       # FMU set name: its folder, once staged
CASE_BLOCK = 2000                   # steps per block handed from the master to the run


def fmu_set_name(fmus: dict) -> str:
    """The name of a study's FMU files together, from their digests ({kind: {"digest"}})."""
    text = " ".join(f"{kind}={fmus[kind]['digest']}" for kind in sorted(fmus))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def read_fmus(fmus: dict) -> Dict[str, bytes]:
    """{file name: bytes} of a study's FMUs ({kind: {"path"}}), to stage or ship."""
    return {fmu_file(kind): Path(info["path"]).read_bytes() for kind, info in fmus.items()}


def stage_fmus(name: str, files: Dict[str, bytes]) -> Path:
    """Write FMU set ``name`` once per process into <tmp>/<name>/; return that folder."""
    with _files_lock:
        root = _fmu_root.get("dir")
        if root is None:
            root = _fmu_root["dir"] = Path(tempfile.mkdtemp(prefix="wmr_sweep_fmus_"))
        folder = root / name
        folder.mkdir(exist_ok=True)
        for filename, data in files.items():
            p = folder / filename
            if not p.is_file():
                tmp = p.with_suffix(".part")
                tmp.write_bytes(data)
                tmp.replace(p)
        _staged[name] = folder
        return folder


def _masters() -> dict:
    """This thread's kept Masters: run_one's ``masters``."""
    m = getattr(_local, "masters", None)
    if m is None:
        m = _local.masters = {}
        _all_masters.append(m)
    return m


def close_all() -> None:
    """Close every kept Master and case process of this process and remove its staged FMU files."""
    for p in _all_procs:
        p.stop()
    _all_procs.clear()
    for masters in _all_masters:
        for m in list(masters.values()):
            try:
                m.close()
            except Exception:  # noqa: BLE001 - process exit
                pass
        masters.clear()
    with _files_lock:
        for d in _fmu_root.values():
            shutil.rmtree(d, ignore_errors=True)
        _fmu_root.clear()
        _staged.clear()


atexit.register(close_all)


def worker_id() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def case_scenario(case: dict, name: str = "case", path: Path = Path("case"),
                  controller_period: Optional[float] = None) -> Scenario:
    """A case as a scenario: its resolved plant and controller parameters and the study's
    controller period (s, None = the step), nothing else."""
    return Scenario(name=name, path=path, plant=dict(case["plant"]),
                    per_controller={case["controller"]: dict(case["ctrl"])},
                    controller_period=controller_period)


def case_row(case: dict, res: RunResult, wall_s: float, worker: str) -> dict:
    """The result row of a case: its columns, how its run went, and its metrics."""
    row = {k: case[k] for k in BASE_COLUMNS}
    row.update(case["factors"])
    row.update(case["params"])
    row.update(status=res.status, error=res.error, steps=res.steps, simulated_s=res.simulated_s,
               wall_s=wall_s, worker=worker)
    # figures of a case that did not finish (the metrics of the steps before a failure)
    # stay out of the study: its statistics are over finished cases only
    row.update(res.metrics if res.status == "ok" else dict.fromkeys(METRIC_KEYS))
    return row


def failed_row(case: dict, error: str, worker: str = "") -> dict:
    """The row of a case that failed without running (e.g. its worker died)."""
    res = RunResult("", case["controller"], 0.0, 0.0, status="failed", error=error)
    return case_row(case, res, 0.0, worker)


def _never() -> bool:
    return False


def run_case_here(job: dict, folder, case: dict, should_stop: Optional[Callable[[], bool]] = None,
                  on_time: Optional[Callable[[float], None]] = None) -> dict:
    """Run one case in this process (run_one on this thread's kept Masters, the FMUs in
    ``folder``); return its result row.  What the case process does for run_case."""
    t0 = time.perf_counter()
    res = run_one(case_scenario(case, controller_period=job.get("controller_period")), case["controller"],
                  step=job["step"], stop_time=job["stop_time"],
                  fmu_dir=Path(folder), out_dir=None, order=job["order"], block=CASE_BLOCK,
                  masters=_masters(), should_stop=should_stop or _never, on_time=on_time)
    return case_row(case, res, time.perf_counter() - t0, worker_id())


def _case_process():
    from cosim.sweeps.caseproc import CaseProcess
    p = getattr(_local, "proc", None)
    if p is None:
        p = _local.proc = CaseProcess()
    if p not in _all_procs:      # again after close_all
        _all_procs.append(p)
    return p


def timeout_row(case: dict, job: dict, timeout: float, t: float, worker: str) -> dict:
    """The row of a case killed after ``timeout`` s of wall time at simulated time ``t`` (s)."""
    res = RunResult("", case["controller"], job["step"], job["stop_time"], status="timeout",
                    error=f"timed out: no result after {timeout:g} s of wall time (case_timeout); its "
                          f"process was killed at t = {t:.6g} s of simulated time",
                    steps=int(round(t / job["step"])), simulated_s=t)
    return case_row(case, res, timeout, worker)


def run_case(job: dict, fmus: str, case: dict, should_stop: Optional[Callable[[], bool]] = None) -> dict:
    """Run one case in this thread's case process (cosim/sweeps/caseproc.py); its result row.

    ``job``: Study.job (its ``case_timeout``: wall time before the case's process is
    killed); ``fmus``: the name of the study's FMU set staged in this process;
    ``should_stop`` is asked while the case runs (default: never; the client, not the
    worker, decides when a study stops) and stops it after its current step.
    """
    folder = _staged.get(fmus)
    if folder is None:
        return failed_row(case, f"the study's FMUs (set {fmus}) were not shipped to this worker", worker_id())
    timeout = float(job.get("case_timeout") or DEFAULT_CASE_TIMEOUT_S)
    got = _case_process().run({"job": job, "fmus": str(folder), "case": case}, timeout, should_stop or _never)
    if "row" in got:
        return got["row"]
    if "timeout" in got:
        return timeout_row(case, job, timeout, got["timeout"], worker_id())
    return failed_row(case, f"the case's process died (exit code {got['died']}) at t = {got['t']:.6g} s: "
                            f"a crash in an FMU or in Python", worker_id())


def run_batch(job: dict, fmus: str, cases: List[dict]) -> List[dict]:
    """The unit of work sent to a worker: several cases, one after the other."""
    return [run_case(job, fmus, c) for c in cases]
