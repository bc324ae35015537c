"""The benchmark script runs (on a tiny case); its figures are not asserted: speed is not tested."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_benchmark_runs_on_a_tiny_case(fmu_dir):
    """On the session's FMUs: without --fmu-dir it would build its own into the checkout's build/."""
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_cosim.py"), "--stop-time", "0.05",
                           "--steps", "1e-3", "--repeats", "1", "--fmu-dir", str(fmu_dir)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "b/a =" in proc.stdout and "steps/s" in proc.stdout and "d/b =" in proc.stdout   # libcosim ran too


@pytest.mark.slow
def test_ab_benchmark_prints_paired_ratios_on_a_tiny_case():
    """bench_ab.py against this same checkout: the table and the paired ratio line (variant a,
    in-process: no FMU is built)."""
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_ab.py"), "--old", str(ROOT),
                           "--new", str(ROOT), "--variant", "a", "--stop-time", "0.05", "--repeats", "1",
                           "--warmup", "0"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "variant a" in proc.stdout and "new/old" in proc.stdout


@pytest.mark.slow
def test_instantiate_benchmark_times_every_fmu_against_another_build(fmu_dir):
    """bench_instantiate.py with the session's build as both builds: a row per FMU and FMI version."""
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_instantiate.py"), "--fmu-dir",
                           str(fmu_dir), "--old-fmu-dir", str(fmu_dir), "--n", "2", "--repeats", "1"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    rows = [line.split() for line in proc.stdout.splitlines()[1:-1]]
    assert {(r[0], r[1]) for r in rows} == {(p.stem, v) for p in fmu_dir.glob("*.fmu") for v in ("2", "3")}
    assert all(len(r) == 8 and float(r[2]) > 0 and float(r[3]) > 0 for r in rows), proc.stdout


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


def test_sweep_benchmark_reads_the_old_trees_table(tmp_path):
    """bench_sweep.py --old parses the other tree's own table (block by block, variant by
    variant), as that tree's script prints it."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import bench_sweep
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))
    (tmp_path / "benchmarks").mkdir()
    table = ("2 cores; load average before: 0.50\n\n"
             "24 cases of 5 s at 0.001 s (5000 steps each)\n"
             f"{'variant':<44}{'batch':>6}{'start s':>9}{'run s':>8}{'cases/s':>9}{'best':>8}{'x':>7}\n"
             f"{'in-process (--workers 1)':<44}{6:>6}{0.0:>9.2f}{5.67:>8.2f}{4.24:>9.2f}{4.33:>8.2f}{1.0:>7.2f}\n"
             f"{'LocalCluster, 2 workers':<44}{3:>6}{0.54:>9.2f}{3.53:>8.2f}{6.80:>9.2f}{7.38:>8.2f}{1.6:>7.2f}\n\n"
             "200 cases of 0.2 s at 0.001 s (200 steps each)\n"
             f"{'in-process (--workers 1)':<44}{50:>6}{0.0:>9.2f}{2.27:>8.2f}{88.1:>9.2f}{89.9:>8.2f}{0.92:>7.2f}\n")
    (tmp_path / "benchmarks" / "bench_sweep.py").write_text(f"print({table!r})\n")
    got = bench_sweep.old_rates(tmp_path, ["--cases", "24"])
    assert got == {(0, "in-process (--workers 1)"): 4.24, (0, "LocalCluster, 2 workers"): 6.80,
                   (1, "in-process (--workers 1)"): 88.1}
