"""Shared foundations of atg-lab: seeding, paths, table schemas and atomic Parquet parts.

Every stage package (collect, transform, learn, analyze) may import from here; nothing here
imports a stage package or the simulator.
"""

from atglab.kernels import pin_blas_kernels

pin_blas_kernels()  # before anything below imports numpy (atglab/kernels.py)

from atglab.seeding import Stream, make_rng, spawn_seeds  # noqa: E402

__all__ = ["Stream", "make_rng", "spawn_seeds"]
