"""What every variable and coordinate of a diffswarm Dataset is, and in which units.

The model is dimensionless (model.md): positions are in a *distance unit*, time t = i dt in a
*time unit*, and a static network's w° and data carry no unit at all ("1"). One table,
:data:`DESCRIPTIONS`, gives each name its short ``long_name`` and its ``units``; derived names
follow suffix rules (``X_se``: the standard error of X, same units; ``X_db``: X in dB; ``X_run``:
X per run). :func:`describe` writes both attributes on every variable and coordinate of a
Dataset; :func:`undescribed` lists the names the table does not know (the tests require none).
"""

from __future__ import annotations

import dataclasses

import xarray as xr

DIST = "distance unit"
DIST2 = "distance unit^2"
SPEED = "distance unit per time unit"
SPEED2 = "(distance unit per time unit)^2"
TIME = "time unit"
ONE = "1"  # dimensionless, CF convention
LABEL = "label"  # a name (algorithm, choice), not a quantity
ITER = "iteration"

#: name -> (long_name, units) on mobile networks; :data:`STATIC` overrides where static units differ
DESCRIPTIONS = {
    # coordinates
    "point": ("scenario point", ONE),
    "algorithm": ("algorithm", LABEL),
    "iteration": ("iteration i", ITER),
    "run": ("Monte Carlo run j", "run"),
    "snapshot": ("snapshot iteration", ITER),
    "dim": ("coordinate of space", ONE),
    "node": ("node k", "node"),
    "node_l": ("node l (sender)", "node"),
    "node_k": ("node k (receiver)", "node"),
    "tap": ("entry of w", ONE),
    "at": ("iteration of msd_at", ITER),
    "mu": ("step size mu", ONE),
    "mu_grid": ("step size mu (theory grid)", ONE),
    # curves (run means over iterations)
    "msd": ("network MSD", DIST2),
    "step_size": ("mean step size", ONE),
    "neighbors": ("mean neighbours combined", "node"),
    "messages": ("scalars sent per iteration", "scalars per iteration"),
    "centroid_distance": ("centroid distance to target", DIST),
    "centroid_speed": ("centroid speed", SPEED),
    "mean_speed": ("mean node speed", SPEED),
    "min_separation": ("smallest neighbour separation", DIST),
    "velocity_mse": ("velocity estimate MSE", SPEED2),
    "disagreement": ("velocity disagreement", SPEED2),
    "lag": ("tracking lag", TIME),
    "live_fraction": ("fraction of nodes alive", ONE),
    "component": ("largest connected component", ONE),
    # capture and tracking
    "capture": ("capture iteration", ITER),
    "captured": ("fraction of runs that capture", ONE),
    "capture_mean": ("mean capture iteration", ITER),
    "distance_after_capture": ("centroid distance after capture", DIST),
    "distance_after_capture_mean": ("mean centroid distance after capture", DIST),
    "tracking_lag": ("tracking lag after capture", TIME),
    "tracking_lag_mean": ("mean tracking lag after capture", TIME),
    # states and paths of the first run
    "positions": ("node positions x_k", DIST),
    "velocities": ("node velocities v_k", SPEED),
    "target": ("target start w°(-1)", DIST),
    "target_path": ("target w°(i)", DIST),
    "centroid_path": ("swarm centroid", DIST),
    "frame_positions": ("node positions x_k at the frames", DIST),
    "frame_velocities": ("node velocities v_k at the frames", SPEED),
    "frame_iteration": ("iteration of the frame", ITER),
    "frame": ("frame", ONE),
    # static networks and studies
    "msd_theory": ("network MSD, exact theory", DIST2),
    "msd_steady": ("steady-state MSD", DIST2),
    "msd_steady_theory": ("steady-state MSD, exact theory", DIST2),
    "msd_steady_first_order": ("steady-state MSD, small-mu theory", DIST2),
    "msd_steady_lyapunov": ("steady-state MSD, Lyapunov theory", DIST2),
    "msd_theory_grid": ("steady-state MSD, theory on the grid", DIST2),
    "msd_opt": ("smallest tracking MSD", DIST2),
    "mu_opt": ("optimal step size", ONE),
    "mu_edge": ("mean-square stability edge of mu", ONE),
    "msd_final": ("final MSD", DIST2),
    "msd_at": ("MSD at iteration", DIST2),
    "diverged": ("fraction of runs that diverged", ONE),
    "diverged_at": ("divergence iteration", ITER),
    "w_error": ("estimate error w° - w_k", DIST),
    "A": ("combination weights a_lk", ONE),
    "C": ("data-sharing weights c_lk", ONE),
    "adjacency": ("adjacency (1: linked)", ONE),
}

#: static networks estimate a dimensionless parameter vector w°
STATIC = {name: (long, ONE) for name, (long, units) in DESCRIPTIONS.items() if units in (DIST, DIST2)}

#: derived names: suffix -> (long_name from the base's, units from the base's)
#: the description table of each kind's results (the static one overrides where its units differ)
TABLES = {"mobile": DESCRIPTIONS, "static": {**DESCRIPTIONS, **STATIC}}

SUFFIXES = {
    "_se": (lambda long: f"standard error of {long}", lambda units: units),
    "_db": (lambda long: f"{long} in dB", lambda units: "dB"),
    "_run": (lambda long: f"{long}, per run", lambda units: units),
}


def lookup(name: str, kind: str = "mobile"):
    """(long_name, units) of a variable or coordinate of a ``kind`` ('mobile' or 'static')
    Dataset, from :data:`DESCRIPTIONS` and the suffix rules; None for a name the table lacks.

    Parameters
    ----------
    name : str
        Variable or coordinate name, possibly with suffixes (``msd_db``, ``msd_se``, ``msd_run``).
    kind : str, optional
        'mobile' or 'static'.

    Returns
    -------
    tuple of str or None
        ``(long_name, units)``, or None.
    """
    table = TABLES[kind]
    if name in table:
        return table[name]
    for suffix, (long_rule, units_rule) in SUFFIXES.items():
        if name.endswith(suffix) and (base := lookup(name[: -len(suffix)], kind)) is not None:
            return long_rule(base[0]), units_rule(base[1])
    return None


def describe(ds: xr.Dataset, kind: str = "mobile", extra: dict | None = None) -> xr.Dataset:
    """Set ``long_name`` and ``units`` on every variable and coordinate of ``ds`` that the table
    knows, in place, and return ``ds`` (``extra``: {name: (long_name, units)} for names only the
    caller knows, such as a study's swept fields). A different ``long_name`` already there moves
    to ``description``, so the formula it may give is kept. Names the table lacks are left as
    they are (:func:`undescribed` lists them).

    Parameters
    ----------
    ds : xarray.Dataset
        The Dataset, changed in place.
    kind : str, optional
        'mobile' or 'static'.
    extra : dict, optional
        name -> (long_name, units), used before the table.

    Returns
    -------
    xarray.Dataset
        ``ds`` itself.
    """
    if kind not in TABLES:
        raise ValueError(f"describe: kind must be one of {', '.join(map(repr, TABLES))}, got {kind!r}")
    extra = extra or {}
    for name, var in ds.variables.items():
        found = extra.get(name) or lookup(name, kind)
        if found is None:
            continue
        long_name, units = found
        old = var.attrs.get("long_name")
        if old and old != long_name and "description" not in var.attrs:
            var.attrs["description"] = old
        var.attrs["long_name"] = long_name
        var.attrs["units"] = units
    return ds


def undescribed(ds: xr.Dataset) -> list:
    """Names of the variables and coordinates of ``ds`` without a non-empty ``long_name`` and ``units``.

    Parameters
    ----------
    ds : xarray.Dataset
        The Dataset to check.

    Returns
    -------
    list of str
        Names lacking ``long_name`` or ``units``.
    """
    return [name for name, var in ds.variables.items()
            if not (isinstance(var.attrs.get("long_name"), str) and var.attrs["long_name"]
                    and isinstance(var.attrs.get("units"), str) and var.attrs["units"])]


# ----------------------------------------------------------------------------------------------
# config fields: the units of a study's swept coordinates

_ANGLE_RATE = "radian per time unit"
_PROB = "probability per iteration"
_SHARED = {  # fields of both scenarios with the same units
    **dict.fromkeys(("faults.nodes", "adversaries.nodes"), "node"),
    **dict.fromkeys(("faults.fail_at", "faults.recover_at", "adversaries.start_at"), ITER),
    **dict.fromkeys(("faults.p_fail", "faults.p_recover", "faults.p_link", "faults.p_outlier"), _PROB),
    **dict.fromkeys(("faults.outlier_scale", "adversaries.fraction", "simulation.runs", "simulation.seed",
                     "simulation.divergence_factor"), ONE),
    **dict.fromkeys(("adversaries.attack",), LABEL),
    "simulation.iterations": ITER,
}
FIELD_UNITS = {
    "mobile": {
        **_SHARED,
        "network.nodes": "node", "network.dim": ONE,
        **dict.fromkeys(("initial.placement", "initial.file", "initial.draw", "initial.vg"), LABEL),
        **dict.fromkeys(("initial.centre", "initial.size", "initial.w"), DIST),
        "initial.seed": ONE, "initial.speed": SPEED,
        **dict.fromkeys(("target.position", "target.radius", "target.waypoints", "target.capture_radius"), DIST),
        **dict.fromkeys(("target.trajectory", "target.flee_from"), LABEL),
        **dict.fromkeys(("target.velocity", "target.speed"), SPEED),
        **dict.fromkeys(("target.angular_speed", "target.max_turn"), _ANGLE_RATE),
        "target.loop": ONE, "target.q2": DIST2 + " per iteration",
        "sensing.model": LABEL, "sensing.kappa": ONE, "sensing.sigma_theta": "radian", "sensing.eps": DIST,
        "neighbors.rule": LABEL, "neighbors.n_nn": "node", "neighbors.radius": DIST, "neighbors.backend": LABEL,
        **dict.fromkeys(("diffusion.mu", "diffusion.delta", "diffusion.share_data", "diffusion.nu", "diffusion.trim"), ONE),
        "diffusion.combination": LABEL,
        **dict.fromkeys(("stepsize.alpha", "stepsize.beta", "stepsize.mu0", "stepsize.mu_max", "stepsize.mu_min"), ONE),
        "stepsize.gamma": "per " + DIST2, "stepsize.s": DIST2, "stepsize.far_test": LABEL,
        "selective.eta": ONE, "selective.oracle_variance": ONE,
        **dict.fromkeys(("motion.xi1", "motion.xi_g"), SPEED),  # weights of unit vectors in a velocity
        "motion.xi2": ONE, "motion.xi3": "per " + TIME, "motion.dt": TIME, "motion.r": DIST, "motion.h": LABEL,
        "motion.s_h": DIST, "motion.normalize_spacing": ONE,
        "faults.failed_motion": LABEL,
        **dict.fromkeys(("adversaries.decoy", "adversaries.bias", "adversaries.sigma"), DIST),
        "simulation.algorithms": LABEL, "simulation.snapshots": ITER, "simulation.record_every": ITER,
    },
    "static": {
        **_SHARED,
        **dict.fromkeys(("graph.kind", "graph.adjacency_file", "data.regressors", "simulation.algorithms", "diffusion.combination",
                         "diffusion.share_data", "diffusion.data_combination"), LABEL),
        "graph.nodes": "node", "graph.radius": "side of the unit square", "graph.seed": ONE, "graph.adjacency": ONE,
        **dict.fromkeys(("data.taps", "data.sigma_u2", "data.sigma_v2", "data.w_o", "data.w_o_after", "data.q2",
                         "diffusion.mu", "diffusion.nu", "diffusion.trim", "simulation.steady_fraction", "simulation.theory",
                         "adversaries.decoy", "adversaries.bias", "adversaries.sigma"), ONE),
        "data.change_at": ITER,
    },
}


def config_fields(scenario_type) -> list:
    """Every field path ('section.key') of a scenario class (:class:`diffswarm.Config`, ...); a
    section's step-rule tables are not fields of this table (each rule declares its parameters'
    units: :func:`diffswarm.stages.stepsize.declared_units`).

    Parameters
    ----------
    scenario_type : type
        A scenario dataclass whose fields are Section dataclasses.

    Returns
    -------
    list of str
        'section.key' paths, in declaration order.
    """
    out = []
    for f in dataclasses.fields(scenario_type):
        out += [f"{f.name}.{g.name}" for g in dataclasses.fields(f.default_factory) if not g.metadata.get("tables")]
    return out


def study_coordinates(study, more=lambda path: None) -> dict:
    """{coordinate: (long_name, units)} of a study's swept dimensions, laid out as
    :func:`diffswarm.study.store.coordinates` lays them out: a coordinate of a field's values is
    named after the field and takes its units; a dimension of lists or of zipped fields is an index.
    ``more(path)`` gives the units of paths the table lacks (a step rule's own parameters), or None.

    Parameters
    ----------
    study : Study
        The study (its ``kind`` and swept ``dims``).
    more : callable, optional
        path -> units or None, for paths :data:`FIELD_UNITS` lacks.

    Returns
    -------
    dict
        coordinate name -> (long_name, units); coordinates whose units are unknown are left out.
    """
    units = FIELD_UNITS[study.kind]
    out = {}
    for d in study.dims:
        if len(d.axes) == 1 and all(isinstance(v, (int, float, str)) and not isinstance(v, bool) for v in d.axes[0].values):
            out[d.name] = (d.axes[0].path, units.get(d.axes[0].path) or more(d.axes[0].path))
            continue
        out[d.name] = (f"index along {d.name}", ONE)
        out.update({a.path: (a.path, units.get(a.path) or more(a.path)) for a in d.axes if a.path != d.name})
    # a field the table lacks stays undescribed, so a test fails instead of a guess passing
    return {k: v for k, v in out.items() if v[1] is not None}


__all__ = ["DESCRIPTIONS", "FIELD_UNITS", "STATIC", "config_fields", "describe", "lookup", "study_coordinates",
           "undescribed"]
