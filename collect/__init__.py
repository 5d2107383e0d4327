"""collect: the simulated world (MuJoCo), the world driver, the rollout and crash-safe collector,
Rerun recordings, and the world as a Gymnasium environment (`gymnasium.make("atg-lab/ARcube-v0")`).

`WorldDriver(world).act(action, rho) -> Percepts` is the world plus online perception. Names load
on first use, so `import collect.config` does not pull in MuJoCo, OpenCV or Rerun.
"""

from __future__ import annotations

import atglab  # first: it pins the BLAS kernels before numpy loads

# isort: split

from typing import TYPE_CHECKING

import gymnasium

_EXPORTS = {
    "Percepts": "collect.driver",
    "StepRows": "collect.driver",
    "WorldDriver": "collect.driver",
}

__all__ = ["Percepts", "StepRows", "WorldDriver"]

if TYPE_CHECKING:
    from collect.driver import Percepts, StepRows, WorldDriver


__getattr__, __dir__ = atglab.lazy_exports(__name__, _EXPORTS)


def _register_env() -> None:
    """Register the Gymnasium id; the entry point is a string, so nothing heavy loads here."""
    if "atg-lab/ARcube-v0" not in gymnasium.registry:
        gymnasium.register(id="atg-lab/ARcube-v0", entry_point="collect.env:ARCubeEnv")


_register_env()
