"""The diagnostic scripts under scripts/: the true-goal replacement by hand values, self_tracking on a tiny run."""

import importlib.util
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from replicate.errors import KitError

SCRIPTS = Path(__file__).resolve().parent.parent / "scripts"
LAB = SCRIPTS.parent / "docs" / "history" / "scripts"  # the lab scripts behind docs/history/, beside what they made


def load(name):
    spec = importlib.util.spec_from_file_location(name, LAB / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_oracle_goal_is_the_true_goal_in_the_agent_frame():
    """A goal 1 m ahead of the start; after a 90-degree left turn (compass +pi/2) it lies 1 m to the right:
    [forward, right] = (0, 1). With compass 0 the start-frame vector is returned unchanged."""
    og = load("oracle_goal")
    og._last_obs["obs"] = {"pointgoal_with_gps": torch.tensor([[1.0, 0.0], [2.0, -1.0]]),
                           "compass": torch.tensor([[math.pi / 2], [0.0]])}
    pg = og.true_goal(None, torch.zeros(2, 2), torch.zeros(2, 2), torch.zeros(2, 1))
    torch.testing.assert_close(pg, torch.tensor([[0.0, 1.0], [2.0, -1.0]]), atol=1e-6, rtol=0)
    og._last_obs["obs"] = {"pointgoal_with_gps": torch.zeros(1, 2)}  # eval-time input: no compass
    with pytest.raises(KitError, match="privileged"):
        og.true_goal(None, torch.zeros(1, 2), torch.zeros(1, 2), torch.zeros(1, 1))


def test_self_tracking_reports_exact_clean_steps(tmp_path, monkeypatch):
    """On a tiny trained run: every table is printed, and a clean forward step is exactly 0.25 m long
    (noise-free actuation, docs/simulator.md §3)."""
    from replicate.config import dump_config, load_config
    from replicate.sim.scenes import write_scene_set
    from replicate.task.episodes import make_episodes
    from replicate.train.trainer import train

    monkeypatch.setenv("REPLICATE_CACHE", str(tmp_path / "cache"))
    sets = ["sim.width=16", "sim.height=16", "agent.backbone_planes=4", "agent.backbone_groups=2",
            'agent.compression_channels="4"', "agent.visual_dim=16", "agent.flow_hidden=16", "agent.flow_dim=8",
            "agent.hidden=16", "agent.aux_hidden=8", "agent.trunk_dim=16", "agent.ib_hidden=16", "ppo.num_envs=2",
            "ppo.num_steps=8", "ppo.ppo_epochs=1", "train.total_frames=16", "agent.encoder=scratch",
            "episodes.per_scene={train: 4, val: 3, test: 3}",
            f"data.scenes_dir={tmp_path / 'scenes'}", f"data.episodes_dir={tmp_path / 'episodes'}"]
    cfg = load_config(None, sets)
    write_scene_set(tmp_path / "scenes", "mini", 3, 0)
    make_episodes(cfg, tmp_path / "scenes", tmp_path / "episodes")
    train(cfg, tmp_path / "run")
    assert (tmp_path / "run" / "config.yaml").read_text() == dump_config(cfg)
    r = subprocess.run([sys.executable, str(LAB / "self_tracking.py"), str(tmp_path / "run"), "--steps", "40",
                        "--envs", "2"], capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "steps in episode" in r.stdout and "previous action" in r.stdout
    clean = [line for line in r.stdout.splitlines() if line.startswith("forward steps, clean")]
    assert clean and "true 0.250 m" in clean[0], r.stdout


TINY_YAML = """\
sim: {width: 16, height: 16}
agent: {backbone_planes: 4, backbone_groups: 2, avg_pool: 1, compression_channels: "4", visual_dim: 16,
        flow_hidden: 16, flow_dim: 8, hidden: 16, aux_hidden: 8, trunk_dim: 16, ib_hidden: 16, encoder: pretrained}
ppo: {num_envs: 2, num_steps: 8, ppo_epochs: 1}
train: {checkpoint_every: 2, total_frames: 32}
scenes: {preset: mini, count: 2}
episodes: {per_scene: {train: 4, val: 2, test: 2}}
data: {scenes_dir: DIR/scenes, episodes_dir: DIR/episodes}
"""


def _tiny_config(tmp_path):
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(TINY_YAML.replace("DIR", str(tmp_path)))
    return cfg


def _script(name, *args, tmp_path):
    env = {**__import__("os").environ, "REPLICATE_CACHE": str(tmp_path / "cache"), "PYTHON": sys.executable}
    return subprocess.run(["bash", str(SCRIPTS / name), *args], capture_output=True, text=True, env=env,
                          timeout=600)


def test_bench_compare_times_an_old_commit_and_this_checkout(tmp_path):
    """HEAD against this checkout on a tiny config: the data is made first, both sides print a bench line with
    the same episodes, and the summary line gives the speed-up; the temporary worktree is removed."""
    def worktrees():
        return subprocess.run(["git", "-C", str(SCRIPTS.parent), "worktree", "list"], capture_output=True,
                              text=True).stdout

    before = worktrees()
    r = _script("bench_compare.sh", "HEAD", "--config", str(_tiny_config(tmp_path)), "--repeat", "1",
                "--updates", "1", tmp_path=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    lines = r.stdout.splitlines()
    old, new = (json.loads(line.split(": ", 1)[1]) for line in lines if line.startswith(("old 1:", "new 1:")))
    assert old["workers"] == new["workers"] == 1 and old["updates"] == new["updates"] == 1
    assert old["episodes"] == new["episodes"]  # the same code and seed: the same training episodes
    assert lines[-1].startswith("frames/s (mean of 1): old ") and "x; ratio to the bound" in lines[-1]
    assert worktrees() == before


def test_same_learning_of_a_commit_with_itself_is_exactly_zero(tmp_path):
    """HEAD against itself (the same training code, seeds and encoder): every paired difference is 0."""
    out = tmp_path / "runs"
    r = _script("same_learning.sh", "HEAD", "--config", str(_tiny_config(tmp_path)), "--seeds", "0 1",
                "--frames", "48", "--out", str(out), tmp_path=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    rows = [line for line in r.stdout.splitlines() if line.startswith("| ") and "frames" not in line]
    assert rows and all(row.endswith("| +0.0000 ± 0.0000 |") for row in rows), r.stdout
    softspl = [float(row.split("|")[3]) for row in rows if "| softspl |" in row]
    assert softspl and max(softspl) > 0  # a metric that is not 0 anyway: the zeros are the same runs
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == ["new-s0", "new-s1", "old-s0", "old-s1"]
    again = _script("same_learning.sh", "HEAD", "--config", str(_tiny_config(tmp_path)), "--seeds", "0 1",
                    "--frames", "48", "--out", str(out), tmp_path=tmp_path)
    assert again.returncode == 0 and "seed" not in again.stderr  # finished runs are not trained again
