"""pretrain -> train -> eval on a tiny budget: run directories, resume without gaps, determinism, bad input."""

import gzip
import json
import math
import os
import signal
import time

import numpy as np
import pytest
import torch

from replicate.config import load_config
from replicate.errors import KitError
from replicate.sim.scenes import write_scene_set
from replicate.task.episodes import make_episodes
from replicate.train.evaluate import evaluate
from replicate.train.runs import read_log
from replicate.train.trainer import train

TINY = ["sim.width=16", "sim.height=16", "agent.backbone_planes=4", "agent.backbone_groups=2", "agent.avg_pool=1",
        'agent.compression_channels="4"', "agent.visual_dim=16", "agent.flow_hidden=16", "agent.flow_dim=8",
        "agent.hidden=16", "agent.aux_hidden=8", "agent.trunk_dim=16", "agent.ib_hidden=16", "ppo.num_envs=2",
        "ppo.num_steps=8", "ppo.ppo_epochs=1", "train.checkpoint_every=2", "train.total_frames=64",
        "episodes.per_scene={train: 4, val: 3, test: 3}", "scenes.count=3"]
TIMING = {"fps", "time_sim", "time_forward", "time_update", "time_comm", "elapsed_s"}


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("data")
    mp = pytest.MonkeyPatch()
    mp.setenv("REPLICATE_CACHE", str(root / "cache"))
    sets = TINY + [f"data.scenes_dir={root / 'scenes'}", f"data.episodes_dir={root / 'episodes'}"]
    cfg = load_config(None, sets)
    write_scene_set(root / "scenes", "mini", 3, 0)
    make_episodes(cfg, root / "scenes", root / "episodes")
    yield root, sets
    mp.undo()


def cfg_for(sets, *extra):
    return load_config(None, [*sets, *extra])


def without_timing(log):
    return [{k: v for k, v in r.items() if k not in TIMING} for r in log]


def test_pretrain_writes_a_complete_run_directory(data, tmp_path):
    _, sets = data
    cfg = cfg_for(sets, "agent.encoder=scratch", "agent.use_ib=false", "agent.use_aux=false",
                  "train.goal_sensor=pointgoal_with_gps_compass")
    rec = train(cfg, tmp_path / "p", "pretrain")
    run = tmp_path / "p"
    log = read_log(run)
    assert [r["update"] for r in log] == [1, 2, 3, 4] and rec["frames"] == 64  # 4 updates x 8 steps x 2 envs
    for key in ("value_loss", "action_loss", "entropy", "information", "gps", "compass", "delta_gps",
                "delta_compass", "beta", "train_success", "train_spl", "train_softspl", "fps", "time_sim"):
        assert key in log[-1]
    assert (run / "config.yaml").is_file() and (run / "checkpoint.pt").is_file() and (run / "encoder.pt").is_file()
    meta = json.loads((run / "meta.json").read_text())
    assert meta["seed"] == 0 and meta["command"] == "pretrain" and "git_commit" in meta
    assert any((run / "tb").iterdir())
    enc = torch.load(run / "encoder.pt", weights_only=True)
    assert "backbone" in enc and enc["backbone"]


def test_same_seed_gives_identical_logs(data, tmp_path):
    _, sets = data
    cfg = cfg_for(sets, "agent.encoder=scratch")
    train(cfg, tmp_path / "a", "train")
    train(cfg, tmp_path / "b", "train")
    assert without_timing(read_log(tmp_path / "a")) == without_timing(read_log(tmp_path / "b"))


def _equal(a, b) -> bool:
    """Bitwise equality of nested checkpoint values (tensors, dicts, lists, numbers)."""
    if isinstance(a, torch.Tensor):
        return isinstance(b, torch.Tensor) and a.dtype == b.dtype and a.shape == b.shape and torch.equal(a, b)
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return isinstance(b, (list, tuple)) and len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b))
    return a == b


def test_resume_after_a_real_kill_matches_an_uninterrupted_run(data, tmp_path):
    """SIGKILL a `replicate train` run after a checkpoint, `--resume` it to the end: the same weights, optimizer
    state, generator and log as a run never interrupted (README: same seed and config on CPU, identical logs
    timing fields aside); the log has no gaps or duplicates, and the minute budget goes on from the killed run's."""
    from procs import cleanup, log_records, run_cli, set_args, start_cli, wait_for

    _, sets = data
    base = [*sets, "agent.encoder=scratch", "train.checkpoint_every=1", "train.total_frames=384",
            "train.max_minutes=0"]  # 24 updates of 16 frames
    train(cfg_for(base), tmp_path / "ref", "train")
    ref = torch.load(tmp_path / "ref" / "checkpoint.pt", weights_only=True)
    run = tmp_path / "k"
    proc = start_cli("train", *set_args(base), "--run-dir", str(run), stderr_path=tmp_path / "err.txt")
    try:  # kill it mid-run, once it has trained 0.6 s (a checkpoint after every update)
        trained = lambda: (log_records(run) or [{}])[-1].get("elapsed_s", 0) >= 0.6  # noqa: E731
        wait_for(lambda: (run / "checkpoint.pt").is_file() and trained(), 120, "a checkpoint after 0.6 s of training")
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
    finally:
        cleanup(proc.pid)
    killed = torch.load(run / "checkpoint.pt", weights_only=True)
    assert 1 <= killed["update"] < 24, killed["update"]
    r = run_cli("train", *set_args(base), "--run-dir", str(run), "--resume")
    assert r.returncode == 0, r.stderr[-3000:]
    final = torch.load(run / "checkpoint.pt", weights_only=True)
    assert final["update"] == ref["update"] == 24 and final["frames"] == ref["frames"] == 384
    for part in ("policy", "optimizer", "generator", "rollouts"):  # rollouts: the envs, rollout start, window
        assert _equal(final[part], ref[part]), part
    log = read_log(run)
    assert [x["update"] for x in log] == list(range(1, 25))  # no gaps, no duplicates
    assert without_timing(log) == without_timing(read_log(tmp_path / "ref"))
    after = log[killed["update"]]  # the first record the resumed process wrote
    assert after["elapsed_s"] >= round(killed["elapsed_s"], 1) >= 0.4  # the minute budget goes on (not from 0)
    with pytest.raises(KitError, match="--resume"):  # a finished run is not restarted over itself
        train(cfg_for(base), run, "train")


def test_the_final_checkpoint_is_written_once(data, tmp_path, monkeypatch):
    """4 updates with train.checkpoint_every=2 write checkpoint.pt after update 2 and once at the end
    (the loop used to write the end twice: as a due checkpoint, then again after the loop)."""
    from replicate.train.runs import RunDir

    _, sets = data
    written, save = [], RunDir.save_checkpoint

    def spy(self, state, name="checkpoint.pt"):
        written.append((name, state.get("update")))
        return save(self, state, name)
    monkeypatch.setattr(RunDir, "save_checkpoint", spy)
    train(cfg_for(sets, "agent.encoder=scratch", "train.total_frames=64", "train.checkpoint_every=2"),
          tmp_path / "r", "train")  # 16 frames an update
    assert [w for w in written if w[0] == "checkpoint.pt"] == [("checkpoint.pt", 2), ("checkpoint.pt", 4)]


def test_resume_without_config_continues_the_run_as_it_was_configured(data, tmp_path):
    """`--resume` with no --config reads RUN/config.yaml (here a 16x16 scratch-encoder agent that the
    default config could not load); a --set on top still applies (a larger budget)."""
    from procs import run_cli, set_args

    _, sets = data
    run = tmp_path / "r"
    r = run_cli("train", *set_args([*sets, "agent.encoder=scratch", "train.total_frames=32"]), "--run-dir", str(run))
    assert r.returncode == 0, r.stderr[-2000:]
    r = run_cli("train", "--run-dir", str(run), "--resume", "--set", "train.total_frames=64")
    assert r.returncode == 0, r.stderr[-2000:]
    assert torch.load(run / "checkpoint.pt", weights_only=True)["frames"] == 64
    assert load_config(run / "config.yaml").sim.width == 16


def test_resume_gives_every_ddppo_rank_its_own_generator_env_and_rollout():
    """The checkpoint holds every rank's state (rank 0 gathers it); on --resume rank r takes its own, not rank
    0's: each rank's generator is its own stream (seeded with worker_seed)."""
    from replicate.train.runs import restore_rollouts

    class Env:
        def set_state(self, s):
            self.state = s

    class Buf:
        def check_first_step(self, first):
            pass

        def load_first_step(self, first):
            return {"h": first}

    gens = [torch.Generator().manual_seed(100 + r) for r in range(2)]
    saved = [{"env": f"env{r}", "buffer": f"buf{r}", "window": [{"success": float(r)}],
              "generator": gens[r].get_state()} for r in range(2)]
    ckpt = {"generator": gens[0].get_state(), "rollouts": saved}
    env, gen = Env(), torch.Generator()
    state, window = restore_rollouts(ckpt, 1, 2, env, Buf(), {}, [], gen)
    assert torch.equal(gen.get_state(), gens[1].get_state()) and env.state == "env1"
    assert state == {"h": "buf1"} and window == [{"success": 1.0}]
    # another number of workers: fresh episodes and rank 0's stream, with a warning
    with pytest.warns(UserWarning, match="2 worker.s., this run has 1"):
        state, window = restore_rollouts(ckpt, 0, 1, Env(), Buf(), {"h": "fresh"}, [], gen)
    assert torch.equal(gen.get_state(), gens[0].get_state()) and state == {"h": "fresh"} and window == []


def test_train_with_the_pretrained_encoder_then_eval(data, tmp_path, monkeypatch):
    from replicate.agent.policy import Policy

    _, sets = data
    pre = cfg_for(sets, "agent.encoder=scratch", "agent.use_ib=false", "agent.use_aux=false",
                  "train.goal_sensor=pointgoal_with_gps_compass", "train.total_frames=16")
    train(pre, tmp_path / "p", "pretrain")
    enc = torch.load(tmp_path / "p" / "encoder.pt", weights_only=True)["backbone"]
    cfg = cfg_for(sets, "agent.encoder=pretrained", f"train.encoder_path={tmp_path / 'p' / 'encoder.pt'}",
                  "train.total_frames=32")
    train(cfg, tmp_path / "t", "train")
    state = torch.load(tmp_path / "t" / "checkpoint.pt", weights_only=True)["policy"]
    for k, v in enc.items():  # the frozen backbone is exactly the pretrained one after training
        assert torch.equal(state[f"encoder.backbone.{k}"], v), k
    seen = []
    act = Policy.act
    monkeypatch.setattr(Policy, "act", lambda self, *a, **k: seen.append(self) or act(self, *a, **k))
    summary = evaluate(cfg, tmp_path / "t" / "checkpoint.pt", tmp_path / "t", "val")
    backbone = seen[0].encoder.backbone.state_dict()
    assert set(backbone) == set(enc)
    for k, v in enc.items():  # the policy eval runs holds the pretrain run's backbone too, bit for bit
        assert torch.equal(backbone[k].cpu(), v), k
    root = data[0]
    split = json.loads(gzip.decompress((root / "episodes" / "val" / "val.json.gz").read_bytes()))["episodes"]
    assert len(split) == 3  # 3 scenes split 1/1/1: one val scene x 3 episodes
    recs = [json.loads(x) for x in (tmp_path / "t" / "eval_val_episodes.jsonl").read_text().splitlines()]
    assert summary["episodes"] == len(recs) == len(split)  # each episode of the split run exactly once
    assert [(r["scene_id"], r["episode_id"]) for r in recs] == [(e["scene_id"], str(e["episode_id"])) for e in split]
    for r in recs:
        assert 0.0 <= r["spl"] <= r["success"] <= 1.0 and 0.0 <= r["softspl"] <= 1.0  # SPL = S * l / max(p, l)
        assert r["success"] in (0.0, 1.0) and r["distance_to_goal"] >= 0.0
        if r["success"]:
            assert r["distance_to_goal"] < cfg.task.success_distance  # habitat: success iff STOP with d < 0.36
        assert 1 <= r["steps"] <= cfg.task.max_episode_steps
        assert r["path_length"] <= 0.25 * r["steps"] + 1e-9  # at most one 0.25 m step per action
    for k in ("success", "spl", "softspl", "distance_to_goal"):
        values = [r[k] for r in recs]
        mean = sum(values) / 3
        sd = math.sqrt(sum((v - mean) ** 2 for v in values) / 2)  # sample sd, n - 1 = 2
        assert summary[k]["mean"] == pytest.approx(mean, abs=1e-4), k
        # one seed, one val scene: a t interval over the 3 episodes, t(0.975, 2) = 4.302653 (docs/grid.md §4)
        assert summary[k]["half95"] == pytest.approx(4.302653 * sd / math.sqrt(3), abs=1e-4), k
    assert json.loads((tmp_path / "t" / "eval_val.json").read_text()) == summary


def test_bad_inputs_are_clear_errors(data, tmp_path):
    _, sets = data
    with pytest.raises(KitError, match="encoder_path"):
        train(cfg_for(sets, "agent.encoder=pretrained"), tmp_path / "x", "train")
    with pytest.raises(KitError, match="not found"):
        train(cfg_for(sets, "agent.encoder=pretrained", "train.encoder_path=/nonexistent.pt"), tmp_path / "y")
    # an encoder of another width does not load
    pre = cfg_for(sets, "agent.encoder=scratch", "agent.backbone_planes=8", "train.total_frames=16")
    train(pre, tmp_path / "p8", "pretrain")
    with pytest.raises(KitError):
        train(cfg_for(sets, "agent.encoder=pretrained", f"train.encoder_path={tmp_path / 'p8' / 'encoder.pt'}"),
              tmp_path / "z")
    with pytest.raises(KitError, match="split"):
        evaluate(cfg_for(sets), tmp_path / "p8" / "checkpoint.pt", None, "nosuchsplit")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(KitError, match="not a checkpoint written by the kit"):
        evaluate(cfg_for(sets), tmp_path / "junk.pt", None, "val")


def test_bench_train_reports_the_split_and_the_ratio(data):
    from replicate.bench import bench_train

    _, sets = data
    cfg = cfg_for(sets, "agent.encoder=pretrained", "ppo.num_envs=4")  # 4 envs: a per-env mis-scaling is 4x
    res = bench_train(cfg, updates=2, warmup=1)
    assert res["updates"] == 2 and res["workers"] == 1 and res["fps"] > 0 and res["bound_fps"] > 0
    assert res["ratio"] == pytest.approx(res["fps"] / res["bound_fps"], rel=1e-2)
    split = res["split_s_per_frame"]
    assert set(split) == {"sim", "forward", "update", "comm", "other"} and split["comm"] < 1e-3  # one process
    # the parts add up to the measured wall-clock per frame (rounding of the logged times aside)
    assert sum(split.values()) == pytest.approx(1.0 / res["fps"], rel=2e-2)
    assert min(split.values()) >= -1e-5  # "other" is what is left: never negative beyond rounding
    alone = res["alone_s_per_frame"]
    assert res["bound_fps"] == pytest.approx(1.0 / (alone["sim"] + alone["forward"] + alone["update"]), rel=1e-2)
    assert res["alone_single_s_per_frame"] == alone  # one worker: the replay ran with nothing else running
    assert res["replayed_resets"] == res["episodes"]  # the alone-timed sim replays exactly the timed episodes

    # the sim part against a timing made here: env seconds per frame of a fresh env on the same episodes,
    # after one rollout of warm-up (as the bench skips its warm-up update), with uniform actions (an untrained
    # policy's are nearly uniform: actor gain 0.01) so STOP resets come at about the run's rate
    from replicate.sim.world import World
    from replicate.task.env import VectorPointNavEnv
    from replicate.task.episodes import split_episodes

    def own_sim_s_per_frame():
        n, steps = cfg.ppo.num_envs, cfg.ppo.num_steps
        env = VectorPointNavEnv(cfg, split_episodes(cfg.data.episodes_dir, cfg.train.split), n, 100,
                                World(cfg.sim, cfg.data.scenes_dir))
        env.reset(seed=100)
        rng = np.random.default_rng(0)
        for _ in range(steps):
            env.step(rng.integers(0, 4, n))
        spent = 0.0
        for _ in range(4 * steps):
            a = rng.integers(0, 4, n)
            t0 = time.perf_counter()
            env.step(a)
            spent += time.perf_counter() - t0
        return spent / (4 * steps * n)

    # the two timings are made at different moments, and in a parallel suite the other worker's load can come
    # and go between them (3.5x apart once in a fresh-clone run): a pair out of the band is timed again, up to 3
    # times; a real mis-scaling (4x) is out of it every time
    tried = []
    for _ in range(3):
        tried.append((alone["sim"], own_sim_s_per_frame()))
        if 0.3 * tried[-1][1] <= tried[-1][0] <= 3.0 * tried[-1][1]:
            break
        alone = bench_train(cfg, updates=2, warmup=1)["alone_s_per_frame"]
    assert 0.3 * tried[-1][1] <= tried[-1][0] <= 3.0 * tried[-1][1], tried


def test_curves_plot_a_png_and_reject_a_non_run(tmp_path):
    import numpy as np

    from replicate.analysis.curves import plot_curves, smooth

    run = tmp_path / "run"
    run.mkdir()
    (run / "log.jsonl").write_text("".join(json.dumps({"update": i, "frames": 512 * i, "window_success": i / 10})
                                           + "\n" for i in range(1, 11)))
    out = plot_curves({"a": run}, ["window_success"], tmp_path / "c.png", window=3)
    assert out.read_bytes()[:4] == b"\x89PNG"
    np.testing.assert_allclose(smooth(np.arange(5.0), 3), [1.0, 2.0, 3.0])
    with pytest.raises(KitError, match="no log.jsonl"):
        plot_curves({"b": tmp_path}, ["window_success"], tmp_path / "d.png")
    with pytest.raises(KitError, match="no 'spl'"):
        plot_curves({"a": run}, ["spl"], tmp_path / "e.png")


def test_beta_progress_is_the_larger_share_of_the_frame_and_minute_budgets():
    from replicate.agent.losses import beta_at
    from replicate.train.trainer import budget_progress

    _beta = lambda cfg, frames, elapsed_s: beta_at(frames, cfg.agent, budget_progress(cfg, frames, elapsed_s))  # noqa
    cfg = cfg_for([], "agent.beta_schedule=loglinear", "agent.beta_unit=budget", "agent.beta_decay_start=0.0",
                  "agent.beta_decay_steps=1.0", "train.total_frames=1000", "train.max_minutes=10")
    assert _beta(cfg, 0, 0.0) == pytest.approx(0.01)
    assert _beta(cfg, 500, 60.0) == pytest.approx(math.sqrt(0.01 * 10.0))  # frames: half the budget
    assert _beta(cfg, 100, 300.0) == pytest.approx(math.sqrt(0.01 * 10.0))  # minutes: half the budget
    assert _beta(cfg, 5000, 0.0) == pytest.approx(10.0)  # capped at the end of the ramp


def _cli(*args, tmpdir=None):
    import os

    from cli_proc import cli

    env = {k: v for k, v in os.environ.items() if k not in ("RANK", "WORLD_SIZE", "LOCAL_RANK")}
    env["REPLICATE_PROGRESS_S"] = "0"  # a progress line for every update
    if tmpdir is not None:
        env["TMPDIR"] = str(tmpdir)  # where the launcher puts the worker logs
    return cli(*args, env=env, timeout=240)


def test_train_workers_starts_ddppo_processes_and_a_worker_error_is_one_line(data, tmp_path):
    _, sets = data
    args = [a for s in [*sets, "agent.encoder=scratch", "train.workers=2", "train.total_frames=64"]
            for a in ("--set", s)]
    (tmp_path / "tmp").mkdir()
    import subprocess
    import sys
    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = tmp_path / "tmp" / f"replicate-workers-{int(gone.stdout)}-abc"  # a SIGKILLed launcher's
    stale.mkdir()
    (stale / "rank1.log").write_text("old\n")
    r = _cli("train", *args, "--run-dir", str(tmp_path / "w"), tmpdir=tmp_path / "tmp")
    assert r.returncode == 0, r.stderr[-3000:]
    assert not list((tmp_path / "tmp").glob("replicate-workers-*"))  # removed after success, the stale one too
    # on a pipe one header (rank 0, with its first update), a progress line per update, one summary
    # (the launcher); the run used to print the header and summary twice and nothing in between
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert sum(ln.startswith("train: 2 DD-PPO worker(s) x 2 envs") for ln in lines) == 1, lines
    assert sum(" frames, window success " in ln for ln in lines) == 1, lines
    assert [ln.split(",")[0] for ln in lines if ln.startswith("train: update ")] == \
        ["train: update 1/2", "train: update 2/2"], lines
    log = read_log(tmp_path / "w")
    assert [rec["frames"] for rec in log] == [32, 64]  # 2 workers x 2 envs x 8 steps per update, rank 0 logs
    assert (tmp_path / "w" / "checkpoint.pt").is_file()
    # an error inside the workers (the config itself is fine): one line from rank 0, exit 2, no traceback
    r = _cli("train", *args, "--set", f"data.episodes_dir={tmp_path / 'none'}", "--run-dir", str(tmp_path / "bad"),
             tmpdir=tmp_path / "tmp")
    assert r.returncode == 2, r.stderr[-3000:]
    assert len(list((tmp_path / "tmp").glob("replicate-workers-*/**/1/stderr.log"))) == 1  # kept: the failed run
    assert len([x for x in r.stderr.splitlines() if x.strip()]) == 1, r.stderr  # the error line alone (it was 3)
    assert len([x for x in r.stderr.splitlines() if x.startswith("error:")]) == 1, r.stderr
    assert "Traceback" not in r.stderr
    r = _cli("train", *args, "--set", "train.workers=0", "--run-dir", str(tmp_path / "zero"))
    assert r.returncode == 2 and "train.workers" in r.stderr and not (tmp_path / "zero").exists()


def test_linear_lr_decay_follows_the_budget_and_is_off_by_default(data, tmp_path):
    _, sets = data
    train(cfg_for(sets, "agent.encoder=scratch", "ppo.lr=0.001", "ppo.lr_decay=linear"), tmp_path / "d", "train")
    # 64 frames at 2 envs x 8 steps = 16 per update: progress 1/4, 2/4, 3/4, 1 after updates 1..4
    assert [r["lr"] for r in read_log(tmp_path / "d")] == pytest.approx([7.5e-4, 5e-4, 2.5e-4, 0.0])
    train(cfg_for(sets, "agent.encoder=scratch", "ppo.lr=0.001"), tmp_path / "c", "train")
    assert [r["lr"] for r in read_log(tmp_path / "c")] == pytest.approx([1e-3] * 4)
    with pytest.raises(KitError, match="lr_decay"):
        cfg_for(sets, "ppo.lr_decay=cosine")


def test_stop_frames_ends_the_run_early_as_a_prefix_of_the_full_run(data, tmp_path):
    """train.stop_frames ends at its frames while lr keeps decaying over total_frames: the stopped run's log is the
    full run's first updates (the demo compares such a prefix with the reference runs' snapshots)."""
    _, sets = data
    full = cfg_for(sets, "agent.encoder=scratch", "ppo.lr=0.001", "ppo.lr_decay=linear")
    train(full, tmp_path / "full", "train")
    train(cfg_for(sets, "agent.encoder=scratch", "ppo.lr=0.001", "ppo.lr_decay=linear", "train.stop_frames=32"),
          tmp_path / "stop", "train")
    log = read_log(tmp_path / "stop")
    assert [r["lr"] for r in log] == pytest.approx([7.5e-4, 5e-4])  # 16 frames an update, budget 64
    assert without_timing(log) == without_timing(read_log(tmp_path / "full"))[:2]
    assert torch.load(tmp_path / "stop" / "checkpoint.pt", weights_only=True)["frames"] == 32
    for bad in ("65", "-1", "true"):
        with pytest.raises(KitError, match="train.stop_frames"):
            cfg_for(sets, f"train.stop_frames={bad}")


def test_bench_train_runs_the_configured_workers(data):
    """train.workers = 2: two DD-PPO processes train, the frames are both workers', the collectives are timed,
    and the replay of rank 0's work finds the same episodes as its run."""
    from replicate.bench import bench_train

    _, sets = data
    cfg = cfg_for(sets, "agent.encoder=scratch", "train.workers=2")
    res = bench_train(cfg, updates=2, warmup=1)
    assert res["workers"] == 2 and res["updates"] == 2 and res["fps"] > 0
    split = res["split_s_per_frame"]
    assert split["comm"] > 0  # the gradient all-reduce of every minibatch at least
    assert sum(split.values()) == pytest.approx(2.0 / res["fps"], rel=2e-2)  # rank 0's seconds per frame of its own
    assert res["bound_fps"] == pytest.approx(2.0 / sum(res["alone_s_per_frame"][k] for k in
                                                       ("sim", "forward", "update")), rel=1e-2)
    assert res["replayed_resets"] >= 0 and res["episodes"] >= res["replayed_resets"]  # rank 0's are part of all


def test_bench_train_on_a_fresh_checkout_makes_its_own_episodes(tmp_path, monkeypatch):
    """No episodes under data.episodes_dir (a fresh checkout): the bench makes a small procedural set of its own
    in a temporary folder instead of stopping, and removes it afterwards."""
    from replicate.bench import bench_train

    monkeypatch.setenv("REPLICATE_CACHE", str(tmp_path / "cache"))
    cfg = cfg_for(TINY, f"data.episodes_dir={tmp_path / 'none'}", f"data.scenes_dir={tmp_path / 'none'}",
                  "agent.encoder=scratch")
    res = bench_train(cfg, updates=1, warmup=1, workdir=tmp_path)
    assert res["data"] == "generated" and res["updates"] == 1 and res["fps"] > 0
    assert res["replayed_resets"] == res["episodes"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cache"]  # the generated set is gone


def test_bench_train_workers_that_fail_stop_the_others(tmp_path, monkeypatch):
    """A bench worker that fails ends the bench at once with one error naming its exit code, and the worker still
    running (it would wait in a collective until gloo's timeout) is stopped."""
    import sys

    from replicate import bench

    fake = tmp_path / "python"  # stands in for the interpreter: rank 1 fails after 1 s, rank 0 would run 2 min
    fake.write_text("#!/bin/bash\nif [ \"$RANK\" = 1 ]; then sleep 1; exit 3; fi\n"
                    "echo $$ > \"$(dirname $0)/rank0.pid\"\nexec sleep 120\n")
    fake.chmod(0o755)
    monkeypatch.setattr(sys, "executable", str(fake))
    t0 = time.time()
    cfg = cfg_for(TINY, "train.workers=2", f"data.episodes_dir={tmp_path}", f"data.scenes_dir={tmp_path}",
                  "agent.encoder=scratch")
    (tmp_path / "train").mkdir()  # the split exists: no episodes are generated before the workers start
    with pytest.raises(KitError, match=r"a worker failed \(exit code 3\)"):
        bench._bench_train(cfg, 1, 1, workdir=tmp_path)
    assert time.time() - t0 < 30
    pid = int((tmp_path / "rank0.pid").read_text())
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)


def test_meta_checksums_name_the_encoder_and_the_redwood_table(tmp_path):
    """meta.json's input_checksums: SHA-256 of the frozen encoder and of the Redwood table (by its file name only,
    no user path), and nothing for inputs a run does not read (docs/grid.md §3)."""
    import hashlib

    from replicate.sim.redwood import TABLE_SHAPE
    from replicate.train.runs import input_checksums

    enc, table = tmp_path / "encoder.pt", tmp_path / "sub" / "redwood-depth-dist-model.npy"
    enc.write_bytes(b"weights")
    table.parent.mkdir()
    np.save(table, np.ones(TABLE_SHAPE, np.float32))
    cfg = load_config(None, ["agent.encoder=pretrained", f"train.encoder_path={enc}", "sim.redwood=v017_cuda",
                             f"sim.redwood_table={table}"])
    got = input_checksums(cfg)
    assert got["encoder_sha256"] == hashlib.sha256(b"weights").hexdigest()
    assert got["redwood_table"] == "redwood-depth-dist-model.npy"
    assert got["redwood_table_sha256"] == hashlib.sha256(table.read_bytes()).hexdigest()
    assert input_checksums(load_config(None, ["agent.encoder=scratch", f"sim.redwood_table={table}"])) == {}


def test_git_dirty_counts_the_package_not_the_results(tmp_path):
    """meta.json's git_dirty: a results table the grid rewrites leaves it False; an edited module makes it True."""
    import subprocess

    from replicate.train.runs import git_dirty

    def git(*args):
        subprocess.run(["git", "-C", str(tmp_path), *args], check=True, capture_output=True)
    (tmp_path / "pkg").mkdir()
    (tmp_path / "results").mkdir()
    (tmp_path / "pkg" / "a.py").write_text("x = 1\n")
    (tmp_path / "results" / "evals.csv").write_text("a\n")
    git("init", "-q")
    git("add", ".")
    git("-c", "user.email=k@example.org", "-c", "user.name=kit", "commit", "-qm", "c")
    assert git_dirty(tmp_path / "pkg") is False
    (tmp_path / "results" / "evals.csv").write_text("a\nb\n")
    assert git_dirty(tmp_path / "pkg") is False
    (tmp_path / "pkg" / "a.py").write_text("x = 2\n")
    assert git_dirty(tmp_path / "pkg") is True


def test_the_loop_reads_rollout_gae_ppo_log_checkpoint_top_to_bottom():
    """Issue 25 §6: `trainer.train` is one loop of about 30 lines whose calls come in the paper's order (rollout,
    returns / GAE, the PPO epochs, the log, the checkpoint), and GAE is the loop's step, not collect_rollout's."""
    import ast
    import inspect

    from replicate.train import trainer

    fn = ast.parse(inspect.getsource(trainer.train)).body[0]
    (loop,) = [n for n in ast.walk(fn) if isinstance(n, ast.While)]
    assert loop.end_lineno - loop.lineno <= 30, loop.end_lineno - loop.lineno
    calls = sorted((n for n in ast.walk(loop) if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)),
                   key=lambda n: (n.lineno, n.col_offset))  # source order (ast.walk goes breadth first)
    called = [n.func.id for n in calls]
    order = ["collect_rollout", "bootstrap_returns", "ppo_update", "_log", "_checkpoint"]
    assert all(name in called for name in order), called
    assert [name for name in called if name in order] == order
    inner = {getattr(n.func, "id", getattr(n.func, "attr", None)) for n in
             ast.walk(ast.parse(inspect.getsource(trainer.collect_rollout))) if isinstance(n, ast.Call)}
    assert not inner & {"bootstrap_returns", "compute_returns"}, inner
