"""DD-PPO's distributed pieces (Wijmans et al. 2020; docs/agent.md §5), CleanRL-style: one small file.

Every worker runs its own envs and its own rollout, then all workers average their gradients before each
optimizer step (decentralized: no parameter server). The pieces:

  init_distributed()   torchrun env vars -> default process group (NCCL on GPU, gloo on CPU), or 1 process
  worker_seed()        docs/agent.md §5 "Seed": 100 + rank*NUM_PROCESSES + env index (the env adds its index)
  broadcast_state()    all workers start from rank 0's weights
  allreduce_grads()    the gradient average; pass it as `grad_hook` to the PPO update
  allreduce_mean()     averaged logging statistics (rank 0 logs and checkpoints)
  allreduce_sum()      an exact integer sum over workers (the frames of an update)
  gather_to_main()     every worker's object on rank 0 (its env and rollout state, for the checkpoint)
  Preemption           DD-PPO's straggler rule: sync_frac 0.6, never before 25 % of the rollout

Single process (no torchrun): every function is a no-op and Preemption never stops a rollout early.
"""

from __future__ import annotations

import datetime
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import torch
import torch.distributed as dist
from torch import nn

from replicate.errors import KitError

BACKENDS = ("auto", "nccl", "gloo")
SYNC_FRAC = 0.6  # docs/agent.md §5: DD-PPO sync_frac
MIN_FRAC = 0.25  # docs/agent.md §5: a worker is preempted only after 25 % of its rollout


# ---------------------------------------------------------------------------------------------- process group
@dataclass
class DistInfo:
    rank: int
    world_size: int
    local_rank: int
    device: torch.device
    backend: str  # "nccl", "gloo", or "none" (single process)


def _env_int(name: str) -> int:
    value = os.environ[name]
    if not value.strip().isdigit():
        raise KitError(f"environment variable {name} must be a non-negative integer, got {value!r}")
    return int(value)


def init_distributed(backend: str = "auto", timeout_s: float | None = None) -> DistInfo:
    """Join the job torchrun started (WORLD_SIZE, RANK, LOCAL_RANK, MASTER_ADDR, MASTER_PORT), else 1 process.

    backend "auto" = NCCL when CUDA is available, else gloo. The device is cuda:LOCAL_RANK for NCCL and the CPU
    for gloo. Without WORLD_SIZE/RANK nothing is initialised and a single-process DistInfo is returned.
    """
    if backend not in BACKENDS:
        raise KitError(f"distributed backend must be one of {BACKENDS}, got {backend!r}")
    have = [k for k in ("WORLD_SIZE", "RANK") if k in os.environ]
    if not have:  # plain `python -m replicate.cli train`: one worker, nothing to initialise
        device = torch.device("cuda", 0) if backend != "gloo" and torch.cuda.is_available() else torch.device("cpu")
        return DistInfo(0, 1, 0, device, "none")
    if len(have) == 1:
        raise KitError(f"only {have[0]} is set: launch with torchrun, which sets both WORLD_SIZE and RANK")
    missing = [k for k in ("MASTER_ADDR", "MASTER_PORT") if k not in os.environ]
    if missing:
        raise KitError(f"WORLD_SIZE/RANK are set but {', '.join(missing)} is not: launch with torchrun")
    rank, world = _env_int("RANK"), _env_int("WORLD_SIZE")
    local = _env_int("LOCAL_RANK") if "LOCAL_RANK" in os.environ else 0
    if world < 1 or rank >= world:
        raise KitError(f"RANK={rank} must be < WORLD_SIZE={world}")
    if backend == "auto":
        backend = "nccl" if torch.cuda.is_available() else "gloo"
    if backend == "nccl":
        if not torch.cuda.is_available():
            raise KitError("backend 'nccl' needs CUDA; use 'gloo' (or 'auto') on CPU")
        if local >= torch.cuda.device_count():
            raise KitError(f"LOCAL_RANK={local} but only {torch.cuda.device_count()} GPU(s) are visible")
        device = torch.device("cuda", local)
        torch.cuda.set_device(device)  # NCCL: one GPU per process
    else:
        device = torch.device("cpu")
    if not dist.is_initialized():
        kwargs = {} if timeout_s is None else {"timeout": datetime.timedelta(seconds=timeout_s)}
        dist.init_process_group(backend, init_method="env://", rank=rank, world_size=world, **kwargs)
    return DistInfo(rank, world, local, device, backend)


def is_distributed() -> bool:
    """True inside an initialised process group with more than one worker."""
    return dist.is_available() and dist.is_initialized() and dist.get_world_size() > 1


def cleanup():
    """Leave the process group: every worker first waits for the others (rank 0 may still be writing the final
    checkpoint), so none tears its connections down while a peer still uses them (docs/ddppo.md "Ending a run")."""
    if dist.is_available() and dist.is_initialized():
        if dist.get_world_size() > 1:
            dist.barrier()
        dist.destroy_process_group()


def worker_seed(seed: int, rank: int, num_envs: int) -> int:
    """docs/agent.md §5 "Seed": seed + rank*NUM_PROCESSES (the authors' envs then add their index; the kit's env
    spawns one generator per env from this seed, docs/ddppo.md)."""
    for name, v, lo in (("seed", seed, 0), ("rank", rank, 0), ("num_envs", num_envs, 1)):
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise KitError(f"worker_seed: {name} must be an integer >= {lo}, got {v!r}")
    return seed + rank * num_envs


def _comm_device() -> torch.device:
    """Where collective buffers must live: the current GPU for NCCL, the CPU for gloo."""
    if dist.get_backend() == "nccl":
        return torch.device("cuda", torch.cuda.current_device())
    return torch.device("cpu")


# ---------------------------------------------------------------------------------------------- collectives
@torch.no_grad()
def broadcast_state(module: nn.Module):
    """Copy rank 0's parameters and buffers to every worker (all workers must start identical)."""
    if not is_distributed():
        return
    dev = _comm_device()
    for t in [*module.parameters(), *module.buffers()]:
        buf = t.data.to(dev)
        dist.broadcast(buf, src=0)
        if buf is not t.data:
            t.data.copy_(buf)


@torch.no_grad()
def allreduce_grads(parameters: Iterable[nn.Parameter] | nn.Module):
    """DD-PPO's synchronous step: every gradient becomes the mean over workers.

    All gradients (plus one "has a grad" flag per parameter) go into one flat buffer and one all_reduce
    (one per dtype/device if these are mixed). A parameter whose grad is None counts as zeros; it stays None
    only if it is None on every worker, so all workers end with the same grads and the same optimizer state.
    """
    if not is_distributed():
        return
    params = list(parameters.parameters() if isinstance(parameters, nn.Module) else parameters)
    world, dev = dist.get_world_size(), _comm_device()
    groups: dict[tuple, list[nn.Parameter]] = {}
    for p in params:
        groups.setdefault((p.dtype, p.device), []).append(p)
    for (dtype, _), group in sorted(groups.items(), key=lambda kv: str(kv[0])):  # same order on every rank
        flat = torch.cat([(p.grad if p.grad is not None else torch.zeros_like(p)).reshape(-1).to(dev)
                          for p in group] + [torch.tensor([float(p.grad is not None) for p in group],
                                                          dtype=dtype, device=dev)])
        dist.all_reduce(flat, op=dist.ReduceOp.SUM)
        flat[:-len(group)] /= world
        had_grad = flat[-len(group):].tolist()
        offset = 0
        for p, flag in zip(group, had_grad):
            n = p.numel()
            if flag > 0:  # some worker had a gradient
                g = flat[offset:offset + n].view_as(p).to(p.device)
                if p.grad is None:
                    p.grad = g.clone()
                else:
                    p.grad.copy_(g)
            offset += n


@torch.no_grad()
def allreduce_mean(value: torch.Tensor | Mapping[str, float | torch.Tensor]):
    """Mean over workers of a tensor, or of a dict of numbers / scalar tensors (logging statistics).

    A dict comes back with the same keys: floats for numbers, tensors for tensors. Every worker must pass the
    same keys. Single process: returned unchanged.
    """
    if not is_distributed():
        return value
    world, dev = dist.get_world_size(), _comm_device()
    if isinstance(value, torch.Tensor):
        buf = value.detach().to(dev, torch.float64 if not value.is_floating_point() else value.dtype).clone()
        dist.all_reduce(buf, op=dist.ReduceOp.SUM)
        return (buf / world).to(value.device)
    assert isinstance(value, Mapping), f"allreduce_mean takes a tensor or a dict of numbers, got {type(value)}"
    keys = sorted(value)  # dict order may differ between ranks; sorted keys do not
    buf = torch.tensor([float(value[k]) for k in keys], dtype=torch.float64, device=dev)
    dist.all_reduce(buf, op=dist.ReduceOp.SUM)
    buf = (buf / world).cpu()
    return {k: (torch.tensor(buf[i].item()) if isinstance(value[k], torch.Tensor) else buf[i].item())
            for i, k in enumerate(keys)}


def allreduce_sum(value: int) -> int:
    """Sum over workers of an integer, exact (int64). The frames of an update are this sum: the mean times the
    world size in float32 is exact only when the mean is (e.g. 2 workers), not for 23 frames over 3 workers."""
    assert isinstance(value, int) and not isinstance(value, bool), f"allreduce_sum takes an integer, got {value!r}"
    if not is_distributed():
        return value
    buf = torch.tensor([value], dtype=torch.int64, device=_comm_device())
    dist.all_reduce(buf, op=dist.ReduceOp.SUM)
    return int(buf.item())


def mean_over_workers(x: float) -> float:
    """The mean of a number over workers (elapsed time, so every rank gets the same beta and lr)."""
    return float(allreduce_mean(torch.tensor(float(x), dtype=torch.float64)))
def gather_to_main(obj) -> list | None:
    """[rank 0's obj, rank 1's obj, ...] on rank 0, None on the others; [obj] in a single process. Every worker
    must call it (a collective). Keep tensors in obj on the CPU: they are pickled."""
    if not is_distributed():
        return [obj]
    out = [None] * dist.get_world_size() if dist.get_rank() == 0 else None
    dist.gather_object(obj, out, dst=0)
    return out


# ---------------------------------------------------------------------------------------------- preemption
def preempt(step: int, num_steps: int, num_finished: int, world_size: int,
            sync_frac: float = SYNC_FRAC, min_frac: float = MIN_FRAC) -> bool:
    """DD-PPO's straggler rule (Wijmans et al. 2020 §4; habitat-baselines ppo_trainer):

    stop this worker's rollout at loop index `step` iff step >= min_frac*num_steps (never before 25 % of the
    rollout) and more than sync_frac*world_size workers have finished theirs. One worker never stops early, and
    no worker stops before its first step (step 0), even with min_frac 0: PPO needs at least one step.
    """
    if world_size <= 1:
        return False
    return step >= max(1.0, min_frac * num_steps) and num_finished > sync_frac * world_size


class Preemption:
    """The straggler rule across workers, counted in a torch.distributed key-value store.

    Store: by default the process group's own store (`dist.distributed_c10d._get_default_store()`, the
    TCPStore that torchrun's env:// rendezvous created), under a PrefixStore "ddppo/<name>"; no all_reduce
    is needed, so a worker can poll it every step. Pass `store=` (e.g. a dist.HashStore) and `world_size=`
    to simulate several workers in one process.

    Use, on every worker:  p.start_rollout();  for step in range(num_steps): collect; if p.should_stop(step):
    break;  p.finished();  PPO update (whose all_reduce keeps workers in lockstep between rollouts).

    Keys: the count for rollout k lives under "done/<k>", so a fast worker that starts rollout k+1 cannot
    reset or add to the count a slow worker is still reading for rollout k (habitat-baselines instead resets
    one "num_done" key at every update). Rollout k-2's key is deleted when rollout k starts: by then every
    worker has passed rollout k-1's gradient all_reduce, so nobody reads it any more.
    """

    def __init__(self, num_steps: int, sync_frac: float = SYNC_FRAC, min_frac: float = MIN_FRAC, *,
                 store: dist.Store | None = None, world_size: int | None = None, name: str = "preempt"):
        # config.TrainConfig / PPOConfig check the values a user sets; these are the caller's contract
        assert isinstance(num_steps, int) and not isinstance(num_steps, bool) and num_steps >= 1, num_steps
        assert 0.0 < sync_frac <= 1.0 and 0.0 <= min_frac <= 1.0, (sync_frac, min_frac)
        self.num_steps, self.sync_frac, self.min_frac = num_steps, sync_frac, min_frac
        if store is None and is_distributed():
            store = dist.distributed_c10d._get_default_store()
        self.world_size = world_size if world_size is not None else (dist.get_world_size() if is_distributed() else 1)
        assert isinstance(self.world_size, int) and self.world_size >= 1, world_size
        self.store = dist.PrefixStore(f"ddppo/{name}", store) if store is not None and self.world_size > 1 else None
        self.rollout, self._done = 0, False

    def _key(self, rollout: int | None = None) -> str:
        return f"done/{self.rollout if rollout is None else rollout}"

    def start_rollout(self):
        """A fresh count for the next rollout (a new key, see the class docstring)."""
        self.rollout += 1
        self._done = False
        if self.store is not None:
            self.store.add(self._key(), 0)  # create it at 0
            if self.rollout > 2:
                self.store.delete_key(self._key(self.rollout - 2))

    def finished(self):
        """This worker has collected its rollout (full or preempted); counted once per rollout."""
        assert self.rollout > 0, "Preemption.finished() called before start_rollout()"
        if self.store is not None and not self._done:
            self.store.add(self._key(), 1)
        self._done = True

    def num_finished(self) -> int:
        """Workers that have finished the current rollout (0 in a single process)."""
        return self.store.add(self._key(), 0) if self.store is not None else 0

    def should_stop(self, step: int) -> bool:
        """Preempt this straggler at loop index `step`? (the store is only asked once step >= min_frac*num_steps)"""
        if self.store is None or step < max(1.0, self.min_frac * self.num_steps):
            return False
        return preempt(step, self.num_steps, self.num_finished(), self.world_size, self.sync_frac, self.min_frac)
