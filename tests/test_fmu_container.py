"""The closed loop packed by the FMU Container of fmu-manipulation-toolbox (issue 33): one FMU
whose own C code runs our plant and controller FMUs, built from our SSP, FMI 2.0 and 3.0.

Run through fmpy for 5 s of case 1, it gives our Jacobi master's plant pose bit for bit (the
container steps its FMUs in parallel mode: every FMU from the outputs of the step before, as
our Jacobi order does).  Skipped when fmu-manipulation-toolbox is not installed (it is in the
test extra).
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim.engine import Master, system
from cosim.interop.ssp import write_ssp

pytest.importorskip("fmu_manipulation_toolbox")

H = system.STEP
N = 5000
POSE = ("x", "y", "theta")
_CONTAINER = ("import sys; from fmu_manipulation_toolbox.cli.fmucontainer import fmucontainer; "
              "sys.argv[0] = 'fmucontainer'; sys.exit(fmucontainer())")


def container(ssp: Path, fmi: int) -> Path:
    """``fmucontainer -container <ssp>:0.001`` beside the SSP: the container FMU's path."""
    cmd = [sys.executable, "-c", _CONTAINER, "-container", f"{ssp.name}:{H}", "-fmu-directory", str(ssp.parent)]
    proc = subprocess.run(cmd + (["-fmi", "3"] if fmi == 3 else []), cwd=ssp.parent, capture_output=True,
                          text=True, timeout=300)
    fmu = ssp.with_suffix(".fmu")
    assert proc.returncode == 0 and fmu.is_file(), proc.stdout[-2000:] + proc.stderr[-2000:]
    return fmu


@pytest.mark.slow
@pytest.mark.parametrize("fmi", [2, 3])
def test_fmu_container_runs_the_loop_like_our_jacobi_master(built, tmp_path, fmi):
    import fmpy
    fmus = built.fmus if fmi == 2 else built.fmus3
    ssp = write_ssp(fmus, tmp_path / f"loop{fmi}.ssp")
    res = fmpy.simulate_fmu(str(container(ssp, fmi)), stop_time=N * H, step_size=H, output_interval=H)
    theirs = np.column_stack([res[f"wmrplant.{v}"] for v in POSE])
    instances, connections = system.closed_loop("asmc", fmus)
    with Master(instances, H, connections=connections, order="jacobi") as m:
        m.initialize()
        idx = [m.signal_names.index(f"{system.PLANT}.{v}") for v in POSE]
        rows = []
        m.run(N * H, on_block=lambda t, r: rows.append(r[:, idx].copy()))
    ours = np.concatenate(rows)
    assert theirs.shape == ours.shape == (N + 1, 3)
    assert np.array_equal(theirs, ours), np.abs(theirs - ours).max()
    # not trivially equal: one step off is millimetres apart, and the robot moved
    assert np.abs(theirs[1:] - ours[:-1]).max() > 1e-3 and np.ptp(ours[:, 1]) > 3.0
