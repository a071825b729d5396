"""Rotations, homogeneous transforms, poses and the angle wrap.

Conventions (ROS REP-103): x forward, y left, z up, right-handed; metres, radians.
A transform ``T_a_b`` is a (4, 4) float64 array that maps coordinates in frame ``b``
to frame ``a``, so chains read left to right: ``T_robot_object = T_robot_bin @ T_bin_object``.
Roll, pitch and yaw are fixed-axis X-Y-Z angles: ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import overload

import numpy as np

TAU = 2.0 * math.pi


@overload
def wrap_angle(angle: float) -> float: ...
@overload
def wrap_angle(angle: np.ndarray) -> np.ndarray: ...
def wrap_angle(angle):
    """Angle(s) wrapped to ``(-pi, pi]`` rad; results within 1e-12 of zero are exactly 0.

    The one angle wrap of the project. A float in gives a float out, an array (any
    shape) gives an array of the same shape.
    """
    a = np.asarray(angle, dtype=np.float64)
    out = np.mod(a + np.pi, TAU) - np.pi
    out = np.where(out <= -np.pi, out + TAU, out)
    out = np.where(np.abs(out) < 1e-12, 0.0, out)
    if np.ndim(angle) == 0 and not isinstance(angle, np.ndarray):
        return float(out)
    return out


def rot_z(yaw: float) -> np.ndarray:
    """(3, 3) rotation about z by ``yaw`` rad."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_y(pitch: float) -> np.ndarray:
    """(3, 3) rotation about y by ``pitch`` rad."""
    c, s = math.cos(pitch), math.sin(pitch)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_x(roll: float) -> np.ndarray:
    """(3, 3) rotation about x by ``roll`` rad."""
    c, s = math.cos(roll), math.sin(roll)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def matrix_from_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """(3, 3) rotation ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``."""
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def rpy_from_matrix(R: np.ndarray) -> tuple[float, float, float]:
    """Roll, pitch, yaw (rad) of a (3, 3) rotation; inverse of :func:`matrix_from_rpy`."""
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if abs(math.cos(pitch)) < 1e-9:  # gimbal lock: put everything in yaw
        return 0.0, pitch, math.atan2(-R[0, 1], R[1, 1])
    roll = math.atan2(R[2, 1], R[2, 2])
    yaw = math.atan2(R[1, 0], R[0, 0])
    return roll, pitch, yaw


def transform(R: np.ndarray | None = None, t: np.ndarray | tuple | list | None = None) -> np.ndarray:
    """(4, 4) homogeneous transform from a (3, 3) rotation and a (3,) translation."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if t is not None:
        T[:3, 3] = t
    return T


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of a (4, 4) rigid transform: ``invert(T_a_b)`` is ``T_b_a``."""
    R = T[:3, :3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ T[:3, 3]
    return out


def planar_transform(x: float, y: float, z: float, yaw: float) -> np.ndarray:
    """(4, 4) transform of a position (m) and a rotation about z (rad)."""
    return transform(rot_z(yaw), (x, y, z))


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product along the last axis of (..., 3) arrays (faster than ``np.cross``
    for small stacks)."""
    return np.stack(
        (
            a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
            a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
        ),
        axis=-1,
    )


def rotate_2d(points: np.ndarray, yaw: float) -> np.ndarray:
    """Rotate (N, 2) points about the origin by ``yaw`` rad (counter-clockwise)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return points @ np.array([[c, s], [-s, c]])


@dataclass(frozen=True, slots=True)
class Pose6D:
    """A full pose: position (m) and fixed-axis roll/pitch/yaw (rad) in a named frame."""

    x: float
    y: float
    z: float
    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0

    @classmethod
    def from_matrix(cls, T: np.ndarray) -> "Pose6D":
        roll, pitch, yaw = rpy_from_matrix(T[:3, :3])
        return cls(float(T[0, 3]), float(T[1, 3]), float(T[2, 3]), roll, pitch, yaw)

    def matrix(self) -> np.ndarray:
        """(4, 4) transform of this pose."""
        return transform(matrix_from_rpy(self.roll, self.pitch, self.yaw), (self.x, self.y, self.z))

    def to_dict(self) -> dict[str, float]:
        return {"x": self.x, "y": self.y, "z": self.z, "roll": self.roll, "pitch": self.pitch, "yaw": self.yaw}
