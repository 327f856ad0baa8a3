"""The suite's order: the test files that take longest run first.

`make test` runs two pytest-xdist workers with `--dist loadfile` (pyproject.toml): each file goes to one worker,
and the files are handed out in collection order as the workers free up. In alphabetical order the slowest files
came last, so one worker still had minutes of work when the other was done. Handed out longest first, the two
workers finish close together. The order only moves whole files; the tests inside each file keep theirs.
"""

# longest first, by each file's seconds of worker time in `pytest --durations=0` on a fresh clone (2 workers, a grid
# cell training beside them): grid 437, notebooks 265, scripts 258, train 241, processes 191, cli 99, log_exact 84,
# ddppo 63, intervals 35, episodes 33, eval 28; the files not named here are short and follow in their usual order
SLOWEST_FIRST = ["test_grid.py", "test_notebooks.py", "test_scripts.py", "test_train.py", "test_processes.py",
                 "test_cli.py", "test_log_exact.py", "test_ddppo.py", "test_intervals.py", "test_episodes.py",
                 "test_eval.py"]


def pytest_collection_modifyitems(session, config, items):
    rank = {name: i for i, name in enumerate(SLOWEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: each file's own order stays
