"""Build the FMUs: ``python fmu_src/build.py [--out build/fmus]``.

The SSP and cross-check files that run these FMUs are written by ``python cosim/build.py``
(``wmr-build``), which calls this module: the FMU build knows nothing of the master.

Writes WmrPlant.fmu, AsmcController.fmu and DosmController.fmu.  Each FMU bundles its
own copy of plant/, controller/ and fmu_src/adapters.py under a package named after a
hash of those sources (``_wmr_<hash>``), with the imports rewritten to it.  pythonfmu's
wrapper finds code through Python's module cache, so two FMUs built from different
sources, or a host that imported ``plant`` from a source tree, can never run each
other's code: equal module names mean byte-identical code.
"""
from __future__ import annotations

import argparse
import hashlib
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path
from typing import Optional

ROOT = Path(__file__).resolve().parent.parent

DEFAULT_OUT = ROOT / "build" / "fmus"
HASH_FILE = "source-hash.txt"
BUNDLED = ("plant", "controller")
PLANT_MODEL_ID = "WmrPlant"


def model_ids() -> tuple:
    """Every FMU the build makes: the plant, then each registered controller."""
    from controller import registry
    return (PLANT_MODEL_ID,) + tuple(c.model_id for c in registry.CONTROLLERS.values())
_IMPORT_RE = re.compile(r"^(\s*from\s+)(plant|controller|fmu_src)(\b)", re.M)
_BARE_IMPORT_RE = re.compile(r"^\s*import\s+(plant|controller|fmu_src)\b", re.M)


def source_files():
    """The files that go into every FMU, sorted."""
    files = []
    for pkg in BUNDLED:
        files += sorted((ROOT / pkg).glob("*.py"))
    files += [ROOT / "fmu_src" / "__init__.py", ROOT / "fmu_src" / "core.py", ROOT / "fmu_src" / "adapters.py"]
    return files


def source_hash() -> str:
    """Hash of the bundled sources and of this build script (10 hex digits)."""
    import pythonfmu
    h = hashlib.sha256(pythonfmu.__version__.encode())
    # the shim records the building Python: another interpreter makes other FMUs
    h.update(repr(sorted(python_facts().items())).encode())
    for f in source_files() + [ROOT / "fmu_src" / "status_shim.c", Path(__file__).resolve()]:
        h.update(str(f.relative_to(ROOT)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:10]


def _stage(dest: Path, pkg: str) -> Path:
    """Copy the bundled sources into dest/pkg with imports rewritten to pkg."""
    root = dest / pkg
    (root / "fmu_src").mkdir(parents=True)
    (root / "__init__.py").write_text('"""Model code bundled into the FMU by fmu_src/build.py."""\n')
    for f in source_files():
        rel = f.relative_to(ROOT)
        text = f.read_text()
        if _BARE_IMPORT_RE.search(text):
            raise RuntimeError(f"{rel}: use 'from {pkg}... import' style, bare imports cannot be rebased")
        out = root / rel
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(_IMPORT_RE.sub(lambda m: f"{m.group(1)}{pkg}.{m.group(2)}{m.group(3)}", text))
    return root


def libpython() -> Optional[Path]:
    """This interpreter's shared libpython (full path), or None when it was built without
    --enable-shared (then an FMU in a host without Python has to find one by searching)."""
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        return None
    libdir = sysconfig.get_config_var("LIBDIR")
    dirs = [libdir, sysconfig.get_config_var("LIBPL")]
    if libdir and sysconfig.get_config_var("MULTIARCH"):
        dirs.append(os.path.join(libdir, sysconfig.get_config_var("MULTIARCH")))
    names = [sysconfig.get_config_var("INSTSONAME"), sysconfig.get_config_var("LDLIBRARY")]
    for d in filter(None, dirs):
        for n in filter(None, names):
            if (Path(d) / n).is_file():
                return Path(d) / n
    return None


def python_facts() -> dict:
    """What the FMUs record of the Python that builds them: the minor version their code
    is built and tested with, its shared library and its home (sys.base_prefix)."""
    lib = libpython()
    return {"version": f"{sys.version_info[0]}.{sys.version_info[1]}",
            "full_version": sys.version.split()[0],
            "library": str(lib) if lib else "",
            "soname": lib.name if lib else f"libpython{sys.version_info[0]}.{sys.version_info[1]}.so.1.0",
            "home": sys.base_prefix}


def _c_string(text: str) -> str:
    """A C string literal of text (octal escapes for anything but plain printable ASCII)."""
    out = []
    for b in text.encode():
        c = chr(b)
        out.append(c if 32 <= b < 127 and c not in '"\\?' else f"\\{b:03o}")
    return '"' + "".join(out) + '"'


def compile_status_shim(dest: Path, python: Optional[dict] = None) -> Optional[Path]:
    """Compile fmu_src/status_shim.c into dest (Linux); None, with a warning, without a compiler.

    The building Python's version, library and home (``python``: other values, as
    python_facts() gives them) go in as WMR_PYTHON_VERSION, WMR_LIBPYTHON and
    WMR_PYTHONHOME: what the shim loads in a host without Python."""
    if not sys.platform.startswith("linux"):
        return None
    cc = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    if cc is None:
        print("warning: no C compiler: the FMUs keep pythonfmu's wrapper, which cannot report "
              "fmi2Error (see fmu_src/status_shim.c) and needs libpython preloaded outside Python",
              file=sys.stderr)
        return None
    py = python_facts() if python is None else python
    if not py["library"]:
        print(f"warning: {sys.executable} has no shared libpython (built without --enable-shared): "
              f"in a host without Python the FMUs will search for {py['soname']}", file=sys.stderr)
    facts = Path(dest) / "wmr_python.h"
    facts.write_text("/* the Python that built the FMUs: written by fmu_src/build.py */\n"
                     f"#define WMR_PYTHON_VERSION {_c_string(py['version'])}\n"
                     f"#define WMR_LIBPYTHON {_c_string(py['library'])}\n"
                     f"#define WMR_PYTHONHOME {_c_string(py['home'])}\n")
    out = Path(dest) / "status_shim.so"
    subprocess.run([cc, "-shared", "-fPIC", "-O2", "-Wall", "-fvisibility=hidden", "-include", str(facts),
                    "-o", str(out), str(ROOT / "fmu_src" / "status_shim.c"), "-ldl", "-lpthread"],
                   check=True)
    return out


def _install_shim(fmu: Path, model_id: str, shim: Path) -> None:
    """Make the shim the FMU's linux64 binary, with pythonfmu's wrapper renamed beside it."""
    lib = f"binaries/linux64/{model_id}.so"
    tmp = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == lib:
                zout.writestr(f"binaries/linux64/{model_id}_pythonfmu.so", data)
            else:
                zout.writestr(item, data)
        zout.write(shim, lib)
    tmp.replace(fmu)


def build(out_dir: Path = DEFAULT_OUT, names=None) -> dict:
    """Build the FMUs into out_dir; return {model identifier: path}."""
    from pythonfmu.builder import FmuBuilder

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    digest = source_hash()
    pkg = f"_wmr_{digest}"
    built = {}
    shim_dir = Path(tempfile.mkdtemp(prefix="wmr_shim_"))
    shim = compile_status_shim(shim_dir)
    py = python_facts()
    python_needed = {k: py[k] for k in ("version", "full_version", "soname")}
    for name in names or model_ids():
        with tempfile.TemporaryDirectory(prefix=f"build_{name}_") as tmp:
            tmp = Path(tmp)
            pkg_dir = _stage(tmp, pkg)
            script = tmp / f"{name.lower()}_{digest}.py"
            script.write_text(
                f'"""FMU entry point of {name}, generated by fmu_src/build.py."""\n'
                f"from {pkg}.fmu_src.adapters import ADAPTERS\n\n"
                f"Fmi2Slave = ADAPTERS[{name!r}]\n\n\n"
                f"# the wrapper looks for this literal pattern to find the slave class\n"
                f"class {name}(Fmi2Slave):\n"
                f'    """{name} FMU (sources {digest})."""\n\n'
                f"    PYTHON = {python_needed!r}\n\n"
                f"    # a function defined here keeps this script's globals alive: pythonfmu 0.7's\n"
                f"    # wrapper only borrows them, and a second instance crashed without it\n"
                f"    def __init__(self, **kwargs):\n"
                f"        super().__init__(**kwargs)\n")
            path = FmuBuilder.build_FMU(
                script, dest=out_dir / f"{name}.fmu", project_files=[pkg_dir],
                needsExecutionTool=False, canGetAndSetFMUstate=True, canSerializeFMUstate=True,
                canHandleVariableCommunicationStepSize=True)
            built[name] = Path(path)
            if shim is not None:
                _install_shim(built[name], name, shim)
        for mod in [m for m in sys.modules if m == pkg or m.startswith(pkg + ".") or m.endswith(digest)]:
            del sys.modules[mod]
    shutil.rmtree(shim_dir, ignore_errors=True)
    (out_dir / HASH_FILE).write_text(digest + "\n")
    return built


def fmus_up_to_date(out_dir: Path = DEFAULT_OUT) -> bool:
    out_dir = Path(out_dir)
    hf = out_dir / HASH_FILE
    if not hf.exists() or hf.read_text().strip() != source_hash():
        return False
    return all((out_dir / f"{n}.fmu").is_file() for n in model_ids())


def ensure_fmus(out_dir: Path = DEFAULT_OUT, quiet: bool = False) -> dict:
    """Build the FMUs in a child process when missing or built from other sources.

    A child process keeps the bundled package out of this interpreter's module cache.
    """
    out_dir = Path(out_dir)
    if not fmus_up_to_date(out_dir):
        if not quiet:
            print(f"building FMUs into {out_dir} ...", file=sys.stderr)
        subprocess.run([sys.executable, "-m", "fmu_src.build", "--out", str(out_dir)],
                       check=True, stdout=subprocess.DEVNULL if quiet else None)
    return {n: out_dir / f"{n}.fmu" for n in model_ids()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder (default build/fmus)")
    ap.add_argument("--only", choices=sorted(model_ids()), action="append", help="build only this FMU")
    args = ap.parse_args(argv)
    for name, path in build(args.out, args.only).items():
        print(f"{name}: {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
