"""The floor every simulator stands on: randomness, the batch axis, run statistics, recording,
progress and Dataset I/O. Nothing here knows about swarms or graphs."""
