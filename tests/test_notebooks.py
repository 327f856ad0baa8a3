"""The notebooks (docs/grid.md §5): stored without outputs, parameterised, and executed headless by `replicate report`
on the committed reference runs and on a tiny grid made here."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import nbformat
import pytest
from test_train import TINY

from replicate.analysis.claims import CLAIMS
from replicate.report import NOTEBOOK_DIR, NOTEBOOKS, report

REPO = Path(__file__).resolve().parents[1]
REFERENCE = REPO / "results" / "mini"


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebooks_are_stored_without_outputs_and_take_parameters(name):
    raw = json.loads((NOTEBOOK_DIR / f"{name}.ipynb").read_text())  # as stored: nbformat.read fills missing ids
    ids = [c.get("id") for c in raw["cells"]]
    assert all(ids) and len(set(ids)) == len(ids), f"{name}.ipynb: cells without a unique id (nbformat 4.5)"
    nb = nbformat.read(NOTEBOOK_DIR / f"{name}.ipynb", as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(not c.outputs and c.execution_count is None for c in code), f"{name}.ipynb holds outputs"
    tagged = [c for c in code if "parameters" in c.metadata.get("tags", [])]
    assert len(tagged) == 1 and "RESULTS =" in tagged[0].source and "OUT =" in tagged[0].source


@pytest.fixture(scope="module")
def tiny_results(tmp_path_factory):
    """A tiny grid: the semi-idealized pretraining, No Both and AUX+IB (2 seeds); every other experiment missing."""
    from replicate.config import load_config
    from replicate.grid import load_grid, run_cell, write_table
    from replicate.sim.scenes import write_scene_set
    from replicate.task.episodes import make_episodes

    root = tmp_path_factory.mktemp("nbgrid")
    mp = pytest.MonkeyPatch()
    mp.setenv("REPLICATE_CACHE", str(root / "cache"))
    mp.chdir(root)
    sets = [*TINY, "data.scenes_dir=data/scenes", "data.episodes_dir=data/episodes", "train.snapshot_every=32"]
    write_scene_set(root / "data" / "scenes", "mini", 3, 0)
    make_episodes(load_config(None, sets), root / "data" / "scenes", root / "data" / "episodes")
    lines = "\n".join(f"  - {s!r}" for s in sets)
    (root / "base.yaml").write_text("agent: {encoder: pretrained}\n")
    (root / "pre.yaml").write_text("agent: {encoder: scratch, use_ib: false, use_aux: false, no_aux_goal: raw}\n"
                                   "train: {goal_sensor: pointgoal_with_gps_compass}\n")
    (root / "no_both.yaml").write_text("inherit: base.yaml\nagent: {use_aux: false, use_ib: false}\n")
    (root / "grid.yaml").write_text(
        "run_root: runs\nresults: results\nseeds: [0, 1]\neval: {episodes: 0, curve_episodes: 2, trajectories: 2}\n"
        f"sets:\n{lines}\nexperiments:\n"
        "  pretrain/semi_idealized: {config: pre.yaml, kind: pretrain, seeds: [0]}\n"
        "  semi_idealized/no_both: {config: no_both.yaml, encoder: pretrain/semi_idealized}\n"
        "  semi_idealized/aux_ib: {config: base.yaml, encoder: pretrain/semi_idealized}\n")
    grid = load_grid("grid.yaml")
    for name, seed in grid.cells():  # in this process: what a cell writes, without a process per cell (test_grid.py
        run_cell(grid, name, seed, log=lambda m: None)  # runs them as `replicate ablate` does)
    write_table(grid.results)
    yield root / "results"
    mp.undo()


def check_report(out: Path):
    text = (out / "REPORT.md").read_text()
    assert "## Tables" in text and "## Claims" in text
    for name in ("table1", "table2", "table3", "table4", "failures"):
        assert (out / "tables" / f"{name}.md").is_file() and (out / "tables" / f"{name}.csv").is_file()
    assert "### How the agents' val episodes end" in text
    claims = (out / "claims.md").read_text()
    assert all(c["claim"] in claims for c in CLAIMS)
    return text, claims


def test_report_on_tiny_runs_writes_what_the_runs_feed_and_names_what_is_missing(tiny_results, tmp_path):
    out = tmp_path / "report"
    report(tiny_results, out, log=lambda m: None)
    text, claims = check_report(out)
    assert (out / "figA8_trajectories.png").is_file() and (out / "figA8_trajectories.pdf").is_file()
    assert not (out / "fig3_ablation_semi_idealized.png").exists()  # No Info Bot and No AUX were not run
    assert "missing runs: realistic/aux_ib" in claims and "over 2 seed(s)" in claims
    metas = [json.loads(p.read_text()) for p in tiny_results.glob("**/meta.json")]  # 5 cells, one code
    assert len(metas) == 5 and f"; code hash {metas[0]['code_hash'][:8]} in 5 of 5 cells)" in text.splitlines()[2]
    table1 = (out / "tables" / "table1.md").read_text()
    assert "| No Info Bot |  | missing |" in table1 and "| AUX+IB | 2 |" in table1


def test_report_on_the_committed_reference_runs(tmp_path, monkeypatch):
    """The report on the shipped results/mini: the GPS+Compass top rows from its pretrain cells, and a claim is
    "missing" only where one of the runs it names has no final eval in the folder (a grid part way through says
    which cells it lacks, and every cell it has feeds its claim)."""
    import pandas as pd

    assert (REFERENCE / "evals.csv").is_file(), "the reference runs (results/mini) are part of the kit"
    out = tmp_path / "report"
    results = tmp_path / "mini"
    shutil.copytree(REFERENCE, results)  # the report reads only, but keep the clone's files out of its reach
    monkeypatch.chdir(tmp_path)
    report(results, out, log=lambda m: None)
    text, claims = check_report(out)
    assert "Results: `mini` (" in text  # relative to where it ran: a committed REPORT.md names no machine's path
    assert "| GPS+Compass agent (true sensor) | 1 |" in (out / "tables" / "table2.md").read_text()  # the top row
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mini", "report"]  # no data/scenes/... where it ran
    # the reader's aids: the runs' scale beside the paper's, the bands' meaning, each figure inline with its caption
    scale = re.search(r"Scale of the kit's runs: (.*) frames per agent, 64x64 depth, 100-step episodes, "
                      r"504 val episodes from 6 val scenes; the paper: 120M-350M frames", text)
    assert scale and scale[1] == " / ".join(f"{f:,}" for f in sorted(
        {int(r["frames"]) for r in pd.read_csv(results / "evals.csv").to_dict("records")
         if r["final"] and not r["experiment"].startswith("pretrain/") and not r["experiment"].endswith("odometry")}))
    assert "the band is its 95 % interval over seeds, val scenes and episodes" in text
    lines = text.splitlines()
    figures = [i for i, ln in enumerate(lines) if ln.startswith("![")]
    assert figures and all(lines[i + 2].startswith("*") and lines[i + 2].endswith("*") for i in figures)
    alt = [lines[i][2:lines[i].index("]")] for i in figures]  # the alt text is the file's name, not the caption
    assert all(a not in lines[i + 2] and a == lines[i].split("(")[1][:-5] for a, i in zip(alt, figures))
    head = re.search(r"finished cells; code ([^)]*)\)", text)[1]  # HEAD named, or said to be none of them
    assert "(HEAD" in head or "none of them is HEAD" in head, head
    runs = text.split("## The runs")[1]
    assert "in %" in runs.split("\n\n")[1] and "| pretrain/semi_idealized | 0 | 1228800 | 63.2 | 3.1 | 95.4 |" in runs
    ev = pd.read_csv(results / "evals.csv")
    have = set(ev[ev["final"]]["experiment"])
    missing = [ln for ln in claims.splitlines() if ln.startswith("- **") and ": missing**" in ln]
    for line in missing:
        named = set(re.findall(r"(?:semi_idealized|realistic)/[a-z0-9_]+", line))
        assert named and not named <= have, line  # some run it names is absent
    if {"semi_idealized/aux_ib", "semi_idealized/no_both"} <= have:
        assert "semi-idealized: missing" not in claims.split("### The auxiliary losses")[0]


def test_demo_reproduces_the_reference_cells_at_the_same_frames(tiny_results, tmp_path, capsys, monkeypatch):
    """The demo's live pair, same configs, seed and encoder as two reference cells (one CPU process each), stopped
    by the demo's rule at half their budget, the last snapshot that fits (DEMO_FPS set so that 48 frames do): its
    val numbers equal the reference's snapshot there, so the stopped run is the reference's prefix; the cells' own
    processes got the stop and the stop's folders; the reference's headline verdict is printed beside."""
    from rich.console import Console

    from replicate import experiments as X
    from replicate.experiments import demo

    monkeypatch.setattr(X, "DEMO_FPS", 48 * 2 / 60 / (X.DEMO_MINUTES - X.DEMO_OVERHEAD_MIN))

    root = tiny_results.parent
    sets = (root / "grid.yaml").read_text().split("experiments:")[0].split("sets:")[1]
    (root / "demo.yaml").write_text(
        "run_root: demo_runs\nresults: demo_runs/results\nseeds: [0]\n"
        "eval: {episodes: 2, curve_episodes: 2, trajectories: 0}\n"
        f"sets:{sets}experiments:\n"
        "  semi_idealized/aux_ib: {config: base.yaml, encoder: results/pretrain/semi_idealized/seed0/encoder.pt}\n"
        "  semi_idealized/no_both: {config: no_both.yaml, encoder: results/pretrain/semi_idealized/seed0/encoder.pt}\n")
    out = demo(Console(file=open(tmp_path / "demo.log", "w")), reference=tiny_results,  # a log file: 80 columns
               grid_file=root / "demo.yaml", report_out=tmp_path / "report")
    assert (tmp_path / "report" / "REPORT.md").is_file()
    assert [r["frames"] for r in out["rows"]] == ["32", "32"]  # stopped at the reference's snapshot, per agent
    for exp in ("semi_idealized/aux_ib", "semi_idealized/no_both"):  # the stop's folders, the stop in the config
        assert (root / "demo_runs" / "stop_32" / "results" / exp / "seed0" / "done.json").is_file()
        assert "stop_frames: 32" in (root / "demo_runs" / "stop_32" / exp / "seed0" / "config.yaml").read_text()
    for r in out["rows"]:
        for m in ("success", "spl", "softspl"):
            assert r[f"{m} (yours)"] == r[f"{m} (reference)"], r
    log = (tmp_path / "demo.log").read_text()
    assert "[1/4]" in log and "[3/4]" in log and "your run vs the reference" in log
    claims = (tmp_path / "report" / "claims.md").read_text().splitlines()  # the headline: claim 1, semi-idealized
    at = next(i for i, ln in enumerate(claims) if ln.startswith("- **semi-idealized"))
    assert out["headline"].splitlines() == [f"  {CLAIMS[0]['claim']}: {claims[at][2:].replace('**', '')}",
                                            f"    {claims[at + 1].strip()[2:]}"]
    assert "the reference's headline verdict" in log and out["headline"].splitlines()[1] in log
    gap = next(ln for ln in log.splitlines() if ln.startswith("AUX+IB − No Both val Success at 32 frames"))
    assert "your seed-0 pair" in gap and "the reference's 2 seeds" in gap  # the live pair beside the reference's
    assert "One seed's interval holds only the spread of val scenes and episodes" in log
    header = [line for line in log.splitlines() if line.startswith("| agent")]
    assert len(header) == 1 and header[0].rstrip().endswith("softspl (reference) |"), header  # a row is one line


def test_the_demo_stops_where_the_references_interval_first_excludes_0_if_that_fits(tmp_path, monkeypatch):
    """demo_stop on hand-made reference cells, 2 seeds x 4 episodes: at 100 frames A = B, at 200 A solves every
    episode and B none in each seed (the interval is [+100, +100]), at 300 A - B = +75. The rule stops at 200;
    when only 100 frames fit the demo's minutes it stops there and still names 200 as where the reference
    separates."""
    from test_analysis import scores, write_cell

    from replicate import experiments as X
    from replicate.grid import write_table

    for seed in (0, 1):
        for frames, a, b in ((100, [1, 0, 0, 0], [1, 0, 0, 0]), (200, [1, 1, 1, 1], [0, 0, 0, 0]),
                             (300, [1, 1, 1, 1], [0, 1, 0, 0])):
            write_cell(tmp_path, "semi_idealized/aux_ib", seed, frames, scores(a), final=frames == 300)
            write_cell(tmp_path, "semi_idealized/no_both", seed, frames, scores(b), final=frames == 300)
    write_table(tmp_path)
    frames, first, intervals = X.separation(tmp_path)
    assert (frames, first) == ([100, 200, 300], 200)
    assert intervals[100]["diff"] == 0.0 and intervals[200]["lo"] == 1.0 and intervals[300]["diff"] == 0.75
    assert X.demo_stop(frames, first) == 200
    monkeypatch.setattr(X, "DEMO_FPS", 150 * 2 / 60 / (X.DEMO_MINUTES - X.DEMO_OVERHEAD_MIN))  # 150 frames fit
    assert X.demo_stop(frames, first) == 100  # and separation still names 200 as where the reference separates


def test_notebooks_opened_in_jupyter_read_the_reference_runs_from_the_clone_root(tmp_path):
    """Jupyter runs a notebook in notebooks/; the default RESULTS = "results/mini" then means the
    clone's results/mini (every claim and row was "missing" before), and nothing lands in notebooks/."""
    from replicate.report import run_notebook

    before = sorted(p.name for p in NOTEBOOK_DIR.rglob("*"))
    for name in NOTEBOOKS:
        run_notebook(NOTEBOOK_DIR / f"{name}.ipynb", "results/mini", tmp_path, cwd=NOTEBOOK_DIR)
    assert (tmp_path / "claims.md").is_file() and (tmp_path / "tables" / "table1.md").is_file()
    # the clone's pretrain cells feed Table 2's top row: "missing" there when the path resolved elsewhere
    assert "| GPS+Compass agent (true sensor) | 1 |" in (tmp_path / "tables" / "table2.md").read_text()
    assert sorted(p.name for p in NOTEBOOK_DIR.rglob("*")) == before


def test_the_runs_section_counts_each_grid_files_cells_and_hours(tmp_path):
    """On the committed runs: a line per grid file writing to results/mini, its finished cells out of the cells its
    experiments' seeds make (counted here from the YAML) and their hours (summed here from the done.json files)."""

    import yaml

    from replicate.analysis import results as R
    from replicate.report import grid_hours

    done = [json.loads(p.read_text()) for p in REFERENCE.glob("**/done.json")]
    lines = grid_hours(REFERENCE, done)
    assert len(lines) == 2, lines  # mini.yaml and mini_core.yaml; the demo and paper grids write elsewhere
    for name, line in zip(("mini.yaml", "mini_core.yaml"), lines):
        spec = yaml.safe_load((R.ROOT / "paper_configs" / "grids" / name).read_text())
        cells = {(e, s) for e, x in spec["experiments"].items() for s in x.get("seeds", spec["seeds"])}
        mine = [d for d in done if (d["experiment"], d["seed"]) in cells]
        m = re.fullmatch(rf"- `paper_configs/grids/{name}`: (\d+) of (\d+) cells finished, ([\d.]+) h of training "
                         r"\+ ([\d.]+) h of evaluation", line)
        assert m and (int(m[1]), int(m[2])) == (len(mine), len(cells)), line
        assert float(m[3]) == pytest.approx(sum(d["elapsed_train_s"] for d in mine) / 3600, abs=0.005)
        assert float(m[4]) == pytest.approx(sum(d["eval_s"] for d in mine) / 3600, abs=0.005)
    from replicate.report import write_report  # the line "in all" above them sums the same seconds

    text = write_report(REFERENCE, tmp_path).read_text()
    m = re.search(r"(\d+) finished cells, ([\d.]+) h of training and ([\d.]+) h of evaluation in all", text)
    assert m and int(m[1]) == len(done)
    assert float(m[2]) == pytest.approx(sum(d["elapsed_train_s"] for d in done) / 3600, abs=0.005)
    assert float(m[3]) == pytest.approx(sum(d["eval_s"] for d in done) / 3600, abs=0.005)
    probes = (REFERENCE.parent / "probes" / "mechanism.md").read_text()  # after the claims, before the runs
    assert text.index("## What the probes say of the realistic reversal\n\n" + probes) < text.index("## The runs")


def _minus(text: str) -> str:
    return text.replace("\u2212", "-")


def test_the_readmes_verdict_table_says_what_the_reference_report_says():
    """README's verdict table, row by row in the claims' order and column by column (semi-idealized, realistic):
    each cell begins with the verdict and size of that claim and setting in the reference report's claims.md
    (figures/ of the reference runs), a blank cell where the claim is not made in that setting; each interval a cell
    quotes is one of that claim's lines."""
    claims = (REPO / "figures" / REFERENCE.name / "claims.md").read_text()
    report = []  # per claim: {setting: "verdict, at X % of the paper's scaled effect (...)"}
    for section in re.split(r"^### ", claims, flags=re.M)[1:]:
        lines = re.findall(r"^- \*\*(semi-idealized|realistic): ([^*]+)\*\*((?:, at -?\d+ % of the paper's scaled "
                           r"effect \(the paper's size [a-z ]+\))?)", section, flags=re.M)
        report.append(({setting: verdict + size for setting, verdict, size in lines}, section))
    readme = (REPO / "README.md").read_text()
    table = readme[readme.index("| claim | semi-idealized | realistic |"):].split("\n\n")[0].splitlines()[2:]
    rows = [[c.strip() for c in row.strip("|").split("|")] for row in table]
    assert len(rows) == len(report) == len(CLAIMS), (len(rows), len(report))
    for (name, semi, real), (said, section) in zip(rows, report):
        for setting, cell in (("semi-idealized", semi), ("realistic", real)):
            if setting not in said:
                assert cell == "", f"README, {name}, {setting}: the report makes no such claim"
            else:
                assert re.match(re.escape(said[setting]) + r"($|[:;,] )", _minus(cell)), \
                    f"README, {name}, {setting}: {cell!r} against the report's {said[setting]!r}"
                for interval in re.findall(r"[-+]\d+\.\d \[[-+]\d+\.\d, [-+]\d+\.\d\]", _minus(cell)):
                    assert interval in section, f"README, {name}, {setting}: {interval} is not in the report's lines"
