"""Redwood depth noise (docs/simulator.md §2) on synthetic tables with hand-computed expectations.

The real table is third-party data and never in the repo: `test_real_table_constant_planes` reads it from
$REPLICATE_REDWOOD_TABLE (or a data folder the development machines keep beside the clone), and skips when it is
absent.
"""

import hashlib
import os
import pathlib
import warnings

import numpy as np
import pytest

from replicate.errors import KitError
from replicate.sim import redwood as R
from replicate.sim.redwood import RedwoodNoise, load_redwood_table, resolve_table_path

K = 35.130 * 8.0  # docs/simulator.md §2.2 step 5: output = 35.130·8 / q


def Q(d, f=1.0):
    """Noise-free output of one pixel at depth d with factor f (docs/simulator.md §2.2 step 5, m = 0)."""
    return K / round(K * f / d)


def noise(mode, table, m=0.0, n=1, seed=0):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the no-table warning is tested on its own
        return RedwoodNoise(mode, table, m, n, seed)


def ones_table(c=1.0):
    return np.full((80, 400), c, np.float32)


def frame_table():
    """Ones, zeros exactly in the always-zero cells of docs/simulator.md §2.1 "Contents"."""
    t = np.ones((80, 80, 5), np.float32)  # T[cy, cx, bin]
    t[[0, 1, 78, 79]] = 0  # cell rows 0, 1, 78, 79
    t[:, [0, 76, 77, 78, 79]] = 0  # cell columns 0 and 76-79
    t[2, 55:] = 0  # row 2 at columns 55-79
    assert (t[..., 0] == 0).sum() == 721  # docs/simulator.md §2.1: 721 of 6,400 cells
    return t.reshape(80, 400)


def wall(d, h=64, w=64, n=1):
    return np.full((n, h, w), d, np.float32)


RNG = np.random.default_rng(0)


@pytest.mark.parametrize("mode", ["fixed", "v017_cpu", "v017_cuda"])
def test_flat_wall_all_ones_m0(mode):
    out = noise(mode, ones_table())(wall(2.0), RNG)
    assert out.dtype == np.float32 and out.shape == (1, 64, 64)
    np.testing.assert_allclose(out, K / round(K / 2.0), rtol=1e-6)  # = 281.04 / 141
    assert out[0, 0, 0] == pytest.approx(1.993191, abs=1e-6)


def test_constant_factor_and_range_cut():
    # Each 2×2 block holds one depth; f = c everywhere; m = 0.
    c = 0.97
    ds = [0.3, 0.77, 1.5, 2.0, 3.3, 4.9, 7.25, 9.9, 9.999, 10.0, 12.0, np.inf, 0.0]
    depth = np.repeat(np.array(ds, np.float32), 2)[None, None, :].repeat(4, axis=1)  # (1, 4, 26)
    for mode in ("fixed", "v017_cpu", "v017_cuda"):
        out = noise(mode, ones_table(c))(depth, RNG)[0]
        for k, d in enumerate(ds):
            exp = Q(float(np.float32(d)), c) if 0 < d < 10 else 0.0  # docs/simulator.md §2.2 step 3: d >= 10 -> 0
            np.testing.assert_allclose(out[:, 2 * k:2 * k + 2], exp, rtol=1e-6, err_msg=f"{mode} d={d}")


def test_bin_interpolation():
    # Bins (1, 3, 5, 7, 9 m) hold 0.9, 0.95, 1.0, 1.05, 1.1 in every cell: linear between centres, flat outside.
    t = np.tile(np.array([0.9, 0.95, 1.0, 1.05, 1.1], np.float32), (80, 80)).reshape(80, 400)
    cases = {0.5: 0.9, 2.0: 0.925, 3.0: 0.95, 4.0: 0.975, 6.0: 1.025, 8.0: 1.075, 9.5: 1.1}
    hand = {0.5: K / 506, 4.0: K / 69, 9.5: K / 33, 2.0: K / 130}  # round(505.87), round(68.50), ...
    depth = np.concatenate([wall(d, 8, 8) for d in cases], axis=2)
    out = noise("fixed", t)(depth, RNG)[0]
    for k, (d, f) in enumerate(cases.items()):
        np.testing.assert_allclose(out[:, 8 * k:8 * k + 8], Q(d, f), rtol=1e-6, err_msg=f"d={d}")
        if d in hand:
            assert Q(d, f) == pytest.approx(hand[d], rel=1e-12)


def test_top_left_downsampling():
    # A pixel checkerboard (2 m on even i+j, 4 m on odd): every 2×2 block's top-left is 2 m.
    j, i = np.mgrid[0:16, 0:24]
    board = np.where((i + j) % 2 == 0, 2.0, 4.0).astype(np.float32)[None]
    np.testing.assert_allclose(noise("fixed", ones_table())(board, RNG), Q(2.0), rtol=1e-6)
    # Distinct depths: pixel (j, i) shows the top-left pixel of its block.
    ramp = (1.0 + 0.05 * j + 0.01 * i).astype(np.float32)
    out = noise("fixed", ones_table())(ramp[None], RNG)[0]
    exp = np.vectorize(lambda jj, ii: Q(float(ramp[jj - jj % 2, ii - ii % 2])))(j, i)
    np.testing.assert_allclose(out, exp, rtol=1e-6)


def _mask(h, w, rows=(), cols=(), blocks=()):
    m = np.zeros((h, w), bool)
    for r in rows:
        m[r, :] = True
    for c in cols:
        m[:, c] = True
    for r, c in blocks:
        m[r, c] = True
    return m


def test_zero_frame_640x360():
    # docs/simulator.md §2.2: rows 0-8 and 351-359, columns 0-7 and 608-639, plus rows 9-13 at columns 440-607.
    exp = _mask(360, 640, rows=[slice(0, 9), slice(351, 360)], cols=[slice(0, 8), slice(608, 640)],
                blocks=[(slice(9, 14), slice(440, 608))])
    assert exp.sum() == 26040 and round(exp.mean() * 100, 1) == 11.3
    out = noise("fixed", frame_table())(wall(2.0, 360, 640), RNG)[0]
    np.testing.assert_array_equal(out == 0, exp)
    # Misindexed view: view cell cx reads elements 4cx..4cx+4 = true cells (4cx + k)//5 of the same row.
    # 1 m reads only k = 0: zero for cx in {0, 1} (columns 0-15) and, in cell row 2, cx >= 69 (columns 552+).
    # 2 m mixes k = 0, 1 half-half: zero only if both are zero, so cx = 1 (cells 0 | 1) is no longer zero.
    mis = noise("v017_cpu", frame_table())
    for d, cols, n_zero in [(1.0, slice(0, 16), 17432), (2.0, slice(0, 8), 14696)]:
        exp = _mask(360, 640, rows=[slice(0, 9), slice(351, 360)], cols=[cols],
                    blocks=[(slice(9, 14), slice(552, 640))])
        assert exp.sum() == n_zero  # 7.6 % and 6.4 % of docs/simulator.md §2.3's table
        np.testing.assert_array_equal(mis(wall(d, 360, 640), RNG)[0] == 0, exp, err_msg=f"d={d}")


def test_zero_frame_128x128():
    # ys = int(y/127·479 + 0.5), cy = ys//6: cy <= 1 for y <= 3 (3·479/127 + 0.5 = 11.8), cy >= 78 for
    # y >= 124 (123·479/127 = 463.9 < 467.5), cy = 2 only for y = 4.  xs = int(x/127·639 + 0.5), cx = xs//8:
    # cx = 0 for x <= 1, cx >= 76 for x >= 121 (120·639/127 = 603.8 < 607.5), cx >= 55 for x >= 88 (87.35).
    exp = _mask(128, 128, rows=[slice(0, 4), slice(124, 128)], cols=[slice(0, 2), slice(121, 128)],
                blocks=[(4, slice(88, 121))])
    out = noise("fixed", frame_table())(wall(5.0, 128, 128), RNG)[0]
    np.testing.assert_array_equal(out == 0, exp)


@pytest.mark.parametrize("mode", ["fixed", "v017_cpu", "v017_cuda"])
def test_which_table_element_is_read(mode):
    # One zero at flat element 400·40 + 4·30 = 16120. Correct view: cell (40, 24), bin 0 (16120 = 400·40 + 5·24).
    # Misindexed view flat[cy·400 + 4·cx + k]: cell (40, 30) at k = 0, and cell (40, 29) at k = 4.
    # At 640×360 cell row 40 is image rows 180-183 (ys in 240..245) and cell column cx is columns 8cx..8cx+7.
    t = ones_table()
    t.ravel()[400 * 40 + 4 * 30] = 0.0
    nm = noise(mode, t)
    cell = {"fixed": {0.5: 24, 9.5: None}, "v017_cpu": {0.5: 30, 9.5: 29}}[
        "fixed" if mode == "fixed" else "v017_cpu"]
    for d, cx in cell.items():  # 0.5 m reads bin 0 only, 9.5 m bin 4 only
        exp = np.zeros((360, 640), bool)
        if cx is not None:
            exp[180:184, 8 * cx:8 * cx + 8] = True
        np.testing.assert_array_equal(nm(wall(d, 360, 640), RNG)[0] == 0, exp, err_msg=f"d={d}")
    # 2 m mixes bins 0 and 1 half-half: the misindexed cell (40, 30) gets f = 0.5, so 2 m reads as 4.015 m.
    out = nm(wall(2.0, 360, 640), RNG)[0]
    if mode == "fixed":
        np.testing.assert_allclose(out[180:184, 192:200], Q(2.0, 0.5), rtol=1e-6)  # cell (40, 24) bin 0
    else:
        np.testing.assert_allclose(out[180:184, 240:248], K / 70, rtol=1e-6)  # round(281.04·0.5/2) = 70
        np.testing.assert_allclose(out[180:184, 232:240], Q(2.0), rtol=1e-6)  # cx = 29 reads k = 0, 1 only


def test_off_mode_returns_copy():
    d = RNG.uniform(0, 12, (2, 8, 8)).astype(np.float32)
    out = RedwoodNoise("off", None, num_envs=2)(d, RNG)
    np.testing.assert_array_equal(out, d)
    assert out is not d and out.dtype == np.float32


def test_no_table_warns_once(monkeypatch):
    monkeypatch.setattr(R, "_warned_no_table", False)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        nm = RedwoodNoise("fixed", None, multiplier=0.0)
        RedwoodNoise("v017_cuda", None)
    assert len(rec) == 1
    msg = str(rec[0].message)
    assert "sim.redwood_table" in msg and R.REDWOOD_ENV_VAR in msg and "11.3" in msg
    # f = 1: no zero frame, the rest of the model still runs.
    np.testing.assert_allclose(nm(wall(2.0, 36, 64), RNG), Q(2.0), rtol=1e-6)
    assert np.all(nm(wall(12.0, 36, 64), RNG) == 0)


def test_bad_input_raises():
    with pytest.raises(KitError, match="v017_cuda"):
        RedwoodNoise("v017", ones_table())
    with pytest.raises(KitError):
        RedwoodNoise("fixed", np.ones((80, 80, 5), np.float32))
    with pytest.raises(KitError):
        RedwoodNoise("fixed", ones_table(), multiplier=-1.0)
    nm = noise("fixed", ones_table(), n=2)
    with pytest.raises(KitError, match="num_envs=2"):
        nm(wall(2.0), RNG)
    with pytest.raises(KitError):
        nm(-wall(2.0, n=2), RNG)
    with pytest.raises(KitError):
        nm(np.full((2, 8, 8), np.nan, np.float32), RNG)


def test_load_and_resolve(tmp_path, monkeypatch):
    good = tmp_path / "t.npy"
    np.save(good, ones_table(0.9))
    np.testing.assert_array_equal(load_redwood_table(good), ones_table(0.9))
    bad = {"shape.npy": np.ones((80, 80, 5), np.float32), "dtype.npy": np.ones((80, 400)),
           "object.npy": np.array([{"a": 1}], dtype=object)}
    for name, arr in bad.items():
        np.save(tmp_path / name, arr, allow_pickle=True)
    (tmp_path / "junk.npy").write_bytes(b"not a numpy file")
    for name in [*bad, "junk.npy", "missing.npy"]:
        with pytest.raises(KitError, match=name):
            load_redwood_table(tmp_path / name)
    monkeypatch.setenv(R.REDWOOD_ENV_VAR, str(good))
    assert resolve_table_path("/cfg/t.npy") == pathlib.Path("/cfg/t.npy")
    assert resolve_table_path(None) == good
    monkeypatch.delenv(R.REDWOOD_ENV_VAR)
    assert resolve_table_path(None) is None


def test_cuda_noise_is_frozen_and_per_env():
    d = RNG.uniform(0.5, 9.0, (1, 64, 64)).astype(np.float32).repeat(2, axis=0)
    cuda = noise("v017_cuda", frame_table(), m=1.0, n=2, seed=3)
    a = cuda(d, np.random.default_rng(1))
    np.testing.assert_array_equal(a, cuda(d, np.random.default_rng(2)))  # frozen in time, rng unused
    np.testing.assert_array_equal(a, noise("v017_cuda", frame_table(), m=1.0, n=2, seed=3)(d, RNG))
    assert not np.array_equal(a[0], a[1])  # each env its own pattern
    assert not np.array_equal(a, noise("v017_cuda", frame_table(), m=1.0, n=2, seed=4)(d, RNG))
    fixed = noise("fixed", frame_table(), m=1.0, n=2)
    assert not np.array_equal(fixed(d, RNG), fixed(d, RNG))  # fresh noise every call


def test_cuda_row_striping():
    # 128×128: G = 16 blocks, B = 32 threads; column i = t + 32c. Depth depends on the row only and stays
    # in (0, 10) m, so no pixel returns early: all threads of a block read the same numbers at the same
    # work-list position, i.e. out[j, 32c + t] is the same for all t.
    h = w = 128
    rows = (1.0 + 0.125 * (np.arange(h) // 2)).astype(np.float32)
    d = np.repeat(rows[:, None], w, axis=1)[None]
    out = noise("v017_cuda", None, m=8.0)(d, RNG)[0].reshape(h, 4, 32)
    assert np.all(out == out[:, :, :1])
    assert not np.allclose(out[:, :, 0], np.array([Q(float(r)) for r in rows])[:, None])  # the noise acted
    iid = noise("fixed", None, m=8.0)(d, RNG)[0].reshape(h, 4, 32)
    assert not np.all(iid == iid[:, :, :1])


def _ref_pixel(gt, j, i, n0, n1, n2, flat, stride, m):
    """One pixel of docs/simulator.md §2.2, written out in scalar Python; returns (output, skipped n2)."""
    h, w = gt.shape
    y = int(min(max(j + 0.25 * m * n0, 0.0), h - 1) + 0.5)
    x = int(min(max(i + 0.25 * m * n1, 0.0), w - 1) + 0.5)
    d = float(gt[y - y % 2, x - x % 2])
    if d >= 10.0:
        return 0.0, True
    cx, cy = int(x / (w - 1) * 639 + 0.5) // 8, int(y / (h - 1) * 479 + 0.5) // 6
    i2 = int((d + 1) / 2)
    i1 = i2 - 1
    a = (d - (2 * i1 + 1)) / 2
    base = cy * 400 + stride * cx
    f = (1 - a) * flat[base + min(max(i1, 0), 4)] + a * flat[base + min(i2, 4)]
    if f < 1e-5 or d / f == 0.0:
        return 0.0, True
    q = round((35.130 / (d / f) + 0.027778 * m * n2) * 8)
    return (K / q if q > 1e-5 else 0.0), False


def _odd_case():
    rng = np.random.default_rng(11)
    t = rng.uniform(0.85, 1.15, (80, 80, 5)).astype(np.float32)
    t[rng.random((80, 80)) < 0.2] = 0.0  # zero cells: f = 0 returns early
    d = rng.uniform(0.2, 9.5, (2, 19, 13)).astype(np.float32)
    d[rng.random(d.shape) < 0.15] = 11.0  # beyond the range cut
    d[rng.random(d.shape) < 0.1] = 0.0  # misses
    return t.reshape(80, 400), d


def test_cuda_matches_kernel_loops():
    # The v0.1.7 kernel written as loops: block b takes rows b, b+G, ...; thread t columns t, t+B, ...;
    # each thread replays its block's stream and skips n2 after an early return.
    t, d = _odd_case()
    m = 3.0
    nm = noise("v017_cuda", t, m=m, n=2, seed=5)
    out = nm(d, RNG)
    g, b = R.launch_geometry(19, 13)
    assert (g, b) == (2, 3)
    seq = nm.frozen_normals(19, 13)
    ref = np.full(d.shape, -1.0)
    for e in range(2):
        for blk in range(g):
            for thr in range(b):
                p = 0
                for j in range(blk, 19, g):
                    for i in range(thr, 13, b):
                        s = seq[e, blk]
                        ref[e, j, i], skipped = _ref_pixel(d[e], j, i, s[p], s[p + 1], s[p + 2], t.ravel(), 4, m)
                        p += 2 if skipped else 3
    assert np.all(ref >= 0)
    np.testing.assert_allclose(out, ref, rtol=1e-6)


# sha256 of two calls' output bytes on _grid_case(), by the per-pixel code that made the grid v2's realistic cells
# (commit 65f7596 and before): a faster path must give the same bytes, not only close values
GRID_V2_BYTES = {"v017_cuda": "6785929bfcfeefb81b4bb60acbd6e511d17eba28e41c38d9643aa2d2b5a37772",
                 "fixed": "c92a6e7a56a0b9bd16149e1bdcc37fb372f304d9c9181bbbf58e2442fe52df01",
                 "v017_cpu": "0a13eb2d0a43527f1d7bc391a190ed9a8a65be7c6101184b239af01f5c58ce46"}


def _grid_case():
    """The grid's shape (8 envs of 64×64), a table with 20 % zero cells, depth with misses and > 10 m."""
    rng = np.random.default_rng(11)
    t = rng.uniform(0.85, 1.15, (80, 80, 5)).astype(np.float32)
    t[rng.random((80, 80)) < 0.2] = 0.0
    r = np.random.default_rng(3)
    d = r.uniform(0.0, 12.0, (8, 64, 64)).astype(np.float32)
    d[r.random(d.shape) < 0.05] = 0.0
    return t.reshape(80, 400), d


@pytest.mark.parametrize("mode", sorted(GRID_V2_BYTES))
def test_every_mode_gives_the_bytes_the_grid_v2_cells_were_made_with(mode):
    t, d = _grid_case()
    nm = noise(mode, t, m=1.0, n=8, seed=5)
    out = b"".join(nm(d, np.random.default_rng(9)).tobytes() for _ in range(2))
    assert hashlib.sha256(out).hexdigest() == GRID_V2_BYTES[mode]


def test_cuda_walk_with_and_without_its_landing_table_is_the_same(monkeypatch):
    """Frames whose landing table would pass WALK_TABLE shuffle at each step instead: the same bytes."""
    for t, d in (_odd_case(), _grid_case()):
        fast = noise("v017_cuda", t, m=3.0, n=d.shape[0], seed=5)(d, RNG)
        with monkeypatch.context() as mp:
            mp.setattr(R, "WALK_TABLE", 0)
            nm = noise("v017_cuda", t, m=3.0, n=d.shape[0], seed=5)
            slow = nm(d, RNG)
            assert all(st[-1] is None for st in nm._work_list(*d.shape[1:]))  # the table was not made
        assert fast.tobytes() == slow.tobytes()


@pytest.mark.parametrize("mode,stride", [("fixed", 5), ("v017_cpu", 4)])
def test_iid_modes_match_scalar_reference(mode, stride):
    # fixed / v017_cpu draw rng.standard_normal((3, N, H, W), float32) (module docstring).
    t, d = _odd_case()
    m = 3.0
    out = noise(mode, t, m=m, n=2)(d, np.random.default_rng(9))
    z = np.random.default_rng(9).standard_normal((3, *d.shape), dtype=np.float32)
    ref = np.zeros(d.shape)
    for e, j, i in np.ndindex(*d.shape):
        ref[e, j, i] = _ref_pixel(d[e], j, i, z[0, e, j, i], z[1, e, j, i], z[2, e, j, i], t.ravel(), stride, m)[0]
    np.testing.assert_allclose(out, ref, rtol=1e-6)


@pytest.mark.parametrize("axis", [0, 1])
def test_shuffle_std(axis):
    # m = 8: shift std 0.25·8 = 2 px. Depth encodes the column pair (x//2) mod 10 as disparity levels
    # 5, 7, ..., 23 (2 units apart, vs disparity noise 0.22 and steps 1/8), so each output names its source
    # pair. The observed shift (x − x mod 2) − i adds rounding (var 1/12) and the parity drop (var 1/4).
    s = 2.0
    n_pix, n_other = 400, 64
    levels = 5.0 + 2.0 * np.arange(10)
    line = (35.130 / levels[(np.arange(n_pix) // 2) % 10]).astype(np.float32)
    img = np.repeat(line[None, :], n_other, axis=0)
    img = img if axis == 1 else img.T.copy()
    out = noise("fixed", None, m=4 * s)(img[None], np.random.default_rng(21))[0]
    out = out if axis == 1 else out.T
    lvl = np.abs(35.130 / out[..., None] - levels).argmin(axis=-1)
    i = np.arange(n_pix)[None, :]
    pair_off = (lvl - (i // 2)) % 10
    pair_off = np.where(pair_off >= 5, pair_off - 10, pair_off)
    shift = (2 * (i // 2 + pair_off) - i)[:, 16:-16].ravel()  # away from the clipped edges
    n = shift.size
    exp_std = np.sqrt(s * s + 1 / 12 + 1 / 4)
    assert abs(shift.mean() + 0.5) < 4 * exp_std / np.sqrt(n)
    assert abs(shift.std() - exp_std) < 4 * exp_std / np.sqrt(2 * n)


def _real_table_path():
    env = os.environ.get(R.REDWOOD_ENV_VAR)
    root = pathlib.Path(__file__).resolve().parents[1]
    return pathlib.Path(env) if env else root.parent / "shared" / "data" / "redwood-depth-dist-model.npy"


@pytest.mark.skipif(not _real_table_path().is_file(), reason="real Redwood table not available")
def test_real_table_constant_planes():
    # docs/simulator.md §2.3 "Effect on constant planes" (640×360, m = 1).
    path = _real_table_path()
    assert hashlib.md5(path.read_bytes()).hexdigest() == "7ca5054fd9caaf0eba23512fd1bd48fa"
    table = load_redwood_table(path)
    expected = {  # plane: (zero %, std m) correct, (zero %, std m) misindexed
        1.0: ((11.3, 0.003), (7.6, 0.022)),
        2.0: ((11.3, 0.014), (6.4, 0.23)),
        6.0: ((11.3, 0.165), (6.4, 0.15)),
    }
    rng = np.random.default_rng(0)
    for k, mode in enumerate(["fixed", "v017_cpu"]):
        nm = RedwoodNoise(mode, table, 1.0)
        for d, exp in expected.items():
            out = nm(wall(d, 360, 640), rng)[0]
            zero_pct, std = exp[k]
            half_unit = 0.5 * 10.0 ** -(len(repr(std).split(".")[1]))  # the table's rounding
            assert abs(100 * (out == 0).mean() - zero_pct) <= 0.05 + 0.02, (mode, d)
            assert abs(out[out > 0].std() - std) <= half_unit + 0.03 * std, (mode, d, out[out > 0].std())


def test_the_old_paper_alias_is_gone():
    with pytest.raises(KitError, match="v017_cuda"):
        RedwoodNoise("paper", np.ones((80, 400), np.float32), 1.0, num_envs=1, seed=5)
