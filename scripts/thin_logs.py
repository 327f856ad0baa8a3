"""Thin the training logs of committed results folders as a grid now writes them (docs/grid.md §3):

    python scripts/thin_logs.py results/mini results/mini_v3 ...

Each FOLDER/**/log.jsonl.gz is rewritten in place (atomically) without the keys the analysis never reads, its floats
at 4 significant digits. A thinned log is left as it is. Prints the bytes before and after."""
import gzip
import sys
from pathlib import Path

from replicate.grid import thin_log
from replicate.io import atomic_write_bytes

before = after = 0
for folder in sys.argv[1:]:
    if not Path(folder).is_dir():
        sys.exit(f"thin_logs: {folder} is not a folder; pass results folders such as results/mini")
    for path in sorted(Path(folder).glob("**/log.jsonl.gz")):
        old = path.read_bytes()
        new = thin_log(gzip.decompress(old).decode())
        before, after = before + len(old), after + len(new)
        if new != old:
            atomic_write_bytes(path, new)
print(f"thin_logs: {before:,} bytes of logs -> {after:,}")
