"""Hardening: every bad input refused in one line before anything runs, valid edge cases run, output
sets written whole (errors on writing and kill -9 leave the earlier set), sizes checked up front."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

import diffswarm
from diffswarm import Config, StaticConfig
from diffswarm.cli import main
from diffswarm.core import budget
from diffswarm.core.outputs import MARK, read_mark
from diffswarm.errors import ConfigError
from diffswarm.scenario import load_config
from diffswarm.scenario.schema import Bool, Choice, Int, ListOf, Real, Text, rule_registry


def _err(capsys):
    return capsys.readouterr().err


def one_line_error(capsys, *needles):
    err = _err(capsys)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


# ----------------------------------------------------------------------------------------------
# the bad-input corpus: every field of both scenarios, wrong types, NaN, inf, integral floats, out of range.
# Every case is checked where it is refused, the scenario loader the CLI uses (one test per kind: about
# 0.2 s for all of them); one case per constraint class and kind of bad value goes through the CLI's main()
# as well, for the one line on stderr, exit status 2 and nothing written.


def _outside(check, step, text):
    """Values one ``step`` past each bound of ``check``, written by ``text``."""
    return ([(text(check.lo - step), "below range")] if check.lo is not None else []) + \
           ([(text(check.hi + step), "above range")] if check.hi is not None else [])


def _bad_values(check):
    """(TOML text, what) pairs that ``check`` must refuse."""
    out = []
    if isinstance(check, Bool):
        out += [('"yes"', "string"), ("1", "integer")]
    elif isinstance(check, Int):
        out += [('"3"', "string"), ("2.0", "integral float"), ("nan", "NaN"), ("inf", "infinity"), ("true", "bool")]
        out += _outside(check, 1, str)
    elif isinstance(check, Real):
        out += [('"0.5"', "string"), ("nan", "NaN"), ("inf", "infinity"), ("-inf", "-infinity"), ("true", "bool")]
        out += _outside(check, 1.0, repr)
    elif isinstance(check, Choice):
        out += [("3.5", "number"), ('"no-such-choice"', "unknown name")]
        options = check.options
        if options and all(isinstance(o, int) and not isinstance(o, bool) for o in options):
            # a choice of integers (network.dim): an allowed value written as a float, and a bool
            out += [(repr(float(options[0])), "integral float"), ("true", "bool")]
    elif isinstance(check, Text):
        out += [("3", "number"), ("[1]", "list")]
    elif isinstance(check, ListOf):
        out += [('"x"', "string"), ("{a = 1}", "table")]
        inner = [v for v, _ in _bad_values(check.item)]
        if inner:
            out.append((f"[{inner[0]}]", "bad item"))
    return out


#: cases about a key that does not exist: the message names the key (there is no value to show)
UNKNOWN_KEYS = {"a key, not a table", "an unknown rule", "an unknown parameter"}


def _corpus(kind):
    """(section, key, TOML value, what, constraint class) for every field of the scenario ``kind``."""
    cases = []
    for sec_field in dataclasses.fields(kind):
        sec = sec_field.default_factory()
        for f in dataclasses.fields(sec):
            if f.metadata.get("tables"):  # a section's rule tables: [stepsize.RULE] or [orders.ORDER], each parameter its own constraint
                cases += [(sec.name, f.name, "1", "a key, not a table", "rules"),
                          (sec.name, "nlmz", "{eps = 1.0}", "an unknown rule", "rules")]
                for rule, r in rule_registry(f.metadata["registry"]).items():  # every declared parameter of every rule
                    for k, p in r.declared.items():
                        cases.append((sec.name, f"{rule}.{k}z", "1.0", "an unknown parameter", "rules"))
                        check = p.metadata["check"]
                        cases += [(sec.name, f"{rule}.{k}", value, what, "rule " + type(check).__name__) for value, what in _bad_values(check)]
                continue
            check = f.metadata["check"]
            cases += [(sec.name, f.name, value, what, type(check).__name__) for value, what in _bad_values(check)]
    return cases


CORPUS = [("run", Config, c) for c in _corpus(Config)] + [("static", StaticConfig, c) for c in _corpus(StaticConfig)]


def _shown(case):
    """What the message must contain: the field's name and, for a bad value, "got <the value>" (the item's
    value for a list with a bad item; a float may be shown in %g form)."""
    sec, name, value, what, _ = case
    if what in UNKNOWN_KEYS:
        return f"{sec}.{name}", None
    v = tomllib.loads(f"v = {value}")["v"]
    if what == "bad item":
        return f"{sec}.{name}[0]", v[0]
    return f"{sec}.{name}", v


def _names_field_and_value(case, message):
    """Does ``message`` name the case's field and show its value?"""
    field, value = _shown(case)
    if field not in message:
        return False
    if value is None:
        return True
    shown = {repr(value)} | ({f"{value:g}"} if isinstance(value, float) else set())
    return any(f"got {s}" in message for s in shown)


def test_the_corpus_covers_every_field():
    fields = {(k.__name__, s, f) for _, k, (s, f, *_) in CORPUS} | {(k.__name__, s, "rules") for _, k, (s, f, *_) in CORPUS
                                                                   if "." in f}
    for kind in (Config, StaticConfig):
        for sec_field in dataclasses.fields(kind):
            sec = sec_field.default_factory()
            for f in dataclasses.fields(sec):
                assert (kind.__name__, sec.name, f.name) in fields, (kind.__name__, sec.name, f.name)
    assert len(CORPUS) > 500
    assert ("network", "dim", "2.0", "integral float", "Choice") in [c for _, _, c in CORPUS]


@pytest.mark.parametrize("kind", [Config, StaticConfig], ids=["run", "static"])
def test_bad_input_corpus_is_refused_by_the_loader(kind, tmp_path):
    """Every case of the corpus, read by the CLI's loader: a ConfigError naming the field and the value."""
    wrong = []
    for n, (_, _k, case) in enumerate(c for c in CORPUS if c[1] is kind):
        sec, name, value, what, _ = case
        path = tmp_path / f"{n}.toml"
        path.write_text(f"[{sec}]\n{name} = {value}\n")
        try:
            load_config(path, kind)
        except ConfigError as exc:
            if not _names_field_and_value(case, str(exc)):
                wrong.append((case, str(exc)))
        else:
            wrong.append((case, "accepted"))
    assert not wrong, wrong


def _first_per(cases, key):
    """The first case of each ``key(case)``, in the corpus's order."""
    first = {}
    for c in cases:
        first.setdefault(key(c[2]), c)
    return list(first.values())


#: through main(): the first mobile case of each (constraint class, kind of bad value), and the first
#: static case of each constraint class
CLI_CASES = (_first_per([c for c in CORPUS if c[0] == "run"], lambda c: (c[4], c[3]))
             + _first_per([c for c in CORPUS if c[0] == "static"], lambda c: c[4]))


@pytest.mark.parametrize("command, kind, case", CLI_CASES, ids=lambda v: None if not isinstance(v, tuple) else f"{v[0]}.{v[1]}={v[2]}")
def test_bad_input_through_the_cli(command, kind, case, tmp_path, capsys):
    sec, name, value, what, _ = case
    cfg = tmp_path / "c.toml"
    cfg.write_text(f"[{sec}]\n{name} = {value}\n")
    out = tmp_path / "out"
    assert main([command, str(cfg), "--out", str(out), "--quiet"]) == 2, what
    line = one_line_error(capsys, f"{sec}.{name}")
    assert _names_field_and_value(case, line), line
    assert not out.exists()


def test_the_cli_cases_cover_every_constraint_and_kind_of_bad_value():
    assert {(c[4], c[3]) for _, _, c in CLI_CASES} == {(c[4], c[3]) for _, _, c in CORPUS}
    assert {cmd for cmd, _, _ in CLI_CASES} == {"run", "static"}
    assert len(CLI_CASES) < 60


# ----------------------------------------------------------------------------------------------
# valid edge cases


def test_one_iteration_one_node_no_and_duplicate_snapshots(tmp_path, capsys):
    assert main(["reproduce", "--runs", "2", "--iterations", "1", "--out", str(tmp_path / "a"), "--quiet"]) == 0
    assert {"fig3_maneuvers.png", "results.nc", "summary.md", MARK} <= {p.name for p in (tmp_path / "a").iterdir()}
    cfg = diffswarm.presets.paper().replace(**{"network.nodes": 1, "simulation.snapshots": []})
    ds = diffswarm.simulate(cfg, runs=3, iterations=20)
    assert ds.sizes["snapshot"] == 0 and np.isfinite(ds.msd.values).all()
    cfg = diffswarm.presets.paper().replace(**{"simulation.snapshots": [10, 5, 5]})
    assert cfg.simulation.snapshots == (5, 10)
    assert list(diffswarm.simulate(cfg, runs=2, iterations=20).snapshot.values) == [5, 10]


def test_integral_floats_are_refused_and_numpy_integers_accepted():
    with pytest.raises(ConfigError, match=r"simulation.runs: .* got 1e\+300 \(a float"):
        Config.from_toml("[simulation]\nruns = 1e300\n")
    with pytest.raises(ConfigError, match="network.nodes"):
        Config.from_toml("[network]\nnodes = 1e20\n")
    assert Config().replace(**{"simulation.runs": np.int64(7)}).simulation.runs == 7


def test_big_seeds_and_run_ids_are_stored_without_loss(tmp_path):
    seed = 2**100 + 7
    ds = diffswarm.simulate(runs=[2**40, 3], iterations=3, seed=seed)
    diffswarm.save_results(ds, tmp_path / "r.nc")
    back = diffswarm.load_results(tmp_path / "r.nc")
    assert back.attrs["seed"] == str(seed) and list(back.run.values) == [2**40, 3]
    assert back.run.dtype == np.int64
    np.testing.assert_array_equal(back.msd.values, ds.msd.values)
    with pytest.raises(ConfigError, match="simulation.seed"):
        Config().replace(**{"simulation.seed": 2**128})


# ----------------------------------------------------------------------------------------------
# sizes


def test_memory_preflight_refuses_with_the_estimate(tmp_path, capsys):
    text = Config().replace(**{"network.nodes": 10**8, "simulation.snapshots": []}).to_toml()
    (tmp_path / "big.toml").write_text(text)
    assert main(["run", str(tmp_path / "big.toml"), "--out", str(tmp_path / "o"), "--runs", "1", "--iterations", "2"]) == 2
    one_line_error(capsys, "network.nodes", "needs about", "GiB", "available")
    assert main(["reproduce", "--runs", "10000000", "--out", str(tmp_path / "o")]) == 2
    one_line_error(capsys, "simulation.runs", "needs about")
    with pytest.raises(ConfigError, match="needs about .* graph"):
        diffswarm.simulate_static(diffswarm.presets.static().replace(**{"graph.nodes": 10**5}), runs=1)
    assert not (tmp_path / "o").exists()
    parts, fields = diffswarm.mobile.memory_needed(diffswarm.presets.paper(), 1, 50)
    assert budget.check(parts, fields, available=10 * 2**30) == sum(parts.values())
    with pytest.raises(ConfigError, match="needs about"):
        budget.check(parts, fields, available=sum(parts.values()))


def test_config_files_are_read_up_to_a_cap(tmp_path, capsys):
    assert main(["run", "/dev/zero", "--out", str(tmp_path / "o")]) == 2
    one_line_error(capsys, "larger than 64 MiB")
    assert main(["run", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    one_line_error(capsys, "is a folder")


# ----------------------------------------------------------------------------------------------
# output sets


def _files(out):
    return {p.name: p.read_bytes() for p in Path(out).iterdir()}


def test_outputs_are_a_marked_set_replaced_as_a_whole(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["reproduce", "--runs", "2", "--iterations", "20", "--out", str(out), "--quiet"]) == 0
    mark = read_mark(out)
    assert mark["status"] == "complete" and mark["seed"] == "2016" and set(mark["files"]) == set(_files(out)) - {MARK}
    assert mark["config"] == Config.from_toml(mark["config"]).to_toml()
    assert main(["reproduce", "--runs", "2", "--iterations", "20", "--out", str(out), "--quiet"]) == 2
    one_line_error(capsys, "pass --force")
    (out / "notes.txt").write_text("the user's, not the run's")
    assert main(["reproduce", "--runs", "2", "--iterations", "30", "--out", str(out), "--quiet", "--force"]) == 2
    one_line_error(capsys, "'notes.txt', which the earlier run did not write")
    assert (out / "notes.txt").read_text() == "the user's, not the run's"
    (out / "notes.txt").unlink()
    # a file of the earlier set that this run does not write goes with the set (replaced as a whole)
    mark = read_mark(out)
    mark["files"].append("fig_pursuit.png")
    (out / MARK).write_text(json.dumps(mark))
    (out / "fig_pursuit.png").write_bytes(b"old world figure")
    assert main(["reproduce", "--runs", "2", "--iterations", "30", "--seed", "5", "--out", str(out), "--quiet", "--force"]) == 0
    assert "fig_pursuit.png" not in _files(out) and read_mark(out)["seed"] == "5"
    assert not list(tmp_path.glob(".o.*"))


def test_a_folder_that_appears_while_computing_is_not_replaced(tmp_path):
    from diffswarm.core.outputs import OutputError, OutputSet

    out = tmp_path / "fresh"
    s = OutputSet(out, force=False, command="test")
    s.check()
    tmp = s.begin()
    (tmp / "results.nc").write_text("new")
    out.mkdir()
    (out / "thesis.tex").write_text("keep")  # another process made it meanwhile
    with pytest.raises((OutputError, diffswarm.OutputExistsError), match="appeared while this run computed"):
        s.commit("config", 1)
    assert (out / "thesis.tex").read_text() == "keep" and not tmp.exists()


def test_a_folder_that_is_not_a_set_is_never_replaced(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("keep")
    assert main(["reproduce", "--runs", "2", "--iterations", "5", "--out", str(mine), "--force", "--quiet"]) == 2
    one_line_error(capsys, "not a diffswarm output folder")
    assert (mine / "thesis.tex").read_text() == "keep"
    (tmp_path / "file").write_text("x")
    assert main(["reproduce", "--runs", "2", "--iterations", "5", "--out", str(tmp_path / "file"), "--quiet"]) == 2
    one_line_error(capsys, "is a file")
    (tmp_path / "empty").mkdir()
    assert main(["reproduce", "--runs", "2", "--iterations", "5", "--out", str(tmp_path / "empty"), "--quiet"]) == 0


def test_an_error_while_writing_leaves_the_earlier_set_untouched(tmp_path, capsys, monkeypatch):
    out = tmp_path / "o"
    assert main(["reproduce", "--runs", "2", "--iterations", "20", "--out", str(out), "--quiet"]) == 0
    before = _files(out)
    from diffswarm import plots

    def broken(ds, folder, *figure_options):
        (Path(folder) / "fig2_msd.png").write_bytes(b"half a figure")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(plots, "paper_figures", broken)
    assert main(["reproduce", "--runs", "2", "--iterations", "30", "--out", str(out), "--force", "--quiet"]) == 2
    one_line_error(capsys, "No space left on device", "unchanged")
    assert _files(out) == before
    assert not list(tmp_path.glob(".o.*"))
    monkeypatch.setattr(plots, "paper_figures", lambda ds, folder, *figure_options: 1 / 0)  # a bug in a figure: one line too
    assert main(["reproduce", "--runs", "2", "--iterations", "30", "--out", str(out), "--force", "--quiet"]) == 2
    one_line_error(capsys, "ZeroDivisionError")
    assert _files(out) == before


@pytest.mark.parametrize("delays", [(0.3, 1.6, 2.8), pytest.param((1.0, 2.2, 3.4), marks=pytest.mark.slow)])
def test_kill_9_leaves_the_old_set_or_the_new_one(tmp_path, delays):
    """Killed at start-up, while computing and while writing: --out holds one whole set."""
    out = tmp_path / "o"
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    cmd = [sys.executable, "-m", "diffswarm.cli", "reproduce", "--runs", "2", "--out", str(out), "--quiet", "--force"]
    subprocess.run(cmd + ["--iterations", "20", "--seed", "1"], env=env, check=True)
    seen = set()
    for k, delay in enumerate(delays):
        proc = subprocess.Popen(cmd + ["--iterations", "20", "--seed", str(10 + k)], env=env)
        time.sleep(delay)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        mark = read_mark(out)
        assert mark is not None and mark["status"] == "complete"
        assert set(mark["files"]) == set(_files(out)) - {MARK}  # the set the mark describes, whole
        ds = diffswarm.load_results(out / "results.nc")
        assert ds.attrs["seed"] == mark["seed"]  # results and mark from the same run
        seen.add(mark["seed"])
    assert seen <= {"1"} | {str(10 + k) for k in range(len(delays))}  # only sets these runs wrote


def test_static_divergence_factor():
    cfg = diffswarm.presets.static().replace(**{"simulation.algorithms": ["atc"], "diffusion.combination": "adaptive_relative_variance",
                                                "diffusion.mu": [40.0], "simulation.runs": 2, "simulation.iterations": 400})
    early = diffswarm.simulate_static(cfg, raise_on_divergence=False)
    late = diffswarm.simulate_static(cfg.replace(**{"simulation.divergence_factor": 0.0}), raise_on_divergence=False)
    assert "divergence_factor" in early.attrs["diverged"] and "non-finite" in late.attrs["diverged"]
    assert early.attrs["diverged_at_iteration"] < late.attrs["diverged_at_iteration"]
    with pytest.raises(ConfigError, match="simulation.divergence_factor"):
        cfg.replace(**{"simulation.divergence_factor": 0.5})


# ----------------------------------------------------------------------------------------------
# theory near the edge, and its arguments


def test_mean_square_radius_is_right_with_a_small_spectral_gap():
    from diffswarm import theory

    N, M = 13, 2  # N M = 26 > 24: the operator is applied, not built
    A = np.eye(N)  # no cooperation: the top eigenvalues are the nodes' own, nearly equal
    mu = 0.45 * (1 + 1e-7 * np.arange(N))
    ex = theory.ExactRecursion(A, A, mu, sigma_v2=0.1, sigma_u2=1.0, M=M)
    dense = float(np.max(np.abs(np.linalg.eigvals(ex.dense_operator()))))
    assert ex.radius() == pytest.approx(dense, rel=1e-9)
    # just past the edge of the fastest node (single-node rho = 1 at mu = 2 / (M + 2) = 0.5): refused
    edge = 2 / (M + 2)
    mu_past = np.full(N, 0.49)
    mu_past[-1] = edge * (1 + 1e-6)
    with pytest.raises(theory.UnstableError):
        theory.check_stability(A, A, mu_past, sigma_u2=1.0, sigma_v2=0.1, M=M)
    with pytest.raises(theory.UnstableError):
        theory.exact_msd(A, A, mu_past, sigma_u2=1.0, sigma_v2=0.1, M=M)
    assert np.isfinite(theory.exact_msd(A, A, np.full(N, 0.49), sigma_u2=1.0, sigma_v2=0.1, M=M).network)


@pytest.mark.parametrize("call, exc, needle", [
    (lambda t: t.first_order_msd(np.eye(3), np.eye(3), 0.1, 0.1, 1.0, 2), TypeError, "positional"),
    (lambda t: t.first_order_msd(np.eye(3), np.eye(3), 0.1, sigma_u2=1.0, sigma_v2=0.1), TypeError, "'M'"),
    (lambda t: t.exact_msd(np.eye(3), np.eye(3), 0.1, sigma_u2=1.0, sigma_v2=0.1, M=2.0), TypeError, "M must be an integer"),
    (lambda t: t.exact_msd(np.eye(3), np.eye(4), 0.1, sigma_u2=1.0, sigma_v2=0.1, M=2), ValueError, "C must be an N x N"),
    (lambda t: t.exact_msd(np.eye(3), np.eye(3), "0.1", sigma_u2=1.0, sigma_v2=0.1, M=2), TypeError, "mu must be a number"),
    (lambda t: t.check_stability(np.eye(3), np.eye(3), [0.1, 0.2], sigma_u2=1.0, sigma_v2=0.1, M=2), ValueError, "mu must be"),
    (lambda t: t.check_stability(np.eye(3), np.eye(3), 0.1, sigma_u2=1.0, sigma_v2=-0.1, M=2), ValueError, "sigma_v2 must be >= 0"),
    (lambda t: t.lyapunov_msd(np.eye(3), np.eye(3), 0.1, np.ones((3, 2)), sigma_v2=0.1), ValueError, "R_u must be"),
    (lambda t: t.single_node(0.1, M=2, sigma_u2=float("nan"), sigma_v2=0.1), ValueError, "sigma_u2 must be finite"),
    (lambda t: t.exact_msd(np.eye(3), np.eye(3), 0.1, sigma_u2=1.0, sigma_v2=0.1, M=2, order="xtc"), ValueError, "order"),
])
def test_theory_arguments_are_checked_by_name(call, exc, needle):
    from diffswarm import theory

    with pytest.raises(exc, match=needle):
        call(theory)


def test_simulate_static_takes_a_custom_A_and_C():
    cfg = diffswarm.presets.static().replace(**{"simulation.algorithms": ["atc"], "simulation.runs": 20, "simulation.iterations": 300})
    ref = diffswarm.simulate_static(cfg, runs=2, iterations=20)
    adj = ref.adjacency.values.astype(bool) | np.eye(ref.sizes["node_k"], dtype=bool)
    A = adj / adj.sum(axis=0)  # uniform: columns sum to one
    ds = diffswarm.simulate_static(cfg, A=A, C=A.T)
    np.testing.assert_array_equal(ds.A.values, A)
    np.testing.assert_array_equal(ds.C.values, A.T)
    assert "given by the caller" in ds.attrs["weights"]
    # the theory follows the given matrices: simulation and exact theory agree within the SE
    sim, se = float(ds.msd_steady.sel(algorithm="atc")), float(ds.msd_steady_se.sel(algorithm="atc"))
    assert abs(sim - float(ds.msd_steady_theory.sel(algorithm="atc"))) < 4 * se
    plain = diffswarm.simulate_static(cfg)
    assert not np.array_equal(plain.msd.values, ds.msd.values)
    bad = A * 1.1
    with pytest.raises(ValueError, match="A's column 0 sums to 1.1 .*A must be left-stochastic"):
        diffswarm.simulate_static(cfg, A=bad)
    with pytest.raises(ValueError, match=r"C's columns \(or its rows\) must each sum to 1"):
        diffswarm.simulate_static(cfg, C=A * 1.1)
    far = np.argwhere(~adj)[0]
    bad = A.copy()
    bad[tuple(far)] = 0.1
    with pytest.raises(ValueError, match="not linked"):
        diffswarm.simulate_static(cfg, A=bad)


@pytest.mark.parametrize("kw, exc, needle", [
    (dict(runs=2.5), ConfigError, "runs: must be an integer"),
    (dict(runs="3"), ConfigError, "runs: must be an integer"),
    (dict(chunk_runs=-1), ConfigError, "chunk_runs"),
    (dict(config="paper"), ConfigError, "config: must be a diffswarm scenario"),
    (dict(keep_runs="yes"), TypeError, "keep_runs must be True or False"),
    (dict(progress=1), TypeError, "progress must be True or False"),
    (dict(base_dir=3), TypeError, "base_dir must be a str or Path"),
    (dict(inputs=["target"]), TypeError, r"inputs\[0\] must be a stage"),
    (dict(seed=-1), ConfigError, "seed"),
])
def test_simulate_checks_its_arguments(kw, exc, needle):
    with pytest.raises(exc, match=needle):
        diffswarm.simulate(iterations=2, **({"runs": 2} | kw))


def test_save_and_load_check_their_arguments(tmp_path):
    ds = diffswarm.simulate(runs=2, iterations=3)
    with pytest.raises(TypeError, match="ds must be an xarray Dataset"):
        diffswarm.save_results({"a": 1}, tmp_path / "x.nc")
    with pytest.raises(TypeError, match="path must be a str or Path"):
        diffswarm.save_results(ds, 3)
    with pytest.raises(FileNotFoundError, match="no results file"):
        diffswarm.load_results(tmp_path / "nope.nc")
    (tmp_path / "d").mkdir()
    with pytest.raises(diffswarm.OutputExistsError):
        diffswarm.save_results(ds, tmp_path / "d")


def test_noise_free_static_network_runs(tmp_path, capsys):
    text = diffswarm.presets.static().replace(**{"data.sigma_v2": [0.0]}).to_toml()
    (tmp_path / "s.toml").write_text(text)
    assert main(["static", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--runs", "3", "--iterations", "200", "--quiet"]) == 0
    assert "noise-free" in (tmp_path / "o" / "summary.md").read_text()


def test_the_exchange_swaps_two_folders_atomically(tmp_path):
    from diffswarm.core.outputs import _exchange

    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    (a / "x").write_text("new")
    (b / "x").write_text("old")
    assert _exchange(a, b)  # Linux: renameat2(RENAME_EXCHANGE)
    assert (b / "x").read_text() == "new" and (a / "x").read_text() == "old"


def test_a_jump_inside_the_static_steady_window_is_refused():
    with pytest.raises(ConfigError, match=r"data.change_at: 150 falls inside the steady-state window \(iterations 100..199"):
        StaticConfig().replace(**{"simulation.iterations": 200, "simulation.steady_fraction": 0.5, "data.change_at": 150})
    ok = StaticConfig().replace(**{"simulation.iterations": 200, "simulation.steady_fraction": 0.5, "data.change_at": 100})
    assert ok.data.change_at == 100


def test_uninformed_nodes_and_long_integers():
    from diffswarm import theory

    mu = np.array([0.05, 0.0, 0.05])  # node 1 is uninformed
    A = np.full((3, 3), 1 / 3)
    assert np.isfinite(theory.exact_msd(A, A, mu, sigma_u2=1.0, sigma_v2=0.1, M=2).network)
    with pytest.raises(ValueError, match="mu must be > 0 at some node"):
        theory.exact_msd(A, A, np.zeros(3), sigma_u2=1.0, sigma_v2=0.1, M=2)
    with pytest.raises(ConfigError, match="malformed TOML"):
        Config.from_toml("[simulation]\nruns = " + "9" * 5000 + "\n")
