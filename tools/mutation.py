"""Mutation testing of the models: mutmut over plant/, controller/ and cosim/engine/metrics.py.

    pip install -e ".[test,mutation]"
    python tools/mutation.py                 # fresh run, one worker; prints the score
    python tools/mutation.py --jobs 2        # both cores (when nobody else needs them)
    python tools/mutation.py --resume        # keep mutants/ and rerun what changed
    python tools/mutation.py --show          # also print the diff of every surviving mutant
    python tools/mutation.py --check-listed  # no run: is every survivor of mutants/ listed?

What is mutated and which tests run is configured once, in pyproject.toml [tool.mutmut]:
the fast unit tests of the models, no FMU.  A whole run takes about 35 min on 2 free cores.
Not run in CI.  The score is mutmut's own: (killed + timeout) / (total - skipped), in %.
Exit status 0 when the score reaches --min-score (default 90) and every survivor is listed,
1 otherwise, 2 when mutmut is missing or its run failed.  Each survivor is listed, with the
reason it may stay, in a table of docs/mutants/ (by its full name, as mutmut prints it;
docs/mutants/session6.md indexes those of the last whole run).
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

from mutant_check import open_mutants   # tools/ is this script's folder: on sys.path

ROOT = Path(__file__).resolve().parent.parent
MUTANTS = ROOT / "mutants"
LISTS = ROOT / "docs" / "mutants"
_NAME = re.compile(r"`([\w.ǁ]+__mutmut_\d+)`")


def listed() -> set:
    """The mutant names (full, in backticks) that the tables of docs/mutants/ give a reason for."""
    return {m for f in sorted(LISTS.glob("*.md")) for m in _NAME.findall(f.read_text())}


def _mutmut(*args: str, log=None) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "mutmut", *args]
    return subprocess.run(cmd, cwd=ROOT, stdout=log or subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True, preexec_fn=lambda: os.nice(5))


def results():
    """{mutant name: status} of every mutant that was not killed, from ``mutmut results``."""
    out = _mutmut("results").stdout
    found = {}
    for line in out.splitlines():
        m = re.match(r"\s*([\w.ǁ]+__mutmut_\d+): (.+)$", line)
        if m:
            found[m.group(1)] = m.group(2).strip()
    return found


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=1, help="mutmut worker processes (default 1)")
    ap.add_argument("--resume", action="store_true",
                    help="keep mutants/ from the last run (default: start afresh, since mutmut "
                         "does not copy a source file again that it copied before)")
    ap.add_argument("--min-score", type=float, default=90.0, help="exit 1 below this score, %%")
    ap.add_argument("--show", action="store_true", help="print the diff of each surviving mutant")
    ap.add_argument("--check-listed", action="store_true",
                    help="no run: list the survivors of mutants/ that docs/mutants/ does not name")
    args = ap.parse_args(argv)
    if args.check_listed:
        if not MUTANTS.is_dir():
            print(f"no {MUTANTS}: run tools/mutation.py first", file=sys.stderr)
            return 2
        return _check_listed()
    try:
        import mutmut  # noqa: F401
    except ImportError:
        print('mutmut is not installed: pip install -e ".[mutation]"', file=sys.stderr)
        return 2
    if MUTANTS.exists() and not args.resume:
        shutil.rmtree(MUTANTS)
    MUTANTS.mkdir(exist_ok=True)
    log_path = MUTANTS / "run.log"
    print(f"mutmut run --max-children {args.jobs} (log: {log_path.relative_to(ROOT)}) ...", flush=True)
    with open(log_path, "w") as log:
        run = _mutmut("run", "--max-children", str(args.jobs), log=log)
    if run.returncode != 0:
        print(f"mutmut run failed (exit {run.returncode}); the end of its log:", file=sys.stderr)
        print(log_path.read_text()[-3000:], file=sys.stderr)
        return 2
    _mutmut("export-cicd-stats")
    stats = json.loads((MUTANTS / "mutmut-cicd-stats.json").read_text())
    tested = stats["total"] - stats["skipped"]
    killed = stats["killed"] + stats["timeout"]
    score = 100.0 * killed / tested if tested else 0.0
    left = results()
    for name, status in sorted(left.items()):
        print(f"  {status:10s} {name}")
        if args.show and status == "survived":
            diff = _mutmut("show", name).stdout
            print("\n".join("      " + ln for ln in diff.splitlines() if ln[:1] in "+-"
                            and not ln.startswith(("+++", "---"))))
    print(f"mutants: {stats['total']} total, {stats['killed']} killed, {stats['timeout']} timeout, "
          f"{stats['survived']} survived, {stats['no_tests']} without a test, "
          f"{stats['suspicious']} suspicious, {stats['skipped']} skipped")
    print(f"mutation score: {score:.1f} % ({killed} of {tested})")
    unlisted = _check_listed()
    return 0 if score >= args.min_score and not unlisted else 1


def _check_listed() -> int:
    """Print the survivors of mutants/ without a row in docs/mutants/; 1 if there is one, else 0."""
    survivors = open_mutants()            # survived or without a test, read from the run's .meta files
    names = listed()
    missing = [n for n in survivors if n not in names]
    for n in missing:
        print(f"  not listed {n}")
    print(f"survivors listed in docs/mutants/: {len(survivors) - len(missing)} of {len(survivors)}")
    return 1 if missing else 0


if __name__ == "__main__":
    raise SystemExit(main())
