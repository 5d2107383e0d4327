"""The ground truth's eyes: the collector's world driver, on a noise-free world unless a config
says otherwise, that also knows where the base stands about the cube (evaluation only, never the
robot's perception)."""

from __future__ import annotations

import math

from atglab.objects import DEFAULT_OBJECT
from collect import WorldDriver
from collect.config import NoiseConfig, WorldConfig
from collect.world import World


class Observer(WorldDriver):
    """The collector's world driver on a noise-free world, with the base's viewing angle."""

    def __init__(
        self, seed: int, obj: str = DEFAULT_OBJECT, config: WorldConfig | None = None
    ) -> None:
        # Noise off unless a config says otherwise (the offline world's agreement uses a trial's).
        super().__init__(
            World(config or WorldConfig(noise=NoiseConfig(enabled=False), object=obj), seed=seed)
        )
        self.start()

    def start(self) -> None:
        """Fresh perception (as at a trial's start), the world where it is, and a first look;
        until a tag is seen, actions aim at the true centre, read from an observation first."""
        self.restart(self.world.observe().object_pos)
        self.look()

    def phi(self) -> float:
        """The base's polar angle about the true cube centre (evaluation, not control)."""
        base, cube = self.world.base_pose(), self.world.object_position()
        return math.atan2(base[1] - cube[1], base[0] - cube[0])
