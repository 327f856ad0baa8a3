"""meta.json's code_hash (replicate/train/runs.py, docs/grid.md §3): the SHA-256 of the code a cell runs, recomputed
by hand on a made-up package; it moves with the simulator, task, agent and training code, not with the analysis, nor
with a docstring or comment; a run resumed under other code records it."""

import ast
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
    want = hashlib.sha256(b"".join(f"{p}\0{ast.dump(ast.parse(src))}\0".encode() for p, src in
                                   (("sim/a.py", "A = 1\n"), ("train/b/c.py", "C = 2\n"), ("config.py", "X = 3\n"))))
    assert code_hash(pkg) == want.hexdigest()


def test_the_hash_moves_with_the_code_a_cell_runs_only(tmp_path):
    pkg = package(tmp_path)
    before = code_hash(pkg)
    (pkg / "analysis" / "plots.py").write_text("P = 5\n")  # the report's code: the cells ran the same
    (pkg / "sim" / "notes.txt").write_text("changed\n")
    (pkg / "sim" / "a.py").write_text('"""A docstring."""\n\nA = (  # a comment, the line wrapped\n    1)\n')
    assert code_hash(pkg) == before
    (pkg / "train" / "b" / "c.py").write_text("C = 3\n")
    assert code_hash(pkg) != before


def test_a_run_records_the_kits_hash_and_a_resume_under_other_code(tmp_path, monkeypatch):
    from replicate.analysis import results as R
    from replicate.config import load_config
    from replicate.train import runs
    from replicate.train.runs import RunDir

    cfg = load_config(None, [])
    RunDir(tmp_path / "run", cfg, "train").create()
    meta = tmp_path / "run" / "meta.json"
    assert json.loads(meta.read_text())["code_hash"] == code_hash()
    (tmp_path / "run" / "checkpoint.pt").write_bytes(b"a checkpoint")  # what --resume needs to find
    RunDir(tmp_path / "run", cfg, "train", resume=True).create()  # the same code: nothing added
    assert "resumed_code_hash" not in json.loads(meta.read_text())
    monkeypatch.setattr(runs, "code_hash", lambda: "f" * 64)
    RunDir(tmp_path / "run", cfg, "train", resume=True).create()
    assert json.loads(meta.read_text())["resumed_code_hash"] == ["f" * 64]
    assert R.code_hash(tmp_path, "run", 0) is None  # (a cell's folder is EXPERIMENT/seedS: none here)
    (tmp_path / "exp" / "seed0").mkdir(parents=True)
    (tmp_path / "exp" / "seed0" / "meta.json").write_text(meta.read_text())
    assert R.code_hash(tmp_path, "exp", 0) == f"{code_hash()} + {'f' * 64}"  # two codes: it pairs with none
