"""Agent motion and habitat's step filter (docs/simulator.md §3.4, §6) against hand-computed geometry.

Every expected value below is derived by hand from the pose convention (yaw about +y, CCW; forward =
(-sin yaw, 0, -cos yaw), right = (cos yaw, 0, -sin yaw)) and exact wall positions of hand-made masks.
"""

import math

import numpy as np
import pytest

from replicate.sim.actuation import ActuationNoise
from replicate.sim.motion import MOVE_FORWARD, STOP, TURN_LEFT, TURN_RIGHT, apply_action, collided, step_filter
from replicate.sim.navgrid import NavGrid

CELL = 0.05
TOL = 1e-4  # m: the step filter's boundary search is far finer than this


def fwd(yaw):
    return np.array([-math.sin(yaw), 0.0, -math.cos(yaw)])


def right(yaw):
    return np.array([math.cos(yaw), 0.0, -math.sin(yaw)])


def open_grid(size=4.0):
    n = int(round(size / CELL))
    return NavGrid.from_mask(np.ones((n, n), bool), CELL)


def walled_grid(wall_x=None, wall_z=None, size=4.0):
    """4 x 4 m grid, navigable where x < wall_x and z < wall_z (walls on exact cell edges)."""
    n = int(round(size / CELL))
    xs = (np.arange(n) + 0.5) * CELL
    X, Z = np.meshgrid(xs, xs)  # rows = z, cols = x
    mask = np.ones((n, n), bool)
    if wall_x is not None:
        mask &= X < wall_x
    if wall_z is not None:
        mask &= Z < wall_z
    return NavGrid.from_mask(mask, CELL)


def yaw_of(direction_xz):
    """The yaw whose forward axis is the given (x, z) direction: forward = (-sin, -cos)."""
    dx, dz = direction_xz
    return math.atan2(-dx, -dz)


P0 = np.array([2.0, 0.0, 2.0])


# ----------------------------------------------------------------------------------------------- noiseless actions
@pytest.mark.parametrize("yaw", [0.0, math.pi / 2, -math.pi / 2, math.pi, 0.3, -2.0, 5 * math.pi / 6])
def test_forward_in_open_space_is_exact(yaw):
    g = open_grid()
    pos, new_yaw, hit = apply_action(g, P0, yaw, MOVE_FORWARD, allow_sliding=False)
    np.testing.assert_allclose(pos, P0 + 0.25 * fwd(yaw), atol=1e-12)
    assert new_yaw == pytest.approx(yaw, abs=1e-12) and not hit
    pos2, _, hit2 = apply_action(g, P0, yaw, MOVE_FORWARD, allow_sliding=True)
    np.testing.assert_allclose(pos2, pos, atol=1e-12)
    assert not hit2


def test_forward_hand_cases():
    g = open_grid()
    # yaw 0 faces -z; yaw +90 deg (turned left) faces -x; yaw 180 faces +z.
    np.testing.assert_allclose(apply_action(g, P0, 0.0, MOVE_FORWARD)[0], [2.0, 0.0, 1.75], atol=1e-12)
    np.testing.assert_allclose(apply_action(g, P0, math.pi / 2, MOVE_FORWARD)[0], [1.75, 0.0, 2.0], atol=1e-12)
    np.testing.assert_allclose(apply_action(g, P0, math.pi, MOVE_FORWARD)[0], [2.0, 0.0, 2.25], atol=1e-12)
    np.testing.assert_allclose(apply_action(g, P0, -math.pi / 2, MOVE_FORWARD)[0], [2.25, 0.0, 2.0], atol=1e-12)


@pytest.mark.parametrize("yaw", [0.0, 1.0, -1.0, 2.9, -2.9])
def test_turns_rotate_exactly_30_deg_and_never_move(yaw):
    g = open_grid()
    for action, delta in ((TURN_LEFT, math.radians(30)), (TURN_RIGHT, -math.radians(30))):
        pos, new_yaw, hit = apply_action(g, P0, yaw, action)
        np.testing.assert_array_equal(pos, P0)
        assert not hit
        diff = math.remainder(new_yaw - (yaw + delta), 2 * math.pi)
        assert abs(diff) < 1e-12


def test_stop_does_nothing():
    g = open_grid()
    pos, yaw, hit = apply_action(g, P0, 0.7, STOP)
    np.testing.assert_array_equal(pos, P0)
    assert yaw == 0.7 and not hit


def test_yaw_stays_wrapped():
    g = open_grid()
    rng = np.random.default_rng(0)
    yaw = 0.0
    for _ in range(400):
        _, yaw, _ = apply_action(g, P0, yaw, int(rng.choice([TURN_LEFT, TURN_RIGHT])))
        assert -math.pi < yaw <= math.pi
    # crossing the +-pi seam from both sides
    y = 5 * math.pi / 6
    _, y1, _ = apply_action(g, P0, y, TURN_LEFT)
    assert -math.pi < y1 <= math.pi and abs(abs(y1) - math.pi) < 1e-12
    _, y2, _ = apply_action(g, P0, -5 * math.pi / 6, TURN_RIGHT)  # lands on the seam: must read +pi, not -pi
    assert -math.pi < y2 <= math.pi and abs(abs(y2) - math.pi) < 1e-12
    _, y3, _ = apply_action(g, P0, 2.9, TURN_LEFT)
    assert y3 == pytest.approx(2.9 + math.radians(30) - 2 * math.pi, abs=1e-12)
    _, y4, _ = apply_action(g, P0, -2.9, TURN_RIGHT)
    assert y4 == pytest.approx(-2.9 - math.radians(30) + 2 * math.pi, abs=1e-12)


# ----------------------------------------------------------------------------------------------- collision flag
def test_collided_hand_numbers():
    s = np.zeros(3)
    e = np.array([0.25, 0.0, 0.0])  # |e - s|^2 = 0.0625
    assert not collided(s, e, e)
    assert collided(s, np.array([0.2, 0.0, 0.0]), e)  # 0.04 + 1e-5 < 0.0625
    assert not collided(s, np.array([0.15, 0.0, 0.2]), e)  # same length, other direction: not shortened
    assert not collided(s, np.array([math.sqrt(0.0625 - 0.5e-5), 0.0, 0.0]), e)  # within the 1e-5 slack
    assert collided(s, np.array([math.sqrt(0.0625 - 2e-5), 0.0, 0.0]), e)  # beyond it
    assert not collided(s, s, s)  # a zero-length motion never collides
    assert collided(s, s, e)  # fully blocked
    # 3-D norms: a height change counts in both lengths
    assert not collided(s, np.array([0.25, 0.1, 0.0]), np.array([0.25, 0.1, 0.0]))
    assert collided(s, np.array([0.25, 0.0, 0.0]), np.array([0.25, 0.1, 0.0]))  # 0.0625 + 1e-5 < 0.0725


# ----------------------------------------------------------------------------------------------- no sliding
X_WALL = 2.5


def test_no_sliding_oblique_stops_at_the_segment_crossing():
    g = walled_grid(wall_x=X_WALL)
    start = np.array([2.4, 0.0, 2.0])
    yaw = -math.pi / 3  # forward = (sin 60, 0, -cos 60) = (0.8660, 0, -0.5)
    dx, dz = 0.25 * math.sin(math.pi / 3), -0.25 * 0.5
    t = (X_WALL - 2.4) / dx  # crossing of x = 2.5 by the straight segment
    expected = np.array([X_WALL, 0.0, 2.0 + t * dz])  # (2.5, 0, 1.94226)
    assert expected[2] == pytest.approx(1.942265, abs=1e-6)
    pos, new_yaw, hit = apply_action(g, start, yaw, MOVE_FORWARD, allow_sliding=False)
    np.testing.assert_allclose(pos, expected, atol=TOL)
    assert pos[0] < X_WALL and g.is_navigable(pos)
    assert hit and new_yaw == pytest.approx(yaw)


def test_no_sliding_head_on_and_exact_targets():
    g = walled_grid(wall_x=X_WALL)
    yaw = -math.pi / 2  # faces +x
    pos, _, hit = apply_action(g, np.array([2.4, 0.0, 2.0]), yaw, MOVE_FORWARD, allow_sliding=False)
    np.testing.assert_allclose(pos, [X_WALL, 0.0, 2.0], atol=TOL)
    assert hit
    # ending inside the navigable area: reached exactly, no collision
    start = np.array([2.2499, 0.0, 2.0])
    pos, _, hit = apply_action(g, start, yaw, MOVE_FORWARD, allow_sliding=False)
    np.testing.assert_allclose(pos, start + 0.25 * fwd(yaw), atol=1e-12)
    assert not hit
    # overshooting the wall by 1e-5 m shortens the step by less than the 1e-5 m^2 slack: no collision
    start = np.array([2.25001, 0.0, 2.0])
    pos, _, hit = apply_action(g, start, yaw, MOVE_FORWARD, allow_sliding=False)
    assert pos[0] < X_WALL and pos[0] == pytest.approx(X_WALL, abs=TOL)
    assert not hit
    # overshooting by 1e-3 m: 2 * 0.25 * 1e-3 = 5e-4 > 1e-5, a collision
    start = np.array([2.251, 0.0, 2.0])
    pos, _, hit = apply_action(g, start, yaw, MOVE_FORWARD, allow_sliding=False)
    assert pos[0] == pytest.approx(X_WALL, abs=TOL) and hit


def test_step_filter_blocked_start_and_touching_wall():
    g = walled_grid(wall_x=X_WALL)
    # standing against the wall and pushing into it: no motion, collision
    start = np.array([X_WALL - 1e-3, 0.0, 2.0])
    for sliding in (False, True):
        pos, _, hit = apply_action(g, start, -math.pi / 2, MOVE_FORWARD, allow_sliding=sliding)
        np.testing.assert_allclose(pos, [X_WALL, 0.0, 2.0], atol=2e-3)
        assert pos[0] >= start[0] - 1e-9 and pos[0] < X_WALL and hit
    # a start that is not navigable stays where it is
    bad = np.array([3.0, 0.0, 2.0])
    np.testing.assert_array_equal(step_filter(g, bad, bad + [0.0, 0.0, 0.25], False), bad)


# ----------------------------------------------------------------------------------------------- sliding
def test_sliding_oblique_continues_the_tangential_component():
    g = walled_grid(wall_x=X_WALL)
    start = np.array([2.4, 0.0, 2.0])
    yaw = -math.pi / 3
    dz = -0.125
    # target (2.6165, 1.875) is past the wall; the closest point of the wall edge x = 2.5 to it is (2.5, 1.875)
    pos, new_yaw, hit = apply_action(g, start, yaw, MOVE_FORWARD, allow_sliding=True)
    np.testing.assert_allclose(pos, [X_WALL, 0.0, 2.0 + dz], atol=TOL)
    assert pos[0] < X_WALL and g.is_navigable(pos)
    assert hit  # shortened: |(0.1, -0.125)| = 0.160 < 0.25
    assert new_yaw == pytest.approx(yaw)
    # the mirrored approach slides the other way
    yaw_m = yaw_of((math.sin(math.pi / 3), 0.5))
    pos, _, hit = apply_action(g, start, yaw_m, MOVE_FORWARD, allow_sliding=True)
    np.testing.assert_allclose(pos, [X_WALL, 0.0, 2.125], atol=TOL)
    assert hit


def test_sliding_head_on_does_not_slide():
    g = walled_grid(wall_x=X_WALL)
    pos, _, hit = apply_action(g, np.array([2.4, 0.0, 2.0]), -math.pi / 2, MOVE_FORWARD, allow_sliding=True)
    np.testing.assert_allclose(pos, [X_WALL, 0.0, 2.0], atol=TOL)
    assert hit


def test_sliding_wall_at_fixed_z():
    g = walled_grid(wall_z=X_WALL)
    start = np.array([2.0, 0.0, 2.4])
    d = np.array([-0.15, 0.2])  # |d| = 0.25: target (1.85, 2.6) is past the wall z = 2.5
    yaw = yaw_of(d)
    pos, _, hit = apply_action(g, start, yaw, MOVE_FORWARD, allow_sliding=True)
    np.testing.assert_allclose(pos, [1.85, 0.0, X_WALL], atol=TOL)
    assert hit
    # no sliding: crossing at t = 0.1 / 0.2 = 0.5, x = 2.0 - 0.075
    pos, _, hit = apply_action(g, start, yaw, MOVE_FORWARD, allow_sliding=False)
    np.testing.assert_allclose(pos, [1.925, 0.0, X_WALL], atol=TOL)
    assert hit


def test_sliding_in_a_concave_corner_stops_at_both_walls():
    g = walled_grid(wall_x=X_WALL, wall_z=X_WALL)  # corner at (2.5, 2.5)
    # steep approach: hits x = 2.5 at z = 2.3686 (2.6 cells from the corner), slides along it into z = 2.5
    d = np.array([0.07, 0.24])
    start = np.array([2.48, 0.0, 2.3])
    pos, _, hit = apply_action(g, start, yaw_of(d), MOVE_FORWARD, allow_sliding=True)
    np.testing.assert_allclose(pos, [X_WALL, 0.0, X_WALL], atol=TOL)
    assert g.is_navigable(pos) and hit
    # the same by symmetry against z first
    start = np.array([2.3, 0.0, 2.48])
    pos, _, hit = apply_action(g, start, yaw_of(d[::-1]), MOVE_FORWARD, allow_sliding=True)
    np.testing.assert_allclose(pos, [X_WALL, 0.0, X_WALL], atol=TOL)
    assert hit
    # diagonally straight into the corner
    start = np.array([2.4, 0.0, 2.4])
    pos, _, hit = apply_action(g, start, yaw_of((1.0, 1.0)), MOVE_FORWARD, allow_sliding=True)
    np.testing.assert_allclose(pos, [X_WALL, 0.0, X_WALL], atol=TOL)
    assert hit


def test_sliding_contact_within_one_cell_of_a_corner():
    """Documented limitation: the wall normal is the signed-distance gradient, which is diagonal in the corner cell,
    so a contact within one cell of a concave corner may stop up to about half a cell short of the exact corner
    (habitat: the corner itself). Checked here to the grid's resolution only."""
    g = walled_grid(wall_x=X_WALL, wall_z=X_WALL)
    start = np.array([2.4, 0.0, 2.4])
    d = np.array([0.15, 0.2])  # hits z = 2.5 first at x = 2.475 (inside the corner cell); target (2.55, 2.6)
    pos, _, hit = apply_action(g, start, yaw_of(d), MOVE_FORWARD, allow_sliding=True)
    assert g.is_navigable(pos) and hit
    assert pos[2] == pytest.approx(X_WALL, abs=TOL)
    assert 2.475 - TOL <= pos[0] < X_WALL and pos[0] == pytest.approx(X_WALL, abs=CELL)


# ----------------------------------------------------------------------------------------------- containment
def _thin_wall_grids():
    n = 80
    xs = (np.arange(n) + 0.5) * CELL
    X, Z = np.meshgrid(xs, xs)
    room = (X > 0.5) & (X < 3.5) & (Z > 0.5) & (Z < 3.5)
    straight = room & ~((X > 2.0) & (X < 2.1))  # a 2-cell wall along z, no gap

    def side_straight(p):
        return p[0] < 2.0

    r, c = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    diagonal = room & ~np.isin(c - r, (0, 1))  # a 2-cell staircase wall along the diagonal

    def side_diag(p):
        return math.floor(p[0] / CELL) - math.floor(p[2] / CELL) <= -1

    return [(NavGrid.from_mask(straight, CELL), side_straight, np.array([1.2, 0.0, 2.0])),
            (NavGrid.from_mask(diagonal, CELL), side_diag, np.array([1.0, 0.0, 2.5]))]


@pytest.mark.parametrize("sliding", [False, True])
@pytest.mark.parametrize("noisy", [False, True])
def test_random_walks_stay_navigable_and_never_cross_a_thin_wall(sliding, noisy):
    noise = ActuationNoise("LoCoBot", "Proportional", 0.5) if noisy else None
    rng = np.random.default_rng(1 + 2 * sliding + noisy)
    for g, same_side, start in _thin_wall_grids():
        assert g.is_navigable(start) and same_side(start)
        pos, yaw = start.copy(), float(rng.uniform(-math.pi, math.pi))
        hits = 0
        for _ in range(400):
            action = int(rng.choice([MOVE_FORWARD, MOVE_FORWARD, MOVE_FORWARD, TURN_LEFT, TURN_RIGHT]))
            pos, yaw, hit = apply_action(g, pos, yaw, action, allow_sliding=sliding, noise=noise, rng=rng)
            hits += hit
            assert g.is_navigable(pos), pos
            assert same_side(pos), pos
            assert pos[1] == 0.0
            assert -math.pi < yaw <= math.pi
        assert hits > 10  # the walk did press against walls


# ----------------------------------------------------------------------------------------------- noisy actuation
def test_noisy_forward_mean_matches_habitat_monte_carlo_table():
    g = open_grid()
    noise = ActuationNoise("LoCoBot", "Proportional", 0.5)
    rng = np.random.default_rng(7)
    n = 4000
    out = np.empty((n, 3))
    for i in range(n):
        yaw = (0.0, 0.7, -2.0, math.pi)[i % 4]  # the agent frame must follow the heading
        pos, new_yaw, _ = apply_action(g, P0, yaw, MOVE_FORWARD, noise=noise, rng=rng)
        d = pos - P0
        out[i] = (d @ fwd(yaw), d @ right(yaw), math.remainder(new_yaw - yaw, 2 * math.pi))
    # docs/simulator.md §3.5: Proportional x 0.5 forward = 0.258 +- 0.041 m, right +0.020 +- 0.076 m,
    # rot +0.96 +- 4.56 deg (4,000 draws there, n here: compare within 3.5 standard errors of the difference, plus the
    # table's rounding)
    for k, (mean, std, rnd) in enumerate([(0.258, 0.041, 5e-4), (0.020, 0.076, 5e-4),
                                          (math.radians(0.96), math.radians(4.56), math.radians(5e-3))]):
        se = std * math.sqrt(1 / 4000 + 1 / n)
        assert abs(out[:, k].mean() - mean) < 3.5 * se + rnd, (k, out[:, k].mean(), mean)
        assert out[:, k].std() == pytest.approx(std, rel=0.08)
    assert out[:, 1].mean() > 0.01  # the mean perpendicular error points to the agent's RIGHT


def test_noisy_turns_rotate_ccw_positive():
    g = open_grid()
    noise = ActuationNoise("LoCoBot", "Proportional", 0.5)
    rng = np.random.default_rng(3)
    for action, mean in ((TURN_LEFT, 31.30), (TURN_RIGHT, -31.34)):  # docs/simulator.md §3.5, std 3.7 deg
        rots = [math.degrees(math.remainder(apply_action(g, P0, 0.4, action, noise=noise, rng=rng)[1] - 0.4,
                                            2 * math.pi)) for _ in range(600)]
        assert np.mean(rots) == pytest.approx(mean, abs=3.5 * 3.7 * math.sqrt(1 / 600 + 1 / 4000) + 0.005)


@pytest.mark.parametrize("seed", range(8))
def test_noisy_move_into_wall_filters_position_but_not_rotation(seed):
    g = walled_grid(wall_x=X_WALL)
    noise = ActuationNoise("LoCoBot", "Proportional", 0.5)
    start = np.array([X_WALL - 0.01, 0.0, 2.0])
    yaw = -math.pi / 2  # faces +x; right axis = (0, 0, +1)
    f, r, rot = noise.sample("move_forward", np.random.default_rng(seed))  # the same draw apply_action makes
    assert f > 0.01  # the commanded move always reaches the wall (lower bound -0.95 * 0.25)
    pos, new_yaw, hit = apply_action(g, start, yaw, MOVE_FORWARD, allow_sliding=False, noise=noise,
                                     rng=np.random.default_rng(seed))
    # translate then rotate: the rotation noise is applied in full, never filtered
    assert math.remainder(new_yaw - (yaw + rot), 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    # the straight segment start -> start + f * (1, 0, 0) + r * (0, 0, 1) leaves x < 2.5 at t = 0.01 / f
    t = 0.01 / f
    np.testing.assert_allclose(pos, [X_WALL, 0.0, 2.0 + t * r], atol=TOL)
    assert pos[0] < X_WALL and hit
