"""One exception type for bad user input: the CLI prints its message as one line and exits non-zero."""


class KitError(Exception):
    """What was wrong, where, and what to do, in one line."""
