"""PointNav environments (docs/simulator.md §4): Gymnasium API, sensors, measures and reward, episode end, autoreset,
determinism, and the paper's two settings (docs/agent.md §1), with expectations computed independently here."""

import math
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from geometry import exact_shortest_path, room_mesh
from gymnasium.utils.env_checker import check_env
from scipy.spatial.transform import Rotation

from replicate.config import load_config
from replicate.errors import KitError
from replicate.sim import redwood as redwood_module
from replicate.sim.world import World
from replicate.task.env import PointNavEnv, VectorPointNavEnv
from replicate.task.episodes import Episode

REPO = Path(__file__).resolve().parents[1]
SMALL = ["sim.width=32", "sim.height=24"]
STOP, FORWARD, LEFT, RIGHT = 0, 1, 2, 3
SLACK, BONUS = -0.001, 2.5


@pytest.fixture(scope="module", autouse=True)
def _cache(tmp_path_factory):
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("REPLICATE_CACHE", str(tmp_path_factory.mktemp("cache")))
        mp.delenv("REPLICATE_REDWOOD_TABLE", raising=False)
        yield


@pytest.fixture(scope="module")
def world():
    """A closed 6 x 6 m room: navigable x, z in [0.2, 5.8] for the 0.18 m agent (eroded by 4 cells of 0.05 m)."""
    w = World(load_config(None, SMALL).sim)
    w.add_mesh("room", room_mesh(6.0, 6.0))
    return w


def quat(yaw):  # docs/simulator.md §5: [0, sin(t/2), 0, cos(t/2)] (x, y, z, w)
    return [0.0, math.sin(yaw / 2), 0.0, math.cos(yaw / 2)]


def episode(eid, start, yaw, goal):
    return Episode(str(eid), "room", [float(v) for v in start], quat(yaw), [float(v) for v in goal],
                   math.dist(start, goal))


def start_frame(ep, point):
    """docs/simulator.md §4.4: [-v_z, v_x] of R_start^-1 (point - p_start), with scipy's rotation of the quaternion."""
    v = Rotation.from_quat(ep.start_rotation).inv().apply(np.asarray(point, float) - np.asarray(ep.start_position))
    return np.array([-v[2], v[0]])


def forward_of(ep):
    """World forward (-z of the agent) at the episode start."""
    return Rotation.from_quat(ep.start_rotation).apply([0.0, 0.0, -1.0])


NEAR = episode("near", (3.0, 0.0, 3.0), 0.0, (3.0, 0.0, 2.7))  # goal 0.3 m straight ahead (yaw 0 faces -z)
EPS = [episode(1, (1.5, 0.0, 1.5), 1.0, (4.5, 0.0, 4.5)), episode(2, (4.5, 0.0, 1.5), 2.0, (1.5, 0.0, 4.5)),
       episode(3, (2.0, 0.0, 4.0), -1.0, (4.0, 0.0, 2.0)), episode(4, (3.0, 0.0, 3.0), 0.7, (5.0, 0.0, 1.0))]


def make(world, eps, overrides=(), path=None, **kw):
    return PointNavEnv(load_config(path, [*SMALL, *overrides]), eps, world=world, **kw)


def ahead(dist, yaw=0.4, start=(3.0, 0.0, 3.0)):
    f = np.array([-math.sin(yaw), 0.0, -math.cos(yaw)])
    return episode(f"ahead{dist}", start, yaw, np.asarray(start) + dist * f)


# ---------------------------------------------------------------------------------------------- Gymnasium API
def test_check_env_on_a_mini_apartment(tmp_path):
    from replicate.config import GeneratorConfig
    from replicate.sim.scenes import generate_apartment
    from replicate.task.episodes import generate_episodes

    cfg = load_config(None, SMALL)
    w = World(cfg.sim)
    scene = w.add_mesh("apt", generate_apartment(0, "mini"))
    eps = generate_episodes(scene.grid, "apt", 3, np.random.default_rng(0), GeneratorConfig(furthest_dist_limit=10))
    env = PointNavEnv(cfg, eps, world=w)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    other = [str(c.message) for c in caught if "infinity" not in str(c.message)]  # unbounded goal/gps are fine
    assert not other, other


def test_observation_space_shapes_dtypes(world):
    env = make(world, EPS, ["sim.width=40", "sim.height=30"])
    space = env.observation_space
    assert set(space.spaces) == {"depth", "pointgoal", "gps", "compass", "pointgoal_with_gps"}
    assert env.action_space == gym.spaces.Discrete(4)
    obs, info = env.reset(seed=0)
    shapes = {"depth": (30, 40, 1), "pointgoal": (2,), "gps": (2,), "compass": (1,), "pointgoal_with_gps": (2,)}
    rng = np.random.default_rng(0)
    for _ in range(6):
        for k, shape in shapes.items():
            assert obs[k].shape == shape and obs[k].dtype == np.float32, k
            assert space[k].shape == shape and space[k].dtype == np.float32
        assert space.contains(obs)
        obs, *_ = env.step(int(rng.integers(1, 4)))


def test_privileged_false_removes_the_training_only_sensors(world):
    env = make(world, EPS, privileged=False)
    obs, _ = env.reset(seed=0)
    assert set(obs) == {"depth", "pointgoal"} == set(env.observation_space.spaces)
    obs, *_ = env.step(FORWARD)
    assert set(obs) == {"depth", "pointgoal"}


# ---------------------------------------------------------------------------------------------- sensors
@pytest.mark.parametrize("ep", EPS, ids=lambda e: e.episode_id)
def test_pointgoal_is_the_goal_in_the_start_frame_and_constant(world, ep):
    env = make(world, [ep])
    obs, _ = env.reset(seed=0)
    expect = start_frame(ep, ep.goal_position)
    np.testing.assert_allclose(obs["pointgoal"], expect, atol=1e-5)
    rng = np.random.default_rng(1)
    for _ in range(8):
        obs, *_ = env.step(int(rng.integers(1, 4)))
        np.testing.assert_allclose(obs["pointgoal"], expect, atol=1e-5)


def test_pointgoal_polar(world):
    ep = episode("left", (3.0, 0.0, 3.0), 0.0, (2.0, 0.0, 2.0))  # 1 m ahead, 1 m to the left
    # the sensor alone; the agents that subtract a predicted GPS refuse polar (test_config), the raw-goal one takes it
    obs, _ = make(world, [ep], ["task.goal_coords=polar", "agent.use_aux=false", "agent.no_aux_goal=raw"]).reset(seed=0)
    np.testing.assert_allclose(obs["pointgoal"], [math.sqrt(2), math.pi / 4], atol=1e-5)  # [rho, -phi], left > 0
    obs, _ = make(world, [ep]).reset(seed=0)
    np.testing.assert_allclose(obs["pointgoal"], [1.0, -1.0], atol=1e-5)  # cartesian [forward, right]


def test_gps_and_compass_after_forward_and_left(world):
    ep = EPS[3]
    env = make(world, [ep])
    obs, _ = env.reset(seed=0)
    np.testing.assert_allclose(obs["gps"], [0, 0], atol=1e-6)
    np.testing.assert_allclose(obs["compass"], [0], atol=1e-6)
    obs, _, _, _, info = env.step(FORWARD)
    np.testing.assert_allclose(obs["gps"], [0.25, 0.0], atol=1e-5)
    np.testing.assert_allclose(info["position"], np.asarray(ep.start_position) + 0.25 * forward_of(ep), atol=1e-5)
    obs, *_ = env.step(LEFT)
    np.testing.assert_allclose(obs["compass"], [math.radians(30)], atol=1e-5)  # left is positive
    np.testing.assert_allclose(obs["gps"], [0.25, 0.0], atol=1e-5)  # turning does not move
    obs, *_ = env.step(FORWARD)  # heading +30 deg: forward cos 30, and to the left (negative right)
    np.testing.assert_allclose(obs["gps"], [0.25 + 0.25 * math.cos(math.pi / 6), -0.25 * math.sin(math.pi / 6)],
                               atol=1e-5)
    for _ in range(3):
        obs, *_ = env.step(RIGHT)
    np.testing.assert_allclose(obs["compass"], [-math.radians(60)], atol=1e-5)
    np.testing.assert_allclose(obs["pointgoal_with_gps"], obs["pointgoal"] - obs["gps"], atol=1e-5)


def test_gps_compass_track_the_true_pose(world):
    """Along a random walk: gps = start frame of the true position; on every clean forward step the start-frame
    displacement is 0.25 (cos c, -sin c) with c the compass before it; pointgoal_with_gps = pointgoal - gps."""
    ep = EPS[3]
    env = make(world, [ep])
    obs, info = env.reset(seed=0)
    rng = np.random.default_rng(3)
    clean_forwards = 0
    for _ in range(40):
        a = int(rng.choice([FORWARD, FORWARD, LEFT, RIGHT]))
        before = obs
        obs, _, term, trunc, info = env.step(a)
        np.testing.assert_allclose(obs["gps"], start_frame(ep, info["position"]), atol=1e-4)
        np.testing.assert_allclose(obs["pointgoal_with_gps"], obs["pointgoal"] - obs["gps"], atol=1e-5)
        assert -math.pi <= obs["compass"][0] <= math.pi
        c = float(before["compass"][0])
        if a == FORWARD and not info["is_collision"]:
            clean_forwards += 1
            np.testing.assert_allclose(obs["gps"] - before["gps"], [0.25 * math.cos(c), -0.25 * math.sin(c)],
                                       atol=1e-4)
            np.testing.assert_allclose(obs["compass"], before["compass"], atol=1e-6)
        elif a in (LEFT, RIGHT):
            turned = math.radians(30) * (1 if a == LEFT else -1)
            assert math.cos(float(obs["compass"][0]) - c - turned) == pytest.approx(1.0, abs=1e-9)
        assert not (term or trunc)
    assert clean_forwards >= 8


# ---------------------------------------------------------------------------------------------- measures, reward
def test_stop_on_the_goal_succeeds_with_spl_1(world):
    env = make(world, [NEAR])
    obs, info = env.reset(seed=0)
    np.testing.assert_allclose(obs["pointgoal"], [0.3, 0.0], atol=1e-5)
    assert info["distance_to_goal"] == pytest.approx(0.3, abs=5e-3)
    obs, r, term, trunc, info = env.step(STOP)
    assert (term, trunc) == (True, False)
    assert info["success"] == 1.0 and info["spl"] == 1.0
    assert r == pytest.approx(SLACK + 0.0 + BONUS, abs=1e-6)
    assert info["steps"] == 1 and info["episode"]["success"] == 1.0


def test_dsr_bonus(world):
    """docs/agent.md §6: DSR bonus 2.5 exp(1 - d / 0.36) on success."""
    env = make(world, [NEAR], ["task.reward.dsr=true"])
    env.reset(seed=0)
    _, r, _, _, info = env.step(STOP)
    d = info["distance_to_goal"]
    assert info["success"] == 1.0 and r == pytest.approx(SLACK + BONUS * math.exp(1 - d / 0.36), abs=1e-6)


@pytest.mark.parametrize("dist", [0.4, 2.0])
def test_stop_away_from_the_goal_fails(world, dist):
    env = make(world, [ahead(dist)])
    env.reset(seed=0)
    _, r, term, trunc, info = env.step(STOP)
    assert (term, trunc) == (True, False)
    assert info["success"] == 0.0 and info["spl"] == 0.0
    assert r == pytest.approx(SLACK, abs=1e-6)


def test_progress_reward_and_spl_of_an_overshoot(world):
    """Goal 1 m ahead: each forward step earns slack + 0.25; five steps overshoot to 0.25 m past it, so
    SPL = d0 / L = 1 / 1.25 (docs/simulator.md §4.1-4.2). The grid's geodesic is good to ~cell/2
    (0.0125 m at the goal)."""
    env = make(world, [ahead(1.0)])
    env.reset(seed=0)
    expect_d = [0.75, 0.5, 0.25, 0.0, 0.25]
    for k, d in enumerate(expect_d):
        _, r, term, trunc, info = env.step(FORWARD)
        assert info["distance_to_goal"] == pytest.approx(d, abs=0.02)
        assert r == pytest.approx(SLACK + (1.0 if k == 0 else expect_d[k - 1]) - d, abs=0.03)
        assert not (term or trunc)
    _, r, term, _, info = env.step(STOP)
    assert term and info["success"] == 1.0
    assert info["path_length"] == pytest.approx(1.25, abs=1e-6)
    assert info["spl"] == pytest.approx(1.0 / 1.25, abs=0.01)
    assert r == pytest.approx(SLACK + BONUS, abs=1e-6)


# A 6 x 6 m room with a 3 m wall between start and goal (x in [1.5, 4.5], z in [2.9, 3.1]). For the agent's centre
# the wall grows by the 0.20 m erosion (4 cells of 0.05 m, docs/simulator.md §6) and the room shrinks to [0.2, 5.8].
WALL_BOX = ((1.5, 0.0, 2.9), (4.5, 2.5, 3.1))
WALL_RECT, WALL_DOMAIN = (1.3, 2.7, 4.7, 3.3), (0.2, 0.2, 5.8, 5.8)
WALL_START, WALL_GOAL = (3.0, 4.5), (3.0, 1.5)


@pytest.fixture(scope="module")
def wall_world():
    w = World(load_config(None, SMALL).sim)
    w.add_mesh("wallroom", room_mesh(6.0, 6.0, extra=[WALL_BOX]))
    return w


def wall_geodesic(x, z) -> float:
    """Exact shortest path (x, z) -> goal around the eroded wall (tests/geometry.py, independent of the grid)."""
    if math.hypot(x - WALL_GOAL[0], z - WALL_GOAL[1]) < 1e-9:
        return 0.0
    return exact_shortest_path((x, z), WALL_GOAL, [WALL_RECT], domain=WALL_DOMAIN)


def test_reward_and_spl_use_the_geodesic_around_a_wall(wall_world):
    """docs/simulator.md §4.1-4.2: r_t = -0.001 + (D_{t-1} - D_t) [+ 2.5 on success], D the geodesic
    DistanceToGoal; SPL = success * L_geo / max(L_geo, path length). Here the geodesic and the Euclidean
    distance differ by up to 1.76 m, and on the first leg they even move in opposite directions."""
    # L_geo: start (3, 4.5) -> corner (1.3, 3.3) -> corner (1.3, 2.7) -> goal (3, 1.5):
    # 2 * sqrt(1.7^2 + 1.2^2) + 0.6 = 2 * sqrt(4.33) + 0.6 = 2 * 2.080865 + 0.6 = 4.761730; Euclidean 3.0
    L_geo = 2 * math.sqrt(4.33) + 0.6
    assert wall_geodesic(*WALL_START) == pytest.approx(4.761730, abs=1e-6) == pytest.approx(L_geo, abs=1e-6)
    ep = Episode("wall", "wallroom", [WALL_START[0], 0.0, WALL_START[1]], quat(0.0), [WALL_GOAL[0], 0.0, WALL_GOAL[1]],
                 L_geo)
    env = PointNavEnv(load_config(None, SMALL), [ep], world=wall_world)
    _, info = env.reset(seed=0)
    # script (yaw 0 faces -z, a left turn adds 30 deg): face -x, 8 forward to x = 1.0; face -z, 12 forward to
    # z = 1.5; face +x, 8 forward to the goal (3.0, 1.5); STOP. Path length 28 * 0.25 = 7.0 m, no collisions.
    legs = [([LEFT] * 3, (-1, 0)), ([FORWARD] * 8, (-1, 0)), ([RIGHT] * 3, (0, -1)), ([FORWARD] * 12, (0, -1)),
            ([RIGHT] * 3, (1, 0)), ([FORWARD] * 8, (1, 0))]
    x, z = WALL_START
    d_prev, geo_prev = info["distance_to_goal"], wall_geodesic(x, z)
    geo_gain = euclid_gain = 0.0
    for k, (actions, (dx, dz)) in enumerate(legs):
        for a in actions:
            if a == FORWARD:
                x, z = x + 0.25 * dx, z + 0.25 * dz
            _, r, term, trunc, info = env.step(a)
            assert not (term or trunc or info["is_collision"])
            np.testing.assert_allclose(info["position"][[0, 2]], [x, z], atol=1e-6)
            # D_t: the env's DistanceToGoal is within 0.025 m of the exact geodesic (the grid's FMM is off by up to
            # ~0.02 m behind the wall), while the Euclidean distance is up to 1.76 m away; the reward is then
            # checked against the env's own D_t to 2e-5 (float32 rewards), far tighter than the 1e-3 slack
            d, geo = info["distance_to_goal"], wall_geodesic(x, z)
            assert abs(d - geo) <= 0.025, (x, z, d, geo)
            assert r == pytest.approx(SLACK + (d_prev - d), abs=2e-5), (x, z)
            if k == 1:  # first forward leg: the geodesic shrinks while the Euclidean distance grows
                geo_gain += geo_prev - geo
                euclid_gain += math.dist((x - 0.25 * dx, z), WALL_GOAL) - math.dist((x, z), WALL_GOAL)
            d_prev, geo_prev = d, geo
    # first leg by hand: from (1.0, 4.5) the corner (1.3, 2.7) is in sight (the segment keeps x <= 1.3), so the
    # geodesic there is sqrt(0.3^2 + 1.8^2) + 2.080865 = 1.824829 + 2.080865 = 3.905694: a gain of
    # 4.761730 - 3.905694 = 0.856036 m, while the Euclidean distance grows from 3.0 to sqrt(2^2 + 3^2) = 3.605551
    assert geo_gain == pytest.approx(0.856036, abs=1e-6)
    assert euclid_gain == pytest.approx(3.0 - 3.605551, abs=1e-6)
    _, r, term, _, info = env.step(STOP)
    assert term and info["success"] == 1.0
    assert r == pytest.approx(SLACK + 0.0 + BONUS, abs=2e-5)
    assert info["path_length"] == pytest.approx(7.0, abs=1e-9)
    # SPL = 1 * 4.761730 / max(4.761730, 7.0) = 0.680247 (the Euclidean d0 would give 3 / 7 = 0.428571)
    for spl in (info["spl"], info["episode"]["spl"]):
        assert spl == pytest.approx(0.680247, abs=0.004)


# ---------------------------------------------------------------------------------------------- episode end
def test_truncated_exactly_at_max_episode_steps(world):
    env = make(world, [EPS[0]], ["task.max_episode_steps=5"])
    env.reset(seed=0)
    for k in range(1, 6):
        _, _, term, trunc, info = env.step(LEFT if k % 2 else FORWARD)
        assert info["steps"] == k
        assert term is False and trunc is (k == 5)
    assert info["success"] == 0.0
    with pytest.raises(AssertionError):  # a caller error, as in habitat
        env.step(LEFT)
    env.reset()  # a reset starts a fresh episode
    _, _, term, trunc, info = env.step(LEFT)
    assert info["steps"] == 1 and not (term or trunc)


def test_stop_as_the_last_allowed_action_terminates(world):
    env = make(world, [EPS[0]], ["task.max_episode_steps=3"])
    env.reset(seed=0)
    env.step(LEFT)
    env.step(LEFT)
    _, _, term, trunc, info = env.step(STOP)
    assert (term, trunc) == (True, False) and info["steps"] == 3


def test_default_episode_is_500_actions(world):
    env = make(world, [EPS[0]])
    env.reset(seed=0)
    n = 0
    while True:
        _, _, term, trunc, _ = env.step(LEFT)
        n += 1
        if term or trunc:
            break
    assert n == 500 and trunc and not term
    with pytest.raises(AssertionError):  # a caller error, as in habitat
        env.step(FORWARD)


def test_step_after_stop_is_an_error(world):
    env = make(world, [NEAR])
    env.reset(seed=0)
    env.step(STOP)
    with pytest.raises(AssertionError):
        env.step(STOP)


# ---------------------------------------------------------------------------------------------- vector env
def test_vector_env_autoresets_in_the_same_step(world):
    cfg = load_config(None, SMALL)
    eps = [NEAR, EPS[0], EPS[1], EPS[2]]
    venv = VectorPointNavEnv(cfg, eps, num_envs=2, seed=0, world=world, shuffle=False)  # env i: i, i + 2
    assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
    obs, info = venv.reset(seed=0)
    assert list(info["episode_id"]) == ["near", "1"]
    assert obs["depth"].shape == (2, 24, 32, 1)

    obs, r, term, trunc, info = venv.step(np.array([STOP, LEFT]))
    assert list(term) == [True, False] and not trunc.any()
    assert list(info["_episode"]) == [True, False]
    fin = info["episode"]
    assert fin["success"][0] == 1.0 and fin["spl"][0] == 1.0 and fin["steps"][0] == 1
    assert fin["episode_id"][0] == "near"
    assert r[0] == pytest.approx(SLACK + BONUS, abs=1e-6)
    # env 0's observation already belongs to its next episode (EPS[1]); env 1 just turned
    new = EPS[1]
    assert info["episode_id"][0] == new.episode_id and info["steps"][0] == 0
    np.testing.assert_allclose(obs["pointgoal"][0], start_frame(new, new.goal_position), atol=1e-5)
    np.testing.assert_allclose(obs["gps"][0], [0, 0], atol=1e-6)
    np.testing.assert_allclose(info["position"][0], new.start_position)
    assert info["distance_to_goal"][0] == pytest.approx(new.geodesic_distance, rel=0.01)
    assert info["steps"][1] == 1 and obs["compass"][1, 0] == pytest.approx(math.radians(30), abs=1e-5)

    obs, r, term, trunc, info = venv.step(np.array([STOP, STOP]))
    assert list(info["_episode"]) == [True, True]
    assert list(info["episode"]["episode_id"]) == [EPS[1].episode_id, "1"]
    assert list(info["episode"]["steps"]) == [1, 2]
    assert list(info["episode"]["success"]) == [0.0, 0.0]
    # evaluation order: env 0 has run out of episodes, env 1 goes on with its second one
    assert list(info["active"]) == [False, True] and info["episode_id"][1] == EPS[2].episode_id
    obs, r, term, trunc, info = venv.step(np.array([FORWARD, FORWARD]))
    assert info["steps"][1] == 1 and "_episode" not in info
    np.testing.assert_allclose(obs["gps"][1], [0.25, 0.0], atol=1e-5)


def test_vector_env_cycles_through_shuffled_episodes(world):
    venv = VectorPointNavEnv(load_config(None, SMALL), [NEAR], num_envs=1, seed=0, world=world)
    venv.reset(seed=0)
    for _ in range(4):
        _, r, term, _, info = venv.step(np.array([STOP]))
        assert term[0] and info["_episode"][0] and info["episode"]["success"][0] == 1.0
        assert info["steps"][0] == 0 and info["episode_id"][0] == "near"


def rollout(venv, seed, steps=30, action_seed=0):
    obs, info = venv.reset(seed=seed)
    rng = np.random.default_rng(action_seed)
    out = [(obs, None, info["position"])]
    for _ in range(steps):
        a = rng.choice([STOP, FORWARD, LEFT, RIGHT], size=venv.num_envs, p=[0.05, 0.55, 0.2, 0.2])
        obs, r, term, trunc, info = venv.step(a)
        out.append((obs, r, info["position"]))
    return out


def same(a, b) -> bool:
    for (oa, ra, pa), (ob, rb, pb) in zip(a, b):
        if any(not np.array_equal(oa[k], ob[k]) for k in oa) or not np.array_equal(pa, pb):
            return False
        if ra is not None and not np.array_equal(ra, rb):
            return False
    return True


def test_same_seed_same_trajectory(world):
    cfg = load_config(None, SMALL)
    mk = lambda: VectorPointNavEnv(cfg, [NEAR, *EPS], num_envs=2, seed=0, world=world)  # noqa: E731
    a, b = rollout(mk(), 7), rollout(mk(), 7)
    assert same(a, b)
    env = mk()
    assert same(rollout(env, 7), rollout(env, 7))  # reset(seed) re-seeds
    assert not same(a, rollout(mk(), 8))


def test_pyrobot_actuation_is_seeded(world):
    ep = EPS[3]
    cfg = load_config(None, [*SMALL, "sim.actuation=pyrobot"])

    def run(seed):
        env = PointNavEnv(cfg, [ep], world=world)
        env.reset(seed=seed)
        poses = []
        for a in [FORWARD, FORWARD, LEFT, FORWARD, RIGHT, FORWARD]:
            obs, _, _, _, info = env.step(a)
            poses.append(np.r_[info["position"], obs["compass"]])
        return np.array(poses)

    a, b, c = run(0), run(0), run(1)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 1e-3
    step = np.linalg.norm(a[0, :3] - np.asarray(ep.start_position))
    assert step != pytest.approx(0.25, abs=1e-6) and abs(step - 0.25) < 0.1  # noisy, but about a step
    assert a[2, 3] != pytest.approx(math.radians(30), abs=1e-6)


# ---------------------------------------------------------------------------------------------- the two settings
def test_sliding_on_and_off(world):
    """Facing 45 deg into the wall 0.1 m away: without sliding the agent stops at the contact (x = 2.9), with
    sliding it keeps the along-wall part of the step (x = 3 - 0.25 sin 45)."""
    ep = episode("wall", (3.0, 0.0, 0.3), math.radians(45), (3.0, 0.0, 3.0))
    ends = {}
    for sliding in ("true", "false"):
        env = make(world, [ep], [f"sim.allow_sliding={sliding}"])
        env.reset(seed=0)
        _, _, _, _, info = env.step(FORWARD)
        assert info["is_collision"] and info["collisions"] == 1
        ends[sliding] = info["position"]
    np.testing.assert_allclose(ends["false"][[0, 2]], [2.9, 0.2], atol=0.01)
    np.testing.assert_allclose(ends["true"][[0, 2]], [3.0 - 0.25 * math.sin(math.pi / 4), 0.2], atol=0.01)


def test_semi_idealized_and_realistic_settings(world, monkeypatch):
    monkeypatch.setattr(redwood_module, "_warned_no_table", False)  # warn-once flag, reset for this test
    ep = EPS[3]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        semi = make(world, [ep], path=REPO / "paper_configs" / "semi_idealized" / "aux_ib.yaml")
        s_obs, _ = semi.reset(seed=0)
    assert not [c for c in caught if "edwood" in str(c.message)]
    assert semi.vec.sim.allow_sliding and semi.vec.actuation is None and semi.vec.redwood is None

    with pytest.warns(UserWarning, match="table"):  # v017_cuda without a distortion table: a warning, no crash
        real = make(world, [ep], path=REPO / "paper_configs" / "realistic" / "aux_ib.yaml")
        r_obs, _ = real.reset(seed=0)
    assert not real.vec.sim.allow_sliding and real.vec.actuation is not None and real.vec.redwood is not None
    assert not np.array_equal(s_obs["depth"], r_obs["depth"])  # noisy depth at the same start pose
    np.testing.assert_allclose(s_obs["pointgoal"], r_obs["pointgoal"], atol=1e-6)
    for env, first in ((semi, s_obs), (real, r_obs)):
        obs = first
        for a in [FORWARD, LEFT, FORWARD, RIGHT, FORWARD, STOP]:
            assert obs["depth"].min() >= 0.0 and obs["depth"].max() <= 1.0
            assert env.observation_space.contains(obs)
            obs, r, term, trunc, info = env.step(a)
        assert term


@pytest.mark.parametrize("overrides", [[], ["sim.redwood=off"], ["sim.redwood=v017_cuda"], ["sim.redwood=fixed"],
                                       ["sim.actuation=pyrobot", "sim.allow_sliding=false"]])
def test_depth_is_normalised_to_0_1(world, overrides):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = make(world, EPS, overrides)
        obs, _ = env.reset(seed=0)
        depths = [obs["depth"]]
        for a in [FORWARD, LEFT, LEFT, FORWARD, RIGHT]:
            obs, *_ = env.step(a)
            depths.append(obs["depth"])
    d = np.stack(depths)
    assert d.dtype == np.float32 and d.min() >= 0.0 and d.max() <= 1.0
    assert d.max() > d.min()  # the room's walls are at different distances


def test_unreachable_goal_is_a_kit_error(world):
    ep = episode("out", (3.0, 0.0, 3.0), 0.0, (3.0, 0.0, 0.05))  # the goal is inside the wall margin
    env = make(world, [ep])
    with pytest.raises(KitError, match="out"):
        env.reset(seed=0)


def test_no_episodes_is_a_kit_error(world):
    with pytest.raises(KitError):
        make(world, [])


def test_gps_compass_goal_sensor_is_the_goal_from_the_current_pose(tmp_path, monkeypatch):
    """Encoder pretraining feeds the GPS+Compass goal: after a left turn the goal rotates 30 deg to the right."""
    import math

    import numpy as np
    from geometry import room_mesh

    from replicate.config import load_config
    from replicate.sim.world import World
    from replicate.task.env import VectorPointNavEnv
    from replicate.task.episodes import Episode
    from replicate.task.sensors import yaw_to_quaternion

    monkeypatch.setenv("REPLICATE_CACHE", str(tmp_path))
    cfg = load_config(None, ["sim.width=16", "sim.height=16"])
    world = World(cfg.sim)
    world.add_mesh("room", room_mesh(4, 4))
    ep = Episode("0", "room", [2.0, 0.0, 3.0], yaw_to_quaternion(0.0), [2.0, 0.0, 1.0], 2.0)
    env = VectorPointNavEnv(cfg, [ep], 1, 0, world, goal_sensor="pointgoal_with_gps_compass")
    obs, _ = env.reset()
    np.testing.assert_allclose(obs["pointgoal"][0], [2.0, 0.0], atol=1e-6)  # straight ahead
    obs, *_ = env.step(np.array([2]))  # turn left 30 deg: the goal is now ahead-right
    np.testing.assert_allclose(obs["pointgoal"][0], [2 * math.cos(math.pi / 6), 2 * math.sin(math.pi / 6)], atol=1e-5)
    obs, *_ = env.step(np.array([1]))  # walking changes it, unlike the start-frame pointgoal
    assert obs["pointgoal"][0][0] < 2 * math.cos(math.pi / 6) - 0.2


@pytest.mark.parametrize("overrides", [[], ["sim.redwood=v017_cpu", "sim.actuation=pyrobot",
                                           "sim.allow_sliding=false"]])
def test_env_state_round_trips_exactly_through_a_checkpoint(world, overrides, tmp_path):
    """get_state between two steps, saved and loaded as a checkpoint is (weights_only), then set_state on a fresh
    env: the same observations, rewards, ends and episodes from there on, bit for bit (noise streams included)."""
    import torch

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # no Redwood table here: the kit warns and uses its fallback
        cfg = load_config(None, [*SMALL, *overrides])
        acts = np.random.default_rng(3).integers(0, 4, (70, 3))
        a = VectorPointNavEnv(cfg, EPS, 3, 5, world)
        a.reset(seed=5)
        for t in range(30):
            a.step(acts[t])
        torch.save({"env": a.get_state()}, tmp_path / "s.pt")
        state = torch.load(tmp_path / "s.pt", weights_only=True)["env"]
        b = VectorPointNavEnv(cfg, EPS, 3, 99, world)
        b.reset(seed=99)  # another place in other streams: set_state replaces all of it
        b.set_state(state)
        for t in range(30, 70):
            out_a, out_b = a.step(acts[t]), b.step(acts[t])
            for x, y in zip(out_a[:4], out_b[:4]):
                if isinstance(x, dict):
                    assert x.keys() == y.keys() and all(np.array_equal(x[k], y[k]) for k in x), t
                else:
                    assert np.array_equal(x, y), t
            info_a, info_b = out_a[4], out_b[4]
            assert ("episode" in info_a) == ("episode" in info_b), t
            for k in ("position", "yaw", "steps", "collisions", "episode_id", "distance_to_goal", "spl"):
                assert np.array_equal(info_a[k], info_b[k]), (t, k)
            if "episode" in info_a:
                assert all(np.array_equal(info_a["episode"][k], info_b["episode"][k]) for k in info_a["episode"])
    assert a.get_state() == b.get_state()
    with pytest.raises(KitError, match="does not fit"):
        VectorPointNavEnv(cfg, EPS, 2, 0, world).set_state(state)


def test_the_goal_field_memory_cache_is_bounded_in_bytes_and_changes_nothing(world):
    """field_cache_mb bounds the goal fields kept in memory (least recently used out, docs/performance.md §3); a
    cache too small for one field keeps just the last, and the episodes run the same either way."""
    cfg = load_config(None, SMALL)
    runs = {}
    for mb in (1e-6, 1024):
        venv = VectorPointNavEnv(cfg, EPS, num_envs=2, seed=3, world=world, field_cache_mb=mb)
        venv.reset(seed=3)
        rng = np.random.default_rng(0)
        rewards = [venv.step(rng.integers(0, 4, 2))[1] for _ in range(40)]
        runs[mb] = (np.array(rewards), len(venv._fields), venv._field_bytes)
    field_bytes = world.get("room").grid.distance_field(np.array(EPS[0].goal_position), 2).field.nbytes
    assert runs[1e-6][1] == 1 and runs[1e-6][2] == field_bytes
    assert runs[1024][1] == len({tuple(e.goal_position) for e in EPS}) and runs[1024][2] == runs[1024][1] * field_bytes
    np.testing.assert_array_equal(runs[1e-6][0], runs[1024][0])


def _near(img, rgb, tol=40) -> bool:
    """Some pixel of img within tol of the colour rgb on each channel."""
    return bool((np.abs(img.astype(int) - np.array(rgb)).max(-1) <= tol).any())


def test_gym_make_gives_the_registered_env_with_an_rgb_render(tmp_path, monkeypatch):
    """`gym.make("replicate/PointNav-v0", sets=..., render_mode="rgb_array")` on the config's train split (gymnasium's
    passive checker wraps it); render() is a 320 x 720 picture: the depth colour-mapped over its own range (both ends
    of viridis appear, (68, 1, 84) and (253, 231, 37)), the goal a red star on the map, the agent dark blue."""
    import gymnasium as gym
    from kits import tiny_data

    import replicate  # noqa: F401  (registers the id)
    from replicate.task.env import RENDER_SIZE

    monkeypatch.setenv("REPLICATE_CACHE", str(tmp_path / "cache"))
    sets = tiny_data(tmp_path)
    env = gym.make("replicate/PointNav-v0", sets=sets, render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.dtype == np.uint8 and img.shape == (*RENDER_SIZE, 3) == (320, 720, 3)
    left, right = img[:, : RENDER_SIZE[1] // 3], img[:, RENDER_SIZE[1] // 2:]
    assert _near(left, (68, 1, 84)) and _near(left, (253, 231, 37))  # the depth over its own range
    assert _near(right, (214, 39, 40), 20) and _near(right, (0, 0, 128), 20)  # the goal, the agent
    for _ in range(3):
        env.step(1)  # MOVE_FORWARD
    assert len(env.unwrapped._path) == 4 and not np.array_equal(env.render(), img)
    plain = gym.make("replicate/PointNav-v0", sets=sets)
    plain.reset(seed=0)
    assert plain.render() is None  # no render_mode: nothing drawn


def test_gym_make_without_a_config_is_the_shipped_mini_semi_idealized_setting(tmp_path, monkeypatch):
    """No config=: the mini semi-idealized config (64 x 64 depth, 100 steps, sliding) and its data folders; with
    no data there, one line naming the two commands that make it."""
    import gymnasium as gym

    import replicate  # noqa: F401
    from replicate.config import load_config
    from replicate.errors import KitError
    from replicate.sim.scenes import write_scene_set
    from replicate.task.episodes import make_episodes

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("REPLICATE_CACHE", str(tmp_path / "cache"))
    with pytest.raises(KitError, match=r"run `replicate scenes --config paper_configs/mini/semi_idealized/aux_ib.yaml` "
                                       r"and `replicate episodes --config paper_configs/mini/semi_idealized/"):
        gym.make("replicate/PointNav-v0")
    write_scene_set(tmp_path / "data/scenes/mini_v2", "mini", 3, 0)  # where the mini config looks, 3 scenes
    make_episodes(load_config(None, ["episodes.per_scene={train: 2, val: 1, test: 1}"]),
                  tmp_path / "data/scenes/mini_v2", tmp_path / "data/episodes/mini_v2")
    env = gym.make("replicate/PointNav-v0")
    obs, _ = env.reset(seed=0)
    cfg = env.unwrapped.vec.cfg
    assert obs["depth"].shape == (64, 64, 1) and cfg.task.max_episode_steps == 100 and cfg.sim.allow_sliding
