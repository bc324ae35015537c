"""Session fixtures shared by every test that needs built FMUs.

The FMUs are built once per test session, in a child process (as a user's build runs:
the bundled ``_wmr_<hash>`` package never enters this interpreter's module cache), into a
temporary folder: ``<tmp>/fmus/{WmrPlant,AsmcController,DosmController}.fmu`` (FMI 2.0) and
``<tmp>/fmus3/`` (the same as FMI 3.0, pythonfmu3), with the SSP (``<tmp>/WmrClosedLoop.ssp``)
and the FMI cross-check files (``<tmp>/cross-check``) beside them.  No test writes into the
checkout's ``build/``.

The build starts in the background as soon as the tests are collected, if any needs it, and
the tests that need no FMU run first: the workers test the models while the FMUs are built,
instead of one building and the other waiting.  Under pytest-xdist (the README's test
command runs ``-n auto``) the first worker to collect starts it, under a lock in the run's
common temporary folder, and every worker reuses that one build.
"""
from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import sys
import time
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


def _build_root(config) -> Path:
    """The run's build folder: in the temporary folder every xdist worker's is a child of
    (without xdist, the session's own)."""
    base = config._tmp_path_factory.getbasetemp()
    return (base if not hasattr(config, "workerinput") else base.parent) / "shared-build"


def _start_build(config) -> None:
    """Start the run's FMU build in the background, once for all workers."""
    root = _build_root(config)
    root.mkdir(parents=True, exist_ok=True)
    with open(root.parent / "shared-build.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)         # released when the file closes
        if (root / "started").exists():
            return
        # the exit status goes to a file: the other workers wait for that file
        script = ("import os, subprocess, sys; "
                  "p = subprocess.run([sys.executable, '-m', 'cosim.build', '--out', sys.argv[1]], "
                  "stdout=open(sys.argv[2], 'w'), stderr=subprocess.STDOUT); "
                  "open(sys.argv[3] + '.tmp', 'w').write(str(p.returncode)); "
                  "os.replace(sys.argv[3] + '.tmp', sys.argv[3])")
        config._wmr_build = subprocess.Popen(
            [sys.executable, "-c", script, str(root / "fmus"), str(root / "build.log"), str(root / "rc")],
            cwd=ROOT, start_new_session=True)
        (root / "started").write_text(str(config._wmr_build.pid))


@pytest.hookimpl(tryfirst=True)
def pytest_cmdline_main(config):
    """``-n`` without ``--dist``: schedule as ``--dist loadgroup``, in collection order.

    xdist's default (``load``) sends a worker up to half of what is left in one go, so one
    worker could end the run alone on a queue of slow tests while the others idled (60 s of
    a 4 min 26 s run, session 7).  ``loadgroup`` hands out one test (or one group) at a time,
    and keeps the tests of an ``xdist_group`` on one worker: those that share a costly module
    fixture (SHARED_FIXTURES), so that it is made once per run, not once per worker.  The
    order is the one ``pytest_collection_modifyitems`` sets."""
    worker = getattr(config, "workerinput", None)
    if worker is not None:
        # a worker parses the command line again, without the choice made here: it must send
        # the group names with its collection all the same
        if worker.get("wmr_loadgroup"):
            config.option.loadgroup = True
    elif getattr(config.option, "numprocesses", None) and config.option.dist == "no":
        config.option.dist = "loadgroup"
        config.option.loadscopereorder = False


@pytest.hookimpl(optionalhook=True)
def pytest_configure_node(node):
    node.workerinput["wmr_loadgroup"] = node.config.option.dist == "loadgroup"


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_auto_num_workers(config):
    """``-n auto``: one worker more than the cores this process may use (unless
    PYTEST_XDIST_AUTO_NUM_WORKERS says otherwise).  A fifth of the suite's test time is spent
    waiting, not computing (a study's case timeouts, a hung run's watchdog, a browser loading
    the viewer): a third worker on two cores keeps both busy meanwhile."""
    if os.environ.get("PYTEST_XDIST_AUTO_NUM_WORKERS"):
        return None                  # xdist's own hook reads it
    return len(os.sched_getaffinity(0)) + 1


def pytest_sessionfinish(session, exitstatus):
    proc = getattr(session.config, "_wmr_build", None)
    if proc is None or proc.poll() is not None:
        return
    if exitstatus == pytest.ExitCode.INTERRUPTED:
        os.killpg(proc.pid, signal.SIGTERM)
    proc.wait(timeout=900)       # another worker may still wait for it


@pytest.fixture(scope="session")
def built(pytestconfig) -> Built:
    """FMUs, SSP and cross-check files, built once per test run by the build command."""
    _start_build(pytestconfig)   # a no-op when collection started it
    root = _build_root(pytestconfig)
    rc, deadline = root / "rc", time.monotonic() + 900
    while not rc.exists():
        assert time.monotonic() < deadline, "the FMU build did not end within 900 s"
        time.sleep(0.2)
    log = root / "build.log"
    assert rc.read_text() == "0", f"the FMU build failed:\n{log.read_text() if log.exists() else ''}"
    fmu_dir = root / "fmus"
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


# module fixtures that cost seconds, {name: what it makes}: the tests of a module that use
# one run on one worker (an xdist_group, see pytest_cmdline_main), so it is made once per run
SHARED_FIXTURES = {
    "sim": "test_closed_loop's 40 s closed loops, cached per case",
    "short_run": "test_run_cli's 2 s run of python cosim/run.py",
    "inproc": "test_sweep's 6-case study with --workers 1",
    "runs": "test_orderings' Gauss-Seidel and Jacobi masters of every controller",
    "ours_20s": "test_strict_master's 20 s of case 1 through our Jacobi master (about 3 s of CPU)",
}


def pytest_collection_modifyitems(config, items):
    """The tests that need no FMU first (they run while the FMUs are built), then the slow
    ones, so that the parallel workers do not end on one long test each."""
    items.sort(key=lambda item: ("built" in item.fixturenames, item.get_closest_marker("slow") is None))
    if not config.pluginmanager.hasplugin("xdist"):
        return                       # -p no:xdist: no xdist_group marker to give
    for item in items:
        for name in SHARED_FIXTURES.keys() & set(item.fixturenames):
            item.add_marker(pytest.mark.xdist_group(f"{item.module.__name__}.{name}"))


def pytest_collection_finish(session):
    # after -m, -k and --deselect: a run of unit tests alone builds nothing, a listing neither
    if session.config.option.collectonly:
        return
    if any("built" in item.fixturenames for item in session.items):
        _start_build(session.config)
