"""The interval estimate of docs/grid.md §4 (replicate/replicate/intervals.py): hand-computed terms, and its coverage
on simulated grids at the committed runs' variance."""

import json
from pathlib import Path

import numpy as np
import pytest
from scipy import stats
from scipy.stats import norm

from replicate.intervals import components, interval, mde

# Probit grids: a score is Bernoulli(Phi(mu + seed + scene + episode + agent x scene + agent x episode)); the
# scene and episode effects are shared by the two agents (the same val episodes), each agent has its own seeds. A
# tuple gives the two agents' spreads, A's first.
#
# v1: seed means with the spread of the v1 grid's cells (results/README.md, "The v1 grid": realistic No Both
# Success per seed 5.0 / 2.4 / 8.6 %, semi-idealized 9.0 / 14.2 / 14.2 %) on the v2 val set (6 scenes x 84 episodes).
SPREAD = {"seed": 0.25, "scene": 0.25, "episode": 1.0, "agent_scene": 0.15, "agent_episode": 0.6}
V1 = {  # (mu_A, mu_B: ~7 % vs ~4 %, 27 % vs 13 %), the spreads
    "realistic": ((-2.45, -2.75), {**SPREAD, "seed": 0.45}), "semi_idealized": ((-0.9, -1.6), SPREAD)}
# v2: the committed v2 cells (AUX+IB as A, No Both as B, 5 seeds x 504 val episodes), fitted by least squares to the
# nine moments of `moments` (COMMITTED, from results/mini at the v2 grid). The realistic seeds spread no more than
# the binomial noise of 504 episodes (1.3 points), so No Both's seed spread fits to ~0.
V2 = {
    "semi_idealized": ((-0.759, -1.351), {"seed": (0.138, 0.082), "scene": 0.067, "episode": 0.712,
                                          "agent_scene": (0.087, 0.146), "agent_episode": (0.321, 0.425)}),
    "realistic": ((-1.980, -1.472), {"seed": (0.115, 0.010), "scene": 0.002, "episode": 0.542,
                                     "agent_scene": (0.003, 0.028), "agent_episode": (0.342, 0.002)})}
# for A, then B: mean, sd of the seed means, sd of the scene means, sd of the episode means (over seeds); then the
# correlation of A's and B's episode means
COMMITTED = {"semi_idealized": (0.2762, 0.0403, 0.0418, 0.2767, 0.152, 0.0206, 0.0371, 0.2199, 0.4341),
             "realistic": (0.0484, 0.0134, 0.0056, 0.1151, 0.0992, 0.0127, 0.0174, 0.1508, 0.2726)}
RESULTS = Path(__file__).resolve().parents[1] / "results" / "mini"
SETTINGS = {**{("v1", k): v for k, v in V1.items()}, **{("v2", k): v for k, v in V2.items()}}


def _side(v, i):
    return v[i] if isinstance(v, tuple) else v


def _grid(rng, n, scenes=6, per_scene=84, mus=(0.0, 0.0), spread=SPREAD):
    m = scenes * per_scene
    scene = np.repeat(np.arange(scenes), per_scene)
    shared = rng.normal(0, spread["scene"], scenes)[scene] + rng.normal(0, spread["episode"], m)

    def agent(i):
        z = (mus[i] + rng.normal(0, _side(spread["seed"], i), (n, 1)) + shared
             + rng.normal(0, _side(spread["agent_scene"], i), scenes)[scene]
             + rng.normal(0, _side(spread["agent_episode"], i), m))
        return (rng.random((n, m)) < norm.cdf(z)).astype(float)
    return agent(0), agent(1), scene


def _true_mean(mu, spread=SPREAD, i=0):
    """E Phi(mu + Z) over Z ~ N(0, tau^2) is Phi(mu / sqrt(1 + tau^2))."""
    return norm.cdf(mu / np.sqrt(1 + sum(_side(v, i) ** 2 for v in spread.values())))


def moments(a, b, scene):
    """COMMITTED's nine numbers of a pair of [seeds x episodes] score matrices."""
    out = []
    for y in (a, b):
        col = y.mean(axis=0)
        scenes = [col[scene == g].mean() for g in np.unique(scene)]
        out += [y.mean(), y.mean(axis=1).std(ddof=1), np.std(scenes, ddof=1), col.std(ddof=1)]
    return np.array([*out, np.corrcoef(a.mean(axis=0), b.mean(axis=0))[0, 1]])


def test_the_committed_moments_are_the_v2_cells():
    """COMMITTED recomputes from the committed v2 cells, while they are in the tree (they leave it with grid v3)."""
    from replicate.analysis import results as R

    for setting, want in COMMITTED.items():
        try:
            (a, _, keys), (b, _, _) = (R.episode_matrix(RESULTS, f"{setting}/{e}", "success")
                                       for e in ("aux_ib", "no_both"))
        except R.Missing:
            pytest.skip("the v2 cells are not in results/mini")
        if len(a) != 5 or "code_hash" in json.loads(
                (RESULTS / setting / "aux_ib/seed0/meta.json").read_text()):
            pytest.skip("results/mini holds another grid than v2")
        got = moments(a, b, np.array([k[0] for k in keys]))
        assert got == pytest.approx(np.array(want), abs=6e-5), setting


@pytest.mark.parametrize("setting", sorted(V2))
def test_the_v2_model_gives_the_committed_moments(setting):
    """The fitted probit grid reproduces the committed cells' spreads within 10 %. Realistic AUX+IB's scene means
    spread 0.56 points, less than the 1.04 of binomial noise alone (sqrt(0.048 * 0.952 / 420)), so no model reaches it;
    the model sits at that floor."""
    mus, sd = V2[setting]
    rng = np.random.default_rng(7)
    got = np.mean([moments(*_grid(rng, 5, mus=mus, spread=sd)) for _ in range(200)], axis=0)
    want = np.array(COMMITTED[setting])
    if setting == "realistic":
        assert 0.0104 <= got[2] <= 0.0125
        got, want = np.delete(got, 2), np.delete(want, 2)
    assert got == pytest.approx(want, rel=0.10)


@pytest.mark.parametrize("grid,setting", sorted(SETTINGS))
@pytest.mark.parametrize("seeds", [2, 3, 5])
def test_paired_interval_covers_the_true_effect_95_percent_of_the_time(grid, setting, seeds):
    """93-97 % at 3 and 5 seeds; at 2 the seed term rests on one degree of freedom and the interval covers 88-95 %
    (docs/grid.md §4), which the report says beside a verdict over 2 seeds."""
    mus, sd = SETTINGS[grid, setting]
    effect = _true_mean(mus[0], sd, 0) - _true_mean(mus[1], sd, 1)
    rng = np.random.default_rng(seeds)
    trials, covered, spread = 2000, 0, []
    for _ in range(trials):
        a, b, scene = _grid(rng, seeds, mus=mus, spread=sd)
        iv = interval(a - b, scene)
        covered += iv["lo"] <= effect <= iv["hi"]
        spread.append(b.mean(axis=1).std(ddof=1))
    print(f"{grid} {setting}, {seeds} seeds: covers {100 * covered / trials:.2f} %")  # docs/grid.md §4 (-s)
    assert (0.87 if seeds == 2 else 0.93) <= covered / trials <= 0.97, covered / trials
    if grid == "v1":
        assert 0.02 < np.mean(spread) < 0.045  # the seed means spread as the v1 cells' do


def test_terms_by_hand():
    # 2 seeds x 4 episodes in 2 scenes of 2
    y = np.array([[1.0, 0.0, 1.0, 1.0],
                  [0.0, 0.0, 1.0, 0.0]])
    c = components(y, ["a", "a", "b", "b"])
    assert c["mean"] == pytest.approx(0.5)
    # seed means 0.75, 0.25: variance 0.125, over 2 seeds 0.0625; less the residual mean square over n m: the
    # residuals y - row mean - column mean + 0.5 are +-0.25 everywhere, 8 * 0.0625 / (1 * 3 df) / 8 = 1 / 48
    assert c["seed_var"] == pytest.approx(0.0625 - 1 / 48)
    # episode means 0.5, 0, 1, 0.5 -> scene means 0.25, 0.75; weights 1/2: 2/1 * 2 * (0.5 * 0.25)^2
    assert c["scene_var"] == pytest.approx(0.0625)
    iv = interval(y, ["a", "a", "b", "b"])
    # Satterthwaite: (a + b)^2 / (a^2 / 1 + b^2 / 1) with a = 1/24, b = 1/16: 25/13 = 1.923 degrees of freedom
    a, b = 1 / 24, 1 / 16
    assert iv["df"] == pytest.approx(25 / 13)
    q, p = stats.t.ppf(0.975, 25 / 13), stats.t.ppf(0.80, 25 / 13)
    assert iv["hi"] - iv["mean"] == pytest.approx(q * np.sqrt(a + b), rel=1e-9)
    assert iv["mde"] == pytest.approx((q + p) * np.sqrt(a + b), rel=1e-9)


def test_seeds_that_spread_no_more_than_the_eval_noise_have_no_seed_term():
    """Two seeds with equal means whose episodes differ: the residual is all the seeds' spread, the seed term cuts at
    0, and the interval is the scene term's alone, with S - 1 = 1 degree of freedom."""
    y = np.array([[1.0, 0.0, 1.0, 1.0],
                  [0.0, 1.0, 1.0, 1.0]])  # seed means 0.75 and 0.75; residuals +-0.25 on scene a's episodes
    c = components(y, ["a", "a", "b", "b"])
    # episode means 0.5, 0.5, 1, 1 -> scene means 0.5, 1: 2/1 * 2 * (0.5 * 0.25)^2 = 0.0625
    assert c["seed_var"] == 0.0 and c["scene_var"] == pytest.approx(0.0625)
    iv = interval(y, ["a", "a", "b", "b"])
    assert iv["df"] == pytest.approx(1.0)
    assert iv["hi"] - iv["mean"] == pytest.approx(12.706205 * 0.25, rel=1e-6)


def test_no_scenes_means_every_episode_is_its_own_cluster():
    y = np.array([[1.0, 0.0, 1.0, 0.0, 1.0]])
    iv = interval(y)
    se = np.std(y[0], ddof=1) / np.sqrt(5)  # one seed: the plain t interval over the episodes
    assert iv["se"] == pytest.approx(se)
    assert iv["df"] == pytest.approx(4)


def test_one_scene_is_conditional_on_it_with_episodes_as_clusters():
    y = np.array([[1.0, 0.0, 1.0, 1.0], [0.0, 0.0, 1.0, 0.0]])
    one, none = interval(y, ["x"] * 4), interval(y)
    assert one["se"] == pytest.approx(none["se"]) and one["scenes"] == 1
    assert np.isnan(interval(np.ones((1, 1)))["lo"])  # one score: nothing to estimate a spread from


def test_mde_at_large_df_is_2_8_standard_errors():
    assert mde(1.0, 1e6) == pytest.approx(1.959964 + 0.841621, rel=1e-4)


def test_coinciding_scene_means_fall_back_to_the_episodes_spread():
    y = np.array([[1.0, 0.0, 1.0, 0.0]])  # one seed, two scenes with the same mean 0.5
    iv = interval(y, ["a", "a", "b", "b"])
    assert iv["se"] == pytest.approx(np.std(y[0], ddof=1) / 2) and iv["hi"] > iv["lo"] and iv["scenes"] == 2
    assert interval(np.full((2, 4), 0.3), ["a", "a", "b", "b"])["hi"] == pytest.approx(0.3)  # no spread at all
