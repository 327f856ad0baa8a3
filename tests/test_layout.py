"""The package layout: no import reaches up a layer, and the shipped configs travel with a plain install.

Layers, lowest first (a module may import its own layer and the ones below it):
  base (errors, io, config) < sim < task < agent < train < analysis < experiments, bench, grid, report < cli
config.py is a leaf: every section config lives there, so any layer may read it.
"""

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "replicate"
LAYERS = {"errors": 0, "io": 0, "config": 0, "intervals": 0, "sim": 1, "task": 2, "agent": 3, "train": 4, "analysis": 5,
          "experiments": 6, "bench": 6, "grid": 6, "report": 6, "cli": 7}


def layer_of(module: str) -> int:
    parts = module.split(".")
    assert parts[0] == "replicate", module
    if len(parts) == 1:
        return 0  # `import replicate` (the version string)
    return LAYERS[parts[1]]


def imports_of(path: Path) -> list[tuple[int, str]]:
    """(line, module) of every `replicate.*` import in a file, at any depth (function-level imports too)."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] if node.module != "replicate" else [f"replicate.{a.name}" for a in node.names]
            out += [(node.lineno, n) for n in names if n.split(".")[0] == "replicate"]
        elif isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.split(".")[0] == "replicate"]
    return out


def module_name(path: Path) -> str:
    return ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")


def upward_imports(files, name=module_name) -> list[str]:
    bad = []
    for path in files:
        here = name(path)
        for line, target in imports_of(path):
            if layer_of(target) > layer_of(here):
                bad.append(f"{path.name}:{line}: {here} (layer {layer_of(here)}) imports {target} "
                           f"(layer {layer_of(target)})")
    return bad


def test_every_module_has_a_layer():
    for path in PACKAGE.rglob("*.py"):
        layer_of(module_name(path))  # KeyError names a module the table above lacks


def test_no_module_imports_a_higher_layer():
    assert upward_imports(sorted(PACKAGE.rglob("*.py"))) == []


def test_the_checker_sees_an_upward_import(tmp_path):
    """The check itself can fail: a sim module importing the trainer, even inside a function, is reported."""
    probe = tmp_path / "probe.py"
    probe.write_text("from replicate.sim import motion\n\n\ndef f():\n    from replicate.train.trainer import train\n")
    assert upward_imports([probe], lambda p: "replicate.sim.probe") == [
        "probe.py:5: replicate.sim.probe (layer 1) imports replicate.train.trainer (layer 4)"]


def test_no_import_cycle_between_modules():
    graph = {module_name(p): {t for _, t in imports_of(p)} for p in PACKAGE.rglob("*.py")}
    graph = {m: {t for t in ts if t in graph and t != m} for m, ts in graph.items()}
    state: dict[str, int] = {}

    def visit(m, stack):
        state[m] = 1
        for t in sorted(graph[m]):
            assert state.get(t) != 1, "import cycle: " + " -> ".join([*stack, m, t])
            if t not in state:
                visit(t, [*stack, m])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [])


@pytest.mark.skipif(os.environ.get("REPLICATE_SKIP_INSTALL_TEST") == "1", reason="asked to skip")
def test_a_plain_install_finds_the_shipped_configs(tmp_path):
    """`pip install .` (not editable) carries paper_configs/ and the paper's numbers as package data, and
    `--config paper_configs/...` resolves to it from a folder that has no paper_configs/ of its own."""
    target, src = tmp_path / "site", tmp_path / "src"
    # built from the checkout's files alone, as a fresh clone would be: an old build/ folder (ignored) still holds
    # configs since removed, and setuptools would ship them again
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT, capture_output=True,
                           check=True).stdout.decode().split("\0")
    for f in filter(None, files):
        if (ROOT / f).is_file():
            (src / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, src / f)
    build = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation", "--quiet",
                            "--target", str(target), str(src)], capture_output=True, text=True, timeout=300,
                           env={**os.environ, "PIP_NO_INDEX": "1"})
    assert build.returncode == 0, build.stderr[-2000:]
    shipped = sorted(p.relative_to(target) for p in (target / "replicate" / "paper_configs").rglob("*.yaml"))
    assert len(shipped) == len(list((PACKAGE / "paper_configs").rglob("*.yaml"))) and shipped
    work = tmp_path / "elsewhere"
    work.mkdir()
    code = ("import replicate.config as c; from replicate.config import load_config;"
            "from replicate.analysis.paper_numbers import TABLE4;"  # analysis/paper_numbers.yaml is package data too
            "cfg = load_config('paper_configs/mini/semi_idealized/aux_ib.yaml');"
            "print(c.__file__);"
            "print(cfg.agent.goal_update, cfg.sim.width, cfg.task.max_episode_steps, TABLE4['vo']['spl'])")
    run = subprocess.run([sys.executable, "-c", code], cwd=work, capture_output=True, text=True, timeout=120,
                         env={**os.environ, "PYTHONPATH": str(target)})
    assert run.returncode == 0, run.stderr[-2000:]
    where, values = run.stdout.split("\n")[:2]
    assert where.startswith(str(target)) and values == "gps_and_compass 64 100 52.5"


def test_make_setup_installs_jupyterlab_and_the_readme_says_how_to_open_the_notebooks():
    """Issue 25 §4: the notebooks extra holds JupyterLab, `make setup` installs that extra, and the README's command
    opens the notebooks with the venv's Jupyter."""
    import re

    import tomllib

    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert any(re.match(r"jupyterlab\b", req) for req in extras["notebooks"])
    install = [ln for ln in (ROOT / "Makefile").read_text().splitlines() if "pip install" in ln and "-e" in ln]
    assert install and "notebooks" in re.search(r"\[([a-z,]+)\]", install[0])[1].split(",")
    assert "`.venv/bin/jupyter lab notebooks/`" in (ROOT / "README.md").read_text()


def test_figures_holds_the_reports_and_the_lab_notes_live_in_docs_history():
    """figures/ is what `replicate report` writes (one folder per results folder, and its README); the earlier
    sessions' loose figures are lab history, under docs/history/ with the README that says what each shows."""
    top = sorted(p.name for p in (ROOT / "figures").iterdir())
    assert all(p == "README.md" or (ROOT / "figures" / p / "REPORT.md").is_file() for p in top), top
    history = ROOT / "docs" / "history"
    pngs = sorted(p.name for p in history.glob("*.png"))
    notes = (history / "README.md").read_text()
    assert pngs and all(name in notes for name in pngs), [n for n in pngs if n not in notes]
