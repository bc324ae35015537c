"""Which plant a run drives and its parameters from the command line: --plant, --set.

``--plant mujoco`` (or a scenario's ``[plant] model = "mujoco"``) runs MujocoPlant.fmu in
place of WmrPlant.fmu (docs/mujoco.md).  Before anything is built or written, a run on it
checks that this Python has mujoco and that the MJCF loads with its names (the checks of
plant/mujoco/loader.py); either failure is a usage error, exit status 2.  A run on the
paper's plant never imports mujoco.
"""
from __future__ import annotations

import importlib.util
import sys
from typing import List, Optional, Sequence

from cosim import scenarios as scn
from cosim.engine.checks import UsageError


def _parse_value(text: str, table: str, name: str, plant_model: str):
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        pass
    if table == "plant" and scn.param_meta("plant", plant_model).get(name, {}).get("text"):
        return text
    raise UsageError(f"--set value {text!r} is not a number")


# WmrPlant's wheel-floor laws: the slips (28) and the brush tyres. On the MuJoCo plant its contacts
# take their place, so a scenario written for WmrPlant runs there without them (said on stderr)
CONTACT_LAWS = ("slip_on", "slip_t_on", "slip_amp_R", "slip_amp_L", "slip_freq", "eta_dot_slip", "slip_onset",
                "slip_ramp_time", "tyre_model", "caster_x", "h_G", "tyre_c_slip", "tyre_v_reg")


def apply_plant(scenarios: List[scn.Scenario], plant: Optional[str]) -> None:
    """--plant: the plant model of every scenario (None: each scenario's own)."""
    if plant is None:
        return
    for sc in scenarios:
        if sc.plant_model != plant:
            dropped = [k for k in CONTACT_LAWS if k in sc.plant] if plant == "mujoco" else []
            if dropped:
                sc.plant = {k: v for k, v in sc.plant.items() if k not in dropped}
                print(f"note: scenario {sc.name} on the MuJoCo plant: its contacts replace WmrPlant's "
                      f"{', '.join(dropped)}", file=sys.stderr)
            try:
                scn.check_params(f"--plant {plant}: scenario {sc.name}", "plant", sc.plant, plant)
            except scn.ScenarioError as exc:
                raise UsageError(str(exc)) from None
            sc.plant_model = plant


def apply_sets(scenarios: List[scn.Scenario], sets: Sequence[str]) -> None:
    """--set TABLE.NAME=VALUE on every scenario, checked against the plant each one runs."""
    tables = scn.TABLES
    for item in sets:
        if "=" not in item or "." not in item.split("=", 1)[0]:
            raise UsageError(f"--set {item!r} must look like TABLE.NAME=VALUE with TABLE one of "
                             f"{', '.join(tables)}, e.g. plant.m_G=12")
        key, text = item.split("=", 1)
        table, name = key.split(".", 1)
        if table not in tables:
            raise UsageError(f"--set {item!r}: table {table!r} is not one of {', '.join(tables)}")
        values = {}
        for model in sorted({sc.plant_model for sc in scenarios} or {"wmr"}):
            values[model] = value = _parse_value(text.strip(), table, name, model)
            try:
                scn.check_params("--set", table, {name: value}, model)
            except scn.ScenarioError as exc:
                raise UsageError(str(exc)) from None
        for sc in scenarios:
            value = values[sc.plant_model]
            if table == "plant":
                sc.plant[name] = value
            elif table == "controller":
                sc.controller[name] = value
            else:
                sc.per_controller.setdefault(table, {})[name] = value


def check_mujoco_plants(scenarios: Sequence[scn.Scenario]) -> None:
    """UsageError unless every scenario on the MuJoCo plant can load its MJCF here."""
    wanted = [sc for sc in scenarios if sc.plant_model == "mujoco"]
    if not wanted:
        return
    from plant.mujoco import EXTRA
    if importlib.util.find_spec("mujoco") is None:
        raise UsageError(f"the MuJoCo plant (--plant mujoco, [plant] model = \"mujoco\") needs the mujoco "
                         f"package, which this Python does not have: pip install -e \".[{EXTRA}]\"")
    from plant.mujoco.loader import MjcfError
    from plant.mujoco.plant import make_plant
    for sc in wanted:
        try:
            make_plant(sc.plant)
        except (MjcfError, ValueError, ImportError) as exc:
            raise UsageError(f"scenario {sc.name}, MuJoCo plant: {exc}") from None
