"""Typed configuration: every section of a run as a dataclass, loaded from YAML (a safe loader with YAML 1.2 booleans
and floats: `off` is a string, `1e-3` a number), with `--set a.b=c` overrides.

A YAML file may name a parent with `inherit: other.yaml` (relative to itself), or several, `inherit: [a.yaml, b.yaml]`
(later ones override earlier ones); its own keys then override the parents'.
Unknown keys, wrong types, values out of range and renamed option values are one-line `KitError`s naming the file
and the key: validation happens here, at the boundary, and the code below trusts its config. This module imports
nothing else of the kit but `errors`, so every layer (sim < task < agent < train < analysis < cli) may import it.
The paper-vs-code switches and their values: docs/agent.md §11.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from replicate.errors import KitError


def _positive_ints(section: str, obj, names):
    for name in names:
        v = getattr(obj, name)
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise KitError(f"{section}.{name} must be a positive integer, got {v!r}")


def _one_of(section: str, obj, choices: dict):
    for name, options in choices.items():
        if getattr(obj, name) not in options:
            raise KitError(f"{section}.{name} must be one of {options}, got {getattr(obj, name)!r}")


# Option values that named an origin ("code", "paper") instead of a behaviour, and their new names: an old name
# is rejected with one line naming the new one (checked while loading, see from_dict).
RENAMED = {
    "agent.no_ib": {"standard": "unit_prior", "code": "softplus_prior"},
    "agent.privileged": {"code": "magnitude_direction"},
    "agent.no_aux_goal": {"code": "subtract_gps"},
    "agent.goal_update": {"code": "subtract_gps", "pose": "gps_and_compass"},
    "agent.delta_target": {"agent": "agent_frame", "code": "opposite_rotation"},
    "agent.flow_reset": {"code": "embed_zero"},
    "task.reward.stop_step": {"code": "full_reward", "paper": "bonus_only"},
    "sim.redwood": {"paper": "v017_cuda"},
}


@dataclass
class SimConfig:
    """The simulator: sensor, embodiment, actuation and depth noise (docs/simulator.md §1-3, §6)."""
    width: int = 640  # depth image width, pixels (docs/simulator.md §1, §4.5: HC2020 and the paper)
    height: int = 360  # depth image height, pixels (docs/simulator.md §1, §4.5)
    hfov: float = 70.0  # horizontal field of view, degrees; it spans the image width (docs/simulator.md §1)
    sensor_height: float = 0.88  # camera height above the agent's position, metres (docs/simulator.md §1, §4.5)
    min_depth: float = 0.1  # depth clipped below here, metres (docs/simulator.md §1 step 3)
    max_depth: float = 10.0  # depth clipped above here, metres (docs/simulator.md §1 step 3)
    normalize_depth: bool = True  # map depth to (d - min) / (max - min) in [0, 1] (docs/simulator.md §1 step 5)
    agent_radius: float = 0.18  # body cylinder radius, metres; erodes the walkable area (docs/simulator.md §4.5, §6)
    agent_height: float = 0.88  # body cylinder height, metres: the column kept clear (docs/simulator.md §4.5, §6)
    max_climb: float = 0.2  # highest a walkable surface may lie above the floor, metres (docs/simulator.md §6)
    cell_size: float = 0.05  # navigable-grid cell side, metres; habitat's navmesh cellSize (docs/simulator.md §6)
    geodesic_upsample: int = 2  # FMM on cells subdivided this many times (accuracy, see navgrid.py)
    goal_field_cache: bool = False  # keep each goal's distance field on disk ($REPLICATE_CACHE/fields): fresh
    #   processes start warm (mini: ~0.15 MB per goal; off at paper scale, where fields are large and goals many)
    forward_step: float = 0.25  # MOVE_FORWARD distance, metres (docs/simulator.md §3, §4.5)
    turn_angle: float = 30.0  # TURN_LEFT / TURN_RIGHT angle, degrees (docs/simulator.md §3, §4.5)
    allow_sliding: bool = True  # slide along walls (semi-idealized); realistic: false (docs/simulator.md §6)
    actuation: str = "none"  # "none" (habitat v0 actions) or "pyrobot" (pyrobotnoisy, docs/simulator.md §3)
    noise_robot: str = "LoCoBot"  # pyrobot noise table: LoCoBot | LoCoBot-Lite (docs/simulator.md §3.1, §3.5)
    noise_controller: str = "Proportional"  # ILQR | Proportional | Movebase (docs/simulator.md §3.1, §3.5)
    noise_multiplier: float = 0.5  # scales the actuation noise; HC2020: 0.5 (docs/simulator.md §3.5)
    redwood: str = "off"  # off | fixed | v017_cpu | v017_cuda (docs/simulator.md §2.3; v017_cuda: what the paper most
    #   likely trained and evaluated with)
    redwood_multiplier: float = 1.0  # Redwood noise_multiplier m; HC2020 passes none, so 1 (docs/simulator.md §2)
    redwood_table: str = ""  # path to redwood-depth-dist-model.npy; else $REPLICATE_REDWOOD_TABLE
    up_axis: str = "auto"  # of user meshes: auto (detected, docs/scenes.md §2), y (habitat .glb) or z
    floor_y: typing.Optional[float] = None  # floor level to navigate on; None = detect

    def __post_init__(self):
        _one_of("sim", self, {"actuation": ("none", "pyrobot"), "redwood": ("off", "fixed", "v017_cpu", "v017_cuda"),
                              "up_axis": ("auto", "y", "z")})


@dataclass
class RewardConfig:
    """Reward settings (docs/agent.md §6, §11 rows 1 and 16)."""

    slack: float = -0.001  # per step, the authors' code (docs/agent.md §11 row 1); the paper's lambda = 0.01 is -0.01
    success_reward: float = 2.5  # docs/simulator.md §4.2: SUCCESS_REWARD (habitat-lab >= 0.1.7, HC2020, the paper)
    dsr: bool = False  # docs/agent.md §6: bonus success_reward * exp((R - d) / R), R = success distance
    stop_step: str = "full_reward"  # docs/agent.md §11 row 16: "full_reward" slack + progress + bonus on the STOP step
    #   (the authors' code) | "bonus_only" the success term alone (the paper's text)

    def __post_init__(self):
        _one_of("task.reward", self, {"stop_step": ("full_reward", "bonus_only")})


@dataclass
class TaskConfig:
    """PointNav task (docs/simulator.md §4; docs/agent.md §11 rows 16-18)."""
    success_distance: float = 0.36  # R_PG, metres: STOP within it succeeds (docs/simulator.md §4.1, §4.5)
    max_episode_steps: int = 500  # actions per episode, STOP included (docs/simulator.md §4.3)
    goal_coords: str = "cartesian"  # the paper's code; HC2020 uses polar
    success_cmp: str = "lt"  # habitat: d < R; the paper's text: d <= R ("le")
    softspl_clamp: bool = True  # habitat's max(0, .) in SoftSPL; false = paper eq. 9 (docs/agent.md §11 row 18)
    reward: RewardConfig = field(default_factory=RewardConfig)  # task.reward.* (docs/agent.md §6)

    def __post_init__(self):
        _one_of("task", self, {"goal_coords": ("cartesian", "polar"), "success_cmp": ("lt", "le")})


@dataclass
class ScenesConfig:
    """Procedural scene set (`replicate scenes`)."""
    preset: str = "mini"  # procedural apartments: mini (small, CPU) | gibson (Gibson-sized) (docs/simulator.md §4.5)
    count: int = 12  # apartments `replicate scenes` writes (1-1000)
    seed: int = 0  # scene k is generated from seed * 1000 + k: the same seed gives the same files
    splits: list[float] = field(default_factory=lambda: [0.7, 0.15, 0.15])  # train / val / test shares of count
    format: str = "glb"  # mesh file type: glb | ply | obj (docs/scenes.md §1)

    def __post_init__(self):
        _one_of("scenes", self, {"preset": ("mini", "gibson"), "format": ("glb", "ply", "obj")})
        _positive_ints("scenes", self, ("count",))


@dataclass
class GeneratorConfig:
    """habitat-lab `pointnav_generator.py` defaults (docs/simulator.md §5);
    the mini scale narrows the distance range."""
    closest_dist_limit: float = 1.0  # shortest start-goal geodesic, metres (docs/simulator.md §5 step 2)
    furthest_dist_limit: float = 30.0  # longest start-goal geodesic, metres (docs/simulator.md §5 step 2)
    geodesic_to_euclid_min_ratio: float = 1.1  # below it a start is mostly rejected (docs/simulator.md §5 step 2)
    number_retries_per_target: int = 10  # start draws per goal (docs/simulator.md §5 step 2)
    island_radius_limit: float = 1.5  # smallest island radius for start and goal, metres (docs/simulator.md §5)
    same_floor_tolerance: float = 0.5  # largest height gap of start and goal, metres (docs/simulator.md §5 step 2)
    legacy_retry_bug: bool = False  # habitat-lab <= 0.1.6: only the last retry counts (fixed in #560)
    max_targets: int = 100000  # give up after this many target draws


@dataclass
class EpisodesConfig:
    """Episode generation (`replicate episodes`) on top of habitat's generator rules."""
    # episodes generated per scene of each split (docs/scenes.md §1)
    per_scene: dict[str, int] = field(default_factory=lambda: {"train": 200, "val": 50, "test": 50})
    seed: int = 0  # episode RNG seed, combined with each scene's seed and the split
    generator: GeneratorConfig = field(default_factory=GeneratorConfig)  # habitat's rules (docs/simulator.md §5)


@dataclass
class DataConfig:
    scenes_dir: str = "data/scenes/mini"  # the scene set: `replicate scenes` output or own meshes (docs/scenes.md §1)
    episodes_dir: str = "data/episodes/mini"  # episodes by split, habitat's json.gz (docs/scenes.md §1, §3)


AGENT_CHOICES = {  # docs/agent.md §11: each named option is a string field (first = kit default)
    "no_ib": ("unit_prior", "softplus_prior", "zeros"),  # §11 row 8
    "eval_z": ("prior", "zero"),  # §11 row 19
    "no_aux_goal": ("subtract_gps", "raw"),  # §11 row 9
    "privileged": ("magnitude_direction", "gps_compass"),  # §11 row 10
    "goal_update": ("subtract_gps", "gps_and_compass"),  # §11 row 11
    "delta_target": ("agent_frame", "opposite_rotation", "start_frame"),  # §11 row 12
    "flow_reset": ("embed_zero", "zero_embedding"),  # §11 row 14
    "ego_head": ("linear", "mlp2"),  # §11 row 15
    "kl_reduction": ("mean", "sum"),  # §11 row 6
    "aux_reduction": ("subsampled", "mean"),  # §11 row 7
    "beta_schedule": ("constant", "loglinear"),  # §11 row 5, §7
    "beta_unit": ("frames", "budget"),  # kit option: §7's s0, D in frames, or as fractions of the run's budget
}
ENCODERS = ("pretrained", "scratch")  # §11 row 20; "file:<path>" = frozen, loaded from <path> by the trainer


@dataclass
class AgentConfig:
    """Every switch of the agent (docs/agent.md §2 sizes; §11 named options, defaults = "Kit default")."""

    # sizes (docs/agent.md §2)
    backbone_planes: int = 32  # §2 row 3: ResNet-18 widths planes*(1,2,4,8); 8 or 16 = the mini encoder
    backbone_groups: int = 16  # §2 row 3: GroupNorm groups (fewer when the channels do not divide)
    avg_pool: int = 3  # §2 row 2
    compression_channels: str | int = "auto"  # §2 row 4 / §11 row 4: "auto" = round(compression_flat/(h*w)) = 73 | "85"
    compression_flat: int = 2048  # §2 row 4: the flattened size "auto" aims at
    visual_dim: int = 384  # §2 row 5: E_v
    flow_hidden: int = 256  # §2 row 6: E_f hidden
    flow_dim: int = 128  # §2 row 6: E_f
    hidden: int = 512  # §2 row 9: LSTM hidden
    lstm_layers: int = 2  # §2 row 9
    aux_hidden: int = 256  # §2 row 10: GPS / compass head hidden
    goal_embed_dim: int = 32  # §2 rows 11-12: g_t and the predicted-goal embedding
    ib_hidden: int = 128  # §2 row 11
    latent_dim: int = 32  # §2 row 11: z
    combine_dim: int = 32  # §2 row 13
    trunk_dim: int = 256  # §2 row 14
    # information bottleneck (docs/agent.md §3; §11 rows 8, 10, 19)
    use_ib: bool = True  # the IB on; false = No Info Bot (docs/agent.md §3 "No Info Bot", §8)
    no_ib: str = "unit_prior"  # use_ib=False: "unit_prior" z ~ N(0, I) (the paper's text) | "softplus_prior"
    #   mu = 0, raw sigma = 1, so sigma = softplus(1) (the authors' code) | "zeros" z = 0
    eval_z: str = "prior"  # "prior" fresh z ~ N(0, I) every step | "zero"
    privileged: str = "magnitude_direction"  # the IB's goal input: "magnitude_direction" [|v|, v^] of
    #   pointgoal_with_gps, the start frame (the authors' code) | "gps_compass" the agent-frame goal (the paper's text)
    # auxiliary losses and their use (docs/agent.md §4; §11 rows 9, 11-15)
    use_aux: bool = True  # the GPS, compass and delta losses on; false = No AUX Loss (docs/agent.md §4, §8)
    aux_scale: float = 1.0  # every aux weight times this (a probe, results/screens/README.md §6; 1 = the paper)
    no_aux_goal: str = "subtract_gps"  # use_aux=False: "subtract_gps" pointgoal - GPS_pred (the authors' code) |
    #   "raw" pointgoal
    goal_update: str = "subtract_gps"  # "subtract_gps" pointgoal - GPS_pred (the authors' code) | "gps_and_compass"
    #   also rotated into the predicted agent frame by the predicted compass (the paper's text, §4.2)
    delta_target: str = "agent_frame"  # "agent_frame" M(-c)dgps (kit) | "opposite_rotation" M(+c)dgps (the authors'
    #   code, likely a sign slip) | "start_frame" dgps (the paper's text)
    angular_clamp: float = 0.99  # angdist clamp (floor arccos 0.99 = 0.1415 rad)
    flow_reset: str = "embed_zero"  # "embed_zero" E_f = MLP(0) at t=0 (the authors' code) | "zero_embedding" E_f = 0
    ego_head: str = "linear"  # "linear" Linear(128->3) | "mlp2" Linear-ReLU-Linear
    # loss reductions and beta (docs/agent.md §4, §7; §11 rows 5-7)
    kl_reduction: str = "mean"  # "mean" subsampled mean of elements | "sum" over dims, mean over samples
    aux_reduction: str = "subsampled"  # "subsampled" | "mean"
    subsample_frac: float = 0.2  # share of elements a subsampled mean keeps (docs/agent.md §4; §11 row 7)
    beta_schedule: str = "constant"  # "constant" beta | "loglinear" beta_start -> beta_final
    beta: float = 10.0  # KL weight of the "constant" schedule (docs/agent.md §7; §11 row 5)
    beta_start: float = 0.01  # "loglinear": beta up to beta_decay_start (docs/agent.md §7, the authors' YAML)
    beta_final: float = 10.0  # "loglinear": beta from beta_decay_start + beta_decay_steps on (docs/agent.md §7)
    beta_decay_start: float = 2.5e7  # frames (beta_unit=budget: a fraction of the run's budget)
    beta_decay_steps: float = 2.5e7  # frames (beta_unit=budget: a fraction of the run's budget)
    beta_unit: str = "frames"  # "budget": progress = max(frames / total_frames, minutes / max_minutes)
    # encoder (docs/agent.md §11 row 20)
    encoder: str = "pretrained"  # "pretrained" frozen | "scratch" trainable | "file:<path>" frozen
    eps: float = 1e-6  # [|v|, v^] guard (docs/agent.md §2: the division needs one)

    def __post_init__(self):
        _one_of("agent", self, AGENT_CHOICES)
        if not (self.encoder in ENCODERS or (self.encoder.startswith("file:") and len(self.encoder) > 5)):
            raise KitError(f"agent.encoder must be 'pretrained', 'scratch' or 'file:<path>', got {self.encoder!r}")
        if isinstance(self.compression_channels, int) and not isinstance(self.compression_channels, bool):
            self.compression_channels = str(self.compression_channels)
        cc = self.compression_channels
        if not (cc == "auto" or (isinstance(cc, str) and cc.isdigit() and int(cc) > 0)):
            raise KitError(f"agent.compression_channels must be 'auto' or a positive integer, got {cc!r}")
        _positive_ints("agent", self, ("backbone_planes", "backbone_groups", "avg_pool", "compression_flat",
                                       "visual_dim", "flow_hidden", "flow_dim", "hidden", "lstm_layers", "aux_hidden",
                                       "goal_embed_dim", "ib_hidden", "latent_dim", "combine_dim", "trunk_dim"))
        if not 0.0 < self.angular_clamp < 1.0:
            raise KitError(f"agent.angular_clamp must be in (0, 1), got {self.angular_clamp!r}")
        if not 0.0 < self.subsample_frac <= 1.0:
            raise KitError(f"agent.subsample_frac must be in (0, 1], got {self.subsample_frac!r}")
        if self.beta < 0 or self.beta_start <= 0 or self.beta_final <= 0:
            raise KitError("agent.beta must be >= 0 and beta_start, beta_final > 0 (the log-linear ramp)")
        if self.beta_decay_start < 0 or self.beta_decay_steps <= 0:
            raise KitError("agent.beta_decay_start must be >= 0 and beta_decay_steps > 0")
        if self.beta_unit == "budget" and not (self.beta_decay_start <= 1 and self.beta_decay_steps <= 1):
            raise KitError("agent.beta_unit=budget needs beta_decay_start and beta_decay_steps as fractions in "
                           f"[0, 1] of the run's budget, got {self.beta_decay_start} and {self.beta_decay_steps}")
        if not self.eps > 0:
            raise KitError(f"agent.eps must be > 0, got {self.eps!r}")


@dataclass
class PPOConfig:
    """PPO / DD-PPO hyperparameters (docs/agent.md §5; §11 rows 2-3 for epochs and rollout size)."""

    lr: float = 2.5e-4  # Adam
    eps: float = 1e-5  # Adam eps (YAML)
    gamma: float = 0.99  # discount
    gae_lambda: float = 0.95  # GAE lambda
    clip: float = 0.2  # surrogate and value clip
    ppo_epochs: int = 4  # the authors' YAML; the paper's text says 2 (§11 row 2)
    num_minibatches: int = 2  # split by environment
    value_coef: float = 0.5  # applied to 0.5 * (V - R)^2: effective weight 0.25
    entropy_coef: float = 0.01  # weight of the entropy bonus (docs/agent.md §5 row 9)
    max_grad_norm: float = 0.5  # gradient-norm clip (docs/agent.md §5 row 9)
    num_steps: int = 96  # rollout length (paper; train.sh)
    num_envs: int = 6  # envs per worker (paper; YAML)
    use_clipped_value_loss: bool = True  # the value loss clipped by `clip` too (docs/agent.md §5 row 7)
    normalize_advantages: bool = False  # off in the YAML
    lr_decay: str = "none"  # "none" (the authors' YAML) | "linear": lr * (1 - budget progress), habitat-baselines'

    def __post_init__(self):
        _positive_ints("ppo", self, ("ppo_epochs", "num_minibatches", "num_steps", "num_envs"))
        for name in ("lr", "eps", "clip", "max_grad_norm"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise KitError(f"ppo.{name} must be a finite number > 0, got {getattr(self, name)!r}")
        for name in ("value_coef", "entropy_coef"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise KitError(f"ppo.{name} must be a finite number >= 0, got {getattr(self, name)!r}")
        for name in ("gamma", "gae_lambda"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise KitError(f"ppo.{name} must be in [0, 1], got {getattr(self, name)!r}")
        _one_of("ppo", self, {"lr_decay": ("none", "linear")})
        if self.num_envs % self.num_minibatches != 0:
            raise KitError(f"ppo.num_envs ({self.num_envs}) must be divisible by ppo.num_minibatches "
                           f"({self.num_minibatches}): minibatches are split by environment")


@dataclass
class TrainConfig:
    """`replicate pretrain` / `replicate train` budgets and bookkeeping."""
    total_frames: int = 120_000_000  # paper: 120M (ablation), 300M, 350M (realistic)
    max_minutes: float = 0.0  # wall-clock budget; 0 = none
    stop_frames: int = 0  # end the run here (0 = at total_frames); lr and beta still span total_frames (a prefix)
    split: str = "train"  # episode split the rollouts draw from
    goal_sensor: str = "pointgoal"  # pretrain: pointgoal_with_gps_compass (the GPS+Compass agent)
    encoder_path: str = ""  # backbone for agent.encoder=pretrained (a pretrain run's encoder.pt)
    checkpoint_every: int = 250  # updates (the authors' YAML)
    track: bool = False  # also log to Weights & Biases (CleanRL's --track; WANDB_MODE=offline works without a login)
    wandb_project: str = "pointnav-ib"  # W&B project of train.track (docs/grid.md §7)
    snapshot_every: int = 0  # frames: keep the policy as snapshots/frames_N.pt each time (0 = none; val curves)
    threads: int = 1  # torch intra-op threads per worker
    workers: int = 1  # DD-PPO worker processes `replicate pretrain|train` starts on this machine (ppo.num_envs each)
    sync_frac: float = 0.6  # DD-PPO straggler rule (docs/agent.md §5)
    min_rollout_frac: float = 0.25  # preempt a straggler only after this share of its rollout (docs/agent.md §5 row 12)
    grad_log_every: int = 10  # updates: the loss groups' gradient norms every N updates (0 = never; docs/agent.md §14)

    def __post_init__(self):
        _positive_ints("train", self, ("total_frames", "checkpoint_every", "threads", "workers"))
        _one_of("train", self, {"goal_sensor": ("pointgoal", "pointgoal_with_gps_compass")})
        if isinstance(self.stop_frames, bool) or not isinstance(self.stop_frames, int) or \
                not 0 <= self.stop_frames <= self.total_frames:
            raise KitError(f"train.stop_frames must be an integer from 0 (= total_frames) to train.total_frames "
                           f"({self.total_frames}), got {self.stop_frames!r}")
        if isinstance(self.grad_log_every, bool) or not isinstance(self.grad_log_every, int) or self.grad_log_every < 0:
            raise KitError(f"train.grad_log_every must be an integer >= 0 (updates; 0 = never), got "
                           f"{self.grad_log_every!r}")
        if isinstance(self.snapshot_every, bool) or not isinstance(self.snapshot_every, int) or self.snapshot_every < 0:
            raise KitError(f"train.snapshot_every must be an integer >= 0 (frames; 0 = none), got "
                           f"{self.snapshot_every!r}")
        if not (math.isfinite(self.max_minutes) and self.max_minutes >= 0):
            raise KitError(f"train.max_minutes must be a number >= 0 (0 = no limit), got {self.max_minutes!r}")
        if not 0.0 < self.sync_frac <= 1.0 or not 0.0 <= self.min_rollout_frac <= 1.0:
            raise KitError("train.sync_frac must be in (0, 1] and train.min_rollout_frac in [0, 1], got "
                           f"{self.sync_frac!r} and {self.min_rollout_frac!r}")

    def end_frames(self) -> int:
        """Where the run ends: train.stop_frames, or the budget (total_frames) when it is 0."""
        return self.stop_frames or self.total_frames


@dataclass
class EvalConfig:
    split: str = "val"  # episode split `replicate eval` scores (the paper: Gibson val, docs/agent.md §1)
    num_episodes: int = 0  # 0 = the whole split
    num_envs: int = 4  # environments stepped in parallel (at most one per episode)
    deterministic: bool = False  # the code samples actions (docs/agent.md §11 row 19); true = greedy
    odometry: str = ""  # a vo.pt: a GPS+Compass agent's sensor reads the integrated VO estimate (docs/odometry.md §4)

    def __post_init__(self):
        _positive_ints("eval", self, ("num_envs",))
        if isinstance(self.num_episodes, bool) or self.num_episodes < 0:
            raise KitError(f"eval.num_episodes must be an integer >= 0 (0 = the whole split), got "
                           f"{self.num_episodes!r}")


@dataclass
class VOConfig:
    """The odometry baseline's visual-odometry model and its training (`replicate vo train`, docs/odometry.md §3)."""
    channels: int = 32  # width of the first conv layer (then 2x, 2x)
    hidden: int = 256  # the MLP after the convs
    epochs: int = 20  # passes over the training pairs (docs/odometry.md §3)
    batch: int = 128  # pairs per Adam step (docs/odometry.md §3)
    lr: float = 1.0e-3  # Adam learning rate (docs/odometry.md §3)
    val_fraction: float = 0.1  # share of the collected episodes held out for the per-step errors
    pairs: int = 20000  # depth pairs a grid's odometry cell collects (`vo collect --pairs` overrides it)

    def __post_init__(self):
        _positive_ints("vo", self, ("channels", "hidden", "epochs", "batch", "pairs"))
        if not 0.0 < self.val_fraction < 1.0:
            raise KitError(f"vo.val_fraction must be in (0, 1), got {self.val_fraction!r}")


@dataclass
class Config:
    sim: SimConfig = field(default_factory=SimConfig)  # sensor, body, actuation, noise (docs/simulator.md §1-3, §6)
    task: TaskConfig = field(default_factory=TaskConfig)  # the PointNav task and its reward (docs/simulator.md §4)
    scenes: ScenesConfig = field(default_factory=ScenesConfig)  # `replicate scenes` (docs/scenes.md §1)
    episodes: EpisodesConfig = field(default_factory=EpisodesConfig)  # `replicate episodes` (docs/simulator.md §5)
    data: DataConfig = field(default_factory=DataConfig)  # where scenes and episodes live (docs/scenes.md §1, §3)
    agent: AgentConfig = field(default_factory=AgentConfig)  # the policy and its switches (docs/agent.md §2-4, §11)
    ppo: PPOConfig = field(default_factory=PPOConfig)  # PPO / DD-PPO hyperparameters (docs/agent.md §5)
    train: TrainConfig = field(default_factory=TrainConfig)  # budgets and bookkeeping (docs/agent.md §5; docs/ddppo.md)
    eval: EvalConfig = field(default_factory=EvalConfig)  # `replicate eval` (docs/agent.md §3; §11 row 19)
    vo: VOConfig = field(default_factory=VOConfig)  # the odometry baseline's VO model (docs/odometry.md §3)
    seed: int = 0  # worker seed = seed + rank * ppo.num_envs (docs/agent.md §5 row 14; §11 row 34)

    def __post_init__(self):
        goal_from_gps = self.agent.use_aux or self.agent.no_aux_goal == "subtract_gps"
        if self.task.goal_coords == "polar" and self.train.goal_sensor == "pointgoal" and goal_from_gps:
            raise KitError("task.goal_coords=polar: this agent corrects its start-frame goal with its predicted GPS "
                           "in metres (pointgoal - GPS_pred, docs/agent.md §2 row 12), which needs cartesian goals; "
                           "keep task.goal_coords=cartesian (the GPS+Compass agent, train.goal_sensor="
                           "pointgoal_with_gps_compass, takes polar)")


# ---------------------------------------------------------------------------------------------- loading
class _Loader(yaml.SafeLoader):
    """yaml.SafeLoader with YAML 1.2 scalars: only true/false are booleans (1.1 also reads on/off/yes/no, so
    `redwood: off` became False), and floats need no dot (1.1 reads `1e-3` as a string)."""


_Loader.yaml_implicit_resolvers = {k: [(tag, rx) for tag, rx in v if tag != "tag:yaml.org,2002:bool"]
                                   for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()}
_Loader.add_implicit_resolver("tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"),
                              list("tTfF"))
_Loader.add_implicit_resolver("tag:yaml.org,2002:float",
                              re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
                              list("-+0123456789"))


def _yaml_load(text: str):
    return yaml.load(text, Loader=_Loader)


def _check(value, tp, where: str):
    """Return `value` converted to the annotated type `tp`, or raise a one-line KitError naming the key."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None and len(args) < len(typing.get_args(tp)):
            return None
        for a in args[:-1]:  # e.g. `str | int`: the first type the value fits
            try:
                return _check(value, a, where)
            except KitError:
                pass
        return _check(value, args[-1], where)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise KitError(f"{where}: expected a mapping of {tp.__name__} fields, got {value!r}")
        return from_dict(tp, value, where)
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise KitError(f"{where}: expected a list, got {value!r}")
        (inner,) = typing.get_args(tp)[:1]
        return [_check(v, inner, f"{where}[{i}]") for i, v in enumerate(value)]
    if origin is dict:
        if not isinstance(value, dict):
            raise KitError(f"{where}: expected a mapping, got {value!r}")
        kt, vt = typing.get_args(tp)
        return {_check(k, kt, where): _check(v, vt, f"{where}.{k}") for k, v in value.items()}
    if tp is bool:
        if not isinstance(value, bool):
            raise KitError(f"{where}: expected true/false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise KitError(f"{where}: expected an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise KitError(f"{where}: expected a number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise KitError(f"{where}: expected a string, got {value!r}")
        if value in RENAMED.get(where, {}):
            raise KitError(f"{where}: the value '{value}' was renamed '{RENAMED[where][value]}' (docs/agent.md §11)")
        return value
    return value


def from_dict(cls, data: dict, where: str = ""):
    """A `cls` instance from a mapping (a YAML section, or a config saved in a checkpoint); KitError on bad input."""
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = [k for k in data if k not in names]
    if unknown:
        key = f"{where}.{unknown[0]}" if where else unknown[0]
        raise KitError(f"unknown key '{key}' (known here: {', '.join(names)})")
    base = cls()
    kwargs = {}
    for name in names:
        if name in data:
            sub = f"{where}.{name}" if where else name
            cur = getattr(base, name)
            if dataclasses.is_dataclass(cur) and isinstance(data[name], dict):
                merged = {**dataclasses.asdict(cur), **data[name]}
                kwargs[name] = _check(merged, hints[name], sub)
            else:
                kwargs[name] = _check(data[name], hints[name], sub)
    return dataclasses.replace(base, **kwargs)


def _merge(a: dict, b: dict) -> dict:
    out = dict(a)
    for k, v in b.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


SHIPPED_CONFIGS = Path(__file__).resolve().parent / "paper_configs"  # package data; a clone links it at the top


def resolve_config_path(path) -> Path | None:
    """`path` as given, else a shipped config named `paper_configs/...` (so the README's commands work from any
    folder and from a plain `pip install`); None if neither exists."""
    path = Path(path)
    if path.is_file():
        return path
    parts = path.parts
    if "paper_configs" in parts:
        shipped = SHIPPED_CONFIGS.joinpath(*parts[parts.index("paper_configs") + 1:])
        if shipped.is_file():
            return shipped
    return None


def read_yaml(path: Path, _seen=()) -> dict:
    path = resolve_config_path(path) or Path(path)
    if path.resolve() in _seen:  # resolved: `inherit: ../cfg/a.yaml` is the same file as a.yaml
        raise KitError(f"{path}: 'inherit' loops back to itself")
    if not path.is_file():
        raise KitError(f"config file {path} not found (see paper_configs/ for the shipped ones)")
    try:
        data = _yaml_load(path.read_text()) or {}
    except yaml.YAMLError as e:
        raise KitError(f"{path}: not valid YAML ({str(e).splitlines()[0]})") from None
    if not isinstance(data, dict):
        raise KitError(f"{path}: expected a mapping of config sections at the top level")
    parents = data.pop("inherit", None) or []
    parents = [parents] if isinstance(parents, str) else parents
    if not isinstance(parents, list) or not all(isinstance(p, str) and p for p in parents):
        raise KitError(f"{path}: 'inherit' must be a file name or a list of them, got {parents!r}")
    base: dict = {}
    for parent in parents:  # later parents override earlier ones; the file itself overrides them all
        base = _merge(base, read_yaml(path.parent / parent, (*_seen, path.resolve())))
    return _merge(base, data)


def parse_override(text: str) -> tuple[list[str], object]:
    if "=" not in text:
        raise KitError(f"--set {text!r}: expected key=value, e.g. --set sim.width=128")
    key, raw = text.split("=", 1)
    try:
        value = _yaml_load(raw) if raw.strip() else ""
    except yaml.YAMLError:
        value = raw
    return key.strip().split("."), value


def load_config(path=None, overrides: typing.Sequence[str] = ()) -> Config:
    data = read_yaml(Path(path)) if path else {}
    source = str(path) if path else "default config"
    for text in overrides:
        keys, value = parse_override(text)
        node = data
        for k in keys[:-1]:
            node = node.setdefault(k, {})
            if not isinstance(node, dict):
                raise KitError(f"--set {text}: '{k}' is not a config section")
        node[keys[-1]] = value
    try:
        return from_dict(Config, data, "")
    except KitError as e:  # name the --set that gave the bad value, else the file
        culprit = next((t for t in reversed(overrides) if str(e).startswith(t.split("=", 1)[0].strip())
                        or f"'{t.split('=', 1)[0].strip()}'" in str(e)), None)
        raise KitError(f"--set {culprit}: {e}" if culprit else f"{source}: {e}") from None


def config_to_dict(cfg) -> dict:
    return dataclasses.asdict(cfg)


def dump_config(cfg) -> str:
    return yaml.safe_dump(config_to_dict(cfg), sort_keys=False)
