"""Pursuit in a changing world: moving and evasive targets, tracking metrics, faults, adversaries,
robust combining, tracking theory against simulation, presets and bad input (issue 9)."""

import numpy as np
import pytest

import diffswarm
from diffswarm import presets, pursuit
from diffswarm.cli import main
from diffswarm.errors import ConfigError
from diffswarm.stages import diffusion, faults
from diffswarm.stages.neighbors import geometric

SHORT = {"simulation.snapshots": [], "simulation.algorithms": ["atc"]}


def _sim(changes, runs=2, iterations=60, **kw):
    cfg = presets.paper().replace(**{**SHORT, **changes})
    return diffswarm.simulate(cfg, runs=runs, iterations=iterations, keep_runs=True, **kw)


# ----------------------------------------------------------------------------------------------
# targets


def test_trajectories_follow_their_equations():
    dt = 0.5
    t = dt * np.arange(60)
    w0 = np.array([120.0, 120.0])
    cv = _sim({"target.trajectory": "constant_velocity", "target.velocity": [1.0, -2.0]}).target_path.values[0]
    np.testing.assert_allclose(cv, w0 + t[:, None] * [1.0, -2.0], rtol=1e-13)
    c = _sim({"target.trajectory": "circle", "target.radius": 30.0, "target.angular_speed": 0.1}).target_path.values[0]
    np.testing.assert_allclose(c, w0 - [30, 0] + 30 * np.c_[np.cos(0.1 * t), np.sin(0.1 * t)], rtol=1e-13)
    wp = _sim({"target.trajectory": "waypoints", "target.waypoints": [[130.0, 120.0], [130.0, 125.0]], "target.speed": 2.0,
               "target.loop": False}).target_path.values[0]
    np.testing.assert_allclose(wp[5], [125.0, 120.0])  # arc length 5 on the first leg
    np.testing.assert_allclose(wp[12], [130.0, 122.0])  # 12 = 10 + 2 into the second leg
    np.testing.assert_allclose(wp[-1], [130.0, 125.0])  # stays at the end
    loop = _sim({"target.trajectory": "waypoints", "target.waypoints": [[130.0, 120.0], [130.0, 125.0]], "target.speed": 2.0,
                 "target.loop": True}).target_path.values[0]
    perimeter = 10 + 5 + np.hypot(10, 5)
    i = int(np.ceil(perimeter)) + 5  # one lap and 5 more units of arc
    np.testing.assert_allclose(loop[i], w0 + [i - perimeter, 0.0], rtol=1e-12)


def test_random_walk_increments_have_the_configured_variance():
    ds = _sim({"target.trajectory": "random_walk", "target.q2": 0.04}, runs=40, iterations=100)
    steps = np.diff(ds.target_path.values[0], axis=0)  # first run: 99 x 2 increments
    # every run: (w°(i) - w°(i-1)) from the lag definition is noisy; use the run's own path in the first run only
    var = steps.var(ddof=0)
    se = 0.04 * np.sqrt(2 / steps.size)
    assert abs(var - 0.04) < 4 * se


def test_random_walk_is_common_to_algorithms_and_differs_between_runs():
    cfg = presets.paper().replace(**{"simulation.snapshots": [], "target.trajectory": "random_walk", "target.q2": 1.0})
    ds = diffswarm.simulate(cfg, algorithms=["atc", "proposed"], runs=[0], iterations=30)
    other = diffswarm.simulate(cfg, algorithms=["atc"], runs=[1], iterations=30)
    np.testing.assert_array_equal(ds.target_path.values[0], ds.target_path.values[1])
    assert not np.array_equal(ds.target_path.values[0], other.target_path.values[0])


def test_evasive_target_runs_away_and_turns_at_most_max_turn():
    ds = _sim({"target.trajectory": "evasive", "target.position": [30.0, 30.0], "target.speed": 1.0, "target.max_turn": 0.2},
              iterations=120)
    p = ds.target_path.values[0]
    step = np.diff(p, axis=0)[1:]  # i >= 1 moves at speed dt
    np.testing.assert_allclose(np.linalg.norm(step, axis=1), 0.5, rtol=1e-12)
    head = step / np.linalg.norm(step, axis=1, keepdims=True)
    turn = np.arccos(np.clip((head[1:] * head[:-1]).sum(1), -1, 1))
    assert turn.max() <= 0.2 * 0.5 + 1e-12  # max_turn radians per unit time, dt = 0.5
    # it turns towards the escape direction e_i = w°(i-1) - x-bar_i by min(angle, max_turn dt)
    c = ds.centroid_path.values[0]
    e = p[2:-1] - c[3:]  # i = 3 .. T-1, the iterations of head[1:]
    e /= np.linalg.norm(e, axis=1, keepdims=True)
    ang = lambda a, b: np.arccos(np.clip((a * b).sum(1), -1, 1))  # noqa: E731
    before, after = ang(head[:-1], e), ang(head[1:], e)
    np.testing.assert_allclose(after, np.maximum(before - 0.1, 0.0), atol=1e-7)


def test_capture_and_lag_definitions():
    """capture = first i with the centroid within the radius; lag = along-track gap / target speed."""
    ds = _sim({"target.trajectory": "constant_velocity", "target.velocity": [0.3, 0.0], "target.capture_radius": 15.0},
              iterations=300)
    d = ds.centroid_distance_run.values[0] if "centroid_distance_run" in ds else None
    d = d if d is not None else ds.centroid_distance.values[0]
    cap = ds.capture.values[0]
    for r in range(2):
        dist = ds.centroid_distance_run.values[0, r]
        first = np.flatnonzero(dist <= 15.0)
        assert cap[r] == first[0]
        np.testing.assert_allclose(ds.distance_after_capture.values[0, r], dist[first[0]:].mean())
    c, w = ds.centroid_path.values[0], ds.target_path.values[0]
    v = np.array([0.3, 0.0])
    lag = ((w - c) @ v) / (v @ v)
    np.testing.assert_allclose(ds.lag_run.values[0, 0, 1:], lag[1:], rtol=1e-9)
    assert ds.captured.values[0] == 1.0


# ----------------------------------------------------------------------------------------------
# faults


def test_markov_failures_reach_the_stationary_live_fraction():
    p_fail, p_rec = 0.05, 0.2
    ds = _sim({"faults.p_fail": p_fail, "faults.p_recover": p_rec, "network.nodes": 50}, runs=20, iterations=200)
    live = ds.live_fraction_run.values[0, :, 50:]  # 20 runs x 150 iterations x 50 nodes
    expect = p_rec / (p_rec + p_fail)
    # correlated in time (memory ~ 1 / (p_fail + p_rec) = 4 iterations): a generous effective count
    se = np.sqrt(expect * (1 - expect) / (live.size * 50 / 8))
    assert abs(live.mean() - expect) < 4 * se


def test_link_failures_are_symmetric_and_have_probability_p():
    x = np.random.default_rng(3).random((3, 60, 2)) * 8
    table = geometric(x, "radius", 3.0, 0).table
    rows = diffswarm.core.batch.Batch(1, (diffswarm.algorithms.ALGORITHMS["atc"],), 3).rows(range(3), 5)
    from diffswarm.core.inputs import InputContext

    ctx = InputContext(rows, 60, 2, {}, 7)
    up = faults.links(4, ctx, p=0.3).link_up(table)
    row = np.repeat(np.arange(table.B * table.N), table.sizes)
    b, k, l = row // 60, row % 60, table.nbr % 60
    pair = {(bb, kk, ll): u for bb, kk, ll, u in zip(b, k, l, up)}
    assert all(pair[(bb, ll, kk)] == u for (bb, kk, ll), u in pair.items())  # the same in both directions
    down = 1 - up[table.valid].mean()
    n = table.valid.sum() / 2
    assert abs(down - 0.3) < 4 * np.sqrt(0.3 * 0.7 / n)
    assert not np.array_equal(up, faults.links(5, ctx, p=0.3).link_up(table))  # redrawn every iteration


def test_outliers_scale_the_noise():
    base = _sim({"simulation.algorithms": ["noncooperative"]}, iterations=20)
    hit = _sim({"simulation.algorithms": ["noncooperative"], "faults.p_outlier": 1.0, "faults.outlier_scale": 1.0}, iterations=20)
    np.testing.assert_array_equal(base.msd_run.values, hit.msd_run.values)  # scale 1: no change at all
    big = _sim({"simulation.algorithms": ["noncooperative"], "faults.p_outlier": 1.0, "faults.outlier_scale": 10.0}, iterations=20)
    assert np.all(big.msd.values[0, 1:] > base.msd.values[0, 1:])


def test_failed_nodes_drift_or_stop():
    stop = diffswarm.simulate(presets.paper().replace(**{"simulation.algorithms": ["atc"], "simulation.snapshots": [20, 30],
                                                          "faults.nodes": [4], "faults.fail_at": 10}), runs=1, iterations=31)
    drift = diffswarm.simulate(presets.paper().replace(**{"simulation.algorithms": ["atc"], "simulation.snapshots": [20, 30],
                                                           "faults.nodes": [4], "faults.fail_at": 10, "faults.failed_motion": "drift"}),
                               runs=1, iterations=31)
    np.testing.assert_array_equal(stop.positions.values[0, 0, 4], stop.positions.values[0, 1, 4])
    v = drift.velocities.values[0, 0, 4]
    np.testing.assert_array_equal(drift.velocities.values[0, 1, 4], v)
    np.testing.assert_allclose(drift.positions.values[0, 1, 4], drift.positions.values[0, 0, 4] + 10 * 0.5 * v, rtol=1e-12)
    assert np.linalg.norm(v) > 0


def test_scheduled_failures_recover_and_metrics_count_live_nodes():
    ds = _sim({"faults.nodes": list(range(10)), "faults.fail_at": 5, "faults.recover_at": 15}, iterations=30)
    lf = ds.live_fraction.values[0]
    assert np.all(lf[:5] == 1) and np.all(lf[5:15] == 0.8) and np.all(lf[15:] == 1)
    assert np.all(ds.component.values[0] <= 1) and np.all(ds.component.values[0] > 0)


def test_metrics_skip_failed_nodes():
    """Static, non-cooperative, one run: the other nodes do exactly what they did when node 0 dies,
    so 9 MSD_live = 10 MSD_all - ||w~_0||^2 (node 0's error from the all-nodes run)."""
    cfg = presets.static().replace(**{"simulation.algorithms": ["noncooperative"], "simulation.theory": False})
    live = diffswarm.simulate_static(cfg.replace(**{"faults.nodes": [0]}), runs=1, iterations=50)
    full = diffswarm.simulate_static(cfg, runs=1, iterations=50)
    e0 = (full.w_error.values[0, :, 0] ** 2).sum(-1)
    np.testing.assert_allclose(9 * live.msd.values[0], 10 * full.msd.values[0] - e0, rtol=1e-10)
    np.testing.assert_allclose(live.w_error.values[0, :, 0], np.broadcast_to(live.w_error.values[0, 0, 0], (50, 2)))  # w stays 0


# ----------------------------------------------------------------------------------------------
# adversaries and robust combining


def test_robust_combiners_are_the_median_and_trimmed_mean():
    rng = np.random.default_rng(0)
    x = rng.random((2, 30, 2)) * 5
    table = geometric(x, "radius", 2.0, 0).table
    psi = rng.normal(size=(2, 30, 2))
    med = diffusion.robust_combine(psi, table, "median", 0.0)
    trim = diffusion.robust_combine(psi, table, "trimmed_mean", 0.25)
    for b in range(2):
        for k in range(30):
            idx, valid = table.padded()
            vals = np.vstack([psi[b, k], psi[b, idx[b, k][valid[b, k]]]])
            np.testing.assert_allclose(med[b, k], np.median(vals, axis=0), rtol=1e-14)
            n = len(vals)
            cut = int(np.floor(0.25 * n))
            s = np.sort(vals, axis=0)
            np.testing.assert_allclose(trim[b, k], s[cut:n - cut].mean(axis=0), rtol=1e-13)


def test_decoy_attack_pulls_uniform_atc_and_the_median_resists():
    changes = {"adversaries.nodes": [1, 2, 3, 4, 5], "adversaries.attack": "decoy", "adversaries.decoy": [0.0, 120.0],
               "simulation.algorithms": ["atc", "atc-median"]}
    ds = _sim(changes, runs=3, iterations=300)
    clean = _sim({"simulation.algorithms": ["atc", "atc-median"]}, runs=3, iterations=300)
    atc, med = ds.msd.values[:, -50:].mean(axis=1)
    assert atc > 100 * clean.msd.values[0, -50:].mean()
    assert med < atc


def test_honest_metrics_and_forged_messages():
    """Adversaries sense and move honestly; the metrics leave them out; a 'bias' of 0 forges nothing."""
    zero = _sim({"adversaries.nodes": [3], "adversaries.attack": "bias", "adversaries.bias": [0.0, 0.0],
                 "simulation.algorithms": ["noncooperative"]}, iterations=20)
    ref = _sim({"simulation.algorithms": ["noncooperative"]}, iterations=20)
    assert not np.array_equal(zero.msd_run.values, ref.msd_run.values)  # 49 honest nodes averaged, not 50
    same = _sim({"adversaries.nodes": [3], "adversaries.attack": "bias", "adversaries.bias": [0.0, 0.0]}, iterations=20)
    other = _sim({"adversaries.nodes": [3], "adversaries.attack": "bias", "adversaries.bias": [5.0, 0.0]}, iterations=20)
    assert not np.array_equal(same.msd_run.values, other.msd_run.values)


def test_adversary_fraction_is_drawn_per_run():
    from diffswarm.core.inputs import InputContext

    rows = diffswarm.core.batch.Batch(1, (diffswarm.algorithms.ALGORITHMS["atc"],), 4).rows(range(4), 1)
    ctx = InputContext(rows, 50, 2, {}, 9)
    liars = faults.attack(0, ctx, kind="decoy", fraction=0.2, decoy=(0.0, 0.0)).adversary
    assert np.all(liars.sum(axis=1) == 10)
    assert len({tuple(np.flatnonzero(r)) for r in liars}) == 4  # a different set in each run


# ----------------------------------------------------------------------------------------------
# static networks: faults, and tracking theory against simulation


def _tracking(runs, iterations, factors):
    from diffswarm.static import tracking_sweep

    cfg = presets.tracking().replace(**{"simulation.runs": runs, "simulation.iterations": iterations})
    return tracking_sweep(cfg, factors=factors, grid=3)


@pytest.mark.slow  # 15 s; the default suite checks tracking theory in tests/test_tracking_theory.py
def test_static_random_walk_tracking_matches_theory_at_three_steps():
    """Steady-state tracking MSD of noncooperative, ATC and CTA: simulation against the exact tier
    within 3 % and 4 standard errors at a small, the optimal and a large step (0.5x, 1x, 4x ATC's
    optimal step). The U-shape: the optimum lies below both."""
    _check_tracking(_tracking(120, 1500, (0.5, 1.0, 4.0)))


@pytest.mark.slow
def test_static_random_walk_tracking_matches_theory_across_the_u():
    """The same at five steps from 0.25x to 4x the optimum, with the tracking preset's 100 runs x 3000."""
    _check_tracking(_tracking(100, 3000, (0.25, 0.5, 1.0, 2.0, 4.0)))


def _check_tracking(sw):
    m, se, th = sw.msd_steady.values, sw.msd_steady_se.values, sw.msd_steady_theory.values
    assert np.all(np.abs(m / th - 1) < 0.03), m / th - 1
    assert np.all(np.abs(m - th) < 4 * se + 1e-3 * th)
    j = list(sw.algorithm.values).index("atc")  # the U-shape
    best = list(sw.mu.values).index(sw.mu.values[np.argmin(np.abs(sw.mu.values - sw.mu_opt.values[j]))])
    assert np.all(th[j, best] <= th[j]) and th[j, best] < th[j, 0] and th[j, best] < th[j, -1]


def test_static_faults_and_adversaries_run_and_count_live_honest_nodes():
    cfg = presets.static().replace(**{"simulation.runs": 5, "simulation.iterations": 200, "simulation.algorithms": ["atc", "atc-median"],
                                      "faults.p_link": 0.2, "faults.nodes": [0], "faults.fail_at": 50,
                                      "adversaries.nodes": [1], "adversaries.attack": "noise", "adversaries.sigma": 1.0})
    ds = diffswarm.simulate_static(cfg)
    assert np.all(ds.live_fraction.values[0, :50] == 1) and np.all(ds.live_fraction.values[0, 50:] == 0.9)
    assert "msd_steady_theory" not in ds and "no faults or adversaries" in ds.attrs["theory_not_computed"]
    assert np.all(np.isfinite(ds.msd.values))


# ----------------------------------------------------------------------------------------------
# presets, CLI and bad input


def test_world_presets_have_their_changes():
    assert pursuit.changes(presets.pursuit()) == ("pursuit",)
    assert pursuit.changes(presets.pursuit_evasive()) == ("pursuit",)
    assert pursuit.changes(presets.faults()) == ("faults",)
    assert pursuit.changes(presets.attack()) == ("attack",)
    for p in (presets.pursuit(), presets.faults(), presets.attack()):
        for k in pursuit.changes(p):
            assert pursuit.changes(pursuit.baseline(p, k)) == ()


@pytest.mark.parametrize("preset", ["pursuit", "faults", "attack"])
def test_run_writes_the_world_figures(preset, tmp_path, capsys):
    cfg = tmp_path / "s.toml"
    assert main(["config", "--preset", preset]) == 0
    cfg.write_text(capsys.readouterr().out)
    assert main(["run", str(cfg), "--out", str(tmp_path / "o"), "--runs", "2", "--iterations", "120", "--quiet",
                 "--set", "simulation.snapshots=[1, 100]"]) == 0
    name = {"pursuit": "fig_pursuit.png", "faults": "fig_faults.png", "attack": "fig_attack.png"}[preset]
    assert (tmp_path / "o" / name).stat().st_size > 10_000
    text = (tmp_path / "o" / "summary.md").read_text()
    assert "## Against the baseline" in text
    assert "(linear " in text and "no SE: per-run curves" not in text  # the CLI keeps the baselines' runs: costs get 2 SE


BAD = [
    ({"faults.p_fail": 1.5}, "faults.p_fail"),
    ({"faults.p_link": -0.1}, "faults.p_link"),
    ({"faults.p_outlier": 2.0}, "faults.p_outlier"),
    ({"adversaries.fraction": 1.0}, "adversaries.fraction"),
    ({"adversaries.fraction": 0.99}, "adversaries.fraction"),  # rounds to every node
    ({"adversaries.nodes": list(range(50))}, "adversaries.nodes"),
    ({"adversaries.nodes": [50]}, "adversaries.nodes"),
    ({"target.trajectory": "waypoints", "target.waypoints": [[1.0, float("nan")]]}, "target.waypoints[0][1]"),
    ({"target.trajectory": "waypoints", "target.waypoints": [[1.0, 2.0, 3.0]]}, "target.waypoints[0]"),
    ({"target.trajectory": "waypoints"}, "target.waypoints"),
    ({"target.velocity": [float("inf"), 0.0]}, "target.velocity[0]"),
    ({"target.capture_radius": 0.0}, "target.capture_radius"),
    ({"target.capture_radius": -1.0}, "target.capture_radius"),
    ({"faults.nodes": [50]}, "faults.nodes"),
    ({"faults.nodes": [1], "faults.fail_at": 5, "faults.recover_at": 5}, "faults.recover_at"),
    ({"target.trajectory": "spiral"}, "target.trajectory"),
    ({"adversaries.attack": "lie"}, "adversaries.attack"),
]


@pytest.mark.parametrize("changes, field", BAD, ids=[b[1] + str(j) for j, b in enumerate(BAD)])
def test_bad_world_input_names_the_field(changes, field):
    with pytest.raises(ConfigError) as e:
        presets.paper().replace(**changes)
    assert e.value.path == field, e.value


def test_bad_static_world_input_names_the_field():
    with pytest.raises(ConfigError) as e:
        diffswarm.simulate_static(presets.static().replace(**{"faults.nodes": [10]}), runs=1, iterations=5)
    assert e.value.path == "faults.nodes"
    with pytest.raises(ConfigError) as e:
        presets.static().replace(**{"data.q2": 0.1, "data.change_at": 5})
    assert e.value.path == "data.q2"


def test_cli_bad_world_input_exits_2_with_one_line(tmp_path, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[faults]\np_link = 1.5\n")
    assert main(["run", str(cfg), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "faults.p_link" in err and not (tmp_path / "o").exists()
