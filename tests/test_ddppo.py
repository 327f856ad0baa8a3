"""DD-PPO's distributed pieces (replicate/train/ddppo.py; docs/agent.md §5).

The two multi-process tests spawn 2 gloo workers on the CPU over loopback (127.0.0.1, a free port, lo),
each with a hard deadline, so they end by themselves.
"""

import os
import time

import pytest
import torch
import torch.distributed as dist
import torch.multiprocessing as mp
import torch.nn.functional as F

from replicate.agent.policy import Policy
from replicate.config import AgentConfig
from replicate.errors import KitError
from replicate.train import ddppo

torch.set_num_threads(1)


def free_port() -> int:
    """A free TCP port on the loopback for a test's own process group."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]

H = W = 32
TINY = dict(backbone_planes=8, hidden=32, visual_dim=32, flow_hidden=16, flow_dim=16, compression_channels="8",
            aux_hidden=16, goal_embed_dim=8, ib_hidden=16, latent_dim=8, combine_dim=8, trunk_dim=16,
            encoder="scratch", eval_z="zero")  # eval_z="zero": the forward pass has no randomness
T, N = 3, 4  # a fixed batch of 4 envs; each of the 2 workers owns 2 of them
WORKER_TIMEOUT_S = 60
DIST_ENV = ("WORLD_SIZE", "RANK", "LOCAL_RANK", "MASTER_ADDR", "MASTER_PORT")


# ---------------------------------------------------------------------------------------------- helpers
def run_workers(fn, world: int, *args, timeout: float = WORKER_TIMEOUT_S):
    """Spawn `world` processes running fn(rank, world, port, *args); kill them all at the deadline."""
    ctx = mp.start_processes(fn, args=(world, free_port(), *args), nprocs=world, join=False, start_method="spawn")
    deadline = time.monotonic() + timeout
    try:
        while not ctx.join(timeout=0.5):  # re-raises a worker's exception
            if time.monotonic() > deadline:
                raise TimeoutError(f"distributed workers still running after {timeout} s")
    finally:
        for p in ctx.processes:
            if p.is_alive():
                p.kill()
                p.join(5)


def join_group(rank: int, world: int, port: int) -> ddppo.DistInfo:
    """What torchrun would set, on loopback only."""
    torch.set_num_threads(1)
    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), WORLD_SIZE=str(world), RANK=str(rank),
                      LOCAL_RANK=str(rank), GLOO_SOCKET_IFNAME="lo")
    return ddppo.init_distributed("gloo", timeout_s=30)


def make_batch():
    g = torch.Generator().manual_seed(1234)
    masks = torch.ones(T, N)
    masks[0] = 0
    masks[2, 1] = 0  # one episode restarts inside the chunk
    return {"depth": torch.rand(T, N, H, W, 1, generator=g), "pointgoal": torch.randn(T, N, 2, generator=g) * 3,
            "prev_actions": torch.randint(0, 4, (T, N), generator=g), "masks": masks,
            "actions": torch.randint(0, 4, (T, N), generator=g)}


def loss_on(policy: Policy, batch: dict, envs: slice) -> torch.Tensor:
    """Cross-entropy on the given actions + value², averaged over time and the envs in `envs`."""
    obs = {"depth": batch["depth"][:, envs], "pointgoal": batch["pointgoal"][:, envs]}
    out = policy(obs, batch["prev_actions"][:, envs], batch["masks"][:, envs])
    ce = F.cross_entropy(out["logits"].flatten(0, 1), batch["actions"][:, envs].flatten())
    return ce + out["value"].pow(2).mean()


def grads(params) -> list:
    return [None if p.grad is None else p.grad.clone() for p in params]


# ---------------------------------------------------------------------------------------------- workers
def grad_worker(rank, world, port, out_dir):
    info = join_group(rank, world, port)
    assert (info.rank, info.world_size, info.backend) == (rank, world, "gloo") and ddppo.is_distributed()
    torch.manual_seed(rank)  # different initial weights on purpose ...
    policy = Policy(AgentConfig(**TINY), H, W)
    ddppo.broadcast_state(policy)  # ... until rank 0's are broadcast
    params = policy.trainable_parameters()
    half = N // world
    loss_on(policy, make_batch(), slice(rank * half, (rank + 1) * half)).backward()  # this worker's envs only
    ddppo.allreduce_grads(params)
    # a parameter that only rank 0 has a gradient for: its None on rank 1 counts as zeros
    lone = torch.nn.Parameter(torch.ones(3))
    if rank == 0:
        lone.grad = torch.full((3,), 4.0)
    ddppo.allreduce_grads([lone])
    stats = ddppo.allreduce_mean({"b": float(rank), "a": torch.tensor(2.0 * rank)})
    tensor = ddppo.allreduce_mean(torch.tensor([rank, 10.0 * rank]))
    torch.save({"state": policy.state_dict(), "grads": grads(params), "lone": lone.grad, "stats": stats,
                "tensor": tensor}, os.path.join(out_dir, f"{rank}.pt"))
    ddppo.cleanup()


def preempt_worker(rank, world, port, out_dir):
    join_group(rank, world, port)
    low = ddppo.Preemption(8, sync_frac=0.4, name="low")  # 1 finished > 0.4*2: the straggler stops
    paper = ddppo.Preemption(8, name="paper")  # sync_frac 0.6: 1 finished is not > 1.2
    low.start_rollout(), paper.start_rollout()
    dist.barrier()
    seen = {}
    if rank == 0:  # the fast worker finishes immediately
        low.finished(), paper.finished()
        dist.barrier()
    else:  # the straggler, with rank 0 already done
        dist.barrier()
        seen["low"] = [low.should_stop(s) for s in range(8)]
        seen["paper"] = [paper.should_stop(s) for s in range(8)]
        seen["count"] = low.num_finished()
        low.finished()
    dist.barrier()  # (the PPO update's all_reduce plays this role in training)
    low.start_rollout()  # rollout 2: a fresh key, nobody finished yet
    dist.barrier()
    if rank == 1:
        seen["next"] = [low.should_stop(s) for s in range(8)]
        seen["next_count"] = low.num_finished()
    torch.save(seen, os.path.join(out_dir, f"{rank}.pt"))
    dist.barrier()
    ddppo.cleanup()


def sum_worker(rank, world, port, out_dir):
    join_group(rank, world, port)
    frames = [8, 8, 7][rank]  # 3 workers, one preempted a step early: 23 frames in all
    old = int(ddppo.allreduce_mean(torch.tensor(float(frames))).item() * world)  # the trainer's former sum
    torch.save({"sum": ddppo.allreduce_sum(frames), "old": old}, os.path.join(out_dir, f"{rank}.pt"))
    ddppo.cleanup()


# ---------------------------------------------------------------------------------------------- multi-process tests
def test_allreduced_gradient_equals_full_batch_gradient(tmp_path):
    run_workers(grad_worker, 2, str(tmp_path))
    torch.manual_seed(0)  # rank 0's weights
    ref = Policy(AgentConfig(**TINY), H, W)
    params = ref.trainable_parameters()
    loss_on(ref, make_batch(), slice(0, N)).backward()  # mean over the whole batch = mean of the two halves
    want = grads(params)
    assert any(g is None for g in want) and any(g is not None for g in want)  # unused heads keep None
    for rank in (0, 1):
        got = torch.load(tmp_path / f"{rank}.pt")
        for k, v in ref.state_dict().items():  # broadcast_state: every worker holds rank 0's weights
            assert torch.equal(got["state"][k], v), k
        for g, w in zip(got["grads"], want, strict=True):
            assert (g is None) == (w is None)
            if w is not None:
                torch.testing.assert_close(g, w, atol=1e-5, rtol=1e-5)
        torch.testing.assert_close(got["lone"], torch.full((3,), 2.0))  # (4 + 0) / 2
        assert got["stats"] == {"a": torch.tensor(1.0), "b": 0.5} and isinstance(got["stats"]["b"], float)
        torch.testing.assert_close(got["tensor"], torch.tensor([0.5, 5.0]))


def test_two_worker_preemption_over_gloo(tmp_path):
    run_workers(preempt_worker, 2, str(tmp_path))
    seen = torch.load(tmp_path / "1.pt")
    assert seen["count"] == 1
    assert seen["low"] == [False, False] + [True] * 6  # never before 25 % of 8 steps, then stop
    assert seen["paper"] == [False] * 8  # 2 workers at sync_frac 0.6: one finished worker is not enough
    assert seen["next"] == [False] * 8 and seen["next_count"] == 0  # rollout 2 starts from a clean count


def test_allreduce_sum_is_exact_where_the_mean_times_world_size_is_not(tmp_path):
    run_workers(sum_worker, 3, str(tmp_path))
    for rank in range(3):
        got = torch.load(tmp_path / f"{rank}.pt")
        assert got["sum"] == 23  # what every worker counts
        assert got["old"] == 22  # float32 23/3 * 3 = 22.99999... truncated: a frame lost per such update


# ---------------------------------------------------------------------------------------------- one process
def test_a_rollout_is_never_cut_before_its_first_step():
    store = dist.HashStore()
    fast, slow = (ddppo.Preemption(8, sync_frac=0.01, min_frac=0.0, store=store, world_size=2) for _ in range(2))
    fast.start_rollout(), slow.start_rollout()
    fast.finished()
    assert not slow.should_stop(0) and slow.should_stop(1)  # step 0 would leave PPO no step to train on
    assert not ddppo.preempt(0, 8, 1, 2, 0.01, 0.0) and ddppo.preempt(1, 8, 1, 2, 0.01, 0.0)
    with pytest.raises(AssertionError, match="steps"):  # what a cut at step 0 did to the trainer
        from replicate.train.rollouts import RolloutBuffer
        RolloutBuffer(8, 2, {"x": (1,)}, {}).compute_returns(torch.zeros(2), 0.99, 0.95, 0)
    with pytest.raises(AssertionError):
        ddppo.allreduce_sum(2.5)
    assert ddppo.allreduce_sum(7) == 7 and ddppo.gather_to_main({"a": 1}) == [{"a": 1}]  # one process


def test_preempt_rule_with_five_workers():
    num_steps, world = 20, 5
    for step in range(num_steps):
        for done in range(world + 1):
            want = step >= 5 and done > 3  # 25 % of 20 steps; more than 0.6*5 = 3 finished
            assert ddppo.preempt(step, num_steps, done, world) is want, (step, done)


def test_preemption_store_with_five_simulated_workers():
    store = dist.HashStore()  # one in-process store shared by 5 simulated workers
    workers = [ddppo.Preemption(20, store=store, world_size=5) for _ in range(5)]
    for w in workers:
        w.start_rollout()
    for w in workers[:3]:
        w.finished()
    workers[0].finished()  # counted once per rollout
    assert workers[4].num_finished() == 3 and not workers[4].should_stop(19)  # 3 is not > 3
    workers[3].finished()
    assert not workers[4].should_stop(4) and workers[4].should_stop(5)  # 4 > 3, from step 25 % on
    # the fast workers move on to rollout 2 (and one finishes it) while worker 4 is still in rollout 1
    for w in workers[:4]:
        w.start_rollout()
    workers[0].finished()
    assert workers[4].num_finished() == 4 and workers[4].should_stop(5)  # rollout 1's count is untouched
    assert workers[1].num_finished() == 1 and not workers[1].should_stop(19)  # rollout 2 started clean
    workers[4].finished()
    for w in workers:  # rollout 3 deletes rollout 1's key
        while w.rollout < 3:
            w.start_rollout()
    assert workers[0].num_finished() == 0
    assert not store.check(["ddppo/preempt/done/1"])


def test_single_process_never_stops_early(monkeypatch):
    for k in DIST_ENV:
        monkeypatch.delenv(k, raising=False)
    for p in (ddppo.Preemption(96), ddppo.Preemption(96, store=dist.HashStore(), world_size=1)):
        p.start_rollout()
        p.finished()
        assert not any(p.should_stop(s) for s in range(96)) and p.num_finished() == 0
    assert not ddppo.preempt(95, 96, 1, 1)


def test_preemption_bad_input():
    for kw in ({"num_steps": 0}, {"num_steps": 8, "sync_frac": 0.0}, {"num_steps": 8, "min_frac": 1.5},
               {"num_steps": 8, "world_size": 0}):
        with pytest.raises(AssertionError):  # config.TrainConfig rejects the user-facing values
            ddppo.Preemption(**kw)
    with pytest.raises(AssertionError):
        ddppo.Preemption(8).finished()  # before start_rollout()


def test_worker_seed():
    assert ddppo.worker_seed(100, 0, 4) == 100
    assert ddppo.worker_seed(100, 3, 4) == 112
    # docs/agent.md §5: 100 + rank*NUM_PROCESSES + env index gives every env of every worker its own seed
    seeds = [ddppo.worker_seed(100, r, 6) + i for r in range(8) for i in range(6)]
    assert seeds == list(range(100, 148))
    for bad in ((100, -1, 4), (100, 0, 0), (1.5, 0, 4)):
        with pytest.raises(KitError):
            ddppo.worker_seed(*bad)


def test_init_distributed_without_env_vars_is_single_process(monkeypatch):
    for k in DIST_ENV:
        monkeypatch.delenv(k, raising=False)
    info = ddppo.init_distributed()
    assert (info.rank, info.world_size, info.local_rank, info.backend) == (0, 1, 0, "none")
    assert not dist.is_initialized() and not ddppo.is_distributed()
    # every collective is a no-op in one process
    p = torch.nn.Parameter(torch.ones(2))
    p.grad = torch.tensor([1.0, 3.0])
    ddppo.allreduce_grads([p])
    assert torch.equal(p.grad, torch.tensor([1.0, 3.0]))
    assert ddppo.allreduce_mean({"x": 2.0}) == {"x": 2.0}
    ddppo.broadcast_state(torch.nn.Linear(2, 2))
    ddppo.cleanup()
    assert not dist.is_initialized()


def test_init_distributed_bad_input(monkeypatch):
    for k in DIST_ENV:
        monkeypatch.delenv(k, raising=False)
    with pytest.raises(KitError):
        ddppo.init_distributed("mpi")
    monkeypatch.setenv("WORLD_SIZE", "2")
    with pytest.raises(KitError, match="RANK"):  # only one of the two
        ddppo.init_distributed()
    monkeypatch.setenv("RANK", "0")
    with pytest.raises(KitError, match="MASTER_ADDR"):
        ddppo.init_distributed()
    monkeypatch.setenv("MASTER_ADDR", "127.0.0.1")
    monkeypatch.setenv("MASTER_PORT", "1")
    monkeypatch.setenv("RANK", "2")
    with pytest.raises(KitError, match="WORLD_SIZE"):  # rank out of range
        ddppo.init_distributed()
    if not torch.cuda.is_available():
        monkeypatch.setenv("RANK", "0")
        with pytest.raises(KitError, match="nccl"):
            ddppo.init_distributed("nccl")
    assert not dist.is_initialized()
