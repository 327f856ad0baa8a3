"""Does a wall in view change what the policy does? One-step counterfactuals on the depth frame and the goal.

At every step of eval episodes the policy acts on the frame it sees, exactly as `replicate eval` (the same episodes,
actions and outcomes). Beside that, the same step is run again from the same memory (the LSTM state, the previous
frame's map, the previous action, the same IB draw) on the frame of a flat wall facing the agent across a flat floor
at each distance of WALLS, made by the env's own camera model and pipeline (planar depth, the setting's Redwood
noise, clipping and normalizing; docs/simulator.md §1). The policy's P(forward) on those frames says how far its
choice of a forward move follows what the depth frame shows; `clearance` (the median depth of the frame's central
ninth, metres) says where a wall was in the frames it really saw. The same step with the pointgoal mirrored left
for right (the frame as seen) says how far the goal steers it. Used by probe §6 of results/probes/README.md.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # annotations only: pandas is imported where a table is made
    import pandas as pd

import gzip
import json
from pathlib import Path

import numpy as np
import torch

from replicate.errors import KitError
from replicate.io import atomic_write_bytes, load_checkpoint
from replicate.sim.camera import camera_directions, postprocess_depth
from replicate.sim.redwood import make_redwood
from replicate.train.evaluate import evaluate

WALLS = (0.2, 0.5, 1.0, 2.0)  # metres; nearer than the procedural scenes' 2.5 m ceiling, met from 2.3 m ahead at 64x64
BLOCKING = 0.43  # a wall nearer than the body radius (0.18 m) + one forward step (0.25 m) blocks the move
FILE = "walls.json.gz"


def wall_frames(sim, num_envs: int, seed: int) -> dict:
    """{distance: (num_envs, H, W, 1) observation} of a flat wall facing the camera at each of WALLS, on a flat floor
    sensor_height below the camera: each ray's planar depth is the wall's d or, where the ray meets the floor
    first, sensor_height / (its downward slope). Through the setting's Redwood noise (its own instance and
    generator: the env's stream is not touched)."""
    noise, rng = make_redwood(sim, num_envs, seed), np.random.default_rng(seed)
    down = -camera_directions(sim.width, sim.height, sim.hfov)[:, 1].reshape(sim.height, sim.width)
    floor = np.where(down > 0, sim.sensor_height / np.maximum(down, 1e-9), np.inf)  # unit z-depth rays
    out = {}
    for d in WALLS:
        raw = np.broadcast_to(np.minimum(floor, d), (num_envs, sim.height, sim.width)).astype(np.float32)
        out[d] = postprocess_depth(noise(raw, rng) if noise is not None else raw, sim.min_depth, sim.max_depth,
                                   sim.normalize_depth)
    return out


def clearance(depth: np.ndarray, sim) -> np.ndarray:
    """(N,) median depth in metres of each frame's central ninth (the middle third of rows and of columns)."""
    h, w = depth.shape[1:3]
    mid = depth[:, h // 3: h - h // 3, w // 3: w - w // 3, 0].reshape(len(depth), -1)
    d = np.median(mid, axis=1)
    return d * (sim.max_depth - sim.min_depth) + sim.min_depth if sim.normalize_depth else d


def wall_response(cfg, checkpoint, num_episodes: int = 50, split: str = "val") -> list[dict]:
    """Per step of the split's first num_episodes (round-robin over scenes, as eval takes them): the action and
    whether it collided, the frame's clearance, the policy's action probabilities on its frame ("p") and on each
    wall frame ("walls", in WALLS order), how far each wall frame moves the belief b_t (|b_wall - b| / |b|,
    "belief_change"), the probabilities on its frame with the pointgoal mirrored left for right
    ("goal_mirrored"), and the episode's key and outcome. The episodes are `evaluate`'s, traced, with the
    counterfactuals as its per-step probe."""
    if load_checkpoint(checkpoint).get("config", {}).get("train", {}).get("goal_sensor", "pointgoal") != "pointgoal":
        raise KitError(f"{checkpoint}: a GPS+Compass agent; the wall probe is for agents without the sensor")
    walls = []  # made at the first step, one frame per env, as the env's own Redwood stream would be sized

    def probe(policy, seen, prev, masks, state, draw):
        walls[:] = walls or [torch.from_numpy(f) for f in wall_frames(cfg.sim, len(prev), cfg.seed).values()]
        replay = torch.Generator(device=seen["depth"].device)
        mirrored = seen["pointgoal"] * seen["pointgoal"].new_tensor([1.0, -1.0])  # the goal, left for right
        probs, beliefs = [], []
        with torch.inference_mode():
            for depth, goal in [(seen["depth"], seen["pointgoal"]), *((w.to(seen["depth"]), seen["pointgoal"])
                                                                     for w in walls), (seen["depth"], mirrored)]:
                replay.set_state(draw)  # the step's own IB draw, for every frame
                cf = policy.forward({"depth": depth[None], "pointgoal": goal[None]}, prev[None], masks[None], state,
                                    replay)
                probs.append(torch.softmax(cf["logits"][0], -1).cpu().numpy())
                beliefs.append(cf["state"]["h"][-1])  # b_t (docs/agent.md §2 row 9)
        moved = [((b - beliefs[0]).norm(dim=-1) / beliefs[0].norm(dim=-1)).cpu().numpy() for b in beliefs[1:-1]]
        room = clearance(seen["depth"].cpu().numpy(), cfg.sim)
        return [{"clearance": round(float(room[i]), 3), "p": probs[0][i].astype(float).round(4).tolist(),
                 "walls": [p[i].astype(float).round(4).tolist() for p in probs[1:-1]],
                 "goal_mirrored": probs[-1][i].astype(float).round(4).tolist(),
                 "belief_change": [round(float(m[i]), 4) for m in moved]} for i in range(len(room))]

    episodes = evaluate(cfg, checkpoint, None, split, num_episodes, trace=num_episodes, probe=probe)["trajectories"]
    return [{"scene_id": e["scene_id"], "episode_id": e["episode_id"], "success": e["success"], "action": a,
             "collided": hit, **rec} for e in episodes for a, hit, rec in zip(e["actions"], e["collided"], e["probed"])]


def write(out_dir, steps: list[dict], meta: dict | None = None) -> Path:
    """OUT/walls.json.gz, atomically, with `meta` (where the steps came from: the run, the code) beside them."""
    path = Path(out_dir) / FILE
    data = {"walls": list(WALLS), "meta": meta or {}, "steps": steps}
    atomic_write_bytes(path, gzip.compress(json.dumps(data).encode(), mtime=0))
    return path


def summary(steps: list[dict]) -> dict:
    """P(forward) (%) on the frames the agent saw, on those that showed a wall within BLOCKING, and on each wall
    frame; the mean total variation between the action probabilities on its frame and on the nearest wall (how far
    the frame moves the choice, over all four actions), the mean relative change of the belief b_t, and the mean
    total variation from the agent's pointgoal to its mirror image (how far the goal moves the choice); the share
    of forward moves blocked after such a frame; the number of steps and episodes."""
    p = np.array([s["p"][1] for s in steps])
    near = np.array([s["clearance"] < BLOCKING for s in steps])
    fwd_near = np.array([s["action"] == 1 and s["clearance"] < BLOCKING for s in steps])
    hit = np.array([s["collided"] for s in steps])
    walls = np.array([[w[1] for w in s["walls"]] for s in steps])
    tv = np.array([0.5 * np.abs(np.subtract(s["p"], s["walls"][0])).sum() for s in steps])
    moved = np.array([s["belief_change"][0] for s in steps])
    steer = np.array([0.5 * np.abs(np.subtract(s["p"], s["goal_mirrored"])).sum() for s in steps])
    pct = lambda x: round(100 * float(x.mean()), 1) if len(x) else None  # noqa: E731
    row = {"steps": len(steps), "episodes": len({(s["scene_id"], s["episode_id"]) for s in steps}),
           "P(forward) %": pct(p), "frames with a wall < 0.43 m %": pct(near), "P(forward) there %": pct(p[near]),
           "their forward moves blocked %": pct(hit[fwd_near]),
           "own frame vs 0.2 m wall: total variation %": pct(tv),
           "belief moved by the 0.2 m wall %": pct(moved),
           "goal vs mirrored goal: total variation %": pct(steer)}
    row.update({f"P(forward), wall at {d:g} m %": pct(walls[:, j]) for j, d in enumerate(WALLS)})
    return row


def table(root, experiments, by_seed: bool = False) -> pd.DataFrame:
    """One summary row per experiment, pooling ROOT/EXPERIMENT/seed*/walls.json.gz (by_seed: one row per seed)."""
    import pandas as pd

    rows = []
    for e in experiments:
        files = sorted((Path(root) / e).glob(f"seed*/{FILE}"))
        if not files:
            raise KitError(f"{Path(root) / e}: no seed*/{FILE} (run the wall probe first: results/probes/README.md "
                           f"§6)")
        steps = {f.parent.name: json.loads(gzip.decompress(f.read_bytes()))["steps"] for f in files}
        groups = [(seed, [s]) for seed, s in steps.items()] if by_seed else [(len(files), list(steps.values()))]
        for seeds, parts in groups:
            rows.append({"agent": e, "seeds": seeds, **summary([s for part in parts for s in part])})
    return pd.DataFrame(rows)


def map_change(cfg) -> dict:
    """{distance: |f(d) - f(nearest)| / |f(nearest)|}: how far the backbone's map f (docs/agent.md §2 rows 1-3) of
    each wall frame of WALLS (this setting's noise) lies from that of the nearest wall. The backbone of cfg (its
    train.encoder_path, or a scratch one). A frozen backbone's map is all any agent on it gets from the frame."""
    from replicate.agent.policy import build_policy

    policy = build_policy(cfg).eval()
    with torch.inference_mode():
        frames = wall_frames(cfg.sim, 1, cfg.seed)
        v = {d: policy.encoder.features(torch.from_numpy(f)).flatten() for d, f in frames.items()}
    near = v[WALLS[0]]
    return {d: float((x - near).norm() / near.norm()) for d, x in v.items()}
