"""Depth camera against exact geometry (docs/simulator.md §1): pinhole with the HFOV across the width, planar z-depth,
misses read 0, habitat's clip and normalisation."""

import math

import numpy as np
import pytest
from geometry import box, room_mesh

from replicate.sim.camera import DepthCamera, camera_directions, postprocess_depth
from replicate.sim.raycast import RayScene

W, H, HFOV = 640, 360, 70.0
F = (W / 2) / math.tan(math.radians(HFOV / 2))  # 457.0 px
CAM_H = 0.88


def pixel_dirs_world(yaw, width=W, height=H, f=F):
    """(H, W, 3) world ray directions with unit forward component, written out by hand: camera frame -z forward,
    +x right, +y up, row 0 at the top; rotation by yaw about +y maps forward (0,0,-1) to (-sin, 0, -cos) and
    right (1,0,0) to (cos, 0, -sin)."""
    u = (np.arange(width) + 0.5 - width / 2) / f
    v = (np.arange(height) + 0.5 - height / 2) / f
    U, V = np.meshgrid(u, v)
    fw = np.array([-math.sin(yaw), 0.0, -math.cos(yaw)])
    rt = np.array([math.cos(yaw), 0.0, -math.sin(yaw)])
    up = np.array([0.0, 1.0, 0.0])
    return fw + U[..., None] * rt + (-V)[..., None] * up


def box_exit(origin, dirs, lo, hi):
    """Ray parameter where rays from inside the box [lo, hi] leave it, and which face (axis*2 + (0 lo | 1 hi))."""
    ts, faces = [], []
    for a in range(3):
        d = dirs[..., a]
        with np.errstate(divide="ignore", invalid="ignore"):
            t_hi = np.where(d > 0, (hi[a] - origin[a]) / d, np.inf)
            t_lo = np.where(d < 0, (lo[a] - origin[a]) / d, np.inf)
        ts += [t_lo, t_hi]
        faces += [2 * a, 2 * a + 1]
    ts = np.stack(ts, -1)
    return ts.min(-1), np.asarray(faces)[ts.argmin(-1)]


# ----------------------------------------------------------------------------------------------- intrinsics
def test_focal_length_and_fov_hand_values():
    assert F == pytest.approx(457.0, abs=0.05)
    assert math.degrees(2 * math.atan(180 / F)) == pytest.approx(43.0, abs=0.05)


def test_camera_directions_640x360():
    d = camera_directions(W, H, HFOV).reshape(H, W, 3)
    assert d.shape == (H, W, 3)
    np.testing.assert_array_equal(d[..., 2], -1.0)  # unit depth along the optical axis (-z)
    # the four pixels around the principal point sit half a pixel off it
    np.testing.assert_allclose(d[179, 319], [-0.5 / F, 0.5 / F, -1.0], atol=1e-7)
    np.testing.assert_allclose(d[180, 320], [0.5 / F, -0.5 / F, -1.0], atol=1e-7)
    np.testing.assert_allclose(d[179, 320], [0.5 / F, 0.5 / F, -1.0], atol=1e-7)
    # pixel pitch 1/f in both directions (square pixels): f = 457.0 px
    assert 1.0 / (d[0, 321, 0] - d[0, 320, 0]) == pytest.approx(457.0, abs=0.1)
    assert 1.0 / (d[100, 0, 1] - d[101, 0, 1]) == pytest.approx(457.0, abs=0.1)
    # the HFOV spans the width, edge to edge; row 0 is the top, column 0 the left
    left_edge = d[0, 0, 0] - 0.5 / F
    assert math.degrees(2 * math.atan(-left_edge)) == pytest.approx(70.0, abs=1e-4)
    top_edge = d[0, 0, 1] + 0.5 / F
    assert math.degrees(2 * math.atan(top_edge)) == pytest.approx(43.0, abs=0.05)
    assert d[0, 0, 0] < 0 < d[0, 0, 1] and d[-1, -1, 0] > 0 > d[-1, -1, 1]


def test_camera_directions_square_90deg():
    d = camera_directions(256, 256, 90.0).reshape(256, 256, 3)
    np.testing.assert_allclose(d[0, 0], [-127.5 / 128, 127.5 / 128, -1.0], atol=1e-6)  # f = 128 px


# ----------------------------------------------------------------------------------------------- planar depth
ROOM_W, ROOM_D, ROOM_H = 4.0, 6.0, 2.5
CENTRE = np.array([2.0, 0.0, 3.0])


@pytest.fixture(scope="module")
def room_camera():
    scene = RayScene()
    scene.add(room_mesh(ROOM_W, ROOM_D, 0.1, ROOM_H))
    return DepthCamera(scene, W, H, HFOV, CAM_H)


# yaw -> (distance to the facing wall, face index of that wall in box_exit's numbering)
FACING = {0.0: (3.0, 4), math.pi / 2: (2.0, 0), -math.pi / 2: (2.0, 1), math.pi: (3.0, 5)}


def test_planar_depth_facing_the_four_walls(room_camera):
    yaws = np.array(list(FACING))
    depth = room_camera.render(np.repeat(CENTRE[None], len(yaws), 0), yaws)
    assert depth.shape == (4, H, W) and depth.dtype == np.float32
    origin = CENTRE + [0.0, CAM_H, 0.0]
    for k, yaw in enumerate(yaws):
        dist, face = FACING[float(yaw)]
        t, which = box_exit(origin, pixel_dirs_world(yaw), np.zeros(3), np.array([ROOM_W, ROOM_H, ROOM_D]))
        wall = which == face
        assert wall.mean() > 0.5  # most of the image sees the facing wall
        # planar z-depth: every pixel on the facing wall reads its distance, not the (longer) ray length
        np.testing.assert_allclose(depth[k][wall], dist, atol=1e-4)
        corner = (0, 0)
        ray_len = dist * np.linalg.norm(pixel_dirs_world(yaw)[corner])
        if wall[corner]:
            assert ray_len > dist + 0.3 and depth[k][corner] == pytest.approx(dist, abs=1e-4)
        # and the whole image (floor, side walls, ceiling) matches the exact box exit
        np.testing.assert_allclose(depth[k], t, rtol=1e-4, atol=1e-4)


def test_thin_poles_project_at_f_offset_over_distance():
    scene = RayScene()
    half = 0.005
    poles = [(0.5, 1.5), (-0.8, 2.0)]  # (lateral offset to the right, forward distance) from an agent facing -z
    extra = [((CENTRE[0] + lat - half, 0.0, CENTRE[2] - dist - half), (CENTRE[0] + lat + half, ROOM_H,
                                                                        CENTRE[2] - dist + half))
             for lat, dist in poles]
    scene.add(room_mesh(ROOM_W, ROOM_D, 0.1, ROOM_H, extra=extra))
    cam = DepthCamera(scene, W, H, HFOV, CAM_H)
    depth = cam.render(CENTRE[None], [0.0])[0]
    row = depth[H // 2]
    for lat, dist in poles:
        expect_col = W / 2 + F * lat / dist  # continuous image x of the pole's axis
        near = np.abs(np.arange(W) + 0.5 - expect_col) < 6
        hit = near & (row < 2.9)  # the back wall is 3 m away
        assert 1 <= hit.sum() <= 5
        cols = np.flatnonzero(hit) + 0.5
        assert cols.mean() == pytest.approx(expect_col, abs=1.0)
        # the front face is at dist - half; a side face can add at most the pole's depth
        assert row[hit].min() == pytest.approx(dist - half, abs=1e-4)
        assert (row[hit] <= dist + half + 1e-4).all()
    # nothing else in the centre row but the two poles and the back wall at 3 m (whose ends at +-2 m show
    # outside |x - W/2| < f * 2/3, where the side walls are seen instead)
    others = np.abs(np.arange(W) + 0.5 - W / 2) < F * 2 / 3 - 1
    for lat, dist in poles:
        others &= np.abs(np.arange(W) + 0.5 - (W / 2 + F * lat / dist)) >= 6
    np.testing.assert_allclose(row[others], 3.0, atol=1e-4)


@pytest.mark.parametrize("sensor_height", [0.88, 1.25])
def test_floor_planar_depth(sensor_height):
    scene = RayScene()
    scene.add(room_mesh(8.0, 8.0, 0.1, ROOM_H))
    cam = DepthCamera(scene, W, H, HFOV, sensor_height)
    pos = np.array([4.0, 0.0, 7.0])  # facing -z: back wall 7 m ahead, side walls 4 m either side
    depth = cam.render(pos[None], [0.0])[0]
    checked = 0
    for v in range(H // 2, H):
        tan_below = (v + 0.5 - H / 2) / F  # the row's angle below the optical axis
        d = sensor_height / tan_below  # where the row's rays meet the floor, along the axis
        # all columns see the floor if its lateral extent d * tan(35 deg) is inside the side walls
        if d < 7.0 - 1e-3 and d * (W / 2) / F < 4.0 - 1e-3:
            np.testing.assert_allclose(depth[v], d, rtol=1e-5, atol=1e-5)  # the same in every column: planar
            checked += 1
    assert checked >= 40


# ----------------------------------------------------------------------------------------------- misses
def _wall_segment(x_lo=-0.5, x_hi=0.5, z=-2.0):
    return box((x_lo, 0.0, z - 0.1), (x_hi, 2.0, z))


def test_misses_read_zero():
    scene = RayScene()
    scene.add(_wall_segment())
    cam = DepthCamera(scene, W, H, HFOV, CAM_H)
    for offset in (0.0, 1000.0):
        if offset:
            scene.add(_wall_segment(), offset_x=offset)  # the same wall in a second scene changes nothing
        depth = cam.render(np.zeros((1, 3)), [0.0])[0]
        assert np.isfinite(depth).all()
        u = np.abs(np.arange(W) + 0.5 - W / 2) / F  # lateral x at 2 m is 2u; the wall spans |x| <= 0.5
        on, off = u < 0.25 - 2 / F, u > 0.25 + 2 / F
        np.testing.assert_allclose(depth[:, on], 2.0, atol=1e-4)  # every row: y = 0.88 -+ 0.79 is on the wall
        #   (y in [0, 2])
        np.testing.assert_array_equal(depth[:, off], 0.0)


def test_hits_in_another_scene_read_zero():
    scene = RayScene()
    # scene A (offset 0): a wall segment 2 m ahead of an agent facing +x, to its right (+z)
    scene.add(box((2.0, 0.0, 0.5), (2.1, 1.5, 1.5)))
    # scene B (offset 1000): a large wall at local x in [-3, -2], i.e. world x in [997, 998], in A's line of sight
    b = scene.add(box((-3.0, -50.0, -50.0), (-2.0, 50.0, 50.0)), offset_x=1000.0)
    assert scene.offsets[b] == 1000.0
    cam = DepthCamera(scene, W, H, HFOV, CAM_H)
    centre = (slice(H // 2 - 5, H // 2 + 5), slice(W // 2 - 5, W // 2 + 5))
    yaw_px = -math.pi / 2  # faces +x; right = +z
    # bare raycasting: the ray from A travels on and hits B at x = 997 (planar depth 997)
    t = scene.cast(cam.rays(np.zeros((1, 3)), np.array([yaw_px]), np.zeros(1)))["t_hit"].reshape(H, W)
    np.testing.assert_allclose(t[centre], 997.0, rtol=1e-5)
    # agents in A and B rendered in one call: each sees only its own scene
    positions = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])  # local positions
    depth = cam.render(positions, [yaw_px, math.pi / 2], offsets_x=[0.0, 1000.0])
    np.testing.assert_array_equal(depth[0][centre], 0.0)  # B's wall is another scene: a miss
    col = int(W / 2 + F * 1.0 / 2.0)  # A's wall (z = 1 at 2 m) is seen, at planar depth 2
    np.testing.assert_allclose(depth[0][H // 2, col - 20:col + 20], 2.0, atol=1e-4)
    np.testing.assert_allclose(depth[1], 2.0, atol=1e-3)  # B's agent at world x 1000 facing -x: its wall at 2 m


# ----------------------------------------------------------------------------------------------- postprocessing
def test_postprocess_depth_values_and_shape():
    raw = np.array([[0.0, 0.1, 5.05, 10.0, 12.0]], np.float32)
    out = postprocess_depth(raw)
    assert out.shape == (1, 5, 1) and out.dtype == np.float32
    np.testing.assert_allclose(out[..., 0], [[0.0, 0.0, 0.5, 1.0, 1.0]], atol=1e-6)
    metres = postprocess_depth(raw, normalize=False)
    assert metres.shape == (1, 5, 1)
    np.testing.assert_allclose(metres[..., 0], [[0.1, 0.1, 5.05, 10.0, 10.0]], atol=1e-6)
    # batch shape (N, H, W) -> (N, H, W, 1)
    assert postprocess_depth(np.zeros((2, 3, 4), np.float32)).shape == (2, 3, 4, 1)
    # other limits (HC2019: 0 / 10 m)
    np.testing.assert_allclose(postprocess_depth(np.array([0.0, 2.5]), 0.0, 10.0)[..., 0], [0.0, 0.25])


def test_the_raycast_thread_count_changes_no_depth():
    """RayScene.threads (the trainer sets train.threads, docs/performance.md §3) only splits the rays between
    threads: one thread and all cores give the same depth bit for bit."""
    scene = RayScene()
    scene.add(room_mesh(6.0, 6.0))
    cam = DepthCamera(scene, 64, 48, HFOV, CAM_H)
    poses = np.array([[1.0, 0.0, 1.5], [3.0, 0.0, 3.0], [5.2, 0.0, 0.7]]), np.array([0.3, -2.0, 3.1])
    depth = {}
    for threads in (0, 1):
        scene.threads = threads
        depth[threads] = cam.render(*poses).copy()
    assert depth[0].min() > 0 and np.array_equal(depth[0], depth[1])
