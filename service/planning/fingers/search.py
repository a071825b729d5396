"""The search over hand rotations and metacarpal openings (step 5).

Candidate rotations, best first: the initial grasp (0), the mirrored hand (pi), then
1-degree steps ``+1, -1, pi+1, pi-1, +2, ...`` up to the shape's limit
(:func:`rotation_limit_deg`). The same list is checked at every metacarpal opening
(0, then ``opening_step_deg`` more each time, ``opening_steps`` times). The
fingertips of every candidate of every opening are placed about the hand's centre
and projected into the image at once; the first candidate of the smallest opening
whose three fingertips are reachable wins.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from service.domain.hand import HandModel
from service.planning.fingers.config import ELLIPSOID_ROUND_RATIO, ELONGATED_LIMIT_DEG, FingerPlannerConfig
from service.planning.fingers.image import Box
from service.planning.fingers.inputs import check_shape
from service.planning.fingers.results import FingerStatus
from spatial.camera import Intrinsics, project

#: Largest deviation from the initial or mirrored orientation for an unlimited shape
#: (the two orientations together then cover the full turn).
FULL_TURN_DEV = 90


def rotation_limit_deg(
    shape: str,
    dimensions: tuple[float, float, float],
    *,
    elongated_limit_deg: int = ELONGATED_LIMIT_DEG,
    ellipsoid_round_ratio: float = ELLIPSOID_ROUND_RATIO,
    max_aperture: float | None = None,
) -> int | None:
    """Largest hand rotation (whole deg) away from the initial or mirrored grasp; None: any.

    Spheres: any. Cylinders and boxes: ``elongated_limit_deg`` (fingers must not align
    with the major axis, which would not give a force-closure grasp). Ellipsoids:
    like elongated shapes when ``max(length, width) / min(length, width)`` exceeds
    ``ellipsoid_round_ratio`` (a mango, a lemon), otherwise (nearly round) any; an
    elongated ellipsoid whose length fits the hand's ``max_aperture`` (m; None: not
    known) may also be turned any way: the thumb and the fingers then close on its
    rounded ends, which curve toward each other like a round object's sides (an
    antipodal pinch along the major axis), so the fingers can go down into the
    gaps beyond the ends of objects packed side by side.
    """
    check_shape(shape)
    if shape == "sphere":
        return None
    if shape in ("cylinder", "box"):
        return int(elongated_limit_deg)
    length, width = float(dimensions[0]), float(dimensions[1])
    ratio = max(length, width) / min(length, width)
    if ratio <= ellipsoid_round_ratio:
        return None
    if max_aperture is not None and max(length, width) <= float(max_aperture):
        return None
    return int(elongated_limit_deg)


def limit_for(
    config: FingerPlannerConfig, shape: str, dimensions: tuple[float, float, float], max_aperture: float | None = None
) -> int | None:
    """The rotation limit (whole deg, None: any) that ``config`` sets for a shape
    (``max_aperture``: the hand's, m, see :func:`rotation_limit_deg`)."""
    if config.rotation_limit == "auto":
        return rotation_limit_deg(
            shape, dimensions, elongated_limit_deg=config.elongated_limit_deg,
            ellipsoid_round_ratio=config.ellipsoid_round_ratio, max_aperture=max_aperture,
        )
    return None if config.rotation_limit is None else int(config.rotation_limit)


@lru_cache(maxsize=64)
def candidate_angles(limit: int | None) -> tuple[np.ndarray, np.ndarray]:
    """(K,) base (0 or 180) and (K,) deviation angles in deg, best first (read-only)."""
    unlimited = limit is None
    n = FULL_TURN_DEV if unlimited else max(0, min(int(limit), FULL_TURN_DEV))
    base = [0.0, 180.0]
    dev = [0.0, 0.0]
    for k in range(1, n + 1):
        mirrored_too = not (unlimited and k == FULL_TURN_DEV)  # 180 +- 90 repeats -+90
        base += [0.0, 0.0] + ([180.0, 180.0] if mirrored_too else [])
        dev += [float(k), float(-k)] + ([float(k), float(-k)] if mirrored_too else [])
    b, d = np.array(base), np.array(dev)
    b.setflags(write=False)
    d.setflags(write=False)
    return b, d


@dataclass(frozen=True, eq=False)
class Candidates:
    """Every candidate of a search.

    Attributes:
        openings: (L,) metacarpal openings, deg, smallest first.
        base_deg, dev_deg: (K,) base orientation (0 or 180) and deviation, deg.
        rotation: (K,) rad, ``base + deviation``.
        tips: (L, K, 3, 3) fingertips (thumb, finger 1, finger 2), bin frame (m).
    """

    openings: np.ndarray
    base_deg: np.ndarray
    dev_deg: np.ndarray
    rotation: np.ndarray
    tips: np.ndarray


def candidate_fingertips(
    hand: HandModel, centre: np.ndarray, grasp_yaw: float, plane_z: float, openings_deg: tuple[float, ...], limit: int | None
) -> Candidates:
    """The fingertips of every candidate: ``hand.fingertips(rotation, opening)`` turned
    by ``grasp_yaw`` and placed at ``centre`` (2,) (the hand's centre, m, bin frame)
    on the plane ``z = plane_z``."""
    openings = np.asarray(openings_deg, dtype=np.float64)
    local = np.stack([hand.fingertips(0.0, float(o)) for o in openings])  # (L, 3, 2)
    base_deg, dev_deg = candidate_angles(limit)
    rot = np.radians(base_deg + dev_deg)  # (K,)
    ang = grasp_yaw + rot
    ca, sa = np.cos(ang), np.sin(ang)
    lx, ly = local[:, None, :, 0], local[:, None, :, 1]  # (L, 1, 3)
    tips_x = ca[None, :, None] * lx - sa[None, :, None] * ly + centre[0]  # (L, K, 3)
    tips_y = sa[None, :, None] * lx + ca[None, :, None] * ly + centre[1]
    tips = np.stack([tips_x, tips_y, np.full(tips_x.shape, plane_z)], axis=-1)
    return Candidates(openings, base_deg, dev_deg, rot, tips)


@dataclass(frozen=True, eq=False)
class TipPixels:
    """(N,) float pixel coordinates of the candidates' fingertips (flattened
    ``(L, K, 3)``) and whether each lies in front of the camera; tips behind it
    carry the object's centre pixel (they are never free)."""

    u: np.ndarray
    v: np.ndarray
    in_front: np.ndarray

    @property
    def box(self) -> Box:
        return Box.around(np.column_stack([self.u, self.v]))


def tip_pixels(cands: Candidates, k: Intrinsics, T_camera_bin: np.ndarray, centre_px: tuple[int, int]) -> TipPixels:
    uvz = project(cands.tips.reshape(-1, 3), k, T_camera_bin)
    in_front = uvz[:, 2] > 1e-6
    return TipPixels(
        np.where(in_front, uvz[:, 0], float(centre_px[0])), np.where(in_front, uvz[:, 1], float(centre_px[1])), in_front
    )


def free_candidates(reach8: np.ndarray, crop: Box, px: TipPixels, n_openings: int, n_rotations: int) -> np.ndarray:
    """(L, K) bool: all three fingertips of the candidate on reachable pixels of the crop."""
    h, w = reach8.shape
    iu = np.rint(px.u).astype(np.int64) - crop.u0
    iv = np.rint(px.v).astype(np.int64) - crop.v0
    inside = px.in_front & (iu >= 0) & (iu < w) & (iv >= 0) & (iv < h)
    hit = np.zeros(iu.shape, dtype=bool)
    hit[inside] = reach8[iv[inside], iu[inside]].astype(bool)
    return hit.reshape(n_openings, n_rotations, 3).all(axis=2)


def first_free(ok: np.ndarray) -> tuple[int, int] | None:
    """(opening index, candidate index) of the first free candidate of the smallest
    opening of ``ok`` (L, K); None when none is free."""
    level_any = ok.any(axis=1)
    if not level_any.any():
        return None
    lvl = int(np.argmax(level_any))
    return lvl, int(np.argmax(ok[lvl]))


def status_of(cands: Candidates, lvl: int, cand: int) -> FingerStatus:
    """``opened`` at a wider opening, else ``rotated`` off the base orientation, else
    ``mirrored`` or ``initial``."""
    if lvl > 0:
        return "opened"
    if cands.dev_deg[cand] != 0.0:
        return "rotated"
    return "mirrored" if cands.base_deg[cand] == 180.0 else "initial"
