"""The agent against hand-derived expectations (docs/agent.md §2 rows 1-15, §3, §11)."""

import math

import pytest
import torch

from replicate.agent.encoder import backbone_shape, feature_shape
from replicate.agent.losses import ib_aux_loss, information_loss
from replicate.agent.policy import Policy, norm_dir
from replicate.config import AgentConfig
from replicate.errors import KitError

torch.set_num_threads(1)

H = W = 64
TINY = dict(backbone_planes=8, avg_pool=1, compression_channels="8", visual_dim=24, flow_hidden=16, flow_dim=8,
            hidden=32, aux_hidden=16, goal_embed_dim=8, ib_hidden=16, latent_dim=8, combine_dim=8, trunk_dim=16)
PRIVILEGED = ("gps", "compass", "pointgoal_with_gps")


def tiny(**kw) -> Policy:
    torch.manual_seed(0)
    return Policy(AgentConfig(**{**TINY, **kw}), H, W)


def make_obs(T, N, train=True, seed=1):
    g = torch.Generator().manual_seed(seed)
    obs = {"depth": torch.rand(T, N, H, W, 1, generator=g), "pointgoal": torch.randn(T, N, 2, generator=g) * 3}
    if train:
        obs["gps"] = torch.randn(T, N, 2, generator=g)
        obs["compass"] = torch.rand(T, N, 1, generator=g) * 6 - 3
        obs["pointgoal_with_gps"] = obs["pointgoal"] - obs["gps"]
    return obs


def prev_actions(T, N, seed=2):
    return torch.randint(0, 4, (T, N), generator=torch.Generator().manual_seed(seed))


def random_state(policy, N, seed=3):
    g = torch.Generator().manual_seed(seed)
    return {k: torch.randn(v.shape, generator=g) for k, v in policy.initial_state(N).items()}


class GuardedObs(dict):
    """Observations that fail the test if a privileged key is read."""

    def __getitem__(self, key):
        if key in PRIVILEGED:
            raise AssertionError(f"eval read privileged input {key!r}")
        return super().__getitem__(key)

    def get(self, key, default=None):
        return self[key] if key in self else default


# ---------------------------------------------------------------------------------------------- config
def test_config_defaults():
    c = AgentConfig()
    assert (c.backbone_planes, c.avg_pool, c.compression_channels, c.visual_dim, c.flow_dim, c.hidden,
            c.lstm_layers, c.latent_dim, c.goal_embed_dim) == (32, 3, "auto", 384, 128, 512, 2, 32, 32)
    assert (c.use_ib, c.no_ib, c.use_aux, c.no_aux_goal, c.privileged, c.goal_update) == \
        (True, "unit_prior", True, "subtract_gps", "magnitude_direction", "subtract_gps")
    assert (c.delta_target, c.angular_clamp, c.flow_reset, c.ego_head) == ("agent_frame", 0.99, "embed_zero", "linear")
    assert (c.kl_reduction, c.aux_reduction, c.subsample_frac) == ("mean", "subsampled", 0.2)
    assert (c.beta_schedule, c.beta, c.beta_start, c.beta_final, c.beta_decay_start, c.beta_decay_steps) == \
        ("constant", 10.0, 0.01, 10.0, 2.5e7, 2.5e7)
    assert (c.eval_z, c.encoder) == ("prior", "pretrained")
    assert AgentConfig(compression_channels=85).compression_channels == "85"


@pytest.mark.parametrize("kw", [dict(no_ib="mean"), dict(delta_target="world"), dict(eval_z="mean"),
                                dict(encoder="imagenet"), dict(compression_channels="many"),
                                dict(compression_channels=0), dict(subsample_frac=0.0), dict(angular_clamp=1.0),
                                dict(backbone_planes=0), dict(kl_reduction="max"), dict(beta_schedule="cosine")])
def test_config_rejects(kw):
    with pytest.raises(KitError):
        AgentConfig(**kw)


# ---------------------------------------------------------------------------------------------- shapes
def test_feature_shapes():
    c = AgentConfig()
    assert backbone_shape(360, 640, c) == (256, 4, 7)  # 360x640 -> pool 120x213 -> 60x107 -> 30x54 -> ... -> 4x7
    assert feature_shape(360, 640, c) == (73, 4, 7)  # round(2048 / 28) = 73; 73*28 = 2044
    assert feature_shape(360, 640, AgentConfig(compression_channels="85")) == (85, 4, 7)
    # 64 -> pool 21 -> stem 11 -> maxpool 6 -> 3 -> 2 -> 1: "auto" asks for 2048 channels on a 1x1 map
    assert feature_shape(64, 64, AgentConfig(backbone_planes=16)) == (2048, 1, 1)
    assert feature_shape(64, 64, AgentConfig(backbone_planes=16, avg_pool=1)) == (512, 2, 2)
    with pytest.raises(KitError):
        feature_shape(2, 2, c)


@pytest.fixture(scope="module")
def paper():
    torch.manual_seed(0)
    return Policy(AgentConfig())


def test_paper_forward_shapes(paper):
    obs = make_obs(1, 1, train=True)
    obs = {"depth": torch.rand(1, 1, 360, 640, 1), **{k: v for k, v in obs.items() if k != "depth"}}
    with torch.no_grad():
        v = paper.encoder(obs["depth"][0])
        out = paper(obs, prev_actions(1, 1), torch.zeros(1, 1))
    assert v.shape == (1, 73, 4, 7) and v[0].numel() == 2044
    assert out["logits"].shape == (1, 1, 4) and out["value"].shape == (1, 1)
    assert out["mu"].shape == out["sigma"].shape == out["z"].shape == (1, 1, 32)
    assert out["gps_pred"].shape == (1, 1, 2) and out["compass_pred"].shape == (1, 1, 1)
    assert out["delta_pred"].shape == (1, 1, 3)
    assert out["state"]["h"].shape == out["state"]["c"].shape == (2, 1, 512)
    assert out["state"]["prev_visual"].shape == (1, 73, 4, 7)


def _count(module) -> int:
    return sum(p.numel() for p in module.parameters())


def test_paper_parameter_counts(paper):
    flat = 73 * 4 * 7
    assert _count(paper.visual_embed) == 2044 * 384 + 2 * 384  # row 5: no bias + LN
    assert _count(paper.flow_embed) == flat * 256 + 2 * 256 + 256 * 128 + 2 * 128  # row 6
    assert _count(paper.ego_head) == 128 * 3 + 3  # row 7
    assert _count(paper.prev_action_embed) == 5 * 512 and _count(paper.goal_embed) == 2 * 512 + 512  # row 8
    assert _count(paper.lstm) == 2 * (4 * 512 * (512 + 512) + 2 * 4 * 512)  # row 9: two bias vectors per layer
    assert _count(paper.gps_head) == 512 * 256 + 256 + 256 * 2 + 2  # row 10
    assert _count(paper.compass_head) == 512 * 256 + 256 + 256 + 1
    assert _count(paper.priv_embed) == 3 * 32 + 32  # row 11
    assert _count(paper.ib) == 544 * 128 + 2 * 128 + 128 * 64 + 64
    assert _count(paper.pg_embed) == 3 * 32 + 32  # row 12
    assert _count(paper.combine) == 64 * 32 + 32  # row 13
    assert _count(paper.trunk) == 544 * 256 + 256  # row 14
    assert _count(paper.actor) == 256 * 4 + 4 and _count(paper.critic) == 257  # row 15
    gn = lambda c: 2 * c  # noqa: E731
    compression = (2 * (256 * 256 * 9 + gn(256))  # block 1: two 3x3 convs, GN(1)
                   + 256 * 73 * 9 + gn(73) + 73 * 73 * 9 + gn(73) + 256 * 73 + 73)  # block 2 + 1x1 conv with bias
    assert _count(paper.encoder.compression) == compression
    p = 32
    backbone = 1 * p * 49 + gn(p)  # stem
    cin = p
    for i in range(4):
        cout = p * 2 ** i
        for b in range(2):
            backbone += cin * cout * 9 + cout * cout * 9 + 2 * gn(cout)
            if b == 0 and i > 0:
                backbone += cin * cout + gn(cout)  # 1x1/2 downsample + GN
            cin = cout
    assert _count(paper.encoder.backbone) == backbone
    assert all(m.num_groups == 16 for m in paper.encoder.backbone.modules() if isinstance(m, torch.nn.GroupNorm))
    assert all(m.num_groups == 1 for m in paper.encoder.compression.modules() if isinstance(m, torch.nn.GroupNorm))


def test_init():
    pol = Policy(AgentConfig(**TINY), H, W)
    wa = pol.actor.weight
    assert torch.allclose(wa @ wa.T, 0.01 ** 2 * torch.eye(4), atol=1e-6)  # orthogonal rows, gain 0.01
    assert torch.all(pol.actor.bias == 0) and torch.all(pol.critic.bias == 0)
    assert all(torch.all(b == 0) for n, b in pol.lstm.named_parameters() if "bias" in n)
    w = pol.lstm.weight_hh_l0  # (4*32, 32): orthogonal columns
    assert torch.allclose(w.T @ w, torch.eye(32), atol=1e-5)


# ---------------------------------------------------------------------------------------------- encoder
def test_frozen_backbone_gets_no_gradient():
    pol = tiny()
    pol.train()
    assert not pol.encoder.backbone.training and pol.encoder.compression.training
    obs, T, N = make_obs(3, 2), 3, 2
    out = pol(obs, prev_actions(T, N), torch.ones(T, N))
    loss, _ = ib_aux_loss(out, obs, torch.ones(T, N), pol.cfg, beta=10.0)
    (loss + out["logits"].sum() + out["value"].sum()).backward()
    assert all(p.grad is None for p in pol.encoder.backbone.parameters())
    assert all(p.grad is not None for p in pol.encoder.compression.parameters())
    ids = {id(p) for p in pol.trainable_parameters()}
    assert not ids & {id(p) for p in pol.encoder.backbone.parameters()}
    assert ids == {id(p) for n, p in pol.named_parameters() if not n.startswith("encoder.backbone.")}


def test_stored_backbone_features_replace_the_backbone():
    pol = tiny()
    pol.train()
    obs, T, N = make_obs(3, 2), 3, 2
    feats = pol.encoder.features(obs["depth"].reshape(T * N, H, W, 1))
    assert tuple(feats.shape) == (T * N, *backbone_shape(H, W, pol.cfg)) and not feats.requires_grad
    with_feats = {**obs, "backbone_features": feats.reshape(T, N, *feats.shape[1:])}
    a = pol(obs, prev_actions(T, N), torch.ones(T, N), generator=torch.Generator().manual_seed(5))
    b = pol(with_feats, prev_actions(T, N), torch.ones(T, N), generator=torch.Generator().manual_seed(5))
    for k in ("logits", "value", "gps_pred", "delta_pred"):
        assert torch.allclose(a[k], b[k], atol=1e-6), k
    b["value"].sum().backward()  # the trainable compression still gets its gradient
    assert all(p.grad is not None for p in pol.encoder.compression.parameters())
    scratch = tiny(encoder="scratch")
    with pytest.raises(AssertionError, match="frozen backbone"):  # a programming error, not user input
        scratch(with_feats, prev_actions(T, N), torch.ones(T, N))


def test_scratch_backbone_trains():
    pol = tiny(encoder="scratch")
    pol.train()
    assert pol.encoder.backbone.training
    out = pol(make_obs(2, 1), prev_actions(2, 1), torch.ones(2, 1))
    out["logits"].sum().backward()
    assert all(p.grad is not None for p in pol.encoder.backbone.parameters())
    assert len(pol.trainable_parameters()) == len(list(pol.parameters()))


def test_backbone_save_load():
    a, b = tiny(), tiny()
    with torch.no_grad():
        for p in a.encoder.backbone.parameters():
            p.add_(1.0)
    b.load_backbone(a.backbone_state_dict())
    assert all(torch.equal(x, y) for x, y in zip(a.encoder.backbone.parameters(), b.encoder.backbone.parameters()))
    with pytest.raises(KitError, match="shape"):
        b.load_backbone(tiny(backbone_planes=16).backbone_state_dict())
    sd = a.backbone_state_dict()
    sd.pop(next(iter(sd)))
    with pytest.raises(KitError, match="missing"):
        b.load_backbone(sd)


# ---------------------------------------------------------------------------------------------- recurrence
def test_masks_reset_state_and_flow():
    pol = tiny(eval_z="zero").eval()
    T1, T2, N = 3, 4, 2
    obs = make_obs(T1 + T2, N, train=False)
    acts = prev_actions(T1 + T2, N)
    masks = torch.ones(T1 + T2, N)
    masks[0] = masks[T1] = 0  # ep1 = steps 0..2, ep2 = steps 3..6
    with torch.no_grad():
        both = pol(obs, acts, masks, random_state(pol, N, seed=4))
        fresh = pol({k: v[T1:] for k, v in obs.items()}, acts[T1:], masks[T1:], random_state(pol, N, seed=5))
        no_reset = pol(obs, acts, torch.ones(T1 + T2, N), random_state(pol, N, seed=4))
    for key in ("logits", "value", "gps_pred", "delta_pred"):
        assert torch.allclose(both[key][T1:], fresh[key], atol=1e-5), key
        assert not torch.allclose(both[key][T1:], no_reset[key][T1:], atol=1e-4), key
    # flow input is zero at an episode start: the ego head sees E_f(0) (flow_reset="embed_zero"), the same everywhere
    e0 = pol.ego_head(pol.flow_embed(torch.zeros(1, 8 * 2 * 2)))
    assert torch.allclose(both["delta_pred"][T1], e0.expand(N, 3), atol=1e-5)


def test_flow_reset_zero_embedding():
    pol = tiny(eval_z="zero", flow_reset="zero_embedding").eval()
    with torch.no_grad():
        out = pol(make_obs(2, 2, train=False), prev_actions(2, 2), torch.tensor([[0.0, 0.0], [1.0, 1.0]]))
    assert torch.allclose(out["delta_pred"][0], pol.ego_head.bias.expand(2, 3))  # E_f = 0 -> bias only


def test_chunk_equals_single_steps():
    pol = tiny(eval_z="zero").eval()
    T, N = 5, 3
    obs, acts = make_obs(T, N, train=False), prev_actions(T, N)
    masks = torch.ones(T, N)
    masks[0] = 0
    masks[2, 1] = 0  # env 1 starts a new episode at step 2
    with torch.no_grad():
        chunk = pol(obs, acts, masks)
        state, logits = None, []
        for t in range(T):
            o = pol({k: v[t:t + 1] for k, v in obs.items()}, acts[t:t + 1], masks[t:t + 1], state)
            state = o["state"]
            logits.append(o["logits"])
    assert torch.allclose(chunk["logits"], torch.cat(logits), atol=1e-5)
    assert torch.allclose(chunk["state"]["h"], state["h"], atol=1e-5)


def test_act():
    pol = tiny().eval()
    N = 4
    obs = {k: v[0] for k, v in make_obs(1, N, train=False).items()}
    g = torch.Generator().manual_seed(0)
    r = pol.act(obs, torch.zeros(N, dtype=torch.long), torch.zeros(N), None, generator=g)
    assert r["actions"].shape == r["log_probs"].shape == r["values"].shape == (N,)
    assert r["actions"].dtype == torch.long and torch.all(r["log_probs"] <= 0)
    r2 = pol.act(obs, r["actions"], torch.ones(N), r["state"], deterministic=True)
    assert r2["state"]["h"].shape == (2, N, 32) and r2["state"]["prev_visual"].shape == (N, 8, 2, 2)
    # with eval_z="zero" the greedy action is the argmax of the logits
    pz = tiny(eval_z="zero").eval()
    r3 = pz.act(obs, torch.zeros(N, dtype=torch.long), torch.zeros(N), deterministic=True)
    with torch.no_grad():
        logits = pz({k: v[None] for k, v in obs.items()}, torch.zeros(1, N, dtype=torch.long), torch.zeros(1, N))
    assert torch.equal(r3["actions"], logits["logits"][0].argmax(-1))


# ---------------------------------------------------------------------------------------------- IB
def test_eval_samples_prior_and_never_reads_privileged():
    pol = tiny(latent_dim=64).eval()
    T, N = 2, 128
    full = make_obs(T, N, train=True)
    obs = GuardedObs({k: v for k, v in full.items() if k != "pointgoal_with_gps"})
    with torch.no_grad():
        out = pol(obs, prev_actions(T, N), torch.ones(T, N))
        r = pol.act(GuardedObs({k: v[0] for k, v in obs.items()}), prev_actions(1, N)[0], torch.ones(N))
    z = out["z"]
    assert torch.all(out["mu"] == 0) and torch.all(out["sigma"] == 1)
    assert abs(z.mean().item()) < 0.03 and abs(z.std().item() - 1.0) < 0.025  # 16k draws of N(0, 1)
    assert abs((z[1:] * z[:-1]).mean().item()) < 0.05  # a fresh z every step (8k pairs)
    assert r["actions"].shape == (N,)
    zero = tiny(eval_z="zero").eval()
    with torch.no_grad():
        assert torch.all(zero(obs, prev_actions(T, N), torch.ones(T, N))["z"] == 0)


def test_train_z_is_reparameterized_posterior():
    pol = tiny(latent_dim=64)
    T, N = 2, 128
    obs = make_obs(T, N)
    out = pol(obs, prev_actions(T, N), torch.ones(T, N))
    eps = ((out["z"] - out["mu"]) / out["sigma"]).detach()
    assert abs(eps.mean().item()) < 0.03 and abs(eps.std().item() - 1) < 0.03
    assert torch.all(out["sigma"] > 0)
    out["z"].sum().backward()
    assert pol.priv_embed.weight.grad is not None and pol.priv_embed.weight.grad.abs().sum() > 0



def test_posterior_sigma_is_softplus_of_the_raw_output():
    """docs/agent.md §3: the IB head outputs (mu, raw sigma) and sigma = softplus(raw) = ln(1 + e^raw).
    With the head's last Linear zeroed and its bias set, every step gets mu = bias[:8], raw = bias[8:]:
      raw   = [-2,       -1,       -0.5,     0,        0.5,      1,        2,        3]
      sigma = [0.126928, 0.313262, 0.474077, 0.693147, 0.974077, 1.313262, 2.126928, 3.048587]
    (exp(-2) = 0.135335 and relu(-2) = 0 differ from softplus(-2) by more than the tolerance.)"""
    from replicate.agent.policy import SOFTPLUS_1

    pol = tiny()  # latent_dim 8
    mu_bias = [0.3, -0.7, 0.0, 1.5, -2.0, 0.25, 4.0, -0.1]
    raw = [-2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0, 3.0]
    head = pol.ib[-1]
    with torch.no_grad():
        head.weight.zero_()
        head.bias.copy_(torch.tensor(mu_bias + raw))
    T, N = 2, 3
    with torch.no_grad():
        out = pol(make_obs(T, N), prev_actions(T, N), torch.ones(T, N), generator=torch.Generator().manual_seed(0))
    sigma = torch.tensor([0.126928, 0.313262, 0.474077, 0.693147, 0.974077, 1.313262, 2.126928, 3.048587])
    assert torch.allclose(out["sigma"], sigma.expand(T, N, 8), atol=2e-6)
    assert torch.allclose(out["mu"], torch.tensor(mu_bias).expand(T, N, 8), atol=1e-6)
    # No Info Bot "code": raw sigma 1 -> softplus(1) = ln(1 + 2.718282) = ln(3.718282) = 1.313262
    assert SOFTPLUS_1 == pytest.approx(1.3132617, abs=1e-7)

def test_no_info_bot_code_semantics():
    pol = tiny(use_ib=False, no_ib="softplus_prior", latent_dim=64)
    assert not hasattr(pol, "ib") and not hasattr(pol, "priv_embed")
    T, N = 2, 128
    obs = make_obs(T, N)
    out = pol(obs, prev_actions(T, N), torch.ones(T, N))
    sigma = math.log1p(math.e)  # softplus(1)
    assert sigma == pytest.approx(1.3133, abs=1e-4)
    assert torch.allclose(out["sigma"], torch.full_like(out["sigma"], sigma)) and torch.all(out["mu"] == 0)
    assert abs(out["z"].std().item() - sigma) < 0.03
    kl = 0.5 * (sigma ** 2 - 1) - math.log(sigma)  # KL(N(0, s^2) || N(0, 1)) by hand
    assert kl == pytest.approx(0.0898, abs=1e-4)
    assert information_loss(out["mu"], out["sigma"], pol.cfg).item() == pytest.approx(kl, rel=1e-5)
    assert not information_loss(out["mu"], out["sigma"], pol.cfg).requires_grad  # a constant
    with torch.no_grad():
        ev = pol({k: v for k, v in obs.items() if k not in PRIVILEGED}, prev_actions(T, N), torch.ones(T, N))
    assert torch.all(ev["sigma"] == 1) and abs(ev["z"].std().item() - 1) < 0.03


def test_no_info_bot_standard_and_zeros():
    T, N = 2, 128
    obs = make_obs(T, N)
    with torch.no_grad():
        std = tiny(use_ib=False, latent_dim=64)(obs, prev_actions(T, N), torch.ones(T, N))
        zer = tiny(use_ib=False, no_ib="zeros")(obs, prev_actions(T, N), torch.ones(T, N))
    assert torch.all(std["sigma"] == 1) and abs(std["z"].std().item() - 1) < 0.03
    assert torch.all(zer["z"] == 0)


def test_privileged_gps_compass_needs_compass():
    pol = tiny(privileged="gps_compass")
    obs = make_obs(2, 2)
    out = pol(obs, prev_actions(2, 2), torch.ones(2, 2))
    assert out["z"].shape == (2, 2, 8)
    obs.pop("compass")
    with pytest.raises(AssertionError, match="compass"):
        pol(obs, prev_actions(2, 2), torch.ones(2, 2))


# ---------------------------------------------------------------------------------------------- goal
def test_predicted_goal_is_detached():
    for kw in (dict(), dict(goal_update="gps_and_compass")):
        pol = tiny(**kw)
        obs = make_obs(2, 3)
        out = pol(obs, prev_actions(2, 3), torch.ones(2, 3))
        (out["logits"].sum() + out["value"].sum()).backward()
        assert all(p.grad is None for p in pol.gps_head.parameters())
        assert all(p.grad is None for p in pol.compass_head.parameters())


def test_no_aux_goal_raw_ignores_gps_head():
    pol = tiny(use_aux=False, no_aux_goal="raw", eval_z="zero").eval()
    obs = make_obs(2, 3, train=False)
    with torch.no_grad():
        a = pol(obs, prev_actions(2, 3), torch.ones(2, 3))["logits"]
        pol.gps_head[-1].bias.add_(5.0)
        b = pol(obs, prev_actions(2, 3), torch.ones(2, 3))["logits"]
    assert torch.allclose(a, b)
    code = tiny(use_aux=False, eval_z="zero").eval()  # "code": the untrained GPS head still feeds pg
    with torch.no_grad():
        a = code(obs, prev_actions(2, 3), torch.ones(2, 3))["logits"]
        code.gps_head[-1].bias.add_(5.0)
        b = code(obs, prev_actions(2, 3), torch.ones(2, 3))["logits"]
    assert not torch.allclose(a, b)


def test_norm_dir_epsilon():
    v = norm_dir(torch.tensor([[3.0, 4.0], [0.0, 0.0]]), 1e-6)
    assert torch.allclose(v[0], torch.tensor([5.0, 0.6, 0.8]))
    assert torch.equal(v[1], torch.zeros(3))


def test_bad_inputs():
    pol = tiny()
    obs = make_obs(2, 2, train=False)
    with pytest.raises((AssertionError, KeyError, RuntimeError)):  # caller errors: asserts
        pol({"depth": obs["depth"]}, prev_actions(2, 2), torch.ones(2, 2))
    with pytest.raises((AssertionError, KeyError, RuntimeError)):  # caller errors: asserts
        pol({**obs, "depth": obs["depth"][:, :, :32]}, prev_actions(2, 2), torch.ones(2, 2))
    with pytest.raises((AssertionError, KeyError, RuntimeError)):  # caller errors: asserts
        pol(obs, torch.full((2, 2), 4), torch.ones(2, 2))
    with pytest.raises((AssertionError, KeyError, RuntimeError)):  # caller errors: asserts
        pol(obs, prev_actions(2, 2), torch.ones(3, 2))


def test_build_policy_loads_a_frozen_backbone_from_encoder_path_or_file(tmp_path):
    from replicate.agent.policy import build_policy
    from replicate.config import load_config

    sets = [f"agent.{k}={v!r}" if isinstance(v, str) else f"agent.{k}={v}" for k, v in TINY.items()]
    sets += [f"sim.height={H}", f"sim.width={W}"]
    src = build_policy(load_config(None, [*sets, "agent.encoder=scratch"]))
    torch.save({"backbone": src.backbone_state_dict()}, tmp_path / "encoder.pt")
    for extra in ([f"train.encoder_path={tmp_path / 'encoder.pt'}"], [f"agent.encoder=file:{tmp_path / 'encoder.pt'}"]):
        pol = build_policy(load_config(None, [*sets, *extra]))
        assert pol.encoder.frozen
        for k, v in src.backbone_state_dict().items():
            assert torch.equal(pol.backbone_state_dict()[k], v), (extra, k)
    with pytest.raises(KitError, match="encoder_path"):
        build_policy(load_config(None, sets))  # pretrained without a path


def test_act_under_inference_mode_gives_the_numbers_of_forward_under_no_grad():
    """Policy.act runs in torch.inference_mode (docs/performance.md §3): the same logits, values and state bit for
    bit as forward on one step under no_grad, and its outputs can be stored into ordinary tensors."""
    policy = tiny()
    obs, pa, state = make_obs(1, 3), prev_actions(1, 3), random_state(policy, 3)
    masks = torch.tensor([[1.0, 0.0, 1.0]])
    out = policy.act({k: v[0] for k, v in obs.items()}, pa[0], masks[0], state, generator=torch.Generator())
    with torch.no_grad():
        ref = policy(obs, pa, masks, state, torch.Generator())
    assert torch.equal(out["values"], ref["value"][0])
    assert all(torch.equal(out["state"][k], ref["state"][k]) for k in ref["state"])
    stored = torch.zeros(3)
    stored.copy_(out["values"])  # a rollout buffer's copy
    assert torch.equal(stored, ref["value"][0])
