"""Publication figures: Figure objects without a backend, units on every axis, fonts >= 8 pt,
markers per algorithm, legends off the data, a zoom that holds a fragmented swarm, --format and
--dpi; the rendered-figure checks (:func:`problems`: no overlapping text, no zoom or legend over
a label, labelled axes, a legend entry for everything drawn, band swatches in the bands' colours,
mathtext symbols, dB with its reference, one meaning of "baseline", no empty grid slot), applied to
every figure plots.py draws; and the progress bar's first-run message."""

import io
import os
import re
import struct
import subprocess
import sys
import time

import numpy as np
import pytest
import xarray as xr
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PathCollection, PolyCollection
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from matplotlib.quiver import Quiver
from matplotlib.text import Text

import diffswarm
from diffswarm import plots, presets, style
from diffswarm.cli import main
from diffswarm.core import progress
from diffswarm.static import simulate_static

UNIT = re.compile(r"\([^()]+\)\s*$")


@pytest.fixture(scope="module")
def paper():
    cfg = presets.paper().replace(**{"simulation.snapshots": [1, 40]})
    return diffswarm.simulate(cfg, runs=2, iterations=60, keep_runs=True)  # as reproduce and run keep them


@pytest.fixture(scope="module")
def world():
    return {k: diffswarm.simulate(getattr(presets, k)(), runs=2, iterations=40) for k in ("pursuit", "faults", "attack")}


def _tracking():
    mu = np.array([0.01, 0.1, 1.0])
    grid = np.geomspace(0.005, 1.5, 20)
    s = ["atc", "noncooperative"]
    return xr.Dataset({"msd_theory_grid": (("algorithm", "mu_grid"), [1 / grid + grid, 2 / grid + grid]),
                       "msd_steady": (("algorithm", "mu"), [1 / mu + mu, 2 / mu + mu]),
                       "msd_steady_se": (("algorithm", "mu"), np.full((2, 3), 0.1)),
                       "mu_opt": (("algorithm",), [1.0, 1.4])},
                      coords={"algorithm": s, "mu": mu, "mu_grid": grid}, attrs={"q2": 1e-4})


def _figures(paper, world):
    figs = {name: fn(paper) for name, fn in plots.FIGURES.items()}
    figs["fig3_pursuit"] = plots.fig_maneuvers(world["pursuit"])  # the manoeuvres of a moving target
    figs.update({k: plots.WORLD_FIGURES[k][1](ds, ds) for k, ds in world.items()})
    figs["static"] = plots.static_figure(simulate_static(presets.PRESETS["static"](), runs=2, iterations=30))
    figs["tracking"] = plots.tracking_figure(_tracking())
    return figs


@pytest.fixture(scope="module")
def figures(paper, world):
    return _figures(paper, world)


@pytest.fixture(scope="module")
def found(figures):
    """{figure: problems(figure)}: each figure rendered once (Agg), which also lays it out for the
    tests of extents below."""
    return {name: problems(fig) for name, fig in figures.items()}


# ---- the rendered-figure checks ----------------------------------------------------------------------

MATH = re.compile(r"\$[^$]*\$")
#: a symbol written as plain text: x_1, |N_k|, a^2, mu, w°
PLAIN_SYMBOL = re.compile(r"[A-Za-z]\w*_\w|\^|\||\bmu\b|w°")
CHECKS = ("overlapping text", "covering box", "unlabelled axes", "not in the legend", "band colour",
          "plain symbol", "dB reference", "baseline", "empty slot")


def _all_axes(fig):
    """Every axes of the figure, insets (child axes) included."""
    out = []
    for ax in fig.axes:
        out += [ax] + [c for c in ax.child_axes if c not in out]
    return out


def _legends(fig):
    return [ax.get_legend() for ax in _all_axes(fig) if ax.get_legend()] + list(fig.legends)


def _tick_labels(ax):
    """The tick labels drawn: those of ticks inside the view (the others are not drawn), and offset texts."""
    out = []
    for k, axis in enumerate((ax.xaxis, ax.yaxis)):
        lo, hi = sorted(axis.get_view_interval())
        tol = 1e-9 * max(1.0, abs(hi - lo))
        out += [t for t in axis.get_ticklabels() if lo - tol <= t.get_position()[k] <= hi + tol]
        out.append(axis.get_offset_text())
    return out


def _texts(fig):
    """[(owner, text)] of every drawn text: tick labels, axis labels, titles, annotations, legend
    texts and titles, figure texts (owner: the axes, legend or figure it belongs to)."""
    out = []
    for ax in _all_axes(fig):
        if ax.axison:
            out += [(ax, t) for t in _tick_labels(ax) + [ax.xaxis.label, ax.yaxis.label]]
        out += [(ax, t) for t in (ax.title, ax._left_title, ax._right_title, *ax.texts)]
    for lg in _legends(fig):
        out += [(lg, t) for t in (*lg.get_texts(), lg.get_title())]
    out += [(fig, t) for t in (*fig.texts, fig._suptitle) if t is not None]
    seen, unique = set(), []
    for owner, t in out:  # the suptitle is one of fig.texts too
        if id(t) not in seen and t.get_visible() and t.get_text().strip():
            seen.add(id(t))
            unique.append((owner, t))
    return unique


def _overlap(a, b, tol=0.5):
    return a.x0 + tol < b.x1 and b.x0 + tol < a.x1 and a.y0 + tol < b.y1 and b.y0 + tol < a.y1


def _drawn(ax):
    """The data artists of an axes: lines with a finite point, and collections."""
    lines = [ln for ln in ax.get_lines() if ln.get_visible() and np.isfinite(ln.get_xydata()).all(1).any()]
    return lines + [c for c in ax.collections if c.get_visible()]


def _bands(fig):
    return [c for ax in _all_axes(fig) for c in ax.collections if isinstance(c, PolyCollection) and not isinstance(c, Quiver)]


def _rgba(c):
    return tuple(np.round(to_rgba(c), 3))


def problems(fig) -> dict:
    """What is wrong with a figure, found by rendering it (Agg): {check: [findings]} for each of
    :data:`CHECKS`.

    overlapping text: two drawn texts (tick labels, axis labels, titles, annotations, legend texts,
    figure texts; insets included) whose window extents overlap. covering box: an inset's frame or a
    legend's box over a text that is not its own. unlabelled axes: an axes that draws data (not an
    inset, not a colour bar) without an x or a y label. not in the legend: a data artist whose name
    (gid: the algorithm, shown by its display name; else its label) is in no legend text, or that
    has no name. band colour: a legend swatch in no band's colour, or a band with no swatch of its
    colour. plain symbol: a symbol outside mathtext. dB reference: an axis label in dB without "dB
    re". baseline: "baseline" used for anything but the ATC algorithm's name. empty slot: a cell of
    a subplot grid that holds nothing.
    """
    canvas = FigureCanvasAgg(fig)
    canvas.draw()  # extents are final once drawn
    out = {k: [] for k in CHECKS}
    # Text's extent: an annotation's text without its line
    texts = [(o, t, Text.get_window_extent(t, canvas.get_renderer())) for o, t in _texts(fig)]
    for i, (_, a, ba) in enumerate(texts):
        out["overlapping text"] += [(a.get_text(), b.get_text()) for _, b, bb in texts[i + 1:] if _overlap(ba, bb)]
    insets = [c for ax in fig.axes for c in ax.child_axes if c.axison]
    for owner in insets + _legends(fig):
        frame = owner.get_window_extent()
        out["covering box"] += [(type(owner).__name__, t.get_text()) for o, t, b in texts
                                if o is not owner and _overlap(frame, b)]
    children = {c for ax in fig.axes for c in ax.child_axes}
    for ax in fig.axes:
        if ax not in children and ax.axison and not hasattr(ax, "_colorbar") and _drawn(ax):
            out["unlabelled axes"] += [(ax.get_title(), w) for w, lab in (("x", ax.get_xlabel()), ("y", ax.get_ylabel()))
                                       if not lab.strip()]
    legend_texts = [t.get_text() for lg in _legends(fig) for t in (*lg.get_texts(), lg.get_title())]
    for ax in _all_axes(fig):
        for a in _drawn(ax):
            label = a.get_label() if not str(a.get_label()).startswith("_") else None
            name = style.label(a.get_gid()) if a.get_gid() else label
            if not name or not any(name in t for t in legend_texts):
                out["not in the legend"].append((ax.get_title(), type(a).__name__, a.get_gid() or label))
    bands = [(_rgba(c.get_facecolor()[0]), c.get_gid()) for c in _bands(fig)]
    swatches = [(_rgba(h.get_facecolor()), t.get_text()) for lg in _legends(fig)
                for h, t in zip(lg.legend_handles, lg.get_texts()) if isinstance(h, Patch)]

    def same(band, swatch):  # one colour, and the entry names the band's algorithm (if it has one)
        return band[0] == swatch[0] and (band[1] is None or style.label(band[1]) in swatch[1])

    out["band colour"] = ([("swatch", w) for w in swatches if not any(same(b, w) for b in bands)]
                          + [("band", b) for b in bands if not any(same(b, w) for w in swatches)])
    axis_labels = {id(t) for ax in _all_axes(fig) for t in (ax.xaxis.label, ax.yaxis.label)}
    for _, t, _ in texts:
        s = t.get_text()
        plain = MATH.sub("", s)
        if PLAIN_SYMBOL.search(plain):
            out["plain symbol"].append(s)
        if id(t) in axis_labels and re.search(r"\bdB\b", plain) and "dB re " not in plain:
            out["dB reference"].append(s)
        if "baseline" in s.replace(style.label("atc"), ""):
            out["baseline"].append(s)
    grids = {}
    for ax in fig.axes:
        spec = ax.get_subplotspec()
        if spec is not None and (ax.axison or ax.get_legend() or _drawn(ax) or ax.get_title()):
            cells = grids.setdefault(id(spec.get_gridspec()), (spec.get_gridspec(), set()))[1]
            cells.update((r, c) for r in spec.rowspan for c in spec.colspan)
    for gs, used in grids.values():
        out["empty slot"] += [cell for cell in np.ndindex(gs.nrows, gs.ncols) if cell not in used]
    return out


FIGURE_NAMES = ("fig2_msd", "fig3_maneuvers", "fig4_step_size", "fig5_neighbors", "fig3_pursuit", "pursuit", "faults",
                "attack", "static", "tracking")


@pytest.mark.parametrize("check", CHECKS)
def test_every_figure_passes_the_rendered_checks(found, check):
    bad = {name: p[check][:4] for name, p in found.items() if p[check]}
    assert not bad, bad


def _bare(**kw):
    fig = Figure(figsize=(4, 3), layout="constrained")
    return fig, fig.add_subplot(**kw)


def test_each_check_finds_what_it_looks_for():
    """Each check flags a figure with its defect (so a pass above means something)."""
    fig, ax = _bare()
    ax.plot([0, 1], [0, 1], gid="atc", label="atc")
    ax.text(0.5, 0.5, "one", transform=ax.transAxes)
    ax.text(0.5, 0.5, "two", transform=ax.transAxes)
    ax.legend(["atc"])
    p = problems(fig)
    assert ("one", "two") in p["overlapping text"]
    assert {w for _, w in p["unlabelled axes"]} == {"x", "y"}
    assert p["not in the legend"] == [("", "Line2D", "atc")]  # drawn as ATC, listed as "atc"
    fig, ax = _bare()
    ax.plot([0, 10], [0, 10], label="curve")
    ax.fill_between([0, 10], [0, 0], [1, 1], color="#1f77b4", alpha=0.2)
    ax.set_xlabel("x_1 (distance units)")
    ax.set_ylabel("MSD (dB)")
    ax.set_title("dashed: the baseline")
    ax.legend(handles=[ax.lines[0], Patch(facecolor="0.5", alpha=0.35, label="band")])
    z = ax.inset_axes([0.0, -0.1, 0.5, 0.5])
    z.plot([0, 1], [0, 1], gid="atc")
    p = problems(fig)
    assert p["band colour"] and {k for k, _ in p["band colour"]} == {"swatch", "band"}
    assert p["plain symbol"] == ["x_1 (distance units)"]
    assert p["dB reference"] == ["MSD (dB)"]
    assert p["baseline"] == ["dashed: the baseline"]
    assert any(w == "Axes" for w, _ in p["covering box"])  # the inset sits on the x tick labels
    assert [n for _, k, n in p["not in the legend"] if "PolyCollection" in k] == [None]  # the band has no name
    fig = Figure(layout="constrained")
    for k in range(3):
        fig.add_subplot(2, 2, k + 1).plot([0, 1], [0, 1])
    assert problems(fig)["empty slot"] == [(1, 1)]
    fig, ax = _bare()
    st = style.styles(["atc", "proposed"])
    for a in st:
        ax.fill_between([0, 1], [0, 0], [1, 1], color=st[a]["color"], alpha=0.2, gid=a)
    ax.legend(handles=[Patch(facecolor=st[a]["color"], alpha=0.2) for a in st], labels=["proposed", "ATC"])  # swapped
    assert len(problems(fig)["band colour"]) == 4


def test_unknown_names_get_a_colour_and_marker_no_drawn_name_has():
    names = ["atc", "proposed", "my-rule", "another", "atc-median"]
    look = style.styles(names)
    assert len({v["color"] for v in look.values()}) == len({v["marker"] for v in look.values()}) == len(names)
    assert all(look[n] == style.STYLE[n] for n in names if n in style.STYLE)
    assert style.SNAPSHOT["marker"] not in {v["marker"] for v in style.STYLE.values()} | set(style.SPARE_MARKERS)


def test_db_states_its_reference():
    assert style.db("distance unit^2") == "dB re 1 distance unit²"
    assert style.db("1") == "dB re 1"
    from diffswarm.core.units import variable_label

    assert variable_label("msd_steady", "mobile", db=True).endswith("(dB re 1 distance unit²)")  # study figures too
    assert variable_label("msd_steady", "static", db=True).endswith("(dB re 1)")


def test_snapshot_letters_stay_apart_where_the_swarm_stands_still(paper):
    ds = paper.copy(deep=True)
    c = ds.centroid_path.values
    c[:, 1:] = c[:, :1]  # the centroids do not move: both snapshots' dots coincide
    ds["centroid_path"] = (ds.centroid_path.dims, c)
    p = problems(plots.fig_maneuvers(ds))
    assert not p["overlapping text"] and not p["covering box"], p


def _panels(fig):
    """Every axes of the figure that draws its axis, insets included."""
    out = []
    for ax in fig.axes:
        out += [ax] + list(ax.child_axes)
    return [ax for ax in out if ax.axison]


def test_every_figure_is_a_figure_without_pyplot(figures):
    assert set(figures) == set(FIGURE_NAMES)
    assert all(type(f) is Figure for f in figures.values())


def test_importing_the_package_chooses_no_backend():
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    code = ("import sys, matplotlib\n"
            "before = dict.__getitem__(matplotlib.rcParams, 'backend')\n"
            "import diffswarm, diffswarm.plots, diffswarm.study.figures\n"
            "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot imported'\n"
            "after = dict.__getitem__(matplotlib.rcParams, 'backend')\n"
            "assert after is before, (before, after)\n"
            "print('ok', type(after).__name__)\n")
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("ok")


def test_every_panel_has_axis_labels_with_units(figures):
    for name, fig in figures.items():
        for ax in fig.axes:
            if not ax.axison or ax in [c for a in fig.axes for c in a.child_axes]:
                continue
            for label in (ax.get_xlabel(), ax.get_ylabel()):
                assert UNIT.search(label), (name, ax.get_title(), label)


def test_no_text_under_8_points(figures):
    for name, fig in figures.items():
        texts = [t for t in fig.findobj(Text) if t.get_text() and t.get_visible()]
        assert texts
        small = [(t.get_text(), t.get_fontsize()) for t in texts if t.get_fontsize() < plots.MIN_FONT]
        assert not small, (name, small[:5])


def _markers(fig):
    """{algorithm (gid): set of markers of its lines and scatter paths}."""
    out = {}
    for ax in _panels(fig):
        for ln in ax.get_lines():
            if ln.get_gid() and ln.get_marker() not in ("_", "|"):  # an error bar's caps are not its marker
                out.setdefault(ln.get_gid(), set()).add(ln.get_marker())
        for c in ax.collections:
            if isinstance(c, PathCollection) and c.get_gid():
                out.setdefault(c.get_gid(), set()).add(tuple(np.round(c.get_paths()[0].vertices, 3).ravel()))
    return out


def test_algorithms_differ_in_marker_not_only_colour(figures):
    for name, fig in figures.items():
        m = _markers(fig)
        assert len(m) >= 2, name
        for a, ma in m.items():
            assert "None" not in ma and "" not in ma, (name, a)
            for b, mb in m.items():
                if a != b:
                    assert not ma & mb, (name, a, b)


def _data_points(fig):
    """Display coordinates of every plotted point that lies inside its own axes."""
    pts = []
    for ax in _panels(fig):
        box = ax.get_window_extent()
        for ln in ax.get_lines():
            xy = ln.get_xydata()
            if len(xy):
                pts.append((ax, box, ln.get_transform().transform(xy)))
        for c in ax.collections:
            if isinstance(c, PolyCollection):
                for p in c.get_paths():
                    pts.append((ax, box, c.get_transform().transform(p.vertices)))
            elif len(c.get_offsets()):
                pts.append((ax, box, c.get_offset_transform().transform(c.get_offsets())))
    out = []
    for _ax, box, xy in pts:
        xy = xy[np.isfinite(xy).all(1)]
        inside = (xy[:, 0] >= box.x0) & (xy[:, 0] <= box.x1) & (xy[:, 1] >= box.y0) & (xy[:, 1] <= box.y1)
        out.append(xy[inside])
    return np.concatenate(out)


def test_legends_cover_no_data(figures, found):  # found: drawn, so extents are final
    for name, fig in figures.items():
        legends = _legends(fig)
        assert legends, name
        pts = _data_points(fig)
        assert len(pts) > 10
        for lg in legends:
            b = lg.get_window_extent()
            covered = (pts[:, 0] > b.x0) & (pts[:, 0] < b.x1) & (pts[:, 1] > b.y0) & (pts[:, 1] < b.y1)
            assert not covered.any(), (name, int(covered.sum()))


def test_every_band_says_what_it_is(figures):
    fig = figures["fig2_msd"]
    ax = fig.axes[0]
    assert any(isinstance(c, PolyCollection) for c in ax.collections)
    assert "±2 SE" in ax.get_legend().get_title().get_text()
    texts = [t.get_text() for t in figures["tracking"].axes[0].get_legend().get_texts()]
    assert any("bars ±2 SE" in t for t in texts)


@pytest.mark.parametrize("name, var", [("fig4_step_size", "step_size"), ("fig5_neighbors", "neighbors")])
def test_step_size_and_neighbours_have_their_2se_bands(figures, paper, name, var):
    """The band of each algorithm is its run mean +-2 SE (from the per-run curves) and so says how
    sure the mean is (both runs of this setup have the same step sizes: a band of width 0 there)."""
    ax = figures[name].axes[0]
    bands = {c.get_gid(): c for c in ax.collections if isinstance(c, PolyCollection)}
    assert set(bands) == set(paper.algorithm.values)
    curves = paper[var].values
    pad = 0.1 * (np.nanmax(curves) - np.nanmin(curves) or 1.0)  # the band is clipped to the curves' range
    clip = (np.nanmin(curves) - pad, np.nanmax(curves) + pad)
    widths = []
    for a, band in bands.items():
        per_run = paper[f"{var}_run"].sel(algorithm=a).transpose("run", "iteration").values
        m, se = per_run.mean(0), per_run.std(0, ddof=1) / np.sqrt(per_run.shape[0])
        xy = band.get_paths()[0].vertices
        lo = [xy[np.isclose(xy[:, 0], i), 1].min() for i in paper.iteration.values]
        hi = [xy[np.isclose(xy[:, 0], i), 1].max() for i in paper.iteration.values]
        np.testing.assert_allclose(lo, np.clip(m - 2 * se, *clip), atol=1e-12)
        np.testing.assert_allclose(hi, np.clip(m + 2 * se, *clip), atol=1e-12)
        widths.append(np.max(np.subtract(hi, lo)))
    if var == "neighbors":
        assert max(widths) > 0  # the runs differ: a band, not a line


def test_the_paths_panel_names_each_snapshot_unambiguously(figures, paper):
    """Each snapshot's letter has a line to a marked (black dot) centroid of that iteration, one
    per algorithm; the legend says what the dots are."""
    ax = [a for a in figures["fig3_maneuvers"].axes if "centroid paths" in a.get_title()][0]
    dots = np.vstack([ln.get_xydata() for ln in ax.get_lines() if ln.get_gid() == "snapshot"])
    for k, s in enumerate(paper.snapshot.values):
        want = paper.centroid_path.sel(iteration=s).values[:, :2]
        np.testing.assert_allclose(dots[k * len(want):(k + 1) * len(want)], want)
        named = [t for t in ax.texts if t.get_text() == f"({chr(97 + k)})"]
        assert len(named) == 1 and named[0].arrow_patch is not None
        lines = [t for t in ax.texts if t.arrow_patch is not None and np.allclose(t.get_position(), named[0].get_position())
                 and t.xyann == named[0].xyann]
        np.testing.assert_allclose(sorted(t.xy for t in lines), sorted(map(tuple, want)))


def test_the_attack_draws_each_combiner_once_per_panel(figures, world):
    fig = figures["attack"]
    panels = [a for a in fig.axes if a.get_lines()]
    assert [a.get_title() for a in panels] == ["(a) under attack", "(b) same seed, nobody lies"]
    for ax in panels:
        gids = [ln.get_gid() for ln in ax.get_lines()]
        assert sorted(gids) == sorted(world["attack"].algorithm.values)  # one curve each: nothing to untangle
    assert panels[0].get_ylim() == panels[1].get_ylim()  # one MSD scale


def test_manoeuvres_have_a_centroid_path_panel(figures, paper):
    fig = figures["fig3_maneuvers"]
    ax = [a for a in fig.axes if "centroid paths" in a.get_title()]
    assert len(ax) == 1
    lines = {ln.get_gid(): ln for ln in ax[0].get_lines() if ln.get_gid()}
    for a in paper.algorithm.values:
        np.testing.assert_allclose(lines[a].get_xydata(), paper.centroid_path.sel(algorithm=a).values[:, :2])


def test_the_zoom_holds_every_node_of_a_fragmented_swarm(paper):
    ds = paper.copy(deep=True)
    x = ds.positions.values
    x[0, 1, ::2, :] += np.array([70.0, -45.0])  # half the swarm breaks away at the second snapshot
    x[1, 0, :3, :] -= 30.0
    ds["positions"] = (ds.positions.dims, x)
    fig = plots.fig_maneuvers(ds)
    zooms = [c for a in fig.axes for c in a.child_axes if c.get_gid() == "zoom"]
    assert len(zooms) == ds.sizes["snapshot"]
    for j, z in enumerate(zooms):
        pts = ds.positions.values[:, j, :, :2].reshape(-1, 2)
        (x0, x1), (y0, y1) = z.get_xlim(), z.get_ylim()
        assert (pts[:, 0] > x0).all() and (pts[:, 0] < x1).all() and (pts[:, 1] > y0).all() and (pts[:, 1] < y1).all(), j
    # and the fragments do stretch the zoom: it is wider than the intact swarm's
    intact = [c for a in plots.fig_maneuvers(paper).axes for c in a.child_axes if c.get_gid() == "zoom"]
    assert np.ptp(zooms[1].get_xlim()) > 3 * np.ptp(intact[1].get_xlim())
    p = problems(fig)  # the wider zoom, with its longer tick labels, still clears its panel's labels
    assert not p["overlapping text"] and not p["covering box"], p


def _png_size(path):
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", head[16:24])


@pytest.mark.slow  # 8 s: every figure in three formats
def test_format_and_dpi_options(tmp_path, capsys):
    base = ["reproduce", "--runs", "2", "--iterations", "20", "--quiet", "--set", "simulation.snapshots=[1]"]
    assert main(base + ["--out", str(tmp_path / "a"), "--format", "png,pdf,svg", "--dpi", "50"]) == 0
    names = {p.name for p in (tmp_path / "a").iterdir()}
    for stem in plots.FIGURES:
        assert {f"{stem}.png", f"{stem}.pdf", f"{stem}.svg"} <= names
    assert (tmp_path / "a" / "fig2_msd.pdf").read_bytes()[:5] == b"%PDF-"
    assert b"<svg" in (tmp_path / "a" / "fig2_msd.svg").read_bytes()[:2000]
    assert main(base + ["--out", str(tmp_path / "b"), "--dpi", "100"]) == 0
    assert not list((tmp_path / "b").glob("*.pdf")) and not list((tmp_path / "b").glob("*.svg"))
    w50, h50 = _png_size(tmp_path / "a" / "fig2_msd.png")
    w100, h100 = _png_size(tmp_path / "b" / "fig2_msd.png")
    assert abs(w100 - 2 * w50) <= 2 and abs(h100 - 2 * h50) <= 2
    assert (w100, h100) == (round(7.6 * 100), round(4.2 * 100))
    assert main(base + ["--out", str(tmp_path / "c"), "--format", "pdf"]) == 0
    assert {p.suffix for p in (tmp_path / "c").iterdir() if p.name.startswith("fig")} == {".pdf"}


@pytest.mark.parametrize("argv, needle", [
    (["--format", "png,jpg"], "--format"), (["--format", ","], "--format"), (["--dpi", "0"], "--dpi"),
    (["--dpi", "-3"], "--dpi"), (["--dpi", "72.5"], "--dpi"), (["--dpi", "many"], "--dpi"), (["--dpi", "100000"], "--dpi")])
@pytest.mark.parametrize("command", ["reproduce", "run", "static"])
def test_bad_format_or_dpi_is_one_line(command, argv, needle, tmp_path, capsys):
    args = [command] + (["missing.toml"] if command != "reproduce" else []) + ["--out", str(tmp_path / "o"), "--quiet"] + argv
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"diffswarm: error: {needle}:") and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_static_writes_its_figure_in_every_format(tmp_path, capsys):
    assert main(["config", "--preset", "static"]) == 0
    (tmp_path / "s.toml").write_text(capsys.readouterr().out)
    assert main(["static", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--runs", "2", "--iterations", "30",
                 "--quiet", "--format", "svg,png", "--dpi", "40"]) == 0
    assert (tmp_path / "o" / "fig_static_msd.svg").exists()
    assert _png_size(tmp_path / "o" / "fig_static_msd.png") == (round(7.8 * 40), round(4.2 * 40))


def test_save_is_deterministic_and_refuses_unknown_formats(paper, tmp_path):
    fig = plots.fig_msd(paper)
    a = plots.save(fig, tmp_path / "x", ("pdf", "svg"))
    first = [p.read_bytes() for p in a]
    b = plots.save(plots.fig_msd(paper), tmp_path / "x", ("pdf", "svg"))
    assert [p.read_bytes() for p in b] == first
    with pytest.raises(ValueError, match="format"):
        plots.save(fig, tmp_path / "x", ("jpg",))


# ---- the first run's message ------------------------------------------------------------------------

class _Clock:
    def __init__(self):
        self.t = 1000.0

    def __call__(self):
        return self.t


def _fresh(monkeypatch):
    monkeypatch.setattr(progress, "_said", progress.threading.Event())


def _tqdm(stream):
    from tqdm import tqdm

    return tqdm(total=10, file=stream, delay=0, mininterval=0)


def test_a_slow_compiling_first_step_is_explained_once_and_kept_out_of_the_eta(monkeypatch):
    from numba.core import event

    _fresh(monkeypatch)
    monkeypatch.setattr(progress, "SLOW", 0.2)
    err = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    for _ in range(2):
        b = progress._Bar(_tqdm(err))
        with event.trigger_event("numba:compile", data={}):
            time.sleep(0.4)  # the first step compiles for longer than SLOW
        b.update(1)
        assert b.n == 1 and b.bar.format_dict["elapsed"] < 0.2  # the clock starts after the slow step
        assert b.bar.format_dict["initial"] == 1  # so the rate counts the later steps only
        b.update(1)
        b.close()
    assert err.getvalue().count(progress.MESSAGE) == 1  # once per process


def test_no_message_without_compiling_or_when_fast(monkeypatch):
    _fresh(monkeypatch)
    monkeypatch.setattr(progress, "SLOW", 0.2)
    err = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    b = progress._Bar(_tqdm(err))
    time.sleep(0.4)  # slow, but nothing compiles: no message, yet the clock restarts
    b.update(1)
    assert b.bar.format_dict["initial"] == 1
    b.close()
    clock = _Clock()
    b = progress._Bar(_tqdm(err), clock=clock)
    clock.t += 0.05  # a fast first step counts normally
    b.update(1)
    assert b.bar.format_dict["initial"] == 0 and b.n == 1
    b.close()
    assert progress.MESSAGE not in err.getvalue()
    assert isinstance(progress.bar(5, "x", False), progress._Silent)


@pytest.mark.slow  # two processes, one compiling every kernel: about 40 s on 2 cores
def test_a_fresh_kernel_cache_says_compiling_once_then_never(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), NUMBA_NUM_THREADS="1")
    code = ("import diffswarm\n"
            "cfg = diffswarm.presets.paper()\n"
            "diffswarm.simulate(cfg, runs=2, iterations=30, progress=True)\n"
            "diffswarm.simulate(cfg, runs=2, iterations=30, progress=True)\n")
    first = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600)
    assert first.returncode == 0, first.stderr
    assert first.stderr.count(progress.MESSAGE) == 1
    again = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0 and progress.MESSAGE not in again.stderr  # loaded from the cache: nothing compiles
