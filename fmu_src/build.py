"""Build the FMUs: ``python fmu_src/build.py [--out build/fmus] [--fmi 2|3]``.

The SSP and cross-check files that run these FMUs are written by ``python cosim/build.py``
(``wmr-build``), which calls this module: the FMU build knows nothing of the master.

Writes WmrPlant.fmu, MujocoPlant.fmu (docs/mujoco.md), AsmcController.fmu, DosmController.fmu and ReferenceGenerator.fmu twice: as FMI 2.0
co-simulation FMUs (pythonfmu) into ``build/fmus/`` and as FMI 3.0 ones (pythonfmu3) into
``build/fmus3/`` (the folder beside ``--out`` with a "3" appended; skipped with a message
when pythonfmu3 is not installed), one per FMU kind of fmu_src/cores/ (CORES).  Each
FMU bundles its own copy of plant/, controller/ and fmu_src/ but for the modules that run
at build time (BUILD_ONLY) and the other FMI version's glue, under a package named after
a hash of those sources (``_wmr_<hash>``, ``_wmr3_<hash>``), with the imports rewritten to it.  The
wrappers find code through Python's module cache, so two FMUs built from different
sources, or a host that imported ``plant`` from a source tree, can never run each
other's code: equal module names mean byte-identical code.

``--compiled`` (opt-in) also compiles the bundled copy of the models with mypyc, under its
bundled name (fmu_src/compile.py), and puts the compiled modules for this platform and
Python into ``resources/<package>/_compiled/`` of each FMU; the bundled package's
``__init__`` loads them when they match (fmu_src/native.py) and logs, through the FMI logger
at instantiate, which models run.  Where they cannot load (another Python, another platform)
the FMU runs its source.  The package name of a compiled build differs from the pure one's.
"""
from __future__ import annotations

import argparse
import hashlib
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from fmu_src.shim import HEADERS, SHIMS, compile_status_shim, install_shim, python_facts

ROOT = Path(__file__).resolve().parent.parent

DEFAULT_OUT = ROOT / "build" / "fmus"
HASH_FILE = "source-hash.txt"
BUNDLED = ("plant", "controller")
PLANT_MODEL_ID = "WmrPlant"
REFERENCE_MODEL_ID = "ReferenceGenerator"
MUJOCO_MODEL_ID = "MujocoPlant"
FMI_VERSIONS = (2, 3)


@dataclass(frozen=True)
class Flavour:
    """What differs between the FMI 2.0 and FMI 3.0 builds."""

    fmi: int
    glue: str            # the module of fmu_src/ with the adapter classes
    prefix: str          # of the bundled package's name
    slave: str           # the base class name the wrapper looks for in the entry script
    platform: str        # binaries/<platform>/ of the Linux binary
    wrapper: str         # the Python package that builds the FMU and provides its wrapper


FLAVOURS = {2: Flavour(2, "adapters", "_wmr_", "Fmi2Slave", "linux64", "pythonfmu"),
            3: Flavour(3, "adapters3", "_wmr3_", "Fmi3Slave", "x86_64-linux", "pythonfmu3")}
# modules of fmu_src/ that run at build time only; every other one (and the sub-packages:
# fmu_src/cores/) goes into the FMUs, but only the glue of the FMU's own FMI version
BUILD_ONLY = ("build.py", "compile.py", "shim.py")


class Fmi3Unavailable(RuntimeError):
    """The FMI 3.0 build needs pythonfmu3, which is not installed."""


def default_out(fmi: int = 2, out: Path = DEFAULT_OUT) -> Path:
    """The FMU folder of an FMI version: ``out`` for 2.0, the folder beside it with "3" for 3.0."""
    out = Path(out)
    return out if fmi == 2 else out.with_name(out.name + "3")


def model_ids() -> tuple:
    """Every FMU the build makes, in the order of fmu_src/cores/ CORES: the plant, each
    registered controller, the reference generator."""
    from fmu_src.cores import CORES
    return tuple(CORES)


_IMPORT_RE = re.compile(r"^(\s*from\s+)(plant|controller|fmu_src)(\b)", re.M)
_BARE_IMPORT_RE = re.compile(r"^\s*import\s+(plant|controller|fmu_src)\b", re.M)


def source_files(fmi: int = 2):
    """The files that go into every FMU of an FMI version, sorted."""
    files = []
    for pkg in BUNDLED:
        files += sorted((ROOT / pkg).rglob("*.py"))   # sub-packages too (controller/paths/)
    other_glue = {f"{fl.glue}.py" for fl in FLAVOURS.values() if fl.fmi != fmi}
    files += sorted(f for f in (ROOT / "fmu_src").rglob("*.py")
                    if f.parent != ROOT / "fmu_src" or (f.name not in BUILD_ONLY and f.name not in other_glue))
    return files


def wrapper(fmi: int):
    """The wrapper package of an FMI version (pythonfmu, pythonfmu3), or Fmi3Unavailable."""
    import importlib
    name = FLAVOURS[fmi].wrapper
    if fmi == 2:
        return importlib.import_module(name)   # a dependency of the project
    try:
        return importlib.import_module(name)
    except ImportError:
        raise Fmi3Unavailable(f"the FMI 3.0 FMUs are built with {name}, which is not installed "
                              f"(pip install {name}, or pip install -e '.[test]')") from None


def source_hash(fmi: int = 2, compiled: bool = False) -> str:
    """Hash of the bundled sources, the shim and the build scripts (10 hex digits); a
    compiled build (and the compiler script) hashes differently."""
    fl = FLAVOURS[fmi]
    h = hashlib.sha256(f"{fl.wrapper} {wrapper(fmi).__version__}".encode())
    if compiled:
        from fmu_src.compile import mypyc_version
        h.update(f"compiled mypyc {mypyc_version()}".encode())
        h.update((ROOT / "fmu_src" / "compile.py").read_bytes())
    # the shim records the building Python: another interpreter makes other FMUs
    h.update(repr(sorted(python_facts().items())).encode())
    shim = [ROOT / "fmu_src" / n for n in (SHIMS[fmi],) + HEADERS]
    for f in source_files(fmi) + shim + [p for p, _ in _resources()] + [Path(__file__).resolve(),
                                                                        ROOT / "fmu_src" / "shim.py"]:
        h.update(str(f.relative_to(ROOT)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:10]


COMPILED_DIR = "_compiled"
_COMPILED_INIT = '''"""Model code bundled into the FMU by fmu_src/build.py, with its compiled modules."""
from pathlib import Path as _Path

from {pkg}.fmu_src import native as _native

# the compiled models when they load here, else the source; the FMU logs which at instantiate
MODELS = _native.enable(_Path(__file__).parent / "{dir}", _Path(__file__).parent, __name__)[1]
'''


def _stage(dest: Path, pkg: str, fmi: int, compiled: bool = False) -> Path:
    """Copy the bundled sources into dest/pkg with imports rewritten to pkg."""
    root = dest / pkg
    (root / "fmu_src").mkdir(parents=True)
    (root / "__init__.py").write_text(_COMPILED_INIT.format(pkg=pkg, dir=COMPILED_DIR) if compiled else
                                      '"""Model code bundled into the FMU by fmu_src/build.py."""\n')
    for f in source_files(fmi):
        rel = f.relative_to(ROOT)
        text = f.read_text()
        if _BARE_IMPORT_RE.search(text):
            raise RuntimeError(f"{rel}: use 'from {pkg}... import' style, bare imports cannot be rebased")
        out = root / rel
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(_IMPORT_RE.sub(lambda m: f"{m.group(1)}{pkg}.{m.group(2)}{m.group(3)}", text))
    return root


def _resources(name: Optional[str] = None) -> tuple:
    """(file, name in the FMU) of the data files of one FMU kind's core (its RESOURCES: the
    MuJoCo plant's MJCF), or of every kind."""
    from fmu_src.cores import CORES
    cores = [CORES[name]] if name is not None else list(CORES.values())
    return tuple(item for c in cores for item in getattr(c, "RESOURCES", ()))


def _add_resources(fmu: Path, files) -> None:
    with zipfile.ZipFile(fmu, "a", zipfile.ZIP_DEFLATED) as z:
        for f, arcname in files:
            z.write(f, arcname)


def _add_compiled(fmu: Path, pkg: str, compiled: Path) -> None:
    """Add the compiled modules (fmu_src/compile.py output for pkg) under resources/pkg/_compiled/."""
    with zipfile.ZipFile(fmu, "a", zipfile.ZIP_DEFLATED) as z:
        for f in sorted(compiled.rglob("*")):
            if f.is_file():
                z.write(f, f"resources/{pkg}/{COMPILED_DIR}/{f.relative_to(compiled).as_posix()}")


def _add_bytecode(fmu: Path) -> None:
    """Add this Python's bytecode of every module in the FMU's resources, as checked-hash .pyc.

    The master extracts an FMU afresh for every run, so without it each instantiate
    compiles every bundled module from source again (0.1-0.2 s per FMU).  A checked-hash
    .pyc is used only while its source hashes the same; another Python version ignores it
    (the magic number differs) and compiles the source, as before.
    """
    import py_compile
    tmp = fmu.with_suffix(".tmp")
    with tempfile.TemporaryDirectory(prefix="wmr_pyc_") as work, zipfile.ZipFile(fmu) as zin, \
            zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            zout.writestr(item, data)
            name = item.filename
            if not (name.startswith("resources/") and name.endswith(".py")):
                continue
            src = Path(work) / name
            # where an importer looks beside the source: not importlib.util.cache_from_source,
            # which answers under PYTHONPYCACHEPREFIX when that is set
            pyc = src.parent / "__pycache__" / f"{src.stem}.{sys.implementation.cache_tag}.pyc"
            key = (name, hashlib.sha256(data).digest())
            if key not in _PYC:
                src.parent.mkdir(parents=True, exist_ok=True)
                src.write_bytes(data)
                # dfile: tracebacks name the file inside the FMU, not this temporary copy
                py_compile.compile(str(src), cfile=str(pyc), dfile=name, doraise=True,
                                   invalidation_mode=py_compile.PycInvalidationMode.CHECKED_HASH)
                _PYC[key] = pyc.read_bytes()
            zout.writestr(pyc.relative_to(work).as_posix(), _PYC[key])
    tmp.replace(fmu)


# .pyc bytes by (path in the FMU, source digest): every FMU of a build bundles the same
# package under the same name, so its modules compile once per build, not once per FMU
# (a checked-hash .pyc holds no time stamp and is checked against its source's hash)
_PYC: dict = {}


def _entry_script(name: str, pkg: str, digest: str, fl: Flavour, python_needed: dict) -> str:
    return (f'"""FMU entry point of {name}, generated by fmu_src/build.py."""\n'
            f"from {pkg}.fmu_src.{fl.glue} import ADAPTERS\n\n"
            f"{fl.slave} = ADAPTERS[{name!r}]\n\n\n"
            f"# the wrapper looks for this literal pattern to find the slave class\n"
            f"class {name}({fl.slave}):\n"
            f'    """{name} FMU (sources {digest})."""\n\n'
            f"    PYTHON = {python_needed!r}\n\n"
            f"    # a function defined here keeps this script's globals alive: pythonfmu 0.7's\n"
            f"    # wrapper only borrows them, and a second instance crashed without it\n"
            f"    def __init__(self, **kwargs):\n"
            f"        super().__init__(**kwargs)\n")


def build(out_dir: Optional[Path] = None, names=None, fmi: int = 2, compiled: bool = False) -> dict:
    """Build the FMUs of an FMI version into out_dir; return {model identifier: path}.

    ``compiled``: with the bundled models compiled by mypyc (CompileError without it).
    FMI 3.0 without pythonfmu3 installed: Fmi3Unavailable, saying how to install it."""
    fl = FLAVOURS[fmi]
    wrapper(fmi)
    if fmi == 2:
        from pythonfmu.builder import FmuBuilder
        options = dict(canGetAndSetFMUstate=True, canSerializeFMUstate=True)
    else:
        from pythonfmu3.builder import FmuBuilder
        options = dict(canGetAndSetFMUState=True, canSerializeFMUState=True)

    out_dir = Path(out_dir) if out_dir is not None else default_out(fmi)
    out_dir.mkdir(parents=True, exist_ok=True)
    digest = source_hash(fmi, compiled)
    pkg = f"{fl.prefix}{digest}"
    built = {}
    shim_dir = Path(tempfile.mkdtemp(prefix="wmr_shim_"))
    native_dir = None
    if compiled:
        from fmu_src.compile import compile_tree
        native_dir = shim_dir / "compiled"
        compile_tree(_stage(shim_dir / "stage", pkg, fmi, compiled=True).parent, native_dir, package=pkg)
    shim = compile_status_shim(shim_dir, fmi=fmi)
    py = python_facts()
    python_needed = {k: py[k] for k in ("version", "full_version", "soname")}
    for name in names or model_ids():
        with tempfile.TemporaryDirectory(prefix=f"build_{name}_") as tmp:
            tmp = Path(tmp)
            pkg_dir = _stage(tmp, pkg, fmi, compiled)
            script = tmp / f"{name.lower()}_{digest}.py"
            script.write_text(_entry_script(name, pkg, digest, fl, python_needed))
            dest = out_dir / f"{name}.fmu" if fmi == 2 else out_dir  # pythonfmu3 takes the folder
            path = FmuBuilder.build_FMU(script, dest=dest, project_files=[pkg_dir], needsExecutionTool=False,
                                        canHandleVariableCommunicationStepSize=True, **options)
            built[name] = Path(path)
            if shim is not None:
                install_shim(built[name], name, shim, fl.platform)
            if native_dir is not None:
                _add_compiled(built[name], pkg, native_dir)
            _add_resources(built[name], _resources(name))
            _add_bytecode(built[name])
        for mod in [m for m in sys.modules if m == pkg or m.startswith(pkg + ".") or m.endswith(digest)]:
            del sys.modules[mod]
    shutil.rmtree(shim_dir, ignore_errors=True)
    (out_dir / HASH_FILE).write_text(digest + "\n")
    return built


def fmus_up_to_date(out_dir: Optional[Path] = None, fmi: int = 2) -> bool:
    out_dir = Path(out_dir) if out_dir is not None else default_out(fmi)
    hf = out_dir / HASH_FILE
    if not hf.exists():
        return False
    # FMUs of a --compiled build of the same sources are up to date too; its hash (which
    # hashes every source again and imports mypyc) only when the pure one does not match
    built = hf.read_text().strip()
    if built != source_hash(fmi) and built != _compiled_hash(fmi):
        return False
    return all((out_dir / f"{n}.fmu").is_file() for n in model_ids())


def _compiled_hash(fmi: int) -> Optional[str]:
    from fmu_src.compile import mypyc_version
    return source_hash(fmi, compiled=True) if mypyc_version() else None


def ensure_fmus(out_dir: Optional[Path] = None, quiet: bool = False, fmi: int = 2) -> dict:
    """Build the FMUs of an FMI version in a child process when missing or built from
    other sources.  A child process keeps the bundled package out of this interpreter's
    module cache.  FMI 3.0 without pythonfmu3: Fmi3Unavailable."""
    out_dir = Path(out_dir) if out_dir is not None else default_out(fmi)
    if not fmus_up_to_date(out_dir, fmi):
        if not quiet:
            print(f"building FMI {fmi}.0 FMUs into {out_dir} ...", file=sys.stderr)
        flag = "--out" if fmi == 2 else "--out3"
        subprocess.run([sys.executable, "-m", "fmu_src.build", "--fmi", str(fmi), flag, str(out_dir)],
                       check=True, stdout=subprocess.DEVNULL if quiet else None)
    return {n: out_dir / f"{n}.fmu" for n in model_ids()}


def build_all(out: Path = DEFAULT_OUT, out3: Optional[Path] = None, versions=FMI_VERSIONS, names=None,
              report=print, compiled: bool = False) -> dict:
    """Build every FMI version asked for: {fmi: {model identifier: path}}.  FMI 3.0 is
    skipped with a message when pythonfmu3 is missing, unless it was the only one asked."""
    done = {}
    for fmi in versions:
        try:
            done[fmi] = build(out if fmi == 2 else (out3 or default_out(3, out)), names, fmi, compiled)
        except Fmi3Unavailable as exc:
            if tuple(versions) == (3,):
                raise
            report(f"FMI 3.0 skipped: {exc}")
    return done


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="FMI 2.0 output folder (default build/fmus)")
    ap.add_argument("--out3", type=Path, default=None,
                    help="FMI 3.0 output folder (default: beside --out, with 3 appended: build/fmus3)")
    ap.add_argument("--fmi", type=int, choices=FMI_VERSIONS, action="append",
                    help="build only this FMI version (default: both; 3.0 only if pythonfmu3 is installed)")
    ap.add_argument("--only", choices=sorted(model_ids()), action="append", help="build only this FMU")
    ap.add_argument("--compiled", action="store_true",
                    help="also bundle the models compiled by mypyc for this Python (fmu_src/compile.py)")
    args = ap.parse_args(argv)
    from fmu_src.compile import CompileError
    try:
        done = build_all(args.out, args.out3, tuple(args.fmi or FMI_VERSIONS), args.only,
                         report=lambda m: print(m, file=sys.stderr), compiled=args.compiled)
    except (Fmi3Unavailable, CompileError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for fmi, built in done.items():
        for name, path in built.items():
            print(f"{name} (FMI {fmi}.0): {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
