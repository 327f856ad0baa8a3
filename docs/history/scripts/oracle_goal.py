"""Upper bound for self-tracking: train with the true agent-frame goal in place of the predicted goal pg.

A diagnostic, not a method variant. It runs `replicate train` with Policy._predicted_goal (docs/agent.md §2 row 12)
replaced by the goal that perfect GPS and compass heads would give, M(-compass)(pointgoal - gps), read from the
privileged training observations. The training-episode metrics in log.jsonl then show how well the agent would
navigate if its self-tracking were exact. `replicate eval` cannot run such a checkpoint honestly (eval has no
privileged input), so compare the `window_success` curves with an ordinary run instead.

  .venv/bin/python docs/history/scripts/oracle_goal.py --config paper_configs/mini/semi_idealized/no_both.yaml \\
      --set train.encoder_path=runs/pre/encoder.pt --set ppo.num_envs=16 --run-dir runs/oracle_goal

The arguments are those of `replicate train`. It always runs one process (`train.workers=1` is appended: DD-PPO
workers are fresh interpreters without the replacement), so give that process the envs of all workers
(`ppo.num_envs`). The config must keep agent.privileged=gps_compass (the mini AUX+IB / No Both configs do), so that
the compass is part of the policy's training input.
"""

from __future__ import annotations

import sys

from replicate.agent import policy as P
from replicate.errors import KitError

_forward = P.Policy.forward
_last_obs: dict = {}


def forward(self, obs, *args, **kwargs):
    _last_obs["obs"] = obs  # the observations of this forward call, for the goal below
    return _forward(self, obs, *args, **kwargs)


def true_goal(self, pointgoal, gps_pred, compass_pred):
    obs = _last_obs["obs"]
    if "pointgoal_with_gps" not in obs or "compass" not in obs:
        raise KitError("docs/history/scripts/oracle_goal.py needs the privileged pointgoal_with_gps and compass in "
                       "every forward call: train only, with agent.privileged=gps_compass")
    return P.rotate(obs["pointgoal_with_gps"].float(), -obs["compass"].float())  # docs/simulator.md §4.4 agent frame


def main():
    P.Policy.forward = forward
    P.Policy._predicted_goal = true_goal
    from replicate.cli import app

    sys.argv = ["replicate", "train", *sys.argv[1:], "--set", "train.workers=1"]
    app()


if __name__ == "__main__":
    main()
