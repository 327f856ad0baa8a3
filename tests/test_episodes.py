"""Episode generator (docs/simulator.md §5) checked against independent geometry, and the habitat json.gz format."""

import gzip
import json
import math

import numpy as np
import pytest
from geometry import exact_shortest_path, mask_from_rects
from scipy import stats
from scipy.spatial.transform import Rotation

from replicate.config import GeneratorConfig
from replicate.errors import KitError
from replicate.sim.navgrid import NavGrid
from replicate.sim.scenes import resolve_scene
from replicate.task.episodes import Episode, generate_episodes, load_episodes, save_episodes


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    monkeypatch.setenv("REPLICATE_CACHE", str(tmp_path / "cache"))


def xz(p):
    return (float(p[0]), float(p[2]))


def p_keep(ratio):
    """docs/simulator.md §5: a source with ratio < 1.1 is kept with probability 20 (ratio - 0.98)^2."""
    return min(1.0, 20.0 * (ratio - 0.98) ** 2) if ratio < 1.1 else 1.0


def nb_consistent(successes: int, trials: int, p: float, alpha: float = 1e-4) -> bool:
    """Is `trials` (stopped at the `successes`-th success) consistent with Bernoulli(p) trials? Failures ~ NB."""
    f = trials - successes
    return stats.nbinom.cdf(f, successes, p) > alpha and stats.nbinom.sf(f - 1, successes, p) > alpha


# ---------------------------------------------------------------------------------------------- the §5 rules
# 8 x 4 m: room A (x < 4) with a pillar; a 0.4 m wall; room C (x > 4.4, L-shaped); closet B (x > 6, z < 1),
# closed off by walls, 2 x 1 m, so its island radius is ~1.1 m < 1.5 m.
W, D = 8.0, 4.0
RECTS = [(4.0, 0.0, 4.4, 4.0), (1.4, 1.2, 2.6, 2.8), (5.6, 0.0, 6.0, 1.4), (6.0, 1.0, 8.0, 1.4)]


def region(p):
    x, z = xz(p)
    if x < 4.0:
        return "A"
    return "B" if (x > 6.0 and z < 1.0) else "C"


def free(p):
    x, z = xz(p)
    return 0 < x < W and 0 < z < D and not any(x0 <= x <= x1 and z0 <= z <= z1 for x0, z0, x1, z1 in RECTS)


@pytest.fixture(scope="module")
def rooms():
    return NavGrid.from_mask(mask_from_rects(W, D, RECTS), cell=0.05)


@pytest.fixture(scope="module")
def rooms_episodes(rooms):
    return generate_episodes(rooms, "rooms", 50, np.random.default_rng(3))  # default (habitat) generator config


def test_generated_episodes_obey_the_rules(rooms, rooms_episodes):
    eps = rooms_episodes
    assert len(eps) == 50
    assert len({e.episode_id for e in eps}) == 50
    regions = []
    for e in eps:
        s, g = np.array(e.start_position), np.array(e.goal_position)
        assert e.scene_id == "rooms"
        assert free(s) and free(g)  # navigable
        assert region(s) == region(g) != "B"  # same island, and never the small closet
        regions.append(region(s))
        assert abs(s[1] - g[1]) <= 0.5
        exact = exact_shortest_path(xz(s), xz(g), RECTS, domain=(0, 0, W, D))
        assert abs(e.geodesic_distance - exact) <= 0.01 * exact + 0.02, (e, exact)
        assert e.geodesic_distance == pytest.approx(rooms.geodesic_distance(s, g), rel=1e-9)
        assert 1.0 <= e.geodesic_distance <= 30.0
        assert e.goal_radius == 0.2
        q = e.start_rotation  # [0, sin(t/2), 0, cos(t/2)], t in [0, 2 pi) so sin(t/2) >= 0
        assert q[0] == 0.0 and q[2] == 0.0 and q[1] >= 0.0
        assert q[1] ** 2 + q[3] ** 2 == pytest.approx(1.0)
    assert set(regions) == {"A", "C"}  # both big islands are used


def test_island_radius_of_the_layout(rooms):
    """The closet's island radius (max centroid-to-point distance) is below 1.5, the two rooms' above it."""
    for p, expect_small in (((7.0, 0.0, 0.5), True), ((1.0, 0.0, 1.0), False), ((5.0, 0.0, 3.0), False)):
        r = float(rooms.radius_of_island(np.array(p)))
        assert (r < 1.5) == expect_small, (p, r)
    assert float(rooms.radius_of_island(np.array([7.0, 0.0, 0.5]))) == pytest.approx(math.hypot(0.975, 0.475),
                                                                                      abs=0.01)


def test_island_radius_limit_is_what_keeps_the_closet_out(rooms):
    cfg = GeneratorConfig(island_radius_limit=0.5, closest_dist_limit=0.3, geodesic_to_euclid_min_ratio=0.0)
    eps = generate_episodes(rooms, "rooms", 80, np.random.default_rng(0), cfg)
    regs = [region(e.start_position) for e in eps]
    assert all(region(e.goal_position) == r for e, r in zip(eps, regs))
    assert "B" in regs  # allowed now: ~1/13 of the navigable area


def test_configured_distance_limits(rooms):
    cfg = GeneratorConfig(closest_dist_limit=2.0, furthest_dist_limit=3.0, geodesic_to_euclid_min_ratio=0.0)
    eps = generate_episodes(rooms, "rooms", 30, np.random.default_rng(1), cfg)
    for e in eps:
        assert 2.0 <= e.geodesic_distance <= 3.0
        exact = exact_shortest_path(xz(e.start_position), xz(e.goal_position), RECTS, domain=(0, 0, W, D))
        assert 2.0 - 0.05 <= exact <= 3.0 + 0.05


def test_same_floor_rule():
    """Three 2 m bands at y = 0, 0.4, 0.8 of one connected island: |dy| = 0.4 is allowed, 0.8 never."""
    cell = 0.1
    nav = np.ones((30, 60), bool)
    heights = np.zeros((30, 60), np.float32)
    heights[:, 20:40], heights[:, 40:] = 0.4, 0.8
    grid = NavGrid(nav, heights, (0.0, 0.0), cell)
    cfg = GeneratorConfig(geodesic_to_euclid_min_ratio=0.0)
    eps = generate_episodes(grid, "bands", 60, np.random.default_rng(2), cfg)
    dys = []
    for e in eps:
        for p in (e.start_position, e.goal_position):
            assert p[1] == pytest.approx(0.4 * math.floor(p[0] / 2.0), abs=1e-6)  # on its band's floor
        dys.append(abs(e.start_position[1] - e.goal_position[1]))
    assert max(dys) <= 0.5 + 1e-6
    assert any(abs(d - 0.4) < 1e-6 for d in dys)  # neighbouring bands do pair up


def test_determinism(rooms):
    a = generate_episodes(rooms, "rooms", 8, np.random.default_rng(11))
    b = generate_episodes(rooms, "rooms", 8, np.random.default_rng(11))
    c = generate_episodes(rooms, "rooms", 8, np.random.default_rng(12))
    assert [e.to_habitat() for e in a] == [e.to_habitat() for e in b]
    assert [e.start_position for e in a] != [e.start_position for e in c]


def test_id_offset(rooms):
    eps = generate_episodes(rooms, "rooms", 3, np.random.default_rng(0), id_offset=100)
    assert [e.episode_id for e in eps] == ["100", "101", "102"]


def test_too_small_scene_is_a_kit_error():
    grid = NavGrid.from_mask(mask_from_rects(1.0, 1.0, [], cell=0.1), cell=0.1)  # island radius ~0.64 m
    with pytest.raises(KitError, match="tiny"):
        generate_episodes(grid, "tiny", 2, np.random.default_rng(0), GeneratorConfig(max_targets=50))


# ---------------------------------------------------------------------------------------------- the ratio rule
class _StubField:
    """A distance field whose geodesic is exactly `factor` x the 3-D Euclidean distance; counts the sources."""

    def __init__(self, grid, goal):
        self.grid, self.goal = grid, np.asarray(goal, float)

    def distance(self, p):
        self.grid.tries += 1
        return self.grid.factor * float(np.linalg.norm(np.asarray(p, float) - self.goal))


class StubGrid(NavGrid):
    factor, tries, targets = 1.0, 0, 0

    def distance_field(self, goal, upsample=2):
        self.targets += 1
        return _StubField(self, goal)


def stub_run(factor, count, legacy, seed=0):
    grid = StubGrid.from_mask(mask_from_rects(4.0, 4.0, [], cell=0.1), cell=0.1)
    grid.factor = factor
    cfg = GeneratorConfig(closest_dist_limit=0.0, furthest_dist_limit=100.0, legacy_retry_bug=legacy)
    eps = generate_episodes(grid, "stub", count, np.random.default_rng(seed), cfg)
    return grid, eps


def test_near_straight_sources_kept_with_probability_0008():
    """ratio = 1 exactly: each source is kept with probability 20 (1 - 0.98)^2 = 0.008."""
    grid, eps = stub_run(1.0, 100, legacy=False)
    p = 20 * (1.0 - 0.98) ** 2
    assert p == pytest.approx(0.008)
    assert nb_consistent(len(eps), grid.tries, p), (len(eps), grid.tries)
    assert not nb_consistent(len(eps), grid.tries, 0.012) and not nb_consistent(len(eps), grid.tries, 0.005)
    q = 1 - (1 - p) ** 10  # fixed loop: a target succeeds if any of its 10 retries does
    assert nb_consistent(len(eps), grid.targets, q), (len(eps), grid.targets)
    assert grid.tries <= 10 * grid.targets


@pytest.mark.parametrize("factor", [1.05, 1.09])
def test_retry_bug_changes_the_per_target_rate(factor):
    p = p_keep(factor)
    assert p == pytest.approx(20 * (factor - 0.98) ** 2)
    fixed, e_fixed = stub_run(factor, 60, legacy=False)
    legacy, e_legacy = stub_run(factor, 60, legacy=True)
    q_fixed, q_legacy = 1 - (1 - p) ** 10, p
    assert nb_consistent(60, fixed.targets, q_fixed), (fixed.targets, q_fixed)
    assert nb_consistent(60, legacy.targets, q_legacy), (legacy.targets, q_legacy)
    assert not nb_consistent(60, legacy.targets, q_fixed)
    assert legacy.tries == 10 * legacy.targets  # no break: every target uses all 10 retries
    assert fixed.tries < 10 * fixed.targets  # break at the first compatible source


def test_ratio_at_or_above_limit_always_kept_and_yaw_uniform():
    grid, eps = stub_run(1.2, 300, legacy=False)
    assert grid.tries == grid.targets == 300  # every first source is kept
    yaws = []
    for e in eps:
        x, y, z, w = e.start_rotation
        assert x == 0.0 and z == 0.0 and y >= 0 and y * y + w * w == pytest.approx(1.0)
        theta = 2.0 * math.atan2(y, w)
        assert 0.0 <= theta < 2 * math.pi
        # the kit's start_yaw is the heading of the quaternion's rotated forward axis (0, 0, -1)
        f = Rotation.from_quat(e.start_rotation).apply([0.0, 0.0, -1.0])
        assert math.cos(e.start_yaw - math.atan2(-f[0], -f[2])) == pytest.approx(1.0)
        assert math.cos(e.start_yaw - theta) == pytest.approx(1.0)
        yaws.append(theta)
    assert stats.kstest(np.array(yaws) / (2 * math.pi), "uniform").pvalue > 1e-3


class CountingGrid(NavGrid):
    """The real FMM geodesic; records the ratio of every source that passes the distance limits."""
    ratios: list

    def distance_field(self, goal, upsample=2):
        f = super().distance_field(goal, upsample)
        inner, goal = f.distance, np.asarray(goal, float)

        def distance(p):
            d = inner(p)
            if 1.0 <= d <= 30.0:
                self.ratios.append(d / float(np.linalg.norm(np.asarray(p) - goal)))
            return d

        f.distance = distance
        return f


def test_open_floor_keeps_near_straight_sources_at_0008():
    """Open floor: geodesic = Euclidean, so every kept source passed the 0.008 coin (the FMM's ~0.1 % overestimate
    of the ratio raises it a little: 20 (1.001 - 0.98)^2 = 0.0088)."""
    grid = CountingGrid.from_mask(mask_from_rects(3.0, 3.0, [], cell=0.1), cell=0.1)
    grid.ratios = []
    eps = generate_episodes(grid, "open", 40, np.random.default_rng(4))
    tries = len(grid.ratios)
    assert nb_consistent(len(eps), tries, 0.008) or nb_consistent(len(eps), tries, 0.0095), (len(eps), tries)
    assert not nb_consistent(len(eps), tries, 0.02)
    assert nb_consistent(len(eps), tries, float(np.mean([p_keep(r) for r in grid.ratios])))
    for e in eps:  # all episodes are near-straight by exact geometry
        s, g = np.array(e.start_position), np.array(e.goal_position)
        assert e.geodesic_distance / np.linalg.norm(s - g) < 1.02


def test_obstacle_floor_ratio_distribution_vs_uniform_pairs():
    """Floor with a pillar, legacy loop (each target's last source decides, so the kept pairs are uniform pairs
    weighted by the keep probability): the kept fraction of near-straight pairs follows from exact geometry."""
    rects = [(1.2, 1.2, 2.8, 2.8)]
    mask = mask_from_rects(4.0, 4.0, rects, cell=0.1)
    rng = np.random.default_rng(5)
    cells = np.argwhere(mask)
    n = 2000

    def sample():
        rc = cells[rng.integers(len(cells), size=n)]
        return np.stack([(rc[:, 1] + rng.random(n)) * 0.1, (rc[:, 0] + rng.random(n)) * 0.1], 1)

    a, b = sample(), sample()
    d = np.array([exact_shortest_path(p, q, rects, (0, 0, 4, 4)) for p, q in zip(a, b)])
    r = d / np.linalg.norm(a - b, axis=1)
    w = np.array([p_keep(x) for x in r]) * ((d >= 1.0) & (d <= 30.0))
    uniform_straight = float(np.mean(r[d >= 1.0] < 1.1))
    predicted = float((w * (r < 1.1)).sum() / w.sum())  # ~0.15, vs ~0.8 among uniform pairs
    assert uniform_straight > 0.6 and predicted < 0.25

    grid = NavGrid.from_mask(mask, cell=0.1)
    eps = generate_episodes(grid, "pillar", 80, np.random.default_rng(6), GeneratorConfig(legacy_retry_bug=True))
    ratios = []
    for e in eps:
        s, g = xz(e.start_position), xz(e.goal_position)
        ratios.append(exact_shortest_path(s, g, rects, (0, 0, 4, 4)) / math.dist(s, g))
    observed = float(np.mean(np.array(ratios) < 1.1))
    sigma = math.sqrt(predicted * (1 - predicted) / len(eps))
    # the grid's FMM overestimates near-straight ratios by ~0.1-0.3 %, which the steep keep probability turns into
    # ~+0.05 more kept near-straight pairs at this cell size; allow that on the upper side
    assert predicted - 4 * sigma <= observed <= predicted + 4 * sigma + 0.08, (observed, predicted)
    open_grid = NavGrid.from_mask(mask_from_rects(4.0, 4.0, [], cell=0.1), cell=0.1)
    open_eps = generate_episodes(open_grid, "open", 10, np.random.default_rng(6))
    open_r = [e.geodesic_distance / math.dist(xz(e.start_position), xz(e.goal_position)) for e in open_eps]
    assert max(open_r) < 1.1 and observed < 0.5  # open floor: all near-straight; pillar: mostly detours


# ---------------------------------------------------------------------------------------------- json.gz format
def test_save_load_round_trip(tmp_path, rooms_episodes):
    eps = rooms_episodes[:10]
    eps[3] = Episode("custom", "data/scene_datasets/x.glb", [0.1, 0.2, 0.3], [0.0, 0.5, 0.0, math.sqrt(0.75)],
                     [1.0, 2.0, 3.0], 4.5, goal_radius=0.36)
    path = save_episodes(tmp_path / "split" / "val.json.gz", eps)
    raw = path.read_bytes()
    assert raw[:2] == b"\x1f\x8b"  # gzip
    obj = json.loads(gzip.decompress(raw))
    rec = obj["episodes"][0]
    assert set(rec) == {"episode_id", "scene_id", "start_position", "start_rotation", "info", "goals",
                        "shortest_paths", "start_room"}
    assert rec["info"] == {"geodesic_distance": eps[0].geodesic_distance}
    assert rec["goals"] == [{"position": eps[0].goal_position, "radius": 0.2}]
    assert rec["shortest_paths"] is None and rec["start_room"] is None
    back = load_episodes(path)
    assert back == eps
    assert back[3].goal_radius == 0.36
    assert save_episodes(tmp_path / "again.json.gz", eps).read_bytes() == raw  # deterministic bytes


HABITAT_RECORD = {  # the shape of a pointnav_gibson_v2 record
    "episode_id": "2", "scene_id": "data/scene_datasets/gibson/Cantwell.glb",
    "start_position": [-2.041, 0.163, 4.783], "start_rotation": [0, 0.97003, 0, -0.24298],
    "info": {"geodesic_distance": 6.5711, "difficulty": "medium"},
    "goals": [{"position": [1.372, 0.163, 0.495], "radius": None}],
    "shortest_paths": None, "start_room": None,
}


def write_gz(path, obj):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(gzip.compress(json.dumps(obj).encode()))
    return path


def test_habitat_record_loads(tmp_path):
    rec2 = dict(HABITAT_RECORD, episode_id=7, goals=[{"position": [0.0, 0.0, 0.0], "radius": 0.2}])
    (e, e2), = [load_episodes(write_gz(tmp_path / "h.json.gz", {"episodes": [HABITAT_RECORD, rec2]}))]
    assert e.episode_id == "2" and e2.episode_id == "7"
    assert e.scene_id == "data/scene_datasets/gibson/Cantwell.glb"
    assert e.start_position == [-2.041, 0.163, 4.783] and e.goal_position == [1.372, 0.163, 0.495]
    assert e.geodesic_distance == 6.5711
    assert e.goal_radius == 0.2  # radius null -> habitat's 0.2
    f = Rotation.from_quat(HABITAT_RECORD["start_rotation"]).apply([0.0, 0.0, -1.0])
    assert math.cos(e.start_yaw - math.atan2(-f[0], -f[2])) == pytest.approx(1.0)
    # a plain (not gzipped) json file loads too
    (tmp_path / "plain.json").write_text(json.dumps({"episodes": [HABITAT_RECORD]}))
    assert load_episodes(tmp_path / "plain.json") == [e]


def test_split_folder_with_content(tmp_path):
    split = tmp_path / "val"
    write_gz(split / "val.json.gz", {"episodes": []})  # habitat's top-level file of a per-scene split
    write_gz(split / "content" / "B.json.gz", {"episodes": [dict(HABITAT_RECORD, episode_id="b", scene_id="B.glb")]})
    write_gz(split / "content" / "A.json.gz",
             {"episodes": [dict(HABITAT_RECORD, episode_id=f"a{i}", scene_id="A.glb") for i in range(3)]})
    eps = load_episodes(split)
    assert sorted(e.episode_id for e in eps) == ["a0", "a1", "a2", "b"]
    assert {e.scene_id for e in eps} == {"A.glb", "B.glb"}
    (tmp_path / "empty").mkdir()
    with pytest.raises(KitError, match="empty"):
        load_episodes(tmp_path / "empty")


def _corrupt_gzip():
    good = gzip.compress(json.dumps({"episodes": [HABITAT_RECORD] * 5}).encode())
    return good[:12] + bytes(b ^ 0x5A for b in good[12:40]) + good[40:]


@pytest.mark.parametrize("name,data", [
    ("garbage.json.gz", bytes(range(256)) * 3),
    ("text.json.gz", b"this is not json"),
    ("truncated.json.gz", gzip.compress(json.dumps({"episodes": [HABITAT_RECORD]}).encode())[:-10]),
    ("corrupt.json.gz", _corrupt_gzip()),
    ("binary_in_gzip.json.gz", gzip.compress(bytes(range(128, 256)))),
    ("noepisodes.json.gz", gzip.compress(b'{"data": []}')),
    ("episodes_not_list.json.gz", gzip.compress(b'{"episodes": {"a": 1}}')),
    ("toplist.json.gz", gzip.compress(b"[1, 2, 3]")),
    ("empty.json.gz", b""),
], ids=lambda v: v if isinstance(v, str) else "")  # by file name: gzip bytes hold a time stamp (xdist compares ids)
def test_unreadable_files_are_kit_errors_naming_the_file(tmp_path, name, data):
    p = tmp_path / name
    p.write_bytes(data)
    with pytest.raises(KitError) as e:
        load_episodes(p)
    assert name in str(e.value)


DROP = object()  # the key is left out


@pytest.mark.parametrize("change", [
    {"goals": []},
    {"goals": None},
    {"goals": ["x"]},
    {"start_position": [0.0, 1.0]},
    {"start_position": ["a", 0, 0]},
    {"start_rotation": [0, 0, 1]},
    {"info": "not a dict"},
    {"info": {"geodesic_distance": "far"}},
    {"start_position": DROP},
    {"episode_id": DROP},
])
def test_malformed_episode_is_a_kit_error(tmp_path, change):
    rec = {k: v for k, v in dict(HABITAT_RECORD, **change).items() if v is not DROP}
    p = write_gz(tmp_path / "bad.json.gz", {"episodes": [HABITAT_RECORD, rec]})
    with pytest.raises(KitError) as e:
        load_episodes(p)
    assert "bad.json.gz" in str(e.value) and "#1" in str(e.value)


def test_missing_file_is_a_kit_error(tmp_path):
    with pytest.raises(KitError, match="nothere.json.gz"):
        load_episodes(tmp_path / "nothere.json.gz")


# ---------------------------------------------------------------------------------------------- resolve_scene
def test_resolve_scene(tmp_path):
    root = tmp_path / "scenes"
    (root / "train").mkdir(parents=True)
    mesh = root / "train" / "Cantwell.glb"
    mesh.write_bytes(b"glTF")
    assert resolve_scene("data/scene_datasets/gibson/Cantwell.glb", root) == mesh  # by file name, anywhere
    assert resolve_scene("train/Cantwell.glb", root) == mesh  # relative to scenes_dir
    assert resolve_scene(str(mesh), None) == mesh  # an existing path as given
    with pytest.raises(KitError) as e:
        resolve_scene("data/scene_datasets/gibson/Nowhere.glb", root)
    assert "Nowhere.glb" in str(e.value)
    with pytest.raises(KitError):
        resolve_scene("Cantwell.glb", tmp_path / "no_such_dir")
    with pytest.raises(KitError):
        resolve_scene("Cantwell.glb", None)


def test_generation_fills_the_goal_field_cache_with_the_kept_targets_only(rooms, tmp_path, monkeypatch):
    """field_cache=True writes the field of each kept episode's target (not of rejected targets), exactly as the
    env would compute it from the saved goal position; the episodes are the same as without the cache."""
    import copy

    monkeypatch.setenv("REPLICATE_CACHE", str(tmp_path))
    grid = copy.copy(rooms)
    grid.cache_key = "rooms-key"
    calls = []
    compute = grid.distance_field
    grid.distance_field = lambda *a, **k: calls.append(1) or compute(*a, **k)
    eps = generate_episodes(grid, "rooms", 6, np.random.default_rng(5), field_cache=True)
    assert len(calls) > 6  # some targets were rejected: their fields must not be cached
    assert [e.to_habitat() for e in eps] == [e.to_habitat() for e in
                                             generate_episodes(rooms, "rooms", 6, np.random.default_rng(5))]
    files = sorted((tmp_path / "fields" / "rooms-key").iterdir())
    goals = {tuple(e.goal_position) for e in eps}
    assert len(files) == len(goals) == 6
    for e in eps:
        path = grid.field_path(np.asarray(e.goal_position), 2)  # the float64 goal read back from the dataset
        np.testing.assert_array_equal(np.load(path), rooms.distance_field(np.asarray(e.goal_position)).field)


def test_a_subset_of_a_split_spans_its_scenes_round_robin():
    from replicate.task.episodes import Episode, spread_over_scenes

    eps = [Episode(str(i), scene, [0, 0, 0], [0, 0, 0, 1], [1, 0, 0], 1.0)
           for i, scene in enumerate(["a"] * 3 + ["b"] * 1 + ["c"] * 2)]
    got = [(e.scene_id, e.episode_id) for e in spread_over_scenes(eps, 5)]
    assert got == [("a", "0"), ("b", "3"), ("c", "4"), ("a", "1"), ("c", "5")]
    assert len(spread_over_scenes(eps, 100)) == 6


def test_episodes_for_a_folder_of_z_up_meshes_and_habitat_content_shards(tmp_path):
    """docs/scenes.md: a folder of z-up .glb files with no manifest.json gives episodes, and a habitat split folder
    (an empty top-level file, one content/ shard a scene, scenes named by dataset path) runs on them."""
    import dataclasses

    import trimesh

    from replicate.config import load_config
    from replicate.sim import scenes as S
    from replicate.sim.world import World
    from replicate.task.episodes import make_episodes, save_episodes

    for split, seed in (("train", 0), ("val", 1)):
        m = S.generate_apartment(seed, "mini")
        zup = trimesh.Trimesh(m.vertices[:, [0, 2, 1]] * [1, -1, 1], m.faces, process=False)
        S.export_scene(zup, tmp_path / "scenes" / split / f"apt{seed}.glb")
    cfg = load_config(None, ["episodes.per_scene={train: 3, val: 2, test: 0}",
                             "episodes.generator.furthest_dist_limit=3.0"])
    assert make_episodes(cfg, tmp_path / "scenes", tmp_path / "eps") == {"train": 3, "val": 2, "test": 0}
    assert (tmp_path / "scenes" / "manifest.json").is_file()
    val = load_episodes(tmp_path / "eps" / "val")
    habitat = tmp_path / "pointnav_mine" / "val"
    write_gz(habitat / "val.json.gz", {"episodes": []})
    save_episodes(habitat / "content" / "apt1.json.gz",
                  [dataclasses.replace(e, scene_id="data/scene_datasets/mine/apt1.glb") for e in val])
    eps = load_episodes(habitat)
    world = World(cfg.sim, tmp_path / "scenes")
    for e in eps:
        grid = world.get(e.scene_id).grid
        assert grid.navigable_at(e.start_position[0], e.start_position[2])
        assert grid.geodesic_distance(e.start_position, e.goal_position) == pytest.approx(e.geodesic_distance,
                                                                                            abs=1e-3)
