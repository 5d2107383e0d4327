"""Two agents written only against the Gymnasium API, each logging a run, scored against truth.

    python docs/examples/gym_agents.py --steps 200 --seed 1 --truth data/ground_truth

- `random`: uniform action type among the available ones (`info["action_mask"]`), uniform
  parameters in the action space's boxes.
- `curious`: a small intrinsically motivated agent, tabular Q-learning on the environment's
  intrinsic reward (`novelty`: 1 / n per transition). Its state is the aspect it sees (the
  observation's tag set and grasp flag), its actions ORBIT by one of 8 angle bins (the bin's
  centre, jittered within the bin) or GRASP at one of 3 x 3 x 3 grid points; values start
  optimistic (1.0, the reward of anything new), so it tries what it has not tried and returns
  to transitions that still pay.

Both go through `ExperienceLogger`, so each run is a collect run folder; the score is the model
error of the ATG learned from it (`analyze.scores.error_trace.trace_run`: the run's own log replayed
through the learner's model) against the empirical ground truth, and the number of true ORBIT
edges found. Build the truth first: `python -m analyze ground-truth --actions orbit`.
Draws come from `atglab.seeding.make_rng(seed, Stream.AGENT)`, as every draw in atg-lab does.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import defaultdict
from pathlib import Path

import gymnasium
import numpy as np

import collect  # noqa: F401  (registers atg-lab/ARcube-v0)
from atglab.seeding import Stream, make_rng
from collect.logging_wrapper import ExperienceLogger

ENV_ID = "atg-lab/ARcube-v0"
THETA_BINS = 8


def random_agent(env: gymnasium.Env, seed: int) -> None:
    rng = make_rng(seed, Stream.AGENT)
    space = env.action_space
    obs, info = env.reset(seed=seed)
    done = False
    while not done:
        allowed = np.flatnonzero(info["action_mask"]["type"])
        action = {
            "type": int(rng.choice(allowed)),
            "theta": rng.uniform(space["theta"].low, space["theta"].high),
            "rho": rng.uniform(space["rho"].low, space["rho"].high),
        }
        obs, reward, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    env.close()


def _key(obs: dict) -> tuple:
    return (*obs["tags"].tolist(), int(obs["grasp"]))


def curious_agent(
    env: gymnasium.Env, seed: int, alpha: float = 0.5, gamma: float = 0.5, jitter: float = 1.0
) -> None:
    """Tabular Q-learning on the intrinsic reward over (aspect, action bin), optimistic start."""
    rng = make_rng(seed, Stream.AGENT)
    space = env.action_space
    types = env.unwrapped.action_types  # names of the Discrete `type` values
    low, high = space["rho"].low, space["rho"].high
    grid = [low + (high - low) * np.array(p) / 2.0 for p in np.ndindex(3, 3, 3)]
    choices = [("ORBIT", b) for b in range(THETA_BINS)]
    choices += [("GRASP", g) for g in range(len(grid))] if "GRASP" in types else []
    choices += [("RELEASE", 0)] if "RELEASE" in types else []
    q: dict[tuple, dict[int, float]] = defaultdict(lambda: dict.fromkeys(range(len(choices)), 1.0))
    width = 2 * math.pi / THETA_BINS

    obs, info = env.reset(seed=seed)
    done = False
    while not done:
        state = _key(obs)
        allowed = {types[i] for i in np.flatnonzero(info["action_mask"]["type"])}
        options = [i for i, (name, _) in enumerate(choices) if name in allowed]
        best = max(q[state][i] for i in options)
        pick = int(rng.choice([i for i in options if q[state][i] == best]))
        name, arg = choices[pick]
        theta = -math.pi + (arg + 0.5 + jitter * rng.uniform(-0.5, 0.5)) * width
        action = {
            "type": types.index(name),
            "theta": np.array([min(theta, math.pi)]),
            "rho": grid[arg] if name == "GRASP" else (low + high) / 2,
        }
        obs, reward, terminated, truncated, info = env.step(action)
        nxt = _key(obs)
        target = reward + gamma * max(q[nxt].values())
        q[state][pick] += alpha * (target - q[state][pick])
        done = terminated or truncated
    env.close()


AGENTS = {"random": random_agent, "curious": curious_agent}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--actions", default="orbit", help="orbit or orbit,grasp")
    parser.add_argument("--reward", default="novelty", help="an entry of learn.REWARDS")
    parser.add_argument("--runs", type=Path, default=Path("data/runs"))
    parser.add_argument("--truth", type=Path, default=Path("data/ground_truth"))
    parser.add_argument("--no-recording", dest="recording", action="store_false")
    args = parser.parse_args(argv)

    from analyze.scores.error_trace import trace_run
    from analyze.truth.ground_truth import TruthError, read_truth

    try:
        truth = read_truth(args.truth)
    except TruthError as exc:
        print(f"error: {exc} (build it: python -m analyze ground-truth --actions orbit)")
        return 2
    for name, agent in AGENTS.items():
        env = gymnasium.make(
            ENV_ID,
            config={"reward": args.reward},
            actions=args.actions,
            max_steps=args.steps,
        )
        out = args.runs / f"gym-{name}-{args.actions.replace(',', '-')}-seed{{seed}}"
        logged = ExperienceLogger(env, out, policy=f"gym-{name}", recording=args.recording)
        agent(logged, args.seed)
        _, trace = trace_run(logged.run_dir, truth.orbit)
        print(
            f"{name}: run {logged.run_dir}, model error {trace.error[-1]:.3f} rad, "
            f"{trace.truth_found[-1]} of {len(truth.orbit)} true ORBIT edges, "
            f"{trace.edges[-1]} edges learned"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
