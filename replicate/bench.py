"""`replicate bench sim` and `replicate bench train` (docs/performance.md §1).

bench sim: environment frames per second against bare `cast_rays` on the same rays.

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
    return {"env_fps": round(env_fps, 1), "raycast_fps": round(ray_fps, 1),
            "ratio": float(f"{env_fps / ray_fps:.4g}")}  # 4 significant digits: a small ratio keeps its precision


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
# `replicate bench train`: a real training run of the config, as `replicate train` runs it (train.workers DD-PPO
# processes of ppo.num_envs envs each, train.threads each), from a fresh policy, so that episode resets come at the
# rate the policy causes them. `warmup` updates first (imports, caches, allocator), then `updates` timed ones:
#
#   fps        timed frames / their wall-clock (rank 0's update-to-update time, logging and checkpoints included)
#   split      rank 0's seconds per frame in sim / forward (policy.act and the frozen backbone's map) / update
#              (the PPO epochs) / comm (every collective: the gradient all-reduce, frame counts, statistics;
#              waiting for the other workers is in it) / other (the rest of the update-to-update time)
#   alone      the same work timed alone after the run, one part at a time, every rank at once on its own work
#              (as they trained side by side): a fresh env replays the rank's actions from the same reset (sim),
#              policy.act over its last rollout (forward), ppo_update on it from the policy before that update
#              (update); forward and update are the median of 3. alone_single: rank 0's replay again in this
#              process with nothing else running (alone / alone_single = what the workers cost each other)
#   bound_fps  workers / (sim + forward + update alone, per frame): the parts without comm and other overhead
#   ratio      fps / bound_fps
# The workers run this module (`python -m replicate.bench`, started by launch.run_workers): scripts/bench_compare.sh
# times an old commit's training code with this harness (this file and train/launch.py).
BENCH_DUMP = "bench_rank{}.pt"


def bench_train(cfg, updates: int = 8, warmup: int = 2, workdir=None) -> dict:
    """_bench_train on the config's episodes (data.episodes_dir), or, where that split does not exist yet (a fresh
    checkout), on a small procedural set made for the bench in a temporary folder ("data": "generated")."""
    if (Path(cfg.data.episodes_dir) / cfg.train.split).exists():
        return {**_bench_train(cfg, updates, warmup, workdir), "data": str(cfg.data.episodes_dir)}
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
        return {**_bench_train(cfg, updates, warmup, workdir), "data": "generated"}


def _bench_train(cfg, updates: int, warmup: int, workdir=None) -> dict:
    import tempfile

    import torch
    import yaml

    from replicate.config import config_to_dict
    from replicate.train.runs import read_log

    assert updates >= 1 and warmup >= 1, "bench train needs at least one warm-up and one timed update"
    workers = cfg.train.workers
    frames_per_update = workers * cfg.ppo.num_envs * cfg.ppo.num_steps
    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        tmp = Path(tmp)
        run_cfg = dataclasses.replace(cfg, train=dataclasses.replace(  # the config's checkpoints, as in training
            cfg.train, total_frames=(warmup + updates) * frames_per_update, max_minutes=0.0))
        if cfg.agent.encoder == "pretrained" and not cfg.train.encoder_path:  # a random frozen backbone times the same
            from replicate.agent.policy import Policy
            path = tmp / "encoder.pt"
            torch.save({"backbone": Policy(cfg.agent, cfg.sim.height, cfg.sim.width).backbone_state_dict()}, path)
            run_cfg = dataclasses.replace(run_cfg, train=dataclasses.replace(run_cfg.train, encoder_path=str(path)))
        if workers == 1:
            _worker(run_cfg, tmp / "run", warmup)
        else:
            (tmp / "config.yaml").write_text(yaml.safe_dump(config_to_dict(run_cfg), sort_keys=False))
            from replicate.errors import KitError
            from replicate.train.launch import run_workers

            rc = run_workers([str(tmp / "config.yaml"), str(tmp / "run"), str(warmup)], workers, cfg.train.threads,
                             module="replicate.bench")  # the DD-PPO ranks `replicate train` would start
            if rc:
                raise KitError(f"bench train: a worker failed (exit code {rc}); its error is printed above")
        dump = torch.load(tmp / "run" / BENCH_DUMP.format(0), weights_only=True)
        comm = [sum(torch.load(tmp / "run" / BENCH_DUMP.format(r), weights_only=True)["comm_s"][warmup:])
                for r in range(workers)]
        log = read_log(tmp / "run")[warmup:]
        alone = dump["alone"]
        single = _alone(run_cfg, dump) if workers > 1 else alone  # rank 0's work again, nothing else running
    n_frames = frames_per_update * len(log)
    wall = float(sum(dump["update_s"][warmup:]))
    per_frame = workers / n_frames  # rank 0's seconds per frame of its own envs
    split = {k: sum(r.get(f"time_{k}", 0.0) for r in log) * per_frame for k in ("sim", "forward", "update", "comm")}
    split["other"] = wall * per_frame - sum(split.values())
    fps = n_frames / wall
    bound = workers / sum(alone[k] for k in ("sim", "forward", "update"))
    return {"width": cfg.sim.width, "height": cfg.sim.height, "workers": workers, "envs": cfg.ppo.num_envs,
            "steps": cfg.ppo.num_steps, "threads": cfg.train.threads, "warmup": warmup, "updates": len(log),
            "fps": round(fps, 1), "bound_fps": round(bound, 1), "ratio": float(f"{fps / bound:.4g}"),
            "split_s_per_frame": {k: round(v, 6) for k, v in split.items()},
            "comm_s_per_frame_by_rank": [round(c * per_frame, 6) for c in comm],
            "alone_s_per_frame": {k: round(v, 6) for k, v in alone.items() if k != "resets"},
            "alone_single_s_per_frame": {k: round(v, 6) for k, v in single.items() if k != "resets"},
            "episodes": sum(r["episodes"] for r in log), "replayed_resets": alone["resets"]}


def _worker(cfg, run_dir: Path, warmup: int):
    """One rank's training run, then its own work replayed alone (`_alone`; every rank at once, as they trained).
    Every rank keeps its seconds in collectives per update in RUN/bench_rank<r>.pt; rank 0 also its replay's
    inputs (for a second replay with nothing else running), its update-to-update wall-clock and replay times."""
    import os

    import torch

    from replicate.train.trainer import train

    actions, used_steps, last, stamps, comm = [], [], {}, [time.perf_counter()], []

    def progress(record, buf, used, policy):  # copies of this rank's work, outside its timed parts
        stamps.append(time.perf_counter())
        comm.append(record.get("time_comm", 0.0))  # this rank's own (its record is not the logged one)
        actions.append(buf.actions[:used].cpu().clone())
        used_steps.append(used)
        last.update(buf={k: _copy(v) for k, v in vars(buf).items()}, steps=used,
                    policy={k: v.clone() for k, v in policy.state_dict().items()})

    train(cfg, run_dir, "bench", progress=progress)
    rank = int(os.environ.get("RANK", "0"))
    dump = {"actions": torch.cat(actions), "skip": sum(used_steps[:warmup]), "buf": last["buf"],
            "steps": last["steps"], "policy": last["policy"], "rank": rank,
            "update_s": [b - a for a, b in zip(stamps[:-1], stamps[1:])], "comm_s": comm}
    dump["alone"] = _alone(cfg, dump, lambda part: _barrier(Path(run_dir), part, rank, cfg.train.workers))
    torch.save(dump if rank == 0 else {"comm_s": comm}, Path(run_dir) / BENCH_DUMP.format(rank))


def _copy(v):
    import torch

    if isinstance(v, torch.Tensor):
        return v.detach().cpu().clone()
    if isinstance(v, dict):
        return {k: _copy(x) for k, x in v.items()}
    return v if isinstance(v, (int, float, str, bool)) else None


def _barrier(run_dir: Path, part: str, rank: int, workers: int, timeout_s: float = 600.0):
    """Wait until every rank has reached `part` (files in the run folder: the process group is gone by now)."""
    (run_dir / f".{part}.{rank}").touch()
    t0 = time.time()
    while len(list(run_dir.glob(f".{part}.*"))) < workers:
        if time.time() - t0 > timeout_s:
            raise RuntimeError(f"bench train: the other workers did not reach '{part}' in {timeout_s:.0f} s")
        time.sleep(0.005)


def _median_s(fn, barrier, repeats: int = 3) -> float:
    """The median wall-clock of `repeats` calls of fn (the first after `barrier`, the rest back to back)."""
    barrier()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return sorted(times)[repeats // 2]


def _alone(cfg, dump: dict, barrier=lambda part: None) -> dict:
    """Seconds per frame of sim, forward and update of one rank's work (dump), each part timed alone; every rank
    starts each part together (barrier), so the parts run side by side as the workers' training did."""
    import torch

    from replicate.agent.policy import build_policy
    from replicate.task.episodes import split_episodes
    from replicate.train import ddppo
    from replicate.train.ppo import make_optimizer, ppo_update
    from replicate.train.rollouts import RolloutBuffer, observe

    torch.set_num_threads(max(1, cfg.train.threads))
    n = cfg.ppo.num_envs
    actions = dump["actions"].numpy()
    seed = ddppo.worker_seed(cfg.seed, dump["rank"], n)
    world = World(cfg.sim, cfg.data.scenes_dir)
    world.rays.threads = cfg.train.threads  # as the trainer sets it (an older RayScene just ignores it)
    env = VectorPointNavEnv(cfg, split_episodes(cfg.data.episodes_dir, cfg.train.split), n, seed, world,
                            privileged=True, goal_sensor=cfg.train.goal_sensor)
    env.reset(seed=seed)
    sim_s, resets = 0.0, 0
    barrier("sim")
    for k, a in enumerate(actions):
        t0 = time.perf_counter()
        _, _, term, trunc, _ = env.step(a)
        if k >= dump["skip"]:  # after the warm-up updates, as in the run
            sim_s += time.perf_counter() - t0
            resets += int((term | trunc).sum())
    sim = sim_s / max(1, (len(actions) - dump["skip"]) * n)

    b, used = dump["buf"], dump["steps"]
    policy = build_policy(cfg)  # the run's config (its encoder file still exists), then the run's weights
    policy.load_state_dict(dump["policy"])
    buf = RolloutBuffer(b["num_steps"], b["num_envs"], {k: tuple(v.shape[2:]) for k, v in b["obs"].items()},
                        b["state0"])
    for k, v in b.items():
        if isinstance(v, (torch.Tensor, dict)):
            setattr(buf, k, v)
    policy.eval()

    def forward():  # policy.act over the rollout, as collect_rollout runs it (its observe included)
        state = {k: v.clone() for k, v in buf.state0.items()}
        for t in range(used):
            o = observe({k: v[t].numpy() for k, v in buf.obs.items() if k != "backbone_features"}, policy)
            state = policy.act(o, buf.prev_actions[t], buf.masks[t], state)["state"]

    opt = make_optimizer(policy, cfg.ppo)
    fwd = _median_s(forward, lambda: barrier("forward")) / (used * n)
    upd = _median_s(lambda: ppo_update(policy, opt, buf, cfg.ppo, cfg.agent, cfg.agent.beta, used),
                    lambda: barrier("update")) / (used * n)
    return {"sim": sim, "forward": fwd, "update": upd, "resets": resets}


if __name__ == "__main__":  # a DD-PPO rank that launch.run_workers started: CONFIG RUN_DIR WARMUP
    import sys

    from replicate.config import load_config
    from replicate.train.launch import exit_worker, guard_launcher

    guard_launcher()  # ends with the bench that started it
    _worker(load_config(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3]))
    exit_worker(0)  # no interpreter teardown in a worker (launch.exit_worker)
