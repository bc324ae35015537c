"""The import structure of docs/architecture.md, checked on the code: imports only go down
the layers, no two modules import each other (directly or round a circle), and no module of
plant/, controller/, fmu_src/ or cosim/ is over 400 lines.

Every ``import`` and ``from ... import`` counts, at module level, inside a function (a lazy
import is still a dependency) or under ``if TYPE_CHECKING:`` (an annotation that names a module
above, or round a circle, is the same knot in the design, only hidden from the interpreter).
"""
from __future__ import annotations

import ast
from pathlib import Path
from typing import Dict, List, Set, Tuple

import pytest

ROOT = Path(__file__).resolve().parent.parent

# Layers, bottom first (docs/architecture.md). A module may import a module of a lower layer,
# or of its own package; never one of a higher layer, nor another package of its own layer.
LAYERS: Tuple[Tuple[str, ...], ...] = (
    ("plant",),
    ("controller",),
    ("fmu_src",),
    ("cosim.record", "cosim.scenarios"),
    ("cosim.engine",),
    ("cosim.interop",),
    ("cosim.sweeps",),
    ("cosim.report",),
    ("cosim",),            # the entry points at cosim/ top: run, sweep, build, figures, ...
    ("benchmarks",),
)
MAX_LINES = 400


def package_of(module: str) -> str:
    """The layer package a dotted module name belongs to: its longest prefix in LAYERS."""
    best = ""
    for layer in LAYERS:
        for pkg in layer:
            if (module == pkg or module.startswith(pkg + ".")) and len(pkg) > len(best):
                best = pkg
    return best


def layer_of(package: str) -> int:
    return next(i for i, layer in enumerate(LAYERS) if package in layer)


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def imports_of(path: Path, known: Set[str]) -> Set[str]:
    """The project modules ``path`` imports (``from pkg import mod`` resolved to ``pkg.mod``)."""
    out = set()
    tree = ast.parse(path.read_text(), str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in known else node.module
                     for a in node.names]
        else:
            continue
        for name in names:
            # the longest known prefix: "cosim.engine.master" for "cosim.engine.master.Master"
            while name and name not in known:
                name = name.rpartition(".")[0]
            if name:
                out.add(name)
    return out


def project_graph() -> Dict[str, Set[str]]:
    files = [p for top in ("plant", "controller", "fmu_src", "cosim", "benchmarks")
             for p in sorted((ROOT / top).rglob("*.py"))]
    known = {module_name(p) for p in files}
    return {module_name(p): imports_of(p, known) - {module_name(p)} for p in files}


def upward_imports(graph: Dict[str, Set[str]]) -> List[str]:
    """Each import that goes up a layer or across to another package of the same layer."""
    bad = []
    for mod, deps in sorted(graph.items()):
        pm = package_of(mod)
        for dep in sorted(deps):
            pd = package_of(dep)
            if pm and pd and pd != pm and layer_of(pd) >= layer_of(pm):
                bad.append(f"{mod} imports {dep} ({pd} is not below {pm})")
    return bad


def circles(graph: Dict[str, Set[str]]) -> List[List[str]]:
    """Strongly connected sets of more than one module (Tarjan), each sorted."""
    index: Dict[str, int] = {}
    low: Dict[str, int] = {}
    stack: List[str] = []
    on: Set[str] = set()
    out: List[List[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_checks_catch_an_upward_import_and_a_circle():
    graph = {"plant.wmr": {"cosim.engine.master"}, "cosim.engine.master": {"plant.wmr"},
             "cosim.sweeps.a": {"cosim.sweeps.b"}, "cosim.sweeps.b": {"cosim.sweeps.a"},
             "cosim.record.writer": {"cosim.scenarios"}, "cosim.run": {"cosim.engine.master"}}
    assert upward_imports(graph) == [
        "cosim.record.writer imports cosim.scenarios (cosim.scenarios is not below cosim.record)",
        "plant.wmr imports cosim.engine.master (cosim.engine is not below plant)"]
    assert circles(graph) == [["cosim.engine.master", "plant.wmr"], ["cosim.sweeps.a", "cosim.sweeps.b"]]


def test_an_import_under_type_checking_counts(tmp_path):
    mod = ROOT / "cosim" / "sweeps" / "cases.py"
    fake = tmp_path / "cases.py"
    fake.write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                    "    from cosim.sweeps.study import Study\n")
    known = {"cosim.sweeps.study", "cosim.sweeps.cases"}
    assert imports_of(fake, known) == {"cosim.sweeps.study"}
    assert "cosim.sweeps.study" not in imports_of(mod, known | set(project_graph()))


def test_imports_only_go_down():
    graph = project_graph()
    assert len(graph) > 60, "the walk found too few modules"
    assert upward_imports(graph) == []


def test_no_circles():
    assert circles(project_graph()) == []


# every package of the tree (benchmarks/, tests/ and tools/ are scripts, not the product)
SIZED = ("plant", "controller", "fmu_src", "cosim")


@pytest.mark.parametrize("path", sorted(p for top in SIZED for p in (ROOT / top).rglob("*.py")),
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_no_module_is_over_400_lines(path):
    n = len(path.read_text().splitlines())
    assert n <= MAX_LINES, f"{path.relative_to(ROOT)} has {n} lines: split it by concern"


@pytest.mark.parametrize("fmi", (2, 3))
def test_every_module_an_fmu_imports_is_bundled(fmi):
    """What the FMI glue imports of the project, round every import, is in the FMU's resources
    (fmu_src/build.py source_files): a new core module or helper needs no line in the build."""
    from fmu_src import build
    graph = project_graph()
    glue = f"fmu_src.{build.FLAVOURS[fmi].glue}"
    needed, todo = set(), [glue]
    while todo:
        mod = todo.pop()
        if mod not in needed:
            needed.add(mod)
            todo += graph.get(mod, ())
    bundled = {module_name(f) for f in build.source_files(fmi)}
    assert needed - bundled == set()
    assert "fmu_src.cores.plant" in needed and "fmu_src.build" not in bundled


# a case process (cosim/sweeps/casechild.py) starts for every case of a study, and a study with
# --workers 1 never touches dask: neither may pay for dask's import (0.7 s of CPU) or pyarrow's
_HEAVY_IMPORTS = """
import sys, importlib
importlib.import_module(sys.argv[1])
print(" ".join(m for m in ("dask", "distributed", "pyarrow") if m in sys.modules))
"""


@pytest.mark.parametrize("module, allowed", [
    ("cosim.sweeps.casechild", ""),
    ("cosim.sweeps.driver", "pyarrow"),        # it writes the parquet files
])
def test_the_case_process_and_the_driver_import_no_dask(module, allowed):
    import subprocess
    import sys
    proc = subprocess.run([sys.executable, "-c", _HEAVY_IMPORTS, module], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == allowed.split()
