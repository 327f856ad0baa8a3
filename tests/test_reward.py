"""Step reward against hand-computed values (docs/simulator.md §4.2; docs/agent.md §6, §11 rows 1 and 16)."""

import math

import pytest

from replicate.config import RewardConfig
from replicate.errors import KitError
from replicate.task.reward import SLACK_PAPER, step_reward

R = 0.36


def test_defaults():
    cfg = RewardConfig()
    assert (cfg.slack, cfg.success_reward, cfg.dsr, cfg.stop_step) == (-0.001, 2.5, False, "full_reward")
    assert SLACK_PAPER == -0.01
    assert step_reward(cfg, R, 1.0, 1.0, False, False) == pytest.approx(-0.001)  # a turn: slack only


def test_progress_sign():
    cfg = RewardConfig()
    assert step_reward(cfg, R, 1.0, 0.75, False, False) == pytest.approx(0.249)  # closer: positive
    assert step_reward(cfg, R, 0.75, 1.0, False, False) == pytest.approx(-0.251)  # farther: negative


def test_constant_bonus():
    cfg = RewardConfig()
    assert step_reward(cfg, R, 0.3, 0.3, True, True) == pytest.approx(2.499)  # code: slack + 0 + 2.5
    assert step_reward(cfg, R, 0.3, 0.3, False, True) == pytest.approx(-0.001)  # failed STOP


def test_dsr_bonus_values():
    cfg = RewardConfig(dsr=True, slack=0.0)
    assert step_reward(cfg, R, 0.36, 0.36, True, True) == pytest.approx(2.5)
    assert round(step_reward(cfg, R, 0.18, 0.18, True, True), 2) == 4.12
    assert step_reward(cfg, R, 0.0, 0.0, True, True) == pytest.approx(2.5 * math.e)
    assert round(2.5 * math.e, 2) == 6.80


def test_paper_stop_step():
    cfg = RewardConfig(stop_step="bonus_only", slack=SLACK_PAPER)
    assert step_reward(cfg, R, 1.0, 0.75, False, False) == pytest.approx(0.24)  # non-STOP: slack + progress
    assert step_reward(cfg, R, 0.3, 0.3, True, True) == 2.5  # STOP: only the success term
    assert step_reward(cfg, R, 0.5, 0.5, False, True) == 0.0
    cfg = RewardConfig(stop_step="bonus_only", dsr=True)
    assert round(step_reward(cfg, R, 0.18, 0.18, True, True), 2) == 4.12


def test_trajectory_sum():
    # d: 1.0 -> 0.75 (fwd) -> 0.75 (turn) -> 0.5 (fwd) -> 0.3 (fwd) -> STOP at 0.3 (success).
    ds = [1.0, 0.75, 0.75, 0.5, 0.3, 0.3]
    stops = [False, False, False, False, True]

    def total(cfg):
        return sum(step_reward(cfg, R, ds[i], ds[i + 1], stops[i], stops[i]) for i in range(5))

    # code: 0.249 - 0.001 + 0.249 + 0.199 + 2.499
    assert total(RewardConfig()) == pytest.approx(3.195)
    # code + DSR: the STOP step's bonus is 2.5 * exp(0.06 / 0.36) = 2.953401...
    assert total(RewardConfig(dsr=True)) == pytest.approx(0.696 - 0.001 + 2.5 * math.exp(1 / 6))
    assert total(RewardConfig(dsr=True)) == pytest.approx(3.648401, abs=1e-6)
    # paper, lambda = 0.01: 0.24 - 0.01 + 0.24 + 0.19 + 2.5
    assert total(RewardConfig(slack=-0.01, stop_step="bonus_only")) == pytest.approx(3.16)


def test_errors():
    with pytest.raises(KitError):
        RewardConfig(stop_step="both")
    with pytest.raises(KitError):
        step_reward(RewardConfig(), R, 1.0, 0.3, True, False)  # success needs STOP
    with pytest.raises(KitError):
        step_reward(RewardConfig(dsr=True), 0.0, 0.1, 0.0, True, True)
