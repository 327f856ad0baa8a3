"""PointNav step reward r_t = slack + (D_{t-1} - D_t) + [bonus on success] (docs/simulator.md §4.2, docs/agent.md §6).

D is the geodesic DistanceToGoal. Options: docs/agent.md §11 row 1 (slack) and §11 row 16 (STOP step).
"""

import math

from replicate.config import RewardConfig
from replicate.errors import KitError

SLACK_PAPER = -0.01  # docs/agent.md §6 / §11 row 1: the paper's lambda = 0.01 (`--set task.reward.slack=-0.01`)


def success_bonus(cfg: RewardConfig, success_distance: float, distance: float) -> float:
    """Success bonus: constant success_reward, or DSR success_reward * exp((R - d) / R) (docs/agent.md §6)."""
    if not cfg.dsr:
        return float(cfg.success_reward)
    if not success_distance > 0:
        raise KitError(f"DSR needs a positive success distance, got {success_distance!r}")
    return float(cfg.success_reward) * math.exp((success_distance - distance) / success_distance)


def step_reward(cfg: RewardConfig, success_distance: float, prev_distance: float, distance: float,
                success: bool, stop_called: bool) -> float:
    """r_t = slack + (D_{t-1} - D_t) + [bonus if success] (docs/simulator.md §4.2);
    stop_step="bonus_only": the STOP step gets only the success term (docs/agent.md §6)."""
    if success and not stop_called:
        raise KitError("success without STOP: habitat's Success needs STOP to be called (docs/simulator.md §4.1)")
    bonus = success_bonus(cfg, success_distance, distance) if success else 0.0
    if stop_called and cfg.stop_step == "bonus_only":
        return bonus
    return float(cfg.slack) + (float(prev_distance) - float(distance)) + bonus
