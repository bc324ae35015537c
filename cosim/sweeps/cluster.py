"""A study's batches as dask tasks: on an embedded LocalCluster or a running scheduler.

The only module of the sweep that imports dask (about 0.7 s of CPU): the driver imports it
when a study runs on a cluster, so ``--workers 1`` studies and the case processes never do.
"""
from __future__ import annotations

import inspect
import logging
import signal
import threading
import time
import uuid
from typing import Callable, Dict, List, Sequence

import dask
from distributed import Client, KilledWorker, LocalCluster, WorkerPlugin, as_completed

from cosim.engine.checks import UsageError
from cosim.sweeps.engines import OnRows
from cosim.sweeps.worker import close_all, failed_row, fmu_set_name, read_fmus, run_batch, stage_fmus


class ShipFmus(WorkerPlugin):
    """Dask worker plugin: puts the study's FMU files on every worker, restarted ones too.

    So workers need no shared file system, only this project installed.  Workers of the
    embedded cluster (``embedded``) also ignore SIGINT: a Ctrl-C in the terminal reaches
    the whole process group, and the client, not each worker, winds the study down.
    """

    def __init__(self, fmus: dict, embedded: bool = False):
        self.name = fmu_set_name(fmus)
        self.files = read_fmus(fmus)
        self.embedded = embedded

    def setup(self, worker=None):
        if self.embedded and threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        stage_fmus(self.name, self.files)

    def teardown(self, worker=None):
        # the study is over (plugin unregistered) or the worker closes: on the embedded
        # cluster, which runs only this study, free the FMUs and remove the extracted and
        # shipped files (a killed worker leaves its files in the temporary folder). On a
        # shared cluster another study may be using the same kept Masters right now.
        if self.embedded:
            close_all()


def run_dask(client: Client, job: dict, fmus: dict, batches: Sequence[List[dict]], on_rows: OnRows,
             should_stop: Callable[[], bool], note: Callable[[str], None], embedded: bool = False) -> None:
    """Batches as dask tasks; a batch whose worker died is split, and its cases retried.

    Phase 1 runs the batches; the cases of a batch lost with its worker (KilledWorker) are
    retried one per task (phase 2), and those lost again run alone on the cluster, one at a
    time (phase 3), where a death can only be that case's own doing: it is recorded failed.
    """
    plugin = f"wmr-sweep-fmus-{uuid.uuid4().hex[:12]}"   # one per study run: unregistered at its end
    client.register_plugin(ShipFmus(fmus, embedded=embedded), name=plugin)
    try:
        _run_phases(client, job, fmu_set_name(fmus), batches, on_rows, should_stop, note)
    finally:
        try:
            client.unregister_worker_plugin(plugin)
        except Exception:  # noqa: BLE001 - the cluster may be gone already
            pass


def _run_phases(client, job, fmus: str, batches, on_rows, should_stop, note) -> None:
    work = list(batches)
    for phase in (1, 2, 3):
        if not work:
            return
        suspects: List[dict] = []
        if phase < 3:
            futures = {client.submit(run_batch, job, fmus, b, pure=False): b for b in work}
            pending = [futures]
        else:
            pending = [{client.submit(run_batch, job, fmus, b, pure=False): b} for b in work]
        for group in pending:
            ac = as_completed(list(group))
            while not ac.is_empty():
                if should_stop():
                    client.cancel(list(group))
                    return
                if not ac.has_ready():
                    time.sleep(0.02)
                    continue
                for fut in ac.next_batch(block=False):
                    batch = group.pop(fut)
                    try:
                        rows = fut.result()
                    except KilledWorker as exc:
                        if phase < 3:
                            suspects.extend(batch)
                            note(f"a worker died running a batch of {len(batch)} case(s) "
                                 f"({batch[0]['case']}..{batch[-1]['case']}); retrying them "
                                 f"{'one per task' if phase == 1 else 'alone'}")
                            continue
                        rows = [failed_row(c, "the worker process died while running this case alone "
                                              f"on the cluster (a crash in an FMU or in Python): {exc}")
                                for c in batch]
                    except Exception as exc:  # noqa: BLE001
                        # run_case catches everything a case can raise: this is the cluster
                        # (lost scheduler, cancelled task), so stop; --resume runs these again
                        client.cancel(list(group))
                        raise RuntimeError(f"the dask task of cases {batch[0]['case']}..{batch[-1]['case']} "
                                           f"failed: {type(exc).__name__}: {exc}") from None
                    on_rows(rows)
        work = [[c] for c in suspects]


def start_local_cluster(n: int):
    """(cluster, client) of an embedded LocalCluster: n single-threaded worker processes, loopback only."""
    # the embedded scheduler gives up on a task at the first worker death (default 3):
    # run_dask retries the batch's cases itself, in smaller tasks
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        # no dashboard, and the scheduler's HTTP routes on a free port, not 8787
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None, worker_dashboard_address=None,
                               scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                               silence_logs=logging.CRITICAL)
        client = Client(cluster)
    return cluster, client


def connect(address: str, timeout: float = 30.0, security=None) -> Client:
    """A client of the running scheduler at ``address`` with at least one worker; else UsageError.

    ``security``: a distributed.Security (cosim/sweeps/security.py), None for dask's configuration.
    """
    try:
        client = Client(address, timeout=min(timeout, 10.0), security=security)
    except Exception as exc:  # noqa: BLE001 - OSError, TimeoutError, ValueError from dask
        hint = (" (a tls:// scheduler needs --tls-ca-file, --tls-cert and --tls-key, or dask's "
                "distributed.comm.tls configuration, with a certificate its CA signed)"
                if address.startswith("tls://") else "")
        raise UsageError(f"--scheduler {address}: cannot connect ({type(exc).__name__}: {exc}){hint}; start one "
                         f"with 'dask scheduler' and 'dask worker {address} --nthreads 1'") from None
    try:
        client.wait_for_workers(1, timeout=timeout)
    except Exception:  # noqa: BLE001
        client.close()
        raise UsageError(f"--scheduler {address}: no worker joined within {timeout:.0f} s; start one with "
                         f"'dask worker {address} --nthreads 1'") from None
    return client


def cluster_workers(client: Client) -> Dict[str, dict]:
    """{address: info} of every worker of the client's cluster (all of them, not the first few)."""
    try:
        every = "n_workers" in inspect.signature(client.scheduler_info).parameters
    except (TypeError, ValueError):
        every = False
    return (client.scheduler_info(n_workers=-1) if every else client.scheduler_info())["workers"]
