"""MujocoPlant.fmu (fmu_src/cores/mujoco.py) and the agreement of the two physics.

The FMUs are the session's build (tests/conftest.py); every test here builds or runs FMUs,
or simulates 20 s, so all are slow.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")

from cosim.engine import CosimError, Master  # noqa: E402
from cosim.engine.inprocess import run_closed_loop  # noqa: E402
from cosim.engine.system import closed_loop  # noqa: E402
from fmu_helpers import Fmu, Loop, check  # noqa: E402

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parent.parent
CASE1 = {"x0": 5.0, "y0": -3.2, "theta0": math.pi / 2}
LAB = {"sigma_pose": 0.002, "sigma_theta": 0.002, "sigma_vel": 0.02, "sigma_omega": 0.01,
       "sigma_acc": 0.2, "encoder_cpr": 2048, "tau_limit": 20.0, "motor_lag": 0.01,
       "sensor_period": 0.002, "noise_seed": 4}


@pytest.fixture(scope="module")
def mj_fmus(fmu_files, tmp_path_factory):
    root = tmp_path_factory.mktemp("mujoco_unzipped")
    return {n: Fmu(fmu_files[n], root / n) for n in ("MujocoPlant", "AsmcController")}


def _master(fmu_dir, plant, ctrl=None, fmi_dir=None):
    inst, conn = closed_loop("asmc", Path(fmi_dir or fmu_dir), {**CASE1, **plant},
                             {"trajectory": 1, **(ctrl or {})}, plant_model="mujoco")
    m = Master(inst, 1e-3, connections=conn)
    m.initialize()
    return m


def _rows(m: Master, stop: float):
    rows = []
    m.run(stop, on_block=lambda t, r: rows.append(r.copy()))
    names = [s.split(".", 1)[1] for s in m.signal_names]
    return names, np.vstack(rows)


@pytest.mark.parametrize("fmi", [2, 3])
def test_the_fmu_loop_is_the_inprocess_loop_bit_for_bit(built, fmi):
    plant = {"dist_on": 1, "mu_R": 0.9, "mu_L": 0.9, **LAB}
    m = _master(built.fmus if fmi == 2 else built.fmus3, plant)
    try:
        names, rows = _rows(m, 0.5)
    finally:
        m.close()
    ref = run_closed_loop("asmc", stop_time=0.5, plant={**CASE1, **plant}, ctrl={"trajectory": 1},
                          plant_model="mujoco")
    for n in ("x", "y", "theta", "phi_dot_R", "x_true", "slip_ratio_R", "grip_use_L", "tau_applied_R"):
        assert list(rows[:, names.index(n)]) == list(ref[n]), n       # exact: the same code
    assert rows[-1, names.index("x")] != rows[-1, names.index("x_true")]   # the lab sensors measured


@pytest.mark.parametrize("lab", [False, True], ids=["ideal", "lab"])
def test_fmu_state_get_set_and_serialize_restore_bit_for_bit(mj_fmus, lab):
    plant = {**CASE1, "dist_on": 1, **(LAB if lab else {})}
    loop = Loop(mj_fmus["AsmcController"], mj_fmus["MujocoPlant"], tag="_mj" + ("_lab" if lab else ""),
                ctrl_params={"trajectory": 1}, plant_params=plant)
    try:
        loop.run(300)
        saved = []
        for inst in (loop.ctrl, loop.plant):
            st, s = inst.get_state()
            check(st, inst, "getFMUstate")
            saved.append(s)
        first = loop.run(200)
        for inst, s in zip((loop.ctrl, loop.plant), saved):
            check(inst.set_state(s), inst, "setFMUstate")
        loop.k = 300
        assert loop.run(200) == first                      # exact: every output, every step
        blobs = []
        for inst, s in zip((loop.ctrl, loop.plant), saved):
            st, data = inst.serialize(s)
            check(st, inst, "serializeFMUstate")
            blobs.append(data)
            inst.free_state(s)
    finally:
        loop.close()
    # into fresh instances with other parameters: only the state makes them match
    fresh = Loop(mj_fmus["AsmcController"], mj_fmus["MujocoPlant"], tag="_mj_fresh",
                 ctrl_params={"trajectory": 1}, plant_params={**plant, "x0": 0.0, "mu_R": 0.3})
    try:
        for inst, data in zip((fresh.ctrl, fresh.plant), blobs):
            st, s = inst.deserialize(data)
            check(st, inst, "deSerializeFMUstate")
            check(inst.set_state(s), inst, "setFMUstate")
            inst.free_state(s)
        fresh.k = 300
        assert fresh.run(200) == first
        assert not fresh.plant.log.messages
    finally:
        fresh.close()


def test_a_user_mjcf_by_a_relative_name_in_the_resources_and_a_bad_one_refused(built):
    m = _master(built.fmus, {"mjcf": "paper_robot/scene.xml", "dist_on": 0})   # the FMU's resources
    try:
        names, rows = _rows(m, 0.05)
    finally:
        m.close()
    assert rows[-1, names.index("phi_dot_R")] != 0.0
    for plant, said in (({"mjcf": "no_such_robot.xml"}, "no_such_robot.xml (mjcf = 'no_such_robot.xml'): no such file"),
                        ({"wheel_R_joint": "wheel_X"}, "no joint named 'wheel_X' (wheel_R_joint)")):
        with pytest.raises(CosimError) as err:
            _master(built.fmus, plant)
        assert "fmi2ExitInitializationMode returned error" in str(err.value) and said in str(err.value)


def test_high_grip_mujoco_and_wmr_plant_agree_within_4_mm_over_20_s():
    """The paper circle under the paper's ASMC, 20 N.m motors on both, no disturbance, no slip
    (28) on WmrPlant, mu 5 on MuJoCo, the rigid wheel's m11 (docs/mujoco.md, "Agreement")."""
    base = {**CASE1, "dist_on": 0, "tau_limit": 20.0}
    w = run_closed_loop("asmc", stop_time=20.0, plant={**base, "slip_on": 0, "m11_wheel_term": 1},
                        ctrl={"trajectory": 1})
    m = run_closed_loop("asmc", stop_time=20.0, plant={**base, "mu_R": 5.0, "mu_L": 5.0},
                        ctrl={"trajectory": 1}, plant_model="mujoco")
    gap = np.hypot(w["x"] - m["x"], w["y"] - m["y"])
    assert gap.max() < 0.004                        # measured 3.9 mm, at t = 0.59 s (the catch-up)
    assert gap[-1] < 0.0005                         # and 0.15 mm at 20 s
    assert np.abs(m["slip_ratio_R"][2000:]).max() < 0.01     # gripping throughout, after 2 s
    assert w["tau_applied_R"].max() == 20.0         # the start saturates both: the same limit acts


def test_the_default_run_imports_no_mujoco_anywhere(fmu_dir, tmp_path):
    """A marker module named mujoco: any import of it, in the run or its workers, leaves a file."""
    fake = tmp_path / "fake"
    fake.mkdir()
    marker = tmp_path / "imported"
    (fake / "mujoco.py").write_text(f"open({str(marker)!r}, 'w').write('yes')\nraise ImportError('fake')\n")
    env = {**os.environ, "PYTHONPATH": str(fake)}
    proc = subprocess.run([sys.executable, "cosim/run.py", "--scenario", "paper-circle", "--controller", "asmc",
                           "--stop-time", "0.05", "--fmu-dir", str(fmu_dir), "--out", str(tmp_path / "out"),
                           "--no-progress"], cwd=ROOT, capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "out" / "paper-circle-asmc.rrd").is_file()
    assert not marker.exists()


def test_a_mujoco_run_and_its_ssp_through_run_py(fmu_dir, tmp_path):
    from cosim import scenarios as scn
    from cosim.interop.ssp import write_scenario_ssp
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "cosim/run.py", "--scenario", "mujoco-circle", "--controller", "asmc",
                           "--stop-time", "0.2", "--fmu-dir", str(fmu_dir), "--out", str(out), "--no-progress"],
                          cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert (out / "mujoco-circle-asmc.rrd").is_file()
    ssp = write_scenario_ssp(Path(fmu_dir), scn.load("mujoco-circle"), "asmc", path=tmp_path / "mj.ssp")
    proc = subprocess.run([sys.executable, "cosim/run.py", "--ssp", str(ssp), "--stop-time", "0.2", "--out",
                           str(tmp_path / "ssp-out"), "--no-progress"], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    import json
    a = json.loads((out / "metrics.json").read_text())[0]
    b = json.loads((tmp_path / "ssp-out" / "metrics.json").read_text())[0]
    same = [k for k in a if k.endswith(("_m", "_Nm", "_fraction", "_per_s"))]
    assert a["peak_torque_Nm"] > 0 and {k: a[k] for k in same} == {k: b[k] for k in same}   # the same system


def test_without_mujoco_in_the_host_the_fmu_reports_an_error_and_the_host_goes_on(fmu_dir, tmp_path):
    blocker = tmp_path / "blocked"
    blocker.mkdir()
    (blocker / "mujoco.py").write_text("raise ImportError('No module named mujoco')\n")
    code = ("import sys\nfrom pathlib import Path\nfrom cosim.engine import CosimError, Master\n"
            "from cosim.engine.system import closed_loop\n"
            f"inst, conn = closed_loop('asmc', Path({str(fmu_dir)!r}), {{}}, {{}}, plant_model='mujoco')\n"
            "m = Master(inst, 1e-3, connections=conn)\n"
            "try:\n    m.initialize()\nexcept CosimError as exc:\n    print('REFUSED', exc)\n"
            "finally:\n    m.close()\nprint('HOST ALIVE')\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(blocker)})
    assert proc.returncode == 0, proc.stderr
    assert "REFUSED" in proc.stdout and "fmi2ExitInitializationMode returned error" in proc.stdout
    assert 'pip install -e ".[mujoco]"' in proc.stdout and "HOST ALIVE" in proc.stdout
