"""Redwood depth noise (docs/simulator.md §2) on raw planar depth in metres, batched over envs: (N, H, W).

Modes (docs/simulator.md §2.3 "Modes the kit should offer"):
  off        depth unchanged.
  fixed      habitat-sim >= 0.2.2 (§2.2): correct (80, 80, 5) table view, fresh i.i.d. noise.
  v017_cpu   v0.1.7 numba path: misindexed view flat[cy·400 + 4·cx + k], fresh i.i.d. noise.
  v017_cuda  v0.1.7 CUDA kernel (likely the paper's setting): misindexed view, correct ×8
             quantization, frozen row-striped noise (§2.3 "GPU random numbers before v0.2.2").

Noise layout. fixed / v017_cpu draw `rng.standard_normal((3, N, H, W), float32)` each call
(n0 = row shuffle, n1 = column shuffle, n2 = disparity noise); habitat uses float32 randn too.

Assumptions made for v017_cuda (read from RedwoodNoiseModel.cu at v0.1.7; not run on a CUDA build):
  * Each block's curand stream is modelled as one stream of standard normals (numpy float32, from
    default_rng(seed + env) ), not curand's XORWOW/Box-Muller numbers. Structure is reproduced,
    values are not.
  * A pixel draws n0 (row), then n1 (column), then n2 (disparity), in that order. It skips n2 when
    it returns early: d >= 10 m, f < 1e-5, or d == 0 (the kernel tests undistorted_d == 0, and a
    0 m input, e.g. a miss, also gives 0 there).
  * The streams are made on the first call for a frame size (H, W) and cached. They depend only on
    (seed, env, H, W), so this is the same as making them at construction; every later frame
    replays them unchanged (frozen in time). The `rng` argument is unused in this mode.
  * Each env gets its own stream set (seed + env index), as if each were its own simulator.
    Note: habitat seeds with C rand(); unseeded, every fresh process gets the same first value,
    so in habitat the envs may well have shared one pattern. Pass the same seed per env and
    num_envs=1 objects if you want that.

Numerics (all modes): shuffle, depth and distortion maths in float32 as in the kernel, disparity
maths in float64 (the numba CPU code is float64 throughout), rounding half-to-even (np.rint; the
kernel's round() goes half away from zero). Only values within float rounding of a tie can differ.
"""

import math
import os
import pathlib
import warnings

import numpy as np

from replicate.errors import KitError

MODES = ("off", "fixed", "v017_cpu", "v017_cuda")
REDWOOD_ENV_VAR = "REPLICATE_REDWOOD_TABLE"
TABLE_SHAPE = (80, 400)  # docs/simulator.md §2.1: float32, C order, (80, 400) = T[80, 80, 5]
N_BINS = 5  # docs/simulator.md §2.1: bins centred at 1, 3, 5, 7, 9 m
GRID_XMAX, GRID_YMAX = 639.0, 479.0  # docs/simulator.md §2.2 step 4: the table's 640×480 frame
CELL_W, CELL_H = 8, 6  # docs/simulator.md §2.1: one cell = 6 rows × 8 columns
SHUFFLE_STD = 0.25  # docs/simulator.md §2.2 step 1: pixel shift std 0.25·m
MAX_RANGE = 10.0  # docs/simulator.md §2.2 step 3: d >= 10 m -> 0
DISPARITY = 35.130  # docs/simulator.md §2.2 step 5: disparity = 35.130 / depth
DISPARITY_STD = 0.027778  # docs/simulator.md §2.2 step 5: disparity noise std 0.027778·m
QUANT = 8.0  # docs/simulator.md §2.2 step 5: disparity steps of 1/8
F_MIN = 1e-5  # docs/simulator.md §2.2 step 4: f < 1e-5 -> 0

_warned_no_table = False


def resolve_table_path(configured: str | None) -> pathlib.Path | None:
    """The table path: config value (sim.redwood_table) first, else $REPLICATE_REDWOOD_TABLE, else None."""
    if configured:
        return pathlib.Path(configured).expanduser()
    env = os.environ.get(REDWOOD_ENV_VAR)
    return pathlib.Path(env).expanduser() if env else None


def _check_table(table, where: str) -> np.ndarray:
    if not isinstance(table, np.ndarray) or table.shape != TABLE_SHAPE or table.dtype != np.float32:
        got = f"{table.dtype} {table.shape}" if isinstance(table, np.ndarray) else type(table).__name__
        raise KitError(f"Redwood table {where}: expected float32 {TABLE_SHAPE}, got {got}; "
                       f"use habitat-sim's redwood-depth-dist-model.npy")
    if not np.all(np.isfinite(table)) or np.any(table < 0):
        raise KitError(f"Redwood table {where}: has negative or non-finite values; "
                       f"use habitat-sim's redwood-depth-dist-model.npy")
    return table


def load_redwood_table(path) -> np.ndarray:
    """Load the (80, 400) float32 distortion table (docs/simulator.md §2.1), or KitError naming the file."""
    p = pathlib.Path(path)
    if not p.is_file():
        raise KitError(f"Redwood table {p}: file not found; set sim.redwood_table or ${REDWOOD_ENV_VAR} "
                       f"to habitat-sim's redwood-depth-dist-model.npy")
    try:
        table = np.load(p, allow_pickle=False)
    except (OSError, ValueError, EOFError) as e:
        raise KitError(f"Redwood table {p}: cannot read it as a .npy file ({e}); "
                       f"use habitat-sim's redwood-depth-dist-model.npy") from None
    return np.ascontiguousarray(_check_table(table, str(p)))


def _warn_no_table():
    global _warned_no_table
    if not _warned_no_table:
        _warned_no_table = True
        warnings.warn(
            "Redwood depth noise: no distortion table given, so f = 1 everywhere (shuffle, 2×2 downsample, "
            "10 m cut, disparity noise and quantization still apply); missing are the per-cell distortion "
            "and the always-zero border frame (≈ 11.3 % of pixels). Give habitat-sim's "
            f"redwood-depth-dist-model.npy with config key sim.redwood_table or env var {REDWOOD_ENV_VAR}.",
            stacklevel=3)


def launch_geometry(h: int, w: int) -> tuple[int, int]:
    """(blocks G, threads B) of the pre-0.2.2 CUDA launch (docs/simulator.md §2.3)."""
    return max(h // 8, 1), min(max(w // 4, 1), 256)


def _shuffle(j, n, s, jmax: int):
    """int(clip(j + s·n, 0, jmax) + 0.5) in float32, as the kernel does (docs/simulator.md §2.2 step 1)."""
    v = n * s
    v += j
    np.clip(v, 0.0, jmax, out=v)
    v += 0.5
    return v.astype(np.int32)


class RedwoodNoise:
    """Redwood depth noise for N envs; call on raw depth (N, H, W) in metres (docs/simulator.md §1 pipeline step 2)."""

    def __init__(self, mode: str, table: np.ndarray | None, multiplier: float = 1.0,
                 num_envs: int = 1, seed: int = 0):
        if mode not in MODES:
            raise KitError(f"Redwood noise: unknown mode {mode!r}; use one of {list(MODES)} (sim.redwood)")
        if not (isinstance(multiplier, (int, float)) and math.isfinite(multiplier) and multiplier >= 0):
            raise KitError(f"Redwood noise: multiplier must be a finite number >= 0, got {multiplier!r}")
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise KitError(f"Redwood noise: num_envs must be an integer >= 1, got {num_envs!r}")
        self.mode, self.multiplier, self.num_envs, self.seed = mode, float(multiplier), int(num_envs), int(seed)
        self.stride = N_BINS if mode == "fixed" else 4  # docs/simulator.md §2.3: misindexed view steps 4 per cell
        self.lo, self.dlo = (None, None) if table is None else self._intervals(_check_table(table, "argument"))
        self._frozen = {}  # (H, W) -> (N, G, L) standard normals, v017_cuda only
        self._luts = {}  # (H, W) -> per-row / per-column offsets into depth and into the interval table
        if table is None and mode != "off":
            _warn_no_table()

    # ---- one pixel's model, vectorised over any broadcastable index arrays ----
    def _intervals(self, table):
        """Per (cell, interval t = i2 in 0..5): T[i1] and T[i2] − T[i1] as read by this mode's view."""
        flat = table.ravel()
        cy, cx = np.meshgrid(np.arange(80), np.arange(80), indexing="ij")
        base = cy * TABLE_SHAPE[1] + self.stride * cx  # §2.2: flat[cy·400 + 5·cx + k]; §2.3: 4·cx, no bounds check
        t = np.arange(N_BINS + 1)
        lo = flat[base[..., None] + np.clip(t - 1, 0, N_BINS - 1)]  # docs/simulator.md §2.2 step 4: clamp(i1, 0, 4)
        hi = flat[base[..., None] + np.minimum(t, N_BINS - 1)]  # docs/simulator.md §2.2 step 4: min(i2, 4)
        return lo.ravel(), (hi - lo).ravel()

    def _lookups(self, h: int, w: int):
        """Offsets by shuffled row y / column x: depth of the 2×2 block's top-left, and table cell."""
        if (h, w) not in self._luts:
            y, x = np.arange(h), np.arange(w)
            ys = (y / (h - 1.0) * GRID_YMAX + 0.5).astype(np.intp)  # §2.2 step 4: ys = int(y/ymax·479 + 0.5)
            xs = (x / (w - 1.0) * GRID_XMAX + 0.5).astype(np.intp)  # §2.2 step 4: xs = int(x/xmax·639 + 0.5)
            n_t = N_BINS + 1
            luts = ((y - y % 2) * w, x - x % 2,  # docs/simulator.md §2.2 step 2: top-left pixel of the 2×2 block
                    (ys // CELL_H) * 80 * n_t, (xs // CELL_W) * n_t)  # docs/simulator.md §2.2 step 4: cy = ys//6, cx = xs//8
            self._luts[(h, w)] = tuple(a.astype(np.int32) for a in luts)
        return self._luts[(h, w)]

    def _pixels(self, depth, e, j, i, n0, n1, n2):
        """Output (float32) and early-return flag of pixels (env e, row j, column i) given their normals.

        Like the CUDA kernel, the depth and distortion maths are float32 and the disparity maths float64.
        """
        n, h, w = depth.shape
        row_d, col_d, row_c, col_c = self._lookups(h, w)
        s = np.float32(SHUFFLE_STD * self.multiplier)
        y = _shuffle(j, n0, s, h - 1)  # docs/simulator.md §2.2 step 1: y = int(clip(j + 0.25·m·n0, 0, ymax) + 0.5)
        x = _shuffle(i, n1, s, w - 1)  # docs/simulator.md §2.2 step 1: x = int(clip(i + 0.25·m·n1, 0, xmax) + 0.5)
        idx = row_d.take(y).astype(np.intp)  # docs/simulator.md §2.2 step 2: d = gt[y − y mod 2, x − x mod 2]
        idx += col_d.take(x)
        if n > 1:
            idx += e * (h * w)
        d = depth.reshape(-1).take(idx).astype(np.float32, copy=False)
        if self.lo is None:  # no table: f = 1
            f = np.ones_like(d)
        else:  # docs/simulator.md §2.2 step 4: f = (1 − a)·T[cy, cx, clamp(i1, 0, 4)] + a·T[cy, cx, min(i2, 4)]
            half = np.minimum(d, np.float32(MAX_RANGE))  # d >= 10 returns 0 anyway; keeps i2 <= 5
            half += 1.0
            half *= 0.5
            i2 = half.astype(np.int32)  # docs/simulator.md §2.2 step 4: i2 = int((d + 1)/2)
            a = np.subtract(half, i2, dtype=np.float32)  # §2.2 step 4: a = (d − (2·i1 + 1))/2, i1 = i2 − 1
            cell = row_c.take(y)
            cell += col_c.take(x)
            cell += i2
            f = self.dlo.take(cell)
            f *= a
            f += self.lo.take(cell)
        bad_f = f < F_MIN  # docs/simulator.md §2.2 step 4: f < 1e-5 -> 0
        f[bad_f] = 1.0
        du = d / f  # docs/simulator.md §2.2 step 4: du = d / f
        early = (d >= MAX_RANGE) | bad_f | (du == 0.0)  # §2.2 step 3 range cut; kernel: undistorted_d == 0
        du[early] = 1.0
        q = DISPARITY / du.astype(np.float64)  # docs/simulator.md §2.2 step 5: disparity 35.130 / du
        q += (DISPARITY_STD * self.multiplier) * n2  # docs/simulator.md §2.2 step 5: + 0.027778·m·n2
        q *= QUANT
        np.rint(q, out=q)  # docs/simulator.md §2.2 step 5: q = round(...·8)
        q[early | (q <= F_MIN)] = np.inf  # docs/simulator.md §2.2 step 5: 0 unless q > 1e-5
        return (DISPARITY * QUANT / q).astype(np.float32), early

    # ---- modes ----
    def _iid(self, depth, rng):
        """fixed / v017_cpu: fresh i.i.d. normals for every pixel (docs/simulator.md §2.2, §2.3)."""
        n, h, w = depth.shape
        z = rng.standard_normal((3, n, h, w), dtype=np.float32)
        e, j, i = np.arange(n)[:, None, None], np.arange(h)[None, :, None], np.arange(w)[None, None, :]
        return self._pixels(depth, e, j, i, z[0], z[1], z[2])[0]

    def frozen_normals(self, h: int, w: int) -> np.ndarray:
        """The v017_cuda streams, (N, G, 3·R·C): one per (env, block), made once per frame size."""
        key = (int(h), int(w))
        if key not in self._frozen:
            g, b = launch_geometry(h, w)
            length = 3 * (-(-h // g)) * (-(-w // b))  # docs/simulator.md §2.3: 3 normals per work-list pixel
            self._frozen[key] = np.stack([
                np.random.default_rng(self.seed + k).standard_normal((g, length), dtype=np.float32)
                for k in range(self.num_envs)])
        return self._frozen[key]

    def _striped(self, depth):
        """v017_cuda: every thread of a block replays the block's frozen stream (docs/simulator.md §2.3)."""
        n, h, w = depth.shape
        g, b = launch_geometry(h, w)  # docs/simulator.md §2.3: grid max(H/8, 1), block min(max(W/4, 1), 256)
        seq = self.frozen_normals(h, w)
        e = np.arange(n)[:, None, None]
        blk = np.arange(g)[None, :, None]
        thr = np.arange(b)[None, None, :]
        pos = np.zeros((n, g, b), dtype=np.intp)  # each (env, block, thread) lane's place in its stream
        out = np.zeros((n, h, w), dtype=np.float32)
        for r in range(-(-h // g)):  # docs/simulator.md §2.3: row loop outer, j = block + r·G
            j = blk + r * g
            for c in range(-(-w // b)):  # docs/simulator.md §2.3: column loop inner, i = thread + c·B
                i = thr + c * b
                live = np.broadcast_to((j < h) & (i < w), (n, g, b))
                jj, ii = np.minimum(j, h - 1), np.minimum(i, w - 1)
                n0 = seq[e, blk, pos]  # docs/simulator.md §2.3: same stream position -> same numbers in a block
                n1 = seq[e, blk, pos + 1]
                n2 = seq[e, blk, pos + 2]
                val, early = self._pixels(depth, e, jj, ii, n0, n1, n2)
                if live.all():
                    out[e, jj, ii] = val
                else:
                    ee, jb, ib = np.broadcast_arrays(e, jj, ii)
                    out[ee[live], jb[live], ib[live]] = val[live]
                pos += live * (3 - early)  # docs/simulator.md §2.3: an early return skips its third draw
        return out

    def __call__(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Noisy copy (N, H, W) float32 of raw depth in metres (docs/simulator.md §2)."""
        if not isinstance(depth, np.ndarray) or depth.ndim != 3 or depth.shape[0] != self.num_envs \
                or not np.issubdtype(depth.dtype, np.floating):
            got = f"{depth.dtype} {depth.shape}" if isinstance(depth, np.ndarray) else type(depth).__name__
            raise KitError(f"Redwood noise: depth must be a float (num_envs={self.num_envs}, H, W) array in "
                           f"metres, got {got}")
        if self.mode == "off":
            return depth.astype(np.float32, copy=True)
        if depth.shape[1] < 2 or depth.shape[2] < 2:
            raise KitError(f"Redwood noise: frames must be at least 2×2 pixels, got {depth.shape[1:]}")
        if not np.all(depth >= 0):
            raise KitError("Redwood noise: depth has negative or NaN values; give raw depth in metres, "
                           "with misses as 0 (docs/simulator.md §1)")
        if self.mode == "v017_cuda":
            return self._striped(depth)
        return self._iid(depth, rng)


def make_redwood(sim, num_envs: int, seed: int) -> RedwoodNoise | None:
    """The Redwood noise of `sim` (a config.SimConfig) for num_envs envs, or None with sim.redwood=off."""
    if sim.redwood == "off":
        return None
    path = resolve_table_path(sim.redwood_table or None)
    table = load_redwood_table(path) if path is not None else None
    return RedwoodNoise(sim.redwood, table, sim.redwood_multiplier, num_envs=num_envs, seed=seed)
