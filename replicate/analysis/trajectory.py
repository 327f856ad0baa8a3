"""Fig. A8: one val episode seen from above, two agents' paths (blue) over the navigable map with the oracle
shortest path (green); and the odometry baseline's drift, the distance between its VO estimate and its true
position step by step (docs/odometry.md §6). The paths come from the grid's `trajectories.json.gz` (the final eval keeps
the agent's positions in the val split's first episodes, docs/grid.md §3); the map and the oracle path from the scene
itself, which `replicate scenes` rebuilds bit for bit from the run's config when it is not on disk."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # annotations only: pandas is imported where a table is made
    import pandas as pd

import gzip
import json
from pathlib import Path

import numpy as np

from replicate.analysis import plots
from replicate.analysis import results as R
from replicate.config import Config, from_dict
from replicate.io import cache_dir


def load(results, experiment: str, seed: int = 0) -> dict:
    path = Path(results) / experiment / f"seed{seed}" / "trajectories.json.gz"
    if not path.is_file():
        raise R.Missing(f"missing trajectories: {path} ({R.GRID_HINT})")
    return json.loads(gzip.decompress(path.read_bytes()))


def pick(a: dict, b: dict) -> tuple[dict, dict]:
    """The first episode both traced, preferring one that A solves and B does not (the paper shows such a case)."""
    eb = {(e["scene_id"], e["episode_id"]): e for e in b["episodes"]}
    shared = [(e, eb[(e["scene_id"], e["episode_id"])]) for e in a["episodes"]
              if (e["scene_id"], e["episode_id"]) in eb]
    if not shared:
        raise R.Missing("the two runs traced no common episode")
    return next(((x, y) for x, y in shared if x["success"] > y["success"]), shared[0])


def scene_grid(results, experiment: str, scene_id: str, seed: int = 0):
    """The navigable grid of a scene, from the run's own config (its scenes, relative to the clone's root, or made
    again under the kit's cache when they are not on disk)."""
    import yaml

    from replicate.sim.scenes import write_scene_set
    from replicate.sim.world import World

    cfg = from_dict(Config, yaml.safe_load((Path(results) / experiment / f"seed{seed}" / "config.yaml").read_text()))
    here = Path(cfg.data.scenes_dir)  # relative to where the report runs (the grid's folder), else the clone's root
    scenes = here if (here / "manifest.json").is_file() else R.from_root(cfg.data.scenes_dir)
    if not (scenes / "manifest.json").is_file():  # made again in the cache, not in the folder the report runs from
        key = f"{cfg.scenes.preset}_{cfg.scenes.count}_{cfg.scenes.seed}_{'-'.join(map(str, cfg.scenes.splits))}"
        scenes = cache_dir() / "scenes" / f"{key}_{cfg.scenes.format}"
        if not (scenes / "manifest.json").is_file():
            write_scene_set(scenes, cfg.scenes.preset, cfg.scenes.count, cfg.scenes.seed, tuple(cfg.scenes.splits),
                            cfg.scenes.format)
    return cfg, World(cfg.sim, scenes).get(scene_id).grid


def figure(results, a: str, b: str, out, seed: int = 0) -> list[Path]:
    ta, tb = pick(load(results, a, seed), load(results, b, seed))
    cfg, grid = scene_grid(results, a, ta["scene_id"], seed)
    start, goal = np.asarray(ta["start"]), np.asarray(ta["goal"])
    oracle = grid.distance_field(goal, cfg.sim.geodesic_upsample).path(start)[:, [0, 2]]
    x0, z0 = grid.origin
    extent = (x0, x0 + grid.shape[1] * grid.cell, z0, z0 + grid.shape[0] * grid.cell)
    image = np.where(grid.navigable, 0.92, 0.35)
    panels = []
    for name, t in ((R.label(a), ta), (R.label(b), tb)):
        panels.append((name, {"agent": t["agent"], "oracle": oracle.tolist(), "start": start[[0, 2]],
                              "goal": goal[[0, 2]], "success": t["success"], "spl": t["spl"]}))
    return plots.trajectories(panels, (image, extent), out, title=f"{ta['scene_id']} episode {ta['episode_id']}")


def drift(results, experiment: str, key: str = "estimate") -> list[np.ndarray]:
    """The traced val episodes of every seed: per episode the distance (m) between an estimate of the agent's
    position and the true one at each step. key "estimate": the odometry cells' VO estimate (0 at the start);
    "believed": an aux agent's GPS head, at each step it acted from (`replicate eval --trace`)."""
    return _drift(traced(results, experiment, key), experiment, key)


def _drift(episodes: list[dict], experiment: str, key: str) -> list[np.ndarray]:
    out = [np.linalg.norm(np.subtract(e[key], e["agent"][:len(e[key])]), axis=1) for e in episodes]
    if not out:
        raise R.Missing(f"missing trajectories with '{key}': {experiment} ({R.GRID_HINT})")
    return out


def drift_table(results, experiments, key: str = "believed", at=(5, 10, 20, 40)) -> pd.DataFrame:
    """Per experiment (every seed's traced episodes pooled): the median and 90th percentile of the distance (m)
    between the estimate (`key`) and the true position at each step in `at` (over the episodes that lasted that
    long) and at each episode's last estimated step; then the mean length (m) of a step of the true path where the
    agent moved (> 1 cm), of the estimate's step there, and of the estimate's step where the agent did not move (a
    turn, a blocked move or the STOP): an estimate that under-reads motion shows as a short step where it moved."""
    import pandas as pd

    rows = []
    for e in experiments:
        eps = traced(results, e, key)  # read once for the drift and the step lengths
        d = _drift(eps, e, key)
        row = {"agent": R.label(e), "episodes": len(d)}
        for name, values in [*((f"step {k}", [x[k] for x in d if len(x) > k]) for k in at),
                             ("last step", [x[-1] for x in d if len(x)])]:
            row[f"{name}: median"] = round(float(np.median(values)), 2) if values else float("nan")
            row[f"{name}: 90 %"] = round(float(np.percentile(values, 90)), 2) if values else float("nan")
        true, est = [], []
        for t in eps:
            if len(t[key]) > 1:
                n = len(t[key])
                true.append(np.linalg.norm(np.diff(np.asarray(t["agent"][:n], float), axis=0), axis=1))
                est.append(np.linalg.norm(np.diff(np.asarray(t[key], float), axis=0), axis=1))
        true, est = (np.concatenate(x) if x else np.zeros(0) for x in (true, est))
        moved = true > 0.01
        for name, v in (("true step where it moved", true[moved]), ("estimate's step there", est[moved]),
                        ("estimate's step where it did not move", est[~moved])):
            row[f"{name} (m)"] = round(float(v.mean()), 3) if len(v) else float("nan")
        rows.append(row)
    return pd.DataFrame(rows)


def traced(results, experiment: str, key: str) -> list[dict]:
    """Every seed's traced val episodes that hold `key`."""
    out = []
    for s in sorted(int(p.name[4:]) for p in (Path(results) / experiment).glob("seed*")):
        try:
            out += [e for e in load(results, experiment, s)["episodes"] if key in e]
        except R.Missing:
            continue
    return out


def action_table(results, experiments) -> pd.DataFrame:
    """Per experiment (every seed's traced episodes pooled, `replicate eval --trace`): how its steps split into
    forward moves and turns, the share of each that collided, how often a blocked forward move is followed by another
    forward move (pushing on into the wall rather than turning away), the mean distance (m) a free and a blocked
    forward move covered, and the median over episodes of the longest run of blocked forward moves in a row."""
    import pandas as pd

    rows = []
    for e in experiments:
        eps = traced(results, e, "actions")
        if not eps:
            raise R.Missing(f"missing trajectories with 'actions': {e} ({R.GRID_HINT})")
        a = np.concatenate([t["actions"] for t in eps])
        hit = np.concatenate([t["collided"] for t in eps]).astype(bool)
        moved = np.concatenate([np.linalg.norm(np.diff(np.asarray(t["agent"], float), axis=0), axis=1) for t in eps])
        fwd, turn = a == 1, (a == 2) | (a == 3)
        after = np.concatenate([np.asarray(t["actions"][1:]) == 1 for t in eps])  # the next step of the same episode
        blocked = np.concatenate([(np.asarray(t["actions"][:-1]) == 1) & np.asarray(t["collided"][:-1], bool)
                                  for t in eps])
        runs = []
        for t in eps:
            b = (np.asarray(t["actions"]) == 1) & np.asarray(t["collided"], bool)
            edges = np.flatnonzero(np.diff(np.r_[0, b.astype(int), 0]))
            runs.append(int((edges[1::2] - edges[::2]).max()) if len(edges) else 0)
        def pct(m, of):
            return round(100 * float(m.sum()) / max(int(of.sum()), 1), 1)

        def mean(v):
            return round(float(v.mean()), 3) if len(v) else float("nan")
        rows.append({"agent": R.label(e), "episodes": len(eps), "steps": len(a),
                     "forward %": pct(fwd, a >= 0), "turn %": pct(turn, a >= 0),
                     "forward blocked %": pct(fwd & hit, fwd), "turn blocked %": pct(turn & hit, turn),
                     "forward again after a blocked forward %": pct(after & blocked, blocked),
                     "free forward (m)": mean(moved[fwd & ~hit]), "blocked forward (m)": mean(moved[fwd & hit]),
                     "longest blocked run: median": float(np.median(runs))})
    return pd.DataFrame(rows)


def clearance(grid) -> np.ndarray:
    """Metres from each cell of a navigable grid to the nearest cell the agent's centre cannot stand on (the map is
    eroded by the body's radius, docs/simulator.md §6, so a forward step of that length or more from a cell can hit)."""
    from scipy.ndimage import distance_transform_edt

    return distance_transform_edt(grid.navigable) * grid.cell


def _clearance_at(grid, c: np.ndarray, xz) -> float:
    """`clearance` map c at a world (x, z); a point off the grid reads its nearest edge cell."""
    row, col = grid.to_cell(np.array([float(xz[0]), 0.0, float(xz[1])]))
    return float(c[np.clip(row, 0, c.shape[0] - 1), np.clip(col, 0, c.shape[1] - 1)])


def belief_at_blocked(episodes: list[dict], grid_of, step: float) -> dict:
    """At each blocked forward move of traced episodes with a belief (an aux agent's GPS head): where the agent is and
    where it believes it is, each as clearance on the map (`clearance`). "Calls it free": the believed position has
    room for a full forward step in every direction (clearance >= step) while the true one has not, so the belief
    calls the wall away; "off the map": the belief puts the agent where it cannot stand (clearance 0), beside the
    same share on the free forward moves.
    grid_of(scene_id) -> NavGrid."""
    true_c, believed_c, free_c, maps = [], [], [], {}
    for t in episodes:
        if t["scene_id"] not in maps:
            g = grid_of(t["scene_id"])
            maps[t["scene_id"]] = (g, clearance(g))
        g, c = maps[t["scene_id"]]
        for k, (a, hit) in enumerate(zip(t["actions"][:len(t["believed"])], t["collided"])):
            if a == 1 and hit:
                true_c.append(_clearance_at(g, c, t["agent"][k]))
                believed_c.append(_clearance_at(g, c, t["believed"][k]))
            elif a == 1:
                free_c.append(_clearance_at(g, c, t["believed"][k]))
    tc, bc, fc = np.array(true_c), np.array(believed_c), np.array(free_c)
    return {"blocked": len(tc), "true clearance: median (m)": round(float(np.median(tc)), 3) if len(tc) else None,
            "believed clearance: median (m)": round(float(np.median(bc)), 3) if len(bc) else None,
            "belief calls it free %": round(100 * float(((bc >= step) & (tc < step)).mean()), 1) if len(tc) else None,
            "belief off the navigable map %": round(100 * float((bc == 0).mean()), 1) if len(bc) else None,
            "the same on free forward moves %": round(100 * float((fc == 0).mean()), 1) if len(fc) else None}


def belief_table(results, experiments) -> pd.DataFrame:
    """`belief_at_blocked` per experiment (every seed's traced episodes pooled) on its setting's scenes and forward
    step, from the shipped mini config the probes ran with: why an aux agent pushes into walls that No Both turns
    from (results/probes/README.md §7)."""
    import pandas as pd

    from replicate.config import SHIPPED_CONFIGS, load_config
    from replicate.sim.world import World

    rows = []
    for e in experiments:
        eps = traced(results, e, "believed")
        if not eps:
            raise R.Missing(f"missing trajectories with a belief ('believed'): {e} (an aux agent's `eval --trace`)")
        cfg = load_config(SHIPPED_CONFIGS / "mini" / e.split("/")[0] / "aux_ib.yaml")
        world = World(cfg.sim, cfg.data.scenes_dir)
        rows.append({"agent": R.label(e), "episodes": len(eps),
                     **belief_at_blocked(eps, lambda sid, w=world: w.get(sid).grid, cfg.sim.forward_step)})
    return pd.DataFrame(rows)
