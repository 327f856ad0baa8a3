"""The interval estimate of docs/grid.md §4 (replicate/replicate/intervals.py): hand-computed terms, and its coverage
on simulated grids at the committed runs' variance."""

import numpy as np
import pytest
from scipy.stats import norm

from replicate.intervals import components, interval, mde

# Probit grids: a score is Bernoulli(Phi(mu + seed + scene + episode + agent x scene + agent x episode)); the
# scene and episode effects are shared by the two agents (the same val episodes), each agent has its own seeds.
# The spreads give seed means with the spread of the v1 grid's cells (results/README.md, "The v1 grid": realistic
# No Both Success per seed 5.0 / 2.4 / 8.6 %, semi-idealized 9.0 / 14.2 / 14.2 %) on the v2 val set (6 scenes x 84
# episodes).
SPREAD = {"seed": 0.25, "scene": 0.25, "episode": 1.0, "agent_scene": 0.15, "agent_episode": 0.6}
SETTINGS = {  # (mu_A, mu_B: ~7 % vs ~4 %, 27 % vs 13 %), the spreads
    "realistic": ((-2.45, -2.75), {**SPREAD, "seed": 0.45}), "semi_idealized": ((-0.9, -1.6), SPREAD)}


def _grid(rng, n, scenes=6, per_scene=84, mus=(0.0, 0.0), spread=SPREAD):
    m = scenes * per_scene
    scene = np.repeat(np.arange(scenes), per_scene)
    shared = rng.normal(0, spread["scene"], scenes)[scene] + rng.normal(0, spread["episode"], m)

    def agent(mu):
        z = (mu + rng.normal(0, spread["seed"], (n, 1)) + shared + rng.normal(0, spread["agent_scene"], scenes)[scene]
             + rng.normal(0, spread["agent_episode"], m))
        return (rng.random((n, m)) < norm.cdf(z)).astype(float)
    return agent(mus[0]), agent(mus[1]), scene


def _true_mean(mu, spread=SPREAD):
    """E Phi(mu + Z) over Z ~ N(0, tau^2) is Phi(mu / sqrt(1 + tau^2))."""
    return norm.cdf(mu / np.sqrt(1 + sum(v * v for v in spread.values())))


@pytest.mark.parametrize("setting", sorted(SETTINGS))
@pytest.mark.parametrize("seeds", [3, 5])
def test_paired_interval_covers_the_true_effect_95_percent_of_the_time(setting, seeds):
    mus, sd = SETTINGS[setting]
    effect = _true_mean(mus[0], sd) - _true_mean(mus[1], sd)
    rng = np.random.default_rng(seeds)
    trials, covered, spread = 2000, 0, []
    for _ in range(trials):
        a, b, scene = _grid(rng, seeds, mus=mus, spread=sd)
        iv = interval(a - b, scene)
        covered += iv["lo"] <= effect <= iv["hi"]
        spread.append(b.mean(axis=1).std(ddof=1))
    assert 0.93 <= covered / trials <= 0.97, covered / trials
    assert 0.02 < np.mean(spread) < 0.045  # the seed means spread as the committed cells' do


def test_terms_by_hand():
    # 2 seeds x 4 episodes in 2 scenes of 2
    y = np.array([[1.0, 0.0, 1.0, 1.0],
                  [0.0, 0.0, 1.0, 0.0]])
    c = components(y, ["a", "a", "b", "b"])
    assert c["mean"] == pytest.approx(0.5)
    # seed means 0.75, 0.25: variance 0.125, over 2 seeds
    assert c["seed_var"] == pytest.approx(0.0625)
    # episode means 0.5, 0, 1, 0.5 -> scene means 0.25, 0.75; weights 1/2: 2/1 * 2 * (0.5 * 0.25)^2
    assert c["scene_var"] == pytest.approx(0.0625)
    iv = interval(y, ["a", "a", "b", "b"])
    # Satterthwaite: (a + b)^2 / (a^2 / 1 + b^2 / 1) = 2 degrees of freedom, t_0.975(2) = 4.303
    assert iv["df"] == pytest.approx(2.0)
    assert iv["hi"] - iv["mean"] == pytest.approx(4.302653 * np.sqrt(0.125), rel=1e-5)
    assert iv["mde"] == pytest.approx((4.302653 + 1.060660) * np.sqrt(0.125), rel=1e-5)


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
