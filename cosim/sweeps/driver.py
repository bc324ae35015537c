"""Sweeps and Monte Carlo studies: one scenario, many parameter sets, run in worker processes.

Examples:
  python cosim/sweep.py --spec cosim/studies/mismatch-slip.toml --out runs/mismatch-slip
  python cosim/sweep.py --spec S.toml --out D --workers 1           # in this process, no dask
  python cosim/sweep.py --spec S.toml --out D --scheduler tcp://127.0.0.1:8786
  python cosim/sweep.py --spec S.toml --out D --scheduler tls://HOST:8786 --tls-ca-file ca.pem --tls-cert me.pem --tls-key me-key.pem
  python cosim/sweep.py --spec S.toml --out D --resume              # after a crash or Ctrl-C
  python cosim/sweep.py summary D --by slip                         # the summary, per slip level
  python cosim/sweep.py replay D 17                                 # case 17 again, with a recording

Running a study: everything is checked before anything is written (exit 2); then
study.json, the cases without a result on the engine asked for, each finished batch saved
as it comes; then results.parquet, summary.txt and summary.md.  SIGINT or SIGTERM stops
every case after its current step; what finished is saved, and --resume goes on.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Dict, List, Optional, Sequence, Tuple

from tqdm import tqdm

from cosim.engine.checks import (UsageError, check_fmu_dir, check_out_dir, default_fmu_dir, interrupted_exit_code,
                       usage_error)
from cosim.engine.runner import install_signal_handlers, stop_requested, stop_signal
from cosim.sweeps.engines import batch_size, run_inprocess
from cosim.record.safe_io import WriteError, write_atomic
from cosim.engine.metrics import METRIC_KEYS
from cosim.sweeps.results import (PARTS_DIR, RESULTS_FILE, STUDY_FILE, PartWriter, collect_parts, read_statuses,
                                  schema, study_info, write_info, write_results)
from cosim.sweeps.security import add_tls_options, scheduler_security, warn_if_exposed
from cosim.sweeps.study import DEFAULT_CASE_TIMEOUT_S, Study, load_study
from cosim.sweeps.summary import format_summary, summarize

if TYPE_CHECKING:
    from distributed import Client


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python cosim/sweep.py", description=__doc__.split("\n\n")[0],
        epilog="Examples:\n" + __doc__.split("Examples:\n", 1)[1].split("\n\n")[0] +
        "\n\nThe study file format is in the module docstring of cosim/sweeps/study.py and in "
        "docs/robustness.md.",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", type=Path, required=True, metavar="STUDY.toml", help="the study file")
    ap.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder of the study")
    ap.add_argument("--workers", type=int, metavar="N",
                    help="worker processes of an embedded dask LocalCluster (default: one per core); "
                         "1 runs every case in this process without dask")
    ap.add_argument("--scheduler", metavar="tls://HOST:PORT",
                    help="use this running dask cluster (tls:// with certificates: see --tls-ca-file; "
                         "tcp:// only on loopback or through an SSH tunnel, docs/reliability.md)")
    add_tls_options(ap)
    ap.add_argument("--resume", action="store_true", help="go on with the study in --out: run only the "
                                                          "cases that have no result yet")
    ap.add_argument("--retry-failed", action="store_true", help="with --resume, run failed cases again too")
    ap.add_argument("--batch", type=int, metavar="N", help="cases per task (default: about 2 s of work)")
    ap.add_argument("--fmu-dir", type=Path, help="use the FMUs in this folder instead of building build/fmus")
    ap.add_argument("--case-timeout", type=float, metavar="SECONDS",
                    help=f"wall time a case may take before its process is killed and it is recorded as "
                         f"timeout (default: the study's case_timeout, else {DEFAULT_CASE_TIMEOUT_S:g})")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    return ap


def study_fmus(fmu_dir: Optional[Path], controllers: Sequence[str]) -> Dict[str, dict]:
    """{"plant" and each controller: {"path", "digest"}} of the FMUs to run on; UsageError if unusable.

    ``fmu_dir`` None: build/fmus, built first when missing or stale.
    """
    paths = check_fmu_dir(default_fmu_dir() if fmu_dir is None else fmu_dir, controllers)
    return {kind: {"path": str(p.resolve()), "digest": hashlib.sha256(p.read_bytes()).hexdigest()[:16]}
            for kind, p in paths.items()}


@dataclass
class _Plan:
    """A checked study run: what runs, on what, into where."""
    args: argparse.Namespace
    study: Study
    out: Path
    fmus: Dict[str, dict]
    info: dict
    n_workers: int
    use_dask: bool
    client: Optional[Client]     # of --scheduler, connected


def _prepare(args: argparse.Namespace) -> _Plan:
    """Check the study and the options, before anything is written; UsageError on any problem."""
    study = load_study(args.spec)
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers} must be at least 1")
    if args.scheduler and args.workers is not None:
        raise UsageError("--scheduler uses the cluster's workers: leave out --workers")
    if args.batch is not None and args.batch < 1:
        raise UsageError(f"--batch {args.batch} must be at least 1")
    if args.retry_failed and not args.resume:
        raise UsageError("--retry-failed goes with --resume")
    if args.case_timeout is not None:
        if not (math.isfinite(args.case_timeout) and args.case_timeout > 0):
            raise UsageError(f"--case-timeout {args.case_timeout!r} must be a positive number of seconds")
        study.case_timeout = args.case_timeout
    security = scheduler_security(args.scheduler, args.tls_ca_file, args.tls_cert, args.tls_key)
    warn_if_exposed(args.scheduler)
    out: Path = args.out
    check_out_dir(out)
    if (out / STUDY_FILE).exists() and not args.resume:
        raise UsageError(f"{out} already holds a study: pass --resume to go on with it, or choose "
                         f"another --out")
    n_workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    fmus = study_fmus(args.fmu_dir, study.controllers)
    info = study_info(study, fmus)
    if args.resume and (out / STUDY_FILE).exists():
        old = json.loads((out / STUDY_FILE).read_text())
        if old.get("fingerprint") != info["fingerprint"]:
            what = "the FMUs" if old.get("fmus") != info["fmus"] else "the study (its cases)"
            raise UsageError(f"{out} holds another study than {args.spec}: {what} changed since it "
                             f"started. Start it afresh in another --out")
    client = None
    if args.scheduler:   # before anything is written
        from cosim.sweeps.cluster import connect
        client = connect(args.scheduler, security=security)
    return _Plan(args, study, out, fmus, info, n_workers, bool(args.scheduler) or n_workers > 1, client)


class _Progress:
    """The progress bar, and each batch's rows as they come: saved, counted, failures told."""

    def __init__(self, study: Study, n_todo: int, writer: PartWriter, done: Dict[int, str], hide: bool):
        self.bar = tqdm(total=len(study.cases), initial=len(study.cases) - n_todo, unit="case",
                        desc=study.name, file=sys.stderr, dynamic_ncols=True,
                        disable=hide or not sys.stderr.isatty())
        self.writer, self.done = writer, done
        self.n_ran = self.n_fail = 0

    def on_rows(self, rows: List[dict]) -> None:
        self.writer.write(rows)
        self.n_ran += len(rows)
        for r in rows:
            self.done[int(r["case"])] = r["status"]    # the row itself is on disk now
            if r["status"] != "ok":
                self.n_fail += 1
                first = (r["error"] or "").splitlines()[0] if r["error"] else ""
                tqdm.write(f"case {r['case']} ({r['controller']}) {r['status']}: {first[:300]}", file=sys.stderr)
        self.bar.update(len(rows))
        if self.n_fail:
            self.bar.set_postfix_str(f"{self.n_fail} not ok")

    @staticmethod
    def note(msg: str) -> None:
        tqdm.write(msg, file=sys.stderr)


def _run_cases(plan: _Plan, todo: List[dict], writer: PartWriter, done: Dict[int, str]
               ) -> Tuple[int, float, Optional[str]]:
    """Run ``todo`` on the plan's engine: (cases run, their wall time, the error that stopped them)."""
    study, args = plan.study, plan.args
    client, cluster, n_workers = plan.client, None, plan.n_workers
    t0 = time.perf_counter()
    if plan.use_dask:
        from cosim.sweeps.cluster import cluster_workers, run_dask, start_local_cluster
    try:
        if plan.use_dask and todo and client is not None:
            workers = cluster_workers(client)
            n_workers = sum(w.get("nthreads", 1) for w in workers.values())
            many = [a for a, w in workers.items() if w.get("nthreads", 1) > 1]
            if many:
                print(f"warning: worker(s) {', '.join(many)} run several threads: FMU cases in threads "
                      f"of one process fight over the GIL; start workers with --nthreads 1", file=sys.stderr)
            where = f"dask scheduler {args.scheduler} ({len(workers)} worker(s))"
        elif plan.use_dask and todo:
            cluster, client = start_local_cluster(n_workers)
            where = f"an embedded dask LocalCluster of {n_workers} processes"
        else:
            where = "this process (no dask)"
        t_ready = time.perf_counter()
        if plan.use_dask and todo:
            where += f", up in {t_ready - t0:.1f} s"
        steps = int(round(study.stop_time / study.step))
        bsize = batch_size(len(todo), n_workers if plan.use_dask else 1, steps, args.batch)
        batches = [todo[i:i + bsize] for i in range(0, len(todo), bsize)]
        print(f"study {study.name}: {len(study.cases)} cases ({study.n_points // study.samples} grid point(s) "
              f"x {study.samples} sample(s) x {len(study.controllers)} controller(s)), {study.stop_time:g} s "
              f"at {study.step:g} s; {len(study.cases) - len(todo)} done before, {len(todo)} to run on {where}"
              f"{f', {len(batches)} batches of up to {bsize}' if todo else ''}", file=sys.stderr)
        progress = _Progress(study, len(todo), writer, done, args.no_progress)
        error = None
        try:
            if plan.use_dask:
                if batches:
                    run_dask(client, study.job, plan.fmus, batches, progress.on_rows, stop_requested,
                             progress.note, embedded=cluster is not None)
            else:
                run_inprocess(study.job, plan.fmus, batches, progress.on_rows, stop_requested)
        except WriteError:
            raise       # our own file: the study stops, run_main says which and why
        except Exception as exc:  # noqa: BLE001 - lost scheduler and the like: keep what is done
            if not plan.use_dask:
                raise
            error = f"{type(exc).__name__}: {exc}"
        finally:
            t_done = time.perf_counter()
            progress.bar.close()
    finally:
        for c in (client, cluster):
            if c is not None:
                try:
                    c.close()
                except Exception:  # noqa: BLE001
                    pass
    return progress.n_ran, t_done - t_ready, error


def run_main(argv: Sequence[str]) -> int:
    """``python cosim/sweep.py --spec STUDY.toml --out DIR [...]``: run a study; the exit status."""
    args = _parser().parse_args(argv)
    try:
        plan = _prepare(args)
    except UsageError as exc:
        return usage_error(exc)
    study, out = plan.study, plan.out
    try:
        ran, wall, error, n_rows, text = _run_and_save(plan)
    except WriteError as exc:
        print(f"error: {exc}. The study stopped; every case that finished before is saved in "
              f"{out / PARTS_DIR}; once it can be written, run the same command with --resume to finish",
              file=sys.stderr)
        return 1
    missing = len(study.cases) - n_rows
    print(text)
    rate = f" ({ran / wall:.2f} cases/s)" if ran and wall > 0 else ""
    print(f"\n{ran} case(s) run in {wall:.1f} s{rate}; {n_rows} of {len(study.cases)} cases in "
          f"{out / RESULTS_FILE}",
          file=sys.stderr)
    if error:
        print(f"error: the study stopped: {error}. The finished cases are saved: run again with --resume",
              file=sys.stderr)
        return 1
    sig = stop_signal()
    if sig is not None and missing:
        print(f"interrupted: {missing} case(s) left; run again with --resume to finish them", file=sys.stderr)
        return interrupted_exit_code(sig)
    if missing:
        print(f"{missing} case(s) have no result; run again with --resume", file=sys.stderr)
        return 1
    return 0


def _run_and_save(plan: _Plan) -> Tuple[int, float, Optional[str], int, str]:
    """Run the plan's cases and write study.json, the parts, results.parquet and the summaries:
    (cases run, their wall time, the error that stopped them, rows saved, the summary); WriteError when
    one of these files cannot be written."""
    args, study, out = plan.args, plan.study, plan.out
    out.mkdir(parents=True, exist_ok=True)
    write_info(out, plan.info)
    rows_schema = schema(plan.info)
    done = read_statuses(out) if args.resume else {}
    redo = ("interrupted",) + (("failed", "diverged", "timeout") if args.retry_failed else ())
    todo = [c for c in study.cases if c["case"] not in done or done[c["case"]] in redo]

    old_handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    install_signal_handlers()
    try:
        ran, wall, error = _run_cases(plan, todo, PartWriter(out, rows_schema), done)
    finally:
        for s, h in old_handlers.items():
            signal.signal(s, h)
    # the rows come back from the part files only now: the driver holds no growing list
    table = collect_parts(out, rows_schema)
    write_results(out, table, rows_schema)
    # the summary needs only these columns of every row
    summary = summarize(table.select(["controller", "status", *METRIC_KEYS]).to_pylist(), study.controllers)
    text = format_summary(summary)
    write_atomic(out / "summary.txt", text + "\n")
    write_atomic(out / "summary.md", format_summary(summary, markdown=True) + "\n")
    return ran, wall, error, table.num_rows, text
