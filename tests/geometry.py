"""Independent geometry for tests: exact shortest paths among axis-aligned rectangular obstacles, and box meshes."""

from __future__ import annotations

import itertools

import numpy as np
import trimesh
from scipy.sparse.csgraph import dijkstra


def _segment_hits_open_rect(a, b, rect, eps=1e-9) -> bool:
    """Liang-Barsky: does segment a->b pass through the open interior of rect (x0, z0, x1, z1)?"""
    x0, z0, x1, z1 = rect
    x0, z0, x1, z1 = x0 + eps, z0 + eps, x1 - eps, z1 - eps
    d = (b[0] - a[0], b[1] - a[1])
    t0, t1 = 0.0, 1.0
    for p, q in ((-d[0], a[0] - x0), (d[0], x1 - a[0]), (-d[1], a[1] - z0), (d[1], z1 - a[1])):
        if abs(p) < 1e-15:
            if q < 0:
                return False
            continue
        r = q / p
        if p < 0:
            t0 = max(t0, r)
        else:
            t1 = min(t1, r)
        if t0 > t1:
            return False
    return t1 - t0 > 1e-12


def exact_shortest_path(start, goal, rects, domain=None) -> float:
    """Shortest 2-D path (x, z) avoiding the rectangles inside the convex domain (x0, z0, x1, z1), by Dijkstra on
    the visibility graph of the rectangles' corners that lie in the domain."""
    nodes = [tuple(start), tuple(goal)]
    for x0, z0, x1, z1 in rects:
        nodes += [(x0, z0), (x0, z1), (x1, z0), (x1, z1)]
    if domain is not None:
        dx0, dz0, dx1, dz1 = domain
        nodes = nodes[:2] + [p for p in nodes[2:] if dx0 < p[0] < dx1 and dz0 < p[1] < dz1]
    n = len(nodes)
    w = np.zeros((n, n))
    for i, j in itertools.combinations(range(n), 2):
        a, b = nodes[i], nodes[j]
        if not any(_segment_hits_open_rect(a, b, r) for r in rects):
            w[i, j] = w[j, i] = np.hypot(a[0] - b[0], a[1] - b[1]) or 1e-12
    return float(dijkstra(w, indices=0)[1])


def mask_from_rects(width, depth, rects, cell=0.05) -> np.ndarray:
    """Free cells of a width x depth domain (origin 0, 0) whose centres lie outside every rectangle."""
    cols, rows = int(round(width / cell)), int(round(depth / cell))
    x = (np.arange(cols) + 0.5) * cell
    z = (np.arange(rows) + 0.5) * cell
    X, Z = np.meshgrid(x, z)
    free = np.ones_like(X, bool)
    for x0, z0, x1, z1 in rects:
        free &= ~((X > x0) & (X < x1) & (Z > z0) & (Z < z1))
    return free


def box(lo, hi) -> trimesh.Trimesh:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    m = trimesh.creation.box(extents=hi - lo)
    m.apply_translation((lo + hi) / 2)
    return m


def room_mesh(width=4.0, depth=4.0, wall=0.1, height=2.5, extra=()) -> trimesh.Trimesh:
    """A closed room: interior x in [0, width], z in [0, depth], floor top at y = 0, plus extra boxes."""
    parts = [
        box((-wall, -0.1, -wall), (width + wall, 0.0, depth + wall)),  # floor slab
        box((-wall, height, -wall), (width + wall, height + 0.1, depth + wall)),  # ceiling slab
        box((-wall, 0, -wall), (0, height, depth + wall)),
        box((width, 0, -wall), (width + wall, height, depth + wall)),
        box((0, 0, -wall), (width, height, 0)),
        box((0, 0, depth), (width, height, depth + wall)),
    ]
    parts += [box(lo, hi) for lo, hi in extra]
    return trimesh.util.concatenate(parts)
