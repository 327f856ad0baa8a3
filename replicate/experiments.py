"""`replicate demo` (the short end-to-end replication: the report from the committed reference runs, then a live
AUX+IB vs No Both pair beside them) and the `pretrain` / `train` commands' driver (their progress:
train/progress.py)."""

from __future__ import annotations

import contextlib
import os
import time
from pathlib import Path

from rich.table import Table

from replicate.config import SHIPPED_CONFIGS, load_config
from replicate.errors import KitError
from replicate.io import atomic_write_text
from replicate.train import launch
from replicate.train.progress import progress_bar
from replicate.train.runs import check_no_live_writer, check_tracking, read_log


def train_command(command: str, config, sets, run_dir, seed, resume: bool, console) -> dict | None:
    """`replicate pretrain | train`: in this process or as train.workers DD-PPO processes; returns the last record.
    The process the user started prints the header and the summary; the one that trains (rank 0 of the workers)
    the progress."""
    sets = list(sets or [])  # typer gives None for no --set
    if resume and config is None and (Path(run_dir) / "config.yaml").is_file():
        config = Path(run_dir) / "config.yaml"  # --resume continues the run as it was configured
    cfg = load_config(config, sets)
    if seed is not None:
        cfg.seed = seed
    check_tracking(cfg)  # before the workers start or anything is written
    worker = launch.under_launcher()
    if worker and os.environ.get("RANK", "0") != "0":  # DD-PPO: only rank 0 shows progress
        return launch.train_here_or_in_workers(command, config, sets, run_dir, cfg, resume)
    check_no_live_writer(run_dir)  # one error line, before a progress bar or the workers start
    bar, update = progress_bar(cfg, command, console) if worker or cfg.train.workers == 1 else \
        (contextlib.nullcontext(), None)
    with bar:
        rec = launch.train_here_or_in_workers(command, config, sets, run_dir, cfg, resume, update, seed)
    if worker:
        return rec
    rec = rec or read_log(run_dir)[-1]  # the workers' run: its last record
    console.print(f"{command}: {rec.get('frames', 0):,} frames, window success {rec.get('window_success')}, "
                  f"spl {rec.get('window_spl')}; run in {run_dir}", markup=False, highlight=False, soft_wrap=True)
    return rec


# ---------------------------------------------------------------------------------------------- demo
REFERENCE = Path("results/mini")  # the committed reference runs (a clone's results/)
DEMO_GRID = SHIPPED_CONFIGS / "grids" / "demo.yaml"
DEMO_PAIR = ("semi_idealized/aux_ib", "semi_idealized/no_both")  # the headline pair (paper Table 1)
DEMO_MINUTES = 30  # the whole demo on an idle 2-core machine
DEMO_FPS = 1300  # training frames/s of one mini agent alone on that machine (issue 38's measurement)
DEMO_OVERHEAD_MIN = 6  # the report, the episodes, the evals and the processes' start, in minutes


def separation(reference, pair=DEMO_PAIR, metric: str = "success") -> tuple[list[int], int | None, dict]:
    """The rule that stops the demo's live pair, read from the reference runs: (every frame count both agents were
    evaluated at on every seed, the first at which the reference's paired 95 % interval A - B over all its seeds,
    val scenes and episodes excludes 0, or None; {frames: that interval}). The interval is the report's
    (intervals.interval, docs/grid.md §4)."""
    from replicate.analysis import results as R

    ev = R.load_evals(reference)
    seeds = sorted(set(ev[ev["experiment"] == pair[0]]["seed"]) & set(ev[ev["experiment"] == pair[1]]["seed"]))
    rows = ev[ev["experiment"].isin(pair) & ev["seed"].isin(seeds)]
    per = rows.groupby("frames")["seed"].count()
    frames = sorted(int(f) for f in per.index if per[f] == 2 * len(seeds))
    intervals = {f: R.paired(reference, *pair, metric, f, ev) for f in frames}  # the report's paired comparison
    first = next((f for f in frames if intervals[f]["lo"] > 0), None)
    return frames, first, intervals


def demo_stop(frames: list[int], first: int | None) -> int:
    """The live pair's stop, from `separation`'s frame counts and first separating one: that one when two agents
    trained to it fit DEMO_MINUTES at DEMO_FPS, else the last frame count that does."""
    fits = [f for f in frames if 2 * f / DEMO_FPS / 60 + DEMO_OVERHEAD_MIN <= DEMO_MINUTES]
    if not fits:
        raise KitError(f"no snapshot of {', '.join(DEMO_PAIR)} in the reference fits the demo's {DEMO_MINUTES} min")
    return first if first in fits else fits[-1]


def demo(console, reference=REFERENCE, grid_file=DEMO_GRID, report_out=Path("runs/demo/report")) -> dict:
    """[1/4] the report from the committed reference runs -> [2/4] the mini scenes and episodes -> [3/4] AUX+IB and
    No Both (seed 0, the reference's encoder and budget), stopped at the first snapshot where the reference's 5-seed
    interval separates them (`demo_stop`; a grid file that sets train.stop_frames keeps its own) -> [4/4] their val
    numbers beside the reference's at the same frame counts, the live pair's difference beside the reference's, and
    the reference's headline verdict. Every stage is skipped or resumed when rerun."""
    import pandas as pd

    from replicate.analysis import results as R
    from replicate.grid import load_grid, run_grid
    from replicate.report import report
    from replicate.sim.scenes import write_scene_set
    from replicate.task.episodes import make_episodes

    t0 = time.time()
    reference = Path(reference)
    if not (reference / "evals.csv").is_file():
        raise KitError(f"{reference}/evals.csv not found: the demo runs from a clone of the kit (results/ ships there)")
    console.print(f"[1/4] report from the reference runs in {reference} ...")
    path = report(reference, report_out, log=lambda m: console.print(f"      {m}"))
    console.print(f"[1/4] {path} ({time.time() - t0:.0f} s)")
    grid = load_grid(grid_file)
    own_stop = any(s.startswith("train.stop_frames=") for s in grid.sets)  # a grid file's own stop is kept
    frames, first, intervals = separation(reference)
    if not own_stop:  # the rule, read from the reference now
        stop = demo_stop(frames, first)
        grid.extra = [*grid.extra, f"train.stop_frames={stop}"]  # extra: it travels to the cells' own processes
        grid.run_root, grid.results = grid.run_root / f"stop_{stop}", grid.run_root / f"stop_{stop}" / "results"
    cfg = grid.load(*grid.cells()[0])[2]
    if not (Path(cfg.data.episodes_dir) / "val").exists():
        console.print(f"[2/4] making the mini scenes and episodes in {cfg.data.scenes_dir}, "
                      f"{cfg.data.episodes_dir} ...")
        if not (Path(cfg.data.scenes_dir) / "manifest.json").is_file():
            write_scene_set(cfg.data.scenes_dir, cfg.scenes.preset, cfg.scenes.count, cfg.scenes.seed,
                            tuple(cfg.scenes.splits), cfg.scenes.format)
        counts = make_episodes(cfg, cfg.data.scenes_dir, cfg.data.episodes_dir)
        console.print(f"[2/4] episodes {counts} ({time.time() - t0:.0f} s)")
    else:
        console.print(f"[2/4] scenes and episodes already in {cfg.data.scenes_dir}, {cfg.data.episodes_dir}")
    seeds = len(intervals[first]["seeds"]) if first in intervals else 0
    why = ("the grid file's train.stop_frames" if own_stop else
           f"the first snapshot at which the reference's {seeds}-seed interval excludes 0"
           if first == cfg.train.end_frames() else
           f"the last snapshot that fits {DEMO_MINUTES} min; the reference separates at {first:,} frames"
           if first else "the last snapshot that fits; the reference's interval never excludes 0")
    console.print(f"[3/4] AUX+IB and No Both, {cfg.train.end_frames():,} frames each ({why}; of the reference's "
                  f"{cfg.train.total_frames:,}-frame budget), on the reference encoder, about "
                  f"{2 * cfg.train.end_frames() / DEMO_FPS / 60:.0f} min at {DEMO_FPS:,} frames/s ...")
    states = run_grid(grid, 1, "local", console, progress_s=60.0)
    if any(st != "done" for st in states.values()):
        raise KitError(f"demo: cells did not finish: {states} (their output is under {grid.run_root})")
    ours, ref = R.load_evals(grid.results), R.load_evals(reference)
    rows = []
    for exp in grid.experiments:
        for frames in sorted(ours[ours["experiment"] == exp]["frames"]):
            a = ours[(ours["experiment"] == exp) & (ours["frames"] == frames)].iloc[0]
            b = ref[(ref["experiment"] == exp) & (ref["frames"] == frames) & (ref["seed"] == 0)]
            mine = {(r["scene_id"], r["episode_id"]): r for r in R.records(grid.results, a)}
            theirs = {(r["scene_id"], r["episode_id"]): r for r in R.records(reference, b.iloc[0])} if len(b) else {}
            shared = sorted(set(mine) & set(theirs)) or sorted(mine)  # compare on the episodes both evaluated
            row = {"agent": R.label(exp), "frames": f"{frames:,}", "val episodes": len(shared)}
            for m in ("success", "spl", "softspl"):
                row[f"{m} (yours)"] = f"{100 * sum(mine[k][m] for k in shared) / len(shared):.1f}"
                row[f"{m} (reference)"] = (f"{100 * sum(theirs[k][m] for k in shared) / len(shared):.1f}"
                                           if theirs and set(shared) <= set(theirs) else "–")
            rows.append(row)
    table = Table(title="[4/4] your run vs the reference run (seed 0), val, no GPS+Compass, %")
    for col in rows[0]:
        table.add_column(col, justify="right")
    for row in rows:
        table.add_row(*(str(v) for v in row.values()))
    text = R.markdown(pd.DataFrame(rows))
    if console.is_terminal:
        console.print(table)
    else:  # a log file or a pipe: the Markdown table, one line a row (rich would wrap the table at 80 columns)
        console.print(table.title, highlight=False)
        console.print(text, soft_wrap=True, markup=False, highlight=False)
    atomic_write_text(grid.run_root / "table.md", text)
    end = cfg.train.end_frames()
    gap = _live_gap(grid.results, end)
    if gap is not None and end in intervals:
        ref = intervals[end]
        console.print(f"AUX+IB − No Both val Success at {end:,} frames: your seed-0 pair {_pp(gap)} over "
                      f"{gap['episodes']} val episodes; the reference's {len(ref['seeds'])} seeds {_pp(ref)}. "
                      f"One seed's interval holds only the spread of val scenes and episodes: it says how sure "
                      f"this one pair is, not how the two agents compare over training seeds, which the "
                      f"reference's interval does and the claims read.", markup=False, highlight=False, soft_wrap=True)
    verdict = headline(report_out / "claims.md")
    if verdict:
        console.print("the reference's headline verdict, at its whole budget and all its seeds:\n" + verdict,
                      markup=False, highlight=False, soft_wrap=True)
    console.print(f"demo done in {(time.time() - t0) / 60:.1f} min; the report is {path}, your runs are in "
                  f"{grid.run_root} (table.md); the reference's claims: {report_out / 'claims.md'}")
    return {"rows": rows, "report": str(path), "headline": verdict}


def _pp(est: dict) -> str:
    return f"{100 * est['diff']:+.1f} [{100 * est['lo']:+.1f}, {100 * est['hi']:+.1f}]"


def _live_gap(results, frames: int) -> dict | None:
    """The live pair's AUX+IB - No Both val Success at `frames` (results.paired: one seed, its interval over val
    scenes and episodes); None when either eval is not there."""
    from replicate.analysis import results as R

    try:
        return R.paired(results, *DEMO_PAIR, "success", frames)
    except R.Missing:
        return None


def headline(claims_md: Path) -> str:
    """The first claim of claims.md (AUX+IB vs No Both) in the semi-idealized setting: its title, the verdict and
    its Success line; "" when the report has none."""
    lines = claims_md.read_text().splitlines() if claims_md.is_file() else []
    title = next((ln[4:] for ln in lines if ln.startswith("### ")), None)
    at = next((i for i, ln in enumerate(lines) if ln.startswith("- **semi-idealized")), None)
    if title is None or at is None:
        return ""
    detail = lines[at + 1].strip()[2:] if at + 1 < len(lines) and lines[at + 1].startswith("  - ") else ""
    return f"  {title}: {lines[at][2:].replace('**', '')}" + (f"\n    {detail}" if detail else "")
