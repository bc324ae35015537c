"""The closed-loop system, described once: instances, FMU files, connections, case-1 parameters.

Used by the SSP writer (cosim/interop/ssp.py, build/WmrClosedLoop.ssp), by the FMI cross-check
files (cosim/interop/cross_check.py) and, through ``closed_loop``, by the master's runs.

* instances, in this order: ``controller`` (AsmcController.fmu or DosmController.fmu),
  then ``plant`` (WmrPlant.fmu).  The order is the master's Gauss-Seidel order;
  libcosim and the Jacobi order do not depend on it.  A run on a user path (a scenario's
  ``[reference]`` table, cosim/engine/reference.py) has ``reference``
  (ReferenceGenerator.fmu) between them: after the controller, so that under Gauss-Seidel
  the controller reads the reference of its own sample time t_k, as it reads the plant's;
* connections: every input takes the output of the same name of the other FMU, read from
  the FMUs' modelDescription.xml (cosim.engine.master.connect_by_name): the plant's 11 measured
  outputs into the controller, the controller's tau_R and tau_L into the plant.  The
  controller's reference inputs (x_ref ...) stay unconnected: trajectory 1 computes the
  reference inside the FMU;
* parameters of the paper's case 1, taken from the scenario file
  cosim/scenarios/paper-circle.toml (plant x0, y0, theta0; controller trajectory = 1),
  so they are written nowhere else.
"""
from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Optional, Tuple

from controller import registry
from cosim.engine.connections import Connection, FmuInstance, connect_by_name
from cosim.engine.fmi import check_fmu_file
from cosim.engine.reference import (REFERENCE, REFERENCE_MODEL_ID, builtin_only, generator_parameters,
                                    needs_generator)
from fmu_src.build import MUJOCO_MODEL_ID, PLANT_MODEL_ID

SYSTEM_NAME = "WmrClosedLoop"
CASE1_SCENARIO = "paper-circle"
STEP = 1e-3                  # s, the communication step of the paper's runs
CONTROLLER, PLANT = "controller", "plant"   # instance names
# a scenario's [plant] model: the FMU of each plant (cosim/scenarios/__init__.py PLANT_MODELS)
PLANT_FMUS = {"wmr": PLANT_MODEL_ID, "mujoco": MUJOCO_MODEL_ID}


def fmu_file(kind: str, plant_model: str = "wmr") -> str:
    """File name of the FMU of ``kind``: "plant" (of ``plant_model``), "reference" or a
    controller of the registry."""
    if kind == REFERENCE:
        return f"{REFERENCE_MODEL_ID}.fmu"
    return f"{PLANT_FMUS[plant_model] if kind == PLANT else registry.get(kind).model_id}.fmu"


def kind_of_fmu(path) -> str:
    """"plant" or the controller name for an FMU file of ours; KeyError for another file."""
    stem = Path(path).stem
    if stem == REFERENCE_MODEL_ID:
        return REFERENCE
    return PLANT if stem in PLANT_FMUS.values() else registry.by_model_id(stem).name


def case1_parameters(controller: str = "asmc") -> Dict[str, Dict[str, float]]:
    """{instance name: {parameter: value}} of the paper's case 1, from paper-circle.toml."""
    from cosim import scenarios
    sc = scenarios.load(CASE1_SCENARIO)
    return {CONTROLLER: sc.controller_params(controller), PLANT: dict(sc.plant)}


def case1_stop_time() -> float:
    from cosim import scenarios
    return scenarios.load(CASE1_SCENARIO).stop_time


def closed_loop(controller: str, fmu_dir: Path, plant_params: Optional[Dict] = None,
                controller_params: Optional[Dict] = None, controller_period: Optional[float] = None,
                reference: Optional[Dict] = None, path_file: Optional[str] = None,
                plant_model: str = "wmr") -> Tuple[List[FmuInstance], List[Connection]]:
    """The closed loop's instances (controller first) and connections (by equal names).

    ``plant_params`` / ``controller_params``: parameter values by name; None means the
    paper's case 1, {} the FMUs' own defaults.  ``controller_period`` (s): the controller
    steps at that period (a multiple of the master's step), None = every step.
    ``reference``: a scenario's [reference] table; a user path adds the ReferenceGenerator
    (``path_file``: the name its path file has for the FMU, default the route's file here).
    ``plant_model``: "wmr" (WmrPlant.fmu) or "mujoco" (MujocoPlant.fmu, docs/mujoco.md).
    """
    registry.get(controller)   # ValueError naming the known controllers
    case1 = case1_parameters(controller) if plant_params is None or controller_params is None else {}
    cp = dict(case1[CONTROLLER] if controller_params is None else controller_params)
    pp = dict(case1[PLANT] if plant_params is None else plant_params)
    fmu_dir = Path(fmu_dir)
    if builtin_only(reference) is not None:
        cp["trajectory"] = builtin_only(reference)
    instances = [FmuInstance(CONTROLLER, fmu_dir / fmu_file(controller), cp, period=controller_period)]
    if needs_generator(reference):
        cp.update(trajectory=0, ref_heading=1)      # the heading comes with the reference
        instances.append(FmuInstance(REFERENCE, fmu_dir / fmu_file(REFERENCE),
                                     generator_parameters(reference, path_file)))
    instances.append(FmuInstance(PLANT, fmu_dir / fmu_file(PLANT, plant_model), pp))
    return instances, connect_by_name(instances, {i.name: check_fmu_file(i.path) for i in instances})


def fmu_paths(fmu_dir: Path, controllers, plant_model: str = "wmr") -> Dict[str, Path]:
    """{"plant" and each controller name: path} in fmu_dir, each checked to be a loadable
    FMU (cosim.engine.master.check_fmu_file); ValueError naming the first that is not."""
    out = {}
    for key in [PLANT, *controllers]:
        path = Path(fmu_dir) / fmu_file(key, plant_model)
        if not path.is_file():
            raise ValueError(f"FMU {path} is missing; build the FMUs with python fmu_src/build.py "
                             f"--out {fmu_dir} or leave out --fmu-dir")
        check_fmu_file(path)
        out[key] = path
    return out
