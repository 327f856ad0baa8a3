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
WALK_TABLE = 2 ** 23  # most elements (8 bytes each) of v017_cuda's cached landing table, 64 MiB: 64×64 frames of 8
# envs need 3.1M; larger frames compute the landing at each step instead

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
        self._luts = {}  # (H, W) -> per shuffled pixel: its 2×2 block's top-left, its table cell
        self._walks = {}  # (H, W) -> the v017_cuda walk's fixed part (_work_list)
        if table is None and mode != "off":
            _warn_no_table()

    # ---- the model per shuffled pixel, over a whole frame ----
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
        """Per shuffled pixel (y, x) of an H×W frame: the offset of its 2×2 block's top-left pixel, and of its table
        cell in the interval table."""
        if (h, w) not in self._luts:
            y, x = np.arange(h), np.arange(w)
            ys = (y / (h - 1.0) * GRID_YMAX + 0.5).astype(np.intp)  # §2.2 step 4: ys = int(y/ymax·479 + 0.5)
            xs = (x / (w - 1.0) * GRID_XMAX + 0.5).astype(np.intp)  # §2.2 step 4: xs = int(x/xmax·639 + 0.5)
            n_t = N_BINS + 1
            block = (y - y % 2)[:, None] * w + (x - x % 2)[None, :]  # §2.2 step 2: top-left pixel of the 2×2 block
            cell = ((ys // CELL_H) * 80 * n_t)[:, None] + ((xs // CELL_W) * n_t)[None, :]  # §2.2 step 4: cy, cx
            self._luts[(h, w)] = (block.ravel().astype(np.intp), cell.astype(np.int32))
        return self._luts[(h, w)]

    def _source(self, depth):
        """(du, early), each (N, H, W), per shuffled pixel (y, x): the undistorted depth of its 2×2 block's top-left
        pixel (float32; 1 where early) and the kernel's early return. Neither depends on the noise, only on where
        the shuffle lands, so one pass over the frame serves every pixel sent there (docs/simulator.md §2.2 steps
        2-4). Like the CUDA kernel, the depth and distortion maths are float32."""
        n, h, w = depth.shape
        block, cell_of = self._lookups(h, w)
        d = depth.reshape(n, h * w).take(block, axis=1).reshape(n, h, w).astype(np.float32, copy=False)  # step 2
        if self.lo is None:  # no table: f = 1
            f = np.ones_like(d)
        else:  # docs/simulator.md §2.2 step 4: f = (1 − a)·T[cy, cx, clamp(i1, 0, 4)] + a·T[cy, cx, min(i2, 4)]
            half = np.minimum(d, np.float32(MAX_RANGE))  # d >= 10 returns 0 anyway; keeps i2 <= 5
            half += 1.0
            half *= 0.5
            i2 = half.astype(np.int32)  # docs/simulator.md §2.2 step 4: i2 = int((d + 1)/2)
            a = np.subtract(half, i2, dtype=np.float32)  # §2.2 step 4: a = (d − (2·i1 + 1))/2, i1 = i2 − 1
            cell = i2
            cell += cell_of
            f = self.dlo.take(cell)
            f *= a
            f += self.lo.take(cell)
        bad_f = f < F_MIN  # docs/simulator.md §2.2 step 4: f < 1e-5 -> 0
        f[bad_f] = 1.0
        du = d / f  # docs/simulator.md §2.2 step 4: du = d / f
        early = (d >= MAX_RANGE) | bad_f | (du == 0.0)  # §2.2 step 3 range cut; kernel: undistorted_d == 0
        du[early] = 1.0
        return du, early

    def _disparity(self, du, early, n2):
        """Output (float32) from undistorted depth and the disparity noise; the disparity maths in float64."""
        q = DISPARITY / du.astype(np.float64)  # docs/simulator.md §2.2 step 5: disparity 35.130 / du
        q += (DISPARITY_STD * self.multiplier) * n2  # docs/simulator.md §2.2 step 5: + 0.027778·m·n2
        q *= QUANT
        np.rint(q, out=q)  # docs/simulator.md §2.2 step 5: q = round(...·8)
        q[early | (q <= F_MIN)] = np.inf  # docs/simulator.md §2.2 step 5: 0 unless q > 1e-5
        return (DISPARITY * QUANT / q).astype(np.float32)

    def _land(self, e, jj, ii, n0, n1, h: int, w: int):
        """The flat (env, y, x) index that the shuffle sends pixel (jj, ii) of env e to, given its n0 and n1
        (docs/simulator.md §2.2 step 1); the arguments broadcast."""
        s = np.float32(SHUFFLE_STD * self.multiplier)
        y = _shuffle(jj, n0, s, h - 1)  # docs/simulator.md §2.2 step 1: y = int(clip(j + 0.25·m·n0, 0, ymax) + 0.5)
        x = _shuffle(ii, n1, s, w - 1)  # docs/simulator.md §2.2 step 1: x = int(clip(i + 0.25·m·n1, 0, xmax) + 0.5)
        return (e * h + y) * w + x

    # ---- modes ----
    def _iid(self, depth, rng):
        """fixed / v017_cpu: fresh i.i.d. normals for every pixel (docs/simulator.md §2.2, §2.3)."""
        n, h, w = depth.shape
        z = rng.standard_normal((3, n, h, w), dtype=np.float32)
        e, j, i = np.arange(n)[:, None, None], np.arange(h)[None, :, None], np.arange(w)[None, None, :]
        du, early = self._source(depth)
        at = self._land(e, j, i, z[0], z[1], h, w)
        return self._disparity(du.reshape(-1).take(at), early.reshape(-1).take(at), z[2])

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

    def _work_list(self, h: int, w: int) -> list:
        """The fixed part of the v017_cuda walk over lanes (env, block, thread), one entry per step of the work list
        (docs/simulator.md §2.3: row loop outer, j = block + r·G; column loop inner, i = thread + c·B): (the row
        and column clamped to the frame, live, whether every lane is live, the flat pixel a live lane writes, and
        `lands`: where the lane's shuffle sends it from each stream position p, as a flat (env, y, x), or None when
        the table would pass WALK_TABLE elements). The normals are frozen, so all of it is made once per frame
        size."""
        key = (int(h), int(w))
        if key not in self._walks:
            n, seq = self.num_envs, self.frozen_normals(h, w)
            g, b = launch_geometry(h, w)
            e, blk, thr = np.arange(n)[:, None, None], np.arange(g)[None, :, None], np.arange(b)[None, None, :]
            rows, cols = -(-h // g), -(-w // b)
            table = rows * cols * n * g * b * seq.shape[2] <= WALK_TABLE
            steps = []
            for r in range(rows):
                j = blk + r * g
                for c in range(cols):
                    i = thr + c * b
                    live = np.broadcast_to((j < h) & (i < w), (n, g, b))
                    jj, ii = np.minimum(j, h - 1), np.minimum(i, w - 1)
                    pixel = np.broadcast_to((e * h + jj) * w + ii, (n, g, b))
                    lands = None
                    if table:  # from position p the lane reads n0 = seq[p], n1 = seq[p + 1]
                        n1 = np.broadcast_to(seq[:, :, None, 1:], (n, g, b, seq.shape[2] - 1))
                        lands = self._land(e[..., None], jj[..., None], ii[..., None], seq[:, :, None, :-1], n1, h,
                                           w).astype(np.intp).reshape(-1)
                    steps.append((jj, ii, live, bool(live.all()), pixel, lands))
            self._walks[key] = steps
        return self._walks[key]

    def _striped(self, depth):
        """v017_cuda: every thread of a block replays the block's frozen stream (docs/simulator.md §2.3).

        A lane (env, block, thread) walks its work list in order and takes 3 normals a pixel, 2 where the pixel
        returns early, so where a pixel reads its normals depends on the pixels before it. The walk here is that
        loop with only what the position needs (where the shuffle lands, from `_work_list`, and the early flag
        there, from `_source`); the disparity of every pixel is then one batched step at the positions found."""
        n, h, w = depth.shape
        seq = self.frozen_normals(h, w)
        g, length = seq.shape[1], seq.shape[2]
        flat = seq.reshape(-1)
        du, early = self._source(depth)
        early_at = early.reshape(-1)
        e = np.arange(n)[:, None, None]
        lane = np.arange(n * g).reshape(n, g, 1)  # each (env, block)'s stream
        steps = self._work_list(h, w)
        b = steps[0][2].shape[2]
        start = lane * length  # each lane's stream in `flat`
        row = (lane * b + np.arange(b)[None, None, :]) * (length - 1)  # each lane's row of a step's `lands`
        pos = np.zeros((n, g, b), dtype=np.intp)  # each lane's place in its stream
        sources, places = [], []
        for jj, ii, live, all_live, _, lands in steps:
            if lands is not None:
                src = lands.take(row + pos)
            else:
                at = start + pos  # docs/simulator.md §2.3: same stream position -> same numbers in a block
                src = self._land(e, jj, ii, flat.take(at), flat.take(at + 1), h, w)
            sources.append(src)
            places.append(pos.copy())
            skip = early_at.take(src)  # docs/simulator.md §2.3: an early return skips its third draw
            pos += 3 - skip if all_live else live * (3 - skip)
        live = np.stack([st[2] for st in steps])
        src = np.stack(sources)[live]
        noise = (start + np.stack(places) + 2)[live]  # each pixel's n2
        out = np.zeros(n * h * w, dtype=np.float32)
        out[np.stack([st[4] for st in steps])[live]] = self._disparity(du.reshape(-1).take(src), early_at.take(src),
                                                                      flat.take(noise))
        return out.reshape(n, h, w)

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
