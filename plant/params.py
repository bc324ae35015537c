"""Parameter declarations shared by every model: one frozen dataclass per model.

Each field is declared once with :func:`param`, which records its unit, a one-line
meaning and its allowed range.  FMU variables, CLI options and the docs are all
generated from these declarations (see ``fmu_src/build.py`` and
``cosim/scenarios/``), so a parameter is never described twice.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any, Dict, Iterator, Optional, Tuple, TypeVar

_C = TypeVar("_C")


def interpreted(cls: _C) -> _C:
    """Keep a class a plain Python class when its module is compiled (fmu_src/compile.py).

    mypyc makes a native class of every class whose only decorators are its own or
    dataclass; any other decorator keeps the class interpreted.  The parameter dataclasses
    need that: they are frozen dataclasses over the uncompiled Params, which a native class
    cannot be.  Uncompiled, it does nothing.
    """
    return cls


def param(default, unit: str, doc: str, *, lo: Optional[float] = None,
          hi: Optional[float] = None, lo_open: bool = False, hi_open: bool = False,
          choices: Optional[Dict[int, str]] = None, integer: bool = False):
    """Declare a model parameter.

    ``lo``/``hi`` bound the value (open bounds exclude the limit); ``choices``
    makes it an integer selector whose keys are the allowed values; ``integer``
    makes it an integer count within the bounds.
    """
    meta = {"unit": unit, "doc": doc, "lo": lo, "hi": hi, "lo_open": lo_open,
            "hi_open": hi_open, "choices": choices, "integer": integer or bool(choices)}
    return field(default=default, metadata=meta)


def allowed_range(meta: Dict[str, Any]) -> str:
    """Human-readable allowed range of a parameter, for error messages."""
    if meta.get("choices"):
        return "one of " + ", ".join(f"{k} ({v})" for k, v in meta["choices"].items())
    lo, hi = meta.get("lo"), meta.get("hi")
    left = "(" if meta.get("lo_open") or lo is None else "["
    right = ")" if meta.get("hi_open") or hi is None else "]"
    lo_s = "-inf" if lo is None else repr(lo)
    hi_s = "inf" if hi is None else repr(hi)
    what = "an integer" if meta.get("integer") else "a finite number"
    return f"{what} in {left}{lo_s}, {hi_s}{right}"


def check_value(name: str, value: Any, meta: Dict[str, Any]) -> Optional[str]:
    """Return an error message if ``value`` is not allowed for the field, else None."""
    choices = meta.get("choices")
    if choices:
        if isinstance(value, bool) or not isinstance(value, int) or value not in choices:
            return f"{name} = {value!r} is not allowed: must be {allowed_range(meta)}"
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"{name} = {value!r} is not a number: must be {allowed_range(meta)}"
    if meta.get("integer") and not isinstance(value, int):
        return f"{name} = {value!r} is not an integer: must be {allowed_range(meta)}"
    try:
        v = float(value)
    except OverflowError:          # an int beyond the double range
        return f"{name} = {value!r} is out of range: must be {allowed_range(meta)}"
    lo, hi = meta.get("lo"), meta.get("hi")
    bad = not math.isfinite(v)
    if lo is not None:
        bad = bad or (v <= lo if meta.get("lo_open") else v < lo)
    if hi is not None:
        bad = bad or (v >= hi if meta.get("hi_open") else v > hi)
    if bad:
        return f"{name} = {value!r} is out of range: must be {allowed_range(meta)}"
    return None


_FIELDS: Dict[type, Tuple[Tuple[str, Any], ...]] = {}


def _checked_fields(cls) -> Tuple[Tuple[str, Any], ...]:
    """(name, metadata) of every field of a Params class, listed once per class: a study
    builds a parameter set per case, and dataclasses.fields() is most of that cost."""
    got = _FIELDS.get(cls)
    if got is None:
        got = _FIELDS[cls] = tuple((f.name, f.metadata) for f in fields(cls))
    return got


@dataclass(frozen=True)
class Params:
    """Base of every parameter set: validates each field on construction."""

    def __post_init__(self):
        for name, meta in _checked_fields(type(self)):
            value = getattr(self, name)
            msg = check_value(name, value, meta)
            if msg:
                raise ValueError(f"{type(self).__name__}: {msg}")
            if not meta.get("integer") and isinstance(value, int):
                # store ints given for real fields as floats so FMI Real round-trips exactly
                object.__setattr__(self, name, float(value))
        self.check()

    def check(self) -> None:
        """Cross-field checks; subclasses extend and raise ValueError."""

    @classmethod
    def describe(cls) -> Iterator[Tuple[str, Any, Dict[str, Any]]]:
        """Yield (name, default, metadata) for every field, in declaration order."""
        for f in fields(cls):
            yield f.name, f.default, dict(f.metadata)

    @classmethod
    def from_dict(cls, values: Dict[str, Any]):
        """Build from a mapping; unknown names raise ValueError listing the close ones."""
        known = {f.name for f in fields(cls)}
        unknown = [k for k in values if k not in known]
        if unknown:
            import difflib
            hints = []
            for k in unknown:
                close = difflib.get_close_matches(k, sorted(known), n=3)
                hints.append(f"{k!r}" + (f" (did you mean {', '.join(close)}?)" if close else ""))
            raise ValueError(f"{cls.__name__}: unknown parameter {', '.join(hints)}")
        return cls(**values)

    def replace(self, **changes):
        return replace(self, **changes)

    def as_dict(self) -> Dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}
