"""meta.json's code_hash (replicate/train/runs.py, docs/grid.md §3): the SHA-256 of what a cell runs, recomputed by
hand on a made-up package; it moves with the simulator, task, agent and training code, not with the analysis."""

import hashlib
import json

from replicate.train.runs import code_hash


def package(root):
    for rel, text in {"sim/a.py": "A = 1\n", "train/b/c.py": "C = 2\n", "config.py": "X = 3\n",
                      "analysis/plots.py": "P = 4\n", "sim/notes.txt": "not code\n"}.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    return root


def test_the_hash_by_hand(tmp_path):
    pkg = package(tmp_path)
    want = hashlib.sha256(b"sim/a.py\0A = 1\n\0train/b/c.py\0C = 2\n\0config.py\0X = 3\n\0").hexdigest()
    assert code_hash(pkg) == want


def test_the_hash_moves_with_the_code_a_cell_runs_only(tmp_path):
    pkg = package(tmp_path)
    before = code_hash(pkg)
    (pkg / "analysis" / "plots.py").write_text("P = 5\n")  # the report's code: the cells ran the same
    (pkg / "sim" / "notes.txt").write_text("changed\n")
    assert code_hash(pkg) == before
    (pkg / "train" / "b" / "c.py").write_text("C = 3\n")
    assert code_hash(pkg) != before


def test_a_run_records_the_kits_hash(tmp_path):
    from replicate.config import load_config
    from replicate.train.runs import RunDir

    RunDir(tmp_path / "run", load_config(None, []), "train").create()
    assert json.loads((tmp_path / "run" / "meta.json").read_text())["code_hash"] == code_hash()
