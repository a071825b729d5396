"""Hand poses: building TCP orientations from an approach direction.

TCP frame: z along the approach (into the object), x from the thumb toward the two
opposing fingers, y = z × x.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from spatial.hand import HandGeometry
from spatial.transforms import Pose6D, cross, rot_z, transform

DOWN = np.array([0.0, 0.0, -1.0])


def tool_rotation(approach: np.ndarray, x_hint: np.ndarray) -> np.ndarray:
    """(3, 3) rotation with z = ``approach`` and x as close to ``x_hint`` as allowed.

    Both (3,) in the same frame; ``x_hint`` must not be parallel to ``approach``.
    """
    return tool_rotations(approach, x_hint)


def tool_rotations(approach: np.ndarray, x_hint: np.ndarray) -> np.ndarray:
    """(..., 3, 3) :func:`tool_rotation` of approaches and hints (..., 3), broadcast.

    Where a hint is parallel to its approach, x is taken across the approach and the
    bin's y (or x when the approach lies along y).
    """
    z = np.asarray(approach, float)
    h = np.asarray(x_hint, float)
    if z.shape == (3,) and h.shape == (3,):
        return _tool_rotation_one(z, h)
    z = z / np.linalg.norm(z, axis=-1, keepdims=True)
    h = np.broadcast_to(h, np.broadcast_shapes(z.shape, h.shape))
    z = np.broadcast_to(z, h.shape)
    x = h - np.sum(h * z, axis=-1, keepdims=True) * z
    n = np.linalg.norm(x, axis=-1, keepdims=True)
    if (n < 1e-9).any():
        fallback = np.where(np.abs(z[..., 1:2]) < 0.9, cross(z, _Y), cross(z, _X))
        x = np.where(n < 1e-9, fallback, x)
    x = x / np.linalg.norm(x, axis=-1, keepdims=True)
    return np.stack([x, cross(z, x), z], axis=-1)


_X = np.array([1.0, 0.0, 0.0])
_Y = np.array([0.0, 1.0, 0.0])


def _tool_rotation_one(z: np.ndarray, h: np.ndarray) -> np.ndarray:
    """:func:`tool_rotations` of one approach and hint (3,), in scalar arithmetic."""
    zx, zy, zz = z.tolist()
    norm = math.sqrt(zx * zx + zy * zy + zz * zz)
    zx, zy, zz = zx / norm, zy / norm, zz / norm
    hx, hy, hz = h.tolist()
    d = hx * zx + hy * zy + hz * zz
    xx, xy, xz = hx - d * zx, hy - d * zy, hz - d * zz
    n = math.sqrt(xx * xx + xy * xy + xz * xz)
    if n < 1e-9:  # across the approach and the bin's y, or x when the approach lies along y
        xx, xy, xz = (-zz, 0.0, zx) if abs(zy) < 0.9 else (0.0, zz, -zy)
        n = math.sqrt(xx * xx + xy * xy + xz * xz)
    xx, xy, xz = xx / n, xy / n, xz / n
    yx, yy, yz = zy * xz - zz * xy, zz * xx - zx * xz, zx * xy - zy * xx
    return np.array([[xx, yx, zx], [xy, yy, zy], [xz, yz, zz]])


def planar_axis(yaw: float) -> np.ndarray:
    """(3,) horizontal unit vector at ``yaw`` rad."""
    return np.array([math.cos(yaw), math.sin(yaw), 0.0])


def tcp_pose(position: np.ndarray, approach: np.ndarray, x_hint: np.ndarray) -> Pose6D:
    """Pose6D (same frame as the inputs) of a TCP at ``position`` with the given axes."""
    return Pose6D.from_matrix(transform(tool_rotation(approach, x_hint), position))


def tilted(direction_down: np.ndarray, toward: np.ndarray, angle: float) -> np.ndarray:
    """Unit vector rotated from ``direction_down`` toward ``toward`` by ``angle`` rad."""
    v = math.cos(angle) * direction_down + math.sin(angle) * toward
    return v / np.linalg.norm(v)


class CapabilityLike(Protocol):
    """What the planner needs of a capability map (see :mod:`service.capability`)."""

    directions: np.ndarray  # (D, 3) unit approach directions, robot frame

    @property
    def hash(self) -> str: ...

    def reachable_directions(self, positions_robot: np.ndarray) -> np.ndarray: ...  # (N, D) bool

    def query(self, positions_robot: np.ndarray, approaches_robot: np.ndarray): ...

    def contains(self, positions_robot: np.ndarray) -> np.ndarray: ...


def turn_hand(pose: Pose6D, angle: float) -> Pose6D:
    """``pose`` turned about its approach axis so that the hand's x axis, seen from
    above, turns by ``angle`` (rad, counter-clockwise about the bin's z): a hand
    pointing down turns by ``-angle`` about its own z."""
    T = pose.matrix()
    sign = -1.0 if T[2, 2] < 0.0 else 1.0
    T[:3, :3] = T[:3, :3] @ rot_z(sign * angle)
    return Pose6D.from_matrix(T)


def palm_corners(T_frame_tcp: np.ndarray, hand: HandGeometry) -> np.ndarray:
    """(..., 8, 3) corners of the rigid palm box for TCP poses ``T_frame_tcp`` (..., 4, 4).

    The box spans ``palm_half_extent`` in the TCP's x and y and, along -z, from the
    palm (``palm_height`` above the fingertip plane) to the flange (``flange_offset``);
    the compliant fingers below it are not part of it.
    """
    T = np.asarray(T_frame_tcp, float)
    hx, hy = hand.palm_half_extent
    local = np.array([[sx * hx, sy * hy, -z] for sx in (-1.0, 1.0) for sy in (-1.0, 1.0)
                      for z in (hand.palm_height, hand.flange_offset)])
    return np.einsum("...ij,kj->...ki", T[..., :3, :3], local) + T[..., None, :3, 3]


_PAIRS = np.array([(i, j) for i in range(8) for j in range(i + 1, 8)])


def wall_clearance(points: np.ndarray, wall_point: np.ndarray, wall_inward: np.ndarray, wall_top: float) -> np.ndarray:
    """(...,) distance (m) from the convex hull of ``points`` (..., K, 3) to a bin wall.

    The wall is everything at or beyond its inner face (the line through
    ``wall_point`` (2,) with inward normal ``wall_inward`` (2,)) and below its top
    ``wall_top`` (m, bin frame): the distance is taken in the wall's cross-section
    (inward distance, height), exact for a convex hull, 0 where the hull touches or
    enters the wall. Bin frame throughout.
    """
    P = np.asarray(points, float)
    u = (P[..., :2] - np.asarray(wall_point, float)) @ np.asarray(wall_inward, float)  # > 0 inside the bin
    v = P[..., 2] - wall_top  # > 0 above the top
    k = P.shape[-2]
    pairs = _PAIRS if k == 8 else np.array([(i, j) for i in range(k) for j in range(i + 1, k)] or [(0, 0)])
    ua, ub = u[..., pairs[:, 0]], u[..., pairs[:, 1]]
    va, vb = v[..., pairs[:, 0]], v[..., pairs[:, 1]]
    du, dv = ub - ua, vb - va
    with np.errstate(divide="ignore", invalid="ignore"):
        t_u = np.where(np.abs(du) > 1e-12, -ua / du, 0.0)
        t_v = np.where(np.abs(dv) > 1e-12, -va / dv, 0.0)
        n2 = du * du + dv * dv
        t_o = np.where(n2 > 1e-18, -(ua * du + va * dv) / n2, 0.0)
    ts = np.clip(np.stack([np.zeros_like(ua), np.ones_like(ua), t_u, t_v, t_o], axis=-1), 0.0, 1.0)
    uu = ua[..., None] + ts * du[..., None]
    vv = va[..., None] + ts * dv[..., None]
    d = np.hypot(np.maximum(uu, 0.0), np.maximum(vv, 0.0))
    return d.min(axis=(-1, -2))
