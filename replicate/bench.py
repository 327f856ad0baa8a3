"""`replicate bench sim`: environment frames per second against bare `cast_rays` on the same rays.

ratio = env_fps / raycast_fps says how much of a step is rendering (the bare casts replay the env's own rays of
the last 32 timed steps, each once): everything else (motion, step filter, metrics,
sensors, noise, ray building) is the overhead. Random actions are drawn from the three motion actions (a random
STOP would end most episodes within a few steps and the benchmark would mostly time resets).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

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


# ---------------------------------------------------------------------------------------------- bench train
def bench_train(cfg, updates: int = 3, workdir=None) -> dict:
    """_bench_train on the config's episodes (data.episodes_dir), or, where that split does not exist yet (a fresh
    checkout), on a small procedural set made for the bench in a temporary folder ("data": "generated")."""
    if (Path(cfg.data.episodes_dir) / cfg.train.split).exists():
        return {**_bench_train(cfg, updates, workdir), "data": str(cfg.data.episodes_dir)}
    import tempfile

    from replicate.sim.scenes import write_scene_set
    from replicate.task.episodes import make_episodes

    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        root = Path(tmp)
        n = min(cfg.episodes.per_scene.get(cfg.train.split, 50), 50)
        cfg = dataclasses.replace(cfg, data=dataclasses.replace(cfg.data, scenes_dir=str(root / "scenes"),
                                                                episodes_dir=str(root / "episodes")),
                                  episodes=dataclasses.replace(cfg.episodes, per_scene={cfg.train.split: n}))
        write_scene_set(root / "scenes", cfg.scenes.preset, 4, cfg.scenes.seed, (1.0, 0.0, 0.0))
        make_episodes(cfg, root / "scenes", root / "episodes", splits=(cfg.train.split,))
        return {**_bench_train(cfg, updates, workdir), "data": "generated"}


def _bench_train(cfg, updates: int = 3, workdir=None) -> dict:
    """Frames/s of a short training run, split into simulation / policy forward / update, against the bound
    1 / (sim + forward + update seconds per frame), each measured alone on the run's own work:

      sim      a fresh env (same seed, cold caches) replays the run's actions: the same steps and resets
      forward  policy.act (and the frozen backbone's map) over the last rollout's observations
      update   ppo_update on a copy of the last rollout, from a copy of the policy before that update
    The first update is a warm-up: it is replayed but not timed. The run goes to a temporary folder."""
    import copy
    import tempfile

    import torch

    from replicate.train import ddppo
    from replicate.train.ppo import make_optimizer, ppo_update
    from replicate.train.runs import read_log
    from replicate.task.episodes import split_episodes
    from replicate.train.rollouts import observe
    from replicate.train.trainer import train

    n, steps = cfg.ppo.num_envs, cfg.ppo.num_steps
    torch.set_num_threads(max(1, cfg.train.threads))
    actions, last = [], {}

    def after_update(record, buf, used, policy):  # the run's actions; a copy of the last rollout only (a copy
        actions.extend(buf.actions[:used].cpu().numpy().copy())  # of every rollout would count in the run time)
        if record["update"] == updates + 1:
            last.update(buf=copy.deepcopy(buf), steps=used, policy=copy.deepcopy(policy))

    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        run_cfg = dataclasses.replace(cfg, train=dataclasses.replace(
            cfg.train, total_frames=(updates + 1) * n * steps, max_minutes=0.0, checkpoint_every=10 ** 9))
        if cfg.agent.encoder == "pretrained" and not cfg.train.encoder_path:  # a random frozen backbone times the same
            from replicate.agent.policy import Policy
            path = Path(tmp) / "encoder.pt"
            torch.save({"backbone": Policy(cfg.agent, cfg.sim.height, cfg.sim.width).backbone_state_dict()}, path)
            run_cfg = dataclasses.replace(run_cfg, train=dataclasses.replace(run_cfg.train, encoder_path=str(path)))
        train(run_cfg, Path(tmp) / "run", "bench", progress=after_update)
        log = read_log(Path(tmp) / "run")[1:]
    frames = sum(n * steps for _ in log)
    wall = sum(n * steps / r["fps"] for r in log)
    split = {k: sum(r[k] for r in log) / frames for k in ("time_sim", "time_forward", "time_update")}

    # sim alone: the same actions from the same reset in a fresh env (its goal-field cache cold, as in the run)
    seed = ddppo.worker_seed(cfg.seed, 0, n)
    env = VectorPointNavEnv(cfg, split_episodes(cfg.data.episodes_dir, cfg.train.split), n, seed, World(cfg.sim, cfg.data.scenes_dir),
                            privileged=True, goal_sensor=cfg.train.goal_sensor)
    env.reset(seed=seed)
    sim_s, resets = 0.0, 0
    for k, a in enumerate(actions):
        t0 = time.perf_counter()
        _, _, term, trunc, _ = env.step(a)
        if k >= steps:  # after the warm-up update
            sim_s += time.perf_counter() - t0
            resets += int((term | trunc).sum())
    sim = sim_s / max(1, (len(actions) - steps) * n)

    # forward and update alone on the last rollout
    buf, used, policy = last["buf"], last["steps"], last["policy"]
    state = {k: v.clone() for k, v in buf.state0.items()}
    policy.eval()
    t0 = time.perf_counter()
    with torch.no_grad():
        for t in range(used):
            o = {k: v[t] for k, v in buf.obs.items() if k != "backbone_features"}
            o = observe({k: v.numpy() for k, v in o.items()}, policy)
            state = policy.act(o, buf.prev_actions[t], buf.masks[t], state)["state"]
    fwd = (time.perf_counter() - t0) / (used * n)
    opt = make_optimizer(policy, cfg.ppo)
    t0 = time.perf_counter()
    ppo_update(policy, opt, buf, cfg.ppo, cfg.agent, cfg.agent.beta, used)
    upd = (time.perf_counter() - t0) / (used * n)
    bound = 1.0 / (sim + fwd + upd)
    fps = frames / wall
    return {"width": cfg.sim.width, "height": cfg.sim.height, "envs": n, "steps": steps, "updates": len(log),
            "fps": round(fps, 1), "bound_fps": round(bound, 1), "ratio": round(fps / bound, 3),
            "split_s_per_frame": {k[5:]: round(v, 6) for k, v in split.items()},
            "alone_s_per_frame": {"sim": round(sim, 6), "forward": round(fwd, 6), "update": round(upd, 6)},
            "episodes": sum(r["episodes"] for r in log), "replayed_resets": resets, "threads": cfg.train.threads}
