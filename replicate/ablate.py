"""`replicate ablate` and the demo: train several agent variants on one frozen encoder, evaluate each on the val
split without GPS+Compass, and print them next to the paper's Table 1 (semi-idealized ablation)."""

from __future__ import annotations

import json
from pathlib import Path

from rich.table import Table

from replicate.analysis.paper_numbers import NAMES, TABLE1
from replicate.config import load_config
from replicate.io import atomic_write_json, atomic_write_text
from replicate.train import launch
from replicate.train.evaluate import evaluate
from replicate.train.runs import read_log

METRICS = ("success", "spl", "softspl", "distance_to_goal")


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
