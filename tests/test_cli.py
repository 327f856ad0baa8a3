"""The command line end to end on tiny budgets: scenes -> episodes -> view -> bench, and one-line errors."""

import gzip
import json

import pytest
from cli_proc import cli


def run(*args, env_extra=None, tmp_path=None):
    import os
    env = dict(os.environ, REPLICATE_CACHE=str(tmp_path / "cache"), **(env_extra or {}))
    return cli(*args, env=env, timeout=300)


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
    progress = [ln for ln in r2.stderr.splitlines() if ln.startswith("episodes: scene ")]  # on a pipe too
    assert [ln.split(" (")[0] for ln in progress] == [f"episodes: scene {k}/3" for k in (1, 2, 3)], r2.stderr


def test_version_prints_the_packages_version(tmp_path):
    import replicate

    r = run("--version", tmp_path=tmp_path)
    assert r.returncode == 0 and r.stdout.strip() == f"replicate {replicate.__version__}", r.stderr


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
    cast_rays per step on the env's own rays), timed before and after the bench so that a busy moment of the machine
    (a training beside the suite) lands on both sides: the bench is at most 3x the fastest step timed here and at least
    0.3x the slower side's median step, in one of three tries. A per-env mis-scaling would be 8x, in every try."""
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
    sim = dataclasses.replace(cfg.sim, width=size, height=size, actuation="none", redwood="off")
    world = World(sim)
    loaded = world.add_mesh("bench_mini_0", generate_apartment(0, "mini"))  # the bench's scene 0 (seed 0)
    eps = generate_episodes(loaded.grid, "bench_mini_0", 25, np.random.default_rng(0), cfg.episodes.generator)

    def own() -> tuple[np.ndarray, np.ndarray]:  # seconds per step: the env's, and a bare cast of its rays
        env = VectorPointNavEnv(dataclasses.replace(cfg, sim=sim), eps, envs, 1, world)
        env.reset()
        rng = np.random.default_rng(1)
        for _ in range(3):  # warm-up
            env.step(rng.integers(1, 4, envs))
        env_s, ray_s = [], []
        for _ in range(steps):
            a = rng.integers(1, 4, envs)
            t0 = time.perf_counter()
            env.step(a)
            env_s.append(time.perf_counter() - t0)
            rays = env.camera.last_rays.copy()
            t0 = time.perf_counter()
            world.rays.cast_tensor(rays)["t_hit"].numpy()
            ray_s.append(time.perf_counter() - t0)
        return np.array(env_s), np.array(ray_s)

    tries = []
    for _ in range(3):  # a burst of load on the bench alone (a cell's eval starting) misses one try, not three
        before = own()
        res = bench_sim(cfg, envs=envs, height=size, width=size, steps=steps, scenes=1, noise=False)
        after = own()
        bounds = {key: (0.3 * envs / max(np.median(before[k]), np.median(after[k])), res[key],
                        3.0 * envs / min(before[k].min(), after[k].min()))
                  for key, k in (("env_fps", 0), ("raycast_fps", 1))}
        tries.append(bounds)
        if all(lo <= x <= hi for lo, x, hi in bounds.values()):
            break
    else:
        raise AssertionError(f"bench sim's frames/s outside (0.3x median, 3x fastest) in 3 tries: {tries}")


@pytest.mark.parametrize("args,needle", [
    (["scenes", "--set", "sim.widht=3"], "unknown key 'sim.widht'"),
    (["episodes", "--scenes", "/nonexistent-dir"], "manifest.json not found"),
    (["view", "--episodes", "/nonexistent.json.gz"], "episodes file not found"),
    (["scenes", "--config", "/nonexistent.yaml"], "config file /nonexistent.yaml not found"),
    (["train", "--bogus"], "No such option: --bogus (`replicate train -h` lists the options)"),
    (["trian"], "No such command 'trian'"),
    (["eval", "x", "--episodes", "many"], "Invalid value for '--episodes'"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, needle):
    r = run(*args, tmp_path=tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], r.stderr


def test_help_takes_h_shows_flags_as_flags_and_the_configs_default(tmp_path):
    """`-h` is `--help`; a flag reads `--json`, not `--json <bool>`; --config says what it defaults to."""
    r = run("eval", "-h", tmp_path=tmp_path)
    assert r.returncode == 0 and "--json " in r.stdout and "<bool>" not in r.stdout, r.stdout
    assert "[default: (none: the built-in defaults" in " ".join(r.stdout.split())
    assert "--resume " in run("train", "-h", tmp_path=tmp_path).stdout
    assert "--no-resume" not in run("train", "-h", tmp_path=tmp_path).stdout


def test_progress_bar_counts_the_budget_that_ends_the_run():
    """The bar's share is max(frames / total_frames, minutes / max_minutes): a minute-limited run shows 50 %
    after half its minutes even with few frames, so the remaining-time column is right."""
    from rich.console import Console

    from replicate.config import load_config
    from replicate.train.progress import progress_bar

    _progress = lambda cfg, label: progress_bar(cfg, label, Console(stderr=True, force_terminal=True))  # noqa: E731
    cfg = load_config(None, ["train.total_frames=1000", "train.max_minutes=2", "train.workers=1"])
    bar, update = _progress(cfg, "t")
    update({"update": 1, "frames": 100, "fps": 10.0, "elapsed_s": 60.0})  # 10 % of the frames, 50 % of the minutes
    assert bar.tasks[0].completed == pytest.approx(500) and bar.tasks[0].total == 1000
    update({"update": 8, "frames": 800, "fps": 10.0, "elapsed_s": 66.0})  # now the frames lead: 80 %
    assert bar.tasks[0].completed == pytest.approx(800)
    cfg = load_config(None, ["train.total_frames=1000", "train.max_minutes=0", "train.workers=1"])  # no minute limit
    bar, update = _progress(cfg, "t")
    update({"update": 2, "frames": 250, "fps": 10.0, "elapsed_s": 600.0})
    assert bar.tasks[0].completed == pytest.approx(250)
    assert "250/1,000 frames" in bar.tasks[0].fields["stats"]


def test_progress_on_a_pipe_is_a_plain_line_at_most_every_interval(monkeypatch):
    """Off a terminal, one plain line per PROGRESS_S seconds (and at the end): update / total, frames,
    fps, Success, SPL, the time left from the budget's used share."""
    import io

    from rich.console import Console

    from replicate.config import load_config
    from replicate.train import progress as experiments

    out = io.StringIO()
    cfg = load_config(None, ["train.total_frames=1024", "train.workers=1", "ppo.num_envs=4", "ppo.num_steps=32"])
    monkeypatch.setattr(experiments, "PROGRESS_S", 3600.0)
    _, line = experiments.progress_bar(cfg, "train", Console(file=out, width=300))
    rec = {"update": 2, "frames": 256, "fps": 12.0, "elapsed_s": 60.0, "window_success": 0.5, "window_spl": 0.25}
    line(rec)  # the first line comes at once
    line({**rec, "update": 3, "frames": 384})  # within the interval: nothing
    line({**rec, "update": 8, "frames": 1024, "elapsed_s": 240.0})  # the end: always
    lines = out.getvalue().splitlines()
    assert lines == ["train: 1 DD-PPO worker(s) x 4 envs, 1 thread(s) each, 1,024 frames",  # with the first update
                     "train: update 2/8, 256/1,024 frames, 12 fps, success 0.50, spl 0.25, ETA 3.0 min",
                     "train: update 8/8, 1,024/1,024 frames, 12 fps, success 0.50, spl 0.25, ETA 0.0 min"]


# ---------------------------------------------------------------------------------------------- bad input per command
@pytest.fixture(scope="module")
def kit(tmp_path_factory):
    """Tiny scene set, episodes, and the files a user can get wrong: a pretrain run (checkpoint.pt, encoder.pt), one
    of another backbone width, a checkpoint whose agent sizes do not fit its weights, text files named like
    checkpoints, an empty split, scene folders without a manifest, without meshes, or missing one mesh."""
    import shutil

    import numpy as np
    import torch
    from test_train import TINY

    from replicate.config import load_config
    from replicate.sim.scenes import write_scene_set
    from replicate.task.episodes import make_episodes
    from replicate.train.trainer import train

    root = tmp_path_factory.mktemp("kit")
    cache = tmp_path_factory.mktemp("kit_cache")  # outside root: the snapshots below watch root only
    mp = pytest.MonkeyPatch()
    mp.setenv("REPLICATE_CACHE", str(cache))
    sets = TINY + [f"data.scenes_dir={root / 'scenes'}", f"data.episodes_dir={root / 'episodes'}"]
    write_scene_set(root / "scenes", "mini", 3, 0)
    make_episodes(load_config(None, sets), root / "scenes", root / "episodes")
    pre = [*sets, "agent.encoder=scratch", "agent.use_ib=false", "agent.use_aux=false", "train.total_frames=16"]
    train(load_config(None, pre), root / "pre", "pretrain")
    train(load_config(None, [*pre, "agent.backbone_planes=8"]), root / "pre8", "pretrain")
    shutil.copytree(root / "pre", root / "pre_copy")  # --resume cases run on this copy
    ckpt = torch.load(root / "pre" / "checkpoint.pt", weights_only=True)
    ckpt["config"]["agent"]["hidden"] = 32  # the saved agent config no longer fits the saved weights
    (root / "sized").mkdir()
    torch.save(ckpt, root / "sized" / "checkpoint.pt")
    (root / "junk").mkdir()
    (root / "junk" / "checkpoint.pt").write_text("this is not a checkpoint\n")
    (root / "junk" / "encoder.pt").write_text("this is not an encoder\n")
    (root / "foreign").mkdir()  # a torch file, not the kit's: weights_only=True refuses its numpy array
    torch.save({"policy": np.zeros(3)}, root / "foreign" / "checkpoint.pt")
    for split in ("train", "val", "test"):
        (root / "empty" / split).mkdir(parents=True)
        (root / "empty" / split / f"{split}.json.gz").write_bytes(gzip.compress(b'{"episodes": []}'))
    (root / "noscenes").mkdir()
    shutil.copytree(root / "scenes", root / "nomanifest")
    (root / "nomanifest" / "manifest.json").unlink()
    (root / "flatmeshes").mkdir()  # meshes, but in no split folder
    shutil.copy(next((root / "scenes" / "val").glob("*.glb")), root / "flatmeshes")
    (root / "badmanifest").mkdir()
    (root / "badmanifest" / "manifest.json").write_text("not json\n")
    shutil.copytree(root / "scenes", root / "missingscene")
    for f in (root / "missingscene" / "val").iterdir():
        f.unlink()
    (root / "grids").mkdir()  # grid files `replicate ablate` refuses (docs/grid.md), around a valid experiment
    (root / "grids" / "no_both.yaml").write_text("agent: {use_aux: false, use_ib: false, encoder: pretrained}\n")
    (root / "grids" / "typo.yaml").write_text("agent: {use_ibb: false}\n")
    exp = f"{{config: {root}/grids/no_both.yaml, encoder: {root}/pre/encoder.pt}}"
    for name, text in {"unknown-key": f"runroot: x\nexperiments: {{a: {exp}}}\n",
                       "no-config": f"experiments:\n  a: {{config: {root}/grids/none.yaml}}\n",
                       "encoder-not-pretrain": f"experiments:\n  a: {exp}\n  b: {{config: {root}/grids/no_both.yaml,"
                                               " encoder: a}\n",
                       "config-unknown-key": f"experiments:\n  a: {{config: {root}/grids/typo.yaml}}\n",
                       "seeds-not-a-list": f"seeds: 0\nexperiments:\n  a: {exp}\n",
                       "eval-not-a-number": f"eval: {{episodes: all}}\nexperiments:\n  a: {exp}\n",
                       "experiments-a-list": "experiments: [a]\n",
                       "encoder-a-number": f"experiments:\n  a: {{config: {root}/grids/no_both.yaml, encoder: 5}}\n"
                       }.items():
        (root / "grids" / f"{name}.grid.yaml").write_text(text)
    yield root, cache, sets
    mp.undo()


def snapshot(root):
    """Every path under root; files with their size and mtime, so a rewritten file counts as a change."""
    out = {}
    for p in sorted(root.rglob("*")):
        st = p.stat()
        out[str(p.relative_to(root))] = (st.st_size, st.st_mtime_ns) if p.is_file() else "dir"
    return out


PRE = "{sets} --set agent.encoder=scratch --set agent.use_ib=false --set agent.use_aux=false"  # pretrain.yaml's agent
ENC = "--set agent.encoder=pretrained --set train.encoder_path="
EVAL = "eval {r}/pre/checkpoint.pt --out {o}"
BAD = [  # (id, command line: {r} = the kit folder, {o} = a fresh output path, {sets} = the tiny config; needle)
    ("pretrain-unknown-key", "pretrain --run-dir {o} " + PRE + " --set sim.widht=3", "unknown key 'sim.widht'"),
    ("pretrain-wrong-type", "pretrain --run-dir {o} " + PRE + " --set sim.width=wide",
     "sim.width: expected an integer"),
    ("pretrain-no-config-file", "pretrain --run-dir {o} --config {r}/none.yaml", "config file"),
    ("pretrain-empty-split", "pretrain --run-dir {o} " + PRE + " --set data.episodes_dir={r}/empty",
     "has no episodes"),
    ("pretrain-no-split", "pretrain --run-dir {o} " + PRE + " --set data.episodes_dir={r}/none",
     "make them with `replicate episodes`"),
    ("pretrain-no-scene-meshes", "pretrain --run-dir {o} " + PRE + " --set data.scenes_dir={r}/noscenes",
     "point data.scenes_dir at"),
    ("pretrain-resume-nothing", "pretrain --run-dir {o} " + PRE + " --resume", "no checkpoint.pt"),
    ("pretrain-resume-not-a-checkpoint", "pretrain --run-dir {r}/junk " + PRE + " --resume",
     "not a checkpoint written"),
    ("pretrain-resume-other-sizes", "pretrain --run-dir {r}/pre_copy " + PRE + " --set agent.hidden=32 --resume",
     "does not fit this config (size mismatch for lstm.weight_ih_l0"),
    ("train-unknown-key", "train --run-dir {o} {sets} --set agent.use_ibb=true", "unknown key 'agent.use_ibb'"),
    ("train-wrong-type", "train --run-dir {o} {sets} --set agent.use_ib=maybe", "agent.use_ib: expected true/false"),
    ("train-no-encoder-path", "train --run-dir {o} {sets} --set agent.encoder=pretrained", "train.encoder_path"),
    ("train-encoder-missing", "train --run-dir {o} {sets} " + ENC + "{r}/none/encoder.pt", "not found"),
    ("train-encoder-not-a-checkpoint", "train --run-dir {o} {sets} " + ENC + "{r}/junk/encoder.pt",
     "not a checkpoint written"),
    ("train-encoder-is-a-run-checkpoint", "train --run-dir {o} {sets} " + ENC + "{r}/pre/checkpoint.pt",
     "a run's checkpoint.pt, not an encoder: pass the encoder.pt"),
    ("train-encoder-other-sizes", "train --run-dir {o} {sets} " + ENC + "{r}/pre8/encoder.pt",
     "pretrained with agent.backbone_planes=8, this run has 4: pass --set agent.backbone_planes=8"),
    ("train-empty-split", "train --run-dir {o} {sets} --set agent.encoder=scratch --set data.episodes_dir={r}/empty",
     "has no episodes"),
    ("train-no-scene-meshes", "train --run-dir {o} {sets} --set agent.encoder=scratch --set data.scenes_dir="
     "{r}/noscenes", "point data.scenes_dir at"),
    ("train-run-dir-holds-a-run", "train --run-dir {r}/pre {sets} --set agent.encoder=scratch", "--resume"),
    ("eval-unknown-key", EVAL + " {sets} --set eval.splitt=val", "unknown key 'eval.splitt'"),
    ("eval-wrong-type", EVAL + " {sets} --set eval.num_envs=many", "eval.num_envs: expected an integer"),
    ("eval-checkpoint-missing", "eval {r}/none/checkpoint.pt --out {o} {sets}", "not found"),
    ("eval-not-a-checkpoint", "eval {r}/junk/checkpoint.pt {sets}", "not a checkpoint written"),
    ("eval-a-foreign-torch-file", "eval {r}/foreign/checkpoint.pt {sets}",
     "not a checkpoint written by the kit (holds objects other than tensors"),
    ("eval-an-encoder-not-a-checkpoint", "eval {r}/pre/encoder.pt --out {o} {sets}",
     "not a run checkpoint, a pretrain run's encoder.pt (the backbone only): pass the checkpoint.pt"),
    ("eval-other-agent-sizes", "eval {r}/sized/checkpoint.pt --out {o} {sets}", "does not fit"),
    ("eval-other-frame-size", EVAL + " {sets} --set sim.width=96 --set sim.height=64",
     "at 96x64 (size mismatch for visual_embed.0.weight"),
    ("eval-empty-split", EVAL + " {sets} --set data.episodes_dir={r}/empty", "has no episodes"),
    ("eval-no-split", EVAL + " {sets} --split nosuch", "no 'nosuch' split under {r}/episodes: it has test, train, val"),
    ("eval-no-scene-meshes", EVAL + " {sets} --set data.scenes_dir={r}/noscenes", "point data.scenes_dir at"),
    ("eval-negative-episodes", EVAL + " {sets} --episodes -1", ">= 0"),
    ("eval-no-envs", EVAL + " {sets} --set eval.num_envs=0", "eval.num_envs must be a positive integer"),
    ("ablate-no-grid-file", "ablate {r}/grids/none.yaml", "grid file {r}/grids/none.yaml not found"),
    ("ablate-grid-unknown-key", "ablate {r}/grids/unknown-key.grid.yaml", "unknown key 'runroot' (known here:"),
    ("ablate-grid-config-missing", "ablate {r}/grids/no-config.grid.yaml",
     "experiments.a.config: file {r}/grids/none.yaml not found"),
    ("ablate-grid-encoder-not-a-pretrain-experiment", "ablate {r}/grids/encoder-not-pretrain.grid.yaml",
     "experiments.b.encoder: 'a' is neither a pretrain experiment of this grid nor an encoder.pt file"),
    ("ablate-grid-config-unknown-key", "ablate {r}/grids/config-unknown-key.grid.yaml",
     "experiments.a: {r}/grids/typo.yaml: unknown key 'agent.use_ibb'"),
    ("ablate-grid-seeds-not-a-list", "ablate {r}/grids/seeds-not-a-list.grid.yaml", "seeds: expected a list, got 0"),
    ("ablate-grid-eval-not-a-number", "ablate {r}/grids/eval-not-a-number.grid.yaml",
     "eval.episodes: expected an integer, got 'all'"),
    ("ablate-grid-experiments-a-list", "ablate {r}/grids/experiments-a-list.grid.yaml",
     "experiments: expected a mapping, got ['a']"),
    ("ablate-grid-encoder-a-number", "ablate {r}/grids/encoder-a-number.grid.yaml",
     "experiments.a.encoder: expected a string, got 5"),
    ("report-not-a-results-folder", "report --results {r}/scenes --out {o}", "no evals.csv, not a grid's results"),
    ("ablate-backend-unknown", "ablate {r}/grids/none.yaml --backend lsf", "--backend must be local or slurm"),
    ("episodes-unknown-key", "episodes --scenes {r}/scenes --out {o} {sets} --set episodes.sed=1",
     "unknown key 'episodes.sed'"),
    ("episodes-wrong-type", "episodes --scenes {r}/scenes --out {o} {sets} --set episodes.seed=x",
     "episodes.seed: expected an integer"),
    ("episodes-empty-folder", "episodes --scenes {r}/noscenes --out {o} {sets}", "no manifest.json and no meshes"),
    ("episodes-meshes-in-no-split", "episodes --scenes {r}/flatmeshes --out {o} {sets}",
     "is in no train/, val/ or test/ sub-folder"),
    ("episodes-unknown-split", "episodes --scenes {r}/nomanifest --split vall --out {o} {sets}",
     "--split 'vall': use one of"),
    ("episodes-bad-manifest", "episodes --scenes {r}/badmanifest --out {o} {sets}",
     "make the scene set with `replicate scenes"),
    ("episodes-missing-scene-file", "episodes --scenes {r}/missingscene --out {o} {sets}", "does not exist"),
]


@pytest.mark.parametrize("line,needle", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_every_command_rejects_bad_input_in_one_line_and_leaves_no_file(kit, line, needle, tmp_path):
    import os
    import shlex

    root, cache, sets = kit
    out = root / "out" / tmp_path.name  # a fresh path inside the watched folder
    tiny = [a for s in sets for a in ("--set", s)]  # in place of {sets}: the case's own --set come after it
    args = [b for a in shlex.split(line) for b in (tiny if a == "{sets}" else [a.format(r=root, o=out)])]
    before = snapshot(root)
    env = {k: v for k, v in os.environ.items() if k not in ("RANK", "WORLD_SIZE", "LOCAL_RANK")}
    r = cli(*args, env={**env, "REPLICATE_CACHE": str(cache)}, timeout=240)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, r.stderr[-3000:]
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr[-3000:]
    needle = needle.replace("{r}", str(root))
    assert needle in lines[0] and "Traceback" not in r.stderr and "weights_only" not in r.stderr, lines[0]
    after = snapshot(root)
    changed = sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k))
    assert not changed, changed  # no run directory, no records, no half-written split, nothing rewritten


@pytest.mark.parametrize("args", [["scenes", "--out", "{f}"], ["episodes", "--out", "{f}"],
                                  ["train", "--run-dir", "{f}"], ["pretrain", "--run-dir", "{f}/sub"],
                                  ["eval", "{d}", "--out", "{f}"], ["report", "--out", "{f}"],
                                  ["vo", "train", "{d}/pairs.npz", "--run-dir", "{f}"]], ids=lambda a: a[0])
def test_an_output_folder_that_is_a_file_is_one_line_and_exit_2(args, tmp_path):
    """Before, a 50-line FileExistsError and exit 1. Now one line naming the option and the file, and
    nothing written: the file is as it was and no folder appears."""
    f = tmp_path / "taken"
    f.write_text("mine")
    r = run(*[a.format(f=f, d=tmp_path) for a in args], tmp_path=tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr[-2000:]
    assert lines[0].startswith("error: --") and f"{f} is a file" in lines[0], lines
    assert f.read_text() == "mine" and sorted(p.name for p in tmp_path.iterdir()) == ["taken"]


def test_track_without_wandb_is_refused_before_anything_is_written(tmp_path):
    """`--track` on a machine without wandb used to leave config.yaml and meta.json behind."""
    import importlib.util

    if importlib.util.find_spec("wandb") is not None:
        pytest.skip("wandb is installed here")
    run_dir = tmp_path / "run"
    for args in (["train", "--track", "--run-dir", str(run_dir)], ["pretrain", "--run-dir", str(run_dir), "--set",
                                                                   "train.track=true"]):
        r = run(*args, tmp_path=tmp_path)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and "needs wandb" in lines[0], r.stderr[-2000:]
        assert not run_dir.exists()


def test_the_readme_says_which_commands_take_config_and_set():
    """README "Commands": every command it says takes --config and --set has both (a group: each of its
    subcommands), ablate has --set, and the commands it says take neither have neither."""
    import re
    from pathlib import Path

    import typer

    from replicate.cli import app

    text = " ".join((Path(__file__).resolve().parents[1] / "README.md").read_text().split())
    both, neither = re.search(r"evaluate \((.*?)\) take `--config .*?`(report`.*?) read finished runs and take "
                              r"neither", text).groups()
    both, neither = re.findall(r"`([a-z]+)`", both), re.findall(r"`?([a-z]+)`", neither)

    def leaves(cmd):
        return [c for sub in cmd.commands.values() for c in leaves(sub)] if hasattr(cmd, "commands") else [cmd]

    def options(cmd):
        return {o for p in cmd.params for o in getattr(p, "opts", [])}

    root = typer.main.get_command(app)
    assert len(both) == 9 and neither == ["report", "compare", "figures", "demo"], (both, neither)
    for name in both:
        for cmd in leaves(root.commands[name]):
            assert {"--config", "--set"} <= options(cmd), (name, cmd.name)
    assert "--set" in options(root.commands["ablate"]) and "--config" not in options(root.commands["ablate"])
    for name in neither:
        assert not {"--config", "--set"} & options(root.commands[name]), name


def test_the_probe_tables_rebuild_the_probes_readme_from_its_committed_files(tmp_path):
    """`replicate probe table KIND ROOT EXP...` on the committed probe files gives the rows results/probes/README.md
    shows (§6: AUX+IB's 4375 steps, P(forward) 43.2 %, 5.2 % total variation at the 0.2 m wall; §5: realistic AUX+IB,
    100 episodes, 79.6 % of its forward moves blocked); a wrong kind or folder is one line."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "results" / "probes"
    r = run("probe", "table", "walls", str(root / "walls"), "semi_idealized/aux_ib", tmp_path=tmp_path)
    assert r.returncode == 0, r.stderr
    row = [c.strip() for c in r.stdout.splitlines()[2].split("|")[1:-1]]
    assert row[:5] == ["semi_idealized/aux_ib", "2", "4375", "50", "43.2"] and row[8] == "5.2", row
    r = run("probe", "table", "walls", str(root / "walls_training"), "semi_idealized/aux_ib/frames_0000409600",
            "semi_idealized/aux_ib/frames_0002867200", tmp_path=tmp_path)  # §8: along training
    rows = [[c.strip() for c in line.split("|")[1:-1]] for line in r.stdout.splitlines()[2:4]]
    assert [row[2] for row in rows] == ["3493", "1670"] and [row[8] for row in rows] == ["1.9", "19.9"], rows
    r = run("probe", "table", "actions", str(root / "actions"), "realistic/aux_ib", tmp_path=tmp_path)
    row = [c.strip() for c in r.stdout.splitlines()[2].split("|")[1:-1]]
    assert row[:3] == ["AUX+IB (realistic)", "100", "6224"] and row[5] == "79.6", row
    for args, needle in ((["nope", str(root), "x"], "unknown kind 'nope'"),
                         (["walls", str(tmp_path / "none"), "x"], "is not a folder")):
        bad = run("probe", "table", *args, tmp_path=tmp_path)
        assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and needle in bad.stderr
