"""Rerun recordings of a run: the robot on the plane and the signals over ``sim_time``.

What a recording holds (``<p>`` = "" for one run, the controller's name in a comparison):

- ``<p>/signals``: every recorded signal of a sample as one field of the struct component
  ``Signals:values`` (field = signal name, float64, SI units; ``e_norm`` = hypot(e_x, e_y)
  and ``xi2_err_k`` = xi2_k - D1_k are derived here). The blueprint's plots pick fields with
  component mappings. One struct per sample shares one time and one row-id column among all
  signals, where an entity per signal group repeated both: the files are smaller, and they
  are written as a few large chunks, which the viewer loads many times faster than the
  hundreds of small ones it got before.
- ``<p>/world``: the drawing of the plane. A static y mirror; ``<p>/world/robot``, a Transform3D
  (the true pose when ``x_true``, ``y_true``, ``theta_true`` exist, else the measured one) with
  the chassis drawn once below it; ``<p>/world/trail``, the path as LineStrips2D segments of
  TRAIL_SEGMENT samples, every sample in them; ``<p>/world/target``, the reference point (once,
  at ``/world/target``, in a comparison); static ``world/reference`` and ``world/grid``. The
  robot and the target move at the end of each trail segment (every 20 ms at a 1 ms step):
  a Transform3D per sample made the viewer's loading several seconds slower for no visible
  difference, and the samples themselves are all in ``<p>/signals``.

The default blueprint opens on an overview (the plane and the plots that tell how a run
went), with the other signals on further tabs. Every series aggregates by min/max, so no peak
and no chattering is averaged away when a pixel covers many samples; every colour keeps a 3:1
contrast on the viewer's light and dark themes.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb
from rerun.blueprint.encodings import ComponentSourceKind, VisualizerComponentMapping

from controller import registry
from plant.robot import WmrParams

APP_ID = "wmr_asmc_cosim"
TIMELINE = "sim_time"
SIGNALS_COMPONENT = "Signals:values"   # archetype "Signals", component "values"
STEADY_FROM_S = 10.0    # start of the steady-state plots: the metrics' "t >= 10 s"
TRAIL_SEGMENT = 20      # samples per trail segment; the robot and target move once a segment
CHUNK_ROWS = 1 << 16    # rows buffered before a write; the viewer loads few large chunks fastest


def robot_geometry(params: Optional[Dict] = None) -> Dict[str, float]:
    """Half-track b, wheel radius r and CoM offset a (m) of a plant parameter mapping
    (missing names take the defaults), for drawing the robot as the run simulates it."""
    p = WmrParams()
    params = params or {}
    return {k: float(params.get(k, getattr(p, k))) for k in ("b", "r", "a")}


# --- colours --------------------------------------------------------------------------------
# Each controller has a family of four colours (registry order: ASMC blue, DOSM orange), so a
# controller keeps its hue in every plot and on the plane. Every colour has a contrast of at
# least 3:1 against both the viewer's light (white) and dark (#0d1011) backgrounds.
FAMILIES: Tuple[Tuple[Tuple[int, int, int], ...], ...] = (
    ((40, 120, 220), (0, 150, 160), (140, 86, 200), (40, 150, 60)),     # blue, teal, purple, green
    ((220, 110, 0), (210, 50, 50), (170, 130, 0), (210, 80, 160)),      # orange, red, ochre, pink
    ((40, 150, 60), (120, 140, 0), (0, 140, 140), (160, 100, 40)),      # green, olive, teal, brown
    ((190, 60, 190), (120, 90, 230), (160, 100, 40), (0, 140, 190)),    # magenta, violet, brown, cyan
)
FAMILY_NAMES = ("blue", "orange", "green", "magenta")
GREY = (128, 128, 128)              # the reference curve
GRID = (128, 128, 128, 90)          # grid lines, translucent so that they stay behind


def family_of(controller: Optional[str], default: int = 0) -> int:
    """Colour family of a controller: its place in the registry, else ``default``."""
    names = registry.names()
    return names.index(controller) % len(FAMILIES) if controller in names else default % len(FAMILIES)


def _title_of(controller: Optional[str], fallback: str) -> str:
    return registry.get(controller).title if controller in registry.names() else fallback


# --- signals and plots ------------------------------------------------------------------------
# Signals that two runs of one scenario share by construction (the reference point, the
# prescribed disturbance (27) and slips (28)): a comparison plots them once when they are equal.
SHARED = ("x_Z", "y_Z", "tau_d_R", "tau_d_L", "gamma_dot_R", "gamma_dot_L", "eta_dot")

# Derived signals: name -> (the recorded signals it needs, how).
DERIVED = {
    "e_norm": (("e_x", "e_y"), np.hypot),
    "xi2_err_1": (("xi2_1", "D1_1"), np.subtract),
    "xi2_err_2": (("xi2_2", "D1_2"), np.subtract),
}

# Signal families, in order: what read_series() returns for ``<prefix>/signals/<group>``.
GROUPS: Dict[str, Tuple[str, ...]] = {
    "tracking_error": ("e_x", "e_y", "e_norm"),
    "torque": ("tau_R", "tau_L", "tau_applied_R", "tau_applied_L"),
    "wheel_speed": ("phi_dot_R", "phi_dot_L", "phi_dot_R_cmd", "phi_dot_L_cmd"),
    "slip": ("gamma_dot_R", "gamma_dot_L", "eta_dot"),
    "disturbance": ("tau_d_R", "tau_d_L"),
    "observer": ("xi2_1", "D1_1", "xi2_2", "D1_2"),
    "observer_error": ("xi2_err_1", "xi2_err_2"),
    "sliding": ("s_1", "s_2"),
    "wheel_sliding": ("s_v_R", "s_v_L"),
    "tau2": ("tau2_1", "tau2_2"),
    "position": ("x", "y", "x_true", "y_true"),
    "heading": ("theta", "theta_true"),
    "reference": ("x_Z", "y_Z"),
}


@dataclass(frozen=True)
class Plot:
    """One time-series view: one quantity, its unit, and (signal, legend label) pairs."""

    quantity: str
    unit: str
    series: Tuple[Tuple[str, str], ...]

    def title(self, steady_from: Optional[float] = None) -> str:
        when = f", t >= {steady_from:g} s" if steady_from is not None else ""
        return f"{self.quantity}{when} ({self.unit})"


PLOTS: Dict[str, Plot] = {
    "error": Plot("tracking error, reference - M", "m", (("e_x", "e_x"), ("e_y", "e_y"), ("e_norm", "|e|"))),
    "error_x": Plot("tracking error in x, e_x", "m", (("e_x", "e_x"),)),
    "error_y": Plot("tracking error in y, e_y", "m", (("e_y", "e_y"),)),
    "error_norm": Plot("tracking error |e|", "m", (("e_norm", "|e|"),)),
    "torque": Plot("wheel torque", "N.m", (("tau_R", "right"), ("tau_L", "left"),
                                          ("tau_applied_R", "right, applied"),
                                          ("tau_applied_L", "left, applied"))),
    "torque_R": Plot("right wheel torque", "N.m", (("tau_R", "commanded"), ("tau_applied_R", "applied"))),
    "torque_L": Plot("left wheel torque", "N.m", (("tau_L", "commanded"), ("tau_applied_L", "applied"))),
    "disturbance": Plot("input torque disturbance tau_d", "N.m", (("tau_d_R", "right"), ("tau_d_L", "left"))),
    "wheel_speed": Plot("wheel speed", "rad/s", (("phi_dot_R", "right"), ("phi_dot_L", "left"),
                                               ("phi_dot_R_cmd", "right, commanded"),
                                               ("phi_dot_L_cmd", "left, commanded"))),
    "slip": Plot("slip velocity", "m/s", (("gamma_dot_R", "right, longitudinal"),
                                         ("gamma_dot_L", "left, longitudinal"), ("eta_dot", "lateral"))),
    "observer": Plot("observer: disturbance D1 and estimate xi2", "m/s",
                     (("D1_1", "D1 x"), ("xi2_1", "xi2 x"), ("D1_2", "D1 y"), ("xi2_2", "xi2 y"))),
    "observer_error": Plot("observer estimation error xi2 - D1", "m/s", (("xi2_err_1", "x"), ("xi2_err_2", "y"))),
    "sliding": Plot("ASMC sliding variable s, eq (19)", "m/s2", (("s_1", "s x"), ("s_2", "s y"))),
    "tau2": Plot("ASMC adaptive term tau2, eq (22)", "m/s2", (("tau2_1", "tau2 x"), ("tau2_2", "tau2 y"))),
    "wheel_sliding": Plot("DOSM wheel-speed sliding variable s_v", "rad/s",
                          (("s_v_R", "right"), ("s_v_L", "left"))),
    "position_x": Plot("position x of M", "m", (("x", "measured"), ("x_true", "true"), ("x_Z", "reference"))),
    "position_y": Plot("position y of M", "m", (("y", "measured"), ("y_true", "true"), ("y_Z", "reference"))),
    "heading": Plot("heading theta, unwrapped", "rad", (("theta", "measured"), ("theta_true", "true"))),
}
STEADY = "@steady"   # suffix of a plot key: the same plot from STEADY_FROM_S on

# (tab name, plot keys); the first tab also holds the plane view. Plots without any recorded
# signal are left out, and so are tabs left empty.
SINGLE_TABS = (
    ("overview", ("error", "error" + STEADY, "torque", "observer", "observer_error", "wheel_speed")),
    ("tracking", ("error", "error" + STEADY, "position_x", "position_y", "heading")),
    ("torques and wheels", ("torque", "disturbance", "wheel_speed", "slip")),
    ("controller", ("observer", "observer_error", "sliding", "tau2", "wheel_sliding")),
)
COMPARE_TABS = (
    ("overview", ("error_norm", "error_norm" + STEADY, "torque_R", "torque_L", "observer", "observer_error")),
    ("tracking", ("error_x", "error_y", "error_x" + STEADY, "error_y" + STEADY, "position_x", "position_y",
                  "heading")),
    ("torques and wheels", ("torque_R", "torque_L", "disturbance", "wheel_speed", "slip")),
    ("controller", ("observer", "observer_error", "sliding", "tau2", "wheel_sliding")),
)
OVERVIEW_PLOTS = 6      # at most, beside the plane


def plot_signals() -> Tuple[str, ...]:
    """Every signal a plot shows, in a fixed order: the fields a recording may hold."""
    seen = dict.fromkeys(s for p in PLOTS.values() for s, _ in p.series)
    return tuple(dict.fromkeys([*seen, "x", "y", "theta", "x_true", "y_true", "theta_true", "x_Z", "y_Z"]))


def recorded_fields(signal_names: Sequence[str]) -> Tuple[str, ...]:
    """The struct fields recorded for a run with these signals (derived ones included)."""
    have = set(signal_names)
    have |= {d for d, (need, _) in DERIVED.items() if set(need) <= have}
    return tuple(s for s in plot_signals() if s in have)


@dataclass(frozen=True)
class _Run:
    """One run in a blueprint: entity root, legend prefix, colour family, recorded fields."""

    root: str
    label: str
    family: int
    fields: Tuple[str, ...]


def _root(prefix: str) -> str:
    p = prefix.strip("/")
    return f"/{p}" if p else ""


def _ns(times_s: np.ndarray) -> np.ndarray:
    # Float seconds would be truncated to ns by rerun (t*1e9 -> int); round ourselves.
    return np.round(np.asarray(times_s, dtype=np.float64) * 1e9).astype(np.int64).astype("timedelta64[ns]")


# --- blueprint ----------------------------------------------------------------------------------
def _series(field: str, label: str, color) -> rr.blueprint.visualizers.Visualizer:
    mapping = VisualizerComponentMapping(target="Scalars:scalars", source_kind=ComponentSourceKind.SourceComponent,
                                         source_component=SIGNALS_COMPONENT, selector=f".{field}")
    return rr.SeriesLines(names=label, colors=[color], widths=[1.5],
                          aggregation_policy="MinMax").visualizer(mappings=[mapping])


def _plot_view(key: str, runs: Sequence[_Run], compare: bool,
               shared: frozenset = frozenset()) -> Optional[rrb.TimeSeriesView]:
    """The view of plot ``key`` (``<plot>@steady``: from STEADY_FROM_S on) over ``runs``.

    In a comparison a ``shared`` signal (the same in every run, as the reference point or the
    prescribed disturbances) is shown once, from the first run holding it, in neutral colours.
    """
    base, steady = key.split("@")[0], key.endswith(STEADY)
    plot = PLOTS[base]
    overrides: Dict[str, list] = {}
    shown = set()
    both = "both" if len(runs) == 2 else "all runs"
    for run in runs:
        fam, series = FAMILIES[run.family], []
        own = [(s, lab) for s, lab in plot.series if s in run.fields and s not in shared]
        for i, (s, lab) in enumerate(own):
            series.append(_series(s, f"{run.label} {lab}" if compare else lab, fam[i % len(fam)]))
        common = [(s, lab) for s, lab in plot.series if s in run.fields and s in shared and s not in shown]
        for i, (s, lab) in enumerate(common):
            color = GREY if s in ("x_Z", "y_Z") else FAMILIES[2][i % 4]
            series.append(_series(s, lab if s in ("x_Z", "y_Z") else f"{lab} ({both})", color))
            shown.add(s)
        if series:
            overrides[f"{run.root}/signals"] = series
    if not overrides:
        return None
    kw = {}
    if steady:
        kw["time_ranges"] = rrb.VisibleTimeRange(
            TIMELINE, start=rrb.TimeRangeBoundary.absolute(seconds=STEADY_FROM_S),
            end=rrb.TimeRangeBoundary.infinite())
    # (the viewer draws the series in entity-path order, whatever the order here)
    return rrb.TimeSeriesView(origin="/", name=plot.title(STEADY_FROM_S if steady else None),
                              contents=list(overrides), overrides=overrides,
                              plot_legend=rrb.PlotLegend(corner="RightTop"), **kw)


def _trail_range() -> rrb.VisibleTimeRanges:
    return rrb.VisibleTimeRanges(timeline=TIMELINE, start=rrb.TimeRangeBoundary.infinite(),
                                 end=rrb.TimeRangeBoundary.cursor_relative())


def _plane_view(runs: Sequence[_Run]) -> rrb.Spatial2DView:
    # The origin must be an ancestor of <root>/world (whose transform flips y) and of
    # <root>/world/robot, or the view ignores their transforms. The trail alone gets an
    # all-history time range; everything else stays latest-at (one robot, one target).
    roots = [r.root for r in runs]
    shared = len(runs) > 1
    origin = "/" if shared else (roots[0] or "/")
    who = ", ".join(f"{r.label} {FAMILY_NAMES[r.family]}" for r in runs)
    return rrb.Spatial2DView(
        origin=origin, name=f"robot on the plane, grid lines 1 m apart: {who}, reference grey",
        contents=[f"{r}/world/**" for r in roots] + (["/world/**"] if shared else []),
        overrides={f"{r}/world/trail": _trail_range() for r in roots})


def _blueprint(runs: Sequence[_Run], compare: bool, title: str = "",
               shared: frozenset = frozenset()) -> rrb.Blueprint:
    tabs = []
    for i, (name, keys) in enumerate(COMPARE_TABS if compare else SINGLE_TABS):
        views = [v for v in (_plot_view(k, runs, compare, shared) for k in keys) if v is not None]
        if i == 0:
            views = views[:OVERVIEW_PLOTS]
            plots = rrb.Grid(*views, grid_columns=2) if views else None
            tabs.append(rrb.Horizontal(_plane_view(runs), *([plots] if plots else []),
                                       column_shares=[2, 3] if plots else None, name=name))
        elif views:
            tabs.append(rrb.Grid(*views, grid_columns=2, name=name))
    return rrb.Blueprint(rrb.Tabs(*tabs, active_tab=0, name=title or None),
                         rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(state="collapsed", timeline=TIMELINE, play_state="following"))


# --- the plane ----------------------------------------------------------------------------------
def _static(rec: rr.RecordingStream, path: str, archetype) -> None:
    # log() goes through a batching thread whose chunks' order depends on timing; flushing
    # after each static keeps the files of two equal runs equal (`rerun rrd compare`).
    rec.log(path, archetype, static=True)
    rec.flush()


def _log_world_frame(rec: rr.RecordingStream, world: str) -> None:
    # Spatial2DView draws y downwards (image convention); mirror y so the plane reads with
    # y up and a positive theta turns the robot anticlockwise on screen.
    _static(rec, world, rr.Transform3D(scale=[1.0, -1.0, 1.0]))


def _log_reference(rec: rr.RecordingStream, world: str, reference_xy) -> None:
    xy = np.asarray(reference_xy, dtype=np.float64).reshape(-1, 2)
    # Above the trails, so that laps of the robots never hide it.
    _static(rec, f"{world}/reference", rr.LineStrips2D([xy], radii=rr.Radius.ui_points(0.75), colors=[GREY],
                                                  labels=["reference"], show_labels=False,
                                                  draw_order=30.0))


def _log_grid(rec: rr.RecordingStream, world: str, lo: np.ndarray, hi: np.ndarray, step: float = 1.0) -> None:
    """Static grid lines every ``step`` m covering [lo, hi] (m), labelled in m at two edges."""
    x0, y0 = math.floor(lo[0] / step) * step, math.floor(lo[1] / step) * step
    x1, y1 = math.ceil(hi[0] / step) * step, math.ceil(hi[1] / step) * step
    xs = np.arange(x0, x1 + step / 2, step)
    ys = np.arange(y0, y1 + step / 2, step)
    lines = [[[x, y0], [x, y1]] for x in xs] + [[[x0, y], [x1, y]] for y in ys]
    _static(rec, f"{world}/grid/lines", rr.LineStrips2D(lines, radii=rr.Radius.ui_points(0.5), colors=[GRID],
                                                   draw_order=0.0))
    # Tick values just outside the bottom and left edges, the axis names just inside.
    pos = [[x, y0 - 0.3 * step] for x in xs] + [[x0 - 0.35 * step, y] for y in ys]
    labels = [f"{x:g}" for x in xs] + [f"{y:g}" for y in ys]
    pos += [[x1 - 0.5 * step, y0 + 0.3 * step], [x0 + 0.5 * step, y1 - 0.3 * step]]
    labels += ["x (m)", "y (m)"]
    _static(rec, f"{world}/grid/labels", rr.Points2D(pos, radii=rr.Radius.ui_points(0.0), colors=[GREY],
                                                labels=labels, show_labels=True, draw_order=1.0))


def _log_robot(rec: rr.RecordingStream, world: str, robot: Dict, family: int, label: str) -> None:
    b, r, a = float(robot["b"]), float(robot["r"]), float(robot["a"])
    color, wheel = FAMILIES[family][0], FAMILIES[family][2]
    # Drawn in the robot frame (x forward, y to the left, origin at M); world/robot moves it.
    _static(rec, f"{world}/robot/body", rr.Boxes2D(mins=[[-0.1, -0.8 * b]], sizes=[[a + 0.25, 1.6 * b]],
                                              colors=[color], draw_order=40.0))
    # The controller's name on a point behind the robot for even families, ahead of it for odd
    # ones, so that two names never overlap (Boxes2D labels ignore the transform).
    at = [-0.65, 0.0] if family % 2 == 0 else [a + 0.75, 0.0]
    _static(rec, f"{world}/robot/label", rr.Points2D([at], radii=rr.Radius.ui_points(0.0), colors=[color],
                                                     labels=[label], show_labels=True, draw_order=43.0))
    _static(rec, f"{world}/robot/wheels", rr.Boxes2D(centers=[[0.0, b], [0.0, -b]],
                                                     half_sizes=[[r, 0.03], [r, 0.03]],
                                                colors=[wheel], draw_order=41.0))
    _static(rec, f"{world}/robot/heading", rr.Arrows2D(origins=[[0.0, 0.0]], vectors=[[a + 0.3, 0.0]],
                                                  colors=[color], draw_order=42.0))
    # The trail is logged in segments of a few samples, each at its last sample's time; with the
    # view's all-history range it is drawn up to the cursor at O(1) cost a sample.
    _static(rec, f"{world}/trail", rr.LineStrips2D.from_fields(radii=rr.Radius.ui_points(1.0),
                                                          colors=[color + (200,)], draw_order=20.0))


def _log_target_style(rec: rr.RecordingStream, path: str) -> None:
    _static(rec, path, rr.Points2D.from_fields(radii=rr.Radius.ui_points(3.5), colors=[GREY],
                                                       draw_order=35.0))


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
                 target: Optional[str] = "", grid: bool = True, chunk_rows: Optional[int] = None):
        self.signal_names = tuple(signal_names)
        if len(set(self.signal_names)) != len(self.signal_names):
            raise ValueError("duplicate signal names")
        if controller is None and " / " in title:   # the runner's "<scenario> / <controller>"
            controller = title.rsplit(" / ", 1)[1].strip()
        self._root = _root(prefix)
        self.fields = recorded_fields(self.signal_names)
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
        self.label = (robot or {}).get("label") or _title_of(controller, prefix.upper() or "robot")
        run = _Run(self._root, self.label, self.family, self.fields)
        bp = _blueprint([run], compare=False, title=title) if blueprint else None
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
        _log_world_frame(rec, w)
        if reference_xy is not None:
            _log_reference(rec, w, reference_xy)
        _log_robot(rec, w, {**robot_geometry(), **(robot or {})}, self.family, self.label)
        if self._ref is not None:
            _log_target_style(rec, self._target_path)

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
        self._buf_t.append(t.copy())
        self._buf_v.append(v.copy())
        self._buffered += len(t)
        self.rows += len(t)
        if self._buffered >= self._chunk_rows:
            self._write()
            if self._file is not None:
                self._file.check()   # a write error stops the run within this block

    def _column(self, v: np.ndarray, name: str) -> np.ndarray:
        if name in DERIVED:
            need, fn = DERIVED[name]
            return fn(*(v[:, self._idx[n]] for n in need))
        return v[:, self._idx[name]]

    def _write(self) -> None:
        if not self._buffered:
            return
        t, v = np.concatenate(self._buf_t), np.concatenate(self._buf_v)
        self._buf_t, self._buf_v, self._buffered = [], [], 0
        rec, w = self.rec, self._root + "/world"
        index = [rr.TimeColumn(TIMELINE, duration=_ns(t))]
        if self.fields:
            values = pa.StructArray.from_arrays([pa.array(self._column(v, n)) for n in self.fields],
                                                names=list(self.fields))
            rec.send_columns(f"{self._root}/signals", index,
                             rr.DynamicArchetype.columns(archetype="Signals", components={"values": values}))
        # the drawing: segments of the trail, and the robot and the target at their ends
        # (a write ends with a shorter segment if need be; the line stays continuous)
        ends = np.arange(TRAIL_SEGMENT - 1, len(t), TRAIL_SEGMENT)
        if len(ends) == 0 or ends[-1] != len(t) - 1:
            ends = np.append(ends, len(t) - 1)
        at = [rr.TimeColumn(TIMELINE, duration=_ns(t[ends]))]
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
        strips = [pts[s:e + off + 1] for s, e in zip(starts, ends)]
        self._trail_last = xy[-1:].copy()
        self.rec.send_columns(f"{self._root}/world/trail", [rr.TimeColumn(TIMELINE, duration=_ns(t[ends]))],
                              rr.LineStrips2D.columns(strips=strips))

    def close(self) -> None:
        """Write what is buffered and the grid; on an owned stream also the footer (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            self._write()
            if self._grid and np.all(np.isfinite(self._lo)):
                _log_grid(self.rec, self._root + "/world", self._lo - 1.0, self._hi + 1.0)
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


def open_rrd(rec: rr.RecordingStream, path, blueprint=None, connect: Optional[str] = None):
    """``rec``'s file sink at ``path`` (cosim/rrd_io.py: write errors raised in our code),
    teed to a viewer at ``connect``."""
    from cosim.rrd_io import RrdFile
    return RrdFile(rec, path, default_blueprint=blueprint,
                   sinks=(rr.GrpcSink(connect),) if connect else ())


def write_comparison(path, *, recording_id: str, runs: Dict[str, Dict[str, np.ndarray]],
                     reference_xy, robot: Optional[dict] = None, block: Optional[int] = None) -> None:
    """One .rrd with each run (``{"time": s, signal: values}``, keyed by controller) under its
    own prefix, on one time line.

    The blueprint puts the robots on one plane, and each plot shows every run's series in the
    run's colour family, labelled ``<CONTROLLER> <series>``. ``block``: rows per chunk
    (default CHUNK_ROWS).
    """
    rec = rr.RecordingStream(APP_ID, recording_id=recording_id)
    plan = []
    for i, (name, run) in enumerate(runs.items()):
        names = [k for k in run if k != "time"]
        plan.append(_Run(_root(name), _title_of(name, name.upper()), family_of(name, default=i),
                         recorded_fields(names)))
    shared = frozenset(
        s for s in SHARED
        if all(s in run for run in runs.values()) and len({len(run[s]) for run in runs.values()}) == 1
        and all(np.array_equal(run[s], next(iter(runs.values()))[s]) for run in runs.values()))
    file = open_rrd(rec, path, _blueprint(plan, compare=True, shared=shared))
    try:
        _log_world_frame(rec, "/world")
        if reference_xy is not None:
            _log_reference(rec, "/world", reference_xy)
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
                             # the reference point is the same in every run: drawn once
                             target="/world/target" if i == 0 else None, chunk_rows=block) as rr_run:
                step = rr_run._chunk_rows or max(len(t), 1)
                for k in range(0, len(t), step):
                    rr_run.log_block(t[k:k + step], values[k:k + step])
                    file.check()
                lo, hi = np.minimum(lo, rr_run._lo), np.maximum(hi, rr_run._hi)
        if np.all(np.isfinite(lo)):
            _log_grid(rec, "/world", lo - 1.0, hi + 1.0)
        rec.flush()
        file.check()
    finally:
        rec.disconnect()
        file.close()


# --- reading back ---------------------------------------------------------------------------------
def read_signals(path, names: Optional[Sequence[str]] = None,
                 prefix: str = "") -> Tuple[np.ndarray, Dict[str, np.ndarray]]:
    """Times (s) and {signal: values} recorded under ``<prefix>/signals`` in the .rrd at ``path``
    (``names``: those signals, in that order, KeyError for a missing one; None: all)."""
    from rerun.chunk import RrdReader

    # Chunks rather than ChunkStore.reader(): the latter needs datafusion, not a rerun-sdk dependency.
    entity = _root(prefix) + "/signals"
    chunks = (RrdReader(str(path)).stream()
              .filter(content=entity, is_static=False, components=SIGNALS_COMPONENT).to_chunks())
    if not chunks:
        raise KeyError(f"no signals at {entity} in {path}")
    ns, parts = [], []
    for c in chunks:
        batch = c.to_record_batch()
        ns.append(batch.column(TIMELINE).cast("int64").to_numpy())
        parts.append(batch.column(SIGNALS_COMPONENT).flatten())   # one struct per row
    struct = pa.concat_arrays(parts)
    fields = [f.name for f in struct.type]
    wanted = fields if names is None else list(names)
    missing = [n for n in wanted if n not in fields]
    if missing:
        raise KeyError(f"{', '.join(missing)} not recorded at {entity} in {path} (it has {', '.join(fields)})")
    ns = np.concatenate(ns)
    order = np.argsort(ns, kind="stable")
    return ns[order] / 1e9, {n: struct.field(n).to_numpy(zero_copy_only=False)[order] for n in wanted}


def read_series(path, entity: str) -> Tuple[np.ndarray, np.ndarray]:
    """Times (s) and values (n, k) of the signal group ``[<prefix>/]signals/<group>`` (see GROUPS;
    the group's recorded signals, in its order) of the .rrd at ``path``."""
    parts = entity.strip("/").split("/")
    if len(parts) < 2 or parts[-2] != "signals" or parts[-1] not in GROUPS:
        raise KeyError(f"{entity!r} is not <prefix>/signals/<group> with a group of {', '.join(GROUPS)}")
    prefix, group = "/".join(parts[:-2]), parts[-1]
    t, cols = read_signals(path, prefix=prefix)
    present = [n for n in GROUPS[group] if n in cols]
    if not present:
        raise KeyError(f"no signal of group {group} recorded in {path}")
    return t, np.column_stack([cols[n] for n in present])
