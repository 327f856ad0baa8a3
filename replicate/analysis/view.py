"""`replicate view`: a scene's top-down navigability map with an episode's start, goal and geodesic path, and a
strip of depth frames along that path, clean (top) and with the realistic Redwood noise (bottom)."""

from __future__ import annotations

import dataclasses
import io
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from replicate.io import atomic_write_bytes  # noqa: E402
from replicate.sim.camera import DepthCamera, postprocess_depth  # noqa: E402
from replicate.sim.redwood import make_redwood  # noqa: E402


def path_poses(path: np.ndarray, frames: int) -> list[tuple[np.ndarray, float]]:
    """`frames` poses spread along a polyline, each facing along it."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    poses = []
    for s in np.linspace(0.0, max(cum[-1] - 1e-6, 0.0), frames):
        k = min(int(np.searchsorted(cum, s, side="right")) - 1, len(seg) - 1)
        t = (s - cum[k]) / max(seg[k], 1e-9)
        p = path[k] + t * (path[k + 1] - path[k])
        d = path[k + 1] - path[k]
        poses.append((p, math.atan2(-d[0], -d[2])))  # forward = (-sin yaw, 0, -cos yaw)
    return poses


def render_view(cfg, world, episode, out_path, frames: int = 4, noise_mode: str = "v017_cuda") -> dict:
    scene = world.get(episode.scene_id)
    grid = scene.grid
    start, goal = np.asarray(episode.start_position), np.asarray(episode.goal_position)
    field = grid.distance_field(goal, cfg.sim.geodesic_upsample)
    path = field.path(start)
    cam = DepthCamera(world.rays, cfg.sim.width, cfg.sim.height, cfg.sim.hfov, cfg.sim.sensor_height)
    poses = path_poses(path, frames) if len(path) > 1 else [(start, episode.start_yaw)] * frames
    pos = np.array([p for p, _ in poses])
    yaw = np.array([y for _, y in poses])
    raw = cam.render(pos, yaw, np.full(len(pos), scene.offset_x))
    noisy_sim = dataclasses.replace(cfg.sim, redwood=noise_mode)
    redwood = make_redwood(noisy_sim, len(pos), seed=0)
    noisy = redwood(raw, np.random.default_rng(0)) if redwood is not None else raw
    clean_img = postprocess_depth(raw, cfg.sim.min_depth, cfg.sim.max_depth)[..., 0]
    noisy_img = postprocess_depth(noisy, cfg.sim.min_depth, cfg.sim.max_depth)[..., 0]

    fig = plt.figure(figsize=(4 + 2.2 * frames, 4.4))
    gs = fig.add_gridspec(2, frames + 2)
    ax = fig.add_subplot(gs[:, :2])
    x0, z0 = grid.origin
    extent = (x0, x0 + grid.shape[1] * grid.cell, z0 + grid.shape[0] * grid.cell, z0)
    ax.imshow(np.where(grid.navigable, 0.92, 0.35), cmap="gray", vmin=0, vmax=1, extent=extent)
    if len(path) > 1:
        ax.plot(path[:, 0], path[:, 2], "-", color="tab:green", lw=2, label=f"geodesic {field.distance(start):.2f} m")
    ax.plot(*start[[0, 2]], "o", color="tab:blue", label="start")
    ax.arrow(start[0], start[2], -0.4 * math.sin(episode.start_yaw), -0.4 * math.cos(episode.start_yaw),
             color="tab:blue", head_width=0.12)
    ax.plot(*goal[[0, 2]], "*", color="tab:red", ms=12, label="goal")
    ax.scatter(pos[:, 0], pos[:, 2], c="k", s=10, zorder=3)
    ax.set_title(f"{episode.scene_id} episode {episode.episode_id}", fontsize=9)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.legend(fontsize=7, loc="best")
    for k in range(frames):
        for row, (img, label) in enumerate(((clean_img, "clean"), (noisy_img, f"redwood {noise_mode}"))):
            a = fig.add_subplot(gs[row, 2 + k])
            a.imshow(img[k], cmap="viridis", vmin=0, vmax=1)
            a.set_xticks([])
            a.set_yticks([])
            if k == 0:
                a.set_ylabel(label, fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(out_path, buf.getvalue())
    return {"path": str(out_path), "geodesic": float(field.distance(start)), "frames": frames}
