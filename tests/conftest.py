"""Session fixtures shared by every test that needs built FMUs.

The FMUs are built once per test session, in a child process (as a user's build runs:
the bundled ``_wmr_<hash>`` package never enters this interpreter's module cache), into a
temporary folder: ``<tmp>/fmus/{WmrPlant,AsmcController,DosmController}.fmu`` (FMI 2.0) and
``<tmp>/fmus3/`` (the same as FMI 3.0, pythonfmu3), with the SSP (``<tmp>/WmrClosedLoop.ssp``)
and the FMI cross-check files (``<tmp>/cross-check``) beside them.  No test writes into the
checkout's ``build/``.

Under pytest-xdist (the README's test command runs ``-n auto``) the workers share one build:
the first to need it builds under a lock in the run's common temporary folder, the others
wait for it and reuse it.
"""
from __future__ import annotations

import fcntl
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Dict

import pytest

# the suite tests the models' source even where build/compiled/ exists (fmu_src/compile.py):
# tests/test_compiled.py compares the compiled models with it, in child processes
os.environ.setdefault("WMR_MODELS", "pure")

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Built:
    root: Path                 # the session's build folder
    fmus: Path                 # folder of the .fmu files
    files: Dict[str, Path]     # model identifier -> .fmu
    ssp: Path                  # WmrClosedLoop.ssp
    cross_check: Path          # FMI cross-check tree
    fmus3: Path                # folder of the FMI 3.0 .fmu files (empty without pythonfmu3)


@pytest.fixture(scope="session")
def built(tmp_path_factory, worker_id) -> Built:
    """FMUs, SSP and cross-check files, built once per test run by the build command."""
    # every xdist worker's basetemp is a child of one folder of the run; without xdist
    # worker_id is "master" and the session's own basetemp is used
    shared = tmp_path_factory.getbasetemp() if worker_id == "master" else tmp_path_factory.getbasetemp().parent
    root = shared / "shared-build"
    fmu_dir = root / "fmus"
    with open(shared / "shared-build.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)         # released when the file closes
        done = root / "done"
        if not done.exists():
            proc = subprocess.run([sys.executable, "-m", "cosim.build", "--out", str(fmu_dir)],
                                  cwd=ROOT, capture_output=True, text=True, timeout=600)
            assert proc.returncode == 0, f"the FMU build failed:\n{proc.stdout}\n{proc.stderr}"
            done.write_text("ok")
    files = {p.stem: p for p in sorted(fmu_dir.glob("*.fmu"))}
    return Built(root, fmu_dir, files, root / "WmrClosedLoop.ssp", root / "cross-check", root / "fmus3")


@pytest.fixture(scope="session")
def fmu_dir(built) -> Path:
    """The folder holding the session's FMUs (what ``--fmu-dir`` takes)."""
    return built.fmus


@pytest.fixture(scope="session")
def fmu_files(built) -> Dict[str, Path]:
    """{model identifier: .fmu path} of the session's FMUs."""
    return dict(built.files)


RUN_PY = [sys.executable, str(ROOT / "cosim" / "run.py"), "--no-progress"]


@pytest.fixture(scope="session")
def run_py(fmu_dir):
    """``python cosim/run.py`` as a user runs it, on the session's FMUs.

    ``run_py(*args)`` returns the CompletedProcess; ``run_py.popen(*args)`` the Popen.  A
    ``--fmu-dir`` among the args replaces the session's (argparse keeps the last one).
    """
    base = RUN_PY + ["--fmu-dir", str(fmu_dir)]

    def run(*args, timeout=600, cwd=ROOT):
        return subprocess.run(base + [str(a) for a in args], capture_output=True, text=True,
                              cwd=cwd, timeout=timeout)

    def popen(*args, cwd=ROOT):
        return subprocess.Popen(base + [str(a) for a in args], cwd=cwd, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)

    run.popen = popen
    run.argv = base
    return run


def pytest_collection_modifyitems(config, items):
    """Slow tests first, so that the parallel workers do not end on one long test each."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
