"""Procedural apartments, scene loading and export.

World frame is habitat's: y up, floor in the x-z plane, metres. An apartment's interior footprint is the rectangle
[0, W] x [0, D] in x-z; outer walls stand just outside it, the floor slab's top is exactly y = 0 and the ceiling
slab's bottom is at `wall_height`. Everything is axis-aligned boxes, concatenated into one trimesh.

Layout (`generate_apartment`):
1. the footprint is split recursively (binary, along a random axis, preferring the longer side) into rooms of at
   least `min_room` per side; each split adds one interior wall with one doorway, so the rooms form a tree;
   `extra_doors` adds doorways in random walls (loops);
2. no wall may cut a doorway's keep-out zone (door width + `corner_gap` along the wall, `door_clearance` in front of
   it on both sides), so doorways never end in a T-junction;
3. furniture boxes stand on the floor inside their room, `wall_gap` off the walls, outside every keep-out zone, and an
   item is only kept if the room's free space, eroded by the agent radius, stays one connected piece.
The layout is also attached as JSON-able metadata, `mesh.metadata["apartment"]` (see `_metadata`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np
import trimesh
from scipy import ndimage

from replicate.errors import KitError
from replicate.io import atomic_write_bytes, atomic_write_json

AGENT_RADIUS, AGENT_HEIGHT, MAX_CLIMB = 0.18, 0.88, 0.2  # docs/simulator.md §6 / §4.5 (HC2020)
EPS = 1e-6


@dataclass(frozen=True)
class ApartmentSpec:
    """Parameters of a procedural apartment; (lo, hi) pairs are sampled uniformly (integers inclusive)."""
    width: tuple[float, float] = (5.0, 8.0)  # interior footprint along x (m)
    depth: tuple[float, float] = (5.0, 8.0)  # interior footprint along z (m)
    rooms: tuple[int, int] = (2, 4)  # target room count (fewer if the footprint cannot be split further)
    min_room: float = 2.0  # minimum free room side (m)
    wall_thickness: float = 0.1
    wall_height: float = 2.5  # = ceiling height
    slab_thickness: float = 0.1  # floor and ceiling slabs
    door_width: tuple[float, float] = (0.9, 1.0)
    door_height: float = 2.1  # lintel above the doorway up to the ceiling
    door_clearance: float = 0.7  # kept free of walls and furniture in front of a doorway, both sides
    corner_gap: float = 0.2  # solid wall kept between a doorway and any wall junction
    extra_doors: tuple[int, int] = (0, 0)  # doorways beyond the spanning tree
    furniture: tuple[int, int] = (1, 2)  # items per room (fewer if they do not fit)
    furniture_side: tuple[float, float] = (0.4, 1.6)  # horizontal sides of low items and tables; width of tall ones
    tall_depth: tuple[float, float] = (0.4, 0.65)  # wardrobes/shelves: shallow, always against a wall
    low_height: tuple[float, float] = (0.3, 0.5)  # beds, benches: above max climb 0.2 m, not climbable
    table_height: tuple[float, float] = (0.7, 0.8)  # tables/desks as solid boxes (no space underneath)
    tall_height: tuple[float, float] = (1.8, 2.0)  # wardrobes
    kind_weights: tuple[float, float, float] = (0.4, 0.35, 0.25)  # low, table, tall
    wall_gap: float = 0.05  # minimum free gap between furniture and walls
    furniture_gap: float = 0.1  # minimum free gap between two furniture items
    agent_radius: float = AGENT_RADIUS  # erosion used by the per-room connectivity check

    def validate(self, where: str = "ApartmentSpec") -> "ApartmentSpec":
        def bad(msg):
            raise KitError(f"{where}: {msg}; fix the spec (see replicate/sim/scenes.py ApartmentSpec)")

        for f in fields(self):
            v = getattr(self, f.name)
            vals = list(v) if isinstance(v, (tuple, list)) else [v]
            if not all(isinstance(x, (int, float)) and math.isfinite(x) and x >= 0 for x in vals):
                bad(f"{f.name}={v!r} must be finite non-negative numbers")
            if isinstance(v, (tuple, list)) and f.name != "kind_weights" and (len(v) != 2 or v[0] > v[1]):
                bad(f"{f.name}={v!r} must be a (lo, hi) pair with lo <= hi")
        t = self.wall_thickness
        if len(self.kind_weights) != 3 or sum(self.kind_weights) <= 0:
            bad(f"kind_weights={self.kind_weights!r} must be 3 weights (low, table, tall) with a positive sum")
        if self.rooms[0] < 1 or t <= 0 or self.slab_thickness <= 0:
            bad("rooms, wall_thickness and slab_thickness must be positive")
        if min(self.width[0], self.depth[0]) < self.min_room:
            bad(f"footprint {self.width}x{self.depth} is smaller than min_room={self.min_room}")
        if self.door_width[0] < 2 * self.agent_radius + 0.2:
            bad(f"door_width {self.door_width} must exceed 2 x agent radius {self.agent_radius} + 0.2 m margin")
        if self.min_room < self.door_width[1] + 2 * self.corner_gap or self.min_room < self.door_clearance + t:
            bad(f"min_room={self.min_room} leaves no room for a doorway and its clearance")
        if not AGENT_HEIGHT < self.door_height <= self.wall_height:
            bad(f"door_height={self.door_height} must lie in ({AGENT_HEIGHT}, wall_height={self.wall_height}]")
        if self.tall_height[1] >= self.wall_height or self.low_height[0] <= MAX_CLIMB:
            bad(f"furniture heights must lie in ({MAX_CLIMB}, wall_height)")
        if self.furniture_side[0] <= 0 or self.tall_depth[0] <= 0:
            bad("furniture sides must be positive")
        return self


PRESETS = {
    "mini": ApartmentSpec(),  # CPU training: 5-8 m per side, 2-4 rooms, 1-2 items per room
    "gibson": ApartmentSpec(width=(9.0, 16.0), depth=(9.0, 16.0), rooms=(5, 9), extra_doors=(0, 2),
                            furniture=(2, 5)),  # Gibson-like houses
}


def get_spec(spec: ApartmentSpec | str | dict) -> ApartmentSpec:
    """A preset name, a dict of ApartmentSpec fields (e.g. from a manifest) or a spec, validated."""
    if isinstance(spec, str):
        if spec not in PRESETS:
            raise KitError(f"unknown apartment preset {spec!r}; use one of {sorted(PRESETS)}")
        return PRESETS[spec].validate(f"preset {spec!r}")
    if isinstance(spec, dict):
        names = {f.name for f in fields(ApartmentSpec)}
        if set(spec) - names:
            raise KitError(f"unknown ApartmentSpec fields {sorted(set(spec) - names)}; known: {sorted(names)}")
        spec = ApartmentSpec(**{k: tuple(v) if isinstance(v, list) else v for k, v in spec.items()})
    if not isinstance(spec, ApartmentSpec):
        raise KitError(f"apartment spec must be a preset name, dict or ApartmentSpec, got {type(spec).__name__}")
    return spec.validate()


# ---------------------------------------------------------------- 2-D rectangles (x0, z0, x1, z1)

def _overlap(a, b) -> bool:  # open-interior overlap: touching rectangles do not overlap
    return a[0] < b[2] - EPS and b[0] < a[2] - EPS and a[1] < b[3] - EPS and b[1] < a[3] - EPS


def _grow(r, d):
    return (r[0] - d, r[1] - d, r[2] + d, r[3] + d)


def _r2(x):  # centimetre grid keeps metadata readable and comparisons exact enough
    return round(float(x), 2)


def _wall_rect(w, t):
    lo, hi = w["span"]
    return ((w["at"] - t / 2, lo, w["at"] + t / 2, hi) if w["normal"] == "x" else
            (lo, w["at"] - t / 2, hi, w["at"] + t / 2))


def _door_keepout(d, spec):
    """Zone no wall or furniture may enter: along the wall door width + corner_gap, across it wall + clearance."""
    along = d["width"] / 2 + spec.corner_gap
    across = spec.wall_thickness / 2 + spec.door_clearance
    x, z = d["center"]
    return ((x - across, z - along, x + across, z + along) if d["normal"] == "x" else
            (x - along, z - across, x + along, z + across))


def _sample_door(rng, wall, spec):
    w = _r2(rng.uniform(*spec.door_width))
    lo, hi = wall["span"][0] + spec.corner_gap + w / 2, wall["span"][1] - spec.corner_gap - w / 2
    if hi < lo:
        return None
    c = _r2(rng.uniform(lo, hi))
    c = min(max(c, lo), hi)
    center = [wall["at"], c] if wall["normal"] == "x" else [c, wall["at"]]
    return {"center": center, "width": w, "normal": wall["normal"], "wall": wall["id"]}


# ---------------------------------------------------------------- layout

def _split_rooms(rng, W, D, spec):
    t, m = spec.wall_thickness, spec.min_room
    cells = [{"rect": (0.0, 0.0, W, D), "frozen": False}]
    walls, doors = [], []
    target = int(rng.integers(spec.rooms[0], spec.rooms[1] + 1))
    while len(cells) < target:
        sizes = [(c["rect"][2] - c["rect"][0], c["rect"][3] - c["rect"][1]) for c in cells]
        cand = [i for i, c in enumerate(cells) if not c["frozen"] and max(sizes[i]) >= 2 * m + t]
        if not cand:
            break
        area = np.array([sizes[i][0] * sizes[i][1] for i in cand])
        i = cand[int(rng.choice(len(cand), p=area / area.sum()))]
        x0, z0, x1, z1 = cells[i]["rect"]
        w, d = sizes[i]  # split across the longer side more often: P(wall normal x) = w / (w + d)
        ax = "x" if d < 2 * m + t else "z" if w < 2 * m + t else ("x" if rng.random() < w / (w + d) else "z")
        lo, hi = (x0, x1) if ax == "x" else (z0, z1)
        wall = None
        for _ in range(20):
            at = _r2(rng.uniform(lo + m + t / 2, hi - m - t / 2))
            at = min(max(at, lo + m + t / 2), hi - m - t / 2)
            cand_wall = {"id": len(walls), "normal": ax, "at": at, "span": [z0, z1] if ax == "x" else [x0, x1]}
            if not any(_overlap(_wall_rect(cand_wall, t), _door_keepout(d, spec)) for d in doors):
                wall = cand_wall
                break
        door = _sample_door(rng, wall, spec) if wall else None
        if door is None:
            cells[i]["frozen"] = True
            continue
        door["kind"] = "split"
        walls.append(wall)
        doors.append(door)
        a, b = ((x0, z0, at - t / 2, z1), (at + t / 2, z0, x1, z1)) if ax == "x" else \
            ((x0, z0, x1, at - t / 2), (x0, at + t / 2, x1, z1))
        cells[i:i + 1] = [{"rect": a, "frozen": False}, {"rect": b, "frozen": False}]

    for _ in range(int(rng.integers(spec.extra_doors[0], spec.extra_doors[1] + 1)) if walls else 0):
        for _try in range(30):
            wall = walls[int(rng.integers(len(walls)))]
            door = _sample_door(rng, wall, spec)
            if door is None:
                continue
            k = _door_keepout(door, spec)
            if any(_overlap(k, _wall_rect(w, t)) for w in walls if w is not wall) or \
                    any(_overlap(k, _door_keepout(d, spec)) for d in doors):
                continue
            door["kind"] = "extra"
            doors.append(door)
            break
    rooms = sorted(c["rect"] for c in cells)
    return rooms, walls, doors


def _room_of(rooms, x, z):
    for i, r in enumerate(rooms):
        if r[0] - EPS <= x <= r[2] + EPS and r[1] - EPS <= z <= r[3] + EPS:
            return i
    return -1


def _room_connected(room, boxes, anchors, r, cell=0.05) -> bool:
    """True if the room's free space eroded by r (walls and boxes grown by r) is one 4-connected piece holding
    every anchor point."""
    x0, z0, x1, z1 = room
    xs = x0 + cell * (np.arange(max(1, int((x1 - x0) / cell))) + 0.5)
    zs = z0 + cell * (np.arange(max(1, int((z1 - z0) / cell))) + 0.5)
    X, Z = np.meshgrid(xs, zs, indexing="ij")
    free = (X >= x0 + r) & (X <= x1 - r) & (Z >= z0 + r) & (Z <= z1 - r)
    for b in boxes:
        g = _grow(b, r)
        free &= ~((X > g[0]) & (X < g[2]) & (Z > g[1]) & (Z < g[3]))
    labels, n = ndimage.label(free)
    if n != 1:
        return False
    for ax, az in anchors:
        i, j = int((ax - x0) / cell), int((az - z0) / cell)
        if not (0 <= i < len(xs) and 0 <= j < len(zs) and labels[i, j] == 1):
            return False
    return True


def _place_furniture(rng, room, room_id, doors, spec):
    g, t = spec.wall_gap, spec.wall_thickness
    keepouts = [_door_keepout(d, spec) for d in doors]
    anchors = []  # a point just inside the room in front of each of its doorways
    for d in doors:
        if room_id in d["rooms"]:
            x, z = d["center"]
            off = t / 2 + spec.agent_radius + 0.1
            for s in (-1, 1):
                p = (x + s * off, z) if d["normal"] == "x" else (x, z + s * off)
                if _room_of([room], *p) == 0:
                    anchors.append(p)
    items, rects = [], []
    x0, z0, x1, z1 = room[0] + g, room[1] + g, room[2] - g, room[3] - g
    kinds = ("low", "table", "tall")
    weights = np.array(spec.kind_weights, float) / sum(spec.kind_weights)
    for _ in range(int(rng.integers(spec.furniture[0], spec.furniture[1] + 1))):
        for _try in range(40):
            kind = kinds[int(rng.choice(3, p=weights))]
            a = _r2(rng.uniform(*spec.furniture_side))
            if kind == "tall":  # shallow, back against a random wall of the room
                b = _r2(rng.uniform(*spec.tall_depth))
                side = int(rng.integers(4))  # 0: x0, 1: x1, 2: z0, 3: z1
                sx, sz = (b, a) if side < 2 else (a, b)
            else:
                b = _r2(rng.uniform(*spec.furniture_side))
                sx, sz = (a, b) if rng.random() < 0.5 else (b, a)
                side = -1
            if sx > x1 - x0 or sz > z1 - z0:
                continue
            cx, cz = _r2(rng.uniform(x0 + sx / 2, x1 - sx / 2)), _r2(rng.uniform(z0 + sz / 2, z1 - sz / 2))
            cx = {0: x0 + sx / 2, 1: x1 - sx / 2}.get(side, cx)
            cz = {2: z0 + sz / 2, 3: z1 - sz / 2}.get(side, cz)
            cx, cz = min(max(cx, x0 + sx / 2), x1 - sx / 2), min(max(cz, z0 + sz / 2), z1 - sz / 2)
            rect = (cx - sx / 2, cz - sz / 2, cx + sx / 2, cz + sz / 2)
            if any(_overlap(rect, k) for k in keepouts) or any(_overlap(_grow(rect, spec.furniture_gap), o)
                                                               for o in rects):
                continue
            if not _room_connected(room, rects + [rect], anchors, spec.agent_radius):
                continue
            h = _r2(rng.uniform(*getattr(spec, f"{kind}_height")))
            rects.append(rect)
            items.append({"center": [cx, h / 2, cz], "size": [sx, h, sz], "room": room_id, "kind": kind})
            break
    return items


# ---------------------------------------------------------------- geometry

_UNIT = trimesh.creation.box()  # 8 corners at +-0.5, 12 outward triangles


def _boxes_to_mesh(boxes) -> trimesh.Trimesh:
    """boxes: list of (lo, hi) 3-D corners. Corners are copied exactly (no transform round-off)."""
    lo = np.array([b[0] for b in boxes], float)[:, None, :]
    hi = np.array([b[1] for b in boxes], float)[:, None, :]
    verts = np.where(_UNIT.vertices[None] > 0, hi, lo).reshape(-1, 3)
    faces = (_UNIT.faces[None] + 8 * np.arange(len(boxes))[:, None, None]).reshape(-1, 3)
    return trimesh.Trimesh(verts, faces, process=False)


def _apartment_boxes(W, D, walls, doors, furniture, spec):
    t, H, s = spec.wall_thickness, spec.wall_height, spec.slab_thickness
    out = [((-t, -s, -t), (W + t, 0.0, D + t)),  # floor, top exactly y = 0
           ((-t, H, -t), (W + t, H + s, D + t)),  # ceiling
           ((-t, 0.0, -t), (0.0, H, D + t)), ((W, 0.0, -t), (W + t, H, D + t)),  # outer walls
           ((0.0, 0.0, -t), (W, H, 0.0)), ((0.0, 0.0, D), (W, H, D + t))]

    def piece(w, a, b, y0, y1):  # wall `w` between along-coordinates a..b, heights y0..y1
        if w["normal"] == "x":
            out.append(((w["at"] - t / 2, y0, a), (w["at"] + t / 2, y1, b)))
        else:
            out.append(((a, y0, w["at"] - t / 2), (b, y1, w["at"] + t / 2)))

    for w in walls:
        k = 1 if w["normal"] == "x" else 0  # along-wall coordinate of a door centre
        gaps = sorted((d["center"][k] - d["width"] / 2, d["center"][k] + d["width"] / 2) for d in doors
                      if d["wall"] == w["id"])
        start = w["span"][0] - t / 2  # overlap half a thickness into the walls it meets
        for a, b in gaps:
            piece(w, start, a, 0.0, H)
            piece(w, a, b, spec.door_height, H)  # lintel
            start = b
        piece(w, start, w["span"][1] + t / 2, 0.0, H)
    for f in furniture:
        (cx, _, cz), (sx, sy, sz) = f["center"], f["size"]
        out.append(((cx - sx / 2, 0.0, cz - sz / 2), (cx + sx / 2, sy, cz + sz / 2)))
    return out


def _clean(x):  # JSON-friendly: python floats, round-off trimmed
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return round(float(x), 6)
    if isinstance(x, np.integer):
        return int(x)
    return x


def generate_apartment(seed: int, spec: ApartmentSpec | str = "mini") -> trimesh.Trimesh:
    """A deterministic procedural apartment (one Trimesh of boxes) for `seed`; layout in mesh.metadata["apartment"].

    Metadata (all 2-D points are [x, z]; rectangles are free space between wall faces):
      footprint {"min", "max"}; rooms [{"id", "min", "max"}]; walls [{"id", "normal": "x"|"z" (the wall is the plane
      of constant x|z), "at", "span": [lo, hi] along the wall}]; doors [{"center", "width", "height", "normal",
      "wall", "rooms": [a, b], "kind": "split"|"extra"}]; furniture [{"center": [x, y, z], "size": [sx, sy, sz],
      "room", "kind": "low"|"table"|"tall"}]; plus seed, preset, wall_thickness, wall_height, door_clearance.
    """
    name = spec if isinstance(spec, str) else None
    spec = get_spec(spec)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise KitError(f"apartment seed must be a non-negative integer, got {seed!r}")
    rng = np.random.default_rng(int(seed))
    W, D = _r2(rng.uniform(*spec.width)), _r2(rng.uniform(*spec.depth))
    rooms, walls, doors = _split_rooms(rng, W, D, spec)
    t = spec.wall_thickness
    for d in doors:
        x, z = d["center"]
        o = t / 2 + 0.05
        ends = [(x - o, z), (x + o, z)] if d["normal"] == "x" else [(x, z - o), (x, z + o)]
        d["rooms"] = [_room_of(rooms, *p) for p in ends]
        d["height"] = spec.door_height
    furniture = []
    for i, room in enumerate(rooms):
        furniture += _place_furniture(rng, room, i, doors, spec)
    mesh = _boxes_to_mesh(_apartment_boxes(W, D, walls, doors, furniture, spec))
    mesh.metadata["apartment"] = _clean({
        "format": "replicate.apartment/1", "seed": int(seed), "preset": name,
        "footprint": {"min": [0.0, 0.0], "max": [W, D]},
        "wall_thickness": t, "wall_height": spec.wall_height, "door_clearance": spec.door_clearance,
        "rooms": [{"id": i, "min": [r[0], r[1]], "max": [r[2], r[3]]} for i, r in enumerate(rooms)],
        "walls": walls, "doors": doors, "furniture": furniture,
    })
    return mesh


# ---------------------------------------------------------------- files

_ROT_Z_UP = np.array([[1.0, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]])  # (x, y, z) -> (x, z, -y)
_FORMATS = {".glb": "glb", ".ply": "ply", ".obj": "obj"}


UP_AXES = ("auto", "y", "z")
_UP_INDEX = {"y": 1, "z": 2}
_DECISIVE = 1.25  # a cue decides when one axis beats the other by this factor (docs/scenes.md §2)


def _decisive(values: dict, smaller: bool):
    """The axis whose value is smaller (or larger) than the other's by the factor _DECISIVE, else None."""
    lo, hi = sorted(values, key=values.get)
    if values[hi] > 0 and values[hi] >= _DECISIVE * values[lo]:
        return lo if smaller else hi
    return None


def detect_up_axis(vertices: np.ndarray, faces: np.ndarray, where) -> str:
    """The up axis of a building mesh, "y" or "z", from two cues (docs/scenes.md §2): a building is flatter than it
    is wide (the smaller extent of y and z), and its largest level surface is a floor or ceiling (the larger area of
    faces perpendicular to the axis within one 0.1 m band). The cue that decides wins unless the other contradicts
    it; otherwise a KitError names sim.up_axis and what was measured."""
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(cross, axis=1)
    ok = norm > 0
    normal, area, centre = cross[ok] / norm[ok, None], norm[ok] / 2, tri[ok].mean(axis=1)
    extent, level = {}, {}
    for axis, k in _UP_INDEX.items():
        extent[axis] = float(np.ptp(vertices[:, k]))
        flat = np.abs(normal[:, k]) > 0.95
        bands = np.clip(np.floor((centre[flat, k] - vertices[:, k].min()) / 0.1), 0, None).astype(int)
        level[axis] = float(np.bincount(bands, weights=area[flat]).max()) if flat.any() else 0.0
    by_extent = _decisive(extent, smaller=True)
    by_level = _decisive(level, smaller=False)
    if (by_extent and by_level and by_extent != by_level) or not (by_extent or by_level):
        raise KitError(f"cannot tell the up axis of scene {where}: extent y {extent['y']:.2f} m vs z "
                       f"{extent['z']:.2f} m, largest level surface {level['y']:.1f} m² across y vs "
                       f"{level['z']:.1f} m² across z; set it with --set sim.up_axis=y (habitat .glb) or z")
    return by_extent or by_level


def load_scene_mesh(path, up_axis: str = "auto") -> trimesh.Trimesh:
    """Any mesh trimesh reads (.glb/.gltf/.ply/.obj/...) as one y-up Trimesh in world coordinates (geometry only:
    node transforms baked in, non-triangle geometry and materials dropped). up_axis="z" rotates (x, y, z) -> (x, z, -y);
    "auto" detects it (`detect_up_axis`; the kit's own apartments are y-up). mesh.metadata["up_axis"] says which
    was used. An "apartment" layout stored in a .glb by export_scene comes back in mesh.metadata (y-up files only)."""
    path = Path(path)
    if up_axis not in UP_AXES:
        raise KitError(f"unknown up_axis {up_axis!r} for scene {path}; use 'auto', 'y' (habitat .glb) or 'z'")
    if not path.is_file():
        what = "is not a file" if path.exists() else "does not exist"
        raise KitError(f"scene file {path} {what}; check the path or generate scenes first")
    try:
        scene = trimesh.load_scene(str(path), process=False)
    except Exception as e:  # trimesh raises many types for bad files
        msg = (str(e).splitlines() or [""])[0][:200]
        raise KitError(f"cannot read scene file {path} ({type(e).__name__}: {msg}); "
                       "use a valid .glb/.gltf/.ply/.obj mesh") from None
    verts, faces, metas, n = [], [], [], 0
    for node in scene.graph.nodes_geometry:
        T, gname = scene.graph[node]
        g = scene.geometry.get(gname)
        if not isinstance(g, trimesh.Trimesh) or len(g.faces) == 0:
            continue
        verts.append(trimesh.transform_points(np.asarray(g.vertices, float), T))
        faces.append(np.asarray(g.faces, np.int64) + n)
        n += len(g.vertices)
        metas.append((g.metadata.get("apartment"), np.allclose(T, np.eye(4))))
    if not faces:
        raise KitError(f"scene file {path} contains no triangles; use a triangle mesh")
    v = np.concatenate(verts)
    if not np.isfinite(v).all():
        raise KitError(f"scene file {path} has non-finite vertex coordinates; repair the mesh")
    mesh = trimesh.Trimesh(v, np.concatenate(faces), process=False)
    apartment = len(metas) == 1 and isinstance(metas[0][0], dict) and metas[0][1]
    if up_axis == "auto":
        up_axis = "y" if apartment else detect_up_axis(v, mesh.faces, path)
    if up_axis == "z":
        mesh.apply_transform(_ROT_Z_UP)
    elif apartment:
        mesh.metadata["apartment"] = metas[0][0]
    mesh.metadata["source"] = str(path)
    mesh.metadata["up_axis"] = up_axis
    return mesh


def export_scene(mesh: trimesh.Trimesh, path) -> Path:
    """Write `mesh` as .glb, .ply (binary) or .obj, atomically. A .glb keeps metadata["apartment"]."""
    path = Path(path)
    fmt = _FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise KitError(f"cannot export scene to {path}: unknown extension {path.suffix!r}; use one of "
                       f"{sorted(_FORMATS)}")
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise KitError(f"cannot export scene to {path}: expected a trimesh.Trimesh with triangles")
    out = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)  # geometry only, deterministic bytes
    if fmt == "glb" and "apartment" in mesh.metadata:
        out.metadata["apartment"] = mesh.metadata["apartment"]
    data = out.export(file_type=fmt)
    return atomic_write_bytes(path, data.encode("utf-8") if isinstance(data, str) else data)


def split_counts(count: int, splits=(0.7, 0.15, 0.15)) -> list[int]:
    """Scenes per (train, val, test): largest remainder, then at least one in every non-empty split if count >= 3."""
    p = np.asarray(splits, float)
    if p.shape != (3,) or not np.isfinite(p).all() or (p < 0).any() or p.sum() <= 0:
        raise KitError(f"splits={splits!r} must be 3 non-negative fractions (train, val, test) with a positive sum")
    p = p / p.sum()
    n = np.floor(count * p).astype(int)
    for k in np.argsort(-(count * p - n), kind="stable")[: count - n.sum()]:
        n[k] += 1
    if count >= 3:
        for k in range(3):
            if n[k] == 0 and p[k] > 0:
                n[int(np.argmax(n))] -= 1
                n[k] += 1
    return [int(x) for x in n]


def write_scene_set(out_dir, preset: str = "mini", count: int = 12, seed: int = 0, splits=(0.7, 0.15, 0.15),
                    fmt: str = "glb") -> dict:
    """Write out_dir/{train,val,test}/<preset>_<index:03d>.<fmt> (+ .json layout) and out_dir/manifest.json.

    Scene `index` (0..count-1, train first, then val, then test) is generate_apartment(seed * 1000 + index, preset);
    the same arguments reproduce identical files."""
    spec = get_spec(preset)
    if f".{fmt}" not in _FORMATS:
        raise KitError(f"unknown scene format {fmt!r}; use one of {sorted(f[1:] for f in _FORMATS)}")
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or not 1 <= count <= 1000:
        raise KitError(f"count={count!r} must be an integer in 1..1000 (scene seeds are seed*1000 + index)")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise KitError(f"seed={seed!r} must be a non-negative integer")
    out_dir = Path(out_dir)
    names = ("train", "val", "test")
    n = split_counts(int(count), splits)
    split_of = [s for s, k in zip(names, n) for _ in range(k)]
    scenes = []
    for index, split in enumerate(split_of):
        s = int(seed) * 1000 + index
        mesh = generate_apartment(s, preset)
        meta = mesh.metadata["apartment"]
        rel = f"{split}/{preset}_{index:03d}.{fmt}"
        export_scene(mesh, out_dir / rel)
        atomic_write_json(out_dir / f"{split}/{preset}_{index:03d}.json", meta)
        fp = meta["footprint"]["max"]
        scenes.append({"index": index, "file": rel, "layout": rel.rsplit(".", 1)[0] + ".json", "split": split,
                       "seed": s, "rooms": len(meta["rooms"]), "triangles": int(len(mesh.faces)), "footprint": fp})
    manifest = {"format": "replicate.scene_set/1", "preset": preset, "spec": _clean(asdict(spec)), "seed": int(seed),
                "count": int(count), "splits": dict(zip(names, _clean(list(splits)))), "fmt": fmt,
                "seed_rule": "scene seed = seed * 1000 + index", "scenes": scenes}
    atomic_write_json(out_dir / "manifest.json", manifest)
    return manifest


MESH_SUFFIXES = (".glb", ".gltf", ".ply", ".obj")
SPLITS = ("train", "val", "test")


def scene_set_from_folder(folder, split: str | None = None) -> dict:
    """A folder of the user's meshes as a scene set (docs/scenes.md §1): writes FOLDER/manifest.json and returns it.
    A mesh under a train/, val/ or test/ sub-folder belongs to that split; with `split`, every mesh in the folder
    belongs to it."""
    folder = Path(folder)
    if split is not None and split not in SPLITS:
        raise KitError(f"--split {split!r}: use one of {SPLITS}")
    meshes = sorted(p for p in folder.rglob("*") if p.suffix.lower() in MESH_SUFFIXES and p.is_file()
                    and ".semantic." not in p.name)  # HM3D's semantic annotation meshes are not scenes
    if not meshes:
        raise KitError(f"{folder}: no manifest.json and no meshes ({', '.join(MESH_SUFFIXES)}); make a scene set "
                       f"with `replicate scenes --out {folder}` or put your meshes there")
    scenes = []
    for p in meshes:
        rel = p.relative_to(folder)
        s = split or next((part for part in rel.parts[:-1] if part in SPLITS), None)
        if s is None:
            raise KitError(f"{folder}: {rel} is in no train/, val/ or test/ sub-folder; move the meshes into them, "
                           f"or pass --split val (or train, test) to make every mesh one split")
        scenes.append({"index": len(scenes), "file": rel.as_posix(), "split": s, "seed": len(scenes)})
    manifest = {"format": "replicate.scene_set/1", "preset": "user", "count": len(scenes),
                "splits": {k: sum(e["split"] == k for e in scenes) for k in SPLITS},
                "seed_rule": "episode seed = the scene's index in this list", "scenes": scenes}
    atomic_write_json(folder / "manifest.json", manifest)
    return manifest


def resolve_scene(scene_id: str, scenes_dir, where: str = "episodes") -> Path:
    """Map an episode's scene_id to a mesh file: as given, else by file name anywhere under scenes_dir."""
    p = Path(scene_id)
    if p.is_file():
        return p
    if scenes_dir is not None:
        root = Path(scenes_dir)
        cand = root / scene_id
        if cand.is_file():
            return cand
        hits = sorted(root.rglob(p.name)) if root.is_dir() else []
        if hits:
            return hits[0]
    raise KitError(f"{where}: unknown scene '{scene_id}' (looked for it as a path and by name under "
                   f"{scenes_dir}); point data.scenes_dir at the folder holding the meshes")
