"""Seeded bugs: each plausible one-line bug must fail the fast tier (pytest -m "not slow").

    python tools/seeded_bugs.py              # every bug, against the whole fast tier
    python tools/seeded_bugs.py --old-tests  # the same without this change's test files
    python tools/seeded_bugs.py coriolis-L tau2-start   # some bugs only

Each bug is applied to a scratch copy of the checkout (the files git tracks or would
track), never to the checkout itself, and the whole fast tier runs in that copy (its own
FMU build included, so fmu_src/ and cosim/ bugs reach the FMUs); the number of failing
tests and the files they are in are reported.  The copy without a bug is run first and
must pass.  About 25 s per bug on an idle 2-core machine.
tests/test_benchmark.py is left out: it needs the checkout's build/ (an SSP file).
Exit status 0 when every bug was caught, 1 otherwise.  docs/testing.md lists the results.
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# id: (category of the issue, file, text, replacement); the text occurs exactly once (the paper's
# part where the code has several: observer (16)'s s, Asmc.step's tau1, the explicit switching's
# tau2, the master's single-rate step; tests/test_docs.py checks it)
BUGS = {
    "coriolis-R": ("plant: one wheel's Coriolis term", "plant/body.py",
                   "fr = tau_R - bw * wl", "fr = tau_R + bw * wl"),
    "coriolis-L": ("plant: one wheel's Coriolis term", "plant/body.py",
                   "fl = tau_L + bw * wr", "fl = tau_L - bw * wr"),
    "dist-swapped": ("plant: disturbance on the wrong wheel", "plant/body.py",
                     "tdr, tdl = td", "tdl, tdr = td"),
    "dist-R-gets-L": ("plant: disturbance on the wrong wheel", "plant/body.py",
                      "model.g * etad - tdr", "model.g * etad - tdl"),
    "dist-sign": ("plant: disturbance sign", "plant/body.py",
                  "model.g * etad - tdr", "model.g * etad + tdr"),
    "lateral-C-sign": ("plant: a slip term's sign", "plant/body.py",
                       "gld) - ceta - model.g", "gld) + ceta - model.g"),
    "observer-a1-for-a2": ("controller: observer gains inside s", "controller/asmc_observer.py",
                           "xi2d = (-a2 * math.tanh(b * (xi1[0] - x1[0])), -a2 * math.tanh(b * (xi1[1] - x1[1])))",
                           "xi2d = (-self.a1 * math.tanh(b * (xi1[0] - x1[0])), -self.a1 * math.tanh(b * (xi1[1] - x1[1])))"),
    "observer-xi1-for-xi2": ("controller: observer states inside s", "controller/asmc_observer.py",
                             "x1[1])))\n        sv = (x2d[0] + k2 * (x2[0] + xi2[0])",
                             "x1[1])))\n        sv = (x2d[0] + k2 * (x2[0] + xi1[0])"),
    "k1-k2-swapped": ("controller: k1/k2 swapped", "controller/asmc.py",
                      "model, lam, k1, k2 = self.model, self.lam, self.k1, self.k2",
                      "model, lam, k1, k2 = self.model, self.lam, self.k2, self.k1"),
    "k1-k2-swapped-in-s": ("controller: k1/k2 swapped", "controller/asmc_observer.py",
                           "x1[1])))\n        sv = (x2d[0] + k2 * (x2[0] + xi2[0]) + k1 * x1[0]",
                           "x1[1])))\n        sv = (x2d[0] + k1 * (x2[0] + xi2[0]) + k2 * x1[0]"),
    "tau2-start": ("controller: tau2 period mean -> start value", "controller/asmc_torque.py",
                   "t2 = (frac * tau2[0] - kk * s0, frac * tau2[1] - kk * s1)", "t2 = tau2"),
    "ref-outputs-swapped": ("FMU: reference outputs swapped", "fmu_src/cores/controller.py",
                            "[tau[0], tau[1], ref[0], ref[1]]", "[tau[0], tau[1], ref[1], ref[0]]"),
    "jacobi-as-gauss-seidel": ("master: ordering", "cosim/engine/master.py",
                               'elif self.order == "jacobi":', "elif False:"),
    "gauss-seidel-as-jacobi": ("master: ordering", "cosim/engine/master.py",
                               'elif self.order == "jacobi":', "elif True:"),
}

# the test files of the "tests that fail when the physics is wrong" change
NEW_TESTS = ("tests/test_physics.py", "tests/test_law_terms.py", "tests/test_fmu_outputs.py",
             "tests/test_orderings.py", "tests/test_model_api.py", "tests/test_metrics_edges.py")


def scratch_copy(dest: Path) -> None:
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.split("\0")
    for f in filter(None, files):
        src = ROOT / f
        if src.is_file():
            (dest / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / f)


def fast_tier(copy: Path):
    """Run the fast tier in ``copy``; (exit code, failing tests' summary, seconds)."""
    env = dict(os.environ, PYTHONPATH=str(copy))
    t0 = time.monotonic()
    # the test of this tool's own patterns fails in every seeded copy, by design: left out
    proc = subprocess.run([sys.executable, "-m", "pytest", "-m", "not slow", "-q",
                           "-p", "no:cacheprovider", "--ignore", "tests/test_benchmark.py",
                           "--deselect", "tests/test_docs.py::test_every_seeded_bug_applies_to_the_code_as_it_is"],
                          cwd=copy, env=env, capture_output=True, text=True)
    failed = re.findall(r"^(?:FAILED|ERROR) (\S+)", proc.stdout, re.M)
    files = sorted({f.split("::")[0].removeprefix("tests/") for f in failed})
    summary = f"{len(failed)} failed: {', '.join(files)}" if failed else ""
    return proc.returncode, summary, time.monotonic() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bugs", nargs="*", help=f"bug ids (default all): {', '.join(BUGS)}")
    ap.add_argument("--old-tests", action="store_true",
                    help=f"remove {', '.join(NEW_TESTS)} from the copy first")
    args = ap.parse_args(argv)
    unknown = [b for b in args.bugs if b not in BUGS]
    if unknown:
        ap.error(f"unknown bug {', '.join(unknown)}; known: {', '.join(BUGS)}")
    chosen = args.bugs or list(BUGS)
    missed = []
    with tempfile.TemporaryDirectory(prefix="seeded_bugs_") as tmp:
        clean = Path(tmp) / "clean"
        scratch_copy(clean)
        if args.old_tests:
            for f in NEW_TESTS:
                (clean / f).unlink(missing_ok=True)
        rc, first, secs = fast_tier(clean)
        if rc != 0:
            print(f"the copy without a bug fails the fast tier (exit {rc}, {first}): fix that first")
            return 1
        print(f"{'(no bug)':24s} passes                  {secs:5.1f} s")
        for bug in chosen:
            category, rel, old, new = BUGS[bug]
            work = Path(tmp) / bug
            shutil.copytree(clean, work)
            text = (work / rel).read_text()
            if text.count(old) != 1:
                print(f"{bug:24s} CANNOT APPLY: {old!r} occurs {text.count(old)} times in {rel}")
                missed.append(bug)
                continue
            (work / rel).write_text(text.replace(old, new))
            rc, first, secs = fast_tier(work)
            verdict = "caught" if rc == 1 else ("SURVIVED" if rc == 0 else f"exit {rc}")
            if rc != 1:
                missed.append(bug)
            print(f"{bug:24s} {verdict:8s} {secs:5.1f} s  {first}   [{category}]", flush=True)
            shutil.rmtree(work)
    print(f"{len(chosen) - len(missed)} of {len(chosen)} seeded bugs caught by the fast tier"
          + (" (old tests only)" if args.old_tests else ""))
    return 0 if not missed else 1


if __name__ == "__main__":
    raise SystemExit(main())
