"""`replicate video`: one episode of a trained agent as a video. Each frame shows the depth the agent sees and a
top-down map: the navigable area, the oracle shortest path (green), the agent's path so far (blue) and, for an
agent with a GPS head, where it believes it is (orange); the title gives the episode's Success and SPL. The episode
runs as `replicate eval` runs it: no privileged sensor, the run's setting and seed."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from replicate.errors import KitError  # noqa: E402
from replicate.io import load_checkpoint  # noqa: E402
from replicate.sim.world import World  # noqa: E402
from replicate.task import sensors  # noqa: E402
from replicate.task.env import VectorPointNavEnv  # noqa: E402
from replicate.task.episodes import split_episodes  # noqa: E402
from replicate.train.evaluate import eval_observation, policy_from_checkpoint  # noqa: E402
from replicate.train.rollouts import to_torch  # noqa: E402

FPS = 4


def record(cfg, checkpoint, index: int, split: str = "val") -> dict:
    """Run the policy on episode `index` of the split: per step the depth frame, the true (x, z) and the believed
    (x, z) (None without a GPS head), and the episode's record."""
    episodes = split_episodes(cfg.data.episodes_dir, split)
    if not 0 <= index < len(episodes):
        raise KitError(f"--episode {index}: the '{split}' split has episodes 0..{len(episodes) - 1}")
    ep = episodes[index]
    policy, goal_sensor = policy_from_checkpoint(load_checkpoint(checkpoint), cfg, checkpoint)
    policy.eval()
    env = VectorPointNavEnv(cfg, [ep], 1, cfg.seed, World(cfg.sim, cfg.data.scenes_dir), privileged=False,
                            shuffle=False, autoreset=False, goal_sensor=goal_sensor)
    gen = torch.Generator().manual_seed(cfg.seed)
    obs, _ = env.reset()
    state, prev, masks = policy.initial_state(1, torch.device("cpu")), torch.zeros(1, dtype=torch.long), torch.zeros(1)
    start, yaw0 = np.asarray(ep.start_position, float), ep.start_yaw
    depth, true_xz, believed = [], [start[[0, 2]]], []
    has_gps = policy.cfg.use_aux
    while True:
        depth.append(obs["depth"][0, ..., 0].copy())
        out = policy.act(to_torch(eval_observation(obs), torch.device("cpu")), prev, masks, state,
                         deterministic=cfg.eval.deterministic, generator=gen)
        gps = out["gps_pred"][0].numpy().astype(float)  # the GPS head's reading of this frame: [forward0, right0]
        believed.append(sensors.from_start_frame(start, yaw0, gps)[[0, 2]])
        state, prev, masks = out["state"], out["actions"], torch.ones(1)
        obs, _, term, trunc, info = env.step(out["actions"].numpy())
        if term[0] or trunc[0]:
            rec = {k: float(info["episode"][k][0]) for k in ("success", "spl", "softspl", "distance_to_goal")}
            rec["steps"] = int(info["episode"]["steps"][0])
            true_xz.append(info["episode"]["position"][0][[0, 2]])
            break
        true_xz.append(info["position"][0][[0, 2]])
    return {"episode": ep, "depth": depth, "true": np.array(true_xz), "believed": np.array(believed) if has_gps
            else None, **rec, "scene": env.scene[0]}


def frames(cfg, rec: dict) -> list[np.ndarray]:
    """The video's RGB frames: one per step (the depth the agent acted on, its path up to there and its belief about
    where it was), then the end pose, held for a second."""
    ep, grid = rec["episode"], rec["scene"].grid
    start, goal = np.asarray(ep.start_position), np.asarray(ep.goal_position)
    oracle = grid.distance_field(goal, cfg.sim.geodesic_upsample).path(start)
    x0, z0 = grid.origin
    extent = (x0, x0 + grid.shape[1] * grid.cell, z0 + grid.shape[0] * grid.cell, z0)
    title = (f"{Path(ep.scene_id).stem} episode {ep.episode_id}: Success {rec['success']:.0f}, "
             f"SPL {rec['spl']:.2f}")
    out = []
    steps = len(rec["depth"])
    for t in range(steps + 1):  # t = steps: where the episode ended
        fig, (a, b) = plt.subplots(1, 2, figsize=(8, 4), dpi=80)
        a.imshow(rec["depth"][min(t, steps - 1)], cmap="viridis", vmin=0, vmax=1)
        a.set_title(f"depth, step {t}" if t < steps else "end of the episode", fontsize=9)
        a.set_xticks([])
        a.set_yticks([])
        b.imshow(np.where(grid.navigable, 0.92, 0.35), cmap="gray", vmin=0, vmax=1, extent=extent)
        b.plot(oracle[:, 0], oracle[:, 2], "-", color="tab:green", lw=2, label="oracle path")
        path = rec["true"][: t + 1]
        b.plot(path[:, 0], path[:, 1], "-", color="tab:blue", lw=2, label="agent")
        b.plot(*path[-1], "o", color="tab:blue", ms=5)
        if rec["believed"] is not None and t < steps:
            b.plot(*rec["believed"][t], "x", color="tab:orange", ms=8, mew=2, label="believed position")
        b.plot(*start[[0, 2]], "s", color="k", ms=6, label="start")
        b.plot(*goal[[0, 2]], "*", color="tab:red", ms=12, label="goal")
        lo, hi = np.minimum(start, goal)[[0, 2]] - 1.5, np.maximum(start, goal)[[0, 2]] + 1.5
        b.set_xlim(lo[0], hi[0])
        b.set_ylim(hi[1], lo[1])
        b.set_xlabel("x (m)")
        b.set_ylabel("z (m)")
        b.legend(fontsize=6, loc="upper right")
        fig.suptitle(title, fontsize=10)
        fig.tight_layout()
        fig.canvas.draw()
        out.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
        plt.close(fig)
    return out + [out[-1]] * FPS


def write_video(images: list[np.ndarray], path, fps: int = FPS) -> Path:
    """MP4 (H.264 through imageio-ffmpeg) or GIF, by the file's extension; written to a temporary file beside it,
    then moved in place, so a stopped write leaves no half file."""
    import imageio.v2 as imageio

    path = Path(path)
    ext = path.suffix.lower()
    if ext not in (".mp4", ".gif"):
        raise KitError(f"--out {path}: use a .mp4 or .gif file name")
    h, w = images[0].shape[:2]
    even = [im[: h - h % 2, : w - w % 2] for im in images]  # H.264 with yuv420p needs even sizes
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.part{ext}")
    try:
        if ext == ".gif":
            imageio.mimwrite(tmp, even, duration=1000 / fps, loop=0)
        else:
            with imageio.get_writer(tmp, fps=fps, codec="libx264", macro_block_size=1) as writer:
                for im in even:
                    writer.append_data(im)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path
