"""The `replicate` command line. The commands that make data, train or evaluate take `--config` (YAML) and `--set
key=value` overrides (`ablate` takes `--set` for every cell of its grid file); bad input
ends with one line on stderr and exit code 2."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import List, Optional

import typer
from rich.console import Console
from typer._click.exceptions import NoArgsIsHelpError, UsageError  # typer 0.29 carries its own click (pinned)

from replicate.config import SHIPPED_CONFIGS, Config, load_config
from replicate.errors import KitError
from replicate.train.launch import WorkersFailed, exit_worker, mark_error_said

HELP = {"help_option_names": ["-h", "--help"]}  # -h works too
# rich_markup_mode=None: click's plain help (flags as `--json`, not `--json <bool>`) and errors caught in main()
app = typer.Typer(add_completion=False, pretty_exceptions_enable=False, no_args_is_help=True, context_settings=HELP,
                  rich_markup_mode=None,
                  help="Replication kit: Realistic PointGoal Navigation via Auxiliary Losses and Information "
                       "Bottleneck")
bench_app = typer.Typer(no_args_is_help=True, help="Benchmarks (numbers to report, not tests).", context_settings=HELP,
                        rich_markup_mode=None)
app.add_typer(bench_app, name="bench")
vo_app = typer.Typer(no_args_is_help=True, help="The odometry baseline's visual odometry (docs/odometry.md).",
                     context_settings=HELP, rich_markup_mode=None)
app.add_typer(vo_app, name="vo")
probe_app = typer.Typer(no_args_is_help=True, context_settings=HELP, rich_markup_mode=None,
                        help="The probes of results/probes/README.md: each writes or prints what a section there "
                             "cites.")
app.add_typer(probe_app, name="probe")
console = Console(stderr=True)

ConfigOpt = typer.Option(None, "--config", "-c", show_default="none: the built-in defaults, paper scale "
                         "(replicate/config.py)", help="YAML config (see paper_configs/)")
SetOpt = typer.Option(None, "--set", help="override a config key, e.g. --set sim.width=128 (repeatable)")


def _cfg(config: Optional[Path], sets: Optional[List[str]]) -> Config:
    return load_config(config, sets or [])


def _folder(path: Optional[Path], option: str) -> Optional[Path]:
    """An output folder option: one line when it (or a folder above it) is a file, before anything is written."""
    if path is None:
        return None
    for p in (Path(path), *Path(path).parents):
        if p.exists() and not p.is_dir():
            raise KitError(f"{option} {path}: {p} is a file, not a folder; give a folder (it is made if missing)")
    return path


@app.command()
def scenes(config: Optional[Path] = ConfigOpt, sets: Optional[List[str]] = SetOpt,
           out: Optional[Path] = typer.Option(None, help="output folder (default: data.scenes_dir)"),
           preset: Optional[str] = typer.Option(None, help="mini or gibson (default: scenes.preset)"),
           count: Optional[int] = typer.Option(None, help="number of scenes (default: scenes.count)"),
           seed: Optional[int] = typer.Option(None, help="base seed (default: scenes.seed)")):
    """Generate a procedural apartment scene set split into train/val/test."""
    from replicate.sim.scenes import write_scene_set

    cfg = _cfg(config, sets)
    out = _folder(out or Path(cfg.data.scenes_dir), "--out")
    manifest = write_scene_set(out, preset or cfg.scenes.preset, count or cfg.scenes.count,
                               cfg.scenes.seed if seed is None else seed, tuple(cfg.scenes.splits), cfg.scenes.format)
    per = {}
    for s in manifest["scenes"]:
        per[s["split"]] = per.get(s["split"], 0) + 1
    console.print(f"wrote {len(manifest['scenes'])} scenes to {out} ({per})")


@app.command()
def episodes(config: Optional[Path] = ConfigOpt, sets: Optional[List[str]] = SetOpt,
             scenes_dir: Optional[Path] = typer.Option(None, "--scenes", help="scene set (default: data.scenes_dir)"),
             out: Optional[Path] = typer.Option(None, help="output folder (default: data.episodes_dir)"),
             split: Optional[str] = typer.Option(None, help="a folder of meshes: make every mesh this split "
                                                 "(default: from its train/ val/ test/ sub-folders)")):
    """Generate PointNav episodes (habitat's rules) for a scene set, as habitat json.gz files. A folder of meshes
    without a manifest.json gets one (docs/scenes.md)."""
    cfg = _cfg(config, sets)
    scenes_dir = scenes_dir or Path(cfg.data.scenes_dir)
    out = _folder(out or Path(cfg.data.episodes_dir), "--out")
    from replicate.task.episodes import make_episodes

    t0 = time.time()
    counts = make_episodes(cfg, scenes_dir, out, split=split,
                           log=lambda m: console.print(m, markup=False, highlight=False, soft_wrap=True))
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


RunDirOpt = typer.Option(..., "--run-dir", help="the run directory (config, log.jsonl, tb/, checkpoints)")
SeedOpt = typer.Option(None, "--seed", help="overrides the config's seed")
ResumeOpt = typer.Option(False, "--resume", help="continue the run in --run-dir from its last checkpoint")
TrackOpt = typer.Option(False, "--track", help="also log to Weights & Biases (= --set train.track=true)")


@app.command()
def pretrain(config: Optional[Path] = ConfigOpt, sets: Optional[List[str]] = SetOpt, run_dir: Path = RunDirOpt,
             seed: Optional[int] = SeedOpt, resume: bool = ResumeOpt, track: bool = TrackOpt):
    """Train the GPS+Compass PointNav agent (no IB, no aux) and save its visual encoder (RUN/encoder.pt)."""
    from replicate.experiments import train_command

    train_command("pretrain", config, (sets or []) + ["train.track=true"] * track, _folder(run_dir, "--run-dir"), seed,
                  resume, console)


@app.command()
def train(config: Optional[Path] = ConfigOpt, sets: Optional[List[str]] = SetOpt, run_dir: Path = RunDirOpt,
          seed: Optional[int] = SeedOpt, resume: bool = ResumeOpt, track: bool = TrackOpt):
    """Train the IB + aux agent (or an ablation variant) with the pretrained encoder frozen (or from scratch)."""
    from replicate.experiments import train_command

    train_command("train", config, (sets or []) + ["train.track=true"] * track, _folder(run_dir, "--run-dir"), seed,
                  resume, console)


@app.command("eval")
def eval_cmd(run: Path = typer.Argument(..., help="a run folder of `replicate pretrain | train`, or a checkpoint.pt"),
             config: Optional[Path] = ConfigOpt, sets: Optional[List[str]] = SetOpt,
             split: Optional[str] = typer.Option(None, help="episode split (default: eval.split)"),
             episodes_n: Optional[int] = typer.Option(None, "--episodes",
                                                      help="N episodes, round-robin over the scenes (0 = all)"),
             out: Optional[Path] = typer.Option(None, help="folder for the records (default: the checkpoint's)"),
             seed: Optional[int] = SeedOpt,
             trace: int = typer.Option(0, help="also keep the paths (and an aux agent's believed positions) of the "
                                               "first N episodes in OUT/trajectories.json.gz, as a grid cell does"),
             as_json: bool = typer.Option(False, "--json", help="print the summary as one JSON line, last")):
    """Evaluate a run without privileged sensors: per-episode records and a summary (the run's own config.yaml
    unless --config is given)."""
    from replicate.grid import write_trajectories
    from replicate.train.evaluate import evaluate
    from replicate.train.runs import resolve_run

    out = _folder(out, "--out")
    if trace < 0:
        raise KitError(f"--trace must be >= 0 (the number of episodes whose paths to keep), got {trace}")
    cfg, checkpoint = resolve_run(run, config, sets or [])
    if seed is not None:
        cfg.seed = seed
    folder = out or checkpoint.parent
    summary = evaluate(cfg, checkpoint, folder, split, episodes_n, trace=trace)
    traced = summary.pop("trajectories", [])
    if trace:
        write_trajectories(folder, traced, summary["frames"])
    if as_json:
        print(json.dumps(summary))
        return
    sensing = f"on the VO estimate ({cfg.eval.odometry})" if cfg.eval.odometry else \
        "with its GPS+Compass sensor" if summary["goal_sensor"] == "pointgoal_with_gps_compass" else \
        "without GPS+Compass"
    print(f"eval of {checkpoint} ({summary['frames']:,} training frames) on {summary['episodes']} "
          f"'{summary['split']}' episodes, {sensing}:")
    print(f"  {'metric':<18}{'mean':>8}  ± 95 % half-width")
    for k in ("success", "spl", "softspl", "distance_to_goal"):
        m = summary[k]
        print(f"  {k:<18}{m['mean']:>8.4f}  ± {m['half95']:.4f}" if m["half95"] is not None else
              f"  {k:<18}{m['mean']:>8.4f}")
    split_name = summary["split"]
    print(f"wrote {folder / f'eval_{split_name}.json'} and {folder / f'eval_{split_name}_episodes.jsonl'}"
          + (f"; the paths of {len(traced)} episode(s) in {folder / 'trajectories.json.gz'}" if trace else ""))


@app.command()
def video(run: Path = typer.Argument(..., help="a run folder of `replicate train` (or its checkpoint.pt)"),
          episode: int = typer.Option(0, help="which episode of the split (its index in the split's file)"),
          config: Optional[Path] = ConfigOpt, sets: Optional[List[str]] = SetOpt,
          split: str = typer.Option("val", help="episode split"),
          out: Optional[Path] = typer.Option(None, help="file to write (default: RUN/video_SPLIT_N.mp4)"),
          gif: bool = typer.Option(False, "--gif", help="also write a GIF beside the MP4")):
    """One episode of a trained agent as an MP4: the depth it sees, its path on the top-down map with the oracle
    path and where it believes it is, Success and SPL in the title (the run's own config unless --config)."""
    from replicate.analysis.video import frames, record, write_video
    from replicate.train.runs import resolve_run

    cfg, ckpt = resolve_run(run, config, sets or [])
    out = out or ckpt.parent / f"video_{split}_{episode}.mp4"
    if out.suffix.lower() != ".mp4":
        raise KitError(f"--out {out}: give an .mp4 file name (--gif adds a GIF beside it)")
    rec = record(cfg, ckpt, episode, split)
    images = frames(cfg, rec)
    written = [write_video(images, out)] + ([write_video(images, out.with_suffix(".gif"))] if gif else [])
    console.print(f"video: {', '.join(map(str, written))} ({len(images)} frames; Success {rec['success']:.0f}, "
                  f"SPL {rec['spl']:.2f})")


@probe_app.command("walls")
def probe_walls(run: Path = typer.Argument(..., help="a run folder of `replicate train` (or its checkpoint.pt)"),
                out: Path = typer.Argument(..., help="folder for walls.json.gz (its steps, with the run's meta)"),
                config: Optional[Path] = ConfigOpt, sets: Optional[List[str]] = SetOpt,
                episodes_n: int = typer.Option(50, "--episodes", help="val episodes, round-robin over the scenes")):
    """The wall probe (results/probes/README.md §6): each step of the run's eval, its action probabilities on its own
    frame and on walls at 0.2, 0.5, 1 and 2 m, the goal mirrored, and how far each moves its belief."""
    from replicate.analysis import snapshots as S
    from replicate.analysis import wall_probe as W
    from replicate.train.runs import resolve_run, run_meta

    cfg, ckpt = resolve_run(run, config, sets or [])
    ckpt, tmp = S.loadable(ckpt)  # noqa: F841 (tmp: a kept snapshot's expanded copy, kept until the return)
    path = W.write(_folder(out, "OUT"), W.wall_response(cfg, ckpt, episodes_n), {"run": str(run),
                                                                                **run_meta(cfg, "wall_probe")})
    console.print(f"probe walls: {path}", markup=False, highlight=False, soft_wrap=True)


@probe_app.command("keep")
def probe_keep(snapshots: List[Path] = typer.Argument(..., help="RUN/snapshots/frames_N.pt files of one run"),
               out: Path = typer.Argument(..., help="the kept run folder (gets config.yaml and snapshots/)")):
    """Keep training snapshots in the repository for the probes (results/probes/README.md §8): each without the
    frozen backbone, in float16 (0.85 MB instead of 2.4), with its run's config.yaml; `probe walls` reads them."""
    from replicate.analysis import snapshots as S
    from replicate.io import atomic_write_bytes

    runs = {p.parent.parent for p in snapshots}
    if len(runs) != 1 or any(p.parent.name != "snapshots" or not p.is_file() for p in snapshots):
        raise KitError("probe keep: pass existing RUN/snapshots/frames_N.pt files of one run")
    run = runs.pop()
    if out.resolve() == run.resolve():
        raise KitError(f"probe keep: OUT is the snapshots' own run folder {run}; the kept copies would replace them "
                       f"(give another folder, e.g. results/probes/snapshots/SETTING/AGENT/seed0)")
    own = run / "config.yaml"
    if not own.is_file():
        raise KitError(f"probe keep: {own} not found (the snapshots' run folder has no config.yaml)")
    (out / "snapshots").mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(out / "config.yaml", own.read_bytes())
    for p in snapshots:
        kept = S.keep(p, out / "snapshots" / p.name)
        console.print(f"probe keep: {kept}", markup=False, highlight=False, soft_wrap=True)


@probe_app.command("table")
def probe_table(kind: str = typer.Argument(..., help="walls (§6), drift (§4: the belief's error by step), actions "
                                                     "(§5: blocked moves and what follows) or belief (§7: where the "
                                                     "agent believes it is at a blocked move; the scenes of the "
                                                     "setting's mini config)"),
                root: Path = typer.Argument(..., help="the probe's folder, e.g. results/probes/walls"),
                experiments: List[str] = typer.Argument(..., help="SETTING/AGENT folders under ROOT"),
                by_seed: bool = typer.Option(False, "--by-seed", help="walls: a row per seed")):
    """A probe's table as Markdown, from the files its probe wrote (one row per agent)."""
    from replicate.analysis import results as R
    from replicate.analysis import trajectory as T
    from replicate.analysis import wall_probe as W

    tables = {"walls": lambda: W.table(root, experiments, by_seed), "drift": lambda: T.drift_table(root, experiments),
              "actions": lambda: T.action_table(root, experiments), "belief": lambda: T.belief_table(root, experiments)}
    if kind not in tables:  # probes README §6, §4, §5, §7
        raise KitError(f"probe table: unknown kind {kind!r}; use one of {', '.join(tables)}")
    if not Path(root).is_dir():
        raise KitError(f"probe table: {root} is not a folder (the probe's output, e.g. results/probes/{kind})")
    print(R.markdown(tables[kind]()))


@probe_app.command("map-change")
def probe_map_change(config: Optional[Path] = ConfigOpt, sets: Optional[List[str]] = SetOpt):
    """How far the frozen backbone's map moves between walls at 0.5, 1 and 2 m and the 0.2 m wall, in % of the
    latter (results/probes/README.md §6), on the config's encoder and noise."""
    from replicate.analysis.wall_probe import map_change

    change = map_change(_cfg(config, sets))
    print(json.dumps({d: round(100 * x, 2) for d, x in change.items()}))


@vo_app.command("collect")
def vo_collect(checkpoint: Path = typer.Argument(..., help="checkpoint.pt of a `replicate pretrain` run (GPS+Compass)"),
               config: Optional[Path] = ConfigOpt, sets: Optional[List[str]] = SetOpt,
               pairs: Optional[int] = typer.Option(None,
                                                   help="depth pairs to collect (default: the config's vo.pairs)"),
               split: str = typer.Option("train", help="episode split to walk"),
               out: Path = typer.Option(Path("data/vo/pairs.npz"), help=".npz file to write")):
    """Depth pairs with their true moves, from the GPS+Compass agent walking the split in the config's setting."""
    from replicate.train.vo import collect

    cfg = _cfg(config, sets)
    res = collect(cfg, checkpoint, cfg.vo.pairs if pairs is None else pairs, out, split)
    console.print(f"vo collect: {res['pairs']} pairs from {res['episodes']} episodes -> {res['out']}")


@vo_app.command("train")
def vo_train(data: Path = typer.Argument(..., help="the .npz of `replicate vo collect`"),
             config: Optional[Path] = ConfigOpt, sets: Optional[List[str]] = SetOpt,
             run_dir: Path = typer.Option(Path("runs/vo"), help="where vo.pt and vo_metrics.json go"),
             as_json: bool = typer.Option(False, "--json", help="print the metrics as one JSON line, last")):
    """Train the visual-odometry model on collected pairs; report its held-out per-step errors beside dead
    reckoning's (the config's `vo` section; its sim section gives the actions' nominal moves)."""
    from replicate.train.vo import train_vo

    metrics = train_vo(_cfg(config, sets), data, _folder(run_dir, "--run-dir"))
    if as_json:
        print(json.dumps(metrics))
    else:
        console.print(metrics)


@bench_app.command("train")
def bench_train_cmd(config: Optional[Path] = ConfigOpt, sets: Optional[List[str]] = SetOpt,
                    updates: int = typer.Option(8, help="timed PPO updates (after the warm-up updates)"),
                    warmup: int = typer.Option(2, help="warm-up updates, not timed"),
                    as_json: bool = typer.Option(False, "--json", help="print one JSON object as the last line")):
    """Training frames/s of the configured DD-PPO workers, split into sim / forward / update / comm / other, and
    ratio = fps / the bound from the parts timed alone."""
    from replicate.bench import bench_train

    cfg = _cfg(config or SHIPPED_CONFIGS / "mini" / "semi_idealized" / "aux_ib.yaml", sets)
    if updates < 1 or warmup < 1:
        raise KitError(f"bench train: --updates and --warmup must be >= 1, got {updates} and {warmup}")
    res = bench_train(cfg, updates, warmup)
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
    from replicate.analysis.compare import compare, compare_table

    result = compare(evals, metric, split)
    console.print(compare_table(result))
    if len(result["pairs"]) > 1:
        s = result["across"]
        console.print(f"{s['pairs']} pairs, on the {s['episodes']} episodes all share: mean A - B {s['diff']:+.3f} "
                      f"(95 % [{s['lo']:+.3f}, {s['hi']:+.3f}]), sd across pairs {s['sd']:.3f}, "
                      f"A ahead in {s['a_ahead']}")
    if as_json:
        print(json.dumps(result))


@app.command()
def ablate(grid_file: Path = typer.Argument(..., metavar="GRID.yaml", help="a grid file (paper_configs/grids/)"),
           jobs: int = typer.Option(1, "--jobs", "-j", help="cells run side by side (local backend)"),
           backend: str = typer.Option("local", help="local (processes here) | slurm (one submitit job per cell)"),
           partition: Optional[str] = typer.Option(None, help="slurm: the partition"),
           gpus: int = typer.Option(0,
                                    help="slurm: GPUs per cell (torchrun starts the config's train.workers on them)"),
           cpus: int = typer.Option(8, help="slurm: CPUs per cell"),
           hours: float = typer.Option(24.0, help="slurm: time limit per cell"),
           cluster: Optional[str] = typer.Option(None, hidden=True, help="submitit cluster (local: for testing)"),
           only: Optional[List[str]] = typer.Option(None, "--only", metavar="EXPERIMENT",
                                                    help="run only this experiment's cells (repeatable)"),
           track: bool = TrackOpt, sets: Optional[List[str]] = SetOpt,
           as_json: bool = typer.Option(False, "--json", help="print {cell: state} as one JSON line, last")):
    """Run a grid of experiments x seeds: train, then evaluate each cell on the val split at its snapshots and its
    end; compact results and the tidy table RESULTS/evals.csv. Resumable: a rerun skips finished cells and resumes
    interrupted ones (docs/grid.md)."""
    from replicate.grid import load_grid, run_grid

    if backend not in ("local", "slurm"):
        raise KitError(f"--backend must be local or slurm, got {backend!r}")
    grid = load_grid(grid_file)
    if only:
        grid.only(only)
    grid.extra += list(sets or []) + ["train.track=true"] * track  # every cell, after the grid file's own
    for cell in grid.cells():  # the overrides fit every cell before the first one starts
        grid.load(*cell)
    slurm = {"timeout_min": int(hours * 60), "cpus_per_task": cpus, "gpus_per_node": gpus, "tasks_per_node": 1,
             "nodes": 1, **({"slurm_partition": partition} if partition else {}),
             **({"cluster": cluster} if cluster else {})}
    if cluster == "local":
        slurm = {"timeout_min": int(hours * 60), "cluster": "local"}
    states = run_grid(grid, jobs, backend, console, slurm=slurm)
    if as_json:
        print(json.dumps({f"{n}/seed{s}": st for (n, s), st in states.items()}))
    if any(st in ("failed", "skipped") for st in states.values()):
        raise typer.Exit(1)


@app.command()
def report(results: Path = typer.Option(Path("results/mini"), help="a grid's results folder"),
           out: Path = typer.Option(Path("figures/mini"), help="where the figures, tables and REPORT.md go")):
    """Execute the notebooks (notebooks/*.ipynb) headless on a results folder: every table and figure of the paper
    that the runs feed, the claims with their verdicts, and OUT/REPORT.md."""
    from replicate.report import report as run_report

    path = run_report(results, _folder(out, "--out"), log=console.print)
    console.print(f"report: {path}")


@app.command()
def demo():
    """The main job (~20 min on 2 cores): the report from the committed reference runs, then AUX+IB and No Both
    trained live on the reference's encoder up to the first snapshot at which the reference's interval over all its
    seeds separates them (512,000 frames today), their val numbers and Success difference beside the reference's.
    Resumable: rerun the same command to continue."""
    from replicate.experiments import demo as run_demo

    run_demo(console)


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    print(f"warning: {message}", file=sys.stderr)


def _version(value: bool):
    if value:
        import replicate

        print(f"replicate {replicate.__version__}")
        raise typer.Exit()


@app.callback()
def _root(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="print the kit's version and exit")):
    """Replication kit: Realistic PointGoal Navigation via Auxiliary Losses and Information Bottleneck."""


def main():
    import warnings

    warnings.showwarning = _one_line_warning  # the kit's warnings are messages to the user, not code locations
    try:
        try:
            rc = app(standalone_mode=False)  # the errors below are ours to print; an Exit returns its code
        except NoArgsIsHelpError as e:  # `replicate` or `replicate vo` alone: the help
            print(e.format_message())
            sys.exit(0)
        except UsageError as e:  # a mistyped command or option, a bad value: one line
            names, ctx = [], e.ctx
            while ctx is not None and ctx.parent is not None:  # the subcommands' names, not how the kit was started
                names.insert(0, ctx.info_name)
                ctx = ctx.parent
            where = " ".join(["replicate", *names])
            print(f"error: {e.format_message()} (`{where} -h` lists the options)", file=sys.stderr)
            sys.exit(2)
        except typer.Abort:  # Ctrl-C at a prompt or while a command runs
            sys.exit(130)
        except KitError as e:
            mark_error_said()  # DD-PPO rank 0: its launcher adds no second line
            print(f"error: {e}", file=sys.stderr)
            sys.exit(2)
        except WorkersFailed as e:  # DD-PPO workers failed: rank 0 has printed the one-line error already
            sys.exit(e.rc)
        sys.exit(rc if isinstance(rc, int) and not isinstance(rc, bool) else 0)  # no command returns a value
    except SystemExit as e:
        exit_worker(e.code)
        raise
    except BaseException:  # a crash in a DD-PPO worker: its traceback, then out without the interpreter's teardown
        import traceback

        from replicate.train.launch import under_launcher

        if under_launcher():
            traceback.print_exc()
            exit_worker(1)
        raise


if __name__ == "__main__":
    main()
