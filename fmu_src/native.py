"""Load the models' compiled modules (``python fmu_src/compile.py``) in place of their source.

A folder of compiled modules holds ``compiled.json``: the interpreter's extension suffix
they were built for, the package they were built under ("" for the host's ``plant`` and
``controller``, ``_wmr_<hash>`` inside an FMU), and for every module its file and the
SHA-256 of the source it was compiled from.  ``enable`` uses them only when all of them
match this interpreter and the sources beside them, and none of the modules was imported
yet; then it imports them all at once (a compiled module calls the other compiled ones
directly, so the set is used whole or not at all).  Anything else leaves the pure source,
and the returned note says why.  Standard library only: it is bundled into the FMUs.
"""
from __future__ import annotations

import hashlib
import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import json
import sys
from pathlib import Path
from typing import Dict, Tuple

MANIFEST = "compiled.json"
PURE_ENV = "WMR_MODELS"   # "pure": the host ignores compiled modules (cosim/__init__.py)

_status = "pure Python source (no compiled models enabled)"


def status() -> str:
    """What the last ``enable`` of this process decided, one line."""
    return _status


def source_digest(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


class _Finder(importlib.abc.MetaPathFinder):
    """Finds the listed modules (full dotted names) as extension modules in their files."""

    def __init__(self, files: Dict[str, Path]):
        self.files = files

    def find_spec(self, fullname, path=None, target=None):
        f = self.files.get(fullname)
        if f is None:
            return None
        loader = importlib.machinery.ExtensionFileLoader(fullname, str(f))
        return importlib.util.spec_from_file_location(fullname, str(f), loader=loader)


def _check(folder: Path, source_root: Path, package: str) -> Tuple[Dict[str, Path], str]:
    """The modules to load ({full name: file}, "") or ({}, why not)."""
    mf = folder / MANIFEST
    if not mf.is_file():
        return {}, f"no compiled models in {folder} (python fmu_src/compile.py builds them)"
    try:
        man = json.loads(mf.read_text())
        suffix, pkg, modules, shared = man["suffix"], man["package"], man["modules"], man["shared"]
    except (ValueError, KeyError, TypeError) as exc:
        return {}, f"{mf} is not a manifest of compiled models ({exc})"
    here = importlib.machinery.EXTENSION_SUFFIXES[0]
    if suffix != here:
        return {}, f"the compiled models are for {suffix}, this Python loads {here}"
    if pkg != package:
        return {}, f"the compiled models were built as package {pkg!r}, not {package!r}"
    prefix = f"{package}." if package else ""
    files = {shared: folder / man["shared_file"]}
    for name, entry in modules.items():
        src = Path(source_root, *name.split(".")).with_suffix(".py")
        if not src.is_file() or source_digest(src) != entry["sha256"]:
            return {}, (f"the compiled {name} is stale: {src} changed since it was compiled "
                        "(run python fmu_src/compile.py again)")
        files[prefix + name] = folder / entry["file"]
    missing = [str(f) for f in files.values() if not f.is_file()]
    if missing:
        return {}, f"compiled module files missing: {', '.join(missing)}"
    loaded = [n for n in files if n in sys.modules]
    if loaded:
        return {}, f"{', '.join(sorted(loaded))} already imported from source before the compiled models"
    return files, f"{man.get('compiler', 'compiled')}, {len(modules)} modules from {folder}"


def enable(folder, source_root, package: str = "") -> Tuple[bool, str]:
    """Use the compiled models of ``folder`` for the sources under ``source_root`` (the folder
    holding ``plant/`` and ``controller/``) if they match; (used, one-line note)."""
    global _status
    files, note = _check(Path(folder), Path(source_root), package)
    if not files:
        _status = f"pure Python source: {note}"
        return False, _status
    finder = _Finder(files)
    sys.meta_path.insert(0, finder)
    try:
        for name in files:
            importlib.import_module(name)
    except Exception as exc:    # noqa: BLE001 -- any failure to load leaves the pure source
        sys.meta_path.remove(finder)
        for name in files:
            sys.modules.pop(name, None)
        _status = f"pure Python source: the compiled models did not load ({type(exc).__name__}: {exc})"
        return False, _status
    _status = f"compiled models ({note})"
    return True, _status
