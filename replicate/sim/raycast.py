"""open3d `RaycastingScene` behind a small numpy interface (docs/simulator.md §1 "Kit notes").

Several scenes can live in one raycasting scene, each shifted along +x by `SPACING` metres, so that a vector env
renders all its agents with one `cast_rays` call whatever scene each is in; a hit more than SPACING / 2 away is on
another scene's geometry and counts as a miss (habitat reads 0 where there is no geometry).
"""

from __future__ import annotations

import numpy as np

from replicate.errors import KitError

SPACING = 1000.0  # metres between scenes sharing one raycasting scene


def import_open3d():
    try:
        import open3d as o3d
    except ImportError as e:  # the wheel links against libusb even for headless use
        if "libusb" in str(e):
            raise KitError("open3d cannot load libusb-1.0.so.0: install the system library "
                           "(Debian/Ubuntu: apt-get install libusb-1.0-0), or run `make setup`") from None
        raise KitError(f"open3d is not importable ({e}): run `make setup` or pip install -e .") from None
    return o3d


class RayScene:
    """One or more triangle meshes, cast against with numpy arrays."""

    def __init__(self):
        o3d = import_open3d()
        self._o3d = o3d
        self.scene = o3d.t.geometry.RaycastingScene()
        self.offsets: list[float] = []  # x offset of each added mesh, by geometry id
        self.threads = 0  # cast_rays threads; 0 = all cores (the trainer sets train.threads)

    def add(self, mesh, offset_x: float = 0.0) -> int:
        o3d = self._o3d
        v = np.asarray(mesh.vertices, dtype=np.float32).copy()
        v[:, 0] += offset_x
        gid = self.scene.add_triangles(o3d.core.Tensor(v), o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.uint32)))
        while len(self.offsets) <= gid:
            self.offsets.append(0.0)
        self.offsets[gid] = offset_x
        return int(gid)

    def cast_tensor(self, rays: np.ndarray):
        """Bare `cast_rays` on a float32 (..., 6) array; returns open3d's dict of tensors."""
        rays = self._o3d.core.Tensor.from_numpy(np.ascontiguousarray(rays, np.float32))
        return self.scene.cast_rays(rays, nthreads=self.threads)

    def cast(self, rays: np.ndarray) -> dict:
        out = self.cast_tensor(rays)
        n = out["primitive_normals"].numpy()
        norm = np.linalg.norm(n, axis=-1)
        return {"t_hit": out["t_hit"].numpy(),
                "normal_y": np.where(norm > 0, n[..., 1] / np.maximum(norm, 1e-12), 0.0)}

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Unsigned distance from each point to the nearest triangle."""
        q = self._o3d.core.Tensor.from_numpy(np.ascontiguousarray(points, np.float32))
        return self.scene.compute_distance(q).numpy()


def build_scene(mesh) -> RayScene:
    s = RayScene()
    s.add(mesh)
    return s
