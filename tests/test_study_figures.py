"""Study figures tell what they show: axes with names, symbols and units (never a raw config path
or variable name), the heat map's sign convention and hatch in its colour bar and legend (and a
heavy-tailed hatched cell said so, with its paired SE), a legend entry for every drawn artist, no
overlapping text, the shared style's colours; and study dimensions carrying long_name and symbol."""

from __future__ import annotations

import itertools
import re

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgba
from matplotlib.container import ErrorbarContainer
from matplotlib.mathtext import MathTextParser
from matplotlib.patches import Patch
from matplotlib.text import Text

import diffswarm
from diffswarm import study as S
from diffswarm import style
from diffswarm.core.units import FIELD_NAMES, FIELD_UNITS, LABEL, config_fields
from diffswarm.study import analysis, figures

BASE = "[network]\nnodes = 10\n[simulation]\niterations = 30\nsnapshots = []\n"
KAPPA = [0.001, 0.0014, 0.002, 0.0028, 0.004, 0.0056, 0.008, 0.011, 0.016, 0.022, 0.032, 0.045]  # many ticks
SWEEP = (f'"sensing.kappa" = {KAPPA}\n"neighbors.n_nn" = [2, 3]\n'
         '"motion.xi1" = { values = [0.2, 0.8], zip = "xi" }\n"motion.xi3" = { values = [0.3, 0.9], zip = "xi" }\n')
FIRST, SECOND = "proposed (VSS + selective)", "ATC (baseline)"  # the default difference: proposed - ATC


@pytest.fixture(scope="module")
def ds(tmp_path_factory):
    """12 x 2 x 2 points (kappa, n_nn, a zipped xi group), ATC and proposed, 4 runs of 30 iterations."""
    d = tmp_path_factory.mktemp("sf")
    (d / "base.toml").write_text(BASE)
    (d / "s.toml").write_text('[study]\nbase = "base.toml"\nalgorithms = ["atc", "proposed"]\nruns = 4\nseed = 5\n'
                              f'heatmap = ["neighbors.n_nn", "sensing.kappa"]\n[sweep]\n{SWEEP}')
    S.sweep(S.load_study(d / "s.toml"), d / "out")
    return S.open_study(d / "out", runs=True)


@pytest.fixture(scope="module")
def figs(ds):
    out = {f"profile {v} {d}": figures.profile(ds, v, d) for v, d in (("msd_steady", "sensing.kappa"), ("msd_steady", "xi"),
                                                                     ("captured", "neighbors.n_nn"), ("messages", "xi"))}
    out["heatmap"] = figures.heatmap(ds, "msd_steady", "neighbors.n_nn", "sensing.kappa")
    out["heatmap kappa"] = figures.heatmap(ds, "msd_steady", "sensing.kappa", "xi")  # 12 columns
    out["tradeoff"] = figures.tradeoff(ds)
    out["tradeoff at"] = figures.tradeoff(ds, at={"sensing.kappa": 0.008})
    for fig in out.values():
        drawn_texts(fig)
    return out


def drawn_texts(fig) -> list:
    """[(text, window extent)] of every non-empty text the Agg canvas draws (a tick outside the
    view keeps its label object but is not drawn, so the artists are recorded as they draw)."""
    seen, draw = [], Text.draw

    def record(self, renderer):
        draw(self, renderer)
        if self.get_visible() and self.get_text().strip():
            seen.append((self.get_text(), self.get_window_extent(renderer)))

    Text.draw = record
    try:
        FigureCanvasAgg(fig).draw()  # lays out (constrained layout) and fixes every text's extent
    finally:
        Text.draw = draw
    fig.drawn_texts = seen
    return seen


def assert_no_overlap(name, texts) -> None:
    """No two drawn texts' boxes overlap (shrunk a little: neighbouring glyph boxes may touch)."""
    boxes = [(t, b.expanded(0.98, 0.9)) for t, b in texts if b.width > 0 and b.height > 0]
    assert len(boxes) > 8, name
    for (ta, a), (tb, b) in itertools.combinations(boxes, 2):
        assert not a.overlaps(b), (name, ta, tb)


def _raw_names(ds) -> set:
    return set(config_fields(diffswarm.Config)) | {v for v in ds.data_vars if "_" in v} | {"xi"}


def _has_raw(text: str, raw: set) -> str | None:
    for name in raw:
        if re.search(rf"(?<![\w.]){re.escape(name)}(?![\w.])", text):
            return name
    return None


# -------------------------------------------------------------------------------- dimensions


def test_study_dims_carry_long_name_and_symbol(ds):
    expect = {"sensing.kappa": ("sensing noise factor", r"$\kappa$"), "neighbors.n_nn": ("nearest neighbours", r"$n_{nn}$"),
              "motion.xi1": ("pull weight", r"$\xi_1$"), "motion.xi3": ("spacing weight", r"$\xi_3$")}
    for name, (long_name, symbol) in expect.items():
        assert ds[name].attrs["long_name"] == long_name and ds[name].attrs["symbol"] == symbol, ds[name].attrs
    assert ds["xi"].attrs["symbol"] == r"$\xi_1$, $\xi_3$"  # the zipped group: its fields' symbols
    assert ds["xi"].attrs["long_name"].startswith("index along")
    assert list(ds["sensing.kappa"].values) == KAPPA  # the name stays the config path


def test_every_config_field_has_a_long_name_and_a_symbol():
    parse = MathTextParser("agg").parse
    for kind, scenario in (("mobile", diffswarm.Config), ("static", diffswarm.StaticConfig)):
        assert set(FIELD_NAMES[kind]) == set(config_fields(scenario)), kind  # none missing, none stale
        default = scenario()
        for path, (long_name, symbol) in FIELD_NAMES[kind].items():
            assert long_name and path not in long_name, (kind, path)
            sec, _, key = path.partition(".")
            switch = isinstance(getattr(getattr(default, sec), key), bool)
            if FIELD_UNITS[kind][path] != LABEL and not switch:  # a quantity has a symbol; a choice need not
                assert symbol.startswith("$") and symbol.endswith("$"), (kind, path, symbol)
            if symbol:
                parse(symbol)  # valid mathtext


# -------------------------------------------------------------------------------- labels


def test_every_axis_is_labelled_without_raw_names(ds, figs):
    raw = _raw_names(ds)
    for name, fig in figs.items():
        for ax in fig.axes:
            colourbar = ax.get_label() == "<colorbar>"
            labels = [ax.get_ylabel()] if colourbar else [ax.get_xlabel(), ax.get_ylabel()]
            for text in labels:
                assert text.strip(), (name, "unlabelled axis")
                assert _has_raw(text, raw) is None, (name, text)
            if not colourbar:
                assert _has_raw(ax.get_title(), raw) is None, (name, ax.get_title())
        if fig._suptitle is not None:
            assert _has_raw(fig._suptitle.get_text(), raw) is None, (name, fig._suptitle.get_text())
    ax = figs["profile msd_steady sensing.kappa"].axes[0]
    assert ax.get_xlabel() == r"sensing noise factor, $\kappa$"
    assert ax.get_ylabel() == r"steady-state MSD, $\mathrm{MSD}_{\mathrm{ss}}$ (dB re 1 distance unit²)"
    assert figs["profile captured neighbors.n_nn"].axes[0].get_xlabel() == r"nearest neighbours, $n_{nn}$ (node)"
    assert "(scalars per iteration)" in figs["tradeoff"].axes[0].get_xlabel()
    assert r"$\kappa$ = 0.008" in figs["tradeoff at"].axes[0].get_title()


def test_no_text_overlaps_another_or_leaves_the_figure(figs):
    for name, fig in figs.items():
        assert_no_overlap(name, fig.drawn_texts)
        page = fig.bbox
        for text, box in fig.drawn_texts:
            assert page.x0 - 1 <= box.x0 and box.x1 <= page.x1 + 1 and page.y0 - 1 <= box.y0 and box.y1 <= page.y1 + 1, \
                (name, text)


def _drawn(ax):
    """The artists of an axes that show data (not an errorbar's parts: the container has the label)."""
    parts = {id(c) for cont in ax.containers if isinstance(cont, ErrorbarContainer) for c in cont.get_children()}
    for artist in [*ax.lines, *ax.collections]:
        if id(artist) in parts:
            continue
        data = artist.get_xydata() if hasattr(artist, "get_xydata") else artist.get_offsets()
        if len(data):
            yield artist


def test_every_drawn_artist_has_a_legend_entry(figs):
    for name, fig in figs.items():
        if name.startswith("heatmap"):
            continue
        ax = fig.axes[0]
        texts = {t.get_text() for t in ax.get_legend().get_texts()}
        for artist in _drawn(ax):
            assert artist.get_label() in texts, (name, artist, artist.get_label())
        for cont in ax.containers:
            assert cont.get_label() in texts, (name, cont.get_label())
        # the legend sits outside the axes: it covers no data
        assert not ax.get_legend().get_window_extent().overlaps(ax.get_window_extent()), name


def test_algorithms_take_the_shared_style(ds, figs):
    """Known algorithms and a name the style table does not know (a user's rule) get the colours,
    markers and names of diffswarm.style, as the animation and the explorer do."""
    mine = ds.assign_coords(algorithm=["atc", "my-rule"])
    look = style.styles(["atc", "my-rule"])
    assert look["my-rule"]["marker"] not in {look["atc"]["marker"], style.STYLE["proposed"]["marker"]}
    for fig in (figures.profile(mine, "msd_steady", "sensing.kappa"), figs["profile msd_steady sensing.kappa"]):
        names = [str(a) for a in (mine if fig is not figs["profile msd_steady sensing.kappa"] else ds).algorithm.values]
        want = style.styles(names)
        for cont, a in zip(fig.axes[0].containers, names):
            line = cont.lines[0]
            assert cont.get_label() == style.label(a)
            assert to_rgba(line.get_color()) == to_rgba(want[a]["color"]) and line.get_marker() == want[a]["marker"], a
    scatters = [c for c in figures.tradeoff(mine).axes[0].collections if c.get_label() in ("atc", "my-rule", "ATC (baseline)")]
    assert [to_rgba(c.get_facecolor()[0], 1) for c in scatters] == [to_rgba(look[a]["color"]) for a in look]


# -------------------------------------------------------------------------------- the heat map


def _legend_texts(fig) -> list:
    return [t.get_text() for lg in fig.legends for t in lg.get_texts()]


def test_heatmap_states_which_algorithm_is_first_and_explains_its_hatch(ds, figs):
    fig = figs["heatmap"]
    diff_ax = [a for a in fig.axes if a.get_label() != "<colorbar>"][-1]
    bar = diff_ax.images[0].colorbar
    text = bar.ax.get_ylabel()
    assert text.index(FIRST) < text.index("−") < text.index(SECOND) and text.endswith("(dB)"), text
    legend = _legend_texts(fig)
    assert any(f"difference = {FIRST} − {SECOND}, run by run; negative: {FIRST} is lower" in t for t in legend), legend
    hatch = [h for lg in fig.legends for h in lg.legend_handles if isinstance(h, Patch) and h.get_hatch()]
    assert len(hatch) == 1 and "cannot tell" in hatch[0].get_label() and "2 paired SE" in hatch[0].get_label()
    # the cells drawn are first minus second; the other order flips their sign
    swapped = figures.heatmap(ds, "msd_steady", "neighbors.n_nn", "sensing.kappa", compare=("atc", "proposed"))
    other = [a for a in swapped.axes if a.get_label() != "<colorbar>"][-1]
    np.testing.assert_allclose(other.images[0].get_array(), -diff_ax.images[0].get_array())
    assert other.images[0].colorbar.ax.get_ylabel().startswith(SECOND)
    with pytest.raises(diffswarm.ConfigError, match=r"^compare: must be two different algorithms of the study \(atc, proposed\)"):
        figures.heatmap(ds, "msd_steady", "neighbors.n_nn", "sensing.kappa", compare=("atc", "atc"))
    assert _hatched(diff_ax) == _weak(ds)


def _weak(ds) -> set:
    """(column, row) of the cells the runs cannot tell: |paired difference| <= 2 paired SE."""
    sel, _ = figures.hold(ds, ["neighbors.n_nn", "sensing.kappa"])
    d = analysis.difference(ds.sel(sel), "msd_steady", "algorithm", "proposed", "atc").transpose("sensing.kappa", ...)
    weak = ~(np.abs(d["mean"].values) > 2 * d["se"].values)
    return {(int(i), int(j)) for j, i in zip(*np.nonzero(weak))}


def _hatched(ax) -> set:
    return {(int(round(p.get_x() + 0.5)), int(round(p.get_y() + 0.5))) for p in ax.patches if p.get_hatch()}


def test_a_large_hatched_difference_says_the_runs_are_heavy_tailed(ds):
    """One wild run makes a large mean difference that the runs cannot tell: the legend says so
    and gives the paired SE."""
    sel, _ = figures.hold(ds, ["neighbors.n_nn", "sensing.kappa"])
    heavy = ds.copy(deep=True)
    cell = {**sel, "neighbors.n_nn": 2, "sensing.kappa": 0.004, "algorithm": "proposed"}
    runs = heavy.msd_steady_run.loc[cell].values
    runs[0] *= 1e4  # a heavy tail: one run carries the mean
    heavy.msd_steady_run.loc[cell] = runs
    heavy.msd_steady.loc[cell] = runs.mean()
    heavy.msd_steady_db.loc[cell] = 10 * np.log10(runs.mean())
    d = analysis.difference(heavy.sel(sel), "msd_steady", "algorithm", "proposed", "atc")
    at = {"neighbors.n_nn": 2, "sensing.kappa": 0.004}
    assert abs(float(d["z"].sel(at))) < 2  # hatched, although the dB difference is huge
    fig = figures.heatmap(heavy, "msd_steady", "neighbors.n_nn", "sensing.kappa")
    weak = _weak(heavy)
    assert (0, KAPPA.index(0.004)) in weak and len(weak) < 2 * len(KAPPA)  # hatched, with cells that are not
    assert _hatched([a for a in fig.axes if a.get_label() != "<colorbar>"][-1]) == weak
    line = [t for t in _legend_texts(fig) if "heavy-tailed" in t]
    assert len(line) == 1, _legend_texts(fig)
    assert f"paired SE {float(d['se'].sel(at)):.3g}" in line[0] and r"$n_{nn}$ = 2, $\kappa$ = 0.004" in line[0]
