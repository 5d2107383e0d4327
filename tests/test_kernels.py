"""atglab sets what libraries read when they load, in every package: the BLAS kernels pinned
before numpy loads (atglab/kernels.py), and MuJoCo's headless GL backend before MuJoCo loads
(`python -m analyze ground-truth` imports MuJoCo before the collector)."""

from __future__ import annotations

import os
import platform
import subprocess
import sys

import pytest

from atglab import kernels

KERNEL_PROBE = """
import ctypes, glob, os, sys
import {package}
import numpy
libs = glob.glob(os.path.join(os.path.dirname(numpy.__file__), "..", "numpy.libs", "*openblas*"))
lib = ctypes.CDLL(libs[0])
lib.scipy_openblas_get_corename64_.restype = ctypes.c_char_p
print(os.environ.get("OPENBLAS_CORETYPE"), lib.scipy_openblas_get_corename64_().decode())
"""
GL_PROBE = (
    "import os, {package}, mujoco; print(os.environ['MUJOCO_GL'], mujoco.GLContext.__module__)"
)

avx2 = pytest.mark.skipif(
    platform.machine().lower() not in ("x86_64", "amd64") or not kernels._runs_avx2(),
    reason="the kernels are pinned on x86-64 CPUs with AVX2 only",
)


def _probe(probe: str, package: str, unset: str, **env: str) -> list[str]:
    """`probe` run in a fresh interpreter after importing `package`, with `unset` left out of
    the environment unless given in `env`."""
    clean = {k: v for k, v in os.environ.items() if k != unset}
    code = probe.format(package=package)
    done = subprocess.run(
        [sys.executable, "-c", code], env={**clean, **env}, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    return done.stdout.split()


@avx2
@pytest.mark.parametrize("package", ["atglab", "collect", "transform", "learn", "use", "analyze"])
def test_every_package_pins_the_kernels_before_numpy_loads(package: str) -> None:
    pinned = _probe(KERNEL_PROBE, package, "OPENBLAS_CORETYPE")
    assert pinned == [kernels.PINNED_CORE, kernels.PINNED_CORE]


@avx2
def test_a_choice_of_kernels_is_kept() -> None:
    chosen = _probe(KERNEL_PROBE, "collect", "OPENBLAS_CORETYPE", OPENBLAS_CORETYPE="Sandybridge")
    assert chosen == ["Sandybridge", "Sandybridge"]


@pytest.mark.parametrize(
    "package", ["analyze.__main__", "collect.__main__", "use.__main__", "lab.__main__"]
)
def test_every_command_renders_with_egl_by_default(package: str) -> None:
    assert _probe(GL_PROBE, package, "MUJOCO_GL") == ["egl", "mujoco.egl"]


def test_a_choice_of_gl_backend_is_kept() -> None:
    chosen = _probe(GL_PROBE, "analyze.__main__", "MUJOCO_GL", MUJOCO_GL="glfw")
    assert chosen == ["glfw", "mujoco.glfw"]
