"""The training loop behind `replicate pretrain` and `replicate train`, read top to bottom in `train`: rollout
(`collect_rollout`) -> returns / GAE (`bootstrap_returns`) -> the update's beta and lr (`_schedules`) -> PPO epochs
with the IB + aux losses (`ppo_update`) -> log -> checkpoint and val-curve snapshot; the setup and exact resume are
in `_setup`, the final checkpoint is written once after the loop. DD-PPO when launched by torchrun or by
`launch.run_workers` (docs/ddppo.md).

pretrain: the GPS+Compass PointNav agent (no IB, no aux; the goal is given from the current pose), whose visual
backbone is saved as `encoder.pt` (paper Sec. 4.1: "a visual encoder pretrained ... with GPS+Compass").
train: the IB + aux agent (or an ablation) with that backbone frozen (agent.encoder=pretrained) or from scratch.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
import torch
import yaml

from replicate.agent.losses import beta_at
from replicate.agent.policy import build_policy
from replicate.config import Config, config_to_dict, dump_config
from replicate.errors import KitError
from replicate.io import load_checkpoint, load_error
from replicate.sim.world import World
from replicate.task.env import VectorPointNavEnv
from replicate.task.episodes import split_episodes
from replicate.task.metrics import EPISODE_KEYS
from replicate.train import ddppo
from replicate.train.ppo import lr_at, make_optimizer, ppo_update
from replicate.train.rollouts import RolloutBuffer, observe
from replicate.train.runs import ROLLOUTS, SNAPSHOTS, RunDir, gather_rollouts, restore_rollouts


def budget_progress(cfg: Config, frames: int, elapsed_s: float) -> float:
    """The used share of the run's budget: the larger of frames / total_frames and minutes / max_minutes (<= 1)."""
    progress = frames / cfg.train.total_frames
    if cfg.train.max_minutes:
        progress = max(progress, elapsed_s / 60 / cfg.train.max_minutes)
    return min(1.0, progress)


def _out_of_time(cfg: Config, t_start: float) -> bool:
    """train.max_minutes used up, decided together so that every DD-PPO rank stops at the same update."""
    over = bool(cfg.train.max_minutes) and (time.time() - t_start) / 60 > cfg.train.max_minutes
    return ddppo.mean_over_workers(float(over)) > 0


def _restore(run_dir, policy, optimizer) -> tuple[int, int, float, dict]:
    """--resume: policy and optimizer from RUN/checkpoint.pt. Returns (update, frames, elapsed_s, checkpoint): the
    minute budget continues across resumes; restore_rollouts takes the generator, envs and rollout start."""
    path = Path(run_dir) / "checkpoint.pt"
    ckpt = load_checkpoint(path)
    try:
        policy.load_state_dict(ckpt["policy"])
        optimizer.load_state_dict(ckpt["optimizer"])
        return int(ckpt["update"]), int(ckpt["frames"]), float(ckpt.get("elapsed_s", 0.0)), ckpt
    except (KeyError, RuntimeError, ValueError, TypeError) as e:
        raise KitError(f"{path}: does not fit this config ({load_error(e)}): resume with the run's own config "
                       f"({Path(run_dir) / 'config.yaml'})") from None


def _timed(p: "Progress", fn, *args):
    """fn(*args), its seconds added to p.comm (the time in collectives, waiting for other workers included)."""
    t0 = time.perf_counter()
    out = fn(*args)
    p.comm += time.perf_counter() - t0
    return out


def _record(update, frames, fps, times, elapsed, lr, losses, finished, window) -> dict:
    """One log.jsonl line: progress, the time split, every loss term, and the training episodes' metrics (those
    finished during this update, and the moving window of the last 100)."""
    record = {"update": update, "frames": frames, "fps": round(fps, 1), "time_sim": round(times["sim"], 4),
              "time_forward": round(times["forward"], 4), "time_update": round(times["update"], 4),
              "time_comm": round(times["comm"], 4),
              "elapsed_s": round(elapsed, 1), "episodes": len(finished), "lr": lr,
              **{k: round(v, 6) for k, v in losses.items()}}
    for k in EPISODE_KEYS:
        record[f"train_{k}"] = round(float(np.mean([e[k] for e in finished])), 4) if finished else None
        record[f"window_{k}"] = round(float(np.mean([e[k] for e in window])), 4) if window else None
    return record


@dataclasses.dataclass
class Progress:
    """Where a run stands between two updates: counters, the recurrent state, the window of recent training
    episodes, and the clocks (t_start: wall-clock start, minus the time of the resumed pieces; comm: seconds in
    collectives since the last record)."""
    update: int = 0
    frames: int = 0
    state: dict | None = None
    window: list = dataclasses.field(default_factory=list)
    t_start: float = 0.0
    comm: float = 0.0


def train(cfg: Config, run_dir, command: str = "train", resume: bool = False, progress=None) -> dict:
    """Run PPO until train.total_frames (or train.stop_frames, or train.max_minutes); returns the last log record.

    progress(record, buffer, steps, policy) is called after every update, before the buffer moves on to the next
    rollout: the CLI's progress bar reads the record, `replicate bench train` the rollout it replays."""
    dist, run, policy, optimizer, env, buf, gen, p = _setup(cfg, run_dir, command, resume)
    params = policy.trainable_parameters()
    grad_hook = (lambda: _timed(p, ddppo.allreduce_grads, params)) if dist.world_size > 1 else None
    preempt = ddppo.Preemption(cfg.ppo.num_steps, cfg.train.sync_frac, cfg.train.min_rollout_frac)
    writer, record = _tensorboard(run.path, cfg) if run else None, {}
    while p.frames < cfg.train.end_frames() and not _timed(p, _out_of_time, cfg, p.t_start):
        t0 = time.perf_counter()
        steps, finished, times = collect_rollout(env, policy, buf, p, gen, preempt, dist.device)  # rollout
        bootstrap_returns(policy, buf, p.state, steps, cfg.ppo, gen)  # GAE (docs/agent.md §5)
        frames_all = _timed(p, ddppo.allreduce_sum, steps * env.num_envs)  # preempted workers collect fewer
        p.frames += frames_all
        beta, lr, elapsed = _schedules(cfg, optimizer, p)  # beta (docs/agent.md §7) and lr, the same on every rank
        u0, c0 = time.perf_counter(), p.comm
        every = cfg.train.grad_log_every  # docs/agent.md §14: where the gradient goes, every N updates
        losses = ppo_update(policy, optimizer, buf, cfg.ppo, cfg.agent, beta, steps, gen, grad_hook,  # §4, §5
                            measure_grads=bool(every) and (p.update + 1) % every == 0)
        times["update"] = time.perf_counter() - u0 - (p.comm - c0)  # the gradient all-reduce is comm
        losses = _timed(p, ddppo.allreduce_mean, losses)  # log the mean over workers
        times["comm"], p.comm = p.comm, 0.0
        p.update += 1
        p.window = (p.window + finished)[-100:]
        record = _record(p.update, p.frames, frames_all / (time.perf_counter() - t0), times, elapsed, lr, losses,
                         finished, p.window)
        if progress is not None:
            progress(record, buf, steps, policy)
        buf.after_update(p.state, steps)
        _log(run, writer, record)
        due = p.update % cfg.train.checkpoint_every == 0 and p.frames < cfg.train.end_frames()  # the end: below
        rollouts = gather_rollouts(env, buf, p.window, gen) if due else None  # every rank's, to rank 0
        if run and due:
            _checkpoint(run, cfg, policy, optimizer, p, gen, command, rollouts)
        if run:
            _snapshot(run, cfg, policy, p, frames_all, command)
    rollouts = gather_rollouts(env, buf, p.window, gen)
    if run:  # the final checkpoint, once
        _checkpoint(run, cfg, policy, optimizer, p, gen, command, rollouts)
        _close(writer, cfg)
    ddppo.cleanup()
    return record


def _setup(cfg: Config, run_dir, command: str, resume: bool):
    """The run's pieces: (dist, RunDir on rank 0 else None, policy, optimizer, env, rollout buffer, generator,
    Progress). Every input is checked before rank 0 writes the run folder; --resume restores the weights, the
    optimizer, this rank's generator, envs, rollout start and episode window (exact resume, docs/ddppo.md)."""
    dist = ddppo.init_distributed()
    torch.set_num_threads(max(1, cfg.train.threads))
    run = RunDir(run_dir, cfg, command, resume) if dist.rank == 0 else None  # checks only: written below
    seed = ddppo.worker_seed(cfg.seed, dist.rank, cfg.ppo.num_envs)
    torch.manual_seed(seed)
    device = dist.device  # cuda:LOCAL_RANK when CUDA is there, else the CPU
    gen = torch.Generator(device=device).manual_seed(seed)
    episodes = split_episodes(cfg.data.episodes_dir, cfg.train.split)
    world = World(cfg.sim, cfg.data.scenes_dir)
    # as many raycast threads as torch threads (train.threads): with all cores each, the DD-PPO workers' casts
    # would take the cores the other workers' policy and update run on
    world.rays.threads = cfg.train.threads
    world.check_scenes(e.scene_id for e in episodes)  # now, not when a later episode first needs its mesh
    policy = build_policy(cfg).to(device)
    optimizer = make_optimizer(policy, cfg.ppo)
    env = VectorPointNavEnv(cfg, episodes, cfg.ppo.num_envs, seed, world, privileged=True,
                            goal_sensor=cfg.train.goal_sensor)
    update, frames, elapsed0, ckpt = _restore(run_dir, policy, optimizer) if resume else (0, 0, 0.0, None)
    if run:  # every input is valid: now the run directory is written (and locked)
        run.create()
        if resume:
            run.truncate_log(update)
            for snap in (Path(run_dir) / SNAPSHOTS).glob("frames_*.pt"):  # taken after the checkpoint, by the
                if int(snap.stem.split("_")[1]) > frames:                 # stopped run: this run makes its own
                    snap.unlink()
    ddppo.broadcast_state(policy)
    obs, _ = env.reset(seed=seed + update)
    state = policy.initial_state(env.num_envs, device)
    first = observe(obs, policy, device)
    buf = RolloutBuffer(cfg.ppo.num_steps, env.num_envs, {k: tuple(v.shape[1:]) for k, v in first.items()}, state,
                        device)
    buf.set_first(first, state)
    p = Progress(update, frames, state, [], time.time() - elapsed0)
    if resume:  # this rank's generator, envs, rollout start, recurrent state and episode window (exact resume)
        p.state, p.window = restore_rollouts(ckpt, dist.rank, dist.world_size, env, buf, state, p.window, gen)
    return dist, run, policy, optimizer, env, buf, gen, p


def _schedules(cfg: Config, optimizer, p: Progress) -> tuple[float, float, float]:
    """(beta, lr, elapsed seconds) for this update, from the used share of the budget (docs/agent.md §5, §7); the
    elapsed time is the mean over workers, so every rank gets the same beta and lr."""
    elapsed = _timed(p, ddppo.mean_over_workers, time.time() - p.t_start)
    beta = beta_at(p.frames, cfg.agent, budget_progress(cfg, p.frames, elapsed))
    lr = lr_at(cfg.ppo, budget_progress(cfg, p.frames, elapsed))
    for group in optimizer.param_groups:
        group["lr"] = lr
    return beta, lr, elapsed


TB_CHARTS = ("fps", "lr", "beta", "episodes", "elapsed_s")  # charts/ with the training episodes' metrics


def tb_tag(key: str) -> str:
    """A log key's TensorBoard tag, grouped as CleanRL does: charts/ (progress, schedules, the training episodes'
    metrics), time/ (the split of an update's seconds), grads/ (the gradient norms and the clip), losses/ (every
    loss term and PPO statistic)."""
    if key in TB_CHARTS or key.startswith(("train_", "window_")):
        return f"charts/{key}"
    if key == "clip_coef" or key.startswith(("grad_", "share_")):  # docs/agent.md §14: where the gradient goes
        return f"grads/{key}"
    return f"time/{key}" if key.startswith("time_") else f"losses/{key}"


def _log(run, writer, record: dict) -> None:
    """Rank 0: one log.jsonl line and the TensorBoard scalars of the update (x axis: frames)."""
    if run is None:
        return
    run.log(record)
    for k, v in record.items():
        if isinstance(v, (int, float)) and k not in ("update", "frames"):
            writer.add_scalar(tb_tag(k), v, record["frames"])


def _snapshot(run, cfg: Config, policy, p: Progress, frames_all: int, command: str) -> None:
    """A val-curve point each time the frames cross a multiple of train.snapshot_every: SNAPSHOTS/frames_N.pt, named
    by the multiple, so seeds whose updates held a different number of frames (DD-PPO's straggler rule) share the
    curve's frame counts; the frames it was taken at are inside."""
    every = cfg.train.snapshot_every
    if every and p.frames // every > (p.frames - frames_all) // every:
        run.save_checkpoint({"policy": policy.state_dict(), "config": _plain(config_to_dict(cfg)),
                             "frames": p.frames, "update": p.update, "command": command},
                            f"{SNAPSHOTS}/frames_{p.frames // every * every:010d}.pt")


def _close(writer, cfg: Config) -> None:
    writer.close()
    if cfg.train.track:
        import wandb

        wandb.finish()


def collect_rollout(env, policy, buf: RolloutBuffer, p: Progress, gen, preempt, device):
    """Up to ppo.num_steps steps of every env into `buf` (fewer when the DD-PPO straggler rule stops this worker,
    docs/agent.md §5), p.state carried along. Returns (steps, finished episodes' metrics, {"sim": s,
    "forward": s}); the frozen backbone's map counts as policy forward."""
    t_sim = t_fwd = 0.0
    finished, steps = [], buf.num_steps
    preempt.start_rollout()
    policy.eval()
    for t in range(buf.num_steps):
        if preempt.should_stop(t):
            steps = t
            break
        a = time.perf_counter()
        out = policy.act({k: v[t] for k, v in buf.obs.items()}, buf.prev_actions[t], buf.masks[t], p.state,
                         generator=gen)
        p.state = out["state"]
        b = time.perf_counter()
        obs, rew, term, trunc, info = env.step(out["actions"].cpu().numpy())
        c = time.perf_counter()
        seen = observe(obs, policy, device)
        t_sim += c - b
        t_fwd += (b - a) + (time.perf_counter() - c)
        buf.insert(t, out["actions"], out["log_probs"], out["values"], torch.from_numpy(rew).to(device),
                   torch.from_numpy(term | trunc).to(device), seen)
        if "episode" in info:
            for i in np.flatnonzero(info["_episode"]):
                finished.append({k: float(info["episode"][k][i]) for k in EPISODE_KEYS})
    preempt.finished()
    return steps, finished, {"sim": t_sim, "forward": t_fwd}


def bootstrap_returns(policy, buf: RolloutBuffer, state: dict, steps: int, ppo, gen) -> None:
    """The value of the observation after the rollout's last step (the bootstrap), then GAE over the first `steps`
    steps (RolloutBuffer.compute_returns, docs/agent.md §5: gamma 0.99, lambda 0.95)."""
    nxt = policy.act({k: v[steps] for k, v in buf.obs.items()}, buf.prev_actions[steps], buf.masks[steps], state,
                     generator=gen)
    buf.compute_returns(nxt["values"], ppo.gamma, ppo.gae_lambda, steps)


def _checkpoint(run, cfg, policy, optimizer, p: Progress, gen, command, rollouts=None):
    """RUN/checkpoint.pt (everything an exact resume needs) and, for pretrain, RUN/encoder.pt."""
    run.save_checkpoint({"policy": policy.state_dict(), "optimizer": optimizer.state_dict(), "update": p.update,
                         "frames": p.frames, "generator": gen.get_state(), "config": _plain(config_to_dict(cfg)),
                         "command": command, "elapsed_s": float(time.time() - p.t_start), ROLLOUTS: rollouts})
    if command == "pretrain":
        run.save_checkpoint({"backbone": policy.backbone_state_dict(), "agent": _plain(dataclasses.asdict(cfg.agent)),
                             "frames": p.frames}, "encoder.pt")


def _plain(obj):
    """Config dicts as plain JSON-like values (safe for torch.load(weights_only=True))."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    return obj


def _tensorboard(path, cfg=None):
    """RUN/tb (TensorBoard, always); with train.track also a Weights & Biases run that mirrors it (docs/grid.md §7)."""
    from torch.utils.tensorboard import SummaryWriter
    from torch.utils.tensorboard.summary import hparams

    if cfg is not None and cfg.train.track:
        try:
            import wandb
        except ImportError:
            raise KitError("train.track needs wandb: pip install 'replicate[track]' (or drop --track)") from None
        path = Path(path)
        wandb.init(project=cfg.train.wandb_project, name=f"{path.parent.name}/{path.name}", dir=str(path),
                   id=_wandb_id(path), resume="allow", config=config_to_dict(cfg), sync_tensorboard=True)
    writer = SummaryWriter(str(Path(path) / "tb"))
    if cfg is not None:  # the resolved config, as text beside the curves and as the HParams tab's columns
        writer.add_text("config", "```\n" + dump_config(cfg) + "```")
        for summary in hparams(_hparams(config_to_dict(cfg)), dict.fromkeys(TB_METRICS, 0.0)):
            writer.file_writer.add_summary(summary)
    return writer


# the HParams tab's metric columns: a grid cell's val evals (grid.py) and the training episodes' windowed means
TB_METRICS = ("eval/success", "eval/spl", "eval/softspl", "charts/window_success", "charts/window_spl")


def _hparams(d: dict, prefix: str = "") -> dict:
    """A config dict flattened to dotted keys (agent.beta, ...) of numbers and text, as the HParams tab takes them:
    a bool or list is written as its YAML text, a None is left out."""
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_hparams(v, f"{prefix}{k}."))
        elif v is not None:
            out[prefix + k] = v if isinstance(v, (int, float, str)) and not isinstance(v, bool) else \
                yaml.safe_dump(v, default_flow_style=True).strip().removesuffix("\n...")
    return out


def _wandb_id(path: Path) -> str:
    """One W&B run id per run directory, kept in RUN/wandb_id, so a resumed run continues its W&B run."""
    f = path / "wandb_id"
    if not f.is_file():
        import uuid

        f.write_text(uuid.uuid4().hex[:16] + "\n")
    return f.read_text().strip()
