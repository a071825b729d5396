"""2D footprints in the bin's floor plane and the separating-axis test.

Polygons are (N, 2) float64 arrays of vertices in counter-clockwise order, metres, in
the bin frame (x along the long side, y left). Boxes and lying cylinders project to
oriented rectangles, spheres and ellipsoids to inscribed-vertex ellipse polygons.
"""

from __future__ import annotations

import math

import numpy as np

ELLIPSE_VERTICES = 24


def rectangle(cx: float, cy: float, yaw: float, length: float, width: float) -> np.ndarray:
    """(4, 2) oriented rectangle: ``length`` along the local x rotated by ``yaw``."""
    hx, hy = 0.5 * length, 0.5 * width
    local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    return _place(local, cx, cy, yaw)


def ellipse(cx: float, cy: float, yaw: float, length: float, width: float, n: int = ELLIPSE_VERTICES) -> np.ndarray:
    """(n, 2) polygon of an ellipse with axes ``length`` (local x) and ``width``.

    The vertices lie on a slightly enlarged ellipse so that the polygon's area equals
    the ellipse's (neither under- nor over-estimating clearances on average).
    """
    t = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    scale = math.sqrt(2.0 * math.pi / (n * math.sin(2.0 * math.pi / n)))
    local = np.stack([0.5 * length * scale * np.cos(t), 0.5 * width * scale * np.sin(t)], axis=1)
    return _place(local, cx, cy, yaw)


def shape_footprint(shape: str, cx: float, cy: float, yaw: float, length: float, width: float) -> np.ndarray:
    """Footprint polygon of a catalog shape primitive lying on its support."""
    if shape in ("box", "cylinder"):
        return rectangle(cx, cy, yaw, length, width)
    if shape in ("sphere", "ellipsoid"):
        return ellipse(cx, cy, yaw, length, width)
    raise ValueError(f"unknown shape {shape!r}")


def _place(local: np.ndarray, cx: float, cy: float, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, s], [-s, c]])
    return local @ R + np.array([cx, cy])


def edge_normals(poly: np.ndarray) -> np.ndarray:
    """(N, 2) outward unit normals of a counter-clockwise polygon's edges."""
    e = np.empty_like(poly)
    e[:-1] = poly[1:] - poly[:-1]
    e[-1] = poly[0] - poly[-1]
    n = np.empty_like(e)
    n[:, 0], n[:, 1] = e[:, 1], -e[:, 0]
    return n / np.sqrt((n * n).sum(axis=1))[:, None]


def bounding_radius(poly: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre (2,) (vertex mean) and radius of a circle enclosing the polygon."""
    c = poly.mean(axis=0)
    return c, float(np.sqrt(((poly - c) ** 2).sum(axis=1).max()))


def penetration(
    region: np.ndarray,
    other: np.ndarray,
    region_normals: np.ndarray | None = None,
    other_normals: np.ndarray | None = None,
) -> tuple[float, np.ndarray]:
    """Minimum push vector of ``other`` out of ``region`` (separating-axis theorem).

    Both are convex polygons (N, 2) and (M, 2). Returns ``(depth, direction)``: the
    smallest translation ``depth * direction`` (metres, unit (2,) vector) that moves
    ``other`` so that it no longer overlaps ``region``. ``depth`` is 0 and the
    direction arbitrary (zeros) when they do not overlap. Either polygon's edge
    normals (:func:`edge_normals`) may be passed precomputed.
    """
    rn = edge_normals(region) if region_normals is None else region_normals
    on = edge_normals(other) if other_normals is None else other_normals
    axes = np.concatenate([rn, on])
    pa = region @ axes.T  # (N, K)
    pb = other @ axes.T
    # push other along +axis: it must move by max(pa) - min(pb); along -axis: max(pb) - min(pa)
    plus = pa.max(axis=0) - pb.min(axis=0)
    minus = pb.max(axis=0) - pa.min(axis=0)
    if (plus <= 0).any() or (minus <= 0).any():
        return 0.0, np.zeros(2)
    i_plus, i_minus = int(plus.argmin()), int(minus.argmin())
    if plus[i_plus] <= minus[i_minus]:
        return float(plus[i_plus]), axes[i_plus].copy()
    return float(minus[i_minus]), -axes[i_minus]


def overlaps(a: np.ndarray, b: np.ndarray, tolerance: float = 0.0) -> bool:
    """True when two convex polygons overlap by more than ``tolerance`` metres."""
    return penetration(a, b)[0] > tolerance


def half_plane_depth(poly: np.ndarray, point: np.ndarray, inward: np.ndarray) -> float:
    """How deep a polygon reaches past a line into the half-plane beyond it.

    ``point`` (2,) lies on the line, ``inward`` (2,) is the unit normal pointing to the
    allowed side (into the bin). Returns metres beyond the line (0 when none).
    """
    d = (poly - point) @ inward
    return float(max(0.0, -d.min()))


def swept_hull(poly: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """Convex hull (counter-clockwise) of a convex polygon and its copy moved by ``delta``."""
    pts = np.concatenate([poly, poly + delta])
    return convex_hull(pts)


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull of (N, 2) points (monotone chain)."""
    pts = sorted(map(tuple, np.round(points, 12)))
    if len(pts) <= 2:
        return np.array(pts)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])
