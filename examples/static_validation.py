"""Simulated steady-state MSD against the exact theory, over graphs, sizes, rules and data sharing.

    python examples/static_validation.py      # about a minute on 2 cores; prints a Markdown table
"""

import numpy as np

from diffswarm import StaticConfig, simulate_static

rows = ["| N | graph seed | A | C | algorithm | simulated (dB) | exact theory (dB) | sim / theory | z = (sim - theory) / s.e. |",
        "|---|---|---|---|---|---|---|---|---|"]
for N, radius, seed in ((10, 0.5, 1), (20, 0.4, 2), (40, 0.3, 3)):
    for rule in ("uniform", "metropolis", "relative_degree", "hastings"):
        for sharing in ("none", "uniform"):
            cfg = StaticConfig().replace(**{
                "graph.nodes": N, "graph.radius": radius, "graph.seed": seed,
                "data.sigma_v2": np.linspace(0.02, 0.4, N).tolist(), "data.sigma_u2": np.linspace(0.5, 1.5, N).tolist(),
                "simulation.algorithms": ["atc", "cta"], "diffusion.combination": rule, "diffusion.share_data": sharing != "none", "diffusion.data_combination": "" if sharing == "none" else sharing,
                "diffusion.mu": [0.03], "simulation.runs": 20, "simulation.iterations": 3000, "simulation.steady_fraction": 0.8})
            ds = simulate_static(cfg)
            for s in ds.algorithm.values:
                d = ds.sel(algorithm=s)
                m, se, th = float(d.msd_steady), float(d.msd_steady_se), float(d.msd_steady_theory)
                rows.append(f"| {N} | {seed} | {rule} | {sharing} | {s} | {10 * np.log10(m):.2f} | {10 * np.log10(th):.2f} | "
                            f"{m / th:.3f} | {(m - th) / se:+.1f} |")
print("\n".join(rows))
