"""Grasp feasibility: top grasps and grasps that exploit a wall or a table edge.

Paper Section II-A and Fig. 5. Every check returns either a :class:`Candidate` (the
data of a grasp node) or a :class:`~service.domain.world.RejectedCandidate` with one reason and the blockers.
All geometry is in the bin frame (m, rad); capability-map queries are made in the
robot frame through ``T_robot_bin``.

Grasps:
- top: TCP at the object's centre, thumb-to-fingers axis across the minor axis, the
  approach within ``top_max_tilt`` of straight down (the most vertical reachable
  direction whose rigid palm keeps ``palm_clearance`` from every bin wall at the
  grasp, the pregrasp and the descent between them, at the yaw the finger placement
  chose: beside a wall the approach leans toward it and the palm away); the grasp
  and the pregrasp (``hand.pregrasp_height`` back along the approach) must be
  reachable; the object's width must fit the aperture. Where every reachable
  approach brings the palm to a wall, the most vertical one is kept with its
  placement marked infeasible, as for a fingertip in a wall (a push off the wall is
  planned for it).
- wall: the hand presses on the object and slides it along the wall's normal until it
  touches the wall; then grasps it with the fingers on the wall side and the approach
  tilted toward the wall by ``wall_tilt``. The pinch closes across the floor toward
  the wall, so the object's extent along the normal within the fingers' band
  (:func:`wall_pinch_span`) must fit the aperture, else ``too_large`` (a book lying
  flat never fits: its thickness is vertical). Feasible when the swept path is free,
  the arm/hand interaction region on the open side of the final position is free,
  and every intermediate pose (every ``path_step``) and the final grasp are
  reachable.
- edge: the object lies on a table and is slid across the named edge until
  ``edge_overhang`` of it overhangs; then the edge pinch (:mod:`spatial.edge_pinch`):
  the approach points across the edge, pitched down by ``edge_pitch`` (75°, nearly
  straight down), the hand's x axis back over the table, the thumb straight and the
  fingers curled; the TCP is placed so that the thumb tip comes down beyond the
  overhang's end and below the table top (the close swings it in under the
  overhang, the fingertips hold the object from above). The pinch closes vertically
  across the overhang, so the object's height must fit the aperture, else
  ``too_large``. Feasible under the same three conditions; the interaction region is
  the space beyond the edge that the hand needs (overhang + a finger width deep), and
  the thumb tip must not land in the table or a wall (:func:`edge_pinch_clearance`).

The slide of a wall or edge grasp (the contact on the object's top and every path
pose) holds one hand orientation: the most vertical approach within
``top_max_tilt`` that is reachable at all of them with the palm clear of the walls;
the final pinch's approach keeps the palm clear too.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from spatial.edge_pinch import EDGE_PINCH, box_clearance
from spatial.footprint import extent_in_band, rectangle, swept_hull
from spatial.transforms import Pose6D
from service.domain.hand import HandModel
from service.domain.scene import PlacedObject, Table, Wall
from service.domain.world import RejectedCandidate
from service.planning.config import PlannerConfig
from service.planning.neighbours import Hit, Obstacles, pinned_under_fingertips
from service.planning.placement import Placement
from service.planning.poses import (
    DOWN, CapabilityLike, palm_corners, planar_axis, tcp_pose, tilted, tool_rotation, tool_rotations, wall_clearance,
)

UP = -DOWN


@dataclass(frozen=True)
class Candidate:
    """A feasible grasp before it gets an id (see :class:`service.domain.world.GraspNode`)."""

    object_id: str
    grasp_type: str
    constraint_id: str | None
    grasp_pose: Pose6D
    pregrasp_pose: Pose6D
    capability_index: float
    neighbourhood: tuple[Hit, ...]
    constraint_distance: float
    path: tuple[tuple[Pose6D, float, float], ...] = ()  # (pose, reachability, capability)
    pinned: tuple[str, ...] = ()  # neighbours under a fingertip that cannot give way
    placement: Placement | None = None  # finger-aware placement of a top grasp

    @property
    def neighbourhood_mpv(self) -> float:
        return float(sum(h.magnitude for h in self.neighbourhood))

    @property
    def clutter_mpv(self) -> float:
        """MPV of the neighbouring objects only: what a stiff finger could push aside."""
        return float(sum(h.magnitude for h in self.neighbourhood if h.kind == "object"))

    @property
    def mpv_magnitude(self) -> float:
        return self.constraint_distance + self.neighbourhood_mpv


@dataclass
class Reach:
    """Capability-map access in the bin frame for one scene."""

    cmap: CapabilityLike
    T_robot_bin: np.ndarray
    _dirs_bin: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        R = self.T_robot_bin[:3, :3]
        self._R = R
        self._t = self.T_robot_bin[:3, 3]
        self._dirs_bin = self.cmap.directions @ R  # rows: R^T d

    @property
    def directions_bin(self) -> np.ndarray:
        """(D, 3) the map's approach directions in the bin frame."""
        return self._dirs_bin

    def to_robot(self, p_bin: np.ndarray) -> np.ndarray:
        return p_bin @ self._R.T + self._t

    def _corners(self, P: np.ndarray) -> np.ndarray:
        """(8N, 3) corners of the map cell around each of (N, 3) robot-frame points."""
        grid = getattr(self.cmap, "grid", None)
        h = 0.5 * float(grid.resolution) if grid is not None else 0.01
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
        return (P[:, None, :] + h * signs[None]).reshape(-1, 3)

    def reachable_mask(self, P: np.ndarray) -> np.ndarray:
        """(N, D) directions reachable at every corner of the map cell around each point.

        Conservative: a point between grid nodes counts as reachable only when the
        surrounding nodes agree, so the exact IK of the arm accepts what the planner
        accepts. Corners outside the map are unreachable.
        """
        C = self._corners(P)
        inside = self.cmap.contains(C)
        mask = np.zeros((len(C), len(self.cmap.directions)), bool)
        if inside.any():
            mask[inside] = self.cmap.reachable_directions(C[inside])
        return mask.reshape(len(P), 8, -1).all(axis=1)

    def reachable_pairs(self, P: np.ndarray, dir_idx: np.ndarray) -> np.ndarray:
        """(K,) whether stored direction ``dir_idx[k]`` is reachable around point ``P[k]``."""
        C = self._corners(P)
        inside = self.cmap.contains(C)
        ok = np.zeros(len(C), bool)
        if inside.any():
            d = np.repeat(dir_idx, 8)
            ok[inside] = self.cmap.query(C[inside], self.cmap.directions[d[inside]]).reachable
        return ok.reshape(len(P), 8).all(axis=1)

    def best(
        self,
        positions: np.ndarray,
        preferred: np.ndarray,
        max_angle: float,
        back_off: float | None = None,
        refine: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Most-preferred reachable approach at each position.

        Args:
            positions: (N, 3) TCP positions, bin frame.
            preferred: (3,) or (N, 3) preferred approach directions, bin frame.
            max_angle: largest angle from ``preferred`` (rad).
            back_off: when given, the pose ``back_off`` m back along the approach
                (the pregrasp) must be reachable too.
            refine: when given, ``refine(idx, mask)`` narrows the (k, D) mask of the
                reachable directions (:attr:`directions_bin`) at ``positions[idx]``
                (e.g. to those whose palm clears the walls).

        Returns:
            found (N,) bool, approach (N, 3) bin frame, reachability index (N,),
            capability index (N,).
        """
        positions = np.atleast_2d(positions)
        n = len(positions)
        P = self.to_robot(positions)
        found = np.zeros(n, bool)
        approach = np.tile(DOWN, (n, 1))
        reach = np.zeros(n)
        cap = np.zeros(n)
        inside = self.cmap.contains(P)
        if not inside.any():
            return found, approach, reach, cap
        idx = np.nonzero(inside)[0]
        pref = np.broadcast_to(preferred, (n, 3))[idx]
        cos = pref @ self._dirs_bin.T  # (k, D)
        mask = self.reachable_mask(P[idx]) & (cos >= math.cos(max_angle) - 1e-9)
        if back_off is not None and mask.any():
            ki, di = np.nonzero(mask)
            back = positions[idx][ki] - back_off * self._dirs_bin[di]
            mask[ki, di] = self.reachable_pairs(self.to_robot(back), di)
        if refine is not None and mask.any():
            mask = refine(idx, mask)
        score = np.where(mask, cos, -np.inf)
        best = score.argmax(axis=1)
        has = np.isfinite(score[np.arange(len(idx)), best])
        found[idx] = has
        approach[idx[has]] = self._dirs_bin[best[has]]
        res = self.cmap.query(P[idx], self.cmap.directions[best])
        reach[idx] = res.reachability_index
        cap[idx] = res.capability_index
        return found, approach, reach, cap


@dataclass(frozen=True)
class PalmCheck:
    """The rigid palm (:func:`~service.planning.poses.palm_corners`) against the bin walls.

    Attributes:
        walls: every wall of the bin (constraint or not), bin frame.
        top: height of the walls' top above the bin floor, m.
        hand: the hand's geometry.
        clearance: the least distance (m) a pose keeps from every wall.
    """

    walls: tuple[Wall, ...]
    top: float
    hand: HandModel
    clearance: float

    @classmethod
    def of(cls, obstacles: Obstacles, hand: HandModel, config: PlannerConfig) -> PalmCheck:
        scene = obstacles.scene
        return cls(tuple(scene.walls), float(scene.inner_size[2]), hand, config.palm_clearance)

    def distance(self, T_bin_tcp: np.ndarray) -> np.ndarray:
        """(...,) least distance (m) of the palm to any wall for TCP poses (..., 4, 4)."""
        C = palm_corners(T_bin_tcp, self.hand)
        d = np.full(C.shape[:-2], np.inf)
        for w in self.walls:
            d = np.minimum(d, wall_clearance(C, w.point, w.inward, self.top))
        return d

    def approach_mask(
        self, positions: np.ndarray, x_hints: np.ndarray, directions: np.ndarray, back_off: float, mask: np.ndarray
    ) -> np.ndarray:
        """(N, D) ``mask`` narrowed to the approaches whose palm keeps ``clearance``.

        Args:
            positions: (N, 3) grasp TCP positions, bin frame.
            x_hints: (N, 3) the hand's x axis hint at each position.
            directions: (D, 3) approach directions, bin frame.
            back_off: the pregrasp's distance back along the approach, m; the grasp,
                the pregrasp and the descent between them (every 2.5 cm) are checked.
            mask: (N, D) the pairs to check; the others stay False.
        """
        out = np.asarray(mask, bool).copy()
        ki, di = np.nonzero(out)
        if len(ki) == 0:
            return out
        steps = np.linspace(0.0, back_off, max(2, int(math.ceil(back_off / 0.025)) + 1))
        a = directions[di]  # (K, 3)
        T = np.repeat(np.eye(4)[None, None], len(ki), axis=0).repeat(len(steps), axis=1)
        T[:, :, :3, :3] = tool_rotations(a, x_hints[ki])[:, None]
        T[:, :, :3, 3] = positions[ki][:, None, :] - steps[None, :, None] * a[:, None, :]
        out[ki, di] = self.clears(T).all(axis=1)
        return out

    def clears(self, T_bin_tcp: np.ndarray) -> np.ndarray:
        """(...,) True where the palm keeps ``clearance`` from every wall at the TCP poses
        (..., 4, 4); the same verdict as ``distance(T) >= clearance``.

        A corner's inward distance to a wall's face and its height above the wall's top
        are lower bounds of the hull's distance to that wall (the distance of a point is
        at least each of them, and both are linear, so their least over the hull is at a
        corner): the exact distance is computed only for the poses whose bounds do not
        already clear.
        """
        C = palm_corners(T_bin_tcp, self.hand)
        ok = np.ones(C.shape[:-2], bool)
        above = (C[..., 2] - self.top).min(axis=-1)  # the same for every wall
        for w in self.walls:
            u = ((C[..., :2] - np.asarray(w.point, float)) @ np.asarray(w.inward, float)).min(axis=-1)
            near = ok & (np.maximum(u, above) < self.clearance)
            if near.any():
                ok[near] = wall_clearance(C[near], w.point, w.inward, self.top) >= self.clearance
        return ok


def top_candidates(
    objects: list[PlacedObject],
    neighbourhoods: dict[str, tuple[Hit, ...]],
    reach: Reach,
    hand: HandModel,
    config: PlannerConfig,
    centres: dict[str, tuple[float, float]] | None = None,
    axes: dict[str, float] | None = None,
    obstacles: Obstacles | None = None,
    placements: dict[str, Placement] | None = None,
) -> list[Candidate | RejectedCandidate]:
    """Top grasps of ``objects``, all reachability queries in one batch.

    ``centres`` gives the hand centre (x, y) of objects whose grasp is shifted off the
    object's centre (away from a wall), ``axes`` the yaw of the thumb-to-fingers axis
    (rad, bin frame); by default the object's centre and minor axis. ``placements``
    the finger-aware placement of each object's top grasp, kept on the candidate.
    """
    placements = placements or {}
    centres = centres or {}
    axes = axes or {}
    out: list[Candidate | RejectedCandidate] = []
    fits = [o for o in objects if o.entry.width <= hand.max_aperture]
    for o in objects:
        if o.entry.width > hand.max_aperture:
            out.append(
                RejectedCandidate(o.id, "top", "too_large", detail=f"width {o.entry.width:.3f} m > aperture {hand.max_aperture:.3f} m")
            )
    if not fits:
        return out
    positions = np.array([[*centres.get(o.id, (o.x, o.y)), o.z] for o in fits])
    refine = None
    if obstacles is not None:
        palm = PalmCheck.of(obstacles, hand, config)
        final_yaw = [placements[o.id].yaw if o.id in placements else axes.get(o.id, o.yaw + 0.5 * math.pi) for o in fits]
        hints = np.array([planar_axis(y) for y in final_yaw])

        def refine(idx: np.ndarray, mask: np.ndarray) -> np.ndarray:
            return palm.approach_mask(positions[idx], hints[idx], reach.directions_bin, hand.pregrasp_height, mask)

    found, approach, _, cap = reach.best(positions, DOWN, config.top_max_tilt, back_off=hand.pregrasp_height, refine=refine)
    palm_blocked: set[int] = set()
    if refine is not None and not found.all():
        # no approach keeps the palm off the walls: the most vertical reachable one is
        # kept, its placement infeasible (as with a fingertip in a wall), so that a
        # push off the wall is planned for it
        lost = np.nonzero(~found)[0]
        f2, a2, _, c2 = reach.best(positions[lost], DOWN, config.top_max_tilt, back_off=hand.pregrasp_height)
        found[lost], approach[lost], cap[lost] = f2, a2, c2
        palm_blocked = set(lost[f2].tolist())
    for i, o in enumerate(fits):
        if not found[i]:
            out.append(RejectedCandidate(o.id, "top", "unreachable", detail="no reachable approach for grasp and pregrasp"))
            continue
        a = approach[i]
        x_hint = planar_axis(axes.get(o.id, o.yaw + 0.5 * math.pi))
        grasp = tcp_pose(positions[i], a, x_hint)
        pregrasp = tcp_pose(positions[i] - hand.pregrasp_height * a, a, x_hint)
        pinned: tuple[str, ...] = ()
        if obstacles is not None and any(h.kind == "object" for h in neighbourhoods[o.id]):
            yaw = axes.get(o.id, o.yaw + 0.5 * math.pi)
            c, s = math.cos(yaw), math.sin(yaw)
            tips = hand.fingertips() @ np.array([[c, s], [-s, c]]) + positions[i, :2]
            pinned = pinned_under_fingertips(
                obstacles, tips, hand.finger_width, support_height=o.support_height, exclude={o.id}
            )
        placement = placements.get(o.id)
        if i in palm_blocked and placement is not None:
            placement = dataclasses.replace(placement, feasible=False)
        out.append(
            Candidate(o.id, "top", None, grasp, pregrasp, float(cap[i]), neighbourhoods[o.id], 0.0, (), pinned, placement)
        )
    return out


def _path_distances(travel: float, step: float) -> np.ndarray:
    """Distances (m) of the intermediate poses along a slide, the last one = travel."""
    if travel <= 1e-6:
        return np.array([0.0])
    k = max(1, math.ceil(travel / step - 1e-9))
    return np.minimum(np.arange(1, k + 1) * step, travel)


def _slide(
    obj: PlacedObject,
    direction: np.ndarray,
    travel: float,
    obstacles: Obstacles,
    exclude: set[str],
) -> list[Hit]:
    delta = direction * travel
    swept = swept_hull(obj.footprint, delta) if travel > 1e-6 else obj.footprint
    return obstacles.hits(swept, support_height=obj.support_height, exclude=exclude)


def _path_poses(
    obj: PlacedObject,
    direction: np.ndarray,
    distances: np.ndarray,
    reach: Reach,
    config: PlannerConfig,
    palm: PalmCheck | None = None,
) -> tuple[str | None, list[tuple[Pose6D, float, float]]]:
    """The slide's TCP poses on the object's top, ``distances`` (K,) m along ``direction``
    (2,), all in one orientation: the hand holds its pose while it drags the object.

    The approach is the most vertical one within ``top_max_tilt`` that is reachable at
    the start (the contact) and at every pose, with the palm clear of the walls
    (``palm``) at each; x points along the slide (the thumb trails). Returns why no
    such approach exists (None when one does) and (pose, reachability, capability)
    per pose.
    """
    top = obj.z + 0.5 * obj.entry.height
    pts = np.array([[obj.x + direction[0] * s, obj.y + direction[1] * s, top] for s in (0.0, *distances)])
    x_hint = np.array([direction[0], direction[1], 0.0])
    dirs = reach.directions_bin
    mask = reach.reachable_mask(reach.to_robot(pts)) & (dirs @ DOWN >= math.cos(config.top_max_tilt) - 1e-9)[None]
    lost = ~mask.any(axis=1)
    if lost[1:].any():
        return f"intermediate pose {int(np.argmax(lost[1:]))} unreachable", []
    if lost[0]:
        return "the contact pose on the object's top is unreachable", []
    if palm is not None:
        mask = palm.approach_mask(pts, np.tile(x_hint, (len(pts), 1)), dirs, 0.0, mask)
    common = mask.all(axis=0)
    if not common.any():
        return "no one hand orientation reaches every slide pose with the palm off the walls", []
    best = int(np.argmax(np.where(common, dirs @ DOWN, -np.inf)))
    a = dirs[best]
    res = reach.cmap.query(reach.to_robot(pts[1:]), np.tile(reach.cmap.directions[best], (len(distances), 1)))
    poses = [(tcp_pose(p, a, x_hint), float(r), float(c))
             for p, r, c in zip(pts[1:], res.reachability_index, res.capability_index)]
    return None, poses


@dataclass(frozen=True)
class Surroundings:
    """What the wall and edge grasp checks read besides the object and its constraint:
    the obstacles, the reachability queries, the hand and the planner's parameters."""

    obstacles: Obstacles
    reach: Reach
    hand: HandModel
    config: PlannerConfig


def wall_pinch_span(obj: PlacedObject, inward: np.ndarray, hand: HandModel) -> float:
    """Extent (m) of ``obj`` that a wall pinch against the wall of unit ``inward``
    normal (2,, bin frame) must close across: the footprint's length along the normal
    within the fingers' band (half the HIR width either side of the line through the
    object's centre). The slide translates the object (it does not turn it), so the
    span at the wall is the span now. A lying box's thickness is vertical and its
    underside on the floor: the thumb and fingers, closing across the floor toward the
    wall, pinch its horizontal extent."""
    return extent_in_band(obj.footprint, np.array([obj.x, obj.y]), np.asarray(inward, float), 0.5 * hand.hir_width)


def wall_candidate(obj: PlacedObject, wall: Wall, constraint_id: str, around: Surroundings) -> Candidate | RejectedCandidate:
    """Wall grasp of ``obj`` against ``wall`` (listed as constraint ``constraint_id``)."""
    obstacles, hand, config = around.obstacles, around.hand, around.config
    n = wall.inward
    u = -n
    gap = float(max(0.0, ((obj.footprint - wall.point) @ n).min()))
    travel = max(0.0, gap - config.wall_contact_gap)
    span = wall_pinch_span(obj, n, hand)
    if span > hand.max_aperture:
        return RejectedCandidate(
            obj.id, "wall", "too_large", (), constraint_id,
            detail=f"{span:.3f} m across the pinch toward {wall.id} > aperture {hand.max_aperture:.3f} m",
        )
    exclude = {obj.id, wall.id}
    blockers = _slide(obj, u, travel, obstacles, exclude)
    if blockers:
        return RejectedCandidate(obj.id, "wall", "path_blocked", tuple(h.id for h in blockers), constraint_id)

    final = obj.footprint + u * travel
    t = np.array([-n[1], n[0]])
    pn, pt = final @ n, final @ t
    depth = config.wall_region_depth or hand.thumb_to_fingers
    t_lo, t_hi = pt.min(), pt.max()
    if t_hi - t_lo < hand.hir_width:
        mid = 0.5 * (t_lo + t_hi)
        t_lo, t_hi = mid - 0.5 * hand.hir_width, mid + 0.5 * hand.hir_width
    n0 = pn.max()
    centre = (n0 + 0.5 * depth) * n + 0.5 * (t_lo + t_hi) * t
    region = rectangle(centre[0], centre[1], math.atan2(n[1], n[0]), depth, t_hi - t_lo)
    blockers = obstacles.hits(region, support_height=obj.support_height, exclude=exclude)
    if blockers:
        return RejectedCandidate(obj.id, "wall", "interaction_region_blocked", tuple(h.id for h in blockers), constraint_id)

    u3 = np.array([u[0], u[1], 0.0])
    g = np.array([obj.x + u[0] * travel, obj.y + u[1] * travel, obj.z])
    a = tilted(DOWN, u3, config.wall_tilt)
    return _constraint_grasp(obj, "wall", constraint_id, u, travel, g, a, u3, around, exclude)


def edge_candidate(
    obj: PlacedObject, table: Table, side: str, constraint_id: str, around: Surroundings
) -> Candidate | RejectedCandidate:
    """Edge grasp of ``obj`` lying on ``table``, slid across its ``side`` edge."""
    obstacles, hand, config = around.obstacles, around.hand, around.config
    if obj.support != table.id:
        return RejectedCandidate(obj.id, "edge", "not_on_table", (), constraint_id, detail=f"{obj.id} does not lie on {table.id}")
    mid, ne, te = table.edge_line(side)  # type: ignore[arg-type]
    proj = obj.footprint @ ne
    extent = float(proj.max() - proj.min())
    gap = float(mid @ ne - proj.max())
    overhang = config.edge_overhang * extent
    travel = max(0.0, gap + overhang)
    along = float((np.array([obj.x, obj.y]) - mid) @ te)
    if abs(along) > 0.5 * table.edge_length(side):  # type: ignore[arg-type]
        return RejectedCandidate(obj.id, "edge", "no_constraint", (), constraint_id, detail="not in front of the edge")
    if obj.entry.height > hand.max_aperture:
        return RejectedCandidate(
            obj.id, "edge", "too_large", (), constraint_id,
            detail=f"{obj.entry.height:.3f} m high across the pinch at the {side} edge of {table.id} > aperture {hand.max_aperture:.3f} m",
        )
    exclude = {obj.id, table.id}
    blockers = _slide(obj, ne, travel, obstacles, exclude)
    if blockers:
        return RejectedCandidate(obj.id, "edge", "path_blocked", tuple(h.id for h in blockers), constraint_id)

    final = obj.footprint + ne * travel
    pt = final @ te
    width = float(pt.max() - pt.min()) + 2 * hand.finger_width
    depth = overhang + hand.finger_width
    e0 = float(mid @ ne)
    centre = (e0 + 0.5 * depth) * ne + 0.5 * (pt.max() + pt.min()) * te
    region = rectangle(centre[0], centre[1], math.atan2(ne[1], ne[0]), depth, width)
    blockers = obstacles.hits(region, support_height=0.0, exclude=exclude)
    if blockers:
        return RejectedCandidate(obj.id, "edge", "interaction_region_blocked", tuple(h.id for h in blockers), constraint_id)

    fc = np.array([obj.x, obj.y]) + ne * travel
    on_edge = mid + te * float((fc - mid) @ te)  # the edge point in line with the object's centre
    thumb = EDGE_PINCH.thumb_target(on_edge, ne, overhang, table.height, hand)
    ne3 = np.array([ne[0], ne[1], 0.0])
    a = tilted(ne3, DOWN, config.edge_pitch)
    g = EDGE_PINCH.tcp_for(thumb, tool_rotation(a, -ne3), hand)
    overhang_middle = fc + ne * (0.5 * extent - 0.5 * overhang)  # where the pinch holds it: its HIR's centre
    return _constraint_grasp(obj, "edge", constraint_id, ne, travel, g, a, -ne3, around, exclude,
                             pinch=(thumb, table, overhang_middle))


def edge_pinch_clearance(T_bin_tcp: np.ndarray, hand: HandModel, table: Table, walls: tuple[Wall, ...]) -> tuple[float, str]:
    """How far (m) the edge pinch posture's thumb tip keeps from entering ``table`` or a
    bin wall at the TCP pose ``T_bin_tcp`` (4, 4, bin frame), and what it is nearest.

    The thumb tip is a disc of the finger width (:data:`~spatial.edge_pinch.EDGE_PINCH`
    gives where it lies in the TCP frame); its clearance to the table is the distance
    from its centre to the table's box (the tip below the top and beside the outline,
    or above the top) less its radius, to a wall the distance to the wall's inner face
    less its radius. Negative: the thumb would land inside.
    """
    tip = EDGE_PINCH.tips_in(T_bin_tcp, hand)[0]
    r = 0.5 * hand.finger_width
    best = (box_clearance(tip, r, (table.x, table.y), table.yaw, table.size), table.id)
    for w in walls:
        d = float((tip[:2] - np.asarray(w.point, float)) @ np.asarray(w.inward, float)) - r
        if d < best[0]:
            best = (d, w.id)
    return best


def _constraint_grasp(
    obj: PlacedObject,
    kind: str,
    constraint_id: str,
    direction: np.ndarray,
    travel: float,
    grasp_position: np.ndarray,
    approach: np.ndarray,
    x_hint: np.ndarray,
    around: Surroundings,
    exclude: set[str],
    pinch: tuple[np.ndarray, Table, np.ndarray] | None = None,
) -> Candidate | RejectedCandidate:
    """The common end of a wall or edge grasp once path and regions are free.

    Intermediate poses every ``path_step`` along ``direction`` (2,) for ``travel`` m,
    all reachable; the final grasp at ``grasp_position`` (3,) with an approach near
    ``approach`` (3,), reachable with its pregrasp; the neighbourhood of the final
    grasp's HIR; capability = mean over the path and the final grasp.
    """
    obstacles, reach, hand, config = around.obstacles, around.reach, around.hand, around.config
    distances = _path_distances(travel, config.path_step)
    palm = PalmCheck.of(obstacles, hand, config)
    lost, path = _path_poses(obj, direction, distances, reach, config, palm)
    if lost is not None:
        return RejectedCandidate(obj.id, kind, "path_unreachable", (), constraint_id, detail=lost)
    def best(position: np.ndarray, preferred: np.ndarray, angle: float):
        def palm_clear(idx: np.ndarray, mask: np.ndarray) -> np.ndarray:
            return palm.approach_mask(position[None], x_hint[None], reach.directions_bin, hand.pregrasp_height, mask)

        return reach.best(position[None], preferred, angle, back_off=hand.pregrasp_height, refine=palm_clear)

    g_found, g_app, _, g_cap = best(grasp_position, approach, config.edge_max_tilt)
    if pinch is not None and g_found[0]:  # the thumb where it was planned, for the approach found
        grasp_position = EDGE_PINCH.tcp_for(pinch[0], tool_rotation(g_app[0], x_hint), hand)
        g_found, g_app, _, g_cap = best(grasp_position, g_app[0], 1e-6)
    if not g_found[0]:
        return RejectedCandidate(obj.id, kind, "unreachable", (), constraint_id, detail=f"final {kind} grasp unreachable")
    a = g_app[0]
    if pinch is not None:
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = tool_rotation(a, x_hint), grasp_position
        clear, what = edge_pinch_clearance(T, hand, pinch[1], palm.walls)
        if clear < 0.0:
            return RejectedCandidate(obj.id, kind, "interaction_region_blocked", (what,), constraint_id,
                                     detail=f"the edge pinch's thumb would enter {what} by {-clear * 1000:.0f} mm")
    grasp = tcp_pose(grasp_position, a, x_hint)
    pregrasp = tcp_pose(grasp_position - hand.pregrasp_height * a, a, x_hint)
    yaw = math.atan2(direction[1], direction[0])
    held = grasp_position[:2] if pinch is None else pinch[2]
    hir = rectangle(held[0], held[1], yaw, hand.hir_length, hand.hir_width)
    neighbourhood = tuple(obstacles.hits(hir, support_height=obj.support_height, exclude=exclude))
    caps = [c for _, _, c in path] + [float(g_cap[0])]
    poses = tuple(path) if travel > 1e-6 else ()
    return Candidate(obj.id, kind, constraint_id, grasp, pregrasp, float(np.mean(caps)), neighbourhood, travel, poses)
