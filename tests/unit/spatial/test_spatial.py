"""The spatial leaf: angle wrap, transforms, curved footprints, walls, camera, hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spatial.camera import Intrinsics, pixel_rays, project, unproject
from spatial.footprint import CURVE_VERTICES, disc, ellipse, extent_in_band, penetration, rectangle, swept_hull
from spatial.hand import TCP_OFFSET, HandGeometry
from spatial.transforms import Pose6D, cross, invert, planar_transform, wrap_angle
from spatial.walls import bin_wall_slabs, wall_excess


@pytest.mark.parametrize("a, want", [(math.pi, math.pi), (-math.pi, math.pi), (3 * math.pi, math.pi),
                                     (2 * math.pi, 0.0), (-0.5, -0.5), (7.0, 7.0 - 2 * math.pi)])
def test_wrap_angle_lands_in_minus_pi_exclusive_to_pi_inclusive(a, want):
    assert wrap_angle(a) == pytest.approx(want, abs=1e-12)
    assert isinstance(wrap_angle(a), float)


def test_wrap_angle_keeps_array_shape_and_gives_exact_zero():
    a = np.array([[-math.pi, 1e-13], [4.0, -4.0]])
    w = wrap_angle(a)
    assert w.shape == a.shape
    assert w[0, 0] == pytest.approx(math.pi) and w[0, 1] == 0.0 and math.copysign(1.0, w[0, 1]) == 1.0
    assert np.all((w > -math.pi) & (w <= math.pi))
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)


def test_invert_composes_to_identity_and_pose_round_trips():
    p = Pose6D(0.1, -0.2, 0.3, 0.4, -0.5, 2.5)
    T = p.matrix()
    np.testing.assert_allclose(invert(T) @ T, np.eye(4), atol=1e-12)
    q = Pose6D.from_matrix(T)
    np.testing.assert_allclose([q.x, q.y, q.z, q.roll, q.pitch, q.yaw], [0.1, -0.2, 0.3, 0.4, -0.5, 2.5], atol=1e-12)


@pytest.mark.parametrize("radius", [0.005, 0.011, 0.05])
def test_disc_polygon_keeps_the_area_of_the_disc(radius):
    poly = disc(0.2, -0.1, radius)
    assert len(poly) == CURVE_VERTICES
    x, y = poly[:, 0], poly[:, 1]
    area = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    assert area == pytest.approx(math.pi * radius**2, rel=1e-9)
    vertex_r = np.linalg.norm(poly - (0.2, -0.1), axis=1)
    edge_r = np.linalg.norm(0.5 * (poly + np.roll(poly, -1, axis=0)) - (0.2, -0.1), axis=1)
    assert edge_r.max() < radius < vertex_r.min()  # neither inscribed nor circumscribed
    assert vertex_r.max() < 1.01 * radius


def _random_rectangle(rng):
    return rectangle(*rng.uniform(-0.05, 0.05, 2), rng.uniform(-3, 3), *rng.uniform(0.02, 0.15, 2))


def _random_disc(rng):
    return disc(*rng.uniform(-0.03, 0.03, 2), rng.uniform(0.005, 0.03))


@pytest.mark.parametrize("region", [_random_rectangle, _random_disc])
def test_penetration_agrees_with_shapely_on_random_polygons(region):
    pytest.importorskip("shapely")
    from shapely.affinity import translate
    from shapely.geometry import Polygon

    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(300):
        a = region(rng)
        b = ellipse(*rng.uniform(-0.05, 0.05, 2), rng.uniform(-3, 3), *np.sort(rng.uniform(0.02, 0.12, 2))[::-1])
        depth, direction = penetration(a, b)
        pa, pb = Polygon(a), Polygon(b)
        if depth == 0.0:
            assert pa.intersection(pb).area < 1e-9
            continue
        checked += 1
        assert pa.intersection(pb).area > 0
        assert pa.intersection(translate(pb, *(depth * direction * (1 + 1e-6)))).area < 1e-9
        assert pa.intersection(translate(pb, *(depth * direction * 0.95))).area > 0
    assert checked > 50


def test_bin_walls_face_inward_and_measure_reach():
    walls = bin_wall_slabs((0.6, 0.4, 0.18), 0.02)
    assert [w.id for w in walls] == ["wall+x", "wall-x", "wall+y", "wall-y"]
    for w in walls:
        # the slab lies entirely beyond its inner face, touching it
        d = (w.polygon - w.point) @ w.inward
        assert d.max() == pytest.approx(0.0, abs=1e-12) and d.min() == pytest.approx(-0.02)
        assert w.size[2] == pytest.approx(0.18) and w.centre[2] == pytest.approx(0.09)
    inside = rectangle(0.0, 0.0, 0.0, 0.1, 0.1)
    ex, _ = wall_excess(inside, walls)
    assert ex == pytest.approx(-0.15)  # 0.2 - 0.05 from the y walls
    ex, wid = wall_excess(inside + (0.27, 0.0), walls)
    assert (ex, wid) == (pytest.approx(0.02), "wall+x")


def test_project_and_unproject_are_inverse():
    k = Intrinsics(600.0, 610.0, 320.0, 240.0, 640, 480)
    T_bin_camera = planar_transform(0.1, 0.0, 0.9, 0.3) @ np.diag([1.0, -1.0, -1.0, 1.0])
    pts = np.array([[0.0, 0.0, 0.0], [0.1, -0.05, 0.1], [0.2, 0.1, 0.05]])
    uvz = project(pts, k, invert(T_bin_camera))
    cam = unproject(uvz[:, :2], k, uvz[:, 2])
    back = cam @ T_bin_camera[:3, :3].T + T_bin_camera[:3, 3]
    np.testing.assert_allclose(back, pts, atol=1e-12)
    origin, dirs = pixel_rays(k, T_bin_camera)
    u, v = np.round(uvz[1, :2]).astype(int)
    hit = origin + uvz[1, 2] * dirs[v, u]
    assert np.linalg.norm(hit - pts[1]) < 2e-3 * uvz[1, 2]  # within a pixel
    behind = project(np.array([[0.0, 0.0, 2.0]]), k, invert(T_bin_camera))
    assert np.isinf(behind[0, :2]).all() and behind[0, 2] < 0


def test_hand_geometry_fingertips_and_frame():
    g = HandGeometry()
    assert g.flange_offset == TCP_OFFSET
    tips = g.fingertips(0.0, 30.0)
    assert tips[1, 0] - tips[0, 0] == pytest.approx(g.thumb_to_fingers + 2 * g.metacarpal_length * 0.5)
    T = planar_transform(0.1, 0.2, 0.05, math.pi / 2)
    world = g.fingertips_in(T, 30.0)
    np.testing.assert_allclose(world[:, :2], g.fingertips(math.pi / 2, 30.0) + (0.1, 0.2), atol=1e-12)
    np.testing.assert_allclose(world[:, 2], 0.05)
    with pytest.raises(ValueError, match="hand.finger_width"):
        HandGeometry(finger_width=-0.01)


def test_the_planner_hand_is_the_adapters_hand_geometry():
    from hardware_adapters.hand import HandGeometry as AdapterGeometry
    from service.domain.hand import DEFAULT_HAND

    assert AdapterGeometry is HandGeometry
    assert isinstance(DEFAULT_HAND, HandGeometry)
    np.testing.assert_array_equal(DEFAULT_HAND.fingertips(0.3, 10.0), HandGeometry().fingertips(0.3, 10.0))


def test_spatial_imports_no_project_package_and_adapters_never_import_the_service():
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parents[3]

    def imports(package: str) -> set[tuple[str, str]]:
        out = set()
        for f in sorted((root / package).rglob("*.py")):
            for node in ast.walk(ast.parse(f.read_text(), str(f))):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                    [node.module] if isinstance(node, ast.ImportFrom) and node.module and node.level == 0 else [])
                out.update((f.name, n.split(".")[0]) for n in names)
        return out

    assert {m for _, m in imports("spatial")} <= {"__future__", "dataclasses", "math", "typing", "numpy", "spatial"}
    assert not [f for f, m in imports("hardware_adapters") if m == "service"]


def _support(poly: np.ndarray, n: int = 360) -> np.ndarray:
    """How far a polygon reaches along ``n`` directions around the circle (m)."""
    t = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    return (poly @ np.stack([np.cos(t), np.sin(t)])).max(axis=0)


@pytest.mark.parametrize("seed", range(3))
def test_swept_hull_is_the_hull_of_both_copies(seed):
    rng = np.random.default_rng(seed)
    for i in range(300):
        pose = (*rng.normal(size=2), rng.uniform(-math.pi, math.pi))
        size = rng.uniform(0.02, 0.3, size=2)
        poly = rectangle(*pose, *size) if i % 2 else ellipse(*pose, *size)
        delta = rng.normal(size=2) * rng.choice([0.0, 1e-7, 0.05, 1.0])
        if i % 5 == 0:  # along an edge, where vertices of both copies line up
            delta = (poly[1] - poly[0]) * rng.uniform(-2.0, 2.0)
        hull = swept_hull(poly, delta)
        assert np.allclose(_support(hull), _support(np.concatenate([poly, poly + delta])), atol=1e-11)
        edges = np.roll(hull, -1, axis=0) - hull
        assert np.hypot(edges[:, 0], edges[:, 1]).min() > 1e-12  # no repeated vertex
        assert (edges[:, 0] * np.roll(edges[:, 1], -1) - edges[:, 1] * np.roll(edges[:, 0], -1) >= -1e-12).all()


def test_cross_is_numpys_cross_along_the_last_axis():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(5, 4, 3)), rng.normal(size=(4, 3))
    assert np.allclose(cross(a, b), np.cross(a, b))
    assert np.allclose(cross(a[0, 0], b[0]), np.cross(a[0, 0], b[0]))


def test_extent_in_band_clips_the_polygon_to_the_band():
    square = rectangle(0.0, 0.0, 0.0, 0.2, 0.2)
    x = np.array([1.0, 0.0])
    assert extent_in_band(square, np.zeros(2), x, 0.05) == pytest.approx(0.2)
    assert extent_in_band(square, np.array([0.0, 0.5]), x, 0.05) == 0.0  # the band misses it
    # a diamond: the band through its centre cuts it where the borders cross the edges
    diamond = rectangle(0.0, 0.0, math.pi / 4, 0.2, 0.2)
    half = 0.1 * math.sqrt(2.0)
    assert extent_in_band(diamond, np.zeros(2), x, 0.05) == pytest.approx(2 * half)
    assert extent_in_band(diamond, np.array([0.0, 0.1]), x, 0.02) == pytest.approx(2 * (half - 0.08))


def test_discs_and_ellipses_equal_the_area_preserving_formula_and_are_writable():
    for a, b, n, cx, cy, yaw in [(0.03, 0.03, 24, 0.1, -0.2, 0.0), (0.05, 0.02, 24, -0.1, 0.05, 0.7), (0.011, 0.011, 12, 0.0, 0.0, 0.0)]:
        t = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
        scale = math.sqrt(2.0 * math.pi / (n * math.sin(2.0 * math.pi / n)))
        local = np.stack([a * scale * np.cos(t), b * scale * np.sin(t)], axis=1)
        c, s = math.cos(yaw), math.sin(yaw)
        for _ in range(2):  # a second call gives the same polygon
            e = ellipse(cx, cy, yaw, 2 * a, 2 * b, n)
            np.testing.assert_array_equal(e, local @ np.array([[c, s], [-s, c]]) + np.array([cx, cy]))
            e[0, 0] = 1.0  # each call's polygon is the caller's own
        if a == b:
            d = disc(cx, cy, a, n)
            np.testing.assert_array_equal(d, local + np.array([cx, cy]))
            d[0, 0] = 1.0
            np.testing.assert_array_equal(disc(cx, cy, a, n), local + np.array([cx, cy]))
