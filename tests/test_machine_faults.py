"""Faults of the machine, not of the input: a full disk, a hung FMU, a hard kill.

Each test names the row of docs/reliability.md it proves.  The full disk is a 2 MB tmpfs
when the tests run as root, and everywhere a writer that fails like one
(tests/machine_faults.py); the hung FMU is a test copy of the plant that sleeps in doStep.
"""
from __future__ import annotations

import json
import os
import signal
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from cosim import sweep, sweeps
from cosim.record import safe_io
from cosim.record import read_series
from machine_faults import FullDisk, hanging_fmus

ROOT = Path(__file__).resolve().parent.parent
RERUN = str(Path(sys.executable).with_name("rerun"))
ENV = dict(os.environ, CI="1")
BLOCK_S = 8.0          # run_one's recording block: 8000 steps at the default 1 ms
CASE_SPEC = """
scenario = "paper-circle"
controllers = ["asmc"]
stop_time = 1.0
[grid]
"plant.m_G" = [10.0, 10.5, 11.0, 11.5, 12.0, 12.5]
"""


def rerun(*args) -> subprocess.CompletedProcess:
    return subprocess.run([RERUN, *map(str, args)], capture_output=True, text=True, env=ENV)


def run_main(argv):
    """cosim/run.py's main in this process (so that a patched writer applies), its handlers restored."""
    from cosim import run
    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        return run.main(["--no-progress", *map(str, argv)])
    finally:
        for s, h in old.items():
            signal.signal(s, h)


@pytest.fixture
def tmpfs(tmp_path):
    """A 4 MB tmpfs, mounted for this test (root only): room for the static part and one
    recording block (~2.3 MB of every signal at 1 ms), not for the run."""
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root; the FullDisk tests cover the same code anywhere")
    mnt = tmp_path / "small"
    mnt.mkdir()
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=4m", "tmpfs", str(mnt)],
                         capture_output=True, text=True)
    if res.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {res.stderr.strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def _check_cut_recording(rrd: Path, stopped_at: float) -> None:
    """The cut recording reads up to a block before the stop; its repaired copy verifies."""
    assert rerun("rrd", "stats", rrd).returncode == 0
    fixed = rrd.with_name(rrd.stem + ".repaired.rrd")
    from cosim.record.rrd_io import repair
    repair(rrd, out=fixed)
    assert rerun("rrd", "verify", fixed).returncode == 0
    t, _ = read_series(fixed, "/signals/torque")
    # the run stopped within one recording block of the first byte that did not fit: the file
    # holds every sample up to the last whole block (t[-1] is its last sample, one step before
    # the next block starts)
    assert 0 < stopped_at - t[-1] <= BLOCK_S + 1e-3 + 1e-9, (stopped_at, t[-1])


# --- full disk: run.py -----------------------------------------------------------------------
@pytest.mark.slow
def test_full_tmpfs_stops_the_run_with_one_paragraph(tmpfs, fmu_dir, tmp_path):
    out = tmpfs / "out"
    proc = subprocess.run([sys.executable, str(ROOT / "cosim" / "run.py"), "--no-progress", "--scenario",
                           "paper-circle", "--controller", "asmc", "--fmu-dir", str(fmu_dir), "--out", str(out)],
                          capture_output=True, text=True, timeout=300, env=ENV)
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    rrd = out / "paper-circle-asmc.rrd"
    assert f"could not write {rrd}: No space left on device" in proc.stderr
    assert f"could not write {out / 'metrics.json'}: No space left on device" in proc.stderr
    # nothing half-written: no metrics.json at all, no temporary file left
    assert sorted(p.name for p in out.iterdir()) == ["paper-circle-asmc.rrd"]
    # the cut recording, copied off the full disk and repaired
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(rrd.read_bytes())
    assert rerun("rrd", "stats", cut).returncode == 0
    assert "stopped at t = " in proc.stderr
    stopped_at = float(proc.stderr.split("stopped at t = ")[1].split()[0])
    _check_cut_recording(cut, stopped_at)


def test_full_disk_while_recording_fails_the_run_within_a_block(tmp_path, fmu_dir, monkeypatch):
    # one block of 8000 rows of every signal is ~2.3 MB: room for one, not for the run
    disk = FullDisk(4_000_000, match=lambda p: p.suffix == ".rrd")
    monkeypatch.setattr(safe_io, "open_write", disk.open)
    out = tmp_path / "out"
    assert run_main(["--scenario", "paper-circle", "--controller", "asmc", "--stop-time", "30",
                     "--fmu-dir", fmu_dir, "--out", out]) == 1
    [row] = json.loads((out / "metrics.json").read_text())
    assert row["status"] == "failed"
    assert f"could not write {out / 'paper-circle-asmc.rrd'}: No space left on device" in row["error"]
    assert row["simulated_s"] < 30
    _check_cut_recording(out / "paper-circle-asmc.rrd", row["simulated_s"])


def test_metrics_json_that_cannot_be_written_keeps_the_old_one(tmp_path, fmu_dir, monkeypatch, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "metrics.json").write_text("[]\n")       # of an earlier run
    disk = FullDisk(100, match=lambda p: "metrics.json" in p.name)
    monkeypatch.setattr(safe_io, "open_write", disk.open)
    assert run_main(["--scenario", "paper-circle", "--controller", "asmc", "--stop-time", "0.5",
                     "--fmu-dir", fmu_dir, "--out", out]) == 1
    err = capsys.readouterr().err
    assert f"error: could not write {out / 'metrics.json'}: No space left on device" in err
    assert len([ln for ln in err.splitlines() if ln.startswith("error:")]) == 1
    assert (out / "metrics.json").read_text() == "[]\n"
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]
    assert rerun("rrd", "verify", out / "paper-circle-asmc.rrd").returncode == 0


def test_comparison_recording_that_cannot_be_written(tmp_path, fmu_dir, monkeypatch, capsys):
    out = tmp_path / "out"
    monkeypatch.setattr(safe_io, "open_write", FullDisk(0, match=lambda p: p.name.startswith("compare-")).open)
    assert run_main(["--scenario", "paper-circle", "--stop-time", "0.5", "--fmu-dir", fmu_dir, "--out", out]) == 1
    err = capsys.readouterr().err
    assert f"error: could not write {out / 'compare-paper-circle.rrd'}: No space left on device" in err
    rows = json.loads((out / "metrics.json").read_text())        # written before, whole
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert rerun("rrd", "verify", out / "paper-circle-asmc.rrd", out / "paper-circle-dosm.rrd").returncode == 0


def test_write_atomic_leaves_no_part(tmp_path, monkeypatch):
    target = tmp_path / "summary.txt"
    target.write_text("old\n")
    monkeypatch.setattr(safe_io, "open_write", FullDisk(3).open)
    with pytest.raises(safe_io.WriteError) as info:
        safe_io.write_atomic(target, "new text\n")
    assert str(info.value) == f"could not write {target}: No space left on device (the disk is full: free some space)"
    assert target.read_text() == "old\n" and sorted(p.name for p in tmp_path.iterdir()) == ["summary.txt"]


# --- full disk: sweeps -----------------------------------------------------------------------
@pytest.mark.parametrize("what, free, workers", [("study.json", 0, "1"), ("part", 0, "1"), ("part", 1, "1"),
                                                 ("results.parquet", 0, "1"), ("summary.md", 10, "1"),
                                                 pytest.param("part", 1, "2", marks=pytest.mark.slow)])
def test_sweep_on_a_full_disk_stops_then_resumes_every_case_once(tmp_path, fmu_dir, monkeypatch, capsys,
                                                                  what, free, workers):
    spec = tmp_path / "s.toml"
    spec.write_text(CASE_SPEC)
    out = tmp_path / "out"
    # ``free`` part files fit; then the disk is full
    budget = {"parts": free}

    def opener(path):
        path = Path(path)
        hit = (what == "part" and path.name.startswith(".part-")) or path.name == f".{what}.tmp"
        if hit and what == "part" and budget["parts"] > 0:
            budget["parts"] -= 1
            return open(path, "wb")
        return FullDisk(0).open(path) if hit else open(path, "wb")

    monkeypatch.setattr(safe_io, "open_write", opener)
    argv = ["--spec", spec, "--out", out, "--workers", workers, "--batch", "2", "--no-progress",
            "--fmu-dir", fmu_dir]
    assert sweep.main(list(map(str, argv))) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert "No space left on device" in err and "--resume" in err
    assert not list(out.rglob("*.tmp"))
    if what in ("part", "study.json"):
        assert not (out / "results.parquet").exists()
        assert len(list((out / "parts").glob("part-*.parquet"))) == free
    assert f"could not write {out}/" in err
    monkeypatch.setattr(safe_io, "open_write", lambda p: open(p, "wb"))     # space freed
    assert sweep.main(list(map(str, argv)) + ["--resume"]) == 0
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert [r["case"] for r in rows] == list(range(6)) and all(r["status"] == "ok" for r in rows)
    # every case ran exactly once over both attempts: the parts hold each case once
    parts = [r["case"] for p in sorted((out / "parts").glob("part-*.parquet")) for r in pq.read_table(p).to_pylist()]
    assert sorted(parts) == list(range(6))
    assert "0 of 6" in (out / "summary.txt").read_text() and (out / "summary.md").read_text().startswith("|")


@pytest.mark.slow
def test_sweep_on_a_full_tmpfs_then_resume(tmpfs, fmu_dir, tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(CASE_SPEC)
    out = tmpfs / "study"
    filler = tmpfs / "filler"
    filler.write_bytes(b"\0" * (shutil.disk_usage(tmpfs).free - 64 * 1024))   # room for study.json only
    argv = [sys.executable, str(ROOT / "cosim" / "sweep.py"), "--spec", str(spec), "--out", str(out),
            "--workers", "1", "--batch", "1", "--no-progress", "--fmu-dir", str(fmu_dir)]
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=300, env=ENV)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert "No space left on device" in proc.stderr and "--resume" in proc.stderr
    assert not list(out.rglob("*.tmp"))
    filler.unlink()
    proc = subprocess.run(argv + ["--resume"], capture_output=True, text=True, timeout=300, env=ENV)
    assert proc.returncode == 0, proc.stderr
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert [r["case"] for r in rows] == list(range(6)) and all(r["status"] == "ok" for r in rows)


# --- hung FMU ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def hanging(fmu_dir, tmp_path_factory):
    """FMUs whose plant never returns from doStep from t = 0.5 s in runs with m_G > 11.7 kg."""
    return hanging_fmus(fmu_dir, tmp_path_factory.mktemp("hang"), at=0.5, m_G_above=11.7)


@pytest.mark.slow
@pytest.mark.parametrize("workers", ["1", "2"])
def test_hung_case_times_out_and_the_study_goes_on(hanging, tmp_path, workers):
    spec = tmp_path / "s.toml"
    spec.write_text(CASE_SPEC.replace('[grid]', 'case_timeout = 600.0\n[grid]'))
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, str(ROOT / "cosim" / "sweep.py"), "--spec", str(spec), "--out",
                           str(out), "--workers", workers, "--batch", "2", "--case-timeout", "6",
                           "--no-progress", "--fmu-dir", str(hanging)],
                          capture_output=True, text=True, timeout=300, env=ENV)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert [r["case"] for r in rows] == list(range(6))
    status = {r["plant.m_G"]: r["status"] for r in rows}
    assert status == {10.0: "ok", 10.5: "ok", 11.0: "ok", 11.5: "ok", 12.0: "timeout", 12.5: "timeout"}
    for r in rows:
        if r["status"] == "timeout":
            # killed at the step it hung in: t = 0.5 s, 500 steps of 1 ms
            assert r["simulated_s"] == 0.5 and r["steps"] == 500 and r["wall_s"] == 6.0
            assert "after 6 s of wall time" in r["error"] and "t = 0.5 s" in r["error"]
        else:
            assert r["simulated_s"] == 1.0
    assert "2 of 6" in (out / "summary.txt").read_text()


@pytest.mark.slow
def test_a_case_that_ends_its_process_is_failed_and_the_study_goes_on(fmu_dir, tmp_path):
    crashing = hanging_fmus(fmu_dir, tmp_path / "crash", at=0.5, m_G_above=11.2, fault="crash")
    spec = tmp_path / "s.toml"
    spec.write_text(CASE_SPEC)
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, str(ROOT / "cosim" / "sweep.py"), "--spec", str(spec), "--out",
                           str(out), "--workers", "1", "--no-progress", "--fmu-dir", str(crashing)],
                          capture_output=True, text=True, timeout=300, env=ENV)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert [r["case"] for r in rows] == list(range(6))
    for r in rows:
        if r["plant.m_G"] > 11.2:
            assert r["status"] == "failed" and "the case's process died (exit code 3) at t = 0.5 s" in r["error"]
        else:
            assert r["status"] == "ok" and r["simulated_s"] == 1.0


def test_case_timeout_must_be_positive(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text(CASE_SPEC.replace("[grid]", "case_timeout = -1\n[grid]"))
    assert sweep.main(["--spec", str(spec), "--out", str(tmp_path / "o"), "--workers", "1"]) == 2
    assert "case_timeout = -1 must be a positive number of seconds" in capsys.readouterr().err
    spec.write_text(CASE_SPEC)
    assert sweep.main(["--spec", str(spec), "--out", str(tmp_path / "o"), "--workers", "1",
                        "--case-timeout", "0"]) == 2
    assert "--case-timeout 0.0 must be a positive number" in capsys.readouterr().err


@pytest.mark.slow
def test_run_py_timeout_kills_a_hung_run_and_keeps_a_valid_recording(hanging, run_py, tmp_path):
    out = tmp_path / "out"
    proc = run_py("--scenario", "paper-circle", "--stop-time", "2", "--set", "plant.m_G=12",
                  "--timeout", "12", "--fmu-dir", hanging, "--out", out)   # 12 s: FMU loading counts (8 s was too short at load 13)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr
    rows = {r["controller"]: r for r in json.loads((out / "metrics.json").read_text())}
    assert set(rows) == {"asmc", "dosm"}
    for r in rows.values():
        assert r["status"] == "timeout" and r["simulated_s"] == 0.5 and r["steps"] == 500
        assert "t = 0.5 s" in r["error"]
        assert rerun("rrd", "verify", out / r["recording"]).returncode == 0
    assert "paper-circle/asmc timeout: timed out" in proc.stderr


@pytest.mark.slow
def test_run_py_run_whose_fmu_ends_its_process_is_failed_the_others_complete(fmu_dir, run_py, tmp_path):
    crashing = hanging_fmus(fmu_dir, tmp_path / "crash", at=0.5, m_G_above=11.2, fault="crash")
    heavy = tmp_path / "heavy.toml"       # the paper circle with a 12 kg robot: its runs crash
    heavy.write_text((ROOT / "cosim" / "scenarios" / "paper-circle.toml").read_text().replace(
        "[plant]\n", "[plant]\nm_G = 12.0\n"))
    out = tmp_path / "out"
    proc = run_py("--scenario", "paper-circle", "--scenario", heavy, "--controller", "asmc", "--stop-time", "1",
                  "--fmu-dir", crashing, "--out", out)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr
    rows = {r["scenario"]: r for r in json.loads((out / "metrics.json").read_text())}
    assert rows["paper-circle"]["status"] == "ok"
    bad = rows["heavy"]
    assert bad["status"] == "failed" and "the run's process died (exit code 3) at t = 0.5 s" in bad["error"]
    assert rerun("rrd", "verify", out / bad["recording"]).returncode == 0


# --- hard kill -----------------------------------------------------------------------------------
@pytest.mark.slow
def test_sigkill_leaves_a_recording_that_reads_and_repairs(fmu_dir, run_py, tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen(run_py.argv + ["--scenario", "paper-circle", "--controller", "asmc",
                                           "--stop-time", "60", "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    rrd = out / "paper-circle-asmc.rrd"
    deadline = time.time() + 120
    while time.time() < deadline and not (rrd.is_file() and rrd.stat().st_size > 3_150_000):   # the first block (8 s): ~3.2 MB
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGKILL)          # the whole run: main process and its run process
    proc.wait()
    assert rrd.is_file()
    assert rerun("rrd", "verify", rrd).returncode != 0            # no footer
    stats = rerun("rrd", "stats", rrd)
    # still reads, up to the message the kill cut (rerun.chunk.RrdReader refuses a cut last
    # message, so the kill may have landed mid-write: the repaired copy is what Python reads)
    assert stats.returncode == 0 and "num_chunks" in stats.stdout
    fix = run_py("--repair", rrd)
    assert fix.returncode == 0, fix.stderr
    fixed = out / "paper-circle-asmc.repaired.rrd"
    assert f"{fixed}: a verified copy" in fix.stdout
    assert rerun("rrd", "verify", fixed).returncode == 0
    t, v = read_series(fixed, "/signals/torque")
    # every block before the kill is there, step by step from the first
    # (a row per step from t = 0, no gap: at least the first block of 8000 rows, to t = 7.999 s)
    assert len(t) >= 8000 and t[0] == 0.0 and len(t) == round(t[-1] / 1e-3) + 1
    full = tmp_path / "full"
    assert run_py("--scenario", "paper-circle", "--controller", "asmc", "--stop-time", f"{len(t) * 1e-3:g}",
                  "--out", full).returncode == 0
    t_ref, v_ref = read_series(full / "paper-circle-asmc.rrd", "/signals/torque")
    n = len(t)      # the same samples as a run that was not killed, bit for bit
    assert (t_ref[:n] == t).all() and (v_ref[:n] == v).all()


def test_repair_of_a_missing_file_is_a_usage_error(run_py, tmp_path):
    proc = run_py("--repair", tmp_path / "nope.rrd")
    assert proc.returncode == 2 and f"--repair {tmp_path / 'nope.rrd'}: no such file" in proc.stderr


# --- our own writer: the files rerun writes, a live viewer still fed ----------------------------
def _synthetic(path: Path) -> None:
    import numpy as np

    from cosim.record import RunRecorder
    names = ["x", "y", "theta", "tau_R", "tau_L", "e_x", "e_y"]
    t = np.arange(3000) * 1e-3
    v = np.column_stack([np.sin(t * (i + 1)) for i in range(len(names))])
    with RunRecorder(path, recording_id="w", signal_names=names, title="writer") as rec:
        for s in range(0, len(t), 1000):
            rec.log_block(t[s:s + 1000], v[s:s + 1000])


class _RerunsOwnSink:
    """The recorder's file sink before cosim/record/rrd_io.py: rerun's save()."""

    def __init__(self, rec, path, blueprint=None, connect=None):
        rec.save(Path(path), default_blueprint=blueprint)

    def check(self):
        pass

    def close(self):
        pass


def test_own_writer_gives_the_file_rerun_writes_and_is_deterministic(tmp_path, monkeypatch):
    import cosim.record as recording
    _synthetic(tmp_path / "ours.rrd")
    _synthetic(tmp_path / "again.rrd")
    monkeypatch.setattr(recording, "open_rrd", _RerunsOwnSink)
    _synthetic(tmp_path / "rerun.rrd")
    assert rerun("rrd", "verify", tmp_path / "ours.rrd").returncode == 0
    assert rerun("rrd", "compare", tmp_path / "rerun.rrd", tmp_path / "ours.rrd").returncode == 0
    assert rerun("rrd", "compare", tmp_path / "again.rrd", tmp_path / "ours.rrd").returncode == 0


# the viewer's --save file is read while the viewer still writes it: no footer yet, by design
@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:RRD file has no footer")
def test_connect_still_streams_to_a_live_viewer(run_py, tmp_path):
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    live = tmp_path / "live.rrd"
    # its own process group: the venv's rerun script starts the viewer binary as a child
    server = subprocess.Popen([RERUN, "--port", str(port), "--save", str(live)], env=ENV, start_new_session=True,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 60
        while time.time() < deadline:
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.1)
        out = tmp_path / "out"
        proc = run_py("--scenario", "paper-circle", "--controller", "asmc", "--stop-time", "3", "--out", out,
                      "--connect", f"rerun+http://127.0.0.1:{port}/proxy")
        assert proc.returncode == 0, proc.stderr
        deadline = time.time() + 30      # the proxy writes what it got as it comes
        want = read_series(out / "paper-circle-asmc.rrd", "/signals/torque")
        while time.time() < deadline:
            try:
                got = read_series(live, "/signals/torque")
                if len(got[0]) == len(want[0]):
                    break
            except Exception:  # noqa: BLE001 - not all there yet
                pass
            time.sleep(0.2)
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(timeout=30)
        server.stderr.close()
    assert (got[0] == want[0]).all() and (got[1] == want[1]).all()
