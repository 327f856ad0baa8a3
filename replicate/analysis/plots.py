"""The notebooks' figures (docs/grid.md §5 lists which paper figure each rebuilds): val curves over frames, training-
log curves (KL, aux losses), top-down trajectories and the odometry drift; each saved as PNG and PDF."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402

from replicate.analysis import results as R  # noqa: E402

YLABEL = {"success": "Success", "spl": "SPL", "softspl": "SoftSPL",
          "information": "KL(p(z|s,g) || N(0, I)), nats per element", "aux_loss": "aux losses (sum)"}


def _frames_axis(ax):
    """Frames on the x axis as 100k, 1.2M."""
    ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(
        lambda x, _: f"{x / 1e6:g}M" if x >= 1e6 else f"{x / 1e3:g}k"))
    ax.set_xlabel("frames")


def _panel(ax, title: str, xlabel: str | None, ylabel: str, logy: bool = False) -> None:
    """A panel's title, axis labels (xlabel None: already set), grid and legend."""
    ax.set_title(title, fontsize=10)
    if xlabel is not None:
        ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if logy and any(np.any(np.asarray(line.get_ydata(), float) > 0) for line in ax.get_lines()):
        ax.set_yscale("log")  # a log axis needs a positive value (a run of a few updates may log only zeros)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)


def save(fig, out) -> list[Path]:
    """out.png and out.pdf (out without a suffix); returns both paths."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    paths = [out.with_suffix(".png"), out.with_suffix(".pdf")]
    for p in paths:
        meta = {"CreationDate": None} if p.suffix == ".pdf" else None  # no date: an unchanged figure, unchanged bytes
        fig.savefig(p, dpi=120, bbox_inches="tight", metadata=meta)
    plt.close(fig)
    return paths


def val_curves(results, experiments, metrics, out, title: str = "", xmax: float | None = None) -> list[Path]:
    """Val metric vs frames, one panel per metric: the mean over seeds, the band its 95 % interval over seeds, val
    scenes and episodes, as the tables give it (the paper's Figs. 3, A1-A5 show one run per agent)."""
    fig, axes = plt.subplots(1, len(metrics), figsize=(5 * len(metrics), 3.6), squeeze=False)
    for ax, m in zip(axes[0], metrics):
        df = R.val_curves(results, experiments, m)
        for exp in experiments:
            d = df[df["experiment"] == exp]
            if xmax is not None:
                d = d[d["frames"] <= xmax]
            line, = ax.plot(d["frames"], 100 * d["mean"], marker="o", ms=3, label=R.label(exp))
            ax.fill_between(d["frames"], 100 * d["lo"], 100 * d["hi"], color=line.get_color(), alpha=0.15)
        _frames_axis(ax)
        ax.set_ylabel(f"val {YLABEL.get(m, m)} (%)")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    return save(fig, out)


def log_curves(results, panels: list[tuple[str, list[str]]], key: str, out, title: str = "", window: int = 20,
               logy: bool = False, xmax: float | None = None) -> list[Path]:
    """A training-log key vs frames: one panel per (panel title, experiments), mean over seeds with its 95 % t
    interval over the seeds (no band for one seed)."""
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 3.6), squeeze=False)
    for ax, (name, experiments) in zip(axes[0], panels):
        for exp in experiments:
            d = R.log_curve(results, exp, key, window=window)
            if xmax is not None:
                d = d[d["frames"] <= xmax]
            line, = ax.plot(d["frames"], d["mean"], label=R.label(exp))
            ax.fill_between(d["frames"], d["lo"], d["hi"], color=line.get_color(), alpha=0.15)
        _frames_axis(ax)
        _panel(ax, name, None, YLABEL.get(key, key), logy)
    if title:
        fig.suptitle(title)
    return save(fig, out)


GROUPS = {"ppo": "PPO (policy + value + entropy)", "aux": "aux losses", "kl": "β · KL"}  # docs/agent.md §14


def gradients(results, experiments: list[str], out, title: str = "", max_grad_norm: float = 0.5,
              window: int = 5) -> list[Path]:
    """Where the gradient goes (docs/agent.md §14), one column per experiment: above, each loss group's gradient norm
    before the clip, with the clip's threshold; below, each group's share of the gradient at the LSTM and the clip
    factor. Mean over seeds of a `window`-point moving average of the measured updates, the band its 95 % t interval
    over the seeds (none for one seed)."""
    runs = {}
    for exp in experiments:
        try:
            runs[exp] = {k: R.log_curve(results, exp, k, window=window) for k in
                         [f"grad_{g}" for g in GROUPS] + [f"share_lstm_{g}" for g in GROUPS] + ["clip_coef"]}
        except R.Missing:
            continue
    if not runs:
        raise R.Missing(f"no gradient log in {', '.join(experiments)}: cells trained before the kit logged it "
                        f"(docs/agent.md §14)")
    fig, axes = plt.subplots(2, len(runs), figsize=(4.2 * len(runs), 6.4), squeeze=False, sharex="col")
    for j, (exp, c) in enumerate(runs.items()):
        top, bottom = axes[0][j], axes[1][j]
        for g, name in GROUPS.items():
            for ax, key in ((top, f"grad_{g}"), (bottom, f"share_lstm_{g}")):
                d = c[key]
                line, = ax.plot(d["frames"], d["mean"], label=name)
                ax.fill_between(d["frames"], d["lo"], d["hi"], color=line.get_color(), alpha=0.15)
        top.axhline(max_grad_norm, color="k", ls=":", lw=1, label=f"clip at {max_grad_norm:g}")
        d = c["clip_coef"]
        bottom.plot(d["frames"], d["mean"], "k--", lw=1, label="clip factor")
        _panel(top, R.label(exp), None, "gradient norm before the clip", logy=True)
        _frames_axis(bottom)
        _panel(bottom, "", None, "share at the LSTM; clip factor")
        bottom.set_ylim(0, 1.05)
    if title:
        fig.suptitle(title)
    return save(fig, out)


def trajectories(panels: list[tuple[str, dict]], grid_map, out, title: str = "") -> list[Path]:
    """Top-down views of one episode (Fig. A8): for each (title, trajectory) the navigable map, the agent's path
    (blue) and the oracle shortest path (green). A trajectory is a dict with "agent" [[x, z], ...], "oracle",
    "start", "goal" and metrics; grid_map is (occupancy image, extent) of the scene."""
    image, extent = grid_map
    fig, axes = plt.subplots(1, len(panels), figsize=(4.5 * len(panels), 4.5), squeeze=False)
    for ax, (name, tr) in zip(axes[0], panels):
        ax.imshow(image, cmap="gray", extent=extent, origin="lower")
        o, a = tr["oracle"], tr["agent"]
        ax.plot([p[0] for p in o], [p[1] for p in o], color="tab:green", lw=2, label="oracle path")
        ax.plot([p[0] for p in a], [p[1] for p in a], color="tab:blue", lw=1.5, label="agent")
        ax.plot(*tr["start"], "o", color="tab:blue")
        ax.plot(*tr["goal"], "*", color="tab:red", ms=12)
        ax.set_title(f"{name}\nSuccess {tr['success']:.0f}, SPL {tr['spl']:.2f}", fontsize=10)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("z (m)")
    axes[0][0].legend(fontsize=8, loc="lower left")
    if title:
        fig.suptitle(title, y=1.04)
    return save(fig, out)


def drift(panels: list[tuple[str, list]], out, title: str = "") -> list[Path]:
    """The odometry estimate's drift along an episode: for each (title, [per-episode drift (m) by step]) every
    episode as a thin line and the mean over the episodes still running at each step."""
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 3.6), squeeze=False)
    for ax, (name, curves) in zip(axes[0], panels):
        for c in curves:
            ax.plot(np.arange(len(c)), c, color="0.6", lw=0.6, alpha=0.6)
        n = max(len(c) for c in curves)
        mean = [np.mean([c[t] for c in curves if len(c) > t]) for t in range(n)]
        ax.plot(np.arange(n), mean, color="tab:red", lw=2, label=f"mean over {len(curves)} episodes")
        _panel(ax, name, "step", "|VO estimate - true position| (m)")
    if title:
        fig.suptitle(title)
    return save(fig, out)
