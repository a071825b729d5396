"""The finger planner's search (:mod:`service.planning.fingers.search`) and its results
(:mod:`service.planning.fingers.results`), one function at a time on small hand-made
inputs: rotation limits, the candidates' fingertips and pixels, the choice of the
first free candidate, its status, the plan's JSON form and the crop's pixel mapping."""

from __future__ import annotations

import math

import numpy as np
import pytest

from service.domain.hand import DEFAULT_HAND
from service.errors import ValidationError
from service.planning.fingers.config import FingerPlannerConfig
from service.planning.fingers.image import Box
from service.planning.fingers.results import CropInfo, FingerPlan
from service.planning.fingers.search import (
    Candidates, TipPixels, candidate_angles, candidate_fingertips, first_free, free_candidates, limit_for,
    rotation_limit_deg, status_of, tip_pixels,
)
from spatial.camera import Intrinsics
from spatial.transforms import invert, transform

K = Intrinsics(fx=500.0, fy=500.0, cx=320.0, cy=240.0, width=640, height=480)
# a camera 1 m above the bin floor looking straight down (image u along the bin's x, v along -y)
T_BIN_CAMERA = transform(np.diag([1.0, -1.0, -1.0]), [0.0, 0.0, 1.0])


# ------------------------------------------------------------------ rotation limits


def test_an_elongated_ellipsoid_that_fits_the_aperture_turns_any_way():
    mango = (0.12, 0.085, 0.075)
    assert rotation_limit_deg("ellipsoid", mango) == 10
    assert rotation_limit_deg("ellipsoid", mango, max_aperture=0.12) is None  # the length fits exactly
    assert rotation_limit_deg("ellipsoid", mango, max_aperture=0.119) == 10
    assert rotation_limit_deg("ellipsoid", (0.085, 0.12, 0.075), max_aperture=0.12) is None  # width is the longer side
    assert rotation_limit_deg("ellipsoid", (0.085, 0.12, 0.075), max_aperture=0.1) == 10
    assert rotation_limit_deg("ellipsoid", mango, elongated_limit_deg=4) == 4
    # the aperture frees no other elongated shape
    assert rotation_limit_deg("box", (0.1, 0.05, 0.05), max_aperture=0.2) == 10
    assert rotation_limit_deg("cylinder", (0.1, 0.05, 0.05), max_aperture=0.2, elongated_limit_deg=7) == 7


def test_the_limit_of_a_config_is_the_shapes_unless_it_names_one():
    box, mango = (0.1, 0.05, 0.05), (0.12, 0.085, 0.075)
    assert limit_for(FingerPlannerConfig(), "box", box) == 10
    assert limit_for(FingerPlannerConfig(elongated_limit_deg=6), "box", box) == 6
    assert limit_for(FingerPlannerConfig(ellipsoid_round_ratio=1.5), "ellipsoid", mango) is None
    assert limit_for(FingerPlannerConfig(), "ellipsoid", mango, max_aperture=0.13) is None
    assert limit_for(FingerPlannerConfig(), "ellipsoid", mango, max_aperture=0.1) == 10
    assert limit_for(FingerPlannerConfig(), "sphere", (0.07, 0.07, 0.07)) is None
    assert limit_for(FingerPlannerConfig(rotation_limit=None), "box", box) is None
    got = limit_for(FingerPlannerConfig(rotation_limit=np.int64(3)), "sphere", (0.07, 0.07, 0.07))
    assert got == 3 and type(got) is int
    with pytest.raises(ValidationError, match="shape"):
        limit_for(FingerPlannerConfig(), "cone", box)


def test_candidate_angles_are_read_only_and_clamped_to_a_quarter_turn():
    base, dev = candidate_angles(2)
    assert base.tolist() == [0.0, 180.0, 0.0, 0.0, 180.0, 180.0, 0.0, 0.0, 180.0, 180.0]
    assert dev.tolist() == [0.0, 0.0, 1.0, -1.0, 1.0, -1.0, 2.0, -2.0, 2.0, -2.0]
    assert not base.flags.writeable and not dev.flags.writeable
    assert candidate_angles(0)[0].tolist() == [0.0, 180.0]
    # a limit past 90 deg is 90: every orientation, the mirrored hand's +-90 repeating none
    b, d = candidate_angles(500)
    assert len(b) == 2 + 4 * 90 and abs(d).max() == 90.0
    bn, dn = candidate_angles(None)
    assert len(bn) == 360 and abs(dn).max() == 90.0
    assert (bn[-2:] == 0.0).all() and dn[-2:].tolist() == [90.0, -90.0]


# ------------------------------------------------------------------ candidates


def test_candidate_fingertips_turn_about_the_hand_centre_at_every_opening():
    centre = np.array([0.05, -0.02])
    cands = candidate_fingertips(DEFAULT_HAND, centre, 0.3, 0.012, (0.0, 2.0, 4.0), 1)
    assert cands.tips.shape == (3, 6, 3, 3)
    assert cands.openings.tolist() == [0.0, 2.0, 4.0]
    assert np.allclose(cands.rotation, np.radians(cands.base_deg + cands.dev_deg))
    assert (cands.tips[..., 2] == 0.012).all()
    for lvl, opening in enumerate((0.0, 2.0, 4.0)):
        for c, rot in enumerate(cands.rotation):
            expected = DEFAULT_HAND.fingertips(0.3 + rot, opening) + centre
            assert np.allclose(cands.tips[lvl, c, :, :2], expected, atol=1e-12)


def _pixels_of(points: np.ndarray) -> np.ndarray:
    """(N, 2) (u, v) of bin points under the test camera."""
    p = points @ invert(T_BIN_CAMERA)[:3, :3].T + invert(T_BIN_CAMERA)[:3, 3]
    return np.column_stack([K.fx * p[:, 0] / p[:, 2] + K.cx, K.fy * p[:, 1] / p[:, 2] + K.cy])


def test_tip_pixels_are_the_fingertips_in_the_image_and_behind_the_camera_the_centre():
    cands = candidate_fingertips(DEFAULT_HAND, np.array([0.01, 0.02]), 0.0, 0.02, (0.0,), 0)
    px = tip_pixels(cands, K, invert(T_BIN_CAMERA), (300, 200))
    assert px.in_front.all()
    assert np.allclose(np.column_stack([px.u, px.v]), _pixels_of(cands.tips.reshape(-1, 3)))
    box = px.box
    assert box.u0 == math.floor(px.u.min()) and box.u1 == math.ceil(px.u.max()) + 1
    assert box.v0 == math.floor(px.v.min()) and box.v1 == math.ceil(px.v.max()) + 1
    # fingertips above the camera
    high = candidate_fingertips(DEFAULT_HAND, np.array([0.01, 0.02]), 0.0, 1.5, (0.0,), 0)
    px = tip_pixels(high, K, invert(T_BIN_CAMERA), (300, 200))
    assert not px.in_front.any()
    assert (px.u == 300.0).all() and (px.v == 200.0).all()


def _px(u, v, in_front=None) -> TipPixels:
    u, v = np.asarray(u, float), np.asarray(v, float)
    return TipPixels(u, v, np.ones(len(u), bool) if in_front is None else np.asarray(in_front))


def test_free_candidates_need_all_three_tips_on_reachable_pixels_of_the_crop():
    reach = np.zeros((4, 5), np.uint8)  # crop rows v 10..13, columns u 20..24
    reach[0, 0] = reach[3, 4] = reach[2, 2] = 1
    crop = Box(20, 10, 25, 14)
    # two candidates: the first on the three reachable pixels (rounded), the second with
    # one tip on an occupied pixel
    px = _px([20.4, 24.0, 21.6, 20.0, 24.0, 23.0], [9.6, 13.4, 12.0, 10.0, 13.0, 12.0])
    ok = free_candidates(reach, crop, px, 1, 2)
    assert ok.tolist() == [[True, False]]
    # a tip just outside the crop on either side, or behind the camera, is not free
    for u, v in [(19.4, 10.0), (25.0, 13.0), (24.0, 14.0), (20.0, 9.4)]:
        reach_all = np.ones((4, 5), np.uint8)
        assert free_candidates(reach_all, crop, _px([u, 22.0, 22.0], [v, 11.0, 11.0]), 1, 1).tolist() == [[False]]
    assert free_candidates(np.ones((4, 5), np.uint8), crop, _px([22.0] * 3, [11.0] * 3), 1, 1).tolist() == [[True]]
    behind = _px([22.0] * 3, [11.0] * 3, [True, False, True])
    assert free_candidates(np.ones((4, 5), np.uint8), crop, behind, 1, 1).tolist() == [[False]]


def test_the_first_free_candidate_is_of_the_smallest_opening():
    ok = np.zeros((3, 4), bool)
    assert first_free(ok) is None
    ok[2, 0] = ok[1, 3] = ok[1, 2] = True
    assert first_free(ok) == (1, 2)
    ok[0, 3] = True
    assert first_free(ok) == (0, 3)


def test_status_of_a_candidate():
    base, dev = candidate_angles(1)
    cands = Candidates(np.array([0.0, 2.0]), base, dev, np.radians(base + dev), np.zeros((2, len(base), 3, 3)))
    assert [status_of(cands, 0, c) for c in range(len(base))] == [
        "initial", "mirrored", "rotated", "rotated", "rotated", "rotated"]
    assert {status_of(cands, 1, c) for c in range(len(base))} == {"opened"}


# ------------------------------------------------------------------ results


def _plan(status="rotated", reason=None) -> FingerPlan:
    tips = np.arange(9.0).reshape(3, 3) / 100
    return FingerPlan(True, status, np.float64(0.25), np.float32(2.0), tips, tips + 1.0, 1.5, None, 0.25, reason)


def test_a_plan_is_found_unless_it_fell_back_or_did_not_run():
    for status in ("initial", "mirrored", "rotated", "opened"):
        assert _plan(status).found
    assert not _plan("fallback", "no_free_placement").found
    assert not FingerPlan.not_invoked().found
    assert not FingerPlan(False, "initial", 0.0, 0.0, np.zeros((3, 3)), np.zeros((3, 3)), 0.0).found


def test_the_json_form_of_a_plan():
    d = _plan().to_dict()
    assert d == {
        "invoked": True, "status": "rotated", "rotation": 0.25, "opening": 2.0,
        "fingertips": (np.arange(9.0).reshape(3, 3) / 100).tolist(),
        "initial_fingertips": (np.arange(9.0).reshape(3, 3) / 100 + 1.0).tolist(),
        "time_ms": 1.5,
    }
    assert all(type(v) is float for v in (d["rotation"], d["opening"], d["time_ms"], d["fingertips"][1][2]))
    assert _plan("fallback", "no_valid_depth").to_dict()["reason"] == "no_valid_depth"


def test_a_plan_that_did_not_run_keeps_the_initial_fingertips():
    tips = [[0.0, 0.1, 0.2], [0.3, 0.4, 0.5], [0.6, 0.7, 0.8]]
    p = FingerPlan.not_invoked(tips)
    assert (p.invoked, p.status, p.rotation, p.opening, p.time_ms, p.crop, p.reason) == (
        False, None, 0.0, 0.0, 0.0, None, None)
    assert p.fingertips.dtype == np.float64 and np.array_equal(p.fingertips, tips)
    assert np.array_equal(p.initial_fingertips, tips)
    assert FingerPlan.not_invoked().fingertips.shape == (0, 3)
    assert p.to_dict() == {"invoked": False}


def _crop(origin=(100, 50), T=T_BIN_CAMERA, plane_z=0.02) -> CropInfo:
    m = np.zeros((30, 40), bool)
    return CropInfo(origin, m, m, m, (110, 60, 120, 70), True, 3.0, K, T, plane_z)


def test_the_crop_maps_bin_points_to_its_pixels_and_back():
    crop = _crop()
    assert crop.shape == (30, 40)
    pts = np.array([[0.0, 0.0, 0.02], [0.1, -0.05, 0.02], [-0.2, 0.15, 0.02]])
    uv = crop.pixels_from_bin(pts)
    assert np.allclose(uv, _pixels_of(pts) - [100, 50])
    assert np.allclose(crop.bin_from_pixels(uv), pts, atol=1e-12)
    assert np.allclose(crop.pixels_from_bin(pts[0]), uv[:1])  # one point (3,)


def test_rays_that_miss_the_fingertip_plane_give_nan():
    # a camera looking along the bin's x, level: its centre ray is parallel to the plane
    # and rays above the horizon point away from it
    R = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # z along x, y down
    crop = _crop(origin=(0, 0), T=transform(R, [0.0, 0.0, 0.3]), plane_z=0.0)
    out = crop.bin_from_pixels(np.array([[320.0, 240.0], [320.0, 100.0], [320.0, 400.0]]))
    assert np.isnan(out[0]).all() and np.isnan(out[1]).all()
    assert np.allclose(out[2], [0.3 * 500.0 / 160.0, 0.0, 0.0])
