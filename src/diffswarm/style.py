"""One style for every output that draws algorithms: the figures, the animation and the explorer.

Each algorithm has a colour (hex, so matplotlib and Bokeh draw the same one), a marker and a
display name; names the table does not know get a colour and a marker no other drawn name uses.
The symbols of axis labels are mathtext (:data:`SYMBOLS`), and a level in dB states its
reference (:func:`db`).
"""

from __future__ import annotations

from .algorithms import ALGORITHMS
from .core.units import SYMBOLS as _VARIABLES
from .core.units import db_reference

#: {algorithm: {"color": hex, "marker": matplotlib marker}} of the built-in algorithms
STYLE = {"atc": dict(color="#1f77b4", marker="*"), "proposed": dict(color="#d62728", marker="o"),
         "vss": dict(color="#2ca02c", marker="^"), "selective": dict(color="#9467bd", marker="s"),
         "noncooperative": dict(color="#7f7f7f", marker="x"), "atc-adaptive": dict(color="#ff7f0e", marker="D"),
         "atc-median": dict(color="#8c564b", marker="v"), "atc-trimmed": dict(color="#bcbd22", marker="P"),
         "cta": dict(color="#17becf", marker="<"), "centralized": dict(color="#000000", marker=">"),
         "kwong-johnston": dict(color="#e377c2", marker="h"),
         # the field's baselines (issue 19)
         "consensus": dict(color="#393b79", marker="d"), "atc-nlms": dict(color="#98df8a", marker="p"),
         "incremental": dict(color="#c49c94", marker="H"), "atc-rls": dict(color="#ff9896", marker="8"),
         "atc-za": dict(color="#c5b0d5", marker="X"), "atc-rza": dict(color="#dbdb8d", marker="1"),
         "multitask": dict(color="#9edae5", marker="2"), "clustering": dict(color="#f7b6d2", marker="3")}
#: colours for names STYLE does not know (matplotlib's tab10, in order)
SPARE_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
                "#bcbd22", "#17becf")
#: markers for names STYLE does not know
SPARE_MARKERS = ("4", "|", "_", "+", "$a$", "$b$", "$c$", "$e$", "$f$", "$g$")
#: the target (and its trail) in every drawing
TARGET = dict(color="#000000", marker="s")
#: a swarm's centroid at a snapshot iteration (the paths panel of Fig. 3)
SNAPSHOT = dict(color="#000000", marker=".")  # no algorithm has "."
#: opacity of a band of +-2 standard errors (its legend swatch has the same)
BAND_ALPHA = 0.2
#: mathtext of the symbols in axis labels, titles and legends (docs/model.md's notation)
SYMBOLS = {"x1": r"$x_1$", "x2": r"$x_2$", "mu": r"$\mu$", "target": r"$w^\circ(i)$", "target_start": r"$w^\circ$",
           # the variables' own symbols, from the one table of the results' variables
           "mu_bar": _VARIABLES["step_size"][1], "neighbors": _VARIABLES["neighbors"][1],
           "centroid_distance": _VARIABLES["centroid_distance"][1]}
#: the axis labels of a position in the plane, in every drawing of the swarm
POSITION = tuple(f"{SYMBOLS[k]} (distance units)" for k in ("x1", "x2"))


def label(name) -> str:
    """The display name of an algorithm (its registered label, else the name itself).

    Parameters
    ----------
    name : str
        A registered algorithm's name, or any other curve name.

    Returns
    -------
    str
        The label drawn in legends and titles.
    """
    name = str(name)
    return ALGORITHMS[name].label if name in ALGORITHMS else name


def styles(names) -> dict:
    """The colour and marker of each name, distinct within ``names``.

    Parameters
    ----------
    names : iterable of str
        The algorithms (or other curves) drawn together, in drawing order.

    Returns
    -------
    dict
        {name: {"color": hex, "marker": str}}: STYLE's entry, and for any other name a spare colour
        and a marker that no known name of ``names`` uses (the colours repeat after ten such names).
    """
    names = [str(n) for n in names]
    known = [STYLE[n] for n in names if n in STYLE]
    markers = iter([m for m in SPARE_MARKERS if m not in {k["marker"] for k in known}])
    colours = [c for c in SPARE_COLORS if c not in {k["color"] for k in known}] or list(SPARE_COLORS)
    out, spare = {}, 0
    for n in names:
        if n in STYLE:
            out[n] = dict(STYLE[n])
        else:  # the next colour and marker that no known name of ``names`` has
            # when the spare markers run out they repeat, never SNAPSHOT's "."
            out[n] = dict(color=colours[spare % len(colours)], marker=next(markers, SPARE_MARKERS[spare % len(SPARE_MARKERS)]))
            spare += 1
    return out


def db(units: str) -> str:
    """The unit of a level in dB of a quantity in ``units``: "dB re 1" and the unit.

    Parameters
    ----------
    units : str
        The quantity's units as :mod:`diffswarm.core.units` writes them ("distance unit^2", "1").

    Returns
    -------
    str
        E.g. "dB re 1 distance unit²" (``diffswarm.core.units.db_reference``), or "dB re 1" for
        a dimensionless one.
    """
    return db_reference(units)
