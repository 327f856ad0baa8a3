"""IB and auxiliary losses against hand-computed values (docs/agent.md §4, §7, §11 rows 5-7, 12-13)."""

import math

import pytest
import torch

from replicate.agent.losses import (
    angdist,
    aux_losses,
    beta_at,
    delta_gps_target,
    ib_aux_loss,
    information_loss,
    kl_standard_normal,
    subsampled_mean,
)
from replicate.config import AgentConfig
from replicate.errors import KitError

torch.set_num_threads(1)


def M(c):
    """Hand-written M(c) = [[cos c, sin c], [-sin c, cos c]] (docs/simulator.md §4.4)."""
    return torch.tensor([[math.cos(c), math.sin(c)], [-math.sin(c), math.cos(c)]])


# ---------------------------------------------------------------------------------------------- KL
def test_kl_standard_normal():
    s = math.log1p(math.e)  # softplus(1) = 1.3133
    kl = kl_standard_normal(torch.tensor([0.0, 1.0, 0.0, 0.0]), torch.tensor([1.0, 1.0, s, 0.5]))
    expected = [0.0, 0.5, 0.5 * (s * s - 1) - math.log(s), 0.5 * (0.25 - 1) - math.log(0.5)]
    assert torch.allclose(kl, torch.tensor(expected), atol=1e-6)
    assert kl[2].item() == pytest.approx(0.0898, abs=1e-4)


def test_information_reductions():
    mu, sigma = torch.zeros(6, 32), torch.full((6, 32), math.log1p(math.e))
    kl = 0.0898142  # 1/2 (1.724656 - 1) - ln 1.3132617
    assert information_loss(mu, sigma, AgentConfig()).item() == pytest.approx(kl, abs=1e-6)
    assert information_loss(mu, sigma, AgentConfig(kl_reduction="sum")).item() == pytest.approx(32 * kl, abs=1e-5)


# ---------------------------------------------------------------------------------------------- angdist
def test_angdist_values_and_floor():
    a = torch.tensor([0.3, 0.0, 0.0, 0.1 + 2 * math.pi, 0.0])
    b = torch.tensor([0.3, math.pi / 2, math.pi, 0.1, 0.5])
    d = angdist(a, b, 0.99)
    floor = math.acos(0.99)
    assert floor == pytest.approx(0.1415, abs=1e-4) and math.degrees(floor) == pytest.approx(8.11, abs=0.01)
    assert torch.allclose(d, torch.tensor([floor, math.pi / 2, math.pi - floor, floor, 0.5]), atol=1e-5)
    assert angdist(torch.tensor(0.0), torch.tensor(0.0), 1 - 1e-6).item() < 2e-3  # a tighter clamp lowers the floor


@pytest.mark.parametrize("err_deg,zero", [(5.0, True), (8.0, True), (8.3, False), (20.0, False), (90.0, False),
                                          (171.0, False), (175.0, True)])
def test_angdist_dead_zone(err_deg, zero):
    a = torch.tensor(0.2, requires_grad=True)
    angdist(a, torch.tensor(0.2 + math.radians(err_deg)), 0.99).backward()
    assert (a.grad.abs().item() == 0.0) == zero


# ---------------------------------------------------------------------------------------------- delta target
def test_delta_target_paper_example():
    c = math.radians(30.0)
    fr = torch.tensor([0.25, 0.10])
    dgps = M(c) @ fr  # docs/simulator.md §4.4: an agent-frame move (f, r) at heading c
    gps_prev = torch.tensor([[1.0, -2.0]])
    gps_t = gps_prev + dgps
    comp = torch.tensor([[c]])
    coded = delta_gps_target(gps_t, gps_prev, comp, "opposite_rotation")
    assert torch.allclose(coded, torch.tensor([[0.212, -0.167]]), atol=1e-3)
    assert torch.allclose(coded, (M(2 * c) @ fr)[None], atol=1e-6)  # = M(2c)(f, r)
    assert torch.allclose(delta_gps_target(gps_t, gps_prev, comp, "agent_frame"), fr[None], atol=1e-6)
    assert torch.allclose(delta_gps_target(gps_t, gps_prev, comp[:, 0], "agent_frame"), fr[None], atol=1e-6)
    assert torch.allclose(delta_gps_target(gps_t, gps_prev, comp, "start_frame"), dgps[None], atol=1e-6)
    with pytest.raises(AssertionError):  # config.AgentConfig rejects the value; here it is a caller error
        delta_gps_target(gps_t, gps_prev, comp, "world")


# ---------------------------------------------------------------------------------------------- subsampled mean
def test_subsampled_mean_full_and_subset():
    x = torch.arange(10, dtype=torch.float64) ** 2
    assert subsampled_mean(x, 1.0).item() == x.mean().item()
    g = torch.Generator().manual_seed(0)
    vals = x.tolist()
    for _ in range(20):
        s2 = 2 * subsampled_mean(x, 0.2, g).item()  # int(0.2 * 10) = 2 distinct elements
        assert any(abs(s2 - (vals[i] + vals[j])) < 1e-9 for i in range(10) for j in range(i + 1, 10))


def test_subsampled_mean_unbiased():
    g = torch.Generator().manual_seed(1)
    x = torch.rand(50, 8, generator=g) * 4
    draws = torch.stack([subsampled_mean(x, 0.2, g) for _ in range(3000)])
    se = x.std() / math.sqrt(80) * math.sqrt(1 - 80 / 400)  # finite-population standard error of one draw
    assert abs(draws.mean() - x.mean()).item() < 4 * se.item() / math.sqrt(3000)


def test_subsampled_mean_gradient_and_guards():
    x = torch.ones(20, requires_grad=True)
    subsampled_mean(x, 0.2).backward()
    assert int((x.grad != 0).sum()) == 4 and torch.allclose(x.grad[x.grad != 0], torch.full((4,), 0.25))
    y = torch.tensor([1.0, 2.0, 3.0])  # int(0.2 * 3) = 0: one random element, never NaN
    assert subsampled_mean(y, 0.2).item() in (1.0, 2.0, 3.0)
    assert subsampled_mean(torch.zeros(0), 0.2).item() == 0.0
    for frac in (0.0, 1.5):
        with pytest.raises(AssertionError):  # a caller error (config.AgentConfig checks subsample_frac)
            subsampled_mean(y, frac)


# ---------------------------------------------------------------------------------------------- beta
def test_beta_schedule():
    assert [beta_at(n, AgentConfig()) for n in (0, 3e7, 1e9)] == [10.0, 10.0, 10.0]
    c = AgentConfig(beta_schedule="loglinear")
    assert beta_at(0, c) == pytest.approx(0.01)
    assert beta_at(25e6, c) == pytest.approx(0.01)
    assert beta_at(37.5e6, c) == pytest.approx(math.sqrt(0.01 * 10.0)) == pytest.approx(0.316, abs=1e-3)
    assert beta_at(50e6, c) == pytest.approx(10.0)
    assert beta_at(60e6, c) == pytest.approx(10.0)
    b = AgentConfig(beta_schedule="loglinear", beta_unit="budget", beta_decay_start=0.25, beta_decay_steps=0.5)
    assert beta_at(10 ** 9, b, progress=0.2) == pytest.approx(0.01)  # frames are ignored, progress counts
    assert beta_at(0, b, progress=0.5) == pytest.approx(math.sqrt(0.01 * 10.0))
    assert beta_at(0, b, progress=0.75) == pytest.approx(10.0)
    with pytest.raises(AssertionError, match="progress"):
        beta_at(0, b)
    with pytest.raises(KitError, match="fractions"):
        AgentConfig(beta_schedule="loglinear", beta_unit="budget")  # s0 = D = 2.5e7 are not fractions


# ---------------------------------------------------------------------------------------------- aux losses
def _batch(T=3, N=2, seed=0):
    g = torch.Generator().manual_seed(seed)
    r = lambda *s: torch.randn(*s, generator=g)  # noqa: E731
    obs = {"gps": r(T, N, 2), "compass": r(T, N, 1), "pointgoal": r(T, N, 2)}
    obs["pointgoal_with_gps"] = obs["pointgoal"] - obs["gps"]
    out = {"gps_pred": r(T, N, 2).requires_grad_(), "compass_pred": r(T, N, 1).requires_grad_(),
           "delta_pred": r(T, N, 3).requires_grad_(), "mu": r(T, N, 4).requires_grad_(),
           "sigma": (r(T, N, 4).exp()).requires_grad_()}
    return out, obs


def test_aux_losses_by_hand():
    cfg = AgentConfig(aux_reduction="mean", delta_target="start_frame")
    out, obs = _batch()
    masks = torch.tensor([[0.0, 1.0], [1.0, 0.0], [1.0, 1.0]])  # env 1 restarts at step 1
    with torch.no_grad():
        out["delta_pred"][1, 1] = 1e6  # an invalid pair (mask 0): must not count
    terms = aux_losses(out, obs, masks, cfg)
    gp, gt = out["gps_pred"].detach(), obs["gps"]
    assert terms["gps"].item() == pytest.approx(((gp - gt) ** 2).mean().item(), rel=1e-5)
    ad = lambda a, b: math.acos(max(-0.99, min(0.99, math.cos(a - b))))  # noqa: E731
    cp, ct = out["compass_pred"].detach(), obs["compass"]
    assert terms["compass"].item() == pytest.approx(
        sum(ad(cp[t, n, 0].item(), ct[t, n, 0].item()) for t in range(3) for n in range(2)) / 6, rel=1e-5)
    dp = out["delta_pred"].detach()
    pairs = [(1, 0), (2, 0), (2, 1)]  # steps t >= 1 with mask 1
    dg = [((dp[t, n, :2] - (gt[t, n] - gt[t - 1, n])) ** 2).mean().item() for t, n in pairs]
    assert terms["delta_gps"].item() == pytest.approx(sum(dg) / 3, rel=1e-5)
    dc = [ad(dp[t, n, 2].item(), (ct[t, n, 0] - ct[t - 1, n, 0]).item()) for t, n in pairs]
    assert terms["delta_compass"].item() == pytest.approx(sum(dc) / 3, rel=1e-5)
    err = ((obs["pointgoal"] - gp) - obs["pointgoal_with_gps"]).norm(dim=-1).mean()  # = |gps - gps_pred|
    assert terms["egomotion_error"].item() == pytest.approx(err.item(), rel=1e-5)
    assert not terms["egomotion_error"].requires_grad
    # the chance levels: the losses of predicting the start pose, over every element (not subsampled)
    assert terms["gps_zero"].item() == pytest.approx((gt ** 2).mean().item(), rel=1e-6)
    assert terms["compass_zero"].item() == pytest.approx(
        sum(ad(0.0, ct[t, n, 0].item()) for t in range(3) for n in range(2)) / 6, rel=1e-5)


def test_aux_chance_levels_of_a_start_pose_head():
    """A head that predicts the start pose scores exactly gps_zero / compass_zero; the values by hand."""
    gps = torch.tensor([[[3.0, 4.0]], [[0.0, 1.0]]])  # (T=2, N=1, 2): mean of 9, 16, 0, 1 = 6.5
    compass = torch.tensor([[[math.pi / 2]], [[-math.pi / 4]]])
    obs = {"gps": gps, "compass": compass, "pointgoal": torch.zeros(2, 1, 2), "pointgoal_with_gps": -gps}
    out = {"gps_pred": torch.zeros(2, 1, 2), "compass_pred": torch.zeros(2, 1, 1), "delta_pred": torch.zeros(2, 1, 3)}
    terms = aux_losses(out, obs, torch.tensor([[0.0], [1.0]]), AgentConfig(aux_reduction="mean"))
    assert terms["gps_zero"].item() == pytest.approx(6.5)
    assert terms["gps"].item() == pytest.approx(6.5)  # the start-pose head scores exactly its chance level
    assert terms["compass_zero"].item() == pytest.approx(3 * math.pi / 8, rel=1e-6)  # (pi/2 + pi/4) / 2
    assert terms["compass_zero"].item() == pytest.approx(terms["compass"].item(), rel=1e-6)


def test_aux_losses_agent_frame_target():
    cfg = AgentConfig(aux_reduction="mean")
    c = math.radians(30.0)
    gps = torch.stack([torch.zeros(2), M(c) @ torch.tensor([0.25, 0.10])])[:, None]  # (2, 1, 2)
    obs = {"gps": gps, "compass": torch.tensor([[[c]], [[c]]]), "pointgoal": torch.zeros(2, 1, 2)}
    obs["pointgoal_with_gps"] = obs["pointgoal"] - gps
    out = {"gps_pred": gps.clone(), "compass_pred": obs["compass"].clone(),
           "delta_pred": torch.tensor([[[0.0, 0.0, 0.0]], [[0.25, 0.10, 0.0]]])}
    terms = aux_losses(out, obs, torch.tensor([[0.0], [1.0]]), cfg)
    assert terms["delta_gps"].item() == pytest.approx(0.0, abs=1e-10)  # perfect agent-frame prediction
    assert terms["delta_compass"].item() == pytest.approx(math.acos(0.99), abs=1e-6)  # the floor
    code = aux_losses(out, obs, torch.tensor([[0.0], [1.0]]),
                      AgentConfig(aux_reduction="mean", delta_target="opposite_rotation"))
    assert code["delta_gps"].item() == pytest.approx(((0.25 - 0.2116) ** 2 + (0.10 + 0.1665) ** 2) / 2, abs=1e-3)


def test_aux_losses_need_privileged():
    out, obs = _batch()
    obs.pop("gps")
    with pytest.raises(AssertionError, match="gps"):
        aux_losses(out, obs, torch.ones(3, 2), AgentConfig())


# ---------------------------------------------------------------------------------------------- total
def test_total_loss_composition():
    out, obs = _batch(T=4, N=3)
    masks = torch.ones(4, 3)
    for use_aux in (True, False):
        cfg = AgentConfig(aux_reduction="mean", kl_reduction="sum", use_aux=use_aux)
        total, t = ib_aux_loss(out, obs, masks, cfg, beta=10.0)
        assert set(t) == {"information", "gps", "compass", "delta_gps", "delta_compass", "egomotion_error",
                          "gps_zero", "compass_zero", "beta"}
        info = kl_standard_normal(out["mu"], out["sigma"]).sum(-1).mean()
        assert t["information"].item() == pytest.approx(info.item(), rel=1e-6)
        aux = t["gps"] + t["compass"] + t["delta_gps"] + t["delta_compass"]
        expected = 10.0 * info + aux if use_aux else 10.0 * info  # docs/agent.md §4: beta*information only
        assert total.item() == pytest.approx(expected.item(), rel=1e-6)
        grads = torch.autograd.grad(total, [out["gps_pred"], out["delta_pred"], out["mu"]], allow_unused=True)
        if use_aux:
            assert all(gr is not None and gr.abs().sum() > 0 for gr in grads)
        else:
            assert grads[0] is None and grads[1] is None and grads[2].abs().sum() > 0
            assert not t["gps"].requires_grad  # logged, detached
    cfg = AgentConfig(aux_reduction="mean", kl_reduction="sum", aux_scale=0.1)  # the probe's knob scales aux only
    total, t = ib_aux_loss(out, obs, masks, cfg, beta=10.0)
    assert total.item() == pytest.approx((10.0 * t["information"] + 0.1 * aux).item(), rel=1e-6)
    with pytest.raises(AssertionError):
        ib_aux_loss(out, obs, masks, AgentConfig(), beta=float("nan"))


def test_total_loss_subsampled_default_is_finite():
    out, obs = _batch(T=2, N=1)  # tiny: int(0.2 * n) = 0 for several terms
    total, t = ib_aux_loss(out, obs, torch.ones(2, 1), AgentConfig(), beta=10.0, generator=torch.Generator())
    assert torch.isfinite(total)
    assert all(math.isfinite(float(v.detach()) if torch.is_tensor(v) else v) for v in t.values())
