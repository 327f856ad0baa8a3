"""Paired comparison of two agents evaluated on the same episodes (`replicate compare`).

Two eval runs on one episode split share their episodes, so the per-episode difference A_i - B_i removes the
episodes' own difficulty from the comparison: its mean is the gap, and its 95 % half-width (normal approximation,
1.96 sd / sqrt(n)) is usually much narrower than the two runs' separate CIs suggest. With several pairs (one per
seed) the gaps' spread across seeds is the variance of training, which one pair cannot show.
"""

from __future__ import annotations

import json
import statistics
from pathlib import Path

from replicate.errors import KitError
from replicate.train.evaluate import mean_ci

METRICS = ("success", "spl", "softspl", "distance_to_goal")
LOWER_IS_BETTER = {"distance_to_goal"}


def load_records(path: Path, split: str = "val") -> dict[tuple[str, str], dict]:
    """Per-episode records of `replicate eval`, keyed by (scene_id, episode_id); `path` is the .jsonl or its folder."""
    path = Path(path)
    if path.is_dir():
        path = path / f"eval_{split}_episodes.jsonl"
    if not path.is_file():
        raise KitError(f"{path}: no eval records; run `replicate eval RUN/checkpoint.pt --out DIR` first")
    out = {}
    for k, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        try:
            d = json.loads(line)
            key = (str(d["scene_id"]), str(d["episode_id"]))
            out[key] = {m: float(d[m]) for m in METRICS}
        except (json.JSONDecodeError, KeyError, TypeError, ValueError) as e:
            raise KitError(f"{path}:{k}: not an eval record ({type(e).__name__}: {e})") from None
    if not out:
        raise KitError(f"{path}: holds no episode records")
    return out


def paired(a: dict, b: dict, metric: str = "success") -> dict:
    """Mean of A_i - B_i over the shared episodes, its 95 % half-width, and the episodes where A_i > B_i or A_i < B_i
    (for success: the episodes only A or only B solves)."""
    keys = sorted(set(a) & set(b))
    if len(keys) < 2:
        raise KitError(f"the two evals share {len(keys)} episode(s); evaluate both on the same split")
    d = [a[k][metric] - b[k][metric] for k in keys]
    gap = mean_ci(d)  # the eval summary's own mean and 95 % half-width, on the per-episode differences
    return {"episodes": len(keys), "unshared": len(set(a) ^ set(b)),
            "a": mean_ci([a[k][metric] for k in keys])["mean"], "b": mean_ci([b[k][metric] for k in keys])["mean"],
            "diff": gap["mean"], "ci95": gap["ci95"],
            "only_a": sum(x > 0 for x in d), "only_b": sum(x < 0 for x in d)}


def across_seeds(diffs: list[float], metric: str = "success") -> dict:
    """The pairs' gaps: mean, sd across pairs (training variance), and how many favour A (a lower distance is better)."""
    sign = -1 if metric in LOWER_IS_BETTER else 1
    return {"pairs": len(diffs), "mean_diff": round(statistics.fmean(diffs), 4),
            "sd": round(statistics.stdev(diffs), 4) if len(diffs) > 1 else None,
            "a_ahead": sum(sign * x > 0 for x in diffs)}
