"""Agent motion: actions, Habitat's step filter (sliding or not) and the collision flag (docs/simulator.md §3.4, §6).

Pose convention (habitat's): position [x, y, z] with y up; yaw about +y, CCW seen from above (turning left is +yaw);
forward = (-sin yaw, 0, -cos yaw), right = (cos yaw, 0, -sin yaw).
"""

from __future__ import annotations

import math

import numpy as np

from replicate.sim.navgrid import NavGrid

STOP, MOVE_FORWARD, TURN_LEFT, TURN_RIGHT = 0, 1, 2, 3  # habitat's action order
ACTION_NAMES = ("stop", "move_forward", "turn_left", "turn_right")


def forward_axis(yaw: float) -> np.ndarray:
    return np.array([-math.sin(yaw), 0.0, -math.cos(yaw)])


def right_axis(yaw: float) -> np.ndarray:
    return np.array([math.cos(yaw), 0.0, -math.sin(yaw)])


def _last_navigable(grid: NavGrid, a: np.ndarray, b: np.ndarray, step: float) -> tuple[np.ndarray, bool]:
    """Walk the straight segment a->b; return the last navigable point before it first leaves the navigable area
    (to ~1e-5 m) and whether the whole segment was navigable."""
    ax, az, dx, dz = float(a[0]), float(a[2]), float(b[0] - a[0]), float(b[2] - a[2])
    n = max(2, int(math.ceil(math.hypot(dx, dz) / step)) + 1)
    prev = 0.0
    for k in range(1, n):  # plain-Python walk: a few dozen scalar cell look-ups
        t = k / (n - 1)
        if not grid.navigable_at(ax + t * dx, az + t * dz):
            break
        prev = t
    else:
        return b.copy(), True
    lo, hi = prev, t
    for _ in range(14):  # bisection to the boundary crossing (bracket step / 2^14 < 1e-6 m)
        mid = (lo + hi) / 2
        if grid.navigable_at(ax + mid * dx, az + mid * dz):
            lo = mid
        else:
            hi = mid
    return a + lo * (b - a), False


def step_filter(grid: NavGrid, start: np.ndarray, end: np.ndarray, allow_sliding: bool) -> np.ndarray:
    """habitat-sim's `step_filter`: where a body motion start->end really ends (docs/simulator.md §6 "tryStep").

    * no sliding: stop where the straight segment first leaves the navigable area;
    * sliding: the same contact point, then the rest of the motion minus its component into the wall
      (the wall's normal is the gradient of the navigable area's signed distance), again stopped at the boundary.
    Targets inside the navigable area along a clear segment are reached exactly.
    """
    start = np.asarray(start, dtype=np.float64)
    end = np.asarray(end, dtype=np.float64)
    if not grid.is_navigable(start):  # habitat: a start that does not snap stays where it is
        return start.copy()
    step = grid.cell / 5
    contact, clear = _last_navigable(grid, start, end, step)
    if not clear and allow_sliding:
        rest = end - contact
        n2 = grid.wall_normal(contact)  # (x, z), into the navigable area
        n = np.array([n2[0], 0.0, n2[1]])
        into = float(np.dot(rest, n))
        if into < 0:
            rest = rest - into * n  # drop the component pushing into the wall: slide along it
        if np.linalg.norm(rest) > 1e-9:
            contact, _ = _last_navigable(grid, contact, contact + rest, step)
    out = contact
    out[1] = float(grid.height_at(out))  # stand on the floor (habitat sets the last polygon's height)
    return out


def collided(start: np.ndarray, filtered: np.ndarray, end: np.ndarray) -> bool:
    """habitat-sim's collision flag: any shortened step (object_controls.py)."""
    d_f = np.asarray(filtered) - np.asarray(start)
    d_e = np.asarray(end) - np.asarray(start)
    return bool(np.dot(d_f, d_f) + 1e-5 < np.dot(d_e, d_e))


def apply_action(grid: NavGrid, position: np.ndarray, yaw: float, action: int, *, forward_step: float = 0.25,
                 turn_angle_deg: float = 30.0, allow_sliding: bool = True, noise=None,
                 rng: np.random.Generator | None = None) -> tuple[np.ndarray, float, bool]:
    """One body action: translate, then rotate; the step filter acts on the position change only (§3.4 step 4).

    `noise` is an `ActuationNoise` (PyRobot/LoCoBot model) or None for habitat's noiseless `v0` actions.
    Returns (new position, new yaw, collided)."""
    position = np.asarray(position, dtype=np.float64)
    if action == STOP:
        return position.copy(), yaw, False
    name = ACTION_NAMES[action]
    if noise is None:
        fwd = forward_step if action == MOVE_FORWARD else 0.0
        right = 0.0
        rot = {MOVE_FORWARD: 0.0, TURN_LEFT: math.radians(turn_angle_deg),
               TURN_RIGHT: -math.radians(turn_angle_deg)}[action]
    else:
        fwd, right, rot = noise.sample(name, rng, translate_amount=forward_step if action == MOVE_FORWARD else 0.0,
                                       rotate_amount_deg=turn_angle_deg)
    end = position + fwd * forward_axis(yaw) + right * right_axis(yaw)
    if fwd == 0.0 and right == 0.0:
        new_pos, hit = position.copy(), False
    else:
        new_pos = step_filter(grid, position, end, allow_sliding)
        hit = collided(position, new_pos, end)
    new_yaw = math.atan2(math.sin(yaw + rot), math.cos(yaw + rot))  # re-normalised rotation
    if new_yaw <= -math.pi:  # atan2(-0.0 or -1e-16, -1) gives -pi: keep the kit's (-pi, pi] (sensors.wrap_angle)
        new_yaw += 2.0 * math.pi
    return new_pos, new_yaw, hit
