"""The documentation site builds with warnings as errors, offline, with the one documented command,
and shows what it promises: every public function and class in the API reference, every config
field of both network kinds, every Dataset variable, every gallery entry with its figure, the
notebook and the changelog.

The default run builds the site without executing the gallery (each entry's page shows its
committed figure and table); the build executes the walkthrough notebook. ``pytest -m slow -k docs``
builds it again executing the gallery too, at a reduced size.
"""

import html
import inspect
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import diffswarm

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
sys.path.insert(0, str(DOCS / "_ext"))
import diffswarm_docs  # noqa: E402

GALLERY = sorted((ROOT / "examples" / "gallery").glob("plot_*.py"))


def _warnings(stderr: str) -> str:
    """The build's own messages (the notebook kernel logs one line about its local transport)."""
    return "\n".join(line for line in stderr.splitlines() if line.strip() and not line.startswith("[IPKernelApp] WARNING | Kernel is running over TCP"))


def build(out: Path, **env) -> subprocess.CompletedProcess:
    """The README's command (``python -m sphinx -W -b html docs OUT``), on two processes."""
    e = {**os.environ, **env}
    return subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-j", "2", "-q", "-b", "html",
                           "-d", str(out / ".doctrees"), str(DOCS), str(out)], capture_output=True, text=True,
                          timeout=1800, cwd=ROOT, env=e)


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    # a page an earlier build generated for a module that no longer exists: the build must not trip on it
    stale = DOCS / "api" / "generated" / "diffswarm.gone.rst"
    stale.parent.mkdir(parents=True, exist_ok=True)
    stale.write_text("diffswarm.gone\n==============\n\n.. automodule:: diffswarm.gone\n")
    r = build(out)
    assert r.returncode == 0 and not _warnings(r.stderr), r.stderr[-6000:]
    return out


def _public_objects():
    """(module, name) of every public function and class defined in a public module."""
    import importlib

    for modname in diffswarm_docs.public_modules()[1:]:
        module = importlib.import_module(modname)
        names = getattr(module, "__all__", None)
        for name, value in vars(module).items():
            if name.startswith("_") or not (inspect.isfunction(value) or inspect.isclass(value)):
                continue
            if getattr(value, "__module__", None) != modname or (names is not None and name not in names):
                continue
            yield modname, name


def test_every_public_function_and_class_is_in_the_api_reference(site):
    objects = list(_public_objects())
    assert len(objects) > 300  # the walk found the package
    missing = []
    for modname, name in objects:
        page = site / "api" / ("generated" if modname not in ("diffswarm.animate", "diffswarm.export") else "") / f"{modname}.html"
        text = page.read_text(encoding="utf-8") if page.exists() else ""
        if f'id="{modname}.{name}"' not in text:
            missing.append(f"{modname}.{name}")
    assert not missing, missing


def test_every_top_level_name_links_to_its_documentation(site):
    text = (site / "api" / "diffswarm.html").read_text(encoding="utf-8")
    for name in diffswarm.__all__:
        if name != "__version__":
            assert f"diffswarm.{name}" in text, name
    assert "simulate" in text and 'href="generated/diffswarm.kinds.html#diffswarm.kinds.simulate"' in text


def _rows(page: str) -> dict:
    """{(kind, section): set of field names} of the generated config reference."""
    out, key = {}, None
    for line in page.splitlines():
        if m := re.match(r"^### `\[(\w+)\]` \((\w+)\)", line):
            key = (m.group(2), m.group(1))
            out[key] = set()
        elif key and (m := re.match(r"^\| `(\w+)` \|", line)):
            out[key].add(m.group(1))
        elif key and (m := re.match(r"^\| `\[(\w+)\.([\w-]+)\]` \| `(\w+)` \|", line)):
            out[key].add(f"{m.group(2)}.{m.group(3)}")
    return out


_EXPECTED_FIELDS = """
import dataclasses, json
from diffswarm.scenario import schema
from diffswarm.scenario.mobile import Config
from diffswarm.scenario.static import StaticConfig
out = {}
for kind, cls in (("mobile", Config), ("static", StaticConfig)):
    for sec in dataclasses.fields(cls):
        want = []
        for f in dataclasses.fields(sec.default_factory):
            if f.metadata.get("tables"):
                want += [f"{r}.{k}" for r, rule in schema.rule_registry(f.metadata["registry"]).items() for k in rule.declared]
            else:
                want.append(f.name)
        out[f"{kind} {sec.name}"] = want
print(json.dumps(out))
"""


def test_the_config_reference_lists_every_field_of_both_kinds(site):
    import json

    # the fields as a fresh interpreter sees them, like the build (other tests register plug-in rules here)
    r = subprocess.run([sys.executable, "-c", _EXPECTED_FIELDS], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    expected = {tuple(k.split()): set(v) for k, v in json.loads(r.stdout).items()}
    rows = _rows((DOCS / "reference" / "generated" / "config.md").read_text(encoding="utf-8"))
    assert len(expected) > 20 and sum(map(len, expected.values())) > 150
    for key, want in expected.items():
        assert rows.get(key) == want, (key, want ^ rows.get(key, set()))
    page = (site / "reference" / "generated" / "config.html").read_text(encoding="utf-8")
    # a default, a bound and a doc line of one field made it into the HTML
    assert "xi1" in page and "must be" not in page and "&gt;= 0" in page


def test_the_variable_table_lists_every_name_with_its_units_and_kinds(site):
    from diffswarm.core import units

    page = (DOCS / "reference" / "generated" / "variables.md").read_text(encoding="utf-8")
    rows = {line.split(" | ")[0].removeprefix("| `").rstrip("`"): [c.strip(" |") for c in line.split(" | ")]
            for line in page.splitlines() if line.startswith("| `")}
    static = diffswarm.simulate_static(diffswarm.presets.static().replace(**{"graph.nodes": 4, "simulation.iterations": 12}),
                                       runs=2, seed=1, keep_runs=True)
    in_static = set(map(str, static.variables))
    for kind in ("mobile", "static"):
        for name, (_long, unit) in units.TABLES[kind].items():
            cells = rows[name]
            col = cells[2 if kind == "mobile" else 3]
            assert col == unit.replace("|", "\\|") or (kind == "static" and col == "-" and name not in in_static), (name, kind, cells)
    for name in in_static & set(rows):
        assert "static" in rows[name][4], (name, rows[name])
    assert rows["centroid_distance"][4] == "mobile" and rows["centroid_distance"][3] == "-"
    assert rows["msd"][4] == "mobile, static"
    assert (site / "reference" / "generated" / "variables.html").exists()


def test_the_gallery_shows_every_example_with_its_figure_and_thumbnail(site):
    index = (site / "auto_gallery" / "index.html").read_text(encoding="utf-8")
    assert len(GALLERY) >= 10
    for script in GALLERY:
        name = script.stem.removeprefix("plot_")
        assert f'href="{script.stem}.html' in index, script.name
        thumb = site / "_images" / f"sphx_glr_{script.stem}_thumb.png"
        assert thumb.exists() and thumb.stat().st_size > 5000, thumb  # the entry's figure, not the placeholder
        page = (site / "auto_gallery" / f"{script.stem}.html").read_text(encoding="utf-8")
        # the committed figure and table sit between the title's text and the code
        start = page.index("The result at the published size")
        block = page[start:page.index('<div class="highlight-Python', start)]
        assert re.search(rf'<img[^>]+src="\.\./_images/{name}\.png"', block), script.name
        table = (DOCS / "gallery" / f"{name}.md").read_text(encoding="utf-8").splitlines()
        rows = [line for line in table if line.startswith("| ") and not line.startswith("| quantity")]
        cells = [c.strip() for c in rows[0].strip("|").split(" | ")]
        assert "<table" in block and html.escape(cells[3], quote=False) in block, (script.name, cells[3])


def test_the_notebook_the_changelog_the_guide_and_the_model_are_pages(site):
    nb = (site / "walkthrough.html").read_text(encoding="utf-8")
    assert nb.count('class="cell docutils container"') >= 10 and "walkthrough" in nb
    # executed by the build: the Dataset's repr, the figures and the animation are in the page
    assert "cell_output" in nb and "Dimensions" in nb and nb.count("<img") >= 3  # the Dataset's repr: not in the source
    log = (site / "changelog.html").read_text(encoding="utf-8")
    assert diffswarm.__version__ in log
    for page in ("getting-started", "mobile", "static", "pursuit", "baselines", "communication", "studies",
                 "see-and-share", "outputs", "extending", "performance"):
        assert (site / "guide" / f"{page}.html").exists(), page
    assert (site / "model.html").exists() and (site / "design.html").exists()


@pytest.mark.slow
def test_the_site_builds_executing_the_gallery_and_the_notebook(tmp_path):
    import time

    stray = ROOT / "examples" / "gallery" / "gallery_output"
    before = sorted(stray.rglob("*")) if stray.exists() else None
    t0 = time.time()
    r = build(tmp_path, DIFFSWARM_DOCS_GALLERY="run", DIFFSWARM_GALLERY_SCALE="0.05")
    assert r.returncode == 0 and not _warnings(r.stderr), r.stderr[-6000:]
    for script in GALLERY:
        # the run's own figure, scraped by sphinx-gallery
        fig = tmp_path / "_images" / f"sphx_glr_{script.stem}_001.png"
        assert fig.exists() and fig.stat().st_mtime >= t0, script.name
    # the entries wrote their files into temporary folders, not into the source tree
    assert (sorted(stray.rglob("*")) if stray.exists() else None) == before
