"""Ego-motion in the agent's frame and its integration into an estimated GPS+Compass: the arithmetic of the odometry
baseline (Datta et al., the paper's Sec. 2 and Tables 2-3; docs/odometry.md). A visual-odometry model predicts each
step's move (forward, right, dtheta) in the frame the agent had before the step; integrating those moves from the
episode start gives the estimated GPS and compass that replace the true sensor of the GPS+Compass agent.

Conventions are the sensors' (docs/simulator.md §4.4): 2-D vectors are [forward, right] in metres, angles are CCW
(left) positive, M(c) = [[cos c, sin c], [-sin c, cos c]] takes an agent-frame vector at heading c into the start
frame.
"""

from __future__ import annotations

import numpy as np

from replicate.task import sensors


def _m(c: np.ndarray, v: np.ndarray) -> np.ndarray:
    """M(c) v for N headings and N 2-vectors."""
    cos, sin = np.cos(c), np.sin(c)
    return np.stack([cos * v[:, 0] + sin * v[:, 1], -sin * v[:, 0] + cos * v[:, 1]], 1)


def delta_pose(pos0, yaw0, pos1, yaw1) -> np.ndarray:
    """The true move from pose 0 to pose 1 of N agents, in pose 0's frame: (N, 3) [forward, right, dtheta]."""
    pos0, pos1 = np.atleast_2d(pos0).astype(float), np.atleast_2d(pos1).astype(float)
    yaw0, yaw1 = np.atleast_1d(yaw0).astype(float), np.atleast_1d(yaw1).astype(float)
    fr = sensors.start_frame_batch(pos0, yaw0, pos1)  # pose 1's position in pose 0's frame
    return np.concatenate([fr, sensors.compass_batch(yaw0, yaw1)[:, None]], 1)


def integrate(gps: np.ndarray, compass: np.ndarray, delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One step of dead reckoning for N agents: gps' = gps + M(c) [forward, right] (docs/simulator.md §4.4's
    identity), c' = c + dtheta wrapped to (-pi, pi]."""
    gps, compass, delta = np.atleast_2d(gps), np.atleast_1d(compass), np.atleast_2d(delta)
    return gps + _m(compass, delta[:, :2]), sensors.compass_batch(np.zeros_like(compass), compass + delta[:, 2])


def goal_from_estimate(pointgoal: np.ndarray, gps: np.ndarray, compass: np.ndarray, coords: str) -> np.ndarray:
    """The goal relative to the estimated current pose, as the GPS+Compass agent's `pointgoal` input: the
    start-frame goal [forward, right] less the estimated GPS, rotated into the estimated heading, M(-c)(pg - gps),
    then CARTESIAN or POLAR (docs/simulator.md §4.4)."""
    v = _m(-np.atleast_1d(compass), np.atleast_2d(pointgoal) - np.atleast_2d(gps))
    return np.stack([sensors.cartesian_or_polar(x, coords) for x in v])


def depth_to_uint8(depth: np.ndarray) -> np.ndarray:
    """Normalized depth [0, 1] (N, H, W, 1) as uint8 (N, H, W), the form the VO model is trained and run on."""
    return np.round(np.clip(depth[..., 0], 0.0, 1.0) * 255).astype(np.uint8)


def dead_reckoning(actions: np.ndarray, forward_step: float, turn_angle_deg: float) -> np.ndarray:
    """The move each action says it makes, with no noise and no wall: (N, 3) [forward, right, dtheta] for actions
    0 STOP, 1 MOVE_FORWARD, 2 TURN_LEFT, 3 TURN_RIGHT (the baseline the odometry model must beat)."""
    a = np.asarray(actions)
    turn = np.deg2rad(turn_angle_deg)
    return np.stack([np.where(a == 1, forward_step, 0.0), np.zeros(len(a)),
                     np.select([a == 2, a == 3], [turn, -turn], 0.0)], 1)


def to_cartesian(pointgoal: np.ndarray, coords: str) -> np.ndarray:
    """N PointGoals in `coords` as CARTESIAN [forward, right]: POLAR [rho, -phi] -> rho [cos phi, sin phi]."""
    pg = np.atleast_2d(pointgoal)
    if coords == "cartesian":
        return pg
    phi = -pg[:, 1]
    return np.stack([pg[:, 0] * np.cos(phi), pg[:, 0] * np.sin(phi)], 1)
