"""Running the FMI call-sequence fuzz: fmpy children (tests/fmi_fuzz_child.py) and the C host's
op-list mode (tests/c_host/host.c ``--ops``), for tests/test_fuzz_fmi.py and tools/fmi_fuzz.py.

The C host replays the op list the fmpy child recorded while it made the same sequences (the
same generator and seed), then the child's closing run (a fresh instance, 20 steps).  Each
call's statuses must equal fmpy's, obey the rules the fmpy child checked (must fail, must
succeed, a log message with every Discard or Error), and each get's values must equal fmpy's
bit for bit; the process must not die by a signal or hang.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CHILD = ROOT / "tests" / "fmi_fuzz_child.py"
C_HOST = ROOT / "tests" / "c_host" / "host.c"
SEED = 20260125
DISCARD = 2
MAX_PROBLEMS = 20


def make_job(fmu: Path, fmi: int, folder: Path, sequences: int, start: int = 0, seed: int = SEED) -> Path:
    """A child's job file (the FMU extracted once per folder)."""
    from fmpy import extract
    unzip = folder / f"fmi{fmi}-{fmu.stem}"
    if not unzip.exists():
        extract(str(fmu), unzipdir=str(unzip))
    job = folder / f"job-fmi{fmi}-{fmu.stem}-{start}-{sequences}.json"
    job.write_text(json.dumps({"fmu": str(fmu), "unzipdir": str(unzip), "fmi": fmi, "seed": seed,
                               "start": start, "sequences": sequences}))
    return job


def run_fmpy(job: Path, timeout: float = 3600, record: Path = None):
    """(report of the child's last line or None, last sequence started, CompletedProcess)."""
    argv = [sys.executable, str(CHILD), str(job)] + (["--record", str(record)] if record else [])
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=timeout, cwd=ROOT,
                          stdin=subprocess.DEVNULL)
    lines = [json.loads(ln) for ln in proc.stdout.splitlines() if ln.startswith("{")]
    last_seq = next((ln["seq"] for ln in reversed(lines) if "seq" in ln), None)
    report = lines[-1] if proc.returncode == 0 and lines and lines[-1].get("done") else None
    return report, last_seq, proc


def fmpy_problems(report, sequences: int) -> list:
    """What is wrong with an fmpy child's report: [] when the sequences found nothing."""
    if report is None:
        return ["the child host died or gave no report"]
    out = [f"{v['seq']}: {v['call']}: {v['problem']} {v['log']}" for v in report["violations"]]
    if report["sequences"] != sequences:
        out.append(f"{report['sequences']} sequences, not {sequences}")
    if not set(report["statuses"]) <= {"0", "1", "2", "3"}:
        out.append(f"statuses {report['statuses']}")
    if not (report["closed_run_ok"] and report["same_closed_run"]):
        out.append("the sequences left state behind: the closing run differs")
    return out


def compile_c_host(folder: Path) -> Path:
    """tests/c_host/host.c built with the flags tests/test_any_host.py uses (None without cc)."""
    cc = shutil.which("cc")
    if cc is None:
        return None
    out = Path(folder) / "host"
    proc = subprocess.run([cc, "-std=c99", "-O1", "-Wall", "-Wextra", "-Werror", "-o", str(out), str(C_HOST),
                           "-ldl"], capture_output=True, text=True)
    if proc.returncode:
        raise RuntimeError(f"host.c does not compile:\n{proc.stderr}")
    return out


def bare_env() -> dict:
    """No Python in the environment: no LD_PRELOAD, PYTHONHOME or PYTHONPATH; the shim finds libpython."""
    return {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "PYTHONNOUSERSITE": "1"}


def run_c(host: Path, ops: Path, timeout: float = 600):
    """(problems, {"sequences", "calls", "seconds"}) of the C host on an op list recorded by the child."""
    expected = json.loads(Path(str(ops) + ".json").read_text())
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([str(host), "--ops", str(ops)], capture_output=True, text=True, timeout=timeout,
                              env=bare_env(), stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired as exc:
        out = exc.stdout.decode() if isinstance(exc.stdout, bytes) else (exc.stdout or "")
        seqs = [ln for ln in out.splitlines() if ln.startswith("seq ")]
        return [f"the C host hung: no end after {timeout} s, in {seqs[-1] if seqs else 'no sequence'}"], {}
    seconds = time.perf_counter() - t0
    problems = compare(expected, proc.stdout.splitlines())
    if proc.returncode != 0:
        seqs = [ln for ln in proc.stdout.splitlines() if ln.startswith("seq ")]
        how = f"signal {-proc.returncode}" if proc.returncode < 0 else f"exit {proc.returncode}"
        problems.insert(0, f"the C host ended by {how} in {seqs[-1] if seqs else 'no sequence'}: "
                           f"{proc.stderr[-1500:]}")
    stats = {"sequences": sum(1 for e in expected if "seq" in e and e["seq"] >= 0),
             "calls": sum(len(e.get("st", [])) for e in expected), "seconds": seconds}
    return problems, stats


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1, a) == math.copysign(1, b))


def compare(expected: list, out: list) -> list:
    """Problems of the C host's output lines against the fmpy child's recorded calls."""
    problems = []
    seq = None

    def bad(text):
        if len(problems) < MAX_PROBLEMS:
            problems.append(f"sequence {seq}: {text}")

    if len(out) < len(expected) + 1 or out[len(expected)] != "done":
        bad(f"{len(out)} output lines for {len(expected)} op lines and done")
    for i, e in enumerate(expected):
        got = out[i] if i < len(out) else None
        if got is None:
            break
        if "seq" in e:
            seq = e["seq"]
            if got != f"seq {seq}":
                bad(f"'{got}' where 'seq {seq}' was expected")
                break
            continue
        line = e["line"]
        op = line.split()[0]
        if op in ("inst", "free", "reload"):
            if got != ("inst" if op == "inst" else "-"):
                bad(f"{line}: '{got}'")
            continue
        head, _, vals = got.partition("|")
        pairs = [p.split(":") for p in head.split()]
        try:
            st = [int(a) for a, _ in pairs]
            n_log = [int(b) for _, b in pairs]
        except ValueError:
            bad(f"{line}: '{got}'")
            continue
        want = [x[0] for x in e["st"]]
        if st != want:
            bad(f"{line[:300]}: statuses {st} in C, {want} through fmpy")
        for (s, n), x in zip(zip(st, n_log), e["st"]):
            if s >= DISCARD and n == 0:
                bad(f"{line[:300]}: status {s} without a log message")
            if len(x) > 2 and x[2] and s < DISCARD:
                bad(f"{line[:300]}: status {s} for a call that must fail")
            if len(x) > 3 and x[3] and s != 0:
                bad(f"{line[:300]}: status {s} for a call that must succeed")
        if "vals" in e and st == want == [0]:
            got_vals = [float(x) for x in vals.split()]
            if len(got_vals) != len(e["vals"]) or not all(map(_same, got_vals, e["vals"])):
                bad(f"{line[:300]}: values {got_vals} in C, {e['vals']} through fmpy")
    return problems
