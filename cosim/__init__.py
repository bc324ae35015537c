"""The co-simulation host.  Importing it loads the compiled models (``python fmu_src/compile.py``,
build/compiled/, or the folder in ``WMR_COMPILED``) in place of plant/ and controller/'s source
while they match that source; ``WMR_MODELS=pure`` keeps the source.  ``cosim.MODELS`` says which (fmu_src/native.py);
``MODELS_NOTE`` is it when compiled models exist but were not used (stale, other Python), else None."""
from __future__ import annotations

import os
from pathlib import Path

from fmu_src import native

_ROOT = Path(__file__).resolve().parent.parent
_FOLDER = Path(os.environ.get("WMR_COMPILED") or _ROOT / "build" / "compiled")
_PURE = os.environ.get(native.PURE_ENV, "") == "pure"
if _PURE:
    _USED, MODELS = False, f"pure Python source ({native.PURE_ENV}=pure)"
else:
    _USED, MODELS = native.enable(_FOLDER, _ROOT)
# worth a line on every run: compiled models are there but the source runs
MODELS_NOTE = MODELS if not (_USED or _PURE) and (_FOLDER / native.MANIFEST).is_file() else None
