"""The compiled models (fmu_src/compile.py, mypyc) against their source: the same floats, bit for
bit, on every scenario and controller; and the loader (fmu_src/native.py) refusing what does
not match.  The compile needs mypyc and a C compiler (about a minute): skipped without them."""
from __future__ import annotations

import importlib.machinery
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fmu_src import native
from fmu_src.compile import COMPILED, mypyc_version

ROOT = Path(__file__).resolve().parent.parent
SUFFIX = importlib.machinery.EXTENSION_SUFFIXES[0]


def _can_compile() -> str:
    if mypyc_version() is None:
        return "mypyc is not installed (pip install mypy)"
    if shutil.which(os.environ.get("CC", "cc")) is None and shutil.which("gcc") is None:
        return "no C compiler"
    return ""


def _manifest(folder: Path, src: Path, digest: str, suffix: str = SUFFIX) -> None:
    """A manifest of one module, plant.fake, whose source is src/plant/fake.py."""
    (folder / "plant").mkdir(parents=True, exist_ok=True)
    (folder / "shared_mypyc.so").write_bytes(b"")
    (folder / "plant" / f"fake{suffix}").write_bytes(b"")
    folder.joinpath(native.MANIFEST).write_text(json.dumps({
        "compiler": "mypyc test", "suffix": suffix, "package": "", "shared": "wmr_test_shared_mypyc",
        "shared_file": "shared_mypyc.so",
        "modules": {"plant.fake": {"file": f"plant/fake{suffix}", "sha256": digest}}}))


@pytest.fixture
def fake_tree(tmp_path):
    src = tmp_path / "src"
    (src / "plant").mkdir(parents=True)
    (src / "plant" / "fake.py").write_text("X = 1\n")
    return src, tmp_path / "compiled"


def test_a_stale_compiled_module_is_ignored_with_a_note(fake_tree):
    src, folder = fake_tree
    _manifest(folder, src, "0" * 64)
    used, note = native.enable(folder, src)
    assert not used
    assert "stale" in note and "fake.py" in note and note == native.status()


def test_compiled_modules_of_another_python_are_ignored(fake_tree):
    src, folder = fake_tree
    _manifest(folder, src, native.source_digest(src / "plant" / "fake.py"), suffix=".cpython-39-x86_64-linux-gnu.so")
    used, note = native.enable(folder, src)
    assert not used and "cpython-39" in note


def test_a_module_that_does_not_load_leaves_the_source(fake_tree):
    src, folder = fake_tree
    _manifest(folder, src, native.source_digest(src / "plant" / "fake.py"))   # empty .so files
    before = list(sys.meta_path)
    used, note = native.enable(folder, src)
    assert not used and "did not load" in note
    assert sys.meta_path == before and "wmr_test_shared_mypyc" not in sys.modules


def test_no_folder_no_manifest(tmp_path):
    used, note = native.enable(tmp_path / "none", tmp_path)
    assert not used and "no compiled models" in note


def test_without_mypyc_or_a_compiler_the_compile_stops_with_a_message(monkeypatch, tmp_path):
    from fmu_src import compile as fc
    monkeypatch.setattr(fc, "mypyc_version", lambda: None)
    with pytest.raises(fc.CompileError, match="mypyc is not installed .* the models stay pure Python"):
        fc.compile_tree(ROOT, tmp_path / "c")
    monkeypatch.setattr(fc, "mypyc_version", lambda: "2.4.1")
    monkeypatch.setattr(fc.shutil, "which", lambda name: None)
    with pytest.raises(fc.CompileError, match="no C compiler"):
        fc.compile_tree(ROOT, tmp_path / "c")
    assert not (tmp_path / "c").exists()
    assert fc.main(["--out", str(tmp_path / "c")]) == 1


def test_the_host_says_which_models_it_runs():
    env = dict(os.environ, WMR_MODELS="pure")
    out = subprocess.run([sys.executable, "cosim/run.py", "--verbose", "--list"], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "models: pure Python source (WMR_MODELS=pure)" in out.stderr


@pytest.fixture(scope="module")
def compiled_dir(tmp_path_factory):
    why = _can_compile()
    if why:
        pytest.skip(why)
    out = tmp_path_factory.mktemp("compiled")
    proc = subprocess.run([sys.executable, "fmu_src/compile.py", "--out", str(out)], cwd=ROOT,
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out


def _inprocess(out: Path, env: dict) -> str:
    proc = subprocess.run([sys.executable, "benchmarks/check_bitwise.py", "inprocess", str(out),
                           "--stop-time", "4"], cwd=ROOT, env={**os.environ, **env},
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc.stdout


@pytest.mark.slow
def test_compiled_models_give_the_same_floats_on_every_scenario(compiled_dir, tmp_path):
    """Every scenario (paper, lab, the others) with every controller, 4 s in-process (past the
    slip onset at 2 s): every output array of the compiled models == the source's."""
    manifest = json.loads((compiled_dir / native.MANIFEST).read_text())
    assert sorted(manifest["modules"]) == sorted(COMPILED)
    assert "-ffp-contract=off" in manifest["cflags"]
    got = _inprocess(tmp_path / "compiled.npz", {"WMR_COMPILED": str(compiled_dir), "WMR_MODELS": ""})
    assert f"compiled models (mypyc" in got, got
    want = _inprocess(tmp_path / "pure.npz", {"WMR_MODELS": "pure"})
    assert "pure Python source" in want
    with np.load(tmp_path / "compiled.npz") as a, np.load(tmp_path / "pure.npz") as b:
        assert sorted(a.files) == sorted(b.files)
        scen = {k.split("/")[0] for k in a.files}
        assert {"paper-circle", "paper-trifolium", "lab-circle", "lab-route"} <= scen
        assert {k.split("/")[1] for k in a.files} >= {"asmc", "dosm"}
        differ = [k for k in a.files if not (a[k].shape == b[k].shape and np.all(a[k] == b[k]))]
        assert not differ, differ[:10]
        # the comparison sees the run: the torques move, past the slip onset
        assert np.ptp(a["paper-circle/asmc/tau_R"]) > 1.0 and a["paper-circle/asmc/time"][-1] == 4.0


_FMU_LOG = """
import hashlib, json, sys
import fmpy
msgs = []
res = fmpy.simulate_fmu(sys.argv[1], stop_time=0.005, output_interval=1e-3, debug_logging=True,
                        logger=lambda c, i, s, cat, m: msgs.append(m.decode()))
print(json.dumps({"log": [m for m in msgs if m.startswith("models: ")],
                  "outputs": hashlib.sha256(res.tobytes()).hexdigest(), "n": len(res)}))
"""


def _fmu_log(path: Path) -> dict:
    """The 'models: ' log lines and a hash of the outputs of a short fmpy run of an FMI 2.0 FMU,
    in a fresh process (a bundled package already imported would be reused)."""
    proc = subprocess.run([sys.executable, "-c", _FMU_LOG, str(path)], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.splitlines()[-1])


@pytest.mark.slow
def test_compiled_fmus_give_the_floats_of_the_pure_ones_and_fall_back(fmu_dir, tmp_path):
    """FMUs built --compiled: valid, the same floats as the session's pure FMUs through the master,
    the compiled models logged at instantiate; with compiled modules for another Python they
    log the fallback and run the source, with the same floats."""
    import zipfile

    from fmpy.validation import validate_fmu

    from cosim.engine.runner import run_one
    from cosim.scenarios import load
    why = _can_compile()
    if why:
        pytest.skip(why)
    out = tmp_path / "fmus"
    proc = subprocess.run([sys.executable, "-m", "fmu_src.build", "--compiled", "--fmi", "2", "--out", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=1200)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for name in ("WmrPlant", "AsmcController", "DosmController"):
        assert validate_fmu(str(out / f"{name}.fmu")) == [], name
    for c in ("asmc", "dosm"):
        got = run_one(load("paper-circle"), c, step=1e-3, stop_time=3.0, fmu_dir=out, out_dir=None, keep_arrays=True)
        want = run_one(load("paper-circle"), c, step=1e-3, stop_time=3.0, fmu_dir=fmu_dir, out_dir=None,
                       keep_arrays=True)
        assert got.status == want.status == "ok", (got.error, want.error)
        assert sorted(got.arrays) == sorted(want.arrays)
        differ = [k for k in got.arrays if not np.array_equal(got.arrays[k], want.arrays[k])]
        assert not differ, (c, differ)
    run = _fmu_log(out / "WmrPlant.fmu")
    assert len(run["log"]) == 1 and run["log"][0].startswith("models: compiled models (mypyc"), run
    # the same FMU with its compiled modules declared for another Python
    other = tmp_path / "WmrPlant.fmu"
    with zipfile.ZipFile(out / "WmrPlant.fmu") as zin, zipfile.ZipFile(other, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename.endswith("_compiled/compiled.json"):
                data = data.replace(SUFFIX.encode(), b".cpython-39-x86_64-linux-gnu.so")
            zout.writestr(item, data)
    run2 = _fmu_log(other)
    assert len(run2["log"]) == 1 and "pure Python source: the compiled models are for .cpython-39" in run2["log"][0]
    assert run2["n"] == run["n"] == 6 and run2["outputs"] == run["outputs"]


_TYRE_CHILD = """
import sys
import numpy as np
import cosim
from cosim.engine.inprocess import run_closed_loop
plant = dict(tyre_model=1, tau_limit=20.0, motor_lag=0.01, patch_x_min=4.0, patch_x_max=6.0,
             patch_y_min=-4.0, patch_y_max=4.0, slope=0.05, slope_dir=1.0)
np.savez(sys.argv[1], **run_closed_loop("asmc", None, 2.0, 1e-3, plant=plant))
print(cosim.MODELS)
"""


@pytest.mark.slow
def test_compiled_tyre_plant_gives_the_same_floats(compiled_dir, tmp_path):
    """The tyre plant (tyre_model = 1: patch, slope, lag, limit, sliding at case 1's start),
    2 s in-process: every output array of the compiled models == the source's."""
    outs = {}
    for kind, env in (("compiled", {"WMR_COMPILED": str(compiled_dir), "WMR_MODELS": ""}),
                      ("pure", {"WMR_MODELS": "pure"})):
        proc = subprocess.run([sys.executable, "-c", _TYRE_CHILD, str(tmp_path / f"{kind}.npz")], cwd=ROOT,
                              env={**os.environ, **env}, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        outs[kind] = proc.stdout
    assert "compiled models (mypyc" in outs["compiled"] and "pure Python source" in outs["pure"]
    with np.load(tmp_path / "compiled.npz") as a, np.load(tmp_path / "pure.npz") as b:
        assert sorted(a.files) == sorted(b.files) and "grip_use_R" in a.files
        differ = [k for k in a.files if not np.array_equal(a[k], b[k])]
        assert not differ, differ
        assert np.max(a["grip_use_R"]) > 0.99      # the run slid: the saturated branch ran too
