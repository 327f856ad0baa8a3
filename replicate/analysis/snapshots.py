"""Snapshots kept in the repository for the probes that read them (results/probes/README.md §8).

A training snapshot (RUN/snapshots/frames_N.pt) holds the whole policy in float32, the frozen backbone included:
2.4 MB at the mini size. The kept copy drops the backbone, which the run's train.encoder_path already holds (its
SHA-256 is checked on the way back), and stores the rest in float16: 0.85 MB. `expand` rebuilds a checkpoint that
`replicate eval` and the probes load like any other; the probes README says how far the float16 rounding moves a
probe's numbers (measured, §8)."""

from __future__ import annotations

import io
import tempfile
from pathlib import Path

import torch

from replicate.config import Config, from_dict
from replicate.errors import KitError
from replicate.io import atomic_write_bytes, file_sha256, load_checkpoint

KEPT = "kept_snapshot"  # the key that marks a kept copy (its value: what was dropped and how the rest is stored)
BACKBONE = "encoder.backbone."  # the frozen backbone (docs/agent.md §2 rows 1-3); the compression, row 4, trains


def keep(checkpoint, out) -> Path:
    """OUT (a .pt file), atomically: the snapshot's policy without the frozen backbone, in float16, with its config,
    frames and the backbone's encoder.pt SHA-256. Refused for a policy that trained its backbone (scratch)."""
    state = load_checkpoint(checkpoint)
    cfg = from_dict(Config, state["config"])
    if cfg.agent.encoder == "scratch":
        raise KitError(f"{checkpoint}: its backbone was trained (agent.encoder=scratch); only a frozen one can be "
                       f"dropped from a kept snapshot")
    path = _backbone_file(cfg)
    if not path.is_file():
        raise KitError(f"{checkpoint}: its frozen backbone {path} is not here (run from the folder the training ran "
                       f"in, where its encoder path resolves)")
    policy = {k: v.to(torch.float16) if v.is_floating_point() else v for k, v in state["policy"].items()
              if not k.startswith(BACKBONE)}
    kept = {"policy": policy, "config": state["config"], "frames": state["frames"],
            "encoder_sha256": file_sha256(path), KEPT: "backbone dropped, float16"}
    buf = io.BytesIO()
    torch.save(kept, buf)
    atomic_write_bytes(Path(out), buf.getvalue())
    return Path(out)


def _backbone_file(cfg) -> Path:
    """The encoder.pt a frozen-backbone config loads (agent.encoder=file:PATH, else train.encoder_path)."""
    enc = cfg.agent.encoder
    return Path(enc[len("file:"):] if enc.startswith("file:") else cfg.train.encoder_path)


def is_kept(checkpoint) -> bool:
    return KEPT in load_checkpoint(checkpoint)


def expand(checkpoint, out_dir) -> Path:
    """OUT_DIR/frames_N.pt: the kept snapshot as a whole float32 checkpoint, its backbone from the config's
    train.encoder_path (KitError if that file is not the one the snapshot was trained on)."""
    from replicate.agent.policy import build_policy

    state = load_checkpoint(checkpoint)
    cfg = from_dict(Config, state["config"])
    path = _backbone_file(cfg)
    if not path.is_file() or file_sha256(path) != state["encoder_sha256"]:
        raise KitError(f"{checkpoint}: its backbone {path} is {'missing' if not path.is_file() else 'another file'}"
                       f" (run from the repository root of a clone that has it)")
    whole = build_policy(cfg).state_dict()
    missing = [k for k in whole if not k.startswith(BACKBONE) and k not in state["policy"]]
    foreign = [k for k in state["policy"] if k not in whole]
    if missing or foreign:
        raise KitError(f"{checkpoint}: not a kept snapshot of its config's policy "
                       f"({f'no {missing[0]}' if missing else f'an unknown {foreign[0]}'})")
    whole.update({k: v.to(whole[k].dtype) for k, v in state["policy"].items()})
    out = Path(out_dir) / f"frames_{state['frames']:010d}.pt"
    torch.save({"policy": whole, "config": state["config"], "frames": state["frames"], "command": "train"}, out)
    return out


def loadable(checkpoint) -> tuple[Path, tempfile.TemporaryDirectory | None]:
    """(a checkpoint path any loader takes, the temporary folder to keep alive while it is used): the checkpoint
    itself, or a kept snapshot expanded into a temporary folder."""
    if not is_kept(checkpoint):
        return Path(checkpoint), None
    tmp = tempfile.TemporaryDirectory(prefix="replicate-snapshot-")
    return expand(checkpoint, tmp.name), tmp
