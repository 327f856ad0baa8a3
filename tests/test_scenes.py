"""Procedural apartments and scene files (replicate/sim/scenes.py), checked on the metadata and on the geometry."""

import json
from collections import deque

import numpy as np
import open3d as o3d
import pytest
import trimesh
from scipy import ndimage

from replicate.errors import KitError
from replicate.sim import scenes as S

R, CLIMB = 0.18, 0.2  # docs/simulator.md §6: agent radius, max climb
CASES = [("mini", s) for s in range(6)] + [("gibson", s) for s in range(3)]
_CACHE = {}


def apt(preset, seed):
    if (preset, seed) not in _CACHE:
        m = S.generate_apartment(seed, preset)
        sc = o3d.t.geometry.RaycastingScene()
        sc.add_triangles(np.asarray(m.vertices, np.float32), np.asarray(m.faces, np.uint32))
        _CACHE[preset, seed] = m, m.metadata["apartment"], sc
    return _CACHE[preset, seed]


def cast(sc, origins, dirs):
    rays = np.concatenate([np.broadcast_to(origins, np.broadcast(origins, dirs).shape),
                           np.broadcast_to(dirs, np.broadcast(origins, dirs).shape)], -1).astype(np.float32)
    out = sc.cast_rays(o3d.core.Tensor(rays.reshape(-1, 6)))
    shape = rays.shape[:-1] or (1,)
    return out["t_hit"].numpy().reshape(shape), out["primitive_normals"].numpy().reshape(shape + (3,))


def unit(axis, sign=1.0):
    v = np.zeros(3)
    v["xyz".index(axis)] = sign
    return v


def door_dirs(d):  # (across the wall, along the wall)
    return (unit("x"), unit("z")) if d["normal"] == "x" else (unit("z"), unit("x"))


def p3(xz, y):
    return np.array([xz[0], y, xz[1]], float)


def overlap(a, b):  # rectangles (x0, z0, x1, z1), open interiors
    return a[0] < b[2] - 1e-9 and b[0] < a[2] - 1e-9 and a[1] < b[3] - 1e-9 and b[1] < a[3] - 1e-9


def clearance_rect(d, t, c=0.6):  # door width along the wall, wall + c in front on both sides
    x, z = d["center"]
    a, w = t / 2 + c, d["width"] / 2
    return (x - a, z - w, x + a, z + w) if d["normal"] == "x" else (x - w, z - a, x + w, z + a)


def test_deterministic_per_seed():
    a, b, c = S.generate_apartment(7, "mini"), S.generate_apartment(7, "mini"), S.generate_apartment(8, "mini")
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    assert a.metadata["apartment"] == b.metadata["apartment"]
    assert a.vertices.shape != c.vertices.shape or not np.array_equal(a.vertices, c.vertices)
    json.dumps(a.metadata["apartment"])  # JSON-able


@pytest.mark.parametrize("preset,seed", CASES)
def test_floor_ceiling_rooms(preset, seed):
    m, a, sc = apt(preset, seed)
    spec = S.PRESETS[preset]
    W, D = a["footprint"]["max"]
    assert a["footprint"]["min"] == [0.0, 0.0]
    assert spec.width[0] <= W <= spec.width[1] and spec.depth[0] <= D <= spec.depth[1]
    assert 2 <= len(a["rooms"]) <= spec.rooms[1]
    assert m.bounds[1][1] >= 2.5 and 0.0 in m.vertices[:, 1]
    assert not ((m.vertices[:, 1] < 0) & (m.vertices[:, 1] > -0.1 + 1e-9)).any()  # nothing sticks into the slab
    rects = [(r["min"][0], r["min"][1], r["max"][0], r["max"][1]) for r in a["rooms"]]
    for i, r in enumerate(rects):
        assert 0 <= r[0] < r[2] <= W and 0 <= r[1] < r[3] <= D
        assert min(r[2] - r[0], r[3] - r[1]) >= 2.0 - 1e-9
        assert not any(overlap(r, q) for q in rects[i + 1:])
    # geometry: straight down from 1 m at the room-side of every doorway hits the floor at exactly y = 0,
    # straight up hits the ceiling at >= 2.5 m
    t = a["wall_thickness"]
    pts = [p3(d["center"], 1.0) + s * (t / 2 + 0.3) * door_dirs(d)[0] for d in a["doors"] for s in (-1, 1)]
    down, _ = cast(sc, np.array(pts), unit("y", -1))
    up, _ = cast(sc, np.array(pts), unit("y"))
    np.testing.assert_allclose(down, 1.0, atol=1e-6)
    assert (1.0 + up >= 2.5 - 1e-6).all()


@pytest.mark.parametrize("preset,seed", CASES)
def test_doorways_connect_all_rooms_and_stay_clear(preset, seed):
    m, a, sc = apt(preset, seed)
    t, n = a["wall_thickness"], len(a["rooms"])
    assert sum(d["kind"] == "split" for d in a["doors"]) == n - 1 == len(a["walls"])  # one per binary split
    for w in a["walls"]:
        k = 1 if w["normal"] == "x" else 0
        on = [d for d in a["doors"] if d["wall"] == w["id"]]
        assert on and all(w["span"][0] < d["center"][k] < w["span"][1] for d in on)
    adj = {i: set() for i in range(n)}
    for d in a["doors"]:
        i, j = d["rooms"]
        assert 0 <= i < n and 0 <= j < n and i != j
        adj[i].add(j), adj[j].add(i)
        assert d["width"] >= 0.8
        across, along = door_dirs(d)
        c = p3(d["center"], 0.5)
        # free at least wall half-thickness + 0.6 m on both sides, perpendicular to the wall
        hits, _ = cast(sc, c, np.stack([across, -across]))
        assert (hits >= t / 2 + 0.6).all(), (d, hits)
        # the opening is as wide as the metadata says (jambs at +-width/2)
        hits, _ = cast(sc, c, np.stack([along, -along]))
        np.testing.assert_allclose(hits, d["width"] / 2, atol=1e-4)
        # lintel above (the opening is a door, not a missing wall), still above the 0.88 m agent
        up, _ = cast(sc, c, unit("y"))
        assert 0.88 - 0.5 < up[0] < a["wall_height"] - 0.5
        for f in a["furniture"]:
            (x, _, z), (sx, _, sz) = f["center"], f["size"]
            assert not overlap((x - sx / 2, z - sz / 2, x + sx / 2, z + sz / 2), clearance_rect(d, t)), (d, f)
    seen, todo = {0}, deque([0])
    while todo:
        for j in adj[todo.popleft()] - seen:
            seen.add(j), todo.append(j)
    assert seen == set(range(n))


@pytest.mark.parametrize("preset,seed", CASES)
def test_furniture_on_floor_inside_room(preset, seed):
    m, a, sc = apt(preset, seed)
    lo, hi = S.PRESETS[preset].furniture
    assert len(a["furniture"]) >= len(a["rooms"]) * lo * 0.8
    counts = np.bincount([f["room"] for f in a["furniture"]], minlength=len(a["rooms"]))
    assert counts.max() <= hi
    rects = []
    for f in a["furniture"]:
        (x, y, z), (sx, sy, sz) = f["center"], f["size"]
        assert y == pytest.approx(sy / 2) and CLIMB < sy < a["wall_height"]  # on the floor, not climbable
        r = a["rooms"][f["room"]]
        rect = (x - sx / 2, z - sz / 2, x + sx / 2, z + sz / 2)
        assert r["min"][0] < rect[0] and rect[2] < r["max"][0] and r["min"][1] < rect[1] and rect[3] < r["max"][1]
        assert not any(overlap(rect, q) for q in rects)
        rects.append(rect)
        # geometry: the box is there, solid from the floor to its top
        top, _ = cast(sc, np.array([x, 2.3, z]), unit("y", -1))
        assert top[0] == pytest.approx(2.3 - sy, abs=1e-5)
    assert {f["kind"] for c in CASES for f in apt(*c)[1]["furniture"]} == {"low", "table", "tall"}


@pytest.mark.parametrize("preset,seed", CASES)
def test_walls_block_straight_lines(preset, seed):
    # geodesic != euclidean: straight segments between points of different rooms (room corners inset 0.3 m) are
    # mostly blocked at 0.5 m height
    m, a, sc = apt(preset, seed)
    pts = [(i, p3([x, z], 0.5)) for i, r in enumerate(a["rooms"]) for x in (r["min"][0] + 0.3, r["max"][0] - 0.3)
           for z in (r["min"][1] + 0.3, r["max"][1] - 0.3)]
    blocked, pairs = 0, 0
    for i, p in pts:
        for j, q in pts:
            if i < j:
                hit, _ = cast(sc, p, (q - p) / np.linalg.norm(q - p))
                blocked, pairs = blocked + (hit[0] < np.linalg.norm(q - p)), pairs + 1
    assert blocked >= pairs / 2


@pytest.mark.parametrize("preset,seed", [("mini", 0), ("mini", 4), ("gibson", 2)])
def test_navigable_space_is_connected(preset, seed):
    # independent occupancy at 0.25 m (above max climb, below the lowest furniture): a point is inside a solid if
    # the first surface a +x ray meets faces away from it. Free space eroded by the agent radius must link every
    # doorway's room-side point into one piece.
    m, a, sc = apt(preset, seed)
    W, D = a["footprint"]["max"]
    cell = 0.05
    xs, zs = np.arange(cell / 2, W, cell), np.arange(cell / 2, D, cell)
    X, Z = np.meshgrid(xs, zs, indexing="ij")
    pts = np.stack([X, np.full_like(X, 0.25), Z], -1)
    hit, nrm = cast(sc, pts, unit("x"))
    solid = nrm[..., 0] > 0.5
    nav = ndimage.distance_transform_edt(~solid) * cell > R
    labels, _ = ndimage.label(nav)
    t = a["wall_thickness"]
    ids = set()
    for d in a["doors"]:
        for s in (-1, 1):
            p = np.array(d["center"]) + s * (t / 2 + 0.3) * door_dirs(d)[0][[0, 2]]
            ids.add(labels[int(p[0] / cell), int(p[1] / cell)])
    assert len(ids) == 1 and 0 not in ids
    assert nav.mean() > 0.3


@pytest.mark.parametrize("ext", [".glb", ".ply", ".obj"])
def test_export_load_round_trip(tmp_path, ext):
    m, a, _ = apt("mini", 2)
    path = S.export_scene(m, tmp_path / f"scene{ext}")
    back = S.load_scene_mesh(path)
    np.testing.assert_allclose(back.bounds, m.bounds, atol=1e-5)
    assert len(back.faces) == len(m.faces)
    if ext == ".glb":
        assert back.metadata["apartment"] == a


def test_z_up_file(tmp_path):
    m, _, _ = apt("mini", 3)
    zup = m.copy()
    zup.vertices = m.vertices[:, [0, 2, 1]] * [1, -1, 1]  # y-up (x, y, z) -> z-up (x, -z, y)
    assert zup.bounds[1][2] >= 2.5  # really z-up now
    path = S.export_scene(zup, tmp_path / "zup.ply")
    back = S.load_scene_mesh(path, up_axis="z")
    np.testing.assert_allclose(back.bounds, m.bounds, atol=1e-5)


def test_scene_is_flattened_with_transforms(tmp_path):
    box = trimesh.creation.box(extents=[1, 1, 1])
    sc = trimesh.Scene()
    sc.add_geometry(box, transform=trimesh.transformations.translation_matrix([10, 0, 0]))
    sc.add_geometry(box, transform=trimesh.transformations.translation_matrix([0, 5, 0]))
    (tmp_path / "two.glb").write_bytes(sc.export(file_type="glb"))
    back = S.load_scene_mesh(tmp_path / "two.glb", up_axis="y")
    assert len(back.faces) == 24
    np.testing.assert_allclose(back.bounds, [[-0.5, -0.5, -0.5], [10.5, 5.5, 0.5]], atol=1e-6)


def test_errors(tmp_path):
    with pytest.raises(KitError, match="does not exist"):
        S.load_scene_mesh(tmp_path / "nope.glb")
    for name in ("garbage.glb", "garbage.ply"):
        (tmp_path / name).write_bytes(b"this is not a mesh\n" * 10)
        with pytest.raises(KitError, match=name):
            S.load_scene_mesh(tmp_path / name)
    S.export_scene(apt("mini", 0)[0], tmp_path / "ok.glb")
    with pytest.raises(KitError, match="up_axis"):
        S.load_scene_mesh(tmp_path / "ok.glb", up_axis="x")
    pc = trimesh.PointCloud(np.random.default_rng(0).random((10, 3)))
    (tmp_path / "points.ply").write_bytes(pc.export(file_type="ply"))
    with pytest.raises(KitError, match="no triangles"):
        S.load_scene_mesh(tmp_path / "points.ply")
    with pytest.raises(KitError, match="extension"):
        S.export_scene(apt("mini", 0)[0], tmp_path / "scene.stl")
    with pytest.raises(KitError, match="preset"):
        S.generate_apartment(0, "castle")
    with pytest.raises(KitError, match="door_width"):
        S.generate_apartment(0, S.ApartmentSpec(door_width=(0.3, 0.4)))


def test_split_counts():
    assert S.split_counts(12) == [8, 2, 2]
    assert S.split_counts(3) == [1, 1, 1]
    assert S.split_counts(1) == [1, 0, 0]
    assert S.split_counts(5, (1, 0, 0)) == [5, 0, 0]
    with pytest.raises(KitError):
        S.split_counts(4, (1, -1, 0))


def test_write_scene_set_reproducible(tmp_path):
    man = S.write_scene_set(tmp_path / "a", "mini", count=4, seed=2)
    S.write_scene_set(tmp_path / "b", "mini", count=4, seed=2)
    assert json.loads((tmp_path / "a" / "manifest.json").read_text()) == man
    assert [s["split"] for s in man["scenes"]] == ["train", "train", "val", "test"]
    assert [s["seed"] for s in man["scenes"]] == [2000, 2001, 2002, 2003]
    assert man["spec"] == json.loads(json.dumps(S.get_spec(man["spec"]).__dict__))
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*") if p.is_file())
    assert len(files) == 9  # 4 meshes, 4 layouts, manifest
    for f in files:
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes()
    s = man["scenes"][2]
    assert s["file"] == "val/mini_002.glb"
    back = S.load_scene_mesh(tmp_path / "a" / s["file"])
    np.testing.assert_allclose(back.vertices, S.generate_apartment(s["seed"], "mini").vertices, atol=1e-5)
    assert json.loads((tmp_path / "a" / s["layout"]).read_text())["seed"] == 2002


def _z_up(mesh):
    zup = mesh.copy()
    zup.vertices = mesh.vertices[:, [0, 2, 1]] * [1, -1, 1]  # y-up (x, y, z) -> z-up (x, -z, y)
    return zup


@pytest.mark.parametrize("seed", [0, 3, 7])
def test_up_axis_is_detected_for_y_up_and_z_up_meshes(tmp_path, seed):
    m, _, _ = apt("mini", seed)
    plain = trimesh.Trimesh(m.vertices, m.faces, process=False)  # no apartment layout: detection decides
    y = S.load_scene_mesh(S.export_scene(plain, tmp_path / "y.ply"))
    z = S.load_scene_mesh(S.export_scene(_z_up(m), tmp_path / "z.ply"))
    assert (y.metadata["up_axis"], z.metadata["up_axis"]) == ("y", "z")
    np.testing.assert_allclose(z.bounds, m.bounds, atol=1e-5)
    np.testing.assert_allclose(y.bounds, m.bounds, atol=1e-5)


def test_an_undecidable_up_axis_names_the_setting_and_what_it_saw(tmp_path):
    cube = trimesh.creation.box(extents=[3, 3, 3])
    path = S.export_scene(cube, tmp_path / "cube.ply")
    with pytest.raises(KitError, match=r"cannot tell the up axis.*extent y 3.00 m vs z 3.00 m.*sim.up_axis=y"):
        S.load_scene_mesh(path)
    assert S.load_scene_mesh(path, up_axis="y").metadata["up_axis"] == "y"


def test_a_folder_of_meshes_becomes_a_scene_set(tmp_path):
    for split, seed in (("train", 0), ("train", 1), ("val", 2)):
        S.export_scene(_z_up(apt("mini", seed)[0]), tmp_path / "set" / split / f"s{seed}.glb")
    man = S.scene_set_from_folder(tmp_path / "set")
    assert [(e["file"], e["split"]) for e in man["scenes"]] == [("train/s0.glb", "train"), ("train/s1.glb", "train"),
                                                              ("val/s2.glb", "val")]
    assert json.loads((tmp_path / "set" / "manifest.json").read_text()) == man
    one = S.scene_set_from_folder(tmp_path / "set", split="val")
    assert {e["split"] for e in one["scenes"]} == {"val"}
    (tmp_path / "flat").mkdir()
    S.export_scene(apt("mini", 0)[0], tmp_path / "flat" / "a.glb")
    with pytest.raises(KitError, match=r"a.glb is in no train/, val/ or test/ sub-folder.*--split val"):
        S.scene_set_from_folder(tmp_path / "flat")
    (tmp_path / "none").mkdir()
    with pytest.raises(KitError, match="no manifest.json and no meshes"):
        S.scene_set_from_folder(tmp_path / "none")


def test_a_cue_with_nothing_measured_decides_nothing():
    assert S._decisive({"y": 0.0, "z": 0.0}, smaller=False) is None  # no level surface on either axis
    assert S._decisive({"y": 2.5, "z": 8.0}, smaller=True) == "y" and S._decisive({"y": 3.0, "z": 3.1}, True) is None
