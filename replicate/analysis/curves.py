"""Learning curves from run directories' `log.jsonl`: metrics against frames, smoothed with a moving average
(the paper smooths its appendix curves with a window of 3 evaluations)."""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import EngFormatter  # noqa: E402

from replicate.errors import KitError  # noqa: E402
from replicate.io import atomic_write_bytes  # noqa: E402
from replicate.train.runs import read_log  # noqa: E402


def smooth(y: np.ndarray, window: int) -> np.ndarray:
    if window <= 1 or len(y) < window:
        return y
    return np.convolve(y, np.ones(window) / window, mode="valid")


def plot_curves(runs: dict[str, Path], metrics: list[str], out, window: int = 20) -> Path:
    fig, axes = plt.subplots(1, len(metrics), figsize=(4.5 * len(metrics), 3.4), squeeze=False)
    for ax, metric in zip(axes[0], metrics):
        for label, run in runs.items():
            log = [r for r in read_log(run) if r.get(metric) is not None]
            if not log:
                raise KitError(f"{run}: no '{metric}' in log.jsonl")
            x = np.array([r["frames"] for r in log], float)
            y = smooth(np.array([r[metric] for r in log], float), window)
            ax.plot(x[len(x) - len(y):], y, label=label)
        ax.set_xlabel("frames")
        ax.xaxis.set_major_formatter(EngFormatter(sep=""))  # 250k, 1M: no overlapping tick labels
        ax.set_ylabel(metric)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return atomic_write_bytes(out, buf.getvalue())
