"""Navigability from meshes and geodesic distance against exact shortest paths."""

import math

import numpy as np
import pytest
from geometry import exact_shortest_path, mask_from_rects, room_mesh

from replicate.errors import KitError
from replicate.sim.navgrid import NavGrid, path_length

LAYOUTS = [  # (width, depth, obstacles, start, goal)
    (10, 6, [(2.0, 1.0, 3.0, 6.0), (5.0, 0.0, 6.0, 5.0)], (0.5, 0.5), (9.5, 0.5)),  # two staggered walls
    (8, 8, [(2.0, 2.0, 6.0, 6.0)], (1.0, 4.0), (7.0, 4.3)),  # around a block
    (8, 8, [(0.0, 3.0, 6.0, 3.5)], (1.0, 1.0), (1.0, 6.0)),  # a wall with one open end
    (8, 8, [(0.0, 3.0, 6.0, 3.5)], (3.0, 0.2), (0.3, 7.7)),
    (8, 8, [(1, 0, 2, 7), (3, 1, 4, 8), (5, 0, 6, 7)], (0.5, 7.0), (7.5, 7.0)),  # zig-zag, 6 corners
    (8, 8, [(1, 0, 2, 7)], (0.5, 7.0), (0.7, 7.0)),  # in plain view
    (8, 8, [], (0.3, 0.4), (7.7, 7.1)),  # open floor: the straight line
]


def p3(xz):
    return np.array([xz[0], 0.0, xz[1]])


@pytest.mark.parametrize("width,depth,rects,start,goal", LAYOUTS)
def test_geodesic_within_one_percent_of_exact(width, depth, rects, start, goal):
    grid = NavGrid.from_mask(mask_from_rects(width, depth, rects))
    exact = exact_shortest_path(start, goal, rects, domain=(0, 0, width, depth))
    d = grid.distance_field(p3(goal)).distance(p3(start))
    assert abs(d - exact) <= 0.01 * exact + 0.01, (d, exact)


def test_geodesic_is_symmetric_and_differs_from_euclid():
    w, dpt, rects, s, g = LAYOUTS[0]
    grid = NavGrid.from_mask(mask_from_rects(w, dpt, rects))
    a = grid.geodesic_distance(p3(s), p3(g))
    b = grid.geodesic_distance(p3(g), p3(s))
    assert abs(a - b) < 0.01 * a
    assert a > 1.3 * math.dist(s, g)


def test_shortest_path_is_feasible_and_taut():
    w, dpt, rects, s, g = LAYOUTS[1]
    grid = NavGrid.from_mask(mask_from_rects(w, dpt, rects))
    path = grid.distance_field(p3(g)).path(p3(s))
    exact = exact_shortest_path(s, g, rects, domain=(0, 0, w, dpt))
    assert np.allclose(path[0], p3(s)) and np.allclose(path[-1], p3(g))
    assert all(grid.segment_clear(a, b) for a, b in zip(path[:-1], path[1:]))
    assert exact - 1e-6 <= path_length(path) <= 1.01 * exact + 0.01


def test_unreachable_goal_is_inf_and_islands_have_radius():
    mask = mask_from_rects(8, 4, [(3.9, 0.0, 4.1, 4.0)])  # a wall splits the floor in two 3.9 x 4 halves
    grid = NavGrid.from_mask(mask)
    assert grid.islands.max() == 2
    assert math.isinf(grid.geodesic_distance(p3((1, 1)), p3((7, 1))))
    # island radius: max distance from the centroid (1.95, 2.0) to a cell centre (0.025, 0.025)
    expected = math.hypot(1.95 - 0.025, 2.0 - 0.025)
    assert np.allclose(grid.island_radius[1:], expected, atol=1e-6)


def test_room_mesh_is_eroded_by_ceil_radius_over_cell():
    # 4 x 4 m room, a 1 x 1 x 0.4 m box the agent cannot climb, and a 0.1 m high mat it can
    mesh = room_mesh(4, 4, extra=[((1.5, 0, 1.5), (2.5, 0.4, 2.5)), ((0.5, 0, 3.0), (1.0, 0.1, 3.5))])
    grid = NavGrid.from_mesh(mesh, agent_radius=0.18, cell=0.05)
    erosion = 0.20  # ceil(0.18 / 0.05) cells = 0.20 m (docs/simulator.md §6)
    expected = (4 - 2 * erosion) ** 2 - (1 + 2 * erosion) ** 2
    assert grid.navigable_area == pytest.approx(expected, abs=0.1)
    cols = np.nonzero(grid.navigable.any(0))[0]
    assert grid.origin[0] + cols[0] * 0.05 == pytest.approx(erosion, abs=0.026)
    assert grid.origin[0] + (cols[-1] + 1) * 0.05 == pytest.approx(4 - erosion, abs=0.026)
    nav = grid.is_navigable(np.array([[2.0, 0, 2.0], [0.75, 0, 3.25], [0.3, 0, 2.0], [0.1, 0, 2.0], [1.3, 0, 2.0]]))
    assert nav.tolist() == [False, True, True, False, False]


def test_space_under_a_table_top_is_blocked_but_high_shelf_is_not():
    table = ((1.0, 0.7, 1.0), (2.0, 0.75, 2.0))  # a floating slab 0.7-0.75 m: inside the 0.88 m body
    shelf = ((2.5, 1.5, 2.5), (3.5, 1.6, 3.5))  # above the agent's head
    grid = NavGrid.from_mesh(room_mesh(4, 4, extra=[table, shelf]))
    assert not grid.is_navigable(np.array([1.5, 0, 1.5]))
    assert grid.is_navigable(np.array([3.0, 0, 3.0]))


def test_mesh_without_floor_is_a_clear_error():
    import trimesh
    plate = trimesh.Trimesh(vertices=[[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], faces=[[0, 1, 2], [0, 2, 3]])
    with pytest.raises(KitError, match="floor"):  # a vertical plate: a z-up mesh loaded as y-up looks like this
        NavGrid.from_mesh(plate)


def test_room_too_small_for_the_agent_is_a_clear_error():
    with pytest.raises(KitError, match="no navigable area"):
        NavGrid.from_mesh(room_mesh(0.3, 0.3))


def test_sample_navigable_is_uniform_over_area():
    grid = NavGrid.from_mask(mask_from_rects(4, 2, []))
    pts = grid.sample_navigable(np.random.default_rng(0), 20000)
    assert grid.is_navigable(pts).all()
    assert np.mean(pts[:, 0] < 1.0) == pytest.approx(0.25, abs=0.015)  # a quarter of the area


def test_goal_field_disk_cache_round_trips_exactly(tmp_path, monkeypatch):
    """sim.goal_field_cache: the first call computes and writes the field, the next reads it back bit for bit
    (no FMM run); a damaged entry is computed again; a grid without a cache key never touches the disk."""
    import replicate.sim.navgrid as navgrid

    monkeypatch.setenv("REPLICATE_CACHE", str(tmp_path))
    w, dpt, rects, s, g = LAYOUTS[0]
    grid = NavGrid.from_mask(mask_from_rects(w, dpt, rects))
    fresh = grid.distance_field(p3(g), 2)
    assert grid.distance_field(p3(g), 2, cache=True).field is not None and not (tmp_path / "fields").exists()
    grid.cache_key = "k1"
    first = grid.distance_field(p3(g), 2, cache=True)
    path = grid.field_path(p3(g), 2)
    assert path.is_file() and path.parent == tmp_path / "fields" / "k1"
    np.testing.assert_array_equal(first.field, fresh.field)

    def no_fmm(*a, **k):
        raise AssertionError("the cached field should have been read")

    monkeypatch.setattr(navgrid.skfmm, "distance", no_fmm)
    again = grid.distance_field(p3(g), 2, cache=True)
    np.testing.assert_array_equal(again.field, fresh.field)
    assert again.distance(p3(s)) == fresh.distance(p3(s)) and again.island == fresh.island
    assert grid.field_path(p3(g), 1) != path  # the upsampling is part of the key
    monkeypatch.undo()
    monkeypatch.setenv("REPLICATE_CACHE", str(tmp_path))
    path.write_bytes(b"not an npy")
    repaired = grid.distance_field(p3(g), 2, cache=True)
    np.testing.assert_array_equal(repaired.field, fresh.field)
    assert np.load(path).shape == fresh.field.shape  # rewritten


def test_unreachable_goal_field_is_cached_as_unreachable(tmp_path, monkeypatch):
    monkeypatch.setenv("REPLICATE_CACHE", str(tmp_path))
    grid = NavGrid.from_mask(mask_from_rects(8, 4, [(3.9, 0.0, 4.1, 4.0)]), name="split")
    grid.cache_key = "k2"
    goal = p3((4.0, 2.0))  # inside the wall: on no island
    grid.distance_field(goal, 2, cache=True)
    import replicate.sim.navgrid as navgrid

    monkeypatch.setattr(navgrid.DistanceField, "save", lambda *a: pytest.fail("the entry should be read"))
    cached = grid.distance_field(goal, 2, cache=True)  # a damaged or mismatched entry would be written again
    assert cached.island == 0 and math.isinf(cached.distance(p3((1, 1))))
