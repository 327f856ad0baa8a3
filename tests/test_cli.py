"""The command line end to end on tiny budgets: scenes -> episodes -> view -> bench, and one-line errors."""

import gzip
import json
import subprocess
import sys

import pytest


def run(*args, env_extra=None, tmp_path=None):
    import os
    env = dict(os.environ, REPLICATE_CACHE=str(tmp_path / "cache"))
    return subprocess.run([sys.executable, "-m", "replicate.cli", *args], capture_output=True, text=True, env=env,
                          timeout=300)


@pytest.fixture(scope="module")
def pipeline(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cli")
    scenes, eps = tmp / "scenes", tmp / "episodes"
    sets = ["--set", "episodes.per_scene={train: 3, val: 2, test: 2}", "--set", "scenes.count=3"]
    r1 = run("scenes", "--out", str(scenes), *sets, tmp_path=tmp)
    r2 = run("episodes", "--scenes", str(scenes), "--out", str(eps), *sets, tmp_path=tmp)
    return tmp, scenes, eps, r1, r2


def test_scenes_and_episodes_commands_write_habitat_files(pipeline):
    tmp, scenes, eps, r1, r2 = pipeline
    assert r1.returncode == 0, r1.stderr
    assert r2.returncode == 0, r2.stderr
    manifest = json.loads((scenes / "manifest.json").read_text())
    assert [s["split"] for s in manifest["scenes"]] == ["train", "val", "test"]
    data = json.loads(gzip.decompress((eps / "val" / "val.json.gz").read_bytes()))
    assert len(data["episodes"]) == 2
    e = data["episodes"][0]
    assert set(e) >= {"episode_id", "scene_id", "start_position", "start_rotation", "info", "goals"}
    assert (scenes / e["scene_id"]).is_file()


def test_view_writes_a_png(pipeline):
    tmp, scenes, eps, _, _ = pipeline
    out = tmp / "view.png"
    r = run("view", "--episodes", str(eps / "val" / "val.json.gz"), "--out", str(out), "--set",
            f"data.scenes_dir={scenes}", "--set", "sim.width=32", "--set", "sim.height=32", tmp_path=tmp)
    assert r.returncode == 0, r.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bench_sim_prints_json_last_line(tmp_path):
    r = run("bench", "sim", "--envs", "2", "--height", "16", "--width", "16", "--steps", "3", "--scenes", "1",
            "--json", tmp_path=tmp_path)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout.strip().splitlines()[-1])
    assert {"env_fps", "raycast_fps", "ratio"} <= set(res) and {"env_fps", "ratio", "cost"} <= set(res["noise"])
    assert res["ratio"] == pytest.approx(res["env_fps"] / res["raycast_fps"], rel=1e-2)



def test_bench_sim_times_agree_with_a_timing_made_here(tmp_path, monkeypatch):
    """bench sim's env_fps and raycast_fps against the same work timed here (frames = envs x steps, one
    cast_rays per step on the env's own rays): equal up to timing noise, so a factor 0.3-3 each way."""
    import dataclasses
    import time

    import numpy as np

    from replicate.bench import bench_sim
    from replicate.config import load_config
    from replicate.sim.scenes import generate_apartment
    from replicate.sim.world import World
    from replicate.task.env import VectorPointNavEnv
    from replicate.task.episodes import generate_episodes

    monkeypatch.setenv("REPLICATE_CACHE", str(tmp_path / "cache"))
    cfg = load_config(None, [])
    envs, size, steps = 8, 32, 40  # 8 envs: a per-env mis-scaling is 8x
    res = bench_sim(cfg, envs=envs, height=size, width=size, steps=steps, scenes=1, noise=False)

    sim = dataclasses.replace(cfg.sim, width=size, height=size, actuation="none", redwood="off")
    world = World(sim)
    loaded = world.add_mesh("bench_mini_0", generate_apartment(0, "mini"))  # the bench's scene 0 (seed 0)
    eps = generate_episodes(loaded.grid, "bench_mini_0", 25, np.random.default_rng(0), cfg.episodes.generator)
    env = VectorPointNavEnv(dataclasses.replace(cfg, sim=sim), eps, envs, 1, world)
    env.reset()
    rng = np.random.default_rng(1)
    for _ in range(3):  # warm-up
        env.step(rng.integers(1, 4, envs))
    env_s = ray_s = 0.0
    for _ in range(steps):
        a = rng.integers(1, 4, envs)
        t0 = time.perf_counter()
        env.step(a)
        env_s += time.perf_counter() - t0
        rays = env.camera.last_rays.copy()
        t0 = time.perf_counter()
        world.rays.cast_tensor(rays)["t_hit"].numpy()
        ray_s += time.perf_counter() - t0
    own_env, own_ray = envs * steps / env_s, envs * steps / ray_s
    assert 0.3 * own_env <= res["env_fps"] <= 3.0 * own_env, (res["env_fps"], own_env)
    assert 0.3 * own_ray <= res["raycast_fps"] <= 3.0 * own_ray, (res["raycast_fps"], own_ray)

@pytest.mark.parametrize("args,needle", [
    (["scenes", "--set", "sim.widht=3"], "unknown key 'sim.widht'"),
    (["episodes", "--scenes", "/nonexistent-dir"], "manifest.json not found"),
    (["view", "--episodes", "/nonexistent.json.gz"], "episodes file not found"),
    (["scenes", "--config", "/nonexistent.yaml"], "config file /nonexistent.yaml not found"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, needle):
    r = run(*args, tmp_path=tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], r.stderr


def test_progress_bar_counts_the_budget_that_ends_the_run():
    """The bar's share is max(frames / total_frames, minutes / max_minutes): a minute-limited run shows 50 %
    after half its minutes even with few frames, so the remaining-time column is right."""
    from rich.console import Console

    from replicate.config import load_config
    from replicate.experiments import progress_bar

    _progress = lambda cfg, label: progress_bar(cfg, label, Console(stderr=True))  # noqa: E731
    cfg = load_config(None, ["train.total_frames=1000", "train.max_minutes=2", "train.workers=1"])
    bar, update = _progress(cfg, "t")
    update({"frames": 100, "fps": 10.0, "elapsed_s": 60.0})  # 10 % of the frames, 50 % of the minutes
    assert bar.tasks[0].completed == pytest.approx(500) and bar.tasks[0].total == 1000
    update({"frames": 800, "fps": 10.0, "elapsed_s": 66.0})  # now the frames lead: 80 %
    assert bar.tasks[0].completed == pytest.approx(800)
    cfg = load_config(None, ["train.total_frames=1000", "train.max_minutes=0", "train.workers=1"])  # no minute limit
    bar, update = _progress(cfg, "t")
    update({"frames": 250, "fps": 10.0, "elapsed_s": 600.0})
    assert bar.tasks[0].completed == pytest.approx(250)
    assert "250/1,000 frames" in bar.tasks[0].fields["stats"]
