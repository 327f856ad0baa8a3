"""Two run outputs beside the metrics: the agent's path that eval keeps for the top-down figure (Fig. A8,
docs/grid.md §3), and the optional Weights & Biases mirror of the TensorBoard log (docs/grid.md §7)."""

from __future__ import annotations

import json
import sys
import types

import numpy as np
import pytest
from test_train import TINY

from replicate.config import load_config
from replicate.train import grad_groups


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    from replicate.sim.scenes import write_scene_set
    from replicate.task.episodes import make_episodes
    from replicate.train.trainer import train

    root = tmp_path_factory.mktemp("trace")
    mp = pytest.MonkeyPatch()
    mp.setenv("REPLICATE_CACHE", str(root / "cache"))
    sets = [*TINY, f"data.scenes_dir={root / 'scenes'}", f"data.episodes_dir={root / 'episodes'}"]
    write_scene_set(root / "scenes", "mini", 3, 0)
    make_episodes(load_config(None, sets), root / "scenes", root / "episodes")
    train(load_config(None, [*sets, "agent.encoder=scratch", "train.total_frames=16"]), root / "run", "train")
    yield root, sets
    mp.undo()


def test_traced_paths_start_at_the_episode_start_and_end_at_the_measured_distance(tiny):
    from replicate.sim.world import World
    from replicate.task.episodes import split_episodes
    from replicate.train.evaluate import evaluate

    root, sets = tiny
    cfg = load_config(None, [*sets, "agent.encoder=scratch", "eval.num_envs=2"])
    summary = evaluate(cfg, root / "run" / "checkpoint.pt", None, trace=3)
    episodes = {(e.scene_id, e.episode_id): e for e in split_episodes(cfg.data.episodes_dir, "val")}
    world = World(cfg.sim, cfg.data.scenes_dir)
    assert len(summary["trajectories"]) == 3  # the split's first three, in the split's order
    assert [t["episode_id"] for t in summary["trajectories"]] == [e.episode_id for e in list(episodes.values())[:3]]
    for t in summary["trajectories"]:
        ep = episodes[(t["scene_id"], t["episode_id"])]
        path = np.array(t["agent"])
        assert len(path) == t["steps"] + 1  # the start, then one position per action
        assert np.allclose(path[0], np.asarray(ep.start_position)[[0, 2]], atol=1e-3)
        steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
        assert steps.max() <= cfg.sim.forward_step + 2e-3  # noise-free actions: at most one 0.25 m step each
        assert steps.sum() == pytest.approx(t["path_length"], abs=5e-3 * len(path))  # habitat's path length
        field = world.get(ep.scene_id).grid.distance_field(np.asarray(ep.goal_position), cfg.sim.geodesic_upsample)
        end = np.array([path[-1][0], ep.start_position[1], path[-1][1]])
        assert field.distance(end) == pytest.approx(t["distance_to_goal"], abs=0.02)
        # one action and one hit flag a step; noise-free, a free forward moves 0.25 m, a turn or STOP not at all
        acts, hit = np.array(t["actions"]), np.array(t["collided"])
        assert len(acts) == len(hit) == t["steps"] and hit.sum() == t["collisions"]
        assert np.allclose(steps[(acts == 1) & ~hit], cfg.sim.forward_step, atol=2e-3)
        assert np.allclose(steps[acts != 1], 0.0) and not hit[acts != 1].any()
        assert (acts[:-1] != 0).all() and (acts[-1] == 0) == (t["steps"] < cfg.task.max_episode_steps)


def test_an_agent_that_only_moves_forward_is_traced_into_the_wall(tiny, monkeypatch):
    """Forward at every step until the step limit: every action is 1, the hit flags add up to the episode's
    collision count (its last step included, which eval reads once the episode has ended and, with 4 episodes on 2
    envs, the next has begun), a free step moves 0.25 m and a blocked one less."""
    import torch

    from replicate.agent.policy import Policy
    from replicate.train.evaluate import evaluate

    act = Policy.act
    monkeypatch.setattr(Policy, "act", lambda self, *a, **k: {**(o := act(self, *a, **k)),
                                                               "actions": torch.ones_like(o["actions"])})
    root, sets = tiny
    cfg = load_config(None, [*sets, "agent.encoder=scratch", "eval.num_envs=2", "task.max_episode_steps=40"])
    for t in evaluate(cfg, root / "run" / "checkpoint.pt", None, num_episodes=4, trace=4)["trajectories"]:
        hit, steps = np.array(t["collided"]), np.linalg.norm(np.diff(np.array(t["agent"]), axis=0), axis=1)
        assert t["actions"] == [1] * 40 and t["steps"] == 40 and hit.sum() == t["collisions"] > 0 and hit[-1]
        assert np.allclose(steps[~hit], cfg.sim.forward_step, atol=2e-3) and (steps[hit] < 0.249).all()


def test_an_aux_agents_traced_belief_is_where_its_gps_head_puts_it_at_each_step(tiny, monkeypatch, tmp_path):
    """A GPS head that reads [forward0, right0] = [1, 2] at every step puts the agent 1 m along its start heading
    and 2 m to its right: start + (-sin y, -cos y) + 2 (cos y, -sin y) in (x, z), one point per action taken (none
    for the end); a run without the aux losses keeps no belief."""
    import math

    import torch

    from replicate.agent.policy import Policy
    from replicate.task.episodes import split_episodes
    from replicate.train.evaluate import evaluate
    from replicate.train.trainer import train

    act = Policy.act

    def reads_1_2(self, *a, **k):
        out = act(self, *a, **k)
        return {**out, "gps_pred": torch.tensor([1.0, 2.0]).expand_as(out["gps_pred"])}
    monkeypatch.setattr(Policy, "act", reads_1_2)
    root, sets = tiny
    cfg = load_config(None, [*sets, "agent.encoder=scratch", "eval.num_envs=2"])
    trajectories = evaluate(cfg, root / "run" / "checkpoint.pt", None, trace=3)["trajectories"]
    episodes = {(e.scene_id, e.episode_id): e for e in split_episodes(cfg.data.episodes_dir, "val")}
    for t in trajectories:
        ep = episodes[(t["scene_id"], t["episode_id"])]
        y, (x0, _, z0) = ep.start_yaw, ep.start_position
        there = [x0 - math.sin(y) + 2 * math.cos(y), z0 - math.cos(y) - 2 * math.sin(y)]
        assert len(t["believed"]) == t["steps"] == len(t["agent"]) - 1
        assert np.allclose(t["believed"], [there] * t["steps"], atol=1e-3)
    no_aux = load_config(None, [*sets, "agent.encoder=scratch", "eval.num_envs=2", "agent.use_aux=false",
                                "train.total_frames=16"])
    train(no_aux, tmp_path / "no_aux", "train")  # the policy's switches come from its checkpoint
    traced = evaluate(no_aux, tmp_path / "no_aux" / "checkpoint.pt", None, trace=3)["trajectories"]
    assert len(traced) == 3 and not any("believed" in t for t in traced)

def test_track_mirrors_tensorboard_to_wandb_with_one_id_per_run(tiny, tmp_path, monkeypatch):
    from replicate.train.trainer import train

    calls = []
    fake = types.SimpleNamespace(init=lambda **kw: calls.append(("init", kw)), finish=lambda: calls.append(("end",)))
    monkeypatch.setitem(sys.modules, "wandb", fake)
    root, sets = tiny
    cfg = load_config(None, [*sets, "agent.encoder=scratch", "train.total_frames=16", "train.track=true",
                             "train.wandb_project=p"])
    train(cfg, tmp_path / "runs" / "r1", "train")
    (kind, kw), end = calls
    assert kind == "init" and end == ("end",)
    assert kw["project"] == "p" and kw["sync_tensorboard"] is True and kw["resume"] == "allow"
    assert kw["name"] == "runs/r1" and kw["config"]["train"]["track"] is True
    first_id = kw["id"]
    assert (tmp_path / "runs" / "r1" / "wandb_id").read_text().strip() == first_id
    cfg.train.total_frames = 32
    train(cfg, tmp_path / "runs" / "r1", "train", resume=True)  # a resumed run continues its W&B run
    assert calls[2][1]["id"] == first_id
    calls.clear()
    train(load_config(None, [*sets, "agent.encoder=scratch", "train.total_frames=16"]), tmp_path / "r2", "train")
    assert calls == []  # off by default


def test_tensorboard_groups_the_tags_and_holds_the_config(tiny, tmp_path):
    """charts/ (progress, schedules, training episodes), losses/, time/, as CleanRL groups them; the
    resolved config as text; the x axis is frames."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from replicate.train.trainer import train

    root, sets = tiny
    cfg = load_config(None, [*sets, "agent.encoder=scratch", "train.total_frames=32", "train.grad_log_every=2"])
    train(cfg, tmp_path / "r", "train")
    acc = EventAccumulator(str(tmp_path / "r" / "tb"), size_guidance={"tensors": 0}).Reload()
    tags = set(acc.Tags()["scalars"])
    assert {"charts/window_success", "charts/lr", "charts/fps", "losses/value_loss", "losses/information",
            "time/time_sim", "grads/clip_coef", "grads/grad_norm"} <= tags and not any("/" not in t for t in tags)
    assert [e.step for e in acc.Scalars("losses/value_loss")] == [16, 32]
    # docs/agent.md §14: the loss groups' gradients on every 2nd update only, in log.jsonl and TensorBoard alike
    assert {f"grads/{k}" for k in grad_groups.keys()} <= tags
    assert [e.step for e in acc.Scalars("grads/grad_aux")] == [32]
    logged = [json.loads(x) for x in (tmp_path / "r" / "log.jsonl").read_text().splitlines()]
    assert ["grad_aux" in r for r in logged] == [False, True]
    assert logged[1]["grad_aux"] == pytest.approx(acc.Scalars("grads/grad_aux")[0].value, rel=1e-5)
    text = [t for t in acc.Tags()["tensors"] if t.startswith("config")]
    assert text and "total_frames: 32" in acc.Tensors(text[0])[0].tensor_proto.string_val[0].decode()


def test_tensorboard_hparams_tab_holds_the_dotted_config_and_the_eval_metrics(tiny, tmp_path):
    """The HParams plugin's session start holds every config key as a dotted name with its value (a number as a
    number, a bool or list as its YAML text), and its experiment names the val evals' tags as the metrics."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    from tensorboard.plugins.hparams import plugin_data_pb2

    from replicate.train.trainer import train

    root, sets = tiny
    cfg = load_config(None, [*sets, "agent.encoder=scratch", "train.total_frames=32", "agent.beta=2.5"])
    train(cfg, tmp_path / "r", "train")
    acc = EventAccumulator(str(tmp_path / "r" / "tb"), size_guidance={"tensors": 0}).Reload()
    data = {t: plugin_data_pb2.HParamsPluginData.FromString(c) for t, c in
            acc.PluginTagToContent("hparams").items()}
    start = data["_hparams_/session_start_info"].session_start_info.hparams
    assert start["agent.beta"].number_value == 2.5 and start["train.total_frames"].number_value == 32
    assert start["agent.encoder"].string_value == "scratch"
    assert start["train.track"].string_value == "false"  # a bool as YAML text, not 0.0
    assert {k for k in start if "." not in k} == {"seed"}  # the one top-level key; the rest under their sections
    metrics = [m.name.tag for m in data["_hparams_/experiment"].experiment.metric_infos]
    assert metrics[:2] == ["eval/success", "eval/spl"] and "charts/window_success" in metrics
