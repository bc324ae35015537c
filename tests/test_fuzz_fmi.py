"""Random FMI call sequences on every FMU (WmrPlant, every controller and the ReferenceGenerator;
FMI 2.0 and 3.0) through fmpy's low-level API, each FMU in a child process (tests/fmi_fuzz_child.py,
which says what the sequences hold and what is checked on every call); the first of the same
sequences again through the C host (tests/c_host/host.c --ops, tests/fmi_fuzz_driver.py: no
Python host around, every status and value equal to fmpy's); and one regression test for
each bug they found in fmu_src/.

Sequences per FMU: WMR_FMI_FUZZ_SEQUENCES through fmpy (default 300, 3-6 s per FMU on a loaded
2-core machine) and WMR_FMI_FUZZ_C_SEQUENCES through the C host (default 40, 2-4 s per FMU);
the seed is fixed, so CI runs the same sequences.  ``python tools/fmi_fuzz.py`` runs 10 000
and 300 per FMU (docs/testing.md has its figures).  These replace the hypothesis call
sequences test_fmus.py had (25 programs of up to 4 sequences per FMU, checking only that no
call was fatal): the same FMUs, more sequences, stricter checks.  A failing sequence K
replays alone: ``python tests/fmi_fuzz_child.py JOB.json --only K``.
"""
from __future__ import annotations

import ctypes
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy import extract, read_model_description

from controller import registry

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fmi_fuzz_driver as driver  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
CHILD = ROOT / "tests" / "fmi_fuzz_child.py"
# the plant, every controller of the registry (ASMC, DOSM, CT-PID, Kanayama-PI, ...) and the reference
MODELS = ("WmrPlant", *(c.model_id for c in registry.CONTROLLERS.values()), "ReferenceGenerator")
SEQUENCES = int(os.environ.get("WMR_FMI_FUZZ_SEQUENCES", "300"))
C_SEQUENCES = int(os.environ.get("WMR_FMI_FUZZ_C_SEQUENCES", "40"))
SEED = driver.SEED
OK, ERROR = 0, 3


def _job(built, fmi: int, model: str, tmp: Path, sequences: int) -> Path:
    fmu = (built.fmus if fmi == 2 else built.fmus3) / f"{model}.fmu"
    unzip = tmp / f"fmi{fmi}-{model}"
    if not unzip.exists():
        extract(str(fmu), unzipdir=str(unzip))
    job = tmp / f"job-fmi{fmi}-{model}.json"
    job.write_text(json.dumps({"fmu": str(fmu), "unzipdir": str(unzip), "fmi": fmi, "seed": SEED,
                               "sequences": sequences}))
    return job


@pytest.mark.slow
@pytest.mark.fuzz
@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("model", MODELS)
def test_random_call_sequences_through_fmpy(built, tmp_path_factory, fmi, model):
    job = _job(built, fmi, model, tmp_path_factory.mktemp("fmi-fuzz"), SEQUENCES)
    proc = subprocess.run([sys.executable, str(CHILD), str(job)], capture_output=True, text=True,
                          timeout=600, cwd=ROOT, stdin=subprocess.DEVNULL)
    lines = [json.loads(ln) for ln in proc.stdout.splitlines() if ln.startswith("{")]
    last_seq = next((ln["seq"] for ln in reversed(lines) if "seq" in ln), None)
    assert proc.returncode == 0 and lines and lines[-1].get("done"), (
        f"the child host died (exit code {proc.returncode}) in sequence {last_seq}; replay it with "
        f"python {CHILD} {job} --only {last_seq}\n{proc.stderr[-3000:]}")
    report = lines[-1]
    assert report["sequences"] == SEQUENCES
    assert report["violations"] == [], json.dumps(report["violations"], indent=1)
    assert set(report["statuses"]) <= {"0", "1", "2", "3"}            # never fmi2Fatal / fmi3Fatal
    assert report["statuses"].get("3", 0) > report["sequences"]        # the wrong calls were made
    assert report["closed_run_ok"] and report["same_closed_run"], "the sequences left state behind"
    print(f"fmi {fmi} {model}: {report['sequences']} sequences, {report['calls']} calls, "
          f"{report['instances']} instances, statuses {report['statuses']}, {report['seconds']:.1f} s")


@pytest.fixture(scope="module")
def c_host(tmp_path_factory):
    host = driver.compile_c_host(tmp_path_factory.mktemp("c-host"))
    if host is None:
        pytest.skip("no C compiler (cc) for tests/c_host/host.c")
    return host


@pytest.mark.slow
@pytest.mark.fuzz
@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("model", MODELS)
def test_random_call_sequences_through_the_c_host(built, c_host, tmp_path, fmi, model):
    """The first C_SEQUENCES sequences, recorded through fmpy, made again by the C host, where
    the shim starts Python itself: the same status for every call (so the same checks hold),
    the same values for every get, a log message with every Discard and Error, no signal, no
    hang, and the closing run of a fresh instance equal to fmpy's bit for bit."""
    fmu = (built.fmus if fmi == 2 else built.fmus3) / f"{model}.fmu"
    job = driver.make_job(fmu, fmi, tmp_path, C_SEQUENCES)
    ops = tmp_path / "ops.txt"
    report, last, proc = driver.run_fmpy(job, timeout=600, record=ops)
    assert driver.fmpy_problems(report, C_SEQUENCES) == [], (last, proc.stderr[-2000:])
    problems, stats = driver.run_c(c_host, ops, timeout=300)
    assert problems == [], "\n".join(problems)
    assert stats["sequences"] == C_SEQUENCES and stats["calls"] >= 8 * C_SEQUENCES, stats
    # the op list holds what the issue asks for: wild values, bad steps, unknown value references
    lines = [ln.split() for ln in ops.read_text().splitlines()]
    steps = [float(ln[3]) for ln in lines if ln[0] == "step"]
    finite = [h for h in steps if math.isfinite(h)]
    assert min(finite) < 0 and 0.0 in finite and max(finite) >= 1e308, sorted(finite)
    assert any(math.isnan(h) for h in steps) and math.inf in steps
    values = {w for ln in lines if ln[0] == "setr" for w in ln[4 + int(ln[3]):]}
    assert {"nan", "inf", "-inf", "1e+308"} <= values, values
    known = {v.valueReference for v in read_model_description(str(fmu)).modelVariables}
    refs = {int(w) for ln in lines if ln[0] in ("setr", "getr") for w in ln[4:4 + int(ln[3])]}
    assert refs - known, "no unknown value reference"
    assert {"term", "reset", "reload", "free", "ser"} <= {ln[0] for ln in lines}
    print(f"fmi {fmi} {model}: {stats['sequences']} sequences, {stats['calls']} calls through the C host, "
          f"{stats['seconds']:.1f} s")


# --- regressions of what the sequences found ----------------------------------------------------

class _Fmi3:
    def __init__(self, built, tmp: Path, model="WmrPlant"):
        from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback
        path = built.fmus3 / f"{model}.fmu"
        md = read_model_description(str(path))
        self.vars = {v.name: v.valueReference for v in md.modelVariables}
        self.s = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(path), unzipdir=str(tmp / model)),
                           modelIdentifier=md.coSimulation.modelIdentifier, instanceName="r")
        self.log = []
        self._cb = fmi3LogMessageCallback(lambda env, st, cat, msg: self.log.append((st, msg.decode())))
        self.s.instantiate(loggingOn=True, logMessage=self._cb)
        self.f, self.c = self.s._functions, self.s.component

    def close(self):
        self.f["fmi3FreeInstance"](self.c)
        self.s.freeLibrary()


_FMI3_UNSUPPORTED_CHILD = r"""
import ctypes, sys
sys.path.insert(0, sys.argv[2])
from test_fuzz_fmi import _Fmi3
from types import SimpleNamespace
from pathlib import Path
built = SimpleNamespace(fmus3=Path(sys.argv[1]))
h = _Fmi3(built, Path(sys.argv[3]))
vr = (ctypes.c_uint * 1)(1)
for name, ct in (("fmi3GetInt8", ctypes.c_int8), ("fmi3SetFloat32", ctypes.c_float), ("fmi3GetUInt32", ctypes.c_uint32)):
    print(name, h.f[name](h.c, vr, 1, (ct * 1)(), 1), h.log[-1][1], flush=True)
print("clock", h.f["fmi3GetClock"](h.c, vr, 1, (ctypes.c_bool * 1)()), h.log[-1][1], flush=True)
print("event", h.f["fmi3EnterEventMode"](h.c), flush=True)
print("enter", h.f["fmi3EnterInitializationMode"](h.c, False, 0.0, 0.0, False, 0.0), flush=True)
h.close()
"""


def test_fmi3_calls_pythonfmu3_does_not_implement_are_errors_not_aborts(built, tmp_path):
    """pythonfmu3's wrapper throws a C++ exception from fmi3GetInt8 and the like ("function ...
    not implemented"), which aborted the host; the status shim answers them itself."""
    proc = subprocess.run([sys.executable, "-c", _FMI3_UNSUPPORTED_CHILD, str(built.fmus3), str(ROOT / "tests"),
                           str(tmp_path)], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 0, f"exit {proc.returncode}: {proc.stderr[-2000:]}"
    lines = proc.stdout.splitlines()
    for ln in lines[:4]:
        assert f" {ERROR} " in ln and "is not supported: these FMUs are co-simulation only" in ln, ln
    assert lines[4] == f"event {ERROR}" and lines[5] == f"enter {OK}"      # the instance still works


def test_fmi3_n_values_that_differ_from_the_value_references_are_refused(built, tmp_path):
    """pythonfmu3's wrapper reads nValues items of the model's list whatever nValueReferences
    says; every variable here is a scalar, so the shim refuses a mismatch."""
    h = _Fmi3(built, tmp_path)
    try:
        vr = (ctypes.c_uint * 2)(h.vars["x"], h.vars["y"])
        out = (ctypes.c_double * 5)()
        assert h.f["fmi3GetFloat64"](h.c, vr, 2, out, 5) == ERROR
        assert "nValues = 5 but nValueReferences = 2" in h.log[-1][1]
        assert h.f["fmi3SetFloat64"](h.c, vr, 2, out, 1) == ERROR
        assert h.f["fmi3GetFloat64"](h.c, vr, 2, out, 2) == OK
    finally:
        h.close()


@pytest.mark.parametrize("fmi", [2, 3])
def test_terminate_twice_and_set_after_terminate_are_errors(built, tmp_path, fmi):
    """Both returned OK; FMI allows terminate once, and no set in the terminated state."""
    job = _job(built, fmi, "WmrPlant", tmp_path, 0)
    code = r"""
import json, sys, ctypes
sys.path.insert(0, sys.argv[2])
import fmi_fuzz_child as fc
h = fc.Host(json.loads(open(sys.argv[1]).read()))
i = h.instantiate()
f, c, pre = i.f, i.c, "fmi3" if h.fmi == 3 else "fmi2"
if h.fmi == 3:
    f["fmi3EnterInitializationMode"](c, False, 0.0, 0.0, False, 0.0)
else:
    f["fmi2EnterInitializationMode"](c)
f[pre + "ExitInitializationMode"](c)
print(f[pre + "Terminate"](c), f[pre + "Terminate"](c), h.messages[-1][1])
vr = (ctypes.c_uint * 1)(h.inputs[0])
v = (ctypes.c_double * 1)(1.0)
st = f["fmi3SetFloat64"](c, vr, 1, v, 1) if h.fmi == 3 else f["fmi2SetReal"](c, vr, 1, v)
print(st, h.messages[-1][1])
i.free()
"""
    proc = subprocess.run([sys.executable, "-c", code, str(job), str(ROOT / "tests")], capture_output=True,
                          text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-2000:]
    first, second = proc.stdout.splitlines()
    assert first.startswith(f"{OK} {ERROR} ") and "terminate called in terminated" in first, first
    assert second.startswith(f"{ERROR} ") and "called in terminated: ignored" in second, second


def test_fmi3_first_step_at_an_absurd_time_fails_without_a_fatal(built, tmp_path):
    """With the start time refused (NaN), the first doStep's time becomes the start; a model
    built at 1e308 s raised "math domain error" out of do_step, which pythonfmu3 made fatal."""
    h = _Fmi3(built, tmp_path)
    try:
        from fmpy.fmi3 import fmi3Boolean, fmi3Float64
        assert h.f["fmi3EnterInitializationMode"](h.c, False, 0.0, float("nan"), False, 0.0) == ERROR
        assert h.f["fmi3ExitInitializationMode"](h.c) == OK
        flags = [fmi3Boolean() for _ in range(3)]
        st = h.f["fmi3DoStep"](h.c, 1e308, 10.0, False, *(ctypes.byref(b) for b in flags),
                               ctypes.byref(fmi3Float64()))
        assert st == ERROR and "cannot start there" in h.log[-1][1], h.log[-2:]
        assert not any("atal" in m for _, m in h.log), h.log
        vr = (ctypes.c_uint * 1)(h.vars["x"])
        assert h.f["fmi3GetFloat64"](h.c, vr, 1, (ctypes.c_double * 1)(), 1) == OK   # not dead
    finally:
        h.close()


_BAD_STRINGS_CHILD = r"""
import ctypes, json, sys
sys.path.insert(0, sys.argv[2])
import fmi_fuzz_child as fc
h = fc.Host(json.loads(open(sys.argv[1]).read()))
i = h.instantiate()
f, c, pre = i.f, i.c, "fmi3" if h.fmi == 3 else "fmi2"
n = (1,) if h.fmi == 3 else ()
vr = (ctypes.c_uint * 1)(h.strings[0])
def set_str(value):
    return f[pre + "SetString"](c, vr, 1, (ctypes.c_char_p * 1)(value), *n)
def get_str():
    out = (ctypes.c_char_p * 1)()
    return f[pre + "GetString"](c, vr, 1, out, *n), out[0]
for value in (b"\xff\xfe", b"ok\xed\xa0\x80", None):
    print(set_str(value), h.messages[-1][1] if h.messages else "", flush=True)
print(*get_str(), flush=True)
print(set_str("\u00fcber.csv".encode()), *get_str(), flush=True)
out = (ctypes.c_double * 1)()
real = "fmi3GetFloat64" if h.fmi == 3 else "fmi2GetReal"
print(f[real](c, None, 1, out, *n), h.messages[-1][1], flush=True)
print(f[real](c, (ctypes.c_uint * 1)(h.outputs[0]), 1, None, *n), h.messages[-1][1], flush=True)
i.free()
"""


@pytest.mark.parametrize("fmi", [2, 3])
def test_strings_that_are_not_utf8_or_null_and_null_arrays_are_errors(built, tmp_path, fmi):
    """A path_file that is not UTF-8 made pythonfmu's wrapper call set_string with a Python error
    pending: the instance failed fatally (an AttributeError), every later call refused; a NULL
    string or array would have crashed the host.  The status shim refuses them (fmi_strings.h)."""
    job = _job(built, fmi, "ReferenceGenerator", tmp_path, 0)
    proc = subprocess.run([sys.executable, "-c", _BAD_STRINGS_CHILD, str(job), str(ROOT / "tests")],
                          capture_output=True, text=True, timeout=120, cwd=ROOT, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = proc.stdout.splitlines()
    call = f"fmi{fmi}SetString"
    assert lines[0] == f"{ERROR} {call}: value 0 is not UTF-8 (byte 0 is 0xff); FMI strings are UTF-8", lines
    assert lines[1] == f"{ERROR} {call}: value 0 is not UTF-8 (byte 2 is 0xed); FMI strings are UTF-8", lines
    assert lines[2] == f"{ERROR} {call}: value 0 is a NULL pointer, not a string", lines
    assert lines[3] == f"{OK} b''", lines                          # the instance lives, path_file unset
    assert lines[4] == f"{OK} {OK} {'über.csv'.encode()!r}", lines
    real = "fmi3GetFloat64" if fmi == 3 else "fmi2GetReal"
    assert lines[5] == f"{ERROR} {real}: 1 value references in a NULL array", lines
    assert lines[6] == f"{ERROR} {real}: 1 values in a NULL array", lines
