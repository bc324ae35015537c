"""End to end: cosim/run.py in a subprocess, its recordings read back, its bad-input errors."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim.engine.inprocess import run_closed_loop
from cosim.engine.metrics import METRIC_KEYS
from cosim.record import read_series

ROOT = Path(__file__).resolve().parent.parent
RERUN = Path(sys.executable).with_name("rerun")




@pytest.fixture(scope="module")
def short_run(tmp_path_factory, run_py):
    out = tmp_path_factory.mktemp("runs") / "short"
    proc = run_py("--stop-time", "2", "--out", str(out), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    return out, proc


@pytest.mark.slow
def test_outputs_and_metrics_keys(short_run):
    out, proc = short_run
    rows = json.loads((out / "metrics.json").read_text())
    assert {(r["scenario"], r["controller"]) for r in rows} == {
        (s, c) for s in ("paper-circle", "paper-trifolium") for c in ("asmc", "dosm")}
    required = {"scenario", "controller", "step_s", "stop_time_s", "steps", "wall_s", *METRIC_KEYS}
    for r in rows:
        assert required <= r.keys()
        assert r["steps"] == 2000 and r["status"] == "ok"
    for name in ("paper-circle-asmc", "paper-circle-dosm", "paper-trifolium-asmc",
                 "paper-trifolium-dosm", "compare-paper-circle", "compare-paper-trifolium"):
        assert (out / f"{name}.rrd").is_file()
    assert "paper-circle/asmc" in proc.stdout and "wall time" in proc.stdout


@pytest.mark.slow
def test_recorded_torques_equal_the_loop(short_run):
    out, _ = short_run
    t, tau = read_series(out / "paper-circle-asmc.rrd", "/signals/torque")
    ref = run_closed_loop("asmc", 1, 2.0, 1e-3, plant=dict(x0=5.0, y0=-3.2, theta0=math.pi / 2))
    assert len(t) == 2001  # one sample per logged step, t = 0 .. 2 s
    np.testing.assert_allclose(t, ref["time"], atol=1e-9)  # ns time line
    # Gauss-Seidel over the FMUs is the in-process loop: equal to float precision
    np.testing.assert_allclose(tau[:, 0], ref["tau_R"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(tau[:, 1], ref["tau_L"], rtol=0, atol=1e-9)


@pytest.mark.slow
def test_recordings_verify(short_run):
    out, _ = short_run
    env = dict(os.environ, CI="1")
    files = sorted(str(p) for p in out.glob("*.rrd"))
    proc = subprocess.run([str(RERUN), "rrd", "verify", *files], capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr


@pytest.mark.slow
def test_reproduction_doc(short_run, tmp_path, monkeypatch):
    out, _ = short_run
    doc = tmp_path / "repro.md"
    # the claims as a user writes them; the figures are drawn by the write_figures that
    # tests/test_figures.py runs through figures.py (5-7 s of matplotlib): stubbed here
    proc = subprocess.run([sys.executable, str(ROOT / "cosim" / "reproduction.py"),
                           str(out / "metrics.json"), "--out", str(doc), "--no-figures"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    text = doc.read_text()
    assert "max x error, circle" in text and "| asmc |" in text
    assert "![" not in text and not (tmp_path / "images").exists()
    from cosim.report import figures, reproduction
    # what the figures read of a real run folder: every run, every sample, the reference curve
    runs = figures.load_runs(out)
    assert set(runs) == {(sc, c) for sc in ("paper-circle", "paper-trifolium") for c in ("asmc", "dosm")}
    for run in runs.values():
        assert len(run.t) == 2001 and len(run.s["tau_R"]) == 2001 and len(run.s["x_Z"]) == 2001
        assert run.reference is not None and run.reference.shape[1] == 2
    calls = []

    def fake(runs, folder):
        calls.append((runs, folder))
        return {k: folder / f"{k}.png" for k in ("summary", "paper-circle-path", "paper-circle-lab")}
    monkeypatch.setattr(figures, "write_figures", fake)
    assert reproduction.main([str(out / "metrics.json"), "--out", str(doc)]) == 0
    assert calls == [(out, tmp_path / "images")]      # the runs beside metrics.json, images/ beside --out
    text = doc.read_text()
    assert "max x error, circle" in text
    for key in ("summary", "paper-circle-path", "paper-circle-lab"):
        assert f"(images/{key}.png)" in text, key   # linked relative to the document


@pytest.mark.parametrize("args, needle", [
    (["--step", "-1"], "--step"),
    (["--step", "nan"], "--step"),
    (["--stop-time", "0"], "after the start"),
    (["--step", "1", "--stop-time", "0.5"], "larger than the run"),
    (["--scenario", "paper-circel"], "paper-circle"),
    (["--controller", "asmcc"], "asmc"),
    (["--set", "plant.m_g=3"], "m_G"),
    (["--set", "asmc.k3=-1"], "k3"),
    (["--fmu-dir", "/nonexistent-fmus"], "missing"),
])
def test_bad_input_exits_2_without_output(tmp_path, args, needle, run_py):
    out = tmp_path / "out"
    proc = run_py(*args, "--out", str(out))
    assert proc.returncode == 2, proc.stderr
    assert needle in proc.stderr and "Traceback" not in proc.stderr
    assert not out.exists()


def test_scenario_syntax_error_names_file_and_line(tmp_path, run_py):
    bad = tmp_path / "bad.toml"
    bad.write_text("stop_time = 5\n[plant\nx0 = 1\n")
    proc = run_py("--scenario", str(bad), "--out", str(tmp_path / "o"))
    assert proc.returncode == 2
    assert "bad.toml" in proc.stderr and "line 2" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.slow
def test_run_recordings_carry_a_blueprint(short_run):
    from rerun.chunk import RrdReader
    out, _ = short_run
    for name in ("paper-circle-asmc", "compare-paper-circle"):
        reader = RrdReader(str(out / f"{name}.rrd"))
        assert len(reader.recordings()) == 1 and len(reader.blueprints()) == 1


def test_unpacked_extracts_each_fmu_once_for_the_masters_made_in_it(fmu_dir, tmp_path):
    """cosim/engine/fmi.py unpacked (run.py's runs): the masters made in the block share one
    extraction of each FMU and step as a master with its own; the folders go with the block; a
    file changed meanwhile, or one that cannot be extracted, is left to the Master."""
    import shutil

    from cosim.engine import Master
    from cosim.engine.fmi import extracted, unpacked
    from cosim.engine.system import closed_loop
    insts, conns = closed_loop("asmc", fmu_dir)

    def run():
        rows = []
        with Master(insts, step=1e-3, connections=conns) as m:
            m.initialize()
            m.run(0.05, on_block=lambda t, r: rows.append(r.copy()))
            return {n: u.slave.unzipDirectory for n, u in m.units.items()}, np.concatenate(rows)

    own, ref = run()
    with unpacked([i.path for i in insts] + [tmp_path / "missing.fmu"]):
        first, rows1 = run()
        second, rows2 = run()
        assert first == second and all(Path(d).is_dir() for d in first.values())
        assert set(first.values()).isdisjoint(own.values())
    assert np.array_equal(rows1, ref) and np.array_equal(rows2, ref)
    assert not any(Path(d).exists() for d in first.values())
    copy = tmp_path / "WmrPlant.fmu"
    shutil.copy(fmu_dir / "WmrPlant.fmu", copy)
    with unpacked([copy]):
        shared = extracted(copy, tmp_path / "a")
        assert Path(shared).is_dir() and not (tmp_path / "a").exists()
        st = copy.stat()
        os.utime(copy, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
        assert Path(extracted(copy, tmp_path / "b")) == tmp_path / "b"


def test_check_fmu_file_reads_a_file_once_and_a_changed_one_again(fmu_dir, tmp_path):
    """cosim/engine/fmi.py: the modelDescription of a checked FMU file is kept by its path, size
    and mtime; a file changed since (here: made no FMU) is checked anew."""
    import shutil

    from cosim.engine.fmi import check_fmu_file
    copy = tmp_path / "WmrPlant.fmu"
    shutil.copy(fmu_dir / "WmrPlant.fmu", copy)
    md = check_fmu_file(copy)
    assert check_fmu_file(copy) is md and md.coSimulation.modelIdentifier == "WmrPlant"
    copy.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a zip archive"):
        check_fmu_file(copy)
