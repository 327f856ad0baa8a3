"""`replicate video`: one episode of a trained agent as a video. Each frame shows the depth the agent sees and a
top-down map: the navigable area, the oracle shortest path (green), the agent's path so far (blue) and, for an
agent with a GPS head, where it believes it is (orange); the title gives the episode's Success and SPL. The episode
runs inside `replicate eval`'s own run (the same envs and draws), so it is the episode that eval scores."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from replicate.errors import KitError  # noqa: E402
from replicate.sim.world import World  # noqa: E402
from replicate.task.episodes import split_episodes, spread_over_scenes  # noqa: E402
from replicate.train.evaluate import evaluate  # noqa: E402

FPS = 4


def record(cfg, checkpoint, index: int, split: str = "val") -> dict:
    """Episode `index` of the split (its place in the split's file) as `replicate eval` runs it: the same envs, the
    same draws, so the same actions, path and outcome as that eval's record and its --trace (train/evaluate.py), run
    until the episode ends. Per step the depth frame, the true (x, z) and the believed (x, z) (None without a GPS
    head), and the episode's record."""
    episodes = split_episodes(cfg.data.episodes_dir, split)
    if not 0 <= index < len(episodes):
        raise KitError(f"--episode {index}: the '{split}' split has episodes 0..{len(episodes) - 1}")
    ep, n = episodes[index], cfg.eval.num_episodes
    evaluated = spread_over_scenes(episodes, n) if n and n < len(episodes) else episodes
    at = [k for k, e in enumerate(evaluated) if (e.scene_id, e.episode_id) == (ep.scene_id, ep.episode_id)]
    if not at:
        raise KitError(f"--episode {index}: not among the {n} episodes `replicate eval` runs (eval.num_episodes); "
                       f"pass --set eval.num_episodes=0")
    t = evaluate(cfg, checkpoint, split=split, trace=at, depth=True, until_traced=True)["trajectories"][0]
    return {"episode": ep, "depth": t["depth"], "true": np.array(t["agent"]),
            "believed": np.array(t["believed"]) if "believed" in t else None, "steps": t["steps"],
            "actions": t["actions"],
            **{k: t[k] for k in ("success", "spl", "softspl", "distance_to_goal")},
            "scene": World(cfg.sim, cfg.data.scenes_dir).get(ep.scene_id)}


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
