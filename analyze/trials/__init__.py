"""Trials: many collection runs from one root seed, planned, executed (pool or Ray) and selected."""
