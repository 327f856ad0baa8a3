"""Sensor conventions of docs/simulator.md §4.4 on hand-computed poses."""

import math

import numpy as np
import pytest

from replicate.errors import KitError
from replicate.task import sensors as S

ORIGIN = np.zeros(3)


def M(c):  # docs/simulator.md §4.4: start-frame displacement of an agent-frame move at heading c
    return np.array([[math.cos(c), math.sin(c)], [-math.sin(c), math.cos(c)]])


def fwd_right(yaw):  # kit convention, written out independently of the module
    return np.array([-math.sin(yaw), 0.0, -math.cos(yaw)]), np.array([math.cos(yaw), 0.0, -math.sin(yaw)])


def test_yaw0_cartesian():
    # yaw 0 faces -z, +x is right: goal (1, 0, -2) is 2 m ahead and 1 m right.
    np.testing.assert_allclose(S.pointgoal(ORIGIN, 0.0, [1.0, 0.0, -2.0]), [2.0, 1.0])
    np.testing.assert_allclose(S.to_start_frame(ORIGIN, 0.0, [0.0, 5.0, 0.0]), [0.0, 0.0], atol=1e-12)  # height ignored


def test_yaw90_faces_minus_x():
    yaw = math.pi / 2  # turned left 90 deg: faces -x, right is -z
    np.testing.assert_allclose(S.pointgoal(ORIGIN, yaw, [-2.0, 0.0, 1.0]), [2.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(S.pointgoal(ORIGIN, yaw, [0.0, 0.0, -3.0]), [0.0, 3.0], atol=1e-12)


def test_offset_start_and_yaw180():
    start = np.array([1.0, 0.2, 1.0])
    # yaw pi faces +z, right is -x; goal 2 m along +z and 1 m along +x = 2 ahead, 1 left.
    np.testing.assert_allclose(S.pointgoal(start, math.pi, [2.0, 0.2, 3.0]), [2.0, -1.0], atol=1e-12)


def test_polar_sign_convention():
    # Goal to the LEFT (yaw 0: -x) gives a POSITIVE angle; to the right, negative; ahead, zero.
    left = S.pointgoal(ORIGIN, 0.0, [-1.0, 0.0, -1.0], coords="polar")
    np.testing.assert_allclose(left, [math.sqrt(2), math.pi / 4])
    right = S.pointgoal(ORIGIN, 0.0, [1.0, 0.0, -1.0], coords="polar")
    np.testing.assert_allclose(right, [math.sqrt(2), -math.pi / 4])
    np.testing.assert_allclose(S.pointgoal(ORIGIN, 0.0, [0.0, 0.0, -3.0], coords="polar"), [3.0, 0.0], atol=1e-12)
    with pytest.raises(KitError):
        S.pointgoal(ORIGIN, 0.0, [0.0, 0.0, -3.0], coords="spherical")


def test_compass_ccw_positive_and_wrapped():
    assert S.compass(0.0, math.radians(30)) == pytest.approx(math.radians(30))  # turned left by 30 deg
    assert S.compass(0.0, -math.radians(30)) == pytest.approx(-math.radians(30))
    assert S.compass(math.radians(170), math.radians(-170)) == pytest.approx(math.radians(20))
    assert S.wrap_angle(math.pi) == pytest.approx(math.pi)
    assert S.wrap_angle(-math.pi) == pytest.approx(math.pi)  # (-pi, pi]
    assert S.wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert S.wrap_angle(0.0) == 0.0


def test_gps_hand_case():
    # Start yaw 90 deg (faces -x): moving to (-1, 0, 0) is 1 m forward.
    np.testing.assert_allclose(S.gps(ORIGIN, math.pi / 2, [-1.0, 0.0, 0.0]), [1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(S.gps(ORIGIN, 0.0, ORIGIN), [0.0, 0.0])


def test_delta_gps_identity():
    rng = np.random.default_rng(0)
    for _ in range(20):
        start, start_yaw = rng.normal(size=3), rng.uniform(-math.pi, math.pi)
        pos, yaw = rng.normal(size=3), rng.uniform(-math.pi, math.pi)
        f, r = rng.normal(size=2)
        fw, rt = fwd_right(yaw)
        new = pos + f * fw + r * rt  # agent-frame motion (f forward, r right)
        c = S.compass(start_yaw, yaw)
        dgps = S.gps(start, start_yaw, new) - S.gps(start, start_yaw, pos)
        np.testing.assert_allclose(dgps, M(c) @ [f, r], atol=1e-12)


def test_agent_frame_goal_identity():
    rng = np.random.default_rng(1)
    for _ in range(20):
        start, start_yaw = rng.normal(size=3), rng.uniform(-math.pi, math.pi)
        pos, yaw, goal = rng.normal(size=3), rng.uniform(-math.pi, math.pi), rng.normal(size=3)
        c = S.compass(start_yaw, yaw)
        rel = S.pointgoal(start, start_yaw, goal) - S.gps(start, start_yaw, pos)
        np.testing.assert_allclose(S.pointgoal_with_gps(start, start_yaw, goal, pos), rel, atol=1e-12)
        rot = np.array([[math.cos(c), -math.sin(c)], [math.sin(c), math.cos(c)]])
        np.testing.assert_allclose(S.pointgoal_with_gps_compass(pos, yaw, goal), rot @ rel, atol=1e-12)


def test_pointgoal_with_gps_compass_polar():
    # Agent at (1, 0, 0) facing -x (yaw 90 deg); goal at the origin is 1 m straight ahead.
    np.testing.assert_allclose(S.pointgoal_with_gps_compass([1.0, 0.0, 0.0], math.pi / 2, ORIGIN, "polar"), [1.0, 0.0],
                               atol=1e-12)


def test_quaternion_round_trip():
    assert S.yaw_to_quaternion(0.0) == [0.0, 0.0, 0.0, 1.0]
    q = S.yaw_to_quaternion(math.pi / 2)
    np.testing.assert_allclose(q, [0.0, math.sqrt(0.5), 0.0, math.sqrt(0.5)])
    for yaw in np.linspace(-math.pi + 1e-6, math.pi, 13):
        assert S.quaternion_to_yaw(S.yaw_to_quaternion(yaw)) == pytest.approx(yaw, abs=1e-12)
    assert S.quaternion_to_yaw([0.0, -1.0, 0.0, 0.0]) == pytest.approx(math.pi)  # same as +pi rotation
    assert S.quaternion_to_yaw([0.0, 2.0, 0.0, 2.0]) == pytest.approx(math.pi / 2)  # unnormalized ok


def test_quaternion_general_uses_forward_vector():
    # Yaw 40 deg followed (in the body frame) by a 20 deg pitch about x: forward keeps its heading.
    yaw, pitch = math.radians(40), math.radians(20)
    qy = np.array([0.0, math.sin(yaw / 2), 0.0, math.cos(yaw / 2)])
    qx = np.array([math.sin(pitch / 2), 0.0, 0.0, math.cos(pitch / 2)])

    def mul(a, b):  # Hamilton product, [x, y, z, w]
        ax, ay, az, aw = a
        bx, by, bz, bw = b
        return [aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz]

    assert S.quaternion_to_yaw(mul(qy, qx)) == pytest.approx(yaw)
    with pytest.raises(KitError):
        S.quaternion_to_yaw([math.sin(math.pi / 4), 0.0, 0.0, math.cos(math.pi / 4)])  # forward points up
    with pytest.raises(KitError):
        S.quaternion_to_yaw([0.0, 0.0, 0.0])


def test_bad_position():
    with pytest.raises(KitError):
        S.gps([0.0, 0.0], 0.0, ORIGIN)


def test_from_start_frame_inverts_the_gps_by_hand():
    # start at (1, 0, 2) facing +x (yaw -90 deg: forward = (1, 0, 0), right = (0, 0, 1)); 2 m forward, 0.5 m right
    p = S.from_start_frame([1.0, 0.0, 2.0], -math.pi / 2, [2.0, 0.5])
    np.testing.assert_allclose(p, [3.0, 0.0, 2.5], atol=1e-12)
    rng = np.random.default_rng(0)
    for _ in range(20):
        start, yaw, point = rng.normal(size=3), rng.uniform(-4, 4), rng.normal(size=3)
        fr = S.to_start_frame(start, yaw, point)
        back = S.from_start_frame(start, yaw, fr)
        np.testing.assert_allclose(back[[0, 2]], point[[0, 2]], atol=1e-12)
