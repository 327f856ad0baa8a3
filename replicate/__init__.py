"""pointnav-ib: a replication kit for "Realistic PointGoal Navigation via Auxiliary Losses and Information Bottleneck"."""

__version__ = "0.1.0"
