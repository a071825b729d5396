"""Hand poses (:mod:`service.planning.poses`): the palm box, its distance to a bin wall,
the hand turned about its approach, and batched TCP orientations.

The wall distance is checked against shapely's distance between the hull's
cross-section and the wall's (everything beyond the inner face and below the top).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import MultiPoint, box

from service.planning.poses import (
    DOWN, palm_corners, planar_axis, tcp_pose, tilted, tool_rotation, tool_rotations, turn_hand, wall_clearance,
)
from spatial.hand import HandGeometry
from spatial.transforms import Pose6D, rot_x, rot_z, transform

HAND = HandGeometry(palm_half_extent=(0.05, 0.02), palm_height=0.07, flange_offset=0.2)
WALL_POINT, WALL_INWARD, WALL_TOP = np.array([0.1, 0.3]), np.array([0.6, -0.8]), 0.15


def _oracle(points: np.ndarray) -> float:
    """Distance (m) between the hull of ``points`` (K, 3) and the wall, in its cross-section."""
    u = (points[:, :2] - WALL_POINT) @ WALL_INWARD
    v = points[:, 2] - WALL_TOP
    wall = box(-1e3, -1e3, 0.0, 0.0)  # beyond the inner face and below the top
    return MultiPoint(list(zip(u.tolist(), v.tolist()))).convex_hull.distance(wall)


def _point_sets(seed: int, k: int, n: int) -> np.ndarray:
    """(n, k, 3) clouds of a few cm around points near the wall's inner top edge."""
    rng = np.random.default_rng(seed)
    centre = np.array([*WALL_POINT, WALL_TOP]) + rng.normal(scale=0.06, size=(n, 1, 3))
    return centre + rng.normal(scale=0.03, size=(n, k, 3))


@pytest.mark.parametrize("k", [1, 2, 3, 5, 8])
def test_wall_clearance_is_the_distance_of_the_hulls_cross_section_to_the_wall(k):
    P = _point_sets(k, k, 300)
    d = wall_clearance(P, WALL_POINT, WALL_INWARD, WALL_TOP)
    expected = np.array([_oracle(p) for p in P])
    assert d.shape == (300,)
    assert (expected == 0.0).mean() > 0.1 and (expected > 0.01).mean() > 0.1  # both cases occur
    assert np.allclose(d, expected, atol=1e-12)


@pytest.mark.parametrize("yaw,half", [(0.0, 0.02), (math.pi / 2, 0.05)])
def test_wall_clearance_of_palms_square_to_the_wall(yaw, half):
    # hands pointing down, square to a wall along x (face y = 0.2, top 0.1): edges of
    # equal height and of equal distance to the face; the palm spans 0.07 to 0.2 above
    # the TCP and ``half`` across the wall
    point, inward, top = np.array([0.0, 0.2]), np.array([0.0, -1.0]), 0.1
    R = rot_z(yaw) @ np.diag([1.0, -1.0, -1.0])
    for y, z, expected in [
        (0.1, 0.0, 0.1 - half),  # beside the face, across the top's height
        (0.3, 0.0, 0.0),  # over the wall and into it
        (0.3, 0.1, 0.07),  # over the wall, above its top
        (0.2, 0.05, 0.02),  # over the face, above the top
        (0.1, 0.1, math.hypot(0.1 - half, 0.07)),  # beside and above: the top's inner edge
    ]:
        C = palm_corners(transform(R, [0.5, y, z]), HAND)
        got = float(wall_clearance(C, point, inward, top))
        assert got == pytest.approx(expected, abs=1e-12)


def test_wall_clearance_keeps_the_batch_shape():
    P = _point_sets(11, 8, 24)
    d = wall_clearance(P.reshape(4, 6, 8, 3), WALL_POINT, WALL_INWARD, WALL_TOP)
    assert d.shape == (4, 6)
    assert np.array_equal(d.reshape(24), wall_clearance(P, WALL_POINT, WALL_INWARD, WALL_TOP))


def test_palm_corners_span_the_palm_box_between_the_palm_and_the_flange():
    R = rot_z(0.4) @ rot_x(2.8)
    t = np.array([0.1, -0.2, 0.3])
    C = palm_corners(transform(R, t), HAND)
    assert C.shape == (8, 3)
    local = (C - t) @ R  # back in the TCP frame
    expected = {(sx * 0.05, sy * 0.02, -z) for sx in (-1, 1) for sy in (-1, 1) for z in (0.07, 0.2)}
    got = {tuple(np.round(c, 12)) for c in local}
    assert got == {tuple(np.round(e, 12)) for e in expected}


def test_palm_corners_of_a_batch_are_those_of_each_pose():
    rng = np.random.default_rng(3)
    T = np.array([transform(rot_z(a) @ rot_x(b), rng.normal(size=3)) for a, b in rng.uniform(0, 6, (6, 2))])
    C = palm_corners(T.reshape(2, 3, 4, 4), HAND)
    assert C.shape == (2, 3, 8, 3)
    for i in range(6):
        assert np.allclose(C.reshape(6, 8, 3)[i], palm_corners(T[i], HAND), atol=1e-15)


def _x_seen_from_above(pose: Pose6D) -> float:
    x = pose.matrix()[:3, 0]
    return math.atan2(x[1], x[0])


@pytest.mark.parametrize("approach", [DOWN, np.array([0.3, -0.2, -1.0]), np.array([0.0, 0.0, 1.0]),
                                      np.array([-0.2, 0.1, 1.0])])
@pytest.mark.parametrize("angle", [0.35, -1.2])
def test_turn_hand_turns_the_hands_x_counter_clockwise_seen_from_above(approach, angle):
    pose = tcp_pose(np.array([0.1, 0.2, 0.3]), approach, np.array([1.0, 0.4, 0.0]))
    turned = turn_hand(pose, angle)
    T0, T1 = pose.matrix(), turned.matrix()
    assert np.allclose(T1[:3, 3], T0[:3, 3])  # about the TCP
    assert np.allclose(T1[:3, 2], T0[:3, 2])  # about the approach
    assert np.allclose(T1[:3, :3].T @ T1[:3, :3], np.eye(3))
    # x turns by |angle| about the approach, toward +angle about the bin's z
    assert T0[:3, 0] @ T1[:3, 0] == pytest.approx(math.cos(angle))
    turn_about_z = np.cross(T0[:3, 0], T1[:3, 0])[2]
    assert math.copysign(1.0, turn_about_z) == math.copysign(1.0, angle)
    if abs(T0[2, 2]) > 0.999:  # vertical: x stays horizontal and turns by exactly the angle
        d = (_x_seen_from_above(turned) - _x_seen_from_above(pose) - angle + math.pi) % (2 * math.pi) - math.pi
        assert d == pytest.approx(0.0, abs=1e-12)


def test_turn_hand_leaves_the_pose_it_turns_unchanged():
    pose = tcp_pose(np.array([0.1, 0.2, 0.3]), DOWN, np.array([1.0, 0.0, 0.0]))
    before = pose.matrix().copy()
    turn_hand(pose, 0.7)
    assert np.array_equal(pose.matrix(), before)


def test_batched_rotations_broadcast_approaches_against_hints():
    rng = np.random.default_rng(5)
    z = rng.normal(size=(4, 1, 3))
    h = rng.normal(size=(5, 3))
    h[0] = z[0, 0] * 2.0  # a hint along the first approach
    R = tool_rotations(z, h)
    assert R.shape == (4, 5, 3, 3)
    for i in range(4):
        for j in range(5):
            assert np.allclose(R[i, j], tool_rotation(z[i, 0], h[j]), atol=1e-12)
    # one approach against many hints, and the reverse
    assert np.allclose(tool_rotations(z[0, 0], h), R[0], atol=1e-12)
    assert np.allclose(tool_rotations(z[:, 0], h[1]), R[:, 1], atol=1e-12)


@pytest.mark.parametrize("batched", [False, True])
def test_a_hint_along_the_approach_takes_x_across_it_and_the_bins_y(batched):
    approaches = np.array([[0.0, 0.0, -1.0], [0.6, 0.0, 0.8], [0.0, 0.8, -0.6], [0.1, 0.95, 0.1], [0.0, -1.0, 0.0]])
    for a in approaches:
        a = a / np.linalg.norm(a)
        R = tool_rotations(a[None], -3.0 * a[None])[0] if batched else tool_rotation(a, -3.0 * a)
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.linalg.det(R) == pytest.approx(1.0)
        assert np.allclose(R[:, 2], a)
        axis = np.array([0.0, 1.0, 0.0]) if abs(a[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
        assert np.allclose(R[:, 0], np.cross(a, axis) / np.linalg.norm(np.cross(a, axis)), atol=1e-12)


def test_a_batch_of_one_hint_along_its_approach_among_others():
    z = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    h = np.array([[0.0, 0.0, 2.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    R = tool_rotations(z, h)
    assert np.allclose(R[0][:, 0], [1.0, 0.0, 0.0])  # down × y
    assert np.allclose(R[1][:, 0], [math.sqrt(0.5), math.sqrt(0.5), 0.0])  # the hint itself
    assert np.allclose(R[2][:, 0], [0.0, 0.0, -1.0])  # y × x
    assert not np.isnan(R).any()


def test_planar_axis_and_tilted_directions():
    assert np.allclose(planar_axis(math.pi / 3), [0.5, math.sqrt(3) / 2, 0.0])
    toward = np.array([0.0, 1.0, 0.0])
    v = tilted(DOWN, toward, math.radians(30.0))
    assert np.linalg.norm(v) == pytest.approx(1.0)
    assert np.allclose(v, [0.0, 0.5, -math.sqrt(3) / 2])
    assert np.allclose(tilted(2.0 * DOWN, toward, 0.0), DOWN)  # normalised


def test_tcp_pose_puts_the_tcp_at_the_position_with_the_tool_axes():
    p = np.array([0.1, -0.05, 0.2])
    a, h = np.array([0.2, 0.1, -1.0]), np.array([1.0, 0.0, 0.0])
    T = tcp_pose(p, a, h).matrix()
    assert np.allclose(T[:3, 3], p)
    assert np.allclose(T[:3, :3], tool_rotation(a, h))
