"""Pages of the site generated from the code, so that neither can drift from it.

- ``reference/config.md``: every field of every section of both network kinds (type, default, what is
  allowed, per-row or not, units, doc), from the scenario schema, and the parameters that the
  registered step rules and update orders declare in their ``[SECTION.RULE]`` tables.
- ``reference/variables.md``: every Dataset variable and coordinate, its long name and units on
  each kind, from :mod:`diffswarm.core.units`.
- Each gallery page shows the entry's committed figure and table (``docs/gallery/NAME.png`` and
  ``NAME.md``, written by the script at its published size), so the site shows them without
  executing the gallery; a build that executes it (``DIFFSWARM_DOCS_GALLERY=run``) shows that
  run's own output below the code too.
"""

from __future__ import annotations

import dataclasses
import functools
import re
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent  # docs/
GENERATED = HERE / "reference" / "generated"


def _cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _value(v) -> str:
    if isinstance(v, str):
        return f'`"{v}"`'
    if isinstance(v, tuple | list):
        return "`[" + ", ".join(_value(x).strip("`") for x in v) + "]`" if v else "`[]`"
    if isinstance(v, dict):
        return "`{}`" if not v else f"`{v}`"
    if isinstance(v, bool):
        return "`true`" if v else "`false`"
    return f"`{v!r}`" if not isinstance(v, float) else f"`{v:g}`"


def _type(check) -> str:
    from diffswarm.core import constraints as c

    names = {c.Int: "integer", c.Real: "number", c.Bool: "boolean", c.Text: "string", c.Choice: "choice"}
    if isinstance(check, c.ListOf):
        return f"list of {_type(check.item)}"
    for cls in (c.Int, c.Real, c.Bool, c.Text, c.Choice):
        if type(check) is cls:
            return names[cls]
    return type(check).__name__.lstrip("_").lower()


def _allowed(check) -> str:
    describe = getattr(check, "describe", None)
    return describe().removeprefix("must ") if describe else ""


def config_reference() -> str:
    """The config reference page, in MyST markdown.

    Returns
    -------
    str
        The page: one table per section of each network kind.
    """
    from diffswarm.core import units
    from diffswarm.scenario import schema
    from diffswarm.scenario.mobile import Config
    from diffswarm.scenario.static import StaticConfig

    out = ["# Config reference", "",
           "Every field of a scenario file, for both network kinds, generated from the schema "
           "(`diffswarm.scenario`) when the site is built. *Per-row* fields may differ between the "
           "points of one batch (`simulate_batch`, studies); the others fix array shapes or code paths. "
           "`diffswarm config --preset NAME` prints a commented file with the same docs. Units: `1` is "
           "dimensionless, `label` a name (an algorithm, a choice); static networks' distances are "
           "dimensionless.", ""]
    for title, cls, kind in (("Mobile networks (`diffswarm run`)", Config, "mobile"),
                             ("Static networks (`diffswarm static`)", StaticConfig, "static")):
        out += [f"## {title}", ""]
        default = cls()
        for sec_field in dataclasses.fields(cls):
            sec_cls = sec_field.default_factory
            section = getattr(default, sec_field.name)
            out += [f"### `[{sec_field.name}]` ({kind})", "", _cell(getattr(sec_cls, "doc", "")), "",
                    "| field | doc | type | default | allowed | per-row | units |", "|---|---|---|---|---|---|---|"]
            tables = None
            for f in dataclasses.fields(sec_cls):
                meta = f.metadata
                if meta.get("tables"):
                    tables = f
                    continue
                path = f"{sec_field.name}.{f.name}"
                unit = units.FIELD_UNITS.get(kind, {}).get(path, "")
                out.append(f"| `{f.name}` | {_cell(meta.get('doc', ''))} | {_type(meta['check'])} | "
                           f"{_value(getattr(section, f.name))} | {_cell(_allowed(meta['check']))} | "
                           f"{'yes' if meta.get('row') else ''} | {_cell(unit)} |")
            out.append("")
            if tables is not None:
                registry = schema.rule_registry(tables.metadata["registry"])
                rows = [(r, k, f) for r, rule in registry.items() for k, f in rule.declared.items()]
                if rows:
                    out += [f"Own parameters of the registered rules, in `[{sec_field.name}.RULE]` tables "
                            f"({_cell(tables.metadata.get('doc', ''))}):", "",
                            "| table | parameter | doc | type | default | allowed | per-row | units |",
                            "|---|---|---|---|---|---|---|---|"]
                    for r, k, f in rows:
                        meta = f.metadata
                        dflt = f.default if f.default is not dataclasses.MISSING else f.default_factory()
                        out.append(f"| `[{sec_field.name}.{r}]` | `{k}` | {_cell(meta.get('doc', ''))} | "
                                   f"{_type(meta['check'])} | {_value(dflt)} | {_cell(_allowed(meta['check']))} | "
                                   f"{'yes' if meta.get('row') else ''} | {_cell(meta.get('units') or '')} |")
                    out.append("")
    return "\n".join(out) + "\n"


def _default_results() -> dict:
    """The variable names of a small default result of each kind (mobile with frames, per-run
    curves on both), simulated when the site is built.

    Returns
    -------
    dict
        'mobile' / 'static' -> set of names (variables and coordinates).
    """
    import diffswarm

    mobile = diffswarm.presets.paper().replace(**{"network.nodes": 6, "simulation.iterations": 12,
                                                  "simulation.snapshots": [1], "simulation.record_every": 4})
    static = diffswarm.presets.static().replace(**{"graph.nodes": 4, "simulation.iterations": 12})
    out = {}
    for kind, ds in (("mobile", diffswarm.simulate(mobile, runs=2, seed=1, keep_runs=True)),
                     ("static", diffswarm.simulate_static(static, runs=2, seed=1, keep_runs=True))):
        out[kind] = set(map(str, ds.variables))
    return out


def variables_reference() -> str:
    """The Dataset variable page, in MyST markdown.

    Returns
    -------
    str
        The page: every name of :data:`diffswarm.core.units.DESCRIPTIONS`, its long name, its units
        on mobile and on static networks, and in which kind's default result it appears (from a
        small simulation of each), then the suffix rules.
    """
    from diffswarm.core import units

    mobile, static = units.TABLES["mobile"], units.TABLES["static"]
    present = _default_results()
    out = ["# Dataset variables", "",
           "Every variable and coordinate a result Dataset may hold, with the `long_name` and `units` "
           "attributes diffswarm writes on it, generated from `diffswarm.core.units` when the site is "
           "built. Static networks estimate a dimensionless w°, so their distances are dimensionless. "
           "The last column says where the name appears in a default result (simulated when the site is "
           "built: `diffswarm.simulate` with `keep_runs=True` and `simulation.record_every`, and "
           "`diffswarm.simulate_static` with `keep_runs=True`); the others appear only with some "
           "options (several targets, faults, a study, ...). Suffixed names (`msd_db`, `msd_se`, "
           "`msd_run`) follow the rules at the end.", "",
           "| name | long name | units (mobile) | units (static) | in a default result |", "|---|---|---|---|---|"]
    for name in sorted(set(mobile) | set(static), key=str.lower):
        long, m_units = mobile.get(name, static.get(name))
        where = [k for k in ("mobile", "static") if name in present[k]]
        s_units = static.get(name, (None, "-"))[1] if "static" in where or not where else "-"
        out.append(f"| `{name}` | {_cell(long)} | {_cell(m_units)} | {_cell(s_units)} | "
                   f"{', '.join(where) if where else 'with some options'} |")
    out += ["", "## Derived names", "", "A suffix derives a variable from another one:", "",
            "| suffix | long name | units |", "|---|---|---|"]
    for suffix, (long_rule, units_rule) in units.SUFFIXES.items():
        out.append(f"| `NAME{suffix}` | {_cell(long_rule('LONG'))} | {_cell(units_rule('UNITS'))} |")
    return "\n".join(out) + "\n"


def _write(path: Path, text: str) -> None:
    # an unchanged page keeps its time stamp, so that Sphinx does not re-read it
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


def public_modules() -> list:
    """Every public module of the package (no part of its name starts with an underscore).

    Returns
    -------
    list of str
        Dotted names, sorted, the package first.
    """
    import pkgutil

    import diffswarm

    names = [m.name for m in pkgutil.walk_packages(diffswarm.__path__, "diffswarm.")]
    return ["diffswarm"] + sorted(n for n in names if not any(p.startswith("_") for p in n.split(".")))


def modules_page() -> str:
    """The API reference's list of modules, one autosummary entry (and page) each.

    Returns
    -------
    str
        reStructuredText.
    """
    lines = ["Modules", "=======", "", ".. autosummary::", "   :toctree: generated", ""]
    import diffswarm

    # diffswarm.animate and diffswarm.export name functions at the top level: autosummary would
    # document the function, so their modules get pages of their own (shadowed_page)
    shadowed = {f"diffswarm.{n}" for n in diffswarm._FUNCTIONS}
    mods = [m for m in public_modules()[1:] if m not in shadowed]
    return ("\n".join(lines + [f"   {m}" for m in mods]) + "\n\n.. toctree::\n   :hidden:\n\n"
            + "".join(f"   {m}\n" for m in sorted(shadowed)))


def shadowed_page(module: str) -> str:
    """The page of a module whose name the package gives to one of its functions.

    Parameters
    ----------
    module : str
        Its dotted name.

    Returns
    -------
    str
        reStructuredText.
    """
    return f"{module}\n{'=' * len(module)}\n\n.. automodule:: {module}\n   :members:\n   :show-inheritance:\n"


@functools.cache
def top_level() -> dict:
    """The package's top-level names and where each is documented (they are imported on first
    use from their modules: ``diffswarm._LAZY``).

    Returns
    -------
    dict
        name -> (role, dotted name of the documented object).
    """
    import importlib
    import inspect

    import diffswarm

    out = {}
    for name in diffswarm.__all__:
        if name == "__version__":
            continue
        value = getattr(diffswarm, name)
        if inspect.ismodule(value):
            out[name] = ("mod", value.__name__)
            continue
        role = "exc" if isinstance(value, type) and issubclass(value, BaseException) else "class" if isinstance(value, type) else "func" if callable(value) else "data"
        if role == "data":  # a constant: documented where the package takes it from
            module, attr = diffswarm._LAZY[name]
            out[name] = (role, f"{importlib.import_module(module, 'diffswarm').__name__}.{attr}")
        else:
            out[name] = (role, f"{value.__module__}.{value.__qualname__}")
    return out


def package_page() -> str:
    """The page of the package itself: its docstring and its top-level names, each linked to the
    module that documents it.

    Returns
    -------
    str
        reStructuredText.
    """
    lines = ["diffswarm", "=========", "", ".. automodule:: diffswarm", "   :no-members:", "",
             "Top-level names", "---------------", "",
             "``import diffswarm`` gives these names (each imported on first use); each is documented in its module.", "",
             ".. list-table::", "   :header-rows: 1", "", "   * - name", "     - documented as"]
    for name, (role, target) in top_level().items():
        lines += [f"   * - ``diffswarm.{name}``", f"     - :py:{'class' if role == 'exc' else role}:`{target}`"]
    return "\n".join(lines) + "\n"


def generate(app, config=None) -> None:
    """Write the generated pages (``config-inited``, before autosummary and the source search).

    Parameters
    ----------
    app : sphinx.application.Sphinx
        The application.
    config : sphinx.config.Config, optional
        The configuration.
    """
    import shutil

    # pages of an earlier build go: a module renamed since would fail to import, and an executed
    # gallery page (DIFFSWARM_DOCS_GALLERY=run) would be reused by a default build
    for old in (HERE / "api" / "generated", HERE / "auto_gallery"):
        shutil.rmtree(old, ignore_errors=True)
    GENERATED.mkdir(parents=True, exist_ok=True)
    _write(GENERATED / "config.md", config_reference())
    _write(GENERATED / "variables.md", variables_reference())
    _write(HERE / "api" / "modules.rst", modules_page())
    _write(HERE / "api" / "diffswarm.rst", package_page())
    import diffswarm

    for n in diffswarm._FUNCTIONS:
        _write(HERE / "api" / f"diffswarm.{n}.rst", shadowed_page(f"diffswarm.{n}"))


_GALLERY_PAGE = re.compile(r"^auto_gallery/plot_(?P<name>\w+)$")


def committed_figure(app, docname: str, source: list) -> None:
    """Insert an entry's committed figure and table under its title (``source-read``).

    Parameters
    ----------
    app : sphinx.application.Sphinx
        The application.
    docname : str
        The document being read.
    source : list of str
        Its source (one item), changed in place.
    """
    m = _GALLERY_PAGE.match(docname)
    if not m:
        return
    name = m.group("name")
    png, md = HERE / "gallery" / f"{name}.png", HERE / "gallery" / f"{name}.md"
    if not png.exists() or not md.exists():
        raise FileNotFoundError(f"gallery entry plot_{name}.py has no committed {png.name} and {md.name} in docs/gallery/")
    block = ("\n.. rubric:: The result at the published size\n\n"
             f"The figure and the table as the script writes them at full size (``docs/gallery/{name}.png`` and "
             f"``{name}.md``; the code below regenerates them).\n\n"
             f".. image:: /gallery/{name}.png\n   :alt: {name}\n\n"
             f".. include:: /gallery/{name}.md\n   :parser: myst_parser.sphinx_\n   :start-line: 1\n\n")
    text = source[0]
    # after the title and the docstring's first paragraph block: before the first code cell
    cut = text.find(".. code-block::")
    cut = text.find("\n.. GENERATED FROM PYTHON SOURCE LINES") if cut < 0 else text.rfind("\n.. GENERATED FROM PYTHON SOURCE LINES", 0, cut)
    source[0] = text[:cut] + "\n" + block + text[cut:] if cut > 0 else text + block


def _canonical(name: str) -> str:
    """The dotted name where the object ``name`` is defined (its module and qualified name)."""
    import importlib

    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        try:
            for p in parts[k:]:
                obj = getattr(obj, p)
        except AttributeError:
            return name
        module, qual = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
        return f"{module}.{qual}" if module and qual and not isinstance(obj, type(importlib)) else name
    return name


def resolve_short_name(app, env, node, contnode):
    """Resolve a Python reference by its short name (``:class:`ConfigError``` in a module that
    imports it) when exactly one documented object of the role's types ends with it
    (``missing-reference``); None leaves it unresolved (a warning, an error under ``-W``).

    Parameters
    ----------
    app : sphinx.application.Sphinx
        The application.
    env : sphinx.environment.BuildEnvironment
        The environment.
    node : sphinx.addnodes.pending_xref
        The reference.
    contnode : docutils.nodes.Node
        Its content.

    Returns
    -------
    docutils.nodes.reference or None
        The resolved link.
    """
    if node.get("refdomain") != "py":
        return None
    from sphinx.util.nodes import make_refnode

    domain = env.get_domain("py")
    target = node["reftarget"].lstrip("~.")
    alias = top_level().get(target.removeprefix("diffswarm."))
    if target.startswith("diffswarm.") and alias is not None:
        target = alias[1]
    kinds = set(domain.objtypes_for_role(node["reftype"]) or ())
    found = {name: obj for name, obj in domain.objects.items()
             if obj.objtype in kinds and (name == target or name.endswith("." + target)) and not obj.aliased}
    if not found:
        return None
    # one Python object documented under several names (diffswarm.scenario.Config and
    # diffswarm.scenario.mobile.Config): its canonical name
    canon = {_canonical(n) for n in found}
    name = canon.pop() if len(canon) == 1 else None
    if name not in domain.objects:  # else the one in the current module
        here = node.get("py:module") or ""
        local = [n for n in found if here and n.startswith(here + ".")]
        if len(local) != 1:
            return None
        name = local[0]
    obj = domain.objects[name]
    return make_refnode(app.builder, node["refdoc"], obj.docname, obj.node_id, contnode, name)


def setup(app):
    app.connect("config-inited", generate)
    app.connect("source-read", committed_figure)
    app.connect("missing-reference", resolve_short_name)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
