"""Experiments made of several runs: `replicate ablate` (agent variants on one frozen encoder, each evaluated on the
val split without GPS+Compass, next to the paper's Table 1) and `replicate demo` (the short end-to-end replication),
plus the progress bar every training command shows."""

from __future__ import annotations

import contextlib
import json
import os
import time
from pathlib import Path

from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from replicate.analysis.paper_numbers import NAMES, TABLE1
from replicate.config import SHIPPED_CONFIGS, load_config, resolve_config_path
from replicate.errors import KitError
from replicate.io import atomic_write_json, atomic_write_text
from replicate.train import launch
from replicate.train.evaluate import evaluate
from replicate.train.runs import check_no_live_writer, read_log
from replicate.train.trainer import budget_progress


# ---------------------------------------------------------------------------------------------- progress
class _RunProgress(Progress):
    """A progress bar that vanishes when the run fails: a rejected input then prints its one error line only (a
    non-terminal stderr would otherwise get the bar's last state as an extra line)."""

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            self.live.transient = True
        return super().__exit__(exc_type, exc, tb)


def progress_bar(cfg, label: str, console):
    """(context, callback per log record) for a run in this process: a rich bar over the run's budget (frames, or
    minutes when train.max_minutes ends it first), with frames, fps and the latest training-episode metrics. With
    train.workers > 1 the workers run in other processes and rank 0 prints its own lines: no bar here."""
    if cfg.train.workers > 1:
        console.print(f"{label}: {cfg.train.workers} DD-PPO workers x {cfg.ppo.num_envs} envs, "
                      f"{cfg.train.threads} thread(s) each")
        return contextlib.nullcontext(), None
    bar = _RunProgress(TextColumn(f"[bold]{label}"), BarColumn(), TextColumn("{task.fields[stats]}"),
                       TimeElapsedColumn(), TimeRemainingColumn(), console=console)
    task = bar.add_task(label, total=1000, stats="")

    def update(rec, *_):  # (record, buffer, steps, policy): the bar reads the record
        done = budget_progress(cfg, rec["frames"], rec.get("elapsed_s", 0.0))  # the share beta and lr use
        stats = f"{rec['frames']:,}/{cfg.train.total_frames:,} frames {rec['fps']:.0f} fps"
        for k in ("window_success", "window_spl"):
            if rec.get(k) is not None:
                stats += f" {k[7:]} {rec[k]:.2f}"
        bar.update(task, completed=1000 * done, stats=stats)
    return bar, update


def train_command(command: str, config, sets, run_dir, seed, resume: bool, console) -> dict | None:
    """`replicate pretrain | train`: in this process or as train.workers DD-PPO processes; returns the last record."""
    sets = list(sets or [])  # typer gives None for no --set
    cfg = load_config(config, sets)
    if seed is not None:
        cfg.seed = seed
    if launch.under_launcher() and os.environ.get("RANK", "0") != "0":  # DD-PPO: only rank 0 shows progress
        return launch.train_here_or_in_workers(command, config, sets, run_dir, cfg, resume)
    check_no_live_writer(run_dir)  # one error line, before a progress bar or the workers start
    bar, update = progress_bar(cfg, command, console)
    with bar:
        rec = launch.train_here_or_in_workers(command, config, sets, run_dir, cfg, resume, update, seed)
    rec = rec or read_log(run_dir)[-1]  # the workers' run: its last record
    console.print(f"{command}: {rec.get('frames', 0):,} frames, window success {rec.get('window_success')}, "
                  f"spl {rec.get('window_spl')}; run in {run_dir}")
    return rec


# ---------------------------------------------------------------------------------------------- ablation
def run_variant(config_path, sets, run_dir, progress=None) -> dict:
    """Train one variant (resuming a run killed part way) and evaluate its last checkpoint on eval.split."""
    cfg = load_config(config_path, sets)
    run_dir = Path(run_dir)
    done = run_dir / "done.json"
    if done.is_file():
        return json.loads(done.read_text())
    launch.train_here_or_in_workers("train", config_path, sets, run_dir, cfg, (run_dir / "checkpoint.pt").is_file(),
                                    progress)
    summary = evaluate(cfg, run_dir / "checkpoint.pt", run_dir)
    summary["frames"] = read_log(run_dir)[-1]["frames"]
    atomic_write_json(done, summary)
    return summary


def table(results: dict[str, dict], title: str) -> Table:
    t = Table(title=title)
    t.add_column("agent")
    t.add_column("frames", justify="right")
    for m in ("success", "spl", "softspl"):
        t.add_column(f"{m} (kit, 95% CI)", justify="right")
        t.add_column(f"{m} (paper)", justify="right")
    for name, r in results.items():
        row = [NAMES.get(name, name), f"{r.get('frames', 0):,}"]
        for m in ("success", "spl", "softspl"):
            row.append(f"{100 * r[m]['mean']:.1f} ± {100 * (r[m]['ci95'] or 0):.1f}")
            row.append(f"{TABLE1[name][m]:.2f}" if name in TABLE1 else "–")
        t.add_row(*row)
    return t


def write_table(results: dict, path) -> None:
    rows = ["| agent | frames | Success kit | Success paper | SPL kit | SPL paper | SoftSPL kit | SoftSPL paper |",
            "|---|---|---|---|---|---|---|---|"]
    for name, r in results.items():
        p = TABLE1.get(name, {})
        cells = [NAMES.get(name, name), f"{r.get('frames', 0):,}"]
        for m in ("success", "spl", "softspl"):
            cells += [f"{100 * r[m]['mean']:.1f} ± {100 * (r[m]['ci95'] or 0):.1f}", f"{p.get(m, '–')}"]
        rows.append("| " + " | ".join(cells) + " |")
    atomic_write_text(path, "\n".join(rows) + "\n")


def ablate(encoder, names: list[str], config_dir, run_root, minutes: float, sets: list[str], console) -> dict:
    """Each variant NAME (CONFIG_DIR/NAME.yaml) trained on the frozen encoder and evaluated; RUN_ROOT/table.md."""
    extra = [f"train.encoder_path={encoder}"] + ([f"train.max_minutes={minutes}"] if minutes else []) + list(sets)
    variants = {}
    for name in names:  # every variant checked before the first one trains
        path = Path(config_dir) / f"{name}.yaml"
        if resolve_config_path(path) is None:
            raise KitError(f"ablate: no config {path} for variant '{name}' (see --config-dir)")
        variants[name] = path, load_config(path, extra)
    results = {}
    for name, (path, cfg) in variants.items():
        bar, update = progress_bar(cfg, name, console)
        with bar:
            results[name] = run_variant(path, extra, Path(run_root) / name, update)
    write_table(results, Path(run_root) / "table.md")
    console.print(table(results, "Semi-idealized ablation (kit mini vs. paper Table 1, %)"))
    return results


# ---------------------------------------------------------------------------------------------- demo
def demo(run_dir, minutes: float, sets: list[str], console) -> dict:
    """scenes -> episodes -> pretrain the GPS+Compass encoder -> AUX+IB and No Both on it -> eval without
    GPS+Compass -> RUN_DIR/table.md next to the paper's. Every stage is skipped or resumed when rerun."""
    from replicate.analysis.view import render_view
    from replicate.sim.scenes import write_scene_set
    from replicate.sim.world import World
    from replicate.task.episodes import load_episodes, make_episodes

    run_dir = Path(run_dir)
    configs = SHIPPED_CONFIGS / "mini"
    data = [f"data.scenes_dir={run_dir / 'scenes'}", f"data.episodes_dir={run_dir / 'episodes'}",
            "episodes.per_scene.val=25",  # 50 val episodes keep the demo's evals short
            "train.workers=1", "ppo.num_envs=16"] + list(sets)  # one process: the goal-field cache stays warm
    cfg = load_config(configs / "semi_idealized.yaml", data)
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
        pcfg = load_config(configs / "pretrain.yaml", pre_sets)
        resume = (pre_dir / "checkpoint.pt").is_file()
        bar, update = progress_bar(pcfg, "[2/5] pretrain (GPS+Compass)", console)
        with bar:
            launch.train_here_or_in_workers("pretrain", configs / "pretrain.yaml", pre_sets, pre_dir, pcfg, resume,
                                            update)
        atomic_write_json(pre_dir / "done.json", evaluate(pcfg, pre_dir / "checkpoint.pt", pre_dir))
    pre = json.loads((pre_dir / "done.json").read_text())
    console.print(f"[2/5] pretrained GPS+Compass agent: val success {pre['success']['mean']:.2f}, "
                  f"spl {pre['spl']['mean']:.2f}")
    extra = data + [f"train.encoder_path={pre_dir / 'encoder.pt'}", f"train.max_minutes={0.3 * minutes}"]
    results = {}
    for k, name in enumerate(("aux_ib", "no_both")):
        bar, update = progress_bar(load_config(configs / f"{name}.yaml", extra), f"[{3 + k}/5] {name}", console)
        with bar:
            results[name] = run_variant(configs / f"{name}.yaml", extra, run_dir / name, update)
    write_table(results, run_dir / "table.md")
    console.print(table(results, "[5/5] mini semi-idealized, val, no GPS+Compass (kit) vs. paper Table 1 (%)"))
    console.print(f"demo done in {(time.time() - t0) / 60:.1f} min; runs, logs and table.md in {run_dir}")
    return results
