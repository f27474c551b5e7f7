"""The command line: parse, call the library, report. Thin by design.

Exit status: 0 success; 2 bad input (config, arguments, files; one line on stderr); 3 the
simulation diverged (the results computed until then are written first).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import presets
from ._version import __version__
from .config import Config, load_config
from .errors import ConfigError, DiffswarmError, SimulationDiverged

MOBILE_OUTPUTS = ("results.nc", "fig2_msd.png", "fig3_maneuvers.png", "fig4_step_size.png", "fig5_neighbors.png", "summary.md")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, status 2 (argparse prints usage + error otherwise)
        self.exit(2, f"{self.prog}: error: {message}\n")


class UsageError(DiffswarmError):
    pass


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="diffswarm", description="Diffusion adaptive networks: mobile swarms pursuing a target, static networks, theory.")
    p.add_argument("--version", action="version", version=f"diffswarm {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def common(sp, default_out):
        sp.add_argument("--out", default=default_out, help=f"output folder (default: {default_out})")
        sp.add_argument("--force", action="store_true", help="overwrite existing outputs")
        sp.add_argument("--quiet", action="store_true", help="no progress bar")

    rp = sub.add_parser("reproduce", help="the seed paper's experiment: results.nc, Figs. 2-5, summary.md")
    rp.add_argument("--runs", type=int, default=50, help="Monte Carlo runs (default 50)")
    rp.add_argument("--iterations", type=int, default=400, help="iterations (default 400)")
    rp.add_argument("--seed", type=int, default=None, help="root seed (default: the preset's, 2016)")
    rp.add_argument("--ablations", action="store_true", help="also run vss, selective and noncooperative")
    common(rp, "reproduction")

    run = sub.add_parser("run", help="any scenario from a TOML file")
    run.add_argument("config", help="scenario file (start from `diffswarm config --preset paper`)")
    common(run, "diffswarm-output")

    st = sub.add_parser("static", help="a static network from a TOML file: simulation and theory")
    st.add_argument("config", help="scenario file (start from `diffswarm config --preset static`)")
    common(st, "diffswarm-static")

    cp = sub.add_parser("config", help="print a complete, commented config")
    cp.add_argument("--preset", default="paper", help="one of: " + ", ".join(presets.PRESETS))
    return p


def _prepare_out(out: Path, names, force: bool) -> None:
    from .results import check_writable

    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".diffswarm-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise UsageError(f"cannot write to output folder {out}: {exc.strerror or exc}") from None
    check_writable([out / n for n in names], force)


def _execute(out: Path, outputs, force: bool, quiet: bool, compute, write) -> int:
    """Check the outputs, compute, and write; a diverged run writes what it computed and returns 3."""
    from . import results

    _prepare_out(out, outputs, force)
    status = 0
    try:
        ds = compute()
    except SimulationDiverged as exc:
        ds, status = exc.partial, 3
        print(f"diffswarm: error: {exc}; results up to iteration {exc.iteration - 1} written to {out / 'results.nc'}",
              file=sys.stderr)
    results.save(ds, out / "results.nc", force=force)
    write(ds)
    if status == 0 and not quiet:
        print(f"wrote {', '.join(outputs)} to {out}/", file=sys.stderr)
    return status


def _run_mobile(cfg: Config, out: Path, force: bool, quiet: bool) -> int:
    from . import plots, summary
    from .mobile import simulate

    def write(ds):
        (out / "summary.md").write_text(summary.render(ds, cfg), encoding="utf-8")
        plots.paper_figures(ds, out)

    return _execute(out, MOBILE_OUTPUTS, force, quiet, lambda: simulate(cfg, keep_runs=True, progress=not quiet), write)


STATIC_OUTPUTS = ("results.nc", "fig_static_msd.png", "summary.md")


def _run_static(path: str, out: Path, force: bool, quiet: bool) -> int:
    from .static import StaticConfig, simulate_static, static_figure, static_summary

    cfg = load_config(path, StaticConfig)

    def write(ds):
        (out / "summary.md").write_text(static_summary(ds), encoding="utf-8")
        static_figure(ds, out / "fig_static_msd.png")

    base = Path(path).resolve().parent
    return _execute(out, STATIC_OUTPUTS, force, quiet, lambda: simulate_static(cfg, base_dir=base, progress=not quiet), write)


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "config":
            if args.preset not in presets.PRESETS:
                raise UsageError(f"--preset: must be one of {', '.join(presets.PRESETS)}, got {args.preset!r}")
            sys.stdout.write(presets.PRESETS[args.preset]().to_toml(comments=True))
            return 0
        if args.command == "reproduce":
            algs = ["atc", "proposed"] + (["vss", "selective", "noncooperative"] if args.ablations else [])
            cfg = presets.paper()
            changes = {"simulation.algorithms": algs}
            for name in ("runs", "iterations", "seed"):
                val = getattr(args, name)
                if val is not None:
                    changes[f"simulation.{name}"] = val
            if args.iterations is not None:
                changes["simulation.snapshots"] = [s for s in cfg.simulation.snapshots if s < args.iterations]
            try:
                cfg = cfg.replace(**changes)
            except ConfigError as exc:  # name the option, not the config path
                opt = exc.path.split(".")[-1]
                raise UsageError(f"--{opt}: {str(exc).split(': ', 1)[1]}") from None
            return _run_mobile(cfg, Path(args.out), args.force, args.quiet)
        if args.command == "run":
            return _run_mobile(load_config(args.config), Path(args.out), args.force, args.quiet)
        if args.command == "static":
            return _run_static(args.config, Path(args.out), args.force, args.quiet)
    except DiffswarmError as exc:
        print(f"diffswarm: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("diffswarm: interrupted", file=sys.stderr)
        return 130
    return 2


if __name__ == "__main__":
    sys.exit(main())
