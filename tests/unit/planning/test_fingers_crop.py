"""The finger plan's crop (:class:`service.planning.fingers.results.CropInfo`) for a
camera on the fingertip plane, and a plan that did not run made from integer input."""

from __future__ import annotations

import math

import numpy as np

from service.planning.fingers.results import CropInfo, FingerPlan
from spatial.camera import Intrinsics
from spatial.transforms import rot_x, transform

K = Intrinsics(fx=500.0, fy=500.0, cx=320.0, cy=240.0, width=640, height=480)
# camera z along the bin's x, its y down: looking level along x
LEVEL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def _crop(R: np.ndarray, height: float, plane_z: float) -> CropInfo:
    m = np.zeros((480, 640), bool)
    return CropInfo((0, 0), m, m, m, (0, 0, 1, 1), True, 3.0, K, transform(R, [0.0, 0.0, height]), plane_z)


def test_a_camera_on_the_fingertip_plane_sees_none_of_it():
    # level: the centre row's rays lie in the plane (0 / 0), the others leave it at the
    # camera; tilted down by 30 deg: every ray meets the plane at the camera itself
    pixels = np.array([[320.0, 240.0], [100.0, 240.0], [320.0, 400.0], [320.0, 50.0]])
    for R in (LEVEL, LEVEL @ rot_x(-math.radians(30.0))):
        out = _crop(R, 0.02, 0.02).bin_from_pixels(pixels)  # warnings are errors in the suite
        assert out.shape == (4, 3) and np.isnan(out).all()


def test_a_camera_above_the_plane_tilted_down_meets_it_in_front():
    R = LEVEL @ rot_x(-math.radians(30.0))  # the optical axis 30 deg below level
    out = _crop(R, 0.5, 0.0).bin_from_pixels(np.array([[320.0, 240.0]]))
    assert np.allclose(out, [[0.5 / math.tan(math.radians(30.0)), 0.0, 0.0]])


def test_a_plan_that_did_not_run_holds_float_fingertips_from_integer_ones():
    p = FingerPlan.not_invoked([[0, 1, 2], [3, 4, 5], [6, 7, 8]])
    assert p.fingertips.dtype == np.float64 and p.initial_fingertips.dtype == np.float64
    assert p.fingertips.tolist() == [[0.0, 1.0, 2.0], [3.0, 4.0, 5.0], [6.0, 7.0, 8.0]]
