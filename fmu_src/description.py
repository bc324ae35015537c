"""What the modelDescription.xml of our FMUs says beyond what the wrappers write: units,
exact start values, ranges, the Python an FMU needs (same in FMI 2.0 and 3.0 where the
schemas agree; the glue of fmu_src/adapters.py and adapters3.py places them)."""
from __future__ import annotations

from typing import Dict, Tuple
from xml.etree.ElementTree import Element, SubElement

# SI base-unit exponents for UnitDefinitions (FMI 2.0 section 2.2.2, FMI 3.0 2.4.3).
UNITS: Dict[str, Dict[str, int]] = {
    "m": {"m": 1}, "s": {"s": 1}, "kg": {"kg": 1}, "rad": {"rad": 1},
    "1/s": {"s": -1}, "1/s2": {"s": -2}, "1/m": {"m": -1}, "1/m2": {"m": -2},
    "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2}, "m/s3": {"m": 1, "s": -3},
    "rad/s": {"rad": 1, "s": -1}, "rad/s2": {"rad": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2}, "N.m/s": {"kg": 1, "m": 2, "s": -3}, "kg.m2": {"kg": 1, "m": 2},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1}, "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    # noise intensities of the estimator (controller/estimator.py): variance rates
    "m2/s3": {"m": 2, "s": -3}, "m2/s5": {"m": 2, "s": -5}, "m2/s7": {"m": 2, "s": -7},
}

TOOL_NAME = "wmr-asmc-cosim"          # the VendorAnnotations tool of our modelDescriptions
LIBPYTHON_ENV = "WMR_FMU_LIBPYTHON"    # fmu_src/status_shim.c: the libpython to load instead
DEFAULT_EXPERIMENT = (0.0, 40.0, 1e-3)  # start, stop, step (s)


class Description:
    """The per-variable details of an AdapterCore's modelDescription."""

    def _start_value(self, name: str, written: str) -> float:
        """The exact start value of a variable (the XML text the wrapper wrote is rounded)."""
        if name in self._par:
            return float(self._par[name])
        return float(written)

    def _typed_xml(self, typed: Element, name: str, is_real: bool, used: set) -> None:
        """Unit, exact start, min and max on a variable's typed XML element (both FMI versions)."""
        unit = self._units.get(name, "1")
        meta = self._meta.get(name, {})
        if is_real and unit in UNITS:
            typed.set("unit", unit)
            used.add(unit)
        if is_real and typed.get("start") is not None:
            # both wrappers write %.16g, which does not round-trip every double (pi/2)
            typed.set("start", repr(float(self._start_value(name, typed.get("start")))))
        if meta:
            lo, hi = closed_bounds(meta)
            if lo is not None:
                typed.set("min", _fmt(lo, not is_real))
            if hi is not None:
                typed.set("max", _fmt(hi, not is_real))


def unit_definitions(used) -> Element:
    """The UnitDefinitions element of the units in ``used`` (same schema in FMI 2.0 and 3.0)."""
    ud = Element("UnitDefinitions")
    for u in sorted(used):
        SubElement(SubElement(ud, "Unit", name=u), "BaseUnit", {k: str(v) for k, v in UNITS[u].items()})
    return ud


def declare_python(root: Element, py: Dict[str, str], fmi: int = 2) -> None:
    """Say which Python the FMU needs: in the description, and as a vendor annotation:
    FMI 2.0 ``VendorAnnotations/Tool`` before ModelVariables, FMI 3.0
    ``Annotations/Annotation`` last, as their schemas order them."""
    root.set("description", f"{root.get('description', '')}. Needs Python {py['version']} (built with "
                            f"{py['full_version']}): a Python host's own interpreter, or in any other "
                            f"host {py['soname']}, which the FMU loads itself (override: "
                            f"{LIBPYTHON_ENV})")
    python = {"version": py["version"], "builtWith": py["full_version"], "library": py["soname"],
              "libraryVariable": LIBPYTHON_ENV}
    if fmi == 2:
        va = Element("VendorAnnotations")
        SubElement(SubElement(va, "Tool", name=TOOL_NAME), "Python", python)
        pos = next(i for i, c in enumerate(list(root)) if c.tag == "ModelVariables")
        root.insert(pos, va)
    else:
        SubElement(SubElement(SubElement(root, "Annotations"), "Annotation", type=TOOL_NAME), "Python", python)


def closed_bounds(meta) -> Tuple:
    if meta.get("choices"):
        keys = sorted(meta["choices"])
        return keys[0], keys[-1]
    lo = meta.get("lo") if not meta.get("lo_open") else None
    hi = meta.get("hi") if not meta.get("hi_open") else None
    return lo, hi


def _fmt(v, integer: bool) -> str:
    return str(int(v)) if integer else repr(float(v))
