"""`python -m replicate.cli ARGS` as a process of its own, without paying Python's imports of torch, open3d and
trimesh each time: the process is forked from a server that imported them once (multiprocessing's forkserver,
preloaded). Each call is still a fresh process: its exit code, stdout and stderr are its own, and nothing it does
reaches the test's process. The tests of bad input run ~100 such commands; the imports were most of their time."""

from __future__ import annotations

import multiprocessing
import os
import subprocess
import sys
import tempfile
from pathlib import Path

# the heavy imports, and none of the kit's modules that read the environment when imported (replicate.train.progress
# reads REPLICATE_PROGRESS_S): a case's own environment must still reach them
PRELOAD = ["torch", "open3d", "trimesh", "scipy.ndimage", "replicate.cli", "replicate.train.trainer",
           "replicate.train.evaluate"]
_CONTEXT = None


def _context():
    global _CONTEXT
    if _CONTEXT is None:
        _CONTEXT = multiprocessing.get_context("forkserver")
        _CONTEXT.set_forkserver_preload(PRELOAD)
    return _CONTEXT


def _child(args: list[str], env: dict, cwd: str, out: str, err: str) -> None:
    os.chdir(cwd)
    os.environ.clear()
    os.environ.update(env)
    tempfile.tempdir = None  # TMPDIR as the case sets it, not as the server found it
    for fd, path in ((1, out), (2, err)):
        os.dup2(os.open(path, os.O_WRONLY | os.O_TRUNC), fd)
    sys.stdin = open(os.devnull)
    sys.argv = [str(Path(sys.modules["replicate.cli"].__file__)), *args]  # as `python -m replicate.cli` sets it
    code = 0
    try:
        from replicate.cli import main

        main()
    except SystemExit as e:  # what sys.exit(x) makes of x: the exit code python would give
        code = e.code if isinstance(e.code, int) else 0 if e.code is None else 1
        if isinstance(e.code, str):
            print(e.code, file=sys.stderr)
    except BaseException:
        import traceback

        traceback.print_exc()
        code = 1
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
    os._exit(code)


def cli(*args: str, env: dict | None = None, cwd: Path | None = None, timeout: float = 300
        ) -> subprocess.CompletedProcess:
    """Run the kit's CLI with `args` in a fresh process (env: its whole environment, default this one's); returns
    what subprocess.run(..., capture_output=True, text=True) would."""
    with tempfile.TemporaryDirectory(prefix="cli-proc-") as tmp:
        out, err = Path(tmp) / "out", Path(tmp) / "err"
        out.touch()
        err.touch()
        p = _context().Process(target=_child, args=(list(args), dict(os.environ if env is None else env),
                                                    str(cwd or Path.cwd()), str(out), str(err)))
        p.start()
        p.join(timeout)
        if p.exitcode is None:
            p.kill()
            p.join()
            raise subprocess.TimeoutExpired(["replicate", *args], timeout)
        return subprocess.CompletedProcess(["replicate", *args], p.exitcode, out.read_text(errors="replace"),
                                           err.read_text(errors="replace"))
