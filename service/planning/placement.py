"""Finger-aware top grasps: where the three fingertips land, for every hand yaw and opening.

Beyond the paper's finger position planner (Section II-D, which looks for free pixels
only when the bin is full), every top-grasp candidate is scored here against what
perception sees: the perceived objects' footprints, the bin walls and the tables.

Candidates: the hand's thumb-to-fingers axis starts across the object's minor axis
(the paper's grasp); it turns about the approach axis by the rotations of
:func:`service.planning.fingers.search.candidate_angles` (the initial and the mirrored
hand, then 1-degree steps; any rotation for spheres and round ellipsoids, at most
+-10 degrees for elongated shapes and boxes, :func:`rotation_limit_deg`; the world
model lets an elongated ellipsoid that fits the hand's aperture turn any way, so that
the fingertips can go down beyond its rounded ends, but such a turn beyond the
shape's +-10 degrees is a candidate only with every fingertip a finger width off the
walls and tables: squeezed by its ends along a wall, the object is crushed or slips
in the physics cell), at every
metacarpal opening of ``openings_deg`` (the default pregrasp 0, wider by 2, 4, 6
degrees, and narrower ones, negative, when the hand allows them and the object is
narrow enough that the narrower fingertips still clear it).

Each fingertip is a disc of diameter ``hand.finger_width`` on the floor plane:

- **hard limits**: its clearance to every bin wall's inner face and to every table
  standing above the object's support (``wall_clearance``, m; negative inside). A
  candidate with a fingertip in a wall or a table is infeasible.
- **cost**: its overlap with each perceived neighbour taller than the fingertips
  (``r - signed distance`` of the disc centre to the neighbour's convex footprint,
  the distance taken as the largest edge half-plane distance, which never
  underestimates an overlap). A neighbour that lies within a finger width of a wall
  (``wall_bound``) cannot give way when pierced, so its overlap costs
  ``bound_weight`` times more. Clearances to walls under ``wall_margin`` (perception
  error) cost what they lack of it.
- **a flat-topped, wall-held neighbour under a fingertip's centre** is a hard limit
  too: a disc reaching more than its radius into a box that lies within a finger
  width of a wall lands on its flat top, and the box neither gives way (a stiffer
  finger presses it against the wall) nor lets the finger slide off (a compliant
  finger slides off an edge it only clips, or down a round neighbour's flank).

The chosen placement is the feasible candidate of least cost, earlier candidates
(smaller opening, smaller turn) winning ties; without a feasible one, the candidate
that reaches least into a wall (or past a wall-held box's edge) is returned with
``feasible`` False.

All geometry in the bin frame, m and rad; pure numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from spatial.footprint import MitredBox, edge_normals, mitred_box
from service.domain.hand import HandModel
from service.domain.scene import PlacedObject
from service.planning.fingers.search import candidate_angles, rotation_limit_deg
from service.planning.neighbours import Obstacles

#: Overlap (m) below which a fingertip is not in contact with a neighbour.
CONTACT_TOLERANCE = 0.002


@dataclass(frozen=True, eq=False)
class Placement:
    """The fingertips of one top-grasp candidate and what they meet.

    Attributes:
        yaw: direction of the hand's x axis (thumb toward the fingers), rad, bin frame.
        rotation: turn from the initial axis (object's minor axis), rad in (-pi, pi].
        opening_deg: metacarpal opening beyond the default pregrasp (negative: narrower).
        tips: (3, 2) fingertip centres, m: thumb, finger 1, finger 2.
        wall_clearance: smallest clearance of a fingertip disc to a wall or a table, m
            (negative: inside); ``inf`` when none is near.
        overlap: summed overlap of the fingertip discs with neighbours, m.
        contacts: neighbours under a fingertip (overlap above ``CONTACT_TOLERANCE``).
        wall_bound: the contacts that a wall keeps from giving way.
        feasible: no fingertip in a wall or a table, and no fingertip's centre over a
            flat-topped neighbour that a wall holds.
        cost: the search's cost (m of weighted overlap plus missing wall margin).
        centre: the hand's centre on the floor plane (x, y), m: the ``centre`` searched
            about, or the object's centre shifted along the hand's x axis
            (:func:`search_placement`, ``shifts``).
    """

    yaw: float
    rotation: float
    opening_deg: float
    tips: np.ndarray
    wall_clearance: float
    overlap: float
    contacts: tuple[str, ...]
    wall_bound: tuple[str, ...]
    feasible: bool
    cost: float
    centre: tuple[float, float] = (0.0, 0.0)

    def to_dict(self) -> dict:
        return {
            "yaw": float(self.yaw), "rotation": float(self.rotation), "opening": float(self.opening_deg),
            "fingertips": [[float(v) for v in p] for p in self.tips],
            "wall_clearance": float(self.wall_clearance) if math.isfinite(self.wall_clearance) else None,
            "overlap": float(self.overlap), "contacts": list(self.contacts), "wall_bound": list(self.wall_bound),
            "feasible": bool(self.feasible),
        }


def openings_for(obj: PlacedObject, hand: HandModel, openings_deg: tuple[float, ...], min_opening_deg: float = 0.0) -> tuple[float, ...]:
    """The openings searched for ``obj``: ``openings_deg``, preceded by narrower ones
    (down to ``min_opening_deg``, in the same steps) whose fingertips still clear the
    object's half width by a finger radius."""
    step = (openings_deg[1] - openings_deg[0]) if len(openings_deg) > 1 else 2.0
    narrow: list[float] = []
    o = -step
    while min_opening_deg < 0 and o >= min_opening_deg - 1e-9:
        hx = 0.5 * hand.thumb_to_fingers + hand.metacarpal_length * math.sin(math.radians(o))
        if hx - hand.finger_width < 0.5 * obj.entry.width:
            break
        narrow.append(o)
        o -= step
    return tuple(sorted(narrow, reverse=True)) + tuple(openings_deg)


def search_placement(
    obj: PlacedObject,
    obstacles: Obstacles,
    hand: HandModel,
    *,
    base_yaw: float,
    centre: tuple[float, float],
    openings_deg: tuple[float, ...] = (0.0, 2.0, 4.0, 6.0),
    limit_deg: int | None | str = "auto",
    wall_margin: float = 0.005,
    bound_weight: float = 4.0,
    shift: bool = True,
    off_centre_margin: float = 0.005,
    shift_weight: float = 0.5,
    max_shifted: int = 96,
    fallbacks: int = 8,
) -> Placement:
    """The best fingertip placement of a top grasp of ``obj`` (module docstring).

    When no candidate about ``centre`` is feasible (and ``shift``), each candidate is
    tried again with the hand's centre moved off the object's centre along its own
    x axis (thumb toward the fingers) by :func:`wall_shifts`: the least shift that
    keeps every fingertip ``wall_margin`` off the walls, within the gap between the
    object and the fingertip the shift moves toward (less ``off_centre_margin``), so
    the fingers still descend beside the object and the compliant close centres it.
    Only the shifted candidates whose fingertips then clear the walls are scored in
    full, the ``max_shifted`` least shifted of them (or, when none clears, the
    ``fallbacks`` that reach least into a wall); a shift costs ``shift_weight`` m per m. The feasible candidate of least cost of that pass
    is returned; without one, the candidate of either pass that reaches least into
    a wall (or past a wall-held box's edge).

    Args:
        obj: the perceived object (bin frame).
        obstacles: the perceived scene's obstacles (objects, walls, tables).
        hand: finger width, fingertip layout, metacarpal length.
        base_yaw: initial direction of the hand's x axis (rad, bin frame).
        centre: the hand's centre on the floor plane (m).
        openings_deg: metacarpal openings, searched in this order.
        limit_deg: largest turn (whole deg) from the initial or mirrored hand; None
            any; ``"auto"`` by the object's shape (:func:`rotation_limit_deg`).
    """
    limit = rotation_limit_deg(obj.entry.shape, obj.entry.dimensions) if limit_deg == "auto" else limit_deg
    base_deg, dev_deg = candidate_angles(limit)
    rot = np.radians(base_deg + dev_deg)  # (K,)
    opens = np.asarray(openings_deg, dtype=np.float64)
    local = np.stack([hand.fingertips(0.0, float(o)) for o in opens])  # (L, 3, 2)
    L, K = len(opens), len(rot)
    # candidates flattened opening-major (index l * K + k): earlier ones win ties
    lvl, cand = np.repeat(np.arange(L), K), np.tile(np.arange(K), L)
    ca, sa = np.cos(base_yaw + rot), np.sin(base_yaw + rot)
    lx, ly = local[:, None, :, 0], local[:, None, :, 1]
    tx = (ca[None, :, None] * lx - sa[None, :, None] * ly + centre[0]).reshape(L * K, 3)
    ty = (sa[None, :, None] * lx + ca[None, :, None] * ly + centre[1]).reshape(L * K, 3)
    radius = float(np.hypot(local[..., 0], local[..., 1]).max()) + 0.5 * hand.finger_width
    # a turn of an elongated ellipsoid beyond its shape's own limit (held by its rounded
    # ends) is a candidate only with every fingertip a finger width off the walls and tables
    shape_limit = rotation_limit_deg(obj.entry.shape, obj.entry.dimensions) if obj.entry.shape == "ellipsoid" else None
    beyond = np.abs(dev_deg[cand]) > (np.inf if shape_limit is None else shape_limit)  # (L * K,)
    first = _Pass(obj, obstacles, hand, (tx, ty), beyond, wall_margin, bound_weight, around=centre, radius=radius)
    if first.found() or not shift or first.wall_c is None:
        return first.placement(rot[cand], opens[lvl], base_yaw, first.best(), centre)
    # the shifts, about the object's centre: each tip-wall clearance moves with the centre
    wi = obstacles.wall_inward  # (W, 2)
    c = first.wall_c + ((np.array([obj.x, obj.y]) - np.asarray(centre)) @ wi.T)  # (L * K, 3, W)
    u = np.stack([ca, sa], axis=1)  # (K, 2): each rotation's x axis
    along = u @ (obj.footprint - np.array([obj.x, obj.y])).T  # (K, V): the object's extent along it
    reach_x = np.abs(local[:, 0, 0])[lvl] - 0.5 * hand.finger_width - off_centre_margin  # (L * K,)
    room_pos = reach_x - along.max(axis=1)[cand]  # toward the fingers: the thumb nears the object
    room_neg = reach_x + along.min(axis=1)[cand]
    # the clearance each candidate must keep: a finger width for a turn beyond the shape's limit
    need = np.where(beyond, hand.finger_width, 0.0)
    off, clear = wall_shifts(c, (u @ wi.T)[cand], np.maximum(need, wall_margin), room_pos, room_neg)
    pick = np.nonzero((off != 0.0) & (clear >= need))[0]
    if len(pick) > max_shifted:  # the least shifted ones, in the search's order
        pick = np.sort(pick[np.argsort(np.abs(off[pick]), kind="stable")[:max_shifted]])
    if not len(pick):  # none clears: the shifted ones that reach least into a wall
        worth = np.where((off != 0.0) & ~beyond, clear, -np.inf)
        pick = np.argsort(-worth, kind="stable")[:fallbacks]
        pick = np.sort(pick[np.isfinite(worth[pick])])
    if not len(pick):
        return first.placement(rot[cand], opens[lvl], base_yaw, first.best(), centre)
    k = cand[pick]
    sx, sy = off[pick] * ca[k], off[pick] * sa[k]  # (P,) the shifts from the object's centre
    dx, dy = obj.x - centre[0] + sx, obj.y - centre[1] + sy
    second = _Pass(obj, obstacles, hand, (tx[pick] + dx[:, None], ty[pick] + dy[:, None]), beyond[pick], wall_margin,
                   bound_weight, around=(obj.x, obj.y), radius=radius + float(np.abs(off[pick]).max()),
                   extra_cost=shift_weight * np.abs(off[pick]))
    if second.found() or second.worst() > first.worst():
        i = second.best()
        return second.placement(rot[k], opens[lvl[pick]], base_yaw, i, (obj.x + float(sx[i]), obj.y + float(sy[i])))
    return first.placement(rot[cand], opens[lvl], base_yaw, first.best(), centre)


def wall_shifts(c: np.ndarray, gain: np.ndarray, margin: np.ndarray | float, room_pos: np.ndarray,
                room_neg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Shifts of the hand's centre along its x axis that take M candidates' fingertips
    out of the walls: (M,) shifts (m, positive toward the fingers) and (M,) the
    fingertips' least wall clearance (m) after them.

    ``c`` (M, 3, W): each fingertip disc's clearance to each wall with the hand at the
    object's centre (m); ``gain`` (M, W): the clearance each wall gains per m of shift
    (the x axis dotted with the wall's inward normal). A shift is the least that keeps
    every clearance at least ``margin`` (m, (M,) or one for all), clamped to
    ``room_pos`` / ``room_neg`` (M,) m, the gaps between the object and the fingertip
    the shift moves toward; 0 where walls on both sides ask for opposite shifts."""
    a = gain[:, None, :]  # (M, 1, W)
    with np.errstate(divide="ignore", invalid="ignore"):
        bound_s = (np.reshape(margin, (-1, 1, 1)) - c) / a
    lo = np.where(a > 1e-9, bound_s, -np.inf).max(axis=(1, 2))  # (M,): s >= lo
    hi = np.where(a < -1e-9, bound_s, np.inf).min(axis=(1, 2))  # s <= hi
    s = np.where(lo > 0.0, lo, np.where(hi < 0.0, hi, 0.0))
    s = np.where(lo > hi, 0.0, s)
    s = np.clip(s, -np.maximum(room_neg, 0.0), np.maximum(room_pos, 0.0))
    return s, (c + s[:, None, None] * a).min(axis=(1, 2))


class _Pass:
    """M top-grasp candidates, their fingertips ``tips`` ((M, 3) x and (M, 3) y, m,
    bin frame) scored against the perceived scene: the hard limits and the cost of
    the module docstring. ``beyond`` (M,): the candidates turned beyond their shape's
    own limit, which must keep every fingertip a finger width off the walls; every fingertip lies within ``radius`` (m) of ``around`` (x, y);
    ``extra_cost`` (M,) m is added to each candidate's cost."""

    def __init__(self, obj: PlacedObject, obstacles: Obstacles, hand: HandModel, tips: tuple[np.ndarray, np.ndarray],
                 beyond: np.ndarray, wall_margin: float, bound_weight: float, *, around: tuple[float, float],
                 radius: float, extra_cost: np.ndarray | None = None) -> None:
        tx, ty = tips
        r = 0.5 * hand.finger_width
        scene = obstacles.scene

        wp, wi = obstacles.wall_points, obstacles.wall_inward  # (W, 2) each
        self.wall_c: np.ndarray | None = None  # (M, 3, W): each tip's clearance to each wall face
        if len(wp):
            self.wall_c = (tx[..., None] - wp[:, 0]) * wi[:, 0] + (ty[..., None] - wp[:, 1]) * wi[:, 1] - r
            clearance = self.wall_c.min(axis=-1)
        else:
            clearance = np.full(tx.shape, np.inf)
        for t in scene.tables:
            if t.height <= obj.support_height + obstacles.margin:
                continue
            clearance = np.minimum(clearance, _signed_distance(tx, ty, t.polygon) - r)

        near = np.nonzero(
            (np.linalg.norm(obstacles.centres - np.asarray(around), axis=1) < radius + obstacles.radii)
            & (obstacles.tops > obj.support_height + obstacles.margin)
        )[0]
        ids: list[str] = []
        depths: list[np.ndarray] = []
        rows: list[int] = []
        flat: list[bool] = []
        for i in near:
            body = scene.objects[int(i)]
            if body.id == obj.id:
                continue
            ids.append(body.id)
            depths.append(_depth_in_box(tx, ty, body.footprint, r, obstacles.normals[int(i)], obstacles.mitred_box(int(i), r)))
            rows.append(int(i))
            flat.append(body.entry.shape == "box")
        if depths:
            d = np.stack(depths)  # (N, M, 3)
            # a neighbour is held by a wall where it lies within a finger width of one, or
            # where a fingertip would push it (away from the tip's centre) farther than it
            # can go before it meets a wall
            bound_tip = (obstacles.wall_gaps[rows] < hand.finger_width + CONTACT_TOLERANCE)[:, None, None] & (d > 0.0)
            n_i, m_i, t_i = np.nonzero(d > CONTACT_TOLERANCE)
            if len(n_i) and len(wi):
                # the fingertip pushes the neighbour out through the edge nearest its centre
                # (the minimum push vector): along minus that edge's outward normal
                out = np.empty((len(n_i), 2))
                for j in np.unique(n_i):
                    sel = n_i == j
                    poly, nrm = scene.objects[rows[j]].footprint, obstacles.normals[rows[j]]
                    px, py = tx[m_i[sel], t_i[sel]], ty[m_i[sel], t_i[sel]]
                    edge = (np.outer(px, nrm[:, 0]) + np.outer(py, nrm[:, 1]) - (poly * nrm).sum(axis=1)).argmax(axis=1)
                    out[sel] = nrm[edge]
                toward = out @ wi.T  # (C, W): how directly the pushed neighbour moves at each wall
                with np.errstate(divide="ignore"):
                    travel = np.where(toward > 0.05, obstacles.wall_gaps_each[np.asarray(rows)[n_i]] / toward, np.inf)
                short = travel.min(axis=1) < d[n_i, m_i, t_i] + CONTACT_TOLERANCE
                bound_tip[n_i[short], m_i[short], t_i[short]] = True
            tip_cost = np.where(bound_tip, bound_weight * d, d).max(axis=0)  # (M, 3)
            tip_overlap = d.max(axis=0)
            held = bound_tip & np.array(flat)[:, None, None]
            # how far short (m) of a wall-held box each candidate's deepest fingertip centre stays
            held_clear = r - np.where(held, d, 0.0).max(axis=(0, 2)) if held.any() else np.full(len(tx), np.inf)
            bound = bound_tip.any(axis=2)  # (N, M)
        else:
            d = bound = None
            tip_cost = np.zeros(tx.shape)
            tip_overlap = np.zeros(tx.shape)
            held_clear = np.full(len(tx), np.inf)
        min_clear = clearance.min(axis=1)  # (M,): of the 3 tips
        ok = ~beyond | (min_clear >= hand.finger_width)
        cost = tip_cost.sum(axis=1) + np.maximum(0.0, wall_margin - min_clear)
        if extra_cost is not None:
            cost = cost + extra_cost
        self.cost = cost
        self.feasible = ok & (min_clear >= 0.0) & (held_clear >= 0.0)
        self.depth_ok = np.where(ok, np.minimum(min_clear, held_clear), -np.inf)  # (M,): larger is better
        self.tx, self.ty = tx, ty
        self.d, self.ids, self.bound = d, ids, bound
        self.tip_overlap, self.min_clear = tip_overlap, min_clear

    def found(self) -> bool:
        """Whether some candidate is feasible."""
        return bool(self.feasible.any())

    def worst(self) -> float:
        """How far (m) the candidate that reaches least into a wall (or past a wall-held
        box's edge) stays clear of it (negative: inside); -inf without a candidate."""
        return float(self.depth_ok.max()) if self.depth_ok.size else -math.inf

    def best(self) -> int:
        """The chosen candidate: the feasible one of least cost, earlier ones winning
        ties; without one, the one that reaches least into a wall."""
        flat_cost = np.where(self.feasible, self.cost, np.inf)
        return int(np.argmin(flat_cost)) if np.isfinite(flat_cost).any() else int(np.argmax(self.depth_ok))

    def placement(self, rot: np.ndarray, opens: np.ndarray, base_yaw: float, i: int,
                  centre: tuple[float, float]) -> Placement:
        """Candidate ``i`` as a :class:`Placement` (``rot`` (M,) the candidates' turns,
        rad; ``opens`` (M,) their openings, deg; ``centre`` its hand's centre, m)."""
        contacts: list[str] = []
        walled: list[str] = []
        if self.d is not None:
            hit = self.d[:, i, :].max(axis=1) > CONTACT_TOLERANCE
            contacts = [self.ids[j] for j in np.nonzero(hit)[0]]
            walled = [self.ids[j] for j in np.nonzero(hit)[0] if self.bound[j, i]]
        rotation = float(rot[i])
        rotation = math.atan2(math.sin(rotation), math.cos(rotation))
        tips = np.stack([self.tx[i], self.ty[i]], axis=1)
        return Placement(
            yaw=math.atan2(math.sin(base_yaw + rotation), math.cos(base_yaw + rotation)),
            rotation=0.0 if abs(rotation) < 1e-12 else rotation,
            opening_deg=float(opens[i]),
            tips=tips,
            wall_clearance=float(self.min_clear[i]),
            overlap=float(self.tip_overlap[i].sum()),
            contacts=tuple(contacts),
            wall_bound=tuple(walled),
            feasible=bool(self.feasible[i]),
            cost=float(self.cost[i]),
            centre=(float(centre[0]), float(centre[1])),
        )


def _fingertip_depth(
    x: np.ndarray, y: np.ndarray, poly: np.ndarray, r: float, normals: np.ndarray | None = None
) -> np.ndarray:
    """``max(0, r - _signed_distance(x, y, poly))``: how far fingertip discs of radius
    ``r`` (m) centred at (x, y) reach into a convex CCW polygon, by the same bound
    (``normals``: the polygon's :func:`edge_normals`, when known).

    Only the points inside the bounding box of the polygon grown by ``r`` along every
    edge normal (its mitred offset, outside which every point is at least ``r`` from
    an edge's line) are computed; every other depth is 0, as the full formula gives.
    """
    n = edge_normals(poly) if normals is None else normals
    return _depth_in_box(x, y, poly, r, n, mitred_box(poly, r, n))


def _depth_in_box(
    x: np.ndarray, y: np.ndarray, poly: np.ndarray, r: float, normals: np.ndarray, box: MitredBox | None
) -> np.ndarray:
    """:func:`_fingertip_depth` with the polygon's :func:`mitred_box` at ``r`` (m) known
    (None: every point computed)."""
    if box is None:
        return np.maximum(0.0, r - _signed_distance(x, y, poly, normals))
    depth = np.zeros(np.shape(x))
    (x0, y0), (x1, y1) = box
    inside = (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)
    if inside.any():
        depth[inside] = np.maximum(0.0, r - _signed_distance(x[inside], y[inside], poly, normals))
    return depth


def _signed_distance(x: np.ndarray, y: np.ndarray, poly: np.ndarray, normals: np.ndarray | None = None) -> np.ndarray:
    """Largest edge half-plane distance of points (x, y) to a convex CCW polygon (m):
    negative inside (minus the depth), a lower bound of the distance outside
    (``normals``: the polygon's :func:`edge_normals`, when known)."""
    n = edge_normals(poly) if normals is None else normals
    off = (poly * n).sum(axis=1)  # n_e . v_e
    lead = (-1,) + (1,) * np.ndim(x)  # edges first: each edge's distances one contiguous run
    dist = n[:, 0].reshape(lead) * x  # (E, *x.shape)
    dist += n[:, 1].reshape(lead) * y
    dist -= off.reshape(lead)
    return dist.max(axis=0)
