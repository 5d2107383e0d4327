"""The ground truth's eyes: the collector's world driver, on a noise-free world unless a config
says otherwise, that also knows where the base stands about the cube (evaluation only, never the
robot's perception)."""

from __future__ import annotations

import copy
import math

from analyze.truth.resting import UPRIGHT, rest_on
from atglab.objects import DEFAULT_OBJECT
from collect import WorldDriver
from collect.config import NoiseConfig, WorldConfig
from collect.world import World

# The driver's fields a snapshot keeps besides the world's state (WorldDriver.restart's).
_DRIVER_FIELDS = ("next_step", "aspect", "centre", "observation", "frame")


class Observer(WorldDriver):
    """The collector's world driver on a noise-free world, with the base's viewing angle; the
    object rests on `face` (analyze.truth.resting; upright unless asked)."""

    def __init__(
        self,
        seed: int,
        obj: str = DEFAULT_OBJECT,
        config: WorldConfig | None = None,
        face: str = UPRIGHT,
    ) -> None:
        # Noise off unless a config says otherwise (the offline world's agreement uses a trial's).
        super().__init__(
            World(config or WorldConfig(noise=NoiseConfig(enabled=False), object=obj), seed=seed)
        )
        rest_on(self.world, face)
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

    def snapshot(self) -> dict:
        """The world's state and perception's, so a chain of actions can resume from here."""
        perception = {k: v for k, v in vars(self.perception).items() if k != "_detector"}
        return {
            "world": self.world.get_state(),
            "perception": copy.deepcopy(perception),  # its detector is stateless: shared
            "driver": copy.deepcopy({k: getattr(self, k) for k in _DRIVER_FIELDS}),
        }

    def resume(self, snap: dict) -> None:
        """Back to a snapshot's world and perception (the snapshot stays reusable)."""
        self.world.set_state(snap["world"])
        vars(self.perception).update(copy.deepcopy(snap["perception"]))
        for key, value in copy.deepcopy(snap["driver"]).items():
            setattr(self, key, value)
