"""The RGB-D camera of the MuJoCo cell: depth and segmentation ray-cast from the physics state.

:class:`MujocoCamera` casts one ray per pixel with ``mj_multiRay`` (no OpenGL) from
the same pose and intrinsics as the rule-based cell's camera
(:func:`~hardware_adapters.sim.camera.default_T_bin_camera`,
:func:`~hardware_adapters.sim.camera.default_intrinsics`) and returns the same
:class:`~hardware_adapters.camera.RGBDFrame`: depth along the optical axis (NaN where
nothing is hit), RGB from the object/bin/table colours with Lambert shading from the
ray's surface normal, and the same structured-light noise
(:func:`~hardware_adapters.sim.render.apply_depth_noise`). The hand (geom group 3)
is left out of the frames: the camera captures while the arm is out of view.
:meth:`MujocoCamera.render_truth` gives the noise-free
:class:`~hardware_adapters.sim.render.Render` with its segmentation (labels).
Staged perception errors (a scene's ``sim.perception_overrides``) are seen as by the
rule-based camera: the body is ray-cast displaced by the error's offset (in a copy of
the state; the physics is untouched) and staged vision scores travel in
``RGBDFrame.hints``.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from hardware_adapters.camera import Intrinsics, RGBDFrame
from hardware_adapters.errors import CameraError
from hardware_adapters.lifecycle import Closable
from hardware_adapters.mujoco.physics import MujocoPhysics, cell_physics
from hardware_adapters.sim.camera import default_intrinsics, default_T_bin_camera
from hardware_adapters.sim.render import (
    DEFAULT_NOISE, SURFACE_BODY, SURFACE_FLOOR, SURFACE_NONE, SURFACE_TABLE, SURFACE_WALL,
    NoiseModel, Render, apply_depth_noise, apply_rgb_noise,
)
from hardware_adapters.sim.world import SimWorld

#: Geom groups the camera sees: the objects (0) and the bin and tables (1), not the hand (3).
WITHOUT_HAND = np.array([1, 1, 1, 0, 0, 0], np.uint8)
#: Geom groups with the hand (group 3) too.
WITH_HAND = np.array([1, 1, 1, 1, 0, 0], np.uint8)


def unit_rays(intrinsics: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """``(rays, z)``: (H*W, 3) unit ray directions of the pixels in the camera frame
    (optical z forward, x right, y down) and (H*W,) their optical-axis components."""
    k = intrinsics
    u, v = np.meshgrid(np.arange(k.width) + 0.5, np.arange(k.height) + 0.5)
    rays = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(u)], axis=-1).reshape(-1, 3)
    z = 1.0 / np.linalg.norm(rays, axis=1)
    return rays * z[:, None], z


def cast(
    physics: MujocoPhysics,
    T_bin_camera: np.ndarray,
    rays: np.ndarray,
    groups: np.ndarray = WITHOUT_HAND,
    data: mujoco.MjData | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One ray per pixel from the camera at ``T_bin_camera`` (4, 4) into the physics state
    (or ``data``, a state of the same model):
    ``(geomid (N,) int32, -1 for no hit; dist (N,) m along the ray; normal (N, 3); vec (N, 3) bin-frame rays)``."""
    n = len(rays)
    R, o = T_bin_camera[:3, :3], T_bin_camera[:3, 3].copy()
    vec = np.ascontiguousarray((rays @ R.T).ravel())
    geomid = np.zeros(n, np.int32)
    dist = np.zeros(n)
    normal = np.zeros(3 * n)
    d = physics.data if data is None else data
    mujoco.mj_multiRay(physics.model, d, o, vec, groups, 1, -1, geomid, dist, normal, n, 10.0)
    return geomid, dist, normal.reshape(n, 3), vec.reshape(n, 3)


class MujocoCamera(Closable):
    """Ray-cast RGB-D camera over the physics (see the module docstring).

    Args:
        world: the true world (its colours and bin pose).
        arm: the :class:`~hardware_adapters.mujoco.arm.MujocoArm` (its physics is used
            unless ``physics`` is given).
        physics: the shared physics.
        width, height, intrinsics, height_above_floor, T_bin_camera, seed, noise,
            noise_model: as for :class:`~hardware_adapters.sim.camera.SimCamera`.
    """

    def __init__(
        self,
        world: SimWorld | None = None,
        *,
        arm: object | None = None,
        physics: MujocoPhysics | None = None,
        width: int = 640,
        height: int = 480,
        intrinsics: Intrinsics | None = None,
        height_above_floor: float = 0.9,
        T_bin_camera: np.ndarray | None = None,
        seed: int = 0,
        noise: bool = True,
        noise_model: NoiseModel = DEFAULT_NOISE,
    ) -> None:
        self.physics = physics = cell_physics(physics, arm, CameraError, "MujocoCamera")
        self.world = world if world is not None else physics.world
        self.intrinsics = intrinsics if intrinsics is not None else default_intrinsics(width, height)
        self.T_bin_camera = np.asarray(default_T_bin_camera(height_above_floor) if T_bin_camera is None else T_bin_camera, float)
        self.seed, self.noise, self.noise_model = int(seed), bool(noise), noise_model
        self._count = 0
        self._rays_cam, self._z = unit_rays(self.intrinsics)

    @property
    def T_robot_camera(self) -> np.ndarray:
        return np.asarray(self.world.T_robot_bin, float) @ self.T_bin_camera

    def render_truth(self) -> Render:
        """Noise-free depth, labels (index into ``list(world.bodies)``, -1 elsewhere) and RGB."""
        ph = self.physics
        k = self.intrinsics
        n = k.width * k.height
        geomid, dist, normal, vec = cast(ph, self.T_bin_camera, self._rays_cam, data=self._seen())
        hit = geomid >= 0
        depth = np.where(hit, dist * self._z, np.nan).astype(np.float32).reshape(k.height, k.width)
        body_ids = tuple(self.world.bodies)
        label_of_obj = np.array([body_ids.index(oid) if oid in self.world.bodies else -1 for oid in ph.object_ids] + [-1],
                                np.int32)
        obj = np.where(hit, ph.geom_object[np.maximum(geomid, 0)], -1)
        labels = label_of_obj[obj].reshape(k.height, k.width)
        colours = np.array([self.world.bodies[oid].colour if oid in self.world.bodies else (170, 170, 170)
                            for oid in ph.object_ids] + [self.world.bin_colour], float)
        table_colour = np.array(self.world.tables[0].colour if self.world.tables else self.world.bin_colour, float)
        base = colours[obj]
        surface = np.where(hit, SURFACE_FLOOR, SURFACE_NONE).astype(np.int8)
        surface[obj >= 0] = SURFACE_BODY
        for gid in np.unique(geomid[hit]):
            name = mujoco.mj_id2name(ph.model, mujoco.mjtObj.mjOBJ_GEOM, int(gid)) or ""
            if name.startswith("table:"):
                base[geomid == gid] = table_colour
                surface[geomid == gid] = SURFACE_TABLE
            elif name.startswith("wall:"):
                surface[geomid == gid] = SURFACE_WALL
        shade = 0.35 + 0.65 * np.abs(np.sum(normal * vec, axis=1))
        rgb = np.where(hit[:, None], np.clip(base * shade[:, None], 0, 255), 0).astype(np.uint8).reshape(k.height, k.width, 3)
        return Render(depth=depth, labels=labels, rgb=rgb, surface=surface.reshape(k.height, k.width), body_ids=body_ids)

    def _seen(self) -> mujoco.MjData | None:
        """The state the sensor sees: the physics state, with the world's staged perception
        errors (``offset``) applied to a copy (the physics is not touched); None when none."""
        ph = self.physics
        errors = {oid: e for oid, e in self.world.perception_errors.items()
                  if oid in self.world.bodies and oid in ph.body_of and any(e.offset)}
        if not errors:
            return None
        seen = mujoco.MjData(ph.model)
        seen.qpos[:] = ph.data.qpos
        m = ph.model
        for oid, e in errors.items():
            adr = int(m.jnt_qposadr[m.body_jntadr[ph.body_of[oid]]])
            seen.qpos[adr:adr + 3] += np.asarray(e.offset, float)
        mujoco.mj_kinematics(m, seen)
        return seen

    def _hints(self) -> dict:
        """Staged vision scores, as the rule-based camera gives them (``RGBDFrame.hints``)."""
        scores = []
        for oid, e in self.world.perception_errors.items():
            if oid in self.world.bodies and e.vision_score is not None and oid in self.physics.body_of:
                p = self.physics.object_position(oid)
                scores.append((float(p[0] + e.offset[0]), float(p[1] + e.offset[1]), float(e.vision_score)))
        return {"vision_scores": scores} if scores else {}

    def capture(self) -> RGBDFrame:
        if self._shut:
            raise CameraError("capture on a closed camera")
        r = self.render_truth()
        depth, rgb = r.depth, r.rgb
        if self.noise:
            rng = np.random.default_rng([self.seed, self._count])
            depth = apply_depth_noise(depth, rng, fx=self.intrinsics.fx, model=self.noise_model)
            rgb = apply_rgb_noise(rgb, rng, model=self.noise_model)
        self._count += 1
        return RGBDFrame(rgb=rgb, depth=depth, intrinsics=self.intrinsics, T_robot_camera=self.T_robot_camera,
                         timestamp=time.time(), hints=self._hints())
