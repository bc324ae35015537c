"""The robot in MuJoCo: a second physics with contact friction, as a plant like plant/wmr.py.

The only package that imports ``mujoco``, and only inside functions (``import_mujoco``):
importing plant.mujoco, its parameters or its output names costs nothing and works where
mujoco is not installed.  docs/mujoco.md describes the model, its parameters and artifacts.
"""
from __future__ import annotations

EXTRA = "mujoco"   # the optional extra of pyproject.toml that installs it


class MujocoUnavailable(ImportError):
    """The MuJoCo plant was asked for and the mujoco package is not installed."""


def import_mujoco():
    """The mujoco module, or MujocoUnavailable naming the extra that installs it."""
    try:
        import mujoco
    except ImportError as exc:
        raise MujocoUnavailable(
            f"the MuJoCo plant needs the mujoco package, which is not installed here ({exc}): "
            f"pip install -e \".[{EXTRA}]\" (or pip install mujoco)") from None
    return mujoco
