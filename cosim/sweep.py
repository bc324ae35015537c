"""Sweeps and Monte Carlo studies: one scenario, many parameter sets, run in worker processes.

Examples:
  python cosim/sweep.py --spec cosim/studies/mismatch-slip.toml --out runs/mismatch-slip
  python cosim/sweep.py --spec S.toml --out D --workers 1           # in this process, no dask
  python cosim/sweep.py --spec S.toml --out D --scheduler tcp://127.0.0.1:8786
  python cosim/sweep.py --spec S.toml --out D --resume              # after a crash or Ctrl-C
  python cosim/sweep.py summary D --by slip                         # the summary, per slip level
  python cosim/sweep.py replay D 17                                 # case 17 again, with a recording

A study file (TOML) names a base scenario and the controllers, then what varies:

  description = "ASMC vs DOSM under mass mismatch"
  scenario = "paper-circle"          # built-in name, or a .toml path (relative to this file)
  controllers = ["asmc", "dosm"]     # every parameter point runs under each of them
  stop_time = 20.0                   # s; default: the scenario's
  step = 0.001                       # s; default: the scenario's, else 1e-3
  order = "gauss-seidel"             # or "jacobi" (cosim/master.py)
  seed = 20251213                    # master seed of the random draws
  samples = 6                        # random draws per grid point

  [fixed]                            # the same in every case (a number, or {scale = F})
  "plant.n_substeps" = 2

  [grid]                             # full factorial over every [grid] factor
  "asmc.k3" = [400.0, 485.0]         # shorthand: one parameter, absolute values
  [grid.slip]                        # a named factor driving several parameters together
  targets = ["plant.slip_amp_R", "plant.slip_amp_L", "plant.eta_dot_slip"]
  scale = true                       # values multiply each target's nominal value
  values = [0.0, 1.0, 2.0]

  [random.mass]                      # one draw per sample, from a named distribution
  targets = ["plant.m_G"]
  scale = true
  dist = "uniform"                   # uniform(low, high), normal(mean, std[, low, high]),
  low = 0.7                          # loguniform(low, high), choice(values)
  high = 1.3

Parameters are TABLE.NAME with TABLE one of plant, controller (whichever controller
runs), asmc, dosm, and are checked with cosim.scenarios before anything runs.  A scaled
target's nominal value is the base scenario's (else the model's default) for that same
table, so ``plant.m_G`` scaled by 1.3 is a robot 30 % heavier than the controllers'
nominal model (asmc.m_G, dosm.m_G stay as they are): a model mismatch.

Cases: grid points x samples x controllers, numbered in that order.  The draws of
sample s come from numpy's default_rng(seed_s), seed_s = SeedSequence(seed,
spawn_key=(s,)).generate_state(1)[0], in the order the [random] factors are written:
they depend on neither the worker count nor the order cases finish, and every grid
point and controller sees the same draws (paired comparisons).

Output folder: study.json (the study and every resolved case), parts/*.parquet (one
file per finished batch: what --resume reads), results.parquet (one row per case:
parameters, seed, metrics, status, error, wall time), summary.txt and summary.md.
"""
from __future__ import annotations

import argparse
import atexit
import hashlib
import itertools
import json
import math
import os
import re
import shutil
import socket
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, Iterable, List, Optional, Sequence, Tuple

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from cosim import scenarios as scn  # noqa: E402
from cosim.master import ORDERS, CosimError, FmuInstance, Master  # noqa: E402
from cosim.metrics import METRIC_KEYS, run_metrics  # noqa: E402
from controller import registry  # noqa: E402
from cosim.system import fmu_file, fmu_paths  # noqa: E402

try:
    from distributed import WorkerPlugin as _WorkerPlugin
except ImportError:  # --workers 1 needs no dask
    _WorkerPlugin = object

CONTROLLER_NAMES = registry.names()
TABLES = scn.TABLES
DISTRIBUTIONS = {
    "uniform": (("low", "high"), ()),
    "normal": (("mean", "std"), ("low", "high")),
    "loguniform": (("low", "high"), ()),
    "choice": (("values",), ()),
}
SPEC_KEYS = ("description", "scenario", "controllers", "stop_time", "step", "order", "seed", "samples",
             "fixed", "grid", "random")
BASE_COLUMNS = ("case", "point", "sample", "controller", "seed")
RESULT_COLUMNS = ("status", "error", "steps", "simulated_s", "wall_s", "worker")
FINISHED = ("ok", "failed", "diverged")      # statuses --resume does not run again
STUDY_FILE, RESULTS_FILE, PARTS_DIR = "study.json", "results.parquet", "parts"
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_-]*$")
# rough cost of one 1 ms step of plant + controller through the master, for batch sizing
_EST_STEP_S = 55e-6
_BATCH_TARGET_S = 2.0


class UsageError(Exception):
    """Bad input from the user: printed as one paragraph, exit status 2."""


# --- the study file ---------------------------------------------------------------------

@dataclass
class Factor:
    """One thing that varies: a grid axis or a random draw, acting on one or more targets."""

    name: str
    kind: str                                  # "grid" | "random"
    targets: List[Tuple[str, str]]             # (table, parameter name)
    scale: bool = False
    values: List = field(default_factory=list)  # grid values, or choice values
    dist: str = ""
    args: Dict[str, float] = field(default_factory=dict)
    column: Optional[str] = None                # result column of the factor's value, if any

    def draw(self, rng: np.random.Generator):
        a = self.args
        if self.dist == "uniform":
            return float(rng.uniform(a["low"], a["high"]))
        if self.dist == "loguniform":
            return float(math.exp(rng.uniform(math.log(a["low"]), math.log(a["high"]))))
        if self.dist == "choice":
            return self.values[int(rng.integers(len(self.values)))]
        lo, hi = a.get("low", -math.inf), a.get("high", math.inf)
        for _ in range(10000):                 # normal, truncated to [low, high] by rejection
            v = float(rng.normal(a["mean"], a["std"]))
            if lo <= v <= hi:
                return v
        raise UsageError(f"[random.{self.name}]: normal({a['mean']}, {a['std']}) almost never falls in "
                         f"[{lo}, {hi}]; widen the bounds")


@dataclass
class Study:
    path: Path
    name: str
    description: str
    scenario: scn.Scenario
    controllers: List[str]
    step: float
    stop_time: float
    order: str
    seed: int
    samples: int
    fixed: Dict[Tuple[str, str], object]
    factors: List[Factor]
    cases: List[dict] = field(default_factory=list)
    n_points: int = 0

    @property
    def factor_columns(self) -> List[str]:
        return [f.column for f in self.factors if f.column]

    @property
    def param_columns(self) -> List[str]:
        cols = [f"{t}.{n}" for (t, n) in self.fixed]
        for f in self.factors:
            cols += [f"{t}.{n}" for (t, n) in f.targets]
        return cols


def _number(where: str, value, what: str = "value") -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise UsageError(f"{where}: {what} {value!r} must be a finite number")
    return value


def _target(where: str, text, controllers: Sequence[str]) -> Tuple[str, str]:
    if not isinstance(text, str) or "." not in text:
        raise UsageError(f"{where}: target {text!r} must look like TABLE.NAME with TABLE one of "
                         f"{', '.join(TABLES)}, e.g. plant.m_G")
    table, name = text.split(".", 1)
    if table not in TABLES:
        raise UsageError(f"{where}: target {text!r}: table {table!r} is not one of {', '.join(TABLES)}"
                         f"{scn._suggest(table, TABLES)}")
    metas = ({**scn.param_meta("asmc"), **scn.param_meta("dosm")} if table == "controller"
             else scn.param_meta(table))
    if name not in metas:
        raise UsageError(f"{where}: [{table}] has no parameter {name!r}{scn._suggest(name, metas)}")
    if table in CONTROLLER_NAMES and table not in controllers:
        raise UsageError(f"{where}: target {text!r} acts on {table}, which is not among the study's "
                         f"controllers ({', '.join(controllers)})")
    if table == "controller":
        for kind in controllers:
            if name not in scn.param_meta(kind):
                raise UsageError(f"{where}: controller.{name} is not a parameter of {kind}; "
                                 f"address it as {'asmc' if kind == 'dosm' else 'dosm'}.{name}, "
                                 f"or leave {kind} out of the controllers")
    return table, name


def _entries(section: str, data) -> Iterable[Tuple[str, object]]:
    """Yield (key, value) of a [grid] or [random] table, flattening TABLE.NAME written unquoted."""
    if not isinstance(data, dict):
        raise UsageError(f"[{section}] must be a table")
    marker = "values" if section == "grid" else "dist"
    for key, value in data.items():
        if key in TABLES and isinstance(value, dict) and marker not in value and "targets" not in value:
            for sub, v in value.items():
                yield f"{key}.{sub}", v
        else:
            yield key, value


def _parse_factor(where: str, section: str, key: str, value, controllers) -> Factor:
    shorthand_target = "." in key
    if section == "grid" and isinstance(value, list):
        value = {"values": value}
    if not isinstance(value, dict):
        what = "a list of values or a table" if section == "grid" else "a table with dist = ..."
        raise UsageError(f"{where}: must be {what}")
    allowed = {"targets", "scale"} | ({"values"} if section == "grid" else
                                      {"dist", "values", "low", "high", "mean", "std"})
    for k in value:
        if k not in allowed:
            raise UsageError(f"{where}: unknown key {k!r}{scn._suggest(k, allowed)}; allowed: "
                             f"{', '.join(sorted(allowed))}")
    if "targets" in value:
        raw = value["targets"]
        if isinstance(raw, str):
            raw = [raw]
        if not isinstance(raw, list) or not raw:
            raise UsageError(f"{where}: targets must be a non-empty list of TABLE.NAME")
    elif shorthand_target:
        raw = [key]
    else:
        raise UsageError(f"{where}: a factor named {key!r} needs targets = [\"TABLE.NAME\", ...] "
                         f"(or name it after its parameter, e.g. [{section}.\"plant.m_G\"])")
    if not shorthand_target and not _NAME_RE.match(key):
        raise UsageError(f"{where}: factor name {key!r} must be letters, digits, _ or - (or a TABLE.NAME)")
    targets = [_target(where, t, controllers) for t in raw]
    if len(set(targets)) != len(targets):
        raise UsageError(f"{where}: a target is listed twice")
    scale = value.get("scale", False)
    if not isinstance(scale, bool):
        raise UsageError(f"{where}: scale must be true or false")
    column = None
    if not shorthand_target:
        column = key
    elif scale:
        column = f"scale.{key}"
    fac = Factor(key, section, targets, scale, column=column)
    if section == "grid":
        vals = value.get("values")
        if not isinstance(vals, list) or not vals:
            raise UsageError(f"{where}: values must be a non-empty list of numbers")
        fac.values = [_number(where, v) for v in vals]
        return fac
    dist = value.get("dist")
    if dist not in DISTRIBUTIONS:
        raise UsageError(f"{where}: dist = {dist!r} is not one of {', '.join(DISTRIBUTIONS)}"
                         f"{scn._suggest(str(dist), DISTRIBUTIONS)}")
    need, optional = DISTRIBUTIONS[dist]
    for k in value:
        if k not in ("targets", "scale", "dist") and k not in need and k not in optional:
            raise UsageError(f"{where}: {dist} takes {', '.join(need + optional)}, not {k!r}")
    for k in need:
        if k not in value:
            raise UsageError(f"{where}: {dist} needs {', '.join(need)} (missing {k})")
    fac.dist = dist
    if dist == "choice":
        vals = value["values"]
        if not isinstance(vals, list) or not vals:
            raise UsageError(f"{where}: values must be a non-empty list of numbers")
        fac.values = [_number(where, v) for v in vals]
        return fac
    fac.args = {k: float(_number(where, value[k], k)) for k in need + optional if k in value}
    a = fac.args
    if dist in ("uniform", "loguniform") and not a["low"] < a["high"]:
        raise UsageError(f"{where}: low = {a['low']} must be below high = {a['high']}")
    if dist == "loguniform" and a["low"] <= 0:
        raise UsageError(f"{where}: loguniform needs 0 < low, got low = {a['low']}")
    if dist == "normal":
        if a["std"] < 0:
            raise UsageError(f"{where}: std = {a['std']} must not be negative")
        if a.get("low", -math.inf) > a.get("high", math.inf):
            raise UsageError(f"{where}: low = {a['low']} is above high = {a['high']}")
    return fac


def _defaults(table: str) -> Dict[str, object]:
    from plant.wmr import PlantParams
    cls = PlantParams if table == "plant" else registry.get(table).params
    return {n: d for n, d, _ in cls.describe()}


def _resolve_scenario(spec_path: Path, name) -> scn.Scenario:
    if not isinstance(name, str) or not name:
        raise UsageError(f"{spec_path}: scenario must be a built-in name ({', '.join(scn.available())}) "
                         f"or a .toml path")
    candidate = spec_path.parent / name
    target = str(candidate) if (name.endswith(".toml") and candidate.is_file()) else name
    try:
        return scn.load(target)
    except scn.ScenarioError as exc:
        raise UsageError(f"{spec_path}: {exc}") from None


def load_study(path: Path) -> Study:
    """Read, check and expand a study file into its cases; raise UsageError on any problem."""
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"study file {path} does not exist")
    data = scn.read_toml(path, SPEC_KEYS, error=UsageError)
    w = str(path)
    if "scenario" not in data:
        raise UsageError(f"{w}: scenario = \"NAME\" (or a .toml path) is required")
    sc = _resolve_scenario(path, data["scenario"])
    ctrls = data.get("controllers", list(CONTROLLER_NAMES))
    if isinstance(ctrls, str):
        ctrls = [ctrls]
    if not isinstance(ctrls, list) or not ctrls:
        raise UsageError(f"{w}: controllers must be a list, e.g. [\"asmc\", \"dosm\"]")
    for c in ctrls:
        if c not in CONTROLLER_NAMES:
            raise UsageError(f"{w}: unknown controller {c!r}{scn._suggest(str(c), CONTROLLER_NAMES)}; "
                             f"use {', '.join(CONTROLLER_NAMES)}")
    if len(set(ctrls)) != len(ctrls):
        raise UsageError(f"{w}: a controller is listed twice")
    step = data.get("step", sc.step if sc.step is not None else 1e-3)
    stop = data.get("stop_time", sc.stop_time)
    for k, v in (("step", step), ("stop_time", stop)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise UsageError(f"{w}: {k} = {v!r} must be a positive number of seconds")
    step, stop = float(step), float(stop)
    n = round(stop / step)
    if step > stop or abs(n * step - stop) > 1e-9 * max(1.0, stop):
        raise UsageError(f"{w}: stop_time {stop!r} s is not a whole number (>= 1) of steps of {step!r} s")
    order = data.get("order", "gauss-seidel")
    if order not in ORDERS:
        raise UsageError(f"{w}: order = {order!r} is not one of {', '.join(ORDERS)}")

    fixed: Dict[Tuple[str, str], object] = {}
    fx = data.get("fixed", {})
    if not isinstance(fx, dict):
        raise UsageError(f"{w}: [fixed] must be a table")
    for key, value in _entries("fixed", fx):
        where = f"{w}: [fixed] {key}"
        tgt = _target(where, key, ctrls)
        if isinstance(value, dict):
            if set(value) != {"scale"}:
                raise UsageError(f"{where}: give a number, or {{scale = FACTOR}}")
            value = {"scale": float(_number(where, value["scale"], "scale"))}
        else:
            _number(where, value)
        fixed[tgt] = value
    factors: List[Factor] = []
    for section in ("grid", "random"):
        for key, value in _entries(section, data.get(section, {})):
            factors.append(_parse_factor(f"{w}: [{section}.{key}]", section, key, value, ctrls))
    owner = {t: "[fixed]" for t in fixed}
    for f in factors:
        for t in f.targets:
            if t in owner:
                raise UsageError(f"{w}: {t[0]}.{t[1]} is set by both {owner[t]} and [{f.kind}.{f.name}]")
            owner[t] = f"[{f.kind}.{f.name}]"
    cols = [f.column for f in factors if f.column]
    clash = set(cols) & (set(BASE_COLUMNS) | set(RESULT_COLUMNS) | set(METRIC_KEYS))
    if clash or len(set(cols)) != len(cols):
        raise UsageError(f"{w}: factor name {sorted(clash or cols)[0]!r} is taken; rename the factor")
    has_random = any(f.kind == "random" for f in factors)
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise UsageError(f"{w}: seed = {seed!r} must be a non-negative integer")
    if has_random and "seed" not in data:
        raise UsageError(f"{w}: a study with [random] factors needs seed = INTEGER (the master seed)")
    samples = data.get("samples", 1)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise UsageError(f"{w}: samples = {samples!r} must be a positive integer")
    if not has_random and samples != 1:
        raise UsageError(f"{w}: samples = {samples} needs at least one [random] factor")
    desc = data.get("description", "")
    study = Study(path, path.stem, str(desc), sc, list(ctrls), step, stop, order, seed, samples, fixed,
                  factors)
    study.cases = expand(study)
    return study


def sample_seed(master: int, sample: int) -> int:
    """The seed of sample ``sample``'s draws: independent of workers, order and grid point."""
    return int(np.random.SeedSequence(master, spawn_key=(sample,)).generate_state(1)[0])


def expand(study: Study) -> List[dict]:
    """Every case: grid points x samples x controllers, with its parameters resolved and checked."""
    grid = [f for f in study.factors if f.kind == "grid"]
    rand = [f for f in study.factors if f.kind == "random"]
    sc = study.scenario
    defaults = {t: _defaults(t) for t in ("plant", *study.controllers)}
    draws = []
    for s in range(study.samples):
        seed = sample_seed(study.seed, s)
        rng = np.random.default_rng(seed)
        draws.append((seed, [f.draw(rng) for f in rand]))
    cases: List[dict] = []
    points = list(itertools.product(*[f.values for f in grid])) if grid else [()]
    study.n_points = len(points) * study.samples
    w = str(study.path)
    for gi, gvals in enumerate(points):
        for s, (seed, rvals) in enumerate(draws):
            point = gi * study.samples + s
            values = list(zip(grid, gvals)) + list(zip(rand, rvals))
            for kind in study.controllers:
                plant = dict(sc.plant)
                ctrl = sc.controller_params(kind)
                base = {"plant": dict(plant), kind: dict(ctrl)}
                params: Dict[str, Optional[float]] = {}

                def apply(table, name, value, scale):
                    col = f"{table}.{name}"
                    dest = "plant" if table == "plant" else kind
                    if table in CONTROLLER_NAMES and table != kind:
                        params[col] = None
                        return
                    if scale:
                        nominal = base[dest].get(name, defaults[dest][name])
                        value = value * nominal
                    (plant if dest == "plant" else ctrl)[name] = value
                    params[col] = value

                for (table, name), v in study.fixed.items():
                    if isinstance(v, dict):
                        apply(table, name, v["scale"], True)
                    else:
                        apply(table, name, v, False)
                for f, v in values:
                    for table, name in f.targets:
                        apply(table, name, v, f.scale)
                case = {"case": len(cases), "point": point, "sample": s, "controller": kind, "seed": seed,
                        "factors": {f.column: v for f, v in values if f.column},
                        "params": params, "plant": plant, "ctrl": ctrl}
                _check_case(w, case)
                cases.append(case)
    return cases


def _check_case(where: str, case: dict) -> None:
    from plant.wmr import PlantParams
    kind = case["controller"]
    what = ", ".join(f"{k} = {v:.6g}" for k, v in case["params"].items() if v is not None)
    label = f"{where}: case {case['case']} ({kind}{'; ' + what if what else ''})"
    try:
        scn.check_params(label, "plant", case["plant"])
        scn.check_params(label, kind, case["ctrl"])
    except scn.ScenarioError as exc:
        raise UsageError(str(exc)) from None
    try:
        PlantParams.from_dict(case["plant"])
        registry.get(kind).params.from_dict(case["ctrl"])
    except ValueError as exc:
        raise UsageError(f"{label}: {exc}") from None


# --- one case, in a worker process --------------------------------------------------------

_local = threading.local()   # per process and thread: extracted FMUs and loaded Masters
_files_lock = threading.Lock()
_fmu_root: Dict[str, Path] = {}


def _close_all() -> None:
    for cache in _all_caches:
        for m in list(cache.values()):
            try:
                m.close()
            except Exception:  # noqa: BLE001 - process exit
                pass
        cache.clear()
    with _files_lock:
        for d in _fmu_root.values():
            shutil.rmtree(d, ignore_errors=True)
        _fmu_root.clear()


_all_caches: List[dict] = []
atexit.register(_close_all)


def _cache() -> dict:
    c = getattr(_local, "masters", None)
    if c is None:
        c = _local.masters = {}
        _all_caches.append(c)
    return c


def _store_fmu(digest: str, filename: str, data: bytes) -> Path:
    """Write shipped FMU bytes once per process, under a folder named by their digest."""
    with _files_lock:
        root = _fmu_root.get("dir")
        if root is None:
            root = _fmu_root["dir"] = Path(tempfile.mkdtemp(prefix="wmr_sweep_fmus_"))
        p = root / digest / filename
        if not p.is_file():
            p.parent.mkdir(parents=True, exist_ok=True)
            tmp = p.with_suffix(".part")
            tmp.write_bytes(data)
            tmp.replace(p)
        return p


class ShipFmus(_WorkerPlugin):
    """Dask worker plugin: puts the study's FMU files on every worker, restarted ones too.

    So workers need no shared file system, only this project installed.  Workers of the
    embedded cluster (``embedded``) also ignore SIGINT: a Ctrl-C in the terminal reaches
    the whole process group, and the client, not each worker, winds the study down.
    """

    def __init__(self, fmus: dict, embedded: bool = False):
        self.files = {k: (v["digest"], fmu_file(k), Path(v["path"]).read_bytes()) for k, v in fmus.items()}
        self.embedded = embedded

    def setup(self, worker=None):
        if self.embedded and threading.current_thread() is threading.main_thread():
            import signal
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        for digest, filename, data in self.files.values():
            _store_fmu(digest, filename, data)

    def teardown(self, worker=None):
        # the study is over (plugin unregistered) or the worker closes: on the embedded
        # cluster, which runs only this study, free the FMUs and remove the extracted and
        # shipped files (a killed worker leaves its files in the temporary folder). On a
        # shared cluster another study may be using the same cached Masters right now.
        if self.embedded:
            _close_all()


def _fmu_path(fmus: dict, key: str) -> Path:
    """The FMU file on this machine: the given path, or the copy ShipFmus wrote."""
    info = fmus[key]
    if not info.get("shipped"):
        return Path(info["path"])
    root = _fmu_root.get("dir")
    p = root / info["digest"] / fmu_file(key) if root is not None else None
    if p is None or not p.is_file():
        raise OSError(f"FMU {fmu_file(key)} ({info['digest']}) was not shipped to this worker")
    return p


def _master_key(job: dict, fmus: dict, kind: str) -> tuple:
    return (kind, fmus["plant"]["digest"], fmus[kind]["digest"], job["step"], job["order"])


def _get_master(job: dict, fmus: dict, case: dict) -> Master:
    """The cached, initialised Master for this controller kind; loads the FMUs on first use."""
    kind = case["controller"]
    cache = _cache()
    key = _master_key(job, fmus, kind)
    m = cache.get(key)
    if m is None:
        instances = [FmuInstance("controller", _fmu_path(fmus, kind), dict(case["ctrl"])),
                     FmuInstance("plant", _fmu_path(fmus, "plant"), dict(case["plant"]))]
        m = Master(instances, job["step"], order=job["order"])
        try:
            m.initialize()
        except Exception:
            m.close()
            raise
        cache[key] = m
    return m


def _drop_master(job: dict, fmus: dict, kind: str) -> None:
    m = _cache().pop(_master_key(job, fmus, kind), None)
    if m is not None:
        m.close()


def _worker_id() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def run_case(job: dict, fmus: dict, case: dict, should_stop: Optional[Callable[[], bool]] = None) -> dict:
    """Run one case on this process's cached Master (Master.reset); return its result row."""
    row = {k: case[k] for k in BASE_COLUMNS}
    row.update(case["factors"])
    row.update(case["params"])
    row.update({"status": "ok", "error": "", "steps": 0, "simulated_s": 0.0, "wall_s": 0.0,
                "worker": _worker_id()})
    metrics: Dict[str, Optional[float]] = {k: None for k in METRIC_KEYS}
    t0 = time.perf_counter()
    kind = case["controller"]
    try:
        master = _get_master(job, fmus, case)
        master.reset(parameters={"controller": case["ctrl"], "plant": case["plant"]})
        names = [s.split(".", 1)[1] for s in master.signal_names]
        wanted = ("e_x", "e_y", "tau_R", "tau_L")
        idx = [names.index(n) for n in wanted]
        cols: List[Tuple[np.ndarray, np.ndarray]] = []

        def on_block(times, rows):
            cols.append((times.copy(), rows[:, idx].copy()))

        stop = job["stop_time"]
        row["steps"] = master.run(stop, on_block=on_block, block=2000, should_stop=should_stop)
        row["simulated_s"] = master.time
        n_total = int(round(stop / job["step"]))
        if row["steps"] < n_total:
            row["status"] = "interrupted"
            row["error"] = f"interrupted at t = {master.time:.6g} s"
        else:
            t = np.concatenate([c[0] for c in cols])
            v = np.concatenate([c[1] for c in cols])
            bad = ~np.all(np.isfinite(v), axis=1)
            if np.any(bad):
                row["status"] = "diverged"
                row["error"] = f"non-finite e_x/e_y/tau_R/tau_L from t = {t[np.argmax(bad)]:.6g} s on"
            else:
                metrics = run_metrics(t, v[:, 0], v[:, 1], v[:, 2], v[:, 3], job["step"])
    except Exception as exc:  # noqa: BLE001 - one bad case must not end the study
        row["status"] = "failed"
        row["error"] = str(exc) if isinstance(exc, (CosimError, ValueError, OSError)) else \
            f"{type(exc).__name__}: {exc}"
        try:
            _drop_master(job, fmus, kind)   # its FMUs may be in any state now
        except Exception:  # noqa: BLE001
            _cache().pop(_master_key(job, fmus, kind), None)
    row["wall_s"] = time.perf_counter() - t0
    row.update(metrics)
    return row


def run_batch(job: dict, fmus: dict, cases: List[dict]) -> List[dict]:
    """The unit of work sent to a worker: several cases, one after the other."""
    return [run_case(job, fmus, c) for c in cases]


# --- results on disk ----------------------------------------------------------------------

def _schema(study_info: dict):
    import pyarrow as pa
    fields = [("case", pa.int64()), ("point", pa.int64()), ("sample", pa.int64()),
              ("controller", pa.string()), ("seed", pa.int64())]
    fields += [(c, pa.float64()) for c in study_info["factor_columns"]]
    fields += [(c, pa.float64()) for c in study_info["param_columns"]]
    fields += [("status", pa.string()), ("error", pa.string()), ("steps", pa.int64()),
               ("simulated_s", pa.float64()), ("wall_s", pa.float64()), ("worker", pa.string())]
    fields += [(k, pa.float64()) for k in METRIC_KEYS]
    return pa.schema(fields)


class PartWriter:
    """One Parquet file per finished batch, written atomically: what --resume reads back."""

    def __init__(self, out: Path, schema):
        self.dir = Path(out) / PARTS_DIR
        self.dir.mkdir(parents=True, exist_ok=True)
        self.schema = schema
        runs = [int(p.name.split("-")[1]) for p in self.dir.glob("part-*.parquet")]
        self.run = max(runs, default=0) + 1
        self.seq = 0

    def write(self, rows: List[dict]) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq
        if not rows:
            return
        self.seq += 1
        path = self.dir / f"part-{self.run:04d}-{self.seq:06d}.parquet"
        tmp = path.with_suffix(".tmp")
        pq.write_table(pa.Table.from_pylist(rows, schema=self.schema), tmp)
        os.replace(tmp, path)


def read_parts(out: Path) -> Dict[int, dict]:
    """case -> latest row, from every part file (later runs and batches win)."""
    import pyarrow.parquet as pq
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


def write_results(out: Path, rows: List[dict], schema) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq
    path = Path(out) / RESULTS_FILE
    tmp = path.with_suffix(".tmp")
    pq.write_table(pa.Table.from_pylist(sorted(rows, key=lambda r: r["case"]), schema=schema), tmp)
    os.replace(tmp, path)
    return path


def read_results(out: Path) -> List[dict]:
    import pyarrow.parquet as pq
    path = Path(out) / RESULTS_FILE
    if path.is_file():
        return pq.read_table(path).to_pylist()
    return sorted(read_parts(out).values(), key=lambda r: r["case"])


# --- summary --------------------------------------------------------------------------------

def _labels() -> List[Tuple[str, str, str]]:
    from cosim.run import TABLE_ROWS
    return [(label, key, fmt) for label, key, fmt in TABLE_ROWS if key in METRIC_KEYS]


def summarize(rows: List[dict], controllers: Sequence[str], by: Sequence[str] = ()) -> List[dict]:
    """Per group (``by`` columns, then controller) and metric: n, median, p5, p95, max, failures."""
    groups: Dict[tuple, List[dict]] = {}
    for r in rows:
        groups.setdefault(tuple(r.get(b) for b in by) + (r["controller"],), []).append(r)
    order = sorted(groups, key=lambda g: (tuple((v is None, v) for v in g[:-1]),
                                          list(controllers).index(g[-1]) if g[-1] in controllers else 99))
    out = []
    for g in order:
        rs = groups[g]
        fails = sum(1 for r in rs if r["status"] != "ok")
        stats = {}
        for key in METRIC_KEYS:
            v = np.array([r[key] for r in rs if r["status"] == "ok" and r.get(key) is not None], dtype=float)
            if len(v):
                stats[key] = dict(n=len(v), median=float(np.median(v)), p5=float(np.percentile(v, 5)),
                                  p95=float(np.percentile(v, 95)), max=float(np.max(v)))
            else:
                stats[key] = dict(n=0, median=None, p5=None, p95=None, max=None)
        out.append(dict(group=dict(zip(by, g[:-1])), controller=g[-1], cases=len(rs), failures=fails,
                        metrics=stats))
    return out


def format_summary(summary: List[dict], markdown: bool = False) -> str:
    head = ["metric", "group", "n", "median", "p5", "p95", "max"]
    rows: List[List[str]] = []
    labels = _labels()
    for label, key, fmt in labels:
        for s in summary:
            g = ", ".join(f"{k}={_fmt_group(v)}" for k, v in s["group"].items())
            st = s["metrics"][key]
            cells = [fmt.format(st[x]) if st[x] is not None else "-" for x in ("median", "p5", "p95", "max")]
            rows.append([label, (g + " " if g else "") + s["controller"], str(st["n"])] + cells)
    for s in summary:
        g = ", ".join(f"{k}={_fmt_group(v)}" for k, v in s["group"].items())
        rows.append(["failures (not ok)", (g + " " if g else "") + s["controller"],
                     str(s["cases"]), f"{s['failures']} of {s['cases']}", "", "", ""])
    shown = _blank_repeats(rows)
    if markdown:
        lines = ["| " + " | ".join(head) + " |", "|" + "|".join(["---"] * 2 + ["---:"] * 5) + "|"]
        lines += ["| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |" for cells in shown]
        return "\n".join(lines)
    widths = [max(len(r[i]) for r in rows + [head]) for i in range(len(head))]
    out = ["  ".join(c.ljust(widths[i]) if i < 2 else c.rjust(widths[i]) for i, c in enumerate(head)),
           "  ".join("-" * w for w in widths)]
    out += ["  ".join(c.ljust(widths[i]) if i < 2 else c.rjust(widths[i]) for i, c in enumerate(cells))
            for cells in shown]
    return "\n".join(out)


def _blank_repeats(rows):
    """The rows with a first cell equal to the row above's left blank, for reading."""
    out, prev = [], None
    for r in rows:
        cells = list(r)
        if cells[0] == prev:
            cells[0] = ""
        else:
            prev = cells[0]
        out.append(cells)
    return out


def _fmt_group(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


# --- engines --------------------------------------------------------------------------------

def _failed_row(case: dict, error: str) -> dict:
    row = {k: case[k] for k in BASE_COLUMNS}
    row.update(case["factors"])
    row.update(case["params"])
    row.update({"status": "failed", "error": error, "steps": 0, "simulated_s": 0.0, "wall_s": 0.0,
                "worker": ""})
    row.update({k: None for k in METRIC_KEYS})
    return row


def run_inprocess(job, fmus, batches, on_rows, should_stop) -> None:
    """--workers 1: every case in this process, no dask (a crashing FMU ends the study)."""
    for batch in batches:
        if should_stop():
            return
        rows = [run_case(job, fmus, c, should_stop=should_stop) for c in batch]
        on_rows([r for r in rows if r["status"] != "interrupted"])
        if any(r["status"] == "interrupted" for r in rows):
            return


def run_dask(client, job, fmus, batches, on_rows, should_stop, note, embedded: bool = False) -> None:
    """Batches as dask tasks; a batch whose worker died is split, and its cases retried.

    Phase 1 runs the batches; the cases of a batch lost with its worker (KilledWorker) are
    retried one per task (phase 2), and those lost again run alone on the cluster, one at a
    time (phase 3), where a death can only be that case's own doing: it is recorded failed.
    """
    import uuid
    plugin = f"wmr-sweep-fmus-{uuid.uuid4().hex[:12]}"   # one per study run: unregistered at its end
    client.register_plugin(ShipFmus(fmus, embedded=embedded), name=plugin)
    fmus = {k: {"path": v["path"], "digest": v["digest"], "shipped": True} for k, v in fmus.items()}
    try:
        _run_phases(client, job, fmus, batches, on_rows, should_stop, note)
    finally:
        try:
            client.unregister_worker_plugin(plugin)
        except Exception:  # noqa: BLE001 - the cluster may be gone already
            pass


def _run_phases(client, job, fmus, batches, on_rows, should_stop, note) -> None:
    from distributed import KilledWorker, as_completed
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
                        rows = [_failed_row(c, "the worker process died while running this case alone "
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


def _start_local_cluster(n: int):
    import logging

    import dask
    from distributed import Client, LocalCluster
    # the embedded scheduler gives up on a task at the first worker death (default 3):
    # run_dask retries the batch's cases itself, in smaller tasks
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        # loopback only; no dashboard, and the scheduler's HTTP routes on a free port, not 8787
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None, worker_dashboard_address=None,
                               scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                               silence_logs=logging.CRITICAL)
        client = Client(cluster)
    return cluster, client


def _connect(address: str, timeout: float = 30.0):
    from distributed import Client
    try:
        client = Client(address, timeout=min(timeout, 10.0))
    except Exception as exc:  # noqa: BLE001 - OSError, TimeoutError, ValueError from dask
        raise UsageError(f"--scheduler {address}: cannot connect ({type(exc).__name__}: {exc}); start one "
                         f"with 'dask scheduler' and 'dask worker {address} --nthreads 1'") from None
    try:
        client.wait_for_workers(1, timeout=timeout)
    except Exception:  # noqa: BLE001
        client.close()
        raise UsageError(f"--scheduler {address}: no worker joined within {timeout:.0f} s; start one with "
                         f"'dask worker {address} --nthreads 1'") from None
    return client


# --- the study driver -----------------------------------------------------------------------

def _fmu_digest(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


def study_info(study: Study, fmus: dict) -> dict:
    sc = study.scenario
    info = {
        "version": 1, "name": study.name, "spec": str(study.path), "spec_text": study.path.read_text(),
        "description": study.description,
        "scenario": {"name": sc.name, "path": str(sc.path), "plant": sc.plant, "controller": sc.controller,
                     "per_controller": sc.per_controller},
        "controllers": study.controllers, "step": study.step, "stop_time": study.stop_time,
        "order": study.order, "seed": study.seed, "samples": study.samples, "points": study.n_points,
        "factor_columns": study.factor_columns, "param_columns": study.param_columns,
        "fmus": {k: v["digest"] for k, v in fmus.items()},
        "cases": study.cases,
    }
    core = {k: info[k] for k in ("controllers", "step", "stop_time", "order", "cases", "fmus",
                                 "factor_columns", "param_columns")}
    info["fingerprint"] = hashlib.sha256(json.dumps(core, sort_keys=True).encode()).hexdigest()
    return info


def batch_size(n_todo: int, n_workers: int, steps: int, given: Optional[int]) -> int:
    """About _BATCH_TARGET_S of work per task, yet at least 4 tasks per worker to balance the end."""
    if given:
        return given
    est_case = max(steps * _EST_STEP_S, 1e-3)
    by_time = max(1, int(_BATCH_TARGET_S / est_case))
    by_balance = max(1, math.ceil(n_todo / (4 * max(n_workers, 1))))
    return max(1, min(by_time, by_balance))


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python cosim/sweep.py", description=__doc__.split("\n\n")[0],
        epilog="Examples:\n" + __doc__.split("Examples:\n", 1)[1].split("\n\n")[0] +
        "\n\nThe study file format is in the module docstring of cosim/sweep.py and in docs/robustness.md.",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", type=Path, required=True, metavar="STUDY.toml", help="the study file")
    ap.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder of the study")
    ap.add_argument("--workers", type=int, metavar="N",
                    help="worker processes of an embedded dask LocalCluster (default: one per core); "
                         "1 runs every case in this process without dask")
    ap.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="use this running dask cluster")
    ap.add_argument("--resume", action="store_true", help="go on with the study in --out: run only the "
                                                          "cases that have no result yet")
    ap.add_argument("--retry-failed", action="store_true", help="with --resume, run failed cases again too")
    ap.add_argument("--batch", type=int, metavar="N", help="cases per task (default: about 2 s of work)")
    ap.add_argument("--fmu-dir", type=Path, help="use the FMUs in this folder instead of building build/fmus")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    return ap


def _fmus_for(fmu_dir: Optional[Path], controllers: Sequence[str]) -> dict:
    if fmu_dir is None:
        from fmu_src.build import DEFAULT_OUT, ensure_fmus
        ensure_fmus(DEFAULT_OUT)
        fmu_dir = DEFAULT_OUT
    try:
        paths = fmu_paths(fmu_dir, controllers)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    return {key: {"path": str(p.resolve()), "digest": _fmu_digest(p)} for key, p in paths.items()}


def run_main(argv: Sequence[str]) -> int:
    args = _parser().parse_args(argv)
    from cosim.runner import install_signal_handlers, stop_signal
    try:
        study = load_study(args.spec)
        if args.workers is not None and args.workers < 1:
            raise UsageError(f"--workers {args.workers} must be at least 1")
        if args.scheduler and args.workers is not None:
            raise UsageError("--scheduler uses the cluster's workers: leave out --workers")
        if args.batch is not None and args.batch < 1:
            raise UsageError(f"--batch {args.batch} must be at least 1")
        if args.retry_failed and not args.resume:
            raise UsageError("--retry-failed goes with --resume")
        out: Path = args.out
        if out.exists() and not out.is_dir():
            raise UsageError(f"--out {out} exists and is not a folder")
        if (out / STUDY_FILE).exists() and not args.resume:
            raise UsageError(f"{out} already holds a study: pass --resume to go on with it, or choose "
                             f"another --out")
        probe = out
        while not probe.exists():
            probe = probe.parent
        if not os.access(probe, os.W_OK | os.X_OK):
            raise UsageError(f"output folder {out} cannot be written ({probe} is not writable)")
        n_workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
        use_dask = bool(args.scheduler) or n_workers > 1
        fmus = _fmus_for(args.fmu_dir, study.controllers)
        info = study_info(study, fmus)
        if args.resume and (out / STUDY_FILE).exists():
            old = json.loads((out / STUDY_FILE).read_text())
            if old.get("fingerprint") != info["fingerprint"]:
                what = "the FMUs" if old.get("fmus") != info["fmus"] else "the study (its cases)"
                raise UsageError(f"{out} holds another study than {args.spec}: {what} changed since it "
                                 f"started. Start it afresh in another --out")
        client = _connect(args.scheduler) if args.scheduler else None   # before anything is written
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2

    out.mkdir(parents=True, exist_ok=True)
    (out / STUDY_FILE).write_text(json.dumps(info, indent=1) + "\n")
    schema = _schema(info)
    done = read_parts(out) if args.resume else {}
    redo = ("interrupted",) + (("failed", "diverged") if args.retry_failed else ())
    todo = [c for c in study.cases if c["case"] not in done or done[c["case"]]["status"] in redo]
    writer = PartWriter(out, schema)
    steps = int(round(study.stop_time / study.step))

    import signal
    old_handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    install_signal_handlers()
    cluster = None
    t0 = time.perf_counter()
    error = None
    try:
        if use_dask and todo:
            if client is not None:
                winfo = client.scheduler_info(n_workers=-1)["workers"] if _accepts_n_workers(client) \
                    else client.scheduler_info()["workers"]
                n_workers = sum(w.get("nthreads", 1) for w in winfo.values())
                many = [a for a, w in winfo.items() if w.get("nthreads", 1) > 1]
                if many:
                    print(f"warning: worker(s) {', '.join(many)} run several threads: FMU cases in threads "
                          f"of one process fight over the GIL; start workers with --nthreads 1",
                          file=sys.stderr)
                where = f"dask scheduler {args.scheduler} ({len(winfo)} worker(s))"
            else:
                cluster, client = _start_local_cluster(n_workers)
                where = f"an embedded dask LocalCluster of {n_workers} processes"
        else:
            where = "this process (no dask)"
        t_ready = time.perf_counter()
        if use_dask and todo:
            where += f", up in {t_ready - t0:.1f} s"
        bsize = batch_size(len(todo), n_workers if use_dask else 1, steps, args.batch)
        batches = [todo[i:i + bsize] for i in range(0, len(todo), bsize)]
        grid_n = study.n_points // study.samples
        print(f"study {study.name}: {len(study.cases)} cases ({grid_n} grid point(s) x {study.samples} "
              f"sample(s) x {len(study.controllers)} controller(s)), {study.stop_time:g} s at "
              f"{study.step:g} s; {len(study.cases) - len(todo)} done before, {len(todo)} to run on {where}"
              f"{f', {len(batches)} batches of up to {bsize}' if todo else ''}", file=sys.stderr)

        from tqdm import tqdm
        bar = tqdm(total=len(study.cases), initial=len(study.cases) - len(todo), unit="case",
                   desc=study.name, file=sys.stderr, dynamic_ncols=True,
                   disable=args.no_progress or not sys.stderr.isatty())
        n_fail = [0]
        n_ran = [0]

        def on_rows(rows):
            writer.write(rows)
            n_ran[0] += len(rows)
            for r in rows:
                done[int(r["case"])] = r
                if r["status"] != "ok":
                    n_fail[0] += 1
                    first = (r["error"] or "").splitlines()[0] if r["error"] else ""
                    tqdm.write(f"case {r['case']} ({r['controller']}) {r['status']}: {first[:300]}",
                               file=sys.stderr)
            bar.update(len(rows))
            if n_fail[0]:
                bar.set_postfix_str(f"{n_fail[0]} not ok")

        def note(msg):
            tqdm.write(msg, file=sys.stderr)

        should_stop = lambda: stop_signal() is not None  # noqa: E731
        job = {"step": study.step, "stop_time": study.stop_time, "order": study.order}
        try:
            if use_dask:
                if batches:
                    run_dask(client, job, fmus, batches, on_rows, should_stop, note,
                             embedded=cluster is not None)
            else:
                run_inprocess(job, fmus, batches, on_rows, should_stop)
        except Exception as exc:  # noqa: BLE001 - lost scheduler and the like: keep what is done
            if not use_dask:
                raise
            error = f"{type(exc).__name__}: {exc}"
        finally:
            t_done = time.perf_counter()
            bar.close()
    finally:
        if client is not None:
            try:
                client.close()
            except Exception:  # noqa: BLE001
                pass
        if cluster is not None:
            try:
                cluster.close()
            except Exception:  # noqa: BLE001
                pass
        for s, h in old_handlers.items():
            signal.signal(s, h)
    wall = t_done - t_ready

    rows = [r for r in done.values() if r["status"] != "interrupted"]
    path = write_results(out, rows, schema)
    summary = summarize(rows, study.controllers)
    text = format_summary(summary)
    (out / "summary.txt").write_text(text + "\n")
    (out / "summary.md").write_text(format_summary(summary, markdown=True) + "\n")
    print(text)
    ran = n_ran[0]
    missing = len(study.cases) - len(rows)
    rate = f" ({ran / wall:.2f} cases/s)" if ran and wall > 0 else ""
    print(f"\n{ran} case(s) run in {wall:.1f} s{rate}; {len(rows)} of {len(study.cases)} cases in {path}",
          file=sys.stderr)
    if error:
        print(f"error: the study stopped: {error}. The finished cases are saved: run again with --resume",
              file=sys.stderr)
        return 1
    sig = stop_signal()
    if sig is not None and missing:
        print(f"interrupted: {missing} case(s) left; run again with --resume to finish them", file=sys.stderr)
        return 143 if sig == 15 else 130
    if missing:
        print(f"{missing} case(s) have no result; run again with --resume", file=sys.stderr)
        return 1
    return 0


def _accepts_n_workers(client) -> bool:
    import inspect
    try:
        return "n_workers" in inspect.signature(client.scheduler_info).parameters
    except (TypeError, ValueError):
        return False


# --- replay and summary ---------------------------------------------------------------------

def _load_info(out: Path) -> dict:
    p = Path(out) / STUDY_FILE
    if not p.is_file():
        raise UsageError(f"{out} holds no study ({STUDY_FILE} is missing); run one with "
                         f"python cosim/sweep.py --spec STUDY.toml --out {out}")
    return json.loads(p.read_text())


def replay_main(argv: Sequence[str]) -> int:
    ap = argparse.ArgumentParser(prog="python cosim/sweep.py replay",
                                 description="Run one case of a study again, with a full Rerun recording.")
    ap.add_argument("dir", type=Path, metavar="DIR", help="the study's output folder")
    ap.add_argument("case", type=int, metavar="CASE", help="case number (the 'case' column)")
    ap.add_argument("--out", type=Path, help="folder of the recording (default DIR/replay)")
    ap.add_argument("--fmu-dir", type=Path, help="use the FMUs in this folder instead of building build/fmus")
    ap.add_argument("--connect", metavar="URL", help="also stream to a running Rerun viewer")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    from cosim.runner import install_signal_handlers, run_one
    try:
        info = _load_info(args.dir)
        cases = info["cases"]
        if not 0 <= args.case < len(cases):
            raise UsageError(f"case {args.case} is not in the study: it has cases 0 to {len(cases) - 1}")
        case = cases[args.case]
        fmus = _fmus_for(args.fmu_dir, [case["controller"]])
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    changed = [k for k in fmus if info["fmus"].get(k) != fmus[k]["digest"]]
    if changed:
        print(f"warning: the {', '.join(changed)} FMU(s) differ from those the study ran with", file=sys.stderr)
    kind = case["controller"]
    base = info["scenario"]
    sc = scn.Scenario(name=f"{base['name']}-case{case['case']}", path=Path(base["path"]),
                      stop_time=info["stop_time"], step=info["step"], plant=dict(case["plant"]),
                      controller={}, per_controller={kind: dict(case["ctrl"])})
    out = args.out or Path(args.dir) / "replay"
    out.mkdir(parents=True, exist_ok=True)
    install_signal_handlers()
    res = run_one(sc, kind, step=info["step"], stop_time=info["stop_time"],
                  fmu_dir=Path(fmus[kind]["path"]).parent, out_dir=out, order=info["order"],
                  progress=not args.no_progress and sys.stderr.isatty(), connect=args.connect)
    old = {r["case"]: r for r in read_results(args.dir)}.get(case["case"])
    what = ", ".join(f"{k} = {v:.6g}" for k, v in {**case["factors"], **case["params"]}.items() if v is not None)
    print(f"case {case['case']}: {kind}, {what or 'base scenario'}; seed {case['seed']}")
    print(f"{'metric':<40}{'replay':>14}{'study':>14}")
    same = True
    for label, key, fmt in _labels():
        new_v = res.metrics.get(key)
        old_v = old.get(key) if old else None
        same = same and (old is None or new_v == old_v)
        print(f"{label:<40}{'-' if new_v is None else fmt.format(new_v):>14}"
              f"{'-' if old_v is None else fmt.format(old_v):>14}")
    print(f"{'status':<40}{res.status:>14}{(old or {}).get('status', '-'):>14}")
    if res.error:
        print(f"error: {res.error}", file=sys.stderr)
    if old is not None:
        print("the metrics equal the study's row exactly" if same and res.status == old["status"]
              else "the metrics differ from the study's row")
    if res.recording:
        print(f"recording: {out / res.recording if not Path(res.recording).is_absolute() else res.recording}")
    return 0 if res.status == "ok" else 1


def summary_main(argv: Sequence[str]) -> int:
    ap = argparse.ArgumentParser(prog="python cosim/sweep.py summary",
                                 description="Print the summary of a study's results, optionally per group.")
    ap.add_argument("dir", type=Path, metavar="DIR", help="the study's output folder")
    ap.add_argument("--by", action="append", default=[], metavar="COLUMN",
                    help="group by this column too, e.g. a factor name or plant.m_G (repeatable)")
    ap.add_argument("--markdown", action="store_true", help="a Markdown table")
    args = ap.parse_args(argv)
    try:
        info = _load_info(args.dir)
        rows = read_results(args.dir)
        if not rows:
            raise UsageError(f"{args.dir} has no results yet")
        for b in args.by:
            if b not in rows[0]:
                cols = info["factor_columns"] + info["param_columns"] + ["sample", "point", "seed"]
                raise UsageError(f"--by {b!r}: no such column{scn._suggest(b, cols)}; columns to group by: "
                                 f"{', '.join(cols)}")
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(format_summary(summarize(rows, info["controllers"], args.by), markdown=args.markdown))
    return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "replay":
        return replay_main(argv[1:])
    if argv and argv[0] == "summary":
        return summary_main(argv[1:])
    return run_main(argv)


if __name__ == "__main__":
    # run the importable module, not this __main__ copy, so that dask ships run_batch by
    # reference (cosim.sweep.run_batch) and workers import it rather than unpickle a copy
    from cosim.sweep import main as _main
    raise SystemExit(_main())
