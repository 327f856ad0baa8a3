"""Learning curves: where a val curve flattens (`flat_point`, the budget screen of results/screens/README.md §5), and
two versions of the code trained with the same config and seeds: are their learning curves the same within the
noise? (`scripts/same_learning.sh`, docs/performance.md §4)

A run's training Success in a frame window is the mean over the training episodes that finished in it (each
update's logged mean weighted by its episode count). For each window the per-seed difference new - old is paired
(the same seed gives both sides the same first weights and the same first episodes); its mean over seeds and a
95 % t interval (n - 1 degrees of freedom) say whether the change moved the curve.
"""

from __future__ import annotations

import math
import statistics
from pathlib import Path

import numpy as np

from replicate.errors import KitError
from replicate.intervals import interval
from replicate.train.runs import read_log


def window_mean(log: list[dict], lo: float, hi: float, key: str = "train_success") -> float:
    """The mean of a log key over the updates in frames (lo, hi]: a training-episode metric (train_*) over the
    episodes finished there (each update's mean weighted by its episode count), any other key (the KL, a loss) over
    the updates; nan if there is none."""
    num = den = 0.0
    for r in log:
        value = r.get(key)
        weight = r.get("episodes") if key.startswith("train_") else 1
        if lo < r["frames"] <= hi and weight and value is not None:
            num += value * weight
            den += weight
    return num / den if den else math.nan


FLAT_SLOPE = 1.0  # points of val Success per 100k frames: under it a curve is flat (results/screens/README.md §5)
FLAT_WINDOW = 4  # snapshots the slope is fitted over


def slope_per_100k(frames, values) -> float:
    """The least-squares slope of values (e.g. val Success in points) against frames, per 100,000 frames."""
    x, y = np.asarray(frames, float) / 1e5, np.asarray(values, float)
    dx = x - x.mean()
    return float((dx * (y - y.mean())).sum() / (dx ** 2).sum())


def flat_point(frames, values, budget: float | None = None, window: int = FLAT_WINDOW,
               threshold: float = FLAT_SLOPE) -> int | None:
    """The first snapshot F at which a curve is flat: the slope over the `window` snapshots up to F is under
    `threshold` points per 100k frames; None if it never is. With `budget`, a run's learning rate decays linearly to
    0 at its end, which flattens any curve there: only F at most two thirds of the budget count."""
    order = np.argsort(frames)
    f, v = np.asarray(frames)[order], np.asarray(values, float)[order]
    for j in range(window - 1, len(f)):
        if budget is not None and f[j] > budget * 2 / 3:
            return None
        if slope_per_100k(f[j - window + 1:j + 1], v[j - window + 1:j + 1]) < threshold:
            return int(f[j])
    return None


def curve_table(results, experiment: str, budget: float | None = None, seed: int | None = None) -> str:
    """An experiment's val Success curve as Markdown (results/screens/README.md §5): each evaluated frame count's
    Success on the episodes the first snapshot was scored on (the curve episodes), the slope over the last
    FLAT_WINDOW, and the flat point (`flat_point`, with `budget` only those up to two thirds of it). With `seed`, that
    one cell's curve; without, the mean over the experiment's seeds (a screen has one)."""
    from replicate.analysis import results as R

    ev = R.load_evals(results)
    ev = ev[ev["experiment"] == experiment]
    if seed is not None:
        ev = ev[ev["seed"] == seed]
    frames = sorted(int(f) for f in set(ev["frames"]))
    if not frames:
        raise R.Missing(f"missing runs: {experiment}{'' if seed is None else f' seed {seed}'} in {results}")
    at = [R.episode_matrix(results, experiment, "success", ev, f) for f in frames]
    keys = at[0][2]
    success = [100 * m[:, [k.index(x) for x in keys if x in k]].mean() for m, _, k in at]
    whose = f"seed {seed}" if seed is not None else "mean of seeds " + ", ".join(str(s) for s in at[-1][1])
    rows = [f"| frames | val Success % (curve episodes, {whose}) | slope over the last {FLAT_WINDOW} snapshots, "
            "points per 100k |", "|---|---|---|"]
    for j, (f, s) in enumerate(zip(frames, success)):
        w = slice(j - FLAT_WINDOW + 1, j + 1)
        slope = f"{slope_per_100k(frames[w], success[w]):+.2f}" if j >= FLAT_WINDOW - 1 else ""
        rows.append(f"| {f:,} | {s:.1f} | {slope} |")
    return "\n".join(rows + ["", f"flat point: {flat_point(frames, success, budget)}"])


def same_learning(out_dir, seeds, windows: int = 3, metrics=("success", "spl", "softspl")) -> str:
    """A Markdown table: per frame window (equal thirds of the shortest run) and metric, the mean over seeds of
    old-s<seed> and new-s<seed> under out_dir, and the paired difference new - old with its 95 % interval."""
    out_dir = Path(out_dir)
    seeds = [str(s) for s in seeds]
    logs = {(side, s): read_log(out_dir / f"{side}-s{s}") for side in ("old", "new") for s in seeds}
    if any(not log for log in logs.values()):
        raise KitError(f"{out_dir}: a run has an empty log.jsonl; rerun scripts/same_learning.sh to finish it")
    total = min(log[-1]["frames"] for log in logs.values())
    edges = [total * k / windows for k in range(windows + 1)]
    rows = ["| frames | metric | old (mean of seeds) | new (mean of seeds) | new - old, paired (95 % CI) |",
            "|---|---|---|---|---|"]
    for lo, hi in zip(edges[:-1], edges[1:]):
        for m in metrics:
            old = [window_mean(logs["old", s], lo, hi, f"train_{m}") for s in seeds]
            new = [window_mean(logs["new", s], lo, hi, f"train_{m}") for s in seeds]
            est = interval(np.array([b - a for a, b in zip(old, new)], dtype=float)[:, None])  # t over the seeds
            diff, half = est["mean"], est["hi"] - est["mean"]
            rows.append(f"| {lo:,.0f}-{hi:,.0f} | {m} | {statistics.fmean(old):.4f} | {statistics.fmean(new):.4f} | "
                        f"{diff:+.4f} ± {half:.4f} |")
    return "\n".join([f"{len(seeds)} seeds ({', '.join(seeds)}), {total:,} frames each", "", *rows])
