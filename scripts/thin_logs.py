"""Bring the training logs of committed results folders to the form a grid now writes (docs/grid.md §3):

    python scripts/thin_logs.py results/mini results/mini_v3 ...

Each FOLDER/**/log.jsonl.gz becomes log.columns.json.xz beside it (written atomically, then the old file removed):
the same updates without the keys the analysis never reads, floats at 4 significant digits, by column, xz
(replicate/analysis/logs.py). A log already in the new form is left as it is. Prints the bytes before and after."""
import sys
from pathlib import Path

from replicate.analysis import logs
from replicate.io import atomic_write_bytes

before = after = 0
for folder in sys.argv[1:]:
    if not Path(folder).is_dir():
        sys.exit(f"thin_logs: {folder} is not a folder; pass results folders such as results/mini")
    for old in sorted(Path(folder).glob(f"**/{logs.OLD_FILE}")):
        if (old.parent / logs.FILE).exists():
            print(f"thin_logs: {old.parent} holds both forms; left as it is (which is the cell's log?)")
            continue
        data = logs.encode(logs.read(old.parent))  # the old file: the new one is not there
        before, after = before + old.stat().st_size, after + len(data)
        atomic_write_bytes(old.parent / logs.FILE, data)
        old.unlink()
print(f"thin_logs: {before:,} bytes of logs -> {after:,}")
