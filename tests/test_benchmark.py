"""The benchmark script runs (on a tiny case); its figures are not asserted: speed is not tested."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_benchmark_runs_on_a_tiny_case():
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_cosim.py"), "--stop-time", "0.05",
                           "--steps", "1e-3", "--repeats", "1"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "b/a =" in proc.stdout and "steps/s" in proc.stdout
