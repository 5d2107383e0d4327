"""World speed: physics per ORBIT, render per RGB, depth and one-pass RGB-D frame, whole ORBIT
actions, and the same ORBIT as a Gymnasium `env.step` (world + online perception + the ATG's
reward).

Run as `python -m bench.world`. Median over a seeded sequence of random ORBITs, noise on.
`env_step` is measured side by side: a second sequence alternates one bare world action
(`orbit` + `observe`, what `orbit_action` times) with one `env.step` of the same theta, and
`env_step_ratio` is the median over those pairs of env_step / orbit_action, so both sides see
the same load; `env_step_cpu_ratio` is the same in process CPU time.
"""

from __future__ import annotations

import math
import statistics
import time

from atglab.seeding import Stream, make_rng
from collect.env import ARCubeEnv
from collect.rgbd import render_rgbd_mm
from collect.world import World

N_ACTIONS = 60
# The env_step pairs: more of them, as their ratio is a few percent on a noisy VM clock.
N_PAIRS = 200


def main() -> None:
    world = World(seed=0)
    rng = make_rng(0, Stream.BENCH)
    centre = world.observe().object_pos  # the estimate; the benchmark only times the world
    physics, rgb_ms, whole = [], [], []
    renderer = world.sim.get_renderer()
    for _ in range(N_ACTIONS):
        theta = float(rng.uniform(-math.pi, math.pi))
        t0 = time.perf_counter()
        world.orbit(theta, centre)
        t1 = time.perf_counter()
        world.observe()
        t2 = time.perf_counter()
        physics.append(t1 - t0)
        whole.append(t2 - t0)
        renderer.update_scene(world.data, "head")
        t3 = time.perf_counter()
        renderer.render()
        rgb_ms.append(time.perf_counter() - t3)
    renderer.enable_depth_rendering()
    depth_ms = []
    for _ in range(20):
        t0 = time.perf_counter()
        renderer.render()
        depth_ms.append(time.perf_counter() - t0)
    renderer.disable_depth_rendering()
    env_ms, ratios, cpu_ratios = _env_pairs(world, centre, rng)
    rgbd_ms = []  # what observe() does: both from one pass (collect/rgbd.py)
    for _ in range(20):
        renderer.update_scene(world.data, "head")
        t0 = time.perf_counter()
        render_rgbd_mm(renderer)
        rgbd_ms.append(time.perf_counter() - t0)
    world.close()
    ms = 1000.0
    print(f"orbit_physics: {statistics.median(physics) * ms:.1f} ms")
    print(f"render_rgb_640x480: {statistics.median(rgb_ms) * ms:.1f} ms")
    print(f"render_depth_640x480: {statistics.median(depth_ms) * ms:.1f} ms")
    print(f"render_rgbd_one_pass_640x480: {statistics.median(rgbd_ms) * ms:.1f} ms")
    print(f"orbit_action: {statistics.median(whole) * ms:.1f} ms")
    print(f"orbit_actions_per_s: {1.0 / statistics.mean(whole):.1f} 1/s")
    print(f"env_step: {statistics.median(env_ms) * ms:.1f} ms")
    print(f"env_step_ratio: {statistics.median(ratios):.3f} x (paired, median)")
    print(f"env_step_cpu_ratio: {statistics.median(cpu_ratios):.3f} x (paired, process CPU time)")


def _env_pairs(world: World, centre, rng) -> tuple[list[float], list[float], list[float]]:
    """Alternate a bare world ORBIT + observe with an env.step of the same theta."""
    env = ARCubeEnv(actions="orbit")  # default world and camera; nobody logs, so no PNGs
    env.reset(seed=0)
    env_s, ratios, cpu_ratios = [], [], []
    clock, cpu = time.perf_counter, time.process_time
    for _ in range(N_PAIRS):
        theta = float(rng.uniform(-math.pi, math.pi))
        action = env.make_action("ORBIT", [theta])
        t0, c0 = clock(), cpu()
        world.orbit(theta, centre)
        world.observe()
        t1, c1 = clock(), cpu()
        env.step(action)
        t2, c2 = clock(), cpu()
        env_s.append(t2 - t1)
        ratios.append((t2 - t1) / (t1 - t0))
        cpu_ratios.append((c2 - c1) / (c1 - c0))
    env.close()
    return env_s, ratios, cpu_ratios


if __name__ == "__main__":
    main()
