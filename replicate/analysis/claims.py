"""The paper's claims, each checked on a grid's results (docs/grid.md §6): a claim is one or more paired
comparisons A - B on the same val episodes, and its verdict follows from their 95 % intervals:

  supported      every comparison has the paper's sign and its interval excludes 0;
  contradicted   some comparison's interval excludes 0 with the opposite sign, and both of its agents are flat at
                 the budget (the slope of val Success over their last 4 snapshots is under 1 point per 100k frames,
                 `learning.FLAT_SLOPE`; the odometry baseline has no curve: its AUX+IB is the agent read);
  reversed at this budget, still learning
                 the same interval, but one of its agents is still learning;
  inconclusive   otherwise (an interval includes 0, or a comparison has a single seed);
  untestable at this scale
                 inconclusive, and some comparison's minimum detectable effect is larger than the paper's
                 difference scaled to the kit's GPS+Compass ceiling (`scaled`), with an interval that holds both 0 and
                 that effect: the grid could not have seen it; an interval that excludes the paper's scaled effect
                 says so instead, whatever the MDE (an end-of-budget comparison left open carries its trend along the
                 val curve: the slope per 100k frames and the budget at which a straight line reaches its minimum
                 detectable effect); or inconclusive, for a claim about the bottleneck, whose channel is shut (KL_SHUT)
  premise not met
                 the SoftSPL claim, where AUX+IB's Success gap over No Both does not have the paper's sign
  missing        the runs are not in the results folder (the message says which and how to make them).

Where the paper gives a number, each verdict carries its size (`size`): the claim's first comparison as a share of
the paper's scaled effect, and whether its interval excludes that effect (docs/grid.md §6).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # annotations only: pandas is imported where a table is made
    import pandas as pd

import numpy as np

from replicate.analysis import results as R
from replicate.analysis.learning import FLAT_SLOPE, FLAT_WINDOW, slope_per_100k
from replicate.analysis.paper_numbers import TABLE1, TABLE2, TABLE3

SETTINGS = ("semi_idealized", "realistic")


def _shared(results, a, b, metric, ev) -> tuple[list, list, list]:
    """(frame counts both were evaluated at, the seeds both were evaluated at every one of them, the episodes common
    to all: the snapshots' episodes)."""
    frames = sorted(set(ev[ev["experiment"] == a]["frames"]) & set(ev[ev["experiment"] == b]["frames"]))
    if not frames:
        raise R.Missing(f"missing runs: {a}, {b} ({R.GRID_HINT})")
    rows = ev[ev["experiment"].isin([a, b]) & ev["frames"].isin(frames)]
    per = rows.groupby(["experiment", "seed"])["frames"].nunique()
    seeds = sorted(set.intersection(*[set(per[e][per[e] == len(frames)].index) for e in (a, b)]))
    keys = None
    for f in frames:
        for e in (a, b):
            k = set(R.episode_matrix(results, e, metric, ev, f)[2])
            keys = k if keys is None else keys & k
    if not seeds or not keys:
        raise R.Missing(f"missing runs: {a}, {b} share no seed evaluated at every frame count ({R.GRID_HINT})")
    return frames, seeds, sorted(keys)


def _curve(results, a, b, metric) -> tuple[list, list, list]:
    """(frame counts both were evaluated at, [seeds x episodes] of A - B at each, episode keys) on `_shared`'s seeds
    and episodes."""
    ev = R.load_evals(results)
    frames, seeds, keys = _shared(results, a, b, metric, ev)
    return frames, [R.paired_matrix(results, a, b, metric, f, ev, seeds, keys)[0] for f in frames], keys


def _curve_diff(results, a, b, metric) -> tuple[np.ndarray, list]:
    """A - B averaged over every frame count both were evaluated at, on the seeds and episodes common to all of them
    (the snapshots' episodes), so each point of the curve weighs the same: ([seeds x episodes], episode keys). An
    episode's differences at all frame counts stay one column, so the interval resamples them jointly."""
    _, per_frames, keys = _curve(results, a, b, metric)
    return np.mean(per_frames, axis=0), keys


PER = 100_000  # a trend's unit: percentage points of the metric per 100k frames


def trend(results, a, b, metric, target: float) -> dict | None:
    """How A - B moves along the val curve, for a comparison the end of the budget left open: the least-squares
    slope over the frame counts (on the curve's shared seeds and episodes) per 100k frames, with a t interval over
    the seeds' own slopes, and where the straight line through the seed-mean points reaches `target` (the
    comparison's minimum detectable effect, in the paper's direction): None below 3 frame counts or 2 seeds."""

    frames, per_frames, _ = _curve(results, a, b, metric)
    if len(frames) < 3 or per_frames[0].shape[0] < 2:
        return None
    x = np.asarray(frames, float) / PER
    y = np.stack([d.mean(axis=1) for d in per_frames], axis=1)  # seeds x frame counts
    slopes = np.array([np.polyfit(x, row, 1)[0] for row in y])
    over = R.interval(slopes[:, None])  # one slope per seed: the kit's interval is a t interval over the seeds
    slope, icept = np.polyfit(x, y.mean(axis=0), 1)
    reach = (target - icept) / slope * PER if slope * target > 0 else None  # the line heads for the target
    return {"slope": float(slope), "lo": float(over["lo"]), "hi": float(over["hi"]),
            "frames": frames[-1], "reach": None if reach is None else float(max(reach, frames[-1])),
            "seeds": len(slopes)}


def ceiling(results, setting: str, metric: str) -> float | None:
    """The kit's GPS+Compass agent (the setting's pretraining, evaluated with its sensor) on `metric`, or None."""
    ev = R.load_evals(results)
    row = ev[(ev["experiment"] == f"pretrain/{setting}") & ev["final"] & (ev["seed"] == 0)]
    return float(row[metric].iloc[0]) if len(row) and metric in row else None


HEADLINE = {"semi_idealized": (TABLE1, "no_both"), "realistic": (TABLE3, "baseline")}  # the paper's AUX+IB vs No
# Both: its table and No Both's row name there, per setting


def ratio_trend(results, setting: str, target: float) -> dict | None:
    """Where AUX+IB / No Both val Success heads: each agent's least-squares slope (per 100k frames) over the curve's
    second half (the frame counts from half the last one both were evaluated at; at least 3), on `_shared`'s seeds
    and episodes; the ratio of the slopes (where the ratio of the two straight lines tends); and the frames at which
    the lines give `target` (the last frame count when they are past it there; None when they never give it: the
    ratio stays below it along them). None without 3 such frame counts."""
    a, b = f"{setting}/aux_ib", f"{setting}/no_both"
    ev = R.load_evals(results)
    frames, seeds, keys = _shared(results, a, b, "success", ev)
    late = [f for f in frames if f >= frames[-1] / 2]
    if len(late) < 3:
        return None

    def level(e, f):  # the mean Success over the shared seeds and episodes at f frames
        m, s, k = R.episode_matrix(results, e, "success", ev, f)
        return float(m[[s.index(x) for x in seeds]][:, [k.index(x) for x in keys]].mean())
    x = np.asarray(late, float) / PER
    sa, ia = np.polyfit(x, [level(a, f) for f in late], 1)
    sb, ib = np.polyfit(x, [level(b, f) for f in late], 1)
    gain = sa - target * sb  # ia + sa x = target (ib + sb x) where the lines meet the target ratio
    at = (target * ib - ia) / gain if gain else None
    if ib + sb * x[-1] > 0 and ia + sa * x[-1] >= target * (ib + sb * x[-1]):
        reach = float(late[-1])
    else:  # below the target now: the lines reach it later only if AUX+IB's line gains on target x No Both's
        reach = float(at * PER) if gain > 0 and at is not None and ib + sb * at > 0 else None
    slopes = float(sa / sb) if sb > 1e-9 else None  # a flat (or falling) No Both: no ratio of slopes
    return {"aux_ib": float(sa), "no_both": float(sb), "slopes": slopes, "reach": reach,
            "frames": (late[0], late[-1]), "seeds": len(seeds), "episodes": len(keys)}


def success_ratio(results) -> pd.DataFrame:
    """Per setting: the kit's GPS+Compass ceiling (val Success), AUX+IB's and No Both's final val Success on the
    seeds both finished, and AUX+IB / No Both beside the paper's (Table 1 semi-idealized, Table 3 realistic): how
    near the mini comes to the paper's separation. A ratio of two means, without an interval; the difference with
    its interval is the headline claim's. Then where the ratio heads (`ratio_trend`): both agents' Success slopes
    over the curve's second half, their ratio, and the frames at which the straight lines reach the paper's
    ratio."""
    import pandas as pd

    rows = []
    for s, (table, base) in HEADLINE.items():
        try:
            a, seeds_a, _ = R.episode_matrix(results, f"{s}/aux_ib", "success")
            b, seeds_b, _ = R.episode_matrix(results, f"{s}/no_both", "success")
        except R.Missing:
            continue
        seeds = sorted(set(seeds_a) & set(seeds_b))
        if not seeds:
            continue
        ma = float(np.mean([a[seeds_a.index(k)] for k in seeds]))
        mb = float(np.mean([b[seeds_b.index(k)] for k in seeds]))
        top = ceiling(results, s, "success")
        paper = table["aux_ib"]["success"] / table[base]["success"]
        try:
            t = ratio_trend(results, s, paper)
        except R.Missing:
            t = None
        rows.append({"setting": s, "seeds": len(seeds),
                     "GPS+Compass success": "" if top is None else f"{100 * top:.1f}",
                     "AUX+IB success": f"{100 * ma:.1f}", "No Both success": f"{100 * mb:.1f}",
                     "AUX+IB / No Both (kit)": f"{ma / mb:.2f}" if mb else "n/a",
                     "AUX+IB / No Both (paper)": f"{paper:.2f}",
                     "slopes, second half: AUX+IB / No Both": "" if t is None else
                     f"{100 * t['aux_ib']:+.1f} / {100 * t['no_both']:+.1f} per 100k frames"
                     + ("" if t["slopes"] is None else f" ({t['slopes']:.2f}x)"),
                     "the lines reach the paper's ratio at": "" if t is None else "not along them"
                     if t["reach"] is None else f"{t['reach']:,.0f} frames"
                     + (" (past it there)" if t["reach"] == t["frames"][1] else "")})
    if not rows:
        raise R.Missing(f"missing runs: */aux_ib, */no_both ({R.GRID_HINT})")
    return pd.DataFrame(rows)


PAPER_CEILING = 1.0  # the paper gives no number for its GPS+Compass agent ("nearly perfectly", Sec. 1): docs/grid.md §6


def late_slope(results, experiment: str) -> float | None:
    """Val Success (points) per 100k frames over the experiment's last FLAT_WINDOW evaluated frame counts, on the
    seeds and episodes all of them share (the curve episodes), seed means: under FLAT_SLOPE it is flat at its budget.
    None with fewer frame counts."""
    ev = R.load_evals(results)
    frames = sorted(set(ev[ev["experiment"] == experiment]["frames"]))[-FLAT_WINDOW:]
    if len(frames) < FLAT_WINDOW:
        return None
    at = [R.episode_matrix(results, experiment, "success", ev, f) for f in frames]
    seeds = set.intersection(*(set(s) for _, s, _ in at))
    keys = set.intersection(*(set(k) for _, _, k in at))
    if not seeds or not keys:  # no seed or episode every one of them has: no curve to tell
        return None
    means = [100 * m[[s.index(x) for x in sorted(seeds)]][:, [k.index(x) for x in sorted(keys)]].mean()
             for m, s, k in at]
    return slope_per_100k(frames, means)


def _cmp(results, a, b, metric, paper=None, frames=None) -> dict:
    if frames == "curve":
        diff, keys = _curve_diff(results, a, b, metric)
        est = R.interval(diff, R.scenes_of(keys))
    else:  # the end of the budget: results.paired, the one paired comparison of two cells' final evals
        est = {**(p := R.paired(results, a, b, metric)), "mean": p["diff"], "seeds": len(p["seeds"])}
    top = ceiling(results, a.partition("/")[0], metric) if paper is not None else None
    return {"a": a, "b": b, "metric": metric, "diff": est["mean"], "lo": est["lo"], "hi": est["hi"],
            "seeds": est["seeds"], "scenes": est["scenes"], "mde": est["mde"], "paper": paper,
            "scaled": None if top is None else paper / 100 * top / PAPER_CEILING, "curve": frames == "curve",
            "slopes": {e: late_slope(results, e) for e in (a, b) if not e.endswith("/odometry")}}


def verdict(comparisons: list[dict], sign: int = +1) -> str:
    """supported / contradicted / inconclusive from the comparisons' intervals (sign: the paper's direction)."""
    if any((c["hi"] < 0) if sign > 0 else (c["lo"] > 0) for c in comparisons):
        return "contradicted"
    if all((c["lo"] > 0) if sign > 0 else (c["hi"] < 0) for c in comparisons):
        return "supported"
    return "inconclusive"


def _p(table, a, b, m):
    return round(table[a][m] - table[b][m], 2)


EARLY = "at 5-15 % of training"
KL_WINDOWS = {EARLY: (0.05, 0.15), "over the last half of training": (0.5, 1.01)}  # shares of the budget (frames)
KL_SHUT = 1e-3  # KL per element (nats) below which the bottleneck's channel counts as shut (docs/grid.md §6); the
# logged KL is per element under the default agent.kl_reduction "mean" (32x that under "sum")


def _claim(short, title, paper, build, sign=+1, note="", kl=(), needs_open=None):
    """short: the claim's name in REPORT.md's summary. kl: experiments whose mean KL per element (the bottleneck's,
    Eq. 3) in each of KL_WINDOWS of training is shown beside the verdict; needs_open: the one of them whose channel
    the claim needs open early in training (its KL at 5-15 % >= KL_SHUT), else an inconclusive verdict is untestable
    at this scale."""
    return {"short": short, "claim": title, "paper": paper, "build": build, "sign": sign, "note": note, "kl": kl,
            "needs_open": needs_open}


CLAIMS = [
    _claim("AUX+IB beats No Both",
           "Without GPS+Compass at test time, AUX+IB beats the No Both baseline",
           "Success 67.20 vs 11.47 (semi-idealized, Table 1); 23.14 vs 3.92 (realistic, Table 3)",
           lambda r, s: [_cmp(r, f"{s}/aux_ib", f"{s}/no_both", m, _p(HEADLINE[s][0], "aux_ib", HEADLINE[s][1], m))
                         for m in ("success", "spl")]),
    _claim("The aux losses drive Success and SPL",
           "The auxiliary losses drive Success and SPL (with or without the IB)",
           "No Info Bot - No Both +51.61 Success, +47.34 SPL; AUX+IB - No AUX +52.01 Success, +45.51 SPL (Table 1)",
           lambda r, s: [_cmp(r, f"{s}/{a}", f"{s}/{b}", m, _p(TABLE1, a, b, m) if s == "semi_idealized" else None)
                         for a, b in (("no_info_bot", "no_both"), ("aux_ib", "no_aux")) for m in ("success", "spl")]),
    _claim("SoftSPL stays comparable",
           "SoftSPL stays comparable without the auxiliary losses",
           "SoftSPL 74.06 (AUX+IB) vs 68.30 (No Both): +5.76, against +55.73 Success (Table 1)",
           lambda r, s: [_cmp(r, f"{s}/aux_ib", f"{s}/no_both", m) for m in ("softspl", "success")],
           sign=0, note="supported when the Success gap's interval is above 0 and the whole SoftSPL interval lies "
                        "within half of the Success interval's lower end; contradicted when the whole SoftSPL "
                        "interval is farther from 0 than half its upper end"),
    _claim("The IB improves sample efficiency",
           "The information bottleneck improves sample efficiency (AUX+IB over No Info Bot along the curve)",
           "No Info Bot needs 10-20M more frames to reach AUX+IB's SPL and Success at 120M (Sec. 5, Fig. 3, A4-A5)",
           lambda r, s: [_cmp(r, f"{s}/aux_ib", f"{s}/no_info_bot", m, frames="curve") for m in ("spl", "success")],
           note="the paired difference averaged over every frame count both were evaluated at, on the same seeds "
                "and episodes at each (the area between the curves; each episode's differences are resampled "
                "together); AUX+IB's KL is reported beside (a shut channel leaves no bottleneck to measure)",
           kl=("aux_ib",), needs_open="aux_ib"),
    _claim("DSR improves SPL",
           "DSR improves SPL",
           "AUX+IB+DSR - AUX+IB +3.28 SPL (semi-idealized, Table 2), +3.27 SPL (realistic, Table 3)",
           lambda r, s: [_cmp(r, f"{s}/aux_ib_dsr", f"{s}/aux_ib", "spl", 3.28 if s == "semi_idealized" else 3.27,
                                )]),
    _claim("β = 1 over-uses the privileged information",
           "beta = 1 over-uses the privileged information (higher KL, lower SPL than beta = 10)",
           "Fig. A9: with beta = 1 the KL stays high and SPL falls behind (realistic, DSR)",
           lambda r, s: [_cmp(r, f"{s}/beta1", f"{s}/aux_ib_dsr", "spl")] if s == "realistic" else [],
           sign=-1, note="realistic only; the KL is reported beside",
           kl=("beta1", "aux_ib_dsr"), needs_open="beta1"),
    _claim("AUX+IB beats the odometry baseline",
           "AUX+IB beats the odometry baseline (Datta et al.: the GPS+Compass agent on a visual-odometry estimate)",
           "Success 74.95 vs 53.50, SPL 65.59 vs 50.80 (semi-idealized, Table 2); Success 23.14 vs 6.00, SPL 16.59 "
           "vs 4.70 (realistic, Table 3)",
           lambda r, s: [_cmp(r, f"{s}/aux_ib", f"{s}/odometry", m,
                              _p(TABLE2 if s == "semi_idealized" else TABLE3, "aux_ib", "odometry_baseline", m))
                         for m in ("success", "spl")],
           note="the kit's baseline is not fine-tuned on the estimate (docs/odometry.md §4); the paper's text "
                "quotes AUX+IB+DSR against it (+21.55 Success semi-idealized, +20.66 realistic); the line reads the "
                "baseline in the agents' own setting (in Table 3 the noisy-depth row, not the clean-depth one, "
                "docs/odometry.md §6); the baseline's seeds share one GPS+Compass policy, so its interval holds the "
                "VO's variance only"),
    _claim("The pretrained encoder beats scratch",
           "The pretrained encoder beats training it from scratch",
           "59.68 SPL pretrained vs 20.9 from scratch at 120M (semi-idealized, Sec. 5, Fig. A2)",
           lambda r, s: [_cmp(r, f"{s}/aux_ib", f"{s}/aux_ib_scratch", "spl", 38.78)] if s == "semi_idealized"
           else []),
]


def check(results, claim: dict) -> list[dict]:
    """The claim's verdict in each setting: [{setting, verdict, comparisons | missing}]."""
    out = []
    for s in SETTINGS:
        try:
            comps = claim["build"](results, s)
        except R.Missing as e:
            out.append({"setting": s, "verdict": "missing", "missing": str(e), "comparisons": []})
            continue
        if not comps:
            continue
        why = ""
        if claim["sign"] == 0:  # SoftSPL comparable: its gap's interval below half the Success gap's
            soft, succ = comps
            if succ["lo"] <= 0:  # docs/grid.md §6: the claim is about agents that differ in Success
                v = "premise not met"
                why = (f"it is read only where AUX+IB beats No Both on Success; here that gap is "
                       f"{100 * succ['diff']:+.1f} [{100 * succ['lo']:+.1f}, {100 * succ['hi']:+.1f}]")
            elif max(abs(soft["lo"]), abs(soft["hi"])) < 0.5 * succ["lo"]:
                v = "supported"
            elif min(abs(soft["lo"]), abs(soft["hi"])) > 0.5 * succ["hi"] and soft["lo"] * soft["hi"] > 0:
                v = "contradicted"
            else:
                v = "inconclusive"
        else:
            v = verdict(comps, claim["sign"])
        if v == "contradicted" and claim["sign"]:  # contradicted only by agents that have stopped learning
            against = [k for k in comps if (k["hi"] < 0 if claim["sign"] > 0 else k["lo"] > 0)]
            rising = {e: x for k in against for e, x in (k.get("slopes") or {k.get("a", "?"): None}).items()
                      if x is None or not x < FLAT_SLOPE}  # a NaN slope tells nothing: not flat
            if rising:
                v = "reversed at this budget, still learning"
                why = "not flat: " + "; ".join(
                    f"{R.label(e)} has fewer than 4 snapshots to tell" if x is None else
                    f"{R.label(e)} {x:+.1f} points of val Success per 100k frames over its last 4 snapshots"
                    for e, x in rising.items()) + f" (flat: under {FLAT_SLOPE:g})"
        seeds = min((k["seeds"] for k in comps if "seeds" in k), default=None)
        one = seeds is not None and seeds < 2
        if one:  # docs/grid.md §4: said beside whatever verdict it gets
            few = sorted({f"{R.label(k['a'])} − {R.label(k['b'])}" for k in comps
                          if k.get("seeds", 2) < 2 and "a" in k and "b" in k})
            named = f" ({', '.join(few)})" if few and any(k.get("seeds", 2) > 1 for k in comps) else ""
            why = f"one seed so far{named}, and one seed's interval leaves the seed-to-seed spread out" + \
                (f"; {why}" if why else "")
        if one and v in ("supported", "contradicted", "reversed at this budget, still learning"):
            why, v = f"{why}; it would read {v}", "inconclusive"
        small = [k for k in comps if k.get("scaled") is not None and abs(k["scaled"]) < k["mde"]
                 and k["lo"] <= 0 <= k["hi"]  # could not have seen it, nor ruled it out (one seed rules nothing out)
                 and (k["lo"] <= k["scaled"] <= k["hi"] or k.get("seeds", 2) < 2)]
        sign = claim["sign"]
        short = [k for k in comps if sign and _falls_short(k, sign)]  # could have seen the paper's effect, did not
        if v == "inconclusive" and small and not short:  # one that could not have seen it, and none that rules it out
            v, k = "untestable at this scale", small[0]
            why = (f"{k['metric']}: the paper's effect scaled to the kit, {100 * k['scaled']:+.1f}, is below the "
                   f"minimum detectable effect {100 * k['mde']:.1f}" + (f"; also {why}" if why else ""))
        if v == "inconclusive" and short:  # open at 0, but closed on the paper's side: its effect would have shown
            ends = [f"{k['metric']}: the interval's {'upper' if sign > 0 else 'lower'} end, "
                    f"{100 * (k['hi'] if sign > 0 else k['lo']):+.1f}, falls short of the paper's effect scaled to "
                    f"the kit, {100 * k['scaled']:+.1f}" for k in short]
            why = "; ".join(ends) + " (an effect of the paper's size would have shown)" + \
                (f"; also {why}" if why else "")
        if v in ("inconclusive", "untestable at this scale") and sign:
            for k in comps:  # the end left it open: how the difference moves along the curve, and where it heads
                if not k.get("curve", True):
                    try:
                        k["trend"] = trend(results, k["a"], k["b"], k["metric"], sign * k["mde"])
                    except R.Missing:
                        k["trend"] = None
        kl = None
        if claim["kl"]:
            try:
                kl = {e: {w: R.window_mean(results, f"{s}/{e}", "information", *span)
                          for w, span in KL_WINDOWS.items()} for e in claim["kl"]}
            except R.Missing:
                pass
        early = kl[claim["needs_open"]][EARLY] if kl and claim["needs_open"] else None
        shut = early is not None and early < KL_SHUT and v != "missing"
        if shut:
            said = (f"the bottleneck's channel is shut: {R.label(s + '/' + claim['needs_open'])}'s KL per element is "
                    f"{early:.3g} at 5-15 % of training, below {KL_SHUT:g}, so there is no privileged information "
                    f"for it to use")
            if v in ("inconclusive", "untestable at this scale"):
                v = "untestable at this scale"
                said += "; results/screens/README.md §2 has the settings tried to keep it open and what they measured"
            else:  # a gap that is measured all the same: the words say it is not the bottleneck's information
                said += ("; the gap is measured, but not the paper's mechanism, privileged information through the "
                         "bottleneck")
            why = said + (f"; also {why}" if why else "")
        row = {"setting": s, "verdict": v, "comparisons": comps, **({"why": why} if why else {}),
               **({"shut": True} if shut else {}), **({"seeds": seeds} if seeds and v != "missing" else {})}
        sized = [k for k in comps if k.get("scaled")]
        if sized and v not in ("missing", "premise not met"):
            row["size"] = size(sized[0])
        if kl:
            row["kl"] = kl
        out.append(row)
    return out


def size(k: dict) -> str:
    """A comparison's size in words: its difference as a share of the paper's scaled effect, and whether its interval
    excludes that effect (docs/grid.md §6)."""
    inside = k["lo"] <= k["scaled"] <= k["hi"]
    return (f"at {100 * k['diff'] / k['scaled']:.0f} % of the paper's scaled effect (the paper's size "
            f"{'within the interval' if inside else 'excluded'})")


def _falls_short(k: dict, sign: int) -> bool:
    """A comparison on 2+ seeds whose interval holds 0 but ends short of the paper's scaled effect (below it, or
    above it for a claim of a negative effect): it could not tell the sign, but the paper's effect would have shown."""
    if k.get("seeds", 2) < 2 or k.get("scaled") is None or not k["lo"] <= 0 <= k["hi"]:
        return False
    return sign * (k["hi"] if sign > 0 else k["lo"]) < sign * k["scaled"]


def report(results) -> list[dict]:
    """Every claim with its per-setting verdicts."""
    return [{"short": c["short"], "claim": c["claim"], "paper": c["paper"], "note": c["note"],
             "settings": check(results, c)} for c in CLAIMS]


def markdown(checked: list[dict]) -> str:
    """The claims as a Markdown section: per claim the paper's numbers, then per setting the verdict and each
    comparison's difference with its 95 % interval (percentage points)."""
    lines = []
    for c in checked:
        lines += [f"### {c['claim']}", "", f"Paper: {c['paper']}." + (f" Rule: {c['note']}." if c["note"] else ""),
                  ""]
        for s in c["settings"]:
            head = f"- **{s['setting'].replace('_', '-')}: {s['verdict']}**" \
                + (f", {s['size']}" if "size" in s else "") + (f" ({s['why']})" if "why" in s else "")
            if s["verdict"] == "missing":
                lines.append(f"{head} — {s['missing']}")
                continue
            lines.append(head)
            for k in s["comparisons"]:
                paper = f"; paper {k['paper']:+.2f}" if k.get("paper") is not None else ""
                if k.get("scaled") is not None:
                    paper += f", scaled to the kit's ceiling {100 * k['scaled']:+.1f}"
                where = " (mean over the curve)" if k["curve"] else ""
                lines.append(f"  - {R.label(k['a'])} − {R.label(k['b'])}, {k['metric']}{where}: "
                             f"{100 * k['diff']:+.1f} [{100 * k['lo']:+.1f}, {100 * k['hi']:+.1f}] "
                             f"over {k['seeds']} seed(s) x {k['scenes']} val scene(s); "
                             f"minimum detectable effect {100 * k['mde']:.1f}{paper}"
                             + (f"; {size(k)}" if k.get("scaled") else ""))
                if k.get("trend"):
                    lines.append("    - " + trend_text(k["trend"]))
            if "kl" in s:
                setting = s["setting"]
                lines.append("  - KL per element " + "; ".join(
                    f"{w}: " + ", ".join(f"{R.label(setting + '/' + e)} {v[w]:.3g}" for e, v in s["kl"].items())
                    for w in KL_WINDOWS))
        lines.append("")
    return "\n".join(lines)


def trend_text(t: dict) -> str:
    """A trend's line under its comparison: slope per 100k frames with its interval, and the budget it heads for."""
    out = (f"along the curve: {100 * t['slope']:+.1f} [{100 * t['lo']:+.1f}, {100 * t['hi']:+.1f}] per 100k frames "
           f"over {t['seeds']} seeds")
    if t["reach"] is None:
        return out + "; at that slope it does not head for the minimum detectable effect"
    if t["reach"] <= t["frames"]:  # the line is past it already: no budget to project
        return out + "; the straight line is past the minimum detectable effect by this budget"
    return out + (f"; a straight line reaches the minimum detectable effect at {t['reach'] / 1e6:.2f}M frames "
                  f"({t['reach'] / t['frames']:.1f}x this budget)")


def _said(s: dict) -> str:
    """One setting's verdict in the summary: "semi-idealized (2 seeds) supported, at 81 % of …"."""
    seeds = f" ({s['seeds']} seed{'s' * (s['seeds'] > 1)})" if "seeds" in s else ""
    size = f", {s['size']}" if "size" in s else ""
    shut = (" (the gap only: its bottleneck's channel shut, so not the paper's mechanism)"
            if s.get("shut") and s["verdict"] != "untestable at this scale" else "")
    return f"{s['setting'].replace('_', '-')}{seeds} {s['verdict']}{size}{shut}"


def summary(checked: list[dict]) -> str:
    """One paragraph, REPORT.md's first: every claim's verdict in every setting, with its size, and the minimum
    detectable effect defined where it is first used."""
    parts = []
    for c in checked:
        name = c.get("short", c.get("claim", "?"))
        parts.append(f"{name}: {'; '.join(_said(s) for s in c['settings'])}.")
    two = any(s.get("seeds") == 2 and s["verdict"] != "untestable at this scale"
              for c in checked for s in c["settings"])
    return ("Each claim of the paper is checked in each setting it is made in, by paired differences on the same val "
            "episodes with 95 % intervals over seeds, val scenes and episodes (docs/grid.md §4, §6). A verdict "
            "\"untestable at this scale\" means the comparison's minimum detectable effect (the smallest true "
            "difference its interval would tell from 0 four times in five) is larger than the paper's effect scaled to "
            "the kit, or, for a claim about the information bottleneck, that its interval holds 0 while its channel is "
            f"shut (the KL per element under {KL_SHUT:g} early in training: no privileged information passes it; a "
            "gap whose interval excludes 0 keeps its verdict, marked \"the gap only\"). The size is the difference "
            "as a share of the paper's effect scaled to the kit's GPS+Compass ceiling. "
            + ("A verdict on 2 seeds rests on an interval that covers the true effect less often than 95 % in the "
               "simulations of docs/grid.md §4; 3 or more seeds bring it within 93-97 %. " if two else "")
            + " ".join(parts))
