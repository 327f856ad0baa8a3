"""`replicate report`: execute the notebooks (notebooks/*.ipynb) headless with nbclient on a results folder, then
write OUT/REPORT.md from what they wrote (the tables, the claims, the figures). docs/grid.md §5."""

from __future__ import annotations

import json
import subprocess
import time
from collections import Counter
from pathlib import Path

from replicate.errors import KitError
from replicate.io import atomic_write_text

NOTEBOOKS = ("tables", "figures", "claims")  # in this order: REPORT.md follows it
NOTEBOOK_DIR = Path(__file__).resolve().parents[1] / "notebooks"  # a clone's notebooks/


def parameters(results: Path, out: Path) -> str:
    return f"# parameters (set by replicate report)\nRESULTS = {str(results)!r}\nOUT = {str(out)!r}"


def run_notebook(path: Path, results, out, timeout: int = 1200, cwd: Path | None = None):
    """Execute one notebook with its parameters cell replaced, in `cwd` (default: this folder); the executed copy is
    returned, not saved."""
    import nbformat
    from nbclient import NotebookClient
    from nbclient.exceptions import CellExecutionError

    nb = nbformat.read(path, as_version=4)
    cells = [c for c in nb.cells if "parameters" in c.metadata.get("tags", [])]
    if not cells:
        raise KitError(f"{path}: no cell tagged 'parameters' (the report sets RESULTS and OUT there)")
    cells[0].source = parameters(results, out)
    # the kernel runs in the folder report was started from, so relative paths in the runs' configs (data/...)
    # mean what they meant in training
    client = NotebookClient(nb, timeout=timeout, kernel_name="python3",
                            resources={"metadata": {"path": str(cwd or Path.cwd())}})
    try:
        client.execute(stderr=subprocess.DEVNULL)  # the kernel's own warnings; cell errors come as messages
    except CellExecutionError as e:
        last = [ln for ln in str(e).splitlines() if ln.strip()][-1]
        raise KitError(f"{path.name}: a cell failed ({last[:300]})") from None
    return nb


def report(results, out, notebooks=NOTEBOOKS, notebook_dir: Path | None = None,
           log=print) -> Path:
    """Execute every notebook on RESULTS, writing figures and tables to OUT, then OUT/REPORT.md."""
    results, out = Path(results).resolve(), Path(out).resolve()
    nb_dir = Path(notebook_dir) if notebook_dir else NOTEBOOK_DIR
    if not (results / "evals.csv").is_file():
        raise KitError(f"{results}: no evals.csv, not a grid's results folder (make one with `replicate ablate "
                       f"paper_configs/grids/mini.yaml`, or pass --results results/mini)")
    missing = [n for n in notebooks if not (nb_dir / f"{n}.ipynb").is_file()]
    if missing:
        raise KitError(f"{nb_dir}: notebooks {missing} not found (replicate report runs from a clone of the kit)")
    out.mkdir(parents=True, exist_ok=True)
    for old in [*out.glob("*.png"), *out.glob("*.pdf"), *out.glob("tables/*"), out / "claims.md", out / "summary.md"]:
        if old.is_file():  # what an earlier report wrote: this one writes again all that its runs feed
            old.unlink()
    for n in notebooks:
        t0 = time.time()
        run_notebook(nb_dir / f"{n}.ipynb", results, out)
        log(f"report: {n}.ipynb executed in {time.time() - t0:.0f} s")
    return write_report(results, out)


CAPTIONS = {  # a figure's file name (its start) -> what it shows, as the paper numbers it (docs/grid.md §5)
    "fig3_": "Fig. 3: the semi-idealized ablation, val SPL / SoftSPL / Success against frames",
    "figA1_": "Fig. A1: the realistic ablation, val curves",
    "figA2_": "Fig. A2: AUX+IB with the pretrained vs the scratch encoder (semi-idealized)",
    "figA3_": "Fig. A3: the semi-idealized agents with DSR",
    "figA4_": "Fig. A4: AUX+IB vs No Info Bot with DSR, val SPL",
    "figA5_": "Fig. A5: Fig. A4 in the first half of training",
    "figA6_": "Fig. A6: the sum of the aux losses during training (AUX+IB vs No Info Bot, DSR)",
    "figA7_": "Fig. A7: Fig. A6 in the first quarter of training",
    "fig4_": "Fig. 4: the KL of the bottleneck during training, beta = 10 with DSR",
    "figA8_": "Fig. A8: one val episode from above, AUX+IB and No Both (agent blue, oracle path green, metres)",
    "figA9_": "Fig. A9: beta = 1 against beta = 10 (realistic, DSR)",
    "figA10_": "Fig. A10: beta decay against beta = 10 (realistic, DSR)",
    "fig_kl_core": "The bottleneck's KL per element during training: AUX+IB (beta = 10, no DSR) in both settings",
    "fig_odometry_drift": "The odometry baseline: distance between the VO estimate and the true position, by step",
    "fig_gradients_": "Where the gradient goes: each loss group's gradient norm before the clip, its share at the LSTM "
                      "and the clip factor, per Table-1 agent (docs/agent.md §14)",
}


def caption(stem: str) -> str:
    return next((c for k, c in CAPTIONS.items() if stem.startswith(k)), stem)


def scale(results: Path) -> str:
    """One line on the scale of the kit's runs, to read beside the paper's columns: frames, image size, step limit,
    val scenes and episodes (from the runs' own configs and eval records)."""
    import yaml

    from replicate.analysis import results as R

    try:
        ev = R.load_evals(results)
    except R.Missing:
        return ""
    agents = ev[ev["final"] & ~ev["experiment"].str.startswith("pretrain/")
                & ~ev["experiment"].str.endswith("odometry")]
    if agents.empty:
        return ""
    row = agents.iloc[0]
    cfg = yaml.safe_load((results / row["experiment"] / f"seed{int(row['seed'])}" / "config.yaml").read_text())
    keys = R.episode_matrix(results, row["experiment"], "success", ev)[2]
    frames = sorted({int(f) for f in agents["frames"]})
    return (f"Scale of the kit's runs: {' / '.join(f'{f:,}' for f in frames)} frames per agent, "
            f"{cfg['sim']['width']}x{cfg['sim']['height']} depth, {cfg['task']['max_episode_steps']}-step episodes, "
            f"{len(keys)} val episodes from {len(set(R.scenes_of(keys)))} val scenes; the paper: 120M-350M frames, "
            "640x360 depth, 500-step episodes on Gibson's val scenes (994 val episodes). The paper columns are its "
            "numbers.")


def grid_hours(results: Path, done: list[dict]) -> list[str]:
    """A line per grid file of the clone (paper_configs/grids/) that writes to RESULTS: how many of its cells are
    finished and their hours (from the cells' done.json records, `done`, in seconds), to hold against the grid's CPU
    budget (docs/grid.md §5, results/README.md). A cell of two grid files counts in both."""
    import yaml

    from replicate.analysis.results import ROOT
    from replicate.grid import GridFile, load_grid

    lines = []
    for f in sorted((ROOT / "paper_configs" / "grids").glob("*.yaml")):
        spec = yaml.safe_load(f.read_text()) or {}
        where = spec.get("results") or GridFile.results
        if not isinstance(where, str) or (ROOT / where).resolve() != Path(results).resolve():
            continue
        try:
            cells = set(load_grid(f, root=ROOT).cells())
        except KitError:  # a grid file this clone cannot load (a config it lacks): no line for it
            continue
        mine = [d for d in done if (d["experiment"], d["seed"]) in cells]
        lines.append(f"- `{f.relative_to(ROOT)}`: {len(mine)} of {len(cells)} cells finished, "
                     f"{sum(d['elapsed_train_s'] for d in mine) / 3600:.2f} h of training + "
                     f"{sum(d['eval_s'] for d in mine) / 3600:.2f} h of evaluation")
    return lines


def write_report(results: Path, out: Path) -> Path:
    """OUT/REPORT.md: where the runs come from, the tables, the claims, the figures."""
    metas = [json.loads(p.read_text()) for p in results.glob("**/meta.json")]
    commits = sorted({m.get("git_commit", "?")[:10] for m in metas})
    hashes = Counter(m["code_hash"][:8] for m in metas if "code_hash" in m)  # what the cells ran (docs/grid.md §9)
    from replicate.train.runs import git_commit

    head = git_commit()[:10]
    code = (", ".join(f"{c} (HEAD)" if c == head else c for c in commits) or "?") + \
        ("" if head in commits or head == "unknown" else f"; none of them is HEAD, {head}, where it was written") + \
        ("; code hash " + ", ".join(f"{h} in {n} of {len(metas)} cells" for h, n in hashes.most_common())
         if hashes else "; no code hash recorded")
    shown = results.relative_to(Path.cwd()) if results.is_relative_to(Path.cwd()) else results  # no machine path
    lines = ["# Report: the paper's tables, figures and claims from logged runs", "",
             f"Results: `{shown}` ({len(list(results.glob('**/done.json')))} finished cells; code "
             f"{code}). Written by `replicate report`; the notebooks in `notebooks/` hold the "
             "narrative, `replicate.analysis` the maths. Numbers in %, intervals 95 % (a t interval over seeds, val "
             "scenes and episodes, cut at the metric's range in Tables 1-3; docs/grid.md §4).", ""]
    titles = {"table1": "Table 1: ablation, semi-idealized", "table2": "Table 2: semi-idealized baselines",
              "table3": "Table 3: realistic baselines", "table4": "Table 4: leaderboard (the paper's values)",
              "paired": "Paired differences against No Both (percentage points)",
              "ratio": "The GPS+Compass ceiling and AUX+IB / No Both val Success",
              "failures": "How the agents' val episodes end (over all seeds)",
              "vo_errors": "The odometry baseline's visual odometry: per-step errors"}
    if (out / "summary.md").is_file():  # every verdict in one paragraph, before the tables (claims.summary)
        lines += ["## Summary", "", (out / "summary.md").read_text(), ""]
    lines += ["## Tables", "", scale(results), ""]
    for name, title in titles.items():
        p = out / "tables" / f"{name}.md"
        if p.is_file():
            lines += [f"### {title}", "", p.read_text(), ""]
    if (out / "claims.md").is_file():
        lines += ["## Claims", "", (out / "claims.md").read_text(), ""]
    mechanism = results.parent / "probes" / "mechanism.md"  # the probes beside the grid's results, if any
    if mechanism.is_file():
        lines += ["## What the probes say of the realistic reversal", "", mechanism.read_text(), ""]
    from replicate.analysis import results as R

    try:
        raw = R.done_records(results)  # read once: the table's minutes, and the hours from seconds, not minutes
        done = R.cells(results, raw)
        pct = done.assign(**{m: (100 * done[m]).round(1) for m in ("success", "spl", "softspl")})
        train_h, eval_h = (sum(d[k] for d in raw) / 3600 for k in ("elapsed_train_s", "eval_s"))
        lines += ["## The runs", "", f"{len(done)} finished cells, {train_h:.2f} h of training "
                  f"and {eval_h:.2f} h of evaluation in all (each cell's own wall-clock; "
                  "training across all its pieces when it was resumed; final val Success, SPL and SoftSPL in %):",
                  "", R.markdown(pct), ""]
        by_grid = grid_hours(results, raw)
        if by_grid:
            lines += ["By grid file (a cell of two grid files counts in both):", "", *by_grid, ""]
    except R.Missing:
        pass
    figs = sorted(out.glob("*.png"))
    lines += ["## Figures", "", "Val curves: the mean over seeds; the band is its 95 % interval over seeds, val "
              "scenes and episodes at each evaluated frame count, the interval the tables give (the last point is "
              "the final eval on the whole val split). Training-log curves (KL, aux losses, gradients): a moving "
              "average over updates, the band its 95 % t interval over the seeds (none for one seed).", ""]
    for p in figs:
        lines += [f"![{p.stem}]({p.name})", "", f"*{caption(p.stem)}*", ""]  # the caption once, under it
    return atomic_write_text(out / "REPORT.md", "\n".join(lines))
