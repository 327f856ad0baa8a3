"""The paper's numbers as the kit stores them (replicate/analysis/paper_numbers.yaml) against each other: every
difference the text states is its two table cells' difference, and the rows the tables share agree."""

import math

import pytest

from replicate.analysis import paper_numbers as pn

METRICS = {"spl", "softspl", "success", "distance_to_goal"}


def test_every_table_has_its_cells():
    shape = {"table1": (4, {"spl", "softspl", "success"}), "table2": (4, METRICS), "table3": (4, METRICS),
             "table4": (6, METRICS | {"exec_time"})}
    for name, (n, keys) in shape.items():
        rows = pn.table(name)
        assert len(rows) == n and all(set(r) == keys for r in rows.values()), name
    assert pn.TABLE1["aux_ib"] == {"softspl": 74.06, "spl": 59.68, "success": 67.20}
    assert pn.TABLE4["dan"]["exec_time"] == "1d 13h 29m" and pn.TABLE4["rgbd_ddppo_baseline"]["exec_time"] is None


def test_every_text_number_is_a_difference_a_value_or_a_range():
    allowed = {"what", "metric", "difference", "a", "b", "also_written", "value", "same_as", "range"}
    text = pn.load()["text"]
    assert len(text) == 14
    for c in text:
        assert set(c) <= allowed and len({"difference", "value", "range"} & set(c)) == 1, c
        assert isinstance(c["what"], str) and ("difference" not in c or {"a", "b"} <= set(c)), c


@pytest.mark.parametrize("claim", [c for c in pn.load()["text"] if "difference" in c],
                         ids=lambda c: f"{c['what']}-{c['metric']}")
def test_each_stated_difference_is_the_difference_of_its_cells(claim):
    a, b = pn.cell(claim["a"])[claim["metric"]], pn.cell(claim["b"])[claim["metric"]]
    assert claim["difference"] == pytest.approx(a - b, abs=5e-3)


def test_values_the_text_repeats_are_the_table_cells():
    repeated = [c for c in pn.load()["text"] if "same_as" in c]
    assert len(repeated) == 2
    for c in repeated:
        assert pn.cell(c["same_as"])[c["metric"]] == c["value"]


def test_the_baseline_rows_repeat_the_ablation_and_the_known_misprint_is_kept():
    assert {k: pn.TABLE2["baseline"][k] for k in ("spl", "softspl", "success")} == pn.TABLE1["no_both"]
    realistic_spl = next(c for c in pn.load()["text"] if c["what"].startswith("realistic, AUX+IB+DSR")
                         and c["metric"] == "spl")
    assert realistic_spl["also_written"] == 15.41 and not math.isclose(15.41, 19.86 - 4.70)
