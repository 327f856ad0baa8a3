"""`replicate ablate GRID.yaml` (replicate/grid.py): a grid of tiny cells trained, evaluated at their snapshots and at
their end, their results written; a rerun skips, re-evaluates or resumes; a failing cell stays in its cell; --jobs
and the submitit backend give the same results."""

import csv
import gzip
import hashlib
import io
import json
import os
import shutil
from pathlib import Path

import pytest
import torch
from cli_proc import cli
from test_train import TINY

from replicate.analysis import logs
from replicate.config import load_config
from replicate.errors import KitError
from replicate.grid import load_grid, run_cell, run_grid
from replicate.train.runs import read_log

REPO = Path(__file__).resolve().parents[1]
TIMING = ("train_s", "eval_s", "elapsed_train_s")  # done.json's wall-clock fields
PRE = "agent: {encoder: scratch, use_ib: false, use_aux: false, no_aux_goal: raw}\n" \
      "train: {goal_sensor: pointgoal_with_gps_compass}\n"  # pretrain.yaml's agent
CONFIGS = {"pre.yaml": PRE, "no_both.yaml": "agent: {use_aux: false, use_ib: false}\n", "aux_ib.yaml": "{}\n",
           "scratch.yaml": "agent: {encoder: scratch}\n"}
THREE = {"pre": {"config": "pre.yaml", "kind": "pretrain"}, "no_both": {"config": "no_both.yaml", "encoder": "pre"},
         "aux_ib": {"config": "aux_ib.yaml", "encoder": "pre"}}


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """Tiny scenes and episodes (1 val scene x 3 val episodes), the grid-level --set of the tiny config, and a
    working folder that is not the checkout (a cell writing relative to the wrong folder shows)."""
    from replicate.sim.scenes import write_scene_set
    from replicate.task.episodes import make_episodes

    root = tmp_path_factory.mktemp("grid_data")
    mp = pytest.MonkeyPatch()
    mp.setenv("REPLICATE_CACHE", str(root / "cache"))
    for k in ("RANK", "WORLD_SIZE", "LOCAL_RANK", "LOCAL_WORLD_SIZE", "MASTER_ADDR", "MASTER_PORT"):
        mp.delenv(k, raising=False)
    mp.chdir(tmp_path_factory.mktemp("elsewhere"))
    sets = TINY + [f"data.scenes_dir={root / 'scenes'}", f"data.episodes_dir={root / 'episodes'}",
                   "train.workers=1", "train.snapshot_every=32"]  # 64 frames: a snapshot at 32, the end at 64
    write_scene_set(root / "scenes", "mini", 3, 0)
    make_episodes(load_config(None, sets), root / "scenes", root / "episodes")
    yield root, sets
    mp.undo()


def write_grid(folder: Path, sets, experiments, seeds=(0,), **extra) -> Path:
    """A grid file and its experiment configs in `folder`, paths relative to it (JSON is YAML)."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in CONFIGS.items():
        (folder / name).write_text(text)
    grid = {"run_root": "runs", "results": "results", "seeds": list(seeds), "sets": list(sets),
            "eval": {"episodes": 0, "curve_episodes": 2}, "experiments": experiments, **extra}
    (folder / "grid.yaml").write_text(json.dumps(grid, indent=1))
    return folder / "grid.yaml"


def run_here(path: Path, jobs: int = 1):
    """run_grid on the grid file, its paths relative to its folder; (states, what it printed)."""
    from rich.console import Console

    out = io.StringIO()
    states = run_grid(load_grid(path, path.parent), jobs, console=Console(file=out, width=200), poll_s=0.1)
    return states, out.getvalue()


def ablate(folder: Path, *args):
    """`replicate ablate grid.yaml ARGS --json` run in the grid's folder, as a user runs it."""
    env = {k: v for k, v in os.environ.items() if k not in ("RANK", "WORLD_SIZE", "LOCAL_RANK")}
    return cli("ablate", "grid.yaml", *args, "--json", cwd=folder, env={**env, "PYTHONPATH": str(REPO)}, timeout=300)


def mtimes(folder: Path) -> dict:
    return {str(p.relative_to(folder)): p.stat().st_mtime_ns for p in sorted(folder.rglob("*")) if p.is_file()}


def evals(cell: Path) -> dict:
    """{frames: eval summary} of a results cell."""
    return {int(p.stem.split("_")[1]): json.loads(p.read_text()) for p in (cell / "eval").glob("frames_*[0-9].json")}


def metrics(done: dict) -> dict:
    return {k: v for k, v in done.items() if k not in TIMING}


@pytest.fixture(scope="module")
def finished(data, tmp_path_factory):
    """A pretrain and two train experiments on its encoder, one seed, run to the end with --jobs 1."""
    folder = tmp_path_factory.mktemp("finished")
    exps = {**THREE, "aux_ib": {**THREE["aux_ib"], "keep_snapshots": [32, 64]}}  # results/probes/README.md §8
    states, out = run_here(write_grid(folder, data[1], exps))
    return folder, states, out


# ---------------------------------------------------------------------------------------------- the cells
def test_cells_list_pretraining_first_then_seed_by_seed(data, tmp_path):
    """docs/grid.md §2: every pretrain cell first (the others wait for their encoder), then seed by seed in file
    order, so a grid stopped part way holds every experiment's first seeds."""
    exps = {"a": {"config": "aux_ib.yaml", "encoder": "p"}, "p": {"config": "pre.yaml", "kind": "pretrain",
                                                                   "seeds": [0]},
            "b": {"config": "no_both.yaml", "encoder": "q", "seeds": [2, 0]},
            "q": {"config": "pre.yaml", "kind": "pretrain", "seeds": [1, 0]}}
    grid = load_grid(write_grid(tmp_path, data[1], exps, seeds=[0, 1, 2]), tmp_path)
    assert grid.cells() == [("p", 0), ("q", 1), ("q", 0), ("a", 0), ("b", 0), ("a", 1), ("a", 2), ("b", 2)]


def test_the_results_log_drops_the_lr_and_training_episodes_and_rounds_to_four_digits(tmp_path):
    """replicate.analysis.logs (docs/grid.md §3): hand-made records in, the kept keys at 4 significant digits out,
    a key an update did not log stays absent from it; every key the report's figures and claims read stays; a
    results cell reads the new file, else the old gzipped lines."""
    from replicate.analysis import logs
    from replicate.analysis.plots import GROUPS
    from replicate.analysis.results import AUX_TERMS

    rec = {"update": 3, "frames": 1536, "fps": 812.3, "elapsed_s": 9.5, "lr": 2.5e-4, "episodes": 4,
           "time_sim": 0.18, "time_comm": 0.04, "train_success": 0.5, "train_spl": 0.4,
           "window_success": 0.123456789, "gps": 0.16549, "information": 1 / 3 * 1e-7}
    text = json.dumps(rec) + "\n\n" + json.dumps({**rec, "update": 4, "frames": 2048, "grad_aux": 2.71828}) + "\n"
    out = logs.decode(logs.encode(logs.lines(text)))
    assert out[0] == {"update": 3, "frames": 1536, "fps": 812.3, "elapsed_s": 9.5, "time_sim": 0.18,
                      "time_comm": 0.04, "window_success": 0.1235, "gps": 0.1655, "information": 3.333e-08}
    assert out[1]["frames"] == 2048 and out[1]["grad_aux"] == 2.718 and len(out) == 2
    assert logs.encode(out) == logs.encode(logs.lines(text))  # thinning a thinned log changes nothing
    read = {"update", "frames", "fps", "time_update", "information", "clip_coef", *AUX_TERMS,
            *(f"grad_{g}" for g in GROUPS), *(f"share_lstm_{g}" for g in GROUPS), "window_success", "window_spl",
            "window_softspl"}
    assert set(logs.decode(logs.encode([{k: 0.5 for k in read}]))[0]) == read
    (tmp_path / logs.OLD_FILE).write_bytes(gzip.compress(text.encode()))
    assert logs.read(tmp_path) == logs.lines(text)  # a folder made before: its lines as they are
    (tmp_path / logs.FILE).write_bytes(logs.encode(logs.lines(text)))
    assert logs.read(tmp_path) == out


def test_a_grid_writes_every_cell_its_results(finished, data):
    """Each cell: done.json, config.yaml, meta.json (a train cell's names the pretrain cell's encoder by its
    SHA-256), its log = the run's log thinned, and an eval at the snapshot (32 frames) and at the end (64)."""
    folder, states, _ = finished
    assert states == {("pre", 0): "done", ("no_both", 0): "done", ("aux_ib", 0): "done"}
    encoder = folder / "results" / "pre" / "seed0" / "encoder.pt"
    assert encoder.read_bytes() == (folder / "runs" / "pre" / "seed0" / "encoder.pt").read_bytes()
    for name in THREE:
        cell, run = folder / "results" / name / "seed0", folder / "runs" / name / "seed0"
        assert (cell / "config.yaml").read_text() == (run / "config.yaml").read_text()
        assert load_config(cell / "config.yaml").train.total_frames == 64
        meta = json.loads((cell / "meta.json").read_text())
        assert meta["seed"] == 0 and meta["command"] == ("pretrain" if name == "pre" else "train")
        if name != "pre":
            assert meta["encoder_sha256"] == hashlib.sha256(encoder.read_bytes()).hexdigest()
        kept = logs.read(cell)
        assert not (cell / logs.OLD_FILE).exists()
        full = read_log(run)
        assert [r["frames"] for r in kept] == [r["frames"] for r in full] and "window_success" in kept[-1]
        assert "train_success" in full[-1] and "train_success" not in kept[-1] and "fps" in kept[-1]
        assert sorted(p.name for p in (cell / "eval").iterdir()) == [
            "frames_0000000032.json", "frames_0000000032_episodes.jsonl.gz",
            "frames_0000000064.json", "frames_0000000064_episodes.jsonl.gz"]
        done = json.loads((cell / "done.json").read_text())
        final = evals(cell)[64]
        from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
        tb = EventAccumulator(str(run / "tb")).Reload()  # the val evals beside the training curves
        assert [(e.step, round(e.value, 4)) for e in tb.Scalars("eval/success")] == \
            [(f, round(evals(cell)[f]["success"]["mean"], 4)) for f in (32, 64)]
        assert (done["experiment"], done["seed"], done["frames"]) == (name, 0, 64)
        assert {k: done[k] for k in ("success", "spl", "softspl")} == {k: final[k]["mean"] for k in
                                                                       ("success", "spl", "softspl")}


def test_a_cell_keeps_the_snapshots_its_grid_names_compact_for_the_probes(finished, data):
    """keep_snapshots: [32, 64] on aux_ib: RESULTS/snapshots/ holds both, kept (no backbone, float16), and they read
    back with the cell's config.yaml as the run's own snapshots within float16; no_both keeps none."""
    from replicate.analysis import snapshots as S
    from replicate.io import load_checkpoint
    from replicate.train.runs import resolve_run

    folder = finished[0]
    cell, run = folder / "results" / "aux_ib" / "seed0", folder / "runs" / "aux_ib" / "seed0"
    assert sorted(p.name for p in (cell / "snapshots").iterdir()) == ["frames_0000000032.pt", "frames_0000000064.pt"]
    assert not (folder / "results" / "no_both" / "seed0" / "snapshots").exists()
    for name in ("frames_0000000032.pt", "frames_0000000064.pt"):
        kept = cell / "snapshots" / name
        cfg, ckpt = resolve_run(kept)
        assert S.is_kept(kept) and cfg.train.total_frames == 64 and cfg.agent.encoder == "pretrained"
        whole = load_checkpoint(S.expand(kept, folder))["policy"]
        own = load_checkpoint(run / "snapshots" / name)["policy"]
        assert all(torch.allclose(whole[k], v, rtol=1e-3, atol=1e-4) for k, v in own.items() if v.is_floating_point())


def test_keep_snapshots_is_refused_where_no_frozen_encoder_is_kept_and_at_a_frame_with_no_snapshot(data, tmp_path):
    """At load time: a pretrain experiment, a frame no snapshot has, no seed 0, a scratch encoder."""
    with pytest.raises(KitError, match="keep_snapshots: only an agent"):
        load_grid(write_grid(tmp_path / "a", data[1], {"pre": {**THREE["pre"], "keep_snapshots": [32]}}),
                  tmp_path / "a")
    for i, (entry, needle) in enumerate([({"keep_snapshots": [48]}, "48 is not a snapshot of the run"),
                                         ({"keep_snapshots": [96]}, "96 is not a snapshot"),
                                         ({"keep_snapshots": [32], "seeds": [1]}, "has no seed 0"),
                                         ({"keep_snapshots": [32], "config": "scratch.yaml", "encoder": ""},
                                          "this one trains its own")]):
        exps = {"pre": THREE["pre"], "b": {**THREE["no_both"], **entry}}
        with pytest.raises(KitError, match=needle):
            load_grid(write_grid(tmp_path / f"b{i}", data[1], exps), tmp_path / f"b{i}")


def test_snapshots_are_evaluated_on_the_curve_episodes_and_the_end_on_the_whole_split(finished, data):
    """eval.curve_episodes = 2 for the snapshot, eval.episodes = 0 (the whole val split: 3 episodes) at the end;
    each summary's means are the means of its own episode records."""
    split = json.loads(gzip.decompress((data[0] / "episodes" / "val" / "val.json.gz").read_bytes()))["episodes"]
    assert len(split) == 3
    for name in THREE:
        cell = finished[0] / "results" / name / "seed0"
        for frames, s in evals(cell).items():
            recs = [json.loads(x) for x in gzip.decompress(
                (cell / "eval" / f"frames_{frames:010d}_episodes.jsonl.gz").read_bytes()).splitlines()]
            want = 2 if frames == 32 else 3
            assert (s["frames"], s["final"], s["split"], s["episodes"], len(recs)) == \
                (frames, frames == 64, "val", want, want)
            assert [r["episode_id"] for r in recs] == [str(e["episode_id"]) for e in split[:want]]
            for k in ("success", "spl", "softspl", "distance_to_goal"):
                assert s[k]["mean"] == pytest.approx(sum(r[k] for r in recs) / want, abs=1e-4), (name, frames, k)


def test_evals_csv_has_a_row_per_cell_and_evaluated_checkpoint(finished):
    """RESULTS/evals.csv: one row per (cell, checkpoint), snapshot rows included, its numbers the eval files'."""
    results = finished[0] / "results"
    with open(results / "evals.csv") as f:
        rows = list(csv.DictReader(f))
    assert sorted((r["experiment"], r["seed"], r["frames"], r["final"]) for r in rows) == sorted(
        (n, "0", fr, str(fr == "64")) for n in THREE for fr in ("32", "64"))
    for r in rows:
        s = evals(results / r["experiment"] / "seed0")[int(r["frames"])]
        assert int(r["episodes"]) == s["episodes"] and r["split"] == "val"
        for k in ("success", "spl", "softspl", "distance_to_goal"):
            assert float(r[k]) == s[k]["mean"], (r["experiment"], r["frames"], k)
        assert float(r["spl_half95"]) == s["spl"]["half95"]
        assert (results / r["records"]).is_file()


# ---------------------------------------------------------------------------------------------- reruns
def test_a_rerun_skips_finished_cells(finished, tmp_path):
    """Every cell done: no cell starts, nothing under results or runs is written again."""
    folder = tmp_path / "copy"
    shutil.copytree(finished[0], folder)
    before = mtimes(folder)
    states, out = run_here(folder / "grid.yaml")
    assert set(states.values()) == {"done"} and ": running" not in out, out
    assert mtimes(folder) == before


def test_a_cell_whose_results_were_deleted_is_evaluated_again_not_retrained(finished, tmp_path):
    """Its run folder holds a finished run: the rerun evaluates it and writes its results (the same numbers),
    the run's log and checkpoint stay as they were."""
    folder = tmp_path / "copy"
    shutil.copytree(finished[0], folder)
    cell, run = folder / "results" / "no_both" / "seed0", folder / "runs" / "no_both" / "seed0"
    done = json.loads((cell / "done.json").read_text())
    shutil.rmtree(cell)
    before = {f: (run / f).stat().st_mtime_ns for f in ("log.jsonl", "checkpoint.pt")}
    log = (run / "log.jsonl").read_bytes()
    states, _ = run_here(folder / "grid.yaml")
    assert states[("no_both", 0)] == "done"
    assert {f: (run / f).stat().st_mtime_ns for f in before} == before and (run / "log.jsonl").read_bytes() == log
    assert metrics(json.loads((cell / "done.json").read_text())) == metrics(done)
    assert sorted(evals(cell)) == [32, 64]
    out = (folder / "runs" / "no_both" / "seed0.out").read_text()
    assert out.count("training in") == 1 and "resuming" not in out  # the first run's training only


def test_only_runs_the_named_experiments_cells_and_leaves_the_others_as_they_are(finished, tmp_path):
    """`ablate --only aux_ib`: of two train cells whose results were deleted, only aux_ib's is evaluated again; its
    encoder's cell (left out, but done) is read, not rerun; no_both's results stay absent."""
    folder = tmp_path / "copy"
    shutil.copytree(finished[0], folder)
    for name in ("no_both", "aux_ib"):
        shutil.rmtree(folder / "results" / name / "seed0")
    r = ablate(folder, "--only", "aux_ib")
    assert r.returncode == 0, r.stderr[-3000:]
    assert json.loads(r.stdout.strip().splitlines()[-1]) == {"aux_ib/seed0": "done"}
    assert (folder / "results" / "aux_ib" / "seed0" / "done.json").is_file()
    assert not (folder / "results" / "no_both" / "seed0").exists()


def test_only_an_experiment_the_grid_lacks_is_one_line(data, tmp_path):
    write_grid(tmp_path, data[1], THREE)
    r = ablate(tmp_path, "--only", "aux_ib", "--only", "aux")
    assert r.returncode != 0 and "Traceback" not in r.stderr, r.stderr
    assert r.stderr.strip().splitlines() == ["error: --only aux: no such experiment in grid.yaml; its experiments: "
                                             "pre, no_both, aux_ib"], r.stderr
    assert not (tmp_path / "runs").exists()


def test_an_interrupted_cell_resumes_from_its_checkpoint(data, tmp_path):
    """A cell whose run stopped at 32 of its 64 frames: the grid resumes it; its log goes on from the checkpoint
    (updates 1-4, no gap, no duplicate, the first two records as they were) and both checkpoints are evaluated."""
    exps = {"a": {"config": "scratch.yaml"}}
    grid = load_grid(write_grid(tmp_path, [*data[1], "train.total_frames=32"], exps), tmp_path)
    run_cell(grid, "a", 0, log=lambda m: None)  # stopped part way: 32 frames
    shutil.rmtree(tmp_path / "results")
    run = tmp_path / "runs" / "a" / "seed0"
    first = (run / "log.jsonl").read_text().splitlines()
    lines = []
    grid = load_grid(write_grid(tmp_path, data[1], exps), tmp_path)
    done = run_cell(grid, "a", 0, log=lines.append)
    assert any("resuming" in x for x in lines) and not any("training in" in x for x in lines)
    log = [json.loads(x) for x in (run / "log.jsonl").read_text().splitlines()]
    assert [r["update"] for r in log] == [1, 2, 3, 4] and [r["frames"] for r in log] == [16, 32, 48, 64]
    assert (run / "log.jsonl").read_text().splitlines()[:2] == first
    assert done["frames"] == 64
    cell = tmp_path / "results" / "a" / "seed0"
    assert {f: (s["final"], s["episodes"]) for f, s in evals(cell).items()} == {32: (False, 2), 64: (True, 3)}


def test_a_run_killed_between_its_last_log_line_and_its_checkpoint_is_trained_on(data, tmp_path):
    """The log's last line is written before that update's checkpoint: a log at the budget over a checkpoint at 32
    frames is an unfinished run. The grid resumes it (from the checkpoint, not the log), and a snapshot the killed
    run took after its checkpoint is dropped, not evaluated."""
    exps = {"a": {"config": "scratch.yaml"}}
    grid = load_grid(write_grid(tmp_path, [*data[1], "train.total_frames=32"], exps), tmp_path)
    run_cell(grid, "a", 0, log=lambda m: None)
    shutil.rmtree(tmp_path / "results")
    run = tmp_path / "runs" / "a" / "seed0"
    lines = (run / "log.jsonl").read_text().splitlines()
    fake = [json.dumps({**json.loads(lines[-1]), "update": 3 + k, "frames": 48 + 16 * k}) for k in range(2)]
    (run / "log.jsonl").write_text("\n".join(lines + fake) + "\n")  # the log says 64 frames, the checkpoint 32
    shutil.copyfile(run / "checkpoint.pt", run / "snapshots" / "frames_0000000048.pt")  # taken after it
    done = run_cell(load_grid(write_grid(tmp_path, data[1], exps), tmp_path), "a", 0, log=lambda m: None)
    log = [json.loads(x) for x in (run / "log.jsonl").read_text().splitlines()]
    assert [r["update"] for r in log] == [1, 2, 3, 4] and log[2] != json.loads(fake[0])  # trained, not the fake
    assert done["frames"] == 64 and sorted(evals(tmp_path / "results" / "a" / "seed0")) == [32, 64]


# ---------------------------------------------------------------------------------------------- failures
def test_a_training_that_aborts_after_its_final_checkpoint_goes_on_to_its_evals(data, tmp_path, monkeypatch):
    """docs/ddppo.md "Ending a run": a worker that exits non-zero once the final checkpoint is written (the teardown
    abort) leaves a complete run; the cell says so and is evaluated. One that fails before it fails the cell."""
    from replicate.train import launch

    real = launch.train_here_or_in_workers

    def aborts_at_exit(*args, **kwargs):
        real(*args, **kwargs)
        raise launch.WorkersFailed(250)

    monkeypatch.setattr(launch, "train_here_or_in_workers", aborts_at_exit)
    grid = load_grid(write_grid(tmp_path, data[1], {"a": {"config": "scratch.yaml"}}), tmp_path)
    lines = []
    done = run_cell(grid, "a", 0, log=lines.append)
    assert done["frames"] == 64 and sorted(evals(tmp_path / "results" / "a" / "seed0")) == [32, 64]
    assert any("exited with code 250 after the final checkpoint" in x for x in lines)

    def fails(*args, **kwargs):
        raise launch.WorkersFailed(250)

    monkeypatch.setattr(launch, "train_here_or_in_workers", fails)
    with pytest.raises(launch.WorkersFailed):
        run_cell(grid, "a", 1, log=lines.append)  # seed 1: no checkpoint yet


def test_a_failing_cell_is_reported_and_the_other_cells_finish(data, tmp_path):
    """A pretrain cell that fails (no episodes), a train cell on its encoder (skipped), a cell whose encoder file
    does not exist (fails), and a good cell (done): `replicate ablate` exits 1 and names each failure."""
    exps = {"pre_bad": {"config": "pre.yaml", "kind": "pretrain", "sets": [f"data.episodes_dir={tmp_path}/none"]},
            "on_bad": {"config": "no_both.yaml", "encoder": "pre_bad"},
            "no_file": {"config": "aux_ib.yaml", "sets": ["agent.encoder=file:/nonexistent.pt"]},
            "good": {"config": "scratch.yaml"}}
    write_grid(tmp_path, data[1], exps)
    r = ablate(tmp_path, "--jobs", "2")
    assert r.returncode == 1, r.stderr[-3000:]
    states = json.loads(r.stdout.strip().splitlines()[-1])
    assert states == {"pre_bad/seed0": "failed", "on_bad/seed0": "skipped", "no_file/seed0": "failed",
                      "good/seed0": "done"}
    lines = {ln.split(":")[0]: ln for ln in r.stderr.splitlines() if ln.startswith("[grid] ")}
    assert "make them with `replicate episodes`" in lines["[grid] pre_bad seed 0"]
    assert "failed - error: " in lines["[grid] no_file seed 0"] and "/nonexistent.pt" in lines["[grid] no_file seed 0"]
    assert "skipped - its encoder" in lines["[grid] on_bad seed 0"]
    results = tmp_path / "results"
    assert sorted(p.parent.parent.name for p in results.glob("*/seed0/done.json")) == ["good"]
    assert not (tmp_path / "runs" / "on_bad").exists()  # never started


# ---------------------------------------------------------------------------------------------- backends
def test_jobs_2_gives_the_results_of_jobs_1(finished, data, tmp_path):
    """Cells side by side change no number (train.workers = 1 on CPU is deterministic): the same done.json and
    eval summaries, timings aside."""
    states, _ = run_here(write_grid(tmp_path, data[1], THREE), jobs=2)
    assert set(states.values()) == {"done"}
    for name in THREE:
        ours, ref = tmp_path / "results" / name / "seed0", finished[0] / "results" / name / "seed0"
        assert metrics(json.loads((ours / "done.json").read_text())) == \
            metrics(json.loads((ref / "done.json").read_text()))
        assert evals(ours) == evals(ref)


def test_the_submitit_local_executor_runs_the_cells(data, tmp_path):
    """--backend slurm --cluster local: each cell a submitit job (here a local process), with its job folder."""
    write_grid(tmp_path, data[1], {"a": {"config": "scratch.yaml"}})
    r = ablate(tmp_path, "--backend", "slurm", "--cluster", "local")
    assert r.returncode == 0, r.stderr[-3000:]
    assert json.loads(r.stdout.strip().splitlines()[-1]) == {"a/seed0": "done"}
    done = json.loads((tmp_path / "results" / "a" / "seed0" / "done.json").read_text())
    assert done["frames"] == 64 and sorted(evals(tmp_path / "results" / "a" / "seed0")) == [32, 64]
    jobs = [p for p in (tmp_path / "runs" / "slurm").glob("*/*_result.pkl")]
    assert len(jobs) == 1  # the cell ran as one submitit job


# ---------------------------------------------------------------------------------------------- shipped grids
GRIDS = sorted((REPO / "paper_configs" / "grids").glob("*.yaml"))


@pytest.mark.parametrize("path", GRIDS, ids=lambda p: p.name)
def test_every_shipped_grid_loads_and_pairs_each_experiment_with_its_config_and_encoder(path, tmp_path, monkeypatch):
    """From any folder: each experiment SETTING/NAME runs paper_configs/[mini/]SETTING/NAME.yaml on the encoder
    of pretrain/SETTING (the scratch-encoder one on none), a pretrain experiment runs its setting's pretrain file."""
    monkeypatch.chdir(tmp_path)
    grid = load_grid(path, REPO if path.stem == "demo" else None)  # demo.yaml names a clone's encoder.pt file
    configs = REPO / "replicate" / "paper_configs" / ("" if path.stem == "paper" else "mini")
    assert grid.experiments
    for name, exp in grid.experiments.items():
        setting, variant = name.split("/")
        if exp.kind == "pretrain":
            assert variant in ("semi_idealized", "realistic") and setting == "pretrain"
            want = configs / ("pretrain.yaml" if variant == "semi_idealized" else "pretrain_realistic.yaml")
        else:
            want = configs / setting / f"{variant}.yaml"
            if variant == "aux_ib_scratch":
                assert exp.encoder == "", name
            else:  # the grid's pretrain experiment, or the encoder.pt such a grid wrote (demo.yaml)
                assert exp.encoder == f"pretrain/{setting}" or \
                    Path(exp.encoder).parts[-4:] == ("pretrain", setting, "seed0", "encoder.pt"), name
        assert Path(exp.config).resolve() == want.resolve(), name


# ---------------------------------------------------------------------------------------------- the odometry baseline
def test_an_odometry_cell_collects_trains_its_vo_and_evaluates_the_pretrain_cells_agent_on_it(data, tmp_path):
    """docs/odometry.md §6: the pretrain cell keeps its GPS+Compass agent (policy.pt: the checkpoint's weights and
    config); the odometry cell collects pairs with it, trains its VO model and evaluates that agent on the whole val
    split with the VO estimate for its sensor; its frames are the agent's, its seconds the collection and VO
    training; the traced episodes carry the estimate beside the true path."""
    import torch

    exps = {"pre": {"config": "pre.yaml", "kind": "pretrain"},
            "odo": {"config": "pre.yaml", "kind": "odometry", "encoder": "pre"}}
    folder = tmp_path / "g"
    states, _ = run_here(write_grid(folder, [*data[1], "vo.pairs=40", "vo.epochs=1"], exps))
    assert states == {("pre", 0): "done", ("odo", 0): "done"}
    res, runs = folder / "results", folder / "runs"
    policy = torch.load(res / "pre" / "seed0" / "policy.pt", weights_only=True)
    ckpt = torch.load(runs / "pre" / "seed0" / "checkpoint.pt", weights_only=True)
    assert set(policy) == {"policy", "config", "frames", "command"} and policy["frames"] == ckpt["frames"] == 64
    assert all(torch.equal(policy["policy"][k], ckpt["policy"][k]) for k in ckpt["policy"])
    cell = res / "odo" / "seed0"
    metrics = json.loads((cell / "vo_metrics.json").read_text())
    assert metrics["pairs"] == 40 and metrics == json.loads((runs / "odo" / "seed0" / "vo_metrics.json").read_text())
    (summary,) = evals(cell).values()
    assert (summary["frames"], summary["final"], summary["episodes"]) == (64, True, 3)
    assert summary["odometry"] == str(runs / "odo" / "seed0" / "vo.pt")
    assert summary["checkpoint"] == str(res / "pre" / "seed0" / "policy.pt")
    done = json.loads((cell / "done.json").read_text())
    clock = json.loads((runs / "odo" / "seed0" / "clock.json").read_text())
    assert done["frames"] == 64 and done["train_s"] == pytest.approx(clock["collect_s"] + clock["vo_train_s"], abs=0.2)
    assert json.loads((cell / "meta.json").read_text())["command"] == "odometry"
    traced = json.loads(gzip.decompress((cell / "trajectories.json.gz").read_bytes()))["episodes"]
    assert traced and all(len(t["estimate"]) == len(t["agent"]) == t["steps"] + 1 for t in traced)
    rows = list(csv.DictReader(open(res / "evals.csv")))
    assert [(r["experiment"], r["frames"]) for r in rows if r["experiment"] == "odo"] == [("odo", "64")]
    # a second writer of the same cell (another grid on the same folder) is refused, as a second training is
    import subprocess
    import sys

    from replicate.errors import KitError

    grid = load_grid(folder / "grid.yaml", folder)
    for name in ("odo", "pre"):  # an odometry cell and a training cell
        (res / name / "seed0" / "done.json").unlink()
        holder = subprocess.Popen([sys.executable, "-c", "import fcntl, sys, time; f = open(sys.argv[1], 'w'); "
                                   "fcntl.flock(f, fcntl.LOCK_EX); f.write('4242\\n'); f.flush(); "
                                   "print('held', flush=True); time.sleep(60)", str(runs / name / "seed0" / ".lock")],
                                  stdout=subprocess.PIPE, text=True)
        try:
            assert holder.stdout.readline() == "held\n"
            before = mtimes(folder)
            with pytest.raises(KitError, match=rf"{name}/seed0 is being written by another live process \(pid 4242\): "
                               r"let the grid that runs it finish, or stop that grid \(its cells resume from their "
                               r"checkpoints when it starts again\)$"):
                run_cell(grid, name, 0, log=lambda m: None)
            assert mtimes(folder) == before  # refused before anything was written
        finally:
            holder.kill()
            holder.wait()


def test_an_odometry_experiment_must_name_its_gps_compass_agent(data, tmp_path):
    from replicate.errors import KitError

    exps = {"pre": {"config": "pre.yaml", "kind": "pretrain"}, "odo": {"config": "pre.yaml", "kind": "odometry"}}
    with pytest.raises(KitError, match=r"experiments.odo.encoder: an odometry experiment names the pretrain"):
        load_grid(write_grid(tmp_path, data[1], exps), tmp_path)


def test_a_grid_naming_a_missing_encoder_file_is_refused_at_load(data, tmp_path):
    """Before, the grid ran, printed a 'skipped' table, wrote an empty evals.csv and exited 1."""
    from replicate.errors import KitError

    exps = {"a": {"config": "aux_ib.yaml", "encoder": "gone/encoder.pt"}}
    with pytest.raises(KitError, match=r"experiments.a.encoder: file .*gone/encoder.pt not found"):
        load_grid(write_grid(tmp_path, data[1], exps), tmp_path)
    assert not (tmp_path / "results").exists()


def test_a_running_cell_shows_its_progress_as_train_prints_it(data, tmp_path):
    """Off a terminal, `ablate` prints each running cell's progress line (update / total, frames, fps,
    Success, SPL, time left), as `replicate train` does, at most progress_s apart (0 here: every poll)."""
    from rich.console import Console

    out = io.StringIO()
    path = write_grid(tmp_path, [*data[1], "train.total_frames=256"], {"solo": {"config": "scratch.yaml"}})
    run_grid(load_grid(path, tmp_path), 1, console=Console(file=out, width=300), poll_s=0.05, progress_s=0)
    lines = [ln for ln in out.getvalue().splitlines() if ln.startswith("[grid] solo seed 0: running - update ")]
    assert lines and all(" frames, " in ln and " fps" in ln for ln in lines), out.getvalue()[-2000:]
    assert lines[-1].split("running - update ")[1].split("/")[1].startswith("16,")  # 256 frames / 16 per update


def test_grid_v3s_core_file_holds_its_first_ten_experiments(monkeypatch):
    """docs/grid.md §9: mini_core_v3.yaml runs grid v3's core first. Its cells must be mini_v3.yaml's own cells (the
    same results folder, encoder, kept snapshots and resolved config), or the two files would train different agents
    under one name."""
    import dataclasses

    monkeypatch.chdir(REPO)
    core, whole = load_grid("paper_configs/grids/mini_core_v3.yaml"), load_grid("paper_configs/grids/mini_v3.yaml")
    assert list(core.experiments) == list(whole.experiments)[:10]
    assert (core.results, core.run_root) == (whole.results, whole.run_root)
    assert set(core.cells()) < set(whole.cells()) and len(core.cells()) == 34  # docs/grid.md §9's core
    for name, seed in core.cells():
        assert core.experiments[name] == whole.experiments[name], name
        assert core.encoder_of(name) == whole.encoder_of(name)
        assert dataclasses.asdict(core.load(name, seed)[2]) == dataclasses.asdict(whole.load(name, seed)[2])


@pytest.mark.parametrize("entry", [None, "aux_ib.yaml", ["aux_ib.yaml"]])
def test_an_experiment_that_is_not_a_mapping_is_one_line(data, tmp_path, entry):
    from replicate.errors import KitError

    with pytest.raises(KitError, match=r"experiments.a must be a mapping with config"):
        load_grid(write_grid(tmp_path, data[1], {"a": entry}), tmp_path)


@pytest.mark.parametrize("path", sorted(p.relative_to(REPO).as_posix() for p in [
    *(REPO / "paper_configs" / "grids").glob("*.yaml"), *(REPO / "results" / "screens").glob("*.yaml")]))
def test_every_shipped_grid_file_resolves_each_cells_config(path, monkeypatch):
    """Each shipped grid file loads and every cell's config resolves (the grid's sets, then the experiment's). Screen
    3's file drives v2's GPS+Compass policies, which left the tree (docs/grid.md §9): it refuses in one line."""
    from replicate.errors import KitError

    monkeypatch.chdir(REPO)
    if path == "results/screens/odometry.yaml":
        with pytest.raises(KitError, match=r"encoder: file results/mini/pretrain/realistic/seed0/policy.pt not found"):
            load_grid(path)
        return
    grid = load_grid(path)
    for name, seed in grid.cells():
        cfg = grid.load(name, seed)[2]
        assert cfg.seed == seed and cfg.train.total_frames > 0
    if path.endswith("mini_v3.yaml"):  # docs/grid.md §9's budgets
        frames = {n: grid.load(n, 0)[2].train.total_frames for n in grid.experiments}
        assert frames["semi_idealized/aux_ib"] == 1536000 and frames["realistic/aux_ib"] == 1536000
        assert frames["realistic/beta_decay"] == 1536000 and len(grid.cells()) == 56
    for name, e in grid.experiments.items():  # a kept snapshot is one the run writes
        cfg = grid.load(name, 0)[2]
        assert all(f % cfg.train.snapshot_every == 0 and f <= cfg.train.total_frames for f in e.keep_snapshots), name
