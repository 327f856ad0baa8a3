"""What a training shows while it runs (`replicate pretrain | train`, and `ablate` for its running cells): a rich bar
on a terminal, a plain line at most PROGRESS_S seconds apart on a pipe or in a log file (docs/ddppo.md)."""

from __future__ import annotations

import contextlib
import os
import time

from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from replicate.train.trainer import budget_progress


class _RunProgress(Progress):
    """A progress bar that vanishes when the run fails: a rejected input then prints its one error line only (a
    non-terminal stderr would otherwise get the bar's last state as an extra line)."""

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            self.live.transient = True
        return super().__exit__(exc_type, exc, tb)


PROGRESS_S = float(os.environ.get("REPLICATE_PROGRESS_S", 15))  # the plain progress line's interval (pipes, logs)


def progress_text(cfg, rec: dict) -> str:
    """A run's progress from its log record: update / total, frames, fps, training Success and SPL, the time left."""
    done = _done(cfg, rec)
    updates = -(-cfg.train.end_frames() // (cfg.ppo.num_envs * cfg.ppo.num_steps * cfg.train.workers))
    eta = rec.get("elapsed_s", 0.0) * (1 - done) / done if done > 0 else float("nan")
    out = (f"update {rec['update']}/{updates}, {rec['frames']:,}/{cfg.train.end_frames():,} frames, "
           f"{rec['fps']:.0f} fps")
    for k in ("window_success", "window_spl"):
        if rec.get(k) is not None:
            out += f", {k[7:]} {rec[k]:.2f}"
    return out + (f", ETA {eta / 60:.1f} min" if eta == eta else "")


def _done(cfg, rec: dict) -> float:
    """The share of the run done: of its frames to train.stop_frames (or the budget), or of train.max_minutes."""
    share = budget_progress(cfg, rec["frames"], rec.get("elapsed_s", 0.0))  # the share beta and lr use
    return max(share, min(1.0, rec["frames"] / cfg.train.end_frames()))


def progress_bar(cfg, label: str, console):
    """(context, callback per log record) for the process that trains (or DD-PPO rank 0): a rich bar over the run's
    budget on a terminal; elsewhere (a pipe, a log file) a plain line at most PROGRESS_S seconds apart: update /
    total, frames, fps, the training episodes' Success and SPL, the time left."""
    # printed with the first update: an input rejected before it leaves its one error line alone
    header = [f"{label}: {cfg.train.workers} DD-PPO worker(s) x {cfg.ppo.num_envs} envs, {cfg.train.threads} "
              f"thread(s) each, {cfg.train.end_frames():,} frames"
              + (f" of a {cfg.train.total_frames:,}-frame budget" if cfg.train.stop_frames else "")]

    def say_header():
        if header:
            console.print(header.pop(), markup=False, highlight=False, soft_wrap=True)
    if console.is_terminal:
        bar = _RunProgress(TextColumn(f"[bold]{label}"), BarColumn(), TextColumn("{task.fields[stats]}"),
                           TimeElapsedColumn(), console=console, transient=False)  # the ETA: in the stats
        task = bar.add_task(label, total=1000, stats="", visible=False)

        def update(rec, *_):  # (record, buffer, steps, policy): the bar reads the record
            say_header()
            done = _done(cfg, rec)
            bar.update(task, completed=1000 * done, stats=progress_text(cfg, rec).split(", ", 1)[1], visible=True)
        return bar, update
    last = [0.0]

    def line(rec, *_):
        say_header()
        if time.time() - last[0] >= PROGRESS_S or rec["frames"] >= cfg.train.end_frames():
            last[0] = time.time()
            console.print(f"{label}: {progress_text(cfg, rec)}", markup=False, highlight=False, soft_wrap=True)
    return contextlib.nullcontext(), line
