"""Reliability of cosim/run.py: bad input, faults mid-run, signals, determinism, long runs.

Each test names the row of docs/reliability.md it proves.
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

from cosim.record import read_series

ROOT = Path(__file__).resolve().parent.parent
RERUN = str(Path(sys.executable).with_name("rerun"))
ENV = dict(os.environ, CI="1")




def verify(*files) -> subprocess.CompletedProcess:
    return subprocess.run([RERUN, "rrd", "verify", *map(str, files)], capture_output=True, text=True, env=ENV)


def _copy_fmus(src: Path, dst: Path) -> Path:
    dst.mkdir()
    for f in src.glob("*.fmu"):
        shutil.copy(f, dst / f.name)
    return dst


# --- bad input ------------------------------------------------------------------------
def test_output_folder_that_cannot_be_written(tmp_path, run_py):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    proc = run_py("--stop-time", "1", "--out", str(blocker / "out"))
    assert proc.returncode == 2 and "cannot be written" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize("kind", ["missing", "not-zip", "not-fmu", "wrong-identifier"])
def test_bad_fmu_files_are_refused(tmp_path, fmu_dir, kind, run_py):
    d = _copy_fmus(fmu_dir, tmp_path / "fmus")
    plant = d / "WmrPlant.fmu"
    if kind == "missing":
        plant.unlink()
    elif kind == "not-zip":
        plant.write_text("hello")
    elif kind == "not-fmu":
        with zipfile.ZipFile(plant, "w") as zf:
            zf.writestr("readme.txt", "no model description")
    else:
        with zipfile.ZipFile(fmu_dir / "WmrPlant.fmu") as zin, zipfile.ZipFile(plant, "w") as zout:
            for item in zin.infolist():
                data = zin.read(item.filename)
                if item.filename == "modelDescription.xml":
                    data = data.replace(b'modelIdentifier="WmrPlant"', b'modelIdentifier="Other"')
                zout.writestr(item, data)
    out = tmp_path / "out"
    proc = run_py("--fmu-dir", str(d), "--stop-time", "1", "--out", str(out))
    assert proc.returncode == 2, proc.stderr
    assert "WmrPlant.fmu" in proc.stderr and "Traceback" not in proc.stderr
    assert not out.exists()


# --- faults during a run ------------------------------------------------------------------
@pytest.mark.slow
def test_diverging_run_stops_with_the_fmu_time_and_log_others_complete(tmp_path, run_py):
    out = tmp_path / "out"
    # K_v = 1e5 makes the sampled DOSM inner loop unstable: the plant leaves the plane within steps
    proc = run_py("--scenario", "paper-circle", "--set", "dosm.K_v=100000", "--stop-time", "2",
                   "--out", str(out))
    assert proc.returncode == 1
    assert "FMU 'plant'" in proc.stderr and "fmi2DoStep at t = " in proc.stderr
    assert "diverged" in proc.stderr and "Traceback" not in proc.stderr
    rows = {r["controller"]: r for r in json.loads((out / "metrics.json").read_text())}
    assert rows["asmc"]["status"] == "ok" and rows["asmc"]["steps"] == 2000
    assert rows["dosm"]["status"] == "failed" and 0 < rows["dosm"]["steps"] < 2000
    failed = out / "paper-circle-dosm.rrd"
    assert verify(failed).returncode == 0
    t, _ = read_series(failed, "/signals/torque")
    assert len(t) == rows["dosm"]["steps"]  # every step before the fault, none after


# --- interruption ---------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_closes_everything_and_reports(tmp_path, sig, code, run_py):
    out = tmp_path / "out"
    proc = run_py.popen("--out", str(out))
    deadline = time.time() + 120
    while time.time() < deadline and not list(out.glob("*.rrd")):
        time.sleep(0.2)
    time.sleep(0.5)  # inside the runs: each of the first two takes 3-4 s of its 40 s
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == code, stderr
    assert "reached t = " in stderr and "Traceback" not in stderr
    rows = json.loads((out / "metrics.json").read_text())
    assert any(r["status"] == "interrupted" for r in rows)
    files = sorted(out.glob("*.rrd"))
    assert files and verify(*files).returncode == 0


# --- determinism -----------------------------------------------------------------------------
@pytest.mark.slow
def test_two_runs_give_equal_recordings_and_metrics(tmp_path, run_py):
    outs = [tmp_path / "a", tmp_path / "b"]
    for o in outs:
        assert run_py("--scenario", "paper-circle", "--stop-time", "2", "--out", str(o)).returncode == 0
    for f in sorted(p.name for p in outs[0].glob("*.rrd")):
        cmp = subprocess.run([RERUN, "rrd", "compare", str(outs[0] / f), str(outs[1] / f)],
                             capture_output=True, text=True, env=ENV)
        assert cmp.returncode == 0, f
    strip = [{k: v for k, v in r.items() if k != "wall_s"}
             for r in json.loads((outs[0] / "metrics.json").read_text())]
    again = [{k: v for k, v in r.items() if k != "wall_s"}
             for r in json.loads((outs[1] / "metrics.json").read_text())]
    assert strip == again


# --- long runs ---------------------------------------------------------------------------------
_PEAK = """
import sys, pathlib
sys.path.insert(0, {root!r})
from cosim.engine.runner import run_one
from cosim.scenarios import load
r = run_one(load("paper-circle"), "asmc", step=1e-3, stop_time={stop}, fmu_dir=pathlib.Path({fmus!r}),
            out_dir=pathlib.Path({out!r}))
assert r.status == "ok", r.error
# VmHWM, not ru_maxrss: the latter keeps the forking parent's (pytest's) size across exec
hwm = next(line for line in open("/proc/self/status") if line.startswith("VmHWM:")).split()[1]
print(r.steps, hwm)
"""


@pytest.mark.slow
def test_200_s_run_has_flat_memory_and_a_valid_recording(tmp_path, fmu_dir):
    peaks = {}
    for stop in (20, 200):
        out = tmp_path / f"r{stop}"
        out.mkdir()
        code = _PEAK.format(root=str(ROOT), stop=stop, fmus=str(fmu_dir), out=str(out))
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900)
        assert proc.returncode == 0, proc.stderr
        steps, kib = map(int, proc.stdout.split())
        assert steps == stop * 1000
        peaks[stop] = kib / 1024
        assert verify(*out.glob("*.rrd")).returncode == 0
    # 10x the simulated time may not cost more than 40 MB more memory (the metric columns kept
    # whole are 32 B a step, 6 MB here; a leak of a step's outputs, ~500 B, would be 90 MB);
    # under 500 MB in all
    assert peaks[200] < 500 and peaks[200] - peaks[20] < 40, peaks


def test_master_refuses_an_fmu_whose_binary_does_not_match(tmp_path, fmu_dir):
    from cosim.engine import FmuInstance, Master
    bad = tmp_path / "WmrPlant.fmu"
    with zipfile.ZipFile(fmu_dir / "WmrPlant.fmu") as zin, zipfile.ZipFile(bad, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'modelIdentifier="WmrPlant"', b'modelIdentifier="Other"')
            zout.writestr(item, data)
    with pytest.raises(ValueError, match="'Other' but has no binaries/linux64/Other.so"):
        Master([FmuInstance("plant", bad)], 1e-3)
