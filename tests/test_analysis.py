"""replicate.analysis.results and .claims on a hand-made results folder (docs/grid.md §3-4, §6): every expected
value below is computed by hand from the scores written here, not by the code under test."""

from __future__ import annotations

import gzip
import json

import numpy as np
import pytest

from replicate.analysis import claims as C
from replicate.analysis import results as R
from replicate.grid import write_table

EPISODES = [("val/a.glb", str(i)) for i in range(4)]


def write_cell(root, experiment, seed, frames, scores: dict, final=True, order=None, log=None):
    """One eval of one cell: scores = {metric: [per episode]} for the first len(scores) episodes, written in `order`
    (records are keyed, not ordered)."""
    cell = root / experiment / f"seed{seed}"
    (cell / "eval").mkdir(parents=True, exist_ok=True)
    order = order or range(len(next(iter(scores.values()))))
    recs = [{"scene_id": EPISODES[i][0], "episode_id": EPISODES[i][1], "distance_to_goal": 1.0,
             **{m: float(v[i]) for m, v in scores.items()}} for i in order]
    (cell / "eval" / f"frames_{frames:010d}_episodes.jsonl.gz").write_bytes(
        gzip.compress("".join(json.dumps(r) + "\n" for r in recs).encode()))
    summary = {"split": "val", "episodes": len(recs), "frames": frames, "final": final,
               **{m: {"mean": float(np.mean(v)), "half95": 0.0} for m, v in scores.items()},
               "distance_to_goal": {"mean": 1.0, "half95": 0.0}}
    (cell / "eval" / f"frames_{frames:010d}.json").write_text(json.dumps(summary))
    if log is not None:
        (cell / "log.jsonl.gz").write_bytes(gzip.compress("".join(json.dumps(r) + "\n" for r in log).encode()))


def scores(success, spl=None, softspl=None):
    spl = success if spl is None else spl
    return {"success": success, "spl": spl, "softspl": softspl if softspl is not None else [0.5] * len(success)}


@pytest.fixture()
def results(tmp_path):
    """A: Success 1,1,0,0 in seed 0 and 1,1,1,0 in seed 1; B: 0,1,0,0 and 0,0,0,0 (A - B: +0.25 and +0.75)."""
    write_cell(tmp_path, "semi_idealized/aux_ib", 0, 200, scores([1, 1, 0, 0]), order=[3, 1, 0, 2])
    write_cell(tmp_path, "semi_idealized/aux_ib", 1, 200, scores([1, 1, 1, 0]))
    write_cell(tmp_path, "semi_idealized/no_both", 0, 200, scores([0, 1, 0, 0]))
    write_cell(tmp_path, "semi_idealized/no_both", 1, 200, scores([0, 0, 0, 0]))
    write_cell(tmp_path, "semi_idealized/aux_ib", 0, 100, scores([0, 1, 0, 0]), final=False)
    write_cell(tmp_path, "semi_idealized/aux_ib", 1, 100, scores([0, 0, 0, 1]), final=False)
    write_table(tmp_path)
    return tmp_path


def test_episode_matrix_aligns_records_by_episode_not_by_file_order(results):
    m, seeds, keys = R.episode_matrix(results, "semi_idealized/aux_ib", "success")
    assert seeds == [0, 1] and keys == sorted(EPISODES)
    assert m.tolist() == [[1, 1, 0, 0], [1, 1, 1, 0]]  # seed 0 was written in the order 3, 1, 0, 2


def test_interval_mean_is_the_mean_over_seeds_and_episodes(results):
    est = R.interval(R.episode_matrix(results, "semi_idealized/aux_ib", "success")[0])
    assert est["mean"] == pytest.approx(5 / 8)
    assert est["lo"] <= 5 / 8 <= est["hi"] and est["hi"] - est["lo"] > 0
    const = R.interval(np.full((3, 10), 0.4))  # no spread: the interval is the point
    assert const["lo"] == pytest.approx(0.4) and const["hi"] == pytest.approx(0.4)


def test_paired_difference_per_seed_and_overall(results):
    p = R.paired(results, "semi_idealized/aux_ib", "semi_idealized/no_both", "success")
    assert p["per_seed"] == [pytest.approx(0.25), pytest.approx(0.75)]
    assert p["diff"] == pytest.approx(0.5) and p["episodes"] == 4 and p["seeds"] == [0, 1]


def test_val_curves_mean_min_max_over_seeds_at_each_frame_count(results):
    """The band is the tables' interval (intervals.interval on the seeds x episodes scores), cut at [0, 1]."""
    from replicate.intervals import interval

    df = R.val_curves(results, ["semi_idealized/aux_ib"], "success")
    assert df["frames"].tolist() == [100, 200]
    assert df["mean"].tolist() == [pytest.approx(0.25), pytest.approx(0.625)]
    assert (df["min"].tolist(), df["max"].tolist()) == ([0.25, 0.5], [0.25, 0.75])
    assert df["final"].tolist() == [False, True]
    est = interval(np.array([[1, 1, 0, 0], [1, 1, 1, 0]], float), [e[0] for e in EPISODES])  # at 200 frames
    assert (df["lo"][1], df["hi"][1]) == (pytest.approx(max(est["lo"], 0)), pytest.approx(min(est["hi"], 1)))
    assert 0 <= df["lo"][1] < 0.625 < df["hi"][1] <= 1


def test_a_log_curves_band_is_a_t_interval_over_the_seeds(tmp_path):
    """Two seeds whose KL is 1.0 and 3.0 at every update: mean 2, sd sqrt(2), t(0.975, 1) = 12.706, so the band is
    2 -+ 12.706 (one seed: no band)."""
    for seed, v in ((0, 1.0), (1, 3.0)):
        write_cell(tmp_path, "semi_idealized/aux_ib", seed, 64, scores([1, 0, 0, 0]),
                   log=[{"update": u, "frames": 16 * u, "information": v} for u in range(1, 5)])
    write_table(tmp_path)
    d = R.log_curve(tmp_path, "semi_idealized/aux_ib", "information", window=2)
    assert d["mean"].tolist() == [2.0] * 3
    assert d["lo"].tolist() == pytest.approx([2 - 12.7062] * 3, abs=1e-3)
    assert d["hi"].tolist() == pytest.approx([2 + 12.7062] * 3, abs=1e-3)
    one = R.log_curve(tmp_path, "semi_idealized/aux_ib", "information", seeds=[0], window=2)
    assert one["lo"].tolist() == one["hi"].tolist() == [1.0] * 3


@pytest.mark.parametrize("kl, scale", [(0.0, "linear"), (1e-4, "log")])
def test_a_log_scaled_panel_of_only_zeros_stays_linear(tmp_path, monkeypatch, kl, scale):
    """A run of a few updates can log a KL of exactly 0 throughout; its log-scaled panel then draws on a linear axis
    (a log axis of no positive value stopped the report's figures notebook), and a positive KL keeps the log axis."""
    from replicate.analysis import plots

    write_cell(tmp_path, "realistic/aux_ib", 0, 64, scores([1, 0, 0, 0]),
               log=[{"update": u, "frames": 16 * u, "information": kl} for u in range(1, 5)])
    write_table(tmp_path)
    seen = []
    monkeypatch.setattr(plots, "save", lambda fig, out: seen.append([ax.get_yscale() for ax in fig.axes]))
    plots.log_curves(tmp_path, [("realistic", ["realistic/aux_ib"])], "information", tmp_path / "kl", window=2,
                     logy=True)
    assert seen == [[scale]]


def test_log_curve_aux_loss_is_the_sum_of_the_four_terms(tmp_path):
    log = [{"frames": 10 * (k + 1), "gps": 1.0 * k, "compass": 2.0, "delta_gps": 0.5, "delta_compass": 0.25}
           for k in range(4)]
    write_cell(tmp_path, "realistic/aux_ib", 0, 40, scores([1, 0, 0, 0]), log=log)
    write_table(tmp_path)
    d = R.log_curve(tmp_path, "realistic/aux_ib", "aux_loss", window=1)
    assert d["mean"].tolist() == [2.75, 3.75, 4.75, 5.75] and d["frames"].tolist() == [10, 20, 30, 40]
    d2 = R.log_curve(tmp_path, "realistic/aux_ib", "gps", window=2)  # moving average of 2 updates
    assert d2["mean"].tolist() == [0.5, 1.5, 2.5]


def test_paper_table_puts_the_kit_beside_the_paper(results):
    t = R.paper_table("table1", results)
    row = t[t["agent"] == "AUX+IB"].iloc[0]
    assert row["success (paper)"] == 67.20 and row["spl (paper)"] == 59.68
    assert row["success (kit)"].startswith("62.5 [")  # 5/8 in %
    assert t[t["agent"] == "No AUX Loss"].iloc[0]["success (kit)"] == "missing"
    t2 = R.paper_table("table2", results)
    assert t2[t2["agent"] == "Odometry baseline"].iloc[0]["success (kit)"] == "missing"
    assert t2.iloc[0]["agent"] == "GPS+Compass agent (true sensor)" and t2.iloc[0]["success (kit)"] == "missing"
    write_cell(results, "semi_idealized/odometry", 0, 200, scores([0, 1, 1, 0]))  # the odometry baseline's cell
    write_cell(results, "pretrain/semi_idealized", 0, 200, scores([1, 1, 1, 1]))  # the top row: true sensor
    write_table(results)
    t2 = R.paper_table("table2", results)
    top, odo = t2.iloc[0], t2[t2["agent"] == "Odometry baseline"].iloc[0]
    assert top["success (kit)"] == "100.0 [100.0, 100.0]" and np.isnan(top["success (paper)"])
    assert odo["success (kit)"].startswith("50.0 [") and odo["success (paper)"] == 53.50
    assert list(t2["agent"]) == ["GPS+Compass agent (true sensor)", "Baseline", "Odometry baseline", "AUX+IB",
                                 "AUX+IB+DSR"]
    # each row says its budget: the paper's (Table 2 at 300M, its Baseline row Table 1's No Both at 120M, the
    # odometry row Datta et al.'s numbers), the kit's beside it (its cells' final eval: 200 frames here)
    assert list(t2["paper's frames"]) == ["", "120M", "Datta et al.'s", "300M", "300M"]
    assert list(t2["kit's frames"]) == ["200", "200", "200", "200", ""]
    assert set(R.paper_table("table1", results)["paper's frames"]) == {"120M"}


def test_missing_runs_name_the_experiments_and_the_command(results):
    with pytest.raises(R.Missing, match=r"realistic/aux_ib.*replicate ablate paper_configs/grids/mini.yaml"):
        R.val_curves(results, ["realistic/aux_ib"], "spl")


@pytest.mark.parametrize("lo,hi,sign,expected", [(0.1, 0.3, 1, "supported"), (-0.1, 0.3, 1, "inconclusive"),
                                                 (-0.3, -0.1, 1, "contradicted"), (-0.3, -0.1, -1, "supported"),
                                                 (0.1, 0.3, -1, "contradicted")])
def test_verdict_follows_the_intervals(lo, hi, sign, expected):
    assert C.verdict([{"lo": lo, "hi": hi}, {"lo": 0.5, "hi": 0.6} if sign > 0 else {"lo": -0.6, "hi": -0.5}],
                     sign) == expected


def test_headline_claim_is_supported_when_a_beats_b_in_every_episode(tmp_path):
    for s in range(3):
        write_cell(tmp_path, "semi_idealized/aux_ib", s, 200, scores([1, 1, 1, 1], [0.8] * 4))
        write_cell(tmp_path, "semi_idealized/no_both", s, 200, scores([0, 0, 0, 0], [0.0] * 4))
    write_table(tmp_path)
    semi, real = C.check(tmp_path, C.CLAIMS[0])
    assert semi["verdict"] == "supported" and real["verdict"] == "missing"
    assert [c["diff"] for c in semi["comparisons"]] == [pytest.approx(1.0), pytest.approx(0.8)]
    assert semi["comparisons"][0]["paper"] == pytest.approx(67.20 - 11.47)
    assert "realistic/aux_ib" in real["missing"]


def test_sample_efficiency_weighs_every_curve_point_alike_on_shared_seeds_and_episodes(tmp_path):
    """Snapshots on episodes 0-1, the end on 0-3, and a third seed only at the end: the curve comparison uses
    seeds 0-1 and episodes 0-1 at both frame counts. A - B = (1, 0) at 100 frames and (0, 0) at 200 on them: 0.25
    (pooling the end's four episodes would give (1 + 0 + 0 + 0 + 1 + 1) / 6 = 0.5). Each episode is one column,
    its differences averaged over the frame counts (episode 0: (1 + 0) / 2), so an interval resamples it whole."""
    for s in (0, 1):
        write_cell(tmp_path, "semi_idealized/aux_ib", s, 100, scores([1, 0]), final=False)
        write_cell(tmp_path, "semi_idealized/no_info_bot", s, 100, scores([0, 0]), final=False)
        write_cell(tmp_path, "semi_idealized/aux_ib", s, 200, scores([0, 0, 1, 1]))
        write_cell(tmp_path, "semi_idealized/no_info_bot", s, 200, scores([0, 0, 0, 0]))
    write_cell(tmp_path, "semi_idealized/aux_ib", 2, 200, scores([1, 1, 1, 1]))
    write_cell(tmp_path, "semi_idealized/no_info_bot", 2, 200, scores([0, 0, 0, 0]))
    write_table(tmp_path)
    d, keys = C._curve_diff(tmp_path, "semi_idealized/aux_ib", "semi_idealized/no_info_bot", "success")
    assert d.tolist() == [[0.5, 0.0], [0.5, 0.0]] and keys == EPISODES[:2]


@pytest.mark.parametrize("soft,succ,expected", [((-0.02, 0.02), (0.4, 0.6), "supported"),
                                                ((0.1, 0.3), (0.4, 0.6), "inconclusive"),
                                                ((0.35, 0.5), (0.4, 0.6), "contradicted"),
                                                ((-0.01, 0.01), (0.01, 0.3), "inconclusive"),
                                                ((-0.01, 0.01), (-0.1, 0.3), "premise not met"),
                                                ((-0.5, -0.3), (-0.4, -0.2), "premise not met")])
def test_softspl_rule_reads_the_intervals(monkeypatch, soft, succ, expected):
    """docs/grid.md §6: the SoftSPL gap's whole interval within half the Success gap's lower end; read only where the
    Success gap's interval is above 0 (the claim's premise: AUX+IB beats No Both on Success)."""
    comps = [{"lo": soft[0], "hi": soft[1], "diff": sum(soft) / 2},
             {"lo": succ[0], "hi": succ[1], "diff": sum(succ) / 2}]
    claim = dict(C.CLAIMS[2], build=lambda r, s: comps if s == "semi_idealized" else [])
    assert C.check(None, claim)[0]["verdict"] == expected


def test_interval_spans_the_seeds_spread():
    """Three seeds at 0.2, 0.4 and 0.6 on many episodes: the interval must reach beyond the episodes' own spread
    (a per-episode redraw of the seed would give about +-0.02 here)."""
    rng = np.random.default_rng(0)
    x = np.stack([(rng.random(2000) < p).astype(float) for p in (0.2, 0.4, 0.6)])
    est = R.interval(x)
    assert est["hi"] - est["lo"] > 0.2


def test_a_figure_saved_twice_has_the_same_bytes(tmp_path):
    """plots.save writes no creation date: rebuilding an unchanged figure leaves its PNG and PDF as they were."""
    import time

    import matplotlib.pyplot as plt

    from replicate.analysis.plots import save

    def draw(out):
        fig, ax = plt.subplots()
        ax.plot([0, 1], [1, 0])
        return [p.read_bytes() for p in save(fig, out)]
    first = draw(tmp_path / "a")
    time.sleep(1.1)  # a PDF date has 1 s resolution
    assert draw(tmp_path / "b") == first


@pytest.mark.parametrize("scaled,mde,expected", [(0.10, 0.30, "untestable at this scale"),
                                                 (0.40, 0.30, "inconclusive"), (None, 0.30, "inconclusive")])
def test_an_inconclusive_claim_whose_scaled_paper_effect_is_below_the_mde_is_untestable(scaled, mde, expected):
    comps = [{"metric": "spl", "lo": -0.1, "hi": 0.2, "diff": 0.05, "mde": mde, "scaled": scaled}]
    claim = dict(C.CLAIMS[4], build=lambda r, s: comps if s == "semi_idealized" else [])
    assert C.check(None, claim)[0]["verdict"] == expected


def test_a_comparison_that_rules_out_the_papers_effect_keeps_the_claim_testable():
    """Grid v3's realistic AUX+IB - No Both at 2 seeds: Success -2.2 [-14.3, +10.0] (MDE 15.3) ends short of the
    scaled +17.2, while SPL -1.5 [-10.9, +7.8] (MDE 11.7) could not have seen its scaled +7.1. The Success line
    would have shown the paper's effect, so the claim is inconclusive and says so, not untestable."""
    comps = [{"metric": "success", "lo": -0.143, "hi": 0.100, "diff": -0.022, "mde": 0.153, "scaled": 0.172,
              "seeds": 2, "curve": True},
             {"metric": "spl", "lo": -0.109, "hi": 0.078, "diff": -0.015, "mde": 0.117, "scaled": 0.071,
              "seeds": 2, "curve": True}]
    claim = dict(C.CLAIMS[0], build=lambda r, s: comps if s == "realistic" else [])
    row = C.check(None, claim)[0]
    assert row["setting"] == "realistic" and row["verdict"] == "inconclusive" and row["why"].startswith(
        "success: the interval's upper end, +10.0, falls short of the paper's effect scaled to the kit, +17.2")
    comps[0]["hi"] = 0.20  # Success now holds +17.2 too: neither rules it out, and SPL could not see it
    assert C.check(None, claim)[0]["verdict"] == "untestable at this scale"


def test_paper_effect_is_scaled_to_the_kits_gps_compass_ceiling(results):
    """The pretrain cell's Success is 0.5 (episodes 1, 0, 1, 0): Table 1's AUX+IB - No Both Success
    +55.73 points times 0.5 / 1.0 (PAPER_CEILING) is +27.865."""
    write_cell(results, "pretrain/semi_idealized", 0, 200, scores([1, 0, 1, 0]))
    write_table(results)
    c = C._cmp(results, "semi_idealized/aux_ib", "semi_idealized/no_both", "success", paper=55.73)
    assert c["scaled"] == pytest.approx(0.27865)
    assert c["mde"] > 0 and c["scenes"] == 1


def test_a_single_seed_never_supports_a_claim():
    comps = [{"lo": 0.1, "hi": 0.3, "diff": 0.2, "mde": 0.05, "scaled": None, "seeds": 1}]
    claim = dict(C.CLAIMS[4], build=lambda r, s: comps if s == "semi_idealized" else [])
    row = C.check(None, claim)[0]
    assert row["verdict"] == "inconclusive" and row["why"].startswith("one seed so far")
    assert row["why"].endswith("it would read supported")
    comps.append({"a": "semi_idealized/aux_ib", "b": "semi_idealized/no_aux", "lo": 0.1, "hi": 0.3, "diff": 0.2,
                  "mde": 0.05, "scaled": None, "seeds": 1})
    comps[0]["seeds"] = 3
    row = C.check(None, claim)[0]  # one comparison on one seed beside one on three: the reason names the one
    assert row["verdict"] == "inconclusive" and row["why"].startswith(
        "one seed so far (AUX+IB (semi-idealized) − No AUX Loss (semi-idealized)), and one seed's interval")
    comps[1]["seeds"] = 3
    row = C.check(None, claim)[0]
    assert row["verdict"] == "supported" and "why" not in row and row["seeds"] == 3


def test_a_single_seed_is_said_beside_an_inconclusive_or_untestable_verdict_too():
    """Across 0 on one seed: inconclusive, with the one-seed reason (MDE 5 below the paper's scaled +20); with an
    MDE of 50 untestable, the MDE reason first and the one-seed one after it; on 3 seeds the MDE reason alone."""
    comps = [{"metric": "spl", "lo": -0.1, "hi": 0.1, "diff": 0.0, "mde": 0.05, "scaled": 0.2, "seeds": 1}]
    claim = dict(C.CLAIMS[4], build=lambda r, s: comps if s == "semi_idealized" else [])
    row = C.check(None, claim)[0]
    assert (row["verdict"], row["why"]) == ("inconclusive", "one seed so far, and one seed's interval leaves the "
                                                            "seed-to-seed spread out")
    comps[0]["mde"] = 0.5
    row = C.check(None, claim)[0]
    assert row["verdict"] == "untestable at this scale"
    assert row["why"] == ("spl: the paper's effect scaled to the kit, +20.0, is below the minimum detectable effect "
                          "50.0; also one seed so far, and one seed's interval leaves the seed-to-seed spread out")
    comps[0]["seeds"] = 3  # three seeds: [-10, +10] excludes the scaled +20, so the MDE no longer makes it untestable
    assert C.check(None, claim)[0]["verdict"] == "inconclusive"
    assert C.check(None, claim)[0]["why"] == ("spl: the interval's upper end, +10.0, falls short of the paper's effect "
                                              "scaled to the kit, +20.0 (an effect of the paper's size would have "
                                              "shown)")
    comps[0]["hi"] = 0.3  # ... and one that holds it stays untestable
    assert C.check(None, claim)[0]["why"] == ("spl: the paper's effect scaled to the kit, +20.0, is below the minimum "
                                              "detectable effect 50.0")


def test_an_untestable_verdict_gives_the_mde_reason_before_the_one_seed_one():
    """One seed: [-30, -10] would contradict the claim; the second comparison (+20 scaled, MDE 50, interval
    across 0) could not have seen the paper's effect, so the verdict is untestable and says that first."""
    comps = [{"metric": "success", "lo": -0.3, "hi": -0.1, "diff": -0.2, "mde": 0.05, "scaled": None, "seeds": 1,
              "slopes": {"semi_idealized/aux_ib": 0.2, "semi_idealized/no_both": -0.4}},  # both flat
             {"metric": "spl", "lo": -0.1, "hi": 0.1, "diff": 0.0, "mde": 0.5, "scaled": 0.2, "seeds": 1}]
    claim = dict(C.CLAIMS[4], build=lambda r, s: comps if s == "semi_idealized" else [])
    row = C.check(None, claim)[0]
    assert row["verdict"] == "untestable at this scale"
    assert row["why"] == ("spl: the paper's effect scaled to the kit, +20.0, is below the minimum detectable effect "
                          "50.0; also one seed so far, and one seed's interval leaves the seed-to-seed spread out; it "
                          "would read contradicted")


@pytest.mark.parametrize("sign,lo,hi,seeds,says", [
    (+1, -0.10, 0.05, 2, "success: the interval's upper end, +5.0, falls short of the paper's effect scaled to the "
                         "kit, +20.0 (an effect of the paper's size would have shown)"),
    (+1, -0.10, 0.25, 2, None),  # the interval reaches the paper's scaled effect: nothing ruled out
    (+1, -0.10, 0.05, 1, "one seed"),  # one seed's interval leaves the seed spread out: it rules nothing out
    (+1, 0.02, 0.05, 2, "beside"),  # above 0: it told the sign, so it is not the one that left the claim open
    (-1, -0.05, 0.10, 2, "success: the interval's lower end, -5.0, falls short of the paper's effect scaled to the "
                         "kit, -20.0 (an effect of the paper's size would have shown)")])
def test_an_inconclusive_verdict_says_when_its_interval_rules_out_the_papers_scaled_effect(sign, lo, hi, seeds, says):
    """Open at 0 but closed on the paper's side (scaled +20, or -20 for a claim of a negative effect): the verdict
    stays inconclusive and its reason says the paper's effect would have shown."""
    comps = [{"metric": "success", "lo": lo, "hi": hi, "diff": (lo + hi) / 2, "mde": 0.05, "scaled": 0.2 * sign,
              "seeds": seeds, "curve": True}]
    if says == "beside":  # an SPL comparison across 0 that reaches the paper's effect keeps the claim inconclusive
        comps.append({"metric": "spl", "lo": -0.1, "hi": 0.3, "diff": 0.1, "mde": 0.05, "scaled": 0.2, "seeds": 2,
                      "curve": True})
    claim = dict(C.CLAIMS[4], sign=sign, build=lambda r, s: comps if s == "semi_idealized" else [])
    row = C.check(None, claim)[0]
    assert row["verdict"] == "inconclusive"
    if says is None:
        assert "why" not in row
    elif says in ("one seed", "beside"):
        assert "falls short" not in row.get("why", "")
    else:
        assert row["why"] == says


def test_a_tables_interval_is_cut_at_the_metrics_range(tmp_path):
    """One seed, 4 episodes of which 3 succeed: mean 0.75, t interval 0.75 +- 3.182 * 0.25 = [-0.05, 1.55], shown
    as [0.0, 100.0]; SPL 0.9 in every episode has no spread and stays [90.0, 90.0]."""
    write_cell(tmp_path, "semi_idealized/aux_ib", 0, 200,
               {**scores([1, 1, 1, 0], [0.9] * 4), "distance_to_goal": [0.0, 0.0, 0.0, 0.4]})
    write_cell(tmp_path, "semi_idealized/no_both", 0, 200, scores([1, 1, 1, 0], [0.9] * 4))
    write_table(tmp_path)
    row = R.paper_table("table2", tmp_path).set_index("agent").loc["AUX+IB"]
    assert row["success (kit)"] == "75.0 [0.0, 100.0]" and row["spl (kit)"] == "90.0 [90.0, 90.0]"
    # distance 0.1 +- 3.182 * 0.2 / 2 = [-0.22, 0.42], cut at 0 below only
    assert row["distance_to_goal (kit)"] == "0.10 [0.00, 0.42]"


def test_the_odometry_claim_pairs_aux_ib_with_the_odometry_cells_against_the_papers_table_rows(results):
    """AUX+IB - the odometry baseline, seed with seed on the same episodes; the paper's differences are Table 2's
    rows (74.95 - 53.50 Success, 65.59 - 50.80 SPL) and Table 3's in the realistic setting."""
    write_cell(results, "semi_idealized/odometry", 0, 200, scores([1, 0, 0, 0]))
    write_cell(results, "semi_idealized/odometry", 1, 200, scores([0, 0, 0, 0]))
    write_table(results)
    claim = next(c for c in C.CLAIMS if "odometry baseline" in c["claim"])
    semi = next(s for s in C.check(results, claim) if s["setting"] == "semi_idealized")
    succ, spl = semi["comparisons"]
    assert (succ["a"], succ["b"], succ["metric"], spl["metric"]) == \
        ("semi_idealized/aux_ib", "semi_idealized/odometry", "success", "spl")
    assert succ["paper"] == pytest.approx(21.45) and spl["paper"] == pytest.approx(14.79)
    assert succ["diff"] == pytest.approx(5 / 8 - 1 / 8)  # seed 0: 2/4 - 1/4, seed 1: 3/4 - 0
    real = next(s for s in C.check(results, claim) if s["setting"] == "realistic")
    assert real["verdict"] == "missing"


def test_odometry_drift_is_the_distance_between_estimate_and_true_path_by_step(tmp_path):
    """trajectory.drift: per traced episode |estimate - agent| at each step (hand-computed 3-4-5 triangles), every
    seed's episodes; episodes without an estimate (not an odometry cell) are left out; plots.drift draws them."""
    from replicate.analysis import plots, trajectory

    for seed, shift in ((0, 1.0), (1, 2.0)):
        cell = tmp_path / "realistic" / "odometry" / f"seed{seed}"
        cell.mkdir(parents=True)
        eps = [{"agent": [[0, 0], [1, 0]], "estimate": [[0, 0], [1 + 3 * shift, 4 * shift]]}, {"agent": [[0, 0]]}]
        (cell / "trajectories.json.gz").write_bytes(gzip.compress(json.dumps({"frames": 1, "episodes": eps}).encode()))
    d = trajectory.drift(tmp_path, "realistic/odometry")
    assert [x.tolist() for x in d] == [[0.0, 5.0], [0.0, 10.0]]
    with pytest.raises(R.Missing, match="missing trajectories with .estimate."):
        trajectory.drift(tmp_path, "semi_idealized/odometry")
    png, pdf = plots.drift([("realistic", d)], tmp_path / "drift")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and pdf.is_file()



def test_drift_table_of_a_belief_by_step_and_its_step_lengths(tmp_path):
    """Seed 0: the agent goes 1 m, is blocked, goes 1 m; it believes 0.5 m, then stays (one point fewer than the
    path). Seed 1: one step, one belief. By hand: drift [0, 0.5, 0.5] and [0]; at step 1 only seed 0's 0.5; at the
    last step 0.5 and 0 (median 0.25, 90th percentile 0.45); where it moved the true step is 1 m and the belief's
    0.5; where it did not move the belief's step is 0."""
    from replicate.analysis import trajectory

    for seed, eps in ((0, [{"agent": [[0, 0], [1, 0], [1, 0], [2, 0]], "believed": [[0, 0], [0.5, 0], [0.5, 0]]}]),
                      (1, [{"agent": [[0, 0], [0, 1]], "believed": [[0, 0]]}])):
        cell = tmp_path / "realistic" / "aux_ib" / f"seed{seed}"
        cell.mkdir(parents=True)
        (cell / "trajectories.json.gz").write_bytes(gzip.compress(json.dumps({"frames": 1, "episodes": eps}).encode()))
    (row,) = trajectory.drift_table(tmp_path, ["realistic/aux_ib"], at=(1, 5)).to_dict("records")
    assert row["agent"] == "AUX+IB (realistic)" and row["episodes"] == 2
    assert (row["step 1: median"], row["step 1: 90 %"]) == (0.5, 0.5) and np.isnan(row["step 5: median"])
    assert (row["last step: median"], row["last step: 90 %"]) == (0.25, 0.45)
    assert (row["true step where it moved (m)"], row["estimate's step there (m)"],
            row["estimate's step where it did not move (m)"]) == (1.0, 0.5, 0.0)


def test_action_table_counts_blocked_moves_and_what_follows_them(tmp_path):
    """Seed 0: forward 0.25 m free, forward blocked in place, forward blocked after 0.1 m, a turn, forward blocked
    after 0.05 m. Seed 1: a turn that hit (noisy turns translate), a free forward, STOP. By hand over the 8 steps:
    5 forward (62.5 %), 2 turns (25 %); 3 of 5 forwards blocked (60 %), 1 of 2 turns (50 %); of the 2 blocked
    forwards with a next step, 1 is followed by a forward (50 %); free forwards 0.25 m, blocked (0 + 0.1 + 0.05) / 3;
    longest blocked runs 2 and 0, median 1."""
    from replicate.analysis import trajectory

    for seed, ep in ((0, {"agent": [[0, 0], [.25, 0], [.25, 0], [.35, 0], [.35, 0], [.4, 0]],
                          "actions": [1, 1, 1, 2, 1], "collided": [False, True, True, False, True]}),
                     (1, {"agent": [[0, 0], [.02, 0], [.27, 0], [.27, 0]], "actions": [3, 1, 0],
                          "collided": [True, False, False]})):
        cell = tmp_path / "realistic" / "aux_ib" / f"seed{seed}"
        cell.mkdir(parents=True)
        (cell / "trajectories.json.gz").write_bytes(gzip.compress(json.dumps({"frames": 1, "episodes": [ep]}).encode()))
    (row,) = trajectory.action_table(tmp_path, ["realistic/aux_ib"]).to_dict("records")
    assert (row["episodes"], row["steps"], row["forward %"], row["turn %"]) == (2, 8, 62.5, 25.0)
    assert (row["forward blocked %"], row["turn blocked %"], row["forward again after a blocked forward %"]) == \
        (60.0, 50.0, 50.0)
    assert (row["free forward (m)"], row["blocked forward (m)"], row["longest blocked run: median"]) == \
        (0.25, 0.05, 1.0)
    with pytest.raises(R.Missing, match="actions"):
        trajectory.action_table(tmp_path, ["realistic/no_both"])


def test_an_open_comparison_gets_its_slope_along_the_curve_and_the_budget_it_heads_for(tmp_path):
    """A - B on 4 shared episodes at 100k, 200k, 300k frames (B never succeeds). Per seed A's Success is
    (0, .25, .5), (0, 0, .5), (0, .25, .25): slopes .25, .25, .125 per 100k frames, mean .2083, t interval
    .2083 ± 4.303 x .0722 / sqrt(3) = [.029, .388]. The seed-mean points (0, .1667, .4167) give the line
    -.2222 + .2083 x (frames / 100k), which reaches .6 at 3.947 (394,667 frames, 1.32x the 300k budget)."""
    wins = {0: [0, 1, 2], 1: [0, 0, 2], 2: [0, 1, 1]}  # episodes A solves at each frame count, per seed
    for s, n in wins.items():
        for f, k in zip((100_000, 200_000, 300_000), n):
            write_cell(tmp_path, "realistic/aux_ib", s, f, scores([1] * k + [0] * (4 - k)), final=f == 300_000)
            write_cell(tmp_path, "realistic/no_both", s, f, scores([0] * 4), final=f == 300_000)
    write_table(tmp_path)
    t = C.trend(tmp_path, "realistic/aux_ib", "realistic/no_both", "success", 0.6)
    assert t["slope"] == pytest.approx(0.25 * 5 / 6) and t["seeds"] == 3 and t["frames"] == 300_000
    assert (t["lo"], t["hi"]) == (pytest.approx(0.02901, abs=1e-4), pytest.approx(0.38766, abs=1e-4))
    assert t["reach"] == pytest.approx(394_667, abs=1)
    assert C.trend(tmp_path, "realistic/aux_ib", "realistic/no_both", "success", -0.6)["reach"] is None  # away
    text = C.trend_text(t)
    assert "+20.8 [+2.9, +38.8] per 100k frames over 3 seeds" in text and "0.39M frames (1.3x this budget)" in text
    past = C.trend(tmp_path, "realistic/aux_ib", "realistic/no_both", "success", 0.3)  # the line is at .40 by 300k
    assert past["reach"] == 300_000 and C.trend_text(past).endswith(
        "; the straight line is past the minimum detectable effect by this budget")
    # the claim: open at the end (one val scene, 3 seeds), so each end comparison carries its trend
    real = C.check(tmp_path, C.CLAIMS[0])[1]
    assert real["verdict"] == "inconclusive"
    for k in real["comparisons"]:  # heading for its own MDE: (mde + .2222) / .2083 x 100k frames
        assert k["trend"]["reach"] == pytest.approx((k["mde"] + 2 / 9) / (5 / 24) * 1e5, rel=1e-6)
    assert "along the curve: +20.8" in C.markdown([{"claim": "c", "paper": "p", "note": "", "settings": [real]}])


def test_the_ib_claim_shows_aux_ibs_kl_early_and_over_the_last_half(tmp_path):
    """KL per element logged as k (seed 0) and 2k (seed 1) at update k = 1..20 of 10 frames each: 5-15 % of the
    budget is frames (10, 30], updates 2-3, mean 2.5 and 5.0; the last half (100, 200] updates 11-20, 15.5 and 31.0;
    the report gives the mean over the seeds."""
    for seed, scale in ((0, 1.0), (1, 2.0)):
        log = [{"frames": 10 * k, "information": scale * k} for k in range(1, 21)]
        write_cell(tmp_path, "semi_idealized/aux_ib", seed, 200, scores([1, 1, 0, 0]), log=log)
        write_cell(tmp_path, "semi_idealized/no_info_bot", seed, 200, scores([1, 0, 0, 0]), log=log)
    write_table(tmp_path)
    claim = next(c for c in C.CLAIMS if c["claim"].startswith("The information bottleneck"))
    semi = C.check(tmp_path, claim)[0]
    assert semi["kl"] == {"aux_ib": {"at 5-15 % of training": pytest.approx(3.75),
                                     "over the last half of training": pytest.approx(23.25)}}
    text = C.markdown([{**claim, "settings": [semi]}])
    assert "  - KL per element at 5-15 % of training: AUX+IB (semi-idealized) 3.75; over the last half of training: " \
           "AUX+IB (semi-idealized) 23.2\n" in text
    assert semi["verdict"] == "inconclusive" and "why" not in semi  # +25 [-55, +105]: open, and left open
    for seed in (0, 1):  # the same runs with the channel shut: KL 1e-5 k, 2.5e-5 at 5-15 % (below KL_SHUT = 1e-3)
        log = [{"frames": 10 * k, "information": 1e-5 * k} for k in range(1, 21)]
        write_cell(tmp_path, "semi_idealized/aux_ib", seed, 200, scores([1, 1, 0, 0]), log=log)
    semi = C.check(tmp_path, claim)[0]
    assert semi["verdict"] == "untestable at this scale"
    assert semi["why"].startswith("the bottleneck's channel is shut: AUX+IB (semi-idealized)'s KL per element is "
                                  "2.5e-05 at 5-15 % of training, below 0.001, so there is no privileged information")
    for seed in (0, 1):  # still shut, and now AUX+IB solves all 4 where No Info Bot solves none: +100 [+100, +100]
        log = [{"frames": 10 * k, "information": 1e-5 * k} for k in range(1, 21)]
        write_cell(tmp_path, "semi_idealized/aux_ib", seed, 200, scores([1, 1, 1, 1]), log=log)
        write_cell(tmp_path, "semi_idealized/no_info_bot", seed, 200, scores([0, 0, 0, 0]), log=log)
    write_table(tmp_path)
    semi = C.check(tmp_path, claim)[0]
    assert semi["verdict"] == "supported" and semi["shut"]
    assert semi["why"].endswith("; the gap is measured, but not the paper's mechanism, privileged information "
                                "through the bottleneck")
    said = C.summary([{**claim, "settings": [semi]}])
    assert ("semi-idealized (2 seeds) supported (the gap only: its bottleneck's channel shut, so not the paper's "
            "mechanism).") in said and "A verdict on 2 seeds rests on an interval that covers" in said
    assert ("that its interval holds 0 while its channel is shut (the KL per element under 0.001 early in training: no "
            "privileged information passes it; a gap whose interval excludes 0 keeps its verdict, marked \"the gap "
            "only\")") in said  # the summary's definition of "untestable" says which shut-channel verdicts it covers


def test_success_ratio_is_aux_ib_over_no_both_on_shared_seeds_beside_the_papers(results):
    """The fixture: AUX+IB succeeds in 5 of 8 seed-episodes, No Both in 1 of 8: 5.00; the paper 67.20 / 11.47."""
    write_cell(results, "pretrain/semi_idealized", 0, 200, scores([1, 1, 1, 0]))
    write_cell(results, "semi_idealized/aux_ib", 2, 200, scores([0, 0, 0, 0]))  # No Both has no seed 2: left out
    write_table(results)
    (row,) = C.success_ratio(results).to_dict("records")
    assert row == {"setting": "semi_idealized", "seeds": 2, "GPS+Compass success": "75.0", "AUX+IB success": "62.5",
                   "No Both success": "12.5", "AUX+IB / No Both (kit)": "5.00", "AUX+IB / No Both (paper)": "5.86",
                   "slopes, second half: AUX+IB / No Both": "", "the lines reach the paper's ratio at": ""}


def test_the_ratio_trend_fits_the_curves_second_half_and_finds_where_the_lines_reach_a_ratio(tmp_path, monkeypatch):
    """One seed, 4 episodes, evals at 100k-400k frames; the second half is 200k-400k (100k is left out: there No
    Both solves all 4). Semi-idealized: AUX+IB solves 1, 2, 3, No Both 1, 1, 1: lines -.25 + .25 x and .25 (x in
    100k frames), ratio 3 at 400k; they give a ratio r where -.25 + .25 x = .25 r, at x = r + 1: 600k for r = 5, and
    (67.20 / 11.47 + 1) x 100k for the paper's; r = 2 is passed already (400k). Realistic: both solve 1, 2, 3 (slopes
    .25 / .25, 1.00x), the ratio stays 1 and never reaches the paper's 5.90."""
    for setting, a, b in (("semi_idealized", [1, 2, 3], [1, 1, 1]), ("realistic", [1, 2, 3], [1, 2, 3])):
        for f, ka, kb in zip((100_000, 200_000, 300_000, 400_000), [0, *a], [4, *b]):
            write_cell(tmp_path, f"{setting}/aux_ib", 0, f, scores([1] * ka + [0] * (4 - ka)), final=f == 400_000)
            write_cell(tmp_path, f"{setting}/no_both", 0, f, scores([1] * kb + [0] * (4 - kb)), final=f == 400_000)
    write_table(tmp_path)
    t = C.ratio_trend(tmp_path, "semi_idealized", 5.0)
    assert (t["aux_ib"], t["no_both"], t["slopes"]) == (pytest.approx(0.25), pytest.approx(0.0, abs=1e-12), None)
    assert t["reach"] == pytest.approx(600_000) and t["frames"] == (200_000, 400_000) and t["episodes"] == 4
    assert C.ratio_trend(tmp_path, "semi_idealized", 2.0)["reach"] == 400_000
    assert C.ratio_trend(tmp_path, "realistic", 5.9)["reach"] is None
    semi, real = C.success_ratio(tmp_path).to_dict("records")
    assert semi["AUX+IB / No Both (kit)"] == "3.00" and semi["slopes, second half: AUX+IB / No Both"] == \
        "+25.0 / +0.0 per 100k frames"
    assert semi["the lines reach the paper's ratio at"] == f"{(67.20 / 11.47 + 1) * 1e5:,.0f} frames"
    assert real["slopes, second half: AUX+IB / No Both"] == "+25.0 / +25.0 per 100k frames (1.00x)"
    assert real["the lines reach the paper's ratio at"] == "not along them"
    trend = C.ratio_trend
    monkeypatch.setattr(C, "ratio_trend", lambda r, s, target: trend(r, s, 2.0))  # a ratio passed at the last eval
    assert C.success_ratio(tmp_path).to_dict("records")[0]["the lines reach the paper's ratio at"] == \
        "400,000 frames (past it there)"


def test_failure_modes_split_the_failures_by_how_they_ended(tmp_path):
    """4 episodes a seed at a step limit of 10: seed 0 succeeds once, runs to the limit once (10 steps) and stops
    short twice; seed 1 succeeds twice and stops short twice. By hand over the 8 seed-episodes: Success 3/8, at
    the limit 1/8, stopped short 4/8; the failures' distances 2, 1, 3, 0.5, 4 have median 2; collisions 12 of 44
    steps; mean steps 44/8."""
    for seed, succ, steps, coll, dist in ((0, [1, 0, 0, 0], [5, 10, 3, 4], [0, 6, 1, 1], [0.1, 2, 1, 3]),
                                          (1, [1, 1, 0, 0], [6, 7, 5, 4], [0, 2, 2, 0], [0.1, 0.2, 0.5, 4])):
        write_cell(tmp_path, "realistic/aux_ib", seed, 200,
                   {**scores(succ), "steps": steps, "collisions": coll, "distance_to_goal": dist})
        (tmp_path / "realistic/aux_ib" / f"seed{seed}" / "config.yaml").write_text("task: {max_episode_steps: 10}\n")
    write_cell(tmp_path, "pretrain/realistic", 0, 200,
               {**scores([1, 1, 1, 1]), "steps": [2] * 4, "collisions": [0] * 4, "distance_to_goal": [0.1] * 4})
    (tmp_path / "pretrain/realistic/seed0/config.yaml").write_text("task: {max_episode_steps: 10}\n")
    write_table(tmp_path)
    top, row = R.failure_modes(tmp_path).to_dict("records")
    assert top["agent"] == "GPS+Compass agent (true sensor)" and top["setting"] == "realistic"
    assert np.isnan(top["failures' median distance left (m)"])  # it never failed
    assert row == {"setting": "realistic", "agent": "AUX+IB", "seeds": 2, "episodes": 8, "success": 37.5,
                   "reached the step limit": 12.5, "stopped short": 50.0, "failures' median distance left (m)": 2.0,
                   "steps that collided": round(100 * 12 / 44, 1), "mean steps": 5.5}


@pytest.mark.parametrize("slopes,expected", [({"semi_idealized/aux_ib": 0.4, "semi_idealized/no_both": 0.9},
                                               "contradicted"),
                                              ({"semi_idealized/aux_ib": 0.4, "semi_idealized/no_both": 1.8},
                                               "reversed at this budget, still learning"),
                                              ({"semi_idealized/aux_ib": None, "semi_idealized/no_both": 0.2},
                                               "reversed at this budget, still learning")])
def test_contradicted_only_where_both_agents_are_flat_at_the_budget(slopes, expected):
    """docs/grid.md §6: an interval against the paper's sign contradicts it only when both agents' val Success rises
    under 1 point per 100k frames over their last 4 snapshots; otherwise it is reversed at this budget."""
    comps = [{"a": "semi_idealized/aux_ib", "b": "semi_idealized/no_both", "metric": "success", "lo": -0.08,
              "hi": -0.02, "diff": -0.05, "mde": 0.03, "scaled": 0.30, "seeds": 5, "slopes": slopes}]
    claim = dict(C.CLAIMS[0], build=lambda r, s: comps if s == "semi_idealized" else [])
    row = C.check(None, claim)[0]
    assert row["verdict"] == expected
    assert row["size"] == "at -17 % of the paper's scaled effect (the paper's size excluded)"  # -5 / +30
    if expected != "contradicted":
        assert row["why"].startswith("not flat: ") and row["why"].endswith("(flat: under 1)")
        assert ("No Both (semi-idealized) +1.8 points of val Success per 100k frames over its last 4 snapshots"
                in row["why"]) != ("AUX+IB (semi-idealized) has fewer than 4 snapshots to tell" in row["why"])


def test_a_supported_verdict_says_its_size_and_the_summary_says_every_verdict():
    """+12.4 [+5.6, +19.3] against the paper's scaled +50: supported at 25 %, the paper's size excluded; [+5, +60]
    would hold it. The summary names every claim and defines the minimum detectable effect."""
    comps = [{"a": "semi_idealized/aux_ib", "b": "semi_idealized/no_both", "metric": "success", "lo": 0.056,
              "hi": 0.193, "diff": 0.124, "mde": 0.093, "scaled": 0.50, "seeds": 5, "slopes": {}}]
    claim = dict(C.CLAIMS[0], build=lambda r, s: comps if s == "semi_idealized" else [])
    row = C.check(None, claim)[0]
    assert (row["verdict"], row["size"]) == ("supported", "at 25 % of the paper's scaled effect (the paper's size "
                                                          "excluded)")
    comps[0]["hi"] = 0.60
    assert C.check(None, claim)[0]["size"].endswith("(the paper's size within the interval)")
    checked = [{"short": c["short"], "settings": [dict(row, setting="semi_idealized")]} for c in C.CLAIMS]
    text = C.summary(checked)
    assert "AUX+IB beats No Both: semi-idealized (5 seeds) supported, at 25 %" in text  # each by its short name
    assert text.count("semi-idealized (5 seeds) supported, at 25 %") == len(C.CLAIMS)
    assert "minimum detectable effect (" in text and "\n" not in text  # defined where first used; one paragraph
    assert "on 2 seeds rests on" not in text  # the caveat of docs/grid.md §4 only where 2 seeds carry a verdict
    two = C.summary([{**checked[0], "settings": [dict(checked[0]["settings"][0], seeds=2)]}])
    assert "(2 seeds) supported, at 25 %" in two and "3 or more seeds bring it within 93-97 %" in two


def test_late_slope_is_the_seed_mean_success_slope_over_the_last_four_snapshots(tmp_path):
    """Two seeds at 100k-500k frames, the first frame count left out (the last four count): means 25, 50, 50, 75 %
    give a slope of 75 / 5 = 15 points per 100k frames (least squares on x = 2..5); fewer than 4 frame counts: None."""
    pattern = {200_000: ([1, 0, 0, 0], [0, 1, 0, 0]), 300_000: ([1, 1, 0, 0], [1, 0, 1, 0]),
               400_000: ([1, 1, 0, 0], [0, 0, 1, 1]), 500_000: ([1, 1, 1, 0], [1, 1, 0, 1]),
               100_000: ([0, 0, 0, 0], [0, 0, 0, 0])}
    for frames, (s0, s1) in pattern.items():
        write_cell(tmp_path, "semi_idealized/aux_ib", 0, frames, scores(s0), final=frames == 500_000)
        write_cell(tmp_path, "semi_idealized/aux_ib", 1, frames, scores(s1), final=frames == 500_000)
    write_cell(tmp_path, "semi_idealized/no_both", 0, 500_000, scores([0, 0, 0, 0]))
    write_table(tmp_path)
    assert C.late_slope(tmp_path, "semi_idealized/aux_ib") == pytest.approx(15.0)
    assert C.late_slope(tmp_path, "semi_idealized/no_both") is None


def test_the_gradient_figure_draws_the_logged_groups_and_says_when_no_cell_logged_them(tmp_path):
    """docs/agent.md §14: a cell whose log has the loss groups' norms gets a column; cells without them (trained
    before the kit logged them) are left out, and with none the figure is one Missing line."""
    from replicate.analysis import plots

    log = [{"update": u, "frames": 16 * u, "clip_coef": 0.5,
            **({"grad_ppo": 0.1, "grad_aux": 2.0, "grad_kl": 0.01, "share_lstm_ppo": 0.1, "share_lstm_aux": 0.8,
                "share_lstm_kl": 0.1} if u % 2 == 0 else {})} for u in range(1, 21)]
    write_cell(tmp_path, "semi_idealized/aux_ib", 0, 320, scores([1, 0, 0, 0]), log=log)
    write_cell(tmp_path, "semi_idealized/no_both", 0, 320, scores([0, 0, 0, 0]), log=[{"update": 1, "frames": 16}])
    write_table(tmp_path)
    assert R.log_curve(tmp_path, "semi_idealized/aux_ib", "grad_aux", window=5)["mean"].tolist() == [2.0] * 6
    png, pdf = plots.gradients(tmp_path, ["semi_idealized/aux_ib", "semi_idealized/no_both"], tmp_path / "g")
    assert png.is_file() and pdf.is_file()
    with pytest.raises(R.Missing, match="no gradient log in semi_idealized/no_both"):
        plots.gradients(tmp_path, ["semi_idealized/no_both"], tmp_path / "h")


def test_the_report_refuses_to_pair_cells_that_ran_different_code(results):
    """docs/grid.md §3: two cells whose meta.json code_hash differ are not paired (the claim reads missing, naming
    them); cells of one hash, or without one (made before the kit recorded it), are."""
    def meta(experiment, seed, h):
        (results / experiment / f"seed{seed}" / "meta.json").write_text(json.dumps({"code_hash": h}))

    a, b = "semi_idealized/aux_ib", "semi_idealized/no_both"
    assert R.paired_matrix(results, a, b, "success")[0].shape == (2, 4)  # no hashes: paired
    for e in (a, b):
        for s in (0, 1):
            meta(e, s, "1" * 64)
    assert R.paired_matrix(results, a, b, "success")[0].shape == (2, 4)  # one hash: paired
    meta(b, 1, "2" * 64)
    with pytest.raises(R.Missing, match=r"cells that ran different code are not paired \(1111111111: .*; "
                                         r"2222222222: semi_idealized/no_both/seed1\)"):
        R.paired_matrix(results, a, b, "success")


def test_belief_at_blocked_moves_by_hand():
    """A corridor 5 cells (0.25 m) wide on a 0.05 m grid: cells' clearance is 0.05-0.15 m; a room of 20 x 20 cells
    beside it has 0.5 m at its centre. Two blocked forward moves: one believed in the room's centre (calls it free),
    one believed off the map; one free forward move believed in the corridor. Shares 50 % and 50 %, 0 % on free
    moves."""
    from replicate.analysis import trajectory as T
    from replicate.sim.navgrid import NavGrid

    mask = np.zeros((30, 50), bool)
    mask[10:15, 0:25] = True  # corridor: rows 10-14
    mask[5:25, 25:45] = True  # room: rows 5-24, cols 25-44
    grid = NavGrid.from_mask(mask, cell=0.05)
    c = T.clearance(grid)
    assert c[12, 5] == pytest.approx(0.15) and c[15, 35] == pytest.approx(0.5)
    centre_room, corridor, off = [35 * 0.05 + 0.025, 15 * 0.05 + 0.025], [0.275, 0.625], [2.45, 1.45]
    ep = {"scene_id": "s", "actions": [1, 1, 1], "collided": [True, True, False],
          "agent": [corridor, corridor, corridor, corridor], "believed": [centre_room, off, corridor]}
    got = T.belief_at_blocked([ep], lambda sid: grid, 0.25)
    assert got["blocked"] == 2 and got["belief calls it free %"] == 50.0
    assert got["belief off the navigable map %"] == 50.0 and got["the same on free forward moves %"] == 0.0
    assert got["true clearance: median (m)"] == pytest.approx(0.15)
