"""cosim/figures.py: the paper's figures from a run folder, and the study plot."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from cosim.report import figures as F
from cosim.report import study_plot as P
from cosim.record import RunRecorder, read_signals

sys.path.insert(0, str(Path(__file__).parent))
from test_recording import ASMC_NAMES, DOSM_NAMES, LAB, reference, synthetic_run  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def runs_folder(tmp_path, n=11000, lab=False):
    """A folder as cosim/run.py writes it: metrics.json and one recording per run (written in a
    child process, so that the test process stays small for tests/test_reliability.py's memory test)."""
    out = tmp_path / "runs"
    code = f"import sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); " \
           f"from test_figures import write_runs; write_runs({str(out)!r}, {n}, {lab})"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return out


def write_runs(out, n, lab):
    out = Path(out)
    out.mkdir()
    rows = []
    plan = [("paper-circle", "asmc", ASMC_NAMES), ("paper-circle", "dosm", DOSM_NAMES)]
    if lab:
        plan.append(("lab-circle", "asmc", ASMC_NAMES + LAB))
    for sc, ctrl, names in plan:
        t, v = synthetic_run(names, n=n, seed=len(ctrl))
        if sc == "lab-circle":   # a lagging actuator: applied torque off the commanded one
            v[:, names.index("tau_applied_R")] = 0.5 * v[:, names.index("tau_R")]
        with RunRecorder(out / f"{sc}-{ctrl}.rrd", recording_id=f"{sc}-{ctrl}", signal_names=names,
                         reference_xy=reference(), title=f"{sc} / {ctrl}") as rec:
            rec.log_block(t, v)
        rows.append({"scenario": sc, "controller": ctrl, "status": "ok", "recording": f"{sc}-{ctrl}.rrd",
                     "max_error_after_10s_m": 0.02, "max_ex_after_2s_m": 0.01})
    (out / "metrics.json").write_text(json.dumps(rows))
    return out


def assert_picture(path, min_size=(600, 400)):
    img = np.asarray(Image.open(path).convert("RGB"))
    assert img.shape[1] >= min_size[0] and img.shape[0] >= min_size[1]
    assert img.std() > 10   # not blank


@pytest.mark.slow
def test_paper_figures_from_a_run_folder(tmp_path):
    runs = runs_folder(tmp_path, lab=True)
    # in a child process, headless, as a user runs it (and the test process stays small)
    proc = subprocess.run([sys.executable, str(ROOT / "cosim" / "figures.py"), str(runs), "--out",
                           str(tmp_path / "img")], capture_output=True, text=True, timeout=300,
                          env={k: v for k, v in os.environ.items() if k not in ("DISPLAY", "MPLBACKEND")})
    assert proc.returncode == 0, proc.stderr
    made = sorted(p.name for p in (tmp_path / "img").iterdir())
    assert made == sorted(f"{k}.png" for k in ("paper-circle-path", "paper-circle-errors", "paper-circle-torques",
                                                "paper-circle-observer", "lab-circle-lab", "summary"))
    for name in made:
        assert_picture(tmp_path / "img" / name)
    # the lab figure compares with the ideal run of the same curve
    lab = F.load_runs(runs)[("lab-circle", "asmc")]
    assert lab.lab_effects() == ["applied torque", "measured pose"]   # truth 5 cm off, in synthetic_run
    assert F.load_runs(runs)[("paper-circle", "asmc")].lab_effects() == []


def test_figures_read_every_sample(tmp_path):
    runs = runs_folder(tmp_path, n=3000)
    run = F.load_runs(runs)[("paper-circle", "asmc")]
    t, cols = read_signals(runs / "paper-circle-asmc.rrd")
    assert len(run.t) == 3000 and np.array_equal(run.s["tau_R"], cols["tau_R"])
    assert run.reference.shape == (400, 2) and len(run.s["x_Z"]) == 3000
    cx, cy, half = F._steady_window([run])
    assert half >= 0.25


def test_cli_bad_folders(tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "cosim" / "figures.py"), str(tmp_path / "nothing")],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "metrics.json" in proc.stderr and "Traceback" not in proc.stderr


def study_rows():
    rng = np.random.default_rng(3)
    rows = []
    for slip in (0.0, 1.0, 2.0):
        for sample in range(5):
            mass = rng.uniform(0.7, 1.3)
            for ctrl, base in (("asmc", 0.02), ("dosm", 0.2)):
                rows.append({"controller": ctrl, "slip": slip, "mass": mass, "status": "ok",
                             "max_error_after_10s_m": base * (1 + slip) * mass})
    rows.append({"controller": "dosm", "slip": 2.0, "mass": 1.0, "status": "failed",
                 "max_error_after_10s_m": None})
    return rows


def test_plot_study(tmp_path):
    out = P.plot_study(study_rows(), ["slip", "mass"], ["asmc", "dosm"], tmp_path / "study.png")
    assert out == tmp_path / "study.png"
    assert_picture(out, min_size=(900, 350))
    with pytest.raises(ValueError, match="factor"):
        P.plot_study(study_rows(), [], ["asmc"], tmp_path / "x.png")


def test_study_levels_are_medians_and_bands():
    levels, med, lo, hi = P.study_levels(study_rows(), "slip", "dosm")
    assert levels.tolist() == [0.0, 1.0, 2.0]
    y = [r["max_error_after_10s_m"] for r in study_rows() if r["controller"] == "dosm" and r["slip"] == 1.0
         and r["status"] == "ok"]
    assert med[1] == pytest.approx(np.median(y), rel=1e-12)
    assert lo[1] <= med[1] <= hi[1] and hi[1] <= max(y)
    assert P.study_levels(study_rows(), "mass", "dosm") is None   # 15 distinct draws: a scatter only
