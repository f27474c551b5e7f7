"""The stages of one iteration, one concept per module (model.md section 2.2), each with its
compiled kernel beside it.

target -> faults -> sensing -> neighbors (geometric or fixed graph, filters) -> stepsize ->
weights -> diffusion (adapt, combine; ATC, CTA, centralised) -> motion. ``placement`` builds the
initial state. Every array carries the batch row as its leading axis: (B, N, ...).
"""
