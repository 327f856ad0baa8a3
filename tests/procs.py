"""Helpers for the process-level tests: start `replicate` commands, find their processes in /proc, kill them.

Linux only (/proc). Every process a test starts is also ended by pid in `cleanup`, so a failing test leaves no
training behind.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

DIST_ENV = ("RANK", "WORLD_SIZE", "LOCAL_RANK", "LOCAL_WORLD_SIZE", "MASTER_ADDR", "MASTER_PORT",
            "REPLICATE_LAUNCHER_PID")


def cli_env(**extra) -> dict:
    """This environment (PYTHONPATH included, so the subprocesses import this checkout) without DD-PPO variables."""
    env = {k: v for k, v in os.environ.items() if k not in DIST_ENV}
    env.update({k: str(v) for k, v in extra.items()})
    return env


def set_args(sets) -> list[str]:
    return [a for s in sets for a in ("--set", s)]


def start_cli(*args, stderr_path=None, env=None) -> subprocess.Popen:
    """`python -m replicate.cli *args` in the background; stderr to a file (a pipe nobody reads could block it)."""
    err = open(stderr_path, "w") if stderr_path is not None else subprocess.DEVNULL
    try:
        return subprocess.Popen([sys.executable, "-m", "replicate.cli", *args], stdout=subprocess.DEVNULL,
                                stderr=err, env=env or cli_env())
    finally:
        if stderr_path is not None:
            err.close()


def run_cli(*args, timeout=240, env=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "replicate.cli", *args], capture_output=True, text=True,
                          env=env or cli_env(), timeout=timeout)


def wait_for(predicate, timeout: float, what: str, interval: float = 0.02):
    """Poll until predicate() is truthy (returns it); AssertionError after `timeout` seconds."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(interval)


def _stat(pid: int) -> tuple[str, int] | None:
    """(state, ppid) of a process, None if there is none."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()  # after "pid (comm) "
    return fields[0], int(fields[1])


def alive(pid: int) -> bool:
    """A running process (a zombie, dead but not yet reaped by its new parent, does not count)."""
    st = _stat(pid)
    return st is not None and st[0] not in ("Z", "X")


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def processes_with(text: str) -> list[int]:
    """Live processes whose command line contains `text` (e.g. a run directory)."""
    pids = [int(p) for p in os.listdir("/proc") if p.isdigit()]
    return [p for p in pids if p != os.getpid() and text in _cmdline(p) and alive(p)]


def children(pid: int, text: str = "") -> list[int]:
    """Live children of `pid` whose command line contains `text`."""
    return [p for p in processes_with(text) if (_stat(p) or ("", 0))[1] == pid]


def log_records(run) -> list[dict]:
    """The complete lines of RUN/log.jsonl (a line being written is skipped)."""
    path = Path(run) / "log.jsonl"
    if not path.is_file():
        return []
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            break
    return out


def cleanup(*pids: int):
    """SIGKILL these processes if they still run, and reap those that are ours."""
    for pid in pids:
        if alive(pid):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
    for pid in pids:
        try:
            os.waitpid(pid, os.WNOHANG)
        except ChildProcessError:
            pass
