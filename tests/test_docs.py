"""Generated documentation is up to date with the code it describes."""
from pathlib import Path

from cosim.report.paramdoc import render

ROOT = Path(__file__).resolve().parent.parent


def test_parameter_doc_is_current():
    # regenerate with: python cosim/paramdoc.py
    assert (ROOT / "docs" / "parameters.md").read_text() == render()


def test_every_seeded_bug_applies_to_the_code_as_it_is():
    # tools/seeded_bugs.py (docs/testing.md): a pattern the code no longer holds is a bug the
    # tool cannot seed, and it says so only when someone runs it
    import importlib.util
    spec = importlib.util.spec_from_file_location("seeded_bugs", ROOT / "tools" / "seeded_bugs.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert len(mod.BUGS) == 14
    for bug, (_, rel, old, new) in mod.BUGS.items():
        assert (ROOT / rel).read_text().count(old) == 1, (bug, rel, old)
        assert new != old, bug
