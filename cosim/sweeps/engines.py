"""Where a study's batches run, and how the cases are cut into batches: ``--workers 1`` in
this process here; an embedded LocalCluster or a running scheduler in cluster.py, which
alone imports dask (0.7 s of CPU that a study in this process and every case process skip).

Every engine hands each finished batch's rows to ``on_rows`` as they come, and asks
``should_stop`` between cases (in-process) or between results (dask).
"""
from __future__ import annotations

import math
from typing import Callable, List, Optional, Sequence

from cosim.sweeps.worker import fmu_set_name, read_fmus, run_case, stage_fmus

# rough cost of one 1 ms step of plant + controller through the master, for batch sizing
_EST_STEP_S = 55e-6
_BATCH_TARGET_S = 2.0

OnRows = Callable[[List[dict]], None]


def batch_size(n_todo: int, n_workers: int, steps: int, given: Optional[int]) -> int:
    """About _BATCH_TARGET_S of work per task, yet at least 4 tasks per worker to balance the end."""
    if given:
        return given
    est_case = max(steps * _EST_STEP_S, 1e-3)
    by_time = max(1, int(_BATCH_TARGET_S / est_case))
    by_balance = max(1, math.ceil(n_todo / (4 * max(n_workers, 1))))
    return max(1, min(by_time, by_balance))


def run_inprocess(job: dict, fmus: dict, batches: Sequence[List[dict]], on_rows: OnRows,
                  should_stop: Callable[[], bool]) -> None:
    """--workers 1: every case in this process, no dask (a crashing FMU ends the study)."""
    name = fmu_set_name(fmus)
    stage_fmus(name, read_fmus(fmus))
    for batch in batches:
        if should_stop():
            return
        rows = [run_case(job, name, c, should_stop=should_stop) for c in batch]
        on_rows([r for r in rows if r["status"] != "interrupted"])
        if any(r["status"] == "interrupted" for r in rows):
            return
