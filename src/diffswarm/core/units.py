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
    # communication (stages/channel.py): per iteration, in the whole network
    "transmissions_broadcast": ("transmissions per iteration, broadcast links", "transmissions per iteration"),
    "transmissions_unicast": ("transmissions per iteration, unicast links", "transmissions per iteration"),
    "scalars_broadcast": ("scalars sent per iteration, broadcast links", "scalars per iteration"),
    "scalars_unicast": ("scalars sent per iteration, unicast links", "scalars per iteration"),
    "bits_broadcast": ("bits sent per iteration, broadcast links", "bits per iteration"),
    "bits_unicast": ("bits sent per iteration, unicast links", "bits per iteration"),
    "messages_lost": ("messages lost per iteration on links that are down", "messages per iteration"),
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
    # several targets (targets.list): task j is target j
    "task": ("task j (target j)", ONE),
    "node_task": ("task of node k (the target it measures)", ONE),
    "targets": ("target starts t_j(-1)", DIST),
    "targets_path": ("targets t_j(i)", DIST),
    "purity": ("cluster purity", ONE),
    "purity_final": ("cluster purity over the last tenth of the run", ONE),
    "split": ("fraction of runs split", ONE),
    "split_time": ("split iteration", ITER),
    "split_time_mean": ("mean split iteration", ITER),
    "split_fraction": ("fraction of runs that end split", ONE),
    "msd_target": ("MSD of each target's nodes", DIST2),
    "at_target": ("fraction of nodes at each target", ONE),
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
    "communication.bits": "bits", "communication.dither": ONE, "communication.quantise": LABEL,
    **dict.fromkeys(("communication.step_activation", "communication.link_activation"), _PROB),
}
_COMM_STATIC = dict.fromkeys(("communication.noise_w", "communication.noise_d", "communication.noise_u", "communication.range"), ONE)
_COMM_MOBILE = {"communication.noise_w": DIST2, "communication.noise_d": DIST2, "communication.noise_u": ONE,
                "communication.range": DIST, "communication.noise_v": SPEED2,
                "communication.noise_sigma": "distance unit^4"}  # the variance of noise on sigma^2-hat
#: the units of the config fields, per network kind: kind -> {field path: units}
FIELD_UNITS = {
    "mobile": {
        **_SHARED, **_COMM_MOBILE,
        "network.nodes": "node", "network.dim": ONE,
        **dict.fromkeys(("initial.placement", "initial.file", "initial.draw", "initial.vg"), LABEL),
        **dict.fromkeys(("initial.centre", "initial.size", "initial.w"), DIST),
        "initial.seed": ONE, "initial.speed": SPEED,
        **dict.fromkeys(("target.position", "target.radius", "target.waypoints", "target.capture_radius"), DIST),
        **dict.fromkeys(("target.trajectory", "target.flee_from"), LABEL),
        **dict.fromkeys(("target.velocity", "target.speed"), SPEED),
        **dict.fromkeys(("target.angular_speed", "target.max_turn"), _ANGLE_RATE),
        "target.loop": ONE, "target.q2": DIST2 + " per iteration",
        "targets.list": LABEL,  # tables of targets, each with its own units (those of [target])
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
        **_SHARED, **_COMM_STATIC,
        **dict.fromkeys(("graph.kind", "graph.adjacency_file", "data.regressors", "simulation.algorithms", "diffusion.combination",
                         "diffusion.share_data", "diffusion.data_combination"), LABEL),
        "graph.nodes": "node", "graph.radius": "side of the unit square", "graph.seed": ONE, "graph.adjacency": ONE,
        **dict.fromkeys(("data.taps", "data.sigma_u2", "data.sigma_v2", "data.w_o", "data.w_o_after", "data.q2",
                         "diffusion.mu", "diffusion.nu", "diffusion.trim", "simulation.steady_fraction", "simulation.theory",
                         "adversaries.decoy", "adversaries.bias", "adversaries.sigma"), ONE),
        "data.change_at": ITER,
        "data.nonzero": "tap", "data.clusters": LABEL, "data.w_o_clusters": ONE,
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


def _long(path: str, kind: str) -> str:
    found = field_name(path, kind)
    return found[0] if found else path


def study_coordinates(study, more=lambda path: None) -> dict:
    """{coordinate: (long_name, units)} of a study's swept dimensions, laid out as
    ``diffswarm.study.store.coordinates`` lays them out: a coordinate of a field's values is
    named after the field and takes its units and its long name (:data:`FIELD_NAMES`); a dimension
    of lists or of zipped fields is an index.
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
            out[d.name] = (_long(d.axes[0].path, study.kind), units.get(d.axes[0].path) or more(d.axes[0].path))
            continue
        out[d.name] = (f"index along {d.name}", ONE)
        out.update({a.path: (_long(a.path, study.kind), units.get(a.path) or more(a.path)) for a in d.axes if a.path != d.name})
    # a field the table lacks stays undescribed, so a test fails instead of a guess passing
    return {k: v for k, v in out.items() if v[1] is not None}


# ----------------------------------------------------------------------------------------------
# names and symbols for figures: what a study's dimensions and variables are called on an axis

_G = {  # greek names a step rule's parameter may have -> mathtext
    **{g: "\\" + g for g in ("alpha", "beta", "gamma", "delta", "epsilon", "eta", "theta", "kappa", "lambda",
                              "mu", "nu", "xi", "rho", "sigma", "tau", "phi", "chi", "psi", "omega")},
    "eps": r"\epsilon",
}

_SHARED_NAMES = {  # fields of both scenarios: (long_name, mathtext symbol; "" for a choice)
    "faults.nodes": ("nodes that fail", r"$\mathcal{F}$"),
    "faults.fail_at": ("failure iteration", r"$i_{\mathrm{fail}}$"),
    "faults.recover_at": ("recovery iteration", r"$i_{\mathrm{rec}}$"),
    "faults.p_fail": ("failure probability", r"$p_{\mathrm{fail}}$"),
    "faults.p_recover": ("recovery probability", r"$p_{\mathrm{rec}}$"),
    "faults.p_link": ("link loss probability", r"$p_{\mathrm{link}}$"),
    "faults.p_outlier": ("outlier probability", r"$p_{\mathrm{out}}$"),
    "faults.outlier_scale": ("outlier noise factor", r"$c_{\mathrm{out}}$"),
    "adversaries.nodes": ("lying nodes", r"$\mathcal{B}$"),
    "adversaries.fraction": ("fraction of lying nodes", r"$f_{\mathrm{adv}}$"),
    "adversaries.attack": ("attack", ""),
    "adversaries.decoy": ("decoy point", r"$w_{\mathrm{decoy}}$"),
    "adversaries.bias": ("attack bias", r"$b$"),
    "adversaries.sigma": ("attack noise std", r"$\sigma_{\mathrm{adv}}$"),
    "adversaries.start_at": ("attack start iteration", r"$i_{\mathrm{adv}}$"),
    "simulation.algorithms": ("algorithms", ""),
    "simulation.runs": ("Monte Carlo runs", r"$R$"),
    "simulation.iterations": ("iterations", r"$T$"),
    "simulation.seed": ("root seed", r"$\mathrm{seed}$"),
    "simulation.divergence_factor": ("divergence factor", r"$c_{\mathrm{div}}$"),
    "communication.noise_w": ("link noise variance on estimates", r"$\sigma^2_w$"),
    "communication.noise_d": ("link noise variance on data", r"$\sigma^2_d$"),
    "communication.noise_u": ("link noise variance on regressors", r"$\sigma^2_u$"),
    "communication.bits": ("bits per scalar", r"$b$"),
    "communication.range": ("quantiser range", r"$r_Q$"),
    "communication.dither": ("subtractive dither", ""),
    "communication.quantise": ("quantised quantities", ""),
    "communication.step_activation": ("step activation probability", r"$q_\mu$"),
    "communication.link_activation": ("link activation probability", r"$q_a$"),
}

#: kind -> {config path: (long_name, mathtext symbol)}: what a study dimension is called in figures
#: (the symbol is "" for a choice among names, which has no symbol)
FIELD_NAMES = {
    "mobile": {
        **_SHARED_NAMES,
        "communication.noise_v": ("link noise variance on velocities", r"$\sigma^2_v$"),
        "communication.noise_sigma": ("link noise variance on noise estimates", r"$\sigma^2_{\hat\sigma}$"),
        "network.nodes": ("nodes", r"$N$"), "network.dim": ("dimension of space", r"$M$"),
        "initial.placement": ("initial placement", ""), "initial.centre": ("placement centre", r"$c_0$"),
        "initial.size": ("placement size", r"$L_0$"), "initial.file": ("placement file", ""),
        "initial.draw": ("placement draw", ""), "initial.seed": ("placement seed", r"$\mathrm{seed}_0$"),
        "initial.speed": ("initial speed", r"$|v_{k,0}|$"), "initial.w": ("initial estimate", r"$w_{k,-1}$"),
        "initial.vg": ("initial velocity estimate", ""),
        "target.position": ("target start", r"$w^\circ(0)$"), "target.trajectory": ("target trajectory", ""),
        "target.velocity": ("target velocity", r"$v^\circ$"), "target.radius": ("target circle radius", r"$\rho$"),
        "target.angular_speed": ("target angular speed", r"$\omega$"),
        "target.waypoints": ("target waypoints", r"$w^\circ_j$"), "target.loop": ("waypoints loop", ""),
        "target.speed": ("target speed", r"$|v^\circ|$"), "target.q2": ("target random-walk variance", r"$q^2$"),
        "target.max_turn": ("target largest turn", r"$\theta_{\max}$"), "target.flee_from": ("target flees from", ""),
        "target.capture_radius": ("capture radius", r"$r_{\mathrm{cap}}$"),
        "targets.list": ("several targets", ""),
        "sensing.model": ("sensing model", ""), "sensing.kappa": ("sensing noise factor", r"$\kappa$"),
        "sensing.sigma_theta": ("direction noise std", r"$\sigma_\theta$"),
        "sensing.eps": ("adaptation cut-off distance", r"$\epsilon$"),
        "neighbors.rule": ("neighbour rule", ""), "neighbors.n_nn": ("nearest neighbours", r"$n_{nn}$"),
        "neighbors.radius": ("communication radius", r"$R$"), "neighbors.backend": ("neighbour search", ""),
        "diffusion.mu": ("step size", r"$\mu$"), "diffusion.delta": ("velocity step size", r"$\delta$"),
        "diffusion.share_data": ("data sharing", ""), "diffusion.combination": ("combination rule", ""),
        "diffusion.nu": ("adaptive-rule forgetting factor", r"$\nu$"),
        "diffusion.trim": ("trimmed fraction", r"$\tau$"),
        "stepsize.alpha": ("far-field growth factor", r"$\alpha$"),
        "stepsize.beta": ("near-field forgetting factor", r"$\beta$"),
        "stepsize.gamma": ("near-field error gain", r"$\gamma$"), "stepsize.mu0": ("initial step size", r"$\mu_0$"),
        "stepsize.mu_max": ("largest step size", r"$\mu_{\max}$"),
        "stepsize.mu_min": ("smallest step size", r"$\mu_{\min}$"),
        "stepsize.s": ("far-field threshold", r"$s$"), "stepsize.far_test": ("far-field test", ""),
        "selective.eta": ("noise-estimate forgetting factor", r"$\eta$"),
        "selective.oracle_variance": ("oracle noise variance", ""),
        "motion.xi1": ("pull weight", r"$\xi_1$"), "motion.xi2": ("velocity weight", r"$\xi_2$"),
        "motion.xi3": ("spacing weight", r"$\xi_3$"), "motion.xi_g": ("noise-gradient weight", r"$\xi_g$"),
        "motion.dt": ("time step", r"$\Delta t$"), "motion.r": ("desired spacing", r"$r$"),
        "motion.h": ("pull function", ""), "motion.s_h": ("pull saturation radius", r"$s_h$"),
        "motion.normalize_spacing": ("normalised spacing", ""),
        "faults.failed_motion": ("motion of a failed node", ""),
        "simulation.snapshots": ("snapshot iterations", r"$i_{\mathrm{snap}}$"),
        "simulation.record_every": ("frame interval", r"$k_{\mathrm{frame}}$"),
    },
    "static": {
        **_SHARED_NAMES,
        "graph.kind": ("graph kind", ""), "graph.nodes": ("nodes", r"$N$"), "graph.radius": ("link radius", r"$r$"),
        "graph.seed": ("graph seed", r"$\mathrm{seed}_G$"), "graph.adjacency": ("adjacency matrix", r"$\mathcal{A}$"),
        "graph.adjacency_file": ("adjacency file", ""),
        "data.taps": ("length of w°", r"$M$"), "data.regressors": ("regressors", ""),
        "data.sigma_u2": ("regressor power", r"$\sigma_u^2$"), "data.sigma_v2": ("noise variance", r"$\sigma_v^2$"),
        "data.w_o": ("true parameter", r"$w^\circ$"), "data.change_at": ("change iteration", r"$i_{\mathrm{change}}$"),
        "data.w_o_after": ("parameter after the change", r"$w^\circ_{\mathrm{after}}$"),
        "data.q2": ("random-walk variance", r"$q^2$"),
        "data.nonzero": ("nonzero taps of w°", r"$K$"), "data.clusters": ("clusters of nodes", ""),
        "data.w_o_clusters": ("true parameter per cluster", r"$w^\circ_{\mathcal{C}}$"),
        "diffusion.mu": ("step size", r"$\mu$"), "diffusion.combination": ("combination rule", ""),
        "diffusion.share_data": ("data sharing", ""), "diffusion.data_combination": ("data combination rule", ""),
        "diffusion.nu": ("adaptive-rule forgetting factor", r"$\nu$"),
        "diffusion.trim": ("trimmed fraction", r"$\tau$"),
        "simulation.steady_fraction": ("steady-state fraction", r"$f_{\mathrm{ss}}$"),
        "simulation.theory": ("theory", ""),
    },
}

#: variable -> (display name, mathtext symbol) of what a study (or a run) reports, for axis labels
SYMBOLS = {
    "msd": ("network MSD", r"$\mathrm{MSD}$"),
    "msd_steady": ("steady-state MSD", r"$\mathrm{MSD}_{\mathrm{ss}}$"),
    "msd_final": ("final MSD", r"$\mathrm{MSD}_{T-1}$"),
    "msd_at": ("MSD at iteration", r"$\mathrm{MSD}_i$"),
    "msd_steady_theory": ("steady-state MSD, exact theory", r"$\mathrm{MSD}_{\mathrm{ss}}$"),
    "captured": ("runs that capture", r"$P_{\mathrm{cap}}$"),
    "capture_mean": ("capture iteration", r"$i_{\mathrm{cap}}$"),
    "diverged": ("runs that diverged", r"$P_{\mathrm{div}}$"),
    "messages": ("messages", r"$m$"),
    "bits_broadcast": ("bits per iteration (broadcast)", r"$b_{\mathrm{bc}}$"),
    "bits_unicast": ("bits per iteration (unicast)", r"$b_{\mathrm{uc}}$"),
    "step_size": ("mean step size", r"$\bar\mu_i$"),
    "neighbors": ("mean neighbours combined", r"$|\mathcal{N}_k| - 1$"),
    "distance_after_capture_mean": ("distance after capture", r"$\bar d$"),
    "tracking_lag_mean": ("tracking lag after capture", r"$\bar\ell$"),
    "centroid_distance": ("centroid distance to target", r"$\|\bar x_i - w^\circ(i)\|$"),
}


def _auto_symbol(key: str) -> str:
    """A mathtext symbol from a parameter's own name: greek letters and a subscript ('mu_max' -> $\\mu_{max}$)."""
    head, _, sub = key.partition("_")
    base = _G.get(head, head if len(head) == 1 else rf"\mathrm{{{head}}}")
    return f"${base}_{{{sub}}}$" if sub else f"${base}$"


def field_name(path: str, kind: str = "mobile"):
    """(long_name, symbol) of config field ``path`` of a ``kind`` scenario, for figures: from
    :data:`FIELD_NAMES`; a step rule's own parameter 'stepsize.RULE.NAME' gets one from its name.

    Parameters
    ----------
    path : str
        A config path ('sensing.kappa', 'stepsize.nlms.eps').
    kind : str, optional
        'mobile' or 'static'.

    Returns
    -------
    tuple of str or None
        ``(long_name, symbol)`` (symbol "" for a choice), or None for a path no table knows.
    """
    table = FIELD_NAMES[kind]
    if path in table:
        return table[path]
    parts = path.split(".")
    if len(parts) == 3 and parts[0] == "stepsize":
        return f"{parts[2]} of step rule {parts[1]}", _auto_symbol(parts[2])
    return None


def axis_label(long_name: str, symbol: str = "", units: str = "") -> str:
    """'long name, symbol (units)': the text of an axis; the units are left out when there are
    none ('1') or the value is a name ('label').

    Parameters
    ----------
    long_name : str
        What the quantity is.
    symbol : str, optional
        Its mathtext symbol ("" for none).
    units : str, optional
        Its units.

    Returns
    -------
    str
        The label.
    """
    text = f"{long_name}, {symbol}" if symbol else long_name
    return f"{text} ({display_units(units)})" if units and units not in (ONE, LABEL) else text


def display_units(units: str) -> str:
    """Units as a figure writes them ('distance unit^2' -> 'distance unit²').

    Parameters
    ----------
    units : str
        Units as the Dataset attributes write them.

    Returns
    -------
    str
        The same units for display.
    """
    return units.replace("^2", "²")


def variable_label(name: str, kind: str = "mobile", db: bool = False) -> str:
    """The axis label of variable ``name`` (``'msd_steady'`` -> ``'steady-state MSD, $MSD_ss$ (dB)'``).

    Parameters
    ----------
    name : str
        A variable of a study or a run.
    kind : str, optional
        'mobile' or 'static' (the units of an MSD differ).
    db : bool, optional
        The values are drawn in dB.

    Returns
    -------
    str
        The label (the name itself only for a variable no table knows).
    """
    found = lookup(name, kind)
    long_name, symbol = SYMBOLS.get(name, (found[0] if found else name, ""))
    units = found[1] if found else ""
    return axis_label(long_name, symbol, db_reference(units) if db else units)


def db_reference(units) -> str:
    """The unit of a level in dB, with its reference: 10 log10(x / 1 unit) is "dB re 1 unit".

    Parameters
    ----------
    units : str
        The units of the linear quantity ("distance unit^2"; "1" or "" for a dimensionless one).

    Returns
    -------
    str
        E.g. "dB re 1 distance unit²", or "dB re 1" for a dimensionless quantity.
    """
    units = str(units).strip()
    return "dB re 1" if units in ("", "1") else f"dB re 1 {display_units(units)}"


def study_symbols(study) -> dict:
    """{coordinate: symbol} of a study's swept dimensions and of the axes of its zipped ones, laid
    out as :func:`study_coordinates` lays them out; a zipped dimension's symbol joins its axes'.

    Parameters
    ----------
    study : Study
        The study (its ``kind`` and swept ``dims``).

    Returns
    -------
    dict
        coordinate name -> mathtext symbol ("" for a choice among names).
    """
    out = {}
    for d in study.dims:
        syms = [(field_name(a.path, study.kind) or (a.path, ""))[1] for a in d.axes]
        out[d.name] = ", ".join(s for s in syms if s)
        out.update({a.path: s for a, s in zip(d.axes, syms) if a.path != d.name})
    return out


__all__ = ["DESCRIPTIONS", "FIELD_NAMES", "FIELD_UNITS", "STATIC", "SYMBOLS", "axis_label", "config_fields", "describe",
           "display_units", "field_name", "lookup", "study_coordinates", "study_symbols", "undescribed", "variable_label"]
