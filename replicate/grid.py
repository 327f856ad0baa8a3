"""`replicate ablate GRID.yaml`: a grid of experiments x seeds, each cell trained, then evaluated on the val split at
its policy snapshots (the val curves) and at its end, its compact results written under the grid's `results` folder.

A grid file (paper_configs/grids/) names the experiments, each a config file, and the seeds; a `pretrain` experiment
makes the frozen encoder other experiments name with `encoder:` (and its own eval is the GPS+Compass ceiling). A cell
is done when RESULTS/EXPERIMENT/seedS/done.json exists: a rerun skips it, resumes a cell whose run folder holds a
checkpoint, and starts the others. Cells run in their own processes (`--jobs N` side by side, or one SLURM job each
through submitit), so a failing cell is reported and the others go on. docs/grid.md describes the format and the
results folder; `replicate.analysis.results` reads it back.
"""

from __future__ import annotations

import csv
import gzip
import io
import json
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from replicate.config import _yaml_load, load_config, resolve_config_path
from replicate.errors import KitError
from replicate.io import atomic_write_bytes, atomic_write_json, atomic_write_text
from replicate.train import launch
from replicate.train.runs import SNAPSHOTS, read_log

KINDS = ("pretrain", "train")
DONE = "done.json"
TABLE = "evals.csv"  # the tidy table: a row per cell and evaluated checkpoint
TABLE_KEYS = ("experiment", "seed", "frames", "final", "split", "episodes", "success", "spl", "softspl",
              "distance_to_goal", "success_ci95", "spl_ci95", "softspl_ci95", "records")


@dataclass
class Experiment:
    name: str  # "semi_idealized/aux_ib": also its folder under run_root and results
    config: str
    kind: str = "train"
    encoder: str = ""  # the pretrain experiment whose encoder.pt (seed 0) this one freezes, or an encoder.pt file
    seeds: list[int] = field(default_factory=list)
    sets: list[str] = field(default_factory=list)


@dataclass
class Grid:
    path: Path
    run_root: Path
    results: Path
    experiments: dict[str, Experiment]
    seeds: list[int]
    sets: list[str]
    eval_episodes: int = 0  # the final eval: 0 = the whole split
    curve_episodes: int = 100  # each snapshot's eval: N episodes of the split, round-robin over its scenes
    root: Path = Path(".")  # what the grid file's relative paths are relative to (its cells load it with the same)
    trajectories: int = 10  # the final eval keeps the agent's path in the split's first N episodes (Fig. A8)
    extra: list[str] = field(default_factory=list)  # overrides from the command line (`ablate --track`), all cells

    def cells(self) -> list[tuple[str, int]]:
        """(experiment, seed): pretraining first (the others wait for their encoder), then seed by seed in file
        order, so a grid stopped part way holds every experiment's first seeds rather than one experiment's all."""
        pre = [(e.name, s) for e in self.experiments.values() if e.kind == "pretrain" for s in (e.seeds or self.seeds)]
        rest = [e for e in self.experiments.values() if e.kind != "pretrain"]
        seeds = sorted({s for e in rest for s in (e.seeds or self.seeds)})
        return pre + [(e.name, s) for s in seeds for e in rest if s in (e.seeds or self.seeds)]

    def run_dir(self, name: str, seed: int) -> Path:
        return self.run_root / name / f"seed{seed}"

    def result_dir(self, name: str, seed: int) -> Path:
        return self.results / name / f"seed{seed}"

    def encoder_of(self, name: str) -> Path | None:
        enc = self.experiments[name].encoder
        if not enc:
            return None
        return Path(enc) if enc.endswith(".pt") else self.result_dir(enc, 0) / "encoder.pt"

    def load(self, name: str, seed: int):
        """(config path, overrides, Config) of a cell."""
        exp = self.experiments[name]
        sets = list(self.sets) + list(exp.sets) + list(self.extra)
        if exp.encoder:
            sets.append(f"train.encoder_path={self.encoder_of(name)}")
        cfg = load_config(exp.config, sets)
        cfg.seed = seed
        return exp.config, sets, cfg


def _where(path, key) -> str:
    return f"{path}: {key}"


def load_grid(path, root: Path | None = None) -> Grid:
    """Read and check a grid file: every experiment's config loads and every `encoder:` names a pretrain experiment.
    Relative paths in it are relative to `root` (default: the current folder)."""
    path = resolve_config_path(path) or Path(path)
    if not path.is_file():
        raise KitError(f"grid file {path} not found (see paper_configs/grids/)")
    try:
        data = _yaml_load(path.read_text()) or {}
    except Exception as e:  # noqa: BLE001 - yaml's errors: one line
        raise KitError(f"{path}: not valid YAML ({str(e).splitlines()[0]})") from None
    known = {"run_root", "results", "seeds", "sets", "eval", "experiments"}
    if not isinstance(data, dict) or set(data) - known:
        raise KitError(f"{path}: unknown keys {sorted(set(data) - known) if isinstance(data, dict) else data!r} "
                       f"(known: {sorted(known)})")
    root = Path(root) if root else Path(".")
    seeds = data.get("seeds", [0])
    if not isinstance(seeds, list) or not seeds or not all(isinstance(s, int) and s >= 0 for s in seeds):
        raise KitError(f"{_where(path, 'seeds')} must be a non-empty list of integers >= 0, got {seeds!r}")
    ev = data.get("eval", {}) or {}
    if not isinstance(ev, dict) or set(ev) - {"episodes", "curve_episodes", "trajectories"} or not all(
            isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in ev.values()):
        raise KitError(f"{_where(path, 'eval')} takes episodes, curve_episodes and trajectories, integers >= 0, "
                       f"got {ev!r}")
    for key in ("run_root", "results"):
        if not isinstance(data.get(key, ""), str):
            raise KitError(f"{_where(path, key)} must be a folder name, got {data[key]!r}")
    if not isinstance(data.get("experiments") or {}, dict):
        raise KitError(f"{_where(path, 'experiments')} must be a mapping of NAME: {{config: ...}}")
    exps = {}
    for name, spec in (data.get("experiments") or {}).items():
        if not isinstance(spec, dict) or "config" not in spec or set(spec) - {"config", "kind", "encoder", "seeds",
                                                                               "sets"}:
            raise KitError(f"{_where(path, f'experiments.{name}')} must be a mapping with config (and kind, encoder, "
                           f"seeds, sets), got {spec!r}")
        ok = (isinstance(spec["config"], str) and isinstance(spec.get("kind", ""), str)
              and isinstance(spec.get("encoder", ""), str) and isinstance(spec.get("seeds", []), list)
              and all(isinstance(x, int) and not isinstance(x, bool) and x >= 0 for x in spec.get("seeds", []))
              and isinstance(spec.get("sets", []), list) and all(isinstance(x, str) for x in spec.get("sets", [])))
        if not ok:
            raise KitError(f"{_where(path, f'experiments.{name}')}: config, kind and encoder are strings, seeds a "
                           f"list of integers >= 0, sets a list of key=value strings; got {spec!r}")
        exp = Experiment(name=str(name), config=str(spec["config"]), kind=spec.get("kind", "train"),
                         encoder=spec.get("encoder", ""), seeds=list(spec.get("seeds", [])),
                         sets=list(spec.get("sets", [])))
        if exp.kind not in KINDS:
            raise KitError(f"{_where(path, f'experiments.{name}.kind')} must be one of {KINDS}, got {exp.kind!r}")
        cfg_path = resolve_config_path(exp.config) or resolve_config_path(root / exp.config)
        if cfg_path is None:
            raise KitError(f"{_where(path, f'experiments.{name}.config')}: file {exp.config} not found")
        exp.config = str(cfg_path)
        exps[exp.name] = exp
    if not exps:
        raise KitError(f"{path}: no experiments")
    for exp in exps.values():
        if exp.encoder.endswith(".pt"):
            exp.encoder = str(root / exp.encoder) if not Path(exp.encoder).is_absolute() else exp.encoder
        elif exp.encoder and (exp.encoder not in exps or exps[exp.encoder].kind != "pretrain"):
            raise KitError(f"{_where(path, f'experiments.{exp.name}.encoder')}: '{exp.encoder}' is neither a "
                           f"pretrain experiment of this grid nor an encoder.pt file")
        elif exp.encoder and 0 not in (exps[exp.encoder].seeds or seeds):
            raise KitError(f"{_where(path, f'experiments.{exp.name}.encoder')}: '{exp.encoder}' has no seed 0, "
                           f"whose encoder.pt the other experiments use")
    sets = data.get("sets", []) or []
    if not isinstance(sets, list) or not all(isinstance(s, str) for s in sets):
        raise KitError(f"{_where(path, 'sets')} must be a list of key=value strings, got {sets!r}")
    grid = Grid(path=path, run_root=root / data.get("run_root", "runs/grid"), results=root / data.get("results",
                "results/grid"), experiments=exps, seeds=seeds, sets=sets, root=root,
                eval_episodes=int(ev.get("episodes", 0)), curve_episodes=int(ev.get("curve_episodes", 100)),
                trajectories=int(ev.get("trajectories", 10)))
    for name, seed in grid.cells():  # every cell's config is valid before the first one starts
        try:
            grid.load(name, seed)
        except KitError as e:
            raise KitError(f"{_where(path, f'experiments.{name}')}: {e}") from None
    return grid


# ---------------------------------------------------------------------------------------------- one cell
def is_done(grid: Grid, name: str, seed: int) -> bool:
    return (grid.result_dir(name, seed) / DONE).is_file()


def _gz(data: bytes) -> bytes:
    buf = io.BytesIO()
    with gzip.GzipFile(fileobj=buf, mode="wb", mtime=0) as f:  # mtime 0: the same bytes for the same content
        f.write(data)
    return buf.getvalue()


def _frames_of(checkpoint: Path) -> int:
    import torch

    return int(torch.load(checkpoint, map_location="cpu", weights_only=True)["frames"])


def _checkpoints(run_dir: Path) -> list[tuple[int, Path, bool]]:
    """(frames, path, final) of every snapshot (its nominal frames, a multiple of train.snapshot_every) and of the
    final checkpoint.pt."""
    out = []
    for p in sorted((run_dir / SNAPSHOTS).glob("frames_*.pt")):
        out.append((int(p.stem.split("_")[1]), p, False))
    final = run_dir / "checkpoint.pt"
    frames = _frames_of(final)
    out = [o for o in out if o[0] < frames]  # a snapshot at the budget's end is the final checkpoint itself
    return out + [(frames, final, True)]


def run_cell(grid: Grid, name: str, seed: int, launcher: str = "local", log=print) -> dict:
    """Train (or resume) one cell, evaluate its snapshots and its end on the val split, write its results."""
    from replicate.train.evaluate import evaluate

    res = grid.result_dir(name, seed)
    if (res / DONE).is_file():
        return json.loads((res / DONE).read_text())
    exp = grid.experiments[name]
    config, sets, cfg = grid.load(name, seed)
    enc = grid.encoder_of(name)
    if enc is not None and not enc.is_file():
        raise KitError(f"cell {name} seed {seed}: its encoder {enc} is missing: run the grid's '{exp.encoder}' first")
    run_dir = grid.run_dir(name, seed)
    ckpt = run_dir / "checkpoint.pt"
    t0 = time.time()
    if not (ckpt.is_file() and _frames_of(ckpt) >= cfg.train.total_frames):  # the checkpoint, not the log: the
        # log's last line is written before the checkpoint of the same update
        log(f"{name} seed {seed}: {'resuming' if ckpt.is_file() else 'training'} in {run_dir}")
        if launcher == "torchrun" and cfg.train.workers > 1:
            _torchrun(exp.kind, config, sets, run_dir, cfg, ckpt.is_file(), seed)
        else:
            launch.train_here_or_in_workers(exp.kind, config, sets, run_dir, cfg, ckpt.is_file(), None, seed)
    train_s = time.time() - t0
    t1 = time.time()
    evals = res / "eval"
    for frames, path, final in _checkpoints(run_dir):
        out = evals / f"frames_{frames:010d}.json"
        if out.is_file():
            continue
        n = grid.eval_episodes if final else grid.curve_episodes
        log(f"{name} seed {seed}: eval at {frames:,} frames ({n or 'all'} val episodes)")
        tmp = run_dir / "eval_tmp"
        summary = evaluate(cfg, path, tmp, num_episodes=n, trace=grid.trajectories if final else 0)
        if final and grid.trajectories:
            _write_trajectories(res, summary.pop("trajectories"), frames)
        records = (tmp / f"eval_{summary['split']}_episodes.jsonl").read_bytes()
        atomic_write_bytes(evals / f"frames_{frames:010d}_episodes.jsonl.gz", _gz(records))
        summary.update(frames=frames, final=final, checkpoint=str(path.relative_to(run_dir)))
        atomic_write_json(out, summary)  # last: its presence says this eval is complete
    shutil.rmtree(run_dir / "eval_tmp", ignore_errors=True)
    eval_s = time.time() - t1
    for f in ("config.yaml", "meta.json"):
        if (run_dir / f).is_file():
            atomic_write_bytes(res / f, (run_dir / f).read_bytes())
    atomic_write_bytes(res / "log.jsonl.gz", _gz((run_dir / "log.jsonl").read_bytes()))
    if exp.kind == "pretrain":
        atomic_write_bytes(res / "encoder.pt", (run_dir / "encoder.pt").read_bytes())
    last = read_log(run_dir)[-1]
    final = json.loads(sorted(evals.glob("frames_*[0-9].json"))[-1].read_text())
    done = {"experiment": name, "seed": seed, "frames": last["frames"], "train_s": round(train_s, 1),
            "eval_s": round(eval_s, 1), "elapsed_train_s": round(last.get("elapsed_s", 0.0), 1),
            **{k: final[k]["mean"] for k in ("success", "spl", "softspl", "distance_to_goal")}}
    atomic_write_json(res / DONE, done)
    write_table(grid.results)
    return done


TRAJECTORIES = "trajectories.json.gz"


def _write_trajectories(res: Path, trajectories: list, frames: int) -> None:
    data = json.dumps({"frames": frames, "episodes": trajectories}).encode()
    atomic_write_bytes(res / TRAJECTORIES, _gz(data))


def _torchrun(command, config, sets, run_dir, cfg, resume, seed):
    """The cell's training as `torchrun --standalone --nproc_per_node train.workers` (a SLURM job's node)."""
    cmd = ["torchrun", "--standalone", f"--nproc_per_node={cfg.train.workers}", "-m", "replicate.cli", command,
           "--config", str(config), "--run-dir", str(run_dir), "--seed", str(seed)]
    for s in sets:
        cmd += ["--set", s]
    if resume:
        cmd.append("--resume")
    rc = subprocess.call(cmd)
    if rc != 0:
        raise KitError(f"torchrun {command} in {run_dir} exited with {rc}")


def write_table(results: Path) -> Path:
    """RESULTS/evals.csv from every eval summary under RESULTS (rewritten whole, atomically)."""
    rows = []
    for summ in sorted(Path(results).glob("**/eval/frames_*[0-9].json")):
        s = json.loads(summ.read_text())
        cell = summ.parent.parent
        rows.append({"experiment": str(cell.parent.relative_to(results)), "seed": int(cell.name[4:]),
                     "frames": s["frames"], "final": s["final"], "split": s["split"], "episodes": s["episodes"],
                     **{k: s[k]["mean"] for k in ("success", "spl", "softspl", "distance_to_goal")},
                     **{f"{k}_ci95": s[k]["ci95"] for k in ("success", "spl", "softspl")},
                     "records": str(summ.with_name(summ.stem + "_episodes.jsonl.gz").relative_to(results))})
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=TABLE_KEYS, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    out = Path(results) / TABLE
    if out.is_file() and out.read_text() == buf.getvalue():
        return out  # unchanged: a rerun of a finished grid writes nothing
    return atomic_write_text(out, buf.getvalue())


# ---------------------------------------------------------------------------------------------- the scheduler
def cell_command(grid: Grid, name: str, seed: int, launcher: str = "local") -> list[str]:
    return [sys.executable, "-m", "replicate.grid", str(grid.path), name, str(seed), "--root", str(grid.root),
            "--launcher", launcher, *[a for s in grid.extra for a in ("--set", s)]]


def _state_table(grid: Grid, states: dict, notes: dict):
    from rich.table import Table

    t = Table(title=f"grid {grid.path.name}: {sum(v == 'done' for v in states.values())}/{len(states)} done")
    for col in ("experiment", "seed", "state", "note"):
        t.add_column(col)
    for (name, seed), st in states.items():
        t.add_row(name, str(seed), st, notes.get((name, seed), ""))
    return t


def _cell_note(grid: Grid, name: str, seed: int) -> str:
    """The cell's latest frames (its run log) or its final Success, for the live table."""
    done = grid.result_dir(name, seed) / DONE
    if done.is_file():
        d = json.loads(done.read_text())
        return f"{d['frames']:,} frames, Success {d['success']:.3f}, SPL {d['spl']:.3f}"
    log = grid.run_dir(name, seed) / "log.jsonl"
    if log.is_file():
        lines = log.read_bytes().splitlines()
        try:
            return f"{json.loads(lines[-1])['frames']:,} frames" if lines else ""
        except (ValueError, KeyError):
            return ""
    return ""


def run_grid(grid: Grid, jobs: int = 1, backend: str = "local", console=None, poll_s: float = 2.0,
             slurm: dict | None = None, progress_s: float = 120.0) -> dict:
    """Run every cell not done yet, `jobs` at a time (local processes) or as SLURM jobs; returns {cell: state}.
    A failed cell is reported with the last line of its output; the cells that need its encoder are skipped."""
    from rich.console import Console
    from rich.live import Live

    console = console or Console(stderr=True)
    if jobs < 1:
        raise KitError(f"--jobs must be >= 1, got {jobs}")
    states = {c: ("done" if is_done(grid, *c) else "pending") for c in grid.cells()}
    notes = {c: _cell_note(grid, *c) for c in states}
    running: dict = {}
    live, printed = console.is_terminal, time.time()
    executor = _slurm_executor(grid, slurm or {}) if backend == "slurm" else None

    def say(cell, state, note=""):
        states[cell], notes[cell] = state, note or notes.get(cell, "")
        if not live:  # a line per change when the output is not a terminal
            console.print(f"[grid] {cell[0]} seed {cell[1]}: {state}{' - ' + note if note else ''}", markup=False,
                          highlight=False, soft_wrap=True)  # the note is plain text (paths, brackets), unwrapped

    def ready(cell):
        enc = grid.experiments[cell[0]].encoder
        if not enc:
            return "yes"
        if enc.endswith(".pt"):
            return "yes" if Path(enc).is_file() else "never"
        st = states[(enc, 0)] if (enc, 0) in states else ("done" if is_done(grid, enc, 0) else "missing")
        return "yes" if st == "done" else "never" if st in ("failed", "skipped", "missing") else "wait"

    with Live(_state_table(grid, states, notes), console=console, refresh_per_second=1, transient=False) \
            if live else _nothing() as view:
        while True:
            for cell in [c for c, st in states.items() if st == "pending"]:
                r = ready(cell)
                if r == "never":
                    say(cell, "skipped", f"its encoder {grid.encoder_of(cell[0])} is not there (its cell failed, or no such file)")
                elif r == "yes" and len(running) < (jobs if executor is None else len(states)):
                    running[cell] = _start(grid, cell, executor)
                    say(cell, "running")
            for cell, handle in list(running.items()):
                rc, why = _poll(handle)
                if rc is None:
                    notes[cell] = _cell_note(grid, *cell)
                    continue
                del running[cell]
                if rc == 0 and is_done(grid, *cell):
                    say(cell, "done", _cell_note(grid, *cell))
                else:
                    say(cell, "failed", why)
            if live:
                view.update(_state_table(grid, states, notes))
            elif running and time.time() - printed > progress_s:  # not a terminal: the frame counts now and then
                printed = time.time()
                for cell in running:
                    console.print(f"[grid] {cell[0]} seed {cell[1]}: running - {notes.get(cell) or 'starting'}",
                                  markup=False, highlight=False, soft_wrap=True)
            if not running and not any(st == "pending" for st in states.values()):
                break
            time.sleep(poll_s)
    if not live:
        console.print(_state_table(grid, states, notes))
    write_table(grid.results)
    return states


class _nothing:
    def __enter__(self):
        return None

    def __exit__(self, *a):
        return False


def _start(grid: Grid, cell, executor):
    name, seed = cell
    if executor is not None:
        return executor.submit(slurm_cell, str(grid.path.resolve()), str(Path.cwd()), name, seed,
                               str(grid.root.resolve()), list(grid.extra))
    out = grid.run_root / name / f"seed{seed}.out"
    out.parent.mkdir(parents=True, exist_ok=True)
    f = open(out, "ab")
    return subprocess.Popen(cell_command(grid, name, seed), stdout=f, stderr=subprocess.STDOUT), out, f


def _poll(handle):
    """(None, "") while running, else (exit code, the last line of its output or its error)."""
    if isinstance(handle, tuple):
        proc, out, f = handle
        rc = proc.poll()
        if rc is None:
            return None, ""
        f.close()
        lines = [ln for ln in out.read_text(errors="replace").splitlines() if ln.strip()]
        return rc, (lines[-1][:200] if lines else f"exit code {rc}") + f" (see {out})"
    if not handle.done():
        return None, ""
    try:
        handle.result()
        return 0, ""
    except Exception as e:  # noqa: BLE001 - a SLURM job's failure, reported and the grid goes on
        return 1, str(e).strip().splitlines()[-1][:200] if str(e).strip() else type(e).__name__


def _slurm_executor(grid: Grid, opts: dict):
    """A submitit executor: one SLURM job per cell (or submitit's local executor, cluster=local, for testing)."""
    try:
        import submitit
    except ImportError:
        raise KitError("--backend slurm needs submitit: pip install 'replicate[cluster]'") from None
    folder = grid.run_root / "slurm" / "%j"
    cluster = opts.pop("cluster", None)
    ex = submitit.AutoExecutor(folder=str(folder), cluster=cluster)
    ex.update_parameters(**opts)
    return ex


def main(argv=None) -> int:
    """`python -m replicate.grid GRID EXPERIMENT SEED`: one cell, in its own process (what `ablate` starts)."""
    import argparse

    p = argparse.ArgumentParser(prog="python -m replicate.grid")
    p.add_argument("grid")
    p.add_argument("experiment")
    p.add_argument("seed", type=int)
    p.add_argument("--root", default=".")
    p.add_argument("--launcher", default="local", choices=("local", "torchrun"))
    p.add_argument("--set", action="append", default=[], dest="sets")
    a = p.parse_args(argv)
    try:
        grid = load_grid(a.grid, Path(a.root))
        grid.extra = a.sets
        run_cell(grid, a.experiment, a.seed, a.launcher, log=lambda m: print(m, flush=True))
    except (KitError, launch.WorkersFailed) as e:
        print(f"error: {e}", file=sys.stderr, flush=True)
        return 2
    return 0


def slurm_cell(grid_path: str, cwd: str, name: str, seed: int, root: str | None = None, extra=()) -> dict:
    """A SLURM job's body (pickled by submitit): one cell, DD-PPO under torchrun on the job's node, in the folder
    `ablate` ran in (the configs' data paths are relative to it), the grid's paths relative to `root`."""
    os.chdir(cwd)
    grid = load_grid(grid_path, Path(root or cwd))
    grid.extra = list(extra)
    return run_cell(grid, name, seed, launcher="torchrun")


if __name__ == "__main__":
    sys.exit(main())
