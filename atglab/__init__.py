"""Shared foundations of atg-lab: seeding, paths, table schemas and atomic Parquet parts.

Every stage package (collect, transform, learn, analyze) may import from here; nothing here
imports a stage package or the simulator.
"""

import importlib
import os
import sys
from collections.abc import Callable
from typing import Any

from atglab.kernels import pin_blas_kernels

pin_blas_kernels()  # before anything below imports numpy (atglab/kernels.py)
# Headless rendering by default, so nobody has to know about MUJOCO_GL. MuJoCo reads it when
# first imported, and every stage package imports this one first (tests/test_kernels.py).
os.environ.setdefault("MUJOCO_GL", "egl")

from atglab.seeding import Stream, make_rng, spawn_seeds  # noqa: E402

__all__ = ["Stream", "lazy_exports", "make_rng", "spawn_seeds"]


def lazy_exports(
    package: str, exports: dict[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """A package's `__getattr__` and `__dir__` that import each of `exports` (name -> module) on
    first use, so that importing the package loads none of those modules."""
    namespace = sys.modules[package].__dict__

    def getattr_(name: str) -> Any:
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        namespace[name] = value  # later look-ups skip this function
        return value

    def dir_() -> list[str]:
        return sorted(set(namespace) | set(exports))

    return getattr_, dir_
