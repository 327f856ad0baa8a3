"""Rollout storage for recurrent PPO, time-major (CleanRL / habitat-baselines `RolloutStorage` style).

Index convention, T = num_steps, N = num_envs:
  obs[k]        (T+1, N, ...)  obs[t] is what the agent sees at step t; obs[T] seeds the next rollout
  prev_actions  (T+1, N) long  the action taken before step t (0 where masks[t] = 0; the policy ignores it there)
  masks         (T+1, N) float masks[t] = 0 iff step t is the first step of an episode
  actions, log_probs, rewards (T, N)   step t's action a_t ~ pi(.|obs[t]), its log-prob and the reward r_t
  values        (T+1, N)       V(obs[t]); values[steps] = the bootstrap value set by compute_returns
  returns, advantages (T, N)   filled by compute_returns (GAE)
  state0        the recurrent state before step 0 (Policy.initial_state layout), no gradient

`insert(t, ...)` writes step t and the inputs of step t+1: masks[t+1] = 1 - done_t, prev_actions[t+1] = a_t.
The env auto-resets, so obs[t+1] is the next episode's first observation where done_t; the time-limit
truncation is treated as terminal through the mask, as habitat-baselines does (docs/agent.md §5).

`steps` (default T) lets a DD-PPO worker that was preempted (docs/agent.md §5 sync_frac 0.6) use only the first
`steps` steps of its rollout.
"""

from __future__ import annotations

import numbers

import numpy as np
import torch

from replicate.errors import KitError

# which axis of each recurrent-state tensor indexes the environment (Policy.initial_state layout)
STATE_ENV_DIM = {"h": 1, "c": 1, "prev_visual": 0}


def _is_int(x) -> bool:
    return isinstance(x, numbers.Integral) and not isinstance(x, bool)


def _as_tensor(x, dtype, device) -> torch.Tensor:
    return torch.as_tensor(x).to(device=device, dtype=dtype)


class RolloutBuffer:
    def __init__(self, num_steps: int, num_envs: int, obs_shapes: dict[str, tuple],
                 state_template: dict[str, torch.Tensor], device: torch.device | str | None = None):
        assert _is_int(num_steps) and num_steps >= 1 and _is_int(num_envs) and num_envs >= 1 and obs_shapes
        T, N = num_steps, num_envs
        self.num_steps, self.num_envs = T, N
        first = next(iter(state_template.values()), None)
        self.device = torch.device(device) if device is not None else (
            first.device if first is not None else torch.device("cpu"))
        dev = self.device
        self.obs = {k: torch.zeros(T + 1, N, *tuple(shape), device=dev) for k, shape in obs_shapes.items()}
        self.prev_actions = torch.zeros(T + 1, N, dtype=torch.long, device=dev)
        self.masks = torch.zeros(T + 1, N, device=dev)
        self.actions = torch.zeros(T, N, dtype=torch.long, device=dev)
        self.log_probs = torch.zeros(T, N, device=dev)
        self.rewards = torch.zeros(T, N, device=dev)
        self.values = torch.zeros(T + 1, N, device=dev)
        self.returns = torch.zeros(T, N, device=dev)
        self.advantages = torch.zeros(T, N, device=dev)
        for k, v in state_template.items():
            d = STATE_ENV_DIM.get(k, 0)
            assert v.dim() > d and v.shape[d] == N, f"state_template[{k!r}] must have {N} envs on dim {d}"
        self.state0 = {k: v.detach().to(dev).clone() for k, v in state_template.items()}

    # ------------------------------------------------------------------ helpers
    def _steps(self, steps: int | None) -> int:
        steps = self.num_steps if steps is None else steps
        assert _is_int(steps) and 1 <= steps <= self.num_steps, f"steps must be in 1..{self.num_steps}, got {steps!r}"
        return int(steps)

    def _put_obs(self, index: int, obs: dict):
        missing = sorted(set(self.obs) - set(obs))
        assert not missing, f"observations lack {missing} (the buffer stores {sorted(self.obs)})"
        for k, buf in self.obs.items():
            x = _as_tensor(obs[k], buf.dtype, self.device)
            assert tuple(x.shape) == tuple(buf.shape[1:]), f"observation {k!r} must be {tuple(buf.shape[1:])}"
            buf[index].copy_(x)

    def _detached_state(self, state: dict) -> dict:
        return {k: v.detach().to(self.device).clone() for k, v in state.items()}

    # ------------------------------------------------------------------ filling
    def set_first(self, obs: dict, state: dict | None = None):
        """The very first observations (after env.reset) at index 0: masks[0] = 0, prev_actions[0] = 0."""
        self._put_obs(0, obs)
        self.masks[0] = 0.0
        self.prev_actions[0] = 0
        if state is not None:
            self.state0 = self._detached_state(state)
        else:
            self.state0 = {k: torch.zeros_like(v) for k, v in self.state0.items()}

    def insert(self, t: int, actions, log_probs, values, rewards, dones, next_obs: dict):
        """Step t's outputs; then obs[t+1] = next_obs, masks[t+1] = 1 - dones, prev_actions[t+1] = actions."""
        assert _is_int(t) and 0 <= t < self.num_steps, f"insert index t must be in 0..{self.num_steps - 1}, got {t!r}"
        dev = self.device
        a = _as_tensor(actions, torch.long, dev).reshape(self.num_envs)
        self.actions[t] = a
        self.log_probs[t] = _as_tensor(log_probs, torch.float32, dev).reshape(self.num_envs)
        self.values[t] = _as_tensor(values, torch.float32, dev).reshape(self.num_envs)
        self.rewards[t] = _as_tensor(rewards, torch.float32, dev).reshape(self.num_envs)
        done = _as_tensor(dones, torch.bool, dev).reshape(self.num_envs)
        self._put_obs(t + 1, next_obs)
        self.masks[t + 1] = 1.0 - done.float()  # 0 = obs[t+1] starts a new episode (terminated | truncated)
        self.prev_actions[t + 1] = a

    # ------------------------------------------------------------------ GAE
    @torch.no_grad()
    def compute_returns(self, next_value, gamma: float, lam: float, steps: int | None = None):
        """GAE (Schulman et al. 2016), docs/agent.md §5 gamma = 0.99, lambda = 0.95, over the first `steps` steps:

          delta_t = r_t + gamma * V_{t+1} * m_{t+1} - V_t
          A_t     = delta_t + gamma * lambda * m_{t+1} * A_{t+1},   A_steps = 0
          R_t     = A_t + V_t
        with V_steps = next_value (the bootstrap) and m_{t+1} = masks[t+1] = 1 - done_t.
        """
        steps = self._steps(steps)
        self.values[steps] = _as_tensor(next_value, torch.float32, self.device).reshape(self.num_envs)
        gae = torch.zeros(self.num_envs, device=self.device)
        for t in reversed(range(steps)):
            m_next = self.masks[t + 1]
            delta = self.rewards[t] + gamma * self.values[t + 1] * m_next - self.values[t]
            gae = delta + gamma * lam * m_next * gae
            self.advantages[t] = gae
        self.returns[:steps] = self.advantages[:steps] + self.values[:steps]

    # ------------------------------------------------------------------ minibatches
    def minibatches(self, num_minibatches: int, steps: int | None = None, generator: torch.Generator | None = None):
        """Recurrent minibatches split by environment (habitat-baselines `recurrent_generator`, docs/agent.md §5):
        each holds the full first-`steps` sequences of N / num_minibatches envs, the env order shuffled."""
        steps = self._steps(steps)
        N = self.num_envs
        assert _is_int(num_minibatches) and num_minibatches >= 1 and N % num_minibatches == 0, \
            f"num_envs ({N}) must be divisible by num_minibatches ({num_minibatches}) (config.PPOConfig checks it)"
        per = N // num_minibatches
        dev = generator.device if generator is not None else torch.device("cpu")
        perm = torch.randperm(N, generator=generator, device=dev).to(self.device)
        # with a frozen backbone's map stored the policy never reads the depth images: they are not gathered
        keys = [k for k in self.obs if not (k == "depth" and "backbone_features" in self.obs)]
        for b in range(num_minibatches):
            idx = perm[b * per:(b + 1) * per]
            yield {
                "obs": {k: self.obs[k][:steps, idx] for k in keys},
                "prev_actions": self.prev_actions[:steps, idx],
                "masks": self.masks[:steps, idx],
                "actions": self.actions[:steps, idx],
                "log_probs": self.log_probs[:steps, idx],
                "values": self.values[:steps, idx],
                "returns": self.returns[:steps, idx],
                "advantages": self.advantages[:steps, idx],
                "state0": {k: v.index_select(STATE_ENV_DIM.get(k, 0), idx) for k, v in self.state0.items()},
            }

    # ------------------------------------------------------------------ checkpoints
    def first_step(self) -> dict:
        """What the next rollout starts from (index 0 of obs / prev_actions / masks, and state0), on the CPU: with
        the env's state it lets a resumed run continue exactly where the checkpoint was taken."""
        return {"obs": {k: v[0].cpu().clone() for k, v in self.obs.items()},
                "prev_actions": self.prev_actions[0].cpu().clone(), "masks": self.masks[0].cpu().clone(),
                "state0": {k: v.cpu().clone() for k, v in self.state0.items()}}

    def check_first_step(self, first: dict):
        """KitError unless `first` (a first_step()) fits this buffer: the same observations, envs, recurrent state."""
        def shapes(d):
            return {k: tuple(v.shape) for k, v in d.items()}
        ok = isinstance(first, dict) and shapes(first["obs"]) == shapes({k: v[0] for k, v in self.obs.items()}) \
            and shapes(first["state0"]) == shapes(self.state0) and tuple(first["masks"].shape) == (self.num_envs,)
        if not ok:
            raise KitError("the saved rollout does not fit this rollout buffer (another config or env count)")

    def load_first_step(self, first: dict) -> dict:
        """Restore first_step(); returns the recurrent state (on the buffer's device). KitError if it does not fit
        (another observation set, env count or recurrent layout)."""
        self.check_first_step(first)
        for k, v in first["obs"].items():
            self.obs[k][0].copy_(v.to(self.device, self.obs[k].dtype))
        self.prev_actions[0].copy_(first["prev_actions"].to(self.device))
        self.masks[0].copy_(first["masks"].to(self.device))
        self.state0 = {k: v.to(self.device).clone() for k, v in first["state0"].items()}
        return {k: v.clone() for k, v in self.state0.items()}

    # ------------------------------------------------------------------ next rollout
    def after_update(self, last_state: dict, steps: int | None = None):
        """Index `steps` (default T) of obs / prev_actions / masks becomes index 0; state0 = last_state (detached)."""
        steps = self._steps(steps)
        for v in self.obs.values():
            v[0].copy_(v[steps])
        self.prev_actions[0].copy_(self.prev_actions[steps])
        self.masks[0].copy_(self.masks[steps])
        self.state0 = self._detached_state(last_state)


def to_torch(obs: dict, device=None) -> dict:
    return {k: torch.from_numpy(np.ascontiguousarray(v)).to(device) for k, v in obs.items()}


def observe(obs: dict, policy, device=None) -> dict:
    """The env's observations as tensors for `policy` (an agent.policy.Policy); with a frozen backbone also its map,
    computed once per frame here so the PPO epochs do not run the backbone again
    (docs/agent.md §2 "Pretrained, frozen encoder")."""
    out = to_torch(obs, device)
    if policy.encoder.frozen:
        with torch.inference_mode():
            out["backbone_features"] = policy.encoder.features(out["depth"])
    return out
