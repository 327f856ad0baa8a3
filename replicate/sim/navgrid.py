"""Navigable-area grid, islands and geodesic distance (docs/simulator.md §6).

Habitat builds a Recast navmesh (cell 0.05 m, eroded by ceil(radius / cell) cells) and measures geodesic distance as
the string-pulled shortest path. The kit keeps a 2-D grid over the floor plane instead:

* a cell is *walkable* if a floor surface (upward-facing, slope <= 45 deg) lies within `max_climb` of the floor level
  and nothing occupies the agent's body column [surface + max_climb, surface + height] above it;
* the walkable area is eroded by ceil(radius / cell) cells (0.20 m for r = 0.18), as Recast does;
* islands are the 4-connected components of the navigable cells, with habitat's island radius
  (max distance from the island's centroid to its cells);
* the geodesic distance to a goal is a fast-marching distance field (scikit-fmm, 2nd order) over navigable cells,
  read with bilinear interpolation; the FMM front is the taut path, so no grid-path overestimate.

Grid layout: rows follow world +z, columns follow world +x; cell (r, c) covers
x in [x0 + c*cell, x0 + (c+1)*cell) and z in [z0 + r*cell, z0 + (r+1)*cell).
"""

from __future__ import annotations

import hashlib
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import skfmm
from scipy import ndimage

from replicate.errors import KitError
from replicate.io import atomic_write_bytes, cache_dir

COS_MAX_SLOPE = math.cos(math.radians(45.0))  # Recast maxSlope 45 deg (docs/simulator.md §6)


@dataclass
class NavGrid:
    navigable: np.ndarray  # bool (rows=z, cols=x)
    floor_height: np.ndarray  # float32 surface height per cell (nan where no floor)
    origin: tuple[float, float]  # (x0, z0) of the corner of cell (0, 0)
    cell: float
    islands: np.ndarray = None  # int32 labels, 0 = not navigable
    island_radius: np.ndarray = None  # float per label (index 0 unused)
    name: str = "scene"
    cache_key: str | None = None  # set by world.navgrid_for: names this grid's goal fields in the disk cache

    def __post_init__(self):
        self.navigable = np.asarray(self.navigable, dtype=bool)
        if self.islands is None:
            self.islands, n = ndimage.label(self.navigable)  # 4-connectivity: the FMM stencil's
            self.island_radius = _island_radii(self.islands, n, self.cell, self.origin)
        nav_idx = np.flatnonzero(self.navigable.ravel())
        self._nav_flat = nav_idx
        self._nav_rows = self.navigable.tolist()  # nested lists: the fastest scalar look-up in Python
        # signed distance to the navigable boundary (m, > 0 inside); its gradient is the wall normal for sliding
        inside = ndimage.distance_transform_edt(self.navigable)
        outside = ndimage.distance_transform_edt(~self.navigable)
        self.sdf = ((inside - outside) * self.cell).astype(np.float32)
        self._sdf_grad = [g / self.cell for g in np.gradient(self.sdf)]  # d/drow (z), d/dcol (x)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_mask(cls, mask, cell=0.05, origin=(0.0, 0.0), floor_y=0.0, name="mask") -> "NavGrid":
        """A grid whose navigable cells are given directly (tests, hand-made layouts)."""
        mask = np.asarray(mask, dtype=bool)
        heights = np.where(mask, np.float32(floor_y), np.float32(np.nan)).astype(np.float32)
        return cls(mask, heights, (float(origin[0]), float(origin[1])), float(cell), name=name)

    @classmethod
    def from_mesh(cls, mesh, agent_radius=0.18, agent_height=0.88, max_climb=0.2, cell=0.05, floor_y=None,
                  name="scene") -> "NavGrid":
        """Rasterise a trimesh scene (y-up, metres) into a navigable grid for a cylinder agent."""
        from replicate.sim.raycast import build_scene

        if floor_y is None:
            floor_y = detect_floor_height(mesh, name)
        scene = build_scene(mesh)
        lo, hi = mesh.bounds[0], mesh.bounds[1]
        x0, z0 = lo[0] - cell, lo[2] - cell
        cols = int(math.ceil((hi[0] - x0) / cell)) + 1
        rows = int(math.ceil((hi[2] - z0) / cell)) + 1
        xs = x0 + (np.arange(cols) + 0.5) * cell
        zs = z0 + (np.arange(rows) + 0.5) * cell
        X, Z = np.meshgrid(xs, zs)  # (rows, cols)
        n = X.size

        # 1. floor: cast down from just above the highest climbable surface (Recast walkable spans)
        top = floor_y + max_climb + 1e-3
        rays = np.zeros((n, 6), np.float32)
        rays[:, 0], rays[:, 1], rays[:, 2] = X.ravel(), top, Z.ravel()
        rays[:, 4] = -1.0
        hit = scene.cast(rays)
        t, normal_y = hit["t_hit"], hit["normal_y"]
        surface = top - t
        floor_ok = np.isfinite(t) & (normal_y >= COS_MAX_SLOPE) & (surface >= floor_y - max_climb)
        surface = np.where(floor_ok, surface, np.nan).astype(np.float32)
        if not floor_ok.any():
            raise KitError(f"scene {name}: no floor found at height {floor_y:.2f} m (up axis wrong? set "
                           f"sim.up_axis, or give sim.floor_y)")

        # 2. body column: anything within the voxel of a column sample, or being inside a solid, blocks the cell
        idx = np.flatnonzero(floor_ok)
        base = surface.ravel()[idx]
        heights = np.arange(max_climb, agent_height + 1e-6, cell)
        blocked_col = np.zeros(idx.size, bool)
        thr = math.sqrt(3.0) * cell / 2.0  # half-diagonal of a cell x cell x cell voxel
        for dy in heights:
            pts = np.stack([X.ravel()[idx], base + dy, Z.ravel()[idx]], 1).astype(np.float32)
            blocked_col |= scene.distance(pts) < thr
        up = np.zeros((idx.size, 6), np.float32)
        up[:, 0], up[:, 1], up[:, 2] = X.ravel()[idx], base + max_climb, Z.ravel()[idx]
        up[:, 4] = 1.0
        hit = scene.cast(up)
        blocked_col |= hit["t_hit"] < (agent_height - max_climb)  # geometry overhead within the body
        blocked_col |= np.isfinite(hit["t_hit"]) & (hit["normal_y"] > 0)  # back face: we started inside a solid
        walkable = np.zeros(n, bool)
        walkable[idx[~blocked_col]] = True
        walkable = walkable.reshape(rows, cols)

        # 3. erode by ceil(radius / cell) cells (docs/simulator.md §6 "Navmesh")
        erosion = math.ceil(agent_radius / cell - 1e-9)
        clearance = ndimage.distance_transform_edt(walkable)  # in cells, to the nearest non-walkable centre
        navigable = clearance > erosion - 1e-9
        if not navigable.any():
            raise KitError(f"scene {name}: no navigable area for an agent of radius {agent_radius} m and height "
                           f"{agent_height} m (is the mesh in metres and closed by walls?)")
        return cls(navigable, surface.reshape(rows, cols), (float(x0), float(z0)), float(cell), name=name)

    # ------------------------------------------------------------------ coordinates
    @property
    def shape(self):
        return self.navigable.shape

    def to_cell(self, points) -> tuple[np.ndarray, np.ndarray]:
        """(row, col) integer indices of world points (..., 3); out-of-grid indices are returned unclipped."""
        p = np.asarray(points, dtype=np.float64)
        col = np.floor((p[..., 0] - self.origin[0]) / self.cell).astype(np.int64)
        row = np.floor((p[..., 2] - self.origin[1]) / self.cell).astype(np.int64)
        return row, col

    def _inside(self, row, col):
        return (row >= 0) & (row < self.shape[0]) & (col >= 0) & (col < self.shape[1])

    def is_navigable(self, points) -> np.ndarray:
        row, col = self.to_cell(points)
        ok = self._inside(row, col)
        out = np.zeros(np.shape(row), bool)
        out[ok] = self.navigable[row[ok], col[ok]]
        return out

    def navigable_at(self, x: float, z: float) -> bool:
        """Scalar fast path of `is_navigable` for the step filter's inner loop."""
        c = math.floor((x - self.origin[0]) / self.cell)
        r = math.floor((z - self.origin[1]) / self.cell)
        rows = self._nav_rows
        return 0 <= r < len(rows) and 0 <= c < len(rows[0]) and rows[r][c]

    def island_of(self, points) -> np.ndarray:
        row, col = self.to_cell(points)
        ok = self._inside(row, col)
        out = np.zeros(np.shape(row), np.int32)
        out[ok] = self.islands[row[ok], col[ok]]
        return out

    def height_at(self, points) -> np.ndarray:
        row, col = self.to_cell(points)
        row = np.clip(row, 0, self.shape[0] - 1)
        col = np.clip(col, 0, self.shape[1] - 1)
        return self.floor_height[row, col]

    def wall_normal(self, point) -> np.ndarray:
        """Unit 2-D (x, z) normal of the navigable boundary near `point`, pointing into the navigable area."""
        row, col = self.to_cell(point)
        row = int(np.clip(row, 0, self.shape[0] - 1))
        col = int(np.clip(col, 0, self.shape[1] - 1))
        g = np.array([self._sdf_grad[1][row, col], self._sdf_grad[0][row, col]])  # (d/dx, d/dz)
        norm = np.linalg.norm(g)
        return g / norm if norm > 1e-9 else g

    # ------------------------------------------------------------------ sampling
    def sample_navigable(self, rng: np.random.Generator, n: int = 1) -> np.ndarray:
        """Points uniform over the navigable area (habitat samples navmesh polygons by area, §5)."""
        flat = rng.choice(self._nav_flat, size=n)
        row, col = np.divmod(flat, self.shape[1])
        x = self.origin[0] + (col + rng.random(n)) * self.cell
        z = self.origin[1] + (row + rng.random(n)) * self.cell
        return np.stack([x, self.floor_height[row, col], z], 1)

    def radius_of_island(self, points) -> np.ndarray:
        return self.island_radius[self.island_of(points)]

    @property
    def navigable_area(self) -> float:
        return float(self.navigable.sum()) * self.cell ** 2

    # ------------------------------------------------------------------ geodesic distance
    def distance_field(self, goal, upsample: int = 2, cache: bool = False) -> "DistanceField":
        """The goal's DistanceField; with cache (and a cache_key) read from / written to the disk cache."""
        if not (cache and self.cache_key):
            return DistanceField(self, goal, upsample)
        path = self.field_path(goal, upsample)
        if path.is_file():
            try:
                return DistanceField(self, goal, upsample, field=np.load(path, allow_pickle=False))
            except (OSError, ValueError, KeyError):
                pass  # a damaged entry is computed again
        f = DistanceField(self, goal, upsample)
        f.save(path)
        return f

    def field_path(self, goal, upsample: int) -> Path:
        """$REPLICATE_CACHE/fields/<grid key>/u<upsample>-<goal hash>.npy (the goal's exact float64 bytes)."""

        g = hashlib.sha1(np.asarray(goal, dtype=np.float64).tobytes()).hexdigest()[:20]
        return cache_dir() / "fields" / str(self.cache_key) / f"u{int(upsample)}-{g}.npy"

    def geodesic_distance(self, a, b) -> float:
        return float(self.distance_field(b).distance(a))

    def segment_clear(self, a, b, step=None) -> bool:
        """True if the straight 2-D segment a->b stays on navigable cells (line of sight on the floor)."""
        step = step or self.cell / 4
        n = max(2, int(math.ceil(np.linalg.norm(np.subtract(b, a)[[0, 2]]) / step)) + 1)
        pts = np.linspace(a, b, n)
        return bool(self.is_navigable(pts).all())


class DistanceField:
    """Geodesic distance from every navigable point to one goal: scikit-fmm (2nd order) on the navigable cells,
    subdivided `upsample` times (FMM loses accuracy next to obstacles; 2x keeps it within ~0.5 % on corners)."""

    def __init__(self, grid: NavGrid, goal, upsample: int = 2, field: np.ndarray | None = None):
        """field: a stored result of this computation (NavGrid.distance_field's disk cache), used as it is."""
        self.grid, self.goal = grid, np.asarray(goal, dtype=np.float64)
        self.island = int(grid.island_of(self.goal))
        k = int(upsample)
        self.cell = grid.cell / k
        self.r0 = 1.5 * self.cell  # the zero level set: a small circle around the exact goal point
        if field is not None:
            if field.shape != (grid.shape[0] * k, grid.shape[1] * k) or field.dtype != np.float32:
                raise ValueError("stored field does not match the grid")
            self.field = field
            if not np.isfinite(field).any():
                self.island = 0
            return
        domain = grid.islands == self.island if self.island > 0 else np.zeros(grid.shape, bool)
        domain = np.kron(domain, np.ones((k, k), bool))
        rows, cols = domain.shape
        xs = grid.origin[0] + (np.arange(cols) + 0.5) * self.cell
        zs = grid.origin[1] + (np.arange(rows) + 0.5) * self.cell
        euclid = np.hypot(xs[None, :] - self.goal[0], zs[:, None] - self.goal[2])
        phi = euclid - self.r0
        if not (domain & (phi < 0)).any():
            self.island = 0
            self.field = np.full(domain.shape, np.inf, dtype=np.float32)
            return
        d = skfmm.distance(np.ma.MaskedArray(phi, ~domain), dx=self.cell, order=2)
        self.field = np.where(np.ma.getmaskarray(d), np.inf, np.ma.getdata(d) + self.r0)
        near = domain & (euclid < 2 * self.r0)  # next to the goal the distance is Euclidean
        self.field[near] = euclid[near]
        self.field = self.field.astype(np.float32)  # halves the memory of cached fields

    def save(self, path):
        """Write the field atomically (a plain .npy: float32 distances hardly compress, and an episode reset reads
        one, ~0.1 ms, where decompressing took ~1 ms); an unwritable cache only costs time."""

        buf = io.BytesIO()
        np.save(buf, self.field, allow_pickle=False)
        try:
            atomic_write_bytes(path, buf.getvalue())
        except OSError:
            pass

    def distance(self, points) -> np.ndarray:
        """Geodesic distance (m) from world points (..., 3) to the goal; inf off the goal's island."""
        p = np.asarray(points, dtype=np.float64)
        g = self.grid
        if self.island == 0:
            return np.full(p.shape[:-1], np.inf) if p.ndim > 1 else np.inf
        if p.ndim == 1:
            return self._distance_scalar(float(p[0]), float(p[2]))
        u = (p[..., 0] - g.origin[0]) / self.cell - 0.5  # continuous index of fine cell centres
        v = (p[..., 2] - g.origin[1]) / self.cell - 0.5
        c0, r0 = np.floor(u).astype(np.int64), np.floor(v).astype(np.int64)
        fu, fv = u - c0, v - r0
        total = np.zeros(np.shape(u))
        weight = np.zeros(np.shape(u))
        rows, cols = self.field.shape
        for dr, dc, w in ((0, 0, (1 - fv) * (1 - fu)), (0, 1, (1 - fv) * fu), (1, 0, fv * (1 - fu)), (1, 1, fv * fu)):
            val = self.field[np.clip(r0 + dr, 0, rows - 1), np.clip(c0 + dc, 0, cols - 1)]
            ok = np.isfinite(val)
            total += np.where(ok, w * np.where(ok, val, 0.0), 0.0)  # bilinear over the finite neighbours
            weight += np.where(ok, w, 0.0)
        out = np.where(weight > 1e-12, total / np.maximum(weight, 1e-12), np.inf)
        out = np.where(g.island_of(p) == self.island, out, np.inf)  # another island: unreachable
        eu = np.sqrt(np.sum((p[..., [0, 2]] - self.goal[[0, 2]]) ** 2, -1))
        out = np.maximum(out, eu)  # the Euclidean distance is a lower bound
        return out if np.ndim(out) else float(out)

    def _distance_scalar(self, x: float, z: float) -> float:
        """`distance` for one point in plain Python (the env calls it every step)."""
        g = self.grid
        if not g.navigable_at(x, z) or g.islands[math.floor((z - g.origin[1]) / g.cell),
                                                 math.floor((x - g.origin[0]) / g.cell)] != self.island:
            return math.inf
        u = (x - g.origin[0]) / self.cell - 0.5
        v = (z - g.origin[1]) / self.cell - 0.5
        c0, r0 = math.floor(u), math.floor(v)
        fu, fv = u - c0, v - r0
        rows, cols = self.field.shape
        total = weight = 0.0
        for dr, dc, w in ((0, 0, (1 - fv) * (1 - fu)), (0, 1, (1 - fv) * fu), (1, 0, fv * (1 - fu)), (1, 1, fv * fu)):
            val = self.field[min(max(r0 + dr, 0), rows - 1), min(max(c0 + dc, 0), cols - 1)]
            if val != math.inf:
                total += w * val
                weight += w
        out = total / weight if weight > 1e-12 else math.inf
        return max(out, math.hypot(x - self.goal[0], z - self.goal[2]))

    def path(self, start, max_steps=5000) -> np.ndarray:
        """Taut shortest path start -> goal: descend the field, then string-pull with line-of-sight checks."""
        g = self.grid
        p = np.asarray(start, dtype=np.float64)
        if not np.isfinite(self.distance(p)):
            return np.empty((0, 3))
        pts = [p.copy()]
        step = g.cell * 0.5
        finite = np.isfinite(self.field)
        gr = np.gradient(np.where(finite, self.field, self.field[finite].max() + 10.0), self.cell)
        for _ in range(max_steps):
            if np.hypot(*(p[[0, 2]] - self.goal[[0, 2]])) < g.cell:
                break
            row = int(np.clip((p[2] - g.origin[1]) // self.cell, 0, self.field.shape[0] - 1))
            col = int(np.clip((p[0] - g.origin[0]) // self.cell, 0, self.field.shape[1] - 1))
            d = np.array([gr[1][row, col], 0.0, gr[0][row, col]])
            n = np.linalg.norm(d)
            if n < 1e-9:
                break
            p = p - step * d / n
            pts.append(p.copy())
        pts.append(self.goal.copy())
        pts = np.array(pts)
        # string pulling: from each kept point jump to the farthest visible later point
        out, i = [pts[0]], 0
        while i < len(pts) - 1:
            j = len(pts) - 1
            while j > i + 1 and not g.segment_clear(pts[i], pts[j]):
                j -= 1
            out.append(pts[j])
            i = j
        return _tighten(g, np.array(out))


def _tighten(grid: NavGrid, pts: np.ndarray, sweeps: int = 30, tol: float = 1e-4) -> np.ndarray:
    """Pull a feasible polyline taut like a rubber band: drop vertices whose neighbours see each other, and slide
    each remaining vertex toward its neighbours' chord as far as both of its segments stay on navigable cells."""
    pts = [p for p in pts]
    step = grid.cell / 10
    for _ in range(sweeps):
        moved = 0.0
        i = 1
        while i < len(pts) - 1:
            a, v, b = pts[i - 1], pts[i], pts[i + 1]
            if grid.segment_clear(a, b, step):
                moved += 1.0
                del pts[i]
                continue
            ab = b - a
            t = np.clip(np.dot(v - a, ab) / max(np.dot(ab, ab), 1e-12), 0.0, 1.0)
            target = a + t * ab
            lo, hi = 0.0, 1.0  # largest s with v + s (target - v) feasible
            for _ in range(12):
                mid = (lo + hi) / 2
                w = v + mid * (target - v)
                if grid.segment_clear(a, w, step) and grid.segment_clear(w, b, step):
                    lo = mid
                else:
                    hi = mid
            if lo > 0:
                new = v + lo * (target - v)
                moved += float(np.linalg.norm(new - v))
                pts[i] = new
            i += 1
        if moved < tol:
            break
    return np.array(pts)


def path_length(path) -> float:
    path = np.asarray(path)
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()) if len(path) > 1 else 0.0


def _island_radii(labels: np.ndarray, n: int, cell: float, origin) -> np.ndarray:
    """Habitat's island radius: max distance from the island's centroid to its points (PathFinder.cpp)."""
    radii = np.zeros(n + 1)
    if n == 0:
        return radii
    rows, cols = np.nonzero(labels)
    lab = labels[rows, cols]
    x = origin[0] + (cols + 0.5) * cell
    z = origin[1] + (rows + 0.5) * cell
    count = np.bincount(lab, minlength=n + 1).astype(np.float64)
    cx = np.bincount(lab, x, minlength=n + 1) / np.maximum(count, 1)
    cz = np.bincount(lab, z, minlength=n + 1) / np.maximum(count, 1)
    dist = np.hypot(x - cx[lab], z - cz[lab])
    np.maximum.at(radii, lab, dist)
    return radii


def detect_floor_height(mesh, name="scene") -> float:
    """The lowest upward-facing level holding at least half the area of the largest such level."""
    normals = mesh.face_normals
    up = normals[:, 1] >= COS_MAX_SLOPE
    if not up.any():
        raise KitError(f"scene {name}: the mesh has no upward-facing surface, so no floor (up axis wrong? set "
                       f"sim.up_axis)")
    heights = mesh.triangles_center[up, 1]
    areas = mesh.area_faces[up]
    bins = np.round(heights / 0.05).astype(np.int64)
    levels, inv = np.unique(bins, return_inverse=True)
    area = np.bincount(inv, areas)
    keep = levels[area >= 0.5 * area.max()]
    level = keep.min()
    sel = bins == level
    return float(np.average(heights[sel], weights=areas[sel]))
