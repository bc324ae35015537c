"""The checks a run's inputs pass before anything runs, and the exit codes of bad input.

Shared by the command lines (``python cosim/run.py``, ``python cosim/sweep.py``) and the
study driver (cosim/sweeps/): usage errors and exit codes, the checks of the output folder,
of the controllers asked for, of the controller period and of the FMU folder.
"""
from __future__ import annotations

import os
import signal
import sys
from pathlib import Path
from typing import Dict, Optional, Sequence

from controller import registry
from cosim.engine.system import fmu_paths
from fmu_src.build import DEFAULT_OUT, ensure_fmus

EXIT_USAGE = 2          # bad input: nothing ran, nothing was written
# steps of one run at most: a run preallocates its signals (8 bytes x signals x steps), so
# 1e8 steps of the metric signals already take about 10 GB; more is a typo, not a study
MAX_STEPS = 10 ** 8


class UsageError(Exception):
    """Bad input from the user: printed as one paragraph, exit status 2."""


def usage_error(exc: Exception) -> int:
    """Print ``exc`` as the one-paragraph error of bad input; return the exit status (2)."""
    print(f"error: {exc}", file=sys.stderr)
    return EXIT_USAGE


def interrupted_exit_code(sig: Optional[int]) -> int:
    """Exit status of a run stopped by ``sig``: the shell's 128 + signal, SIGINT's for others."""
    return 128 + signal.SIGTERM if sig == signal.SIGTERM else 128 + signal.SIGINT


def check_controller_period(period: Optional[float], step: float, where: str) -> None:
    """UsageError unless ``period`` (s) is None or a whole multiple of ``step`` (s)."""
    if period is None:
        return
    from cosim.engine.schedule import period_factor
    try:
        period_factor(period, step)
    except ValueError as exc:
        raise UsageError(f"{where}: controller_period: {exc}") from None


def check_step_count(step: float, stop: float, what: str) -> int:
    """The number of steps of ``step`` s in ``stop`` s; UsageError beyond MAX_STEPS (``what``
    names the step's source in the message, e.g. "--step" or "FILE: step")."""
    ratio = stop / step
    if not (ratio <= MAX_STEPS):          # inf from a denormal step, or just too many
        raise UsageError(f"{what} {step!r} s makes {ratio:.3g} steps of the stop time {stop!r} s; at most "
                         f"{MAX_STEPS:.0e} steps a run are allowed")
    return round(ratio)


def check_out_dir(out: Path) -> None:
    """UsageError unless ``out`` is a writable folder or can be made one."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"output folder {out} cannot be written (it exists and is not a folder)")
    probe = out
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK):
        raise UsageError(f"output folder {out} cannot be written ({probe} is not a writable folder)")


def check_controllers(names: Sequence[str], where: str = "") -> None:
    """UsageError naming the first name that is not a controller of the registry."""
    for name in names:
        try:
            registry.get(str(name))     # str: a TOML list may hold any value
        except ValueError as exc:
            raise UsageError(f"{where}: {exc}" if where else str(exc)) from None


def check_fmu_dir(fmu_dir: Path, controllers: Sequence[str], plant_model: str = "wmr") -> Dict[str, Path]:
    """{"plant" (of ``plant_model``) and each controller: FMU path} in ``fmu_dir``, each a
    loadable FMU; else UsageError."""
    try:
        return fmu_paths(fmu_dir, controllers, plant_model)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def default_fmu_dir() -> Path:
    """build/fmus of the checkout, built first if missing or built from other sources."""
    ensure_fmus(DEFAULT_OUT)
    return DEFAULT_OUT
