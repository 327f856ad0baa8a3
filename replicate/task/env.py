"""PointNav environments: a batched vector env (one `cast_rays` call per step for all agents) and a Gymnasium env.

Observations (docs/simulator.md §4.4): `depth` (H, W, 1) in [0, 1]; `pointgoal` (goal in the episode-start frame,
cartesian [forward, right] or polar [rho, -phi]); and, when `privileged=True` (training only), `gps`, `compass` and
`pointgoal_with_gps` (= pointgoal - gps, the information bottleneck's input). Actions: 0 STOP, 1 MOVE_FORWARD,
2 TURN_LEFT, 3 TURN_RIGHT. The info carries the metrics and the agent's true pose.

The vector env resets an env in the same step its episode ends (gymnasium's SAME_STEP autoreset): the returned
observation is the next episode's first, and `info["episode"]` (with mask `info["_episode"]`) holds the finished
episode's metrics. The final observation is not rendered.
"""

from __future__ import annotations

import math
from collections import OrderedDict

import gymnasium as gym
import numpy as np

from replicate.errors import KitError
from replicate.sim.actuation import make_actuation
from replicate.sim.camera import DepthCamera, postprocess_depth
from replicate.sim.motion import STOP, apply_action, forward_axis
from replicate.sim.redwood import make_redwood
from replicate.sim.world import World
from replicate.task import sensors
from replicate.task.metrics import EpisodeMetrics
from replicate.task.reward import step_reward

PRIVILEGED = ("gps", "compass", "pointgoal_with_gps")


def observation_space(sim, privileged: bool) -> gym.spaces.Dict:
    f32 = np.float32
    spaces = {"depth": gym.spaces.Box(0.0, 1.0 if sim.normalize_depth else sim.max_depth,
                                      (sim.height, sim.width, 1), f32),
              "pointgoal": gym.spaces.Box(-np.inf, np.inf, (2,), f32)}
    if privileged:
        spaces["gps"] = gym.spaces.Box(-np.inf, np.inf, (2,), f32)
        spaces["compass"] = gym.spaces.Box(-np.pi, np.pi, (1,), f32)
        spaces["pointgoal_with_gps"] = gym.spaces.Box(-np.inf, np.inf, (2,), f32)
    return gym.spaces.Dict(spaces)


class VectorPointNavEnv(gym.vector.VectorEnv):
    """N PointNav agents stepped together; depth for all of them comes from one raycast."""

    metadata = {"autoreset_mode": gym.vector.AutoresetMode.SAME_STEP}

    def __init__(self, cfg, episodes, num_envs: int = 1, seed: int = 0, world: World | None = None,
                 privileged: bool = True, shuffle: bool = True, autoreset: bool = True, field_cache_mb: float = 1024,
                 goal_sensor: str = "pointgoal"):
        if not episodes:
            raise KitError("no episodes to run (is the split empty? make some with `replicate episodes`)")
        self.cfg, self.sim, self.task = cfg, cfg.sim, cfg.task
        self.num_envs, self.privileged, self.autoreset = int(num_envs), privileged, autoreset
        if goal_sensor not in ("pointgoal", "pointgoal_with_gps_compass"):
            raise KitError(f"goal_sensor: unknown value '{goal_sensor}' (pointgoal or pointgoal_with_gps_compass)")
        self.goal_sensor = goal_sensor  # pointgoal_with_gps_compass: `pointgoal` is the goal from the current pose
        self.world = world or World(cfg.sim, cfg.data.scenes_dir)
        self.episodes = list(episodes)
        self.camera = DepthCamera(self.world.rays, self.sim.width, self.sim.height, self.sim.hfov,
                                  self.sim.sensor_height)
        self.single_observation_space = observation_space(self.sim, privileged)
        self.single_action_space = gym.spaces.Discrete(4)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, self.num_envs)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, self.num_envs)
        self.actuation = make_actuation(self.sim)
        self._fields: OrderedDict = OrderedDict()
        self._field_bytes, self._field_cache_bytes = 0, field_cache_mb * 2 ** 20  # goal fields kept in memory
        self._shuffle = shuffle
        self._seed(seed)

    # ------------------------------------------------------------------ episodes
    def _seed(self, seed: int):
        ss = np.random.SeedSequence(seed)
        self.rngs = [np.random.default_rng(s) for s in ss.spawn(self.num_envs)]
        self.noise_rng = np.random.default_rng(ss.spawn(1)[0])
        self.redwood = make_redwood(self.sim, self.num_envs, seed)
        n = len(self.episodes)
        if self._shuffle:  # each env walks its own shuffled copy of the episode list
            self._order = [list(r.permutation(n)) for r in self.rngs]
        else:  # evaluation: env i runs episodes i, i + N, ...
            self._order = [list(range(i, n, self.num_envs)) for i in range(self.num_envs)]
        self._cursor = [0] * self.num_envs
        self.active = np.array([len(o) > 0 for o in self._order])

    def _next_episode(self, i: int):
        order = self._order[i]
        if self._cursor[i] >= len(order):
            if not self._shuffle:
                return None
            order[:] = list(self.rngs[i].permutation(len(self.episodes)))
            self._cursor[i] = 0
        ep = self.episodes[order[self._cursor[i]]]
        self._cursor[i] += 1
        return ep

    def _field(self, scene, ep):
        key = (ep.scene_id, tuple(ep.goal_position))
        if key in self._fields:
            self._fields.move_to_end(key)
            return self._fields[key]
        f = scene.grid.distance_field(np.asarray(ep.goal_position), self.sim.geodesic_upsample,
                                      cache=self.sim.goal_field_cache)
        self._fields[key] = f
        self._field_bytes += f.field.nbytes
        while self._field_bytes > self._field_cache_bytes and len(self._fields) > 1:  # least recently used out
            self._field_bytes -= self._fields.popitem(last=False)[1].field.nbytes
        return f

    def _start(self, i: int, ep):
        scene = self.world.get(ep.scene_id)
        field = self._field(scene, ep)
        pos = np.asarray(ep.start_position, dtype=np.float64)
        yaw = float(ep.start_yaw)  # from the episode's quaternion: once per episode
        d0 = float(field.distance(pos))
        if not math.isfinite(d0):
            raise KitError(f"episode {ep.episode_id} ({ep.scene_id}): the goal is not reachable from the start "
                           f"on this scene's navigable grid")
        self.ep[i], self.scene[i], self.field[i] = ep, scene, field
        self.pos[i], self.yaw[i] = pos, yaw
        self.start_pos[i], self.start_yaw[i] = pos.copy(), yaw
        goal = np.asarray(ep.goal_position, dtype=np.float64)
        self.pointgoal[i] = sensors.pointgoal(pos, yaw, goal, self.task.goal_coords)  # constant (§4.4)
        self.pointgoal_cart[i] = sensors.pointgoal(pos, yaw, goal, "cartesian")
        self.steps[i], self.collisions[i], self.is_collision[i] = 0, 0, False
        self.dist[i] = d0
        self.metrics[i] = EpisodeMetrics(self.task.success_distance, self.task.success_cmp, self.task.softspl_clamp)
        self.metrics[i].reset(pos, d0)
        self.last[i] = {"distance_to_goal": d0, "success": 0.0, "spl": 0.0, "softspl": 0.0, "path_length": 0.0}

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options=None):
        if seed is not None:
            self._seed(seed)
        self._allocate()
        for i in range(self.num_envs):
            ep = self._next_episode(i) if self.active[i] else None
            if ep is None:
                self.active[i] = False
                self._start(i, self.episodes[0])
            else:
                self._start(i, ep)
        return self._observe(), self._info()

    def _allocate(self):
        n = self.num_envs
        self.ep, self.scene, self.field = [None] * n, [None] * n, [None] * n
        self.pos = np.zeros((n, 3))
        self.yaw = np.zeros(n)
        self.start_pos, self.start_yaw = np.zeros((n, 3)), np.zeros(n)
        self.pointgoal, self.pointgoal_cart = np.zeros((n, 2)), np.zeros((n, 2))
        self.steps = np.zeros(n, np.int64)
        self.collisions = np.zeros(n, np.int64)
        self.is_collision = np.zeros(n, bool)
        self.dist = np.zeros(n)
        self.metrics, self.last = [None] * n, [None] * n
        self.over = np.zeros(n, bool)

    # ------------------------------------------------------------------ checkpoints
    _ARRAYS = {"pos": np.float64, "yaw": np.float64, "start_pos": np.float64, "start_yaw": np.float64,
               "pointgoal": np.float64, "pointgoal_cart": np.float64, "steps": np.int64, "collisions": np.int64,
               "is_collision": bool, "dist": np.float64, "active": bool, "over": bool}

    def get_state(self) -> dict:
        """Everything that decides what the env does next, between two steps: the RNG streams, each env's episode
        order and place in it, and each agent's episode so far. Plain Python values (exact: float64 -> float),
        so torch.load(weights_only=True) reads them back; set_state restores them. Caches (goal distance fields,
        scenes, Redwood's frozen noise) are rebuilt as needed and do not change what happens."""
        index = {id(e): k for k, e in enumerate(self.episodes)}
        return {"num_envs": self.num_envs, "num_episodes": len(self.episodes),
                "rngs": [r.bit_generator.state for r in self.rngs], "noise_rng": self.noise_rng.bit_generator.state,
                "order": [[int(x) for x in o] for o in self._order], "cursor": [int(c) for c in self._cursor],
                "episode": [index[id(e)] for e in self.ep], "metrics": [m.state() for m in self.metrics],
                "last": [{k: float(v) for k, v in m.items()} for m in self.last],
                **{k: getattr(self, k).tolist() for k in self._ARRAYS}}

    def set_state(self, state: dict):
        """Continue exactly where get_state was taken (the same config and episodes; the next step's observation
        is the caller's, e.g. a rollout buffer's). KitError if the state is of another env."""
        n = self.num_envs
        if (state.get("num_envs"), state.get("num_episodes")) != (n, len(self.episodes)):
            raise KitError(f"env state of {state.get('num_envs')} envs x {state.get('num_episodes')} episodes does "
                           f"not fit this env ({n} envs x {len(self.episodes)} episodes)")
        self._allocate()
        for i, k in enumerate(state["episode"]):
            self._start(i, self.episodes[k])  # scene, goal field, metrics object; the rest is overwritten below
        for k, dtype in self._ARRAYS.items():
            setattr(self, k, np.array(state[k], dtype=dtype).reshape(getattr(self, k).shape))
        for m, s in zip(self.metrics, state["metrics"]):
            m.load_state(s)
        self.last = [dict(m) for m in state["last"]]
        for r, s in zip(self.rngs, state["rngs"]):
            r.bit_generator.state = s
        self.noise_rng.bit_generator.state = state["noise_rng"]
        self._order = [list(o) for o in state["order"]]
        self._cursor = list(state["cursor"])

    def step(self, actions):
        actions = np.asarray(actions).reshape(self.num_envs)
        rewards = np.zeros(self.num_envs, np.float32)
        terminated = np.zeros(self.num_envs, bool)
        truncated = np.zeros(self.num_envs, bool)
        finished = []
        for i in range(self.num_envs):
            if not self.active[i]:
                continue
            assert not self.over[i], "step() called after the episode ended; call reset() (habitat raises here too)"
            a = int(actions[i])
            stop = a == STOP
            self.pos[i], self.yaw[i], hit = apply_action(
                self.scene[i].grid, self.pos[i], self.yaw[i], a, forward_step=self.sim.forward_step,
                turn_angle_deg=self.sim.turn_angle, allow_sliding=self.sim.allow_sliding, noise=self.actuation,
                rng=self.rngs[i])
            self.is_collision[i] = hit
            self.collisions[i] += int(hit)
            prev = self.last[i]["distance_to_goal"]
            m = self.metrics[i].update(self.pos[i], self.field[i].distance, stop)  # measures after the action
            self.last[i] = m
            self.steps[i] += 1
            success = bool(m["success"])
            rewards[i] = step_reward(self.task.reward, self.task.success_distance, prev, m["distance_to_goal"],
                                     success, stop)
            # habitat: episode over on STOP or when elapsed_steps >= max; done = episode_over or success
            terminated[i] = stop
            truncated[i] = (not stop) and self.steps[i] >= self.task.max_episode_steps
            if terminated[i] or truncated[i]:
                finished.append(i)
        final = self._episode_info(finished)
        for i in finished:
            ep = self._next_episode(i) if self.autoreset else None
            if ep is not None:
                self._start(i, ep)
            elif self.autoreset:
                self.active[i] = False
            else:
                self.over[i] = True
        obs = self._observe()
        info = self._info()
        info.update(final)
        return obs, rewards, terminated, truncated, info

    # ------------------------------------------------------------------ observations and info
    def _observe(self) -> dict:
        offsets = np.array([s.offset_x for s in self.scene])
        raw = self.camera.render(self.pos, self.yaw, offsets)
        if self.redwood is not None:
            raw = self.redwood(raw, self.noise_rng)
        obs = {"depth": postprocess_depth(raw, self.sim.min_depth, self.sim.max_depth, self.sim.normalize_depth)}
        if self.goal_sensor == "pointgoal":
            obs["pointgoal"] = self.pointgoal.astype(np.float32)
        else:  # GPS+Compass agent (encoder pretraining): the goal relative to the current pose (§4.4)
            obs["pointgoal"] = np.stack([sensors.pointgoal_with_gps_compass(self.pos[i], self.yaw[i],
                                                                            self.ep[i].goal_position,
                                                                            self.task.goal_coords)
                                         for i in range(self.num_envs)]).astype(np.float32)
        if self.privileged:
            gps = sensors.start_frame_batch(self.start_pos, self.start_yaw, self.pos)
            obs["gps"] = gps.astype(np.float32)
            obs["compass"] = sensors.compass_batch(self.start_yaw, self.yaw)[:, None].astype(np.float32)
            obs["pointgoal_with_gps"] = (self.pointgoal_cart - gps).astype(np.float32)  # pointgoal - gps (§4.4)
        return obs

    def _info(self) -> dict:
        keys = ("distance_to_goal", "success", "spl", "softspl", "path_length")
        info = {k: np.array([m[k] for m in self.last], np.float64) for k in keys}
        info.update(position=self.pos.copy(), yaw=self.yaw.copy(), steps=self.steps.copy(),
                    collisions=self.collisions.copy(), is_collision=self.is_collision.copy(),
                    active=self.active.copy(), episode_id=[e.episode_id for e in self.ep],
                    scene_id=[e.scene_id for e in self.ep])
        return info

    def _episode_info(self, finished: list[int]) -> dict:
        if not finished:
            return {}
        mask = np.zeros(self.num_envs, bool)
        mask[finished] = True
        ep = {k: np.array([self.last[i][k] if mask[i] else 0.0 for i in range(self.num_envs)])
              for k in ("distance_to_goal", "success", "spl", "softspl", "path_length")}
        ep["position"] = self.pos.copy()  # where each finished episode ended (before the autoreset moves it)
        ep["steps"] = np.where(mask, self.steps, 0)
        ep["collisions"] = np.where(mask, self.collisions, 0)
        ep["episode_id"] = [self.ep[i].episode_id if mask[i] else "" for i in range(self.num_envs)]
        ep["scene_id"] = [self.ep[i].scene_id if mask[i] else "" for i in range(self.num_envs)]
        return {"episode": ep, "_episode": mask}


DEFAULT_CONFIG = "mini/semi_idealized/aux_ib.yaml"  # gym.make without config=: the shipped mini semi-idealized setting


class PointNavEnv(gym.Env):
    """One PointNav agent (the vector env with N = 1 and no autoreset); passes gymnasium's env checker. Registered
    as "replicate/PointNav-v0": `gym.make("replicate/PointNav-v0", config="paper_configs/mini/...yaml")` takes a
    config file (or a Config) with `sets` overrides, and the config's `split` episodes unless `episodes` are given.
    Without a config it is the shipped mini semi-idealized one (DEFAULT_CONFIG), whose data the README's `replicate
    scenes` / `replicate episodes` lines make. render_mode="rgb_array": the depth frame beside a top-down map."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, cfg=None, episodes=None, world: World | None = None, privileged: bool = True, seed: int = 0,
                 config=None, sets=(), split: str = "train", render_mode: str | None = None):
        from replicate.config import SHIPPED_CONFIGS, Config, load_config
        from replicate.task.episodes import split_episodes

        default = config is None and cfg is None
        if default:
            config = SHIPPED_CONFIGS / DEFAULT_CONFIG
        cfg = cfg if cfg is not None else config if isinstance(config, Config) else load_config(config, list(sets))
        if render_mode not in (None, "rgb_array"):
            raise KitError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if episodes is None:
            try:
                episodes = split_episodes(cfg.data.episodes_dir, split)
            except KitError as e:
                if not default:
                    raise
                made = f"--config paper_configs/{DEFAULT_CONFIG}"
                raise KitError(f"{e}; the default env (no config=) needs the mini data: run `replicate scenes {made}` "
                               f"and `replicate episodes {made}` in this folder, or pass config=") from None
        self.vec = VectorPointNavEnv(cfg, episodes, 1, seed, world, privileged, shuffle=True, autoreset=False)
        self.observation_space = self.vec.single_observation_space
        self.action_space = self.vec.single_action_space
        self.render_mode, self._depth, self._path = render_mode, None, []

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        obs, info = self.vec.reset(seed=seed)
        self._depth, self._path = obs["depth"][0], [self.vec.pos[0].copy()]
        return _first(obs), _first(info)

    def step(self, action):
        obs, r, term, trunc, info = self.vec.step(np.array([action]))
        self._depth = obs["depth"][0]
        self._path.append(self.vec.pos[0].copy())
        return _first(obs), float(r[0]), bool(term[0]), bool(trunc[0]), _first(info)

    def render(self):
        """rgb_array, RENDER_SIZE pixels: left the depth the agent sees, colour-mapped over its own range with a
        colour bar; right the top-down map (navigable light), the path so far, the agent with its heading, the goal,
        a legend. None without render_mode="rgb_array" or before reset()."""
        if self.render_mode != "rgb_array" or self._depth is None:
            return None
        return render_frame(self._depth[..., 0], self.vec.scene[0].grid, np.array(self._path), float(self.vec.yaw[0]),
                            np.asarray(self.vec.ep[0].goal_position), self.vec.sim.normalize_depth)


RENDER_SIZE = (320, 720)  # (height, width) of render()'s frame in pixels


def render_frame(depth, grid, path, yaw: float, goal, normalized: bool) -> np.ndarray:
    """The picture of PointNavEnv.render: the depth over its own range, the map with the path, heading and goal."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure  # no pyplot: the caller's backend (a notebook's inline one) stays as it is

    h, w = RENDER_SIZE
    fig = Figure(figsize=(w / 80, h / 80), dpi=80)
    FigureCanvasAgg(fig)
    a, b = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.25]})
    lo, hi = float(depth.min()), float(depth.max())
    im = a.imshow(depth, cmap="viridis", vmin=lo, vmax=hi if hi > lo else lo + 1e-6)
    fig.colorbar(im, ax=a, fraction=0.046, pad=0.03).set_label("depth / sim.max_depth" if normalized else
                                                                "depth (m)", fontsize=7)
    a.set_title("the agent's depth frame", fontsize=8)
    a.set_xticks([])
    a.set_yticks([])
    x0, z0 = grid.origin
    extent = (x0, x0 + grid.shape[1] * grid.cell, z0 + grid.shape[0] * grid.cell, z0)
    b.imshow(np.where(grid.navigable, 0.93, 0.4), cmap="gray", vmin=0, vmax=1, extent=extent)
    b.plot(path[:, 0], path[:, 2], "-", color="tab:blue", lw=1.5, label="path")
    here, ahead = path[-1], forward_axis(yaw)[[0, 2]] * 0.35  # the heading: 0.35 m ahead
    b.plot(here[0], here[2], "o", color="navy", ms=5, label="agent")
    b.annotate("", xy=(here[0] + ahead[0], here[2] + ahead[1]), xytext=(here[0], here[2]),
               arrowprops={"arrowstyle": "->", "color": "navy", "lw": 1.5})
    b.plot(goal[0], goal[2], "*", color="tab:red", ms=11, label="goal")
    span = np.concatenate([path[:, [0, 2]], goal[None, [0, 2]]])
    lo_xz, hi_xz = span.min(0) - 1.5, span.max(0) + 1.5
    b.set_xlim(lo_xz[0], hi_xz[0])
    b.set_ylim(hi_xz[1], lo_xz[1])
    b.set_xlabel("x (m)", fontsize=7)
    b.set_ylabel("z (m)", fontsize=7)
    b.tick_params(labelsize=6)
    b.legend(fontsize=6, loc="upper right")
    b.set_title("top-down, heading as an arrow", fontsize=8)
    fig.tight_layout()
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


def _first(d: dict) -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out[k] = _first(v)
        elif isinstance(v, (list, np.ndarray)):
            out[k] = v[0]
        else:
            out[k] = v
    return out
