"""Scenarios as data: TOML files that set the run's times and any FMU parameter.

A scenario file has optional top-level ``description``, ``stop_time`` (s), ``step`` (s),
``controller_period`` (s, a whole multiple of the step: the controller FMU steps at that
period and holds its torque in between; default the step),
and tables ``[plant]`` (WmrPlant parameters; with ``model = "mujoco"`` the MuJoCo plant's,
docs/mujoco.md), ``[controller]`` (parameters of whichever
controller runs) and one table per controller of controller/registry.py, ``[asmc]``,
``[dosm]`` ... (parameters of that controller only).  An optional ``[reference]`` table names
the path to track (controller/paths: a sized curve, ``waypoints = [[x, y], ...]`` or ``file =
"route.csv"``, relative to the scenario file; docs/paths.md); without it the controller's
``trajectory`` parameter picks a built-in curve.
Every name is checked against the models' parameter dataclasses, and a path is built once
at load time so that a bad route is refused before anything runs.
"""
from __future__ import annotations

import difflib
import functools
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Dict, List, Mapping, Optional

from controller import registry
from plant.params import check_value
from plant.mujoco.params import MjcfNames, MujocoParams
from plant.wmr import PlantParams

SCENARIO_DIR = Path(__file__).resolve().parent   # the .toml files beside this loader
DEFAULT_SCENARIOS = ("paper-circle", "paper-trifolium")
# parameter tables a scenario (and --set) may hold: the plant, every controller, and
# "controller" for parameters of whichever controller runs
TABLES = ("plant", "controller", *registry.names())
# a [plant] table's ``model``: the plant it sets (cosim/engine/system.py PLANT_FMUS)
PLANT_MODELS = ("wmr", "mujoco")
_TOP_KEYS = {"description", "stop_time", "step", "controller_period", "reference", *TABLES}


class ScenarioError(ValueError):
    """A scenario that cannot run: the message names the file, the key and what is allowed."""


@dataclass
class Scenario:
    name: str
    path: Path
    description: str = ""
    stop_time: float = 40.0
    step: Optional[float] = None
    controller_period: Optional[float] = None
    plant: Dict[str, float] = field(default_factory=dict)
    plant_model: str = "wmr"          # [plant] model: "wmr" (WmrPlant) or "mujoco" (MujocoPlant)
    controller: Dict[str, float] = field(default_factory=dict)
    per_controller: Dict[str, Dict[str, float]] = field(default_factory=dict)
    reference: Dict[str, object] = field(default_factory=dict)   # the [reference] table, file absolute

    def reference_path(self):
        """The controller.paths Path of the [reference] table, or None without one."""
        if not self.reference:
            return None
        from controller.paths import path_from_table
        return path_from_table(self.reference)

    def controller_params(self, kind: str) -> Dict[str, float]:
        out = dict(self.controller)
        out.update(self.per_controller.get(kind, {}))
        return out


def available() -> List[str]:
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def _suggest(name: str, options) -> str:
    close = difflib.get_close_matches(name, sorted(options), n=3)
    return f" (did you mean {', '.join(close)}?)" if close else ""


@functools.lru_cache(maxsize=None)
def _class_meta(cls) -> Mapping[str, Mapping]:
    # keyed by the dataclass, not the table's name, so a controller registered later (or
    # again under the same name) gets its own; read-only because every caller shares it
    return MappingProxyType({n: MappingProxyType(m) for n, _, m in cls.describe()})


@functools.lru_cache(maxsize=None)
def _mujoco_meta() -> Mapping[str, Mapping]:
    """The MuJoCo plant's numbers and, marked ``text``, its MJCF names."""
    metas = dict(_class_meta(MujocoParams))
    metas.update({n: MappingProxyType({"unit": "", "doc": doc, "text": True})
                  for n, _, doc in MjcfNames.describe()})
    return MappingProxyType(metas)


def param_meta(table: str, plant_model: str = "wmr") -> Mapping[str, Mapping]:
    """name -> metadata of the parameters a scenario table (plant or a controller) may set;
    the plant's are those of ``plant_model``."""
    # a study checks every case against these: 10 000 cases re-listed them 20 000 times
    if table == "plant":
        return _mujoco_meta() if plant_model == "mujoco" else _class_meta(PlantParams)
    return _class_meta(registry.get(table).params)


def check_plant_model(where: str, model) -> str:
    if model not in PLANT_MODELS:
        raise ScenarioError(f"{where}: [plant] model = {model!r} is not a plant: one of "
                            f"{', '.join(map(repr, PLANT_MODELS))}")
    return model


def check_params(where: str, table: str, values: Dict, plant_model: str = "wmr") -> Dict:
    """Check names and values of a parameter table; raise ScenarioError with hints."""
    if table == "controller":
        metas = {}
        for name in registry.names():
            metas.update(param_meta(name))
    else:
        metas = param_meta(table, plant_model)
    for name, value in values.items():
        if name not in metas:
            raise ScenarioError(f"{where}: [{table}] has no parameter {name!r}{_suggest(name, metas)}")
        if metas[name].get("text"):
            if not isinstance(value, str):
                raise ScenarioError(f"{where}: [{table}] {name} = {value!r} must be a text (a string)")
            continue
        msg = check_value(name, value, metas[name])
        if msg:
            raise ScenarioError(f"{where}: [{table}] {msg}")
    return dict(values)


def read_toml(path: Path, allowed_keys, error=ScenarioError) -> Dict:
    """Parse a TOML file whose top-level keys must be in allowed_keys; raise ``error``
    naming the file (and line, for syntax errors) and the closest allowed key."""
    try:
        data = tomllib.loads(Path(path).read_text())
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        # tomllib parses nested arrays and inline tables recursively
        raise error(f"{path}: not valid here: arrays or inline tables nested too deeply") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{path}: cannot be read: {exc}") from None
    for key in data:
        if key not in allowed_keys:
            raise error(f"{path}: unknown key {key!r}{_suggest(key, allowed_keys)}; "
                        f"allowed: {', '.join(sorted(allowed_keys))}")
    return data


def load(name_or_path: str) -> Scenario:
    """Load a built-in scenario by name, or a scenario file by path."""
    p = Path(name_or_path)
    try:
        if p.suffix == ".toml" or p.exists():
            path = p
            if not path.is_file():
                raise ScenarioError(f"scenario file {path} does not exist")
        else:
            path = SCENARIO_DIR / f"{name_or_path}.toml"
            if not path.is_file():
                raise ScenarioError(f"unknown scenario {name_or_path!r}{_suggest(name_or_path, available())}; "
                                    f"built-in scenarios: {', '.join(available())}; or give a .toml file")
    except (OSError, ValueError) as exc:     # a name too long for a path, a NUL in it
        if isinstance(exc, ScenarioError):
            raise
        raise ScenarioError(f"scenario {name_or_path!r} is neither a built-in name nor a file that can be "
                            f"opened: {exc}") from None
    data = read_toml(path, _TOP_KEYS)
    where = str(path)
    sc = Scenario(name=path.stem, path=path, description=str(data.get("description", "")))
    if "stop_time" in data:
        sc.stop_time = _positive(where, "stop_time", data["stop_time"])
    if "step" in data:
        sc.step = _positive(where, "step", data["step"])
    if "controller_period" in data:
        sc.controller_period = _positive(where, "controller_period", data["controller_period"])
    for table in TABLES:
        values = data.get(table, {})
        if not isinstance(values, dict):
            raise ScenarioError(f"{where}: {table} must be a table of parameters")
        if table == "plant":
            values = dict(values)
            sc.plant_model = check_plant_model(where, values.pop("model", "wmr"))
        checked = check_params(where, table, values, sc.plant_model)
        if table == "plant" and isinstance(checked.get("mjcf"), str) and checked["mjcf"]:
            # a relative MJCF is the scenario's neighbour, as a [reference] file is
            near = path.parent / checked["mjcf"]
            checked["mjcf"] = str(near.resolve()) if near.is_file() else checked["mjcf"]
        if table == "plant":
            sc.plant = checked
        elif table == "controller":
            sc.controller = checked
        else:
            sc.per_controller[table] = checked
    if "reference" in data:
        sc.reference = check_reference(where, data["reference"], path.parent)
    return sc


def check_reference(where: str, table, base_dir: Path) -> Dict[str, object]:
    """A [reference] table with its ``file`` made absolute, once its path has been built;
    ScenarioError naming the file and what is wrong otherwise."""
    from controller.paths import PathError, path_from_table
    if not isinstance(table, dict):
        raise ScenarioError(f"{where}: reference must be a table ([reference])")
    table = dict(table)
    if isinstance(table.get("file"), str) and table["file"]:
        table["file"] = str((Path(base_dir) / table["file"]).resolve())
    try:
        path_from_table(table)
    except PathError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    except (TypeError, ValueError, OverflowError, RecursionError) as exc:   # a value of the wrong kind
        raise ScenarioError(f"{where}: [reference]: {exc}") from None
    return table


def finite_number(value) -> bool:
    """True for an int or float that is a finite double; a bool is not a number here."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:      # an int beyond the double range (TOML integers are unbounded here)
        return False


def _positive(where: str, key: str, value) -> float:
    if not finite_number(value) or value <= 0:
        raise ScenarioError(f"{where}: {key} = {value!r} must be a positive number of seconds")
    return float(value)
