"""Depth frames of a pick in the MuJoCo cell, ray-cast from above and from the side, as PNG strips.

:class:`FrameRecorder` subscribes to the physics' command notifications
(:attr:`~hardware_adapters.mujoco.physics.MujocoPhysics.observers`): after every
arm motion and hand command it casts a top and a side depth image (the hand
included) with ``mj_multiRay``; a hand ``preshape`` starts a new attempt.
:meth:`FrameRecorder.write` draws one PNG per attempt: the top view above, the
side view below it and a close-up top view of the objects around the hand with the
fingertips drawn in, one column per step; :meth:`FrameRecorder.strip_png` gives one
attempt's strip as PNG bytes (a recorder made with ``keep=1`` holds only the last
attempt: the cell page's strip, :meth:`~hardware_adapters.mujoco.hand.MujocoHand.last_strip_png`).
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from hardware_adapters.camera import Intrinsics
from hardware_adapters.mujoco.camera import WITH_HAND, WITHOUT_HAND, cast, unit_rays
from hardware_adapters.mujoco.hand_model import FINGERS
from hardware_adapters.mujoco.physics import MujocoPhysics
from hardware_adapters.sim.camera import default_T_bin_camera, default_intrinsics


#: Height (m above the bin floor) of the close-up view's camera.
CLOSEUP_HEIGHT = 0.6


def look_at(eye: tuple[float, float, float], target: tuple[float, float, float]) -> np.ndarray:
    """(4, 4) camera pose (optical z toward ``target``, image y down) in the bin frame."""
    e, t = np.asarray(eye, float), np.asarray(target, float)
    z = (t - e) / np.linalg.norm(t - e)
    x = np.cross(z, (0.0, 0.0, 1.0))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.c_[x, y, z]
    T[:3, 3] = e
    return T


@dataclass
class FrameRecorder:
    """Records depth frames of every attempt (see the module docstring).

    Attributes:
        physics: the cell's physics.
        intrinsics: the pinhole model of both views (default 160 x 120, 58 deg).
        T_top / T_side: bin-frame camera poses (default: 0.9 m above the floor; 1.1 m
            in front of the bin's -y wall, 0.6 m up, looking at the bin centre).
        keep: how many attempts are kept, the latest (None: all).
        closeup_width: width (m) of the close-up view, straight down from
            :data:`CLOSEUP_HEIGHT` above the hand's last position inside the bin: the
            objects only, the distal phalanges drawn as circles (white the thumb, orange
            the fingers, red where the fingertip touches something).
        closeup_px: (width, height) of the close-up, px.
    """

    physics: MujocoPhysics
    intrinsics: Intrinsics = field(default_factory=lambda: default_intrinsics(160, 120))
    T_top: np.ndarray = field(default_factory=lambda: default_T_bin_camera(0.9))
    T_side: np.ndarray = field(default_factory=lambda: look_at((0.0, -1.1, 0.6), (0.0, 0.0, 0.08)))
    #: per attempt, per command: (label, top depth, side depth, close-up depth, close-up
    #: fingertip pixels (3, 2), fingertips touching (3,))
    attempts: list[list[tuple[str, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]] = field(
        default_factory=list)
    keep: int | None = None
    closeup_width: float = 0.24
    closeup_px: tuple[int, int] = (96, 72)
    #: attempts dropped because of ``keep``: attempt k (1-based) is ``attempts[k - 1 - dropped]``
    dropped: int = 0

    def __post_init__(self) -> None:
        self._rays, self._z = unit_rays(self.intrinsics)
        self._near = default_intrinsics(*self.closeup_px, hfov_deg=math.degrees(2.0 * math.atan(
            0.5 * self.closeup_width / CLOSEUP_HEIGHT)))
        self._near_rays, self._near_z = unit_rays(self._near)
        self._centre = np.zeros(2)
        m = self.physics.model
        self._tips = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{f}:dist") for f in FINGERS])
        self.physics.observers.append(self.notify)

    def depth(self, T_bin_camera: np.ndarray) -> np.ndarray:
        """(H, W) float32 depth along the optical axis, m, NaN where nothing is hit."""
        return self._depth(T_bin_camera, self.intrinsics, self._rays, self._z, WITH_HAND)

    def _depth(self, T_bin_camera: np.ndarray, k: Intrinsics, rays: np.ndarray, z: np.ndarray,
               groups: np.ndarray = WITHOUT_HAND) -> np.ndarray:
        """(H, W) float32 depth of the view ``k`` (its unit ``rays`` and their optical-axis
        components ``z``, :func:`~hardware_adapters.mujoco.camera.unit_rays`) from
        ``T_bin_camera``, m, NaN where nothing is hit; ``groups``: the geom groups the
        rays see."""
        geomid, dist, _, _ = cast(self.physics, T_bin_camera, rays, groups)
        return np.where(geomid >= 0, dist * z, np.nan).astype(np.float32).reshape(k.height, k.width)

    def closeup(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(depth, tips, touching)``: the close-up top view (H, W) of the objects
        alone (the hand left out), ``closeup_width`` across about the hand's last
        position inside the bin; the fingertips (3, 2) in its pixels (thumb, finger 1,
        finger 2); whether each touches anything (3,)."""
        T = self.physics.hand_pose()
        lx, ly = self.physics.world.inner_size[0], self.physics.world.inner_size[1]
        if abs(T[0, 3]) <= 0.5 * lx and abs(T[1, 3]) <= 0.5 * ly:
            self._centre = T[:2, 3].copy()
        cam = default_T_bin_camera(CLOSEUP_HEIGHT)
        cam[:2, 3] = self._centre
        k = self._near
        depth = self._depth(cam, k, self._near_rays, self._near_z)
        d = self.physics.data
        p = (d.geom_xpos[self._tips] - cam[:3, 3]) @ cam[:3, :3]  # camera frame
        uv = np.c_[k.fx * p[:, 0] / p[:, 2] + k.cx, k.fy * p[:, 1] / p[:, 2] + k.cy]
        touching = np.isin(self._tips, np.r_[d.contact.geom1[:d.ncon], d.contact.geom2[:d.ncon]])
        return depth, uv, touching

    def notify(self, label: str) -> None:
        if label == "preshape" or not self.attempts:
            self.attempts.append([])
            if self.keep is not None and len(self.attempts) > self.keep:
                del self.attempts[0]
                self.dropped += 1
        self.attempts[-1].append((label, self.depth(self.T_top), self.depth(self.T_side), *self.closeup()))

    def strip_png(self, index: int = -1) -> bytes | None:
        """PNG bytes of one attempt's strip (``index`` into :attr:`attempts`; default the
        latest), None when nothing was recorded."""
        if not self.attempts:
            return None
        frames = self.attempts[index]
        number = (index if index >= 0 else len(self.attempts) + index) + 1 + self.dropped
        n = len(frames)
        from matplotlib.figure import Figure  # drawing only: matplotlib costs 0.5 s to import

        from matplotlib.patches import Circle

        fig = Figure(figsize=(1.9 * n, 5.0))  # Agg canvas, no pyplot state
        axes = fig.subplots(3, n, squeeze=False)
        ranges = [(float(np.nanmin(v)), float(np.nanmax(v)))
                  for v in (np.stack([f[1] for f in frames]), np.stack([f[2] for f in frames]),
                            np.stack([f[3] for f in frames]))]
        k = self._near
        radius = 0.5 * self.physics.geometry.finger_width * k.fx / CLOSEUP_HEIGHT
        for j, (label, top, side, near, tips, touching) in enumerate(frames):
            for row, img in enumerate((top, side, near)):
                ax = axes[row][j]
                ax.imshow(img, cmap="viridis_r", vmin=ranges[row][0], vmax=ranges[row][1])
                ax.set_xticks([])
                ax.set_yticks([])
            for (u, v), colour, hit in zip(tips, ("white", "orange", "orange"), touching):
                if 0.0 <= u < k.width and 0.0 <= v < k.height:
                    axes[2][j].add_patch(Circle((u, v), radius, fill=False, lw=1.2 if hit else 0.8,
                                                edgecolor="red" if hit else colour))
            axes[0][j].set_title(label, fontsize=7)
        axes[0][0].set_ylabel("top", fontsize=8)
        axes[1][0].set_ylabel("side", fontsize=8)
        axes[2][0].set_ylabel(f"close-up {self.closeup_width * 100:.0f} cm", fontsize=8)
        fig.suptitle(f"attempt {number}: depth frames (ray-cast, MuJoCo cell)", fontsize=9)
        fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=100)
        return buf.getvalue()

    def write(self, folder: str | Path) -> list[str]:
        """One PNG per attempt kept in ``folder`` (``attempt-NN.png``); returns their paths."""
        out = Path(folder)
        out.mkdir(parents=True, exist_ok=True)
        paths = []
        for i in range(len(self.attempts)):
            png = self.strip_png(i)
            assert png is not None
            p = out / f"attempt-{i + 1 + self.dropped:02d}.png"
            p.write_bytes(png)
            paths.append(str(p))
        return paths
