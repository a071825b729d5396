"""Pictures of a frame and of what was perceived in it (for people, not for planning).

Pure functions returning (H, W, 3) uint8 RGB images; :func:`write_png` saves one.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping

import cv2
import numpy as np

from service.domain.catalog import CatalogEntry
from service.perception.detector import Perception


def depth_colour(depth: np.ndarray, *, near: float | None = None, far: float | None = None) -> np.ndarray:
    """Depth (H, W) m as a colour map (near red/yellow, far blue); NaN black.

    ``near``/``far`` default to the 1st/99th percentiles of the valid depth.
    """
    d = np.asarray(depth, dtype=np.float32)
    valid = np.isfinite(d)
    out = np.zeros(d.shape + (3,), np.uint8)
    if not valid.any():
        return out
    lo = float(np.percentile(d[valid], 1)) if near is None else near
    hi = float(np.percentile(d[valid], 99)) if far is None else far
    if hi <= lo:
        hi = lo + 1e-3
    g = np.clip((hi - np.where(valid, d, hi)) / (hi - lo) * 255.0, 0, 255).astype(np.uint8)
    bgr = cv2.applyColorMap(g, cv2.COLORMAP_TURBO)
    out[...] = bgr[..., ::-1]
    out[~valid] = 0
    return out


def _palette(n: int) -> np.ndarray:
    hues = (np.arange(n) * 0.618033988749895) % 1.0
    hsv = np.stack([hues * 179, np.full(n, 200), np.full(n, 255)], axis=1).astype(np.uint8)[None]
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0] if n else np.zeros((0, 3), np.uint8)


def segmentation_overlay(
    rgb: np.ndarray,
    perception: Perception,
    *,
    catalog: Mapping[str, CatalogEntry] | None = None,
    alpha: float = 0.55,
) -> np.ndarray:
    """The RGB with each segment tinted, outlined and annotated (object id, score).

    Segments left out of the scene (unknown, dropped) get a grey box and the reason;
    each perceived object a cross at its centre and, unless the catalog says it is a
    sphere, a line along its yaw.
    """
    img = np.asarray(rgb, dtype=np.uint8).copy()
    labels = perception.labels
    n = len(perception.segments)
    pal = _palette(max(n, 1))
    m = labels >= 0
    if m.any():
        tint = pal[np.clip(labels, 0, None)]
        img[m] = ((1 - alpha) * img[m] + alpha * tint[m]).astype(np.uint8)
    edges = cv2.morphologyEx(labels.astype(np.float32), cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)) > 0
    img[edges] = (255, 255, 255)
    scale = max(0.33, img.shape[1] / 1900.0)
    font = cv2.FONT_HERSHEY_SIMPLEX
    for s in perception.segments:
        u, v = s.centroid_px
        p = (int(round(u)), int(round(v)))
        if s.object_id is None:
            r0, r1, c0, c1 = s.bbox
            cv2.rectangle(img, (c0, r0), (c1 - 1, r1 - 1), (160, 160, 160), 1)
            _label(img, [s.note or "?"], p, font, scale)
            continue
        cv2.drawMarker(img, p, (0, 0, 0), cv2.MARKER_CROSS, 10, 2)
        shape = catalog[s.type].shape if catalog is not None and s.type in catalog else None
        if shape != "sphere":
            # yaw line: bin x is image +u, bin y is image -v for the default camera
            L = 0.25 * max(s.bbox[3] - s.bbox[2], s.bbox[1] - s.bbox[0])
            q = (int(round(u + L * math.cos(s.yaw))), int(round(v - L * math.sin(s.yaw))))
            cv2.line(img, p, q, (0, 0, 0), 2, cv2.LINE_AA)
        _label(img, [s.object_id, f"{s.vision_score:.2f}"], (p[0], p[1] + 8), font, scale)
    return img


def _label(img: np.ndarray, lines: list[str], centre: tuple[int, int], font: int, scale: float) -> None:
    """Lines of text centred below ``centre`` on a dark box."""
    sizes = [cv2.getTextSize(t, font, scale, 1)[0] for t in lines]
    w = max(sz[0] for sz in sizes) + 4
    lh = max(sz[1] for sz in sizes) + 4
    x0 = int(np.clip(centre[0] - w // 2, 0, img.shape[1] - w))
    y0 = int(np.clip(centre[1], 0, img.shape[0] - lh * len(lines)))
    box = img[y0 : y0 + lh * len(lines), x0 : x0 + w]
    box[...] = (box * 0.35).astype(np.uint8)
    for i, t in enumerate(lines):
        cv2.putText(img, t, (x0 + 2, y0 + (i + 1) * lh - 3), font, scale, (255, 255, 255), 1, cv2.LINE_AA)


def write_png(path: str | Path, rgb: np.ndarray) -> Path:
    """Save an RGB (H, W, 3) uint8 image as PNG; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), np.ascontiguousarray(np.asarray(rgb)[..., ::-1])):
        raise OSError(f"could not write {path}")
    return path
