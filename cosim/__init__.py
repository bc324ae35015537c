"""The co-simulation host.  Importing it loads the compiled models (``python fmu_src/compile.py``,
build/compiled/, or the folder in ``WMR_COMPILED``) in place of plant/ and controller/'s source
while they match that source; ``WMR_MODELS=pure`` keeps the source.  ``cosim.MODELS`` says which (fmu_src/native.py);
``MODELS_NOTE`` is it when compiled models exist but were not used (stale, other Python), else None."""
from __future__ import annotations

import os
from pathlib import Path

from fmu_src import native

_ROOT = Path(__file__).resolve().parent.parent
if os.environ.get(native.PURE_ENV, "") == "pure":
    MODELS = f"pure Python source ({native.PURE_ENV}=pure)"
else:
    MODELS = native.enable(os.environ.get("WMR_COMPILED") or _ROOT / "build" / "compiled", _ROOT)[1]
MODELS_NOTE = MODELS if MODELS.startswith("pure") and "(" + native.PURE_ENV not in MODELS \
    and "no compiled models in" not in MODELS else None
