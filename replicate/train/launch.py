"""`train.workers = N > 1`: run a `replicate pretrain | train` command as N DD-PPO worker processes on this machine.

The workers are started the way `torchrun --standalone --nproc-per-node N` starts them, by the code torchrun runs
(torch's elastic launcher, `torch.distributed.launcher.api.elastic_launch`): a c10d rendezvous on localhost, no
restarts, each worker the same `python -m replicate.cli ...` command with RANK, LOCAL_RANK, WORLD_SIZE, MASTER_ADDR
and MASTER_PORT in its environment, which `ddppo.init_distributed` reads (env://, gloo on CPU, NCCL on GPU).
Rank 0 keeps the terminal (progress bar, its one-line error); the other ranks' output goes to a temporary log
folder that is shown only when such a worker fails alone, and removed after a run without errors (and, for a
launcher that was killed before it could remove it, by the next launch). When one worker exits with an error the
launcher stops the others, so a failed run never hangs in a collective, and its own failure report is replaced by
the worker's one error line. Several machines: torchrun itself (docs/ddppo.md).

The workers end with their launcher, however it ends (SIGKILL included, which runs no cleanup): each worker gets
the launcher's pid in REPLICATE_LAUNCHER_PID and, at its start (`guard_launcher`), asks the kernel to kill it when
its parent dies (Linux prctl PR_SET_PDEATHSIG), then checks that its parent is still that launcher (it may have
died before the request). Where prctl is not available a thread polls the parent instead. Workers that the torchrun
command started have no REPLICATE_LAUNCHER_PID: torchrun's agent looks after them, nothing is checked.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path

from replicate.errors import KitError

LAUNCHER_PID = "REPLICATE_LAUNCHER_PID"  # set by run_workers in each worker's environment
SAID = "REPLICATE_RANK0_SAID"  # set by run_workers: the file rank 0 touches before it prints its one error line
PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
POLL_PARENT_S = 1.0  # the fallback's poll interval where prctl is not available


def under_launcher() -> bool:
    """True inside a worker that torchrun or run_workers started (it must not start workers itself)."""
    return "RANK" in os.environ or "WORLD_SIZE" in os.environ


def launcher_pid() -> int | None:
    """The pid of the run_workers launcher this worker belongs to (REPLICATE_LAUNCHER_PID), or None."""
    value = os.environ.get(LAUNCHER_PID)
    if value is None:
        return None
    if not value.strip().isdigit() or int(value) < 1:
        raise KitError(f"environment variable {LAUNCHER_PID} must be the launcher's process id, got {value!r}")
    return int(value)


def _die_with_parent(sig: int = signal.SIGKILL) -> bool:
    """Ask the kernel to send `sig` to this process when its parent dies (Linux prctl); False where unavailable.
    The request survives exec and is not inherited by this process's own children."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        return ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _poll_parent(pid: int, interval_s: float):
    while os.getppid() == pid:
        time.sleep(interval_s)
    os._exit(1)  # the launcher is gone: end now (rank 0's log and checkpoint are written atomically / fsynced)


def guard_launcher() -> int | None:
    """In a run_workers worker: end this process when its launcher ends; returns the launcher's pid (None outside
    run_workers, e.g. under real torchrun, where nothing is done). Raises KitError if the launcher is gone already.

    The parent-death signal is SIGKILL: the launcher died without stopping its workers (a launcher that exits
    normally stops them itself), so there is no one left to report to."""
    pid = launcher_pid() if under_launcher() else None
    if pid is None:
        return None
    armed = _die_with_parent()
    if os.getppid() != pid:  # it died before the request above (this worker was reparented): the signal never comes
        raise KitError(f"the launcher of this DD-PPO worker (pid {pid}) has exited: stopping the worker")
    if not armed:
        threading.Thread(target=_poll_parent, args=(pid, POLL_PARENT_S), daemon=True,
                         name="replicate-launcher-watch").start()
    return pid


LOGS_PREFIX = "replicate-workers-"  # TMPDIR/replicate-workers-<launcher pid>-*: the ranks > 0's logs
FAILED = "FAILED"  # in a failed run's log folder: kept for its error (the sweep leaves it)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _sweep_worker_logs() -> None:
    """Remove the worker-log folders of launchers that are gone: a SIGKILLed launcher runs no cleanup, so its folder
    stayed in TMPDIR; the next launch takes it away."""
    for d in Path(tempfile.gettempdir()).glob(f"{LOGS_PREFIX}*-*"):
        pid = d.name[len(LOGS_PREFIX):].split("-", 1)[0]
        if d.is_dir() and pid.isdigit() and not _alive(int(pid)) and not (d / FAILED).exists():
            shutil.rmtree(d, ignore_errors=True)


def mark_error_said() -> None:
    """In DD-PPO rank 0 started by run_workers: note that this process prints the run's one error line itself."""
    path = os.environ.get(SAID)
    if path and os.environ.get("RANK") == "0":
        with contextlib.suppress(OSError):
            Path(path).touch()


def run_workers(args: list[str], workers: int, threads: int = 1, poll_s: float = 0.2,
                module: str = "replicate.cli") -> int:
    """Run `python -m <module> *args` as `workers` DD-PPO ranks (train_here_or_in_workers checks workers >= 1;
    `replicate bench train` runs replicate.bench); returns the first failed worker's exit code, or 0. Under
    `python -P` the workers get -P too, so that they import the same tree (scripts/bench_compare.sh)."""
    import logging
    import uuid

    from torch.distributed.elastic.multiprocessing.api import DefaultLogsSpecs, SignalException, Std
    from torch.distributed.elastic.multiprocessing.errors import ChildFailedError
    from torch.distributed.launcher.api import LaunchConfig, elastic_launch

    _sweep_worker_logs()
    logs = Path(tempfile.mkdtemp(prefix=f"{LOGS_PREFIX}{os.getpid()}-"))
    config = LaunchConfig(min_nodes=1, max_nodes=1, nproc_per_node=workers, run_id=str(uuid.uuid4()),
                          rdzv_backend="c10d", rdzv_endpoint="localhost:0", max_restarts=0,  # --standalone
                          monitor_interval=poll_s,
                          logs_specs=DefaultLogsSpecs(str(logs), redirects={r: Std.ALL for r in range(1, workers)}))
    said = logs / "rank0.said"  # rank 0 printed its error itself (mark_error_said): no second line from here
    env = {LAUNCHER_PID: str(os.getpid()),  # guard_launcher: the worker ends with this process
           SAID: str(said),
           "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", str(threads)),
           "GLOO_SOCKET_IFNAME": os.environ.get("GLOO_SOCKET_IFNAME", "lo")}  # one machine: gloo over loopback
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)  # the workers' environment is the launcher's
    quiet = logging.getLogger("torch.distributed.elastic")
    level, quiet.level = quiet.level, logging.CRITICAL  # its failure report: replaced by the worker's error line
    rc, rank, rank0 = 0, 0, None
    try:
        elastic_launch(config, sys.executable)(*(["-P"] if sys.flags.safe_path else []), "-m", module, *args)
    except ChildFailedError as e:
        rank, first = min(e.failures.items(), key=lambda kv: kv[1].timestamp)
        rc, rank0 = first.exitcode, e.failures.get(0)
    except SignalException as e:
        rc = 128 + int(e.sigval)
    except KeyboardInterrupt:
        rc = 130
    finally:
        quiet.level = level
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    if rc and rank and not said.is_file() and (rank0 is None or rank0.exitcode in (0, -signal.SIGTERM)):
        # rank 0 said nothing (both can fail on the same input, and rank 0 be stopped after its line, by then
        # printed: the file, not its exit code, says so):
        text = [ln for f in sorted(logs.glob(f"**/attempt_*/{rank}/*.log")) for ln in  # show the worker's error
                f.read_text(errors="replace").strip().splitlines()]
        errors = [line for line in text if line.startswith("error:")] or text[-1:]
        print(f"worker {rank}: {errors[-1] if errors else f'exited with code {rc}'} (log: {logs})",
              file=sys.stderr)
    if rc == 0:
        shutil.rmtree(logs, ignore_errors=True)  # kept only when a run failed, for its error
    else:
        (logs / FAILED).write_text(f"exit code {rc}\n")
    return rc


def exit_worker(code) -> None:
    """In a DD-PPO worker that run_workers or torchrun started: end the process now with `code` (SystemExit's: None
    is 0, a message 1), its output flushed, without the interpreter's teardown. That teardown destroys C++ objects
    whose threads may still run (gloo's, the store client's), and a joinable std::thread destroyed at exit aborts
    the process ("terminate called without an active exception", exit -6) after the run is done (docs/ddppo.md
    "Ending a run"). Everything a run keeps is closed by then: the log and checkpoints are written atomically,
    TensorBoard is closed. Outside a worker: nothing (the caller's SystemExit goes on)."""
    if not under_launcher():
        return
    rc = 0 if code is None else code if isinstance(code, int) else 1
    if code is not None and not isinstance(code, int):
        print(code, file=sys.stderr)
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(rc)


def command_args(command: str, config, sets, run_dir, resume: bool = False, seed: int | None = None) -> list[str]:
    """The `replicate.cli` arguments of a pretrain / train run, as each worker gets them."""
    args = [command, "--run-dir", str(run_dir)]
    if config is not None:
        args += ["--config", str(config)]
    for s in sets or []:
        args += ["--set", s]
    if seed is not None:
        args += ["--seed", str(seed)]
    return args + (["--resume"] if resume else [])


class WorkersFailed(Exception):
    """A worker run ended with a non-zero exit code; its error line is already on stderr (cli.main exits with rc)."""

    def __init__(self, rc: int):
        super().__init__(f"DD-PPO workers exited with code {rc}")
        self.rc = rc


def run_training(command: str, config, sets, run_dir, cfg, resume: bool = False, seed: int | None = None):
    """`replicate <command>` as cfg.train.workers worker processes; raises WorkersFailed on a failed worker."""
    rc = run_workers(command_args(command, config, sets, run_dir, resume, seed), cfg.train.workers, cfg.train.threads)
    if rc:
        raise WorkersFailed(rc)


def train_here_or_in_workers(command: str, config, sets, run_dir, cfg, resume: bool = False, progress=None,
                             seed: int | None = None):
    """The one place that decides: cfg.train.workers > 1 (and not already a worker) starts the worker processes,
    otherwise the run trains in this process (with `progress`, a callback per log record)."""
    if cfg.train.workers < 1:
        raise KitError(f"train.workers must be >= 1 (worker processes on this machine), got {cfg.train.workers}")
    if cfg.train.workers > 1 and not under_launcher():
        run_training(command, config, sets, run_dir, cfg, resume, seed)
        return None
    guard_launcher()  # a run_workers worker ends with its launcher
    from replicate.train.trainer import train

    return train(cfg, run_dir, command, resume, progress)
