"""Paired comparison of two agents evaluated on the same episodes (`replicate compare`).

Two eval runs on one episode split share their episodes, so the per-episode difference A_i - B_i removes the
episodes' own difficulty from the comparison: its mean is the gap. Its 95 % interval is the kit's one interval
(`intervals.interval`, docs/grid.md §4), the one the report uses: for one pair over the episodes clustered by val
scene (conditional on that seed), across several pairs (one per seed) over seeds, scenes and episodes, so the
seed-to-seed variance of training, which one pair cannot show, is in it.
"""

from __future__ import annotations

import gzip
import json
import statistics
from pathlib import Path

import numpy as np

from replicate import intervals
from replicate.errors import KitError
from replicate.task.metrics import EPISODE_KEYS as METRICS

LOWER_IS_BETTER = {"distance_to_goal"}


def load_records(path: Path, split: str = "val") -> dict[tuple[str, str], dict]:
    """Per-episode records of `replicate eval`, keyed by (scene_id, episode_id); `path` is the .jsonl, a grid cell's
    gzipped `eval/frames_N_episodes.jsonl.gz`, or the folder of an eval_SPLIT_episodes.jsonl."""
    path = Path(path)
    if path.is_dir():
        path = path / f"eval_{split}_episodes.jsonl"
    if not path.is_file():
        raise KitError(f"{path}: no eval records; run `replicate eval RUN/checkpoint.pt --out DIR` first")
    try:
        text = gzip.decompress(path.read_bytes()).decode() if path.suffix == ".gz" else path.read_text()
    except (OSError, EOFError, UnicodeDecodeError) as e:
        raise KitError(f"{path}: not an eval records file ({type(e).__name__}: {e})") from None
    out = {}
    for k, line in enumerate(text.splitlines(), 1):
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


def pair(a: dict, b: dict, metric: str = "success") -> dict:
    """One pair of evals (one seed): `intervals.paired` of A_i - B_i over the shared episodes (clustered by scene),
    and the episodes where A_i > B_i or A_i < B_i (for success: the episodes only A or only B solves)."""
    keys = sorted(set(a) & set(b))
    if len(keys) < 2:
        raise KitError(f"the two evals share {len(keys)} episode(s); evaluate both on the same split")
    d = np.array([a[k][metric] - b[k][metric] for k in keys])
    gap = intervals.paired(d[None, :], keys)
    return {"episodes": len(keys), "unshared": len(set(a) ^ set(b)),
            "a": float(np.mean([a[k][metric] for k in keys])), "b": float(np.mean([b[k][metric] for k in keys])),
            "diff": gap["diff"], "half95": gap["hi"] - gap["diff"],
            "only_a": int((d > 0).sum()), "only_b": int((d < 0).sum()), "keys": keys}


def compare(evals: list, metric: str = "success", split: str = "val") -> dict:
    """`replicate compare A B [A2 B2 ...]`: the paired gap of each pair (one per seed) and, across the pairs, on the
    episodes every pair shares, `intervals.paired` of the [pairs x episodes] matrix (the report's interval), the sd
    of the pairs' gaps (training variance) and how many pairs favour A (a lower distance is better)."""
    if metric not in METRICS:
        raise KitError(f"compare: --metric must be one of {METRICS}, got {metric!r}")
    if len(evals) % 2:
        raise KitError(f"compare: give the evals in pairs A B [A2 B2 ...], got {len(evals)} path(s)")
    loaded = [(a, b, load_records(a, split), load_records(b, split)) for a, b in zip(evals[::2], evals[1::2])]
    rows = [{"a_path": str(a), "b_path": str(b), **pair(ra, rb, metric)} for a, b, ra, rb in loaded]
    common = sorted(set.intersection(*[set(r.pop("keys")) for r in rows]))
    if len(common) < 2:
        raise KitError(f"compare: the pairs share {len(common)} episode(s); evaluate every pair on the same split")
    across = intervals.paired([[ra[k][metric] - rb[k][metric] for k in common] for _, _, ra, rb in loaded], common)
    sign = -1 if metric in LOWER_IS_BETTER else 1
    gaps = across["per_seed"]
    across.update(pairs=len(gaps), sd=statistics.stdev(gaps) if len(gaps) > 1 else None,
                  a_ahead=sum(sign * x > 0 for x in gaps))
    return {"metric": metric, "pairs": rows, "across": across}


def compare_table(result: dict):
    """The per-pair rows of compare() as a rich table."""
    from rich.table import Table

    table = Table(title=f"paired {result['metric']}: A - B on the shared episodes (95 % CI)")
    for col in ("A", "B", "episodes", "mean A", "mean B", "A - B", "A > B", "A < B"):
        table.add_column(col, no_wrap=col == "A - B")
    short = lambda p: "/".join(Path(p).parts[-2:])  # noqa: E731  (RUN/eval folder)
    for r in result["pairs"]:
        table.add_row(short(r["a_path"]), short(r["b_path"]), str(r["episodes"]), f"{r['a']:.3f}", f"{r['b']:.3f}",
                      f"{r['diff']:+.3f} ± {r['half95']:.3f}", str(r["only_a"]), str(r["only_b"]))
    return table
