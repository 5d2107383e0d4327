"""collect: the simulated world (MuJoCo), the rollout and crash-safe collector, Rerun recordings,
and the world as a Gymnasium environment (`gymnasium.make("atg-lab/ARcube-v0")`, collect/env.py)."""

import os

# Headless rendering by default, so nobody has to know about MUJOCO_GL.
os.environ.setdefault("MUJOCO_GL", "egl")


def _register_env() -> None:
    """Register the Gymnasium id; the entry point is a string, so nothing heavy loads here."""
    import gymnasium

    if "atg-lab/ARcube-v0" not in gymnasium.registry:
        gymnasium.register(id="atg-lab/ARcube-v0", entry_point="collect.env:ARCubeEnv")


_register_env()
