"""PointNav step reward r_t = slack + (D_{t-1} - D_t) + [bonus on success] (habitat.md §4.2, paper.md §6).

D is the geodesic DistanceToGoal. Options: paper.md §11 row 1 (slack) and row 16 (STOP step).
"""

import math
from dataclasses import dataclass

from replicate.errors import KitError

SLACK_CODE = -0.001  # paper.md §6 / §11 row 1: the authors' default.py, never overridden (kit default)
SLACK_PAPER = -0.01  # paper.md §6 / §11 row 1: the paper's lambda = 0.01 (`slack=paper`)
STOP_STEPS = ("code", "paper")  # paper.md §11 row 16


@dataclass
class RewardConfig:
    """Reward settings (paper.md §6, §11 rows 1 and 16)."""

    slack: float = SLACK_CODE  # paper.md §11 row 1: code -0.001; the paper's lambda = 0.01 is slack = -0.01
    success_reward: float = 2.5  # habitat.md §4.2: SUCCESS_REWARD (habitat-lab >= 0.1.7, HC2020, the paper)
    dsr: bool = False  # paper.md §6: bonus success_reward * exp((R - d) / R), R = success distance
    stop_step: str = "code"  # paper.md §11 row 16: "code" slack + progress + bonus; "paper" bonus only

    def __post_init__(self):
        if self.stop_step not in STOP_STEPS:
            raise KitError(f"stop_step must be one of {STOP_STEPS}, got {self.stop_step!r}")


def success_bonus(cfg: RewardConfig, success_distance: float, distance: float) -> float:
    """Success bonus: constant success_reward, or DSR success_reward * exp((R - d) / R) (paper.md §6)."""
    if not cfg.dsr:
        return float(cfg.success_reward)
    if not success_distance > 0:
        raise KitError(f"DSR needs a positive success distance, got {success_distance!r}")
    return float(cfg.success_reward) * math.exp((success_distance - distance) / success_distance)


def step_reward(cfg: RewardConfig, success_distance: float, prev_distance: float, distance: float,
                success: bool, stop_called: bool) -> float:
    """r_t = slack + (D_{t-1} - D_t) + [bonus if success] (habitat.md §4.2); stop_step="paper": STOP step gets only the success term (paper.md §6)."""
    if success and not stop_called:
        raise KitError("success without STOP: habitat's Success needs STOP to be called (habitat.md §4.1)")
    bonus = success_bonus(cfg, success_distance, distance) if success else 0.0
    if stop_called and cfg.stop_step == "paper":
        return bonus
    return float(cfg.slack) + (float(prev_distance) - float(distance)) + bonus
