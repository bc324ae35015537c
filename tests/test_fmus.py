"""The three FMUs (WmrPlant, AsmcController, DosmController) as an FMI 2.0 host sees them.

Built once per session into a temporary folder by fmu_src.build.build.  The host here is
plain fmpy with raw FMI calls (tests/fmu_helpers.py) and, where a crash must not take
pytest down, a standard-library ctypes host in a child process (tests/fmi_child.py).
Expected statuses follow the FMU's binary: with fmu_src/status_shim.c (Linux build with a
C compiler) a call that logged an error returns fmi2Error; pythonfmu's bare wrapper returns
fmi2OK there and fmi2Discard for a refused doStep (fmu_helpers.Fmu.error_status).

Tolerances: "exact" (==) wherever the same floating-point operations run in the same
order on the same machine (FMU vs FMU, state replay, in-process reference); 1e-9 m where
the issue states it; the XML start values are written with 16 significant digits, so
they are compared at rel 1e-15 (about 4 ulp).
"""
from __future__ import annotations

import ast
import importlib.util
import functools
import math
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu, validate_model_description
from hypothesis import strategies as st

from controller import registry
from controller.common import MEAS_NAMES, REF_NAMES, REF_UNITS
from controller.reference import CIRCLE, TRAJECTORY_NAMES
from cosim.engine.inprocess import run_closed_loop
from cosim.engine import CosimError, FmuInstance, Master, connect_by_name
from fmu_helpers import (CONTROLLERS, ERROR, FMI_STATUSES, FMU_NAMES, OK, Fmu, Instance, Loop,
                         check, finalize_pythonfmu_wrappers, run_child)
from plant import wmr as pwmr

PARAMS = {"WmrPlant": pwmr.PlantParams,
          **{c.model_id: c.params for c in registry.CONTROLLERS.values()}}
CASE1 = {"x0": 5.0, "y0": -3.2, "theta0": math.pi / 2}  # the paper's case 1 initial pose
H = 1e-3
NAN, INF = math.nan, math.inf


# --- fixtures ------------------------------------------------------------------------

@pytest.fixture(scope="session")
def fmus(fmu_files, tmp_path_factory):
    root = tmp_path_factory.mktemp("unzipped")
    return {name: Fmu(path, root / name) for name, path in fmu_files.items()}


@pytest.fixture(scope="session", autouse=True)
def _pythonfmu_exit_workaround():
    """After the last test: defuse pythonfmu 0.7's use after free at process exit
    (fmu_helpers.finalize_pythonfmu_wrappers), which otherwise aborts ~1 run in 10."""
    yield
    finalize_pythonfmu_wrappers()


@pytest.fixture
def new_instance(fmus):
    """Factory of instances that are all freed after the test (freeInstance is legal in every state)."""
    made = []

    def make(fmu_name: str, instance_name: str = ""):
        inst = Instance(fmus[fmu_name], instance_name or f"{fmu_name}_{len(made)}")
        made.append(inst)
        return inst

    yield make
    for inst in made:
        inst.free()


@pytest.fixture
def loops(fmus):
    """Factory of closed loops, closed after the test."""
    made = []

    def make(kind: str, tag: str = "", plant=None, ctrl=None):
        loop = Loop(fmus[CONTROLLERS[kind]], fmus["WmrPlant"], tag=tag,
                    ctrl_params={"trajectory": CIRCLE, **(ctrl or {})},
                    plant_params={**CASE1, **(plant or {})})
        made.append(loop)
        return loop

    yield make
    for loop in made:
        loop.close()


@functools.lru_cache(maxsize=None)
def reference(kind: str, stop: float = 5.0):
    """cosim.engine.inprocess.run_closed_loop for case 1: the models called directly, no FMI."""
    return run_closed_loop(kind, CIRCLE, stop, H, plant=dict(CASE1))


@functools.lru_cache(maxsize=None)
def validated(path: str) -> tuple:
    """fmpy's validate_fmu of one FMU file, once per process: the case-1 tests of every
    controller check the same WmrPlant.fmu (about 0.2 s a validation)."""
    return tuple(validate_fmu(path))


def param_meta(fmu_name: str):
    return {name: (default, meta) for name, default, meta in PARAMS[fmu_name].describe()}


# --- 1. fmpy validate -----------------------------------------------------------------

@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmpy_validate_finds_no_problems(fmu_files, name):
    script = Path(sys.executable).with_name("fmpy")
    cmd = [str(script)] if script.is_file() else [sys.executable, "-m", "fmpy.cli"]
    proc = subprocess.run(cmd + ["validate", str(fmu_files[name])], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "No problems found" in proc.stdout, proc.stdout
    md = read_model_description(str(fmu_files[name]))
    assert validate_model_description(md, validate_variable_names=True,
                                      validate_model_structure=True) == []


@pytest.mark.skipif(not sys.platform.startswith("linux") or not (shutil.which("cc") or shutil.which("gcc")),
                    reason="the status shim is built on Linux with a C compiler")
@pytest.mark.parametrize("name", FMU_NAMES)
def test_status_shim_is_the_fmu_binary(fmus, name):
    """fmu_src/build.py wraps pythonfmu's wrapper in fmu_src/status_shim.c; the status
    expectations below follow from which binary the FMU has."""
    assert fmus[name].has_status_shim


# --- 2. interface contract --------------------------------------------------------------

PLANT_REQUIRED_OUTPUTS = ("x", "y", "theta", "phi_dot_R", "phi_dot_L", "x_dot", "y_dot", "theta_dot",
                          "x_ddot", "y_ddot", "theta_ddot")
CTRL_REQUIRED_OUTPUTS = {
    "AsmcController": ("tau_R", "tau_L", "e_x", "e_y", "s_1", "s_2", "xi1_1", "xi1_2", "xi2_1", "xi2_2",
                       "tau2_1", "tau2_2"),
    "DosmController": ("tau_R", "tau_L", "e_x", "e_y", "s_v_R", "s_v_L"),
}


def test_plant_interface(fmus):
    p = fmus["WmrPlant"]
    assert p.names("input") == ["tau_R", "tau_L"]
    for n in ("tau_R", "tau_L"):
        v = p.vars[n]
        assert (v.type, v.variability, v.unit) == ("Real", "continuous", "N.m")
    outputs = p.names("output")
    assert set(PLANT_REQUIRED_OUTPUTS) <= set(outputs)
    assert outputs == list(pwmr.OUTPUT_NAMES + pwmr.TYRE_OUTPUT_NAMES)
    # a dimensionless output ("1") carries no unit in the modelDescription
    assert [p.vars[n].unit for n in outputs] == [None if u == "1" else u
                                                 for u in pwmr.OUTPUT_UNITS + pwmr.TYRE_OUTPUT_UNITS]
    assert all(p.vars[n].type == "Real" for n in outputs)
    for n in ("x0", "y0", "theta0"):
        v = p.vars[n]
        assert (v.causality, v.variability, v.type) == ("parameter", "fixed", "Real")
    assert (p.vars["x0"].unit, p.vars["y0"].unit, p.vars["theta0"].unit) == ("m", "m", "rad")


@pytest.mark.parametrize("name", sorted(CTRL_REQUIRED_OUTPUTS))
def test_controller_interface_connects_to_the_plant(fmus, name):
    c, p = fmus[name], fmus["WmrPlant"]
    inputs = c.names("input")
    assert inputs == list(MEAS_NAMES) + list(REF_NAMES)
    p_out = set(p.names("output"))
    shared = [n for n in inputs if n in p_out]
    assert shared == list(MEAS_NAMES)
    for n in shared:  # the same name means the same quantity: type and unit agree
        assert (c.vars[n].type, c.vars[n].unit) == (p.vars[n].type, p.vars[n].unit), n
    assert [c.vars[n].unit for n in REF_NAMES] == list(REF_UNITS)
    outputs = c.names("output")
    assert set(CTRL_REQUIRED_OUTPUTS[name]) <= set(outputs)
    assert outputs[:2] == ["tau_R", "tau_L"]
    assert all(c.vars[n].unit == "N.m" for n in ("tau_R", "tau_L"))
    # the master's default wiring gives exactly this connection table
    insts = [FmuInstance("ctrl", c.path), FmuInstance("plant", p.path)]
    conns = connect_by_name(insts, {"ctrl": c.md, "plant": p.md})
    got = {(k.src, k.src_var, k.dst, k.dst_var) for k in conns}
    want = {("plant", n, "ctrl", n) for n in MEAS_NAMES} | {("ctrl", n, "plant", n) for n in ("tau_R", "tau_L")}
    assert got == want


@pytest.mark.parametrize("name", sorted(CTRL_REQUIRED_OUTPUTS))
def test_trajectory_parameter(fmus, name):
    v = fmus[name].vars["trajectory"]
    assert (v.type, v.causality, v.variability) == ("Integer", "parameter", "fixed")
    assert (int(v.start), int(v.min), int(v.max)) == (1, 0, 5)
    assert (min(TRAJECTORY_NAMES), max(TRAJECTORY_NAMES), CIRCLE) == (0, 5, 1)
    assert v.description


_BASE = {"m": {"m": 1}, "s": {"s": 1}, "kg": {"kg": 1}, "rad": {"rad": 1}, "N": {"kg": 1, "m": 1, "s": -2}}


def base_exponents(unit: str) -> dict:
    """SI exponents of a unit written like 'N.m', 'kg.m2', '1/s2', 'm/s3' (independent of the adapters)."""
    num, _, den = unit.partition("/")
    exps: dict = {}
    for part, sign in ((num, 1), (den, -1)):
        if part in ("", "1"):
            continue
        for factor in part.split("."):
            m = re.fullmatch(r"([A-Za-z]+)(\d*)", factor)
            assert m and m.group(1) in _BASE, f"cannot parse unit {unit!r}"
            for b, e in _BASE[m.group(1)].items():
                exps[b] = exps.get(b, 0) + sign * int(m.group(2) or 1) * e
    return {k: v for k, v in exps.items() if v}


@pytest.mark.parametrize("name", FMU_NAMES)
def test_units_are_declared_and_every_parameter_is_described(fmus, name):
    f = fmus[name]
    declared = {u.name: u for u in f.md.unitDefinitions}
    for u in declared.values():
        bu = u.baseUnit
        got = {k: getattr(bu, k) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad") if getattr(bu, k)}
        assert got == base_exponents(u.name), u.name
        assert (bu.factor, bu.offset) == (1.0, 0.0)  # exact: SI units, no scaling
    for v in f.md.modelVariables:
        assert v.description, f"{v.name} has no description"
        if v.unit is not None:
            assert v.unit in declared, f"{v.name}: unit {v.unit} not in UnitDefinitions"
    meta = param_meta(name)
    params = f.names("parameter")
    assert set(params) == set(meta) | ({"trajectory"} if name != "WmrPlant" else set())
    for n in params:
        v = f.vars[n]
        unit = meta[n][1]["unit"] if n in meta else "1"
        if v.type == "Real" and unit != "1":
            assert v.unit == unit, n
        else:  # FMI 2.0 Integers carry no unit; dimensionless Reals need none
            assert v.unit is None, n


@pytest.mark.parametrize("name", FMU_NAMES)
def test_xml_parameter_defaults_and_ranges_match_the_dataclass(fmus, name):
    f = fmus[name]
    for n, (default, meta) in param_meta(name).items():
        v = f.vars[n]
        assert v.type == ("Integer" if meta["integer"] else "Real"), n
        assert (v.causality, v.variability) == ("parameter", "fixed"), n
        if v.type == "Integer":
            assert int(v.start) == default, n
        else:
            # pythonfmu writes 16 significant digits: within 1e-15 relative (about 4 ulp)
            assert float(v.start) == pytest.approx(default, rel=1e-15, abs=0.0), n
        if meta.get("choices"):
            lo, hi = min(meta["choices"]), max(meta["choices"])
        else:
            lo = None if meta["lo"] is None or meta["lo_open"] else meta["lo"]
            hi = None if meta["hi"] is None or meta["hi_open"] else meta["hi"]
        assert (None if v.min is None else float(v.min)) == lo, n  # exact: short literals
        assert (None if v.max is None else float(v.max)) == hi, n


def test_xml_start_values_round_trip_exactly(fmus):
    for name in FMU_NAMES:
        for n, (default, meta) in param_meta(name).items():
            if not meta["integer"]:
                assert float(fmus[name].vars[n].start) == default, f"{name}.{n}"  # exact


@pytest.mark.parametrize("name", FMU_NAMES)
def test_runtime_parameter_defaults_equal_the_dataclass_exactly(new_instance, name):
    inst = new_instance(name)
    meta = param_meta(name)
    reals = [n for n, (_, m) in meta.items() if not m["integer"]]
    ints = [n for n, (_, m) in meta.items() if m["integer"]]
    st, got_r = inst.get_real(reals)
    assert st == OK
    assert got_r == [meta[n][0] for n in reals]  # exact
    if name != "WmrPlant":
        ints.append("trajectory")
    st, got_i = inst.get_integer(ints)
    assert st == OK
    assert got_i == [meta[n][0] if n in meta else CIRCLE for n in ints]
    assert not inst.log.messages


@pytest.mark.parametrize("fmi", [2, 3])
def test_an_instance_makes_the_wrappers_variables_only_for_its_model_description(fmi):
    # fmu_src/variables.py: an instantiate or reset at run time declares its variables without the
    # wrapper's objects; to_xml registers them once, numbered as the core numbered them
    mod = pytest.importorskip("fmu_src.adapters" if fmi == 2 else "fmu_src.adapters3")
    for model_id, cls in mod.ADAPTERS.items():
        inst = cls(instance_name="x")
        decls = inst._decls
        assert len(inst.vars) == 0 and len(decls) > 10, model_id
        root = inst.to_xml()
        inst.to_xml()
        assert [v.name for v in inst.vars.values()] == [d[2] for d in decls], model_id
        written = {v.get("name"): int(v.get("valueReference")) for v in root.find("ModelVariables")}
        assert written == {d[2]: vr for vr, d in enumerate(decls)}, model_id
        # the core's own tables use the same numbers: inputs, outputs, parameters
        assert sorted(inst._in_index) == [written[n] for n, _, _ in cls.INPUTS], model_id
        assert sorted(inst._out_index) == [written[n] for n, _, _ in cls.OUTPUTS], model_id
        names = [n for n, _, m in cls.PARAMS.describe() if not m.get("integer")]
        assert all(written[n] in inst._rsetters for n in names), model_id


# --- 3. standard library only -----------------------------------------------------------

def _bundle_package(zf: zipfile.ZipFile) -> tuple:
    module = zf.read("resources/slavemodule.txt").decode().strip()
    entry = zf.read(f"resources/{module}.py").decode()
    m = re.search(r"^from (_wmr_[0-9a-f]+)\.fmu_src\.adapters import", entry, re.M)
    assert m, entry
    return module, m.group(1)


def _imported_roots(tree: ast.AST) -> set:
    roots = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            roots.add(node.module.split(".")[0])
    return roots


@pytest.mark.parametrize("name", FMU_NAMES + ("MujocoPlant",))
def test_bundled_sources_import_only_the_standard_library(fmu_files, name):
    with zipfile.ZipFile(fmu_files[name]) as zf:
        entry, pkg = _bundle_package(zf)
        allowed = set(sys.stdlib_module_names) | {"pythonfmu", pkg}
        files = [n for n in zf.namelist() if n.startswith("resources/") and not n.endswith("/")]
        # only Python sources, the wrapper's module name and the bytecode of those sources
        # (checked-hash .pyc, fmu_src/build.py _add_bytecode): nothing without its source
        tag = sys.implementation.cache_tag
        pycs = [n for n in files if n.endswith(f".{tag}.pyc")]
        assert pycs, "the FMU carries no bytecode"
        for n in pycs:
            folder, leaf = n.rsplit("/__pycache__/", 1)
            src = f"{folder}/{leaf[:-len(f'.{tag}.pyc')]}.py"
            assert src in files, n
            # PEP 552 flags 0b11: checked against the source's hash, so an edited source wins;
            # and the hash is its own source's (the build compiles a module once for every FMU)
            head = zf.read(n)[:16]
            assert int.from_bytes(head[4:8], "little") == 0b11, n
            assert head[8:16] == importlib.util.source_hash(zf.read(src)), n
        # and the MuJoCo plant's shipped MJCF (fmu_src/build.py RESOURCES)
        mjcf = {n for n in files if name == "MujocoPlant" and n.endswith(".xml") and n.count("/") == 2}
        assert all(n.endswith(".py") or n == "resources/slavemodule.txt" or n in pycs or n in mjcf
                   for n in files), files
        assert bool(mjcf) == (name == "MujocoPlant")
        bundled = {n[len(f"resources/{pkg}/"):] for n in files if n.startswith(f"resources/{pkg}/")}
        assert {"plant/wmr.py", "plant/params.py", "plant/robot.py", "controller/asmc.py",
                "controller/dosm.py", "controller/reference.py", "fmu_src/adapters.py"} <= bundled
        for n in files:
            if not n.endswith(".py"):
                continue
            tree = ast.parse(zf.read(n).decode("utf-8"), filename=n)
            bad = _imported_roots(tree) - allowed
            if n.startswith(f"resources/{pkg}/plant/mujoco/"):
                # plant/mujoco imports mujoco from the host's Python, lazily: only MujocoPlant
                # runs it (test_fmus_run_with_numpy_blocked_and_no_site_packages: the others never do)
                bad -= {"mujoco"}
            assert not bad, f"{n} imports {sorted(bad)}"
            # fmu_src/native.py imports by name, but only the compiled modules its manifest lists
            # under the FMU's own package, each checked against its source's hash: a default
            # build carries none (tests/test_compiled.py builds and loads them)
            if n == f"resources/{pkg}/fmu_src/native.py":
                assert not any("/_compiled/" in f for f in files), files
                continue
            if n.startswith(f"resources/{pkg}/") or n == f"resources/{entry}.py":
                # and no dynamic imports that the static check could not see
                for node in ast.walk(tree):
                    if isinstance(node, ast.Call):
                        fn = node.func
                        called = fn.id if isinstance(fn, ast.Name) else getattr(fn, "attr", "")
                        assert called not in ("__import__", "import_module"), f"{n}: dynamic import"


def test_fmus_run_with_numpy_blocked_and_no_site_packages(fmus):
    """A child ``python -I -S`` (no site-packages) blocks numpy before any FMU code is imported,
    runs both closed loops through ctypes, and reports what got imported."""
    p = fmus["WmrPlant"]
    watch = p.vrs(["x", "y"])
    progs = []
    for kind in ("asmc", "dosm"):
        c = fmus[CONTROLLERS[kind]]
        c_in = [n for n in c.names("input") if n in p.names("output")]
        prog = [["inst", "c", c.model_identifier], ["inst", "p", "WmrPlant"]]
        for i, f, params in (("c", c, {"trajectory": CIRCLE}), ("p", p, CASE1)):
            prog += [["setup", i, 0.0], ["enter", i]]
            prog += [["seti" if f.vars[n].type == "Integer" else "setr", i, [f.vr(n)], [v]]
                     for n, v in params.items()]
            prog.append(["exit", i])
        prog.append(["loop", "c", "p", 300, H, c.vrs(c_in), p.vrs(c_in), p.vrs(["tau_R", "tau_L"]),
                     c.vrs(["tau_R", "tau_L"]), watch])
        prog += [["term", "c"], ["term", "p"], ["free", "c"], ["free", "p"]]
        progs.append(prog)
    job = {"fmus": {n: f.child_spec() for n, f in fmus.items()}, "block": ["numpy"], "programs": progs}
    rc, lines, err = run_child(job)
    assert rc == 0, err
    *ops, done = lines
    assert done.get("done"), lines[-3:]
    assert len(ops) == sum(len(pr) for pr in progs)
    assert all(o["status"] == OK and "log" not in o for o in ops), [o for o in ops if o["status"] or "log" in o]
    assert done["blocked"] == []  # the FMUs never even tried to import numpy
    resources = tuple(str(Path(f.dir) / "resources") for f in fmus.values())
    bundled = {"pythonfmu"}
    for f in fmus.values():
        with zipfile.ZipFile(f.path) as zf:
            bundled |= set(_bundle_package(zf))  # the entry module and the _wmr_<hash> package
    for mod, path in done["modules"].items():
        root = mod.split(".")[0]
        if root in sys.stdlib_module_names or root in sys.builtin_module_names or mod == "__main__":
            continue
        assert root in bundled, f"{mod} ({path}) is neither standard library nor bundled in the FMU"
        assert path and path.startswith(resources), f"{mod} was loaded from {path}, not from an FMU"
    assert "numpy" not in done["modules"]
    # and the child computed what the models compute in-process (exact: the same code)
    loop_ops = [o for o in ops if "values" in o]
    for kind, o in zip(("asmc", "dosm"), loop_ops):
        ref = reference(kind, 5.0)
        assert o["values"] == [ref["x"][300], ref["y"][300]], kind


# --- 4. FMU state ------------------------------------------------------------------------

@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmu_state_capabilities(fmus, name):
    cs = fmus[name].md.coSimulation
    assert cs.canGetAndSetFMUstate is True and cs.canSerializeFMUstate is True
    assert cs.canBeInstantiatedOnlyOncePerProcess is False


# the lab plant: its noise generator, encoder counts, lag states and sensor hold are state too
LAB = {"sigma_pose": 0.002, "sigma_theta": 0.002, "sigma_vel": 0.02, "sigma_omega": 0.01,
       "sigma_acc": 0.2, "encoder_cpr": 2048, "tau_limit": 20.0, "motor_lag": 0.01,
       "sensor_period": 0.002, "noise_seed": 4}


@pytest.mark.slow   # 9000 FMU steps each: past the fast tier's "a few hundred steps" (docs/testing.md)
@pytest.mark.parametrize("lab", [False, True], ids=["ideal", "lab"])
@pytest.mark.parametrize("kind", sorted(CONTROLLERS))
def test_fmu_state_replay_is_bit_identical(fmus, loops, kind, lab):
    loop = loops(kind, "_orig" + ("_lab" if lab else ""), plant=LAB if lab else None)
    # saved at 3 s, a second into the slips of (28) (onset 2 s), replayed over 2 s
    loop.run(3000)
    saved = []
    for inst in (loop.ctrl, loop.plant):
        st, s = inst.get_state()
        check(st, inst, "getFMUstate")
        saved.append(s)
    first = loop.run(2000)                           # 3 s -> 5 s
    for inst, s in zip((loop.ctrl, loop.plant), saved):
        check(inst.set_state(s), inst, "setFMUstate")
    loop.k = 3000
    again = loop.run(2000)
    assert again == first                            # exact: every output of both FMUs, every step
    assert first[0][-1][loop.idx["x"]] != first[0][0][loop.idx["x"]]  # and the robot did move
    noisy = first[0][-1][loop.idx["x"]] != first[0][-1][loop.idx["x_true"]]
    assert noisy == lab                              # the lab variant did measure with noise

    # the same through serialization, into fresh instances initialized with other parameters:
    # only the deserialized state (which carries the parameters) can make them match
    blobs = []
    for inst, s in zip((loop.ctrl, loop.plant), saved):
        st, data = inst.serialize(s)
        check(st, inst, "serializeFMUstate")
        assert len(data) > 100
        blobs.append(data)
        check(inst.free_state(s), inst, "freeFMUstate")
    fresh = Loop(fmus[CONTROLLERS[kind]], fmus["WmrPlant"], tag="_fresh" + ("_lab" if lab else ""),
                 ctrl_params={"trajectory": 4, "m_G": 12.0}, plant_params={"x0": 0.0, "m_G": 8.0})
    try:
        for inst, data in zip((fresh.ctrl, fresh.plant), blobs):
            st, s = inst.deserialize(data)
            check(st, inst, "deSerializeFMUstate")
            check(inst.set_state(s), inst, "setFMUstate")
            check(inst.free_state(s), inst, "freeFMUstate")
        fresh.k = 3000
        assert fresh.run(2000) == first              # exact
        assert not fresh.ctrl.log.messages and not fresh.plant.log.messages
    finally:
        fresh.close()
    assert not loop.ctrl.log.messages and not loop.plant.log.messages



@pytest.mark.parametrize("kind,which", [("asmc", "plant"), ("dosm", "plant"),
                                        pytest.param("asmc", "ctrl"),
                                        pytest.param("dosm", "ctrl")])
def test_set_fmu_state_restores_the_outputs(loops, kind, which):
    loop = loops(kind, "_outputs")
    loop.run(500)
    inst = loop.plant if which == "plant" else loop.ctrl
    read = loop.read_plant if which == "plant" else loop.read_ctrl
    st, s = inst.get_state()
    check(st, inst, "getFMUstate")
    saved = read()
    assert any(v != 0.0 for v in saved)
    loop.run(10)
    check(inst.set_state(s), inst, "setFMUstate")
    inst.free_state(s)
    assert read() == saved                           # exact: the outputs are part of the state


# --- 5. independent instances -----------------------------------------------------------

INDEPENDENCE = (  # (tag, controller, plant overrides, controller overrides)
    ("A", "asmc", {}, {}),
    ("B", "asmc", {"x0": 4.0}, {"k3": 400.0}),
    ("C", "dosm", {}, {}),
    ("D", "dosm", {"y0": -2.0}, {"K_v": 15.0}),
)


def test_instances_do_not_share_state(loops):
    n = 2500  # past the slip onset at 2 s
    solo = {}
    for tag, kind, pl, ct in INDEPENDENCE:   # each loop alone in the process
        loop = loops(kind, f"_solo{tag}", plant=pl, ctrl=ct)
        solo[tag] = loop.run(n)
        loop.close()
    together = {tag: loops(kind, f"_mix{tag}", plant=pl, ctrl=ct) for tag, kind, pl, ct in INDEPENDENCE}
    rows = {tag: ([], []) for tag in together}
    for _ in range(n):                       # 8 instances alive, stepped interleaved
        for tag, loop in together.items():
            rows[tag][0].append(loop.read_plant())
            loop.step()
            rows[tag][1].append(list(loop.c_y))
    for tag, loop in together.items():
        rows[tag][0].append(loop.read_plant())
        assert rows[tag] == solo[tag], tag   # exact
    ix = together["A"].idx["x"]
    # the parameters did take effect: B starts 1 m further left (x0 = 4 m instead of 5 m)
    assert solo["A"][0][0][ix] - solo["B"][0][0][ix] == pytest.approx(1.0, abs=1e-12)
    assert abs(solo["A"][0][-1][ix] - solo["B"][0][-1][ix]) > 1e-3
    assert solo["A"][1][1000] != solo["B"][1][1000] and solo["C"][1][1000] != solo["D"][1][1000]
    # ... and instances of different FMUs in one process still reproduce the in-process reference
    for tag, kind in (("A", "asmc"), ("C", "dosm")):
        ref = reference(kind, 5.0)
        got = np.array([r[ix] for r in solo[tag][0]])
        assert np.max(np.abs(got - ref["x"][: n + 1])) <= 1e-9


# --- 6. bad input ----------------------------------------------------------------------

BAD_PARAMS = (  # (FMU, variable, value, the allowed range as the message must state it)
    ("WmrPlant", "r", 0.0, "a finite number in (0.0, inf)"),
    ("WmrPlant", "m_G", -10.0, "a finite number in (0.0, inf)"),
    ("WmrPlant", "x0", NAN, "a finite number in (-inf, inf)"),
    ("WmrPlant", "n_substeps", 0, "an integer in [1, 100000]"),
    ("AsmcController", "trajectory", 9, "one of 0 (inputs), 1 (circle), 2 (trifolium), "
     "3 (trifolium-printed), 4 (line), 5 (figure-eight)"),
    ("DosmController", "trajectory", -1, "one of 0 (inputs), 1 (circle)"),
    ("AsmcController", "lam", INF, "a finite number in (0.0, inf)"),
    ("DosmController", "K_s", -INF, "a finite number in [0.0, inf)"),
)


@pytest.mark.parametrize("fmu,var,value,allowed", BAD_PARAMS, ids=[f"{f}-{v}" for f, v, *_ in BAD_PARAMS])
def test_invalid_parameter_is_logged_and_the_run_cannot_proceed(new_instance, fmu, var, value, allowed):
    inst = new_instance(fmu)
    assert inst.setup(0.0) == OK and inst.enter_init() == OK
    if inst.fmu.vars[var].type == "Real":
        assert inst.set_real([var], [value]) == OK
    else:
        assert inst.set_integer([var], [value]) == OK
    # fmi2Error through the status shim; the bare wrapper has no error path here (fmi2OK)
    assert inst.exit_init() == inst.fmu.error_status
    errors = inst.log.errors()
    assert len(errors) == 1, inst.log.text()
    assert f"{var} = {value!r}" in errors[0], errors[0]
    assert allowed in errors[0], errors[0]
    assert inst.do_step(0.0, H) == inst.fmu.refused_step_status, inst.log.text()
    assert "refused" in inst.log.errors()[-1]
    assert inst.terminate() == OK


NON_FINITE_INPUTS = (("WmrPlant", "tau_L", INF), ("WmrPlant", "tau_R", NAN),
                     ("AsmcController", "x", NAN), ("DosmController", "phi_dot_R", -INF))


@pytest.mark.parametrize("fmu,var,value", NON_FINITE_INPUTS, ids=[f"{f}-{v}" for f, v, _ in NON_FINITE_INPUTS])
def test_non_finite_input_is_refused_and_teardown_is_safe(new_instance, fmu, var, value):
    inst = new_instance(fmu)
    assert inst.initialize() == [OK, OK, OK]
    for k in range(3):
        assert inst.do_step(k * H, H) == OK
    assert inst.set_real([var], [value]) == OK
    assert inst.do_step(0.003, H) == inst.fmu.refused_step_status
    (msg,) = inst.log.errors()
    assert f"input {var} = {value!r}" in msg and "at t = 0.003 s" in msg, msg
    assert inst.terminate() == OK
    inst.free()  # survived: freeInstance after a refused step


def test_do_step_before_initialization(new_instance):
    for name in FMU_NAMES:
        inst = new_instance(name)
        st = inst.do_step(0.0, H)
        assert st in FMI_STATUSES and st == inst.fmu.refused_step_status
        (msg,) = inst.log.errors()
        assert "doStep" in msg and "instantiated" in msg, msg


def test_set_fixed_parameter_after_initialization_is_refused(new_instance):
    inst = new_instance("WmrPlant")
    assert inst.initialize({"r": 0.2}) == [OK, OK, OK, OK]
    st = inst.set_real(["r"], [0.3])
    assert st in FMI_STATUSES and st == inst.fmu.error_status
    (msg,) = inst.log.errors()
    assert "parameter r is fixed" in msg and "0.3" in msg, msg
    assert inst.get_real(["r"]) == (OK, [0.2])  # exact: unchanged
    ctrl = new_instance("AsmcController")
    assert ctrl.initialize() == [OK, OK, OK]
    assert ctrl.set_integer(["trajectory"], [2]) == ctrl.fmu.error_status
    assert "parameter trajectory is fixed" in ctrl.log.errors()[-1]
    assert ctrl.get_integer(["trajectory"]) == (OK, [CIRCLE])


@pytest.mark.parametrize("name", FMU_NAMES)
def test_unknown_value_references_are_logged(new_instance, name):
    inst = new_instance(name)
    assert inst.initialize() == [OK, OK, OK]
    f = inst.fmu
    unknown = max(v.valueReference for v in f.md.modelVariables) + 1
    known_real = f.vr(f.names("output")[0])
    err = f.error_status
    st, vals = inst.get_real([known_real, unknown])
    assert st in FMI_STATUSES and st == err
    assert math.isfinite(vals[0]) and math.isnan(vals[1])
    assert f"value reference {unknown}" in inst.log.errors()[-1]
    assert inst.set_real([unknown], [1.0]) == err
    assert f"value reference {unknown}" in inst.log.errors()[-1]
    st, ints = inst.get_integer([unknown])
    assert st == err and ints == [0]
    assert f"value reference {unknown}" in inst.log.errors()[-1]
    # a Real asked for as an Integer is unknown as an Integer
    st, ints = inst.get_integer([known_real])
    assert st == err and f"value reference {known_real}" in inst.log.errors()[-1]
    assert len(inst.log.errors()) == 4
    assert inst.do_step(0.0, H) == OK  # and nothing of this hurt the instance


def test_initialization_calls_out_of_order(new_instance):
    inst = new_instance("WmrPlant")
    err = inst.fmu.error_status
    assert inst.exit_init() == err
    assert "exitInitializationMode called in instantiated" in inst.log.errors()[-1]
    assert inst.enter_init() == err
    assert "enterInitializationMode called in failed" in inst.log.errors()[-1]
    assert inst.do_step(0.0, H) == inst.fmu.refused_step_status
    other = new_instance("DosmController")
    assert other.initialize() == [OK, OK, OK]
    assert other.enter_init() == err
    assert "enterInitializationMode called in running" in other.log.errors()[-1]
    assert other.do_step(0.0, H) == OK


def test_do_step_at_a_nan_time_is_refused_like_any_wrong_time(new_instance):
    inst = new_instance("WmrPlant")
    assert inst.initialize() == [OK, OK, OK]
    assert inst.do_step(NAN, H) == inst.fmu.refused_step_status
    assert "expected communication point" in inst.log.errors()[-1], inst.log.text()
    assert inst.do_step(0.0, H) == OK


def test_setup_experiment_after_initialization_is_refused(new_instance):
    inst = new_instance("WmrPlant")
    assert inst.initialize() == [OK, OK, OK]
    assert inst.setup(5.0) == inst.fmu.error_status
    assert inst.log.errors(), "no error logged"
    assert inst.do_step(0.0, H) == OK


def test_after_a_fatal_error_every_call_is_refused_and_free_is_safe(fmus):
    """The status shim's guard: once pythonfmu's wrapper has failed fatally (and freed the
    Python instance), calls are answered with fmi2Error instead of crashing the host."""
    f = fmus["WmrPlant"]
    if not f.has_status_shim:
        pytest.skip("pythonfmu's bare wrapper crashes the host here; the status shim guards it")
    prog = [["inst", "a", "WmrPlant"], ["setup", "a", 0.0], ["enter", "a"], ["exit", "a"],
            ["setnull", "a"], ["step", "a", 0.0, H], ["getr", "a", f.vrs(["x"])], ["gets", "a"],
            ["term", "a"], ["free", "a"]]
    rc, lines, err = run_child({"fmus": {"WmrPlant": f.child_spec()}, "programs": [prog]})
    assert rc == 0, err
    st = [ln["status"] for ln in lines[:-1]]
    assert st == [OK, OK, OK, OK, ERROR, ERROR, ERROR, ERROR, ERROR, OK], lines
    assert "failed fatally" in lines[4]["log"][-1][1]
    assert all("refused" in ln["log"][-1][1] for ln in lines[5:9]), lines


PRINTF_CHILD = r"""
import sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
path = sys.argv[1]
md = read_model_description(path)
s = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
              instanceName="plant%s%s%s%s%n")
s.instantiate(loggingOn=True)          # fmpy's default callbacks: printf-formatting logger proxy
print("status", s._functions["fmi2DoStep"](s.component, 0.0, 1e-3, 1), flush=True)
s._functions["fmi2FreeInstance"](s.component)
"""


def test_printf_conversions_in_the_instance_name_are_logged_safely(fmu_files):
    proc = subprocess.run([sys.executable, "-c", PRINTF_CHILD, str(fmu_files["WmrPlant"])],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, f"child died with {proc.returncode}"
    # a refused doStep: fmi2Error through the status shim (fmi2Discard from a bare wrapper)
    assert ("status 3" in proc.stdout or "status 2" in proc.stdout), proc.stdout
    assert "plant%s%s%s%s%n: doStep" in proc.stdout, proc.stdout


# --- 7. random call sequences, in a child process ----------------------------------------

_ODD_FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                        st.sampled_from([0.0, -0.0, 1e-3, -1e-3, 1.0, 1e300, -1e300, 5e-324, NAN, INF, -INF]))
_INTS = st.one_of(st.integers(-3, 12), st.sampled_from([-2 ** 31, 2 ** 31 - 1]))


def _sequences(f: Fmu):
    """Strategy: one call sequence on a fresh instance of ``f`` (ops of tests/fmi_child.py)."""
    reals = [v.valueReference for v in f.md.modelVariables if v.type == "Real"]
    ints = [v.valueReference for v in f.md.modelVariables if v.type == "Integer"]
    top = max(reals + ints)
    unknown = [top + 1, top + 50, 10 ** 6, 2 ** 31 - 1]
    any_vr = st.sampled_from(reals + ints + unknown)
    real_vr = st.one_of(st.sampled_from(reals), any_vr)
    int_vr = st.one_of(st.sampled_from(ints), any_vr)
    traj = [f.vr("trajectory")] if "trajectory" in f.vars else ints

    def pairs(vr, val):
        return st.lists(st.tuples(vr, val), max_size=3).map(lambda ps: ([p[0] for p in ps], [p[1] for p in ps]))

    op = st.one_of(
        st.tuples(st.just("setup"), st.one_of(st.just(0.0), _ODD_FLOATS)).map(lambda t: ["setup", "a", t[1]]),
        st.sampled_from([["enter", "a"], ["exit", "a"], ["term", "a"], ["gets", "a"], ["gets", "a"]]),
        pairs(real_vr, _ODD_FLOATS).map(lambda p: ["setr", "a", p[0], p[1]]),
        st.lists(any_vr, max_size=3).map(lambda v: ["getr", "a", v]),
        pairs(st.one_of(st.sampled_from(traj), int_vr), _INTS).map(lambda p: ["seti", "a", p[0], p[1]]),
        st.lists(int_vr, max_size=3).map(lambda v: ["geti", "a", v]),
        st.tuples(st.one_of(st.none(), st.none(), _ODD_FLOATS),
                  st.one_of(st.sampled_from([1e-3, 1e-3, 1e-2, 0.5]), _ODD_FLOATS)
                  ).map(lambda t: ["step", "a", t[0], t[1]]),
        st.just(["step", "a", None, 1e-3]),
        st.integers(0, 3).map(lambda k: ["sets", "a", k]),
        st.integers(0, 3).map(lambda k: ["frees", "a", k]),
        st.tuples(st.integers(0, 3), st.one_of(st.none(), st.integers(0, 60))).map(
            lambda t: ["ser", "a", t[0], t[1]]),
    )
    params = [v.valueReference for v in f.md.modelVariables if v.causality == "parameter"]
    real_params = st.sampled_from([vr for vr in params if vr in reals])
    set_param = st.one_of(
        pairs(real_params, st.one_of(st.floats(0.01, 10.0), _ODD_FLOATS)).map(lambda p: ["setr", "a", *p]),
        pairs(st.sampled_from([vr for vr in params if vr in ints]), _INTS).map(lambda p: ["seti", "a", *p]))
    # none, a proper initialization, or one with parameters (valid or not) set in initialization mode
    init = st.one_of(st.just([]), st.lists(set_param, max_size=3).map(
        lambda ps: [["setup", "a", 0.0], ["enter", "a"], *ps, ["exit", "a"]]))
    # after it, half the calls are what a running host does: steps and FMU state handling
    running = st.one_of(st.just(["step", "a", None, 1e-3]), st.just(["gets", "a"]),
                        st.integers(0, 3).map(lambda k: ["sets", "a", k]),
                        st.integers(0, 3).map(lambda k: ["ser", "a", k, None]))
    chaos = st.tuples(st.lists(op, max_size=5), init, st.lists(st.one_of(op, running), max_size=25)).map(
        lambda t: [["inst", "a", f.model_identifier], *t[0], *t[1], *t[2]])
    # mostly what a host does, so that the FMU is running when odd calls come in
    legal = st.lists(st.one_of(running, running, running, op), max_size=30).map(
        lambda ops: [["inst", "a", f.model_identifier], ["setup", "a", 0.0], ["enter", "a"], ["exit", "a"], *ops])
    return st.one_of(chaos, legal)


# (random call sequences on every FMU: tests/test_fuzz_fmi.py)


# --- 8. integration: case 1 over plain fmpy and over the master ---------------------------

def _xy_error(x, y, ref):
    return max(float(np.max(np.abs(np.asarray(x) - ref["x"]))), float(np.max(np.abs(np.asarray(y) - ref["y"]))))


@pytest.mark.parametrize("kind", sorted(CONTROLLERS))
def test_case1_over_plain_fmpy_matches_the_inprocess_loop(fmu_files, loops, kind):
    for name in ("WmrPlant", CONTROLLERS[kind]):
        assert validated(str(fmu_files[name])) == ()
    loop = loops(kind, "_case1")
    plant_rows, ctrl_rows = loop.run(3000)            # a second past the slip onset at 2 s
    ref = reference(kind, 3.0)
    assert len(plant_rows) == len(ref["x"]) == 3001
    x = [r[loop.idx["x"]] for r in plant_rows]
    y = [r[loop.idx["y"]] for r in plant_rows]
    assert _xy_error(x, y, ref) <= 1e-9  # m
    i_tau = loop.c_out_names.index("tau_R")
    assert np.max(np.abs(np.array([r[i_tau] for r in ctrl_rows]) - ref["tau_R"][:-1])) <= 1e-9  # N.m
    assert math.hypot(x[-1] - x[0], y[-1] - y[0]) > 1.0  # the robot really drove (m)


def _master_run(fmu_files, kind, order):
    insts = [FmuInstance("ctrl", fmu_files[CONTROLLERS[kind]], {"trajectory": CIRCLE}),
             FmuInstance("plant", fmu_files["WmrPlant"], dict(CASE1))]
    blocks = []
    with Master(insts, step=H, order=order) as m:
        m.initialize()
        assert m.run(3.0, on_block=lambda t, r: blocks.append((t.copy(), r.copy()))) == 3000
        names = m.signal_names
    times = np.concatenate([b[0] for b in blocks])
    rows = np.concatenate([b[1] for b in blocks])
    return times, rows[:, names.index("plant.x")], rows[:, names.index("plant.y")]


@pytest.mark.parametrize("kind", sorted(CONTROLLERS))
def test_case1_over_the_master(fmu_files, kind):
    ref = reference(kind, 3.0)
    times, x, y = _master_run(fmu_files, kind, "gauss-seidel")
    assert np.max(np.abs(times - ref["time"])) <= 1e-12  # s
    assert _xy_error(x, y, ref) <= 1e-9  # m
    times, x, y = _master_run(fmu_files, kind, "jacobi")
    assert len(x) == 3001 and np.all(np.isfinite(x)) and np.all(np.isfinite(y))
    # one period of computation delay: close to, not equal to, the reference
    assert math.hypot(x[-1] - ref["x"][-1], y[-1] - ref["y"][-1]) <= 0.2  # m


def test_the_plant_fmu_on_tyres_is_the_inprocess_tyre_plant(fmu_files):
    # tyre_model = 1 through the FMU: the same floats as the models called directly, the tyre
    # outputs included; the rolling plant reports 0 for them
    grip = {}
    for tyres, plant, stop in ((1, dict(CASE1, tyre_model=1, tau_limit=20.0), 1.0), (0, dict(CASE1), 0.1)):
        insts = [FmuInstance("ctrl", fmu_files[CONTROLLERS["asmc"]], {"trajectory": CIRCLE}),
                 FmuInstance("plant", fmu_files["WmrPlant"], plant)]
        blocks = []
        with Master(insts, step=H, order="gauss-seidel") as m:
            m.initialize()
            m.run(stop, on_block=lambda t, r: blocks.append(r.copy()))
            names = m.signal_names
        rows = np.concatenate(blocks)
        ref = run_closed_loop("asmc", CIRCLE, stop, H, plant=plant)
        assert rows.shape[0] == len(ref["x"])
        for n in pwmr.TYRE_OUTPUT_NAMES + ("x", "y", "phi_dot_R", "v", "eta_dot"):
            got = rows[:, names.index(f"plant.{n}")]
            want = ref[n] if tyres or n not in pwmr.TYRE_OUTPUT_NAMES else np.zeros_like(got)
            assert np.max(np.abs(got - want)) <= 1e-9, (tyres, n)
        grip[tyres] = float(np.max(rows[:, names.index("plant.grip_use_R")]))
    # case 1's catch-up at 20 N.m slides the tyres (full grip used); rolling wheels report 0
    assert grip[1] >= 0.99 and grip[0] == 0.0


def test_master_reports_the_fmu_that_failed(fmu_files):
    """Each unit's messages reach its own logger (fmpy's logger proxy, with its one global
    target, once sent them all to the unit created last and blamed the plant here)."""
    insts = [FmuInstance("ctrl", fmu_files["AsmcController"], {"trajectory": 9}),
             FmuInstance("plant", fmu_files["WmrPlant"], dict(CASE1))]
    with Master(insts, step=H) as m:
        with pytest.raises(CosimError) as err:
            m.initialize()
        assert any("trajectory = 9" in msg for msg in m.units["ctrl"].logger.messages)
    assert err.value.instance == "ctrl", str(err.value)


def test_bytecode_goes_beside_the_bundled_source_under_a_pycache_prefix(tmp_path, monkeypatch):
    """PYTHONPYCACHEPREFIX (sys.pycache_prefix) moves a Python's own .pyc elsewhere; an FMU's
    bundled bytecode must still sit in resources/.../__pycache__/, where its importer looks."""
    from fmu_src import build
    monkeypatch.setattr(sys, "pycache_prefix", str(tmp_path / "prefix"))
    fmu = tmp_path / "x.fmu"
    source = b"X = 6 * 7\n"
    with zipfile.ZipFile(fmu, "w") as zf:
        zf.writestr("resources/pkg/mod.py", source)
        zf.writestr("modelDescription.xml", b"<fmiModelDescription/>")
    build._add_bytecode(fmu)
    tag = sys.implementation.cache_tag
    with zipfile.ZipFile(fmu) as zf:
        names = set(zf.namelist())
        pyc = zf.read(f"resources/pkg/__pycache__/mod.{tag}.pyc")
    assert names == {"resources/pkg/mod.py", "modelDescription.xml", f"resources/pkg/__pycache__/mod.{tag}.pyc"}
    assert pyc[8:16] == importlib.util.source_hash(source)
    assert not list((tmp_path / "prefix").rglob("mod.*.pyc"))
