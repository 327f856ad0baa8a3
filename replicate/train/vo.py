"""`replicate vo collect`: the visual-odometry data of the odometry baseline (docs/odometry.md §2). The
GPS+Compass agent (a `replicate pretrain` run) walks the split's episodes in the config's setting, with that
setting's actuation and depth noise; every step whose next frame belongs to the same episode gives one pair: the
depth before and after, the action, and the true move in the frame before the step (`task.odometry.delta_pose`).
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import torch

from replicate.errors import KitError
from replicate.io import atomic_write_bytes, load_checkpoint
from replicate.sim.world import World
from replicate.task.env import VectorPointNavEnv
from replicate.task.episodes import split_episodes
from replicate.task.odometry import delta_pose, depth_to_uint8
from replicate.train.evaluate import eval_observation, policy_from_checkpoint
from replicate.train.rollouts import to_torch


def collect(cfg, checkpoint, pairs: int, out, split: str = "train", num_envs: int = 8) -> dict:
    """At least `pairs` (depth_t, depth_t+1, action, true move) from the GPS+Compass agent of `checkpoint`, written to
    OUT (.npz: before, after uint8 (N, H, W); action int8 (N,); delta float32 (N, 3) [forward, right, dtheta];
    episode int32 (N,), the running number of the episode each pair came from)."""
    if pairs < 1:
        raise KitError(f"--pairs must be >= 1, got {pairs}")
    policy, goal_sensor = policy_from_checkpoint(load_checkpoint(checkpoint), cfg, checkpoint)
    if goal_sensor == "pointgoal":
        raise KitError(f"{checkpoint}: not a GPS+Compass agent (its goal sensor is the start-frame pointgoal); give "
                       f"the checkpoint.pt of a `replicate pretrain` run")
    policy.eval()
    episodes = split_episodes(cfg.data.episodes_dir, split)
    env = VectorPointNavEnv(cfg, episodes, num_envs, cfg.seed, World(cfg.sim, cfg.data.scenes_dir), privileged=False,
                            shuffle=True, goal_sensor=goal_sensor)
    gen = torch.Generator().manual_seed(cfg.seed)
    obs, info = env.reset()
    state = policy.initial_state(num_envs, torch.device("cpu"))
    prev, masks = torch.zeros(num_envs, dtype=torch.long), torch.zeros(num_envs)
    episode = np.arange(num_envs)  # each env's running episode number
    out_pairs = {k: [] for k in ("before", "after", "action", "delta", "episode")}
    pos, yaw, n = info["position"], info["yaw"], 0
    while n < pairs:
        act = policy.act(to_torch(eval_observation(obs)), prev, masks, state, deterministic=False, generator=gen)
        state, prev = act["state"], act["actions"]
        a = act["actions"].numpy()
        new_obs, _, term, trunc, new_info = env.step(a)
        done = term | trunc
        keep = ~done & info["active"]  # the next frame is this episode's
        if keep.any():
            out_pairs["before"].append(depth_to_uint8(obs["depth"][keep]))
            out_pairs["after"].append(depth_to_uint8(new_obs["depth"][keep]))
            out_pairs["action"].append(a[keep].astype(np.int8))
            out_pairs["delta"].append(delta_pose(pos[keep], yaw[keep], new_info["position"][keep],
                                                 new_info["yaw"][keep]).astype(np.float32))
            out_pairs["episode"].append(episode[keep].astype(np.int32))
            n += int(keep.sum())
        episode = np.where(done, episode.max() + 1 + np.cumsum(done) - 1, episode)
        masks = torch.from_numpy((~done).astype(np.float32))
        obs, info, pos, yaw = new_obs, new_info, new_info["position"], new_info["yaw"]
    data = {k: np.concatenate(v)[:pairs] for k, v in out_pairs.items()}
    buf = io.BytesIO()
    np.savez_compressed(buf, **data)
    atomic_write_bytes(Path(out), buf.getvalue())
    return {"pairs": int(len(data["action"])), "episodes": int(len(np.unique(data["episode"]))), "out": str(out)}


# ---------------------------------------------------------------------------------------------- training
PAIR_KEYS = ("before", "after", "action", "delta", "episode")


def step_errors(pred: np.ndarray, true: np.ndarray) -> dict:
    """Per-step errors of predicted moves: the mean translation error (m) and the mean rotation error (deg)."""
    d_theta = np.angle(np.exp(1j * (pred[:, 2] - true[:, 2])))  # wrapped to (-pi, pi]
    return {"translation_m": float(np.linalg.norm(pred[:, :2] - true[:, :2], axis=1).mean()),
            "rotation_deg": float(np.degrees(np.abs(d_theta)).mean())}


def _load_pairs(path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise KitError(f"{path}: no such file (make it with `replicate vo collect`)")
    try:
        with np.load(path) as d:
            data = {k: d[k] for k in PAIR_KEYS}
    except (OSError, ValueError, KeyError) as e:
        raise KitError(f"{path}: not a `replicate vo collect` file ({type(e).__name__}: {str(e)[:120]})") from None
    return data


def train_vo(cfg, data_path, run_dir) -> dict:
    """Fit the VO model (agent/vo.py) to collected pairs, the episodes of a vo.val_fraction share held out; write
    RUN/vo.pt and RUN/vo_metrics.json (the held-out per-step errors, beside dead reckoning's on the same pairs)."""
    from replicate.agent.vo import VisualOdometry
    from replicate.io import atomic_write_json
    from replicate.task.odometry import dead_reckoning

    d = _load_pairs(data_path)
    episodes = np.unique(d["episode"])
    rng = np.random.default_rng(cfg.seed)
    held = rng.choice(episodes, size=max(1, round(cfg.vo.val_fraction * len(episodes))), replace=False)
    val = np.isin(d["episode"], held)
    if val.all():
        raise KitError(f"{data_path}: {len(episodes)} episode(s) leave none to train on; collect more pairs")
    t = {k: torch.from_numpy(d[k]) for k in ("before", "after", "action", "delta")}
    torch.manual_seed(cfg.seed)
    h, w = d["before"].shape[1:]
    model = VisualOdometry(h, w, cfg.vo.channels, cfg.vo.hidden)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.vo.lr)
    train_idx = np.flatnonzero(~val)
    gen = torch.Generator().manual_seed(cfg.seed)

    def predict(idx):
        return model(t["before"][idx] / 255.0, t["after"][idx] / 255.0, t["action"][idx])
    for _ in range(cfg.vo.epochs):
        for batch in torch.randperm(len(train_idx), generator=gen).split(cfg.vo.batch):
            idx = torch.from_numpy(train_idx)[batch]
            loss = nn_mse(predict(idx), t["delta"][idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
    with torch.no_grad():
        pred = predict(torch.from_numpy(np.flatnonzero(val))).numpy()
    true = d["delta"][val].astype(float)
    metrics = {"pairs": int(len(val)), "train_pairs": int((~val).sum()), "val_pairs": int(val.sum()),
               "vo": step_errors(pred, true),
               "dead_reckoning": step_errors(dead_reckoning(d["action"][val], cfg.sim.forward_step,
                                                            cfg.sim.turn_angle), true)}
    run_dir = Path(run_dir)
    buf = io.BytesIO()
    torch.save({"vo": model.state_dict(), "size": [h, w], "channels": cfg.vo.channels, "hidden": cfg.vo.hidden,
                "metrics": metrics}, buf)
    atomic_write_bytes(run_dir / "vo.pt", buf.getvalue())
    atomic_write_json(run_dir / "vo_metrics.json", metrics)
    return metrics


def nn_mse(pred: torch.Tensor, true: torch.Tensor) -> torch.Tensor:
    """Squared error of the move, translation (m^2) plus rotation (rad^2), averaged over the batch."""
    return ((pred - true) ** 2).sum(1).mean()
