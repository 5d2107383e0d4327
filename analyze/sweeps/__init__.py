"""Sweeps: a grid of runs from a TOML spec, on any executor, into one results table."""
