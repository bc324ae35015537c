"""Rerun recordings of a run: the robot on the plane and the signal groups over ``sim_time``.

The master hands over blocks of rows (times in s, values in SI units); each block becomes one
``send_columns`` per entity, because one ``log()`` per signal per step costs ~100 us a call.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Optional, Sequence, Tuple

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from plant.robot import WmrParams

APP_ID = "wmr_asmc_cosim"
TIMELINE = "sim_time"


def robot_geometry(params: Optional[Dict] = None) -> Dict[str, float]:
    """Half-track b, wheel radius r and CoM offset a (m) of a plant parameter mapping
    (missing names take the defaults), for drawing the robot as the run simulates it."""
    p = WmrParams()
    params = params or {}
    return {k: float(params.get(k, getattr(p, k))) for k in ("b", "r", "a")}

# Chosen to read on the viewer's dark background. Right wheel red, left wheel blue.
_RIGHT, _LEFT, _GREEN, _YELLOW = (230, 60, 60), (70, 140, 240), (60, 190, 90), (240, 210, 60)
_C1, _C2 = (170, 120, 230), (255, 150, 40)      # first / second component of the ASMC vectors
_GREY = (150, 150, 150)
_RUN_COLORS = ((90, 170, 255), (255, 140, 50), (90, 210, 120), (200, 120, 240))


def _light(c: Tuple[int, int, int]) -> Tuple[int, int, int]:
    """Paler shade of ``c``: the reference/true value drawn next to its estimate or command."""
    return tuple(int(v + 0.55 * (255 - v)) for v in c)


NORM = "|e|"   # derived series hypot(e_x, e_y)
# Group -> (signal, colour); the blueprint stacks the groups in this order.
GROUPS: Dict[str, Tuple[Tuple[str, tuple], ...]] = {
    "tracking_error": (("e_x", _RIGHT), ("e_y", _LEFT), (NORM, _YELLOW)),
    "torque": (("tau_R", _RIGHT), ("tau_L", _LEFT)),
    "wheel_speed": (("phi_dot_R", _RIGHT), ("phi_dot_L", _LEFT),
                    ("phi_dot_R_cmd", _light(_RIGHT)), ("phi_dot_L_cmd", _light(_LEFT))),
    "slip": (("gamma_dot_R", _RIGHT), ("gamma_dot_L", _LEFT), ("eta_dot", _GREEN)),
    "disturbance": (("tau_d_R", _RIGHT), ("tau_d_L", _LEFT)),
    "observer": (("xi2_1", _C1), ("D1_1", _light(_C1)), ("xi2_2", _C2), ("D1_2", _light(_C2))),
    "sliding": (("s_1", _C1), ("s_2", _C2), ("s_v_R", _RIGHT), ("s_v_L", _LEFT)),
    "tau2": (("tau2_1", _C1), ("tau2_2", _C2)),
    "pose": (("x", _RIGHT), ("y", _GREEN), ("theta", _LEFT)),
}


@dataclass(frozen=True)
class _Group:
    path: str
    names: Tuple[str, ...]
    colors: Tuple[tuple, ...]
    cols: np.ndarray                 # columns of the block, in ``names`` order (without NORM)
    with_norm: bool


def _root(prefix: str) -> str:
    p = prefix.strip("/")
    return f"/{p}" if p else ""


def _plan_groups(root: str, signal_names: Sequence[str]) -> Tuple[_Group, ...]:
    """The groups that have at least one signal present, with the columns that feed them."""
    index = {n: i for i, n in enumerate(signal_names)}
    out = []
    for group, members in GROUPS.items():
        present = [(n, c) for n, c in members if n in index]
        with_norm = group == "tracking_error" and "e_x" in index and "e_y" in index
        if not present:
            continue
        if with_norm:
            present.append(next(m for m in members if m[0] == NORM))
        names = tuple(n for n, _ in present)
        out.append(_Group(f"{root}/signals/{group}", names, tuple(c for _, c in present),
                          np.array([index[n] for n in names if n != NORM], dtype=np.intp), with_norm))
    return tuple(out)


def _ns(times_s: np.ndarray) -> np.ndarray:
    # Float seconds would be truncated to ns by rerun (t*1e9 -> int); round ourselves.
    return np.round(np.asarray(times_s, dtype=np.float64) * 1e9).astype(np.int64).astype("timedelta64[ns]")


def _trail_range() -> rrb.VisibleTimeRanges:
    return rrb.VisibleTimeRanges(timeline=TIMELINE, start=rrb.TimeRangeBoundary.infinite(),
                                 end=rrb.TimeRangeBoundary.cursor_relative())


def _plane_view(roots: Sequence[str], name: str) -> rrb.Spatial2DView:
    # The origin must be an ancestor of <root>/world (whose transform flips y) and of
    # <root>/world/robot, or the view ignores their transforms. The trail alone gets an
    # all-history time range; everything else stays latest-at (one robot, one target).
    origin = (roots[0] if len(roots) == 1 else "") or "/"
    return rrb.Spatial2DView(
        origin=origin, name=name,
        contents=[f"{r}/world/**" for r in roots] + (["/world/**"] if len(roots) > 1 else []),
        overrides={f"{r}/world/trail": _trail_range() for r in roots})


def _layout(plane: rrb.View, series: Sequence[rrb.View], title: str) -> rrb.Blueprint:
    """Plane on the left, the time-series views stacked on the right."""
    if not series:
        return rrb.Blueprint(plane)
    return rrb.Blueprint(rrb.Horizontal(plane, rrb.Vertical(*series, name="signals"),
                                        column_shares=[1, 1], name=title or None))


def _run_blueprint(root: str, groups: Sequence[_Group], title: str = "") -> rrb.Blueprint:
    series = [rrb.TimeSeriesView(origin=g.path, name=g.path.rsplit("/", 1)[1]) for g in groups]
    return _layout(_plane_view([root], title or "plane"), series, title)


class RunRecorder:
    """Writes one run to ``path`` (.rrd) or to a caller's ``rec``, block by block.

    Times are in s, values in the SI units of the signals named in ``signal_names``.
    """

    def __init__(self, path, *, recording_id: str, signal_names: Sequence[str],
                 reference_xy: Optional[np.ndarray] = None, robot: Optional[dict] = None,
                 prefix: str = "", title: str = "", blueprint: bool = True,
                 rec: "rr.RecordingStream | None" = None, connect: Optional[str] = None):
        self.signal_names = tuple(signal_names)
        if len(set(self.signal_names)) != len(self.signal_names):
            raise ValueError("duplicate signal names")
        self._root = _root(prefix)
        self._groups = _plan_groups(self._root, self.signal_names)
        idx = {n: i for i, n in enumerate(self.signal_names)}
        self._pose = [idx[n] for n in ("x", "y", "theta")] if {"x", "y", "theta"} <= idx.keys() else None
        self._xy = [idx["x"], idx["y"]] if {"x", "y"} <= idx.keys() else None
        self._ref = [idx["x_Z"], idx["y_Z"]] if {"x_Z", "y_Z"} <= idx.keys() else None
        self._owns_rec = rec is None
        self._file = None
        self._closed = False
        self.rows = 0
        bp = _run_blueprint(self._root, self._groups, title) if blueprint else None
        if rec is None:
            if path is None:
                raise ValueError("give a path or a recording stream")
            rec = rr.RecordingStream(APP_ID, recording_id=recording_id)
            # before any data; tee: the file always, and a running viewer at ``connect``
            self._file = open_rrd(rec, path, bp, connect)
        elif bp is not None:
            rec.send_blueprint(bp, make_active=False, make_default=True)
        self.rec = rec
        self._log_static(reference_xy, {**robot_geometry(), **(robot or {})})

    def _log_static(self, reference_xy, robot: dict) -> None:
        rec, w = self.rec, self._root + "/world"
        _log_world_frame(rec, w)
        if reference_xy is not None:
            _log_reference(rec, w, reference_xy)
        b, r, a = float(robot["b"]), float(robot["r"]), float(robot["a"])
        color = tuple(robot.get("color", _RUN_COLORS[0]))
        # Drawn in the robot frame (x forward, y to the left, origin at M); world/robot moves it.
        rec.log(f"{w}/robot/body", rr.Boxes2D(mins=[[-0.1, -0.8 * b]], sizes=[[a + 0.25, 1.6 * b]],
                                              colors=[color], draw_order=10.0), static=True)
        rec.log(f"{w}/robot/wheels", rr.Boxes2D(centers=[[0.0, b], [0.0, -b]],
                                                half_sizes=[[r, 0.03], [r, 0.03]],
                                                colors=[_LEFT, _RIGHT], draw_order=11.0), static=True)
        rec.log(f"{w}/robot/heading", rr.Arrows2D(origins=[[0.0, 0.0]], vectors=[[a + 0.3, 0.0]],
                                                  colors=[color], draw_order=12.0), static=True)
        # A time-stamped Points2D per sample plus an all-history visible range in the blueprint
        # draws the trail up to the cursor at O(1) cost a step; a growing LineStrips2D
        # re-sent every block would cost O(n^2) and lag behind the robot by a block.
        rec.log(f"{w}/trail", rr.Points2D.from_fields(radii=rr.Radius.ui_points(1.0), colors=[color]),
                static=True)
        rec.log(f"{w}/target", rr.Points2D.from_fields(radii=rr.Radius.ui_points(4.0),
                                                       colors=[_GREEN]), static=True)
        for g in self._groups:
            rec.log(g.path, rr.SeriesLines(names=list(g.names), colors=list(g.colors)), static=True)
        # log() goes through a batching thread, send_columns() does not: flush so that the
        # static chunks always precede the data and two equal runs give equal files
        rec.flush()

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
        rec, w = self.rec, self._root + "/world"
        index = [rr.TimeColumn(TIMELINE, duration=_ns(t))]
        for g in self._groups:
            data = v[:, g.cols]
            if g.with_norm:
                data = np.column_stack([data, np.hypot(data[:, 0], data[:, 1])])
            rec.send_columns(g.path, index, rr.Scalars.columns(scalars=data))
        if self._pose is not None:
            x, y, th = v[:, self._pose].T
            zero = np.zeros_like(x)
            rec.send_columns(f"{w}/robot", index, rr.Transform3D.columns(
                translation=np.column_stack([x, y, zero]),
                quaternion=np.column_stack([zero, zero, np.sin(th / 2), np.cos(th / 2)])))
        if self._xy is not None:
            rec.send_columns(f"{w}/trail", index, rr.Points2D.columns(positions=v[:, self._xy]))
        if self._ref is not None:
            rec.send_columns(f"{w}/target", index, rr.Points2D.columns(positions=v[:, self._ref]))
        self.rows += len(t)
        if self._file is not None:
            self._file.check()   # a write error stops the run within this block

    def close(self) -> None:
        """Flush everything; on an owned stream also write the footer (idempotent)."""
        if self._closed:
            return
        self._closed = True
        if self._owns_rec:
            self.rec.disconnect()   # flushes, then writes the footer and closes the file
            if self._file is not None:
                self._file.close()
        else:
            self.rec.flush()

    def __enter__(self) -> "RunRecorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def open_rrd(rec: rr.RecordingStream, path, blueprint=None, connect: Optional[str] = None):
    """``rec``'s file sink at ``path`` (cosim/rrd_io.py: write errors raised in our code),
    teed to a viewer at ``connect``."""
    from cosim.rrd_io import RrdFile
    return RrdFile(rec, path, default_blueprint=blueprint,
                   sinks=(rr.GrpcSink(connect),) if connect else ())


def _log_world_frame(rec: rr.RecordingStream, world: str) -> None:
    # Spatial2DView draws y downwards (image convention); mirror y so the plane reads with
    # y up and a positive theta turns the robot anticlockwise on screen.
    rec.log(world, rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)


def _log_reference(rec: rr.RecordingStream, world: str, reference_xy) -> None:
    xy = np.asarray(reference_xy, dtype=np.float64).reshape(-1, 2)
    rec.log(f"{world}/reference", rr.LineStrips2D([xy], radii=rr.Radius.ui_points(0.75),
                                                  colors=[_GREY], draw_order=1.0), static=True)


def write_comparison(path, *, recording_id: str, runs: Dict[str, Dict[str, np.ndarray]],
                     reference_xy, robot: Optional[dict] = None, block: int = 1000) -> None:
    """One .rrd with each run (``{"time": s, signal: values}``) under its own prefix.

    The blueprint puts both robots on one plane and, per signal group, every run's series in
    one plot, labelled ``<run> <signal>``.
    """
    rec = rr.RecordingStream(APP_ID, recording_id=recording_id)
    plans = {name: _plan_groups(_root(name), [k for k in run if k != "time"])
             for name, run in runs.items()}
    file = open_rrd(rec, path, _comparison_blueprint(plans))
    try:
        _log_world_frame(rec, "/world")
        if reference_xy is not None:
            _log_reference(rec, "/world", reference_xy)
        for i, (name, run) in enumerate(runs.items()):
            names = [k for k in run if k != "time"]
            t = np.asarray(run["time"], dtype=np.float64)
            values = np.column_stack([np.asarray(run[n], dtype=np.float64) for n in names]) \
                if names else np.empty((len(t), 0))
            style = {**robot_geometry(robot), "color": _RUN_COLORS[i % len(_RUN_COLORS)]}
            with RunRecorder(None, recording_id=recording_id, signal_names=names, robot=style,
                             prefix=name, blueprint=False, rec=rec) as rr_run:
                for s in range(0, len(t), block):
                    rr_run.log_block(t[s:s + block], values[s:s + block])
                    file.check()
    finally:
        rec.disconnect()
        file.close()


def _comparison_blueprint(plans: Dict[str, Tuple[_Group, ...]]) -> rrb.Blueprint:
    roots = [_root(n) for n in plans]
    series = []
    for group in GROUPS:
        members = {n: g for n, gs in plans.items() for g in gs if g.path.endswith("/" + group)}
        if not members:
            continue
        # Same data names in every run: relabel per run in the view, keep the stored names exact.
        overrides = {}
        for i, (n, g) in enumerate(members.items()):
            colors = list(g.colors) if i == 0 else [_light(c) for c in g.colors]
            overrides[g.path] = rr.SeriesLines(names=[f"{n} {s}" for s in g.names], colors=colors,
                                               widths=[1.5 if i == 0 else 1.0] * len(g.names))
        series.append(rrb.TimeSeriesView(origin="/", name=group,
                                         contents=[g.path for g in members.values()],
                                         overrides=overrides))
    return _layout(_plane_view(roots, " vs ".join(plans)), series, " vs ".join(plans))


def read_series(path, entity: str) -> Tuple[np.ndarray, np.ndarray]:
    """Times (s) and values (n, k) of the Scalars logged at ``entity`` in the .rrd at ``path``."""
    from rerun.chunk import RrdReader

    # Chunks rather than ChunkStore.reader(): the latter needs datafusion, not a rerun-sdk dependency.
    entity = "/" + entity.strip("/")
    chunks = (RrdReader(str(path)).stream()
              .filter(content=entity, is_static=False, components="Scalars:scalars").to_chunks())
    if not chunks:
        raise KeyError(f"no scalars at {entity} in {path}")
    ns, rows = [], []
    for c in chunks:
        batch = c.to_record_batch()
        col = batch.column("Scalars:scalars")
        ns.append(batch.column(TIMELINE).cast("int64").to_numpy())
        rows.append(col.flatten().to_numpy(zero_copy_only=False).reshape(len(col), -1))
    ns, values = np.concatenate(ns), np.concatenate(rows)
    order = np.argsort(ns, kind="stable")
    return ns[order] / 1e9, values[order]
