"""The BLAS kernels are pinned before numpy loads (atglab/kernels.py), in every package."""

from __future__ import annotations

import os
import platform
import subprocess
import sys

import pytest

from atglab import kernels

PROBE = """
import ctypes, glob, os, sys
import {package}
import numpy
libs = glob.glob(os.path.join(os.path.dirname(numpy.__file__), "..", "numpy.libs", "*openblas*"))
lib = ctypes.CDLL(libs[0])
lib.scipy_openblas_get_corename64_.restype = ctypes.c_char_p
print(os.environ.get("OPENBLAS_CORETYPE"), lib.scipy_openblas_get_corename64_().decode())
"""

pytestmark = pytest.mark.skipif(
    platform.machine().lower() not in ("x86_64", "amd64") or not kernels._runs_avx2(),
    reason="the kernels are pinned on x86-64 CPUs with AVX2 only",
)


def _probe(package: str, **env: str) -> list[str]:
    clean = {k: v for k, v in os.environ.items() if k != "OPENBLAS_CORETYPE"}
    code = PROBE.format(package=package)
    done = subprocess.run(
        [sys.executable, "-c", code], env={**clean, **env}, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    return done.stdout.split()


@pytest.mark.parametrize("package", ["atglab", "collect", "transform", "learn", "use", "analyze"])
def test_every_package_pins_the_kernels_before_numpy_loads(package: str) -> None:
    assert _probe(package) == [kernels.PINNED_CORE, kernels.PINNED_CORE]


def test_a_choice_of_the_user_is_kept() -> None:
    assert _probe("collect", OPENBLAS_CORETYPE="Sandybridge") == ["Sandybridge", "Sandybridge"]
