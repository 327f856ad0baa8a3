"""Typed config: paper/habitat defaults, YAML files with `inherit`, `--set` overrides, and one-line KitErrors."""

import re
from pathlib import Path

import pytest

from replicate.config import RENAMED, Config, load_config
from replicate.errors import KitError

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    monkeypatch.setenv("REPLICATE_CACHE", str(tmp_path / "cache"))


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


# ---------------------------------------------------------------------------------------------- defaults
def test_defaults_are_the_paper_and_habitat_numbers():
    """docs/agent.md §1 / docs/simulator.md §4.5 (HC2020 embodiment; the paper's code for the slack,
    docs/simulator.md §4.2)."""
    c = load_config(None)
    assert isinstance(c, Config)
    s, t = c.sim, c.task
    assert (s.width, s.height) == (640, 360)
    assert s.hfov == 70.0
    assert s.sensor_height == 0.88
    assert (s.min_depth, s.max_depth, s.normalize_depth) == (0.1, 10.0, True)
    assert (s.agent_radius, s.agent_height) == (0.18, 0.88)
    assert (s.forward_step, s.turn_angle) == (0.25, 30.0)
    assert s.allow_sliding is True and s.actuation == "none" and s.redwood == "off"  # semi-idealized
    assert (s.noise_robot, s.noise_controller, s.noise_multiplier) == ("LoCoBot", "Proportional", 0.5)
    assert t.success_distance == 0.36
    assert t.max_episode_steps == 500
    assert t.goal_coords == "cartesian"
    assert t.reward.slack == -0.001 and t.reward.success_reward == 2.5
    g = c.episodes.generator  # docs/simulator.md §5
    assert (g.closest_dist_limit, g.furthest_dist_limit) == (1.0, 30.0)
    assert g.geodesic_to_euclid_min_ratio == 1.1 and g.number_retries_per_target == 10
    assert g.island_radius_limit == 1.5 and g.same_floor_tolerance == 0.5


def test_shipped_paper_configs_are_the_two_settings():
    """docs/agent.md §1: realistic = semi-idealized + pyrobot actuation, Redwood depth noise, no sliding."""
    semi = load_config(REPO / "paper_configs" / "semi_idealized" / "aux_ib.yaml")
    real = load_config(REPO / "paper_configs" / "realistic" / "aux_ib.yaml")
    assert (semi.sim.allow_sliding, semi.sim.actuation, semi.sim.redwood) == (True, "none", "off")
    assert (real.sim.allow_sliding, real.sim.actuation) == (False, "pyrobot")
    assert real.sim.redwood != "off" and real.sim.noise_multiplier == 0.5
    for c in (semi, real):
        assert (c.sim.width, c.sim.height, c.sim.hfov) == (640, 360, 70.0)
        assert c.task.success_distance == 0.36 and c.task.max_episode_steps == 500


# ---------------------------------------------------------------------------------------------- YAML and inherit
def test_yaml_inherit_and_override(tmp_path):
    write(tmp_path / "base.yaml", "sim:\n  width: 128\n  height: 96\n  hfov: 90\ntask:\n  max_episode_steps: 50\n"
                                  "  reward:\n    success_reward: 10.0\n")
    write(tmp_path / "sub" / "child.yaml", "inherit: ../base.yaml\nsim:\n  width: 64\ntask:\n  reward:\n"
                                           "    slack: -0.01\nseed: 7\n")
    c = load_config(tmp_path / "sub" / "child.yaml")
    assert c.sim.width == 64  # the child wins
    assert c.sim.height == 96 and c.sim.hfov == 90.0  # kept from the parent
    assert isinstance(c.sim.hfov, float)  # an int in YAML becomes the annotated float
    assert c.task.max_episode_steps == 50
    assert c.task.reward.success_reward == 10.0 and c.task.reward.slack == -0.01  # nested merge, both kept
    assert c.sim.sensor_height == 0.88  # untouched keys keep the defaults
    assert c.seed == 7


def test_three_level_inherit_and_set_on_top(tmp_path):
    write(tmp_path / "a.yaml", "sim:\n  width: 10\n  height: 11\n  hfov: 12\n")
    write(tmp_path / "b.yaml", "inherit: a.yaml\nsim:\n  height: 21\n")
    write(tmp_path / "c.yaml", "inherit: b.yaml\nsim:\n  hfov: 32\n")
    c = load_config(tmp_path / "c.yaml", ["sim.width=40"])
    assert (c.sim.width, c.sim.height, c.sim.hfov) == (40, 21, 32.0)


def test_yaml_off_is_a_string_and_exponent_floats_parse(tmp_path):
    """`redwood: off` is a documented value, not YAML 1.1's boolean; `1e-3` is a number."""
    p = write(tmp_path / "c.yaml", "sim:\n  redwood: off\n  actuation: none\ntask:\n  reward:\n    slack: -1e-3\n")
    c = load_config(p)
    assert c.sim.redwood == "off" and c.sim.actuation == "none"
    assert c.task.reward.slack == pytest.approx(-0.001)


# ---------------------------------------------------------------------------------------------- --set
def test_set_overrides_of_every_type():
    c = load_config(None, ["sim.width=32", "sim.hfov=90", "sim.sensor_height=1.25", "sim.allow_sliding=false",
                           "sim.actuation=pyrobot", "task.reward.slack=-0.01", "task.reward.dsr=true",
                           "episodes.generator.closest_dist_limit=2", "sim.floor_y=0.5", "seed=3",
                           "sim.redwood=off", "task.reward.success_reward=1e1"])
    assert c.sim.width == 32 and isinstance(c.sim.width, int)
    assert c.sim.hfov == 90.0 and isinstance(c.sim.hfov, float)
    assert c.sim.sensor_height == 1.25
    assert c.sim.allow_sliding is False
    assert c.sim.actuation == "pyrobot"
    assert c.task.reward.slack == -0.01 and c.task.reward.dsr is True  # two levels deep
    assert c.episodes.generator.closest_dist_limit == 2.0  # three levels deep
    assert c.sim.floor_y == 0.5 and c.seed == 3
    assert c.sim.redwood == "off"
    assert c.task.reward.success_reward == 10.0
    assert c.sim.height == 360  # untouched


def test_set_applies_after_the_file(tmp_path):
    p = write(tmp_path / "c.yaml", "sim:\n  width: 128\n  height: 64\n")
    c = load_config(p, ["sim.width=16"])
    assert (c.sim.width, c.sim.height) == (16, 64)


def test_set_optional_back_to_null(tmp_path):
    p = write(tmp_path / "c.yaml", "sim:\n  floor_y: 1.5\n")
    assert load_config(p).sim.floor_y == 1.5
    assert load_config(p, ["sim.floor_y=null"]).sim.floor_y is None


def test_set_int_or_string_field():
    """agent.compression_channels is `str | int`: a bare number from the shell works, "auto" stays a string."""
    assert load_config(None, ["agent.compression_channels=64"]).agent.compression_channels == "64"
    assert load_config(None, []).agent.compression_channels == "auto"
    with pytest.raises(KitError, match="agent.compression_channels"):
        load_config(None, ["agent.compression_channels=[64]"])
    with pytest.raises(KitError, match="agent.compression_channels"):
        load_config(None, ["agent.compression_channels=null"])  # not Optional: null is refused


@pytest.mark.parametrize("text", ["sim.width", "sim.width.x=3", "sim=3"])
def test_bad_set_is_a_kit_error(text):
    with pytest.raises(KitError):
        load_config(None, [text])


def test_set_unknown_key_names_the_key():
    with pytest.raises(KitError, match=r"sim\.no_such_key"):
        load_config(None, ["sim.no_such_key=1"])


# ---------------------------------------------------------------------------------------------- errors
def test_unknown_top_level_key_names_key_and_file(tmp_path):
    p = write(tmp_path / "top.yaml", "simulator:\n  width: 3\n")
    with pytest.raises(KitError) as e:
        load_config(p)
    assert "simulator" in str(e.value) and "top.yaml" in str(e.value)


def test_unknown_nested_key_names_key_and_file(tmp_path):
    p = write(tmp_path / "nested.yaml", "task:\n  reward:\n    bonus: 3\n")
    with pytest.raises(KitError) as e:
        load_config(p)
    assert "task.reward.bonus" in str(e.value) and "nested.yaml" in str(e.value)
    assert "\n" not in str(e.value)  # one line


@pytest.mark.parametrize("body,key", [
    ("sim:\n  width: abc\n", "sim.width"),
    ("sim:\n  width: 32.5\n", "sim.width"),
    ("sim:\n  allow_sliding: 3\n", "sim.allow_sliding"),
    ("sim:\n  hfov: true\n", "sim.hfov"),
    ("sim:\n  actuation: 3\n", "sim.actuation"),
    ("scenes:\n  splits: 0.5\n", "scenes.splits"),
    ("scenes:\n  splits: [0.5, x, 0.2]\n", "scenes.splits"),
    ("episodes:\n  per_scene: {train: many}\n", "episodes.per_scene"),
    ("sim: 3\n", "sim"),
])
def test_wrong_type_is_a_kit_error_naming_the_key(tmp_path, body, key):
    p = write(tmp_path / "bad.yaml", body)
    with pytest.raises(KitError) as e:
        load_config(p)
    assert key in str(e.value) and "bad.yaml" in str(e.value)


def test_wrong_type_through_set():
    with pytest.raises(KitError, match=r"sim\.width"):
        load_config(None, ["sim.width=abc"])
    with pytest.raises(KitError, match=r"sim\.allow_sliding"):
        load_config(None, ["sim.allow_sliding=3"])


def test_yaml_syntax_error(tmp_path):
    p = write(tmp_path / "syntax.yaml", "sim:\n  width: [1, 2\n  height: 3\n")
    with pytest.raises(KitError, match="syntax.yaml"):
        load_config(p)


def test_top_level_not_a_mapping(tmp_path):
    p = write(tmp_path / "list.yaml", "- 1\n- 2\n")
    with pytest.raises(KitError, match="list.yaml"):
        load_config(p)


def test_missing_file(tmp_path):
    with pytest.raises(KitError, match="nope.yaml"):
        load_config(tmp_path / "nope.yaml")


def test_missing_parent(tmp_path):
    p = write(tmp_path / "child.yaml", "inherit: parent.yaml\n")
    with pytest.raises(KitError, match="parent.yaml"):
        load_config(p)


def test_inherit_loops(tmp_path):
    write(tmp_path / "self.yaml", "inherit: self.yaml\n")
    write(tmp_path / "a.yaml", "inherit: b.yaml\nsim:\n  width: 1\n")
    write(tmp_path / "b.yaml", "inherit: a.yaml\n")
    write(tmp_path / "d" / "c.yaml", "inherit: ../d/../d/e.yaml\n")  # the same files under other spellings
    write(tmp_path / "d" / "e.yaml", "inherit: ./../d/c.yaml\n")
    for name in ("self.yaml", "a.yaml", "d/c.yaml"):
        with pytest.raises(KitError, match="inherit"):
            load_config(tmp_path / name)


def test_inherit_must_be_a_file_name(tmp_path):
    p = write(tmp_path / "c.yaml", "inherit: 3\n")
    with pytest.raises(KitError, match="c.yaml"):
        load_config(p)


def test_invalid_value_caught_by_a_section_is_a_kit_error_naming_the_file(tmp_path):
    p = write(tmp_path / "r.yaml", "task:\n  reward:\n    stop_step: sometimes\n")
    with pytest.raises(KitError, match="r.yaml"):
        load_config(p)


# ---------------------------------------------------------------------------------------------- shipped YAML
CONFIGS = REPO / "paper_configs"
SHIPPED = sorted(p for p in CONFIGS.rglob("*.yaml") if p.relative_to(CONFIGS).parts[0] != "grids")
EXPERIMENTS = [p for p in SHIPPED if "base" not in p.relative_to(CONFIGS).parts]  # what a grid cell runs
PAPER = [p for p in EXPERIMENTS if p.relative_to(CONFIGS).parts[0] != "mini"]
MINI = [p for p in EXPERIMENTS if p.relative_to(CONFIGS).parts[0] == "mini"]
_rel = lambda p: str(p.relative_to(CONFIGS))  # noqa: E731
KEPT_SIM = ("forward_step", "turn_angle", "agent_radius", "agent_height", "sensor_height", "hfov", "allow_sliding",
            "actuation", "noise_robot", "noise_controller", "noise_multiplier", "redwood", "redwood_multiplier",
            "min_depth", "max_depth", "max_climb")


def _flat(d, prefix=""):
    out = {}
    for k, v in d.items():
        out.update(_flat(v, f"{prefix}{k}.") if isinstance(v, dict) and k != "per_scene" else {f"{prefix}{k}": v})
    return out


def _resolved(path) -> dict:
    """Every key of the config a file resolves to (its inherit chain and the defaults), flattened: {"sim.width": 64}."""
    import dataclasses

    return _flat(dataclasses.asdict(load_config(path)))


def _paper_twin(mini):
    return CONFIGS / mini.relative_to(CONFIGS / "mini")


@pytest.mark.parametrize("path", SHIPPED, ids=_rel)
def test_every_shipped_config_loads(path):
    """A typo in a shipped YAML (an unknown key, a wrong type, a bad inherit path) fails here, not in a user's run."""
    c = load_config(path)
    assert isinstance(c, Config)


def test_every_paper_scale_experiment_has_a_mini_twin_and_back():
    """docs/grid.md §1: every experiment is one file at paper scale and one mini twin, under the same name."""
    assert sorted(_rel(_paper_twin(p)) for p in MINI) == sorted(_rel(p) for p in PAPER) and len(PAPER) == 20


@pytest.mark.parametrize("path", MINI, ids=_rel)
def test_mini_twins_keep_the_task_semantics(path):
    """The issue's rule for the mini scale: it may change resolution, widths, scenes, episode distances and budget;
    it keeps actions, step sizes, agent size, success distance, reward and noise models of its paper-scale file."""
    mini, paper = load_config(path), load_config(_paper_twin(path))
    for key in KEPT_SIM:
        assert getattr(mini.sim, key) == getattr(paper.sim, key), f"{_rel(path)}: sim.{key} differs"
    assert mini.task.success_distance == paper.task.success_distance == 0.36
    assert (mini.task.success_cmp, mini.task.goal_coords) == (paper.task.success_cmp, paper.task.goal_coords)
    assert mini.task.reward == paper.task.reward
    assert (mini.sim.forward_step, mini.sim.turn_angle) == (0.25, 30.0)  # docs/simulator.md §3
    #   (independent of the YAML)


# What a mini twin may change from its paper-scale file: sizes and budgets (mini/base/sizes.yaml), nothing else.
MINI_SIZES = {"sim.width", "sim.height", "sim.goal_field_cache", "task.max_episode_steps", "episodes.per_scene",
              "episodes.generator.furthest_dist_limit", "eval.num_envs",
              *(f"agent.{k}" for k in ("backbone_planes", "backbone_groups", "avg_pool", "compression_channels",
                                       "visual_dim", "flow_hidden", "flow_dim", "hidden", "lstm_layers",
                                       "aux_hidden", "trunk_dim")),
              *(f"ppo.{k}" for k in ("num_envs", "num_steps", "num_minibatches", "lr")),
              *(f"train.{k}" for k in ("total_frames", "max_minutes", "checkpoint_every", "snapshot_every",
                                       "workers", "threads")), "vo.pairs"}
MINI_PREFIXES = ("scenes.", "data.")
BETA_DECAY = {"agent.beta_decay_start", "agent.beta_decay_steps"}  # frames: scaled with the budget
SWITCHES = ("agent.goal_update", "agent.privileged", "agent.aux_reduction", "agent.beta", "agent.beta_schedule",
            "agent.use_aux", "agent.use_ib", "agent.encoder", "ppo.ppo_epochs", "ppo.lr_decay")


@pytest.mark.parametrize("path", MINI, ids=_rel)
def test_mini_twin_differs_from_its_paper_file_only_in_sizes_and_budgets(path):
    """Resolved key by key, a mini twin and its paper-scale file differ only in the allowed size and budget keys
    (beta's decay window too for beta_decay, whose frames scale with the budget); the method is the same."""
    mini, paper = _resolved(path), _resolved(_paper_twin(path))
    assert mini.keys() == paper.keys()
    allowed = MINI_SIZES | (BETA_DECAY if path.stem == "beta_decay" else set())
    differ = {k for k in mini if mini[k] != paper[k]}
    extra = {k for k in differ - allowed if not k.startswith(MINI_PREFIXES)}
    assert not extra, f"{_rel(path)} differs from its paper-scale file in {sorted(extra)}"
    for key in SWITCHES:
        assert mini[key] == paper[key], key
    assert {k: v for k, v in mini.items() if k.startswith("task.reward.")} == \
        {k: v for k, v in paper.items() if k.startswith("task.reward.")}


def test_every_key_a_mini_twin_changes_is_a_line_of_docs_agent_13():
    """docs/agent.md §13 names, with its screen, every key in which some mini twin differs from its paper-scale
    file; a key it names that no twin changes is stale."""
    text = (REPO / "docs" / "agent.md").read_text().split("### The mini scale")[1].split("\n### ")[0]
    rows = [ln for ln in text.splitlines() if ln.startswith("| `")]
    named = {k for ln in rows for k in re.findall(r"`([a-z_]+\.[a-z_.]+)`", ln.split(" | ")[0])}
    changed = set()
    for path in MINI:
        mini, paper = _resolved(path), _resolved(_paper_twin(path))
        changed |= {k for k in mini if mini[k] != paper[k]}
    assert changed - named == set(), "changed by a mini twin but not in docs/agent.md §13"
    assert named - changed == set(), "named in docs/agent.md §13 but no mini twin changes it"


def test_mini_beta_decay_covers_the_paper_share_of_its_budget():
    """docs/agent.md §7: beta decays over frames 25M-50M of 350M at paper scale; the mini twin over the same share
    of its own budget."""
    paper = load_config(CONFIGS / "realistic" / "beta_decay.yaml").agent
    mini = load_config(CONFIGS / "mini" / "realistic" / "beta_decay.yaml")
    assert (paper.beta_decay_start, paper.beta_decay_steps) == (25e6, 25e6)
    share = 25e6 / 350e6
    assert mini.agent.beta_decay_start == pytest.approx(share * mini.train.total_frames, abs=1)
    assert mini.agent.beta_decay_steps == pytest.approx(share * mini.train.total_frames, abs=1)


def _budget(rel: str) -> int:
    """The paper's frame budget of an experiment (docs/agent.md §8, "Budgets in the paper"; pretrain: the ablation's,
    and the odometry baseline's agent is its setting's pretraining)."""
    if "odometry" in rel:  # odometry.yaml, odometry_clean_depth.yaml
        return 120_000_000
    if rel.startswith("realistic/"):
        return 350_000_000
    return 300_000_000 if rel.endswith("_dsr.yaml") else 120_000_000  # pretrain and the Table-1 runs: 120M


@pytest.mark.parametrize("path", PAPER, ids=_rel)
def test_paper_scale_experiments_have_the_paper_ddppo_shape_and_budget(path):
    """Paper Sec. 5: 8 DD-PPO workers x 6 envs x 96 steps (4,608 frames per update) at 640x360, and the frame
    budget of the table or figure the file feeds."""
    c = load_config(path)
    assert (c.train.workers, c.ppo.num_envs, c.ppo.num_steps) == (8, 6, 96)
    assert c.train.total_frames == _budget(_rel(path)), _rel(path)
    assert (c.sim.width, c.sim.height, c.task.max_episode_steps) == (640, 360, 500)


@pytest.mark.parametrize("path", [p for p in PAPER if _rel(p).startswith("realistic/")] +
                         [CONFIGS / "pretrain_realistic.yaml"], ids=_rel)
def test_realistic_experiments_have_the_realistic_noise(path):
    """docs/agent.md §1: every realistic experiment runs with base/realistic.yaml's noise: no sliding, LoCoBot
    Proportional x0.5 actuation (pyrobot) and Redwood depth noise as habitat-sim 0.1.7 CUDA ran it."""
    c = load_config(path).sim
    assert (c.allow_sliding, c.actuation, c.noise_robot, c.noise_controller, c.noise_multiplier) == \
        (False, "pyrobot", "LoCoBot", "Proportional", 0.5)
    # the clean-depth odometry baseline is Datta et al.'s "noisy actuations but perfect sensing" (docs/odometry.md §6)
    want = "off" if path.stem == "odometry_clean_depth" else "v017_cuda"
    assert (c.redwood, c.redwood_multiplier) == (want, 1.0)


@pytest.mark.parametrize("path", EXPERIMENTS, ids=_rel)
def test_every_experiment_file_says_which_table_or_figure_it_feeds(path):
    """An experiment's leading comment names the table or figure of the paper it feeds."""
    lines = path.read_text().splitlines()
    comment = " ".join(ln for ln in lines[:next(i for i, ln in enumerate(lines) if not ln.startswith("#"))])
    if _rel(path).startswith("mini/"):  # a twin says whose twin it is; that file names the table or figure
        assert f"Mini twin of ../{'../' if '/' in str(path.relative_to(CONFIGS / 'mini')) else ''}" \
               f"{path.relative_to(CONFIGS / 'mini')}" in comment, comment
        path = _paper_twin(path)
        lines = path.read_text().splitlines()
        comment = " ".join(ln for ln in lines[:next(i for i, ln in enumerate(lines) if not ln.startswith("#"))])
    assert "Table" in comment or "Fig" in comment, f"{_rel(path)}: {comment}"


@pytest.mark.parametrize("folder", ["semi_idealized", "realistic", "mini/semi_idealized", "mini/realistic"])
def test_ablation_variants_differ_only_in_the_method_switches(folder):
    """docs/agent.md §8: the four agents of Table 1 differ in use_aux / use_ib only (same data, budget, sizes, PPO)."""
    base = CONFIGS / folder
    flat = {n: _resolved(base / f"{n}.yaml") for n in ("aux_ib", "no_info_bot", "no_aux", "no_both")}
    switches = {"no_info_bot": {"agent.use_ib"}, "no_aux": {"agent.use_aux"},
                "no_both": {"agent.use_aux", "agent.use_ib"}}
    for name, keys in switches.items():
        differ = {k for k in flat["aux_ib"] if flat["aux_ib"][k] != flat[name][k]}
        assert differ == keys, f"{folder}/{name}.yaml differs from aux_ib.yaml in {sorted(differ)}"


AGENT_FRAMES = {"semi_idealized": 716_800, "realistic": 614_400}  # v2 (docs/agent.md §13: screen 4, the 14 h)


def test_mini_sizes_are_the_measured_mini_setting():
    """mini/base/sizes.yaml holds the v2 mini scale of docs/agent.md §13: 64x64 depth, the narrow agent, 1-3 m
    episodes of at most 100 steps, 16 scenes with 6 val scenes x 84 = 504 val episodes, 2 workers x 8 envs x 32
    steps (512 frames per update), the agents' budgets (semi-idealized 716,800 frames, realistic 614,400) and a
    snapshot every 102,400 frames; the two pretrainings at 1,228,800 frames (3x the v1 budget), a snapshot every
    204,800."""
    c = load_config(CONFIGS / "mini" / "base" / "sizes.yaml")
    a = c.agent
    assert (c.sim.width, c.sim.height, c.sim.goal_field_cache) == (64, 64, True)
    assert (a.backbone_planes, a.backbone_groups, a.avg_pool, a.compression_channels) == (8, 4, 1, "16")
    assert (a.visual_dim, a.flow_hidden, a.flow_dim, a.hidden, a.lstm_layers, a.aux_hidden, a.trunk_dim) == \
        (96, 64, 32, 128, 2, 64, 64)
    assert (c.episodes.generator.closest_dist_limit, c.episodes.generator.furthest_dist_limit) == (1.0, 3.0)
    assert c.task.max_episode_steps == 100
    assert (c.scenes.preset, c.scenes.count) == ("mini", 16)
    assert c.data.scenes_dir == "data/scenes/mini_v2" and c.data.episodes_dir == "data/episodes/mini_v2"
    from replicate.sim.scenes import split_counts

    assert tuple(split_counts(c.scenes.count, c.scenes.splits)) == (8, 6, 2)
    assert 6 * c.episodes.per_scene["val"] == 504
    assert c.train.total_frames == AGENT_FRAMES["semi_idealized"]
    assert c.train.max_minutes == 0 and c.train.stop_frames == 0
    assert (c.train.workers, c.train.threads, c.ppo.num_envs, c.ppo.num_steps) == (2, 1, 8, 32)
    assert c.train.total_frames % (2 * 8 * 32) == 0 and c.train.snapshot_every == 102_400
    assert c.train.total_frames % c.train.snapshot_every == 0
    for name in ("pretrain.yaml", "pretrain_realistic.yaml"):
        p = load_config(CONFIGS / "mini" / name).train
        assert (p.total_frames, p.snapshot_every) == (1_228_800, 204_800) == (3 * 409_600, 1_228_800 // 6), name
    for path in MINI:  # every agent twin, in both settings, at the one agent budget; the odometry baseline's
        frames = load_config(path).train.total_frames  # agent is its setting's pretrained GPS+Compass agent
        want = 1_228_800 if "pretrain" in path.name or path.stem.startswith("odometry") else \
            AGENT_FRAMES[path.parent.name]
        assert frames == want, _rel(path)


@pytest.mark.parametrize("key,old", [(k, o) for k, names in RENAMED.items() for o in names])
def test_an_old_option_value_is_one_line_naming_the_new_one(key, old):
    new = RENAMED[key][old]
    with pytest.raises(KitError, match=rf"{key}: the value '{old}' was renamed '{new}'") as e:
        load_config(None, [f"{key}={old}"])
    assert "\n" not in str(e.value)
    node = load_config(None, [f"{key}={new}"])  # the new name loads
    for part in key.split("."):
        node = getattr(node, part)
    assert node == new


def test_renamed_values_are_the_only_choices_left():
    """No shipped choice still carries an origin's name: the old names are not valid values anywhere."""
    from replicate.config import AGENT_CHOICES

    for key, names in RENAMED.items():
        if key.startswith("agent."):
            assert not set(names) & set(AGENT_CHOICES[key.split(".")[1]]), key
            assert set(names.values()) <= set(AGENT_CHOICES[key.split(".")[1]]), key


@pytest.mark.parametrize("override,needle", [
    ("train.workers=0", "train.workers must be a positive integer"),
    ("train.total_frames=0", "train.total_frames must be a positive integer"),
    ("train.goal_sensor=gps", "train.goal_sensor must be one of"),
    ("train.max_minutes=-1", "train.max_minutes must be a number >= 0"),
    ("train.sync_frac=0", "train.sync_frac must be in (0, 1]"),
    ("eval.num_envs=0", "eval.num_envs must be a positive integer"),
    ("eval.num_episodes=-2", "eval.num_episodes must be an integer >= 0"),
    ("scenes.preset=castle", "scenes.preset must be one of"),
    ("sim.actuation=noisy", "sim.actuation must be one of"),
    ("task.success_cmp=ge", "task.success_cmp must be one of"),
])
def test_values_out_of_range_are_rejected_at_loading(override, needle):
    with pytest.raises(KitError) as e:
        load_config(None, [override])
    assert needle in str(e.value) and str(e.value).startswith(f"--set {override}: ")


def test_polar_goals_are_refused_for_an_agent_that_subtracts_its_predicted_gps():
    """task.goal_coords=polar used to train silently wrong (pointgoal - GPS_pred subtracts metres from
    [rho, -phi]); it is refused at loading, naming the key, for every agent that feeds pg; the GPS+Compass agent and
    a No AUX agent with the raw goal take polar."""
    for sets in ([], ["agent.use_aux=false"], ["agent.use_ib=false"]):
        with pytest.raises(KitError, match=r"task.goal_coords=polar: .*cartesian"):
            load_config(None, ["task.goal_coords=polar", *sets])
    for sets in (["train.goal_sensor=pointgoal_with_gps_compass"], ["agent.use_aux=false", "agent.no_aux_goal=raw"]):
        assert load_config(None, ["task.goal_coords=polar", *sets]).task.goal_coords == "polar"


# ---------------------------------------------------------------------------------------------- field comments
def _uncommented_config_fields(source: str) -> list[str]:
    """`Class.field (line N)` for every dataclass field `    name: type = default` of a *Config class in `source`
    without a `#` comment on its line or a comment line directly above it. A `#   ` line continues the comment of
    the line before it, so it does not count as the comment of the field below it."""
    import ast
    import io
    import tokenize

    lines = source.splitlines()
    commented = {tok.start[0] for tok in tokenize.generate_tokens(io.StringIO(source).readline)
                 if tok.type == tokenize.COMMENT}
    missing = []
    for node in ast.parse(source).body:
        if not (isinstance(node, ast.ClassDef) and node.name.endswith("Config")):
            continue
        for stmt in node.body:
            if not (isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name)):
                continue
            n = stmt.lineno
            above = lines[n - 2].strip() if n >= 2 else ""
            if n in commented or (above.startswith("#") and not above.startswith("#   ")):
                continue
            missing.append(f"{node.name}.{stmt.target.id} (line {n})")
    return missing


def test_every_config_field_carries_a_comment():
    """Every field of replicate/config.py says what it is, its unit and where the number comes from."""
    source = (REPO / "replicate" / "config.py").read_text()
    missing = _uncommented_config_fields(source)
    assert not missing, f"config fields without a comment: {', '.join(missing)}"
    # the check sees a field that lost its comment
    lines = source.splitlines()
    n = next(i for i, line in enumerate(lines) if line.startswith("    width: int = "))
    lines[n] = lines[n].split("  #")[0]
    assert _uncommented_config_fields("\n".join(lines)) == [f"SimConfig.width (line {n + 1})"]
