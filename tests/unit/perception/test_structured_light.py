"""The structured-light sensor model: each effect on synthetic ideal images, seeding,
and the simulated camera's frames (no ground truth in them)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from hardware_adapters.camera import RGBDFrame
from hardware_adapters.sensors import (
    INVALID_CODES,
    XTION,
    IdealImage,
    StructuredLightModel,
    apply_structured_light,
    normals_from_depth,
    per_label,
)
from hardware_adapters.sim.camera import CAMERA_MODELS, SimCamera, camera_model_info, default_intrinsics
from hardware_adapters.errors import CameraError
from service.domain.scene import load_scene
from service.simulation import sim_world_from_scene
from tests.doubles.scenes import load_scenario

K = default_intrinsics()
H, W = K.height, K.width


def _plane(z: float = 0.9, grey: int = 120) -> IdealImage:
    depth = np.full((H, W), z, np.float32)
    normals = np.zeros((H, W, 3), np.float32)
    normals[..., 2] = -1.0
    return IdealImage(depth=depth, rgb=np.full((H, W, 3), grey, np.uint8), normals=normals)


def _step(z_near: float = 0.82, z_far: float = 0.9) -> IdealImage:
    ideal = _plane(z_far)
    d = ideal.depth.copy()
    d[:, 200:400] = z_near
    return dataclasses.replace(ideal, depth=d)


def test_axial_noise_follows_nguyen_at_two_distances():
    quiet = dataclasses.replace(XTION, subpixel=0, lateral_px=0.0, speckle_dropout=0.0)
    for z in (0.6, 1.4):
        out = apply_structured_light(_plane(z), K, seed=1, model=quiet)
        err = out.depth[np.isfinite(out.depth)] - z
        expected = 1.2e-3 + 1.9e-3 * (z - 0.4) ** 2
        assert abs(err.std() - expected) < 0.05 * expected
        assert abs(err.mean()) < 0.1 * expected
    assert XTION.sigma_z(0.9, math.radians(60)) > XTION.sigma_z(0.9, 0.0) + 0.3e-3  # grows with tilt


def test_depth_comes_in_disparity_steps():
    out = apply_structured_light(_plane(0.9), K, seed=2)
    fb = K.fx * XTION.baseline
    d = fb / out.depth[np.isfinite(out.depth)].astype(np.float64)
    assert np.allclose(d * XTION.subpixel, np.rint(d * XTION.subpixel), atol=1e-3)
    assert 2.0e-3 < XTION.depth_step(0.9, K.fx) < 2.6e-3


def test_projector_shadow_beside_a_step_and_flying_pixels_between_the_surfaces():
    out = apply_structured_light(_step(), K, seed=3)
    shadow = out.invalid == INVALID_CODES["shadow"]
    expected = K.fx * XTION.baseline * (1 / 0.82 - 1 / 0.9)
    widths = shadow[:, 395:420].sum(axis=1)
    assert abs(np.median(widths) - expected) <= 1.5
    assert not shadow[:, :190].any()
    mixed = out.depth[out.flying]
    assert out.flying.sum() > 100
    assert ((mixed > 0.82 - 0.01) & (mixed < 0.9 + 0.01)).all()
    assert ((mixed > 0.83) & (mixed < 0.89)).mean() > 0.3  # truly between, not on either surface


def test_steep_dark_and_glossy_surfaces_lose_returns():
    ideal = _plane(0.9)
    u, v = np.meshgrid((np.arange(W) - K.cx) / K.fx, (np.arange(H) - K.cy) / K.fy)
    r = np.stack([u, v, np.ones_like(u)], axis=-1)
    r /= np.linalg.norm(r, axis=-1, keepdims=True)
    t = np.cross(r, (0.0, 1.0, 0.0))
    t /= np.linalg.norm(t, axis=-1, keepdims=True)
    tilt = math.radians(84.0)
    n = -r  # every surface faces the camera (theta = 0) ...
    n[:, :100] = -math.cos(tilt) * r[:, :100] + math.sin(tilt) * t[:, :100]  # ... but a steep band
    rgb = ideal.rgb.copy()
    rgb[:, 500:] = 10  # dark
    labels = np.full((H, W), -1)
    labels[:, 300:400] = 7
    gloss = per_label(labels, {7: 1.0})
    out = apply_structured_light(IdealImage(ideal.depth, rgb, n.astype(np.float32), labels, gloss), K, seed=4)
    steep = (out.invalid[:, :100] == INVALID_CODES["steep"]).mean()
    dark = (out.invalid[:, 500:] == INVALID_CODES["dark"]).mean()
    spec = (out.invalid[:, 300:400] == INVALID_CODES["specular"]).mean()
    plain = np.isnan(out.depth[:, 150:250]).mean()
    assert steep > 0.8 and dark > 0.5 and spec > 0.9
    assert plain < 0.01


@pytest.mark.slow
def test_rgb_gets_exposure_noise_and_a_warm_cast():
    out = apply_structured_light(_plane(grey=120), K, seed=5)
    mean = out.rgb.reshape(-1, 3).mean(axis=0)
    assert mean[0] > mean[1] > mean[2]  # red up, blue down
    assert 1.5 < out.rgb[..., 1].std() < 4.0
    a = apply_structured_light(_plane(), K, seed=[5, 0])
    b = apply_structured_light(_plane(), K, seed=[5, 0])
    c = apply_structured_light(_plane(), K, seed=[5, 1])
    np.testing.assert_array_equal(a.depth, b.depth)
    np.testing.assert_array_equal(a.rgb, b.rgb)
    assert not np.array_equal(a.depth, c.depth, equal_nan=True)


def test_normals_from_depth_face_the_camera():
    n = normals_from_depth(_plane().depth, K)
    assert np.allclose(n[10:-10, 10:-10], (0.0, 0.0, -1.0), atol=1e-6)


def test_the_model_reports_its_name_parameters_and_sources():
    info = XTION.to_dict()
    assert info["name"] == "structured-light"
    assert info["parameters"]["sigma_z0"] == 1.2e-3 and info["parameters"]["sigma_z2"] == 1.9e-3
    assert info["parameters"]["baseline"] == 0.075
    assert any("Nguyen" in s for s in info["sources"].values())
    assert camera_model_info("ideal")["name"] == "ideal"
    with pytest.raises(CameraError):
        camera_model_info("pinhole")
    with pytest.raises(ValueError):
        apply_structured_light(IdealImage(np.zeros((4, 4)), np.zeros((4, 4, 3), np.uint8)), K, seed=0)
    assert StructuredLightModel() == XTION


# --------------------------------------------------------------------------- the simulated camera


def test_sim_camera_uses_the_sensor_model_by_default_and_ideal_on_request(catalog):
    truth = load_scene(load_scenario("exp3-seed0"), catalog)
    world = sim_world_from_scene(truth)
    sl = SimCamera(world, seed=1)
    ideal = SimCamera(world, seed=1, camera_model="ideal")
    assert sl.camera_model == CAMERA_MODELS[0] == "structured-light"
    truth_depth = sl.render_truth().depth
    f_sl, f_id = sl.capture(), ideal.capture()
    both = np.isfinite(f_sl.depth) & np.isfinite(f_id.depth)
    err_sl = np.abs(f_sl.depth - truth_depth)[both]
    err_id = np.abs(f_id.depth - truth_depth)[both]
    assert np.isnan(f_sl.depth).mean() > np.isnan(f_id.depth).mean() + 0.02
    assert np.percentile(err_sl, 99) > np.percentile(err_id, 99)
    with pytest.raises(CameraError):
        SimCamera(world, camera_model="perfect")


def test_a_frame_without_staged_errors_carries_no_ground_truth(catalog):
    """Only pixels, the camera model and pose reach perception from the simulator."""
    truth = load_scene(load_scenario("exp3-seed0"), catalog)
    assert truth.scene.sim is None or not truth.scene.sim.perception_overrides
    frame = SimCamera(sim_world_from_scene(truth), seed=0).capture()
    assert {f.name for f in dataclasses.fields(RGBDFrame)} == {"rgb", "depth", "intrinsics", "T_robot_camera", "timestamp", "hints"}
    assert frame.hints == {}
    assert frame.rgb.dtype == np.uint8 and frame.rgb.shape == (H, W, 3)
    assert frame.depth.dtype == np.float32 and frame.depth.shape == (H, W)
    for value in vars(frame).values():  # no labels, ids, types or poses hide anywhere
        assert isinstance(value, (np.ndarray, float, dict, type(K)))


def test_staged_scores_are_the_only_hint(catalog):
    truth = load_scene(load_scenario("exp2-uncertainty"), catalog)
    frame = SimCamera(sim_world_from_scene(truth), seed=0).capture()
    assert set(frame.hints) == {"vision_scores"}
    assert all(len(h) == 3 for h in frame.hints["vision_scores"])
