"""The command line: every error path, and a small reproduce run that checks every output."""

import subprocess
import sys

import numpy as np
import pytest

import diffswarm
from diffswarm.cli import MOBILE_OUTPUTS, main


def _err(capsys):
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


def test_reproduce_smoke(tmp_path, capsys):
    out = tmp_path / "rep"
    assert main(["reproduce", "--runs", "3", "--iterations", "220", "--out", str(out), "--quiet"]) == 0
    for name in MOBILE_OUTPUTS:
        assert (out / name).stat().st_size > 0, name
    for name in MOBILE_OUTPUTS:
        if name.endswith(".png"):
            assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    ds = diffswarm.load_results(out / "results.nc")
    assert ds.algorithm.values.tolist() == ["atc", "proposed"] and ds.sizes["iteration"] == 220
    summary = (out / "summary.md").read_text()
    for needle in ("| atc |", "| proposed |", "(Fig. 2)", "(Fig. 3)", "(Fig. 4)", "(Fig. 5)"):
        assert needle in summary
    assert sum(summary.count(f"**{v}**") for v in ("HELD", "NOT HELD", "PARTLY HELD", "CANNOT TELL")) == 4
    # existing outputs are not overwritten without --force
    assert main(["reproduce", "--runs", "2", "--iterations", "20", "--out", str(out), "--quiet"]) == 2
    assert "pass --force" in _err(capsys)
    assert main(["reproduce", "--runs", "2", "--iterations", "20", "--out", str(out), "--quiet", "--force"]) == 0


def test_config_preset_then_run(tmp_path, capsys):
    assert main(["config", "--preset", "paper"]) == 0
    text = capsys.readouterr().out
    assert "# " in text and "[motion]" in text
    p = tmp_path / "s.toml"
    p.write_text(text.replace("runs = 50", "runs = 2").replace("iterations = 400", "iterations = 320"))
    assert main(["run", str(p), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    assert (tmp_path / "o" / "results.nc").exists()


@pytest.mark.parametrize("content, needle", [
    ("[motion]\nxi1 = -1\n", "motion.xi1: must be >= 0, got -1"),
    ("[motion]\nxi = 1\n", "unknown key; did you mean 'motion.xi"),
    ("[motion\n", "malformed TOML"),
])
def test_run_bad_config(tmp_path, capsys, content, needle):
    p = tmp_path / "c.toml"
    p.write_text(content)
    assert main(["run", str(p), "--out", str(tmp_path / "o")]) == 2
    err = _err(capsys)
    assert needle in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o" / "results.nc").exists()


def test_missing_file_and_unwritable_out(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.toml")]) == 2
    assert "config file not found" in _err(capsys)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["reproduce", "--runs", "2", "--iterations", "5", "--out", str(blocker / "sub")]) == 2
    assert "cannot write the output folder" in _err(capsys)


def test_bad_options(capsys):
    assert main(["reproduce", "--runs", "0"]) == 2
    assert "--runs: must be an integer >= 1 and <= 10000000, got 0" in _err(capsys)
    assert main(["config", "--preset", "nope"]) == 2
    assert "--preset" in _err(capsys)
    with pytest.raises(SystemExit) as exc:
        main(["reproduce", "--runs", "many"])
    assert exc.value.code == 2
    assert len(_err(capsys).strip().splitlines()) == 1


def test_divergence_writes_partial_results(tmp_path, capsys):
    p = tmp_path / "c.toml"
    p.write_text("[diffusion]\nmu = 50.0\n[simulation]\nruns = 2\nalgorithms = [\"atc\"]\n")
    assert main(["run", str(p), "--out", str(tmp_path / "o"), "--quiet"]) == 3
    err = _err(capsys)
    assert len(err.strip().splitlines()) == 1 and "passed simulation.divergence_factor x its first value at iteration" in err
    ds = diffswarm.load_results(tmp_path / "o" / "results.nc")
    early = ds.attrs["diverged_at_iteration"]
    assert early == ds.diverged_at.values.min() >= 0
    finite = ds.msd.values[np.isfinite(ds.msd.values)]
    assert finite.max() < 1e8 * ds.msd.values[..., 0].max() * 1.0001 and np.isposinf(ds.msd.values[..., early:]).all()
    # divergence_factor = 0: only floating-point overflow counts, which comes later
    p.write_text(p.read_text() + "divergence_factor = 0.0\n")
    assert main(["run", str(p), "--out", str(tmp_path / "o2"), "--quiet"]) == 3
    err = _err(capsys)
    assert len(err.strip().splitlines()) == 1 and "non-finite at iteration" in err
    assert diffswarm.load_results(tmp_path / "o2" / "results.nc").attrs["diverged_at_iteration"] > early


def test_console_script_exit_status(tmp_path):
    r = subprocess.run([sys.executable, "-m", "diffswarm.cli", "run", str(tmp_path / "x.toml")], capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr


def test_claims_the_run_cannot_decide():
    """On real runs: one run (no standard error) or a swarm that has not arrived yet gives CANNOT TELL
    (known answers on synthetic Datasets: tests/test_summary.py)."""
    from diffswarm import presets, simulate
    from diffswarm.summary import check_claims

    cfg = presets.paper()
    short = {c.figure: c.verdict for c in check_claims(simulate(cfg, runs=3, iterations=100, keep_runs=True), cfg)}
    assert short["Fig. 3"] == "CANNOT TELL" and short["Fig. 4"] == "CANNOT TELL"
    one = {c.figure: c.verdict for c in check_claims(simulate(cfg, runs=1, iterations=250, keep_runs=True), cfg)}
    assert one["Fig. 2"] == "CANNOT TELL" and one["Fig. 3"] == "CANNOT TELL"
