"""`replicate compare`: paired A - B over shared episodes, by hand-computed values, and its one-line errors."""

import json
import math
import subprocess
import sys

import pytest

from replicate.analysis.compare import compare, load_records, pair
from replicate.errors import KitError


def records(path, successes, scene="val/s.glb", start=0):
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [json.dumps({"success": float(s), "spl": 0.5 * s, "softspl": 0.25, "distance_to_goal": 1.0 - s,
                         "episode_id": str(start + i), "scene_id": scene, "steps": 10})
             for i, s in enumerate(successes)]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_paired_difference_by_hand(tmp_path):
    a = load_records(records(tmp_path / "a" / "eval_val_episodes.jsonl", [1, 0, 1, 1]).parent)  # the folder form
    b = load_records(records(tmp_path / "b.jsonl", [0, 0, 1, 0]))
    r = pair(a, b)
    # d = (1, 0, 0, 1): mean 0.5, sd = sqrt(4 * 0.25 / 3) = 0.57735; one seed, one scene: the episodes are the
    # clusters, a t interval with 3 degrees of freedom: 3.182446 * 0.57735 / 2 = 0.9187 (the report's interval)
    assert (r["episodes"], r["a"], r["b"], r["diff"]) == (4, 0.75, 0.25, 0.5)
    assert r["half95"] == pytest.approx(3.182446 * math.sqrt(1 / 3) / 2, abs=1e-4)
    assert (r["only_a"], r["only_b"], r["unshared"]) == (2, 0, 0)
    assert pair(a, b, "spl")["diff"] == 0.25  # spl = success / 2 here


def test_a_grid_cells_gzipped_records_read_as_the_plain_ones(tmp_path):
    """A grid cell keeps its records as eval/frames_N_episodes.jsonl.gz; compare reads them as it reads .jsonl."""
    import gzip

    plain = records(tmp_path / "a.jsonl", [1, 0, 1, 1])
    packed = tmp_path / "frames_0000716800_episodes.jsonl.gz"
    packed.write_bytes(gzip.compress(plain.read_bytes()))
    assert load_records(packed) == load_records(plain)
    bad = tmp_path / "bad.jsonl.gz"
    bad.write_bytes(b"not gzip")
    with pytest.raises(KitError, match="not an eval records file"):
        load_records(bad)


def test_episodes_are_matched_by_id_not_by_order(tmp_path):
    a = load_records(records(tmp_path / "a.jsonl", [1, 1, 0]))  # episodes 0, 1, 2
    b_path = tmp_path / "b.jsonl"
    recs = [json.loads(x) for x in records(b_path, [0, 1, 0, 1], start=1).read_text().splitlines()]  # ids 1..4
    b_path.write_text("\n".join(json.dumps(x) for x in reversed(recs)))
    r = pair(a, load_records(b_path))
    # shared ids 1, 2: A (1, 0), B (0, 1) -> d = (1, -1), mean 0; unshared: A's 0, B's 3 and 4
    assert (r["episodes"], r["diff"], r["only_a"], r["only_b"], r["unshared"]) == (2, 0.0, 1, 1, 3)


def test_across_pairs_the_interval_is_the_reports_over_seeds_and_scenes(tmp_path):
    """Three pairs (seeds) over 4 shared episodes in 2 scenes: the across-pairs interval is results.interval's on
    the [pairs x episodes] matrix of A - B, the estimator of the report's tables and claims."""
    from replicate.analysis.compare import compare
    from replicate.intervals import interval

    paths, rows = [], [([1, 1, 0, 1], [0, 1, 0, 0]), ([1, 0, 1, 1], [1, 0, 0, 0]), ([0, 1, 1, 1], [0, 0, 0, 1])]
    for i, (a, b) in enumerate(rows):
        for side, s in (("a", a), ("b", b)):
            p = tmp_path / f"{side}{i}.jsonl"
            records(p, s[:2], scene="val/x.glb")
            with open(p, "a") as f:
                f.write(records(tmp_path / "tail.jsonl", s[2:], scene="val/y.glb", start=2).read_text())
            paths.append(p)
    res = compare([paths[0], paths[1], paths[2], paths[3], paths[4], paths[5]])
    import numpy as np
    d = np.array([np.subtract(a, b) for a, b in rows], float)
    want = interval(d, ["val/x.glb"] * 2 + ["val/y.glb"] * 2)
    assert res["across"]["lo"] == pytest.approx(want["lo"], abs=1e-4)
    assert res["across"]["hi"] == pytest.approx(want["hi"], abs=1e-4)
    assert res["across"]["diff"] == pytest.approx(d.mean(), abs=1e-4)


def test_across_pairs_sd_and_who_is_ahead_by_hand(tmp_path):
    """Three pairs whose gaps are 0.25, 0.5 and -0.25 on 4 shared episodes: sd(0.25, 0.5, -0.25) = 0.3819 (ddof 1),
    A ahead in 2. The records' distance is 1 - success, so its gaps are -0.25, -0.5, +0.25: lower is better, and A
    is still ahead in 2 (without the sign turned, in 1)."""
    gaps = ([1, 1, 0, 0], [0, 0, 0, 1]), ([1, 1, 0, 0], [0, 0, 0, 0]), ([0, 0, 0, 0], [1, 0, 0, 0])
    paths = [records(tmp_path / f"{n}{i}.jsonl", s) for i, g in enumerate(gaps) for n, s in zip("ab", g)]
    s = compare(paths)["across"]
    assert (s["pairs"], s["a_ahead"], s["episodes"]) == (3, 2, 4)
    assert s["per_seed"] == [0.25, 0.5, -0.25] and s["diff"] == pytest.approx(1 / 6)
    assert s["sd"] == pytest.approx(0.381881, abs=1e-6)
    assert compare(paths, "distance_to_goal")["across"]["a_ahead"] == 2


def test_bad_records_are_one_line_errors(tmp_path):
    with pytest.raises(KitError, match="no eval records"):
        load_records(tmp_path / "missing")
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"success": 1.0}\n')
    with pytest.raises(KitError, match=r"bad.jsonl:1: not an eval record"):
        load_records(bad)
    a = load_records(records(tmp_path / "a.jsonl", [1, 0]))
    c = load_records(records(tmp_path / "c.jsonl", [1, 0], scene="val/other.glb"))
    with pytest.raises(KitError, match="share 0 episode"):
        pair(a, c)


def test_cli_pairs_and_json(tmp_path):
    paths = [records(tmp_path / f"{n}.jsonl", s) for n, s in
             (("a1", [1, 0, 1, 1]), ("b1", [0, 0, 1, 0]), ("a2", [0, 1, 0, 0]), ("b2", [0, 0, 0, 0]))]
    cmd = [sys.executable, "-m", "replicate.cli", "compare", *map(str, paths), "--json"]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True)
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert [p["diff"] for p in res["pairs"]] == [0.5, 0.25]
    assert res["across"]["diff"] == 0.375 and res["across"]["a_ahead"] == 2
    odd = subprocess.run(cmd[:-2], capture_output=True, text=True)
    assert odd.returncode == 2 and odd.stderr.strip().splitlines() == [
        "error: compare: give the evals in pairs A B [A2 B2 ...], got 3 path(s)"]
