"""The target w°(i) that the network estimates (and, when mobile, pursues): a trajectory stage.

A trajectory is ``fn(i, w_prev, ctx, *, params...) -> w°(i)`` with w_prev = w°(i-1) (B, M) (the
start position at i = 0) and ``ctx`` an :class:`~diffswarm.core.inputs.InputContext` (the rows,
the swarm's positions x_{k,i} and live nodes, the time step dt, the target's last velocity, per-run
random draws, and the stage's own memory). Parameters are keyword-only and broadcast against
(B, M); register a trajectory with :func:`trajectory`. The measurement at iteration i is of
w°(i) and every metric compares against it. Time is t = i dt (dt = motion.dt on mobile networks,
1 on static ones); speeds are per unit time. For example::

    @trajectory("drift")                     # a new trajectory: one function and its name
    def drift(i, w_prev, ctx, *, velocity):
        return w_prev + velocity * ctx.dt if i > 0 else w_prev
"""

from __future__ import annotations

import inspect

import numpy as np

from ..core.inputs import InputContext, label, purpose_of
from ..core.registry import Registry
from ..core.stage import writes

#: the registered target trajectories, name -> function
TRAJECTORIES = Registry("target trajectory")
#: the decorator that registers a trajectory: ``@trajectory("name")``
trajectory = TRAJECTORIES.register


@trajectory("static")
def static(i, w_prev, ctx):
    """w°(i) = w° (the seed's target, and a static network's unknown).

    Parameters
    ----------
    i : int
        Iteration.
    w_prev : numpy.ndarray
        (B, M) w°(i-1) (the start at i = 0).
    ctx : InputContext
        The rows, swarm, time step and per-run draws.

    Returns
    -------
    numpy.ndarray
        (B, M) w°(i).
    """
    return w_prev


@trajectory("jump")
def jump(i, w_prev, ctx, *, w_before, w_after, change_at):
    """w°(i) = w_before for i < change_at, w_after from then on (tracking a sudden change).

    Parameters
    ----------
    i : int
        Iteration.
    w_prev : numpy.ndarray
        (B, M) w°(i-1) (the start at i = 0).
    ctx : InputContext
        The rows, swarm, time step and per-run draws.
    w_before : array_like
        (M,) or (B, M) target before the change.
    w_after : array_like
        (M,) or (B, M) target from the change on.
    change_at : int
        Iteration of the change.

    Returns
    -------
    numpy.ndarray
        (B, M) w°(i).
    """
    return w_after if i >= change_at else w_before


@trajectory("constant_velocity")
def constant_velocity(i, w_prev, ctx, *, velocity):
    """w°(0) = the start, w°(i) = w°(i-1) + dt v° (a target that cruises).

    Parameters
    ----------
    i : int
        Iteration.
    w_prev : numpy.ndarray
        (B, M) w°(i-1) (the start at i = 0).
    ctx : InputContext
        The rows, swarm, time step and per-run draws.
    velocity : array_like
        (M,) or (B, M) target velocity v°, per unit time.

    Returns
    -------
    numpy.ndarray
        (B, M) w°(i).
    """
    return w_prev + np.asarray(velocity, float) * ctx.dt if i > 0 else w_prev


@trajectory("circle")
def circle(i, w_prev, ctx, *, radius, omega, centre=None):
    """w°(t) = c + radius (cos omega t, sin omega t[, 0]), t = i dt: a circle in the first two
    coordinates, omega in radians per unit time; c = centre, or (None) start - (radius, 0[, 0]) so
    that the circle starts where the target stands.

    Parameters
    ----------
    i : int
        Iteration.
    w_prev : numpy.ndarray
        (B, M) w°(i-1) (the start at i = 0).
    ctx : InputContext
        The rows, swarm, time step and per-run draws.
    radius : float or numpy.ndarray
        Circle radius (scalar or (B, 1)).
    omega : float or numpy.ndarray
        Angular speed in radians per unit time (scalar or (B, 1)).
    centre : array_like, optional
        (M,) or (B, M) centre c; None: start - (radius, 0[, 0]).

    Returns
    -------
    numpy.ndarray
        (B, M) w°(i).
    """
    start = _start(ctx, w_prev)
    if centre is None:
        c = start.copy()
        c[:, 0] -= radius
    else:
        c = np.broadcast_to(np.asarray(centre, float), w_prev.shape).copy()
    ang = np.asarray(omega, float) * i * np.broadcast_to(ctx.dt, (w_prev.shape[0], 1))
    c[:, :1] += radius * np.cos(ang)
    c[:, 1:2] += radius * np.sin(ang)
    return c


@trajectory("waypoints")
def waypoints(i, w_prev, ctx, *, waypoints, speed, loop):
    """Piecewise linear from the start through ``waypoints`` (P, M) at ``speed``: w°(t) is the
    point at arc length speed t (t = i dt) along the path; at its end the target stays (or, with
    ``loop``, heads back to the start and goes round again).

    Parameters
    ----------
    i : int
        Iteration.
    w_prev : numpy.ndarray
        (B, M) w°(i-1) (the start at i = 0).
    ctx : InputContext
        The rows, swarm, time step and per-run draws.
    waypoints : array_like
        (P, M) points after the start.
    speed : float or numpy.ndarray
        Speed along the path (scalar or (B, 1)).
    loop : bool
        Return to the start and repeat.

    Returns
    -------
    numpy.ndarray
        (B, M) w°(i).
    """
    start = _start(ctx, w_prev)
    pts = np.asarray(waypoints, float)
    B = w_prev.shape[0]
    path = np.concatenate([start[:, None, :], np.broadcast_to(pts, (B,) + pts.shape)], axis=1)  # (B, P + 1, M)
    if loop:
        path = np.concatenate([path, start[:, None, :]], axis=1)
    seg = np.linalg.norm(np.diff(path, axis=1), axis=2)  # (B, P)
    cum = np.concatenate([np.zeros((B, 1)), np.cumsum(seg, axis=1)], axis=1)
    total = cum[:, -1]
    s = (np.asarray(speed, float) * i * np.broadcast_to(ctx.dt, (B, 1)))[:, 0]
    s = np.where(total > 0, np.mod(s, np.where(total > 0, total, 1.0)), 0.0) if loop else np.minimum(s, total)
    j = np.clip((cum[:, 1:] <= s[:, None]).sum(axis=1), 0, seg.shape[1] - 1)
    b = np.arange(B)
    frac = np.where(seg[b, j] > 0, (s - cum[b, j]) / np.where(seg[b, j] > 0, seg[b, j], 1.0), 0.0)
    frac = np.clip(frac, 0.0, 1.0)
    return path[b, j] + frac[:, None] * (path[b, j + 1] - path[b, j])


def _start(ctx, w_prev):
    """w°(-1), the start, remembered from the first call."""
    if "start" not in ctx.memory:
        ctx.memory["start"] = np.array(w_prev, float)
    return ctx.memory["start"]


@trajectory("random_walk")
def random_walk(i, w_prev, ctx, *, q2):
    """w°(i) = w°(i-1) + q_i, q_i ~ N(0, q2 I) (the tracking model; q2 per coordinate and iteration),
    q_i from the run's input stream, the same for every algorithm of the run.

    Parameters
    ----------
    i : int
        Iteration.
    w_prev : numpy.ndarray
        (B, M) w°(i-1) (the start at i = 0).
    ctx : InputContext
        The rows, swarm, time step and per-run draws.
    q2 : float or numpy.ndarray
        Step variance per coordinate and iteration (scalar or (B, 1)).

    Returns
    -------
    numpy.ndarray
        (B, M) w°(i).
    """
    return w_prev + np.sqrt(q2) * ctx.normal(ctx.M)


@trajectory("evasive")
def evasive(i, w_prev, ctx, *, speed, max_turn, flee_from="centroid"):
    """Runs away at ``speed`` from the live nodes' centroid (or the nearest live node), turning at
    most ``max_turn`` radians per unit time: heading h_i = h_{i-1} rotated towards the escape
    direction (w°(i-1) - c)/||.|| by min(angle, max_turn dt); w°(i) = w°(i-1) + speed dt h_i
    (w°(0) = the start; the first heading is the escape direction).

    Parameters
    ----------
    i : int
        Iteration.
    w_prev : numpy.ndarray
        (B, M) w°(i-1) (the start at i = 0).
    ctx : InputContext
        The rows, swarm, time step and per-run draws.
    speed : float or numpy.ndarray
        Target speed (scalar or (B, 1)).
    max_turn : float
        Largest turn rate, radians per unit time.
    flee_from : str, optional
        'centroid' (of the live nodes) or 'nearest' (live node).

    Returns
    -------
    numpy.ndarray
        (B, M) w°(i).
    """
    if i == 0 or ctx.x is None:
        return w_prev
    B = w_prev.shape[0]
    live = np.ones(ctx.x.shape[:2], bool) if ctx.alive is None else ctx.alive
    if flee_from == "nearest":
        d2 = np.where(live, ((ctx.x - w_prev[:, None, :]) ** 2).sum(-1), np.inf)
        c = ctx.x[np.arange(B), d2.argmin(axis=1)]
    else:
        c = (ctx.x * live[..., None]).sum(1) / np.maximum(live.sum(1), 1)[:, None]
    away = _unit(w_prev - c)
    dt = np.broadcast_to(np.asarray(ctx.dt, float), (B, 1))
    v = ctx.v_prev if ctx.v_prev is not None else np.zeros_like(w_prev)
    moving = np.linalg.norm(v, axis=1) > 0
    head = np.where(moving[:, None], _turn(_unit(v), away, np.asarray(max_turn, float) * dt[:, 0]), away)
    return w_prev + np.asarray(speed, float) * dt * head


def _unit(y):
    n = np.linalg.norm(y, axis=-1, keepdims=True)
    out = np.zeros_like(y)
    np.divide(y, n, out=out, where=n > 0)
    return out


def _turn(h, d, max_angle):
    """Rotate unit h towards unit d by at most max_angle (B,) in their common plane (slerp)."""
    cos = np.clip((h * d).sum(-1), -1.0, 1.0)
    theta = np.arccos(cos)
    step = np.minimum(theta, max_angle)
    # the unit vector in the plane of h and d, perpendicular to h (any perpendicular when d = -h)
    perp = d - cos[:, None] * h
    n = np.linalg.norm(perp, axis=1)
    flat = n < 1e-12
    if flat.any():
        alt = np.zeros_like(h[flat])
        alt[:, 0], alt[:, 1] = -h[flat, 1], h[flat, 0]
        perp[flat] = alt
        n[flat] = np.linalg.norm(alt, axis=1)
    perp = perp / np.where(n > 0, n, 1.0)[:, None]
    return np.cos(step)[:, None] * h + np.sin(step)[:, None] * perp


def from_config(tg, params: dict, dt) -> list:
    """The trajectory stage a scenario's ``target`` section asks for (none for 'static');
    ``params``: the batch's per-row values (speed, q2, angular_speed as (B,) arrays).

    Parameters
    ----------
    tg : object
        The scenario's ``target`` section.
    params : dict
        Per-row values, each (B,).
    dt : float or numpy.ndarray
        Time step, one value or (B, 1).

    Returns
    -------
    list
        The trajectory stage, or an empty list for 'static'.

    Raises
    ------
    ConfigError
        For a registered trajectory that needs parameters the config cannot give.
    """
    name = tg.trajectory
    kw = _trajectory_arguments(tg, lambda name: params[name][:, None], "target.trajectory")
    if kw is None:
        return []
    return [trajectory_stage(name, dt=dt, **kw)]


def _trajectory_arguments(tg, row, field):
    """The keyword arguments of ``tg``'s trajectory from its section's fields (None for 'static');
    ``row(name)`` gives a per-row field's value (a column (B, 1), or the section's own value)."""
    name = tg.trajectory
    kw = {
        "static": None,
        "constant_velocity": lambda: {"velocity": tg.velocity or (0.0,) * len(tg.position)},
        "circle": lambda: {"radius": tg.radius, "omega": row("angular_speed")},
        "waypoints": lambda: {"waypoints": tg.waypoints, "speed": row("speed"), "loop": tg.loop},
        "random_walk": lambda: {"q2": row("q2")},
        "evasive": lambda: {"speed": row("speed"), "max_turn": tg.max_turn, "flee_from": tg.flee_from},
    }
    if name not in kw:  # a registered trajectory without config fields: it must need no parameters
        from ..errors import ConfigError
        from .stepsize import parameters

        fn = TRAJECTORIES[name]
        needs = [k for k in parameters(fn) if inspect.signature(fn).parameters[k].default is inspect.Parameter.empty]
        if needs:
            raise ConfigError(field, f"trajectory {name!r} needs parameters {needs} that the config has no "
                              "fields for; pass it as simulate(..., inputs=[target.trajectory_stage(name, ...)])")
        return {}
    return None if kw[name] is None else kw[name]()


def initial(position, B: int) -> np.ndarray:
    """w°(-1) for every row, (B, M).

    Parameters
    ----------
    position : array_like
        (M,) or (B, M) start position.
    B : int
        Batch rows.

    Returns
    -------
    numpy.ndarray
        (B, M) contiguous start positions.
    """
    w = np.asarray(position, float)
    return np.ascontiguousarray(np.broadcast_to(w, (B, w.shape[-1])))


@writes('w_o', 'v_o', 'memory')
def advance(i, w_o, v_o, w, x, faults, rows, memory, *, fn, params, dt, purpose):
    """The trajectory stage: w°(i) (B, M) from w°(i-1), and the target's velocity (w°(i) - w°(i-1))/dt.

    Parameters
    ----------
    i : int
        Iteration.
    w_o : numpy.ndarray
        (B, M) w°(i-1).
    v_o : numpy.ndarray or None
        (B, M) the target's last velocity.
    w : numpy.ndarray
        (B, N, M) the nodes' estimates (for N and the context).
    x : numpy.ndarray or None
        (B, N, M) node positions x_{k,i} (None on static networks).
    faults : Availability
        The iteration's failures (``alive``).
    rows : Rows
        Who each batch row is (point, algorithm, run).
    memory : dict or None
        The stage's memory from the last call.
    fn : callable
        The trajectory.
    params : dict
        Its keyword parameters.
    dt : float or numpy.ndarray
        Time step, one value or (B, 1).
    purpose : int
        Stream id of the trajectory's draws (see :func:`~diffswarm.core.inputs.purpose_of`).

    Returns
    -------
    dict
        ``w_o``: (B, M) w°(i); ``v_o``: (B, M) its velocity; ``memory``: the stage's memory.
    """
    memory = {} if memory is None else memory
    ctx = InputContext(rows, w.shape[1], w_o.shape[1], memory, purpose, x=x, alive=faults.alive, dt=dt, v_prev=v_o)
    w = np.ascontiguousarray(np.broadcast_to(fn(i, w_o, ctx, **params), w_o.shape), dtype=float)
    return {"w_o": w, "v_o": (w - w_o) / dt, "memory": memory}


def trajectory_stage(name: str, dt=1.0, **params):
    """The stage of trajectory ``name`` with its parameters (``dt``: the time step, per row (B, 1)
    or one value), for ``simulate(..., inputs=[...])``.

    Parameters
    ----------
    name : str
        A registered trajectory.
    dt : float or numpy.ndarray, optional
        Time step, one value or (B, 1).
    **params
        The trajectory's keyword parameters.

    Returns
    -------
    Stage
        The bound stage (see :func:`diffswarm.core.stage.stage`).
    """
    from ..core.stage import stage as bind

    title = label("target", name, params)
    # the stream depends on the trajectory's name only, so points that differ in a parameter (q2)
    # share their draws (common random numbers across a sweep)
    return bind(advance, label=title, keeps=f"memory of {title}", fn=TRAJECTORIES[name], params=params, dt=dt,
                purpose=purpose_of(f"target {name}"))


# ----------------------------------------------------------------------------------------------
# several targets at once (the mobile [targets] list): node k is assigned target k mod T


def assignment(N: int, T: int) -> np.ndarray:
    """The target each node measures and pursues: node k is assigned target k mod T (its task).

    Parameters
    ----------
    N : int
        Nodes.
    T : int
        Targets.

    Returns
    -------
    numpy.ndarray
        (N,) int64 task of every node.
    """
    return np.arange(N, dtype=np.int64) % T


@writes('targets', 'targets_v', 'w_o', 'v_o', 'w_o_k', 'v_o_k', 'memory')
def advance_targets(i, targets, targets_v, x, faults, rows, memory, *, trajectories, dt):
    """The stage of several targets: each target t_j(i) (B, M) moves by its own trajectory from
    t_j(i-1), and every node's own target w°_k(i) = t_{k mod T}(i) is what it measures.

    Parameters
    ----------
    i : int
        Iteration.
    targets : numpy.ndarray
        (B, T, M) t_j(i-1).
    targets_v : numpy.ndarray
        (B, T, M) each target's last velocity.
    x : numpy.ndarray
        (B, N, M) node positions x_{k,i} (an evasive target flees the whole swarm).
    faults : Availability
        The iteration's failures (``alive``).
    rows : Rows
        Who each batch row is (point, algorithm, run).
    memory : dict or None
        The stage's memory: one dict per target.
    trajectories : sequence of tuple
        (fn, params, purpose) per target: its trajectory, keyword parameters and stream id
        (each target draws from its own input stream).
    dt : float or numpy.ndarray
        Time step, one value or (B, 1).

    Returns
    -------
    dict
        ``targets``, ``targets_v`` (B, T, M); ``w_o_k``, ``v_o_k`` (B, N, M) each node's own
        target and its velocity; ``w_o``, ``v_o`` (B, M) target 0 (what ``target_path`` shows);
        ``memory``.
    """
    memory = {} if memory is None else memory
    B, T, M = targets.shape
    N = x.shape[1]
    new = np.empty_like(targets)
    for j, (fn, params, purpose) in enumerate(trajectories):  # T targets, each a whole-batch array operation
        ctx = InputContext(rows, N, M, memory.setdefault(j, {}), purpose, x=x, alive=faults.alive, dt=dt,
                           v_prev=targets_v[:, j])
        new[:, j] = np.broadcast_to(fn(i, np.ascontiguousarray(targets[:, j]), ctx, **params), (B, M))
    v = (new - targets) / np.reshape(dt, (-1, 1, 1))
    task = assignment(N, T)
    return {"targets": new, "targets_v": v, "w_o": new[:, 0].copy(), "v_o": v[:, 0].copy(),
            "w_o_k": np.ascontiguousarray(new[:, task]), "v_o_k": np.ascontiguousarray(v[:, task]), "memory": memory}


def targets_from_config(section, dt) -> list:
    """The stage of a scenario's [targets] list (none when it is empty: one target, [target]).

    Parameters
    ----------
    section : object
        The scenario's ``targets`` section (its ``list`` of target sections).
    dt : float or numpy.ndarray
        Time step, one value or (B, 1).

    Returns
    -------
    list
        The stage, or an empty list.
    """
    if not section.list:
        return []
    from ..core.stage import stage as bind

    trajectories = []
    for j, tg in enumerate(section.list):
        kw = _trajectory_arguments(tg, lambda name, tg=tg: getattr(tg, name), f"targets.list[{j}].trajectory") or {}
        trajectories.append((TRAJECTORIES[tg.trajectory], kw, purpose_of(f"target {j} {tg.trajectory}")))
    names = ", ".join(tg.trajectory for tg in section.list)
    return [bind(advance_targets, label=f"targets ({names})", keeps="memory of the targets", trajectories=trajectories, dt=dt)]


def initial_targets(section, B: int, N: int):
    """The state of several targets before iteration 0: t_j(-1) (B, T, M), zero velocities, and
    every node's own target (B, N, M); all None with one target.

    Parameters
    ----------
    section : object
        The scenario's ``targets`` section.
    B : int
        Batch rows.
    N : int
        Nodes.

    Returns
    -------
    dict
        ``targets``, ``targets_v``, ``w_o_k``, ``v_o_k``.
    """
    if not section.list:
        return {"w_o_k": None, "v_o_k": None}
    t = np.array([tg.position for tg in section.list], float)
    targets = np.ascontiguousarray(np.broadcast_to(t, (B,) + t.shape))
    task = assignment(N, t.shape[0])
    return {"targets": targets, "targets_v": np.zeros_like(targets), "w_o_k": np.ascontiguousarray(targets[:, task]),
            "v_o_k": np.zeros((B, N, t.shape[1]))}
