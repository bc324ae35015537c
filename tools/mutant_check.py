"""Check tests against the mutants a mutmut run left, without a new mutmut run.

    python tools/mutant_check.py --only controller.ctpid tests/test_baselines.py::test_x ...

For each mutant of the last run in ``mutants/`` that survived or had no test (``--only``: whose
name starts with this), run the given tests with that mutant active, as a mutmut worker runs
them (``MUTANT_UNDER_TEST``, ``pytest -x``, inside ``mutants/``), and print ``killed`` or
``SURVIVED``.  The tests are copied to ``mutants/vtests-PID/`` first, so that they are today's
while the mutated code is the run's.  One process for all mutants: cheap where a new mutmut run
would rerun every verdict of the functions the changed test files reach.  A check, not a
score: the score is mutmut's (tools/mutation.py); docs/testing.md says how session 3 used this.
Exit status 1 when a mutant survived, 0 otherwise.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import shutil
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MUTANTS = ROOT / "mutants"
OPEN = {0: "survived", 33: "no tests"}     # mutmut's exit codes of the mutants not killed


def open_mutants(prefix: str = "", mutants: Path = MUTANTS):
    """Names of the mutants of the last run that survived or had no test, sorted."""
    out = []
    for meta in sorted(mutants.rglob("*.py.meta")):
        try:
            codes = json.loads(meta.read_text()).get("exit_code_by_key", {})
        except json.JSONDecodeError:     # a run still going rewrites it this moment: read it again
            time.sleep(0.5)
            codes = json.loads(meta.read_text()).get("exit_code_by_key", {})
        out += [n for n, c in codes.items() if c in OPEN and n.startswith(prefix)]
    return sorted(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("tests", nargs="+", help="pytest node ids or files under tests/")
    ap.add_argument("--only", default="", help="check only the mutants whose name starts with this")
    ap.add_argument("--mutants", type=Path, default=MUTANTS,
                    help="the mutmut run's folder (default: mutants/ of this checkout); the tests are "
                         "still this checkout's, so a run in another worktree can be checked")
    args = ap.parse_args(argv)
    mutants = args.mutants.resolve()
    if not mutants.is_dir():
        print(f"no {mutants}: run tools/mutation.py first", file=sys.stderr)
        return 2
    # one folder per checker, so that several can check against the same run at once
    vtests = mutants / f"vtests-{os.getpid()}"
    shutil.rmtree(vtests, ignore_errors=True)
    shutil.copytree(ROOT / "tests", vtests, ignore=shutil.ignore_patterns("__pycache__"))
    tests = [str(Path(vtests.name) / Path(t).relative_to("tests")) if t.startswith("tests") else t
             for t in args.tests]
    os.chdir(mutants)
    sys.path.insert(0, str(mutants))           # the mutated plant/, controller/, cosim/ first
    import pytest
    from mutmut.mutation.trampoline import set_mutant_under_test
    base = ["-x", "-q", "-p", "no:cacheprovider", "-p", "no:randomly", "-m", "not slow", "--tb=no"]
    survived = 0
    for name in open_mutants(args.only, mutants):
        set_mutant_under_test(name)
        with contextlib.redirect_stdout(io.StringIO()):
            try:
                rc = pytest.main(base + tests)
            except BaseException:               # a mutant that breaks pytest itself is caught too
                rc = 99
        survived += rc == 0
        print(("killed  " if rc else "SURVIVED"), name, flush=True)
    set_mutant_under_test("")
    shutil.rmtree(vtests, ignore_errors=True)
    return 1 if survived else 0


if __name__ == "__main__":
    raise SystemExit(main())
