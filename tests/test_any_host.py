"""The FMUs in hosts that are not Python processes, with no LD_PRELOAD and no PYTHONHOME.

* tests/c_host/host.c: a C host of one FMU (no FMI headers, no Python), built here with the
  system C compiler;
* tests/c_master/cosim_master.c: libcosim's C library (libcosimc, shipped in the libcosimpy
  wheel) as the master of build/WmrClosedLoop.ssp, built here too;
* the FMUs' binary, fmu_src/status_shim.c, loads the Python shared library recorded at
  build time (or ``$WMR_FMU_LIBPYTHON``) and gives the interpreter its home; when it
  cannot, fmi2Instantiate returns NULL after a logged message naming what it tried;
* in a Python host of another minor version, fmi2Instantiate says so and returns NULL.

Tolerances: the C host's torques equal our master's bit for bit (the same doubles go in,
printed with 17 digits, and the same code runs in a Python of the same minor version).
libcosim's C master against our Jacobi master: 1e-12 m (and rad) over 10 s; the two run
the same FMU code in the same order and differ only in the time passed to doStep
(libcosim: integer ns converted to s; ours: k * h), a few ulp.
"""
from __future__ import annotations

import glob
import importlib.util
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description

from cosim.engine import system
from cosim.engine import Master
from cosim.interop.ssp_reader import read_ssp
from fmu_src import build as fmu_build
from fmu_src import shim as fmu_shim

HERE = Path(__file__).resolve().parent
C_HOST = HERE / "c_host" / "host.c"
C_MASTER = HERE / "c_master" / "cosim_master.c"
H = system.STEP
H_NS = 1_000_000  # libcosim's step, integer nanoseconds
POSE = ("x", "y", "theta")
PY_VERSION = f"{sys.version_info[0]}.{sys.version_info[1]}"
LIBPYTHON_ENV = "WMR_FMU_LIBPYTHON"
NULL_INSTANCE = 4   # host.c's exit status when an FMI call fails, here fmi2Instantiate


# --- fixtures and helpers --------------------------------------------------------------

@pytest.fixture(scope="session")
def cc():
    exe = shutil.which("cc")
    if exe is None:
        pytest.skip("no C compiler (cc) on this machine")
    return exe


def compile_c(cc, source: Path, out: Path, *flags) -> Path:
    proc = subprocess.run([cc, "-std=c99", "-O1", "-Wall", "-Wextra", "-Werror", "-o", str(out),
                           str(source), *flags], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return out


@pytest.fixture(scope="session")
def c_host(cc, tmp_path_factory):
    return compile_c(cc, C_HOST, tmp_path_factory.mktemp("c_host") / "host", "-ldl")


def bare_env(**extra) -> dict:
    """A process environment with no Python in it: no LD_PRELOAD, no PYTHONHOME, no PYTHONPATH."""
    env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "PYTHONNOUSERSITE": "1", **extra}
    assert not {"LD_PRELOAD", "PYTHONHOME", "PYTHONPATH"} & set(env) - set(extra)
    return env


class AsmcJob:
    """AsmcController in the C host: 20 steps of the plant outputs our master recorded
    (with the FMI 2.0 FMUs); ``fmi``: the version of the FMU the C host runs."""

    N = 20
    PARAMS = {"trajectory": 1, "k3": 600.0}   # an Integer and a (non-default) Real parameter

    def __init__(self, built, folder: Path, fmi: int = 2):
        instances, connections = system.closed_loop("asmc", built.fmus, None, dict(self.PARAMS))
        with Master(instances, H, connections=connections, order="gauss-seidel") as m:
            m.initialize()
            blocks = []
            m.run(self.N * H, on_block=lambda t, r: blocks.append(r.copy()))
            names = list(m.signal_names)
        rows = np.concatenate(blocks)
        # Gauss-Seidel [controller, plant]: row k holds the plant outputs at t_k that the
        # controller sampled, and the torque tau_k it computed from them (held over the step)
        self.torques = rows[:self.N][:, [names.index("controller.tau_R"), names.index("controller.tau_L")]]
        fmu = (built.fmus if fmi == 2 else built.fmus3) / "AsmcController.fmu"
        md = read_model_description(str(fmu))
        var = {v.name: v for v in md.modelVariables}
        inputs = [v.name for v in md.modelVariables if v.causality == "input"]
        src = {c.dst_var: names.index(f"{c.src}.{c.src_var}") for c in connections
               if c.dst == system.CONTROLLER}
        csv = folder / "plant_outputs.csv"
        lines = ["time," + ",".join(inputs)]
        for k in range(self.N):
            vals = [rows[k, src[i]] if i in src else float(var[i].start or 0.0) for i in inputs]
            lines.append(",".join([repr(k * H)] + [repr(float(v)) for v in vals]))
        csv.write_text("\n".join(lines) + "\n")
        self.unzipped = Path(extract(str(fmu), unzipdir=str(folder / "AsmcController")))
        self.model_identifier = md.coSimulation.modelIdentifier
        self.guid = md.guid
        platform = "linux64" if fmi == 2 else "x86_64-linux"
        self.binary = self.unzipped / "binaries" / platform / f"{self.model_identifier}.so"
        resources = (self.unzipped / "resources").as_uri() if fmi == 2 else f"{self.unzipped / 'resources'}/"
        job = [f"fmi {fmi}", f"lib {self.binary}", f"guid {md.guid}", f"resources {resources}",
               "name asmc_in_c", f"step {H!r}", f"csv {csv}"]
        job += [f"{'int' if var[p].type in ('Integer', 'Int32') else 'real'} {var[p].valueReference} {v!r}"
                for p, v in self.PARAMS.items()]
        job += [f"input {var[i].valueReference} {i}" for i in inputs]
        job += [f"output {var[o].valueReference} {o}" for o in ("tau_R", "tau_L")]
        self.path = folder / "job.txt"
        self.path.write_text("\n".join(job) + "\n")

    def run(self, c_host, env, job=None):
        return subprocess.run([str(c_host), str(job or self.path)], capture_output=True, text=True,
                              env=env, timeout=120)

    def torques_of(self, proc) -> np.ndarray:
        assert proc.returncode == 0, proc.stderr
        out = np.array([[float(x) for x in line.split(",")] for line in proc.stdout.splitlines()[1:]])
        assert out.shape == (self.N, 3), proc.stdout
        assert np.array_equal(out[:, 0], H * np.arange(self.N))
        return out[:, 1:]


@pytest.fixture(scope="module")
def asmc_job(built, tmp_path_factory):
    job = AsmcJob(built, tmp_path_factory.mktemp("asmc_job"))
    assert np.all(np.abs(job.torques) > 1.0)     # real torques, not zeros
    return job


def recorded_libpython() -> Path:
    lib = fmu_shim.libpython()
    if lib is None:
        pytest.skip(f"{sys.executable} has no shared libpython (built without --enable-shared): "
                    "the FMUs record none, and the shim can only search for one")
    return lib


# --- loading without help -----------------------------------------------------------------

def test_c_host_without_preload_gives_the_masters_torques_bit_for_bit(asmc_job, c_host):
    """No LD_PRELOAD, no PYTHONHOME: the shim loads the recorded libpython and its home."""
    lib = recorded_libpython()
    proc = asmc_job.run(c_host, bare_env())
    assert np.array_equal(asmc_job.torques_of(proc), asmc_job.torques), proc.stderr
    # the shim did it, and says what it loaded (host.c instantiates with loggingOn)
    assert f"loaded Python {sys.version.split()[0]}" in proc.stderr, proc.stderr
    assert f"from {lib}" in proc.stderr and f"home {sys.base_prefix}" in proc.stderr, proc.stderr


def test_c_host_runs_the_fmi3_fmu_without_preload_bit_for_bit(built, c_host, tmp_path):
    """The FMI 3.0 controller (status_shim3.c, the same loader) in the same C host: the torques
    of our FMI 2.0 master's run, bit for bit."""
    recorded_libpython()
    assert (built.fmus3 / "AsmcController.fmu").is_file(), "no FMI 3.0 FMUs: install pythonfmu3"
    job = AsmcJob(built, tmp_path, fmi=3)
    proc = job.run(c_host, bare_env())
    assert "FMI version 3.0" in proc.stderr and f"loaded Python {PY_VERSION}." in proc.stderr, proc.stderr
    assert np.array_equal(job.torques_of(proc), job.torques), proc.stderr
    # and its errors: a wrong override fails instantiation with the path in the log
    wrong = tmp_path / "nowhere.so"
    proc = job.run(c_host, bare_env(**{LIBPYTHON_ENV: str(wrong)}))
    assert proc.returncode == NULL_INSTANCE and f"{LIBPYTHON_ENV}={wrong}" in proc.stderr, proc.stderr


def test_c_host_with_the_old_preload_still_works(asmc_job, c_host):
    """The route the README documented before: LD_PRELOAD and PYTHONHOME set by hand."""
    lib = recorded_libpython()
    proc = asmc_job.run(c_host, bare_env(LD_PRELOAD=str(lib), PYTHONHOME=sys.base_prefix))
    assert np.array_equal(asmc_job.torques_of(proc), asmc_job.torques), proc.stderr
    assert "loaded Python" not in proc.stderr     # the preloaded library was used


def test_override_with_a_wrong_path_fails_instantiate_and_names_the_path(asmc_job, c_host, tmp_path):
    wrong = tmp_path / "nowhere" / f"libpython{PY_VERSION}.so.1.0"
    proc = asmc_job.run(c_host, bare_env(**{LIBPYTHON_ENV: str(wrong)}))
    assert proc.returncode == NULL_INSTANCE, proc.stderr
    assert "fmi2Instantiate returned NULL" in proc.stderr
    error = [line for line in proc.stderr.splitlines() if line.startswith("[Error]")]
    assert len(error) == 1, proc.stderr
    assert f"{LIBPYTHON_ENV}={wrong}" in error[0] and "No such file" in error[0], error
    assert f"Python {PY_VERSION}" in error[0] and "Fix:" in error[0], error


@pytest.fixture(scope="module")
def fake_libpython(cc, tmp_path_factory):
    """A shared library that says it is Python 3.99: the minor version check, without a second Python."""
    d = tmp_path_factory.mktemp("fake_python")
    (d / "fake.c").write_text('int Py_IsInitialized(void) { return 0; }\n'
                              'const char *Py_GetVersion(void) { return "3.99.1 (fake)"; }\n')
    return compile_c(cc, d / "fake.c", d / "libpython3.99.so.1.0", "-shared", "-fPIC")


def test_a_python_library_of_another_minor_version_is_refused(asmc_job, c_host, fake_libpython):
    proc = asmc_job.run(c_host, bare_env(**{LIBPYTHON_ENV: str(fake_libpython)}))
    assert proc.returncode == NULL_INSTANCE, proc.stderr
    assert f"{fake_libpython} (Python 3.99, not {PY_VERSION})" in proc.stderr, proc.stderr


def test_a_library_that_is_not_python_is_refused(asmc_job, c_host, cc, tmp_path):
    (tmp_path / "other.c").write_text("int answer(void) { return 42; }\n")
    other = compile_c(cc, tmp_path / "other.c", tmp_path / "libother.so", "-shared", "-fPIC")
    proc = asmc_job.run(c_host, bare_env(**{LIBPYTHON_ENV: str(other)}))
    assert proc.returncode == NULL_INSTANCE, proc.stderr
    assert f"{other} (not a Python shared library)" in proc.stderr, proc.stderr


def test_a_wrong_pythonhome_is_reported_instead_of_aborting(asmc_job, c_host, tmp_path):
    """Python's start-up aborts the process without a standard library; the shim checks first."""
    recorded_libpython()
    proc = asmc_job.run(c_host, bare_env(PYTHONHOME=str(tmp_path)))
    assert proc.returncode == NULL_INSTANCE, proc.stderr
    assert f"PYTHONHOME={tmp_path} has no lib/python{PY_VERSION}/os.py" in proc.stderr, proc.stderr


def test_without_the_recorded_library_the_shim_searches(asmc_job, c_host, tmp_path):
    """An FMU moved to a machine without the building Python: the search (dynamic linker, then
    pythonX.Y on PATH) finds this machine's Python of the same minor version."""
    shim = fmu_shim.compile_status_shim(tmp_path, python={
        **fmu_shim.python_facts(), "library": str(tmp_path / "gone" / f"libpython{PY_VERSION}.so.1.0"),
        "home": str(tmp_path / "gone")})
    if shim is None:
        pytest.skip("no C compiler for the status shim")
    shutil.copy(shim, asmc_job.binary.with_name("moved.so"))
    moved = tmp_path / "job.txt"
    moved.write_text(asmc_job.path.read_text().replace(f"lib {asmc_job.binary}",
                                                       f"lib {asmc_job.binary.with_name('moved.so')}"))
    # moved.so loads <dir>/moved_pythonfmu.so: the same wrapper under the shim's name
    shutil.copy(asmc_job.binary.with_name(f"{asmc_job.model_identifier}_pythonfmu.so"),
                asmc_job.binary.with_name("moved_pythonfmu.so"))
    proc = asmc_job.run(c_host, bare_env(), job=moved)
    loaded = [line for line in proc.stderr.splitlines() if f"loaded Python {PY_VERSION}." in line]
    if proc.returncode == NULL_INSTANCE and "no Python" in proc.stderr:
        pytest.skip(f"no other Python {PY_VERSION} shared library on this machine: {proc.stderr}")
    assert len(loaded) == 1 and "gone" not in loaded[0], proc.stderr
    torques = asmc_job.torques_of(proc)
    # another build of Python 3.x (its patch level may differ) runs the same bytecode on the same
    # libm: equal torques; 1e-12 relative leaves room for a Python whose float repr/parse differs
    assert np.max(np.abs(torques - asmc_job.torques) / np.abs(asmc_job.torques)) <= 1e-12


# --- a Python host of another minor version ---------------------------------------------------

def _other_python():
    """An interpreter of another minor version than this one (on PATH or under pyenv), or None."""
    cands = [shutil.which(f"python3.{m}") for m in range(8, 20) if m != sys.version_info[1]]
    root = os.environ.get("PYENV_ROOT", os.path.expanduser("~/.pyenv"))
    cands += sorted(glob.glob(os.path.join(root, "versions", "3.*", "bin", "python3.*[0-9]")))
    for exe in filter(None, cands):
        try:
            proc = subprocess.run([exe, "-I", "-c", "import sys, ctypes; print(sys.version_info[1])"],
                                  capture_output=True, text=True, timeout=30)
        except OSError:
            continue
        if proc.returncode == 0 and proc.stdout.strip().isdigit() and \
                int(proc.stdout) not in (sys.version_info[1],) and int(proc.stdout) >= 8:
            return exe, f"3.{int(proc.stdout)}"
    return None


INSTANTIATE_IN_THIS_PYTHON = r"""
import ctypes, json, sys
lib = ctypes.CDLL(sys.argv[1])
LOGGER = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                          ctypes.c_char_p)
class Callbacks(ctypes.Structure):
    _fields_ = [("logger", LOGGER), ("allocate", ctypes.c_void_p), ("free", ctypes.c_void_p),
                ("step_finished", ctypes.c_void_p), ("env", ctypes.c_void_p)]
log = []
libc = ctypes.CDLL(None)
cb = Callbacks(LOGGER(lambda env, inst, status, cat, msg: log.append([status, msg.decode()])),
               ctypes.cast(libc.calloc, ctypes.c_void_p), ctypes.cast(libc.free, ctypes.c_void_p),
               None, None)
lib.fmi2Instantiate.restype = ctypes.c_void_p
lib.fmi2Instantiate.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p,
                                ctypes.c_void_p, ctypes.c_int, ctypes.c_int]
c = lib.fmi2Instantiate(b"other_python", 1, sys.argv[2].encode(), sys.argv[3].encode(),
                        ctypes.byref(cb), 0, 1)
print(json.dumps({"component": c, "log": log}))
"""


def test_a_python_host_of_another_minor_version_gets_a_clear_error(asmc_job, tmp_path):
    other = _other_python()
    if other is None:
        pytest.skip(f"no Python 3 interpreter other than {PY_VERSION} on this machine")
    exe, version = other
    proc = subprocess.run([exe, "-I", "-c", INSTANTIATE_IN_THIS_PYTHON, str(asmc_job.binary),
                           asmc_job.guid, (asmc_job.unzipped / "resources").as_uri()],
                          capture_output=True, text=True, timeout=60, env=bare_env())
    assert proc.returncode == 0, proc.stderr
    res = json.loads(proc.stdout)
    assert res["component"] is None
    (status, text), = res["log"]
    assert status == 3   # fmi2Error
    assert f"built with Python {PY_VERSION}" in text and f"which is Python {version}." in text, text
    assert "GCC" not in text   # the version, not the whole banner


def test_the_fmus_declare_the_python_they_need(built):
    import xml.etree.ElementTree as ET
    import zipfile
    for name, path in built.files.items():
        with zipfile.ZipFile(path) as zf:
            root = ET.fromstring(zf.read("modelDescription.xml"))
        assert f"Needs Python {PY_VERSION}" in root.get("description"), name
        py = root.find("VendorAnnotations/Tool[@name='wmr-asmc-cosim']/Python")
        assert py is not None, name
        assert py.get("version") == PY_VERSION and py.get("builtWith") == sys.version.split()[0]
        assert py.get("libraryVariable") == LIBPYTHON_ENV
        lib = fmu_shim.libpython()
        if lib is not None:
            assert py.get("library") == lib.name


# --- a second master: libcosim's C library ---------------------------------------------------

@pytest.fixture(scope="session")
def cosim_master(cc, tmp_path_factory):
    """tests/c_master/cosim_master.c linked with the libcosimc.so of the libcosimpy wheel."""
    spec = importlib.util.find_spec("libcosimpy")   # where it is, without loading it here
    if spec is None or not spec.origin:
        pytest.skip("libcosimpy is not installed (pip install -e '.[test]')")
    lib = Path(spec.origin).parent / "libcosimc" / "libcosimc.so"
    if not lib.is_file():
        pytest.skip(f"this libcosimpy ships no {lib}")
    return compile_c(cc, C_MASTER, tmp_path_factory.mktemp("c_master") / "cosim_master", str(lib),
                     f"-Wl,-rpath,{lib.parent}", "-ldl")


def run_cosim_master(cosim_master, ssp: Path, stop: float, instance: str, names):
    """(times in ns, rows of the named variables after each step, stderr) of the C master."""
    proc = subprocess.run([str(cosim_master), str(ssp), repr(stop), instance, *names],
                          capture_output=True, text=True, env=bare_env(), timeout=600)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0] == ",".join(["time_ns", *names])
    data = np.array([[float(x) for x in line.split(",")] for line in lines[1:]])
    return data[:, 0].astype(np.int64), data[:, 1:], proc.stderr


@pytest.mark.slow
def test_libcosim_c_master_runs_the_ssp_like_our_jacobi_master(built, cosim_master):
    """libcosim in a C process with no Python of its own: 10 s of case 1 from the SSP; the
    plant pose equals our master's Jacobi run within 1e-12 m (and rad).

    libcosim's sample after its j-th step (time j * 1e6 ns) pairs with our row j."""
    n = 10_000
    lc_t, theirs, err = run_cosim_master(cosim_master, built.ssp, n * H, system.PLANT, POSE)
    # the process had no Python until the FMUs' shim loaded it
    assert "Python C API in the process before: no" in err, err
    assert "Python C API in the process after: yes" in err, err
    assert np.array_equal(lc_t, H_NS * np.arange(1, n + 1)), "libcosim time is k * 1e6 ns exactly"
    with read_ssp(built.ssp) as sy:
        with Master(sy.instances, sy.step, start=sy.start, connections=sy.connections,
                    order="jacobi") as m:
            m.initialize()
            idx = [m.signal_names.index(f"{system.PLANT}.{v}") for v in POSE]
            rows = []
            m.run(n * H, on_block=lambda t, r: rows.append(r[:, idx].copy()))
    ours = np.concatenate(rows)
    assert ours.shape == (n + 1, 3)
    diff = np.abs(ours[lc_t // H_NS] - theirs)
    assert diff.max() <= 1e-12, f"max |difference| {diff.max():.3g} at sample {diff.argmax() // 3}"
    # the comparison is not trivial: the robot moved metres and turned, and one step matters
    assert np.ptp(ours[:, 0]) > 1.0 and np.ptp(ours[:, 2]) > 1.0
    assert np.abs(ours[lc_t // H_NS - 1] - theirs).max() > 1e-4


def test_libcosim_c_master_reports_a_bad_ssp(cosim_master, tmp_path):
    bad = tmp_path / "bad.ssp"
    bad.write_bytes(b"not a zip")
    proc = subprocess.run([str(cosim_master), str(bad), "1", "plant", "x"], capture_output=True,
                          text=True, env=bare_env(), timeout=60)
    assert proc.returncode == 3 and "cosim_ssp_execution_create failed" in proc.stderr, proc.stderr
