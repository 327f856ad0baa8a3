"""replicate.analysis.learning (scripts/same_learning.sh): window means and the paired t interval by hand."""

import json
import math

import pytest

from replicate.analysis.learning import same_learning, window_mean
from replicate.errors import KitError
from replicate.intervals import interval


def _log(rows):
    return [{"update": k + 1, "frames": f, "episodes": n, "train_success": s,
             "train_spl": None if s is None else s / 2}
            for k, (f, n, s) in enumerate(rows)]


def test_window_mean_weights_each_update_by_its_episodes():
    log = _log([(100, 2, 0.5), (200, 6, 0.0), (300, 0, None), (400, 2, 1.0)])
    assert window_mean(log, 0, 200) == pytest.approx((2 * 0.5 + 6 * 0.0) / 8)  # 0.125, not the plain mean 0.25
    assert window_mean(log, 200, 400) == pytest.approx(1.0)  # (lo, hi]: the update at 200 is not in it
    assert math.isnan(window_mean(log, 250, 350))  # no episode finished there
    assert window_mean(log, 0, 400, "train_spl") == pytest.approx((2 * 0.25 + 6 * 0.0 + 2 * 0.5) / 10)
    kl = [{**r, "information": v} for r, v in zip(log, (0.4, 0.2, 0.1, 0.05))]  # not an episode metric: per update
    assert window_mean(kl, 100, 400, "information") == pytest.approx((0.2 + 0.1 + 0.05) / 3)


def test_one_value_per_seed_gets_a_t_interval_over_the_seeds_by_hand():
    """What same_learning and the claims' trends call: the kit's interval on one value per seed."""
    est = interval([[0.01], [-0.02], [0.04]])
    sd = math.sqrt(((0.01 - 0.01) ** 2 + (-0.02 - 0.01) ** 2 + (0.04 - 0.01) ** 2) / 2)  # 0.03
    assert est["mean"] == pytest.approx(0.01)
    assert est["hi"] - est["mean"] == pytest.approx(4.302653 * sd / math.sqrt(3), rel=1e-6)
    assert math.isnan(interval([[0.5]])["hi"])


def test_same_learning_table(tmp_path):
    for side, offset in (("old", 0.0), ("new", 0.1)):
        for seed in (0, 1):
            run = tmp_path / f"{side}-s{seed}"
            run.mkdir()
            rows = [(f, 4, min(1.0, f / 600 + offset + 0.05 * seed)) for f in range(100, 700, 100)]
            run.joinpath("log.jsonl").write_text("".join(json.dumps(r) + "\n" for r in _log(rows)))
    table = same_learning(tmp_path, [0, 1], windows=2, metrics=("success",))
    lines = table.splitlines()
    assert lines[0] == "2 seeds (0, 1), 600 frames each"
    # window (0, 300]: old seed 0 = mean(1/6, 2/6, 3/6) = 1/3, seed 1 = 1/3 + 0.05; new = old + 0.1 in both seeds
    assert lines[4] == "| 0-300 | success | 0.3583 | 0.4583 | +0.1000 ± 0.0000 |"
    with pytest.raises(KitError, match="log.jsonl"):
        same_learning(tmp_path, [0, 2])


def test_the_flat_point_by_hand():
    """Success 10, 12, 14, 16, 16, 16, 16 at every 100k frames: the 4-snapshot slopes ending at 300k, 400k, 500k are
    2, 1.4 and 0.6 points per 100k (least squares on x = 0..3), so the curve is flat from 500k on."""
    from replicate.analysis.learning import flat_point, slope_per_100k

    frames = [100_000 * k for k in range(7)]
    values = [10, 12, 14, 16, 16, 16, 16]
    assert slope_per_100k(frames[1:5], values[1:5]) == pytest.approx(1.4)
    assert slope_per_100k(frames[2:6], values[2:6]) == pytest.approx(0.6)
    assert flat_point(frames, values) == 500_000
    assert flat_point(frames[::-1], values[::-1]) == 500_000  # in any order
    assert flat_point(frames, [2 * k for k in range(7)]) is None  # still rising
    assert flat_point(frames, values, budget=900_000) == 500_000  # 500k <= 600k: before the decay's last third
    assert flat_point(frames, values, budget=600_000) is None  # 500k > 400k: the decay flattens it


def test_the_curve_table_by_hand(tmp_path):
    """Two seeds x 4 episodes at 100k-500k frames: Success 0, 25, 50, 50, 75 % on the first snapshot's episodes; the
    4-snapshot slopes at 400k and 500k are 17.5 and 15 points per 100k (least squares), never under 1: no flat point."""
    from test_analysis import scores, write_cell

    from replicate.analysis.learning import curve_table
    from replicate.grid import write_table

    pattern = {100_000: ([0, 0, 0, 0], [0, 0, 0, 0]), 200_000: ([1, 0, 0, 0], [0, 1, 0, 0]),
               300_000: ([1, 1, 0, 0], [1, 0, 1, 0]), 400_000: ([1, 1, 0, 0], [0, 0, 1, 1]),
               500_000: ([1, 1, 1, 0], [1, 1, 0, 1])}
    for frames, (s0, s1) in pattern.items():
        write_cell(tmp_path, "semi_idealized/aux_ib", 0, frames, scores(s0), final=frames == 500_000)
        write_cell(tmp_path, "semi_idealized/aux_ib", 1, frames, scores(s1), final=frames == 500_000)
    write_table(tmp_path)
    lines = curve_table(tmp_path, "semi_idealized/aux_ib").splitlines()
    assert lines[2:7] == ["| 100,000 | 0.0 |  |", "| 200,000 | 25.0 |  |", "| 300,000 | 50.0 |  |",
                          "| 400,000 | 50.0 | +17.50 |", "| 500,000 | 75.0 | +15.00 |"]
    assert lines[-1] == "flat point: None"


def test_the_curve_table_of_one_seed_and_of_the_seeds_mean(tmp_path):
    """Seed 0 solves 0, 1, 2, 3 of its 4 episodes at 100k-400k frames, seed 1 one of 4 each time: seed 0's curve is
    0, 25, 50, 75 % (slope +25 per 100k), seed 1's stays at 25 % (slope 0, flat at 400k), and without a seed the
    table gives their mean, 12.5, 25, 37.5, 50 % (slope +12.5), and says so."""
    from test_analysis import scores, write_cell

    from replicate.analysis.learning import curve_table
    from replicate.analysis.results import Missing
    from replicate.grid import write_table

    for j, frames in enumerate((100_000, 200_000, 300_000, 400_000)):
        write_cell(tmp_path, "realistic/no_both", 0, frames, scores([1] * j + [0] * (4 - j)), final=j == 3)
        write_cell(tmp_path, "realistic/no_both", 1, frames, scores([0, 0, 1, 0]), final=j == 3)
    write_table(tmp_path)
    one = curve_table(tmp_path, "realistic/no_both", seed=0).splitlines()
    assert "seed 0" in one[0] and one[2:6] == ["| 100,000 | 0.0 |  |", "| 200,000 | 25.0 |  |",
                                                "| 300,000 | 50.0 |  |", "| 400,000 | 75.0 | +25.00 |"]
    assert one[-1] == "flat point: None"
    other = curve_table(tmp_path, "realistic/no_both", seed=1).splitlines()
    assert other[5] == "| 400,000 | 25.0 | +0.00 |" and other[-1] == "flat point: 400000"
    both = curve_table(tmp_path, "realistic/no_both").splitlines()
    assert "mean of seeds 0, 1" in both[0] and both[2:6] == [
        "| 100,000 | 12.5 |  |", "| 200,000 | 25.0 |  |", "| 300,000 | 37.5 |  |", "| 400,000 | 50.0 | +12.50 |"]
    with pytest.raises(Missing, match="realistic/no_both seed 2"):
        curve_table(tmp_path, "realistic/no_both", seed=2)
