"""The odometry baseline's arithmetic (replicate/task/odometry.py, docs/odometry.md): hand-computed moves, and
integration against the env's own sensors."""

import json
import math

import numpy as np
import pytest

from replicate.task import odometry as O
from replicate.task import sensors as S


def test_a_known_sequence_of_moves_integrates_to_the_known_pose():
    # forward 1 m, turn left 90 deg, forward 1 m, turn right 45 deg, forward sqrt(2) m: by hand the agent ends
    # 2 m forward and 2 m to the left of the start ([forward, right] = [2, -2]), heading 45 deg left
    moves = [[1.0, 0.0, 0.0], [0.0, 0.0, math.pi / 2], [1.0, 0.0, 0.0], [0.0, 0.0, -math.pi / 4],
             [math.sqrt(2), 0.0, 0.0]]
    gps, c = np.zeros((1, 2)), np.zeros(1)
    for m in moves:
        gps, c = O.integrate(gps, c, np.array([m]))
    np.testing.assert_allclose(gps[0], [2.0, -2.0], atol=1e-12)
    assert c[0] == pytest.approx(math.pi / 4)
    gps, c = O.integrate(np.zeros((1, 2)), np.array([math.pi - 0.1]), np.array([[0.0, 0.0, 0.2]]))
    assert c[0] == pytest.approx(-math.pi + 0.1)  # the compass wraps to (-pi, pi]


def test_true_moves_integrate_to_the_sensors_gps_and_compass():
    """Random poses along a path: delta_pose between consecutive poses, integrated from the start, is the start-frame
    GPS and compass of every pose (docs/simulator.md §4.4), and the goal from that estimate is the current-pose
    PointGoal in both coordinate conventions."""
    rng = np.random.default_rng(0)
    pos = np.cumsum(rng.normal(size=(30, 3)) * [1, 0, 1], axis=0)
    yaw = np.cumsum(rng.normal(size=30))
    goal = np.array([3.0, 0.0, -2.0])
    gps, c = np.zeros((1, 2)), np.zeros(1)
    for t in range(1, 30):
        gps, c = O.integrate(gps, c, O.delta_pose(pos[t - 1], yaw[t - 1], pos[t], yaw[t]))
        np.testing.assert_allclose(gps[0], S.to_start_frame(pos[0], yaw[0], pos[t]), atol=1e-9)
        assert math.cos(c[0] - S.compass(yaw[0], yaw[t])) == pytest.approx(1.0)
        pg = S.pointgoal(pos[0], yaw[0], goal, "cartesian")
        for coords in ("cartesian", "polar"):
            np.testing.assert_allclose(O.goal_from_estimate(pg, gps, c, coords)[0],
                                       S.pointgoal_with_gps_compass(pos[t], yaw[t], goal, coords), atol=1e-9)


def test_dead_reckoning_is_the_nominal_move_of_each_action():
    d = O.dead_reckoning(np.array([0, 1, 2, 3]), 0.25, 30.0)
    np.testing.assert_allclose(d, [[0, 0, 0], [0.25, 0, 0], [0, 0, math.pi / 6], [0, 0, -math.pi / 6]])


@pytest.fixture(scope="module")
def gps_agent(tmp_path_factory):
    """A tiny GPS+Compass agent (16 frames of pretraining) on 3 mini scenes, in the semi-idealized setting."""
    from kits import tiny_data

    from replicate.config import load_config
    from replicate.train.trainer import train

    root = tmp_path_factory.mktemp("vo")
    mp = pytest.MonkeyPatch()
    mp.setenv("REPLICATE_CACHE", str(root / "cache"))
    sets = tiny_data(root, ["train.goal_sensor=pointgoal_with_gps_compass", "agent.encoder=scratch",
                            "agent.use_ib=false", "agent.use_aux=false"])
    train(load_config(None, [*sets, "train.total_frames=16"]), root / "pre", "pretrain")
    yield root, sets
    mp.undo()


def test_collected_pairs_chain_and_match_the_true_moves(gps_agent):
    """Semi-idealized (no noise, sliding on): a turn moves exactly +-30 deg and nowhere, a forward step at most
    0.25 m straight ahead with no turn (less only against a wall); consecutive pairs of an episode share a frame."""
    from replicate.config import load_config
    from replicate.train.vo import collect

    root, sets = gps_agent
    res = collect(load_config(None, sets), root / "pre" / "checkpoint.pt", 120, root / "pairs.npz", num_envs=2)
    d = np.load(root / "pairs.npz")
    assert res["pairs"] == len(d["action"]) == 120 and d["before"].shape == (120, 16, 16)
    a, delta = d["action"], d["delta"].astype(float)
    turn = np.isin(a, (2, 3))
    np.testing.assert_allclose(delta[turn, 2], np.where(a[turn] == 2, math.pi / 6, -math.pi / 6), atol=1e-6)
    np.testing.assert_allclose(delta[turn, :2], 0.0, atol=1e-6)
    fwd = a == 1
    assert fwd.any() and turn.any()
    assert (np.hypot(delta[fwd, 0], delta[fwd, 1]) <= 0.25 + 1e-6).all() and np.allclose(delta[fwd, 2], 0.0)
    assert np.isclose(delta[fwd, 0], 0.25, atol=1e-6).mean() > 0.5  # most steps are free
    ep = d["episode"]
    for k in range(len(a) - 1):  # pairs are stored env by env per step: find each pair's successor in its episode
        later = np.flatnonzero(ep[k + 1:] == ep[k])
        if len(later):
            np.testing.assert_array_equal(d["after"][k], d["before"][k + 1 + later[0]])


def test_collect_refuses_an_agent_without_gps_compass(gps_agent, tmp_path):
    from replicate.config import load_config
    from replicate.errors import KitError
    from replicate.train.trainer import train
    from replicate.train.vo import collect

    root, sets = gps_agent
    plain = [s for s in sets if not s.startswith("train.goal_sensor")]
    train(load_config(None, [*plain, "train.total_frames=16"]), tmp_path / "plain", "train")
    with pytest.raises(KitError, match="not a GPS\\+Compass agent"):
        collect(load_config(None, plain), tmp_path / "plain" / "checkpoint.pt", 10, tmp_path / "x.npz")
    assert not (tmp_path / "x.npz").exists()


def test_step_errors_by_hand():
    from replicate.train.vo import step_errors

    e = step_errors(np.array([[0.25, 0.0, 0.0], [0.0, 0.0, math.pi - 0.05]]),
                    np.array([[0.2, 0.03, 0.1], [0.0, 0.0, -math.pi + 0.05]]))
    assert e["translation_m"] == pytest.approx((math.hypot(0.05, 0.03) + 0.0) / 2)
    assert e["rotation_deg"] == pytest.approx((math.degrees(0.1) + math.degrees(0.1)) / 2)  # wrapped: 0.1 rad


def test_vo_learns_a_move_that_the_frames_show(tmp_path):
    """Synthetic pairs: the after-frame is the before-frame shifted by s = -2..2 pixels and the move's dtheta is
    0.1 s rad whatever the action says; the trained model's held-out rotation error is a fraction of the spread."""
    from replicate.config import load_config
    from replicate.train.vo import train_vo

    rng = np.random.default_rng(0)
    n = 600
    x = np.arange(20)
    phase, freq = rng.uniform(0, 2 * np.pi, (n, 1, 1)), rng.uniform(0.3, 0.8, (n, 1, 1))
    base = np.broadcast_to(127 + 120 * np.sin(freq * x + phase), (n, 16, 20)).astype(np.uint8)  # vertical stripes
    shift = rng.integers(-2, 3, size=n)
    after = np.stack([np.roll(b, s, axis=1) for b, s in zip(base, shift)])
    np.savez(tmp_path / "pairs.npz", before=base[:, :, 2:18], after=after[:, :, 2:18],
             action=rng.integers(0, 4, n).astype(np.int8),
             delta=np.stack([np.zeros(n), np.zeros(n), 0.1 * shift], 1).astype(np.float32),
             episode=np.arange(n) // 10)
    cfg = load_config(None, ["vo.channels=8", "vo.hidden=64", "vo.epochs=15", "vo.batch=32", "vo.val_fraction=0.2"])
    m = train_vo(cfg, tmp_path / "pairs.npz", tmp_path / "vo")
    spread = np.degrees(np.abs(0.1 * shift - 0.0)).mean()  # predicting no turn
    assert m["vo"]["rotation_deg"] < 0.3 * spread, (m, spread)
    assert (tmp_path / "vo" / "vo.pt").is_file() and m["val_pairs"] == 120


def test_dead_reckoning_errors_on_collected_pairs_are_the_collisions(gps_agent):
    """Semi-idealized pairs: dead reckoning is exact but for forward steps shortened by a wall."""
    from replicate.config import load_config
    from replicate.train.vo import collect, train_vo

    root, sets = gps_agent
    cfg = load_config(None, [*sets, "vo.channels=4", "vo.hidden=8", "vo.epochs=1"])
    collect(cfg, root / "pre" / "checkpoint.pt", 80, root / "pairs80.npz", num_envs=2)
    m = train_vo(cfg, root / "pairs80.npz", root / "vo")
    d = np.load(root / "pairs80.npz")
    held = np.isin(d["episode"], np.random.default_rng(cfg.seed).choice(
        np.unique(d["episode"]), size=max(1, round(0.1 * len(np.unique(d["episode"])))), replace=False))
    a, delta = d["action"][held], d["delta"][held].astype(float)
    short = np.where(a == 1, np.hypot(delta[:, 0] - 0.25, delta[:, 1]), 0.0)  # the wall's share of each step
    assert m["dead_reckoning"]["translation_m"] == pytest.approx(short.mean(), abs=1e-6)
    assert m["dead_reckoning"]["rotation_deg"] == pytest.approx(0.0, abs=1e-4)


def test_eval_with_odometry_feeds_the_integrated_estimate_to_the_gps_compass_agent(gps_agent, monkeypatch, tmp_path):
    """Semi-idealized, one env: with a VO that returns each action's nominal move (exact while the agent hits no
    wall) the agent's goal input is the true sensor's, step for step, up to the first collision; with a VO that
    never moves it is the start-frame goal at every step of an episode."""
    import torch

    from replicate.agent import vo
    from replicate.agent.policy import Policy
    from replicate.config import load_config
    from replicate.task.odometry import dead_reckoning
    from replicate.train.evaluate import evaluate

    root, sets = gps_agent

    class Nominal(torch.nn.Module):
        def __init__(self, scale=1.0):
            super().__init__()
            self.scale = scale

        def forward(self, before, after, action):
            return self.scale * torch.from_numpy(dead_reckoning(action.numpy(), 0.25, 30.0))

    seen, act = [], Policy.act

    def spy(self, obs, prev, masks, *a, **k):
        seen.append((obs["pointgoal"][0].numpy().copy(), float(masks[0])))
        return act(self, obs, prev, masks, *a, **k)
    monkeypatch.setattr(Policy, "act", spy)
    base = [*sets, "eval.num_envs=1", "task.max_episode_steps=60"]
    ckpt = root / "pre" / "checkpoint.pt"
    goals, recs = {}, {}
    for name, scale in (("true", None), ("nominal", 1.0), ("still", 0.0)):
        seen.clear()
        if scale is not None:
            monkeypatch.setattr(vo, "load_vo", lambda path, s=scale: Nominal(s))
        summary = evaluate(load_config(None, base + (["eval.odometry=any.pt"] if scale is not None else [])), ckpt,
                           tmp_path / name, "val")
        goals[name], recs[name] = list(seen), summary
    first = np.array([g for g, m in goals["true"]])
    steps_before_hit = len(first)
    rec_true = [json.loads(x) for x in (tmp_path / "true" / "eval_val_episodes.jsonl").read_text().splitlines()]
    if any(r["collisions"] for r in rec_true):  # compare only the steps before the first episode with a collision
        k = next(i for i, r in enumerate(rec_true) if r["collisions"])
        steps_before_hit = sum(r["steps"] for r in rec_true[:k])
    assert steps_before_hit > 3
    np.testing.assert_allclose([g for g, _ in goals["nominal"][:steps_before_hit]], first[:steps_before_hit],
                               atol=1e-5)
    still = goals["still"]
    for t in range(1, len(still)):
        if still[t][1]:  # the episode goes on: the estimate has not moved, the goal is the start-frame one
            np.testing.assert_allclose(still[t][0], still[t - 1][0], atol=1e-6)
    assert recs["nominal"]["odometry"] == "any.pt" and "odometry" not in recs["true"]


def test_eval_traces_the_vo_estimate_beside_the_true_path(gps_agent, monkeypatch):
    """The drift figure's data (docs/odometry.md §6): a traced episode keeps the VO estimate of the position at every
    step beside the true path. With a VO that returns each action's nominal move, an episode without a collision
    has its estimate on the true path at every step (semi-idealized: every move is the nominal one); with a VO
    that never moves, the estimate stays at the start."""
    import torch

    from replicate.agent import vo
    from replicate.config import load_config
    from replicate.task.odometry import dead_reckoning
    from replicate.train.evaluate import evaluate

    root, sets = gps_agent

    class Nominal(torch.nn.Module):
        """Each action's nominal move x scale; on STOP (which the VO never trains on) a junk move."""
        def __init__(self, scale):
            super().__init__()
            self.scale = scale

        def forward(self, before, after, action):
            move = self.scale * torch.from_numpy(dead_reckoning(action.numpy(), 0.25, 30.0))
            move[action == 0] = torch.tensor([5.0, 5.0, 1.0], dtype=move.dtype)
            return move

    cfg = load_config(None, [*sets, "eval.num_envs=2", "task.max_episode_steps=40", "eval.odometry=any.pt"])
    checked = 0
    for scale in (1.0, 0.0):
        monkeypatch.setattr(vo, "load_vo", lambda path, s=scale: Nominal(s))
        traced = evaluate(cfg, root / "pre" / "checkpoint.pt", split="val", trace=6)["trajectories"]
        assert len(traced) == 3  # the tiny val split's episodes
        for t in traced:
            est, true = np.array(t["estimate"]), np.array(t["agent"])
            assert est.shape == true.shape == (t["steps"] + 1, 2)
            np.testing.assert_allclose(est[0], true[0], atol=1e-3)
            if scale == 0.0:  # the last step's move is the action's own (the episode's end: no VO on it)
                np.testing.assert_allclose(est[:-1], np.repeat(true[:1], len(est) - 1, 0), atol=1e-3)
                assert np.linalg.norm(est[-1] - est[-2]) <= 0.25 + 1e-3
            elif t["collisions"] == 0:  # the junk STOP move is not the end of the estimate
                np.testing.assert_allclose(est, true, atol=2e-3)
                checked += 1
    assert checked >= 1
