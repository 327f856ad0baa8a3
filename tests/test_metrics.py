"""EpisodeMetrics on hand-computed trajectories (docs/simulator.md §4.1, §4.3; docs/agent.md §11 rows 17-18)."""

import numpy as np
import pytest

from replicate.errors import KitError
from replicate.task.metrics import EpisodeMetrics


class Dist:
    """Open-space geodesic (= Euclidean) distance to a goal, counting its calls."""

    def __init__(self, goal):
        self.goal, self.calls = np.asarray(goal, dtype=float), 0

    def __call__(self, p):
        self.calls += 1
        return float(np.linalg.norm(np.asarray(p) - self.goal))


def p(x, z=0.0):
    return np.array([x, 0.0, z])


def start(goal_x, **kw):
    m, fn = EpisodeMetrics(**kw), Dist(p(goal_x))
    m.reset(p(0.0), fn(p(0.0)))
    return m, fn


def test_stop_at_step0_far():
    m, fn = start(2.0)
    out = m.update(p(0.0), fn, stop_called=True)
    assert out == {"distance_to_goal": 2.0, "success": 0.0, "spl": 0.0, "softspl": 0.0, "path_length": 0.0}


def test_stop_at_step0_already_within_radius():
    m, fn = start(0.3)
    out = m.update(p(0.0), fn, stop_called=True)
    assert out["success"] == 1.0 and out["spl"] == 1.0  # L = 0 <= d0
    assert out["softspl"] == pytest.approx(0.0)  # no progress made: 1 - 0.3/0.3


def test_never_stopping():
    m, fn = start(1.0)
    for x in (0.25, 0.5, 0.75, 1.0):
        out = m.update(p(x), fn, stop_called=False)
    assert out["distance_to_goal"] == 0.0 and out["success"] == 0.0 and out["spl"] == 0.0
    assert out["softspl"] == pytest.approx(1.0)
    m, fn = start(1.0)
    out = m.update(p(0.25), fn, stop_called=False)
    assert out["success"] == 0.0 and out["softspl"] == pytest.approx(0.25)  # 1 - 0.75/1


def test_geodesic_path_spl_one():
    m, fn = start(1.2)
    for x in (0.25, 0.5, 0.75, 1.0):
        m.update(p(x), fn, stop_called=False)
    out = m.update(p(1.0), fn, stop_called=True)  # d = 0.2
    assert out["success"] == 1.0
    assert out["path_length"] == pytest.approx(1.0)
    assert out["spl"] == pytest.approx(1.0)  # L = 1.0 < d0 = 1.2 -> max(d0, L) = d0
    assert out["softspl"] == pytest.approx(1.0 - 0.2 / 1.2)


def test_overshoot_spl_is_d0_over_L():
    m, fn = start(1.0)
    for x in (0.5, 1.0, 1.5, 2.0, 1.5, 1.0):  # walk 1 m past the goal and back: L = 3
        out = m.update(p(x), fn, stop_called=False)
    out = m.update(p(1.0), fn, stop_called=True)
    assert out["path_length"] == pytest.approx(3.0)
    assert out["success"] == 1.0 and out["spl"] == pytest.approx(1.0 / 3.0)
    assert out["softspl"] == pytest.approx(1.0 / 3.0)  # d_T = 0


def test_path_length_is_3d_euclidean():
    m, fn = start(5.0)
    out = m.update(np.array([0.3, 0.4, 0.0]), fn, stop_called=False)  # includes the y step
    assert out["path_length"] == pytest.approx(0.5)
    out = m.update(np.array([0.3, 0.4, 1.2]), fn, stop_called=False)
    assert out["path_length"] == pytest.approx(1.7)


def test_success_boundary_lt_vs_le():
    for cmp, expect in (("lt", 0.0), ("le", 1.0)):
        m = EpisodeMetrics(success_cmp=cmp)
        m.reset(p(0.0), 1.0)
        out = m.update(p(0.64), lambda _: 0.36, stop_called=True)
        assert out["distance_to_goal"] == 0.36 and out["success"] == expect
    m = EpisodeMetrics(success_distance=0.2)
    m.reset(p(0.0), 1.0)
    assert m.update(p(0.7), lambda _: 0.3, stop_called=True)["success"] == 0.0


def test_recompute_only_after_1e4_move():
    m, fn = start(2.0)
    assert fn.calls == 1  # the reset value
    out = m.update(p(5e-5), fn, stop_called=False)
    assert fn.calls == 1 and out["distance_to_goal"] == 2.0  # cached
    assert out["path_length"] == pytest.approx(5e-5)  # the path still counts it
    out = m.update(p(1e-4), fn, stop_called=False)  # 1e-4 from the last computation: not more
    assert fn.calls == 1
    out = m.update(p(1.5e-4), fn, stop_called=False)  # 1.5e-4 from the reset position
    assert fn.calls == 2 and out["distance_to_goal"] == pytest.approx(2.0 - 1.5e-4)


def test_zero_length_steps_add_no_path():
    m, fn = start(2.0)
    m.update(p(0.25), fn, stop_called=False)
    for _ in range(3):  # bumping into a wall: no motion
        out = m.update(p(0.25), fn, stop_called=False)
    assert out["path_length"] == pytest.approx(0.25) and fn.calls == 2


def test_softspl_unclamped():
    m, fn = start(1.0, softspl_clamp=False)
    out = m.update(p(-1.0), fn, stop_called=False)  # walked away: d = 2, L = 1
    assert out["softspl"] == pytest.approx(-1.0)
    m, fn = start(1.0)
    assert m.update(p(-1.0), fn, stop_called=False)["softspl"] == 0.0


def test_d0_zero_guard():
    m, fn = start(0.0)
    out = m.update(p(0.0), fn, stop_called=True)
    assert out["success"] == 1.0 and out["spl"] == 1.0 and out["softspl"] == 1.0
    m, fn = start(0.0)
    m.update(p(0.5), fn, stop_called=False)
    out = m.update(p(0.0), fn, stop_called=True)
    assert out["success"] == 1.0 and out["spl"] == 0.0 and out["softspl"] == 0.0  # d0 / L = 0


def test_errors():
    with pytest.raises(KitError):
        EpisodeMetrics(success_cmp="lte")
    with pytest.raises(AssertionError):  # a caller error
        EpisodeMetrics().update(p(0.0), lambda _: 1.0, False)  # before reset
    m = EpisodeMetrics()
    with pytest.raises(KitError):
        m.reset(p(0.0), float("inf"))  # unreachable goal
    m.reset(p(0.0), 1.0)
    m.update(p(0.0), lambda _: 1.0, True)
    with pytest.raises(AssertionError):
        m.update(p(0.0), lambda _: 1.0, False)  # after STOP
