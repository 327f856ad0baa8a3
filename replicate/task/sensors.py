"""PointNav goal / GPS / compass sensors as pure numpy functions (docs/simulator.md §4.4).

World frame is y-up. A pose is (position (3,) [x, y, z], yaw); yaw rotates about +y and is
CCW seen from above (turning LEFT is +yaw). Forward = (-sin yaw, 0, -cos yaw), right =
(cos yaw, 0, -sin yaw), so yaw 0 faces -z with +x on the right. Every 2-D output is
[forward, right] (= [-v_z, v_x] of the vector rotated into the reference frame).
"""

import math

import numpy as np

from replicate.errors import KitError

COORDS = ("cartesian", "polar")  # docs/simulator.md §4.4: PointGoal CARTESIAN / POLAR


def _vec3(p, name: str) -> np.ndarray:
    """A position as a float (3,) array, or KitError."""
    a = np.asarray(p, dtype=np.float64)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise KitError(f"{name} must be a finite [x, y, z] position, got {p!r}")
    return a


def wrap_angle(a: float) -> float:
    """Angle wrapped to (-pi, pi] (docs/simulator.md §4.4: compass is a relative heading)."""
    return float(math.pi - (math.pi - float(a)) % (2.0 * math.pi))


def yaw_to_quaternion(yaw: float) -> list:
    """A yaw about +y as a quaternion [x, y, z, w] (habitat episode-file order)."""
    h = 0.5 * float(yaw)
    return [0.0, math.sin(h), 0.0, math.cos(h)]


def quaternion_to_yaw(q) -> float:
    """Yaw of a quaternion [x, y, z, w]: the heading of its rotated forward vector (0, 0, -1)."""
    a = np.asarray(q, dtype=np.float64)
    if a.shape != (4,) or not np.all(np.isfinite(a)) or np.linalg.norm(a) < 1e-12:
        raise KitError(f"a rotation must be a non-zero quaternion [x, y, z, w], got {q!r}")
    x, y, z, w = a / np.linalg.norm(a)
    # Third column of the rotation matrix, negated = R @ (0, 0, -1).
    fx = -2.0 * (x * z + w * y)
    fz = -(1.0 - 2.0 * (x * x + y * y))
    if math.hypot(fx, fz) < 1e-9:
        raise KitError(f"quaternion {q!r} points the forward axis straight up or down; it has no yaw")
    return float(math.atan2(-fx, -fz))  # forward = (-sin yaw, 0, -cos yaw)


def _forward_right(yaw: float):
    """World-frame forward and right unit vectors of a heading (kit conventions)."""
    s, c = math.sin(yaw), math.cos(yaw)
    return np.array([-s, 0.0, -c]), np.array([c, 0.0, -s])


def to_start_frame(start_pos, start_yaw: float, point) -> np.ndarray:
    """[forward0, right0] of point - start_pos in the start frame, = [-v_z, v_x] of R_start^-1 v
    (docs/simulator.md §4.4)."""
    v = _vec3(point, "point") - _vec3(start_pos, "start position")
    f, r = _forward_right(float(start_yaw))
    return np.array([v @ f, v @ r])


def from_start_frame(start_pos, start_yaw: float, fr) -> np.ndarray:
    """The world point whose start-frame [forward0, right0] is `fr` (the inverse of to_start_frame), at the start's
    height: where a GPS reading, true or predicted, puts the agent."""
    f, r = _forward_right(float(start_yaw))
    return _vec3(start_pos, "start position") + float(fr[0]) * f + float(fr[1]) * r


def cartesian_or_polar(fr: np.ndarray, coords: str) -> np.ndarray:
    """[forward, right] as given, or POLAR [rho, -phi] with phi = atan2(right, forward) (docs/simulator.md §4.4)."""
    if coords == "cartesian":
        return fr
    if coords == "polar":
        return np.array([math.hypot(fr[0], fr[1]), -math.atan2(fr[1], fr[0])])
    raise KitError(f"coords must be one of {COORDS}, got {coords!r}")


def gps(start_pos, start_yaw: float, pos) -> np.ndarray:
    """GPS = R_start^-1 (p - p_start) as [forward0, right0] in metres (docs/simulator.md §4.4)."""
    return to_start_frame(start_pos, start_yaw, pos)


def compass(start_yaw: float, yaw: float) -> float:
    """Compass = heading relative to the start, CCW/left positive, wrapped to (-pi, pi] (docs/simulator.md §4.4)."""
    return wrap_angle(float(yaw) - float(start_yaw))


def pointgoal(start_pos, start_yaw: float, goal, coords: str = "cartesian") -> np.ndarray:
    """PointGoal: the goal relative to the START pose, constant per episode (docs/simulator.md §4.4)."""
    return cartesian_or_polar(to_start_frame(start_pos, start_yaw, goal), coords)


def pointgoal_with_gps(start_pos, start_yaw: float, goal, pos) -> np.ndarray:
    """pointgoal_with_gps (the paper's code): goal minus current position in the start frame = pointgoal - gps
    (docs/simulator.md §4.4)."""
    return to_start_frame(start_pos, start_yaw, goal) - to_start_frame(start_pos, start_yaw, pos)


def pointgoal_with_gps_compass(pos, yaw: float, goal, coords: str = "cartesian") -> np.ndarray:
    """PointGoalWithGPSCompass: the goal relative to the CURRENT pose (docs/simulator.md §4.4)."""
    return cartesian_or_polar(to_start_frame(pos, yaw, goal), coords)


def start_frame_batch(start_pos: np.ndarray, start_yaw: np.ndarray, points: np.ndarray) -> np.ndarray:
    """`to_start_frame` for N poses at once: (N, 3), (N,), (N, 3) -> (N, 2) [forward0, right0]."""
    v = np.asarray(points, np.float64) - np.asarray(start_pos, np.float64)
    s, c = np.sin(start_yaw), np.cos(start_yaw)
    return np.stack([-s * v[:, 0] - c * v[:, 2], c * v[:, 0] - s * v[:, 2]], 1)


def compass_batch(start_yaw: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """`compass` for N poses: heading relative to the start, wrapped to (-pi, pi]."""
    return np.pi - np.mod(np.pi - (np.asarray(yaw) - np.asarray(start_yaw)), 2.0 * np.pi)
