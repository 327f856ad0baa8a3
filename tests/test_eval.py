"""`replicate eval` on a tiny checkpoint: what the policy is given (no GPS, no compass, no pointgoal_with_gps:
docs/agent.md §3, the IB latent comes from the prior at eval), the realistic noise at eval, a scratch-encoder
checkpoint (docs/agent.md §8), and the episode-count cap (episodes in file order, docs/agent.md §1). Expectations
come from the episode files and the actions' nominal geometry, read here independently of the kit's code."""

import gzip
import json
import math
import os

import numpy as np
import pytest
import torch
from cli_proc import cli
from kits import tiny_data

from replicate.agent.policy import Policy
from replicate.config import load_config
from replicate.train.evaluate import evaluate
from replicate.train.trainer import train

PRIVILEGED = {"gps", "compass", "pointgoal_with_gps"}  # training-only sensors (docs/simulator.md §4.4, agent.md §3)
VAL = 6  # one val scene (3 scenes split 1/1/1) x 6 episodes


@pytest.fixture(scope="module")
def kit(tmp_path_factory):
    """Scenes, episodes (val: 6) and one IB + aux agent with a scratch encoder trained for 32 frames."""
    root = tmp_path_factory.mktemp("eval")
    mp = pytest.MonkeyPatch()
    mp.setenv("REPLICATE_CACHE", str(root / "cache"))
    sets = tiny_data(root, [f"episodes.per_scene={{train: 4, val: {VAL}, test: 2}}"])
    train(load_config(None, [*sets, "agent.encoder=scratch", "train.total_frames=32"]), root / "run", "train")
    yield root, sets, root / "run" / "checkpoint.pt"
    mp.undo()


def split_ids(root, split="val"):
    """(scene_id, episode_id) of the split's episodes in file order, read straight from the habitat json.gz."""
    data = json.loads(gzip.decompress((root / "episodes" / split / f"{split}.json.gz").read_bytes()))
    return [(e["scene_id"], str(e["episode_id"])) for e in data["episodes"]]


def records(folder, split="val"):
    return [json.loads(x) for x in (folder / f"eval_{split}_episodes.jsonl").read_text().splitlines()]


class Spy:
    """Wraps Policy.act and Policy.forward: the keys of every obs dict they get (read three ways: iteration,
    .items(), {**obs}), the policy object, and the depth frames act was given."""

    def __init__(self, monkeypatch):
        self.act_keys, self.forward_keys, self.policies, self.depth = [], [], [], []
        act, forward = Policy.act, Policy.forward

        def keys(obs):
            return set(obs) | {k for k, _ in obs.items()} | set({**obs})

        def spy_act(policy, obs, *args, **kwargs):
            self.act_keys.append(keys(obs))
            self.policies.append(policy)
            self.depth.append(obs["depth"].cpu().numpy().copy())
            return act(policy, obs, *args, **kwargs)

        def spy_forward(policy, obs, *args, **kwargs):
            self.forward_keys.append(keys(obs))
            return forward(policy, obs, *args, **kwargs)

        monkeypatch.setattr(Policy, "act", spy_act)
        monkeypatch.setattr(Policy, "forward", spy_forward)


def test_eval_gives_the_policy_no_privileged_sensor_at_any_step(kit, tmp_path, monkeypatch):
    root, sets, ckpt = kit
    spy = Spy(monkeypatch)
    evaluate(load_config(None, sets), ckpt, tmp_path, "val")
    recs = records(tmp_path)
    # one act per env step: at least as many calls as the longest episode has steps, each one forward
    assert len(spy.act_keys) >= max(r["steps"] for r in recs) and len(spy.forward_keys) == len(spy.act_keys)
    for t, k in enumerate(spy.act_keys):
        assert not k & PRIVILEGED, f"step {t}: the policy was given {sorted(k & PRIVILEGED)}"
        assert {"depth", "pointgoal"} <= k
    for k in spy.forward_keys:
        assert not k & PRIVILEGED


def _wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def test_eval_under_the_realistic_noise_moves_and_senses_with_noise(kit, tmp_path, monkeypatch):
    import replicate.task.env as env_module

    root, sets, ckpt = kit
    table = tmp_path / "table.npy"  # a generated table (f = 1 everywhere), not habitat's
    np.save(table, np.ones((80, 400), np.float32))
    moves = []
    apply = env_module.apply_action

    def spy_apply(grid, position, yaw, action, **kw):
        out = apply(grid, position, yaw, action, **kw)
        moves.append((int(action), float(yaw), float(out[1]), kw.get("noise") is not None))
        return out

    monkeypatch.setattr(env_module, "apply_action", spy_apply)
    spy = Spy(monkeypatch)
    runs = {}
    for name, extra in (("clean", []), ("clean_again", []),
                        ("noisy", ["sim.actuation=pyrobot", "sim.redwood=v017_cuda", f"sim.redwood_table={table}",
                                   "sim.allow_sliding=false"])):
        moves.clear()
        n_frames = len(spy.depth)
        summary = evaluate(load_config(None, [*sets, *extra]), ckpt, tmp_path / name, "val")
        runs[name] = summary, records(tmp_path / name), list(moves), spy.depth[n_frames]  # first frame: same pose
    (clean, clean_recs, clean_moves, clean_depth), (_, again_recs, _, _) = runs["clean"], runs["clean_again"]
    noisy, noisy_recs, noisy_moves, noisy_depth = runs["noisy"]
    assert clean["setting"] == {"allow_sliding": True, "actuation": "none", "redwood": "off"}
    assert noisy["setting"] == {"allow_sliding": False, "actuation": "pyrobot", "redwood": "v017_cuda"}
    assert clean_recs == again_recs  # same checkpoint, same seed: the same episodes step for step
    assert noisy_recs != clean_recs and len(noisy_recs) == len(clean_recs) == VAL

    # actuation: noise-free turns are exactly +-30 deg, a forward step keeps the heading (docs/simulator.md §3.4)
    nominal = {0: 0.0, 1: 0.0, 2: math.radians(30), 3: -math.radians(30)}
    assert not any(m[3] for m in clean_moves) and all(m[3] for m in noisy_moves)
    assert all(abs(_wrap(b - a - nominal[act])) < 1e-9 for act, a, b, _ in clean_moves)
    off = [abs(_wrap(b - a - nominal[act])) for act, a, b, _ in noisy_moves if act != 0]
    assert off and max(off) > 1e-3  # pyrobot's rotation noise: no move hits its nominal heading exactly

    # depth: the same first pose; Redwood's output is 35.130 * 8 / q for an integer q (docs/simulator.md §2.2)
    assert clean_depth.shape == noisy_depth.shape and not np.array_equal(clean_depth, noisy_depth)

    def on_lattice(x):
        d = 0.1 + 9.9 * x.astype(np.float64)  # undo the [0, 1] normalization (min 0.1 m, max 10 m)
        d = d[(x > 0.01) & (x < 0.99)]
        k = 35.130 * 8 / d
        return d.size, np.mean(np.abs(k - np.rint(k)) < 0.02)

    n, share = on_lattice(noisy_depth)
    assert n > 0 and share == 1.0
    n, share = on_lattice(clean_depth)
    assert n > 0 and share < 0.5  # a plain render is not quantized


def test_eval_of_a_scratch_encoder_checkpoint(kit, tmp_path, monkeypatch):
    root, sets, ckpt = kit
    saved = torch.load(ckpt, weights_only=True)
    assert saved["config"]["agent"]["encoder"] == "scratch"
    spy = Spy(monkeypatch)
    # the eval config keeps the default agent (encoder=pretrained, no encoder_path): the checkpoint's agent is used
    summary = evaluate(load_config(None, sets), ckpt, tmp_path, "val")
    policy = spy.policies[0]
    assert policy.cfg.encoder == "scratch" and not policy.encoder.frozen
    state = policy.state_dict()
    assert set(state) == set(saved["policy"])
    for k, v in saved["policy"].items():  # every weight, the trained backbone included, as saved
        assert torch.equal(state[k].cpu(), v), k
    recs = records(tmp_path)
    assert summary["episodes"] == len(recs) == VAL
    assert sorted((r["scene_id"], r["episode_id"]) for r in recs) == sorted(split_ids(root))
    from replicate.train.runs import code_hash  # the summary names the code that evaluated it (docs/grid.md §3)
    assert json.loads((tmp_path / "eval_val.json").read_text())["code_hash"] == code_hash()


@pytest.mark.parametrize("n,num_envs,via", [
    (2, 4, "arg"),  # fewer episodes than envs
    (4, 2, "arg"),
    (4, 2, "config"),
    (9, 2, "arg"),  # more than the split holds: all of them
    (0, 3, "config"),  # 0 = the whole split
])
def test_eval_episode_cap_gives_the_first_n_episodes_in_split_order(kit, tmp_path, n, num_envs, via):
    root, sets, ckpt = kit
    cfg = load_config(None, [*sets, f"eval.num_envs={num_envs}"] + ([f"eval.num_episodes={n}"] if via == "config"
                                                                     else []))
    summary = evaluate(cfg, ckpt, tmp_path, "val", n if via == "arg" else None)
    want = split_ids(root)[:n] if n else split_ids(root)
    recs = records(tmp_path)
    assert summary["episodes"] == len(recs) == len(want) == (min(n, VAL) if n else VAL)
    assert [(r["scene_id"], r["episode_id"]) for r in recs] == want


def test_eval_command_episodes_option(kit, tmp_path):
    root, sets, ckpt = kit
    args = [a for s in sets for a in ("--set", s)]
    r = cli("eval", str(ckpt), *args, "--episodes", "3", "--out", str(tmp_path), "--json", "--trace", "2",
            timeout=240, env={**os.environ, "REPLICATE_CACHE": str(root / "cache")})
    assert r.returncode == 0, r.stderr[-2000:]
    printed = json.loads(r.stdout.strip().splitlines()[-1])
    assert printed["episodes"] == 3 and printed["frames"] == 32  # the checkpoint's training frames (32: `kit`)
    assert [(x["scene_id"], x["episode_id"]) for x in records(tmp_path)] == split_ids(root)[:3]
    traced = json.loads(gzip.decompress((tmp_path / "trajectories.json.gz").read_bytes()))  # --trace 2: as a cell
    assert traced["frames"] == 32 and [(t["scene_id"], t["episode_id"]) for t in traced["episodes"]] == \
        split_ids(root)[:2]
    assert all(len(t["believed"]) == t["steps"] for t in traced["episodes"])  # an aux agent: its belief too
    assert "trajectories" not in json.loads((tmp_path / "eval_val.json").read_text())  # kept once, not twice
    r = cli("eval", str(ckpt), *args, "--episodes", "3", "--out", str(tmp_path / "t"), "--trace", "2", timeout=240,
            env={**os.environ, "REPLICATE_CACHE": str(root / "cache")})  # without --json: a table, and the files
    summary = json.loads((tmp_path / "t" / "eval_val.json").read_text())
    row = [ln.split() for ln in r.stdout.splitlines() if ln.strip().startswith("success")][0]  # the table's row
    assert row == ["success", f"{summary['success']['mean']:.4f}", "±", f"{summary['success']['half95']:.4f}"]
    assert "± 95 % half-width" in r.stdout and str(tmp_path / "t" / "trajectories.json.gz") in r.stdout
    assert "the paths of 2 episode(s)" in r.stdout and str(tmp_path / "t" / "eval_val_episodes.jsonl") in r.stdout
    r = cli("eval", str(ckpt), *args, "--trace", "-1", "--out", str(tmp_path / "neg"), timeout=240,
            env={**os.environ, "REPLICATE_CACHE": str(root / "cache")})
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "--trace" in r.stderr, r.stderr
    assert not (tmp_path / "neg").exists()
    r = cli("eval", str(ckpt), *args, "--episodes", "-1", "--out", str(tmp_path / "neg"), timeout=240,
            env={**os.environ, "REPLICATE_CACHE": str(root / "cache")})
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith("error:") and "--episodes" in lines[0], \
        r.stderr
    assert not (tmp_path / "neg").exists()


def test_eval_of_a_run_folder_uses_the_runs_own_config(kit, tmp_path):
    """`replicate eval RUN`: a run folder, no --config, no --set: RUN/config.yaml gives the sizes and
    data, so a 32x32 tiny run evaluates as it was trained; a misspelt --split names the splits there are."""
    root, sets, ckpt = kit
    env = {**os.environ, "REPLICATE_CACHE": str(root / "cache")}
    r = cli("eval", str(ckpt.parent), "--episodes", "2", "--out", str(tmp_path), "--json", timeout=240, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    assert json.loads(r.stdout.strip().splitlines()[-1])["episodes"] == 2
    assert [(x["scene_id"], x["episode_id"]) for x in records(tmp_path)] == split_ids(root)[:2]
    r = cli("eval", str(ckpt.parent), "--split", "vall", "--out", str(tmp_path / "bad"), timeout=240, env=env)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "no 'vall' split" in lines[0] and \
        "it has test, train, val" in lines[0], r.stderr


def test_a_snapshot_is_read_with_its_runs_config(kit):
    """RUN/snapshots/frames_N.pt: the run's config.yaml is the folder above (a snapshot evaluated with the defaults
    would be scored at 640x360 in the semi-idealized setting whatever the run was)."""
    import shutil

    from replicate.train.runs import resolve_run

    root, sets, ckpt = kit
    snap = ckpt.parent / "snapshots" / "frames_0000000032.pt"
    snap.parent.mkdir(exist_ok=True)
    shutil.copy(ckpt, snap)
    cfg, path = resolve_run(snap)
    assert path == snap and (cfg.sim.width, cfg.sim.height) == (16, 16)
    assert load_config(ckpt.parent / "config.yaml") == cfg


def test_video_of_a_run_folder_is_a_playable_mp4_and_gif(kit, tmp_path):
    """`replicate video RUN --episode 1 --gif`: one frame per action (the depth it acted on), then the end pose held
    for a second, read back from the files."""
    import imageio.v3 as iio

    from replicate.analysis.video import FPS, record
    from replicate.train.runs import resolve_run

    root, sets, ckpt = kit
    args = [a for s in sets for a in ("--set", s)]
    out = tmp_path / "ep1.mp4"
    r = cli("video", str(ckpt.parent), "--episode", "1", *args, "--out", str(out), "--gif", timeout=300,
            env={**os.environ, "REPLICATE_CACHE": str(root / "cache")})
    assert r.returncode == 0, r.stderr[-2000:]
    cfg, _ = resolve_run(ckpt.parent, None, sets)
    rec = record(cfg, ckpt, 1)
    assert len(rec["depth"]) == rec["steps"] and rec["believed"].shape == (rec["steps"], 2)
    mp4, gif = iio.imread(out, index=None), iio.imread(out.with_suffix(".gif"), index=None)
    assert mp4.shape[0] == rec["steps"] + 1 + FPS
    assert gif.shape[0] == rec["steps"] + 1  # the GIF writer merges the repeated last frames into one longer frame
    assert mp4.shape[1:] == (320, 640, 3) and gif.shape[1:3] == (320, 640)
    bad = cli("video", str(ckpt.parent), "--episode", "99", *args, timeout=300,
              env={**os.environ, "REPLICATE_CACHE": str(root / "cache")})
    assert bad.returncode == 2 and "--episode 99" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1


def test_eval_its_trace_and_the_video_run_each_episode_the_same_way(kit, tmp_path):
    """docs/grid.md §3: one run, episode and seed give the same actions, path and outcome in `replicate eval`, in
    `eval --trace` and in `replicate video`. Two eval envs for 6 episodes, so most episodes are an env's second or
    third: a video that ran its episode alone, with draws of its own, took other actions (1 step against 10 seen)."""
    from replicate.analysis.video import record

    root, sets, ckpt = kit
    cfg = load_config(None, [*sets, "eval.num_envs=2"])
    evaluate(cfg, ckpt, tmp_path, "val")
    traced = evaluate(cfg, ckpt, None, "val", trace=VAL)["trajectories"]
    plain = records(tmp_path)
    assert [(t["scene_id"], t["episode_id"]) for t in traced] == split_ids(root) == \
        [(r["scene_id"], r["episode_id"]) for r in plain]
    for k, (r, t) in enumerate(zip(plain, traced)):
        assert {key: t[key] for key in r} == r and len(t["actions"]) == r["steps"]
        v = record(cfg, ckpt, k)
        assert (v["steps"], v["success"], v["spl"], v["actions"]) == (r["steps"], r["success"], r["spl"], t["actions"])
        assert v["true"].tolist() == t["agent"] and v["believed"].tolist() == t["believed"]
        assert len(v["depth"]) == r["steps"]
