"""The FMI 3.0 FMUs (build/fmus3, pythonfmu3): the same models, variables and behaviour as FMI 2.0.

Built by the session build (tests/conftest.py) beside the FMI 2.0 ones, from the same
declarations (fmu_src/cores/, fmu_src/variables.py).  Checked here: fmpy's validation, the
variables against the FMI 2.0 FMUs' (name, causality, variability, unit, range, exact start, description), FMU
state, errors reported as FMI 2.0 reports them (fmi3Error through fmu_src/status_shim3.c,
never fatal), our master on FMI 3.0 and on a mixed system, ``run.py --fmi 3``.

Tolerances: the FMI 3.0 and FMI 2.0 loops run the same Python code on the same doubles, so
they agree bit for bit; the issue's bound, 1e-12 m, is what is asserted.
"""
from __future__ import annotations

import ctypes
import json
import math
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.validation import validate_fmu

from cosim.engine import system
from cosim.engine import CosimError, FmuInstance, Master

ROOT = Path(__file__).resolve().parent.parent
MODELS = ("WmrPlant", "AsmcController", "DosmController", "MujocoPlant")
PLANTS = ("WmrPlant", "MujocoPlant")
H = system.STEP
OK, ERROR = 0, 3
POSE = ("x", "y", "theta")


# --- fixtures and a raw FMI 3.0 host --------------------------------------------------------

@pytest.fixture(scope="session")
def fmus3(built):
    """{model: .fmu} of the session's FMI 3.0 build; pythonfmu3 is in the test extra."""
    files = {m: built.fmus3 / f"{m}.fmu" for m in MODELS}
    missing = [str(p) for p in files.values() if not p.is_file()]
    assert not missing, (f"the session build wrote no FMI 3.0 FMUs ({', '.join(missing)}): "
                         "install the test extra, pip install -e '.[test]' (pythonfmu3)")
    return files


class Instance3:
    """One FMI 3.0 co-simulation instance over fmpy's FMU3Slave; every call returns its status."""

    def __init__(self, path: Path, unzipdir: Path, name: str):
        from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback
        self.md = read_model_description(str(path))
        self.vars = {v.name: v for v in self.md.modelVariables}
        d = extract(str(path), unzipdir=str(unzipdir))
        self.slave = FMU3Slave(guid=self.md.guid, unzipDirectory=d,
                               modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.log = []
        self._cb = fmi3LogMessageCallback(lambda env, st, cat, msg: self.log.append((st, msg.decode())))
        self.slave.instantiate(loggingOn=True, logMessage=self._cb)
        self.fn, self.c = self.slave._functions, self.slave.component

    def errors(self):
        return [m for s, m in self.log if s >= ERROR]

    def vrs(self, names):
        return [n if isinstance(n, int) else self.vars[n].valueReference for n in names]

    def _arr(self, names):
        from fmpy.fmi3 import fmi3ValueReference
        v = self.vrs(names)
        return (fmi3ValueReference * len(v))(*v), len(v)

    def set_float64(self, names, values):
        from fmpy.fmi3 import fmi3Float64
        vr, n = self._arr(names)
        return self.fn["fmi3SetFloat64"](self.c, vr, n, (fmi3Float64 * n)(*values), n)

    def get_float64(self, names):
        from fmpy.fmi3 import fmi3Float64
        vr, n = self._arr(names)
        out = (fmi3Float64 * n)()
        return self.fn["fmi3GetFloat64"](self.c, vr, n, out, n), list(out)

    def set_int32(self, names, values):
        from fmpy.fmi3 import fmi3Int32
        vr, n = self._arr(names)
        return self.fn["fmi3SetInt32"](self.c, vr, n, (fmi3Int32 * n)(*values), n)

    def enter(self, start=0.0):
        return self.fn["fmi3EnterInitializationMode"](self.c, False, 0.0, start, False, 0.0)

    def exit(self):
        return self.fn["fmi3ExitInitializationMode"](self.c)

    def initialize(self, params=None, start=0.0):
        sts = [self.enter(start)]
        for name, value in (params or {}).items():
            typ = self.vars[name].type
            sts.append(self.set_float64([name], [value]) if typ == "Float64" else self.set_int32([name], [value]))
        sts.append(self.exit())
        return sts

    def do_step(self, t, h=H):
        from fmpy.fmi3 import fmi3Boolean, fmi3Float64
        ev, term, early, last = fmi3Boolean(True), fmi3Boolean(True), fmi3Boolean(True), fmi3Float64()
        st = self.fn["fmi3DoStep"](self.c, t, h, False, ev, term, early, last)
        self.last_flags = (ev.value, term.value, early.value)
        return st

    def get_state(self):
        from fmpy.fmi3 import fmi3FMUState
        state = fmi3FMUState()
        return self.fn["fmi3GetFMUState"](self.c, ctypes.byref(state)), state

    def set_state(self, state):
        return self.fn["fmi3SetFMUState"](self.c, state)

    def serialize(self, state) -> bytes:
        size = ctypes.c_size_t()
        assert self.fn["fmi3SerializedFMUStateSize"](self.c, state, ctypes.byref(size)) == OK
        buf = (ctypes.c_uint8 * size.value)()
        assert self.fn["fmi3SerializeFMUState"](self.c, state, buf, size) == OK
        return bytes(buf)

    def deserialize(self, data: bytes):
        from fmpy.fmi3 import fmi3FMUState
        state = fmi3FMUState()
        buf = (ctypes.c_uint8 * len(data)).from_buffer_copy(data)
        return self.fn["fmi3DeserializeFMUState"](self.c, buf, len(data), ctypes.byref(state)), state

    def free(self):
        self.fn["fmi3FreeInstance"](self.c)
        self.slave.freeLibrary()


@pytest.fixture
def new3(fmus3, tmp_path):
    made = []

    def make(model, name=None):
        inst = Instance3(fmus3[model], tmp_path / f"{model}_{len(made)}", name or f"{model}_{len(made)}")
        made.append(inst)
        return inst

    yield make
    for inst in made:
        inst.free()


# --- the FMUs -------------------------------------------------------------------------------

@pytest.mark.parametrize("model", MODELS)
def test_fmpy_validates_the_fmi3_fmus(fmus3, model):
    assert validate_fmu(str(fmus3[model])) == []
    md = read_model_description(str(fmus3[model]))
    assert md.fmiVersion == "3.0" and md.coSimulation.modelIdentifier == model
    with zipfile.ZipFile(fmus3[model]) as zf:
        names = set(zf.namelist())
    cs = _xml_variables(fmus3[model])[1].find("CoSimulation").attrib
    assert {k: cs[k] for k in ("canGetAndSetFMUState", "canSerializeFMUState", "needsExecutionTool",
                               "canHandleVariableCommunicationStepSize")} == {
        "canGetAndSetFMUState": "true", "canSerializeFMUState": "true", "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true"}
    # our status shim is the Linux binary, pythonfmu3's wrapper beside it
    assert {f"binaries/x86_64-linux/{model}.so", f"binaries/x86_64-linux/{model}_pythonfmu.so"} <= names


def test_fmpy_simulate_fmu_runs_the_fmi3_plant_like_the_fmi2_plant(built, fmus3):
    """What an FMI tool does with one FMU: fmpy's own simulation loop, torques from a table."""
    import fmpy
    t = np.arange(0.0, 0.5 + H / 2, H)
    table = np.array(list(zip(t, 3.0 * np.sin(4 * t), 2.0 * np.cos(3 * t))),
                     dtype=[("time", float), ("tau_R", float), ("tau_L", float)])
    res = {fmi: fmpy.simulate_fmu(str(path), stop_time=0.5, step_size=H, input=table, output=list(POSE),
                                  start_values={"x0": 1.0})
           for fmi, path in ((2, built.files["WmrPlant"]), (3, fmus3["WmrPlant"]))}
    assert np.array_equal(res[3]["time"], res[2]["time"]) and len(res[2]) == 501
    for v in POSE:
        assert np.abs(res[3][v] - res[2][v]).max() <= 1e-12, v
    assert res[2]["x"][0] == 1.0 and np.ptp(res[2]["theta"]) > 1e-3   # the start value and inputs acted


def _xml_variables(path: Path):
    """{name: (tag, attributes)} of the modelDescription's variables, and the root."""
    import xml.etree.ElementTree as ET
    with zipfile.ZipFile(path) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
    if root.get("fmiVersion") == "2.0":
        out = {}
        for sv in root.iter("ScalarVariable"):
            typed = next(iter(sv))
            out[sv.get("name")] = (typed.tag, {**sv.attrib, **typed.attrib})
        return out, root
    out = {}
    for v in root.find("ModelVariables"):
        start = v.find("Start")      # a String's start is an element of its own in FMI 3.0
        out[v.get("name")] = (v.tag, {**v.attrib, **({"start": start.get("value")} if start is not None else {})})
    return out, root


@pytest.mark.parametrize("model", MODELS)
def test_fmi3_variables_are_the_fmi2_variables(built, fmus3, model):
    """One declaration, two FMI versions: the same names in the same order, causality,
    variability, unit, min, max, exact start and description; Real -> Float64, Integer ->
    Int32; FMI 3.0 adds the independent variable time (s)."""
    v2, root2 = _xml_variables(built.files[model])
    v3, root3 = _xml_variables(fmus3[model])
    assert v3.pop("time") == ("Float64", {"name": "time", "valueReference": "0", "description": "simulation time",
                                          "causality": "independent", "variability": "continuous", "unit": "s"})
    assert list(v3) == list(v2)
    tags = {"Real": "Float64", "Integer": "Int32", "String": "String"}
    keys = ("causality", "variability", "unit", "min", "max", "start", "description")
    for name, (tag2, a2) in v2.items():
        tag3, a3 = v3[name]
        assert tag3 == tags[tag2], name
        assert {k: a3.get(k) for k in keys} == {k: a2.get(k) for k in keys}, name
    assert len(v2) > 20 and sum(1 for _, a in v2.values() if a.get("min") is not None) >= 5
    units = {r: {u.get("name"): next(iter(u)).attrib for u in root.find("UnitDefinitions")}
             for r, root in (("2", root2), ("3", root3))}
    assert units["3"] == {**units["2"], "s": {"s": "1"}}
    assert root3.get("description") == root2.get("description")
    py = root3.find("Annotations/Annotation[@type='wmr-asmc-cosim']/Python")
    assert py is not None and py.get("version") == f"{sys.version_info[0]}.{sys.version_info[1]}"


# --- state --------------------------------------------------------------------------------

def _drive(inst, model, k0, k1):
    """Steps k0..k1-1 with inputs that make the internal states move; the outputs after each."""
    out_names = [n for n, v in inst.vars.items() if v.causality == "output"]
    ins = [n for n, v in inst.vars.items() if v.causality == "input"]
    rows = []
    for k in range(k0, k1):
        t = k * H
        vals = [1.0 + 0.5 * math.sin(7 * t + i) for i in range(len(ins))] if model not in PLANTS else \
               [2.0 * math.sin(3 * t), 1.5 * math.cos(2 * t)]
        if model not in PLANTS:       # a plausible measurement: the robot near the circle's start
            vals[:3] = [5.0 + 0.01 * k * H, -3.2 + 0.2 * t, math.pi / 2]
        assert inst.set_float64(ins, vals) == OK
        assert inst.do_step(t) == OK, inst.log
        st, y = inst.get_float64(out_names)
        assert st == OK
        rows.append(y)
    return rows


@pytest.mark.parametrize("model", MODELS)
def test_fmi3_state_get_set_and_serialize_replay_bit_identical(new3, model):
    a = new3(model)
    assert a.initialize() == [OK, OK]
    _drive(a, model, 0, 100)
    st, mid = a.get_state()
    assert st == OK
    first = _drive(a, model, 100, 200)
    assert a.set_state(mid) == OK
    assert _drive(a, model, 100, 200) == first              # set state: the same doubles again
    data = a.serialize(mid)
    b = new3(model)
    assert b.initialize() == [OK, OK]
    st, copy = b.deserialize(data)
    assert st == OK and b.set_state(copy) == OK
    assert _drive(b, model, 100, 200) == first              # serialized into another instance
    assert np.ptp(np.array(first), axis=0).max() > 1e-3      # and something moved
    assert not a.errors() and not b.errors()


# --- errors as FMI 2.0 reports them ----------------------------------------------------------

@pytest.mark.parametrize("model,name,value", [("AsmcController", "k3", -1.0), ("WmrPlant", "r", 0.0),
                                               ("DosmController", "trajectory", 9)])
def test_fmi3_bad_parameter_fails_exit_initialization_with_its_name(new3, model, name, value):
    inst = new3(model)
    sts = inst.initialize({name: value})
    assert sts[:-1] == [OK, OK] and sts[-1] == ERROR, (sts, inst.log)
    (err,) = inst.errors()
    assert f"{name} = {value!r}" in err and "invalid parameter" in err, err
    assert inst.do_step(0.0) == ERROR and "refused" in inst.errors()[-1]


def test_fmi3_non_finite_input_fails_the_step_naming_it(new3):
    inst = new3("WmrPlant")
    assert inst.initialize() == [OK, OK]
    assert inst.set_float64(["tau_R", "tau_L"], [float("nan"), 0.0]) == OK
    assert inst.do_step(0.0) == ERROR
    assert "input tau_R = nan at t = 0.0 s is not finite" in inst.errors()[-1]
    assert inst.last_flags == (False, False, False)   # set by the shim, not left to the host's memory
    assert inst.set_float64(["tau_R"], [1.0]) == OK and inst.do_step(0.0) == OK


def test_fmi3_wrong_calls_are_errors_never_fatal(new3):
    inst = new3("AsmcController")
    assert inst.do_step(0.0) == ERROR                               # before initialization
    assert inst.get_float64([10 ** 6])[0] == ERROR                  # unknown value reference
    from fmpy.fmi3 import fmi3Int64, fmi3ValueReference
    vr, out = (fmi3ValueReference * 1)(0), (fmi3Int64 * 1)()
    assert inst.fn["fmi3GetInt64"](inst.c, vr, 1, out, 1) == ERROR  # no Int64 variables
    assert inst.initialize() == [OK, OK]
    assert inst.set_float64(["k3"], [600.0]) == ERROR               # parameters are fixed
    assert inst.set_float64(["time"], [1.0]) == ERROR               # so is the independent variable
    assert all(s == ERROR for s, _ in inst.log)
    assert any("no Float64 variable has value reference 1000000" in m for m in inst.errors())
    assert any("no Int64 variables" in m for m in inst.errors())
    assert inst.do_step(0.0) == OK                                   # and it still runs


FATAL_CHILD = r"""
import json, sys
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave, fmi3Boolean, fmi3Float64, fmi3LogMessageCallback
md = read_model_description(sys.argv[1])
s = FMU3Slave(guid=md.guid, unzipDirectory=extract(sys.argv[1]), modelIdentifier="WmrPlant", instanceName="p")
log = []
cb = fmi3LogMessageCallback(lambda env, st, cat, msg: log.append([st, msg.decode()]))
s.instantiate(loggingOn=True, logMessage=cb)
f, c = s._functions, s.component
out = [f["fmi3SetFMUState"](c, None)]           # NULL state: a Python exception in the wrapper
b, t = fmi3Boolean(), fmi3Float64()
out.append(f["fmi3DoStep"](c, 0.0, 1e-3, False, b, b, b, t))
f["fmi3FreeInstance"](c)
print(json.dumps({"status": out, "log": log}))
"""


def test_fmi3_fatal_in_the_wrapper_is_guarded(fmus3):
    """pythonfmu3's wrapper releases the Python instance on an exception; the shim then
    refuses every call instead of letting the host crash."""
    proc = subprocess.run([sys.executable, "-c", FATAL_CHILD, str(fmus3["WmrPlant"])],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    res = json.loads(proc.stdout)
    assert res["status"] == [ERROR, ERROR], res
    texts = [m for _, m in res["log"]]
    assert any("failed fatally" in m for m in texts) and "refused" in texts[-1], texts


# --- the master ------------------------------------------------------------------------------

def _loop(built, fmus3, controller_fmi: int, plant_fmi: int, stop=5.0, start=0.0):
    """Our master on case 1 with each FMU of the given FMI version: (signal names, rows)."""
    instances, connections = system.closed_loop("asmc", built.fmus)
    folder = {2: built.fmus, 3: built.fmus3}
    instances = [FmuInstance(i.name, folder[controller_fmi if i.name == system.CONTROLLER else plant_fmi]
                             / Path(i.path).name, i.parameters) for i in instances]
    with Master(instances, H, start=start, connections=connections) as m:
        m.initialize()
        rows = []
        m.run(start + stop, on_block=lambda t, r: rows.append(r.copy()))
        return list(m.signal_names), np.concatenate(rows)


@pytest.fixture(scope="module")
def fmi2_loop(built):
    return _loop(built, None, 2, 2)


@pytest.mark.slow
def test_master_fmi3_loop_equals_the_fmi2_loop(built, fmus3, fmi2_loop):
    names2, rows2 = fmi2_loop
    names3, rows3 = _loop(built, fmus3, 3, 3)
    assert names3 == names2 and rows3.shape == rows2.shape == (5001, len(names2))
    pose = [names2.index(f"{system.PLANT}.{v}") for v in POSE]
    assert np.abs(rows3[:, pose] - rows2[:, pose]).max() <= 1e-12        # m, rad
    assert np.ptp(rows2[:, pose[0]]) > 0.5 and np.ptp(rows2[:, pose[2]]) > 1.0
    assert np.abs(rows3 - rows2).max() <= 1e-12 * max(1.0, np.abs(rows2).max())


@pytest.mark.slow
def test_a_mixed_system_fmi3_controller_fmi2_plant_runs(built, fmus3, fmi2_loop):
    names2, rows2 = fmi2_loop
    names, rows = _loop(built, fmus3, 3, 2)
    assert names == names2
    pose = [names2.index(f"{system.PLANT}.{v}") for v in POSE]
    assert np.abs(rows[:, pose] - rows2[:, pose]).max() <= 1e-12


def test_fmi3_start_time_reaches_the_model(built, fmus3):
    """pythonfmu3's wrapper drops fmi3EnterInitializationMode's start time; the status shim
    hands it on (the disturbance, slip and reference depend on t, and so do the plant's
    outputs before the first step): equal to FMI 2.0 from t0 = 2 s."""
    names2, rows2 = _loop(built, fmus3, 2, 2, stop=0.2, start=2.0)
    names3, rows3 = _loop(built, fmus3, 3, 3, stop=0.2, start=2.0)
    assert names3 == names2 and np.abs(rows3 - rows2).max() <= 1e-12 * max(1.0, np.abs(rows2).max())
    _, rows0 = _loop(built, fmus3, 3, 3, stop=0.2, start=0.0)
    assert np.abs(rows3 - rows0).max() > 1e-3          # the start time mattered


def test_master_names_the_fmi3_call_that_failed(built, fmus3):
    instances, connections = system.closed_loop("asmc", built.fmus3, None, {"trajectory": 1, "k3": -1.0})
    with Master(instances, H, connections=connections) as m:
        with pytest.raises(CosimError) as err:
            m.initialize()
    assert err.value.call == "fmi3ExitInitializationMode" and err.value.instance == system.CONTROLLER
    assert "k3 = -1.0" in str(err.value)


@pytest.mark.slow
def test_run_py_fmi3_gives_the_fmi2_metrics(run_py, built, fmus3, tmp_path):
    common = ["--scenario", "paper-circle", "--controller", "asmc", "--stop-time", "1"]
    p2 = run_py(*common, "--out", tmp_path / "fmi2")
    p3 = run_py(*common, "--fmi", "3", "--fmu-dir", built.fmus3, "--out", tmp_path / "fmi3")
    assert p2.returncode == 0 and p3.returncode == 0, p3.stderr
    (m2,), (m3,) = (json.loads((tmp_path / d / "metrics.json").read_text()) for d in ("fmi2", "fmi3"))
    for k in set(m2) - {"wall_s", "cpu_s"}:
        assert m3[k] == m2[k], k
    wrong = run_py(*common, "--fmi", "3", "--out", tmp_path / "wrong")   # the session's FMI 2.0 folder
    assert wrong.returncode == 2 and "is an FMI 2.0 FMU, not FMI 3.0" in wrong.stderr


BLOCKED = ("import sys; sys.modules['pythonfmu3'] = None; from fmu_src.build import main; "
           "sys.exit(main(sys.argv[1:]))")


def test_the_build_without_pythonfmu3_skips_fmi3_with_a_message(tmp_path):
    proc = subprocess.run([sys.executable, "-c", BLOCKED, "--out", str(tmp_path / "fmus"), "--only", "WmrPlant"],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "FMI 3.0 skipped" in proc.stderr and "pip install pythonfmu3" in proc.stderr
    assert (tmp_path / "fmus" / "WmrPlant.fmu").is_file() and not (tmp_path / "fmus3").exists()
    proc = subprocess.run([sys.executable, "-c", BLOCKED, "--fmi", "3", "--out", str(tmp_path / "fmus")],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 2 and "error:" in proc.stderr and "pythonfmu3" in proc.stderr


RUN_PY_BLOCKED = ("import runpy, sys; sys.modules['pythonfmu3'] = None; "
                  "sys.argv = ['cosim/run.py'] + sys.argv[1:]; runpy.run_path('cosim/run.py', run_name='__main__')")


def test_run_py_fmi3_without_pythonfmu3_says_how_to_get_it(tmp_path):
    proc = subprocess.run([sys.executable, "-c", RUN_PY_BLOCKED, "--fmi", "3", "--stop-time", "0.01",
                           "--out", str(tmp_path / "out"), "--no-progress"],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 2, proc.stderr
    assert "--fmi 3" in proc.stderr and "pip install pythonfmu3" in proc.stderr, proc.stderr
    assert not (tmp_path / "out").exists()
