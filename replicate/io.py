"""Files: atomic writes (a reader, or a crash, never sees a half-written file), the cache folder, and checkpoint
loading with weights_only=True."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from replicate.errors import KitError


def cache_dir() -> Path:
    """Where the kit caches navigable grids and goal fields: $REPLICATE_CACHE, else ~/.cache/replicate."""
    return Path(os.environ.get("REPLICATE_CACHE", Path.home() / ".cache" / "replicate"))


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write `data` to a temporary file in the same folder, fsync it, then rename it over `path`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    umask = os.umask(0)
    os.umask(umask)
    try:
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file the usual permissions
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | os.PathLike, obj, indent: int | None = 2) -> Path:
    return atomic_write_text(path, json.dumps(obj, indent=indent) + "\n")


RUN_CHECKPOINT = "pass the checkpoint.pt of a `replicate pretrain`/`train` run"


def load_checkpoint(path, advice: str = RUN_CHECKPOINT) -> dict:
    """A checkpoint written by the kit, loaded with weights_only=True; one-line KitError when it cannot be, saying
    what to pass instead (`advice`) rather than torch's text (whose weights_only=False hint is the wrong advice for
    a file the kit did not write)."""
    import torch  # only here: the sim and task layers use io.py without torch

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


def file_sha256(path) -> str:
    """The SHA-256 of a file's bytes, in hex (meta.json records the encoder's and the Redwood table's)."""
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
