"""A run directory: resolved config, metadata, a JSONL log per update, TensorBoard events, checkpoints, eval results.

Checkpoints are written atomically (temporary file + rename). The log is appended line by line with fsync; on
`--resume` it is cut back to the updates the checkpoint holds, so a run killed at any moment continues its log
without gaps or duplicates.

One live writer per run directory: RunDir takes an exclusive lock (flock) on RUN/.lock before it writes anything
and holds it while the process uses the run (it is released when the last RunDir of that directory in the process
is gone, or when the process ends, however it ends: a killed run can be resumed at once). A second training on the
same directory, in another process, stops with one line naming the writer's pid. With DD-PPO only rank 0 writes
(and locks). The lock is advisory: it keeps out other kit runs, not other programs.
"""

from __future__ import annotations

import ast
import hashlib
import importlib.util
import io
import json
import os
import platform
import subprocess
import sys
import time
import warnings
import weakref
from pathlib import Path

try:
    import fcntl
except ImportError:  # not POSIX: no lock
    fcntl = None

import torch

import replicate
from replicate.config import dump_config, load_config
from replicate.errors import KitError
from replicate.io import atomic_write_bytes, atomic_write_json, atomic_write_text, file_sha256
from replicate.sim.redwood import resolve_table_path
from replicate.train import ddppo

CHECKPOINT = "checkpoint.pt"
LOCK = ".lock"
ROLLOUTS = "rollouts"  # checkpoint key: every worker's rollout_state, by rank
SNAPSHOTS = "snapshots"  # folder of policy snapshots every train.snapshot_every frames (the val curves)


def git_commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5,
                             cwd=Path(__file__).resolve().parent)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def git_dirty(package: Path | None = None) -> bool | None:
    """True when the package's tracked files (its code and paper_configs/) differ from git_commit(); None outside a
    checkout. Only the package counts: a grid rewrites the tracked results/*/evals.csv as its cells finish."""
    package = package or Path(__file__).resolve().parents[1]
    try:
        out = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", "."], capture_output=True,
                             text=True, timeout=10, cwd=package)
        return bool(out.stdout.strip()) if out.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


# what a cell runs (docs/grid.md §3)
CODE_PARTS = ("sim", "task", "agent", "train", "config.py", "io.py", "errors.py", "intervals.py")


def code_text(source: str) -> str:
    """What a module's code is, without its docstrings, comments and layout: ast.dump of the parse, each docstring
    left out (a rewrapped comment or docstring runs the same code)."""
    tree = ast.parse(source)
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and body and \
                isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) and \
                isinstance(body[0].value.value, str):
            node.body = body[1:] or [ast.Pass()]
    return ast.dump(tree)


def code_hash(package: Path | None = None) -> str:
    """SHA-256 over the code a run executes (CODE_PARTS of the package: simulator, task, agent, training and eval):
    each .py file's path relative to the package and its `code_text`, in sorted order. Two cells with the same hash
    ran the same code whatever their commits; the report pairs only those (docs/grid.md §3)."""
    package = package or Path(replicate.__file__).resolve().parent
    h = hashlib.sha256()
    for part in CODE_PARTS:
        path = package / part
        files = sorted(path.rglob("*.py")) if path.is_dir() else [path] if path.is_file() else []
        for f in files:
            h.update(f.relative_to(package).as_posix().encode() + b"\0" + code_text(f.read_text()).encode() + b"\0")
    return h.hexdigest()


TRAIN_REMEDY = "wait for it or pass another --run-dir"  # a refused second writer's way out (the grid has its own)


class RunLock:
    """This process's exclusive flock on RUN/.lock, released when the object is collected or the process ends.

    The file holds the writer's pid for the error message of a refused second writer. It is written in place (not
    atomically, replicate/io.py): a renamed-over file would be a new inode that the lock does not cover. The pid is
    written before the rest is cut off, so a reader sees one whole pid line, the old or the new one."""

    _held: weakref.WeakValueDictionary = weakref.WeakValueDictionary()  # resolved run dir -> its RunLock

    def __init__(self, fd: int):
        self.fd = fd
        self._finalizer = weakref.finalize(self, os.close, fd)  # closing the fd releases the flock

    @classmethod
    def acquire(cls, run_dir, remedy: str = TRAIN_REMEDY) -> "RunLock | None":
        """The lock of `run_dir` (an existing folder) for this process; KitError (ending in `remedy`) if another live
        process holds it."""
        if fcntl is None:
            return None
        key = Path(run_dir).resolve()
        held = cls._held.get(key)
        if held is not None:  # this process writes the run already (a second train() call on the same folder)
            return held
        try:
            fd = os.open(key / LOCK, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as e:
            raise KitError(f"{run_dir}: cannot open its lock file {LOCK} ({e.strerror})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _pid_in(fd)
            os.close(fd)
            raise _busy(run_dir, holder, remedy) from None
        except OSError as e:  # a file system without flock: train unlocked, as before
            os.close(fd)
            warnings.warn(f"{run_dir}: cannot lock {LOCK} ({e.strerror}); a second writer would not be refused",
                          stacklevel=2)
            return None
        line = f"{os.getpid()}\n".encode()
        os.pwrite(fd, line, 0)
        os.ftruncate(fd, len(line))
        lock = cls._held[key] = cls(fd)
        return lock


def _pid_in(fd: int) -> str:
    return os.pread(fd, 32, 0).decode(errors="replace").split("\n")[0].strip() or "unknown"


def _busy(run_dir, pid: str, remedy: str) -> KitError:
    return KitError(f"{run_dir} is being written by another live process (pid {pid}): {remedy}")


def check_no_live_writer(run_dir, remedy: str = TRAIN_REMEDY):
    """KitError (the one line RunDir would raise, ending in `remedy`) if another live process holds `run_dir`'s lock;
    creates nothing.

    The CLI asks before it starts a progress bar or DD-PPO workers; RunDir's own lock is what actually refuses."""
    path = Path(run_dir) / LOCK
    if fcntl is None or not path.is_file() or Path(run_dir).resolve() in RunLock._held:
        return
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return  # RunDir will say what is wrong
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)  # granted (and released by the close) iff nobody writes
    except BlockingIOError:
        raise _busy(run_dir, _pid_in(fd), remedy) from None
    except OSError:
        pass
    finally:
        os.close(fd)


def input_checksums(cfg) -> dict:
    """SHA-256 of the files a run reads besides its config: the frozen encoder (agent.encoder=pretrained or file:)
    and the Redwood distortion table (sim.redwood != off), so a result names exactly what it was made from."""
    out = {}
    enc = cfg.agent.encoder
    path = cfg.train.encoder_path if enc == "pretrained" else enc[5:] if enc.startswith("file:") else ""
    if path and Path(path).is_file():
        out["encoder_path"], out["encoder_sha256"] = str(path), file_sha256(path)
    table = resolve_table_path(cfg.sim.redwood_table or None) if cfg.sim.redwood != "off" else None
    if table is not None and table.is_file():
        out["redwood_table"], out["redwood_table_sha256"] = table.name, file_sha256(table)  # the name: no user path
    return out


def resolve_run(run, config=None, sets=()):
    """(config, checkpoint) of a run folder (RUN/checkpoint.pt, RUN/config.yaml) or of a checkpoint file (its run's
    config.yaml: beside it, or above RUN/snapshots/; the defaults when there is none); `config`
    replaces the run's own."""
    run = Path(run)
    ckpt = run / CHECKPOINT if run.is_dir() else run
    if not ckpt.is_file():
        raise KitError(f"{run}: no {CHECKPOINT} found there (give a run folder of `replicate pretrain | train` or "
                       f"its checkpoint file)" if run.is_dir() else f"checkpoint {ckpt} not found")
    if config is not None:
        return load_config(Path(config), list(sets)), ckpt
    own = (ckpt.parent.parent if ckpt.parent.name == SNAPSHOTS else ckpt.parent) / "config.yaml"  # the run's
    if not own.is_file():  # a checkpoint on its own: the defaults and --set (its sizes are checked on loading)
        return load_config(None, list(sets)), ckpt
    return load_config(own, list(sets)), ckpt


def run_meta(cfg, command: str) -> dict:
    """A run's meta.json: the command, seed, code (commit, dirty tree, code_hash), versions, the inputs' checksums."""
    return {"command": command, "seed": cfg.seed, "version": replicate.__version__, "git_commit": git_commit(),
            "git_dirty": git_dirty(), "code_hash": code_hash(), "torch": torch.__version__,
            "python": platform.python_version(),
            "started": time.time(), **input_checksums(cfg)}


def check_tracking(cfg) -> None:
    """train.track needs wandb: said before anything is written (a config read back from a run is not checked)."""
    if cfg.train.track and "wandb" not in sys.modules and importlib.util.find_spec("wandb") is None:
        raise KitError("train.track (--track) needs wandb: pip install -e '.[track]' (or drop --track)")


class RunDir:
    """Checks the folder on construction (writes nothing); `create()` writes it once the run's inputs are validated,
    so a run rejected at validation leaves no half-made run directory."""

    def __init__(self, path, cfg, command: str, resume: bool = False):
        check_tracking(cfg)
        self.path = Path(path)
        self.log_path = self.path / "log.jsonl"
        self.ckpt_path = self.path / CHECKPOINT
        self.cfg, self.command, self.resume = cfg, command, resume
        check_no_live_writer(self.path)  # a live writer is the first thing to say (create() takes the lock)
        self._check_checkpoint()

    def _check_checkpoint(self):
        """A new run needs a folder without a checkpoint, --resume one with it."""
        if self.ckpt_path.exists() and not self.resume:
            raise KitError(f"{self.path} already holds a run: pass --resume to continue it, or another --run-dir")
        if self.resume and not self.ckpt_path.exists():
            raise KitError(f"--resume: no {CHECKPOINT} in {self.path} to resume from")

    def create(self):
        """The folder, its config.yaml and (for a new run) meta.json."""
        cfg = self.cfg
        self.path.mkdir(parents=True, exist_ok=True)
        self.lock = RunLock.acquire(self.path)  # before anything is written (config, meta, the log's cut on resume)
        self._check_checkpoint()  # again under the lock: another writer may have changed the folder meanwhile
        atomic_write_text(self.path / "config.yaml", dump_config(cfg))
        meta = self.path / "meta.json"
        if not self.resume or not meta.is_file():
            atomic_write_json(meta, run_meta(cfg, self.command))
        else:  # a piece resumed under other code says so: the report pairs such a run with none (docs/grid.md §3)
            old, now = json.loads(meta.read_text()), code_hash()
            if "code_hash" in old and now != old["code_hash"] and now not in old.get("resumed_code_hash", []):
                atomic_write_json(meta, {**old, "resumed_code_hash": [*old.get("resumed_code_hash", []), now]})

    # ------------------------------------------------------------------ log
    def truncate_log(self, last_update: int):
        """Keep the log lines of updates <= last_update (the ones the checkpoint holds); drop a torn last line."""
        if not self.log_path.exists():
            return
        keep = []
        for line in self.log_path.read_text().splitlines():
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                break
            if rec.get("update", 0) <= last_update:
                keep.append(line)
        atomic_write_text(self.log_path, "".join(k + "\n" for k in keep))

    def log(self, record: dict):
        with open(self.log_path, "a") as f:
            f.write(json.dumps(record) + "\n")
            f.flush()
            os.fsync(f.fileno())

    # ------------------------------------------------------------------ checkpoints
    def save_checkpoint(self, state: dict, name: str = CHECKPOINT):
        buf = io.BytesIO()
        torch.save(state, buf)
        atomic_write_bytes(self.path / name, buf.getvalue())


# ---------------------------------------------------------------------------------------------- exact resume
# A checkpoint is taken between two updates. Besides the weights and the optimizer, a run that goes on exactly as
# if never stopped needs, on every worker: its torch generator (each rank has its own stream), what its next
# rollout starts from (the env's RNG streams, episode order and each agent's episode so far; the rollout buffer's
# first step with the recurrent state) and the window of recent episodes that the log's window_* average.
# Without it (checkpoints of older kits, or another number of workers or envs) the envs start fresh episodes on
# resume, from env.reset(seed + update), and every rank takes rank 0's generator.

def rollout_state(env, buf, window, gen) -> dict:
    """This worker's state between two updates (after buf.after_update): plain values and CPU tensors."""
    return {"env": env.get_state(), "buffer": buf.first_step(), "window": [dict(e) for e in window],
            "generator": gen.get_state()}


def gather_rollouts(env, buf, window, gen) -> list | None:
    """Every worker's rollout_state on rank 0 (None on the others); a collective: call it on every worker."""
    return ddppo.gather_to_main(rollout_state(env, buf, window, gen))


def restore_rollouts(ckpt: dict, rank: int, world_size: int, env, buf, state: dict, window: list, gen):
    """On --resume: this worker's generator, env, rollout start, recurrent state and episode window from the
    checkpoint; returns (state, window). Where the checkpoint has none that fits, the generator is rank 0's
    (ckpt["generator"]), the rest stays as it is (a fresh start of the envs' episodes) and a warning says the
    resumed run will not be the one that was stopped."""
    saved = ckpt.get(ROLLOUTS)
    why = None
    if not saved:
        why = "it holds no env or rollout state (an older kit's checkpoint)"
    elif len(saved) != world_size:
        why = f"it was taken with {len(saved)} worker(s), this run has {world_size}"
    elif not isinstance(saved[rank], dict) or {"env", "buffer", "window", "generator"} - set(saved[rank]):
        why = "its rollout state is not this kit's"
    else:
        mine = saved[rank]
        try:
            buf.check_first_step(mine["buffer"])
            env.set_state(mine["env"])  # checks before it changes anything
        except (KitError, KeyError, TypeError) as e:
            why = f"its env or rollout state does not fit ({e})"
    if why is not None:
        gen.set_state(ckpt["generator"])
        if rank == 0:
            warnings.warn(f"resume: the envs start fresh episodes, the run will differ from an uninterrupted one: "
                          f"{why}", stacklevel=2)
        return state, window
    gen.set_state(mine["generator"])
    return buf.load_first_step(mine["buffer"]), [dict(e) for e in mine["window"]]
def read_log(run_dir) -> list[dict]:
    """The records of a run directory's log.jsonl, one per update; KitError if there is none."""
    path = Path(run_dir) / "log.jsonl"
    if not path.is_file():
        raise KitError(f"{run_dir}: no log.jsonl (is it a run directory?)")
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
