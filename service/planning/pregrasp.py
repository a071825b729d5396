"""Pre-grasp actions planned in the world model (the paper's future work, Section V).

When an ordered object has no feasible grasp, the rejections of its candidates name
the objects in the way (a wall grasp's slide path or interaction region, an edge
grasp's path). :func:`plan_relocations` looks for a **relocate**: pick a blocker that is
not itself ordered with its own top grasp and put it down on a free spot of the bin,
such that, in the world model rebuilt with the blocker at that spot,
the ordered object gets a grasp node. The action enables that grasp.

Several blockers (at most ``max_moves``) are moved one after the other in the world
model, nearest the ordered object first (then in the other orders, the first mover's
best ``spot_tries`` spots each); ordered blockers are taken as delivered
(they leave the bin by their own grasp). Only when the world model rebuilt after
every move gives the ordered object a grasp node is the first move returned: the
next iteration perceives the bin anew and plans the rest again.

Free spots come from the perceived scene: the positions (on a ``spot_step`` grid)
where the blocker's footprint, at its yaw, keeps ``spot_margin`` from every wall and
every other perceived object and from the ordered object; of the farthest from the
ordered object, those the arm reaches with a top grasp, best capability first.
A spot is taken only when the whole move there is reachable
(:func:`transfer_unreachable`): the pick sequence carries the object up to
``CARRY_ABOVE_WALLS`` above the walls, across the bin's centre to above the spot, and
puts it down at the hand orientation of its pick; a mover with no such spot is not
relocated.

Everything is pure: the scene is the perceived one, nothing is executed here. Bin
frame, m, rad.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from service.domain.hand import HandModel
from service.domain.scene import PlacedObject, ResolvedScene
from service.domain.world import ActionKind, GraspNode, PreGraspAction, WorldModel
from service.planning.config import PlannerConfig
from service.planning.feasibility import Reach
from service.planning.neighbours import Obstacles
from service.planning.poses import DOWN, CapabilityLike, turn_hand
from service.planning.world_model import build_world_model
from spatial.footprint import (
    bounding_radius,
    edge_normals,
    half_plane_depth,
    penetration,
    swept_hull,
)
from spatial.transforms import Pose6D


def free_spots(
    scene: ResolvedScene, mover: PlacedObject, avoid: Sequence[np.ndarray], *, step: float = 0.01, margin: float = 0.01
) -> list[tuple[float, float]]:
    """Centres (x, y) where ``mover`` (at its yaw) fits: ``margin`` from the walls and
    from every other object, clear of the polygons ``avoid``; farthest from the
    centroid of ``avoid`` first (``mover``'s own spot excluded)."""
    lx, ly = scene.inner_size[0], scene.inner_size[1]
    local = mover.footprint - np.array([mover.x, mover.y])
    ex = float(np.abs(local[:, 0]).max()) + margin
    ey = float(np.abs(local[:, 1]).max()) + margin
    xs = np.arange(-0.5 * lx + ex, 0.5 * lx - ex + 1e-9, step)
    ys = np.arange(-0.5 * ly + ey, 0.5 * ly - ey + 1e-9, step)
    if not len(xs) or not len(ys):
        return []
    X, Y = np.meshgrid(xs, ys)
    pts_all = np.column_stack([X.ravel(), Y.ravel()])
    ok = np.ones(len(pts_all), bool)
    others = [o.footprint for o in scene.objects if o.id != mover.id] + list(avoid)
    # the mover at (X, Y) overlaps a convex polygon P iff the Minkowski sum test fails on
    # every separating axis: test the axes of both polygons (separating-axis theorem)
    own = edge_normals(local + 0.0)
    for P in others:
        normals = np.concatenate([edge_normals(P), own])  # (K, 2)
        pp, mm = P @ normals.T, local @ normals.T  # (N, K), (M, K)
        lo = pp.min(axis=0) - mm.max(axis=0) - margin  # separated along n when n.c <= lo ...
        hi = pp.max(axis=0) - mm.min(axis=0) + margin  # ... or n.c >= hi
        c = pts_all @ normals.T  # (G, K)
        ok &= ((c <= lo) | (c >= hi)).any(axis=1)
    pts = pts_all[ok]
    if not len(pts):
        return []
    ref = np.mean([p.mean(axis=0) for p in avoid], axis=0) if avoid else np.array([mover.x, mover.y])
    d = np.linalg.norm(pts - ref, axis=1)
    pts = pts[np.argsort(-d, kind="stable")]
    return [(float(x), float(y)) for x, y in pts]


def _reachable_first(spots, mover: PlacedObject, reach: Reach, hand: HandModel, config: PlannerConfig, n: int = 80):
    """The spots that the arm reaches with a top grasp (grasp and pregrasp), ``n`` at a
    time in the order of ``spots``, each ``n`` best capability first (the capability map
    decides, as for every grasp); a generator, so a caller that needs few checks few."""
    for k in range(0, len(spots), n):
        chunk = spots[k:k + n]
        cand = np.array([[x, y, mover.z] for x, y in chunk])
        found, _, _, cap = reach.best(cand, DOWN, config.top_max_tilt, back_off=hand.pregrasp_height)
        for i in np.argsort(-cap, kind="stable"):
            if found[i]:
                yield chunk[int(i)]


#: Heights (m) above the bin's walls to which the pick sequence lifts a grasped object,
#: the first it reaches (its lift height, then lower near the edge of the workspace),
#: and the lowest lift, above the grasp. The transfer runs from there across the bin's
#: centre at the first of these heights.
LIFT_ABOVE_WALLS: tuple[float, ...] = (0.10, 0.06)
LIFT_ABOVE_GRASP = 0.06


def _leg(a: np.ndarray, b: np.ndarray, u: np.ndarray, v: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """(K, 3) points from ``a`` to ``b`` (both included), at most ``step`` m apart, and
    (K, 3) unit approaches turning from ``u`` to ``v`` along them (normalised linear
    blend, which turns as a slerp does for the angles of a top grasp)."""
    k = max(1, math.ceil(float(np.linalg.norm(b - a)) / step - 1e-9))
    s = np.linspace(0.0, 1.0, k + 1)[:, None]
    d = (1.0 - s) * u + s * v
    return (1.0 - s) * a + s * b, d / np.linalg.norm(d, axis=1, keepdims=True)


def place_pose(pick: Pose6D, spot: tuple[float, float], mover: PlacedObject) -> Pose6D:
    """The TCP pose (bin frame) that puts ``mover``, picked at ``pick``, down centred on
    ``spot`` (x, y m): the pick's pose moved by the object's displacement."""
    return dataclasses.replace(pick, x=pick.x + spot[0] - mover.x, y=pick.y + spot[1] - mover.y)


def transfer_unreachable(
    reach: Reach, scene: ResolvedScene, pick: Pose6D, place: Pose6D, hand: HandModel, *,
    lift_above_walls: Sequence[float] = LIFT_ABOVE_WALLS, lift_above_grasp: float = LIFT_ABOVE_GRASP,
    step: float = 0.02,
) -> str | None:
    """Why the arm cannot carry an object picked at TCP pose ``pick`` to ``place`` (both
    bin frame), or None when it can.

    The move the pick sequence runs, every ``step`` m, checked on the capability map as
    grasps are (the map's nodes around each point agree, :meth:`Reach.reachable_pairs`,
    for the map's direction nearest to the approach there): the lift straight up with
    the pick's approach, to the first of ``lift_above_walls`` (m above the walls) that
    it reaches, else ``lift_above_grasp`` above the pick; from there across to above
    the bin's centre at the carrying height (the first of ``lift_above_walls``), the
    approach turning from the pick's to straight down; on to ``hand.pregrasp_height``
    above the place pointing down; then down to the place, turning to the place's
    approach."""
    walls = float(scene.inner_size[2])
    a_pick, a_place = pick.matrix()[:3, 2], place.matrix()[:3, 2]
    start = np.array([pick.x, pick.y, pick.z])

    def blocked(name: str, pts: np.ndarray, approach: np.ndarray) -> str | None:
        d = np.argmax(approach @ reach.directions_bin.T, axis=1)
        ok = reach.reachable_pairs(reach.to_robot(pts), d)
        if ok.all():
            return None
        x, y, z = pts[int(np.argmin(ok))]
        return f"{name} leaves the arm's reach at ({x:.3f}, {y:.3f}, {z:.3f}) m, bin frame"

    lifted = None
    for h in [walls + a for a in lift_above_walls] + [pick.z + lift_above_grasp]:
        top = np.array([pick.x, pick.y, max(h, pick.z)])
        why = blocked("the lift", *_leg(start, top, a_pick, a_pick, step))
        if why is None:
            lifted = top
            break
    if lifted is None:
        return why
    carry = walls + max(lift_above_walls, default=0.0)
    via = np.array([0.0, 0.0, max(carry, lifted[2], place.z + hand.pregrasp_height)])
    above = np.array([place.x, place.y, place.z + hand.pregrasp_height])
    legs = (
        ("the transfer", _leg(lifted, via, a_pick, DOWN, step)),
        ("the transfer", _leg(via, above, DOWN, DOWN, step)),
        ("the put-down", _leg(above, np.array([place.x, place.y, place.z]), DOWN, a_place, step)),
    )
    for name, (pts, approach) in legs:
        why = blocked(name, pts, approach)
        if why is not None:
            return why
    return None


def _carryable(spots, mover: PlacedObject, pick: GraspNode, scene: ResolvedScene, reach: Reach, hand: HandModel,
               n: int) -> list[tuple[float, float]]:
    """The first ``n`` of ``spots`` (an iterable), in their order, to which the arm can
    carry ``mover`` picked by ``pick`` (:func:`transfer_unreachable`)."""
    pose = turn_hand(pick.grasp_pose, pick.finger_rotation)
    out: list[tuple[float, float]] = []
    for s in spots:
        if len(out) >= n:
            break
        if transfer_unreachable(reach, scene, pose, place_pose(pose, s, mover), hand) is None:
            out.append(s)
    return out


class _Budget:
    """World-model rebuilds left to one planning iteration's pre-grasp search, and what
    the search found for first movers (their top grasps and reachable free spots, by
    start scene and mover id), which every order of the movers starts from."""

    def __init__(self, n: int) -> None:
        self.left = n
        self.first_tops: dict[tuple[int, str], list] = {}
        self.first_spots: dict[tuple[int, str], list] = {}

    def take(self) -> bool:
        self.left -= 1
        return self.left >= 0


def wall_grasp_room(scene: ResolvedScene, target: PlacedObject, hand: HandModel, config: PlannerConfig) -> list[np.ndarray]:
    """Polygons (bin frame) a wall grasp of ``target`` needs free, for every wall listed
    as a constraint: its footprint, the path it slides along to the wall and the
    arm/hand interaction region on the open side after the slide (approximated by the
    final footprint swept back from the wall by the slide plus the region's depth)."""
    out = [target.footprint]
    depth = config.wall_region_depth or hand.thumb_to_fingers
    walls = {w.side: w for w in scene.walls}
    for c in scene.wall_constraints:
        w = walls[c.side]
        n = np.asarray(w.inward, float)
        travel = float(max(0.0, ((target.footprint - w.point) @ n).min() - config.wall_contact_gap))
        out.append(swept_hull(target.footprint - n * travel, n * (travel + depth)))
    return out


def _picks(tops: list[GraspNode]) -> tuple[list[GraspNode], bool]:
    """The top grasps to pick a mover by (those whose fingertips land free, else all)
    and whether a push must free it first."""
    picks = [g for g in tops if g.finger_feasible]
    return (picks, False) if picks or not tops else (tops, True)


def _relocation_chain(start, movers, target, wm_id, capability, hand, config, reach, spot_step, spot_margin, *, tries,
                      budget: _Budget):
    """Move ``movers`` one after the other to free, reachable spots in the world model,
    clear of the room a wall grasp of ``target`` needs (:func:`wall_grasp_room`), to
    which the arm can carry them (:func:`transfer_unreachable`); the first mover's
    best ``tries`` such spots are tried in turn, while ``budget`` lasts.
    Returns (steps, the first mover's top grasp when a push must free it first, the
    target's grasp node in the world model after every move), or None."""
    keep_clear = wall_grasp_room(start, target, hand, config)

    def spots_for(world: ResolvedScene, mover: PlacedObject, pick: GraspNode, n: int) -> list[tuple[float, float]]:
        free = free_spots(world, mover, keep_clear, step=spot_step, margin=spot_margin)
        return _carryable(_reachable_first(free, mover, reach, hand, config), mover, pick, world, reach, hand, n)

    def tops_of(world: ResolvedScene, mover: PlacedObject) -> list[GraspNode] | None:
        if not budget.take():
            return None
        mover_wm = build_world_model(world, capability, hand, config, order=[mover.type], world_model_id=wm_id)
        return [g for g in mover_wm.grasps if g.object_id == mover.id and g.grasp_type == "top"]

    first = start.object(movers[0])
    key0 = (id(start), movers[0])  # the first move starts from the same bin in every order of the movers
    if key0 not in budget.first_tops:
        tops0 = tops_of(start, first)
        if tops0 is None:
            return None
        budget.first_tops[key0] = tops0
    picks0, first_push = _picks(budget.first_tops[key0])
    if not picks0:
        return None
    if key0 not in budget.first_spots:
        budget.first_spots[key0] = spots_for(start, first, picks0[0], tries)
    for spot0 in budget.first_spots[key0]:
        world = start.moved(first.id, *spot0)
        steps: list = [(first, spot0, picks0[0])]
        for mid in movers[1:]:
            mover = world.object(mid)
            tops = tops_of(world, mover)
            if tops is None:
                return None
            picks, _ = _picks(tops)  # a later mover pushed off its wall first: in a later iteration
            spots = spots_for(world, mover, picks[0], 1) if picks else []
            if not spots:
                steps = []
                break
            steps.append((mover, spots[0], picks[0]))
            world = world.moved(mid, *spots[0])
        if not steps:
            continue
        if not budget.take():
            return None
        wm2 = build_world_model(world, capability, hand, config, order=[target.type], world_model_id=wm_id)
        grasps = [g for g in wm2.grasps if g.object_id == target.id]
        if grasps:
            return steps, (picks0[0] if first_push else None), max(grasps, key=lambda n: n.capability_index)
    return None


def plan_relocations(
    scene: ResolvedScene,
    wm: WorldModel,
    capability: CapabilityLike,
    hand: HandModel,
    config: PlannerConfig,
    order: Sequence[str],
    *,
    max_moves: int = 3,
    spot_tries: int = 3,
    spot_step: float = 0.01,
    spot_margin: float = 0.006,
    max_rebuilds: int = 16,
) -> tuple[list[PreGraspAction], list[GraspNode]]:
    """Relocations that enable a grasp of an ordered object that has none (module
    docstring); returns the actions and the grasp nodes they enable (scored in the
    world model rebuilt after the move). The search rebuilds the world model at most
    ``max_rebuilds`` times in all, which bounds its planning time."""
    ordered_types = set(order)
    reach = Reach(capability, scene.T_robot_bin)
    has_grasp = {g.object_id for g in wm.grasps}
    actions: list[PreGraspAction] = []
    enabled: list[GraspNode] = []
    blocked: dict[str, list] = {}
    for r in wm.rejected:
        if r.object_id in has_grasp or not r.blocking:
            continue
        blocked.setdefault(r.object_id, []).append(r)
    if not blocked:
        return actions, enabled
    by_id = {o.id: o for o in scene.objects}
    budget = _Budget(max_rebuilds)
    for target_id, rejections in blocked.items():
        target = by_id[target_id]
        blockers = list(dict.fromkeys(b for r in rejections for b in r.blocking if b in by_id))
        # ordered blockers leave the bin by being delivered; the others are relocated, nearest first
        delivered = {b for b in blockers if by_id[b].type in ordered_types}
        movers = sorted((b for b in blockers if b not in delivered),
                        key=lambda b: math.hypot(by_id[b].x - target.x, by_id[b].y - target.y))
        if not movers or len(movers) > max_moves:
            continue
        start = scene.without(delivered) if delivered else scene
        chain = None
        for perm in itertools.permutations(movers):  # nearest first, then the other orders
            chain = _relocation_chain(start, list(perm), target, wm.id, capability, hand, config, reach, spot_step,
                                      spot_margin, tries=spot_tries, budget=budget)
            if chain is not None or budget.left <= 0:
                break
        if chain is None:
            continue
        steps, first_push, g = chain
        mover, spot, pick = steps[0]
        if first_push is not None:
            found = push_off_wall(scene, first_push, capability, hand, config, wm.id, enables=g.id, target_id=target_id)
            if found is None:
                continue
            push = found[0]
            actions.append(dataclasses.replace(push, reason=f"{push.reason}, before it is moved out of the way of {target_id}"))
            enabled.append(dataclasses.replace(g, requires_action=push.id))
            continue  # the first move is the one to execute now; the next
        delta = np.array(spot) - np.array([mover.x, mover.y])  # iteration plans the rest anew
        dist = float(np.hypot(*delta))
        pick_pose = turn_hand(pick.grasp_pose, pick.finger_rotation)  # the finger-aware placement
        pick_pre = turn_hand(pick.pregrasp_pose, pick.finger_rotation)
        place = place_pose(pick_pose, spot, mover)
        why = "; ".join(sorted({f"{r.grasp_type} grasp of {target_id}: {r.reason}" for r in rejections if r.blocking}))
        aid = f"{mover.id}:relocate:{g.id}"
        actions.append(
            PreGraspAction(
                id=aid, kind="relocate", object_id=mover.id, target_id=target_id,
                direction=(float(delta[0] / dist), float(delta[1] / dist)) if dist > 0 else (0.0, 0.0),
                distance=dist, reason=f"{mover.id} blocks the {why}"
                + (f" ({len(steps)} objects to move)" if len(steps) > 1 else ""),
                enables=g.id, pick_pose=pick_pose, pick_pregrasp=pick_pre, place_pose=place,
                opening_deg=pick.finger_opening,
            )
        )
        enabled.append(dataclasses.replace(g, requires_action=aid))
    return actions, enabled


@dataclass(frozen=True)
class PushLimits:
    """How a push off a wall is sized (see :func:`plan_pushes`).

    Attributes:
        clearance: the fingertips end this far inside the wall's free side, m.
        max_distance: the longest push, m.
        press_depth: the hand presses this far below the object's top, m.
    """

    clearance: float = 0.008
    max_distance: float = 0.06
    press_depth: float = 0.01


def plan_pushes(
    scene: ResolvedScene,
    wm: WorldModel,
    capability: CapabilityLike,
    hand: HandModel,
    config: PlannerConfig,
    limits: PushLimits = PushLimits(),
) -> tuple[list[PreGraspAction], list[GraspNode]]:
    """Pushes that take an ordered object off a wall so that its top grasp's fingertips
    land free, for objects without any grasp they can take now.

    For a top grasp node whose every fingertip placement reaches into a wall
    (``finger_feasible`` False), :func:`push_off_wall` looks for a push that takes
    the fingertips out of the walls (sized by ``limits``); the world model rebuilt
    with the object moved must give it a finger-feasible top grasp, the grasp the push
    enables. The hand presses on the object's top (``limits.press_depth`` below it)
    and drags it, as a wall grasp's slide does.
    """
    actions: list[PreGraspAction] = []
    enabled: list[GraspNode] = []
    # an object with a grasp it can take now (fingers free, or a wall or edge grasp) needs no push
    ready = {g.object_id for g in wm.grasps if not g.requires_action and (g.grasp_type != "top" or g.finger_feasible)}
    geometry: Obstacles | None = None  # the scene's, shared by every push looked for
    for g in wm.grasps:
        if g.grasp_type != "top" or g.finger_feasible or g.requires_action or g.object_id in ready:
            continue
        geometry = geometry if geometry is not None else Obstacles(scene)
        found = push_off_wall(scene, g, capability, hand, config, wm.id, limits, geometry=geometry)
        if found is not None:
            actions.append(found[0])
            enabled.append(found[1])
    return actions, enabled




#: Turns (deg) of a push away from the walls' combined inward direction, tried in this order.
PUSH_FAN_DEG: tuple[float, ...] = (0.0, 20.0, -20.0, 40.0, -40.0, 60.0, -60.0)

#: Total mass (kg) the planner lets a hand pressing on an object's top slide over the
#: floor: the object and the neighbours it shoves. An assumed pressing force of 8 N
#: with hand-object friction 0.8 over an object-floor friction of 0.5 drags about
#: 1.3 kg; 1.0 kg keeps a margin for the friction's spread.
PUSH_MASS_LIMIT = 1.0


def _lacks(scene: ResolvedScene, tips: np.ndarray, r: float) -> list[tuple[object, float]]:
    """(wall, how far m a fingertip disc reaches into it) for every wall a disc enters."""
    out = []
    for w in scene.walls:
        lack = float(-(((tips - w.point) @ w.inward).min() - r))
        if lack > 0.0:
            out.append((w, lack))
    return out


def _shove(scene: ResolvedScene, mover_id: str, delta: np.ndarray, tolerance: float,
           mass_limit: float, config_margin: float = 0.005, max_depth: int = 3,
           geometry: Obstacles | None = None) -> tuple[ResolvedScene, tuple[str, ...]] | None:
    """The scene after ``mover_id`` slides by ``delta`` (2,) m, shoving what it meets.

    Every object the swept footprint of a moving object overlaps is shoved out of that
    object's final footprint by the minimum push vector, and shoves in turn what it
    meets (a chain, at most ``max_depth`` objects deep). None when the slide is not
    free: a swept footprint enters a wall, an object would have to move back against
    the push, the chain is deeper than ``max_depth``, or
    the mass moved exceeds ``mass_limit`` (kg). Objects not taller than
    ``config_margin`` above the mover's support (a ticket) are passed over. Returns
    the scene and the shoved ids. ``geometry``: the :class:`Obstacles` of ``scene``
    (its footprints' enclosing circles and edge normals), when the caller has it already."""
    o = scene.object(mover_id)
    floor = o.support_height + config_margin
    geo = geometry if geometry is not None else Obstacles(scene)
    after = scene
    mass = 0.0
    moving: list[tuple[PlacedObject, np.ndarray, int]] = [(o, np.asarray(delta, float), 0)]
    done: set[str] = set()
    shoved: list[str] = []
    while moving:
        body, step, depth = moving.pop(0)
        if body.id in done:
            continue
        done.add(body.id)
        mass += float(body.entry.mass)
        if mass > mass_limit:
            return None
        final = body.footprint + step
        # the swept footprint reaches past a wall as far as the farther of its two ends
        if any(half_plane_depth(end, w.point, w.inward) > 0.0 for w in scene.walls for end in (body.footprint, final)):
            return None
        swept = swept_hull(body.footprint, step)
        u = step / (float(np.hypot(*step)) + 1e-15)
        after = after.moved(body.id, body.x + float(step[0]), body.y + float(step[1]))
        c_s, r_s = bounding_radius(swept)
        swept_normals = final_normals = None  # computed for the first object met
        for b, c_b, r_b, n_b in zip(scene.objects, geo.centres, geo.radii, geo.normals):
            if b.id in done or b.z + 0.5 * b.entry.height <= floor or np.hypot(*(c_b - c_s)) > r_s + r_b:
                continue
            if swept_normals is None:
                swept_normals = edge_normals(swept)
            if penetration(swept, b.footprint, swept_normals, n_b)[0] <= tolerance:
                continue
            if final_normals is None:
                final_normals = edge_normals(final)
            d_out, n_out = penetration(final, b.footprint, final_normals, n_b)
            if d_out <= tolerance:
                continue
            if float(n_out @ u) < 0.0 or depth + 1 > max_depth:
                return None
            moving.append((b, (d_out + 0.002) * n_out, depth + 1))
            shoved.append(b.id)
    return after, tuple(dict.fromkeys(shoved))


def push_off_wall(
    scene: ResolvedScene,
    g: GraspNode,
    capability: CapabilityLike,
    hand: HandModel,
    config: PlannerConfig,
    wm_id: str,
    limits: PushLimits = PushLimits(),
    *,
    enables: str | None = None,
    target_id: str | None = None,
    fan_deg: Sequence[float] = PUSH_FAN_DEG,
    max_rebuilds: int = 3,
    mass_limit: float = PUSH_MASS_LIMIT,
    geometry: Obstacles | None = None,
) -> tuple[PreGraspAction, GraspNode] | None:
    """The push of :func:`plan_pushes` for one top grasp node ``g`` whose fingertips
    enter a wall, with the finger-feasible grasp it gives the object (id suffixed
    ``@push``); None when no such push is free.

    Directions, in turn: the walls' combined inward direction (each wall entered
    weighted by how far; in a corner the diagonal), then turned by ``fan_deg``; the
    distance along a direction is the least that takes every fingertip
    ``limits.clearance`` out of every wall it entered (at most ``limits.max_distance``). A
    direction is kept when the swept footprint enters no wall and every perceived
    object it meets lies ahead of the push and can be shoved out of the way
    (:func:`_shove`, ``mass_limit`` kg in all), and the world model rebuilt after
    the push (at most ``max_rebuilds`` times) gives the object a finger-feasible top
    grasp. ``enables``/``target_id`` name another grasp the push prepares (a
    relocation's), by default the pushed object's own. ``geometry``: the
    :class:`Obstacles` of ``scene``, when the caller has it already."""
    o = scene.object(g.object_id)
    c, s_ = math.cos(g.finger_yaw), math.sin(g.finger_yaw)
    tips = hand.fingertips(0.0, g.finger_opening) @ np.array([[c, s_], [-s_, c]]) + np.array([g.grasp_pose.x, g.grasp_pose.y])
    lacks = _lacks(scene, tips, 0.5 * hand.finger_width)
    if not lacks:
        return None
    combined = sum((lack + limits.clearance) * np.asarray(w.inward, float) for w, lack in lacks)
    base = math.atan2(float(combined[1]), float(combined[0]))
    rebuilds = 0
    for turn in fan_deg:
        ang = base + math.radians(turn)
        u = np.array([math.cos(ang), math.sin(ang)])
        cosines = [float(u @ np.asarray(w.inward, float)) for w, _ in lacks]
        if min(cosines) < 0.2:
            continue
        dist = max((lack + limits.clearance) / cs for (_, lack), cs in zip(lacks, cosines))
        if dist > limits.max_distance:
            continue
        delta = dist * u
        if geometry is None:
            geometry = Obstacles(scene)
        shoved = _shove(scene, o.id, delta, config.collision_tolerance, mass_limit, config.obstacle_margin,
                        geometry=geometry)
        if shoved is None:
            continue
        after, moved = shoved
        if rebuilds >= max_rebuilds:
            break
        rebuilds += 1
        wm2 = build_world_model(after, capability, hand, config, order=[o.type], world_model_id=wm_id)
        fresh = [n for n in wm2.grasps if n.object_id == o.id and n.grasp_type == "top" and n.finger_feasible]
        if not fresh:
            continue
        top = o.z + 0.5 * o.entry.height - limits.press_depth
        start = dataclasses.replace(g.grasp_pose, x=o.x, y=o.y, z=top)  # on the object's centre (the grasp may be shifted)
        end = dataclasses.replace(start, x=start.x + float(delta[0]), y=start.y + float(delta[1]))
        grasp = dataclasses.replace(fresh[0], id=fresh[0].id + "@push")
        enabled_id = enables or grasp.id
        aid = f"{o.id}:push:{enabled_id}"
        walls = " and ".join(w.id for w, _ in lacks)
        action = PreGraspAction(
            id=aid, kind="push", object_id=o.id, target_id=target_id or o.id,
            direction=(float(u[0]), float(u[1])), distance=float(dist),
            reason=f"the fingertips of every top grasp of {o.id} land on {walls}"
            + (f" (shoving {', '.join(moved)})" if moved else ""),
            enables=enabled_id, pick_pose=start, pick_pregrasp=dataclasses.replace(start, z=start.z + 0.08),
            place_pose=end, stiffness="low",
        )
        return action, dataclasses.replace(grasp, requires_action=aid)
    return None


__all__ = ["ActionKind", "PreGraspAction", "PushLimits", "free_spots", "plan_pushes", "plan_relocations", "push_off_wall"]
