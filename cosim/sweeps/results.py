"""A study's output folder: study.json, parts/*.parquet (what --resume reads), results.parquet.

study.json holds the study and every resolved case, with a fingerprint of what decides
the results (cases, FMU digests, step, order); parts/ holds one Parquet file per finished
batch, written atomically; results.parquet one row per case (the columns below, one per
named factor and per parameter set, and every metric).
"""
from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path
from typing import Dict, List

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from cosim.engine.checks import UsageError
from cosim.engine.metrics import METRIC_KEYS
from cosim.record.safe_io import write_atomic

STUDY_FILE, RESULTS_FILE, PARTS_DIR = "study.json", "results.parquet", "parts"


def study_info(study, fmus: dict) -> dict:
    """The content of study.json for ``study`` (a study.Study) run on ``fmus`` ({kind: {digest}})."""
    sc = study.scenario
    info = {
        "version": 1, "name": study.name, "spec": str(study.path), "spec_text": study.path.read_text(),
        "description": study.description,
        "scenario": {"name": sc.name, "path": str(sc.path), "plant": sc.plant, "controller": sc.controller,
                     "per_controller": sc.per_controller},
        "controllers": study.controllers, "step": study.step, "stop_time": study.stop_time,
        "controller_period": study.controller_period,
        "order": study.order, "seed": study.seed, "samples": study.samples, "points": study.n_points,
        "factor_columns": study.factor_columns, "param_columns": study.param_columns,
        "fmus": {k: v["digest"] for k, v in fmus.items()},
        "cases": study.cases,
    }
    core = {k: info[k] for k in ("controllers", "step", "stop_time", "order", "cases", "fmus",
                                 "factor_columns", "param_columns")}
    if study.controller_period is not None:   # studies without one keep their fingerprint
        core["controller_period"] = study.controller_period
    info["fingerprint"] = hashlib.sha256(json.dumps(core, sort_keys=True).encode()).hexdigest()
    return info


def write_info(out: Path, info: dict) -> None:
    write_atomic(Path(out) / STUDY_FILE, json.dumps(info, indent=1) + "\n")


def _write_table(path: Path, table: pa.Table) -> Path:
    """``table`` as Parquet at ``path``, atomically; WriteError naming ``path`` on failure."""
    return write_atomic(path, lambda f: pq.write_table(table, f))


def read_info(out: Path) -> dict:
    """study.json of the study in ``out``; UsageError when there is none."""
    p = Path(out) / STUDY_FILE
    if not p.is_file():
        raise UsageError(f"{out} holds no study ({STUDY_FILE} is missing); run one with "
                         f"python cosim/sweep.py --spec STUDY.toml --out {out}")
    return json.loads(p.read_text())


def schema(info: dict) -> pa.Schema:
    """The Parquet schema of a study's rows, from its study.json content."""
    fields = [("case", pa.int64()), ("point", pa.int64()), ("sample", pa.int64()),
              ("controller", pa.string()), ("seed", pa.int64())]
    fields += [(c, pa.float64()) for c in info["factor_columns"]]
    fields += [(c, pa.float64()) for c in info["param_columns"]]
    fields += [("status", pa.string()), ("error", pa.string()), ("steps", pa.int64()),
               ("simulated_s", pa.float64()), ("wall_s", pa.float64()), ("worker", pa.string())]
    fields += [(k, pa.float64()) for k in METRIC_KEYS]
    return pa.schema(fields)


class PartWriter:
    """One Parquet file per finished batch, written atomically: what --resume reads back."""

    def __init__(self, out: Path, schema: pa.Schema):
        self.dir = Path(out) / PARTS_DIR
        self.dir.mkdir(parents=True, exist_ok=True)
        self.schema = schema
        runs = [int(p.name.split("-")[1]) for p in self.dir.glob("part-*.parquet")]
        self.run = max(runs, default=0) + 1
        self.seq = 0

    def write(self, rows: List[dict]) -> None:
        if not rows:
            return
        self.seq += 1
        path = self.dir / f"part-{self.run:04d}-{self.seq:06d}.parquet"
        _write_table(path, pa.Table.from_pylist(rows, schema=self.schema))


def read_parts(out: Path) -> Dict[int, dict]:
    """case -> latest row, from every part file (later runs and batches win)."""
    done: Dict[int, dict] = {}
    for p in sorted((Path(out) / PARTS_DIR).glob("part-*.parquet")):
        try:
            rows = pq.read_table(p).to_pylist()
        except Exception as exc:  # noqa: BLE001 - a damaged part only means re-running its cases
            print(f"warning: ignoring unreadable {p}: {exc}", file=sys.stderr)
            continue
        for r in rows:
            done[int(r["case"])] = r
    return done


def write_results(out: Path, rows, schema: pa.Schema) -> Path:
    """results.parquet from ``rows``: a list of row dicts, or a table (collect_parts)."""
    table = rows if isinstance(rows, pa.Table) else \
        pa.Table.from_pylist(sorted(rows, key=lambda r: r["case"]), schema=schema)
    return _write_table(Path(out) / RESULTS_FILE, table)


def collect_parts(out: Path, schema: pa.Schema) -> pa.Table:
    """The latest row of every case in the part files (later runs and batches win), without
    the interrupted ones, sorted by case: one table, never a Python object per row."""
    tables = []
    for p in sorted((Path(out) / PARTS_DIR).glob("part-*.parquet")):
        try:
            tables.append(_read(p).cast(schema))
        except Exception as exc:  # noqa: BLE001 - a damaged part only means re-running its cases
            print(f"warning: ignoring unreadable {p}: {exc}", file=sys.stderr)
    if not tables:
        return schema.empty_table()
    t = pa.concat_tables(tables)
    case = t.column("case").to_numpy()
    _, first_of_reversed = np.unique(case[::-1], return_index=True)     # sorted by case
    t = t.take(len(case) - 1 - first_of_reversed)
    return t.filter(pc.not_equal(t.column("status"), "interrupted"))


def _read(path: Path, columns=None) -> pa.Table:
    # ParquetFile, not read_table: the latter goes through pyarrow.dataset, whose set-up
    # alone costs the driver ~15 MB of memory
    with pq.ParquetFile(path) as f:
        return f.read(columns=columns)


def read_statuses(out: Path) -> Dict[int, str]:
    """case -> status of its latest row in the part files: what --resume needs, and little
    memory (the rows themselves stay on disk until the end of the study)."""
    done: Dict[int, str] = {}
    for p in sorted((Path(out) / PARTS_DIR).glob("part-*.parquet")):
        try:
            t = _read(p, columns=["case", "status"])
        except Exception as exc:  # noqa: BLE001 - a damaged part only means re-running its cases
            print(f"warning: ignoring unreadable {p}: {exc}", file=sys.stderr)
            continue
        done.update(zip(t.column("case").to_pylist(), t.column("status").to_pylist()))
    return done


def read_results(out: Path) -> List[dict]:
    """Every row of the study in ``out``: results.parquet, else what the part files hold."""
    path = Path(out) / RESULTS_FILE
    if path.is_file():
        return pq.read_table(path).to_pylist()
    return sorted(read_parts(out).values(), key=lambda r: r["case"])
