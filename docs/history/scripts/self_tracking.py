"""Where does a trained agent's self-tracking fail? The GPS / compass heads of a checkpoint on training episodes.

Runs the run's policy (sampled actions, privileged observations as in training, so the IB sees its input) and
reports, against the true pose:
  - the compass and GPS errors by step of the episode, next to what a head that predicts the start pose scores;
  - how much the GPS error grows after each previous action, split by the collision flag ('F*' = a forward step
    that was shortened by a wall: habitat's sliding);
  - the length of forward steps: true, as the ego-motion head (from E_f) reads it, and as the GPS head's
    prediction moves. A GPS head that moves less than 0.25 m on clean steps under-counts distance travelled.

  python docs/history/scripts/self_tracking.py runs/aux_ib                      # the run's own config.yaml
  python docs/history/scripts/self_tracking.py runs/aux_ib --set data.episodes_dir=data/episodes/mini --steps 400
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

import numpy as np
import torch

from replicate.agent.losses import angdist
from replicate.agent.policy import build_policy
from replicate.config import load_config
from replicate.io import load_checkpoint
from replicate.sim.world import World
from replicate.task.env import VectorPointNavEnv
from replicate.task.episodes import split_episodes
from replicate.train.rollouts import observe

NAMES = ("S", "F", "L", "R")  # STOP, MOVE_FORWARD, TURN_LEFT, TURN_RIGHT


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=Path, help="a run directory with config.yaml and checkpoint.pt")
    p.add_argument("--set", dest="sets", action="append", default=[], help="config override")
    p.add_argument("--steps", type=int, default=300, help="vector-env steps")
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--seed", type=int, default=5)
    args = p.parse_args()
    torch.set_num_threads(1)
    cfg = load_config(args.run / "config.yaml", args.sets)
    policy = build_policy(cfg)
    policy.load_state_dict(load_checkpoint(args.run / "checkpoint.pt")["policy"])
    policy.eval()
    n = args.envs
    env = VectorPointNavEnv(cfg, split_episodes(cfg.data.episodes_dir, "train"), n, args.seed,
                            World(cfg.sim, cfg.data.scenes_dir), privileged=True, goal_sensor=cfg.train.goal_sensor)
    keys = ["depth", "pointgoal", "pointgoal_with_gps", "backbone_features", "compass"]
    obs, _ = env.reset(seed=args.seed)
    state, prev, masks = policy.initial_state(n), torch.zeros(n, dtype=torch.long), torch.zeros(n)
    gen = torch.Generator().manual_seed(args.seed)
    t_in, collided = np.zeros(n, int), np.zeros(n, bool)
    by_step = np.zeros((10, 5))  # per 10-step bin: count, compass err, start-pose compass err, GPS err, |GPS|
    growth, steps = defaultdict(list), []  # steps: (true length, ego head length, GPS head move, collided)
    last_err, last_gps, last_pred = np.zeros(n), np.zeros((n, 2)), np.zeros((n, 2))
    for _ in range(args.steps):
        o = observe(obs, policy)
        with torch.no_grad():
            out = policy({k: o[k].unsqueeze(0) for k in keys if k in o}, prev.unsqueeze(0), masks.reshape(1, -1),
                         state, gen)
        state = out["state"]
        gps, pred = o["gps"].numpy(), out["gps_pred"][0].numpy()
        c = o["compass"][:, 0]
        cerr = angdist(out["compass_pred"][0, :, 0], c, 1.0).numpy()  # unclamped angular distance (rad)
        czero = angdist(torch.zeros_like(c), c, 1.0).numpy()
        err = np.linalg.norm(pred - gps, axis=-1)
        np.add.at(by_step, np.minimum(t_in // 10, 9),
                  np.stack([np.ones(n), cerr, czero, err, np.linalg.norm(gps, axis=-1)], -1))
        cont = t_in > 0  # envs whose previous step is in the same episode
        for a in range(4):
            for flag in (False, True):
                sel = cont & (prev.numpy() == a) & (collided == flag)
                growth[NAMES[a] + ("*" if flag else "")] += list(err[sel] - last_err[sel])
        fwd = cont & (prev.numpy() == 1)
        steps += zip(np.linalg.norm(gps - last_gps, axis=-1)[fwd],
                     out["delta_pred"][0, :, :2].norm(dim=-1).numpy()[fwd],
                     np.linalg.norm(pred - last_pred, axis=-1)[fwd], collided[fwd])
        last_err, last_gps, last_pred = err, gps.copy(), pred.copy()
        logp = torch.log_softmax(out["logits"][0], -1)
        a = torch.multinomial(logp.exp(), 1, generator=gen).squeeze(-1)
        obs, _, term, trunc, info = env.step(a.numpy())
        done = term | trunc
        collided = np.asarray(info["is_collision"]) & ~done
        prev, masks, t_in = a, torch.from_numpy(~done).float(), np.where(done, 0, t_in + 1)

    print("steps in episode | n | compass err rad (start pose) | GPS err m (|GPS|)")
    for b, (k, ce, cz, ge, gz) in enumerate(by_step):
        if k:
            print(f"{b * 10:3d}-{b * 10 + 9:<3d} | {int(k):5d} | {ce / k:.3f} ({cz / k:.3f}) | "
                  f"{ge / k:.3f} ({gz / k:.3f})")
    print("previous action | n | mean GPS error growth m")
    for key, v in sorted(growth.items()):
        if v:
            print(f"{key:3s} | {len(v):5d} | {np.mean(v):+.3f}")
    s = np.array(steps, float).reshape(-1, 4)
    for flag, name in ((0, "clean"), (1, "collided")):
        d = s[s[:, 3] == flag]
        if len(d):
            print(f"forward steps, {name}: n {len(d)}, true {d[:, 0].mean():.3f} m, ego head {d[:, 1].mean():.3f} m, "
                  f"GPS head moved {d[:, 2].mean():.3f} m")

if __name__ == "__main__":
    main()
