"""The docstrings' examples run as doctests: every ``>>>`` line of every public module, with the
output it shows (fixed seeds, nothing that depends on the machine)."""

import doctest
import importlib
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "docs" / "_ext"))
import diffswarm_docs  # noqa: E402

# the public modules of the API reference (the explorer's app only imports panel: no examples)
MODULES = [m for m in diffswarm_docs.public_modules() if m != "diffswarm.explore.app"]
#: entry points whose docstrings must carry an Examples section (so the check is never empty)
REQUIRED = ["diffswarm", "diffswarm.mobile.simulate", "diffswarm.static.simulate_static", "diffswarm.theory.single_node",
            "diffswarm.scenario.schema.Scenario.replace", "diffswarm.scenario.schema.Scenario.from_toml"]


def _tests(name):
    module = importlib.import_module(name)
    return [t for t in doctest.DocTestFinder(exclude_empty=True).find(module, name) if t.examples
            and (t.name == name or t.name.startswith(name + "."))]


def test_the_entry_points_have_examples():
    found = {t.name for name in ("diffswarm", "diffswarm.mobile", "diffswarm.static", "diffswarm.theory",
                                 "diffswarm.scenario.schema") for t in _tests(name)}
    assert set(REQUIRED) <= found, set(REQUIRED) - found


@pytest.mark.parametrize("name", MODULES)
def test_the_examples_run(name):
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    out = []
    for t in _tests(name):
        runner.run(t, out=out.append)
    assert runner.failures == 0, "".join(out)
