"""The ReferenceGenerator FMU (FMI 2.0 and 3.0): its interface, outputs equal to
controller/paths at every communication point (exact: the same code in the same process),
path files through the String parameter path_file, bad paths as an error status with the
reason in the log, its state, and the closed loop with a controller at trajectory = 0.
"""
from __future__ import annotations

import math
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu

from controller.common import REF_NAMES, REF_UNITS
from controller.paths import ReferenceParams, load_path_file, make_path
from cosim.engine.master import FmuInstance, Master

pytestmark = pytest.mark.slow      # every test here needs the session's FMU build
ROUTE = "x,y,stop\n0,0,0\n3,0,0\n3,2,1\n0,2,0\n"
CASE1 = {"x0": 5.0, "y0": -3.2, "theta0": math.pi / 2}


@pytest.fixture(scope="module")
def ref_fmus(built):
    return {2: built.files["ReferenceGenerator"], 3: built.fmus3 / "ReferenceGenerator.fmu"}


@pytest.mark.parametrize("fmi", [2, 3])
def test_validates_has_the_status_shim_and_the_controllers_input_names(ref_fmus, fmi):
    path = ref_fmus[fmi]
    proc = subprocess.run([sys.executable, "-m", "fmpy.cli", "validate", str(path)], capture_output=True,
                          text=True, timeout=120)
    assert "No problems found" in proc.stdout, proc.stdout + proc.stderr
    with zipfile.ZipFile(path) as zf:
        names = zf.namelist()
    plat = "linux64" if fmi == 2 else "x86_64-linux"
    assert f"binaries/{plat}/ReferenceGenerator_pythonfmu.so" in names     # the shim wraps it
    md = read_model_description(str(path))
    outs = [v for v in md.modelVariables if v.causality == "output"]
    assert [v.name for v in outs] == list(REF_NAMES)
    assert [v.unit for v in outs] == list(REF_UNITS)
    params = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
    assert set(params) == {n for n, _, _ in ReferenceParams.describe()} | {"path_file"}
    assert params["path_file"].type == "String"
    ctrl = read_model_description(str(path.with_name("AsmcController.fmu")))
    inputs = {v.name: v.unit for v in ctrl.modelVariables if v.causality == "input"}
    assert all(inputs[v.name] == v.unit for v in outs)       # connect by name, same units


@pytest.mark.parametrize("fmi", [2, 3])
def test_outputs_equal_the_path_exactly(ref_fmus, fmi, tmp_path):
    route = tmp_path / "route.csv"
    route.write_text(ROUTE)
    cases = [({"curve": 1}, make_path(ReferenceParams())),
             ({"curve": 5, "eight_size": 2.0}, make_path(ReferenceParams(curve=5, eight_size=2.0))),
             ({"curve": 0, "path_file": str(route)}, load_path_file(route, ReferenceParams(curve=0)))]
    for start, path in cases:
        stop = min(path.t_end + 1.0, 30.0)
        res = simulate_fmu(str(ref_fmus[fmi]), stop_time=stop, step_size=0.01, output_interval=0.01,
                           start_values=start)
        for row in res[::7]:
            assert tuple(row)[1:] == path.sample_full(float(row[0])), (start, row[0])   # exact


def _error_of(fmu, start, capfd):
    with pytest.raises(Exception, match=r"status 3"):
        simulate_fmu(str(fmu), stop_time=0.1, step_size=0.01, start_values=start, debug_logging=True)
    return capfd.readouterr().out


@pytest.mark.parametrize("fmi", [2, 3])
def test_bad_paths_are_an_error_status_with_the_reason(ref_fmus, fmi, tmp_path, capfd):
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y\n0,0\n1,oops\n")
    rep = tmp_path / "rep.csv"
    rep.write_text("x,y\n0,0\n1,0\n1,0\n")
    timed = tmp_path / "timed.csv"
    timed.write_text("t,x,y\n0,0,0\n1,1,0\n1,2,0\n")
    for start, reason in (
            ({"curve": 0, "path_file": str(tmp_path / "nope.csv")}, "nope.csv' not found"),
            ({"curve": 0, "path_file": str(bad)}, "line 3, column 2 (y): 'oops' is not a number"),
            ({"curve": 0, "path_file": str(rep)}, "waypoint 3 (1.0, 0.0) repeats waypoint 2"),
            ({"curve": 0, "path_file": str(timed)}, "t = 1.0 s does not increase"),
            ({"curve": 0}, "curve = 0 (path) needs path_file"),
            ({"curve": 1, "path_file": str(bad)}, "is read only with curve = 0"),
            ({"curve": 1, "j_max": 0.0}, "j_max = 0.0 is out of range")):
        out = _error_of(ref_fmus[fmi], start, capfd)
        assert reason in out, (start, out)


def test_state_is_time_and_parameters(ref_fmus, tmp_path):
    """Stateless given t: a saved state brought back gives the same outputs."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(str(ref_fmus[2]))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(ref_fmus[2]), str(tmp_path / "x")),
                    modelIdentifier="ReferenceGenerator", instanceName="r")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setInteger([vr["curve"]], [2])
    fmu.exitInitializationMode()
    outs = [vr[n] for n in REF_NAMES]
    for k in range(10):
        fmu.doStep(k * 0.1, 0.1)
    st = fmu.getFMUstate()
    fmu.doStep(1.0, 0.1)
    want = fmu.getReal(outs)
    fmu.setFMUstate(st)
    fmu.doStep(1.0, 0.1)
    assert fmu.getReal(outs) == want == list(make_path(ReferenceParams(curve=2)).sample_full(1.1))
    fmu.terminate()
    fmu.freeInstance()


def _xy(fmu_files, ctrl_params, with_ref, stop):
    insts = [FmuInstance("ctrl", fmu_files["AsmcController"], ctrl_params),
             FmuInstance("plant", fmu_files["WmrPlant"], dict(CASE1))]
    if with_ref:   # last: in Gauss-Seidel order the controller reads ref(t_k) (stateless, no inputs)
        insts.append(FmuInstance("ref", fmu_files["ReferenceGenerator"], {"curve": 1}))
    blocks = []
    with Master(insts, step=1e-3) as m:
        m.initialize()
        m.run(stop, on_block=lambda t, r: blocks.append(r.copy()))
        names = m.signal_names
    rows = np.concatenate(blocks)
    return rows[:, names.index("plant.x")], rows[:, names.index("plant.y")]


def test_controller_fed_by_the_reference_fmu_equals_trajectory_1(fmu_files):
    # half a lap of the 20 s circle: past the slip onset (2 s) and the reference heading's
    # wrap through +-pi (5 s); a second lap repeats the first
    stop = 10.0
    x1, y1 = _xy(fmu_files, {"trajectory": 1}, False, stop)
    for rh in (0, 1):
        x0, y0 = _xy(fmu_files, {"trajectory": 0, "ref_heading": rh}, True, stop)
        # a row holds the last FMU's outputs at t_k and the others' newest (cosim/engine/master.py): with
        # the reference last, the plant's row k is its state at t_k+1, so the rows shift by one
        assert len(x0) == len(x1) == 10001
        dev = max(np.max(np.abs(x0[:-1] - x1[1:])), np.max(np.abs(y0[:-1] - y1[1:])))
        assert dev <= 1e-12, (rh, dev)
        assert max(abs(x0[-1] - x1[-1]), abs(y0[-1] - y1[-1])) <= 1e-12
