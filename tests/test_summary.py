"""The claim verdicts on Datasets whose answer is known by construction (not one seed's snapshot)."""

import numpy as np
import pytest
import xarray as xr

from diffswarm import presets
from diffswarm.summary import check_claims

T, R = 300, 20
CFG = presets.paper()


def _dataset(msd_ratio=1.0, arrival_shift=0.0, nbrs=(4.0, 4.0), mu_profile="gradual", arrive=True, runs=R):
    """atc and proposed curves with chosen differences; the per-run noise gives real standard errors."""
    rng = np.random.default_rng(7)
    it = np.arange(T)
    atc_msd = 10.0 ** (2 - it / 100)[None, :] * rng.uniform(0.8, 1.2, (runs, T))
    prop_msd = msd_ratio * atc_msd * rng.uniform(0.95, 1.05, (runs, T))
    msd_run = np.stack([atc_msd, prop_msd])
    arr_atc = 190 + rng.normal(0, 1, runs)
    arrival = np.stack([arr_atc, arr_atc + arrival_shift + rng.normal(0, 0.1, runs)]) if arrive else np.full((2, runs), np.nan)
    p = CFG.stepsize
    if mu_profile in ("gradual", "flat"):
        mu = np.minimum(0.5 * p.alpha ** (it + 1), p.mu_max)
    else:  # jumps at i = 0
        mu = np.full(T, p.mu_max)
    if mu_profile != "flat":
        mu = np.where(it > 220, p.mu_min, mu)
    data = {
        "msd_run": (("algorithm", "run", "iteration"), msd_run),
        "msd": (("algorithm", "iteration"), msd_run.mean(1)),
        "msd_db": (("algorithm", "iteration"), 10 * np.log10(msd_run.mean(1))),
        "capture": (("algorithm", "run"), arrival),
        "mean_speed": (("algorithm", "iteration"), np.full((2, T), 1.6)),
        "neighbors": (("algorithm", "iteration"), np.array([np.full(T, nbrs[0]), np.full(T, nbrs[1])])),
        "neighbors_run": (("algorithm", "run", "iteration"), np.array(nbrs)[:, None, None] + rng.normal(0, 0.05, (2, runs, T))),
        "messages": (("algorithm", "iteration"), np.array([np.full(T, 1800.0), np.full(T, 1100.0)])),
        "step_size": (("algorithm", "iteration"), np.array([np.full(T, 0.5), mu])),
    }
    return xr.Dataset(data, coords={"algorithm": ["atc", "proposed"], "iteration": it, "run": np.arange(runs)},
                      attrs={"capture_radius": 10.0, "runs": runs})


def _verdicts(ds):
    return {c.figure: c.verdict for c in check_claims(ds, CFG)}


def test_a_better_algorithm_is_found_better():
    v = _verdicts(_dataset(msd_ratio=0.5, arrival_shift=-5.0, nbrs=(4.0, 2.0), mu_profile="gradual"))
    assert v == {"Fig. 2": "HELD", "Fig. 3": "HELD", "Fig. 4": "HELD", "Fig. 5": "HELD"}


def test_a_worse_algorithm_is_found_worse():
    v = _verdicts(_dataset(msd_ratio=2.0, arrival_shift=+5.0, nbrs=(4.0, 4.5), mu_profile="jump"))
    assert v["Fig. 2"] == "NOT HELD" and v["Fig. 3"] == "NOT HELD" and v["Fig. 5"] == "NOT HELD"
    assert v["Fig. 4"] == "PARTLY HELD"  # decays, but jumps instead of rising


def test_mixed_and_undecidable_claims():
    assert _verdicts(_dataset(mu_profile="flat"))["Fig. 4"] == "PARTLY HELD"  # rises, never decays
    assert _verdicts(_dataset(mu_profile="jump"))["Fig. 4"] == "PARTLY HELD"  # jumps, then decays
    one = _verdicts(_dataset(msd_ratio=0.5, runs=1))
    assert one["Fig. 2"] == "CANNOT TELL" and one["Fig. 3"] == "CANNOT TELL"
    never = _verdicts(_dataset(arrive=False))
    assert never["Fig. 3"] == "CANNOT TELL" and never["Fig. 4"] == "CANNOT TELL"


@pytest.mark.parametrize("ratio, lower", [(0.5, 4), (1.0, 0), (2.0, 0)])
def test_lower_msd_counts_checkpoints(ratio, lower):
    """Checkpoints i = 10, 100, 200 and the last; equal curves differ significantly nowhere."""
    c = {c.figure: c for c in check_claims(_dataset(msd_ratio=ratio), CFG)}["Fig. 2"]
    assert c.detail.startswith(f"lower at {lower} of 4 checkpoints")
    assert c.detail.count("; no significant difference)") == (4 if ratio == 1.0 else 0)


def test_no_significant_difference_and_zero_standard_error_cannot_tell():
    from diffswarm.summary import decide

    # paired differences of exactly zero mean (+c and -c in alternate runs): no checkpoint decides
    ds = _dataset()
    atc = ds.msd_run.values[0]
    sign = np.where(np.arange(R) % 2 == 0, 1.0, -1.0)[:, None]
    ds["msd_run"] = (("algorithm", "run", "iteration"), np.stack([atc, atc + 0.01 * sign * atc.mean(0)]))
    arr = ds.capture.values[0]
    ds["capture"] = (("algorithm", "run"), np.stack([arr, arr + 0.5 * sign[:, 0]]))
    v = _verdicts(ds)
    assert v["Fig. 2"] == "CANNOT TELL" and v["Fig. 3"] == "CANNOT TELL"
    # identical runs (one node, noise-free): a zero standard error decides nothing, whatever the mean
    ds = _dataset(msd_ratio=0.5)
    same = np.broadcast_to(ds.msd_run.values[:, :1], ds.msd_run.shape).copy()
    ds["msd_run"] = (("algorithm", "run", "iteration"), same)
    assert _verdicts(ds)["Fig. 2"] == "CANNOT TELL"
    assert decide(-1.0, 0.0) == decide(1.0, float("nan")) == "undecided"
    assert decide(-1.0, 0.1) == "lower" and decide(1.0, 0.1) == "higher"


def test_the_msd_band_is_symmetric_in_db_by_the_delta_method():
    from diffswarm.plots import _msd_band

    ds = xr.Dataset({"msd": (("algorithm", "iteration"), [[1.0, 100.0]]), "msd_se": (("algorithm", "iteration"), [[0.6, 1.0]])},
                    coords={"algorithm": ["atc"], "iteration": [0, 1]})
    lo, hi = _msd_band(ds, "atc")
    half = 2 * 10 / np.log(10) * np.array([0.6, 0.01])
    np.testing.assert_allclose(hi - lo, 2 * half)
    np.testing.assert_allclose((lo + hi) / 2, [0.0, 20.0])
    assert np.isfinite(lo).all()  # mean - 2 SE < 0 at i = 0, yet the band stays finite
