"""`replicate ablate GRID.yaml`: a grid of experiments x seeds, each cell trained, then evaluated on the val split at
its policy snapshots (the val curves) and at its end, its compact results written under the grid's `results` folder.

A grid file (paper_configs/grids/) names the experiments, each a config file, and the seeds; a `pretrain` experiment
makes the frozen encoder other experiments name with `encoder:` (and its own eval is the GPS+Compass ceiling); an
`odometry` experiment drives the GPS+Compass agent of the pretrain experiment it names with `encoder:` on a
visual-odometry estimate (collect, train the VO model, evaluate: the odometry baseline, docs/odometry.md §6). A cell
is done when RESULTS/EXPERIMENT/seedS/done.json exists: a rerun skips it, resumes a cell whose run folder holds a
checkpoint, and starts the others. Cells run in their own processes (`--jobs N` side by side, or one SLURM job each
through submitit), so a failing cell is reported and the others go on. docs/grid.md describes the format and the
results folder; `replicate.analysis.results` reads it back.
"""

from __future__ import annotations

import contextlib
import csv
import gzip
import io
import json
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field, fields
from pathlib import Path

import yaml

from replicate.analysis import logs
from replicate.config import dump_config, from_dict, load_config, resolve_config_path
from replicate.errors import KitError
from replicate.io import atomic_write_bytes, atomic_write_json, atomic_write_text
from replicate.train import launch
from replicate.train.progress import PROGRESS_S, progress_text
from replicate.train.runs import SNAPSHOTS, RunLock, check_no_live_writer, read_log

KINDS = ("pretrain", "train", "odometry")
POLICY = "policy.pt"  # a pretrain cell's GPS+Compass agent (weights and config only): what its odometry cells drive
DONE = "done.json"
TABLE = "evals.csv"  # the tidy table: a row per cell and evaluated checkpoint
TABLE_KEYS = ("experiment", "seed", "frames", "final", "split", "episodes", "success", "spl", "softspl",
              "distance_to_goal", "success_half95", "spl_half95", "softspl_half95", "records")


@dataclass
class Experiment:
    name: str  # "semi_idealized/aux_ib": also its folder under run_root and results
    config: str
    kind: str = "train"
    encoder: str = ""  # the pretrain experiment whose encoder.pt (seed 0) this one freezes, or an encoder.pt file;
    # for kind odometry: the pretrain experiment whose policy.pt (seed 0) it drives, or such a file
    seeds: list[int] = field(default_factory=list)
    sets: list[str] = field(default_factory=list)
    keep_snapshots: list[int] = field(default_factory=list)  # seed 0's snapshots (frames) kept for the probes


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
        exp = self.experiments[name]
        if not exp.encoder:
            return None
        what = POLICY if exp.kind == "odometry" else "encoder.pt"
        return Path(exp.encoder) if exp.encoder.endswith(".pt") else self.result_dir(exp.encoder, 0) / what

    def load(self, name: str, seed: int):
        """(config path, overrides, Config) of a cell."""
        exp = self.experiments[name]
        sets = list(self.sets) + list(exp.sets) + list(self.extra)
        if exp.kind == "odometry":  # the cell's own VO model replaces the sensor at eval
            sets.append(f"eval.odometry={self.run_dir(name, seed) / 'vo.pt'}")
        elif exp.encoder:
            sets.append(f"train.encoder_path={self.encoder_of(name)}")
        cfg = load_config(exp.config, sets)
        cfg.seed = seed
        return exp.config, sets, cfg

    def only(self, names) -> None:
        """Keep these experiments' cells, the others untouched (`ablate --only`, docs/grid.md §2). A kept cell whose
        encoder's cell is left out waits for nothing: it runs if that encoder is done, else it is skipped."""
        for n in names:
            if n not in self.experiments:
                raise KitError(f"--only {n}: no such experiment in {self.path}; its experiments: "
                               f"{', '.join(self.experiments)}")
        self.experiments = {n: e for n, e in self.experiments.items() if n in names}


def _where(path, key) -> str:
    return f"{path}: {key}"


@dataclass
class ExperimentSpec:
    """One experiment of a grid file (docs/grid.md §1)."""
    config: str = ""  # its config file (paper_configs/...)
    kind: str = "train"  # train | pretrain (an encoder the others freeze) | odometry (docs/odometry.md §6)
    encoder: str = ""  # a pretrain experiment of the grid, or a .pt file
    seeds: list[int] = field(default_factory=list)  # the grid's seeds when empty
    sets: list[str] = field(default_factory=list)  # its own overrides, after the grid's
    keep_snapshots: list[int] = field(default_factory=list)  # frames: seed 0's snapshots kept in its results, compact
    # (results/probes/README.md §8), for the probes to read

    def __post_init__(self):
        if self.kind not in KINDS:
            raise KitError(f"kind must be one of {KINDS}, got {self.kind!r}")
        if any(s < 0 for s in self.seeds):
            raise KitError(f"seeds must be integers >= 0, got {self.seeds!r}")


@dataclass
class EvalSpec:
    episodes: int = 0  # the final eval: 0 = the whole split
    curve_episodes: int = 100  # each snapshot's eval, round-robin over the split's scenes
    trajectories: int = 10  # the final eval keeps the agent's path in the split's first N episodes

    def __post_init__(self):
        if min(self.episodes, self.curve_episodes, self.trajectories) < 0:
            raise KitError(f"episodes, curve_episodes and trajectories must be >= 0, got {self!r}")


@dataclass
class GridFile:
    """A grid file as written (docs/grid.md §1), typed: read with config.from_dict like every config."""
    run_root: str = "runs/grid"
    results: str = "results/grid"
    seeds: list[int] = field(default_factory=lambda: [0])
    sets: list[str] = field(default_factory=list)  # overrides for every cell
    eval: EvalSpec = field(default_factory=EvalSpec)
    experiments: dict[str, dict] = field(default_factory=dict)  # NAME: an ExperimentSpec's fields

    def __post_init__(self):
        if not self.seeds or any(s < 0 for s in self.seeds):
            raise KitError(f"seeds must be a non-empty list of integers >= 0, got {self.seeds!r}")


def load_grid(path, root: Path | None = None) -> Grid:
    """Read and check a grid file: every experiment's config loads and every `encoder:` names a pretrain experiment.
    Relative paths in it are relative to `root` (default: the current folder)."""
    path = resolve_config_path(path) or Path(path)
    if not path.is_file():
        raise KitError(f"grid file {path} not found (see paper_configs/grids/)")
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as e:
        raise KitError(f"{path}: not valid YAML ({str(e).splitlines()[0]})") from None
    if not isinstance(data, dict):
        raise KitError(f"{path}: a grid file is a mapping of {[f.name for f in fields(GridFile)]}, got {data!r}")
    data = {k: v for k, v in data.items() if v is not None}  # an empty section (`eval:`) is its defaults
    try:
        spec = from_dict(GridFile, data)
    except KitError as e:
        raise KitError(f"{path}: {e}") from None
    root = Path(root) if root else Path(".")
    exps = {}
    for name, e in spec.experiments.items():
        where = _where(path, f"experiments.{name}")
        if not isinstance(e, dict):
            raise KitError(f"{where} must be a mapping with config (and kind, encoder, seeds, sets), got {e!r}")
        try:
            e = from_dict(ExperimentSpec, e, f"experiments.{name}")
        except KitError as err:
            raise KitError(f"{path}: {err}") from None
        if not e.config:
            raise KitError(f"{where}: needs config: (its config file)")
        cfg_path = resolve_config_path(e.config) or resolve_config_path(root / e.config)
        if cfg_path is None:
            raise KitError(f"{_where(path, f'experiments.{name}.config')}: file {e.config} not found")
        if e.keep_snapshots and e.kind != "train":
            raise KitError(f"{_where(path, f'experiments.{name}.keep_snapshots')}: only an agent (kind train) with "
                           f"a frozen encoder keeps snapshots for the probes")
        exps[name] = Experiment(name=str(name), config=str(cfg_path), kind=e.kind, encoder=e.encoder,
                                seeds=list(e.seeds), sets=list(e.sets), keep_snapshots=list(e.keep_snapshots))
    seeds, sets, ev = spec.seeds, spec.sets, spec.eval
    if not exps:
        raise KitError(f"{path}: no experiments")
    for exp in exps.values():
        if exp.kind == "odometry" and not exp.encoder:
            raise KitError(f"{_where(path, f'experiments.{exp.name}.encoder')}: an odometry experiment names the "
                           f"pretrain experiment whose GPS+Compass agent it drives (or that agent's policy.pt)")
        if exp.encoder.endswith(".pt"):
            exp.encoder = str(root / exp.encoder) if not Path(exp.encoder).is_absolute() else exp.encoder
            if not Path(exp.encoder).is_file():
                raise KitError(f"{_where(path, f'experiments.{exp.name}.encoder')}: file {exp.encoder} not found "
                               f"(name a pretrain experiment of the grid, or an existing .pt file)")
        elif exp.encoder and (exp.encoder not in exps or exps[exp.encoder].kind != "pretrain"):
            raise KitError(f"{_where(path, f'experiments.{exp.name}.encoder')}: '{exp.encoder}' is neither a "
                           f"pretrain experiment of this grid nor an encoder.pt file")
        elif exp.encoder and 0 not in (exps[exp.encoder].seeds or seeds):
            raise KitError(f"{_where(path, f'experiments.{exp.name}.encoder')}: '{exp.encoder}' has no seed 0, "
                           f"whose encoder.pt the other experiments use")
    grid = Grid(path=path, run_root=root / spec.run_root, results=root / spec.results, experiments=exps,
                seeds=seeds, sets=sets, root=root, eval_episodes=ev.episodes, curve_episodes=ev.curve_episodes,
                trajectories=ev.trajectories)
    for name, seed in grid.cells():  # every cell's config is valid before the first one starts
        try:
            grid.load(name, seed)
        except KitError as e:
            raise KitError(f"{_where(path, f'experiments.{name}')}: {e}") from None
    for exp in exps.values():  # kept snapshots (results/probes/README.md §8): checked before hours are spent
        if exp.keep_snapshots:
            _check_keep(grid, exp, _where(path, f"experiments.{exp.name}.keep_snapshots"))
    return grid


def _check_keep(grid: Grid, exp: Experiment, where: str) -> None:
    if 0 not in (exp.seeds or grid.seeds):
        raise KitError(f"{where}: the experiment has no seed 0, whose snapshots are the ones kept")
    cfg = grid.load(exp.name, 0)[2]
    train = cfg.train
    if cfg.agent.encoder == "scratch":
        raise KitError(f"{where}: only an agent with a frozen encoder keeps snapshots (this one trains its own)")
    bad = [f for f in exp.keep_snapshots if not train.snapshot_every or f % train.snapshot_every
           or not 0 < f <= train.total_frames]
    if bad:
        raise KitError(f"{where}: {bad[0]:,} is not a snapshot of the run (multiples of train.snapshot_every="
                       f"{train.snapshot_every:,} up to train.total_frames={train.total_frames:,})")


# ---------------------------------------------------------------------------------------------- one cell
def is_done(grid: Grid, name: str, seed: int) -> bool:
    return (grid.result_dir(name, seed) / DONE).is_file()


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


CELL_REMEDY = ("let the grid that runs it finish, or stop that grid (its cells resume from their checkpoints when it "
               "starts again)")


def run_cell(grid: Grid, name: str, seed: int, launcher: str = "local", log=print) -> dict:
    """Train (or resume) one cell, evaluate its snapshots and its end on the val split, write its results."""
    res = grid.result_dir(name, seed)
    if (res / DONE).is_file():
        return json.loads((res / DONE).read_text())
    check_no_live_writer(grid.run_dir(name, seed), CELL_REMEDY)  # before anything is written for the cell
    exp = grid.experiments[name]
    config, sets, cfg = grid.load(name, seed)
    enc = grid.encoder_of(name)
    if enc is not None and not enc.is_file() and exp.kind == "odometry" and (enc.parent / DONE).is_file():
        # a pretrain cell finished by a kit before policy.pt: made from its run folder's checkpoint when that is here
        ckpt = grid.run_dir(exp.encoder, 0) / "checkpoint.pt"
        if not ckpt.is_file():
            raise KitError(f"cell {name} seed {seed}: the finished cell {enc.parent} has no {POLICY} (it predates the "
                           f"odometry baseline) and its run folder {ckpt.parent} has no checkpoint.pt to make it "
                           f"from: this grid's odometry cells need a pretraining made by this kit")
        atomic_write_bytes(enc, _policy_only(ckpt))
    if enc is not None and not enc.is_file():
        raise KitError(f"cell {name} seed {seed}: its {'agent' if exp.kind == 'odometry' else 'encoder'} {enc} is "
                       f"missing: run the grid's '{exp.encoder}' first")
    if exp.kind == "odometry":
        return _run_odometry_cell(grid, name, seed, cfg, enc, log)
    run_dir = grid.run_dir(name, seed)
    ckpt = run_dir / "checkpoint.pt"
    t0 = time.time()
    if not (ckpt.is_file() and _frames_of(ckpt) >= cfg.train.end_frames()):  # the checkpoint, not the log: the
        # log's last line is written before the checkpoint of the same update
        log(f"{name} seed {seed}: {'resuming' if ckpt.is_file() else 'training'} in {run_dir}")
        try:
            if launcher == "torchrun" and cfg.train.workers > 1:
                _torchrun(exp.kind, config, sets, run_dir, cfg, ckpt.is_file(), seed)
            else:
                launch.train_here_or_in_workers(exp.kind, config, sets, run_dir, cfg, ckpt.is_file(), None, seed)
        except (launch.WorkersFailed, KitError) as e:  # a worker that fails after the last checkpoint (docs/ddppo.md
            # "Ending a run")
            if not (ckpt.is_file() and _frames_of(ckpt) >= cfg.train.end_frames()):
                raise  # the run is not complete: the cell fails (a rerun resumes it)
            log(f"{name} seed {seed}: {e} after the final checkpoint; the run is complete, going on to its evals")
    train_s = time.time() - t0
    lock = RunLock.acquire(run_dir, CELL_REMEDY)  # noqa: F841 (held to the return) the evals and results have one
    # writer too; not taken before training, whose own processes take it
    t1 = time.time()
    _evaluate(grid, name, seed, cfg, run_dir, _checkpoints(run_dir), log)
    eval_s = time.time() - t1
    _copy_run_files(res, run_dir)
    atomic_write_bytes(res / logs.FILE, logs.encode(logs.lines((run_dir / "log.jsonl").read_text())))
    (res / logs.OLD_FILE).unlink(missing_ok=True)  # a cell finished again by this kit: one log, the new format
    _keep_snapshots(exp, seed, res, run_dir)
    if exp.kind == "pretrain":
        atomic_write_bytes(res / "encoder.pt", (run_dir / "encoder.pt").read_bytes())
        atomic_write_bytes(res / POLICY, _policy_only(ckpt))
    last = read_log(run_dir)[-1]
    return _finish(grid, name, seed, last["frames"], train_s, eval_s, last.get("elapsed_s", 0.0))


def _evaluate(grid: Grid, name: str, seed: int, cfg, run_dir: Path, checkpoints, log) -> None:
    """Evaluate each (frames, checkpoint, final) not evaluated yet: a snapshot on the grid's curve episodes, the end
    on its eval episodes (with the traced trajectories); RESULTS/eval/ gets each summary and its episode records."""
    from replicate.train.evaluate import evaluate

    res = grid.result_dir(name, seed)
    evals = res / "eval"
    for frames, path, final in checkpoints:
        out = evals / f"frames_{frames:010d}.json"
        if out.is_file():
            continue
        n = grid.eval_episodes if final else grid.curve_episodes
        log(f"{name} seed {seed}: eval at {frames:,} frames ({n or 'all'} val episodes)")
        tmp = run_dir / "eval_tmp"
        summary = evaluate(cfg, path, tmp, num_episodes=n, trace=grid.trajectories if final else 0)
        if final and grid.trajectories:
            write_trajectories(res, summary.pop("trajectories"), frames)
        records = (tmp / f"eval_{summary['split']}_episodes.jsonl").read_bytes()
        atomic_write_bytes(evals / f"frames_{frames:010d}_episodes.jsonl.gz", gzip.compress(records, mtime=0))
        summary.update(frames=frames, final=final, checkpoint=str(path.relative_to(run_dir)) if
                       path.is_relative_to(run_dir) else str(path))
        _tb_eval(run_dir, summary)
        atomic_write_json(out, summary)  # last: its presence says this eval is complete
    shutil.rmtree(run_dir / "eval_tmp", ignore_errors=True)


def _tb_eval(run_dir: Path, summary: dict) -> None:
    """The eval's means in the run's TensorBoard, beside its training curves: eval/success, eval/spl, ... at its
    frames (the final eval on the whole split, the snapshots on the curve episodes)."""
    from torch.utils.tensorboard import SummaryWriter

    with SummaryWriter(str(run_dir / "tb")) as writer:
        for k in ("success", "spl", "softspl", "distance_to_goal"):
            writer.add_scalar(f"eval/{k}", summary[k]["mean"], summary["frames"])


def _keep_snapshots(exp: Experiment, seed: int, res: Path, run_dir: Path) -> None:
    """RESULTS/snapshots/frames_N.pt: seed 0's snapshots at the experiment's keep_snapshots frames, compact
    (replicate.analysis.snapshots; `replicate probe walls RESULTS/snapshots/frames_N.pt` reads them with the cell's
    config.yaml). KitError, before the cell is done, if the run has no snapshot at one of them."""
    if seed != 0 or not exp.keep_snapshots:
        return
    from replicate.analysis.snapshots import keep

    for frames in exp.keep_snapshots:
        snap = run_dir / SNAPSHOTS / f"frames_{frames:010d}.pt"
        if not snap.is_file():
            raise KitError(f"cell {exp.name} seed 0: no snapshot at {frames:,} frames in {run_dir / SNAPSHOTS} to "
                           f"keep (keep_snapshots must be multiples of train.snapshot_every within the budget)")
        keep(snap, res / SNAPSHOTS / snap.name)


def _copy_run_files(res: Path, run_dir: Path) -> None:
    for f in ("config.yaml", "meta.json"):
        if (run_dir / f).is_file():
            atomic_write_bytes(res / f, (run_dir / f).read_bytes())


def _finish(grid: Grid, name: str, seed: int, frames: int, train_s: float, eval_s: float, elapsed_s: float) -> dict:
    """RESULTS/done.json (the cell's frames, wall-clock and final means; written last) and evals.csv."""
    res = grid.result_dir(name, seed)
    final = json.loads(sorted((res / "eval").glob("frames_*[0-9].json"))[-1].read_text())
    done = {"experiment": name, "seed": seed, "frames": frames, "train_s": round(train_s, 1),
            "eval_s": round(eval_s, 1), "elapsed_train_s": round(elapsed_s, 1),
            **{k: final[k]["mean"] for k in ("success", "spl", "softspl", "distance_to_goal")}}
    atomic_write_json(res / DONE, done)
    write_table(grid.results)
    return done


def _policy_only(checkpoint: Path) -> bytes:
    """The GPS+Compass agent of a pretrain run's checkpoint without its optimizer and rollouts: the policy weights,
    the run's config and frames, enough for `replicate eval` and `vo collect` (weights_only loadable)."""
    import torch

    ckpt = torch.load(checkpoint, map_location="cpu", weights_only=True)
    buf = io.BytesIO()
    torch.save({k: ckpt[k] for k in ("policy", "config", "frames", "command")}, buf)
    return buf.getvalue()


def _run_odometry_cell(grid: Grid, name: str, seed: int, cfg, policy: Path, log) -> dict:
    """The odometry baseline (docs/odometry.md §6): the pretrain cell's GPS+Compass agent walks the train split to
    collect depth pairs, the cell's VO model trains on them, and the agent is evaluated on the val split with the
    integrated VO estimate for its sensor. Each step's output in the run folder is kept, so a rerun resumes."""
    from replicate.train.runs import run_meta
    from replicate.train.vo import collect, train_vo

    res, run_dir = grid.result_dir(name, seed), grid.run_dir(name, seed)
    run_dir.mkdir(parents=True, exist_ok=True)
    lock = RunLock.acquire(run_dir, CELL_REMEDY)  # noqa: F841 (held to the return) a second writer of the cell is
    # refused, as a second training of a run folder is
    clock = run_dir / "clock.json"  # each step's seconds, kept across resumed pieces
    spent = json.loads(clock.read_text()) if clock.is_file() else {}
    if not (run_dir / "meta.json").is_file():
        atomic_write_json(run_dir / "meta.json", run_meta(cfg, "odometry"))
    atomic_write_text(run_dir / "config.yaml", dump_config(cfg))
    pairs = run_dir / "pairs.npz"
    for step, out, work in (("collect_s", pairs, lambda: collect(cfg, policy, cfg.vo.pairs, pairs, "train")),
                            ("vo_train_s", run_dir / "vo_metrics.json", lambda: train_vo(cfg, pairs, run_dir))):
        # each step's marker is the file it writes last (train_vo: vo.pt, then vo_metrics.json)
        if not out.is_file():
            log(f"{name} seed {seed}: {step[:-2].replace('_', ' ')} in {run_dir}")
            t = time.time()
            work()
            spent[step] = round(time.time() - t, 1)
            atomic_write_json(clock, spent)
    t1 = time.time()
    _evaluate(grid, name, seed, cfg, run_dir, [(_frames_of(policy), policy, True)], log)
    eval_s = time.time() - t1
    _copy_run_files(res, run_dir)
    atomic_write_bytes(res / "vo_metrics.json", (run_dir / "vo_metrics.json").read_bytes())
    train_s = sum(spent.values())
    return _finish(grid, name, seed, _frames_of(policy), train_s, eval_s, train_s)


TRAJECTORIES = "trajectories.json.gz"


def write_trajectories(res: Path, trajectories: list, frames: int) -> None:
    """RES/trajectories.json.gz: the traced val episodes at `frames` (Fig. A8; `replicate eval --trace`)."""
    data = json.dumps({"frames": frames, "episodes": trajectories}).encode()
    atomic_write_bytes(res / TRAJECTORIES, gzip.compress(data, mtime=0))  # mtime 0: same content, same bytes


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
                     **{f"{k}_half95": s[k].get("half95", s[k].get("ci95")) for k in ("success", "spl", "softspl")},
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
    """The cell's own process. It loads the grid file again, so what the caller changed on `grid` travels as
    arguments: the run and results folders and the extra overrides (the demo's stop is one)."""
    return [sys.executable, "-m", "replicate.grid", str(grid.path), name, str(seed), "--root", str(grid.root),
            "--run-root", str(grid.run_root), "--results", str(grid.results), "--launcher", launcher,
            *[a for s in grid.extra for a in ("--set", s)]]


def _state_table(grid: Grid, states: dict, notes: dict):
    from rich.table import Table

    t = Table(title=f"grid {grid.path.name}: {sum(v == 'done' for v in states.values())}/{len(states)} done")
    for col in ("experiment", "seed", "state", "note"):
        t.add_column(col)
    for (name, seed), st in states.items():
        t.add_row(name, str(seed), st, notes.get((name, seed), ""))
    return t


def _cell_note(grid: Grid, name: str, seed: int) -> str:
    """The cell's final Success, or its progress as `replicate train` prints it (its run log's last line)."""
    done = grid.result_dir(name, seed) / DONE
    if done.is_file():
        d = json.loads(done.read_text())
        return f"{d['frames']:,} frames, Success {d['success']:.3f}, SPL {d['spl']:.3f}"
    clock = grid.run_dir(name, seed) / "clock.json"  # an odometry cell's steps done so far
    if grid.experiments[name].kind == "odometry":
        steps = json.loads(clock.read_text()) if clock.is_file() else {}
        return ("VO trained, evaluating" if "vo_train_s" in steps else
                "pairs collected, training the VO model" if steps else "collecting depth pairs")
    log = grid.run_dir(name, seed) / "log.jsonl"
    if log.is_file():
        lines = log.read_bytes().splitlines()
        try:
            return progress_text(grid.load(name, seed)[2], json.loads(lines[-1])) if lines else ""
        except (ValueError, KeyError, KitError):
            return ""
    return ""


def run_grid(grid: Grid, jobs: int = 1, backend: str = "local", console=None, poll_s: float = 2.0,
             slurm: dict | None = None, progress_s: float | None = None) -> dict:
    """Run every cell not done yet, `jobs` at a time (local processes) or as SLURM jobs; returns {cell: state}.
    A failed cell is reported with the last line of its output; the cells that need its encoder are skipped."""
    from rich.console import Console
    from rich.live import Live

    console = console or Console(stderr=True)
    progress_s = PROGRESS_S if progress_s is None else progress_s  # as `replicate train` prints its progress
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
            if live else contextlib.nullcontext() as view:
        while True:
            for cell in [c for c, st in states.items() if st == "pending"]:
                r = ready(cell)
                if r == "never":
                    say(cell, "skipped",
                        f"its encoder {grid.encoder_of(cell[0])} is not there (its cell failed, or no such file)")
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


def _start(grid: Grid, cell, executor):
    name, seed = cell
    if executor is not None:
        return executor.submit(slurm_cell, str(grid.path.resolve()), str(Path.cwd()), name, seed,
                               str(grid.root.resolve()), list(grid.extra), str(grid.run_root), str(grid.results))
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
    p.add_argument("--run-root", help="the run folder's root, if not the grid file's")
    p.add_argument("--results", help="the results folder, if not the grid file's")
    p.add_argument("--set", action="append", default=[], dest="sets")
    a = p.parse_args(argv)
    try:
        grid = load_grid(a.grid, Path(a.root))
        grid.extra = a.sets
        grid.run_root, grid.results = Path(a.run_root or grid.run_root), Path(a.results or grid.results)
        run_cell(grid, a.experiment, a.seed, a.launcher, log=lambda m: print(m, flush=True))
    except (KitError, launch.WorkersFailed) as e:
        print(f"error: {e}", file=sys.stderr, flush=True)
        return 2
    return 0


def slurm_cell(grid_path: str, cwd: str, name: str, seed: int, root: str | None = None, extra=(),
               run_root: str | None = None, results: str | None = None) -> dict:
    """A SLURM job's body (pickled by submitit): one cell, DD-PPO under torchrun on the job's node, in the folder
    `ablate` ran in (the configs' data paths are relative to it), the grid's paths relative to `root`."""
    os.chdir(cwd)
    grid = load_grid(grid_path, Path(root or cwd))
    grid.extra = list(extra)
    grid.run_root, grid.results = Path(run_root or grid.run_root), Path(results or grid.results)
    return run_cell(grid, name, seed, launcher="torchrun")


if __name__ == "__main__":
    sys.exit(main())
