"""Every command renders headless without MUJOCO_GL set: MuJoCo picks its GL backend when first
imported, and `python -m analyze ground-truth` imports it before the collector (atglab/__init__.py)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

PROBE = "import os, {module}, mujoco; print(os.environ['MUJOCO_GL'], mujoco.GLContext.__module__)"


def _probe(module: str, **env: str) -> list[str]:
    clean = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    code = PROBE.format(module=module)
    done = subprocess.run(
        [sys.executable, "-c", code], env={**clean, **env}, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    return done.stdout.split()


@pytest.mark.parametrize(
    "module", ["analyze.__main__", "collect.__main__", "use.__main__", "lab.__main__"]
)
def test_every_command_renders_with_egl_by_default(module: str) -> None:
    assert _probe(module) == ["egl", "mujoco.egl"]


def test_a_choice_of_the_user_is_kept() -> None:
    assert _probe("analyze.__main__", MUJOCO_GL="glfw") == ["glfw", "mujoco.glfw"]
