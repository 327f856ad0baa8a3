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
    def __init__(self, path, cfg, command: str, resume: bool = False):
        self.path = Path(path)
        self.log_path = self.path / "log.jsonl"
        self.ckpt_path = self.path / CHECKPOINT
        if self.ckpt_path.exists() and not resume:
            raise KitError(f"{self.path} already holds a run: pass --resume to continue it, or another --run-dir")
        if resume and not self.ckpt_path.exists():
            raise KitError(f"--resume: no {CHECKPOINT} in {self.path} to resume from")
        self.path.mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.path / "config.yaml", dump_config(cfg))
        meta = {"command": command, "seed": cfg.seed, "version": replicate.__version__, "git_commit": git_commit(),
                "torch": torch.__version__, "python": platform.python_version(), "started": time.time()}
        if not resume:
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


def read_log(run_dir) -> list[dict]:
    """The records of a run directory's log.jsonl, one per update; KitError if there is none."""
    path = Path(run_dir) / "log.jsonl"
    if not path.is_file():
        raise KitError(f"{run_dir}: no log.jsonl (is it a run directory?)")
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
