"""The belief LSTM over a rollout chunk with episode resets (docs/agent.md §2 row 9), in one pass per layer.

An nn.LSTM call cannot reset its state in the middle of a sequence, so a chunk with resets needs one call per span
between resets; with a STOP-happy early policy that is a call for almost every step, and on a CPU each call of
the small mini LSTM costs ~0.2 ms forward and ~0.3 ms backward, whatever its length (docs/performance.md §3).
Here every layer is one loop over the chunk's steps that zeroes the state where mask_t = 0, with a hand-written
backward (backpropagation through time, below), so the per-step cost is a few tensor ops. The maths is nn.LSTM's
(PyTorch's gate order i, f, g, o; biases b_ih + b_hh), with the nn.LSTM module's own weights:

  h, c  <- m_t * h, m_t * c                              (m_t = 0: step t starts an episode)
  i, f, g, o = sigmoid, sigmoid, tanh, sigmoid of  x_t W_ih^T + h W_hh^T + b_ih + b_hh
  c_t = f * c + i * g,   h_t = o * tanh(c_t)

Each step computes its own input projection, so a pass over T steps is the same sequence of ops as T passes of
one step (the rollout's `act`): the two agree bit for bit (tests/test_lstm.py). Against nn.LSTM the results
agree to float32 rounding (~1e-7), not bitwise: nn.LSTM runs oneDNN kernels.
"""

from __future__ import annotations

import torch
from torch import nn


class _MaskedLSTMLayer(torch.autograd.Function):
    """One layer over (T, N, D) with masks (T, N, 1); returns (out (T, N, H), h_T, c_T)."""

    @staticmethod
    def forward(ctx, x, masks, h, c, w_ih, w_hh, b_ih, b_hh):
        T, N, _ = x.shape
        H = h.shape[-1]
        bias = b_ih + b_hh
        acts = x.new_empty(T, N, 4 * H)  # activated gates i, f, g, o
        prev_c = x.new_empty(T, N, H)  # m_t * c_{t-1}
        prev_h = x.new_empty(T, N, H)  # m_t * h_{t-1}
        tanh_c = x.new_empty(T, N, H)
        out = x.new_empty(T, N, H)
        w_ih_t, w_hh_t = w_ih.t(), w_hh.t()
        steps = zip(x.unbind(0), masks.unbind(0), acts.unbind(0), prev_c.unbind(0), prev_h.unbind(0),
                    tanh_c.unbind(0), out.unbind(0))
        for x_t, m_t, a, pc, ph, tc, h_t in steps:
            torch.mul(h, m_t, out=ph)
            torch.mul(c, m_t, out=pc)
            gates = torch.addmm(bias, x_t, w_ih_t).addmm_(ph, w_hh_t)
            torch.sigmoid(gates, out=a)
            torch.tanh(gates[:, 2 * H:3 * H], out=a[:, 2 * H:3 * H])
            i, f, g, o = a.chunk(4, 1)
            c = torch.addcmul(f * pc, i, g)
            torch.tanh(c, out=tc)
            h = torch.mul(o, tc, out=h_t)
        ctx.save_for_backward(x, masks, w_ih, w_hh, acts, prev_c, prev_h, tanh_c)
        return out, h.clone(), c

    @staticmethod
    def backward(ctx, d_out, d_h, d_c):
        x, masks, w_ih, w_hh, acts, prev_c, prev_h, tanh_c = ctx.saved_tensors
        T, N, _ = x.shape
        H = prev_h.shape[-1]
        i, f, g, o = acts.chunk(4, 2)
        # what does not depend on the recursion, for all steps at once
        d_act = torch.cat([i * (1 - i), f * (1 - f), 1 - g * g, o * (1 - o)], 2)  # activation derivatives
        from_c = torch.cat([g, prev_c, i], 2).mul_(d_act[..., :3 * H]).view(T, N, 3, H)  # dc_t -> i, f, g pre-acts
        from_h = tanh_c * d_act[..., 3 * H:]  # dh_t -> o pre-activation
        c_to_h = o * (1 - tanh_c * tanh_c)  # dc_t / dh_t
        keep_c = f * masks  # dc_{t-1} / dc_t
        d_gates = x.new_empty(T, N, 4 * H)
        dh = d_h.clone() if d_h is not None else x.new_zeros(N, H)
        dc = d_c.clone() if d_c is not None else x.new_zeros(N, H)
        d_out = d_out.unbind(0) if d_out is not None else [None] * T
        steps = zip(d_out, d_gates.unbind(0), from_c.unbind(0), from_h.unbind(0), c_to_h.unbind(0),
                    keep_c.unbind(0), masks.unbind(0))
        for d_o, dg, fc, fh, ch, kc, m_t in reversed(list(steps)):  # t = T-1 ... 0; dh, dc arrive from step t+1
            if d_o is not None:
                dh = dh + d_o  # h_t is also this step's output
            dc = torch.addcmul(dc, dh, ch)  # + dh_t * o * (1 - tanh^2 c_t)
            torch.mul(fc, dc.unsqueeze(1), out=dg[:, :3 * H].view(N, 3, H))  # i, f, g pre-activations
            torch.mul(fh, dh, out=dg[:, 3 * H:])  # o pre-activation
            dh = torch.mm(dg, w_hh).mul_(m_t)  # to h_{t-1} through h W_hh^T and the reset mask
            dc = dc * kc  # to c_{t-1} through f * (m_t * c_{t-1})
        flat = d_gates.view(T * N, 4 * H)  # the weights' gradients: one matmul over all steps
        d_x = torch.mm(flat, w_ih).view_as(x)
        d_w_ih = torch.mm(flat.t(), x.reshape(T * N, -1))
        d_w_hh = torch.mm(flat.t(), prev_h.view(T * N, H))
        d_b = flat.sum(0)
        return d_x, None, dh, dc, d_w_ih, d_w_hh, d_b, d_b


def masked_lstm(lstm: nn.LSTM, x: torch.Tensor, masks: torch.Tensor, h: torch.Tensor, c: torch.Tensor):
    """lstm's layers over x (T, N, D) with the state zeroed where masks (T, N) is 0; h, c (L, N, H).
    Returns (out (T, N, H), h_T (L, N, H), c_T (L, N, H))."""
    m = masks.reshape(*masks.shape[:2], 1).to(x.dtype)
    hs, cs = [], []
    for k in range(lstm.num_layers):
        x, hk, ck = _MaskedLSTMLayer.apply(x, m, h[k], c[k], getattr(lstm, f"weight_ih_l{k}"),
                                           getattr(lstm, f"weight_hh_l{k}"), getattr(lstm, f"bias_ih_l{k}"),
                                           getattr(lstm, f"bias_hh_l{k}"))
        hs.append(hk)
        cs.append(ck)
    return x, torch.stack(hs), torch.stack(cs)
