"""Seeded generator of Experiment-III-like bins (paper Section IV-C).

:func:`generate_bin` returns a scene document (scene-format.md) with ``n_objects``
objects of random catalog types at random positions and yaws, lying on the floor of
an ``inner_size`` bin without overlapping, whose footprints cover a share of the
floor within ``coverage`` (the paper: 12 objects, 60% of the bin occupied), and an
``order`` of ``order_size`` of them. The same seed gives the same document; every
document passes :func:`service.domain.scene.resolve_scene` with the catalog used.

How: the types are drawn (uniformly, with replacement) until their footprint areas
sum to the wanted coverage; the objects are then placed largest first, each at a
random yaw and a position drawn uniformly from the positions where it fits, computed
on a ``resolution`` grid as the correlation of the occupied cells with the object's
rasterised footprint (a configuration-space map: FFT correlation, not a trial loop);
with probability ``contact`` the position is drawn from the border of that set, so
the object rests against a neighbour or a wall, as in a packed bin.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import cv2
import numpy as np

from service.domain.catalog import CatalogEntry, load_default_catalog
from spatial.footprint import shape_footprint
from service.domain.scene import parse_scene, resolve_scene
from service.errors import SceneError, ValidationError


def footprint_area(entry: CatalogEntry) -> float:
    """Area (m^2) of a catalog entry's footprint polygon lying on its support."""
    p = shape_footprint(entry.shape, 0.0, 0.0, 0.0, entry.length, entry.width)
    x, y = p[:, 0], p[:, 1]
    return float(0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def generate_bin(
    seed: int,
    n_objects: int = 12,
    coverage: tuple[float, float] = (0.55, 0.60),
    catalog: Mapping[str, CatalogEntry] | None = None,
    inner_size: tuple[float, float, float] = (0.54, 0.37, 0.18),
    order_size: int = 5,
    *,
    wall_thickness: float = 0.02,
    bin_pose: tuple[float, float, float, float] = (0.6, 0.0, 0.0, 0.0),
    types: tuple[str, ...] | None = None,
    gap: float = 0.001,
    resolution: float = 0.003,
    contact: float = 0.6,
    vision_scores: tuple[float, float] | None = (0.65, 0.95),
    name: str | None = None,
) -> dict[str, Any]:
    """A random bin (module docstring) as a scene document.

    Args:
        seed: the random seed (any int >= 0).
        n_objects: how many objects (1..200).
        coverage: (low, high) share of the inner floor the footprints cover.
        catalog: types to draw from; default the shipped catalog.
        inner_size: bin inner length, width, wall height (m).
        order_size: ordered items, drawn without replacement from the objects the cell
            can grasp in principle (a top or wall grasp type: the generated cell has a
            wall constraint but no table, so an edge-only ticket is never ordered).
        types: restrict the draw to these types (default: all of the catalog).
        gap: smallest free gap between footprints and to the walls (m).
        resolution: grid cell of the placement map (m).
        contact: probability that an object is put against an object or a wall (a
            position on the border of where it fits) rather than anywhere it fits;
            dense bins need it.
        vision_scores: range the objects' ``vision_score`` is drawn from; None omits it.

    Raises:
        ValidationError: naming the argument, when it is out of range or no
            arrangement with that coverage can be found.
    """
    cat = dict(catalog) if catalog is not None else load_default_catalog()
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValidationError("seed", "must be a non-negative integer")
    if not 1 <= n_objects <= 200:
        raise ValidationError("n_objects", "must be in [1, 200]")
    lo, hi = coverage
    if not (0.0 < lo <= hi < 0.9):
        raise ValidationError("coverage", "must be (low, high) with 0 < low <= high < 0.9")
    if not 0 <= order_size <= n_objects:
        raise ValidationError("order_size", f"must be in [0, {n_objects}]")
    names = sorted(types if types is not None else cat)
    for t in names:
        if t not in cat:
            raise ValidationError("types", f"unknown type {t!r}")
    if not names:
        raise ValidationError("types", "no types to draw from")
    lx, ly, lz = (float(v) for v in inner_size)
    if min(lx, ly, lz) <= 0:
        raise ValidationError("inner_size", "must be positive")
    floor = lx * ly
    areas = {t: footprint_area(cat[t]) for t in names}

    rng = np.random.default_rng(seed)
    for _attempt in range(200):
        chosen = _draw_types(rng, names, areas, n_objects, floor * lo, floor * hi)
        if chosen is None:
            break
        placed = _place(rng, chosen, cat, lx, ly, gap, resolution, contact)
        if placed is not None:
            doc = _document(rng, seed, placed, cat, inner_size, wall_thickness, bin_pose, order_size, vision_scores, name)
            try:
                resolve_scene(parse_scene(doc), cat)
            except SceneError:
                continue
            return doc
    raise ValidationError("coverage", f"no arrangement of {n_objects} objects covering {lo:.0%}..{hi:.0%} found")


def _draw_types(rng, names, areas, n, a_lo, a_hi) -> list[str] | None:
    for _ in range(20_000):
        pick = [names[i] for i in rng.integers(0, len(names), n)]
        a = sum(areas[t] for t in pick)
        if a_lo <= a <= a_hi:
            return pick
    return None


def _kernel(entry: CatalogEntry, yaw: float, res: float, grow: float) -> np.ndarray:
    """Rasterised footprint (odd square, centred), grown by ``grow`` m, uint8 0/1."""
    poly = shape_footprint(entry.shape, 0.0, 0.0, yaw, entry.length + 2 * grow, entry.width + 2 * grow)
    r = int(math.ceil(np.abs(poly).max() / res)) + 1
    size = 2 * r + 1
    img = np.zeros((size, size), np.uint8)
    pts = np.round((poly / res + r) * 16.0).astype(np.int32)  # x -> col, y -> row, 4 fractional bits
    cv2.fillPoly(img, [pts], 1, lineType=cv2.LINE_8, shift=4)
    return img


def _place(rng, chosen, cat, lx, ly, gap, res, contact, n_yaws=4) -> list[tuple[str, float, float, float]] | None:
    # scipy.signal (0.6 s of CPU to import, scipy.stats with it) loads only when a bin is
    # generated, not in every process that imports the CLI (a server and its planning processes)
    from scipy.signal import fftconvolve

    nx, ny = int(round(lx / res)), int(round(ly / res))
    order = sorted(chosen, key=lambda t: -footprint_area(cat[t]))
    pad = int(math.ceil(0.5 * max(math.hypot(cat[t].length, cat[t].width) for t in order) / res)) + 8
    occ = np.ones((ny + 2 * pad, nx + 2 * pad), np.float32)
    occ[pad : pad + ny, pad : pad + nx] = 0.0
    inner = (slice(pad, pad + ny), slice(pad, pad + nx))
    out = []
    for t in order:
        entry = cat[t]
        hug = rng.random() < contact
        best = None  # (score, yaw, kernel, cell)
        for _ in range(n_yaws if hug else 12):
            yaw = float(rng.uniform(-math.pi, math.pi)) if entry.shape != "sphere" else 0.0
            k = _kernel(entry, yaw, res, 0.5 * gap).astype(np.float32)
            # blocked(p) = sum_k occ(p + k) K(k): correlation = convolution with the flipped kernel
            free = fftconvolve(occ, k[::-1, ::-1], mode="same")[inner] < 0.5
            cells = np.flatnonzero(free)
            if cells.size == 0:
                continue
            if not hug:
                best = (0.0, yaw, k, int(cells[rng.integers(0, cells.size)]))
                break
            # how much of a band around the footprint is occupied: high = snug fit
            ring = _kernel(entry, yaw, res, 0.5 * gap + _HUG).astype(np.float32)
            snug = fftconvolve(occ, ring[::-1, ::-1], mode="same")[inner].ravel()[cells]
            top = cells[snug >= np.quantile(snug, 0.9)]
            c = int(top[rng.integers(0, top.size)])
            score = float(snug.max()) / float(ring.sum())
            if best is None or score > best[0]:
                best = (score, yaw, k, c)
        if best is None:
            return None
        _, yaw, k, c = best
        i, j = divmod(c, nx)
        x = -0.5 * lx + (j + 0.5) * res
        y = -0.5 * ly + (i + 0.5) * res
        kr = k.shape[0] // 2
        occ[pad + i - kr : pad + i + kr + 1, pad + j - kr : pad + j + kr + 1] += k
        out.append((t, x, y, yaw))
    return out


#: Width (m) of the band around a footprint whose occupancy makes a placement snug.
_HUG = 0.012


def _document(rng, seed, placed, cat, inner_size, wall_thickness, bin_pose, order_size, vision_scores, name) -> dict[str, Any]:
    idx = rng.permutation(len(placed))
    counts: dict[str, int] = {}
    objects = []
    for i in idx:
        t, x, y, yaw = placed[int(i)]
        counts[t] = counts.get(t, 0) + 1
        o: dict[str, Any] = {"id": f"{t}-{counts[t]}", "type": t, "pose": {"x": round(x, 4), "y": round(y, 4), "yaw": round(yaw, 4)}}
        if vision_scores is not None:
            o["vision_score"] = round(float(rng.uniform(*vision_scores)), 3)
        objects.append(o)
    # the cell has a wall constraint and no table: order only what it can serve in principle
    usable = [i for i, o in enumerate(objects) if set(cat[o["type"]].grasp_types) & {"top", "wall"}]
    k = min(order_size, len(usable))
    order_idx = [usable[int(j)] for j in rng.choice(len(usable), size=k, replace=False)] if k else []
    covered = sum(footprint_area(cat[o["type"]]) for o in objects) / (inner_size[0] * inner_size[1])
    return {
        "name": name or f"exp3-gen-{seed}",
        "description": (
            f"Experiment III-like bin (paper Section IV-C): {len(objects)} objects placed at random, "
            f"{covered:.0%} of the floor covered, a request for {order_size} of them. Generated with seed {seed}."
        ),
        "bin": {
            "inner_size": [float(v) for v in inner_size],
            "wall_thickness": float(wall_thickness),
            "pose": {"x": bin_pose[0], "y": bin_pose[1], "z": bin_pose[2], "yaw": bin_pose[3]},
        },
        "constraints": [{"id": "wall-ec", "kind": "wall", "side": "+y"}],
        "objects": objects,
        "order": [objects[int(i)]["type"] for i in order_idx],
    }


def floor_coverage(doc: Mapping[str, Any], catalog: Mapping[str, CatalogEntry] | None = None) -> float:
    """Share of the inner floor covered by a scene document's footprints."""
    cat = catalog if catalog is not None else load_default_catalog()
    lx, ly = doc["bin"]["inner_size"][:2]
    return sum(footprint_area(cat[o["type"]]) for o in doc["objects"]) / (lx * ly)
