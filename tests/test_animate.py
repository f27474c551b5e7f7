"""Swarm animations: the recorded frames (simulation.record_every), the frame figure, the GIF and
MP4 writers and their fallback, density mode, and every refusal, in the API and the CLI."""

import subprocess
import sys

import numpy as np
import pytest
import xarray as xr
from PIL import Image

import diffswarm
from diffswarm import presets, style
from diffswarm.animate import PANEL_INCHES, frame_figure, frames
from diffswarm.cli import main
from diffswarm.core import budget
from diffswarm.errors import ConfigError, OutputExistsError
from diffswarm.mobile import memory_needed

animate_module = sys.modules["diffswarm.animate"]  # `diffswarm.animate` is the function


def _cfg(k=5, **changes):
    return presets.paper().replace(**{"simulation.record_every": k, **changes})


@pytest.fixture(scope="module")
def recorded():
    """Both algorithms, 1 run x 20 iterations, a frame every 5 iterations: 4 frames."""
    return diffswarm.simulate(_cfg(5), runs=1, iterations=20)


@pytest.fixture(scope="module")
def results(recorded, tmp_path_factory):
    path = tmp_path_factory.mktemp("anim") / "results.nc"
    diffswarm.save_results(recorded, path)
    return path


def _size(A, dpi):
    return 2 * round(PANEL_INCHES[0] * A * dpi / 2), 2 * round(PANEL_INCHES[1] * dpi / 2)


def _one_line_err(capsys):
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("diffswarm: error: "), err
    return lines[0]


# ---------------------------------------------------------------- recording


def test_record_every_records_iterations_0_k_2k_and_matches_snapshots():
    cfg = _cfg(3, **{"simulation.snapshots": [0, 3, 6, 9]})
    ds = diffswarm.simulate(cfg, runs=1, iterations=11)
    assert ds.frame_iteration.values.tolist() == [0, 3, 6, 9]
    assert ds.frame_positions.dims == ("algorithm", "frame", "node", "dim")
    assert ds.frame_positions.shape == (2, 4, 50, 2)
    # the frames are the states at those iterations: the snapshot machinery's positions, bit for bit
    np.testing.assert_array_equal(ds.frame_positions.values, ds.positions.values)
    np.testing.assert_array_equal(ds.frame_velocities.values, ds.velocities.values)
    assert not np.array_equal(ds.frame_positions.values[:, 0], ds.frame_positions.values[:, 1])


def test_only_the_chunk_with_the_first_run_records():
    one = diffswarm.simulate(_cfg(4), runs=1, iterations=9)
    chunked = diffswarm.simulate(_cfg(4), runs=3, iterations=9, chunk_runs=1)
    assert chunked.frame_iteration.values.tolist() == [0, 4, 8]
    np.testing.assert_array_equal(chunked.frame_positions.values, one.frame_positions.values)
    assert chunked.attrs["snapshot_run"] == 0


def test_record_every_zero_records_nothing():
    ds = diffswarm.simulate(presets.paper(), runs=1, iterations=5)
    assert presets.paper().simulation.record_every == 0
    assert "frame_positions" not in ds and "frame" not in ds.dims and "frame_iteration" not in ds.coords


@pytest.mark.parametrize("bad", [-1, 1.5, "10", 10**9 + 1])
def test_record_every_out_of_range_is_refused(bad):
    with pytest.raises(ConfigError, match=r"simulation\.record_every"):
        presets.paper().replace(**{"simulation.record_every": bad})


def test_memory_counts_the_frames():
    def cfg(k, T=100, **changes):
        return _cfg(k, **{"simulation.iterations": T, "simulation.snapshots": [], **changes})

    parts, fields = memory_needed(cfg(1), 1, 1)
    assert parts["frames"] == 2 * 2 * 100 * 50 * 2 * 8  # positions and velocities, 2 algorithms
    assert fields["frames"] == "simulation.record_every"
    assert memory_needed(cfg(10), 1, 1)[0]["frames"] == parts["frames"] // 10
    assert memory_needed(cfg(0), 1, 1)[0]["frames"] == 0
    big = cfg(1, T=10**6, **{"network.nodes": 10**4})
    with pytest.raises(ConfigError, match=r"^simulation\.record_every: this request needs"):
        budget.check(*memory_needed(big, 1, 1), available=2**34)


# ---------------------------------------------------------------- frames


def test_frame_figure_panels_share_limits_that_follow_the_swarm(recorded):
    first, last = frame_figure(recorded, 0), frame_figure(recorded, -1)
    for fig, f in ((first, 0), (last, -1)):
        axes = fig.axes
        assert len(axes) == 2 and [a.get_title() for a in axes] == ["ATC (baseline)", "proposed (VSS + selective)"]
        assert axes[0].get_xlim() == axes[1].get_xlim() and axes[0].get_ylim() == axes[1].get_ylim()
        (x0, x1), (y0, y1) = axes[0].get_xlim(), axes[0].get_ylim()
        x = recorded.frame_positions.values[:, f].reshape(-1, 2)
        w = recorded.target_path.values[0, recorded.frame_iteration.values[f]]
        assert (x[:, 0] > x0).all() and (x[:, 0] < x1).all() and (x[:, 1] > y0).all() and (x[:, 1] < y1).all()
        assert x0 < w[0] < x1 and y0 < w[1] < y1
        assert f"iteration i = {recorded.frame_iteration.values[f]}" in fig.texts[0].get_text()
        assert axes[0].collections[0].get_offsets().shape == (50, 2)  # markers, not a density image
        assert not axes[0].images
    assert "frame 4 / 4" in last.texts[0].get_text()


def _legend_texts(fig) -> set:
    return {t.get_text() for lg in fig.legends for t in lg.get_texts()}


def _drawn(ax):
    """The artists of a panel that show something: lines and collections with data, images."""
    for artist in [*ax.lines, *ax.collections]:
        data = artist.get_xydata() if hasattr(artist, "get_xydata") else artist.get_offsets()
        if len(data):
            yield artist
    yield from ax.images


@pytest.mark.parametrize("density", [False, True])
def test_frame_axes_have_units_and_the_legend_names_every_artist(recorded, density):
    """Each panel's axes say their units; the legend (outside the panels) has an entry for every
    artist drawn, the target's trail included; no two texts overlap."""
    from test_study_figures import assert_no_overlap, drawn_texts

    fig = frame_figure(recorded, -1, density_nodes=10 if density else 10**4)
    texts = _legend_texts(fig)
    i = int(recorded.frame_iteration.values[-1])
    for ax in fig.axes:
        assert (ax.get_xlabel(), ax.get_ylabel()) == style.POSITION == (r"$x_1$ (distance units)", r"$x_2$ (distance units)")
        drawn = list(_drawn(ax))
        for artist in drawn:
            assert artist.get_label() in texts, (ax.get_title(), artist, artist.get_label())
        trail = [a for a in drawn if "target trail" in a.get_label()]
        assert len(trail) == 1 and len(trail[0].get_xydata()) == i + 1  # w°(0..i), drawn
    assert len(drawn) == 6 and len(texts) == 6
    boxes = drawn_texts(fig)
    assert_no_overlap("frame", boxes)
    legend = fig.legends[0].get_window_extent()
    assert not any(legend.overlaps(ax.get_window_extent()) for ax in fig.axes)  # it covers no node


def test_frame_uses_the_shared_style(recorded):
    """Each algorithm's nodes, headings and centroid trail have diffswarm.style's colour and marker,
    its panel diffswarm.style's name; the target has style.TARGET's."""
    from matplotlib.colors import to_rgba
    from matplotlib.markers import MarkerStyle

    from diffswarm import style

    fig = frame_figure(recorded, 0)
    look = style.styles(list(recorded.algorithm.values))
    for ax, a in zip(fig.axes, recorded.algorithm.values):
        assert ax.get_title() == style.label(a)
        nodes = [c for c in ax.collections if c.get_label().startswith("nodes")][0]
        assert to_rgba(nodes.get_facecolor()[0]) == to_rgba(look[a]["color"])
        m = MarkerStyle(look[a]["marker"])
        np.testing.assert_allclose(nodes.get_paths()[0].vertices, m.get_path().transformed(m.get_transform()).vertices)
        trail = [ln for ln in ax.lines if ln.get_label() == "centroid trail"][0]
        assert to_rgba(trail.get_color()) == to_rgba(look[a]["color"])
        target = [c for c in ax.collections if c.get_label().startswith("target")][0]
        assert to_rgba(target.get_facecolor()[0]) == to_rgba(style.TARGET["color"])


def test_frame_figure_refuses_a_frame_out_of_range(recorded):
    with pytest.raises(ConfigError, match=r"^frame: must be an integer from -4 to 3"):
        frame_figure(recorded, 4)


def test_density_mode_below_the_threshold(recorded):
    fig = frame_figure(recorded, 1, density_nodes=10)
    for ax in fig.axes:
        assert len(ax.images) == 1
        counts = np.expm1(np.ma.filled(ax.images[0].get_array(), 0)).round()
        assert counts.sum() == 50  # every node in the view lands in one bin
    assert "density" in fig.texts[0].get_text()


def test_density_mode_for_ten_thousand_nodes():
    ds = diffswarm.simulate(_cfg(1, **{"network.nodes": 10**4, "simulation.algorithms": ["atc"]}), runs=1, iterations=2)
    fig = frame_figure(ds, 1)
    assert len(fig.axes[0].images) == 1
    assert np.expm1(np.ma.filled(fig.axes[0].images[0].get_array(), 0)).round().sum() == 10**4


# ---------------------------------------------------------------- writers


def test_gif_has_every_frame_at_the_size_and_rate_asked(recorded, tmp_path):
    out = diffswarm.animate(recorded, tmp_path / "s.gif", fps=5, dpi=40)
    assert out == tmp_path / "s.gif"
    with Image.open(out) as im:
        assert im.n_frames == 4
        assert im.size == _size(2, 40)
        assert im.info["duration"] == 200  # ms per frame at 5 fps
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.gif"]  # no temporary file left


def test_gif_from_a_results_file(results, tmp_path):
    out = diffswarm.animate(str(results), tmp_path / "s.gif", dpi=30)
    with Image.open(out) as im:
        assert im.n_frames == 4 and im.size == _size(2, 30) and im.info["duration"] == 100


def test_mp4_has_every_frame(recorded, tmp_path):
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    out = diffswarm.animate(recorded, tmp_path / "s.mp4", fps=4, dpi=40)
    assert out.suffix == ".mp4"
    n, secs = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert n == 4 and secs == pytest.approx(1.0, abs=0.05)


def test_mp4_without_imageio_ffmpeg_writes_a_gif_and_says_so(recorded, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # `import imageio_ffmpeg` raises ImportError
    out = diffswarm.animate(recorded, tmp_path / "s.mp4", dpi=30)
    assert out == tmp_path / "s.gif" and not (tmp_path / "s.mp4").exists()
    with Image.open(out) as im:
        assert im.n_frames == 4
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "imageio-ffmpeg" in err[0] and "s.gif" in err[0]


def test_mp4_fallback_still_refuses_to_overwrite_the_gif(recorded, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    (tmp_path / "s.gif").write_bytes(b"keep")
    with pytest.raises(OutputExistsError):
        diffswarm.animate(recorded, tmp_path / "s.mp4", dpi=30)
    assert (tmp_path / "s.gif").read_bytes() == b"keep"


def test_existing_output_needs_force(recorded, tmp_path):
    out = tmp_path / "s.gif"
    out.write_bytes(b"keep")
    with pytest.raises(OutputExistsError, match="pass --force"):
        diffswarm.animate(recorded, out, dpi=30)
    assert out.read_bytes() == b"keep"
    diffswarm.animate(recorded, out, dpi=30, force=True)
    with Image.open(out) as im:
        assert im.n_frames == 4


# ---------------------------------------------------------------- refusals


def test_refuses_a_file_without_frames(tmp_path):
    path = tmp_path / "r.nc"
    diffswarm.save_results(diffswarm.simulate(presets.paper(), runs=1, iterations=3), path)
    with pytest.raises(ConfigError, match=r"^simulation\.record_every: .* has no recorded frames"):
        diffswarm.animate(path, tmp_path / "s.gif")
    assert not (tmp_path / "s.gif").exists()


@pytest.mark.parametrize("run", [1, -1, 2.0, True])
def test_refuses_a_run_that_was_not_recorded(recorded, tmp_path, run):
    with pytest.raises(ConfigError, match=r"^run: must be"):
        diffswarm.animate(recorded, tmp_path / "s.gif", run=run)


@pytest.mark.parametrize("fps", [0, -1, float("nan"), float("inf"), 101, "10", True])
def test_refuses_a_bad_fps(recorded, tmp_path, fps):
    with pytest.raises(ConfigError, match=r"^fps: must be a number > 0 and <= 100"):
        diffswarm.animate(recorded, tmp_path / "s.gif", fps=fps)


@pytest.mark.parametrize("name", ["s.png", "s", "s.gif.txt"])
def test_refuses_an_unknown_format(recorded, tmp_path, name):
    with pytest.raises(ConfigError, match=r"^out: must end in \.gif or \.mp4"):
        diffswarm.animate(recorded, tmp_path / name)


def test_refuses_files_that_are_not_results(tmp_path):
    text = tmp_path / "notes.nc"
    text.write_text("not NetCDF\n")
    with pytest.raises(ConfigError, match=r"^results: .* is not a diffswarm results file"):
        diffswarm.animate(text, tmp_path / "s.gif")
    other = tmp_path / "other.nc"
    xr.Dataset({"a": ("x", np.arange(3.0))}).to_netcdf(other, engine="scipy")
    with pytest.raises(ConfigError, match=r"^results: .* is not a mobile results file"):
        diffswarm.animate(other, tmp_path / "s.gif")
    with pytest.raises(ConfigError, match=r"^results: no results file at"):
        diffswarm.animate(tmp_path / "missing.nc", tmp_path / "s.gif")


def test_refuses_a_batch_of_several_points(tmp_path):
    cfg = _cfg(2, **{"simulation.algorithms": ["atc"]})
    ds = diffswarm.simulate_batch([cfg, cfg.replace(**{"diffusion.mu": 0.3})], runs=1, iterations=4)
    with pytest.raises(ConfigError, match=r"holds 2 points"):
        frames(ds)
    assert frames(ds.isel(point=[1])).sizes["frame"] == 2


def test_no_pyplot_and_no_backend_chosen_at_import_or_drawing(recorded, tmp_path):
    path = tmp_path / "r.nc"
    diffswarm.save_results(recorded, path)
    code = ("import sys, matplotlib, diffswarm\n"
            "from diffswarm.animate import frame_figure\n"
            f"frame_figure({str(path)!r}, 0)\n"
            "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot imported'\n"
            "assert matplotlib.rcParams._get_backend_or_none() is None, 'a backend was chosen'\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr


# ---------------------------------------------------------------- the command line


def test_cli_writes_the_gif(results, tmp_path, capsys):
    out = tmp_path / "swarm.gif"
    assert main(["animate", str(results), "--out", str(out), "--fps", "4"]) == 0
    assert f"wrote {out}" in capsys.readouterr().err
    with Image.open(out) as im:
        assert im.n_frames == 4 and im.info["duration"] == 250
    assert main(["animate", str(results), "--out", str(out), "--quiet", "--force"]) == 0
    assert capsys.readouterr().err == ""


def test_cli_errors_are_one_line_and_exit_2(results, tmp_path, capsys):
    out = tmp_path / "swarm.gif"
    plain = tmp_path / "plain.nc"
    diffswarm.save_results(diffswarm.simulate(presets.paper(), runs=1, iterations=3), plain)
    text = tmp_path / "text.nc"
    text.write_text("hello\n")
    cases = [
        ([str(plain), "--out", str(out)], "simulation.record_every"),
        ([str(results), "--out", str(out), "--run", "3"], "--run: must be 0"),
        ([str(results), "--out", str(out), "--fps", "0"], "--fps: must be a number > 0"),
        ([str(results), "--out", str(tmp_path / "s.avi")], "--out: must end in .gif or .mp4"),
        ([str(text), "--out", str(out)], "is not a diffswarm results file"),
    ]
    for argv, needle in cases:
        assert main(["animate", *argv, "--quiet"]) == 2, argv
        assert needle in _one_line_err(capsys), argv
        assert not out.exists()
    out.write_bytes(b"keep")
    assert main(["animate", str(results), "--out", str(out), "--quiet"]) == 2
    assert "pass --force" in _one_line_err(capsys)
    assert out.read_bytes() == b"keep"
