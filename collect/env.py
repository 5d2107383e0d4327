"""The world and online perception as a Gymnasium environment: `atg-lab/ARcube-v0`.

Every step runs `collect.rollout.Rollout.act` on the world driver, exactly what `python -m collect`
runs after its own policy selected, so an agent's steps produce the same rows for the raw tables.
The contract (action and observation spaces, flagged no-ops, reward, reset seeds, rendering) is
docs/gym.md.
"""

from __future__ import annotations

import copy
import math
import os
import re
import warnings
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor
from pathlib import Path
from typing import Any, cast

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.error import InvalidAction, ResetNeeded

from atglab.config_io import from_dict
from atglab.objects import get_object
from atglab.schemas import SELECTIONS
from atglab.seeding import Stream, make_rng
from collect.checks import check_config, load_config
from collect.driver import StepRows, WorldDriver
from collect.rollout import Rollout
from collect.settings import CollectConfig, learner_config, parse_actions
from collect.world import World
from learn import Learner, Selection, available_actions

ENV_ID = "atg-lab/ARcube-v0"
RELEASE = "RELEASE"
LIFT = "LIFT"
PLACE = "PLACE"
# The visual tokens of an aspect string (docs/data.md): `ARtag:0 ARtag:4 | grasp`.
_TAG_TOKEN = re.compile(r"\bARtag:(\d+)\b")
INVALID_ACTION_MODES = ("noop", "raise")
# Bounds of the wrench observation: far beyond anything the hands meet (a squeeze holds ~15 N),
# finite so that the space can be sampled; readings are clipped to them.
FORCE_LIMIT = 1000.0  # N
TORQUE_LIMIT = 100.0  # N m
_SEED_LIMIT = 2**31 - 1  # trial seeds drawn for unseeded resets lie in [0, 2^31 - 1)


class InvalidActionWarning(UserWarning):
    """An action the world cannot take now was a no-op (warned once per env)."""


def _resolve_config(config: CollectConfig | Mapping | str | os.PathLike | None) -> CollectConfig:
    if config is None or isinstance(config, CollectConfig):
        return config or CollectConfig()
    if isinstance(config, Mapping):
        return from_dict(CollectConfig, dict(config))
    if isinstance(config, str | os.PathLike):
        return load_config(Path(config))
    raise TypeError(f"config must be a CollectConfig, a dict or a TOML path, got {config!r}")


def _resolve_actions(actions: str | Sequence[str]) -> tuple[str, ...]:
    """ "orbit", "orbit,grasp", "orbit,grasp,lift,place" or the tuple of names collect uses."""
    text = actions if isinstance(actions, str) else ",".join(str(a) for a in actions)
    return parse_actions(text)


def _action_types(actions: tuple[str, ...]) -> tuple[str, ...]:
    """The values of action["type"]: ORBIT, GRASP and RELEASE keep their indices in every set
    that has them (an agent written for "orbit,grasp" steps the same types), LIFT and PLACE
    come after."""
    grasp = ("GRASP", RELEASE) if "GRASP" in actions else ()
    return ("ORBIT", *grasp, *(a for a in actions if a in (LIFT, PLACE)))


def _action_space(types: tuple[str, ...], low: np.ndarray, high: np.ndarray) -> spaces.Dict:
    """type, ORBIT's theta and GRASP's rho; with PLACE also its psi (the world's whole domain)."""
    action = {
        "type": spaces.Discrete(len(types)),
        "theta": spaces.Box(-math.pi, math.pi, shape=(1,), dtype=np.float64),
        "rho": spaces.Box(low, high, dtype=np.float64),
    }
    if PLACE in types:
        action["psi"] = spaces.Box(-math.pi, math.pi, shape=(1,), dtype=np.float64)
    return spaces.Dict(action)


class ARCubeEnv(gymnasium.Env):
    """The ARcube world as a `gymnasium.Env` (module docstring: the whole contract)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}
    # Set in __init__ and by every seeded reset, never None here (gymnasium.Env allows None).
    _np_random: np.random.Generator

    def __init__(
        self,
        config: CollectConfig | Mapping | str | os.PathLike | None = None,
        *,
        actions: str | Sequence[str] = "orbit,grasp",
        max_steps: int = 500,
        intrinsic_reward: bool = True,
        images: bool = False,
        wrenches: bool = False,
        invalid_action: str = "noop",
        selection: str = "agent",
        render_mode: str | None = None,
    ) -> None:
        self.config = _resolve_config(config)
        check_config(self.config)  # the ranges collect checks, before a world is built
        self.actions = _resolve_actions(actions)
        if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1:
            raise ValueError(f"max_steps must be a whole number >= 1, got {max_steps!r}")
        if invalid_action not in INVALID_ACTION_MODES:
            raise ValueError(
                f"invalid_action must be one of {', '.join(INVALID_ACTION_MODES)}, "
                f"got {invalid_action!r}"
            )
        if selection not in SELECTIONS:
            raise ValueError(f"selection must be one of {', '.join(SELECTIONS)}, got {selection!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.max_steps = max_steps
        self.intrinsic_reward = bool(intrinsic_reward)
        self.images = bool(images)
        self.wrenches = bool(wrenches)
        self.invalid_action = invalid_action
        self.selection = selection  # the experiences row's `selection` label for this agent
        self.render_mode = render_mode
        self.action_types = _action_types(self.actions)
        # The names of action["type"]'s values; an instance's metadata, as they depend on actions.
        self.action_names = self.action_types
        self.metadata = {**type(self).metadata, "action_names": list(self.action_names)}
        self._warned_invalid = False

        world = self.config.world
        self._grasp_low = np.array(world.grasp_low, dtype=np.float64)
        self._grasp_high = np.array(world.grasp_high, dtype=np.float64)
        self.action_space = _action_space(self.action_types, self._grasp_low, self._grasp_high)
        # In the order the messages name them (the Dict space sorts its keys).
        self._action_keys = ("type", "theta", "rho", *(("psi",) if PLACE in self.actions else ()))
        # One bit per tag id of the configured object (ids 0..5 on every catalogue object).
        spec = get_object(world.object, world.catalogue or None)
        self.n_tags = max(spec.tag_normals(), default=-1) + 1
        observation = {"tags": spaces.MultiBinary(self.n_tags), "grasp": spaces.Discrete(2)}
        if LIFT in self.action_types:
            observation["lifted"] = spaces.Discrete(2)
        cam = world.camera
        if self.images:
            observation["rgb"] = spaces.Box(0, 255, (cam.height, cam.width, 3), np.uint8)
            observation["depth"] = spaces.Box(0, 65535, (cam.height, cam.width), np.uint16)
        if self.wrenches:
            limit = np.array([FORCE_LIMIT] * 3 + [TORQUE_LIMIT] * 3)
            limit = np.tile(limit, (2, 1))
            observation["wrench"] = spaces.Box(-limit, limit, dtype=np.float64)
        self.observation_space = spaces.Dict(observation)

        # Unseeded resets draw trial seeds from this stream (seed 0's until a seed is given).
        self._np_random = make_rng(0, Stream.EPISODES)
        self._np_random_seed = 0
        self._worker: Executor | None = None  # set by a logging wrapper: frames get their PNGs
        self._views = False  # and their recording JPEGs
        self._world: World | None = None
        self._learner: Learner | None = None
        self._driver: WorldDriver | None = None
        self._rollout: Rollout | None = None
        self._vocabulary: dict[str, int] = {}
        self._steps = 0
        self._ended = False
        self.trial_seed: int | None = None
        # The raw-table rows of the latest reset or step; with no logger attached
        # (enable_frame_encoding) only the experiences row, the rest is never built.
        self.last_rows: StepRows | None = None

    # ------------------------------------------------------------------ for a logging wrapper
    def enable_frame_encoding(self, worker: Executor, views: bool = False) -> None:
        """Encode each frame's PNGs (and with `views` its recording JPEG) on `worker` from the
        next reset on (the logger needs them; an environment nobody logs skips the encoding)."""
        self._worker = worker
        self._views = views

    def next_trial_seed(self, seed: int | None = None) -> int:
        """The trial seed `reset(seed=seed)` would use, without drawing it."""
        if seed is not None:
            make_rng(seed, Stream.EPISODES)  # refuses a bad seed before a logger creates a folder
            return int(seed)
        return int(copy.deepcopy(self._np_random).integers(_SEED_LIMIT))

    def make_action(self, name: str, rho: Sequence[float] | np.ndarray = ()) -> dict[str, Any]:
        """The action dict for action type `name` with its parameters (theta for ORBIT, the
        grasp offset for GRASP, psi for PLACE, none for RELEASE and LIFT); the unused
        parameters get neutral values."""
        if name not in self.action_types:
            known = ", ".join(self.action_types)
            raise ValueError(f"unknown action {name!r}; this env has {known}")
        values = np.array(rho, dtype=np.float64).reshape(-1)
        theta, grasp = np.zeros(1), (self._grasp_low + self._grasp_high) / 2
        psi = np.zeros(1)
        if name == "ORBIT":
            theta = values
        elif name == "GRASP":
            grasp = values
        elif name == PLACE:
            psi = values
        action = {"type": self.action_types.index(name), "theta": theta, "rho": grasp}
        if "psi" in self._action_keys:
            action["psi"] = psi
        return action

    def get_action_meanings(self) -> list[str]:
        """The action type of each value of action["type"] (ALE's name for it)."""
        return list(self.action_names)

    @property
    def world(self) -> World | None:
        return self._world

    @property
    def learner(self) -> Learner | None:
        return self._learner

    @property
    def steps_done(self) -> int:
        """Actions executed in this episode (no-ops not counted)."""
        return self._steps

    # ------------------------------------------------------------------------ Gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        options = dict(options or {})
        run_id = options.pop("run_id", None)
        if options:
            raise ValueError(f"reset: unknown option {sorted(options)[0]!r}; known: run_id")
        if seed is not None:
            self._np_random = make_rng(seed, Stream.EPISODES)  # also checks the seed
            self._np_random_seed = int(seed)
            trial = int(seed)
        else:
            trial = int(self._np_random.integers(_SEED_LIMIT))
        cfg = self.config
        if self._world is None:
            self._world = World(cfg.world, seed=trial)
        else:
            self._world.reset(trial)  # equal to a fresh World(seed=trial), renderer included
        self._learner = Learner(
            # The learner's model gives the reward; its policy is never asked (the agent acts).
            learner_config(cfg, "random"),
            reward=cfg.reward,
            actions=self.actions,
            seed=trial,
        )
        self.trial_seed = trial
        run_id = str(run_id) if run_id is not None else f"env-seed{trial}"
        self._driver = WorldDriver(
            self._world, run_id=run_id, worker=self._worker, views=self._views
        )
        self._rollout = Rollout(self._driver, self._learner)
        self._vocabulary = {}
        self._steps = 0
        self._ended = False
        self.last_rows = self._rollout.begin()
        return self._observation(), self._info(None, None)

    def step(self, action: Any) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        if self._rollout is None:
            raise ResetNeeded("ARcube: call reset() before step()")
        if self._ended:
            raise ResetNeeded(
                f"ARcube: the episode ended (truncated after {self._steps} actions); "
                "call reset() before stepping again"
            )
        kind, rho = self._parse(action)
        available = self._available()
        assert self._world is not None  # reset() made it before the rollout
        if kind not in available:
            world = self._world
            state = "lifted" if world.lifted else "grasping" if world.grasping else "not grasping"
            reason = f"{kind} is not available while {state}; available: {', '.join(available)}"
            if self.invalid_action == "raise":
                raise InvalidAction(f"ARcube: {reason}")
            self._warn_invalid(reason)
            self.last_rows = None
            return self._observation(), 0.0, False, False, self._info(None, reason)
        rows = self._rollout.act(Selection(kind, rho, self.selection))
        self.last_rows = rows
        self._steps += 1
        self._ended = self._steps >= self.max_steps
        row = rows.experiences[-1]
        reward = float(row["reward"]) if self.intrinsic_reward else 0.0
        return self._observation(), reward, False, self._ended, self._info(row, None)

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        if self._driver is None or self._driver.observation is None:
            raise ResetNeeded("ARcube: call reset() before render()")
        return self._driver.observation.rgb.copy()

    def close(self) -> None:
        if self._world is not None:
            self._world.close()
        self._world = None
        self._driver = None
        self._rollout = None

    # ---------------------------------------------------------------------------- helpers
    def _warn_invalid(self, reason: str) -> None:
        if self._warned_invalid:
            return
        self._warned_invalid = True
        warnings.warn(
            f"ARcube: {reason}: the step was a no-op with reward 0 (info['action_mask'] lists "
            "what is available; further no-ops of this env are not warned about; "
            "invalid_action='raise' raises instead)",
            InvalidActionWarning,
            stacklevel=3,
        )

    def _available(self) -> tuple[str, ...]:
        # The learner's rule (docs/learner.md): PLACE alone while lifted; RELEASE (and LIFT, when
        # the set has it) while grasping; else ORBIT and GRASP.
        assert self._world is not None  # only called after reset()
        world = self._world
        return available_actions(self.actions, world.grasping, world.lifted)

    def _parse(self, action: Any) -> tuple[str, np.ndarray]:
        """Check `action` against the action space; the chosen type and its rho."""
        names = ", ".join(self._action_keys)
        if not isinstance(action, Mapping):
            raise InvalidAction(f"ARcube: an action is a dict with keys {names}; got {action!r}")
        keys = set(action)
        if keys != set(self._action_keys):
            odd = sorted(keys ^ set(self._action_keys))
            raise InvalidAction(
                f"ARcube: action keys must be {names}; {odd[0]!r} is "
                f"{'unknown' if odd[0] in keys else 'missing'}"
            )
        kind = action["type"]
        n = len(self.action_types)
        if (
            isinstance(kind, bool | np.bool_)
            or not isinstance(kind, int | np.integer)
            or not 0 <= kind < n
        ):
            names = ", ".join(f"{i} {name}" for i, name in enumerate(self.action_types))
            raise InvalidAction(f"ARcube: action['type'] = {kind!r} is not one of {names}")
        half_turn = (np.array([-math.pi]), np.array([math.pi]))
        theta = self._vector(action, "theta", 1, *half_turn)
        rho = self._vector(action, "rho", 3, self._grasp_low, self._grasp_high)
        psi = self._vector(action, "psi", 1, *half_turn) if "psi" in self._action_keys else None
        name = self.action_types[int(kind)]
        if name == "ORBIT":
            # Box bounds are closed; ORBIT's angle is half-open: pi is the angle -pi.
            return name, np.array([-math.pi if theta[0] == math.pi else theta[0]])
        if name == "GRASP":
            return name, rho
        if name == PLACE:
            assert psi is not None  # the space has psi whenever it has PLACE
            return name, psi  # closed and not wrapped: -pi and pi are both ends of the reach
        return name, np.empty(0)

    @staticmethod
    def _vector(
        action: Mapping, key: str, size: int, low: np.ndarray, high: np.ndarray
    ) -> np.ndarray:
        try:
            value = np.array(action[key], dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise InvalidAction(
                f"ARcube: action[{key!r}] must be {size} numbers, got {action[key]!r}"
            ) from None
        if value.shape != (size,) or not np.all(np.isfinite(value)):
            raise InvalidAction(
                f"ARcube: action[{key!r}] must be {size} finite numbers, got {value.tolist()}"
            )
        outside = np.flatnonzero((value < low) | (value > high))
        if outside.size:
            i = int(outside[0])
            raise InvalidAction(
                f"ARcube: action[{key!r}][{i}] = {float(value[i])!r} is outside "
                f"[{float(low[i])!r}, {float(high[i])!r}]"
            )
        return value

    def _observation(self) -> dict[str, Any]:
        # Only called after reset(): the world, the driver and its first observation exist.
        assert self._driver is not None and self._world is not None
        aspect = self._driver.aspect
        tags = np.zeros(self.n_tags, dtype=np.int8)
        tags[[int(i) for i in _TAG_TOKEN.findall(aspect)]] = 1
        obs: dict[str, Any] = {"tags": tags, "grasp": np.int64(self._world.grasping)}
        if LIFT in self.action_types:
            obs["lifted"] = np.int64(self._world.lifted)
        observation = self._driver.observation
        if self.images:
            assert observation is not None and self._driver.frame is not None
            obs["rgb"] = observation.rgb.copy()
            obs["depth"] = self._driver.frame.depth_mm.copy()
        if self.wrenches:
            assert observation is not None
            wrench = np.array([np.concatenate([w.force, w.torque]) for w in observation.wrenches])
            # Built in __init__ as a Dict holding a Box.
            space = cast(spaces.Box, cast(spaces.Dict, self.observation_space)["wrench"])
            obs["wrench"] = np.clip(wrench, space.low, space.high)
        return obs

    def _info(self, row: dict | None, invalid: str | None) -> dict[str, Any]:
        # Only called after reset(): the world, the learner and the driver exist.
        assert self._driver is not None and self._world is not None and self._learner is not None
        aspect = self._driver.aspect
        index = self._vocabulary.setdefault(aspect, len(self._vocabulary))
        available = self._available()
        mask = np.array([name in available for name in self.action_types], dtype=np.int8)
        return {
            "aspect": aspect,
            "aspect_index": index,  # into this episode's vocabulary, order of first appearance
            "grasping": bool(self._world.grasping),
            "lifted": bool(self._world.lifted),
            "steps_done": self._steps,
            "trial_seed": self.trial_seed,
            "action_mask": {"type": mask, "theta": None, "rho": None},
            "experience": copy.deepcopy(row),  # the experiences row, None for a reset or no-op
            "invalid_action": invalid,
            "values_converged": self._learner.converged(),  # Algorithm 1's stop test
        }
