"""The suite's order: the test files that take longest run first.

`make test` runs two pytest-xdist workers with `--dist loadfile` (pyproject.toml): each file goes to one worker,
and the files are handed out in collection order as the workers free up. In alphabetical order the slowest files
came last, so one worker still had minutes of work when the other was done. Handed out longest first, the two
workers finish close together. The order only moves whole files; the tests inside each file keep theirs.
"""

# longest first, by the seconds each file took in `pytest --durations=0` (a fresh clone, 2 workers); the files
# not named here are short and follow in their usual order
SLOWEST_FIRST = ["test_grid.py", "test_train.py", "test_scripts.py", "test_processes.py", "test_notebooks.py",
                 "test_log_exact.py", "test_ddppo.py", "test_eval.py", "test_cli.py", "test_episodes.py"]


def pytest_collection_modifyitems(session, config, items):
    rank = {name: i for i, name in enumerate(SLOWEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: each file's own order stays
