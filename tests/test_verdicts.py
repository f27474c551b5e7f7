"""Summaries claim only what they show (issue 22): no verdict from a diverged run, no "nan" where no
run captured or only one run ran, rankings with their uncertainty and groups the runs cannot tell
apart, and one sign convention for differences (summary, study report, difference API)."""

import json

import numpy as np
import pytest
import xarray as xr

import diffswarm
from diffswarm import presets, pursuit, summary
from diffswarm.core import stats
from diffswarm.core.stats import SIGN_CONVENTION
from diffswarm.errors import SimulationDiverged
from diffswarm.study import analysis, report

CFG = presets.paper()
DECIDED = ("**HELD**", "**NOT HELD**", "**PARTLY HELD**", "**CANNOT TELL**")


def _mobile(runs=10, T=250, algs=("atc", "proposed"), scale=(1.0, 0.5), arrival_shift=-5.0, seed=11):
    """A mobile result with per-run curves whose answer is known: algorithm k's MSD is scale[k] x a
    common per-run curve (times a little noise of its own); the proposed swarm arrives earlier."""
    rng = np.random.default_rng(seed)
    it = np.arange(T)
    common = 10.0 ** (2 - it / 100)[None, :] * rng.uniform(0.5, 1.5, (runs, T))
    msd = np.stack([s * common * rng.uniform(0.97, 1.03, (runs, T)) for s in scale])
    arr = 190 + rng.normal(0, 1, runs)
    capture = np.stack([arr + (arrival_shift if a == "proposed" else 0) + rng.normal(0, 0.1, runs) for a in algs])
    nbrs = np.stack([(2.0 if a == "proposed" else 4.0) + rng.normal(0, 0.05, (runs, T)) for a in algs])
    A = len(algs)
    data = {"msd_run": (("algorithm", "run", "iteration"), msd), "msd": (("algorithm", "iteration"), msd.mean(1)),
            "msd_db": (("algorithm", "iteration"), 10 * np.log10(msd.mean(1))),
            "capture": (("algorithm", "run"), capture), "mean_speed": (("algorithm", "iteration"), np.full((A, T), 1.6)),
            "neighbors_run": (("algorithm", "run", "iteration"), nbrs), "neighbors": (("algorithm", "iteration"), nbrs.mean(1)),
            "messages": (("algorithm", "iteration"), np.full((A, T), 1000.0)),
            "step_size": (("algorithm", "iteration"), np.tile(np.where(it > 200, 0.05, np.minimum(0.5 * 1.05 ** (it + 1), 1.0)), (A, 1))),
            "diverged_at": (("algorithm", "run"), np.full((A, runs), -1))}
    return xr.Dataset(data, coords={"algorithm": list(algs), "iteration": it, "run": np.arange(runs)},
                      attrs={"capture_radius": 10.0, "runs": runs, "seed": "1", "diffswarm_version": "test"})


# ---- no verdict without evidence -----------------------------------------------------------------


def test_a_diverged_run_gives_no_verdict():
    """A real run that diverges (a huge step): the summary says 'not decided' for every claim."""
    cfg = CFG.replace(**{"diffusion.mu": 50.0, "stepsize.mu_max": 50.0})
    with pytest.raises(SimulationDiverged) as info:
        diffswarm.simulate(cfg, runs=2, iterations=20, keep_runs=True)
    ds, i = info.value.partial, info.value.iteration
    claims = summary.check_claims(ds, cfg)
    assert len(claims) == 4 and not any(c.decided for c in claims)
    assert all(c.verdict.startswith(f"not decided: the run diverged at iteration {i}") for c in claims)
    text = summary.render(ds, cfg)
    assert text.count(f"**not decided: the run diverged at iteration {i}") == 4
    assert not any(v in text for v in DECIDED)


def test_a_partly_diverged_run_gives_no_verdict_either():
    ds = _mobile()
    assert {c.verdict for c in summary.check_claims(ds, CFG)} == {"HELD"}  # complete: the known answer
    at = ds.diverged_at.values.copy()
    at[1, 3] = 120  # proposed, run 3 diverged at i = 120
    ds["diverged_at"] = (("algorithm", "run"), at)
    claims = summary.check_claims(ds, CFG)
    assert {c.verdict for c in claims} == {"not decided: only 9 of 10 runs completed (the others diverged, the first at iteration 120)"}
    assert not any(v in summary.render(ds, CFG) for v in DECIDED)


def test_no_run_captured_says_so_instead_of_nan():
    cfg = presets.PRESETS["pursuit"]()
    ds = diffswarm.simulate(cfg, runs=2, iterations=20, keep_runs=True)
    base = pursuit.baselines(cfg, diffswarm.simulate, runs=2, iterations=20, keep_runs=True)
    text = summary.world_summary(ds, base)
    assert text.count("no run captured (0 of 2)") == 4  # both algorithms, moving and still target
    assert "nan" not in text
    table = text.split("### Moving target")[1].split("\n\n")[1].splitlines()[2:]
    assert len(table) == 2 and all(" (linear " in row and " ± " in row for row in table)  # the cost carries its paired 2 SE
    assert summary.capture_text([np.nan, 193.0, np.nan]) == "193.0 (one run: no s.e.) (1 of 3 runs capture)"


def test_one_run_says_no_standard_error_instead_of_nan():
    ds = xr.Dataset({"msd_steady": ("algorithm", [1e-3]), "msd_steady_se": ("algorithm", [np.nan]),
                     "msd_steady_theory": ("algorithm", [1.1e-3]), "msd": (("algorithm", "iteration", "node_k"), np.ones((1, 5, 3)))},
                    coords={"algorithm": ["atc"]}, attrs={"runs": 1, "seed": "1", "diffswarm_version": "test"})
    text = summary.static_summary(ds)
    assert "no s.e. (one run)" in text and "(one run: no s.e.)" in text and "nan" not in text
    assert "one run: no s.e." in summary.algorithm_table(_mobile(runs=1))


# ---- rankings carry their uncertainty ------------------------------------------------------------


def test_overlapping_entries_are_grouped_and_separated_ones_ranked():
    # "tie" is "low" within its own 3 % noise; "high" is twice as large
    ds = _mobile(algs=("high", "tie", "low"), scale=(2.0, 1.0, 1.0))
    lines = summary.ranking(ds, ["high", "tie", "low"])
    ranks = [s for s in lines if s[:2] in ("1.", "2.", "3.")]
    assert len(ranks) == 2
    assert ranks[0].startswith("1. ") and "**tie**" in ranks[0] and "**low**" in ranks[0] and ": cannot tell" in ranks[0]
    assert ranks[1].startswith("2. **high**") and "cannot tell" not in ranks[1]
    assert "± 2 SE" in lines[0] and SIGN_CONVENTION in lines[0]
    # the difference quoted is the higher group's best minus the lower's: positive
    first = min(("tie", "low"), key=lambda a: summary._tail_db(ds, a))
    assert f"high - {first}: +3.0 dB" in ranks[1]


def test_tiers_compare_each_entry_with_its_tiers_best():
    # a chain of small steps: b cannot be told from a, nor c from b, but c is told from a
    m, se = [0.0, 1.0, 2.0, 9.0], 0.6
    groups = stats.tiers(m, lambda i, j: (m[i] - m[j], se))
    assert groups == [[0, 1], [2], [3]]
    assert stats.tiers([3.0, np.inf, 1.0], lambda i, j: (0.0, np.nan)) == [[2, 0]]  # no SE: cannot tell; +inf left out


# ---- one sign convention -------------------------------------------------------------------------


def _study(runs=30, seed=3):
    """A two-point study in which 'a' is known lower than 'b' (by 20 %, run by run)."""
    rng = np.random.default_rng(seed)
    b = rng.uniform(0.5, 1.5, (2, runs))
    a = 0.8 * b + rng.normal(0, 0.01, (2, runs))
    run = np.stack([a, b], axis=1)
    return xr.Dataset({"msd_steady_run": (("diffusion.mu", "algorithm", "run"), run),
                       "msd_steady": (("diffusion.mu", "algorithm"), run.mean(-1)),
                       "msd_steady_se": (("diffusion.mu", "algorithm"), run.std(-1, ddof=1) / np.sqrt(runs))},
                      coords={"diffusion.mu": [0.1, 0.2], "algorithm": ["a", "b"], "run": np.arange(runs)},
                      attrs={"dims": json.dumps(["diffusion.mu"]), "runs": runs, "seed": 1, "kind": "static",
                             "diffswarm_version": "test", "tasks_done": 1, "tasks_total": 1, "complete": 1,
                             "study": json.dumps({"settings": {"base": "static"}, "base": {},
                                                  "dims": [{"name": "diffusion.mu", "axes": [{"path": "diffusion.mu", "values": [0.1, 0.2]}]}]})})


def test_the_sign_of_a_known_difference_is_first_named_minus_second():
    ds = _study()
    d = analysis.difference(ds, "msd_steady", "algorithm", "a", "b")
    assert (d["mean"] < 0).all() and d.attrs["sign_convention"] == SIGN_CONVENTION
    assert (d["n"] == 30).all() and d.attrs["first"] == "a" and d.attrs["second"] == "b"
    assert (analysis.difference(ds, "msd_steady", "algorithm", "b", "a")["mean"] > 0).all()
    gap = 10 * np.log10(1.25)  # b is 1.25 x a
    c = report.compare(ds, "b", "a")
    np.testing.assert_allclose(c["diff_db"], gap, atol=0.02)  # b - a > 0: b is higher
    assert c["higher"].all() and np.all(c["mean"] > 0)
    text = report.summary(ds)
    assert SIGN_CONVENTION in text and f"b - a in msd_steady (dB; negative: b lower): from +{gap:.2f}" in text
    # the mobile summary: proposed arrives 5 iterations earlier, so proposed - ATC is negative
    claims = {c.figure: c for c in summary.check_claims(_mobile(), CFG)}
    assert "proposed - ATC -5.0" in claims["Fig. 3"].detail and claims["Fig. 3"].verdict == "HELD"
    assert SIGN_CONVENTION in summary.render(_mobile(), CFG)


def test_an_incomplete_study_does_not_answer_no():
    ds = _study()
    ds["messages"] = (("diffusion.mu", "algorithm"), np.array([[900.0, 1800.0], [900.0, 1800.0]]))
    assert "**Lower msd_steady at fewer messages: NO**" in report.summary(ds)  # b is higher: a complete NO
    ds.attrs.update(complete=0, tasks_total=2)
    assert "**Lower msd_steady at fewer messages: not decided: only 1 of 2 tasks done**" in report.summary(ds)


def test_the_paired_standard_error():
    rng = np.random.default_rng(5)
    common = rng.normal(0, 3, 40)
    x, y = common + rng.normal(0, 0.1, 40), common + 1.0 + rng.normal(0, 0.1, 40)
    x[7] = np.nan  # run 7 not computed on one side: left out of both
    d = stats.paired_difference(x, y)
    diff = np.delete(x - y, 7)
    assert d.n == 39
    np.testing.assert_allclose([d.mean, d.se], [diff.mean(), diff.std(ddof=1) / np.sqrt(39)])
    unpaired = np.hypot(np.nanstd(x, ddof=1) / np.sqrt(39), y.std(ddof=1) / np.sqrt(40))
    assert d.se < unpaired / 10  # common random numbers: the paired SE is far smaller
    assert stats.told_apart(d.mean, d.se) and not stats.told_apart(d.mean, 0.0) and not stats.told_apart(0.1, np.nan)
    gone = stats.paired_difference(np.array([1.0, np.inf, 2.0]), np.array([1.0, 1.0, 1.5]))
    assert np.isinf(gone.mean) and np.isnan(gone.se)  # a diverged run: nothing but the divergence decides
    assert stats.format_difference(gone.mean, gone.se, gone.n) == "+inf (a run diverged)"
    assert "nan" not in stats.format_difference(0.5, np.nan, 1) + stats.format_difference(np.nan, np.nan, 3)
    assert stats.format_difference(-0.2, 0.35, 6, "dB", 2) == "-0.20 ± 0.70 dB (± 2 SE, paired over 6 runs)"


def test_a_run_where_both_sides_diverged_leaves_the_difference_undefined():
    # inf - inf has no value: it must neither vanish from n nor let the other runs decide
    both = stats.paired_difference([np.inf, 1.0, 2.0, 3.0], [np.inf, 0.0, 0.0, 0.5])
    assert np.isnan(both.mean) and np.isnan(both.se) and both.n == 4
    assert not stats.told_apart(both.mean, both.se)
    one = stats.paired_difference([np.inf, 1.0, 2.0, 3.0], [1.0, 0.0, 0.0, 0.5])
    assert one.mean == np.inf and np.isnan(one.se) and one.n == 4
    d = np.array([1.0, 2.0, 0.5])
    rest = stats.paired_difference(d, np.zeros(3))
    assert np.isclose(rest.mean, d.mean()) and np.isclose(rest.se, d.std(ddof=1) / np.sqrt(3)) and rest.n == 3


def test_a_run_that_never_arrives_leaves_the_arrival_claim_undecided():
    ds = _mobile()
    fig3 = {c.figure: c for c in summary.check_claims(ds, CFG)}["Fig. 3"]
    assert fig3.verdict == "HELD"  # every run arrives: the known answer (proposed earlier)
    cap = ds.capture.values.copy()
    cap[0, 4] = np.nan  # ATC's run 4 never arrives: dropping it would bias the paired mean
    ds["capture"] = (("algorithm", "run"), cap)
    fig3 = {c.figure: c for c in summary.check_claims(ds, CFG)}["Fig. 3"]
    assert not fig3.decided and "in 1 of 10 runs a swarm did not reach the target" in fig3.verdict
