"""The one list of controllers: name -> parameters, law, FMU model name, diagnostic outputs.

Every module that needs the list of controllers reads it here: the scenario tables and
``--controller`` choices (cosim/scenarios/, cosim/run.py), the FMUs the build makes and
their variables (fmu_src/build.py, fmu_src/cores/controller.py), the system description, the
in-process loop, sweeps and the generated parameter docs.  Standard library only, so that
it is bundled into the FMUs with the laws.

A law is a class built from its parameter dataclass (a subclass of
``controller.common.ControllerParams``) with ``reset()``, ``step(t, h, measurement, ref)
-> (tau_R, tau_L)`` in N.m, a ``diag`` dict holding the diagnostic outputs after each
step, and ``get_state()`` / ``set_state(st)`` with plain JSON-able values.  Adding a
controller: write its law module and add one ``Controller`` entry below.
"""
from __future__ import annotations

import difflib
from collections import namedtuple
from dataclasses import dataclass
from typing import Dict, Tuple

from controller import asmc, asmc_lab, ctpid, dosm, kanayama

# One output variable of an FMU: name, unit and a one-line meaning.
Signal = namedtuple("Signal", "name unit doc")


def signals(names, units, docs) -> Tuple[Signal, ...]:
    """Signals from the parallel name, unit and doc tuples of a law module."""
    if not len(names) == len(units) == len(docs):
        raise ValueError("names, units and docs differ in length")
    return tuple(Signal(*x) for x in zip(names, units, docs))


@dataclass(frozen=True)
class Controller:
    """One controller: everything the layers above the law need to know of it."""

    name: str                       # scenario table, --controller value, recording prefix
    params: type                    # frozen parameter dataclass (ControllerParams subclass)
    law: type                       # the control law class
    model_id: str                   # FMU modelIdentifier and file stem
    diagnostics: Tuple[Signal, ...]  # outputs after tau_R, tau_L, x_Z, y_Z, from law.diag
    description: str                # modelDescription description, one sentence
    title: str                      # how reports name it
    in_default_run: bool = True     # run by `python cosim/run.py` without --controller (the paper's two)


_ALL = (
    Controller(
        name="asmc", params=asmc.AsmcParams, law=asmc.Asmc, model_id="AsmcController",
        diagnostics=signals(asmc.DIAG_NAMES, asmc.DIAG_UNITS, asmc.DIAG_DOCS),
        description=("Adaptive sliding-mode tracking controller with nonlinear disturbance observer "
                     "for a differential-drive WMR, eqs (6)-(26), offset control point d; sampled at "
                     "each doStep: inputs at the step's start give the torque held over the step"),
        title="ASMC"),
    Controller(
        name="dosm", params=dosm.DosmParams, law=dosm.Dosm, model_id="DosmController",
        diagnostics=signals(dosm.DIAG_NAMES, dosm.DIAG_UNITS, dosm.DIAG_DOCS),
        description=("Cascade kinematic (Kanayama) + wheel-speed sliding-mode controller, the paper's "
                     "comparison method; sampled at each doStep"),
        title="DOSM"),
    Controller(
        name="ctpid", params=ctpid.CtpidParams, law=ctpid.Ctpid, model_id="CtpidController",
        diagnostics=signals(ctpid.DIAG_NAMES, ctpid.DIAG_UNITS, ctpid.DIAG_DOCS),
        description=("Computed-torque controller with PID action on the offset point P of a "
                     "differential-drive WMR (feedback linearisation of the nominal model, eq (3)); "
                     "sampled at each doStep"),
        title="CT-PID", in_default_run=False),
    Controller(
        name="kanayama", params=kanayama.KanayamaParams, law=kanayama.Kanayama,
        model_id="KanayamaController",
        diagnostics=signals(kanayama.DIAG_NAMES, kanayama.DIAG_UNITS, kanayama.DIAG_DOCS),
        description=("Kanayama kinematic tracking law with a PI loop on each wheel speed (model "
                     "feed-forward optional), the structure of deployed differential-drive robots; sampled at "
                     "each doStep"),
        title="Kanayama-PI", in_default_run=False),
    # the ASMC's law with the lab set as defaults, for a user's robot (docs/your-robot.md); last,
    # so that the registry order (and the colours it gives) of the others stays
    Controller(
        name="asmc_lab", params=asmc_lab.AsmcLabParams, law=asmc.Asmc, model_id="AsmcLabController",
        diagnostics=signals(asmc.DIAG_NAMES, asmc.DIAG_UNITS, asmc.DIAG_DOCS),
        description=("Adaptive sliding-mode tracking controller of AsmcController with the defaults for "
                     "a real robot at 100-500 Hz: implicit switching, a Kalman estimator of the control "
                     "point and the disturbance, rigid-body model terms, anti-windup under tau_max; set "
                     "the nominal model to your robot, tau_max to your motors and sigma_* to your sensors"),
        title="ASMC (lab set)", in_default_run=False),
)

CONTROLLERS: Dict[str, Controller] = {c.name: c for c in _ALL}


def names() -> Tuple[str, ...]:
    """Controller names in registry order (the order runs and reports use)."""
    return tuple(CONTROLLERS)


def default_names() -> Tuple[str, ...]:
    """The controllers a run without --controller runs: the paper's ASMC and DOSM."""
    return tuple(c.name for c in CONTROLLERS.values() if c.in_default_run)


def get(name: str) -> Controller:
    """The controller called ``name``; ValueError naming the close ones otherwise."""
    try:
        return CONTROLLERS[name]
    except KeyError:
        close = difflib.get_close_matches(str(name), list(CONTROLLERS), n=3)
        hint = f" (did you mean {', '.join(close)}?)" if close else ""
        raise ValueError(f"unknown controller {name!r}{hint}; use one of "
                         f"{', '.join(CONTROLLERS)}") from None


def by_model_id(model_id: str) -> Controller:
    """The controller whose FMU has this modelIdentifier; KeyError if none."""
    for c in CONTROLLERS.values():
        if c.model_id == model_id:
            return c
    raise KeyError(model_id)


def make(name: str, overrides=None):
    """A law instance of controller ``name`` from parameter values by name."""
    spec = get(name)
    return spec.law(spec.params.from_dict(dict(overrides or {})))
