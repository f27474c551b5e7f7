"""The public API as a user calls it: type-checked by mypy (tests/test_typing.py), never run.

Each annotation states what the documentation promises; mypy fails when a public signature's type
hints disagree (a wrong return type, an argument the hints refuse).
"""

from pathlib import Path

import xarray as xr

import diffswarm
from diffswarm.scenario.mobile import Config
from diffswarm.scenario.static import StaticConfig
from diffswarm.study.spec import Study


def mobile(out: Path) -> xr.Dataset:
    cfg: Config = diffswarm.presets.paper()
    cfg = cfg.replace(**{"stepsize.far_test": "range"})
    cfg = Config.from_toml(cfg.to_toml())
    ds: xr.Dataset = diffswarm.simulate(cfg, algorithms=["atc", "proposed"], runs=2, seed=1)
    batch: xr.Dataset = diffswarm.simulate_batch([cfg, cfg.replace(**{"diffusion.mu": 0.3})], runs=2)
    written: Path = diffswarm.save_results(ds, out / "results.nc")
    back: xr.Dataset = diffswarm.load_results(written)
    return xr.merge([back, batch.isel(point=0)])


def static() -> xr.Dataset:
    st: StaticConfig = diffswarm.presets.static().replace(**{"graph.nodes": 4})
    st = StaticConfig.from_dict(st.to_dict())
    one: xr.Dataset = diffswarm.simulate_static(st, algorithms=["atc"], runs=[0, 5], iterations=10, seed=3)
    both: xr.Dataset = diffswarm.simulate_static_batch([st, st], runs=2)
    return xr.merge([one, both.isel(point=0)])


def study(path: Path, out: Path) -> xr.Dataset:
    spec: Study = diffswarm.load_study(path)
    res: xr.Dataset = diffswarm.sweep(spec, out=out, executor="inline")
    again: xr.Dataset = diffswarm.open_study(out, runs=True)
    return xr.merge([res, again])


def refused() -> None:
    # calls the hints must refuse: with warn_unused_ignores, mypy fails if one is ever accepted
    cfg = diffswarm.presets.paper()
    diffswarm.simulate(cfg, runs="many")  # type: ignore[arg-type]
    diffswarm.simulate(cfg, seed=1.5)  # type: ignore[arg-type]
    diffswarm.simulate_static(diffswarm.presets.static(), iterations="10")  # type: ignore[arg-type]
    diffswarm.simulate_static(cfg)  # type: ignore[arg-type]
    diffswarm.save_results(cfg, "x.nc")  # type: ignore[arg-type]


def errors(path: Path) -> str:
    try:
        diffswarm.load_config(path)
    except diffswarm.ConfigError as e:
        return str(e)
    return diffswarm.__version__
