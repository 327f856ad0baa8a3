"""Tiny data sets the tests train and evaluate on: 3 mini scenes and their episodes under a test's folder."""

from test_train import TINY

from replicate.config import load_config
from replicate.sim.scenes import write_scene_set
from replicate.task.episodes import make_episodes


def tiny_data(root, extra=()) -> list[str]:
    """Write ROOT/scenes (3 mini apartments, split 1/1/1) and ROOT/episodes; return the --set lines that point the
    tiny agent of test_train at them, with `extra` after them."""
    sets = TINY + [f"data.scenes_dir={root / 'scenes'}", f"data.episodes_dir={root / 'episodes'}", *extra]
    write_scene_set(root / "scenes", "mini", 3, 0)
    make_episodes(load_config(None, sets), root / "scenes", root / "episodes")
    return sets
