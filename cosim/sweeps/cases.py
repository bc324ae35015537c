"""A study's cases: grid points x seeded samples x controllers, each with its parameters
resolved and checked (study.py reads the file; this expands it)."""
from __future__ import annotations

import itertools
from typing import Dict, List, Optional, Protocol, Sequence

import numpy as np

from controller import registry
from cosim import scenarios as scn
from cosim.engine.checks import UsageError
from plant.wmr import PlantParams

# the columns every result row starts with (results.py writes them, worker.py fills them):
# here, not in results.py, so that a case process does not import pyarrow
BASE_COLUMNS = ("case", "point", "sample", "controller", "seed")
RESULT_COLUMNS = ("status", "error", "steps", "simulated_s", "wall_s", "worker")


class CaseSpace(Protocol):
    """What expand() reads of a study (cosim.sweeps.study.Study is one): named here, not
    imported, because study.py imports this module."""

    path: object
    scenario: object
    controllers: Sequence[str]
    factors: Sequence
    fixed: dict
    samples: int
    seed: int
    n_points: int


def _defaults(table: str) -> Dict[str, object]:
    cls = PlantParams if table == "plant" else registry.get(table).params
    return {n: d for n, d, _ in cls.describe()}


def sample_seed(master: int, sample: int) -> int:
    """The seed of sample ``sample``'s draws: independent of workers, order and grid point."""
    return int(np.random.SeedSequence(master, spawn_key=(sample,)).generate_state(1)[0])


def expand(study: CaseSpace) -> List[dict]:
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
    checked: set = set()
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
                    if table in registry.CONTROLLERS and table != kind:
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
                _check_case(w, case, checked)
                cases.append(case)
    return cases


def _frozen(table: str, values: dict):
    """A hashable key of a parameter table whose check passed; None if a value is not hashable.
    The type is part of it: 1 == 1.0 == True, but only some of them pass a check."""
    try:
        key = (table, tuple((k, type(v), v) for k, v in sorted(values.items())))
        hash(key)
    except TypeError:
        return None
    return key


def _check_case(where: str, case: dict, checked: set) -> None:
    """Raise UsageError naming the case if its plant or controller parameters are refused.
    ``checked``: the tables already found good in this study (most cases share the
    controller's, and a grid repeats the plant's), each checked once."""
    kind = case["controller"]
    tables = (("plant", PlantParams, case["plant"]), (kind, registry.get(kind).params, case["ctrl"]))
    keys = [_frozen(t, v) for t, _, v in tables]
    if all(k is not None and k in checked for k in keys):
        return
    what = ", ".join(f"{k} = {v:.6g}" for k, v in case["params"].items() if v is not None)
    label = f"{where}: case {case['case']} ({kind}{'; ' + what if what else ''})"
    try:
        for table, _, values in tables:
            scn.check_params(label, table, values)
    except scn.ScenarioError as exc:
        raise UsageError(str(exc)) from None
    try:
        for _, cls, values in tables:
            cls.from_dict(values)
    except ValueError as exc:
        raise UsageError(f"{label}: {exc}") from None
    checked.update(k for k in keys if k is not None)
