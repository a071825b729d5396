"""How deep fingertip discs reach into a convex footprint: the search computes only
the points near the footprint, and every depth equals the full formula's."""

from __future__ import annotations

import numpy as np
import pytest

from service.planning.placement import _fingertip_depth, _signed_distance
from spatial.footprint import convex_hull, edge_normals, mitred_box

R = 0.011


def _full(x: np.ndarray, y: np.ndarray, poly: np.ndarray) -> np.ndarray:
    return np.maximum(0.0, R - _signed_distance(x, y, poly))


def _polygons(rng: np.random.Generator) -> list[np.ndarray]:
    polys = [convex_hull(rng.normal(scale=rng.uniform(0.01, 0.1), size=(int(rng.integers(3, 20)), 2))
                         + rng.uniform(-0.2, 0.2, size=2)) for _ in range(200)]
    square = np.array([[0.0, 0.0], [0.05, 0.0], [0.05, 0.05], [0.0, 0.05]])
    needle = np.array([[0.0, 0.0], [0.2, 0.0], [0.2, 0.001], [0.0, 0.0005]])  # sharp corners
    doubled = np.array([[0.0, 0.0], [0.05, 0.0], [0.05, 0.0], [0.05, 0.05], [0.0, 0.05]])  # a zero-length edge
    return polys + [square, needle, doubled]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_depth_of_every_point_equals_the_full_formula(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for poly in _polygons(rng):
        x, y = rng.uniform(-0.35, 0.35, size=(2, 6, 40, 3))
        np.testing.assert_array_equal(_fingertip_depth(x, y, poly, R), _full(x, y, poly))


def test_points_on_the_offset_boundary_and_just_inside_are_kept() -> None:
    square = np.array([[0.0, 0.0], [0.05, 0.0], [0.05, 0.05], [0.0, 0.05]])
    x = np.array([0.05 + R - 1e-9, 0.05 + R + 1e-9, 0.025, -R + 1e-9, 0.05 + 0.5 * R])
    y = np.array([0.025, 0.025, 0.025, 0.025, 0.05 + 0.5 * R])  # the last near a corner
    depth = _fingertip_depth(x, y, square, R)
    np.testing.assert_array_equal(depth, _full(x, y, square))
    assert depth[0] > 0 and depth[1] == 0 and depth[2] == pytest.approx(R + 0.025) and depth[3] > 0 and depth[4] > 0


def test_a_point_beyond_a_sharp_corner_by_more_than_the_radius_keeps_its_depth() -> None:
    # the edge half-planes of a sharp tip meet far out: the bound is below R there
    spike = np.array([[0.0, 0.0], [0.2, 0.005], [0.0, 0.01]])
    x, y = np.array([0.2 + 2 * R]), np.array([0.005])
    assert _full(x, y, spike)[0] > 0
    np.testing.assert_array_equal(_fingertip_depth(x, y, spike, R), _full(x, y, spike))


def test_the_box_holds_the_mitred_corners_and_refuses_a_sliver() -> None:
    square = np.array([[0.0, 0.0], [0.05, 0.0], [0.05, 0.05], [0.0, 0.05]])
    lo, hi = mitred_box(square, R)
    np.testing.assert_allclose(lo, [-R, -R], atol=1e-6)
    np.testing.assert_allclose(hi, [0.05 + R, 0.05 + R], atol=1e-6)
    sliver = np.array([[0.0, 0.0], [0.1, 0.0], [0.0, 0.0]])
    assert mitred_box(sliver, R) is None


def _box_by_roll(poly: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The mitred box by the formula with each kept edge's predecessor from np.roll."""
    n = edge_normals(poly)
    edge = (n * n).sum(axis=1) > 0.5
    if edge.sum() < 3:
        return None
    n, v = n[edge], poly[edge]
    prev = np.roll(n, 1, axis=0)
    turn = 1.0 + (prev * n).sum(axis=1)
    if (turn < 1e-6).any():
        return None
    corners = v + r * (prev + n) / turn[:, None]
    return corners.min(axis=0) - 1e-7, corners.max(axis=0) + 1e-7


@pytest.mark.parametrize("seed", [0, 1])
def test_the_box_equals_the_rolled_formula_on_varied_polygons(seed: int) -> None:
    rng = np.random.default_rng(seed)
    sliver = np.array([[0.0, 0.0], [0.1, 0.0], [0.0, 0.0]])
    for poly in _polygons(rng) + [sliver]:
        for r in (0.0, R, 0.03):
            got, want = mitred_box(poly, r), _box_by_roll(poly, r)
            if want is None:
                assert got is None
            else:
                np.testing.assert_array_equal(got[0], want[0])
                np.testing.assert_array_equal(got[1], want[1])


@pytest.mark.parametrize("shape", [(7,), (3, 5), (4, 9, 3)])
def test_the_signed_distance_equals_the_per_point_edge_maximum(shape: tuple[int, ...]) -> None:
    rng = np.random.default_rng(len(shape))
    for poly in _polygons(rng)[::10]:
        x, y = rng.uniform(-0.35, 0.35, size=(2, *shape))
        n = edge_normals(poly)
        off = (poly * n).sum(axis=1)
        want = (x[..., None] * n[:, 0] + y[..., None] * n[:, 1] - off).max(axis=-1)
        np.testing.assert_array_equal(_signed_distance(x, y, poly), want)
        np.testing.assert_array_equal(_signed_distance(x, y, poly, n), want)
