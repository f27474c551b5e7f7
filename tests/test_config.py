"""Config: model.md 2.1 defaults, validation messages, TOML round trips."""

import dataclasses
import re

import pytest

from diffswarm import Config, ConfigError, load_config, presets
from diffswarm.scenario.mobile import SECTIONS


def test_defaults_are_model_md_table_2_1():
    c = presets.paper()
    assert (c.network.nodes, c.network.dim, c.w_o) == (50, 2, (120.0, 120.0))
    assert (c.initial.size, c.initial.speed, c.initial.placement, c.initial.vg, c.sensing.kappa) == (10.0, 1.0, "box", "v0", 0.01)
    assert (c.motion.xi1, c.motion.xi2, c.motion.xi3, c.motion.dt, c.diffusion.delta) == (0.8, 0.5, 0.8, 0.5, 0.5)
    assert (c.motion.r, c.neighbors.radius, c.neighbors.n_nn, c.diffusion.mu) == (2.0, 6.0, 4, 0.5)
    s = c.stepsize
    assert (s.beta, s.gamma, s.alpha, s.mu0, s.mu_max, s.mu_min, s.s, s.far_test) == (0.85, 0.001, 1.05, 0.5, 1.0, 0.05, 400.0, "estimate")
    assert (c.selective.eta, c.motion.h, c.motion.normalize_spacing, c.sensing.sigma_theta) == (0.9, "unit", False, 0.0)
    assert (c.simulation.runs, c.simulation.iterations, c.diffusion.combination) == (50, 400, "uniform")


def test_3d_default_target():
    assert presets.paper_3d().w_o == (120.0, 120.0, 120.0)


@pytest.mark.parametrize("preset", list(presets.PRESETS))
def test_toml_round_trip(preset):
    c = presets.PRESETS[preset]()
    kind = type(c)
    assert kind.from_toml(c.to_toml()) == c
    assert kind.from_toml(c.to_toml(comments=True)) == c


@pytest.mark.parametrize("text, message", [
    ("[motion]\nxi1 = -1", "motion.xi1: must be >= 0, got -1"),
    ("[motion]\nxii1 = 1", "motion.xii1: unknown key; did you mean 'motion.xi1'?"),
    ("[motoin]\nxi1 = 1", "motoin: unknown section; did you mean 'motion'?"),
    ("[network]\nnodes = 2.5", "network.nodes: must be an integer >= 1 and <= 100000000, got 2.5 (a float"),
    ("[network]\ndim = 4", "network.dim: must be one of 2, 3, got 4"),
    ("[sensing]\nmodel = \"rnage\"", "sensing.model: must be one of 'range', 'position', got 'rnage' (did you mean 'range'?)"),
    ("[diffusion]\nshare_data = 1", "diffusion.share_data: must be true or false, got 1"),
    ("[stepsize]\nbeta = 1.0", "stepsize.beta: must be >= 0 and < 1, got 1"),
    ("[stepsize]\nmu_min = 2.0", "stepsize.mu_min: must be <= stepsize.mu_max (1), got 2"),
    ("[target]\nposition = [1.0, 2.0, 3.0]", "target.position: must have network.dim = 2 coordinates, got 3"),
    ("[simulation]\nalgorithms = [\"atc\", \"propsed\"]", "simulation.algorithms[1]: must be one of"),
    ("[simulation]\niterations = 100", "simulation.snapshots: every entry must be < simulation.iterations (100), got 150"),
    ("[network]\nnodes = 5\n[network]\n", "malformed TOML"),
    ("motion = 3", "motion: must be a table [motion], got 3"),
])
def test_validation_messages(text, message):
    with pytest.raises(ConfigError) as exc:
        Config.from_toml(text)
    assert message in str(exc.value)


def test_every_field_rejects_a_wrong_type():
    for sec in SECTIONS:
        for f in dataclasses.fields(sec):
            where = rf"^{sec.name}\.not" if f.metadata.get("tables") else rf"^{sec.name}\.{f.name}"  # a rule table names the rule
            with pytest.raises(ConfigError, match=where):
                sec(**{f.name: {"not": "valid"}})


def test_a_step_rules_own_parameters_are_config_fields():
    cfg = Config().replace(**{"stepsize.nlms.eps": 0.25})
    assert cfg.stepsize.rules.get("nlms", "eps") == 0.25 and Config().stepsize.rules.get("nlms", "eps") == 1e-6
    text = cfg.to_toml()
    assert "[stepsize.nlms]\neps = 0.25" in text and Config.from_toml(text) == cfg
    assert Config.from_toml("[stepsize.nlms]\neps = 0.5\n").stepsize.rules.get("nlms", "eps") == 0.5
    assert cfg.replace(**{"stepsize.nlms": {"eps": 0.5}}).stepsize.rules.get("nlms", "eps") == 0.5
    for change, message in [({"stepsize.nlms.eps": -1.0}, "stepsize.nlms.eps: must be > 0, got -1"),
                            ({"stepsize.nlms.epz": 1.0}, "stepsize.nlms.epz: unknown parameter of step rule 'nlms'"),
                            ({"stepsize.nlmz.eps": 1.0}, "stepsize.nlmz: unknown step rule with parameters; did you mean 'stepsize.nlms'")]:
        with pytest.raises(ConfigError, match=re.escape(message)):
            Config().replace(**change)
    with pytest.raises(ConfigError, match="stepsize.rules: unknown key"):
        Config.from_toml("[stepsize]\nrules = 1\n")
    from diffswarm.scenario.schema import batch_key, row_fields

    assert row_fields(cfg)["stepsize.nlms.eps"] == 0.25  # per row: points that differ in eps share a batch
    assert batch_key(cfg) == batch_key(Config())
    assert "# eps = 1e-06" in Config().to_toml(comments=True)


def test_replace_validates_and_names_field():
    with pytest.raises(ConfigError, match="motion.dt: must be > 0, got 0"):
        Config().replace(**{"motion.dt": 0})
    with pytest.raises(ConfigError, match="did you mean"):
        Config().replace(**{"motion.xi": 0.1})
    assert Config().replace(**{"network.dim": 3}).w_o == (120.0,) * 3


def test_load_config_errors(tmp_path):
    with pytest.raises(ConfigError, match="config file not found"):
        load_config(tmp_path / "missing.toml")
    p = tmp_path / "bad.toml"
    p.write_text("[motion\n")
    with pytest.raises(ConfigError, match="malformed TOML"):
        load_config(p)
