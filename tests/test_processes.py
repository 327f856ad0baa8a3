"""Process-level behaviour of training runs, with real signals: DD-PPO workers end with their launcher (SIGKILL
included), a run directory refuses a second live writer and a killed run resumes (replicate/train/launch.py,
replicate/train/runs.py), and DD-PPO inside the real training loop with the straggler rule firing (docs/ddppo.md).
The exact resume after a SIGKILL is tests/test_train.py's. Linux only: the tests read /proc."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest
from procs import alive, children, cleanup, cli_env, log_records, processes_with, run_cli, set_args, start_cli, wait_for
from test_train import cfg_for, data  # noqa: F401  (the module-scoped scenes + episodes fixture)

from replicate.errors import KitError
from replicate.train import launch
from replicate.train.runs import read_log

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
GONE_S = 5.0  # a worker whose launcher was killed is gone within this


def test_killing_the_launcher_ends_its_ddppo_workers(data, tmp_path):  # noqa: F811
    _, sets = data
    run = tmp_path / "w"
    args = set_args([*sets, "agent.encoder=scratch", "train.workers=2", "train.total_frames=6400",
                     "train.checkpoint_every=1"])  # ~200 updates: still training when it is killed
    launcher = start_cli("train", *args, "--run-dir", str(run), stderr_path=tmp_path / "err.txt",
                         env=cli_env(TMPDIR=tmp_path))
    workers = []
    try:
        wait_for(lambda: log_records(run), 180, "the first log line")
        workers = children(launcher.pid, str(run))
        assert len(workers) == 2, (workers, (tmp_path / "err.txt").read_text())
        os.kill(launcher.pid, signal.SIGKILL)
        assert launcher.wait(10) == -signal.SIGKILL
        wait_for(lambda: not any(alive(p) for p in workers), GONE_S, "both workers to end with their launcher")
        assert not processes_with(str(run))
        size = (run / "log.jsonl").stat().st_size
        time.sleep(1.0)
        assert (run / "log.jsonl").stat().st_size == size  # nobody appends to the run any more
    finally:
        cleanup(launcher.pid, *workers, *processes_with(str(run)))


# a stand-in launcher (no torch, fast): starts one "worker" that calls guard_launcher, then waits
LAUNCHER = textwrap.dedent("""
    import os, subprocess, sys, time
    env = {**os.environ, "RANK": "1", "WORLD_SIZE": "2", "REPLICATE_LAUNCHER_PID": str(os.getpid())}
    worker = subprocess.Popen([sys.executable, "-c", sys.argv[1]], env=env)
    print(worker.pid, flush=True)
    time.sleep(60)
""")
WORKER = textwrap.dedent("""
    import sys, time
    from replicate.train import launch
    if sys.argv[1:] == ["poll"]:
        launch._die_with_parent = lambda sig=None: False  # as where prctl is not available
        launch.POLL_PARENT_S = 0.05
    launch.guard_launcher()
    print("guarded", flush=True)
    time.sleep(60)
""")


@pytest.mark.parametrize("mode", ["prctl", "poll"])
def test_a_guarded_worker_dies_with_its_killed_launcher(tmp_path, mode):
    code = WORKER.replace("sys.argv[1:]", repr([mode]))
    parent = subprocess.Popen([sys.executable, "-c", LAUNCHER, code], stdout=subprocess.PIPE, text=True,
                              env=cli_env())
    worker = None
    try:
        lines = sorted(parent.stdout.readline().strip() for _ in range(2))  # its pid, and the worker's "guarded"
        assert lines[1] == "guarded", lines
        worker = int(lines[0])
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait(5)
        wait_for(lambda: not alive(worker), GONE_S, f"the worker to end with its launcher ({mode})")
    finally:
        cleanup(parent.pid, *([worker] if worker else []))


def test_a_worker_whose_launcher_is_already_gone_stops_with_one_line():
    # its parent (this test) is not the launcher it was given: the launcher died before the worker got going
    code = textwrap.dedent("""
        from replicate.errors import KitError
        from replicate.train import launch
        try:
            launch.guard_launcher()
        except KitError as e:
            print("error:", e)
            raise SystemExit(2)
        print("guarded")
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=30,
                       env=cli_env(RANK=0, WORLD_SIZE=2, REPLICATE_LAUNCHER_PID=os.getpid() + 100000))
    assert r.returncode == 2, r
    assert r.stdout.splitlines() == [f"error: the launcher of this DD-PPO worker (pid {os.getpid() + 100000}) has "
                                     f"exited: stopping the worker"]


def test_workers_of_real_torchrun_are_not_guarded(monkeypatch):
    monkeypatch.setenv("RANK", "1")
    monkeypatch.delenv("REPLICATE_LAUNCHER_PID", raising=False)
    assert launch.guard_launcher() is None  # torchrun's agent looks after its workers
    monkeypatch.setenv("REPLICATE_LAUNCHER_PID", "x12")
    with pytest.raises(KitError, match="REPLICATE_LAUNCHER_PID"):
        launch.guard_launcher()


def stand_in_worker(tmp_path, monkeypatch, module: str, source: str) -> None:
    """`module` (its `source` in tmp_path) importable by run_workers' ranks, and their logs under tmp_path."""
    import tempfile

    (tmp_path / f"{module}.py").write_text(source)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))


# a stand-in worker module for run_workers: writes what its launcher gave it; rank 1 fails on request
ENV_WORKER = textwrap.dedent("""
    import json, os, sys
    keys = ("RANK", "LOCAL_RANK", "WORLD_SIZE", "MASTER_ADDR", "MASTER_PORT", "TORCHELASTIC_RUN_ID",
            "REPLICATE_LAUNCHER_PID", "OMP_NUM_THREADS")
    seen = {k: os.environ.get(k) for k in keys}
    seen["ppid"] = os.getppid()
    open(os.path.join(sys.argv[1], f"rank{seen['RANK']}.json"), "w").write(json.dumps(seen))
    if sys.argv[2:] == ["fail"] and seen["RANK"] == "1":
        print("error: rank 1 could not read its input", file=sys.stderr)
        sys.exit(2)
""")


def test_workers_are_started_as_torchrun_standalone_starts_them(tmp_path, monkeypatch, capfd):
    """run_workers starts its ranks with torchrun's own launcher (each has TORCHELASTIC_RUN_ID, the rank variables
    and this process as its parent, which guard_launcher needs); a rank > 0 that fails stops the run with its exit
    code and its one error line, and its log stays."""
    stand_in_worker(tmp_path, monkeypatch, "envworker", ENV_WORKER)
    import json

    assert launch.run_workers([str(tmp_path)], 2, threads=3, module="envworker") == 0
    seen = [json.loads((tmp_path / f"rank{r}.json").read_text()) for r in (0, 1)]
    assert [(s["RANK"], s["LOCAL_RANK"], s["WORLD_SIZE"]) for s in seen] == [("0", "0", "2"), ("1", "1", "2")]
    assert all(s["TORCHELASTIC_RUN_ID"] and s["MASTER_PORT"] for s in seen)  # the elastic launcher's rendezvous
    assert seen[0]["TORCHELASTIC_RUN_ID"] == seen[1]["TORCHELASTIC_RUN_ID"]
    assert all(s["ppid"] == os.getpid() and s["REPLICATE_LAUNCHER_PID"] == str(os.getpid()) for s in seen)
    assert all(s["OMP_NUM_THREADS"] == os.environ.get("OMP_NUM_THREADS", "3") for s in seen)
    assert "REPLICATE_LAUNCHER_PID" not in os.environ  # the launcher's own environment is as it was
    assert not list(tmp_path.glob("replicate-workers-*"))  # removed after a run without errors
    capfd.readouterr()
    assert launch.run_workers([str(tmp_path), "fail"], 2, module="envworker") == 2
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("worker 1: error: rank 1 could not read its input (log: "), err
    assert len(list(tmp_path.glob("replicate-workers-*/FAILED"))) == 1


# both ranks fail on the same input: rank 0 prints its line (as replicate.cli does) and is slow to exit, rank 1
# exits first, so the launcher stops rank 0 after its line was printed. Rank 1 waits for rank 0's mark first: under
# load rank 0's imports can take longer than rank 1's whole run, and a rank 0 stopped before its line is the other
# case (the launcher then says rank 1's line, as it should)
BOTH_FAIL = textwrap.dedent("""
    import os, sys, time
    from replicate.train.launch import SAID, mark_error_said
    if os.environ["RANK"] == "0":
        mark_error_said()
        print("error: no train episodes", file=sys.stderr, flush=True)
        time.sleep(30)
    deadline = time.time() + 60
    while not os.path.exists(os.environ[SAID]) and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)  # rank 0 prints right after its mark
    print("error: no train episodes", file=sys.stderr)
    sys.exit(2)
""")


def test_when_rank_0_printed_the_error_the_launcher_adds_no_line(tmp_path, monkeypatch, capfd):
    """The one-line rule when every rank fails on the same input and rank 1 is first: rank 0's own line, once;
    under load the launcher used to add rank 1's copy, since rank 0 (stopped by then) exited by SIGTERM."""
    stand_in_worker(tmp_path, monkeypatch, "bothfail", BOTH_FAIL)
    capfd.readouterr()
    assert launch.run_workers([], 2, module="bothfail") == 2
    err = [ln for ln in capfd.readouterr().err.splitlines() if ln.strip()]
    assert err == ["error: no train episodes"], err


def test_a_second_live_writer_is_refused_and_a_killed_run_resumes(data, tmp_path):  # noqa: F811
    import torch

    from replicate.train.trainer import train

    _, sets = data
    run = tmp_path / "r"
    base = [*sets, "agent.encoder=scratch", "train.checkpoint_every=1"]
    first = start_cli("train", *set_args(base + ["train.total_frames=64000"]), "--run-dir", str(run),
                      stderr_path=tmp_path / "err.txt")
    try:
        wait_for(lambda: (run / "checkpoint.pt").is_file() and log_records(run), 120, "the first checkpoint")
        line = (f"error: {run} is being written by another live process (pid {first.pid}): wait for it or pass "
                f"another --run-dir")
        r = run_cli("train", *set_args(base), "--run-dir", str(run), "--resume")
        assert (r.returncode, r.stderr.splitlines()) == (2, [line]), r.stderr
        # RunDir's own lock, taken before anything is written (config.yaml stays the live run's); without --resume
        # the lock is what refuses too, not "pass --resume"
        config = (run / "config.yaml").read_bytes()
        for resume in (True, False):
            with pytest.raises(KitError, match=f"another live process \\(pid {first.pid}\\)"):
                train(cfg_for(sets, "agent.encoder=scratch", "ppo.lr=0.001"), run, "train", resume=resume)
        assert (run / "config.yaml").read_bytes() == config
        os.kill(first.pid, signal.SIGKILL)
        first.wait(10)
        done = torch.load(run / "checkpoint.pt", weights_only=True)["frames"]
        r = run_cli("train", *set_args(base + [f"train.total_frames={done + 32}"]), "--run-dir", str(run), "--resume")
        assert r.returncode == 0, r.stderr[-3000:]
        log = read_log(run)
        assert [x["update"] for x in log] == list(range(1, len(log) + 1)) and log[-1]["frames"] == done + 32
    finally:
        cleanup(first.pid)


def ddppo_train_worker(rank, world, port, sets, run_dir, out_dir):
    """One DD-PPO worker of the real training loop (trainer.train), with the environment run_workers gives it;
    it records its rollout lengths (train's progress hook, called on every rank) and, at the end, its parameters."""
    import torch

    from replicate.config import load_config
    from replicate.train.trainer import train

    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), WORLD_SIZE=str(world), RANK=str(rank),
                      LOCAL_RANK=str(rank), GLOO_SOCKET_IFNAME="lo")
    seen = {"steps": []}

    def after_update(record, buf, steps, policy):
        seen["steps"].append(steps)
        seen["policy"] = policy

    train(load_config(None, sets), run_dir, "train", progress=after_update)
    torch.save({"steps": seen["steps"], "policy": seen["policy"].state_dict()}, os.path.join(out_dir, f"{rank}.pt"))


def test_ddppo_training_loop_with_stragglers_keeps_workers_identical_and_counts_every_frame(data, tmp_path):  # noqa: F811
    """2 workers in train() with the straggler rule firing (sync_frac 0.01: the first worker done cuts the other's
    rollout, from step 25 % on): every worker ends with the same parameters, bit for bit, as rank 0's checkpoint,
    and rank 0's log counts the frames of both workers, which differ when one was cut (docs/ddppo.md)."""
    import torch
    from test_ddppo import run_workers as spawn

    _, sets = data
    T, envs = 32, 2
    run = tmp_path / "d"
    cfg = [*sets, "agent.encoder=scratch", f"ppo.num_steps={T}", "train.sync_frac=0.01",
           "train.min_rollout_frac=0.25", "train.total_frames=1024", "train.checkpoint_every=100"]
    spawn(ddppo_train_worker, 2, cfg, str(run), str(tmp_path), timeout=240)
    w0, w1 = (torch.load(tmp_path / f"{r}.pt", weights_only=True) for r in (0, 1))
    log = read_log(run)
    assert len(w0["steps"]) == len(w1["steps"]) == len(log) >= 4
    cut = [u for u, (a, b) in enumerate(zip(w0["steps"], w1["steps"])) if min(a, b) < T]
    assert cut, (w0["steps"], w1["steps"])  # the rule fired
    assert all(T // 4 <= s <= T for s in w0["steps"] + w1["steps"])  # never before 25 % of the rollout
    got = [b["frames"] - a["frames"] for a, b in zip([{"frames": 0}, *log], log)]
    assert got == [envs * (a + b) for a, b in zip(w0["steps"], w1["steps"])]  # the sum over both workers
    ckpt = torch.load(run / "checkpoint.pt", weights_only=True)
    assert len(ckpt["rollouts"]) == 2  # both workers' env and rollout state, for an exact resume
    for k, v in w0["policy"].items():
        assert torch.equal(v, w1["policy"][k]) and torch.equal(v, ckpt["policy"][k]), k
