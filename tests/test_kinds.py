"""One vocabulary and one object per network kind: static and mobile scenarios spell what they share
the same, an old static file is refused with the new name of its field, ``simulate`` takes either
kind, and nothing outside diffswarm/kinds.py branches on the kind."""

import re
from pathlib import Path

import numpy as np
import pytest

import diffswarm
from diffswarm import kinds, presets
from diffswarm.cli import main
from diffswarm.errors import ConfigError

SRC = Path(diffswarm.__file__).resolve().parent


@pytest.mark.parametrize("text, new", [
    ('[strategy]\nnames = ["atc"]\n', "`strategy.names` is now `simulation.algorithms`"),
    ("[strategy]\nmu = [0.02]\n", "`strategy.mu` is now `diffusion.mu`"),
    ('[strategy]\ndata_sharing = "uniform"\n', "`strategy.data_sharing` is now `diffusion.share_data (true or false) and diffusion.data_combination"),
    ("[strategy]\n", "the [strategy] section is gone"),
])
def test_an_old_static_file_names_the_new_field(text, new, tmp_path, capsys):
    with pytest.raises(ConfigError, match=re.escape(new)):
        diffswarm.StaticConfig.from_toml(text)
    p = tmp_path / "old.toml"
    p.write_text(text)
    assert main(["static", str(p), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and new in err[0] and not (tmp_path / "o").exists()
    with pytest.raises(ConfigError, match=re.escape("`strategy.names` is now `simulation.algorithms`")):
        presets.static().replace(**{"strategy.names": ["atc"]})


def test_shared_fields_are_spelt_the_same():
    shared = ("simulation.algorithms", "diffusion.mu", "diffusion.combination", "diffusion.share_data", "diffusion.nu", "diffusion.trim")
    for cfg in (presets.paper(), presets.static()):
        for path in shared:
            sec, name = path.split(".")
            assert hasattr(getattr(cfg, sec), name), (type(cfg).__name__, path)
    m = diffswarm.simulate(presets.paper(), runs=1, iterations=3)
    s = diffswarm.simulate(presets.static(), runs=1, iterations=3)
    assert "algorithm" in m.dims and "algorithm" in s.dims and "strategy" not in s.dims
    assert m.attrs["kind"] == "mobile" and s.attrs["kind"] == "static"


def test_simulate_takes_either_kind():
    cfg = presets.static().replace(**{"simulation.iterations": 60})
    a, b = diffswarm.simulate(cfg, runs=3), diffswarm.simulate_static(cfg, runs=3)
    assert np.array_equal(a.msd.values, b.msd.values) and np.array_equal(a.msd_theory.values, b.msd_theory.values)
    batch = diffswarm.simulate_batch([cfg, cfg.replace(**{"diffusion.mu": [0.02]})], runs=2)
    assert batch.sizes["point"] == 2 and batch.attrs["kind"] == "static"
    mob = diffswarm.simulate(presets.paper(), algorithms=["atc"], runs=2, iterations=20)
    assert np.array_equal(mob.msd.values, diffswarm.mobile.simulate(presets.paper(), algorithms=["atc"], runs=2, iterations=20).msd.values)
    with pytest.raises(ConfigError, match="must be a diffswarm scenario"):
        diffswarm.simulate({"network": {}})


def test_the_kind_objects_answer_for_their_kind():
    mob, st = kinds.of(presets.paper()), kinds.of(presets.static())
    assert (mob.name, st.name) == ("mobile", "static") and kinds.KINDS == {"mobile": mob, "static": st}
    assert "proposed" in mob.algorithms and "proposed" not in st.algorithms and "consensus" in st.algorithms
    assert kinds.from_sections({"graph": {}, "simulation": {}}) is st and kinds.from_sections({"network": {}}) is mob
    assert mob.has_capture and not st.has_capture and "capture" in mob.study_scalars and "capture" not in st.study_scalars
    for k, cfg in ((mob, presets.paper()), (st, presets.static())):
        parts, fields = k.memory_needed(cfg, 2, 10)
        assert set(parts) <= set(fields) and all(v >= 0 for v in parts.values())
        assert 1 <= k.default_chunk(cfg, 10, 2) <= 10
        assert set(k.metrics) <= set(k.simulate(cfg, runs=1, iterations=2).data_vars)
    st.check_point(presets.static(), None, {})
    with pytest.raises(ConfigError, match=r"diffusion.mu: needs one value or one per node \(10\), got 2"):
        st.check_point(presets.static().replace(**{"diffusion.mu": [0.1, 0.2]}), None, {})


def test_nothing_outside_the_kind_objects_branches_on_the_kind():
    branch = re.compile(r"""(kind|\.name)\s*[!=]=\s*["'](static|mobile)["']|isinstance\([^)]*StaticConfig|["'](static|mobile)["']\s+if\s""")
    found = [f"{p.relative_to(SRC)}:{j}: {line.strip()}" for p in SRC.rglob("*.py") if p.name != "kinds.py"
             for j, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1) if branch.search(line)]
    assert not found, found
