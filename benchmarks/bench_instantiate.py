"""What an FMU instance costs to make: instantiate + initialize + free, and reset, through fmpy.

  python benchmarks/bench_instantiate.py [--fmu-dir DIR] [--old-fmu-dir DIR] [--n 200] [--repeats 5]

For every FMU of ``--fmu-dir`` (default: a fresh build in a temporary folder), FMI 2.0 (and
3.0 where ``fmus3/`` is beside it): milliseconds per instantiate-to-free cycle and per reset
(fmi2Reset / fmi3Reset, then initialize again), the median of ``--repeats`` rounds.  A study
resets its masters between cases and the FMI call-sequence fuzz instantiates hundreds of
times, so this is their fixed cost per case or sequence.  With ``--old-fmu-dir`` (a build of
another commit) both are timed round by round, interleaved, and new/old ratios are printed.
Not a test: figures depend on the machine.
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fmpy import extract, read_model_description

from cosim.engine import FmuInstance
from cosim.engine.fmi import Fmi2Unit, Fmi3Unit

ROOT = Path(__file__).resolve().parent.parent


class Subject:
    """One FMU, extracted, its library loaded once (as a host that makes many instances)."""

    def __init__(self, fmu: Path, fmi: int, tmp: Path):
        self.md = read_model_description(str(fmu))
        self.fmi = fmi
        # the master's own units: its logger callbacks (fmpy's default logger reads the
        # message as a printf format, and our FMUs' messages are text)
        cls = Fmi2Unit if fmi == 2 else Fmi3Unit
        self.unit = cls(FmuInstance("b", fmu), self.md, extract(str(fmu), str(tmp)))
        self.slave = self.unit.slave

    def _init(self):
        if self.fmi == 2:
            self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()

    def _free(self):
        # the raw call: fmpy's freeInstance also unloads the library, and the next
        # instantiate would call into the unloaded code
        free = self.slave.fmi2FreeInstance if self.fmi == 2 else self.slave.fmi3FreeInstance
        free(self.slave.component)

    def cycle(self, n: int) -> float:
        """ms per instantiate, initialize, terminate, free."""
        t = time.perf_counter()
        for _ in range(n):
            self.unit.instantiate()
            self._init()
            self.slave.terminate()
            self._free()
        return (time.perf_counter() - t) / n * 1e3

    def reset(self, n: int) -> float:
        """ms per reset and initialize again, on one instance."""
        self.unit.instantiate()
        self._init()
        t = time.perf_counter()
        for _ in range(n):
            self.slave.reset()
            self._init()
        dt = (time.perf_counter() - t) / n * 1e3
        self.slave.terminate()
        self._free()
        return dt


def subjects(fmu_dir: Path, tmp: Path):
    out = {}
    for fmi, folder in ((2, fmu_dir), (3, fmu_dir.parent / "fmus3")):
        for fmu in sorted(folder.glob("*.fmu")) if folder.is_dir() else []:
            out[(fmu.stem, fmi)] = Subject(fmu, fmi, tmp / f"{fmi}-{fmu.stem}")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmu-dir", type=Path, help="the FMI 2.0 FMUs (fmus3/ beside it: FMI 3.0)")
    ap.add_argument("--old-fmu-dir", type=Path, help="another build, timed against this one")
    ap.add_argument("--n", type=int, default=200, help="cycles (and resets) per round")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="wmr-bench-inst-") as tmp:
        tmp = Path(tmp)
        fmu_dir = args.fmu_dir
        if fmu_dir is None:
            fmu_dir = tmp / "build" / "fmus"
            subprocess.run([sys.executable, "-m", "cosim.build", "--out", str(fmu_dir), "--fmus-only"],
                           cwd=ROOT, check=True, capture_output=True)
        trees = {"new": subjects(fmu_dir, tmp / "new")}
        if args.old_fmu_dir:
            trees["old"] = subjects(args.old_fmu_dir, tmp / "old")
        times = {(tree, key, what): [] for tree, subs in trees.items() for key in subs for what in ("cycle", "reset")}
        for r in range(args.repeats):
            order = list(trees) if r % 2 == 0 else list(reversed(trees))
            for key in trees["new"]:
                for tree in order:
                    sub = trees[tree].get(key)
                    if sub is not None:
                        times[(tree, key, "cycle")].append(sub.cycle(args.n))
                        times[(tree, key, "reset")].append(sub.reset(args.n))
        med = {k: statistics.median(v) for k, v in times.items() if v}
        head = f"{'FMU':<22} {'FMI':>3} {'cycle ms':>9} {'reset ms':>9}"
        if "old" in trees:
            head += f" {'old cycle':>10} {'old reset':>10} {'cycle new/old':>14} {'reset new/old':>14}"
        print(head)
        for name, fmi in trees["new"]:
            c, rs = med[("new", (name, fmi), "cycle")], med[("new", (name, fmi), "reset")]
            line = f"{name:<22} {fmi:>3} {c:9.3f} {rs:9.3f}"
            if ("old", (name, fmi), "cycle") in med:
                oc, ors = med[("old", (name, fmi), "cycle")], med[("old", (name, fmi), "reset")]
                line += f" {oc:10.3f} {ors:10.3f} {c / oc:14.3f} {rs / ors:14.3f}"
            print(line)
        print(f"median of {args.repeats} rounds of {args.n}; interleaved with the old build" if "old" in trees
              else f"median of {args.repeats} rounds of {args.n}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
