"""The paper's agent: Policy, configured by config.AgentConfig (docs/agent.md §2 rows 1-15, §3, §11).

Policy.forward runs a time-major rollout chunk:
  obs["depth"] (T, N, H, W, 1) in [0, 1], obs["pointgoal"] (T, N, 2) [forward, right] in the start frame,
  at train time also obs["pointgoal_with_gps"] (T, N, 2) (and obs["compass"] (T, N, 1) with privileged="gps_compass"),
  prev_actions (T, N) int (the action taken before step t; ignored where mask = 0),
  masks (T, N): 0 on an episode's first step, 1 otherwise,
  state: {"h": (L, N, hidden), "c": (L, N, hidden), "prev_visual": (N, C, h, w)} or None (all zeros).
  optional obs["backbone_features"] (T, N, 8p, h, w): a frozen backbone's output (VisualEncoder.features), used
  instead of running the backbone on depth again (the trainer stores it once per frame in the rollout).
Train vs eval is decided by the presence of obs["pointgoal_with_gps"] (docs/agent.md §3): without it z comes
from the prior and no privileged key is read.

Note on "prev_visual": inside a chunk v_{t-1} is recomputed with gradients; for the chunk's first step it
is the stored compressed map from the rollout (no gradient). The authors' code stores backbone features
instead and recompresses them (docs/agent.md §2 "Pretrained, frozen encoder").
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from replicate.agent.encoder import VisualEncoder, feature_shape
from replicate.agent.lstm import masked_lstm
from replicate.config import AgentConfig
from replicate.errors import KitError
from replicate.io import load_checkpoint

ACTIONS = ("STOP", "MOVE_FORWARD", "TURN_LEFT", "TURN_RIGHT")  # docs/agent.md §1
NUM_ACTIONS = len(ACTIONS)
SOFTPLUS_1 = math.log1p(math.e)  # softplus(1) = 1.3133: docs/agent.md §3 "No Info Bot" sigma

# ---------------------------------------------------------------------------------------------- helpers
def rotate(v: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
    """M(c)·v with M(c) = [[cos c, sin c], [-sin c, cos c]]; v (..., 2), c (...) or (..., 1)
    (docs/simulator.md §4.4)."""
    if c.dim() == v.dim():
        c = c[..., 0]
    cos, sin = torch.cos(c), torch.sin(c)
    x, y = v[..., 0], v[..., 1]
    return torch.stack([cos * x + sin * y, -sin * x + cos * y], -1)


def norm_dir(v: torch.Tensor, eps: float) -> torch.Tensor:
    """[|v|, v/|v|] (..., 3) with |v| clamped to eps in the division (docs/agent.md §2 rows 11-12)."""
    n = torch.linalg.vector_norm(v, dim=-1, keepdim=True)
    return torch.cat([n, v / n.clamp_min(eps)], -1)


def _mlp_ln(din: int, dout: int) -> nn.Sequential:
    """Linear (no bias) -> LayerNorm -> ReLU (docs/agent.md §2 rows 5-6, 11)."""
    return nn.Sequential(nn.Linear(din, dout, bias=False), nn.LayerNorm(dout), nn.ReLU(inplace=True))


def _head(din: int, hidden: int, dout: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(din, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, dout))


# ---------------------------------------------------------------------------------------------- policy
class Policy(nn.Module):
    def __init__(self, cfg: AgentConfig, height: int = 360, width: int = 640):
        super().__init__()
        self.cfg = cfg
        self.encoder = VisualEncoder(cfg, height, width)  # §2 rows 1-4
        self.visual_shape = feature_shape(height, width, cfg)  # (C, h, w) of v_t
        flat = math.prod(self.visual_shape)  # 2044 at 360x640
        d_in = cfg.visual_dim + cfg.flow_dim  # 512
        self.visual_embed = _mlp_ln(flat, cfg.visual_dim)  # §2 row 5: E_v
        # §2 row 6: E_f
        self.flow_embed = nn.Sequential(_mlp_ln(flat, cfg.flow_hidden), _mlp_ln(cfg.flow_hidden, cfg.flow_dim))
        self.ego_head = (nn.Linear(cfg.flow_dim, 3) if cfg.ego_head == "linear"  # §2 row 7 / §11 row 15
                         else _head(cfg.flow_dim, cfg.flow_dim, 3))
        self.prev_action_embed = nn.Embedding(NUM_ACTIONS + 1, d_in)  # §2 row 8: index 0 = no previous action
        self.goal_embed = nn.Linear(2, d_in)  # §2 row 8: raw pointgoal
        self.lstm = nn.LSTM(d_in, cfg.hidden, cfg.lstm_layers)  # §2 row 9
        for name, p in self.lstm.named_parameters():  # §2 row 9: orthogonal weights, zero biases
            if "weight" in name:
                nn.init.orthogonal_(p)
            else:
                nn.init.zeros_(p)
        self.gps_head = _head(cfg.hidden, cfg.aux_hidden, 2)  # §2 row 10
        self.compass_head = _head(cfg.hidden, cfg.aux_hidden, 1)  # §2 row 10
        if cfg.use_ib:
            self.priv_embed = nn.Linear(3, cfg.goal_embed_dim)  # §2 row 11: g_t
            self.ib = nn.Sequential(_mlp_ln(cfg.hidden + cfg.goal_embed_dim, cfg.ib_hidden),
                                    nn.Linear(cfg.ib_hidden, 2 * cfg.latent_dim))  # §2 row 11: -> (mu, raw sigma)
        self.pg_embed = nn.Linear(3, cfg.goal_embed_dim)  # §2 row 12
        self.combine = nn.Linear(cfg.latent_dim + cfg.goal_embed_dim, cfg.combine_dim)  # §2 row 13
        self.trunk = nn.Linear(cfg.hidden + cfg.combine_dim, cfg.trunk_dim)  # §2 row 14
        self.actor = nn.Linear(cfg.trunk_dim, NUM_ACTIONS)  # §2 row 15
        self.critic = nn.Linear(cfg.trunk_dim, 1)  # §2 row 15
        nn.init.orthogonal_(self.actor.weight, gain=0.01)
        nn.init.zeros_(self.actor.bias)
        self.reset_critic()

    # ------------------------------------------------------------------ bookkeeping
    def reset_critic(self):
        """Row 15: orthogonal critic, zero bias (re-initialized after a pretrained load, `reset_critic`)."""
        nn.init.orthogonal_(self.critic.weight)
        nn.init.zeros_(self.critic.bias)

    def trainable_parameters(self) -> list[nn.Parameter]:
        """All parameters the optimizer should see: the frozen backbone is excluded (docs/agent.md §5 row 1)."""
        skip = "encoder.backbone." if self.encoder.frozen else None
        return [p for n, p in self.named_parameters() if p.requires_grad and not (skip and n.startswith(skip))]

    def backbone_state_dict(self) -> dict:
        return {k: v.detach().clone() for k, v in self.encoder.backbone.state_dict().items()}

    def load_backbone(self, state: dict):
        """Strict load of a backbone saved by backbone_state_dict(); KitError on any key or shape mismatch."""
        own = self.encoder.backbone.state_dict()
        missing, extra = sorted(set(own) - set(state)), sorted(set(state) - set(own))
        if missing or extra:
            raise KitError(f"backbone checkpoint does not match: missing {missing[:3]}, unexpected {extra[:3]}")
        for k, v in own.items():
            if tuple(state[k].shape) != tuple(v.shape):
                raise KitError(f"backbone checkpoint {k} has shape {tuple(state[k].shape)}, the model needs "
                               f"{tuple(v.shape)} (check backbone_planes)")
        self.encoder.backbone.load_state_dict(state, strict=True)

    def initial_state(self, n: int, device=None) -> dict:
        cfg, dev = self.cfg, device or self.critic.weight.device
        return {"h": torch.zeros(cfg.lstm_layers, n, cfg.hidden, device=dev),
                "c": torch.zeros(cfg.lstm_layers, n, cfg.hidden, device=dev),
                "prev_visual": torch.zeros(n, *self.visual_shape, device=dev)}

    # ------------------------------------------------------------------ pieces
    def _lstm(self, x: torch.Tensor, masks: torch.Tensor, h: torch.Tensor, c: torch.Tensor):
        """Row 9: LSTM over (T, N, D), state zeroed where mask_t = 0. On the CPU one masked pass per layer
        (agent/lstm.py); on a GPU one cuDNN call per span without resets."""
        if not x.is_cuda:
            return masked_lstm(self.lstm, x, masks, h, c)
        T = x.shape[0]
        resets = (masks[1:] == 0).any(1).nonzero().squeeze(-1).add(1).tolist()
        bounds, outs = [0, *resets, T], []
        for s, e in zip(bounds[:-1], bounds[1:]):
            m = masks[s].view(1, -1, 1)
            out, (h, c) = self.lstm(x[s:e], (h * m, c * m))
            outs.append(out)
        return torch.cat(outs, 0), h, c

    def _bottleneck(self, b: torch.Tensor, obs: dict, generator):
        """Rows 11 and §3: (mu, sigma, z). Train = pointgoal_with_gps present; eval z from the prior."""
        cfg = self.cfg
        shape = (*b.shape[:-1], cfg.latent_dim)
        noise = lambda: torch.randn(shape, generator=generator, device=b.device)  # noqa: E731
        train = "pointgoal_with_gps" in obs
        if cfg.use_ib and train:
            v = obs["pointgoal_with_gps"].float()  # §3: pointgoal - gps, start frame
            if cfg.privileged == "gps_compass":  # §11 row 10: goal in the current agent frame
                assert "compass" in obs, "privileged='gps_compass' needs obs['compass'] at train time"
                v = rotate(v, -obs["compass"].float())  # docs/simulator.md §4.4: agent-frame goal = M(-c)(pg - gps)
            g = self.priv_embed(norm_dir(v, cfg.eps))  # §2 row 11: g_t = Linear(3->32)([|v|, v^])
            mu, raw = self.ib(torch.cat([b, g], -1)).chunk(2, -1)  # §2 row 11: IB posterior
            sigma = F.softplus(raw)
            return mu, sigma, mu + sigma * noise()  # reparameterized z ~ N(mu, sigma)
        mu = b.new_zeros(shape)
        if not cfg.use_ib and cfg.no_ib == "softplus_prior" and train:  # §3 "No Info Bot": mu=0, raw sigma=1
            sigma = torch.full_like(mu, SOFTPLUS_1)
            return mu, sigma, sigma * noise()
        sigma = torch.ones_like(mu)  # the prior N(0, I)
        zero = (not cfg.use_ib and cfg.no_ib == "zeros") or (not train and cfg.eval_z == "zero")
        return mu, sigma, mu if zero else noise()  # §3: eval draws a fresh z ~ N(0, I) every step

    def _predicted_goal(self, pointgoal: torch.Tensor, gps_pred: torch.Tensor, compass_pred: torch.Tensor):
        """Row 12: pg = pointgoal - GPS_pred, detached (§11 rows 9, 11 for the options)."""
        cfg = self.cfg
        if not cfg.use_aux and cfg.no_aux_goal == "raw":
            return pointgoal
        pg = pointgoal - gps_pred.detach()
        if cfg.goal_update == "gps_and_compass":  # §11 row 11: into the predicted agent frame, M(-c_pred)(pg)
            pg = rotate(pg, -compass_pred.detach())
        return pg

    # ------------------------------------------------------------------ forward
    def forward(self, obs: dict, prev_actions: torch.Tensor, masks: torch.Tensor, state: dict | None = None,
                generator: torch.Generator | None = None) -> dict:
        cfg = self.cfg
        pointgoal = obs["pointgoal"].float()
        assert pointgoal.dim() == 3, f"pointgoal must be time-major (T, N, 2), got {tuple(pointgoal.shape)}"
        T, N = pointgoal.shape[:2]
        assert tuple(prev_actions.shape) == (T, N), f"prev_actions must be ({T}, {N})"
        masks = masks.reshape(T, N).to(pointgoal.dtype)
        state = self.initial_state(N, pointgoal.device) if state is None else state
        m = masks.unsqueeze(-1)

        if "backbone_features" in obs:  # a frozen backbone's map, computed once per frame by the trainer
            assert self.encoder.frozen, "obs['backbone_features'] is only valid with a frozen backbone"
            f = obs["backbone_features"].float()
            v = self.encoder.compression(f.reshape(T * N, *f.shape[2:]))  # §2 row 4
        else:
            depth = obs["depth"]
            assert depth.shape[:2] == (T, N), f"depth must be time-major ({T}, {N}, H, W, 1), got {tuple(depth.shape)}"
            v = self.encoder(depth.reshape(T * N, *depth.shape[2:]))  # §2 rows 1-4
        v = v.reshape(T, N, *self.visual_shape)
        v_prev = torch.cat([state["prev_visual"].unsqueeze(0), v[:-1]], 0)
        e_v = self.visual_embed(v.flatten(2))  # §2 row 5
        e_f = self.flow_embed((v - v_prev).flatten(2) * m)  # §2 row 6: input zeroed at episode start
        if cfg.flow_reset == "zero_embedding":  # §11 row 14
            e_f = e_f * m
        delta_pred = self.ego_head(e_f)  # §2 row 7: (dx, dy, dtheta)

        a = prev_actions.long()
        assert not bool(((a < 0) | (a >= NUM_ACTIONS)).any()), f"prev_actions must be in 0..{NUM_ACTIONS - 1}"
        a = (a + 1) * masks.long()  # §2 row 8: 0 = no previous action
        x = torch.cat([e_v, e_f], -1) + self.prev_action_embed(a) + self.goal_embed(pointgoal)  # §2 row 8
        b, h, c = self._lstm(x, masks, state["h"], state["c"])  # §2 row 9: belief b_t

        gps_pred, compass_pred = self.gps_head(b), self.compass_head(b)  # §2 row 10
        mu, sigma, z = self._bottleneck(b, obs, generator)  # §2 row 11
        pg = self._predicted_goal(pointgoal, gps_pred, compass_pred)  # §2 row 12
        zg = torch.relu(self.combine(torch.cat([z, self.pg_embed(norm_dir(pg, cfg.eps))], -1)))  # §2 row 13
        feat = torch.relu(self.trunk(torch.cat([b, zg], -1)))  # §2 row 14
        return {"logits": self.actor(feat), "value": self.critic(feat).squeeze(-1),  # §2 row 15
                "mu": mu, "sigma": sigma, "z": z,
                "gps_pred": gps_pred, "compass_pred": compass_pred, "delta_pred": delta_pred,
                "state": {"h": h, "c": c, "prev_visual": v[-1]}}

    @torch.inference_mode()  # no_grad without autograd's version counting: the same numbers, ~8 % less time
    def act(self, obs: dict, prev_actions: torch.Tensor, masks: torch.Tensor, state: dict | None = None,
            deterministic: bool = False, generator: torch.Generator | None = None) -> dict:
        """One step (T = 1) with per-step inputs (N, ...): sampled (or greedy) actions, log-probs, values, state."""
        keys = ["depth", "pointgoal", "pointgoal_with_gps", "backbone_features"]
        if "pointgoal_with_gps" in obs and self.cfg.privileged == "gps_compass":
            keys.append("compass")
        step = {k: obs[k].unsqueeze(0) for k in keys if k in obs}  # never touches other privileged keys
        out = self.forward(step, prev_actions.unsqueeze(0), masks.reshape(1, -1), state, generator)
        logp = torch.log_softmax(out["logits"][0], -1)
        if deterministic:  # §11 row 19: eval_actions=greedy
            actions = logp.argmax(-1)
        else:
            actions = torch.multinomial(logp.exp(), 1, generator=generator).squeeze(-1)
        return {"actions": actions, "log_probs": logp.gather(-1, actions[:, None]).squeeze(-1),
                "values": out["value"][0], "state": out["state"], "gps_pred": out["gps_pred"][0]}


ENCODER_ADVICE = "pass the encoder.pt of a `replicate pretrain` run as train.encoder_path"


def build_policy(cfg) -> Policy:
    """The Policy of a run's config (a config.Config); a frozen backbone comes from train.encoder_path (a `replicate
    pretrain` run's encoder.pt) with agent.encoder=pretrained, or from PATH with agent.encoder=file:PATH."""
    policy = Policy(cfg.agent, cfg.sim.height, cfg.sim.width)
    path = cfg.agent.encoder[len("file:"):] if cfg.agent.encoder.startswith("file:") else cfg.train.encoder_path
    if cfg.agent.encoder == "scratch":
        return policy
    if not path:
        raise KitError("agent.encoder=pretrained needs train.encoder_path (run `replicate pretrain` first and "
                       "pass --set train.encoder_path=RUN/encoder.pt, or use agent.encoder=scratch)")
    state = load_checkpoint(path, ENCODER_ADVICE)
    if "backbone" not in state and "policy" in state:
        raise KitError(f"{path}: a run's checkpoint.pt, not an encoder: {ENCODER_ADVICE}")
    planes = state.get("agent", {}).get("backbone_planes") if isinstance(state.get("agent"), dict) else None
    if planes is not None and planes != cfg.agent.backbone_planes:
        raise KitError(f"{path}: pretrained with agent.backbone_planes={planes}, this run has "
                       f"{cfg.agent.backbone_planes}: pass --set agent.backbone_planes={planes} (or pretrain an "
                       f"encoder of this width)")
    try:
        policy.load_backbone(state.get("backbone", state))
    except KitError as e:
        raise KitError(f"{path}: {e}") from None
    return policy
