"""A grid's results folder read back (docs/grid.md §3): the tidy table `evals.csv`, each cell's per-episode eval
records and its training log, and the statistics the notebooks show: interval estimates over seeds, val scenes and
episodes (`intervals.py`, docs/grid.md §4), paired per-episode differences, val curves
over frames, and the paper's tables with the kit's numbers beside them.

Experiments are named as in the grid files, "SETTING/AGENT" (e.g. "realistic/aux_ib"); metrics are in [0, 1] here
and in % in the tables the notebooks print, as in the paper.
"""

from __future__ import annotations

import gzip
import json
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd

from replicate import intervals
from replicate.analysis import logs
from replicate.analysis.paper_numbers import NAMES
from replicate.analysis.paper_numbers import load as paper
from replicate.errors import KitError
from replicate.intervals import interval, scenes_of  # noqa: F401  (scenes_of: read through R too)

METRICS = ("success", "spl", "softspl")
GRID_HINT = "replicate ablate paper_configs/grids/mini.yaml; mini_v3.yaml for results/mini_v3"  # what makes every
# experiment the notebooks read
# the paper's table rows and the kit's experiment that fills each (None: the kit has no such agent)
TABLE_EXPERIMENTS = {
    "table1": {a: f"semi_idealized/{a}" for a in ("no_both", "no_info_bot", "no_aux", "aux_ib")},
    "table2": {"baseline": "semi_idealized/no_both", "odometry_baseline": "semi_idealized/odometry",
               "aux_ib": "semi_idealized/aux_ib", "aux_ib_dsr": "semi_idealized/aux_ib_dsr"},
    "table3": {"baseline": "realistic/no_both", "odometry_baseline": "realistic/odometry",
               "aux_ib": "realistic/aux_ib", "aux_ib_dsr": "realistic/aux_ib_dsr"},
}
# Tables 2-3's top row: the GPS+Compass agent with its true sensor, the kit's only (the paper gives no number for it)
TOP_ROW = {"table2": "pretrain/semi_idealized", "table3": "pretrain/realistic"}
# kit rows after a paper row, beside that row's paper values: Table 3's odometry baseline with clean depth, as the
# paper's Datta et al. numbers were made ("noisy actuations but perfect sensing"; docs/odometry.md §6)
AFTER_ROW = {"table3": {"odometry_baseline": ("odometry_clean_depth", "realistic/odometry_clean_depth")}}
ROW_NAMES = {"odometry_clean_depth": "Odometry baseline, clean depth (as Datta et al.'s)"}


ROOT = Path(__file__).resolve().parents[2]  # the clone's root: what the notebooks' relative paths mean


def from_root(path) -> Path:
    """A relative path as the notebooks mean it: from the clone's root, whatever folder Jupyter runs them in."""
    return Path(path) if Path(path).is_absolute() else ROOT / path


class Missing(KitError):
    """Runs a table, figure or claim needs are not in the results folder: the message names them and the command
    that makes them (a KitError: from the CLI, one line and exit 2)."""


def label(experiment: str) -> str:
    """"realistic/aux_ib_dsr" -> "AUX+IB+DSR (realistic)"."""
    setting, _, agent = experiment.partition("/")
    extra = {"aux_ib_scratch": "AUX+IB, scratch encoder", "no_info_bot_dsr": "No Info Bot+DSR",
             "beta1": "AUX+IB+DSR, β = 1", "beta_decay": "AUX+IB+DSR, β decay",
             "odometry": "Odometry baseline (GPS+Compass agent on VO)",
             "odometry_clean_depth": "Odometry baseline, clean depth",
             "semi_idealized": "GPS+Compass agent", "realistic": "GPS+Compass agent"}
    name = NAMES.get(agent) or extra.get(agent, agent)
    return f"{name} ({setting.replace('_', '-')})"


# ---------------------------------------------------------------------------------------------- reading
def load_evals(results) -> pd.DataFrame:
    """The tidy table: a row per cell and evaluated checkpoint (experiment, seed, frames, final, episodes, the
    metrics' means and 95 % half-widths, and the per-episode records' file)."""
    path = Path(results) / "evals.csv"
    if not path.is_file():
        raise Missing(f"{path} not found: no grid has written results there ({GRID_HINT})")
    return pd.read_csv(path)


def require(evals: pd.DataFrame, experiments, min_seeds: int = 1) -> None:
    """Raise Missing naming every experiment with fewer than min_seeds finished seeds."""
    final = evals[evals["final"]]
    short = [e for e in experiments if final[final["experiment"] == e]["seed"].nunique() < min_seeds]
    if short:
        raise Missing(f"missing runs: {', '.join(short)} (need {min_seeds} seed(s) each; make them with "
                      f"`{GRID_HINT}`)")


def _read_records(path: Path) -> list[dict]:
    return [json.loads(line) for line in gzip.decompress(path.read_bytes()).decode().splitlines() if line]


@lru_cache(maxsize=256)
def _records_cached(path: str, mtime: float) -> tuple:
    return tuple(_read_records(Path(path)))


def records(results, row) -> list[dict]:
    """The per-episode eval records of one row of the tidy table."""
    p = Path(results) / row["records"]
    return list(_records_cached(str(p), p.stat().st_mtime))


def episode_matrix(results, experiment: str, metric: str, evals: pd.DataFrame | None = None, frames=None
                   ) -> tuple[np.ndarray, list[int], list[tuple]]:
    """(scores [seeds x episodes], seeds, episode keys) of an experiment's final evals (or those at `frames`), on
    the episodes every seed was evaluated on (the whole val split for a grid's final evals)."""
    evals = load_evals(results) if evals is None else evals
    at = evals["final"] if frames is None else evals["frames"] == frames
    rows = evals[(evals["experiment"] == experiment) & at].sort_values("seed")
    if rows.empty:
        raise Missing(f"missing runs: {experiment} ({GRID_HINT})")
    per_seed = [{(r["scene_id"], r["episode_id"]): r[metric] for r in records(results, row)}
                for _, row in rows.iterrows()]
    keys = sorted(set.intersection(*(set(d) for d in per_seed)))
    if not keys:
        raise Missing(f"{experiment}: its seeds' evals{'' if frames is None else f' at {frames:,} frames'} share no "
                      f"episode (evaluate them on the same split)")
    return np.array([[d[k] for k in keys] for d in per_seed], dtype=float), list(rows["seed"]), keys


def log(results, experiment: str, seed: int) -> list[dict]:
    """A cell's training log (one record per PPO update)."""
    cell = Path(results) / experiment / f"seed{seed}"
    if not (cell / logs.FILE).is_file() and not (cell / logs.OLD_FILE).is_file():
        raise Missing(f"missing runs: {experiment} seed {seed} ({GRID_HINT})")
    return logs.read(cell)


def done_records(results) -> list[dict]:
    """Every finished cell's done.json (frames, train and eval seconds, final means)."""
    return [json.loads(p.read_text()) for p in sorted(Path(results).glob("**/done.json"))]


def cells(results, rows: list[dict] | None = None) -> pd.DataFrame:
    """A row per finished cell (its done.json, or `rows` of `done_records`): experiment, seed, frames, train and
    eval minutes, final means."""
    rows = done_records(results) if rows is None else rows
    if not rows:
        raise Missing(f"{results}: no finished cell ({GRID_HINT})")
    df = pd.DataFrame(rows)
    df["train_min"] = (df["elapsed_train_s"] / 60).round(1)  # the run's clock, over every resumed piece
    df["eval_min"] = (df["eval_s"] / 60).round(1)
    return df[["experiment", "seed", "frames", "train_min", "eval_min", "success", "spl", "softspl"]]


# ---------------------------------------------------------------------------------------------- statistics
def code_hash(results, experiment: str, seed: int) -> str | None:
    """The code_hash in a cell's meta.json (docs/grid.md §3), or None for a cell made before the kit recorded it."""
    meta = Path(results) / experiment / f"seed{seed}" / "meta.json"
    m = json.loads(meta.read_text()) if meta.is_file() else {}
    if m.get("resumed_code_hash"):  # a run resumed under other code ran two codes: it pairs with none
        return " + ".join([m["code_hash"], *m["resumed_code_hash"]])
    return m.get("code_hash")


def same_code(results, experiments, seeds) -> None:
    """Refuse to pair cells that ran different code (docs/grid.md §3): Missing naming the hashes and the cells. A cell
    without a hash ran code from before the kit recorded it: it pairs only with other such cells."""
    hashes = {}
    for e in experiments:
        for s in seeds:
            h = code_hash(results, e, int(s))
            hashes.setdefault(h or "no hash", []).append(f"{e}/seed{s}")
    if len(hashes) > 1:
        which = "; ".join(f"{h[:10]}: {', '.join(cells)}" for h, cells in sorted(hashes.items()))
        raise Missing(f"cells that ran different code are not paired ({which}): rerun them from one commit "
                      f"(replicate ablate on a clean worktree)")


def paired_matrix(results, a: str, b: str, metric: str, frames=None, evals=None, seeds=None, keys=None
                  ) -> tuple[np.ndarray, list[int], list[tuple]]:
    """(A - B per seed (rows) and shared episode (columns), the seeds, the episode keys), at the final evals or at
    `frames`; `seeds` / `keys` restrict it to those seeds and episodes. Cells of different code are refused
    (`same_code`)."""
    evals = load_evals(results) if evals is None else evals
    sa, seeds_a, ka = episode_matrix(results, a, metric, evals, frames)
    sb, seeds_b, kb = episode_matrix(results, b, metric, evals, frames)
    seeds = sorted(set(seeds_a) & set(seeds_b) & (set(seeds) if seeds is not None else set(seeds_a)))
    if not seeds:
        raise Missing(f"missing runs: {a} and {b} share no seed ({GRID_HINT})")
    same_code(results, (a, b), seeds)
    keys = sorted(set(ka) & set(kb) & (set(keys) if keys is not None else set(ka)))
    ia, ib = [ka.index(k) for k in keys], [kb.index(k) for k in keys]
    return np.stack([sa[seeds_a.index(s)][ia] - sb[seeds_b.index(s)][ib] for s in seeds]), seeds, keys


def paired(results, a: str, b: str, metric: str, frames=None, evals=None) -> dict:
    """A - B on the episodes both were evaluated on (at their final evals, or at `frames`), seed paired with seed
    (the same seed gives both agents the same first episodes): `intervals.paired` of the matrix (docs/grid.md §4)."""
    diff, seeds, keys = paired_matrix(results, a, b, metric, frames, evals)
    return {"a": a, "b": b, "metric": metric, **intervals.paired(diff, keys), "seeds": seeds}


RATES = ("success", "spl", "softspl")  # in [0, 1]; distance_to_goal is >= 0


def cut(est: dict, metric: str) -> tuple[float, float]:
    """An interval cut at its metric's range (docs/grid.md §4): a rate's at 0 and 1, a distance's at 0; the point
    itself where one score leaves no interval."""
    lo, hi = (est["lo"], est["hi"]) if est["lo"] == est["lo"] else (est["mean"], est["mean"])
    return max(lo, 0.0), (min(hi, 1.0) if metric in RATES else hi)


def val_curves(results, experiments, metric: str) -> pd.DataFrame:
    """Val curves: for each experiment and evaluated frame count, the mean over seeds, its 95 % interval over seeds,
    val scenes and episodes as the tables give it (`interval`, cut at the metric's range: lo, hi) and the seeds'
    min / max (the snapshots are evaluated on the split's first episodes, the end on all of them: docs/grid.md §2)."""
    evals = load_evals(results)
    require(evals, experiments)
    rows = []
    for exp in experiments:
        sub = evals[evals["experiment"] == exp]
        for frames, g in sub.groupby("frames"):
            m, _, keys = episode_matrix(results, exp, metric, evals, frames)
            lo, hi = cut(interval(m, scenes_of(keys)), metric)
            rows.append({"experiment": exp, "frames": int(frames), "mean": g[metric].mean(),
                         "lo": float(lo), "hi": float(hi), "min": g[metric].min(),
                         "max": g[metric].max(), "seeds": g["seed"].nunique(), "final": bool(g["final"].all())})
    return pd.DataFrame(rows).sort_values(["experiment", "frames"]).reset_index(drop=True)


AUX_TERMS = ("gps", "compass", "delta_gps", "delta_compass")  # "aux_loss": their sum, the paper's Fig. A6 "MSE"


def _parts(key: str) -> tuple[str, ...]:
    return AUX_TERMS if key == "aux_loss" else (key,)


def log_curve(results, experiment: str, key: str, seeds=None, window: int = 20) -> pd.DataFrame:
    """A training-log key against frames, each seed smoothed by a moving average of `window` updates, then the
    mean over seeds at the frames every seed logged (updates are aligned by index: same frames per update), its 95 %
    t interval over the seeds (lo, hi; the mean itself for one seed) and the seeds' min / max."""
    evals = load_evals(results)
    seeds = seeds if seeds is not None else sorted(evals[evals["experiment"] == experiment]["seed"].unique())
    if not len(seeds):
        raise Missing(f"missing runs: {experiment} ({GRID_HINT})")
    curves = []
    for s in seeds:
        recs = [r for r in log(results, experiment, int(s)) if all(r.get(k) is not None for k in _parts(key))]
        if not recs:
            raise Missing(f"{experiment} seed {s}: its log has no '{key}'")
        y = np.array([sum(r[k] for k in _parts(key)) for r in recs], dtype=float)
        k = min(window, len(y))
        smooth = np.convolve(y, np.ones(k) / k, mode="valid")
        curves.append((np.array([r["frames"] for r in recs])[k - 1:], smooth))
    n = min(len(c[1]) for c in curves)
    ys = np.stack([c[1][:n] for c in curves])
    if len(ys) > 1:  # the kit's interval on one value per seed at each update: a t interval over the seeds
        band = np.array([[(e := interval(ys[:, [j]]))["lo"], e["hi"]] for j in range(n)]).T
    else:
        band = np.stack([ys[0], ys[0]])
    return pd.DataFrame({"frames": curves[0][0][:n], "mean": ys.mean(0), "lo": band[0], "hi": band[1],
                         "min": ys.min(0), "max": ys.max(0)})


def window_mean(results, experiment: str, key: str, lo: float, hi: float) -> float:
    """The mean over seeds of a log key over the updates whose budget share frames / total is in (lo, hi]
    (`learning.window_mean` on each seed's log)."""
    from replicate.analysis.learning import window_mean as in_window

    evals = load_evals(results)
    vals = []
    for s in sorted(evals[evals["experiment"] == experiment]["seed"].unique()):
        recs = log(results, experiment, int(s))
        vals.append(in_window(recs, lo * recs[-1]["frames"], hi * recs[-1]["frames"], key))
    vals = [v for v in vals if v == v]
    if not vals:
        raise Missing(f"missing runs: {experiment} ({GRID_HINT})")
    return float(np.mean(vals))


def vo_errors(results) -> pd.DataFrame:
    """The odometry cells' VO models (their vo_metrics.json, docs/odometry.md §3): per setting the mean over seeds of
    the held-out per-step translation error (cm) and rotation error (degrees), the VO model's and dead reckoning's."""
    rows = []
    for s in ("semi_idealized", "realistic"):
        ms = [json.loads(p.read_text()) for p in sorted((Path(results) / s / "odometry").glob("seed*/vo_metrics.json"))]
        if not ms:
            continue
        row = {"setting": s, "seeds": len(ms), "held-out pairs": int(np.mean([m["val_pairs"] for m in ms]))}
        for who, name in (("vo", "VO"), ("dead_reckoning", "dead reckoning")):
            row[f"{name} translation (cm)"] = round(100 * float(np.mean([m[who]["translation_m"] for m in ms])), 2)
            row[f"{name} rotation (deg)"] = round(float(np.mean([m[who]["rotation_deg"] for m in ms])), 2)
        rows.append(row)
    if not rows:
        raise Missing(f"missing runs: */odometry ({GRID_HINT})")
    return pd.DataFrame(rows)


FAILURE_ORDER = ("pretrain", "odometry", "no_both", "no_aux", "no_info_bot", "aux_ib")  # then the rest, by name


def _setting_kind(experiment: str) -> tuple[str, str]:
    """"realistic/no_both" -> ("realistic", "no_both"); "pretrain/realistic" -> ("realistic", "pretrain")."""
    first, _, second = experiment.partition("/")
    return (second, "pretrain") if first == "pretrain" else (first, second)


def failure_modes(results) -> pd.DataFrame:
    """How each agent's final val episodes end, over all its seeds (docs/grid.md §5): Success; the failures that
    reached the step limit (the cell's own `task.max_episode_steps`; the records do not say whether the last step was
    a STOP, so a STOP on the last allowed step counts here too) and those that stopped short (STOP away from the
    goal, earlier); the median distance to the goal a failure ended at (m); the share of steps that collided; the
    mean steps an episode took. In %, but for the metres and steps."""
    import yaml

    ev = load_evals(results)
    final = ev[ev["final"]]
    if final.empty:
        raise Missing(f"missing runs: no final eval ({GRID_HINT})")

    def order(exp):
        setting, kind = _setting_kind(exp)
        return (setting != "semi_idealized", FAILURE_ORDER.index(kind) if kind in FAILURE_ORDER else 99, exp)
    rows = []
    for exp in sorted(set(final["experiment"]), key=order):
        ends = []  # (success, steps, collisions, distance, the cell's step limit) per episode and seed
        cells = final[final["experiment"] == exp]
        for _, row in cells.iterrows():
            cfg = Path(results) / exp / f"seed{int(row['seed'])}" / "config.yaml"
            if not cfg.is_file():
                raise Missing(f"missing runs: {cfg} not found (the cell's resolved config; {GRID_HINT})")
            limit = yaml.safe_load(cfg.read_text())["task"]["max_episode_steps"]
            ends += [(r["success"], r["steps"], r["collisions"], r["distance_to_goal"], limit)
                     for r in records(results, row)]
        success, steps, collisions, distance, limit = np.array(ends, dtype=float).T
        failed = success == 0
        setting, kind = _setting_kind(exp)
        agent = "GPS+Compass agent (true sensor)" if kind == "pretrain" else \
            label(exp).removesuffix(f" ({setting.replace('_', '-')})")
        rows.append({"setting": setting, "agent": agent, "seeds": len(cells), "episodes": len(ends),
                     "success": round(100 * success.mean(), 1),
                     "reached the step limit": round(100 * np.mean(failed & (steps >= limit)), 1),
                     "stopped short": round(100 * np.mean(failed & (steps < limit)), 1),
                     "failures' median distance left (m)": round(float(np.median(distance[failed])), 2)
                     if failed.any() else float("nan"),
                     "steps that collided": round(100 * collisions.sum() / steps.sum(), 1),
                     "mean steps": round(float(steps.mean()), 1)})
    return pd.DataFrame(rows)


# ---------------------------------------------------------------------------------------------- the paper's tables
ROW_FRAMES = {("table2", "baseline"): 120_000_000}  # paper_numbers.yaml table2's note: Table 1's No Both, at 120M


def _paper_frames(name: str, table: dict, agent: str) -> str:
    """The budget the paper's value of a row was trained for, as the tables print it (120M)."""
    if "frames" not in table or agent == "gps_compass":
        return ""
    if agent in ("odometry_baseline", "odometry_clean_depth"):
        return "Datta et al.'s"  # the paper quotes that work's numbers (docs/odometry.md §6)
    return f"{ROW_FRAMES.get((name, agent), table['frames']) / 1e6:g}M"


def paper_table(name: str, results=None) -> pd.DataFrame:
    """One of the paper's Tables 1-4: a row per agent with the paper's value of each metric (%), and for Tables 1-3
    the kit's mean with its 95 % interval (%) from `results` (rows the kit has no run for say so), and the frames the
    paper's row was trained for; Tables 2-3 start with the kit's GPS+Compass agent evaluated with its true sensor
    (`TOP_ROW`), for which the paper has no values."""
    table = paper()["tables"][name]
    metrics = [m for m in ("success", "spl", "softspl", "distance_to_goal") if any(m in r for r in
                                                                                   table["rows"].values())]
    kit = TABLE_EXPERIMENTS.get(name, {}) if results is not None else {}
    ev = load_evals(results) if kit else None
    have = set(ev[ev["final"]]["experiment"]) if kit else set()  # a final eval, not only snapshots
    rows = []
    top = {"gps_compass": {}} if kit and name in TOP_ROW else {}  # the paper has no values for it
    kit = {"gps_compass": TOP_ROW[name], **kit} if top else kit
    paper_rows = dict(table["rows"])
    if kit:
        for after, (extra, experiment) in AFTER_ROW.get(name, {}).items():
            at = list(paper_rows).index(after) + 1
            paper_rows = dict([*list(paper_rows.items())[:at], (extra, paper_rows[after]),
                               *list(paper_rows.items())[at:]])
            kit = {**kit, extra: experiment}
    for agent, values in {**top, **paper_rows}.items():
        row = {"agent": NAMES.get(agent) or ROW_NAMES.get(agent, agent)}
        exp = kit.get(agent)
        est = {}
        if exp in have:
            est = {}
            for m in metrics:
                scores, _, keys = episode_matrix(results, exp, m)
                est[m] = interval(scores, scenes_of(keys))
            row["seeds"] = est[metrics[0]]["seeds"]
        for m in metrics:
            scale = 1.0 if m == "distance_to_goal" else 100.0
            if exp in have:
                e = est[m]
                lo, hi = cut(e, m)
                row[f"{m} (kit)"] = f"{scale * e['mean']:.1f} [{scale * lo:.1f}, {scale * hi:.1f}]" \
                    if scale == 100 else f"{e['mean']:.2f} [{lo:.2f}, {hi:.2f}]"
            elif kit:
                row[f"{m} (kit)"] = "no run" if exp is None else "missing"
            row[f"{m} (paper)"] = values.get(m)
        if "frames" in table:
            row["paper's frames"] = _paper_frames(name, table, agent)
            if kit:  # the kit's own budget beside it; an odometry row's is its GPS+Compass policy's (docs/odometry.md)
                final = ev[ev["final"] & (ev["experiment"] == exp)]["frames"] if exp in have else []
                row["kit's frames"] = f"{int(max(final)):,}" if len(final) else ""
        rows.append(row)
    return pd.DataFrame(rows)


def markdown(df: pd.DataFrame) -> str:
    """A DataFrame as a Markdown table (no extra dependency)."""
    cols = list(df.columns)

    def fmt(v):
        if isinstance(v, float):
            return "" if np.isnan(v) else f"{v:g}"
        return "" if v is None else str(v)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join(lines) + "\n"
