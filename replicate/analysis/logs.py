"""A training log as a results folder keeps it (docs/grid.md §3): thinned, by column, xz-compressed.

The run folder's log.jsonl has a line per PPO update with every key the trainer logs. A results cell keeps
`log.columns.json.xz`: the same updates without the keys the analysis never reads (DROPPED), floats at DIGITS
significant digits, stored as one list per key (None where an update did not log it: the gradient groups are
measured every 10th update) and compressed with xz. By column, a key's similar values sit together, so a v3 cell's
log takes about a third of the gzipped lines' bytes. `read` gives back the thinned records, line by line; it also
reads `log.jsonl.gz`, the format of results folders made before. Two things do not come back as they were: a key
logged as null is absent, and each record's keys come in the file's first-seen order. The clock is kept at 4
digits too: elapsed_s to the second up to 2.8 h of training."""

from __future__ import annotations

import gzip
import json
import lzma
from pathlib import Path

FILE = "log.columns.json.xz"
OLD_FILE = "log.jsonl.gz"  # results folders made before the columns: the gzipped lines, thinned or not
DROPPED = ("lr", "episodes")  # the schedule (a function of frames) and a count; the clock stays (results/README.md)
DROPPED_PREFIXES = ("train_",)  # each update's own training episodes (their window_* means stay)
DIGITS = 4


def thin(records: list[dict]) -> list[dict]:
    """The records without the DROPPED keys, floats rounded to DIGITS significant digits."""
    def rounded(v):
        return float(f"{v:.{DIGITS}g}") if isinstance(v, float) else v

    return [{k: rounded(v) for k, v in r.items() if k not in DROPPED and not k.startswith(DROPPED_PREFIXES)}
            for r in records]


def encode(records: list[dict]) -> bytes:
    """FILE's bytes for the records: thinned, one list per key in first-seen order, xz."""
    records = thin(records)
    keys = list(dict.fromkeys(k for r in records for k in r))
    columns = {k: [r.get(k) for r in records] for k in keys}
    return lzma.compress(json.dumps({"updates": len(records), "columns": columns}).encode(), preset=9)


def decode(data: bytes) -> list[dict]:
    """The records of FILE's bytes, each with the keys its update logged."""
    table = json.loads(lzma.decompress(data))
    columns = table["columns"]
    return [{k: col[i] for k, col in columns.items() if col[i] is not None} for i in range(table["updates"])]


def read(cell) -> list[dict]:
    """A results cell's training log: CELL/FILE, else CELL/OLD_FILE; FileNotFoundError if it has neither."""
    cell = Path(cell)
    if (cell / FILE).is_file():
        return decode((cell / FILE).read_bytes())
    return lines(gzip.decompress((cell / OLD_FILE).read_bytes()).decode())


def lines(text: str) -> list[dict]:
    """The records of a log.jsonl's text (blank lines skipped)."""
    return [json.loads(line) for line in text.splitlines() if line.strip()]
