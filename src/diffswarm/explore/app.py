"""The explorer's page: widgets -> config -> ``simulate`` -> Bokeh plots (needs Panel and Bokeh).

One :class:`Explorer` per browser session. Every change of a widget rebuilds the config from the
chosen preset with ``preset().replace(...)``, reruns ``diffswarm.simulate`` and updates the plots in
place; a ConfigError (or any other DiffswarmError) is shown in the page and the last good plots stay.
Every algorithm has the colour, marker and name of :mod:`diffswarm.style` (the figures' and the
animation's), and every legend sits below its plot, outside the area where the curves are drawn.
"""

from __future__ import annotations

import math
import time

import numpy as np
import panel as pn
from bokeh.models import ColumnDataSource, Legend, LegendItem, Range1d, Span
from bokeh.plotting import figure

from .. import simulate, style
from ..algorithms import ALGORITHMS
from ..core.units import DIST2 as MSD_UNITS
from ..core.units import db_reference
from ..errors import ConfigError, DiffswarmError, SimulationDiverged
from ..plots import task_color
from ..scenario.presets import PRESETS

#: The mobile presets in 2-D (the swarm panels draw the plane; paper-3d would need a projection).
MOBILE_PRESETS = ("paper", "pursuit", "pursuit-evasive", "faults", "attack", "tu-sayed", "split")
MOBILE_ALGORITHMS = tuple(name for name, a in ALGORITHMS.items() if "mobile" in a.networks)
TRAJECTORIES = ("static", "constant_velocity", "circle", "random_walk", "evasive")

# The explorer reruns on every change, so it keeps to sizes that answer within seconds; larger
# problems belong to `diffswarm run`.
LIMITS = {"network.nodes": 2000, "simulation.runs": 100, "simulation.iterations": 5000}
MAX_FRAMES = 500
DEFAULT_RUNS, MAX_DEFAULT_ITERATIONS, DEFAULT_EVERY = 10, 600, 5

# (config field, label, widget kind); the order is the sidebar's.
FIELDS = {
    "Network": [("network.nodes", "N (nodes)", "int"), ("neighbors.radius", "R (radius)", "float"),
                ("neighbors.n_nn", "n_nn (nearest)", "int"), ("sensing.kappa", "kappa (noise)", "float")],
    "Step size": [("diffusion.mu", "mu (fixed step)", "float"), ("stepsize.mu0", "mu0", "float"),
                  ("stepsize.mu_min", "mu_min", "float"), ("stepsize.mu_max", "mu_max", "float"),
                  ("stepsize.alpha", "alpha", "float"), ("stepsize.beta", "beta", "float"),
                  ("stepsize.gamma", "gamma", "float"), ("stepsize.s", "s (far threshold)", "float"),
                  ("stepsize.far_test", "far test", ("estimate", "range"))],
    "Motion": [("motion.xi1", "xi1 (pull)", "float"), ("motion.xi2", "xi2 (velocity)", "float"),
               ("motion.xi3", "xi3 (spacing)", "float")],
    "Target": [("target.trajectory", "trajectory", TRAJECTORIES), ("target.x", "x0", "float"),
               ("target.y", "y0", "float"), ("target.vx", "vx (constant_velocity)", "float"),
               ("target.vy", "vy (constant_velocity)", "float"), ("target.radius", "radius (circle)", "float"),
               ("target.angular_speed", "angular speed (circle)", "float"),
               ("target.speed", "speed (evasive)", "float"), ("target.max_turn", "max turn (evasive)", "float"),
               ("target.q2", "q2 (random_walk)", "float")],
    "Simulation": [("simulation.runs", "runs", "int"), ("simulation.iterations", "iterations", "int"),
                   ("explore.every", "snapshot every k iterations", "int"), ("simulation.seed", "seed", "int")],
}


#: matplotlib marker (diffswarm.style) -> (Bokeh marker, angle in radians)
BOKEH_MARKERS = {"o": ("circle", 0.0), "*": ("star", 0.0), "^": ("triangle", 0.0), "v": ("inverted_triangle", 0.0),
                 "<": ("triangle", math.pi / 2), ">": ("triangle", -math.pi / 2), "s": ("square", 0.0),
                 "x": ("x", 0.0), "X": ("x", 0.0), "D": ("diamond", 0.0), "d": ("diamond", 0.0), "P": ("plus", 0.0),
                 "h": ("hex", 0.0), "H": ("hex", 0.0), "p": ("hex_dot", 0.0), "8": ("circle_dot", 0.0),
                 "1": ("y", 0.0), "2": ("y", math.pi), "3": ("y", math.pi / 2), "4": ("y", -math.pi / 2),
                 "|": ("dash", math.pi / 2), ".": ("dot", 0.0)}


def bokeh_marker(marker: str) -> tuple:
    """(Bokeh marker name, angle) drawing a :mod:`diffswarm.style` (matplotlib) marker.

    Parameters
    ----------
    marker : str
        A matplotlib marker of :data:`diffswarm.style.STYLE` or its spares.

    Returns
    -------
    tuple
        ``(name, angle in radians)``; a circle for a marker the table lacks.
    """
    return BOKEH_MARKERS.get(marker, ("circle", 0.0))


def _legend_below(fig, items) -> Legend:
    """A legend under the plot area, so it covers no curve; hiding a curve by clicking its entry."""
    legend = Legend(items=items, orientation="horizontal", nrows=2 if len(items) > 2 else 1, click_policy="hide",
                    label_text_font_size="8pt", glyph_width=18, spacing=6, padding=2, margin=2,
                    name=f"legend-{fig.name}")
    fig.add_layout(legend, "below")
    return legend


def configure_offline() -> None:
    """Serve Bokeh's and Panel's JavaScript and CSS from this server (never a CDN)."""
    import bokeh.settings

    pn.config.inline = False  # the page fetches them from this server's /static routes
    bokeh.settings.settings.resources.set_value("server")


def warm_up() -> float:
    """Run every mobile algorithm and each preset once on a tiny problem, so that numba's kernels are
    compiled (or loaded from its cache) before the first page asks for a run. Returns seconds.

    Returns
    -------
    float
        Wall time in seconds.
    """
    t0 = time.perf_counter()
    tiny = {"network.nodes": 12, "simulation.runs": 1, "simulation.iterations": 3, "simulation.snapshots": [0, 2]}
    simulate(PRESETS["paper"]().replace(**tiny, **{"simulation.algorithms": list(MOBILE_ALGORITHMS)}))
    for name in MOBILE_PRESETS:
        simulate(PRESETS[name]().replace(**tiny))
    return time.perf_counter() - t0


def _value(cfg, key):
    """The widget's value of ``key`` in config ``cfg`` (target.x/y/vx/vy are vector coordinates)."""
    sec, _, name = key.partition(".")
    if key == "explore.every":
        return DEFAULT_EVERY
    if sec == "target" and name in ("x", "y", "vx", "vy"):
        vec = cfg.target.position if name in ("x", "y") else (cfg.target.velocity or (0.0, 0.0))
        return float(vec[0 if name in ("x", "vx") else 1])
    return getattr(getattr(cfg, sec), name)


def _widget(key, label, kind):
    css = ["ds-" + key.replace(".", "-").replace("_", "-")]  # a stable hook for tests and styling
    if kind == "int":
        return pn.widgets.IntInput(label=label, width=130, css_classes=css)
    if kind == "float":
        return pn.widgets.FloatInput(label=label, width=130, css_classes=css)
    return pn.widgets.Select(label=label, options=list(kind), width=130, css_classes=css)


class Explorer:
    """The state of one session: the widgets, the last Dataset and the Bokeh plots.

    ``changes()`` reads the widgets into config overrides, ``config()`` applies them to the
    preset, ``rerun()`` simulates and updates the plots (or shows the error), ``show_frame(f)``
    draws snapshot f. ``runs_done`` counts the successful reruns, ``seconds`` is the last one's
    simulation time."""

    def __init__(self, preset: str = "paper"):
        if preset not in MOBILE_PRESETS:
            raise ConfigError("preset", f"the explorer runs the 2-D mobile presets {', '.join(MOBILE_PRESETS)}; got {preset!r}")
        self.ds = None
        self.runs_done = 0
        self.seconds = math.nan
        self._loading = False
        self._signature = None
        self.preset = pn.widgets.Select(label="preset", options=list(MOBILE_PRESETS), value=preset, width=280,
                                        css_classes=["ds-preset"])
        self.algorithms = pn.widgets.MultiChoice(label="algorithms", options=list(MOBILE_ALGORITHMS), width=280,
                                                 css_classes=["ds-algorithms"])
        self.widgets = {key: _widget(key, label, kind) for group in FIELDS.values() for key, label, kind in group}
        self.follow = pn.widgets.Checkbox(label="follow the swarm", value=False, css_classes=["ds-follow"])
        self.player = pn.widgets.Player(label="snapshot", start=0, end=1, value=0, interval=120, loop_policy="loop",
                                        width=420, css_classes=["ds-player"], show_value=False,
                                        show_loop_controls=False)
        self.frame_label = pn.pane.Markdown("", css_classes=["ds-frame"], margin=(14, 10))
        self.status = pn.pane.Markdown("", css_classes=["ds-status"], sizing_mode="stretch_width")
        self.error = pn.pane.Alert("", alert_type="danger", visible=False, css_classes=["ds-error"],
                                   sizing_mode="stretch_width")
        self.swarm_row = pn.Row(sizing_mode="stretch_width")
        self.curve_row = pn.Row(sizing_mode="stretch_width")

        self.preset.param.watch(lambda e: self.load_preset(e.new), "value")
        for w in (self.algorithms, *self.widgets.values()):
            w.param.watch(lambda e: self.rerun(), "value")
        self.player.param.watch(lambda e: self.show_frame(e.new), "value")
        self.follow.param.watch(lambda e: self.show_frame(self.player.value), "value")

        groups = [pn.Card(pn.GridBox(*[self.widgets[k] for k, _, _ in group], ncols=2), title=title,
                          collapsed=title in ("Step size", "Target"), width=300)
                  for title, group in FIELDS.items()]
        sidebar = pn.Column(pn.pane.Markdown("## diffswarm explorer"), self.preset, self.algorithms, *groups, width=310)
        main = pn.Column(self.status, self.error, pn.Row(self.player, self.frame_label, self.follow), self.swarm_row,
                         self.curve_row, sizing_mode="stretch_width")
        self.layout = pn.Row(sidebar, main, sizing_mode="stretch_width")
        self.layout.explorer = self
        self.load_preset(preset)

    # -- config ----------------------------------------------------------------------------
    def load_preset(self, name: str) -> None:
        """Set every widget to preset ``name``'s values (but 10 runs and at most 600 iterations) and rerun once.

        Parameters
        ----------
        name : str
            A 2-D mobile preset (:data:`MOBILE_PRESETS`).
        """
        cfg = PRESETS[name]()
        self._loading = True
        try:
            self.algorithms.value = list(cfg.simulation.algorithms)
            for key, w in self.widgets.items():
                w.value = _value(cfg, key)
            self.widgets["simulation.runs"].value = DEFAULT_RUNS
            self.widgets["simulation.iterations"].value = min(cfg.simulation.iterations, MAX_DEFAULT_ITERATIONS)
        finally:
            self._loading = False
        self.rerun()

    def changes(self) -> dict:
        """The widgets as config overrides ``{"section.field": value}``, snapshots included.

        Returns
        -------
        dict
            {config path: value}, with ``target.position``, ``target.velocity``,
            ``simulation.algorithms`` and ``simulation.snapshots``.
        """
        v = {key: w.value for key, w in self.widgets.items()}
        out = {key: val for key, val in v.items() if key.partition(".")[0] != "explore"
               and key not in ("target.x", "target.y", "target.vx", "target.vy")}
        out["target.position"] = [v["target.x"], v["target.y"]]
        out["target.velocity"] = [v["target.vx"], v["target.vy"]]
        out["simulation.algorithms"] = list(self.algorithms.value)
        for key, top in LIMITS.items():
            if isinstance(v[key], int) and v[key] > top:
                raise ConfigError(key, f"the explorer runs up to {top}, got {v[key]} (use `diffswarm run` for more)")
        every, its = v["explore.every"], v["simulation.iterations"]
        if not isinstance(every, int) or every < 1:
            raise ConfigError("snapshot every", f"must be an integer >= 1, got {every!r}")
        if isinstance(its, int) and its >= 1:
            if its / every > MAX_FRAMES:
                raise ConfigError("snapshot every", f"gives {math.ceil(its / every)} frames; at most {MAX_FRAMES} "
                                  f"(use k >= {math.ceil(its / MAX_FRAMES)})")
            out["simulation.snapshots"] = sorted({*range(0, its, every), its - 1})
        return out

    def config(self):
        """The chosen preset with the widgets' values (raises ConfigError for a bad value).

        Returns
        -------
        Config
            The scenario the next rerun simulates.
        """
        return PRESETS[self.preset.value]().replace(**self.changes())

    # -- running ---------------------------------------------------------------------------
    def rerun(self) -> bool:
        """Simulate the widgets' config and redraw; on a DiffswarmError show it and keep the plots.
        Returns whether it ran.

        Returns
        -------
        bool
            True when it simulated and redrew.
        """
        if self._loading:
            return False
        try:
            cfg = self.config()
            t0 = time.perf_counter()
            ds = simulate(cfg, keep_runs=False)
            self.seconds = time.perf_counter() - t0
        except DiffswarmError as exc:
            self.error.object = f"**{'Diverged' if isinstance(exc, SimulationDiverged) else 'Not run'}.** {exc}"
            self.error.visible = True
            return False
        self.error.visible = False
        self.ds, self.cfg = ds, cfg
        self.runs_done += 1
        self._draw()
        return True

    def _status(self) -> str:
        ds, cfg = self.ds, self.cfg
        final = ", ".join(f"{style.label(a)} {float(ds.msd_db.sel(algorithm=a)[-1]):.1f} dB" for a in ds.algorithm.values)
        text = (f"**Run {self.runs_done}** ({self.preset.value}): N = {cfg.network.nodes}, "
                f"{len(ds.algorithm)} algorithm(s), {cfg.simulation.runs} runs x {cfg.simulation.iterations} "
                f"iterations, simulated in {self.seconds:.2f} s. Final MSD: {final}.")
        if "purity_final" in ds:  # several targets: the nodes are coloured by the target each measures
            purity = ", ".join(f"{style.label(a)} {float(ds.purity_final.sel(algorithm=a)):.3f} "
                               f"({float(ds.split_fraction.sel(algorithm=a)):.0%} of runs end split)" for a in ds.algorithm.values)
            text += f" {ds.sizes['task']} targets, nodes coloured by target; cluster purity: {purity}."
        return text

    def _draw(self) -> None:
        algs = [str(a) for a in self.ds.algorithm.values]
        signature = (tuple(algs), "node_task" in self.ds)
        if signature != self._signature:
            self._build(algs)
            self._signature = signature
        ds = self.ds
        its = ds.iteration.values
        for a in algs:
            for var, src in self._curves[a].items():
                src.data = {"i": its, "y": ds[var].sel(algorithm=a).values}
            tp = _target_paths(ds, a)
            self._paths[a].data = {"x": tp[:, 0], "y": tp[:, 1]}
        self._extent = self._bounds()
        end, frame = max(len(ds.snapshot) - 1, 1), self.player.value
        self.status.object = self._status()
        if end != self.player.end:
            # the browser's slider takes a new end only with a new value: step off and back
            self.player.end = end
            self.player.value = 1 if frame == 0 else 0
            self.player.value = min(frame, end)  # its watcher redraws the frame
        else:
            self.show_frame(frame)

    def _bounds(self):
        """One square view holding every snapshot and the target's path, over all algorithms."""
        pos = self.ds.positions.values[..., :2].reshape(-1, 2)
        tp = self.ds.targets_path if "targets_path" in self.ds else self.ds.target_path
        tp = tp.values[..., :2].reshape(-1, 2)
        pts = np.vstack([pos[np.isfinite(pos).all(1)], tp[np.isfinite(tp).all(1)]])
        lo, hi = pts.min(0), pts.max(0)
        c, half = (lo + hi) / 2, max((hi - lo).max() / 2 * 1.05, 5.0)
        return c, half

    def _build(self, algs) -> None:
        """New figures for this list of algorithms (a change of the list). With several targets the
        nodes are coloured by task (the target each measures, the split figure's colours), every
        target is drawn, and a cluster-purity plot joins the curves."""
        looks = style.styles(algs)
        tasks = "node_task" in self.ds
        target = style.TARGET["color"]
        tmarker, tangle = bokeh_marker(style.TARGET["marker"])
        self._nodes, self._targets, self._trails, self._paths, self._curves, self._figs = {}, {}, {}, {}, {}, {}
        swarm = []
        for a in algs:
            colour = looks[a]["color"]
            marker, angle = bokeh_marker(looks[a]["marker"])
            fig = figure(title=style.label(a), width=330, height=390, match_aspect=True,
                         x_range=Range1d(0, 1), y_range=Range1d(0, 1), tools="pan,wheel_zoom,reset",
                         name=f"swarm-{a}", x_axis_label="x₁ (distance units)", y_axis_label="x₂ (distance units)")
            fig.title.text_color = colour
            self._paths[a] = ColumnDataSource({"x": [], "y": []})
            self._trails[a] = ColumnDataSource({"x": [], "y": []})
            self._nodes[a] = ColumnDataSource({"x": [], "y": [], "color": []} if tasks else {"x": [], "y": []})
            self._targets[a] = ColumnDataSource({"x": [], "y": []})
            drawn = [("target path", fig.line("x", "y", source=self._paths[a], color=target, alpha=0.35, line_dash="dashed",
                                              name=f"path-{a}")),
                     ("centroid trail", fig.line("x", "y", source=self._trails[a], color=colour, alpha=0.5,
                                                 name=f"trail-{a}")),
                     ("nodes, coloured by target" if tasks else "nodes",
                      fig.scatter("x", "y", source=self._nodes[a], size=6, color="color" if tasks else colour, marker=marker,
                                  angle=angle, name=f"nodes-{a}")),
                     ("targets" if tasks else "target",
                      fig.scatter("x", "y", source=self._targets[a], size=12, marker=tmarker, angle=tangle,
                                  color=target, name=f"target-{a}"))]
            _legend_below(fig, [LegendItem(label=text, renderers=[r]) for text, r in drawn])
            fig.toolbar.logo = None
            self._figs[a] = fig
            swarm.append(pn.pane.Bokeh(fig))
        self._spans = []
        curves = []
        plots = [("msd_db", f"network MSD ({db_reference(MSD_UNITS)})"), ("step_size", "mean step size"),
                 ("neighbors", "neighbours combined (node)")]
        if tasks:
            plots.append(("purity", "cluster purity (fraction)"))
        for var, title in plots:
            fig = figure(title=title, width=330, height=300, tools="pan,wheel_zoom,reset", name=f"curve-{var}",
                         x_axis_label="iteration i", y_axis_label=title)
            items = []
            for a in algs:
                src = self._curves.setdefault(a, {})[var] = ColumnDataSource({"i": [], "y": []})
                r = fig.line("i", "y", source=src, color=looks[a]["color"], line_width=2, name=f"{var}-{a}")
                items.append(LegendItem(label=style.label(a), renderers=[r]))
            _legend_below(fig, items)
            fig.toolbar.logo = None
            span = Span(location=0, dimension="height", line_color="gray", line_dash="dotted")
            fig.add_layout(span)
            self._spans.append(span)
            curves.append(pn.pane.Bokeh(fig))
        self.swarm_row.objects = swarm
        self.curve_row.objects = curves

    def show_frame(self, f: int) -> None:
        """Draw snapshot number f: every algorithm's nodes, the target and the centroid's trail.

        Parameters
        ----------
        f : int
            Snapshot index, clipped to the recorded ones.
        """
        if self.ds is None:
            return
        ds = self.ds
        f = int(min(max(f, 0), len(ds.snapshot) - 1))
        i = int(ds.snapshot.values[f])
        (c, half), follow = self._extent, self.follow.value
        for a in self._figs:
            pos = ds.positions.sel(algorithm=a).values[f]
            tgt = (ds.targets_path.sel(algorithm=a).values[i] if "targets_path" in ds
                   else ds.target_path.sel(algorithm=a).values[i][None])
            trail = ds.centroid_path.sel(algorithm=a).values[: i + 1]
            nodes = {"x": pos[:, 0], "y": pos[:, 1]}
            if "node_task" in ds:
                nodes["color"] = [task_color(t) for t in ds.node_task.values]
            self._nodes[a].data = nodes
            self._targets[a].data = {"x": tgt[:, 0], "y": tgt[:, 1]}
            self._trails[a].data = {"x": trail[:, 0], "y": trail[:, 1]}
            fig = self._figs[a]
            ok = pos[np.isfinite(pos).all(1)]
            if follow and len(ok):  # a window round the swarm
                cc = (ok.min(0) + ok.max(0)) / 2
                h = max((ok.max(0) - ok.min(0)).max() / 2 * 1.2, 15.0)
            else:
                cc, h = c, half
            fig.x_range.start, fig.x_range.end = cc[0] - h, cc[0] + h
            fig.y_range.start, fig.y_range.end = cc[1] - h, cc[1] + h
        for span in self._spans:
            span.location = i
        self.frame_label.object = f"i = {i}"


def _target_paths(ds, algorithm) -> np.ndarray:
    """(points, M) the path of the target, or of every target one after the other with a NaN row
    between them (a Bokeh line breaks there), of the first run of ``algorithm``."""
    if "targets_path" not in ds:
        return ds.target_path.sel(algorithm=algorithm).values
    tp = ds.targets_path.sel(algorithm=algorithm).values  # (iteration, task, dim)
    gap = np.full((1, tp.shape[2]), np.nan)
    return np.concatenate([part for t in range(tp.shape[1]) for part in (tp[:, t], gap)][:-1])
