"""A run directory: resolved config, metadata, a JSONL log per update, TensorBoard events, checkpoints, eval results.

Checkpoints are written atomically (temporary file + rename). The log is appended line by line with fsync; on
`--resume` it is cut back to the updates the checkpoint holds, so a run killed at any moment continues its log
without gaps or duplicates.
"""

from __future__ import annotations

import io
import json
import os
import platform
import subprocess
import time
from pathlib import Path

import torch

import replicate
from replicate.config import dump_config
from replicate.errors import KitError
from replicate.io import atomic_write_bytes, atomic_write_json, atomic_write_text

CHECKPOINT = "checkpoint.pt"


def git_commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5,
                             cwd=Path(__file__).resolve().parent)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


class RunDir:
    """Checks the folder on construction (writes nothing); `create()` writes it once the run's inputs are validated,
    so a run rejected at validation leaves no half-made run directory."""

    def __init__(self, path, cfg, command: str, resume: bool = False):
        self.path = Path(path)
        self.log_path = self.path / "log.jsonl"
        self.ckpt_path = self.path / CHECKPOINT
        self.cfg, self.command, self.resume = cfg, command, resume
        if self.ckpt_path.exists() and not resume:
            raise KitError(f"{self.path} already holds a run: pass --resume to continue it, or another --run-dir")
        if resume and not self.ckpt_path.exists():
            raise KitError(f"--resume: no {CHECKPOINT} in {self.path} to resume from")

    def create(self):
        """The folder, its config.yaml and (for a new run) meta.json."""
        cfg = self.cfg
        self.path.mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.path / "config.yaml", dump_config(cfg))
        meta = {"command": self.command, "seed": cfg.seed, "version": replicate.__version__,
                "git_commit": git_commit(), "torch": torch.__version__, "python": platform.python_version(),
                "started": time.time()}
        if not self.resume:
            atomic_write_json(self.path / "meta.json", meta)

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


RUN_CHECKPOINT = "pass the checkpoint.pt of a `replicate pretrain`/`train` run"


def load_checkpoint(path, advice: str = RUN_CHECKPOINT) -> dict:
    """A checkpoint written by the kit, loaded with weights_only=True; one-line KitError when it cannot be, saying
    what to pass instead (`advice`) rather than torch's text (whose weights_only=False hint is the wrong advice for
    a file the kit did not write)."""
    path = Path(path)
    if not path.is_file():
        raise KitError(f"checkpoint {path} not found: {advice}")
    with open(path, "rb") as f:
        head = f.read(4)
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises many types for foreign or damaged files
        why = ("not a torch zip file" if head != b"PK\x03\x04" else
               "holds objects other than tensors and plain values" if "weights_only" in str(e) else
               f"damaged or truncated: {e.__class__.__name__}")
        raise KitError(f"{path}: not a checkpoint written by the kit ({why}): {advice}") from None
    if not isinstance(state, dict):
        raise KitError(f"{path}: not a checkpoint written by the kit (holds a {type(state).__name__}): {advice}")
    return state


def load_error(e: Exception, limit: int = 200) -> str:
    """The informative line of a load_state_dict error (its first line only says "Error(s) in loading ...")."""
    lines = [x.strip() for x in str(e).splitlines() if x.strip()] or [e.__class__.__name__]
    line = lines[1] if len(lines) > 1 and lines[0].startswith("Error(s) in loading") else lines[0]
    return line[:limit]


def read_log(run_dir) -> list[dict]:
    """The records of a run directory's log.jsonl, one per update; KitError if there is none."""
    path = Path(run_dir) / "log.jsonl"
    if not path.is_file():
        raise KitError(f"{run_dir}: no log.jsonl (is it a run directory?)")
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
