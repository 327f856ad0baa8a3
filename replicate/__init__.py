"""pointnav-ib: a replication kit for "Realistic PointGoal Navigation via Auxiliary Losses and Information
Bottleneck"."""

__version__ = "0.1.0"

import gymnasium as _gym  # noqa: E402

# gym.make("replicate/PointNav-v0", config=...): the one-agent env (replicate/task/env.py), imported when made
if "replicate/PointNav-v0" not in _gym.registry:
    _gym.register(id="replicate/PointNav-v0", entry_point="replicate.task.env:PointNavEnv")
