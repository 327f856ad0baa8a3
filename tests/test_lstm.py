"""The masked LSTM pass (replicate/agent/lstm.py, docs/performance.md §3): its gradient, its agreement with
nn.LSTM run span by span between resets (the kit's implementation before), and bit-for-bit equality of one pass
over a chunk with the same chunk stepped one step at a time (as the rollout's `act` runs it)."""

import pytest
import torch
from torch import nn

from replicate.agent.lstm import _MaskedLSTMLayer, masked_lstm

T, N, D, H, L = 12, 5, 7, 6, 2


def _masks(dtype=torch.float32):
    m = torch.ones(T, N, dtype=dtype)
    m[0] = 0  # every env starts an episode at step 0
    m[3, 1] = m[4, 2] = m[4, 3] = m[9, 0] = m[11, 4] = 0  # resets inside the chunk, two at the same step
    return m


def _lstm(dtype=torch.float32):
    torch.manual_seed(0)
    return nn.LSTM(D, H, L).to(dtype)


def _span_reference(lstm, x, masks, h, c):
    """nn.LSTM once per span between resets, the state zeroed at a span's first step where the mask is 0."""
    resets = (masks[1:] == 0).any(1).nonzero().squeeze(-1).add(1).tolist()
    bounds, outs = [0, *resets, x.shape[0]], []
    for s, e in zip(bounds[:-1], bounds[1:]):
        m = masks[s].view(1, -1, 1)
        out, (h, c) = lstm(x[s:e], (h * m, c * m))
        outs.append(out)
    return torch.cat(outs, 0), h, c


def test_the_hand_written_backward_passes_gradcheck():
    torch.manual_seed(1)
    f64 = dict(dtype=torch.float64, requires_grad=True)
    args = (torch.randn(T, N, D, **f64), _masks(torch.float64).unsqueeze(-1), torch.randn(N, H, **f64),
            torch.randn(N, H, **f64), torch.randn(4 * H, D, **f64), torch.randn(4 * H, H, **f64),
            torch.randn(4 * H, **f64), torch.randn(4 * H, **f64))
    assert torch.autograd.gradcheck(lambda *a: _MaskedLSTMLayer.apply(*a), args)


def test_a_pass_over_the_chunk_equals_nn_lstm_span_by_span_values_and_gradients():
    lstm = _lstm(torch.float64)
    torch.manual_seed(2)
    x = torch.randn(T, N, D, dtype=torch.float64, requires_grad=True)
    h0 = torch.randn(L, N, H, dtype=torch.float64, requires_grad=True)
    c0 = torch.randn(L, N, H, dtype=torch.float64, requires_grad=True)
    masks = _masks(torch.float64)
    masks[0, 2:] = 1  # some envs carry their state into the chunk
    weights = torch.randn(T, N, H, dtype=torch.float64)  # a loss that weighs every output differently

    results = []
    for fn in (_span_reference, lambda *a: masked_lstm(*a)):
        for p in (x, h0, c0, *lstm.parameters()):
            p.grad = None
        out, h, c = fn(lstm, x, masks, h0, c0)
        ((out * weights).sum() + (h ** 2).sum() + c.sum()).backward()
        results.append([out, h, c] + [p.grad.clone() for p in (x, h0, c0, *lstm.parameters())])
    for a, b in zip(*results):
        torch.testing.assert_close(a, b, rtol=1e-10, atol=1e-12)  # the same maths (float64: rounding only)


def test_float32_agrees_with_nn_lstm_to_rounding():
    lstm = _lstm()
    torch.manual_seed(3)
    x, masks = torch.randn(T, N, D), _masks()
    h0 = c0 = torch.zeros(L, N, H)
    for a, b in zip(_span_reference(lstm, x, masks, h0, c0), masked_lstm(lstm, x, masks, h0, c0)):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("n", [4, 8])
def test_one_pass_over_a_chunk_equals_stepping_it_one_step_at_a_time_bit_for_bit(n):
    """At the mini agent's sizes (a 2-layer LSTM of 128 over 32 steps, the update's 4 envs and the rollout's 8):
    a pass that batched the input projection over all steps would differ here in the last bits."""
    torch.manual_seed(4)
    lstm, steps_n = nn.LSTM(128, 128, 2), 32
    x, masks = torch.randn(steps_n, n, 128), (torch.rand(steps_n, n) > 0.2).float()
    h = c = torch.zeros(2, n, 128)
    with torch.no_grad():
        out, h_T, c_T = masked_lstm(lstm, x, masks, h, c)
        steps = []
        for t in range(steps_n):
            o, h, c = masked_lstm(lstm, x[t:t + 1], masks[t:t + 1], h, c)
            steps.append(o)
    assert torch.equal(out, torch.cat(steps)) and torch.equal(h_T, h) and torch.equal(c_T, c)


def test_a_reset_forgets_everything_before_it():
    """Independent of any LSTM: from a reset on, an env's outputs are those of a fresh start at that step."""
    lstm = _lstm()
    torch.manual_seed(5)
    x, masks = torch.randn(T, N, D), _masks()
    h0 = c0 = torch.randn(L, N, H)
    with torch.no_grad():
        out, _, _ = masked_lstm(lstm, x, masks, h0, c0)
        fresh, _, _ = masked_lstm(lstm, x[9:, :1], torch.zeros(T - 9, 1), torch.randn(L, 1, H),
                                  torch.randn(L, 1, H))  # env 0 resets at step 9; its old state is irrelevant
        fresh_ones, _, _ = masked_lstm(lstm, x[9:, :1], torch.cat([torch.zeros(1, 1), torch.ones(T - 10, 1)]),
                                       torch.randn(L, 1, H), torch.randn(L, 1, H))
    torch.testing.assert_close(out[9:, 0], fresh_ones[:, 0], rtol=1e-6, atol=1e-7)  # one env alone: another matmul
    assert not torch.allclose(out[9:, 0], fresh[:, 0])  # zeroing at every step is not the same as once


@pytest.mark.parametrize("missing", ["h", "c", "out"])
def test_gradients_reach_the_inputs_whichever_outputs_are_used(missing):
    lstm = _lstm()
    x = torch.randn(T, N, D, requires_grad=True)
    out, h, c = masked_lstm(lstm, x, _masks(), torch.zeros(L, N, H), torch.zeros(L, N, H))
    loss = {"h": out.sum() + c.sum(), "c": out.sum() + h.sum(), "out": h.sum() + c.sum()}[missing]
    loss.backward()
    assert x.grad is not None and torch.isfinite(x.grad).all() and x.grad.abs().sum() > 0
