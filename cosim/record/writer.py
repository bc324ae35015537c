"""Writing recordings: one run block by block (RunRecorder), or several runs of one
scenario into one comparison recording (write_comparison)."""
from __future__ import annotations

from typing import Dict, List, Optional, Sequence

import numpy as np
import pyarrow as pa
import rerun as rr

from cosim.record.blueprint import Run, make_blueprint
from cosim.record.layout import (APP_ID, CHUNK_ROWS, DERIVED, SHARED, TIMELINE,
                                 TRAIL_SEGMENT, ns, recorded_fields, root_of)
from cosim.record.plane import log_grid, log_reference, log_robot, log_target_style, log_world_frame
from cosim.record.style import FAMILIES, family_of, robot_geometry, title_of


class RunRecorder:
    """Writes one run to ``path`` (.rrd) or to a caller's ``rec``, block by block.

    Times are in s, values in the SI units of the signals named in ``signal_names``. Rows are
    buffered and written every ``chunk_rows`` rows and at close (with ``connect``, every
    block, so that a live viewer follows the run).
    """

    def __init__(self, path, *, recording_id: str, signal_names: Sequence[str],
                 reference_xy: Optional[np.ndarray] = None, robot: Optional[dict] = None,
                 prefix: str = "", title: str = "", blueprint: bool = True,
                 rec: "rr.RecordingStream | None" = None, connect: Optional[str] = None,
                 controller: Optional[str] = None, family: Optional[int] = None,
                 target: Optional[str] = "", grid: bool = True, chunk_rows: Optional[int] = None,
                 constants: Optional[Dict[str, float]] = None, omit: Sequence[str] = ()):
        self.signal_names = tuple(signal_names)
        # the controller's design constants some derived signals need (layout.DERIVED: lam, d)
        self._constants = {k: float(v) for k, v in (constants or {}).items()}
        if len(set(self.signal_names)) != len(self.signal_names):
            raise ValueError("duplicate signal names")
        if controller is None and " / " in title:   # the runner's "<scenario> / <controller>"
            controller = title.rsplit(" / ", 1)[1].strip()
        self._root = root_of(prefix)
        # ``omit``: signals that are in the rows but not worth a field (idle outputs)
        omitted = set(omit)
        self.fields = recorded_fields([n for n in self.signal_names if n not in omitted], tuple(self._constants))
        idx = {n: i for i, n in enumerate(self.signal_names)}
        self._idx = idx
        true_pose = {"x_true", "y_true", "theta_true"} <= idx.keys()
        pose = ("x_true", "y_true", "theta_true") if true_pose else ("x", "y", "theta")
        self._pose = [idx[n] for n in pose] if set(pose) <= idx.keys() else None
        xy = pose[:2]
        self._xy = [idx[n] for n in xy] if set(xy) <= idx.keys() else None
        # the moving reference point: at <root>/world/target, at ``target`` if given, none if None
        self._ref = [idx["x_Z"], idx["y_Z"]] if target is not None and {"x_Z", "y_Z"} <= idx.keys() else None
        self._target_path = target or f"{self._root}/world/target"
        # a file of our own is written block by block (the master's blocks): a kill or a full
        # disk then loses at most one block; a comparison, written from memory, takes CHUNK_ROWS
        self._chunk_rows = (0 if connect or rec is None else CHUNK_ROWS) if chunk_rows is None \
            else int(chunk_rows)
        self._buf_t: List[np.ndarray] = []
        self._buf_v: List[np.ndarray] = []
        self._buffered = 0
        self._trail_last: Optional[np.ndarray] = None   # last point of the previous segment
        self._lo = np.full(2, np.inf)
        self._hi = np.full(2, -np.inf)
        self._grid = grid
        if reference_xy is not None:
            ref = np.asarray(reference_xy, dtype=np.float64).reshape(-1, 2)
            self._lo, self._hi = np.minimum(self._lo, ref.min(0)), np.maximum(self._hi, ref.max(0))
        self._owns_rec = rec is None
        self._closed = False
        self.rows = 0
        self.family = family_of(controller) if family is None else family % len(FAMILIES)
        self.label = (robot or {}).get("label") or title_of(controller, prefix.upper() or "robot")
        run = Run(self._root, self.label, self.family, self.fields)
        bp = make_blueprint([run], compare=False, title=title) if blueprint else None
        self._file = None
        if rec is None:
            if path is None:
                raise ValueError("give a path or a recording stream")
            rec = rr.RecordingStream(APP_ID, recording_id=recording_id)
            # the file always (through our writer), and a running viewer at ``connect`` to watch live
            self._file = open_rrd(rec, path, bp, connect)
        elif bp is not None:
            rec.send_blueprint(bp, make_active=False, make_default=True)
        self.rec = rec
        w = self._root + "/world"
        log_world_frame(rec, w)
        if reference_xy is not None:
            log_reference(rec, w, reference_xy)
        log_robot(rec, w, {**robot_geometry(), **(robot or {})}, self.family, self.label)
        if self._ref is not None:
            log_target_style(rec, self._target_path)

    def log_block(self, times_s: np.ndarray, values: np.ndarray) -> None:
        """Log rows ``values[i]`` (shape (n, k), SI) at ``times_s[i]`` (s), one sample per row."""
        if self._closed:
            raise RuntimeError("recorder is closed")
        t = np.asarray(times_s, dtype=np.float64)
        v = np.asarray(values, dtype=np.float64)
        if v.ndim != 2 or t.ndim != 1 or v.shape != (len(t), len(self.signal_names)):
            raise ValueError(f"expected times (n,) and values (n, {len(self.signal_names)}), "
                             f"got {t.shape} and {v.shape}")
        if len(t) == 0:
            return
        self.rows += len(t)
        if not self._buffered and len(t) >= self._chunk_rows:
            # written at once (a file of our own: every block): no copy to buffer and join
            self._buf_t, self._buf_v, self._buffered = [t], [v], len(t)
        else:
            self._buf_t.append(t.copy())
            self._buf_v.append(v.copy())
            self._buffered += len(t)
        if self._buffered >= self._chunk_rows:
            self._write()
            if self._file is not None:
                self._file.check()   # a write error stops the run within this block

    def _column(self, v: np.ndarray, name: str, made: Dict[str, np.ndarray]) -> np.ndarray:
        """The column of signal ``name`` in rows ``v``; a derived one made once a write (``made``:
        xi2_err_k needs D1_true_k, itself a field)."""
        if name in self._idx:
            return v[:, self._idx[name]]
        if name not in made:
            need, consts, fn = DERIVED[name]
            made[name] = fn(*(self._column(v, n, made) for n in need), **{c: self._constants[c] for c in consts})
        return made[name]

    def _write(self) -> None:
        if not self._buffered:
            return
        t, v = ((self._buf_t[0], self._buf_v[0]) if len(self._buf_t) == 1 else
                (np.concatenate(self._buf_t), np.concatenate(self._buf_v)))
        self._buf_t, self._buf_v, self._buffered = [], [], 0
        rec, w = self.rec, self._root + "/world"
        index = [rr.TimeColumn(TIMELINE, duration=ns(t))]
        if self.fields:
            made: Dict[str, np.ndarray] = {}
            values = pa.StructArray.from_arrays([pa.array(self._column(v, n, made)) for n in self.fields],
                                                names=list(self.fields))
            rec.send_columns(f"{self._root}/signals", index,
                             rr.DynamicArchetype.columns(archetype="Signals", components={"values": values}))
        # the drawing: segments of the trail, and the robot and the target at their ends
        # (a write ends with a shorter segment if need be; the line stays continuous)
        ends = np.arange(TRAIL_SEGMENT - 1, len(t), TRAIL_SEGMENT)
        if len(ends) == 0 or ends[-1] != len(t) - 1:
            ends = np.append(ends, len(t) - 1)
        at = [rr.TimeColumn(TIMELINE, duration=ns(t[ends]))]
        if self._pose is not None:
            x, y, th = v[ends][:, self._pose].T
            zero = np.zeros_like(x)
            rec.send_columns(f"{w}/robot", at, rr.Transform3D.columns(
                translation=np.column_stack([x, y, zero]),
                quaternion=np.column_stack([zero, zero, np.sin(th / 2), np.cos(th / 2)])))
        if self._xy is not None:
            xy = v[:, self._xy]
            self._lo, self._hi = np.minimum(self._lo, xy.min(0)), np.maximum(self._hi, xy.max(0))
            self._log_trail(t, xy, ends)
        if self._ref is not None:
            rec.send_columns(self._target_path, at, rr.Points2D.columns(positions=v[ends][:, self._ref]))

    def _log_trail(self, t: np.ndarray, xy: np.ndarray, ends: np.ndarray) -> None:
        pts = xy if self._trail_last is None else np.vstack([self._trail_last, xy])
        off = 0 if self._trail_last is None else 1            # pts[off + i] is the sample at t[i]
        starts = np.concatenate([[0], ends[:-1] + off])       # each segment starts at the last end
        self._trail_last = xy[-1:].copy()
        self.rec.send_columns(f"{self._root}/world/trail", [rr.TimeColumn(TIMELINE, duration=ns(t[ends]))],
                              rr.LineStrips2D.columns(strips=_strips(pts, starts, ends + off + 1)))

    def close(self) -> None:
        """Write what is buffered and the grid; on an owned stream also the footer (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            self._write()
            if self._grid and np.all(np.isfinite(self._lo)):
                log_grid(self.rec, self._root + "/world", self._lo - 1.0, self._hi + 1.0)
                self.rec.flush()
        finally:
            if self._owns_rec:
                self.rec.disconnect()   # flushes, then writes the footer
                if self._file is not None:
                    self._file.close()
            else:
                self.rec.flush()

    def __enter__(self) -> "RunRecorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _strips(pts: np.ndarray, starts: np.ndarray, stops: np.ndarray) -> pa.Array:
    """The strips ``pts[starts[i]:stops[i]]`` as one Arrow array of rerun's LineStrip2D type.

    Built in one go: rerun converts a list of strips one strip at a time, which was half of
    the cost of recording a run (2 000 strips in 40 s at 1 ms). The same values (float32) and
    type, so the same recording."""
    lengths = stops - starts
    offsets = np.zeros(len(starts) + 1, dtype=np.int32)
    np.cumsum(lengths, out=offsets[1:])
    # the index of every point of every strip: starts[i], starts[i] + 1, ... < stops[i]
    idx = np.arange(offsets[-1]) - np.repeat(offsets[:-1] - starts, lengths)
    flat = np.ascontiguousarray(pts[idx], dtype=np.float32).reshape(-1)
    points = pa.FixedSizeListArray.from_arrays(pa.array(flat), type=_STRIP_TYPE.value_type)
    return pa.ListArray.from_arrays(pa.array(offsets), points, type=_STRIP_TYPE)


_STRIP_TYPE = rr.components.LineStrip2DBatch._ARROW_DATATYPE


def open_rrd(rec: rr.RecordingStream, path, blueprint=None, connect: Optional[str] = None):
    """``rec``'s file sink at ``path`` (cosim/record/rrd_io.py: write errors raised in our code),
    teed to a viewer at ``connect``."""
    from cosim.record.rrd_io import RrdFile
    return RrdFile(rec, path, default_blueprint=blueprint,
                   sinks=(rr.GrpcSink(connect),) if connect else ())


def write_comparison(path, *, recording_id: str, runs: Dict[str, Dict[str, np.ndarray]],
                     reference_xy, robot: Optional[dict] = None, block: Optional[int] = None,
                     constants: Optional[Dict[str, Dict[str, float]]] = None) -> None:
    """One .rrd with each run (``{"time": s, signal: values}``, keyed by controller) under its
    own prefix, on one time line.

    The blueprint puts the robots on one plane, and each plot shows every run's series in the
    run's colour family, labelled ``<CONTROLLER> <series>``. ``block``: rows per chunk
    (default CHUNK_ROWS). ``constants``: each run's design constants (RunRecorder), by its key.
    """
    constants = constants or {}
    rec = rr.RecordingStream(APP_ID, recording_id=recording_id)
    plan = []
    for i, (name, run) in enumerate(runs.items()):
        names = [k for k in run if k != "time"]
        plan.append(Run(root_of(name), title_of(name, name.upper()), family_of(name, default=i),
                         recorded_fields(names, tuple(constants.get(name, {})))))
    shared = frozenset(
        s for s in SHARED
        if all(s in run for run in runs.values()) and len({len(run[s]) for run in runs.values()}) == 1
        and all(np.array_equal(run[s], next(iter(runs.values()))[s]) for run in runs.values()))
    file = open_rrd(rec, path, make_blueprint(plan, compare=True, shared=shared))
    try:
        log_world_frame(rec, "/world")
        if reference_xy is not None:
            log_reference(rec, "/world", reference_xy)
        lo, hi = np.full(2, np.inf), np.full(2, -np.inf)
        if reference_xy is not None:
            ref = np.asarray(reference_xy, dtype=np.float64).reshape(-1, 2)
            lo, hi = ref.min(0), ref.max(0)
        for i, ((name, run), p) in enumerate(zip(runs.items(), plan)):
            names = [k for k in run if k != "time"]
            t = np.asarray(run["time"], dtype=np.float64)
            values = np.column_stack([np.asarray(run[n], dtype=np.float64) for n in names]) \
                if names else np.empty((len(t), 0))
            style = {**robot_geometry(robot), "label": p.label}
            with RunRecorder(None, recording_id=recording_id, signal_names=names, robot=style,
                             prefix=name, blueprint=False, rec=rec, family=p.family, grid=False,
                             constants=constants.get(name),
                             # the reference point is the same in every run: drawn once
                             target="/world/target" if i == 0 else None, chunk_rows=block) as rr_run:
                step = rr_run._chunk_rows or max(len(t), 1)
                for k in range(0, len(t), step):
                    rr_run.log_block(t[k:k + step], values[k:k + step])
                    file.check()
                lo, hi = np.minimum(lo, rr_run._lo), np.maximum(hi, rr_run._hi)
        if np.all(np.isfinite(lo)):
            log_grid(rec, "/world", lo - 1.0, hi + 1.0)
        rec.flush()
        file.check()
    finally:
        rec.disconnect()
        file.close()


# --- reading back ---------------------------------------------------------------------------------
