"""The paper's reported numbers (docs/agent.md §9), read from paper_numbers.yaml beside this file: every cell of
Tables 1-4 and the numbers its text states, in %, distances in metres, for side-by-side tables."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import yaml

PATH = Path(__file__).with_name("paper_numbers.yaml")


@lru_cache(maxsize=1)
def load() -> dict:
    """{"tables": {table1..table4: {label, title, setting, split, frames?, rows: {agent: {metric: value}}}},
    "text": [{what, metric, difference | value | range, a?, b?, same_as?}]}."""
    return yaml.safe_load(PATH.read_text())


def table(name: str) -> dict[str, dict]:
    """The rows of one table: {agent: {metric: value}}."""
    return load()["tables"][name]["rows"]


def cell(ref) -> dict:
    """The row a text number points at: [table, agent]."""
    name, agent = ref
    return table(name)[agent]


TABLE1, TABLE2, TABLE3, TABLE4 = (table(f"table{k}") for k in range(1, 5))
NAMES = {"aux_ib": "AUX+IB", "no_both": "No Both", "no_info_bot": "No Info Bot", "no_aux": "No AUX Loss",
         "aux_ib_dsr": "AUX+IB+DSR", "baseline": "Baseline", "odometry_baseline": "Odometry baseline",
         "gps_compass": "GPS+Compass agent (true sensor)"}
