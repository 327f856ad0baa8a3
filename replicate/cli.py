"""The `replicate` command line. Every command takes `--config` (YAML) and `--set key=value` overrides; bad input
ends with one line on stderr and exit code 2."""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path
from typing import List, Optional

import numpy as np
import typer
from rich.console import Console
from rich.progress import Progress

from replicate.config import Config, dump_config, load_config
from replicate.errors import KitError
from replicate.train.launch import WorkersFailed

app = typer.Typer(add_completion=False, pretty_exceptions_enable=False, no_args_is_help=True,
                  help="Replication kit: Realistic PointGoal Navigation via Auxiliary Losses and Information Bottleneck")
bench_app = typer.Typer(no_args_is_help=True, help="Benchmarks (numbers to report, not tests).")
app.add_typer(bench_app, name="bench")
console = Console(stderr=True)

ConfigOpt = typer.Option(None, "--config", "-c", help="YAML config (see paper_configs/)")
SetOpt = typer.Option(None, "--set", help="override a config key, e.g. --set sim.width=128 (repeatable)")


def _cfg(config: Optional[Path], sets: Optional[List[str]]) -> Config:
    return load_config(config, sets or [])


@app.command()
def scenes(config: Optional[Path] = ConfigOpt, sets: Optional[List[str]] = SetOpt,
           out: Optional[Path] = typer.Option(None, help="output folder (default: data.scenes_dir)"),
           preset: Optional[str] = typer.Option(None, help="mini or gibson (default: scenes.preset)"),
           count: Optional[int] = typer.Option(None, help="number of scenes (default: scenes.count)"),
           seed: Optional[int] = typer.Option(None, help="base seed (default: scenes.seed)")):
    """Generate a procedural apartment scene set split into train/val/test."""
    from replicate.sim.scenes import write_scene_set

    cfg = _cfg(config, sets)
    out = out or Path(cfg.data.scenes_dir)
    manifest = write_scene_set(out, preset or cfg.scenes.preset, count or cfg.scenes.count,
                               cfg.scenes.seed if seed is None else seed, tuple(cfg.scenes.splits), cfg.scenes.format)
    per = {}
    for s in manifest["scenes"]:
        per[s["split"]] = per.get(s["split"], 0) + 1
    console.print(f"wrote {len(manifest['scenes'])} scenes to {out} ({per})")


def make_episodes(cfg: Config, scenes_dir: Path, out: Path, splits=("train", "val", "test")) -> dict:
    """Episodes for every scene of a scene set (its manifest.json), one habitat json.gz per split."""
    from replicate.sim.scenes import load_scene_mesh
    from replicate.sim.world import navgrid_for
    from replicate.task.episodes import generate_episodes, save_episodes

    manifest_path = Path(scenes_dir) / "manifest.json"
    if not manifest_path.is_file():
        raise KitError(f"{manifest_path} not found: make scenes first with `replicate scenes --out {scenes_dir}`")
    try:
        manifest = json.loads(manifest_path.read_text())
        entries = manifest["scenes"]
    except (json.JSONDecodeError, KeyError, TypeError) as e:
        raise KitError(f"{manifest_path}: not a scene-set manifest ({e}); make the scene set with "
                       f"`replicate scenes --out {scenes_dir}`") from None
    made = {}
    for split in splits:
        n = cfg.episodes.per_scene.get(split, 0)
        eps = []
        for k, s in enumerate(e for e in entries if e["split"] == split):
            path = Path(scenes_dir) / s["file"]
            mesh = load_scene_mesh(path, cfg.sim.up_axis)
            grid = navgrid_for(mesh, cfg.sim, s["file"], path.read_bytes() + cfg.sim.up_axis.encode())
            rng = np.random.default_rng([cfg.episodes.seed, int(s.get("seed", k)), splits.index(split)])
            eps += generate_episodes(grid, s["file"], n, rng, cfg.episodes.generator, id_offset=len(eps),
                                     upsample=cfg.sim.geodesic_upsample, field_cache=cfg.sim.goal_field_cache)
        made[split] = eps
    for split, eps in made.items():  # written once every split is made: a failed split leaves no other one behind
        if eps:
            save_episodes(Path(out) / split / f"{split}.json.gz", eps)
    return {split: len(eps) for split, eps in made.items()}


@app.command()
def episodes(config: Optional[Path] = ConfigOpt, sets: Optional[List[str]] = SetOpt,
             scenes_dir: Optional[Path] = typer.Option(None, "--scenes", help="scene set (default: data.scenes_dir)"),
             out: Optional[Path] = typer.Option(None, help="output folder (default: data.episodes_dir)")):
    """Generate PointNav episodes (habitat's rules) for a scene set, as habitat json.gz files."""
    cfg = _cfg(config, sets)
    scenes_dir = scenes_dir or Path(cfg.data.scenes_dir)
    out = out or Path(cfg.data.episodes_dir)
    t0 = time.time()
    counts = make_episodes(cfg, scenes_dir, out)
    console.print(f"wrote episodes {counts} to {out} in {time.time() - t0:.1f} s")


@app.command()
def view(config: Optional[Path] = ConfigOpt, sets: Optional[List[str]] = SetOpt,
         episodes_file: Path = typer.Option(..., "--episodes", help="habitat episodes .json.gz"),
         index: int = typer.Option(0, help="which episode of the file"),
         out: Path = typer.Option(Path("figures/view.png"), help="PNG to write"),
         frames: int = typer.Option(4, help="depth frames along the geodesic path"),
         noise: str = typer.Option("v017_cuda", help="Redwood mode for the noisy row")):
    """Write a PNG: top-down navigability map with start, goal and geodesic path, and clean/noisy depth frames."""
    from replicate.analysis.view import render_view
    from replicate.sim.world import World
    from replicate.task.episodes import load_episodes

    cfg = _cfg(config, sets)
    eps = load_episodes(episodes_file)
    if not 0 <= index < len(eps):
        raise KitError(f"{episodes_file}: --index {index} out of range (the file has {len(eps)} episodes)")
    world = World(cfg.sim, cfg.data.scenes_dir)
    info = render_view(cfg, world, eps[index], out, frames, noise)
    console.print(f"wrote {info['path']} (geodesic {info['geodesic']:.2f} m)")


@bench_app.command("sim")
def bench_sim_cmd(config: Optional[Path] = ConfigOpt, sets: Optional[List[str]] = SetOpt,
                  envs: int = typer.Option(16, help="environments stepped together"),
                  height: int = typer.Option(128), width: int = typer.Option(128),
                  steps: int = typer.Option(100, help="timed steps"),
                  scenes: int = typer.Option(4, help="procedural scenes in the batch"),
                  preset: str = typer.Option("mini"),
                  noise: bool = typer.Option(True, help="also time the realistic setting"),
                  as_json: bool = typer.Option(False, "--json", help="print one JSON object as the last line")):
    """Simulator frames/s against bare raycasting on the same rays (ratio = env_fps / raycast_fps)."""
    from replicate.bench import bench_sim

    cfg = _cfg(config, sets)
    res = bench_sim(cfg, envs, height, width, steps, scenes, preset, cfg.seed, noise)
    if as_json:
        print(json.dumps(res))
    else:
        console.print(res)


class _RunProgress(Progress):
    """A progress bar that vanishes when the run fails: a rejected input then prints its one error line only (a
    non-terminal stderr would otherwise get the bar's last state as an extra line)."""

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            self.live.transient = True
        return super().__exit__(exc_type, exc, tb)


def _progress(cfg: Config, label: str):
    """A rich progress bar over the run's budget (frames, or minutes when train.max_minutes ends it first, so the
    remaining time is right for both), showing frames, fps and the latest training-episode metrics."""
    from rich.progress import BarColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from replicate.train.trainer import budget_progress

    total_frames = cfg.train.total_frames
    bar = _RunProgress(TextColumn(f"[bold]{label}"), BarColumn(), TextColumn("{task.fields[stats]}"),
                       TimeElapsedColumn(), TimeRemainingColumn(), console=console)
    task = bar.add_task(label, total=1000, stats="")

    def update(rec):
        done = budget_progress(cfg, rec["frames"], rec.get("elapsed_s", 0.0))  # the share beta and lr use
        stats = f"{rec['frames']:,}/{total_frames:,} frames {rec['fps']:.0f} fps"
        for k in ("window_success", "window_spl"):
            if rec.get(k) is not None:
                stats += f" {k[7:]} {rec[k]:.2f}"
        bar.update(task, completed=1000 * done, stats=stats)
    return bar, update


def _training_bar(cfg: Config, label: str):
    """(context, progress callback) for an in-process run; with train.workers > 1, rank 0 shows its own bar."""
    import contextlib

    if cfg.train.workers > 1:
        console.print(f"{label}: {cfg.train.workers} DD-PPO workers x {cfg.ppo.num_envs} envs, "
                      f"{cfg.train.threads} thread(s) each")
        return contextlib.nullcontext(), None
    return _progress(cfg, label)


def _run_training(command: str, config, sets, run_dir, seed, resume):
    from replicate.train import launch
    from replicate.train.runs import read_log

    cfg = _cfg(config, sets)
    if seed is not None:
        cfg.seed = seed
    if launch.under_launcher() and os.environ.get("RANK", "0") != "0":  # DD-PPO: only rank 0 shows progress
        return launch.train_here_or_in_workers(command, config, sets, run_dir, cfg, resume)
    bar, update = _training_bar(cfg, command)
    with bar:
        rec = launch.train_here_or_in_workers(command, config, sets, run_dir, cfg, resume, update, seed)
    rec = rec or read_log(run_dir)[-1]  # the workers' run: its last record
    console.print(f"{command}: {rec.get('frames', 0):,} frames, window success {rec.get('window_success')}, "
                  f"spl {rec.get('window_spl')}; run in {run_dir}")
    return rec


RunDirOpt = typer.Option(..., "--run-dir", help="the run directory (config, log.jsonl, tb/, checkpoints)")
SeedOpt = typer.Option(None, "--seed", help="overrides the config's seed")
ResumeOpt = typer.Option(False, "--resume", help="continue the run in --run-dir from its last checkpoint")


@app.command()
def pretrain(config: Optional[Path] = ConfigOpt, sets: Optional[List[str]] = SetOpt, run_dir: Path = RunDirOpt,
             seed: Optional[int] = SeedOpt, resume: bool = ResumeOpt):
    """Train the GPS+Compass PointNav agent (no IB, no aux) and save its visual encoder (RUN/encoder.pt)."""
    _run_training("pretrain", config, sets, run_dir, seed, resume)


@app.command()
def train(config: Optional[Path] = ConfigOpt, sets: Optional[List[str]] = SetOpt, run_dir: Path = RunDirOpt,
          seed: Optional[int] = SeedOpt, resume: bool = ResumeOpt):
    """Train the IB + aux agent (or an ablation variant) with the pretrained encoder frozen (or from scratch)."""
    _run_training("train", config, sets, run_dir, seed, resume)


@app.command("eval")
def eval_cmd(checkpoint: Path = typer.Argument(..., help="a checkpoint.pt of a pretrain or train run"),
             config: Optional[Path] = ConfigOpt, sets: Optional[List[str]] = SetOpt,
             split: Optional[str] = typer.Option(None, help="episode split (default: eval.split)"),
             episodes_n: Optional[int] = typer.Option(None, "--episodes", help="first N episodes (0 = all)"),
             out: Optional[Path] = typer.Option(None, help="folder for the records (default: the checkpoint's)"),
             seed: Optional[int] = SeedOpt,
             as_json: bool = typer.Option(False, "--json", help="print the summary as one JSON line, last")):
    """Evaluate a checkpoint without privileged sensors: per-episode records and a summary."""
    from replicate.train.evaluate import evaluate

    cfg = _cfg(config, sets)
    if seed is not None:
        cfg.seed = seed
    summary = evaluate(cfg, checkpoint, out or checkpoint.parent, split, episodes_n)
    if as_json:
        print(json.dumps(summary))
    else:
        console.print(summary)


@bench_app.command("train")
def bench_train_cmd(config: Optional[Path] = ConfigOpt, sets: Optional[List[str]] = SetOpt,
                    updates: int = typer.Option(3, help="timed PPO updates (after one warm-up update)"),
                    as_json: bool = typer.Option(False, "--json", help="print one JSON object as the last line")):
    """Training frames/s split into sim / forward / update, and ratio = fps / bound from the measured costs."""
    from replicate.bench import bench_train

    cfg = _cfg(config or Path(__file__).resolve().parent.parent / "paper_configs" / "mini" / "aux_ib.yaml", sets)
    res = bench_train(cfg, updates)
    print(json.dumps(res)) if as_json else console.print(res)


@app.command()
def figures(runs: List[str] = typer.Argument(..., help="run directories, optionally as LABEL=DIR"),
            metrics: str = typer.Option("window_success,window_spl,window_softspl", help="log.jsonl keys"),
            out: Path = typer.Option(Path("figures/curves.png"), help="PNG to write"),
            window: int = typer.Option(20, help="moving-average window (updates)")):
    """Learning curves (metrics against frames) of one or more runs from their log.jsonl."""
    from replicate.analysis.curves import plot_curves

    named = dict(r.split("=", 1) if "=" in r else (Path(r).name, r) for r in runs)
    plot_curves({k: Path(v) for k, v in named.items()}, [m for m in metrics.split(",") if m], out, window)
    console.print(f"wrote {out}")


@app.command()
def compare(evals: List[Path] = typer.Argument(..., help="A B [A2 B2 ...]: eval record files (or their folders), "
                                                      "one pair per seed"),
            metric: str = typer.Option("success", help="success | spl | softspl | distance_to_goal"),
            split: str = typer.Option("val", help="the split of the records in a folder"),
            as_json: bool = typer.Option(False, "--json", help="print the result as one JSON line, last")):
    """Paired comparison of two agents on the same episodes: mean A - B and its 95 % CI, per pair and across pairs."""
    from rich.table import Table

    from replicate.analysis.compare import METRICS, across_seeds, load_records, paired

    if metric not in METRICS:
        raise KitError(f"compare: --metric must be one of {METRICS}, got {metric!r}")
    if len(evals) % 2:
        raise KitError(f"compare: give the evals in pairs A B [A2 B2 ...], got {len(evals)} path(s)")
    rows = []
    for a, b in zip(evals[::2], evals[1::2]):
        rows.append({"a_path": str(a), "b_path": str(b),
                     **paired(load_records(a, split), load_records(b, split), metric)})
    table = Table(title=f"paired {metric}: A - B on the shared episodes (95 % CI)")
    for col in ("A", "B", "episodes", "mean A", "mean B", "A - B", "A > B", "A < B"):
        table.add_column(col, no_wrap=col == "A - B")
    short = lambda p: "/".join(Path(p).parts[-2:])  # noqa: E731  (RUN/eval folder)
    for r in rows:
        table.add_row(short(r["a_path"]), short(r["b_path"]), str(r["episodes"]), f"{r['a']:.3f}", f"{r['b']:.3f}",
                      f"{r['diff']:+.3f} ± {r['ci95']:.3f}", str(r["only_a"]), str(r["only_b"]))
    console.print(table)
    result = {"metric": metric, "pairs": rows, "across": across_seeds([r["diff"] for r in rows], metric)}
    if len(rows) > 1:
        s = result["across"]
        console.print(f"{s['pairs']} pairs: mean A - B {s['mean_diff']:+.3f}, sd across pairs {s['sd']:.3f}, "
                      f"A ahead in {s['a_ahead']}")
    if as_json:
        print(json.dumps(result))


@app.command()
def ablate(encoder: Path = typer.Option(..., help="a pretrain run's encoder.pt (frozen in every variant)"),
           variants: str = typer.Option("aux_ib,no_info_bot,no_aux,no_both", help="comma-separated config names"),
           config_dir: Path = typer.Option(Path("paper_configs/mini"), help="where the variants' YAML files are"),
           run_root: Path = typer.Option(Path("runs/ablate"), help="one run directory per variant under this"),
           minutes: float = typer.Option(0.0, help="wall-clock budget per variant (0 = the config's)"),
           sets: Optional[List[str]] = SetOpt,
           as_json: bool = typer.Option(False, "--json", help="print the results as one JSON line, last")):
    """Train each variant on the frozen encoder, evaluate without GPS+Compass, compare with the paper's Table 1."""
    from replicate.ablate import run_variant, table, write_table

    names = [v.strip() for v in variants.split(",") if v.strip()]
    extra = [f"train.encoder_path={encoder}"] + ([f"train.max_minutes={minutes}"] if minutes else []) + list(sets or [])
    configs = {}
    for name in names:  # every variant's config checked before the first one trains
        path = config_dir / f"{name}.yaml"
        if not path.is_file():
            raise KitError(f"ablate: no config {path} for variant '{name}'")
        configs[name] = path, _cfg(path, extra)
    results = {}
    for name, (path, cfg) in configs.items():
        bar, update = _training_bar(cfg, name)
        with bar:
            results[name] = run_variant(path, extra, run_root / name, update)
    write_table(results, run_root / "table.md")
    console.print(table(results, "Semi-idealized ablation (kit mini vs. paper Table 1, %)"))
    if as_json:
        print(json.dumps(results))


@app.command()
def demo(run_dir: Path = typer.Option(Path("runs/demo"), help="where the demo writes everything"),
         minutes: float = typer.Option(15.0, help="wall-clock budget for the three training runs together"),
         sets: Optional[List[str]] = SetOpt):
    """The short end-to-end replication on the mini scale: scenes -> episodes -> pretrain the GPS+Compass encoder
    -> AUX+IB and No Both on it -> eval without GPS+Compass -> a table next to the paper's. Resumable: rerun the
    same command to continue."""
    from replicate.ablate import run_variant, table, write_table
    from replicate.analysis.view import render_view
    from replicate.sim.scenes import write_scene_set
    from replicate.sim.world import World
    from replicate.task.episodes import load_episodes
    from replicate.io import atomic_write_json
    from replicate.train import launch

    configs = Path(__file__).resolve().parent.parent / "paper_configs" / "mini"
    data = [f"data.scenes_dir={run_dir / 'scenes'}", f"data.episodes_dir={run_dir / 'episodes'}",
            "episodes.per_scene.val=25",  # 50 val episodes keep the demo's evals short
            # one process for the demo's short runs (17.2 min in all from a fresh clone). 2 workers were measured
            # only before the disk goal-field cache (sim.goal_field_cache): 38k AUX+IB frames, mostly cold resets
            "train.workers=1", "ppo.num_envs=16"] + list(sets or [])
    cfg = _cfg(configs / "semi_idealized.yaml", data)
    t0 = time.time()
    if not (run_dir / "episodes" / "val").exists():
        write_scene_set(run_dir / "scenes", cfg.scenes.preset, cfg.scenes.count, cfg.scenes.seed,
                        tuple(cfg.scenes.splits))
        counts = make_episodes(cfg, run_dir / "scenes", run_dir / "episodes")
        console.print(f"[1/5] {cfg.scenes.count} mini scenes, episodes {counts} ({time.time() - t0:.0f} s)")
        render_view(cfg, World(cfg.sim, cfg.data.scenes_dir),
                    load_episodes(run_dir / "episodes" / "val" / "val.json.gz")[0], run_dir / "view.png")
    pre_dir = run_dir / "pretrain"
    if not (pre_dir / "done.json").is_file():
        pre_sets = data + [f"train.max_minutes={0.4 * minutes}"]
        pcfg = _cfg(configs / "pretrain.yaml", pre_sets)
        resume = (pre_dir / "checkpoint.pt").is_file()
        bar, update = _training_bar(pcfg, "[2/5] pretrain (GPS+Compass)")
        with bar:
            launch.train_here_or_in_workers("pretrain", configs / "pretrain.yaml", pre_sets, pre_dir, pcfg, resume,
                                            update)
        from replicate.train.evaluate import evaluate
        summary = evaluate(pcfg, pre_dir / "checkpoint.pt", pre_dir)
        atomic_write_json(pre_dir / "done.json", summary)
    pre = json.loads((pre_dir / "done.json").read_text())
    console.print(f"[2/5] pretrained GPS+Compass agent: val success {pre['success']['mean']:.2f}, "
                  f"spl {pre['spl']['mean']:.2f}")
    extra = data + [f"train.encoder_path={pre_dir / 'encoder.pt'}", f"train.max_minutes={0.3 * minutes}"]
    results = {}
    for k, name in enumerate(("aux_ib", "no_both")):
        vcfg = _cfg(configs / f"{name}.yaml", extra)
        bar, update = _training_bar(vcfg, f"[{3 + k}/5] {name}")
        with bar:
            results[name] = run_variant(configs / f"{name}.yaml", extra, run_dir / name, update)
    write_table(results, run_dir / "table.md")
    console.print(table(results, "[5/5] mini semi-idealized, val, no GPS+Compass (kit) vs. paper Table 1 (%)"))
    console.print(f"demo done in {(time.time() - t0) / 60:.1f} min; runs, logs and table.md in {run_dir}")


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    print(f"warning: {message}", file=sys.stderr)


def main():
    import warnings

    warnings.showwarning = _one_line_warning  # the kit's warnings are messages to the user, not code locations
    try:
        app()
    except KitError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    except WorkersFailed as e:  # DD-PPO workers failed: rank 0 has printed the one-line error already
        sys.exit(e.rc)


if __name__ == "__main__":
    main()
