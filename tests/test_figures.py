"""Publication figures: Figure objects without a backend, units on every axis, fonts >= 8 pt,
markers per algorithm, legends off the data, a zoom that holds a fragmented swarm, --format and
--dpi; and the progress bar's first-run message."""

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
from matplotlib.collections import PathCollection, PolyCollection
from matplotlib.figure import Figure
from matplotlib.text import Text

import diffswarm
from diffswarm import plots, presets
from diffswarm.cli import main
from diffswarm.core import progress
from diffswarm.static import simulate_static

UNIT = re.compile(r"\([^()]+\)\s*$")


@pytest.fixture(scope="module")
def paper():
    cfg = presets.paper().replace(**{"simulation.snapshots": [1, 40]})
    return diffswarm.simulate(cfg, runs=2, iterations=60)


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
    figs.update({k: plots.WORLD_FIGURES[k][1](ds, ds) for k, ds in world.items()})
    figs["static"] = plots.static_figure(simulate_static(presets.PRESETS["static"](), runs=2, iterations=30))
    figs["tracking"] = plots.tracking_figure(_tracking())
    return figs


@pytest.fixture(scope="module")
def figures(paper, world):
    figs = _figures(paper, world)
    for f in figs.values():
        f.draw_without_rendering()  # lays out (constrained layout), so extents are final
    return figs


def _panels(fig):
    """Every axes of the figure that draws its axis, insets included."""
    out = []
    for ax in fig.axes:
        out += [ax] + list(ax.child_axes)
    return [ax for ax in out if ax.axison]


def test_every_figure_is_a_figure_without_pyplot(figures):
    assert set(figures) == {"fig2_msd", "fig3_maneuvers", "fig4_step_size", "fig5_neighbors", "pursuit", "faults",
                            "attack", "static", "tracking"}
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
    for ax, box, xy in pts:
        xy = xy[np.isfinite(xy).all(1)]
        inside = (xy[:, 0] >= box.x0) & (xy[:, 0] <= box.x1) & (xy[:, 1] >= box.y0) & (xy[:, 1] <= box.y1)
        out.append(xy[inside])
    return np.concatenate(out)


def test_legends_cover_no_data(figures):
    for name, fig in figures.items():
        legends = [ax.get_legend() for ax in _panels(fig) if ax.get_legend()] + list(fig.legends)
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
    assert any("±2 SE" in t.get_text() for t in ax.get_legend().get_texts())
    texts = [t.get_text() for t in figures["tracking"].axes[0].get_legend().get_texts()]
    assert any("bars: ±2 SE" in t for t in texts)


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


def _png_size(path):
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", head[16:24])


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
    for k in range(2):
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
