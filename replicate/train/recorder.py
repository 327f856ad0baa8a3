"""What `replicate eval` keeps of the episodes it runs (train/evaluate.py): every episode's record, and for the traced
ones what happened step by step. The eval loop calls `act` once the policy has chosen (before the env steps) and
`step` after the env stepped; a traced episode's trajectory is finished when its env reports its end.

A traced trajectory (docs/grid.md §3, `trajectories.json.gz`) holds its record and:
  agent     the true (x, z) at the start and after every step (the end pose last)
  actions   the action of each step (0 STOP, 1 forward, 2 left, 3 right)
  collided  whether each step collided
  believed  an aux agent only: where its GPS head puts it at each step it acts from (one point fewer than agent)
  estimate  with eval.odometry only: the VO estimate of the position, at the start and after every step
  probed    with a probe only: the probe's record of each step (analysis/wall_probe.py)
  depth     on request only (`replicate video`, never written to a file): the depth frame of each step
"""

from __future__ import annotations

import numpy as np

from replicate.task.metrics import EPISODE_KEYS
from replicate.task.sensors import from_start_frame


def _xz(p) -> list[float]:
    return np.asarray(p)[[0, 2]].round(3).tolist()


class Recorder:
    def __init__(self, env, traced: dict, believes: bool, tracker=None, probe: bool = False, depth: bool = False):
        """traced: {(scene_id, episode_id): Episode} of the episodes to trace; believes: the policy has a GPS head
        (use_aux); tracker: eval.odometry's OdometryTracker; probe / depth: keep those per step too."""
        self.env, self.traced, self.believes, self.tracker = env, traced, believes, tracker
        self.probe, self.depth = probe, depth
        self.records, self.trajectories = [], []
        self.open = [self._start(i) for i in range(env.num_envs)]

    def _start(self, i: int) -> dict | None:
        """The trajectory env i begins now, if its episode is traced (None otherwise, or when the env is done)."""
        ep = self.env.ep[i]
        if not self.env.active[i] or (ep.scene_id, ep.episode_id) not in self.traced:
            return None
        here = _xz(self.env.pos[i])
        t = {"key": (ep.scene_id, ep.episode_id), "pose0": (self.env.start_pos[i].copy(), float(self.env.start_yaw[i])),
             "agent": [here], "actions": [], "collided": []}
        t.update({"believed": []} if self.believes else {}, **({"estimate": [here]} if self.tracker else {}),
                 **({"probed": []} if self.probe else {}), **({"depth": []} if self.depth else {}))
        return t

    def act(self, obs: dict, out: dict, probed: list | None = None) -> None:
        """The step each acting env is about to take: its action, belief, probe record and depth frame."""
        actions = out["actions"].cpu().numpy()
        gps = out["gps_pred"].cpu().numpy() if self.believes else None
        for i, t in enumerate(self.open):
            if t is None:
                continue
            t["actions"].append(int(actions[i]))
            if self.believes:  # the prediction for the position the agent acts from (docs/grid.md §3)
                t["believed"].append(_xz(from_start_frame(*t["pose0"], gps[i])))
            if self.probe:
                t["probed"].append(probed[i])
            if self.depth:
                t["depth"].append(obs["depth"][i, ..., 0].copy())

    def step(self, info: dict) -> None:
        """After env.step: the traced steps' outcomes, every ended episode's record, the next traced episodes."""
        ended = info["_episode"] if "episode" in info else np.zeros(self.env.num_envs, bool)
        for i, t in enumerate(self.open):
            if t is None:
                continue
            if ended[i]:  # an ended env's last hit: its count less the ones before
                t["collided"].append(bool(info["episode"]["collisions"][i] > sum(t["collided"])))
            else:
                t["collided"].append(bool(info["is_collision"][i]))
                t["agent"].append(_xz(info["position"][i]))
            if self.tracker:
                t["estimate"].append(_xz(from_start_frame(*t["pose0"], self.tracker.last[i])))
        for i in np.flatnonzero(ended):
            e = info["episode"]
            rec = {k: float(e[k][i]) for k in EPISODE_KEYS}
            rec.update(episode_id=e["episode_id"][i], scene_id=e["scene_id"][i], steps=int(e["steps"][i]),
                       collisions=int(e["collisions"][i]), path_length=float(e["path_length"][i]))
            self.records.append(rec)
            if self.open[i] is not None:
                self.trajectories.append(self._finish(self.open[i], rec, e["position"][i]))
            self.open[i] = self._start(i)

    def _finish(self, t: dict, rec: dict, end) -> dict:
        ep = self.traced[t.pop("key")]
        t.pop("pose0")
        t["agent"].append(_xz(end))
        return {**rec, "start": list(ep.start_position), "goal": list(ep.goal_position), **t}

    def traced_done(self) -> bool:
        """Every traced episode has ended."""
        return len(self.trajectories) == len(self.traced)
