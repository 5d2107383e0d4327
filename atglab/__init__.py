"""Shared foundations of atg-lab: seeding, paths, table schemas and atomic Parquet parts.

Every stage package (collect, transform, learn, analyze) may import from here; nothing here
imports a stage package or the simulator.
"""

from atglab.seeding import make_rng, spawn_seeds

__all__ = ["make_rng", "spawn_seeds"]
