"""Per-episode PointNav measures: DistanceToGoal, Success, SPL, SoftSPL, path length (docs/simulator.md §4.1, §4.3).

Call `reset` once per episode, then `update` after every action, STOP included (docs/simulator.md §4.3:
apply the action, then update the measures). Named options from docs/agent.md §11 rows 17-18.

d0 = 0 guard (the start is already on the goal; habitat would divide by zero):
* the efficiency factor d0 / max(d0, L) is 1 while L = 0, else 0 (= d0 / L);
* the SoftSPL progress factor (1 - d_T / d0) is 1 if d_T = 0, else 0 (clamped or not).
"""

import math

import numpy as np

from replicate.errors import KitError

SUCCESS_CMPS = ("lt", "le")  # docs/agent.md §11 row 17: habitat d < R (default) / paper d <= R
EPISODE_KEYS = ("success", "spl", "softspl", "distance_to_goal")  # what every finished episode reports
RECOMPUTE_EPS = 1e-4  # docs/simulator.md §4.1: DistanceToGoal is recomputed only after moving > 1e-4 m


class EpisodeMetrics:
    """Tracks one episode's measures (docs/simulator.md §4.1)."""

    def __init__(self, success_distance: float = 0.36, success_cmp: str = "lt", softspl_clamp: bool = True):
        if success_cmp not in SUCCESS_CMPS:
            raise KitError(f"success_cmp must be one of {SUCCESS_CMPS}, got {success_cmp!r}")
        if not (isinstance(success_distance, (int, float)) and math.isfinite(success_distance)
                and success_distance > 0):
            raise KitError(f"success_distance must be a positive number of metres, got {success_distance!r}")
        self.success_distance = float(success_distance)
        self.success_cmp = success_cmp  # docs/agent.md §11 row 17
        self.softspl_clamp = bool(softspl_clamp)  # docs/agent.md §11 row 18
        self._d0 = None

    def reset(self, start_position, distance_to_goal: float) -> None:
        """Start an episode; d0 = DistanceToGoal at reset (docs/simulator.md §4.1, SPL)."""
        d0 = float(distance_to_goal)
        if not (math.isfinite(d0) and d0 >= 0):
            raise KitError(f"the start-to-goal geodesic distance must be finite and >= 0, got {distance_to_goal!r}")
        pos = np.asarray(start_position, dtype=np.float64)
        if pos.shape != (3,):
            raise KitError(f"start_position must be [x, y, z], got {start_position!r}")
        self._d0 = d0
        self._distance = d0  # cached DistanceToGoal
        self._distance_pos = pos.copy()  # where it was last computed
        self._prev_pos = pos.copy()  # for the path length
        self.path_length = 0.0
        self.stopped = False

    def state(self) -> dict:
        """The episode so far as plain values (a checkpoint's; load_state restores it exactly)."""
        if self._d0 is None:
            return {}
        return {"d0": self._d0, "distance": self._distance, "distance_pos": self._distance_pos.tolist(),
                "prev_pos": self._prev_pos.tolist(), "path_length": self.path_length, "stopped": self.stopped}

    def load_state(self, state: dict) -> None:
        if not state:
            self._d0 = None
            return
        self._d0, self._distance = float(state["d0"]), float(state["distance"])
        self._distance_pos = np.array(state["distance_pos"], dtype=np.float64)
        self._prev_pos = np.array(state["prev_pos"], dtype=np.float64)
        self.path_length, self.stopped = float(state["path_length"]), bool(state["stopped"])

    def _success(self, d: float) -> bool:
        """Success test: d < R (habitat) or d <= R (paper) (docs/simulator.md §4.1; docs/agent.md §11 row 17)."""
        return d < self.success_distance if self.success_cmp == "lt" else d <= self.success_distance

    def _efficiency(self) -> float:
        """d0 / max(d0, L) (docs/simulator.md §4.1), with the d0 = 0 guard of the module docstring."""
        denom = max(self._d0, self.path_length)
        if denom <= 0.0:
            return 1.0
        return self._d0 / denom

    def _progress(self, d: float) -> float:
        """SoftSPL's first factor max(0, 1 - d_T/d0) (docs/simulator.md §4.1); unclamped with softspl_clamp=False."""
        if self._d0 <= 0.0:
            return 1.0 if d <= 0.0 else 0.0
        p = 1.0 - d / self._d0
        return max(0.0, p) if self.softspl_clamp else p

    def update(self, position, distance_fn, stop_called: bool) -> dict:
        """Update the measures after one action; distance_fn(position) -> geodesic distance
        (docs/simulator.md §4.1, §4.3)."""
        assert self._d0 is not None, "EpisodeMetrics.update called before reset()"
        assert not self.stopped, "EpisodeMetrics.update called after STOP ended the episode; call reset() first"
        pos = np.asarray(position, dtype=np.float64)
        if pos.shape != (3,):
            raise KitError(f"position must be [x, y, z], got {position!r}")
        # DistanceToGoal: recompute only after a move of > 1e-4 m (Euclidean) from where it was last computed.
        if np.linalg.norm(pos - self._distance_pos) > RECOMPUTE_EPS:
            self._distance = float(distance_fn(pos))
            self._distance_pos = pos.copy()
        # L: Euclidean 3-D distance between consecutive positions (docs/simulator.md §4.1).
        self.path_length += float(np.linalg.norm(pos - self._prev_pos))
        self._prev_pos = pos.copy()
        self.stopped = bool(stop_called)
        d = self._distance
        success = 1.0 if (self.stopped and self._success(d)) else 0.0
        eff = self._efficiency()
        return {
            "distance_to_goal": d,
            "success": success,
            "spl": success * eff,
            "softspl": self._progress(d) * eff,
            "path_length": self.path_length,
        }
