"""collect: the simulated world (MuJoCo) and, later, the collector that logs every interaction."""

import os

# Headless rendering by default, so nobody has to know about MUJOCO_GL.
os.environ.setdefault("MUJOCO_GL", "egl")
