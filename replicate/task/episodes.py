"""PointNav episodes: habitat's generator rules and its `json.gz` dataset format (docs/simulator.md §5).

A dataset file is `{"episodes": [{episode_id, scene_id, start_position, start_rotation [x, y, z, w], info:
{geodesic_distance}, goals: [{position, radius}], shortest_paths, start_room}]}`, gzipped JSON, as in habitat's
`pointnav_gibson_v2`; real habitat files load unchanged.
"""

from __future__ import annotations

import gzip
import json
import math
import zlib
from dataclasses import dataclass
from itertools import zip_longest
from pathlib import Path

import numpy as np

from replicate.config import GeneratorConfig
from replicate.errors import KitError
from replicate.io import atomic_write_bytes
from replicate.task.sensors import quaternion_to_yaw, yaw_to_quaternion


@dataclass
class Episode:
    episode_id: str
    scene_id: str
    start_position: list[float]
    start_rotation: list[float]  # quaternion [x, y, z, w]
    goal_position: list[float]
    geodesic_distance: float
    goal_radius: float = 0.2

    @property
    def start_yaw(self) -> float:
        return quaternion_to_yaw(self.start_rotation)

    def to_habitat(self) -> dict:
        return {"episode_id": self.episode_id, "scene_id": self.scene_id,
                "start_position": [float(v) for v in self.start_position],
                "start_rotation": [float(v) for v in self.start_rotation],
                "info": {"geodesic_distance": float(self.geodesic_distance)},
                "goals": [{"position": [float(v) for v in self.goal_position], "radius": self.goal_radius}],
                "shortest_paths": None, "start_room": None}


def _is_compatible_source(grid, field_to_target, s, t, cfg: GeneratorConfig, rng) -> tuple[bool, float]:
    """The source tests of §5 step 2: same floor, same island, distance limits, island radius, ratio rule."""
    if abs(s[1] - t[1]) > cfg.same_floor_tolerance:
        return False, 0.0
    if grid.radius_of_island(s) < cfg.island_radius_limit:
        return False, 0.0
    d = float(field_to_target.distance(s))
    if not math.isfinite(d) or not (cfg.closest_dist_limit <= d <= cfg.furthest_dist_limit):
        return False, d
    euclid = float(np.linalg.norm(s - t))
    ratio = d / max(euclid, 1e-9)
    if ratio < cfg.geodesic_to_euclid_min_ratio and rng.random() > 20.0 * (ratio - 0.98) ** 2:
        return False, d  # near-straight episodes are kept only with probability 20 (ratio - 0.98)^2
    return True, d


def generate_episodes(grid, scene_id: str, count: int, rng: np.random.Generator,
                      cfg: GeneratorConfig | None = None, id_offset: int = 0, upsample: int = 2,
                      field_cache: bool = False) -> list[Episode]:
    """`count` episodes on one scene by habitat's rules: target first, then up to N sources per target.

    field_cache: the distance field of every kept target goes to the disk cache (sim.goal_field_cache), so that
    training starts with its goals' fields computed."""
    cfg = cfg or GeneratorConfig()
    episodes: list[Episode] = []
    for _ in range(cfg.max_targets):
        if len(episodes) >= count:
            break
        t = grid.sample_navigable(rng, 1)[0]
        if grid.radius_of_island(t) < cfg.island_radius_limit:
            continue
        field_t = grid.distance_field(t, upsample)
        chosen = None
        for _retry in range(cfg.number_retries_per_target):
            s = grid.sample_navigable(rng, 1)[0]
            ok, d = _is_compatible_source(grid, field_t, s, t, cfg, rng)
            if cfg.legacy_retry_bug:
                chosen = (s, d) if ok else None  # no break: only the last retry counts
            elif ok:
                chosen = (s, d)
                break
        if chosen is None:
            continue
        s, d = chosen
        if field_cache and grid.cache_key:
            field_t.save(grid.field_path(t, upsample))
        yaw = rng.uniform(0.0, 2.0 * math.pi)  # uniform start heading (§5 step 3)
        episodes.append(Episode(str(id_offset + len(episodes)), scene_id, s.tolist(), yaw_to_quaternion(yaw),
                                t.tolist(), d))
    if len(episodes) < count:
        raise KitError(f"scene {scene_id}: made only {len(episodes)} of {count} episodes after {cfg.max_targets} "
                       f"targets; widen episodes.closest/furthest_dist_limit or use a larger scene preset")
    return episodes


# ---------------------------------------------------------------------------------------------- habitat json.gz
def save_episodes(path, episodes: list[Episode]) -> Path:
    data = json.dumps({"episodes": [e.to_habitat() for e in episodes]}).encode()
    return atomic_write_bytes(path, gzip.compress(data, mtime=0))


def _parse(obj, where: str) -> list[Episode]:
    if not isinstance(obj, dict) or not isinstance(obj.get("episodes"), list):
        raise KitError(f"{where}: not a habitat PointNav dataset (no 'episodes' list)")
    out = []
    for i, e in enumerate(obj["episodes"]):
        try:
            goal = e["goals"][0]
            start = [float(v) for v in e["start_position"]]
            rot = [float(v) for v in e["start_rotation"]]
            g = [float(v) for v in goal["position"]]
            if len(start) != 3 or len(rot) != 4 or len(g) != 3:
                raise ValueError("positions need 3 numbers and start_rotation 4")
            info = e.get("info") or {}
            d = float(info.get("geodesic_distance", float("nan")))
            out.append(Episode(str(e["episode_id"]), str(e["scene_id"]), start, rot, g, d,
                               float(goal.get("radius") or 0.2)))
        except (KeyError, IndexError, TypeError, ValueError, AttributeError) as err:  # e.g. "info": "x"
            raise KitError(f"{where}: episode #{i} is malformed ({err.__class__.__name__}: {err})") from None
    return out


def load_episodes(path) -> list[Episode]:
    """Episodes from a habitat `.json.gz` (or `.json`) file, or a split folder with `content/*.json.gz`."""
    path = Path(path)
    if path.is_dir():
        files = sorted(path.glob("*.json.gz")) + sorted((path / "content").glob("*.json.gz"))
        if not files:
            raise KitError(f"{path}: no *.json.gz episode files in this folder or its content/ folder")
        return [e for f in files for e in load_episodes(f)]
    if not path.exists():
        raise KitError(f"{path}: episodes file not found (make one with `replicate episodes`)")
    try:
        raw = path.read_bytes()
        text = gzip.decompress(raw) if raw[:2] == b"\x1f\x8b" else raw
        obj = json.loads(text)
    except (OSError, EOFError, zlib.error, gzip.BadGzipFile, json.JSONDecodeError, UnicodeDecodeError) as err:
        raise KitError(f"{path}: cannot parse episodes ({err.__class__.__name__}: {err})") from None
    return _parse(obj, str(path))


def split_episodes(episodes_dir, split: str) -> list[Episode]:
    """The episodes of one split of an episode set (`replicate episodes` writes EPISODES_DIR/SPLIT/SPLIT.json.gz)."""
    path = Path(episodes_dir) / split
    if not path.exists():
        have = sorted(p.name for p in Path(episodes_dir).iterdir() if p.is_dir()) if Path(episodes_dir).is_dir() \
            else []
        if have:
            raise KitError(f"no '{split}' split under {episodes_dir}: it has {', '.join(have)}")
        raise KitError(f"no '{split}' episodes under {episodes_dir} (make them with `replicate episodes`)")
    eps = load_episodes(path)
    if not eps:
        raise KitError(f"{path}: the '{split}' split has no episodes (make them with `replicate episodes`)")
    return eps


def spread_over_scenes(episodes: list[Episode], n: int) -> list[Episode]:
    """n episodes taken round-robin over the scenes (each scene's in file order, scenes in order of first
    appearance), so a subset of a split, such as the val curves' episodes, spans every scene (docs/grid.md §2)."""
    by_scene: dict[str, list[Episode]] = {}
    for e in episodes:
        by_scene.setdefault(e.scene_id, []).append(e)
    out = [e for rank in zip_longest(*by_scene.values()) for e in rank if e is not None]
    return out[:n]


def make_episodes(cfg, scenes_dir: Path, out: Path, splits=("train", "val", "test"), split: str | None = None,
                  log=None) -> dict:
    """Episodes for every scene of a scene set (its manifest.json), one habitat json.gz per split. A folder of
    meshes without a manifest gets one first (`scene_set_from_folder`; `split`: every mesh in that split). log(text):
    called once a scene's episodes are made (the CLI's progress, a line each, also on a pipe)."""
    from replicate.sim.scenes import load_scene_mesh, scene_set_from_folder
    from replicate.sim.world import navgrid_for

    manifest_path = Path(scenes_dir) / "manifest.json"
    if not Path(scenes_dir).is_dir():
        raise KitError(f"{manifest_path} not found: {scenes_dir} is not a folder; make scenes first with "
                       f"`replicate scenes --out {scenes_dir}`, or point --scenes at a folder of meshes")
    if not manifest_path.is_file() or split is not None:
        scene_set_from_folder(scenes_dir, split)
    try:
        manifest = json.loads(manifest_path.read_text())
        entries = manifest["scenes"]
    except (json.JSONDecodeError, KeyError, TypeError) as e:
        raise KitError(f"{manifest_path}: not a scene-set manifest ({e}); make the scene set with "
                       f"`replicate scenes --out {scenes_dir}`") from None
    made, done, total = {}, 0, sum(e["split"] in splits for e in entries)
    for s in entries:  # every scene file is there before any work (and any progress line) starts
        if s["split"] in splits and not (Path(scenes_dir) / s["file"]).is_file():
            raise KitError(f"scene file {Path(scenes_dir) / s['file']} does not exist; check the path or generate "
                           f"scenes first")
    for split in splits:
        n = cfg.episodes.per_scene.get(split, 0)
        eps = []
        for k, s in enumerate(e for e in entries if e["split"] == split):
            path = Path(scenes_dir) / s["file"]
            mesh = load_scene_mesh(path, cfg.sim.up_axis)
            grid = navgrid_for(mesh, cfg.sim, s["file"], path.read_bytes() + mesh.metadata["up_axis"].encode())
            rng = np.random.default_rng([cfg.episodes.seed, int(s.get("seed", k)), splits.index(split)])
            eps += generate_episodes(grid, s["file"], n, rng, cfg.episodes.generator, id_offset=len(eps),
                                     upsample=cfg.sim.geodesic_upsample, field_cache=cfg.sim.goal_field_cache)
            done += 1
            if log is not None:
                log(f"episodes: scene {done}/{total} ({s['file']}, {split}): {n} episodes")
        made[split] = eps
    for split, eps in made.items():  # written once every split is made: a failed split leaves no other one behind
        if eps:
            save_episodes(Path(out) / split / f"{split}.json.gz", eps)
    return {split: len(eps) for split, eps in made.items()}
