"""LoCoBot actuation noise (docs/simulator.md §3) against the Monte-Carlo table of §3.5 and closed-form moments."""

import math

import numpy as np
import pytest

from replicate.errors import KitError
from replicate.sim.actuation import ActuationNoise

N = 20_000  # our draws per action
N_TABLE = 4_000  # docs/simulator.md §3.5: the table is itself a 4,000-draw Monte-Carlo estimate
Z = 4.0  # standard errors allowed


def _draw(robot, controller, mult, action, seed=0, n=N):
    s = ActuationNoise(robot, controller, mult).sample_batch(action, np.random.default_rng(seed), n)
    return s[:, 0], s[:, 1], np.degrees(s[:, 2])


# docs/simulator.md §3.5 table: (controller, mult, action) -> [(mean, std) forward m, right m, rotation deg]
MC_TABLE = [
    ("Proportional", 0.5, "move_forward", [(0.258, 0.041), (0.020, 0.076), (0.96, 4.56)]),
    ("Proportional", 0.5, "turn_left", [(0.001, 0.015), (0.003, 0.032), (31.30, 3.69)]),
    ("Proportional", 0.5, "turn_right", [(0.001, 0.016), (0.002, 0.032), (-31.34, 3.70)]),
    ("Proportional", 1.0, "move_forward", [(0.268, 0.082), (0.042, 0.149), (1.97, 9.26)]),
    ("ILQR", 0.5, "move_forward", [(0.257, 0.039), (0.004, 0.035), (0.18, 1.79)]),
    ("ILQR", 0.5, "turn_left", [(0.001, 0.022), (0.001, 0.028), (30.71, 3.12)]),
    ("ILQR", 1.0, "move_forward", [(0.263, 0.077), (0.008, 0.069), (0.52, 3.60)]),
    ("ILQR", 1.0, "turn_left", [(0.002, 0.044), (0.002, 0.054), (31.47, 6.11)]),
]


@pytest.mark.parametrize("controller,mult,action,expected", MC_TABLE)
def test_monte_carlo_table(controller, mult, action, expected):
    # Both our mean and the table's are sample means: their difference has standard error
    # std·sqrt(1/N + 1/N_TABLE); a sample std has relative standard error ≈ 1/sqrt(2n) (near-normal data).
    # The table rounds to 0.001 m and 0.01 deg, so add half a unit.
    for x, (mean, std), half_unit in zip(_draw("LoCoBot", controller, mult, action), expected,
                                         (0.0005, 0.0005, 0.005)):
        tol_mean = Z * std * math.sqrt(1 / N + 1 / N_TABLE) + half_unit
        tol_std = Z * std * math.sqrt(1 / (2 * N) + 1 / (2 * N_TABLE)) + half_unit
        assert abs(x.mean() - mean) <= tol_mean, (x.mean(), mean, tol_mean)
        assert abs(x.std() - std) <= tol_std, (x.std(), std, tol_std)


def _phi(x):
    return math.exp(-0.5 * x * x) / math.sqrt(2 * math.pi)


def _cdf(x):
    return 0.5 * (1 + math.erf(x / math.sqrt(2)))


def _truncated_moments(mean, var, lower=None):
    """Closed-form mean/std of N(mean, var) truncated to ±3σ, lower bound tightened to `lower`."""
    s = math.sqrt(var)
    a, b = -3.0, 3.0
    if lower is not None:
        a = max((lower - mean) / s, a)
    z = _cdf(b) - _cdf(a)
    m = (_phi(a) - _phi(b)) / z
    v = 1 + (a * _phi(a) - b * _phi(b)) / z - m * m
    return mean + s * m, s * math.sqrt(v)


# (robot, controller, mult, action, [(mean, var, lower bound)] for [fwd, perp, yaw]), docs/simulator.md §3.2
ANALYTIC = [
    ("LoCoBot", "Proportional", 0.5, "move_forward",
     [(0.017, 0.007, -0.2375), (0.042, 0.023, None), (0.031, 0.026, None)]),
    ("LoCoBot", "Proportional", 0.5, "turn_right",
     [(0.001, 0.001, None), (0.005, 0.004, None), (0.043, 0.017, -0.95 * math.pi / 6)]),
    ("LoCoBot", "Movebase", 1.0, "move_forward",  # the -0.95·0.25 m bound binds at -2.26σ (§3.4 step 6)
     [(0.074, 0.019, -0.2375), (0.036, 0.033, None), (0.189, 0.038, None)]),
    ("LoCoBot-Lite", "ILQR", 0.7, "turn_left",
     [(0.002, 0.001, None), (0.002, 0.002, None), (0.122, 0.03, -0.95 * math.pi / 6)]),
]


@pytest.mark.parametrize("robot,controller,mult,action,params", ANALYTIC)
def test_closed_form_moments(robot, controller, mult, action, params):
    f, r, rot = _draw(robot, controller, mult, action, seed=1)
    t = 0.25 if action == "move_forward" else 0.0
    yaw = {"move_forward": 0.0, "turn_left": 30.0, "turn_right": -30.0}[action]
    sign_r = -1.0 if action == "turn_right" else 1.0  # docs/simulator.md §3.4 step 3
    for x, offset, sign, deg, (mean, var, lower) in zip(
            (f, r, rot), (t, 0.0, yaw), (1.0, 1.0, sign_r), (1.0, 1.0, 180 / math.pi), params):
        m, s = _truncated_moments(mean, var, lower)
        exp_mean, exp_std = offset + sign * mult * m * deg, mult * s * deg
        assert abs(x.mean() - exp_mean) <= Z * exp_std / math.sqrt(N), (x.mean(), exp_mean)
        assert abs(x.std() - exp_std) <= Z * exp_std / math.sqrt(2 * N), (x.std(), exp_std)


def test_analytic_std_example():
    # docs/simulator.md §3.4: Proportional ×0.5 forward rotation std = 0.5·0.1612·0.9866 rad = 4.56 deg.
    _, s = _truncated_moments(0.0, 1.0)
    assert s == pytest.approx(0.9866, abs=5e-5)  # docs/simulator.md §3.3: ±3σ truncation factor
    expected = math.degrees(0.5 * 0.1612 * 0.9866)
    assert expected == pytest.approx(4.56, abs=0.005)
    _, _, rot = _draw("LoCoBot", "Proportional", 0.5, "move_forward", seed=2)
    assert rot.std() == pytest.approx(expected, rel=Z / math.sqrt(2 * N))


@pytest.mark.parametrize("controller", ["ILQR", "Proportional", "Movebase"])
@pytest.mark.parametrize("action", ["move_forward", "turn_left", "turn_right"])
def test_samples_within_three_sigma(controller, action):
    mult = 0.5
    noise = ActuationNoise("LoCoBot", controller, mult)
    model = noise.models["move" if action == "move_forward" else "turn"]
    s = noise.sample_batch(action, np.random.default_rng(3), 5000)
    t = 0.25 if action == "move_forward" else 0.0
    yaw = {"move_forward": 0.0, "turn_left": math.pi / 6, "turn_right": -math.pi / 6}[action]
    sign_r = -1.0 if action == "turn_right" else 1.0
    unscaled = np.stack([(s[:, 0] - t) / mult, s[:, 1] / mult, sign_r * (s[:, 2] - yaw) / mult], axis=1)
    mean = np.array([*model.linear_mean, model.rotation_mean])
    std = np.sqrt([*model.linear_var, model.rotation_var])
    assert np.all(np.abs(unscaled - mean) <= 3 * std + 1e-12)
    if action == "move_forward":
        assert np.all(unscaled[:, 0] >= -0.95 * 0.25 - 1e-12)  # docs/simulator.md §3.4: fwd lower bound
    else:
        assert np.all(unscaled[:, 2] >= -0.95 * math.pi / 6 - 1e-12)  # docs/simulator.md §3.4: yaw lower bound
    if controller == "Movebase" and action == "move_forward":  # the bound binds: samples reach it
        assert unscaled[:, 0].min() < -0.95 * 0.25 + 0.01
        assert unscaled[:, 0].min() > mean[0] - 3 * std[0] + 0.05


def test_signs_and_zero_multiplier():
    rng = np.random.default_rng(4)
    n = ActuationNoise("LoCoBot", "Proportional", 0.0)
    assert n.sample("move_forward", rng) == (0.25, 0.0, 0.0)
    assert n.sample("turn_left", rng) == (0.0, 0.0, pytest.approx(math.pi / 6))
    assert n.sample("turn_right", rng, rotate_amount_deg=10.0) == (0.0, 0.0, pytest.approx(-math.pi / 18))
    # docs/simulator.md §3.4: turn_right's perpendicular error still points right (sign(0 + 1e-8) = +1).
    _, r, rot = _draw("LoCoBot", "Movebase", 1.0, "turn_right", n=2000)
    assert r.mean() > 0 and rot.mean() < -30.0


def test_bad_names_raise():
    with pytest.raises(KitError, match="LoCoBot-Lite"):
        ActuationNoise(robot="LoCoBot2")
    with pytest.raises(KitError, match="Proportional"):
        ActuationNoise(controller="PID")
    with pytest.raises(KitError):
        ActuationNoise(multiplier=-1.0)
    with pytest.raises(KitError, match="move_forward"):
        ActuationNoise().sample("move_backward", np.random.default_rng(0))


def test_deterministic_and_batch_matches_sample():
    noise = ActuationNoise()
    a = noise.sample_batch("move_forward", np.random.default_rng(7), 50)
    b = noise.sample_batch("move_forward", np.random.default_rng(7), 50)
    np.testing.assert_array_equal(a, b)
    rng = np.random.default_rng(7)
    seq = np.array([noise.sample("move_forward", rng) for _ in range(50)])
    np.testing.assert_array_equal(seq, a)
    assert not np.array_equal(a, noise.sample_batch("move_forward", np.random.default_rng(8), 50))


class FixedUniform:
    """A stand-in for np.random.Generator whose uniform draws are fixed per column [forward, right, rotation]:
    the sampler's inverse CDF maps u = 0 to the lower truncation bound, 0.5 to the centre of symmetric
    bounds (the mean) and 1 to the upper bound +3 sigma."""

    def __init__(self, u):
        self.u = np.asarray(u, dtype=np.float64)

    def random(self, size):
        return np.broadcast_to(self.u, size).copy()


@pytest.mark.parametrize("mult", [0.5, 2.0])
def test_forward_lower_bound_binds_before_the_multiplier(mult):
    """docs/simulator.md §3.4: the -0.95 * 0.25 m bound truncates the unscaled draw; the multiplier scales after.
    Movebase forward: mean 0.074, std sqrt(0.019) = 0.137840; (-0.2375 - 0.074) / 0.137840 = -2.2599 > -3: binds.
    u = [0, 0.5, 1]: fwd raw = -0.2375 (the bound); right raw = its mean 0.036; yaw raw = 0.189 + 3 sqrt(0.038)
    = 0.773808 rad (the +3 sigma bound). Signs: sign(0.25 + 1e-8) = sign(0 + 1e-8) = +1.
      forward = 0.25 + m * -0.2375 = 0.25 (1 - 0.95 m): m 0.5 -> 0.13125, m 2 -> -0.225 (the step reverses)
      right   = m * 0.036;  rotation = m * 0.773808"""
    noise = ActuationNoise("LoCoBot", "Movebase", mult)
    f, r, yaw = noise.sample("move_forward", FixedUniform([0.0, 0.5, 1.0]))
    assert f == pytest.approx({0.5: 0.13125, 2.0: -0.225}[mult], abs=1e-9)
    assert r == pytest.approx(mult * 0.036, abs=1e-9)
    assert yaw == pytest.approx(mult * 0.773808, abs=1e-6)
    # without the bound the lowest draw would be the -3 sigma one: 0.074 - 3 * 0.137840 = -0.339521 (unscaled)
    f_a, _, _ = ActuationNoise("LoCoBot", "Proportional", mult).sample("move_forward", FixedUniform([0.0, 0.5, 0.5]))
    # Proportional forward: mean 0.017, std sqrt(0.007) = 0.083666; -3 sigma = -0.233998 > -0.2375: the bound is
    # slack and the -3 sigma edge is the minimum: forward = 0.25 - m * 0.233998
    assert f_a == pytest.approx(0.25 - mult * 0.233998, abs=1e-6)


@pytest.mark.parametrize("mult", [0.5, 2.0])
@pytest.mark.parametrize("action", ["turn_left", "turn_right"])
def test_turn_lower_bound_binds_before_the_multiplier_with_the_turn_sign(action, mult):
    """docs/simulator.md §3.4: turns bound the yaw draw at -0.95 * 30 deg = -0.497419 rad, unscaled, then scale
    by m and flip with sign(rotate + 1e-8) (-1 for turn_right); the translation noise keeps sign(0 + 1e-8) = +1.
    LoCoBot-Lite Proportional turn: yaw mean 0.054, std sqrt(0.061) = 0.246982; (-0.497419 - 0.054) / 0.246982
    = -2.2326 > -3: binds. u = [0.5, 1, 0]: fwd raw = mean 0.002; right raw = 0.002 + 3 sqrt(0.001) = 0.096868;
    yaw raw = -0.95 * pi/6.
      rotation = s * pi/6 + s * m * (-0.95 pi/6) = s * pi/6 * (1 - 0.95 m), s = +1 left, -1 right:
      m 0.5 -> s * 0.274889, m 2 -> s * -0.471239 (an over-truncated turn goes the other way)
      forward = m * 0.002, right = m * 0.096868 (both +, for either turn)"""
    s = 1.0 if action == "turn_left" else -1.0
    f, r, yaw = ActuationNoise("LoCoBot-Lite", "Proportional", mult).sample(action, FixedUniform([0.5, 1.0, 0.0]))
    assert yaw == pytest.approx(s * {0.5: 0.274889, 2.0: -0.471239}[mult], abs=1e-6)
    assert f == pytest.approx(mult * 0.002, abs=1e-9)
    assert r == pytest.approx(mult * 0.096868, abs=1e-6)
