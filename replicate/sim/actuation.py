"""LoCoBot / PyRobot actuation noise (docs/simulator.md §3): truncated-Gaussian errors on each step.

`ActuationNoise.sample` returns the *effective* motion of one action in the agent's frame at
the start of the step: (forward_m, right_m, rotation_rad), rotation CCW / left-positive. The
motion code translates by forward/right first, then rotates (docs/simulator.md §3.4 step 4).
"""

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr, ndtri

from replicate.errors import KitError

ACTIONS = ("move_forward", "turn_left", "turn_right")
TRUNCATION_SIGMAS = 3.0  # docs/simulator.md §3.3: standardized bounds are always [-3, +3]
LOWER_BOUND_FRACTION = 0.95  # docs/simulator.md §3.4: lower bound -0.95·|amount| on the commanded component


@dataclass(frozen=True)
class MotionModel:
    """One (linear, rotation) noise model; second entries are diagonal VARIANCES (docs/simulator.md §3.1)."""

    linear_mean: tuple  # [along-heading, perpendicular (right)] metres
    linear_var: tuple
    rotation_mean: float  # yaw error, radians
    rotation_var: float


def _m(lm, lv, rm, rv) -> MotionModel:
    return MotionModel(tuple(lm), tuple(lv), float(rm), float(rv))


# docs/simulator.md §3.2: NOISE_TABLES[robot][controller] = {"move": ..., "turn": ...}
NOISE_TABLES = {
    "LoCoBot": {
        "ILQR": {"move": _m([0.014, 0.009], [0.006, 0.005], 0.008, 0.004),
                 "turn": _m([0.003, 0.003], [0.002, 0.003], 0.023, 0.012)},
        "Proportional": {"move": _m([0.017, 0.042], [0.007, 0.023], 0.031, 0.026),
                         "turn": _m([0.001, 0.005], [0.001, 0.004], 0.043, 0.017)},
        "Movebase": {"move": _m([0.074, 0.036], [0.019, 0.033], 0.189, 0.038),
                     "turn": _m([0.002, 0.003], [0.0, 0.002], 0.219, 0.019)},
    },
    "LoCoBot-Lite": {
        "ILQR": {"move": _m([0.142, 0.023], [0.008, 0.008], 0.031, 0.028),
                 "turn": _m([0.002, 0.002], [0.001, 0.002], 0.122, 0.03)},
        "Proportional": {"move": _m([0.135, 0.043], [0.007, 0.009], 0.049, 0.009),
                         "turn": _m([0.002, 0.002], [0.002, 0.001], 0.054, 0.061)},
        "Movebase": {"move": _m([0.192, 0.117], [0.055, 0.144], 0.128, 0.143),
                     "turn": _m([0.002, 0.001], [0.001, 0.001], 0.173, 0.025)},
    },
}


def _sign(x: float) -> float:
    return float(np.sign(x + 1e-8))  # docs/simulator.md §3.4: sign(amount + 1e-8), +1 for amount 0


def _truncated_standard_normal(rng: np.random.Generator, a: np.ndarray, b: np.ndarray, size) -> np.ndarray:
    """Standard normal truncated to [a, b] by inverse CDF: the distribution of scipy's truncnorm
    (docs/simulator.md §3.3) at a fraction of its per-call cost (the env draws one action at a time)."""
    lo, hi = ndtr(a), ndtr(b)
    return ndtri(lo + (hi - lo) * rng.random(size))


class ActuationNoise:
    """Noisy LoCoBot actions; HC2020/HC2021 use LoCoBot, Proportional, 0.5 (docs/simulator.md §3.5)."""

    def __init__(self, robot: str = "LoCoBot", controller: str = "Proportional", multiplier: float = 0.5):
        if robot not in NOISE_TABLES:
            raise KitError(f"actuation noise: unknown robot {robot!r}; use one of {sorted(NOISE_TABLES)}")
        if controller not in NOISE_TABLES[robot]:
            raise KitError(f"actuation noise: unknown controller {controller!r}; "
                           f"use one of {sorted(NOISE_TABLES[robot])}")
        if not (math.isfinite(multiplier) and multiplier >= 0.0):
            raise KitError(f"actuation noise: multiplier must be a finite number >= 0, got {multiplier!r}")
        self.robot, self.controller, self.multiplier = robot, controller, float(multiplier)
        self.models = NOISE_TABLES[robot][controller]

    def _amounts(self, action: str, translate_amount: float, rotate_amount_deg: float):
        """(translate m, rotate deg) of a noiseless action (docs/simulator.md §3.4 inputs)."""
        if not (math.isfinite(translate_amount) and math.isfinite(rotate_amount_deg)):
            raise KitError(f"actuation noise: amounts must be finite, got {translate_amount!r} m, "
                           f"{rotate_amount_deg!r} deg")
        if action == "move_forward":
            return float(translate_amount), 0.0
        if action == "turn_left":
            return 0.0, float(rotate_amount_deg)
        if action == "turn_right":
            return 0.0, -float(rotate_amount_deg)
        raise KitError(f"actuation noise: unknown action {action!r}; use one of {list(ACTIONS)}")

    def sample_batch(self, action: str, rng: np.random.Generator, n: int,
                     translate_amount: float = 0.25, rotate_amount_deg: float = 30.0) -> np.ndarray:
        """n independent draws of `sample` as an (n, 3) array [forward_m, right_m, rotation_rad].

        Draw i consumes `rng` exactly like the i-th of n successive `sample` calls.
        """
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise KitError(f"actuation noise: sample count n must be an integer >= 0, got {n!r}")
        t, r_deg = self._amounts(action, translate_amount, rotate_amount_deg)
        r = math.radians(r_deg)
        model = self.models["move" if action == "move_forward" else "turn"]  # docs/simulator.md §3.1
        mean = np.array([*model.linear_mean, model.rotation_mean])
        std = np.sqrt([*model.linear_var, model.rotation_var])  # docs/simulator.md §3.2: variance -> std
        a = np.full(3, -TRUNCATION_SIGMAS)  # docs/simulator.md §3.3: standardized bounds [-3, 3]
        b = np.full(3, TRUNCATION_SIGMAS)
        k = 0 if action == "move_forward" else 2  # docs/simulator.md §3.4 steps 2-3: moves bound fwd, turns bound yaw
        bound = -LOWER_BOUND_FRACTION * abs(t if k == 0 else r)  # docs/simulator.md §3.4: value-unit lower bound
        if std[k] > 0.0:
            a[k] = max((bound - mean[k]) / std[k], a[k])  # docs/simulator.md §3.3: bound tightens to (bound-mean)/std
        # docs/simulator.md §3.3: independent truncated normals, truncation on the unscaled distribution
        raw = mean + std * _truncated_standard_normal(rng, a, b, (int(n), 3))
        noise = self.multiplier * raw  # docs/simulator.md §3.4 step 5: multiplier scales the drawn sample
        noise[:, :2] *= _sign(t)  # docs/simulator.md §3.4 step 2: tn *= sign(translate + 1e-8)
        noise[:, 2] *= _sign(r_deg)  # docs/simulator.md §3.4 step 3: rn *= sign(rotate + 1e-8)
        out = np.empty((int(n), 3))
        out[:, 0] = t + noise[:, 0]  # docs/simulator.md §3.4 step 2: move_ax·(translate + tn[0])
        out[:, 1] = noise[:, 1]  # docs/simulator.md §3.4 step 2: perp_ax (agent's right)·tn[1]
        out[:, 2] = r + noise[:, 2]  # docs/simulator.md §3.4 step 3: rotate by amount + rn, CCW-positive
        return out

    def sample(self, action: str, rng: np.random.Generator, translate_amount: float = 0.25,
               rotate_amount_deg: float = 30.0) -> tuple[float, float, float]:
        """Effective (forward_m, right_m, rotation_rad) of one noisy action (docs/simulator.md §3.4)."""
        f, r, yaw = self.sample_batch(action, rng, 1, translate_amount, rotate_amount_deg)[0]
        return float(f), float(r), float(yaw)


def make_actuation(sim) -> ActuationNoise | None:
    """The actuation noise of `sim` (a config.SimConfig; sim.actuation is none or pyrobot), or None."""
    if sim.actuation == "none":
        return None
    return ActuationNoise(sim.noise_robot, sim.noise_controller, sim.noise_multiplier)
