"""`replicate bench sim`: environment frames per second against bare `cast_rays` on the same rays.

ratio = env_fps / raycast_fps says how much of a step is rendering (the bare casts replay the env's own rays of
the last 32 timed steps, each once): everything else (motion, step filter, metrics,
sensors, noise, ray building) is the overhead. Random actions are drawn from the three motion actions (a random
STOP would end most episodes within a few steps and the benchmark would mostly time resets).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from replicate.sim.scenes import generate_apartment
from replicate.sim.world import World
from replicate.task.env import VectorPointNavEnv
from replicate.task.episodes import generate_episodes


def _time_env(cfg, episodes, world, envs: int, steps: int, seed: int) -> dict:
    env = VectorPointNavEnv(cfg, episodes, envs, seed, world)
    env.reset()
    rng = np.random.default_rng(seed)
    for _ in range(3):  # warm-up: caches, first-touch allocations
        env.step(rng.integers(1, 4, envs))
    recorded = []  # the rays of (up to) the last 32 steps, cast again bare below
    env_s = 0.0
    for k in range(steps):
        actions = rng.integers(1, 4, envs)
        t0 = time.perf_counter()
        env.step(actions)
        env_s += time.perf_counter() - t0
        if k >= steps - 32:
            recorded.append(env.camera.last_rays.copy())  # outside the timed region
    t0 = time.perf_counter()
    for rays in recorded:
        world.rays.cast_tensor(rays)["t_hit"].numpy()
    ray_s = time.perf_counter() - t0
    env_fps, ray_fps = envs * steps / env_s, envs * len(recorded) / ray_s
    return {"env_fps": round(env_fps, 1), "raycast_fps": round(ray_fps, 1), "ratio": round(env_fps / ray_fps, 3)}


def bench_sim(cfg, envs: int = 16, height: int = 128, width: int = 128, steps: int = 100, scenes: int = 4,
              preset: str = "mini", seed: int = 0, noise: bool = True) -> dict:
    sim = dataclasses.replace(cfg.sim, width=width, height=height)
    clean = dataclasses.replace(cfg, sim=dataclasses.replace(sim, actuation="none", redwood="off"))
    world = World(clean.sim)
    episodes = []
    for k in range(scenes):
        name = f"bench_{preset}_{k}"
        loaded = world.add_mesh(name, generate_apartment(seed * 1000 + k, preset))
        episodes += generate_episodes(loaded.grid, name, 25, np.random.default_rng(seed + k), cfg.episodes.generator)
    out = {"envs": envs, "height": height, "width": width, "steps": steps, "scenes": scenes, "preset": preset}
    out.update(_time_env(clean, episodes, world, envs, steps, seed))
    if noise:
        realistic = dataclasses.replace(cfg, sim=dataclasses.replace(
            sim, actuation="pyrobot", allow_sliding=False, redwood=cfg.sim.redwood if cfg.sim.redwood != "off"
            else "v017_cuda"))
        noisy = _time_env(realistic, episodes, world, envs, steps, seed)
        out["noise"] = {"redwood": realistic.sim.redwood, "actuation": "pyrobot", **noisy,
                        "cost": round(1.0 - noisy["env_fps"] / out["env_fps"], 3)}
    return out
