"""The stages of one iteration, one concept per module (model.md section 2.2).

sensing -> neighbors -> stepsize -> diffusion (adapt, combine) -> motion; weights holds the
combination rules. Every array carries the Monte Carlo run as its leading axis: (R, N, ...).
"""
