"""The redundancy of a spherical-revolute-spherical arm (the LWR): the elbow circle about
the shoulder-wrist line and the arm angle ``psi`` that parametrises it.

For wrist centres ``W`` (m, robot frame) :func:`elbow_circle` gives the circle's
geometry, :func:`feasible_arcs` the arm angles where the shoulder and wrist pitch
joints (q2, q6) stay within their limits (intervals of ``psi`` computed in closed
form: each limit is ``p0 + p1 cos(psi) + p2 sin(psi) >= cos(limit)``, one arc,
:func:`arc_at_least`), :func:`arm_at` the elbow and link directions at given arm
angles and :func:`manipulability_at` the manipulability from the joint axes alone.
The arm is anything with the properties of :class:`SRSArm`
(:class:`~hardware_adapters.robots.lwr.LWRKinematics`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from spatial.transforms import cross, wrap_angle

#: Shape of the arm-angle arcs: ``(centre, half_width)`` arrays; ``half_width < 0`` is empty.
Arc = tuple[np.ndarray, np.ndarray]


class SRSArm(Protocol):
    """The lengths and limits of a spherical-revolute-spherical arm the functions read."""

    @property
    def shoulder(self) -> np.ndarray: ...  # (3,) shoulder point S, m, robot frame

    @property
    def upper_arm(self) -> float: ...  # shoulder to elbow, m

    @property
    def forearm(self) -> float: ...  # elbow to wrist centre, m

    @property
    def wrist_to_tcp(self) -> float: ...  # wrist centre to TCP along the approach, m

    @property
    def q_max(self) -> Sequence[float]: ...  # 7 upper joint limits, rad


def normalize(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """Unit vectors along the last axis; rows shorter than 1e-12 become ``fallback``."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    ok = n > 1e-12
    return np.where(ok, v / np.where(ok, n, 1.0), fallback)


def arc_at_least(p0: np.ndarray, p1: np.ndarray, p2: np.ndarray, lower: float) -> Arc:
    """Arm angles where ``p0 + p1 cos(psi) + p2 sin(psi) >= lower``, as one arc.

    Returns ``(centre, half_width)``: the set is ``|wrap(psi - centre)| <= half_width``,
    empty where ``half_width < 0``; ``half_width = pi`` is the whole circle.
    """
    r = np.hypot(p1, p2)
    centre = np.arctan2(p2, p1)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(r > 1e-12, (lower - p0) / np.where(r > 1e-12, r, 1.0), np.where(p0 >= lower, -2.0, 2.0))
    half = np.where(t > 1.0, -1.0, np.arccos(np.clip(t, -1.0, 1.0)))
    return centre, half


def intersect_arcs(a: Arc, b: Arc) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Intersection of two arcs: ``(nonempty, lo, hi)``, the piece ``[lo, hi]`` (rad).

    Two arcs meet iff the angular distance of their centres is at most the sum of their
    half-widths. Where the intersection has two pieces, the one nearer the first arc's
    centre is returned.
    """
    (c1, h1), (c2, h2) = a, b
    c2u = c1 + wrap_angle(c2 - c1)
    nonempty = (h1 >= 0.0) & (h2 >= 0.0) & (np.abs(c2u - c1) <= h1 + h2 + 1e-12)
    lo = np.maximum(c1 - h1, c2u - h2)
    hi = np.minimum(c1 + h1, c2u + h2)
    hi = np.maximum(hi, lo)
    return nonempty, lo, hi


def elbow_circle(arm: SRSArm, W: np.ndarray, limit_margin: float = 0.0) -> dict[str, np.ndarray]:
    """Geometry of the elbow circle for wrist centres ``W`` (..., 3) (m, robot frame).

    Returns a dict of arrays: ``L`` (...,) shoulder-wrist distance, ``ok`` (...,)
    whether the elbow can close (|q4| within its limit and the triangle exists),
    ``uhat`` (..., 3) unit S->W, ``cb``/``sb`` (...,) cos/sin of the angle between
    S->E and S->W, ``e1``/``e2`` (..., 3) the circle's basis (``psi = 0`` puts the
    elbow in the vertical plane through S-W, above the line where possible), ``c4``
    (...,) cos(q4). ``limit_margin`` (rad) tightens the q4 limit.
    """
    W = np.asarray(W, float)
    S = arm.shoulder
    dse, dew = arm.upper_arm, arm.forearm
    sw = W - S
    L = np.linalg.norm(sw, axis=-1)
    uhat = normalize(sw, np.array([0.0, 0.0, 1.0]))
    c4 = (L * L - dse * dse - dew * dew) / (2.0 * dse * dew)
    ok = (c4 <= 1.0 + 1e-12) & (c4 >= math.cos(arm.q_max[3] - limit_margin) - 1e-12) & (L > 1e-9)
    with np.errstate(divide="ignore", invalid="ignore"):
        cb = np.clip((dse * dse + L * L - dew * dew) / (2.0 * dse * np.where(L > 1e-9, L, 1.0)), -1.0, 1.0)
    sb = np.sqrt(1.0 - cb * cb)
    ez = np.array([0.0, 0.0, 1.0])
    e1 = ez - (uhat @ ez)[..., None] * uhat
    e1 = normalize(e1, np.array([1.0, 0.0, 0.0]))
    e2 = cross(uhat, e1)
    return {"L": L, "ok": ok, "uhat": uhat, "cb": cb, "sb": sb, "e1": e1, "e2": e2, "c4": np.clip(c4, -1, 1)}


def feasible_arcs(
    arm: SRSArm, g: dict, W: np.ndarray, a: np.ndarray, limit_margin: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Arm angles where ``|q2|`` and ``|q6|`` are within their limits, from the elbow
    circle ``g`` of wrist centres ``W`` (..., 3) and unit approach axes ``a`` (..., 3):
    ``(nonempty, lo, hi)`` (...,), as :meth:`LWRKinematics.feasible_arm_angles
    <hardware_adapters.robots.lwr.LWRKinematics.feasible_arm_angles>` returns them."""
    dse, dew = arm.upper_arm, arm.forearm
    cb, sb, uhat, e1, e2 = g["cb"], g["sb"], g["uhat"], g["e1"], g["e2"]
    # u(psi) = cb*uhat + sb*(cos psi e1 + sin psi e2): upper-arm direction = z of frame 2;
    # cos(q2) = u_z.
    arc2 = arc_at_least(cb * uhat[..., 2], sb * e1[..., 2], sb * e2[..., 2], math.cos(arm.q_max[1] - limit_margin))
    # f(psi) = (L uhat - dse u) / dew: forearm direction = z of frame 4; cos(q6) = f . a.
    ua = np.sum(uhat * a, axis=-1)
    p0 = (g["L"] * ua - dse * cb * ua) / dew
    p1 = -dse * sb * np.sum(e1 * a, axis=-1) / dew
    p2 = -dse * sb * np.sum(e2 * a, axis=-1) / dew
    arc6 = arc_at_least(p0, p1, p2, math.cos(arm.q_max[5] - limit_margin))
    nonempty, lo, hi = intersect_arcs(arc2, arc6)
    return nonempty & g["ok"], lo, hi


def arm_at(arm: SRSArm, g: dict, W: np.ndarray, psi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Elbow point and link directions at arm angles ``psi``.

    Args:
        g: :func:`elbow_circle` of wrist centres ``W`` (M, 3).
        psi: (M, K) arm angles (rad).
    Returns:
        ``(E, u, f)`` each (M, K, 3): elbow (m), unit upper-arm and forearm directions.
    """
    cp, sp = np.cos(psi)[..., None], np.sin(psi)[..., None]
    u = g["cb"][:, None, None] * g["uhat"][:, None, :] + g["sb"][:, None, None] * (
        cp * g["e1"][:, None, :] + sp * g["e2"][:, None, :]
    )
    E = arm.shoulder + arm.upper_arm * u
    f = normalize(W[:, None, :] - E, u)
    return E, u, f


def manipulability_at(arm: SRSArm, W: np.ndarray, approach: np.ndarray, psi: np.ndarray, g: dict | None = None) -> np.ndarray:
    """Manipulability ``sqrt(det(J J^T))`` (as :meth:`LWRKinematics.manipulability
    <hardware_adapters.robots.lwr.LWRKinematics.manipulability>`) from the geometry.

    The Jacobian is built from the joint axes without joint angles: base z and the
    horizontal axis normal to the upper arm (joints 1-2), the upper arm, the elbow
    axis normal to both links, the forearm, the wrist axis normal to forearm and
    approach, and the approach (joint 7). Branches do not change it.

    Args:
        W: (M, 3) wrist centres (m, robot frame).
        approach: (M, 3) unit tool z axes.
        psi: (M, K) arm angles (rad).
        g: :func:`elbow_circle` of ``W``, recomputed when None.
    Returns:
        (M, K) manipulability.
    """
    W = np.asarray(W, float)
    a = np.asarray(approach, float)
    g = elbow_circle(arm, W) if g is None else g
    E, u, f = arm_at(arm, g, W, psi)
    shape = u.shape
    aa = np.broadcast_to(a[:, None, :], shape)
    WW = np.broadcast_to(W[:, None, :], shape)
    p = WW + arm.wrist_to_tcp * aa
    ez = np.broadcast_to(np.array([0.0, 0.0, 1.0]), shape)
    ex = np.broadcast_to(np.array([1.0, 0.0, 0.0]), shape)
    z2 = normalize(cross(ez, u), ex)
    z4 = normalize(cross(u, f), normalize(cross(u, ex), cross(u, ez)))
    z6 = normalize(cross(f, aa), normalize(cross(f, ex), cross(f, ez)))
    S = np.broadcast_to(arm.shoulder, shape)
    axes = (ez, z2, u, z4, f, z6, aa)
    points = (S, S, S, E, E, WW, WW)
    J = np.empty(shape[:-1] + (6, 7))
    for i, (z, o) in enumerate(zip(axes, points)):
        J[..., :3, i] = cross(z, p - o)
        J[..., 3:, i] = z
    det = np.linalg.det(J @ np.swapaxes(J, -1, -2))
    return np.sqrt(np.clip(det, 0.0, None))
