"""Depth camera: planar z-depth by open3d raycasting, habitat's clip and normalisation (docs/simulator.md §1).

A pinhole camera whose HFOV spans the image width, square pixels, principal point at the centre; camera frame is
habitat's (-z forward, +x right, +y up). Directions are K^-1 [u + 0.5, v + 0.5, 1] with unit depth along the
optical axis, so open3d's `t_hit` is already planar depth. Misses read 0, as in habitat.
"""

from __future__ import annotations

import math

import numpy as np
from threadpoolctl import ThreadpoolController

from replicate.sim.raycast import SPACING, RayScene

_BLAS = ThreadpoolController()


def camera_directions(width: int, height: int, hfov_deg: float) -> np.ndarray:
    """(H*W, 3) ray directions in habitat's camera frame with unit z-depth: f = (W/2) / tan(hfov/2)."""
    f = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
    u = (np.arange(width) + 0.5 - width / 2.0) / f
    v = (np.arange(height) + 0.5 - height / 2.0) / f
    U, V = np.meshgrid(u, v)  # rows go down the image
    return np.stack([U.ravel(), -V.ravel(), -np.ones(U.size)], 1).astype(np.float32)


class DepthCamera:
    """Renders raw depth (metres, 0 = no geometry) for a batch of agent poses with one `cast_rays` call."""

    def __init__(self, scene: RayScene, width: int, height: int, hfov_deg: float = 70.0, sensor_height: float = 0.88):
        self.scene, self.width, self.height = scene, int(width), int(height)
        self.sensor_height = float(sensor_height)
        self.dirs = camera_directions(self.width, self.height, hfov_deg)
        self._homog = np.concatenate([np.ones((len(self.dirs), 1), np.float32), self.dirs], 1)
        self._buf = np.zeros((0, self.height * self.width, 6), np.float32)
        self.last_rays = None  # the rays of the last render (for the benchmark's bare cast_rays)

    def rays(self, positions: np.ndarray, yaws: np.ndarray, offsets_x: np.ndarray) -> np.ndarray:
        """(N, H*W, 6) rays: origin = agent + [0, sensor_height, 0]; world dir = R_yaw @ camera dir.

        One matmul: [1, dx, dy, dz] @ T_n, where T_n's first row is the origin and the rest is R_yaw^T
        (rotation about +y: x' = c x + s z, z' = -s x + c z)."""
        n = len(positions)
        if self._buf.shape[0] != n:
            self._buf = np.zeros((n, self.height * self.width, 6), np.float32)
        c, s = np.cos(yaws), np.sin(yaws)
        T = np.zeros((n, 4, 6), np.float32)
        T[:, 0, 0] = positions[:, 0] + offsets_x
        T[:, 0, 1] = positions[:, 1] + self.sensor_height
        T[:, 0, 2] = positions[:, 2]
        T[:, 1, 3], T[:, 1, 5] = c, -s
        T[:, 2, 4] = 1.0
        T[:, 3, 3], T[:, 3, 5] = s, c
        # one BLAS thread: OpenBLAS workers spin after a call and steal the cores open3d's raycast needs
        with _BLAS.limit(limits=1, user_api="blas"):
            np.matmul(self._homog[None], T, out=self._buf)
        return self._buf

    def render(self, positions, yaws, offsets_x=None) -> np.ndarray:
        """Raw planar depth (N, H, W) float32 in metres; rays that miss read 0.

        Scenes sharing the raycasting scene are SPACING apart, so a ray that leaves its own scene and hits another
        travels > SPACING / 2: that counts as a miss too."""
        positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        yaws = np.asarray(yaws, dtype=np.float64).reshape(-1)
        offsets_x = np.zeros(len(positions)) if offsets_x is None else np.asarray(offsets_x, dtype=np.float64)
        rays = self.rays(positions, yaws, offsets_x)
        self.last_rays = rays
        t = self.scene.cast_tensor(rays)["t_hit"].numpy()
        depth = np.where(t < SPACING / 2, t, np.float32(0))  # open3d's inf (a miss) -> 0, as habitat
        return depth.reshape(len(positions), self.height, self.width)


def postprocess_depth(raw: np.ndarray, min_depth: float = 0.1, max_depth: float = 10.0,
                      normalize: bool = True) -> np.ndarray:
    """habitat-lab's depth sensor: clip to [min, max], add a channel axis, normalise to [0, 1] (§1 "Pipeline")."""
    d = np.clip(raw, min_depth, max_depth)
    if normalize:
        d = (d - min_depth) / (max_depth - min_depth)
    return d[..., None].astype(np.float32)
