"""The study file: read, check and expand a TOML study into its cases; nothing runs here.

A study file (TOML) names a base scenario and the controllers, then what varies:

  description = "ASMC vs DOSM under mass mismatch"
  scenario = "paper-circle"          # built-in name, or a .toml path (relative to this file)
  controllers = ["asmc", "dosm"]     # every parameter point runs under each of them
  stop_time = 20.0                   # s; default: the scenario's
  step = 0.001                       # s; default: the scenario's, else 1e-3
  order = "gauss-seidel"             # or "jacobi" (cosim/engine/master.py)
  seed = 20251213                    # master seed of the random draws
  samples = 6                        # random draws per grid point
  case_timeout = 600.0               # s of wall time a case may take (default 600; --case-timeout)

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
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np

from controller import registry
from cosim import scenarios as scn
from cosim.engine.checks import UsageError, check_controller_period, check_controllers, check_step_count
from cosim.engine.reference import needs_generator
from cosim.engine.schedule import ORDERS
from cosim.engine.metrics import METRIC_KEYS
from cosim.sweeps.cases import BASE_COLUMNS, RESULT_COLUMNS, expand

TABLES = scn.TABLES
DISTRIBUTIONS = {
    "uniform": (("low", "high"), ()),
    "normal": (("mean", "std"), ("low", "high")),
    "loguniform": (("low", "high"), ()),
    "choice": (("values",), ()),
}
SPEC_KEYS = ("description", "scenario", "controllers", "stop_time", "step", "controller_period", "order",
             "seed", "samples", "case_timeout", "fixed", "grid", "random")
DEFAULT_CASE_TIMEOUT_S = 600.0   # wall time of one case before its process is killed (cf. ~1 s a case)
# cases of one study at most: study.json holds every resolved case (about 1 kB each) and the
# driver expands them all before the first runs; beyond this a typo (samples = 1e9) would hang
MAX_CASES = 1_000_000
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_-]*$")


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
    controller_period: Optional[float] = None   # s; None = the step
    case_timeout: float = DEFAULT_CASE_TIMEOUT_S   # s of wall time; not part of the results

    @property
    def job(self) -> dict:
        """What a worker needs to know of the study besides its cases."""
        return {"step": self.step, "stop_time": self.stop_time, "order": self.order,
                "controller_period": self.controller_period, "case_timeout": self.case_timeout}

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
    if not scn.finite_number(value):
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
    metas = ({k: v for c in registry.names() for k, v in scn.param_meta(c).items()}
             if table == "controller" else scn.param_meta(table))
    if name not in metas:
        raise UsageError(f"{where}: [{table}] has no parameter {name!r}{scn._suggest(name, metas)}")
    if table in registry.CONTROLLERS and table not in controllers:
        raise UsageError(f"{where}: target {text!r} acts on {table}, which is not among the study's "
                         f"controllers ({', '.join(controllers)})")
    if table == "controller":
        for kind in controllers:
            if name not in scn.param_meta(kind):
                having = [c for c in registry.names() if name in scn.param_meta(c)]
                raise UsageError(f"{where}: controller.{name} is not a parameter of {kind}; "
                                 f"address it as {', '.join(f'{c}.{name}' for c in having)}, "
                                 f"or leave {kind} out of the controllers")
    return table, name


def _entries(where: str, section: str, data) -> Iterable[Tuple[str, object]]:
    """Yield (key, value) of a [grid] or [random] table, flattening TABLE.NAME written unquoted."""
    if not isinstance(data, dict):
        raise UsageError(f"{where}: [{section}] must be a table")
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


def _resolve_scenario(spec_path: Path, name) -> scn.Scenario:
    if not isinstance(name, str) or not name:
        raise UsageError(f"{spec_path}: scenario must be a built-in name ({', '.join(scn.available())}) "
                         f"or a .toml path")
    candidate = spec_path.parent / name
    try:
        beside = name.endswith(".toml") and candidate.is_file()
    except (OSError, ValueError):       # a name too long for a path: scn.load says what it is
        beside = False
    target = str(candidate) if beside else name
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
    if needs_generator(sc.reference):
        # a case carries plant and controller parameters only: it would run the circle instead
        raise UsageError(f"{w}: scenario {sc.name} tracks a user path ([reference]); studies run the "
                         f"controllers' built-in curves only, so far")
    ctrls = data.get("controllers", list(registry.default_names()))   # the paper's two, as run.py
    if isinstance(ctrls, str):
        ctrls = [ctrls]
    if not isinstance(ctrls, list) or not ctrls:
        raise UsageError(f"{w}: controllers must be a list, e.g. [\"asmc\", \"dosm\"]")
    check_controllers(ctrls, w)
    if len(set(ctrls)) != len(ctrls):
        raise UsageError(f"{w}: a controller is listed twice")
    step = data.get("step", sc.step if sc.step is not None else 1e-3)
    stop = data.get("stop_time", sc.stop_time)
    for k, v in (("step", step), ("stop_time", stop)):
        if not scn.finite_number(v) or v <= 0:
            raise UsageError(f"{w}: {k} = {v!r} must be a positive number of seconds")
    step, stop = float(step), float(stop)
    n = check_step_count(step, stop, f"{w}: step")
    if step > stop or abs(n * step - stop) > 1e-9 * max(1.0, stop):
        raise UsageError(f"{w}: stop_time {stop!r} s is not a whole number (>= 1) of steps of {step!r} s")
    period = data.get("controller_period", sc.controller_period)
    if period is not None and (not scn.finite_number(period) or period <= 0):
        raise UsageError(f"{w}: controller_period = {period!r} must be a positive number of seconds")
    check_controller_period(period, step, w)
    period = None if period is None else float(period)
    order = data.get("order", "gauss-seidel")
    if order not in ORDERS:
        raise UsageError(f"{w}: order = {order!r} is not one of {', '.join(ORDERS)}")

    fixed: Dict[Tuple[str, str], object] = {}
    fx = data.get("fixed", {})
    if not isinstance(fx, dict):
        raise UsageError(f"{w}: [fixed] must be a table")
    for key, value in _entries(w, "fixed", fx):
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
        for key, value in _entries(w, section, data.get(section, {})):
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
    timeout = data.get("case_timeout", DEFAULT_CASE_TIMEOUT_S)
    if not scn.finite_number(timeout) or timeout <= 0:
        raise UsageError(f"{w}: case_timeout = {timeout!r} must be a positive number of seconds")
    n_cases = samples * len(ctrls) * math.prod(len(f.values) for f in factors if f.kind == "grid")
    if n_cases > MAX_CASES:
        raise UsageError(f"{w}: the study has {n_cases:.3g} cases (grid points x samples x controllers); at "
                         f"most {MAX_CASES:,} are allowed in one study file: split it")
    desc = data.get("description", "")
    study = Study(path, path.stem, str(desc), sc, list(ctrls), step, stop, order, seed, samples, fixed,
                  factors, controller_period=period, case_timeout=float(timeout))
    study.cases = expand(study)
    return study
