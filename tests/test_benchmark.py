"""The benchmark script runs (on a tiny case); its figures are not asserted: speed is not tested."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_benchmark_runs_on_a_tiny_case():
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_cosim.py"), "--stop-time", "0.05",
                           "--steps", "1e-3", "--repeats", "1"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "b/a =" in proc.stdout and "steps/s" in proc.stdout


@pytest.mark.slow
def test_ab_benchmark_prints_paired_ratios_on_a_tiny_case():
    """bench_ab.py against this same checkout: the table and the paired ratio line."""
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_ab.py"), "--old", str(ROOT),
                           "--new", str(ROOT), "--variant", "a", "--stop-time", "0.05", "--repeats", "1",
                           "--warmup", "0"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "variant a" in proc.stdout and "new/old" in proc.stdout


@pytest.mark.slow
def test_bitwise_check_finds_equal_runs_equal_and_a_changed_value(tmp_path, fmu_dir):
    """check_bitwise.py: a folder against itself is all equal; one changed float is reported."""
    import json
    import math
    script = str(ROOT / "benchmarks" / "check_bitwise.py")
    out = tmp_path / "runs"
    proc = subprocess.run([sys.executable, script, "run", str(out), "--stop-time", "0.05", "--fmu-dir",
                           str(fmu_dir)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    same = subprocess.run([sys.executable, script, "compare", str(out), str(out)], capture_output=True, text=True)
    assert same.returncode == 0 and "all equal" in same.stdout, same.stdout + same.stderr
    rows = json.loads((out / "metrics.json").read_text())
    assert len(rows) == 6
    key = next(k for k, v in rows[0].items() if isinstance(v, float) and k != "wall_s")
    rows[0][key] = math.nextafter(rows[0][key], math.inf)     # one ulp off
    ref = tmp_path / "ref.json"
    ref.write_text(json.dumps(rows))
    diff = subprocess.run([sys.executable, script, "compare", str(ref), str(out)], capture_output=True, text=True)
    assert diff.returncode == 1 and key in diff.stdout, diff.stdout
