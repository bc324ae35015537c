"""Build everything a user or another FMI tool needs: ``python cosim/build.py [--out build/fmus]``.

The FMUs come from ``fmu_src.build`` (which knows nothing of the master): FMI 2.0 into
``--out``, FMI 3.0 into the folder beside it with "3" appended (build/fmus3; skipped with a
message without pythonfmu3).  Beside the FMI 2.0 folder this writes the SSP of the closed
loop (``WmrClosedLoop.ssp``, cosim/interop/ssp.py) and the FMI Cross-Check files (``cross-check/``,
cosim/interop/cross_check.py), both made by running the FMI 2.0 FMUs just built.  Console script:
``wmr-build``.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Optional, Sequence

from fmu_src import build as fmu_build


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="wmr-build", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=fmu_build.DEFAULT_OUT,
                    help="FMU folder (default build/fmus); the SSP and cross-check files go beside it")
    ap.add_argument("--fmus-only", action="store_true", help="build the FMUs only")
    ap.add_argument("--ssp-scenario", action="append", default=[], metavar="SCENARIO",
                    help="also write <out>/../SCENARIO.ssp: that scenario's closed loop (its path, with the "
                         "ReferenceGenerator and the route packed into it), for libcosim and other SSP tools "
                         "(repeatable; a built-in name or a .toml file)")
    ap.add_argument("--controller", default="asmc", help="the controller of --ssp-scenario's SSP (default asmc)")
    ap.add_argument("--compiled", action="store_true",
                    help="compile the models with mypyc: for this host (build/compiled) and inside the FMUs "
                         "(fmu_src/compile.py; needs pip install mypy and a C compiler)")
    args = ap.parse_args(argv)
    from cosim import scenarios as scn
    try:
        wanted = [scn.load(s) for s in args.ssp_scenario]
    except scn.ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.compiled:
        from fmu_src import compile as fmu_compile
        try:
            print(f"compiled models: {fmu_compile.compile_tree(fmu_compile.ROOT, fmu_compile.DEFAULT_OUT)}")
            built_all = fmu_build.build_all(args.out, compiled=True)
        except fmu_compile.CompileError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    else:
        built_all = fmu_build.build_all(args.out)
    for fmi, built in built_all.items():
        for name, path in built.items():
            print(f"{name} (FMI {fmi}.0): {path}")
    if not args.fmus_only:
        from cosim.interop.cross_check import write_cross_check
        from cosim.interop.ssp import write_ssp
        print(f"SSP: {write_ssp(args.out)}")
        cc = write_cross_check(args.out)
        print(f"cross-check: {Path(args.out).parent / 'cross-check'} ({', '.join(cc)})")
    if wanted:
        from cosim.interop.ssp import write_scenario_ssp
        for sc in wanted:
            print(f"SSP of {sc.name}: {write_scenario_ssp(args.out, sc, args.controller)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
