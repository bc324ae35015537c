"""Compile the models with mypyc: ``python fmu_src/compile.py [--out build/compiled]``.

Optional.  The modules that run every step (``COMPILED``) are compiled from their one source,
unchanged: their type annotations make mypyc keep the floats as C doubles.  The host
(cosim/__init__.py) then loads them in place of the source while they match it
(fmu_src/native.py checks each source's hash); ``WMR_MODELS=pure`` keeps the source.
``python fmu_src/build.py --compiled`` compiles the copy bundled into each FMU under its own
package name.  Needs mypyc (``pip install -e ".[compile]"``: mypy) and a C compiler; without them nothing
changes and the models run from source.

Floats: the generated C is built with ``-ffp-contract=off`` (no fused multiply-add, whatever
the compiler's target), so every operation rounds as CPython's does and the compiled models
give the same floats, bit for bit (tests/test_compiled.py).
"""
from __future__ import annotations

import argparse
import importlib.machinery
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Optional, Sequence

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_OUT = ROOT / "build" / "compiled"

# The code that runs every step, with what it calls.  Every module with a class derived from a
# compiled one is compiled too: mypyc takes the subclasses it compiled for the only ones (a law
# module added to controller/ goes here).  plant/params.py, the registry and the paths stay
# interpreted.
COMPILED = ("plant.robot", "plant.disturbances", "plant.body", "plant.actuators", "plant.sensors", "plant.outputs",
            "plant.tyre", "plant.tyre_body", "plant.tyre_plant", "plant.wmr",
            "controller.common", "controller.reference", "controller.traction",
            "controller.estimator", "controller.asmc_params", "controller.asmc_model", "controller.asmc_state",
            "controller.asmc_observer", "controller.asmc_torque", "controller.asmc_kalman", "controller.asmc_traction",
            "controller.asmc", "controller.asmc_lab", "controller.kanayama", "controller.dosm", "controller.ctpid")

_SETUP = """
import sys
from setuptools import setup
from mypyc.build import mypycify
setup(name="wmr_models", ext_modules=mypycify(sys.argv[1:], opt_level="3", debug_level="0"),
      script_args=["build_ext", "--inplace"])
"""


class CompileError(RuntimeError):
    """mypyc or the C compiler is missing, or the compile failed."""


def mypyc_version() -> Optional[str]:
    try:
        from mypy.version import __version__
        import mypyc  # noqa: F401
    except ImportError:
        return None
    return __version__


def compile_tree(tree: Path, out: Path, package: str = "", modules: Sequence[str] = COMPILED,
                 quiet: bool = True) -> Path:
    """Compile ``modules`` (names under ``package``) of the source tree ``tree`` (the folder
    holding ``package``, or ``plant/`` and ``controller/`` when package is "") into ``out``,
    with the manifest fmu_src/native.py reads.  CompileError when it cannot."""
    version = mypyc_version()
    if version is None:
        raise CompileError("mypyc is not installed (pip install -e \".[compile]\", or pip install mypy): "
                           "the models stay pure Python")
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None and shutil.which("gcc") is None:
        raise CompileError("no C compiler (cc): the models stay pure Python")
    tree, out = Path(tree), Path(out)
    prefix = f"{package}." if package else ""
    with tempfile.TemporaryDirectory(prefix="wmr_mypyc_") as work:
        work = Path(work)
        tops = {(prefix + m).split(".")[0] for m in modules}
        for top in tops:
            shutil.copytree(tree / top, work / top, ignore=shutil.ignore_patterns("__pycache__", "*.so"))
        files = [str(Path(*(prefix + m).split(".")).with_suffix(".py")) for m in modules]
        env = dict(os.environ)
        # no fused multiply-add: each * and + rounds on its own, as in CPython
        env["CFLAGS"] = (env.get("CFLAGS", "") + " -ffp-contract=off").strip()
        env.pop("PYTHONPATH", None)
        proc = subprocess.run([sys.executable, "-c", _SETUP, *files], cwd=work, env=env,
                              capture_output=True, text=True)
        if proc.returncode != 0:
            tail = "\n".join((proc.stdout + proc.stderr).strip().splitlines()[-30:])
            raise CompileError(f"mypyc failed: the models stay pure Python\n{tail}")
        if not quiet:
            print(proc.stdout)
        suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
        shared = [p for p in work.glob(f"*__mypyc{suffix}")]
        if len(shared) != 1:
            raise CompileError(f"mypyc made {len(shared)} shared libraries in {work}, expected one")
        if out.exists():
            shutil.rmtree(out)
        out.mkdir(parents=True)
        shutil.copy2(shared[0], out / shared[0].name)
        from fmu_src.native import MANIFEST, source_digest
        entries = {}
        for m, f in zip(modules, files):
            so = Path(f).with_suffix("").with_suffix(suffix)
            (out / so).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(work / so, out / so)
            entries[m] = {"file": str(so.as_posix()), "sha256": source_digest(work / f)}
        manifest = {"compiler": f"mypyc {version}", "suffix": suffix, "package": package,
                    "shared": shared[0].name[:-len(suffix)], "shared_file": shared[0].name,
                    "cflags": env["CFLAGS"], "modules": entries}
        (out / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder (default build/compiled)")
    ap.add_argument("-v", "--verbose", action="store_true", help="show mypyc's output")
    args = ap.parse_args(argv)
    try:
        out = compile_tree(ROOT, args.out, quiet=not args.verbose)
    except CompileError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(f"compiled {len(COMPILED)} modules into {out}")
    return 0


if __name__ == "__main__":
    if __package__ in (None, ""):
        sys.path.insert(0, str(ROOT))
    raise SystemExit(main())
