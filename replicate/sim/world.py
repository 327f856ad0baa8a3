"""The scenes an environment batch uses: meshes, their navigable grids, and one shared raycasting scene.

All scenes sit in one open3d scene, scene k shifted by k * SPACING along x, so a batch of agents in different scenes
renders with a single `cast_rays` call. Navigable grids are cached on disk (keyed by the mesh bytes and the agent
parameters) under $REPLICATE_CACHE or ~/.cache/replicate.
"""

from __future__ import annotations

import hashlib
import io
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from replicate.io import atomic_write_bytes, cache_dir
from replicate.sim.navgrid import NavGrid
from replicate.sim.raycast import SPACING, RayScene
from replicate.sim.scenes import load_scene_mesh, resolve_scene


def navgrid_for(mesh, sim, name: str, key_bytes: bytes | None = None) -> NavGrid:
    """NavGrid of a mesh for the agent in `sim` (a SimConfig), from the disk cache when it has been built before."""
    params = dict(r=sim.agent_radius, h=sim.agent_height, c=sim.max_climb, cell=sim.cell_size, floor=sim.floor_y,
                  v=1)
    if key_bytes is None:
        key_bytes = np.asarray(mesh.vertices, np.float32).tobytes() + np.asarray(mesh.faces, np.int64).tobytes()
    key = hashlib.sha1(key_bytes + json.dumps(params, sort_keys=True).encode()).hexdigest()[:20]
    path = cache_dir() / "navgrid" / f"{Path(name).stem}-{key}.npz"
    if path.is_file():
        try:
            z = np.load(path, allow_pickle=False)
            return NavGrid(z["navigable"], z["floor_height"], tuple(z["origin"]), float(z["cell"]), name=name,
                           cache_key=key)
        except (OSError, ValueError, KeyError):
            pass  # a damaged cache entry is rebuilt
    grid = NavGrid.from_mesh(mesh, sim.agent_radius, sim.agent_height, sim.max_climb, sim.cell_size, sim.floor_y,
                             name=name)
    grid.cache_key = key
    buf = io.BytesIO()
    np.savez_compressed(buf, navigable=grid.navigable, floor_height=grid.floor_height,
                        origin=np.array(grid.origin), cell=np.array(grid.cell))
    try:
        atomic_write_bytes(path, buf.getvalue())
    except OSError:
        pass  # a read-only cache only costs time
    return grid


@dataclass
class LoadedScene:
    name: str
    grid: NavGrid
    offset_x: float


class World:
    """Scenes by name, loaded on first use into one RayScene."""

    def __init__(self, sim, scenes_dir=None):
        self.sim, self.scenes_dir = sim, scenes_dir
        self.rays = RayScene()
        self.scenes: dict[str, LoadedScene] = {}

    def add_mesh(self, name: str, mesh, key_bytes: bytes | None = None) -> LoadedScene:
        if name in self.scenes:
            return self.scenes[name]
        grid = navgrid_for(mesh, self.sim, name, key_bytes)
        offset = len(self.scenes) * SPACING
        self.rays.add(mesh, offset_x=offset)
        self.scenes[name] = LoadedScene(name, grid, offset)
        return self.scenes[name]

    def check_scenes(self, scene_ids):
        """KitError (resolve_scene's) for the first scene id whose mesh file cannot be found; loads nothing."""
        for scene_id in sorted(set(scene_ids) - set(self.scenes)):
            resolve_scene(scene_id, self.scenes_dir)

    def get(self, scene_id: str) -> LoadedScene:
        if scene_id in self.scenes:
            return self.scenes[scene_id]
        path = resolve_scene(scene_id, self.scenes_dir)
        mesh = load_scene_mesh(path, up_axis=self.sim.up_axis)
        return self.add_mesh(scene_id, mesh, key_bytes=path.read_bytes() + mesh.metadata["up_axis"].encode())
