"""Typed configuration: dataclasses, loaded from YAML (a safe loader with YAML 1.2 booleans and floats: `off` is a
string, `1e-3` a number), with `--set a.b=c` overrides.

A YAML file may name a parent with `inherit: other.yaml` (relative to itself); its keys then override the parent's.
Unknown keys and wrong types are one-line `KitError`s naming the file and the key.
"""

from __future__ import annotations

import dataclasses
import re
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from replicate.errors import KitError
from replicate.agent.policy import AgentConfig
from replicate.task.episodes import GeneratorConfig
from replicate.task.reward import RewardConfig
from replicate.train.ppo import PPOConfig


@dataclass
class SimConfig:
    """The simulator: sensor, embodiment, actuation and depth noise (habitat.md §1-3, §6)."""
    width: int = 640
    height: int = 360
    hfov: float = 70.0
    sensor_height: float = 0.88
    min_depth: float = 0.1
    max_depth: float = 10.0
    normalize_depth: bool = True
    agent_radius: float = 0.18
    agent_height: float = 0.88
    max_climb: float = 0.2
    cell_size: float = 0.05
    geodesic_upsample: int = 2  # FMM on cells subdivided this many times (accuracy, see navgrid.py)
    goal_field_cache: bool = False  # keep each goal's distance field on disk ($REPLICATE_CACHE/fields): fresh
    #   processes start warm (mini: ~0.15 MB per goal; off at paper scale, where fields are large and goals many)
    forward_step: float = 0.25
    turn_angle: float = 30.0
    allow_sliding: bool = True
    actuation: str = "none"  # "none" (habitat v0 actions) or "pyrobot" (pyrobotnoisy, §3)
    noise_robot: str = "LoCoBot"
    noise_controller: str = "Proportional"
    noise_multiplier: float = 0.5
    redwood: str = "off"  # off | fixed | v017_cpu | v017_cuda (§2.3)
    redwood_multiplier: float = 1.0
    redwood_table: str = ""  # path to redwood-depth-dist-model.npy; else $REPLICATE_REDWOOD_TABLE
    up_axis: str = "y"  # of user meshes: habitat .glb files are y-up
    floor_y: typing.Optional[float] = None  # floor level to navigate on; None = detect


@dataclass
class TaskConfig:
    """PointNav task (habitat.md §4; paper.md §11 rows 16-18)."""
    success_distance: float = 0.36
    max_episode_steps: int = 500
    goal_coords: str = "cartesian"  # the paper's code; HC2020 uses polar
    success_cmp: str = "lt"  # habitat: d < R; the paper's text: d <= R ("le")
    softspl_clamp: bool = True
    reward: RewardConfig = field(default_factory=RewardConfig)


@dataclass
class ScenesConfig:
    """Procedural scene set (`replicate scenes`)."""
    preset: str = "mini"
    count: int = 12
    seed: int = 0
    splits: list[float] = field(default_factory=lambda: [0.7, 0.15, 0.15])
    format: str = "glb"


@dataclass
class EpisodesConfig:
    """Episode generation (`replicate episodes`) on top of habitat's generator rules."""
    per_scene: dict[str, int] = field(default_factory=lambda: {"train": 200, "val": 50, "test": 50})
    seed: int = 0
    generator: GeneratorConfig = field(default_factory=GeneratorConfig)


@dataclass
class DataConfig:
    scenes_dir: str = "data/scenes/mini"
    episodes_dir: str = "data/episodes/mini"


@dataclass
class TrainConfig:
    """`replicate pretrain` / `replicate train` budgets and bookkeeping."""
    total_frames: int = 120_000_000  # paper: 120M (ablation), 300M, 350M (realistic)
    max_minutes: float = 0.0  # wall-clock budget; 0 = none
    split: str = "train"
    goal_sensor: str = "pointgoal"  # pretrain: pointgoal_with_gps_compass (the GPS+Compass agent)
    encoder_path: str = ""  # backbone for agent.encoder=pretrained (a pretrain run's encoder.pt)
    checkpoint_every: int = 250  # updates (the authors' YAML)
    threads: int = 1  # torch intra-op threads per worker
    workers: int = 1  # DD-PPO worker processes `replicate pretrain|train` starts on this machine (ppo.num_envs each)
    sync_frac: float = 0.6  # DD-PPO straggler rule (paper.md §5)
    min_rollout_frac: float = 0.25


@dataclass
class EvalConfig:
    split: str = "val"
    num_episodes: int = 0  # 0 = the whole split
    num_envs: int = 4
    deterministic: bool = False  # the code samples actions (paper.md §11 row 19); true = greedy


@dataclass
class Config:
    sim: SimConfig = field(default_factory=SimConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    scenes: ScenesConfig = field(default_factory=ScenesConfig)
    episodes: EpisodesConfig = field(default_factory=EpisodesConfig)
    data: DataConfig = field(default_factory=DataConfig)
    agent: AgentConfig = field(default_factory=AgentConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    seed: int = 0


# ---------------------------------------------------------------------------------------------- loading
class _Loader(yaml.SafeLoader):
    """yaml.SafeLoader with YAML 1.2 scalars: only true/false are booleans (1.1 also reads on/off/yes/no, so
    `redwood: off` became False), and floats need no dot (1.1 reads `1e-3` as a string)."""


_Loader.yaml_implicit_resolvers = {k: [(tag, rx) for tag, rx in v if tag != "tag:yaml.org,2002:bool"]
                                   for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()}
_Loader.add_implicit_resolver("tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"),
                              list("tTfF"))
_Loader.add_implicit_resolver("tag:yaml.org,2002:float", re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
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
        return _from_dict(tp, value, where)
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
        return value
    return value


def _from_dict(cls, data: dict, where: str):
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


def read_yaml(path: Path, _seen=()) -> dict:
    path = Path(path)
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
    parent = data.pop("inherit", None)
    if parent is not None and not isinstance(parent, str):
        raise KitError(f"{path}: 'inherit' must be a file name, got {parent!r}")
    if parent:
        data = _merge(read_yaml(path.parent / parent, (*_seen, path.resolve())), data)
    return data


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
    if overrides:
        source += " with --set " + " ".join(overrides)
    try:
        return _from_dict(Config, data, "")
    except KitError as e:
        raise KitError(f"{source}: {e}") from None


def config_to_dict(cfg) -> dict:
    return dataclasses.asdict(cfg)


def dump_config(cfg) -> str:
    return yaml.safe_dump(config_to_dict(cfg), sort_keys=False)
