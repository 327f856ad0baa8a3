"""The training loop behind `replicate pretrain` and `replicate train`: collect a rollout from the vector env,
run the PPO update (with the IB + aux losses), log, checkpoint. DD-PPO when launched by torchrun.

pretrain: the GPS+Compass PointNav agent (no IB, no aux; the goal is given from the current pose), whose visual
backbone is saved as `encoder.pt` (paper Sec. 5: "a visual encoder pretrained ... with GPS+Compass").
train: the IB + aux agent (or an ablation) with that backbone frozen (agent.encoder=pretrained) or from scratch.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import numpy as np
import torch

from replicate.agent.losses import beta_at
from replicate.agent.policy import Policy
from replicate.config import Config, config_to_dict
from replicate.errors import KitError
from replicate.sim.world import World
from replicate.task.env import VectorPointNavEnv
from replicate.task.episodes import load_episodes
from replicate.train import ddppo
from replicate.train.ppo import lr_at, make_optimizer, ppo_update
from replicate.train.rollouts import RolloutBuffer
from replicate.train.runs import RunDir, load_checkpoint, load_error

EPISODE_KEYS = ("success", "spl", "softspl", "distance_to_goal")


def split_episodes(cfg: Config, split: str):
    path = Path(cfg.data.episodes_dir) / split
    if not path.exists():
        raise KitError(f"no '{split}' episodes under {cfg.data.episodes_dir} (make them with `replicate episodes`)")
    eps = load_episodes(path)
    if not eps:
        raise KitError(f"{path}: the '{split}' split has no episodes")
    return eps


def to_torch(obs: dict, device=None) -> dict:
    return {k: torch.from_numpy(np.ascontiguousarray(v)).to(device) for k, v in obs.items()}


def observe(obs: dict, policy: Policy, device=None) -> dict:
    """The env's observations as tensors; with a frozen backbone also its map, computed once per frame here so
    the PPO epochs do not run the backbone again (paper.md §2 "Pretrained, frozen encoder")."""
    out = to_torch(obs, device)
    if policy.encoder.frozen:
        with torch.no_grad():
            out["backbone_features"] = policy.encoder.features(out["depth"])
    return out


ENCODER_ADVICE = "pass the encoder.pt of a `replicate pretrain` run as train.encoder_path"


def build_policy(cfg: Config) -> Policy:
    policy = Policy(cfg.agent, cfg.sim.height, cfg.sim.width)
    if cfg.agent.encoder == "pretrained":
        if not cfg.train.encoder_path:
            raise KitError("agent.encoder=pretrained needs train.encoder_path (run `replicate pretrain` first and "
                           "pass --set train.encoder_path=RUN/encoder.pt, or use agent.encoder=scratch)")
        path = cfg.train.encoder_path
        state = load_checkpoint(path, ENCODER_ADVICE)
        if "backbone" not in state and "policy" in state:
            raise KitError(f"{path}: a run's checkpoint.pt, not an encoder: {ENCODER_ADVICE}")
        planes = state.get("agent", {}).get("backbone_planes") if isinstance(state.get("agent"), dict) else None
        if planes is not None and planes != cfg.agent.backbone_planes:
            raise KitError(f"{path}: pretrained with agent.backbone_planes={planes}, this run has "
                           f"{cfg.agent.backbone_planes}: pass --set agent.backbone_planes={planes} (or pretrain "
                           f"an encoder of this width)")
        try:
            policy.load_backbone(state.get("backbone", state))
        except KitError as e:
            raise KitError(f"{path}: {e}") from None
    return policy


def budget_progress(cfg: Config, frames: int, elapsed_s: float) -> float:
    """The used share of the run's budget: the larger of frames / total_frames and minutes / max_minutes (<= 1)."""
    progress = frames / cfg.train.total_frames
    if cfg.train.max_minutes:
        progress = max(progress, elapsed_s / 60 / cfg.train.max_minutes)
    return min(1.0, progress)


def _beta(cfg: Config, frames: int, elapsed_s: float) -> float:
    """beta for the next update (paper.md §7), over frames or, with agent.beta_unit=budget, the budget progress."""
    return beta_at(frames, cfg.agent, budget_progress(cfg, frames, elapsed_s))


def train(cfg: Config, run_dir, command: str = "train", resume: bool = False, progress=None,
          on_step=None, on_rollout=None) -> dict:
    """Run PPO until train.total_frames (or train.max_minutes); returns the last log record.

    on_step(actions) sees every action batch sent to the env, on_rollout(buffer, steps, policy) every rollout
    before its update: `replicate bench train` replays them to time each part alone."""
    dist = ddppo.init_distributed()
    torch.set_num_threads(max(1, cfg.train.threads))
    rank0 = dist.rank == 0
    run = RunDir(run_dir, cfg, command, resume) if rank0 else None  # checks only: written once inputs are valid
    seed = ddppo.worker_seed(cfg.seed, dist.rank, cfg.ppo.num_envs)
    torch.manual_seed(seed)
    device = dist.device  # cuda:LOCAL_RANK when CUDA is there, else the CPU
    gen = torch.Generator(device=device).manual_seed(seed)

    episodes = split_episodes(cfg, cfg.train.split)
    world = World(cfg.sim, cfg.data.scenes_dir)
    world.check_scenes(e.scene_id for e in episodes)  # now, not when a later episode first needs its mesh
    env = VectorPointNavEnv(cfg, episodes, cfg.ppo.num_envs, seed, world, privileged=True,
                            goal_sensor=cfg.train.goal_sensor)
    policy = build_policy(cfg).to(device)
    optimizer = make_optimizer(policy, cfg.ppo)
    update, frames, elapsed0 = 0, 0, 0.0
    if resume:
        path = Path(run_dir) / "checkpoint.pt"
        ckpt = load_checkpoint(path)
        try:
            policy.load_state_dict(ckpt["policy"])
            optimizer.load_state_dict(ckpt["optimizer"])
            update, frames = int(ckpt["update"]), int(ckpt["frames"])
            elapsed0 = float(ckpt.get("elapsed_s", 0.0))  # the minute budget continues across resumes
            gen.set_state(ckpt["generator"])
        except (KeyError, RuntimeError, ValueError, TypeError) as e:
            raise KitError(f"{path}: does not fit this config ({load_error(e)}): resume with the "
                           f"run's own config ({Path(run_dir) / 'config.yaml'})") from None
    if rank0:
        run.create()
        if resume:
            run.truncate_log(update)
    ddppo.broadcast_state(policy)
    grad_hook = (lambda: ddppo.allreduce_grads(policy.trainable_parameters())) if dist.world_size > 1 else None
    preempt = ddppo.Preemption(cfg.ppo.num_steps, cfg.train.sync_frac, cfg.train.min_rollout_frac)
    writer = _tensorboard(run.path) if rank0 else None

    obs, _ = env.reset(seed=seed + update)
    state = policy.initial_state(env.num_envs, device)
    first = observe(obs, policy, device)
    buf = RolloutBuffer(cfg.ppo.num_steps, env.num_envs, {k: tuple(v.shape[1:]) for k, v in first.items()}, None,
                        state, device)
    buf.set_first(first, state)
    t_start, record = time.time() - elapsed0, {}
    window: list[dict] = []
    while frames < cfg.train.total_frames:
        over = bool(cfg.train.max_minutes) and (time.time() - t_start) / 60 > cfg.train.max_minutes
        if ddppo.allreduce_mean(torch.tensor(float(over))).item() > 0:  # every rank stops at the same update
            break
        t_sim = t_fwd = 0.0
        t0 = time.perf_counter()
        preempt.start_rollout()
        finished = []
        steps = cfg.ppo.num_steps
        policy.eval()
        for t in range(cfg.ppo.num_steps):
            if preempt.should_stop(t):  # DD-PPO straggler rule
                steps = t
                break
            a = time.perf_counter()
            with torch.no_grad():
                out = policy.act({k: v[t] for k, v in buf.obs.items()}, buf.prev_actions[t], buf.masks[t], state,
                                 generator=gen)
            state = out["state"]
            b = time.perf_counter()
            actions = out["actions"].cpu().numpy()
            obs, rew, term, trunc, info = env.step(actions)
            c = time.perf_counter()
            seen = observe(obs, policy, device)  # the frozen backbone's map counts as policy forward
            t_sim += c - b
            t_fwd += (b - a) + (time.perf_counter() - c)
            if on_step is not None:
                on_step(actions)
            dones = torch.from_numpy(term | trunc).to(device)
            buf.insert(t, out["actions"], out["log_probs"], out["values"], torch.from_numpy(rew).to(device), dones,
                       seen)
            if "episode" in info:
                for i in np.flatnonzero(info["_episode"]):
                    finished.append({k: float(info["episode"][k][i]) for k in EPISODE_KEYS})
        preempt.finished()
        with torch.no_grad():
            nxt = policy.act({k: v[steps] for k, v in buf.obs.items()}, buf.prev_actions[steps], buf.masks[steps],
                             state, generator=gen)
        buf.compute_returns(nxt["values"], cfg.ppo.gamma, cfg.ppo.gae_lambda, steps)
        frames_here = steps * env.num_envs
        frames += int(ddppo.allreduce_mean(torch.tensor(float(frames_here))).item() * dist.world_size)
        elapsed = float(ddppo.allreduce_mean(torch.tensor(time.time() - t_start, dtype=torch.float64)))
        beta = _beta(cfg, frames, elapsed)  # every rank the same beta and lr: the mean elapsed time
        lr = lr_at(cfg.ppo, budget_progress(cfg, frames, elapsed))
        for group in optimizer.param_groups:
            group["lr"] = lr
        if on_rollout is not None:
            on_rollout(buf, steps, policy)
        policy.train()
        u0 = time.perf_counter()
        losses = ppo_update(policy, optimizer, buf, cfg.ppo, cfg.agent, beta, steps, gen, grad_hook)
        losses = ddppo.allreduce_mean(losses)  # log the mean over workers
        t_upd = time.perf_counter() - u0
        buf.after_update(state, steps)
        update += 1
        total = time.perf_counter() - t0
        window = (window + finished)[-100:]
        record = {"update": update, "frames": frames, "fps": round(frames_here * dist.world_size / total, 1),
                  "time_sim": round(t_sim, 4), "time_forward": round(t_fwd, 4), "time_update": round(t_upd, 4),
                  "elapsed_s": round(elapsed, 1),
                  "episodes": len(finished), "lr": lr, **{k: round(v, 6) for k, v in losses.items()}}
        for k in EPISODE_KEYS:  # training episodes finished during this update
            record[f"train_{k}"] = round(float(np.mean([e[k] for e in finished])), 4) if finished else None
            record[f"window_{k}"] = round(float(np.mean([e[k] for e in window])), 4) if window else None
        for k, v in losses.items():
            if not math.isfinite(v):
                raise KitError(f"non-finite loss '{k}' at update {update} (lower ppo.lr, check the config); the "
                               f"last good checkpoint is kept")
        if rank0:
            run.log(record)
            for k, v in record.items():
                if isinstance(v, (int, float)) and k != "update":
                    writer.add_scalar(k, v, frames)
            if update % cfg.train.checkpoint_every == 0 or frames >= cfg.train.total_frames:
                _checkpoint(run, cfg, policy, optimizer, update, frames, gen, command, time.time() - t_start)
            if progress is not None:
                progress(record)
    if rank0:
        _checkpoint(run, cfg, policy, optimizer, update, frames, gen, command, time.time() - t_start)
        writer.close()
    ddppo.cleanup()
    return record


def _checkpoint(run, cfg, policy, optimizer, update, frames, gen, command, elapsed_s):
    run.save_checkpoint({"policy": policy.state_dict(), "optimizer": optimizer.state_dict(), "update": update,
                         "frames": frames, "generator": gen.get_state(), "config": _plain(config_to_dict(cfg)),
                         "command": command, "elapsed_s": float(elapsed_s)})
    if command == "pretrain":
        run.save_checkpoint({"backbone": policy.backbone_state_dict(), "agent": _plain(dataclasses.asdict(cfg.agent)),
                             "frames": frames}, "encoder.pt")


def _plain(obj):
    """Config dicts as plain JSON-like values (safe for torch.load(weights_only=True))."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    return obj


def _tensorboard(path):
    from torch.utils.tensorboard import SummaryWriter

    return SummaryWriter(str(Path(path) / "tb"))
