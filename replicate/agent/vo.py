"""The odometry baseline's visual-odometry model (docs/odometry.md §3): two consecutive depth frames, stacked as
channels, and the action taken between them -> the move (forward, right, dtheta) in the frame before the step.
A small convolutional net in the spirit of Datta et al.'s (their model takes RGB-D; the kit's agents see depth)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch import nn

from replicate.agent.policy import NUM_ACTIONS
from replicate.errors import KitError
from replicate.io import load_checkpoint
from replicate.task.odometry import depth_to_uint8, goal_from_estimate, integrate, to_cartesian


class VisualOdometry(nn.Module):
    def __init__(self, height: int, width: int, channels: int = 32, hidden: int = 256):
        super().__init__()
        c = channels
        self.convs = nn.Sequential(
            nn.Conv2d(2, c, 5, stride=2, padding=2), nn.ReLU(),
            nn.Conv2d(c, 2 * c, 3, stride=2, padding=1), nn.ReLU(),
            nn.Conv2d(2 * c, 2 * c, 3, stride=2, padding=1), nn.ReLU(),
            nn.AdaptiveAvgPool2d(4), nn.Flatten())
        self.head = nn.Sequential(nn.Linear(2 * c * 16 + NUM_ACTIONS, hidden), nn.ReLU(), nn.Linear(hidden, 3))
        self.size = (height, width)

    def forward(self, before: torch.Tensor, after: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """before, after: (N, H, W) depth in [0, 1]; action: (N,) -> (N, 3) [forward, right, dtheta]."""
        x = self.convs(torch.stack([before, after], 1).float())
        a = nn.functional.one_hot(action.long(), NUM_ACTIONS).float()
        return self.head(torch.cat([x, a], 1))


def load_vo(path) -> VisualOdometry:
    """A `replicate vo train` run's vo.pt (weights only)."""
    ckpt = load_checkpoint(Path(path))
    if "vo" not in ckpt:
        raise KitError(f"{path}: not a vo.pt of `replicate vo train`")
    model = VisualOdometry(*ckpt["size"], ckpt["channels"], ckpt["hidden"])
    model.load_state_dict(ckpt["vo"])
    return model.eval()


class OdometryTracker:
    """The integrated VO estimate of N agents' GPS and compass, reset at each episode start (docs/odometry.md §4):
    the GPS+Compass agent's sensor at eval."""

    def __init__(self, model: VisualOdometry, num_envs: int):
        self.model, self.gps, self.compass = model, np.zeros((num_envs, 2)), np.zeros(num_envs)

    @staticmethod
    def frames(depth):
        """Depth as the VO model was trained on it: uint8-quantized, back in [0, 1]."""
        return torch.from_numpy(depth_to_uint8(depth) / 255.0)

    def step(self, before, after, actions, moved, nominal=None):
        """Integrate the predicted move of every agent, keep it as `last` (the estimate at the step's end, the drift
        figure's), then go on from it for the agents in `moved` (their episode goes on) and reset the others. For an
        agent whose episode ended, `after` is already the next episode's first frame (and the action mostly STOP,
        which the VO never saw): its last move is `nominal` (the action's own move, dead reckoning) when given."""
        with torch.no_grad():
            delta = self.model(self.frames(before), self.frames(after), torch.as_tensor(actions)).double().numpy()
        if nominal is not None:
            delta[~moved] = np.asarray(nominal, dtype=float)[~moved]
        gps, compass = integrate(self.gps, self.compass, delta)
        self.last = gps.copy()
        self.gps[moved], self.compass[moved] = gps[moved], compass[moved]
        self.gps[~moved], self.compass[~moved] = 0.0, 0.0

    def pointgoal(self, pointgoal_start, coords: str):
        """The goal relative to the estimated pose, from the start-frame PointGoal in the task's coordinates."""
        pg = to_cartesian(np.asarray(pointgoal_start, float), coords)
        return goal_from_estimate(pg, self.gps, self.compass, coords).astype(np.float32)
