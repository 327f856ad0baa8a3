"""The kit's one interval estimate (docs/grid.md §4): the mean of a [seeds x episodes] score matrix whose episodes
are nested in val scenes, with a 95 % t interval whose variance has a term for each level the data has.

A score is Y[s, e] = mu + a[s] + g[scene(e)] + h[e] + c[s, e]: training seed s, val scene g, episode e within its
scene, and what is left (the seed x episode interaction and the eval's own noise). Every seed is evaluated on the
same episodes, so seeds and episodes are crossed. The variance of the grand mean is

    Var = var(a) / n  +  [var(g) / S + var(h) / m + var(c) / (n m)]

and each term has an estimate from the matrix:
  - the seed term: the variance of the seeds' means over n, whose expectation is var(a) / n + var(c) / (n m), less
    the two-way table's residual mean square over n m (an estimate of var(c) / (n m)), cut at 0;
  - the scene term: the cluster (between-scene) variance of the episodes' seed-averaged scores, which holds var(g),
    var(h) and var(c) in exactly the proportions of the bracket.
So var(c) / (n m) is counted once, in the scene term. Where the seeds' means spread no more than the eval's own noise
(the realistic v2 cells: 1.3 points, the binomial noise of 504 episodes), the seed term is 0. Counting var(c) twice,
as the kit did before grid v3, covered 98.5 % at those spreads. The two terms are combined with Satterthwaite's
degrees of freedom (n - 1 for the seed term, S - 1 for the scene term), so 3 seeds get t quantiles, not normal ones.
A single seed has no seed term: its interval is conditional on that seed. A single scene has no scene term: its
episodes are the clusters, and the interval is conditional on that scene.
`tests/test_intervals.py` simulates grids at the committed runs' variance and checks that 95 % of the intervals
cover the true effect, for 3 and 5 seeds, at the v1 grid's spreads and at the v2 grid's committed ones.
"""

from __future__ import annotations

import numpy as np
from scipy import stats

LEVEL = 0.95
POWER = 0.80  # the minimum detectable effect's power (two-sided test at 1 - LEVEL)


def scenes_of(keys) -> list[str]:
    """Each episode key's val scene (keys are (scene_id, episode_id)): the cluster level of `interval`."""
    return [k[0] for k in keys]


def components(scores, scenes=None) -> dict:
    """The two variance terms of the grand mean and their degrees of freedom (module docstring)."""
    y = np.asarray(scores, dtype=float)
    if y.ndim != 2 or 0 in y.shape:
        raise ValueError(f"scores must be a non-empty [seeds x episodes] matrix, got shape {y.shape}")
    n, m = y.shape
    labels = np.arange(m) if scenes is None else np.asarray(scenes)
    if labels.shape != (m,):
        raise ValueError(f"scenes must give one label per episode column ({m}), got {labels.shape}")
    _, group = np.unique(labels, return_inverse=True)
    n_scenes = int(group.max()) + 1
    if n_scenes == 1 < m:  # one scene: no scene term to estimate; the interval is conditional on that scene
        group = np.arange(m)
    S = int(group.max()) + 1
    col = y.mean(axis=0)  # each episode's score averaged over seeds
    grand = float(col.mean())
    w = np.bincount(group, minlength=S) / m  # each scene's share of the episodes
    scene_mean = np.bincount(group, weights=col, minlength=S) / (w * m)
    scene_var = S / (S - 1) * float(np.sum((w * (scene_mean - grand)) ** 2)) if S > 1 else float("nan")
    seed_var = float(np.var(y.mean(axis=1), ddof=1)) / n if n > 1 else 0.0
    if n > 1 and m > 1:  # less var(c) / (n m), which the scene term holds (module docstring)
        resid = y - y.mean(axis=1, keepdims=True) - col + grand
        seed_var = max(seed_var - float(np.sum(resid ** 2)) / ((n - 1) * (m - 1)) / (n * m), 0.0)
    return {"mean": grand, "seed_var": seed_var, "scene_var": scene_var, "seeds": n, "scenes": n_scenes,
            "clusters": S, "episodes": m}


def _df(c: dict) -> float:
    """Satterthwaite's degrees of freedom of seed_var + scene_var."""
    a, b = c["seed_var"], c["scene_var"]
    parts = ([(a, c["seeds"] - 1)] if a > 0 else []) + ([(b, c["clusters"] - 1)] if b > 0 or not a else [])
    den = sum(v * v / d for v, d in parts)
    return (a + b) ** 2 / den if den > 0 else float(c["clusters"] - 1)


def interval(scores, scenes=None) -> dict:
    """Mean and 95 % t interval of a [seeds x episodes] matrix (`scenes`: each column's val scene; None = every
    episode its own scene), with the standard error, the degrees of freedom and the minimum detectable effect."""
    c = components(scores, scenes)
    if c["episodes"] == 1:  # one value per seed (a frame window's mean, `replicate compare`'s per-seed gaps): a
        # t interval over the seeds, n - 1 degrees of freedom
        c = {**c, "scene_var": 0.0, "clusters": c["seeds"]}
    elif c["seed_var"] + c["scene_var"] == 0 and np.ptp(np.asarray(scores, float)) > 0:
        # the scene means happen to coincide (one seed, few scenes): the episodes' own spread is the floor
        c = {**components(scores), "scenes": c["scenes"]}
    se = float(np.sqrt(c["seed_var"] + c["scene_var"])) if c["clusters"] > 1 else float("nan")
    df = _df(c) if c["clusters"] > 1 else float("nan")
    if se == 0:  # no spread at any level: the interval is the point
        df = float("inf")
    q = float(stats.t.ppf(0.5 + LEVEL / 2, df)) if df == df else float("nan")
    return {"mean": c["mean"], "lo": c["mean"] - q * se, "hi": c["mean"] + q * se, "se": se, "df": df,
            "mde": mde(se, df), "seeds": c["seeds"], "scenes": c["scenes"], "episodes": c["episodes"]}


def mde(se: float, df: float) -> float:
    """The smallest true difference a two-sided test at 1 - LEVEL detects with probability POWER, at this standard
    error: (t_{1 - alpha/2} + t_{power}) * se."""
    if not (se == se and df == df):
        return float("nan")
    return float((stats.t.ppf(0.5 + LEVEL / 2, df) + stats.t.ppf(POWER, df)) * se)


def paired(diff, keys) -> dict:
    """A - B paired seed with seed and episode with episode: `diff` is the [seeds x episodes] matrix of A - B on the
    episodes `keys` ((scene_id, episode_id)). The mean difference, its 95 % interval (`interval`: one seed, over the
    episodes clustered by scene; several, over seeds, scenes and episodes), its minimum detectable effect and each
    seed's mean. `replicate compare` and the report's tables and claims both read this."""
    d = np.asarray(diff, dtype=float)
    est = interval(d, scenes_of(keys))
    return {"diff": est["mean"], "lo": est["lo"], "hi": est["hi"], "mde": est["mde"], "scenes": est["scenes"],
            "per_seed": [float(x) for x in d.mean(axis=1)], "episodes": int(d.shape[1])}
