"""Every FMU kind: model identifier -> its core (an fmu_src.core.AdapterCore subclass).

What fmu_src/build.py builds (in this order), and what the glue of fmu_src/adapters.py
(FMI 2.0) and adapters3.py (FMI 3.0) wraps.  A new FMU kind is one module here with its
core and one line below (docs/architecture.md, "Where do I add ..."); the build bundles
every module of fmu_src/cores/ into every FMU.
"""
from __future__ import annotations

from fmu_src.cores.controller import controller_cores
from fmu_src.cores.mujoco import MujocoPlantCore
from fmu_src.cores.plant import WmrPlantCore
from fmu_src.cores.reference import ReferenceGeneratorCore

CORES = {
    "WmrPlant": WmrPlantCore,
    **controller_cores(),               # one per entry of controller/registry.py
    "ReferenceGenerator": ReferenceGeneratorCore,
    "MujocoPlant": MujocoPlantCore,     # plant/mujoco, docs/mujoco.md
}
