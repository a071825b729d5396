"""Neighbours and minimum push vectors (paper Section II-A, Fig. 3).

A region (the hand interaction region of a grasp, a swept slide path, an arm/hand
interaction region) is a convex polygon in the bin frame. Its neighbours are the
obstacles it overlaps: other objects standing higher than the support the fingers
descend to, tables (for objects on the floor) and the four bin walls. The minimum
push vector (MPV) of a neighbour is the smallest translation that takes it out of
the region (separating-axis theorem); for a wall it is the depth to which the region
enters the wall, pointing out of the bin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spatial.footprint import MitredBox, bounding_radius, disc, edge_normals, half_plane_depth, mitred_box, penetration, rectangle
from service.domain.scene import PlacedObject, ResolvedScene


@dataclass(frozen=True)
class Hit:
    """One neighbour of a region: ``mpv`` (2,) m in the bin frame, ``magnitude`` m."""

    id: str
    kind: str  # "object" | "wall" | "table"
    mpv: np.ndarray
    magnitude: float


class Obstacles:
    """The obstacles of a scene, indexed for fast region queries.

    Built once per scene; :meth:`hits` is called for every region the planner checks.
    """

    def __init__(self, scene: ResolvedScene, *, margin: float = 0.005, tolerance: float = 0.001) -> None:
        self.scene = scene
        self.margin = margin
        self.tolerance = tolerance
        objs = scene.objects
        self._objects = objs
        self._polys = [o.footprint for o in objs]
        self._normals = [edge_normals(p) for p in self._polys]
        self._table_normals = {t.id: edge_normals(t.polygon) for t in scene.tables}
        self._mitred: dict[tuple[int, float], MitredBox | None] = {}
        self._tops = np.array([o.z + 0.5 * o.entry.height for o in objs])
        self._ids = [o.id for o in objs]
        walls = scene.walls
        # (W, 2) a point on each bin wall's inner face and its inward unit normal
        self.wall_points = np.array([w.point for w in walls], dtype=float).reshape(-1, 2)
        self.wall_inward = np.array([w.inward for w in walls], dtype=float).reshape(-1, 2)
        if objs:  # every footprint's vertices in one array, each object's a run of rows
            points = np.concatenate(self._polys)
            counts = np.array([len(p) for p in self._polys])
            starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
            self._centres = np.add.reduceat(points, starts, axis=0) / counts[:, None]  # vertex means
            offsets = points - np.repeat(self._centres, counts, axis=0)
            self._radii = np.sqrt(np.maximum.reduceat((offsets * offsets).sum(axis=1), starts))
            #: (N, W) each object's clearance to each bin wall (m)
            per_point = ((points[:, None, :] - self.wall_points[None]) * self.wall_inward[None]).sum(axis=2)
            self.wall_gaps_each = np.minimum.reduceat(per_point, starts, axis=0)
            # each object's clearance to the nearest bin wall (m)
            self.wall_gaps = self.wall_gaps_each.min(axis=1) if len(walls) else np.full(len(objs), np.inf)
        else:
            self._centres, self._radii, self.wall_gaps = np.zeros((0, 2)), np.zeros(0), np.zeros(0)
            self.wall_gaps_each = np.zeros((0, len(walls)))

    @property
    def centres(self) -> np.ndarray:
        return self._centres

    @property
    def radii(self) -> np.ndarray:
        return self._radii

    @property
    def tops(self) -> np.ndarray:
        return self._tops

    @property
    def normals(self) -> list[np.ndarray]:
        """(N_i, 2) edge normals of each object's footprint, in ``scene.objects`` order."""
        return self._normals

    def mitred_box(self, i: int, r: float) -> MitredBox | None:
        """:func:`~spatial.footprint.mitred_box` of object ``i``'s footprint (``scene.objects``
        order) offset by ``r`` m, computed once per object and offset."""
        key = (i, r)
        if key not in self._mitred:
            self._mitred[key] = mitred_box(self._polys[i], r, self._normals[i])
        return self._mitred[key]

    def hits(
        self,
        region: np.ndarray,
        *,
        support_height: float = 0.0,
        exclude: frozenset[str] | set[str] = frozenset(),
        walls: bool = True,
        tables: bool = True,
        objects: bool = True,
    ) -> list[Hit]:
        """Obstacles overlapping ``region`` (N, 2) for fingers that reach down to ``support_height``.

        Args:
            region: convex polygon, bin frame, m.
            support_height: height (m above the bin floor) the hand descends to;
                objects whose top is not ``margin`` above it are no obstacle.
            exclude: ids to ignore (the object itself, the exploited constraint's wall).
        """
        out: list[Hit] = []
        rn = edge_normals(region)
        if objects and len(self._objects):
            c, r = bounding_radius(region)
            d = np.linalg.norm(self._centres - c, axis=1)
            near = np.nonzero((d < r + self._radii) & (self._tops > support_height + self.margin))[0]
            for i in near:
                oid = self._ids[i]
                if oid in exclude:
                    continue
                depth, direction = penetration(region, self._polys[i], rn, self._normals[i])
                if depth > self.tolerance:
                    out.append(Hit(oid, "object", depth * direction, depth))
        if tables:
            for t in self.scene.tables:
                if t.id in exclude or t.height <= support_height + self.margin:
                    continue
                depth, direction = penetration(region, t.polygon, rn, self._table_normals[t.id])
                if depth > self.tolerance:
                    out.append(Hit(t.id, "table", depth * direction, depth))
        if walls:
            for w in self.scene.walls:
                if w.id in exclude:
                    continue
                depth = half_plane_depth(region, w.point, w.inward)
                if depth > self.tolerance:
                    out.append(Hit(w.id, "wall", -depth * w.inward, depth))
        return out


def top_hir(obj: PlacedObject, hir_length: float, hir_width: float, yaw: float | None = None) -> np.ndarray:
    """(4, 2) hand interaction region of a top grasp: length across the minor axis.

    ``yaw`` is the direction of the thumb-to-fingers axis (rad, bin frame); by default
    the object's minor axis (its yaw + pi/2).
    """
    axis = obj.yaw + 0.5 * np.pi if yaw is None else yaw
    return rectangle(obj.x, obj.y, axis, hir_length, hir_width)


def wall_clearing_shift(hits: list[Hit] | tuple[Hit, ...], walls: dict, axis_yaw: float, max_shift: float) -> float:
    """Shift (m) of a top grasp along its thumb-to-fingers axis that takes the HIR out of
    the walls it enters, or 0 when none is needed or possible within ``max_shift``.

    ``walls`` maps wall ids to :class:`~service.domain.scene.Wall`; ``axis_yaw`` is the
    direction of the HIR's length (rad, bin frame). A compliant hand captures an object
    off its centre, so the fingers need not land on a wall that the centred hand would
    touch.
    """
    a = np.array([np.cos(axis_yaw), np.sin(axis_yaw)])
    shift = 0.0
    for h in hits:
        if h.kind != "wall":
            continue
        along = float(walls[h.id].inward @ a)
        if abs(along) < 0.3:  # the wall runs along the axis: shifting does not help
            return 0.0
        t = h.magnitude / along
        if shift and np.sign(t) != np.sign(shift):
            return 0.0  # walls on both sides
        shift = t if abs(t) > abs(shift) else shift
    return shift if abs(shift) <= max_shift else 0.0



def pinned_under_fingertips(
    obstacles: Obstacles,
    fingertips: np.ndarray,
    finger_width: float,
    *,
    support_height: float,
    exclude: frozenset[str] | set[str],
    clearance: float = 0.002,
) -> tuple[str, ...]:
    """Objects under a fingertip that a bin wall keeps from giving way.

    ``fingertips`` (3, 2) are the fingertip centres (m, bin frame). A neighbour under a
    fingertip disc must move by the overlap, along its push vector, to let the finger
    down; when a wall is nearer than that in the push direction, no stiffness pushes
    it aside. Objects beyond the neighbour are not considered (they may give way).
    Only objects closer to a wall than a finger width can be held, so only those are
    checked.
    """
    r = 0.5 * finger_width
    near_wall = np.nonzero((obstacles.wall_gaps < finger_width + clearance) & (obstacles.tops > support_height + obstacles.margin))[0]
    if not len(near_wall):
        return ()
    out: list[str] = []
    walls = obstacles.scene.walls
    for tip in fingertips:
        d = np.linalg.norm(obstacles.centres[near_wall] - tip, axis=1)
        for i in near_wall[d < obstacles.radii[near_wall] + r]:
            body = obstacles.scene.objects[i]
            if body.id in exclude:
                continue
            depth, u = penetration(disc(float(tip[0]), float(tip[1]), r), body.footprint, other_normals=obstacles.normals[i])
            if depth <= obstacles.tolerance:
                continue
            for w in walls:
                toward = float(-(w.inward @ u))
                if toward > 1e-6 and float(((body.footprint - w.point) @ w.inward).min()) / toward < depth + clearance:
                    out.append(body.id)
                    break
    return tuple(dict.fromkeys(out))
