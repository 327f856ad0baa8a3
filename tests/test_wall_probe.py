"""The wall probe (results/probes/README.md §6): the episodes it plays are eval's, each step's counterfactual runs
from the step's own memory and IB draw, and its wall frames are flat walls at the stated distances."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from test_trace_track import tiny  # noqa: F401  (the module fixture: 3 scenes, a 16-frame scratch run)

from replicate.analysis import wall_probe as W
from replicate.config import load_config


def _cfg(sets, *more):
    return load_config(None, [*sets, "agent.encoder=scratch", *more])


def test_wall_frames_are_a_wall_at_the_distance_over_the_floor_and_clearance_reads_it_back():
    """12x12 at HFOV 90: f = 6 px, row r's ray falls (r + 0.5 - 6) / 6 per unit depth and meets the floor 0.88 m
    below at 0.88 m over that: rows 11, 10, 9 at 0.96, 1.173, 1.509 m, row 8 at 2.112 m (behind a 2 m wall)."""
    cfg = load_config(None, ["sim.width=12", "sim.height=12", "sim.hfov=90"])
    frames = W.wall_frames(cfg.sim, 2, 0)
    assert list(frames) == list(W.WALLS)
    metres = {d: f * 9.9 + 0.1 for d, f in frames.items()}  # (d - min) / (max - min), docs/simulator.md §1 step 5
    for d, f in frames.items():
        assert f.shape == (2, 12, 12, 1)
        assert np.allclose(W.clearance(f, cfg.sim), d, atol=1e-5)
    assert np.allclose(metres[0.2], 0.2, atol=1e-6) and np.allclose(metres[0.5], 0.5, atol=1e-6)  # all wall
    two = metres[2.0][0, :, :, 0]
    assert np.allclose(two[-3:], np.array([1.5086, 1.1733, 0.96])[:, None], atol=1e-4)  # floor
    assert np.allclose(two[:-3], 2.0)  # wall
    room = np.ones((1, 9, 12, 1), np.float32)
    room[0, 3:6, 4:8] = (0.3 - 0.1) / 9.9  # a box filling the central ninth, nothing elsewhere
    assert W.clearance(room, cfg.sim)[0] == pytest.approx(0.3, abs=1e-5)


def test_the_probe_plays_evals_episodes_and_replays_each_steps_draw(tiny, monkeypatch):  # noqa: F811
    """One env, so each act call is the next record: the real frame's P(action) is the probability act sampled it
    with (the IB draw replayed), and per episode the steps and Success are eval's."""
    from replicate.agent.policy import Policy
    from replicate.train.evaluate import evaluate

    root, sets = tiny
    cfg = _cfg(sets, "eval.num_envs=1")
    assert cfg.agent.use_ib and cfg.agent.eval_z == "prior"  # a fresh z every step: the replay matters
    taken, act = [], Policy.act
    monkeypatch.setattr(Policy, "act", lambda self, *a, **k: taken.append(o := act(self, *a, **k)) or o)
    steps = W.wall_response(cfg, root / "run" / "checkpoint.pt", num_episodes=3)
    assert len(taken) == len(steps)
    for s, o in zip(steps, taken):
        assert s["action"] == int(o["actions"][0])
        assert s["p"][s["action"]] == pytest.approx(float(o["log_probs"][0].exp()), abs=2e-4)
        assert len(s["walls"]) == len(W.WALLS) and sum(s["p"]) == pytest.approx(1, abs=1e-3)
    monkeypatch.setattr(Policy, "act", act)
    records = evaluate(cfg, root / "run" / "checkpoint.pt", None, num_episodes=3, trace=3)["trajectories"]
    for r in records:
        mine = [s for s in steps if (s["scene_id"], s["episode_id"]) == (r["scene_id"], r["episode_id"])]
        assert len(mine) == r["steps"] and {s["success"] for s in mine} == {r["success"]}
        assert [s["action"] for s in mine] == r["actions"] and [s["collided"] for s in mine] == r["collided"]


def test_a_blind_policy_answers_every_wall_as_it_answers_its_own_frame(tiny, tmp_path):  # noqa: F811
    """With the visual and flow embeddings' weights zeroed the policy cannot see: every wall frame gives the
    probabilities of the real one. The same policy with its weights sees them: some step differs. Likewise the
    mirrored goal, with and without the goal's embeddings."""
    from replicate.io import load_checkpoint

    root, sets = tiny
    cfg = _cfg(sets, "eval.num_envs=2")
    ckpt = load_checkpoint(root / "run" / "checkpoint.pt")
    ckpt["policy"]["actor.weight"] *= 300  # the actor's init (gain 0.01) answers everything near-uniformly
    torch.save(ckpt, tmp_path / "seeing.pt")
    seeing = W.wall_response(cfg, tmp_path / "seeing.pt", num_episodes=2)
    assert any(not np.allclose(w, s["p"], atol=5e-4) for s in seeing for w in s["walls"])  # 5x the rounding
    for k in ("visual_embed.0.weight", "flow_embed.0.0.weight"):
        ckpt["policy"][k] = torch.zeros_like(ckpt["policy"][k])
    torch.save(ckpt, tmp_path / "blind.pt")
    blind = W.wall_response(cfg, tmp_path / "blind.pt", num_episodes=2)
    assert all(np.allclose(w, s["p"], atol=1e-6) for s in blind for w in s["walls"])
    assert all(np.allclose(s["belief_change"], 0, atol=1e-6) for s in blind)  # nothing of the frame reaches b_t
    assert any(max(s["belief_change"]) > 1e-3 for s in seeing)
    assert any(not np.allclose(s["goal_mirrored"], s["p"], atol=5e-4) for s in seeing)
    for k in ("goal_embed.weight", "pg_embed.weight"):  # now blind to the goal as well: mirroring it changes nothing
        ckpt["policy"][k] = torch.zeros_like(ckpt["policy"][k])
    torch.save(ckpt, tmp_path / "goalless.pt")
    goalless = W.wall_response(cfg, tmp_path / "goalless.pt", num_episodes=2)
    assert all(np.allclose(s["goal_mirrored"], s["p"], atol=1e-6) for s in goalless)


def test_summary_and_table_count_by_hand(tmp_path):
    def step(ep, action, hit, room, p_fwd, walls):
        return {"scene_id": "a", "episode_id": ep, "success": 0.0, "action": action, "collided": hit,
                "clearance": room, "p": [0, p_fwd, 1 - p_fwd, 0], "walls": [[0, w, 1 - w, 0] for w in walls],
                "belief_change": [0.1 * action, 0, 0, 0], "goal_mirrored": [0, 1 - p_fwd, p_fwd, 0]}

    four = [0.1, 0.2, 0.3, 0.4]
    steps = [step("1", 1, True, 0.3, 0.8, four), step("1", 2, False, 0.3, 0.4, four),
             step("2", 1, False, 2.0, 0.6, [0.5] * 4), step("2", 1, False, 0.4, 0.2, [0.5] * 4)]
    row = W.summary(steps)
    assert row["steps"] == 4 and row["episodes"] == 2
    assert row["P(forward) %"] == 50.0  # (0.8 + 0.4 + 0.6 + 0.2) / 4
    assert row["frames with a wall < 0.43 m %"] == 75.0 and row["P(forward) there %"] == pytest.approx(46.7)
    assert row["their forward moves blocked %"] == 50.0  # of the two forward moves from a near wall, one hit
    assert row["own frame vs 0.2 m wall: total variation %"] == 35.0  # (0.7 + 0.3 + 0.1 + 0.3) / 4
    assert row["belief moved by the 0.2 m wall %"] == 12.5  # (0.1 + 0.2 + 0.1 + 0.1) / 4
    assert row["goal vs mirrored goal: total variation %"] == 40.0  # |2 p - 1|: (0.6 + 0.2 + 0.2 + 0.6) / 4
    assert row["P(forward), wall at 0.2 m %"] == 30.0 and row["P(forward), wall at 2 m %"] == 45.0
    W.write(tmp_path / "x" / "seed0", steps[:2])
    W.write(tmp_path / "x" / "seed1", steps[2:])
    (got,) = W.table(tmp_path, ["x"]).to_dict("records")
    assert got["seeds"] == 2 and got["P(forward) %"] == 50.0
    assert W.table(tmp_path, ["x"], by_seed=True)[["seeds", "P(forward) %"]].values.tolist() == [["seed0", 60.0],
                                                                                                ["seed1", 40.0]]
    with pytest.raises(Exception, match="no seed"):
        W.table(tmp_path, ["y"])


def test_the_encoders_map_changes_little_between_walls_that_fill_the_view():
    """The committed semi-idealized mini encoder (64x64, HFOV 70, noise-free): the floor shows below a wall from
    1.26 m on, so the 0.2, 0.5 and 1 m walls are uniform frames, one a scale of another, which the backbone's
    GroupNorm all but removes; the 2 m wall shows the floor (results/probes/README.md §6: 0.04 % against 3.9 %)."""
    root = Path(__file__).resolve().parents[1]
    cfg = load_config(root / "paper_configs/mini/semi_idealized/aux_ib.yaml",
                      [f"train.encoder_path={root / 'results/mini/pretrain/semi_idealized/seed0/encoder.pt'}"])
    change = W.map_change(cfg)
    assert list(change) == list(W.WALLS) and change[W.WALLS[0]] == 0.0
    assert max(change[0.5], change[1.0]) < 1e-3 < 1e-2 < change[2.0]
