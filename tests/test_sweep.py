"""cosim/sweep.py and its package cosim/sweeps/: study files, seeds, engines (in-process,
LocalCluster, external scheduler), a crashing worker, --resume after a lost batch and after
Ctrl-C, replay, summary.  Every run uses the session's FMUs (the ``fmu_dir`` fixture of conftest.py).

Numbers: metrics of the same case from different engines must be bit-identical
(tolerance 0: every case runs the same code on a Master reset to the same state);
summary statistics equal numpy's on the results to 1e-12 relative.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from cosim import sweep, sweeps
from cosim.engine.metrics import METRIC_KEYS

ROOT = Path(__file__).resolve().parent.parent
SWEEP = [sys.executable, str(ROOT / "cosim" / "sweep.py")]   # as a user runs it
EXAMPLE = ROOT / "cosim" / "studies" / "mismatch-slip.toml"

# 3 samples x 2 controllers = 6 cases of 4.5 s (every metric but the t >= 10 s ones exists)
SPEC = """
scenario = "paper-circle"
controllers = ["asmc", "dosm"]
stop_time = 4.5
seed = 11
samples = 3

[random.mass]
targets = ["plant.m_G", "plant.m_w"]
scale = true
dist = "uniform"
low = 0.7
high = 1.3

[random."plant.I_G"]
dist = "normal"
mean = 4.0
std = 0.4
low = 3.0
high = 5.0

[random.k3]
targets = ["asmc.k3"]
dist = "loguniform"
low = 300.0
high = 800.0
"""

# test-only dask preload: the worker process kills itself (SIGKILL, like a segfaulting FMU)
# when it is about to run case WMR_TEST_CRASH_CASE; production code has no such hook
CRASH_PLUGIN = '''
import os, signal

def dask_setup(worker):
    import cosim.sweeps.worker as worker
    target = int(os.environ["WMR_TEST_CRASH_CASE"])
    run_case = worker.run_case

    def crashing(job, fmus, case, should_stop=None):
        if case["case"] == target:
            os.kill(os.getpid(), signal.SIGKILL)
        return run_case(job, fmus, case, should_stop=should_stop)

    worker.run_case = crashing     # what run_batch calls
'''

COMPARED = ("case", "point", "sample", "controller", "seed", "mass", "plant.m_G", "plant.m_w", "plant.I_G",
            "asmc.k3", "status", "steps") + METRIC_KEYS


def rows_of(out: Path):
    return pq.read_table(out / "results.parquet").to_pylist()


def same_numbers(a, b, cases=None):
    """Rows equal in every compared column, exactly (floats compared with ==, None == None)."""
    a = {r["case"]: r for r in a}
    b = {r["case"]: r for r in b}
    keys = sorted(a) if cases is None else cases
    assert sorted(b) == sorted(a) if cases is None else set(cases) <= set(b)
    for c in keys:
        for k in COMPARED:
            assert a[c][k] == b[c][k], (c, k, a[c][k], b[c][k])


@pytest.fixture(scope="module")
def spec(tmp_path_factory):
    p = tmp_path_factory.mktemp("spec") / "six.toml"
    p.write_text(SPEC)
    return p


@pytest.fixture(scope="module")
def inproc(spec, fmu_dir, tmp_path_factory):
    """The 6-case study with --workers 1 (no dask): the reference for the other engines."""
    out = tmp_path_factory.mktemp("inproc") / "study"
    assert sweep.main(["--spec", str(spec), "--out", str(out), "--workers", "1", "--no-progress",
                        "--fmu-dir", str(fmu_dir)]) == 0
    return out


# --- the study file: fast, nothing runs -----------------------------------------------------

def test_example_study_expands_to_paired_scaled_cases():
    st = sweeps.load_study(EXAMPLE)
    assert len(st.cases) == 60 and st.samples == 6 and st.controllers == ["asmc", "dosm"]
    assert [c["case"] for c in st.cases] == list(range(60))
    assert st.stop_time == 20.0 and st.step == 1e-3
    slips = sorted({c["factors"]["slip"] for c in st.cases})
    assert slips == [0.0, 0.5, 1.0, 1.5, 2.0]
    for c in st.cases:
        f, p = c["factors"], c["params"]
        assert 0.7 <= f["mass"] <= 1.3 and 0.7 <= f["inertia"] <= 1.3
        # scale x the nominal (the models' defaults: m_G 10, m_w 2, I_G 4, slips 0.3/0.3/0.2), exactly
        assert p["plant.m_G"] == f["mass"] * 10.0 and p["plant.m_w"] == f["mass"] * 2.0
        assert p["plant.I_G"] == f["inertia"] * 4.0
        assert p["plant.slip_amp_R"] == f["slip"] * 0.3 and p["plant.eta_dot_slip"] == f["slip"] * 0.2
        assert c["plant"]["m_G"] == p["plant.m_G"] and c["plant"]["x0"] == 5.0   # scenario kept
        assert "m_G" not in c["ctrl"]            # the controllers keep their nominal model
        # the draws of sample s are default_rng(SeedSequence(seed, spawn_key=(s,))-derived seed)
        assert c["seed"] == sweeps.sample_seed(20251213, c["sample"])
        rng = np.random.default_rng(c["seed"])
        assert f["mass"] == rng.uniform(0.7, 1.3) and f["inertia"] == rng.uniform(0.7, 1.3)
    # both controllers, and every slip level, see the same draws of a sample
    by_sample = {}
    for c in st.cases:
        by_sample.setdefault(c["sample"], set()).add((c["factors"]["mass"], c["factors"]["inertia"]))
    assert all(len(v) == 1 for v in by_sample.values()) and len(by_sample) == 6
    # reproducible: a second expansion is identical
    assert sweeps.load_study(EXAMPLE).cases == st.cases


def test_distributions_and_grid(tmp_path):
    p = tmp_path / "d.toml"
    p.write_text("""
scenario = "line"
controllers = ["dosm"]
seed = 3
samples = 4000
[fixed]
plant.n_substeps = 2
"dosm.K_s" = {scale = 1.5}
[grid]
"controller.tau_max" = [0.0, 50.0]
[random.u]
targets = ["plant.dist_bias_R"]
dist = "uniform"
low = -1.0
high = 3.0
[random.n]
targets = ["plant.x0"]
dist = "normal"
mean = 0.0
std = 1.0
low = -0.5
[random.l]
targets = ["dosm.K_v"]
dist = "loguniform"
low = 1.0
high = 100.0
[random.c]
targets = ["plant.slip_onset"]
dist = "choice"
values = [0, 2]
""")
    st = sweeps.load_study(p)
    assert len(st.cases) == 2 * 4000
    first = [c for c in st.cases if c["params"]["controller.tau_max"] == 0.0]
    second = [c for c in st.cases if c["params"]["controller.tau_max"] == 50.0]
    assert [c["factors"] for c in first] == [c["factors"] for c in second]   # common draws
    u = np.array([c["factors"]["u"] for c in first])
    n = np.array([c["factors"]["n"] for c in first])
    lg = np.log10([c["factors"]["l"] for c in first])
    ch = [c["factors"]["c"] for c in first]
    # 4000 draws: means within ~4 standard errors
    assert u.min() >= -1 and u.max() <= 3 and abs(u.mean() - 1.0) < 0.04
    assert n.min() >= -0.5 and abs(n.mean() - 0.509) < 0.03      # N(0,1) truncated below -0.5
    assert lg.min() >= 0 and lg.max() <= 2 and abs(lg.mean() - 1.0) < 0.04
    assert set(ch) == {0, 2} and abs(ch.count(2) / len(ch) - 0.5) < 0.04
    c0 = st.cases[0]
    assert c0["plant"]["n_substeps"] == 2 and c0["ctrl"]["K_s"] == 15.0 and c0["ctrl"]["tau_max"] == 0.0
    assert isinstance(c0["plant"]["slip_onset"], int)


@pytest.mark.parametrize("body, message", [
    ('[random.m]\ntargets = ["plant.m_g"]\ndist = "uniform"\nlow = 1\nhigh = 2',
     "has no parameter 'm_g' (did you mean"),
    ('[random.m]\ntargets = ["plant.m_G"]\ndist = "gauss"\nmean = 1\nstd = 2', "is not one of uniform"),
    ('[random.m]\ntargets = ["plant.n_substeps"]\ndist = "uniform"\nlow = 1\nhigh = 4', "not an integer"),
    ('[random.m]\ntargets = ["plant.m_G"]\nscale = true\ndist = "uniform"\nlow = -0.5\nhigh = 1',
     "out of range"),
    ('[grid]\n"controller.k3" = [1.0, 2.0]', "not a parameter of dosm"),
    ('[grid.slip]\nvalues = [1.0]', "needs targets"),
    ('[fixed]\n"plant.m_G" = 11.0\n[grid]\n"plant.m_G" = [9.0]', "set by both"),
    ('[fixed]\n"plant.slip_ramp_time" = 0.0', "case 0 (asmc; plant.slip_ramp_time = 0): [plant] slip_ramp_time"),
    # the cases' tables are checked once each (cases.py): 2.0 is not the 2 that passed
    ('[grid]\n"plant.n_substeps" = [2, 2.0]', "case 2 (asmc; plant.n_substeps = 2): [plant] n_substeps = 2.0 is not an integer"),
])
def test_bad_study_exits_2_before_running(tmp_path, capsys, body, message):
    p = tmp_path / "bad.toml"
    head = 'scenario = "paper-circle"\ncontrollers = ["asmc", "dosm"]\nseed = 1\n'
    p.write_text(head + body + "\n")
    out = tmp_path / "out"
    assert sweep.main(["--spec", str(p), "--out", str(out), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err and "Traceback" not in err
    assert not out.exists()


def test_unknown_scenario_and_missing_seed(tmp_path, capsys):
    p = tmp_path / "s.toml"
    p.write_text('scenario = "paper-circl"\n')
    assert sweep.main(["--spec", str(p), "--out", str(tmp_path / "o")]) == 2
    assert "did you mean paper-circle" in capsys.readouterr().err
    p.write_text('scenario = "line"\nsamples = 3\n[random.m]\ntargets = ["plant.m_G"]\n'
                 'dist = "uniform"\nlow = 9\nhigh = 11\n')
    assert sweep.main(["--spec", str(p), "--out", str(tmp_path / "o")]) == 2
    assert "needs seed" in capsys.readouterr().err


# --- running studies ----------------------------------------------------------------------------

@pytest.mark.slow
def test_inprocess_results_and_reuse_equal_a_fresh_run(inproc, fmu_dir):
    from cosim.engine.runner import run_one
    rows = rows_of(inproc)
    assert len(rows) == 6 and all(r["status"] == "ok" and r["steps"] == 4500 for r in rows)
    assert len({r["worker"] for r in rows}) == 1
    info = json.loads((inproc / "study.json").read_text())
    # the last case ran on Masters reset many times: equal to a fresh Master (run_one), exactly
    case = info["cases"][5]
    from cosim.scenarios import Scenario
    sc = Scenario("x", Path("x"), plant=case["plant"], per_controller={case["controller"]: case["ctrl"]})
    res = run_one(sc, case["controller"], step=1e-3, stop_time=4.5, fmu_dir=fmu_dir, out_dir=None)
    assert res.status == "ok"
    for k in METRIC_KEYS:
        assert res.metrics[k] == rows[5][k], k
    assert rows[0]["asmc.k3"] is not None and rows[1]["asmc.k3"] is None   # applies to asmc only
    assert rows[0]["plant.m_G"] == rows[1]["plant.m_G"]                      # paired draws
    assert (inproc / "summary.txt").is_file() and "| metric |" in (inproc / "summary.md").read_text()


@pytest.mark.slow
def test_kept_masters_are_reset_and_a_failed_run_drops_its_own(fmu_dir):
    """run_one's ``masters`` (what a sweep worker keeps): one Master reused while runs end
    well, closed and dropped after a failure; every run equals one on a fresh Master."""
    from dataclasses import replace

    from cosim.engine.runner import run_one
    from cosim.scenarios import load
    sc = load("paper-circle")
    # K_v = 1e5 makes the sampled DOSM inner loop unstable: the plant FMU fails within steps
    bad = replace(sc, per_controller={**sc.per_controller, "dosm": {**sc.per_controller.get("dosm", {}),
                                                                  "K_v": 1e5}})
    kw = dict(step=1e-3, stop_time=0.5, fmu_dir=fmu_dir, out_dir=None)
    fresh = run_one(sc, "dosm", **kw)
    masters = {}
    runs = [run_one(sc, "dosm", masters=masters, **kw)]
    (kept,) = masters.values()
    runs.append(run_one(sc, "dosm", masters=masters, **kw))
    assert list(masters.values()) == [kept]                  # reset, not loaded again
    failed = run_one(bad, "dosm", masters=masters, **kw)
    assert failed.status == "failed" and 0 < failed.steps < 500 and "fmi2DoStep" in failed.error
    assert masters == {} and kept.units == {}                 # dropped and closed
    runs.append(run_one(sc, "dosm", masters=masters, **kw))
    assert len(masters) == 1 and next(iter(masters.values())) is not kept
    for r in runs:
        assert r.status == "ok" and r.steps == 500 and r.metrics == fresh.metrics


@pytest.mark.slow
def test_local_cluster_is_bit_identical_to_one_process(spec, inproc, fmu_dir, tmp_path):
    out = tmp_path / "cluster"
    assert sweep.main(["--spec", str(spec), "--out", str(out), "--workers", "2", "--batch", "2",
                        "--no-progress", "--fmu-dir", str(fmu_dir)]) == 0
    rows = rows_of(out)
    same_numbers(rows_of(inproc), rows)
    workers = [r["worker"] for r in rows]
    assert len(set(workers)) == 2 and os.getpid() not in {int(w.rsplit(":", 1)[1]) for w in workers}
    assert len(list((out / "parts").glob("part-*.parquet"))) == 3      # one per batch of 2


@pytest.mark.slow
def test_a_crashing_case_is_recorded_and_the_others_finish(spec, inproc, fmu_dir, tmp_path):
    plugin = tmp_path / "crash_plugin.py"
    plugin.write_text(CRASH_PLUGIN)
    out = tmp_path / "crash"
    tmp = tmp_path / "tmp"      # what the killed workers leave behind stays in pytest's folder
    tmp.mkdir()
    env = dict(os.environ, WMR_TEST_CRASH_CASE="2", TMPDIR=str(tmp),
               DASK_DISTRIBUTED__WORKER__PRELOAD=json.dumps([str(plugin)]))
    proc = subprocess.run(SWEEP + ["--spec", str(spec), "--out", str(out), "--workers", "2", "--batch", "2",
                                   "--no-progress", "--fmu-dir", str(fmu_dir)],
                          capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    rows = {r["case"]: r for r in rows_of(out)}
    assert sorted(rows) == list(range(6))
    assert rows[2]["status"] == "failed" and "worker process died" in rows[2]["error"]
    assert all(rows[2][k] is None for k in METRIC_KEYS)
    assert "case 2 (asmc) failed" in proc.stderr
    same_numbers(rows_of(inproc), list(rows.values()), cases=[0, 1, 3, 4, 5])   # the batch mate too
    assert "1 of 3" in (out / "summary.txt").read_text()


@pytest.mark.slow
def test_resume_runs_only_the_missing_cases(inproc, spec, fmu_dir, tmp_path, capsys):
    fmus = ["--fmu-dir", str(fmu_dir)]
    out = tmp_path / "resume"
    shutil.copytree(inproc, out)
    before = {r["case"]: r for r in rows_of(out)}
    parts = sorted((out / "parts").glob("part-*.parquet"))
    lost = {r["case"] for r in pq.read_table(parts[-1]).to_pylist()}       # as if it crashed before
    parts[-1].unlink()
    (out / "results.parquet").unlink()
    capsys.readouterr()
    assert sweep.main(["--spec", str(spec), "--out", str(out), "--workers", "1", "--no-progress", *fmus]) == 2
    assert "already holds a study" in capsys.readouterr().err
    assert sweep.main(["--spec", str(spec), "--out", str(out), "--workers", "1", "--resume",
                        "--no-progress", *fmus]) == 0
    err = capsys.readouterr().err
    assert f"{6 - len(lost)} done before, {len(lost)} to run" in err
    after = {r["case"]: r for r in rows_of(out)}
    same_numbers(list(before.values()), list(after.values()))
    for c in after:      # finished cases were not run again: their wall times are the old ones
        assert (after[c]["wall_s"] == before[c]["wall_s"]) == (c not in lost)
    assert sweep.main(["--spec", str(spec), "--out", str(out), "--workers", "1", "--resume",
                        "--no-progress", *fmus]) == 0
    assert "6 done before, 0 to run" in capsys.readouterr().err
    # a changed study is refused
    spec2 = tmp_path / "other.toml"
    spec2.write_text(SPEC.replace("seed = 11", "seed = 12"))
    assert sweep.main(["--spec", str(spec2), "--out", str(out), "--resume", *fmus]) == 2
    assert "holds another study" in capsys.readouterr().err


@pytest.mark.slow
def test_ctrl_c_then_resume(spec, inproc, fmu_dir, tmp_path):
    out = tmp_path / "interrupted"
    proc = subprocess.Popen(SWEEP + ["--spec", str(spec), "--out", str(out), "--workers", "1", "--batch", "1",
                                     "--no-progress", "--fmu-dir", str(fmu_dir)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not list((out / "parts").glob("part-*.parquet")) and time.monotonic() < deadline:
        time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "--resume" in err and "Traceback" not in err
    n_first = len(rows_of(out))
    assert 1 <= n_first < 6
    assert sweep.main(["--spec", str(spec), "--out", str(out), "--workers", "1", "--resume",
                        "--no-progress", "--fmu-dir", str(fmu_dir)]) == 0
    same_numbers(rows_of(inproc), rows_of(out))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_external_scheduler_on_loopback(spec, inproc, fmu_dir, tmp_path):
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    dask = str(Path(sys.executable).with_name("dask"))
    logs = tmp_path / "dask.log"
    procs = []
    with open(logs, "w") as log:
        try:
            # loopback only: dask's default HTTP addresses listen on every interface
            local = ["--host", "127.0.0.1", "--no-dashboard", "--dashboard-address", "127.0.0.1:0"]
            procs.append(subprocess.Popen([dask, "scheduler", "--port", str(port), *local],
                                          stdout=log, stderr=log))
            procs.append(subprocess.Popen([dask, "worker", addr, "--nthreads", "1", "--nworkers", "1", *local],
                                          stdout=log, stderr=log))
            out = tmp_path / "external"
            code = sweep.main(["--spec", str(spec), "--out", str(out), "--scheduler", addr, "--no-progress",
                                "--fmu-dir", str(fmu_dir)])
            assert code == 0, logs.read_text()[-3000:]
            rows = rows_of(out)
            same_numbers(rows_of(inproc), rows)
            assert len({r["worker"] for r in rows}) == 1       # the one dask worker process
        finally:
            for p in reversed(procs):
                p.terminate()
            for p in reversed(procs):
                try:
                    p.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()


@pytest.mark.slow
def test_replay_records_the_case_with_the_same_metrics(inproc, fmu_dir, tmp_path, capsys):
    out = tmp_path / "replay"
    assert sweep.main(["replay", str(inproc), "3", "--out", str(out), "--no-progress",
                        "--fmu-dir", str(fmu_dir)]) == 0
    text = capsys.readouterr().out
    assert "the metrics equal the study's row exactly" in text
    assert (out / "paper-circle-case3-dosm.rrd").stat().st_size > 10000
    assert sweep.main(["replay", str(inproc), "6"]) == 2
    assert "cases 0 to 5" in capsys.readouterr().err


@pytest.mark.slow
def test_summary_statistics(inproc, capsys):
    rows = rows_of(inproc)
    info = json.loads((inproc / "study.json").read_text())
    summ = {s["controller"]: s for s in sweeps.summarize(rows, info["controllers"])}
    for kind in ("asmc", "dosm"):
        v = np.array([r["peak_torque_after_4s_Nm"] for r in rows if r["controller"] == kind])
        st = summ[kind]["metrics"]["peak_torque_after_4s_Nm"]
        assert st["n"] == 3 and summ[kind]["failures"] == 0
        for name, ref in (("median", np.median(v)), ("p5", np.percentile(v, 5)),
                          ("p95", np.percentile(v, 95)), ("max", v.max())):
            assert math.isclose(st[name], ref, rel_tol=1e-12), (kind, name)
        assert summ[kind]["metrics"]["max_error_after_10s_m"]["n"] == 0   # 4.5 s runs: no t >= 10 s
    capsys.readouterr()
    assert sweep.main(["summary", str(inproc), "--by", "sample"]) == 0
    out = capsys.readouterr().out
    assert "sample=2 dosm" in out
    assert sweep.main(["summary", str(inproc), "--by", "mas"]) == 2
    assert "did you mean mass" in capsys.readouterr().err


@pytest.mark.slow
def test_summary_plot_draws_the_study(inproc, tmp_path, capsys):
    png = tmp_path / "s.png"
    assert sweep.main(["summary", str(inproc), "--plot", str(png), "--metric", "peak_torque_after_4s_Nm"]) == 0
    assert f"study plot: {png}" in capsys.readouterr().out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    assert sweep.main(["summary", str(inproc), "--plot", "--metric", "nope"]) == 2
    assert "--metric 'nope'" in capsys.readouterr().err
