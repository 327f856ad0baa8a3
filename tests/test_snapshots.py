"""Kept snapshots (results/probes/README.md §8): the frozen backbone is dropped and checked on the way back, the rest
comes back within float16's rounding, and the wall probe plays the same steps on the kept copy as on the original."""

from __future__ import annotations

import dataclasses

import pytest
import torch
from test_trace_track import tiny  # noqa: F401  (the module fixture: 3 scenes, a 16-frame scratch run)

from replicate.agent.policy import build_policy
from replicate.analysis import snapshots as S
from replicate.analysis import wall_probe as W
from replicate.config import load_config
from replicate.errors import KitError
from replicate.io import load_checkpoint


@pytest.fixture(scope="module")
def frozen(tiny, tmp_path_factory):  # noqa: F811
    """The tiny run's weights as a checkpoint of a frozen-backbone agent: its backbone written as an encoder.pt and
    named by the config's train.encoder_path, as a pretrained cell's snapshot would."""
    root, sets = tiny
    out = tmp_path_factory.mktemp("kept")
    ckpt = load_checkpoint(root / "run" / "checkpoint.pt")
    cfg = load_config(None, [*sets, "agent.encoder=scratch"])
    policy = build_policy(cfg)
    policy.load_state_dict(ckpt["policy"])
    torch.save({"backbone": policy.backbone_state_dict(), "agent": dataclasses.asdict(cfg.agent), "frames": 0},
               out / "encoder.pt")
    ckpt["policy"]["actor.weight"] *= 3000  # the actor's init (gain 0.01) answers everything near-uniformly
    ckpt["config"]["agent"]["encoder"] = "pretrained"
    ckpt["config"]["train"]["encoder_path"] = str(out / "encoder.pt")
    torch.save(ckpt, out / "frames_0000000016.pt")
    return out, ckpt, load_config(None, [*sets, "agent.encoder=pretrained", f"train.encoder_path={out / 'encoder.pt'}",
                                         "eval.num_envs=2"])


def test_a_kept_snapshot_drops_the_backbone_and_comes_back_within_float16(frozen, tmp_path):
    out, ckpt, _ = frozen
    kept = S.keep(out / "frames_0000000016.pt", tmp_path / "kept.pt")
    state = load_checkpoint(kept)
    assert S.is_kept(kept) and not S.is_kept(out / "frames_0000000016.pt")
    assert not any(k.startswith("encoder.backbone.") for k in state["policy"])
    assert any(k.startswith("encoder.compression.") for k in state["policy"])  # it trains: it stays
    assert {v.dtype for v in state["policy"].values() if v.is_floating_point()} == {torch.float16}
    back = load_checkpoint(S.expand(kept, tmp_path))["policy"]
    assert set(back) == set(ckpt["policy"])
    for k, v in ckpt["policy"].items():
        if k.startswith("encoder.backbone."):
            assert torch.equal(back[k], v), k  # from encoder.pt, exactly
        elif v.is_floating_point():
            assert back[k].dtype == v.dtype and torch.allclose(back[k], v, rtol=1e-3, atol=1e-4), k
    assert kept.stat().st_size < 0.6 * (out / "frames_0000000016.pt").stat().st_size


def test_the_wall_probe_plays_the_same_steps_on_the_kept_copy(frozen, tmp_path):
    out, _, cfg = frozen
    kept = S.keep(out / "frames_0000000016.pt", tmp_path / "kept.pt")
    path, tmp = S.loadable(kept)
    assert tmp is not None and S.loadable(out / "frames_0000000016.pt") == (out / "frames_0000000016.pt", None)
    mine = W.wall_response(cfg, path, num_episodes=2)
    theirs = W.wall_response(cfg, out / "frames_0000000016.pt", num_episodes=2)
    assert [s["action"] for s in mine] == [s["action"] for s in theirs]
    assert max(abs(a - b) for s, t in zip(mine, theirs) for a, b in zip(s["p"], t["p"])) < 2e-3
    assert max(max(s["p"]) for s in theirs) > 0.5  # a policy that chooses: the same steps are not a given


def test_a_kept_snapshot_refuses_another_backbone_and_a_trained_one(frozen, tiny, tmp_path):  # noqa: F811
    out, ckpt, _ = frozen
    kept = S.keep(out / "frames_0000000016.pt", tmp_path / "kept.pt")
    state = load_checkpoint(kept)
    state["encoder_sha256"] = "0" * 64  # as if trained on another encoder.pt than the one its config names
    torch.save(state, tmp_path / "other.pt")
    with pytest.raises(KitError, match="is another file"):
        S.expand(tmp_path / "other.pt", tmp_path)
    state["encoder_sha256"], state["policy"]["nope.weight"] = S.load_checkpoint(kept)["encoder_sha256"], \
        torch.zeros(1)
    torch.save(state, tmp_path / "foreign.pt")
    with pytest.raises(KitError, match="an unknown nope.weight"):
        S.expand(tmp_path / "foreign.pt", tmp_path)
    with pytest.raises(KitError, match="only a frozen one can be dropped"):
        S.keep(tiny[0] / "run" / "checkpoint.pt", tmp_path / "scratch.pt")
