"""World model -> parameters of the store's ``save_*`` queries (pure, no database).

:func:`world_model_rows` checks a :class:`~service.domain.world.WorldModel` (ids
unique, references resolved, numbers finite) and turns it into *columns*: for each
query a dict of equally long lists, one per field (``{"id": [...], "x": [...]}``),
which the queries walk with ``UNWIND range(1, size(...)) AS i``. Columns of plain
values cost Kuzu far less to take in than lists of maps. A model that fails a check
is refused with a :class:`~service.errors.ValidationError` naming the field before
anything is written.

:func:`batch_columns` joins the columns of several snapshots, so that each ``save_*``
query stores a whole batch at once: every row carries its snapshot id, and rows refer
to the nodes they link by primary key (``*_uid`` columns), which are unique across
snapshots. The queries find the nodes they link among those of the batch
(``list_position($snapshot_ids, n.snapshot_id) > 0``; not ``IN``, with which Kuzu 0.11
misses a node created earlier in the same transaction when the list holds one id) and
pick each row's by its key. A batch of N snapshots runs as many statements as one.

Relations may point to what the world model does not hold: an object outside the
order becomes an ``Object`` node with ``modelled = false``, a bin wall or a table
that is no constraint a ``Constraint`` node with ``usable = false``.

Keys: every node of a snapshot has the primary key ``uid = "<snapshot id>/<id>"``
(:func:`node_key`), the robot root ``"<snapshot id>/robot"``, the i-th rejected
candidate ``"<snapshot id>/rejected/<i>"``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Collection, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from spatial.transforms import Pose6D, rot_z, rpy_from_matrix
from service.domain.world import WorldModel
from service.errors import ValidationError

SEP = "/"
MAX_ID_CHARS = 200

Columns = dict[str, list[Any]]


def node_key(snapshot_id: str, plain_id: str) -> str:
    """Primary key of a node of snapshot ``snapshot_id``: ``"<snapshot>/<id>"``."""
    return f"{snapshot_id}{SEP}{plain_id}"


def robot_key(snapshot_id: str) -> str:
    return f"{snapshot_id}{SEP}robot"


def rejected_key(snapshot_id: str, index: int) -> str:
    return f"{snapshot_id}{SEP}rejected{SEP}{index}"


def _columns(*names: str) -> Columns:
    return {n: [] for n in names}


@dataclass
class WorldModelRows:
    """Parameters of the ``save_*`` queries of one snapshot (see :func:`batch_columns`).
    Every node row carries ``snapshot_id``; relation columns name their ends by primary
    key (``src_uid``, ``dst_uid``, ``object_uid``, ...); ``constraints["neighbours"]``,
    ``grasps["poses"]`` and ``rejected["blockers"]`` hold 1-based positions into the
    neighbour, pose and blocker columns of the same snapshot."""

    snapshot: dict[str, Any]
    stubs: Columns = field(default_factory=lambda: _columns("uid", "id", "snapshot_id"))
    constraints: Columns = field(
        default_factory=lambda: _columns("uid", "id", "snapshot_id", "kind", "side", "table_id", "usable", "neighbours")
    )
    objects: Columns = field(
        default_factory=lambda: _columns(
            "uid", "id", "snapshot_id", "type", "shape", "x", "y", "z", "yaw", "fragility", "vision_score", "support",
            "ordered", "rx", "ry", "rz", "rroll", "rpitch", "ryaw",
        )
    )
    grasps: Columns = field(
        default_factory=lambda: _columns(
            "uid", "id", "snapshot_id", "robot_uid", "object_id", "object_uid", "grasp_type", "constraint_id",
            "constraint_uid", "gp", "pp", "fragility", "vision_score", "capability_index", "mpv_magnitude",
            "neighbourhood_mpv", "clutter_mpv", "pinned", "constraint_distance", "path_length", "poses", "finger_yaw",
            "finger_rotation", "finger_opening", "finger_clearance", "finger_overlap", "finger_contacts", "finger_bound",
            "finger_feasible", "requires_action",
        )
    )
    poses: Columns = field(
        default_factory=lambda: _columns(
            "uid", "id", "snapshot_id", "grasp_id", "idx", "x", "y", "z", "roll", "pitch", "yaw",
            "reachability_index", "capability_index",
        )
    )
    via_pose_pose: Columns = field(default_factory=lambda: _columns("src_uid", "dst_uid", "step"))
    via_pose_grasp: Columns = field(default_factory=lambda: _columns("src_uid", "dst_uid", "step"))
    neighbour_objects: Columns = field(
        default_factory=lambda: _columns("src_uid", "dst_uid", "kind", "mpv_x", "mpv_y", "magnitude", "grasp_id")
    )
    neighbour_constraints: Columns = field(
        default_factory=lambda: _columns("src_uid", "dst", "kind", "mpv_x", "mpv_y", "magnitude", "grasp_id")
    )
    rejected: Columns = field(
        default_factory=lambda: _columns(
            "uid", "snapshot_id", "idx", "object_id", "object_uid", "grasp_type", "reason", "blocking", "constraint_id",
            "detail", "blockers",
        )
    )
    blockers: Columns = field(default_factory=lambda: _columns("dst_uid", "idx"))
    actions: Columns = field(
        default_factory=lambda: _columns(
            "uid", "id", "snapshot_id", "kind", "object_id", "object_uid", "target_id", "direction_x", "direction_y",
            "distance", "reason", "enables", "enables_uid",
        )
    )
    blocked_by_constraints: Columns = field(default_factory=lambda: _columns("src_uid", "dst_uid", "idx"))


def _append(cols: Columns, **values: Any) -> None:
    for k, v in values.items():
        cols[k].append(v)


def _id(value: Any, field_name: str) -> str:
    if not isinstance(value, str) or not value or len(value) > MAX_ID_CHARS:
        raise ValidationError(field_name, f"must be a non-empty string of at most {MAX_ID_CHARS} characters")
    return value


def _new_id(value: Any, field_name: str, seen: set[str], what: str, taken: Collection[str] = ()) -> str:
    """``value`` as an id (see :func:`_id`) not yet in ``seen`` nor ``taken``; added to ``seen``.
    A repeated one is a :class:`ValidationError` "duplicate ``what``"."""
    out = _id(value, field_name)
    if out in seen or out in taken:
        raise ValidationError(field_name, f"duplicate {what} {out!r}")
    seen.add(out)
    return out


def _num(value: Any, field_name: str) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ValidationError(field_name, "must be a number") from None
    if not math.isfinite(out):
        raise ValidationError(field_name, "must be a finite number")
    return out


_POSE_KEYS = ("x", "y", "z", "roll", "pitch", "yaw")


def _pose(p: Pose6D, field_name: str) -> dict[str, float]:
    return {k: _num(getattr(p, k), f"{field_name}.{k}") for k in _POSE_KEYS}


def world_model_rows(wm: WorldModel, *, seq: int) -> WorldModelRows:
    """Check ``wm`` and build the parameter columns of its snapshot.

    Args:
        wm: the world model; positions in the bin frame (m), angles rad.
        seq: insertion counter of the snapshot.

    Raises:
        ValidationError: a duplicate id, a reference to an unknown object, grasp or
            constraint, a non-finite number, a bad ``T_robot_bin``; ``field`` names it.
    """
    sid = _id(wm.id, "id")
    if SEP in sid:
        raise ValidationError("id", f"a snapshot id must not contain {SEP!r}")
    T = np.asarray(wm.robot.T_robot_bin, dtype=float).reshape(-1)
    if T.shape != (16,) or not np.all(np.isfinite(T)):
        raise ValidationError("robot.T_robot_bin", "must be 16 finite numbers (row-major 4x4)")
    T_robot_bin = T.reshape(4, 4)
    try:
        extras = json.dumps(wm.extras, allow_nan=False, sort_keys=True)
    except (TypeError, ValueError) as exc:
        raise ValidationError("extras", f"must be JSON-serialisable: {exc}") from None
    rows = WorldModelRows(
        snapshot={
            "id": sid,
            "seq": int(seq),
            "created_at": _num(wm.created_at, "created_at"),
            "scene_name": str(wm.scene_name),
            "ordered_types": [str(t) for t in wm.order],
            "hir_length": _num(wm.hir_length, "hir_length"),
            "extras": extras,
            "n_objects": len(wm.objects),
            "n_grasps": len(wm.grasps),
            "n_rejected": len(wm.rejected),
            "robot_uid": robot_key(sid),
            "robot_name": str(wm.robot.name),
            "capability_map": str(wm.robot.capability_map),
            "T_robot_bin": [float(v) for v in T],
        }
    )

    # -- objects, with their pose relative to the robot root ------------------------
    object_ids: set[str] = set()
    obj = rows.objects
    for i, o in enumerate(wm.objects):
        f = f"objects[{i}]"
        oid = _new_id(o.id, f"{f}.id", object_ids, "object id")
        _append(
            obj, uid=node_key(sid, oid), id=oid, snapshot_id=sid, type=str(o.type), shape=str(o.shape),
            x=_num(o.x, f"{f}.x"), y=_num(o.y, f"{f}.y"), z=_num(o.z, f"{f}.z"), yaw=_num(o.yaw, f"{f}.yaw"), fragility=_num(o.fragility, f"{f}.fragility"),
            vision_score=_num(o.vision_score, f"{f}.vision_score"), support=str(o.support), ordered=bool(o.ordered),
        )
    if wm.objects:
        xyz = np.column_stack([obj["x"], obj["y"], obj["z"]])  # (N, 3), bin frame
        p_robot = xyz @ T_robot_bin[:3, :3].T + T_robot_bin[:3, 3]  # (N, 3), robot frame
        obj["rx"], obj["ry"], obj["rz"] = (p_robot[:, k].tolist() for k in range(3))
        for yaw in obj["yaw"]:
            roll, pitch, ryaw = rpy_from_matrix(T_robot_bin[:3, :3] @ rot_z(yaw))
            _append(obj, rroll=roll, rpitch=pitch, ryaw=ryaw)

    # -- constraints, then the obstacles that relations refer to --------------------
    constraint_ids: set[str] = set()
    for i, c in enumerate(wm.constraints):  # obstacles below: walls and tables that are no constraint
        f = f"constraints[{i}]"
        cid = _new_id(c.id, f"{f}.id", constraint_ids, "id", object_ids)
        _append(rows.constraints, uid=node_key(sid, cid), id=cid, snapshot_id=sid, kind=str(c.kind), side=str(c.side),
                table_id=c.table_id, usable=True)
    obstacles: dict[str, str] = {}  # id -> kind, for walls and tables that are no constraint

    stubs: dict[str, None] = {}  # ids of objects outside the world model, in order
    table_ids = {c.table_id for c in wm.constraints if c.table_id}

    def is_object(tid: str, kind: str | None) -> bool:
        """Whether a relation to ``tid`` points to an Object node (else a Constraint);
        ``kind`` is the neighbour kind, or None for a blocker, whose kind is guessed:
        a known id keeps its kind, a table of an edge or an id "wall..." is an
        obstacle, anything else an object outside the world model."""
        if tid in object_ids or tid in stubs:
            return True
        if tid in constraint_ids:
            return False
        if tid in obstacles:
            return False
        if kind is None:
            kind = "table" if tid in table_ids else "wall" if tid.startswith("wall") else "object"
        if kind == "object":
            stubs[tid] = None
            return True
        obstacles[tid] = kind
        return False

    # -- neighbours -------------------------------------------------------------------
    grasp_ids = {g.id for g in wm.grasps}
    for i, nb in enumerate(wm.neighbours):
        f = f"neighbours[{i}]"
        if nb.object_id not in object_ids:
            raise ValidationError(f"{f}.object_id", f"unknown object {nb.object_id!r}")
        kind = str(nb.kind)
        if kind not in ("object", "wall", "table"):
            raise ValidationError(f"{f}.kind", "must be object, wall or table")
        if nb.grasp_id is not None and nb.grasp_id not in grasp_ids:
            raise ValidationError(f"{f}.grasp_id", f"unknown grasp {nb.grasp_id!r}")
        dst = _id(nb.neighbour_id, f"{f}.neighbour_id")
        if dst == nb.object_id:
            raise ValidationError(f"{f}.neighbour_id", "an object is not its own neighbour")
        values = dict(
            src_uid=node_key(sid, nb.object_id), kind=kind, mpv_x=_num(nb.mpv_x, f"{f}.mpv_x"),
            mpv_y=_num(nb.mpv_y, f"{f}.mpv_y"), magnitude=_num(nb.magnitude, f"{f}.magnitude"), grasp_id=nb.grasp_id,
        )
        if is_object(dst, kind):
            _append(rows.neighbour_objects, dst_uid=node_key(sid, dst), **values)
        else:
            _append(rows.neighbour_constraints, dst=dst, **values)

    # -- grasps and their paths -------------------------------------------------------
    seen_grasps: set[str] = set()
    pose_ids: set[str] = set()
    for i, g in enumerate(wm.grasps):
        f = f"grasps[{i}]"
        gid = _new_id(g.id, f"{f}.id", seen_grasps, "grasp id")
        if g.object_id not in object_ids:
            raise ValidationError(f"{f}.object_id", f"unknown object {g.object_id!r}")
        if g.constraint_id is not None and g.constraint_id not in constraint_ids:
            raise ValidationError(f"{f}.constraint_id", f"unknown constraint {g.constraint_id!r}")
        if g.path and g.constraint_id is None:
            raise ValidationError(f"{f}.path", "only a grasp that uses a constraint has a path toward it")
        first = len(rows.poses["id"]) + 1  # 1-based positions of this grasp's poses
        distance = _num(g.constraint_distance, f"{f}.constraint_distance")
        _append(
            rows.grasps, uid=node_key(sid, gid), id=gid, snapshot_id=sid, robot_uid=robot_key(sid), object_id=g.object_id,
            object_uid=node_key(sid, g.object_id), grasp_type=str(g.grasp_type), constraint_id=g.constraint_id,
            constraint_uid=None if g.constraint_id is None else node_key(sid, g.constraint_id),
            gp=_pose(g.grasp_pose, f"{f}.grasp_pose"), pp=_pose(g.pregrasp_pose, f"{f}.pregrasp_pose"),
            fragility=_num(g.fragility, f"{f}.fragility"), vision_score=_num(g.vision_score, f"{f}.vision_score"),
            capability_index=_num(g.capability_index, f"{f}.capability_index"),
            mpv_magnitude=_num(g.mpv_magnitude, f"{f}.mpv_magnitude"),
            neighbourhood_mpv=_num(g.neighbourhood_mpv, f"{f}.neighbourhood_mpv"),
            clutter_mpv=_num(g.clutter_mpv, f"{f}.clutter_mpv"),
            pinned=int(g.pinned),
            constraint_distance=distance, path_length=len(g.path),
            poses=list(range(first, first + len(g.path))),  # 1-based positions in the pose columns
            finger_yaw=_num(g.finger_yaw, f"{f}.finger_yaw"), finger_rotation=_num(g.finger_rotation, f"{f}.finger_rotation"),
            finger_opening=_num(g.finger_opening, f"{f}.finger_opening"),
            finger_clearance=_num(g.finger_clearance, f"{f}.finger_clearance"),
            finger_overlap=_num(g.finger_overlap, f"{f}.finger_overlap"),
            finger_contacts=[_id(c, f"{f}.finger_contacts") for c in g.finger_contacts],
            finger_bound=[_id(c, f"{f}.finger_bound") for c in g.finger_bound],
            finger_feasible=bool(g.finger_feasible), requires_action=g.requires_action,
        )
        previous = None
        for k, p in enumerate(g.path):
            pf = f"{f}.path[{k}]"
            pid = _new_id(p.id, f"{pf}.id", pose_ids, "pose id")
            _append(
                rows.poses, uid=node_key(sid, pid), id=pid, snapshot_id=sid, grasp_id=gid, idx=k, **_pose(p.pose, f"{pf}.pose"),
                reachability_index=_num(p.reachability_index, f"{pf}.reachability_index"),
                capability_index=_num(p.capability_index, f"{pf}.capability_index"),
            )
            if previous is not None:
                _append(rows.via_pose_pose, src_uid=node_key(sid, previous), dst_uid=node_key(sid, pid), step=k)
            previous = pid
        if previous is not None:
            _append(rows.via_pose_grasp, src_uid=node_key(sid, previous), dst_uid=node_key(sid, gid), step=len(g.path))

    # -- rejected candidates and their blockers ---------------------------------------
    for i, r in enumerate(wm.rejected):
        f = f"rejected[{i}]"
        if r.object_id not in object_ids:
            raise ValidationError(f"{f}.object_id", f"unknown object {r.object_id!r}")
        blocking = [_id(b, f"{f}.blocking[{k}]") for k, b in enumerate(r.blocking)]
        mine = []
        for k, b in enumerate(blocking):
            if is_object(b, None):
                _append(rows.blockers, dst_uid=node_key(sid, b), idx=k)
                mine.append(len(rows.blockers["dst_uid"]))  # 1-based position in the blocker columns
            else:
                _append(rows.blocked_by_constraints, src_uid=rejected_key(sid, i), dst_uid=node_key(sid, b), idx=k)
        _append(
            rows.rejected, uid=rejected_key(sid, i), snapshot_id=sid, idx=i, object_id=r.object_id,
            object_uid=node_key(sid, r.object_id), grasp_type=str(r.grasp_type),
            reason=str(r.reason),
            blocking=blocking, constraint_id=r.constraint_id, detail=str(r.detail), blockers=mine,
        )

    for oid, kind in obstacles.items():
        _append(rows.constraints, uid=node_key(sid, oid), id=oid, snapshot_id=sid, kind=kind, side=None, table_id=None,
                usable=False)
    for stub in stubs:
        _append(rows.stubs, uid=node_key(sid, stub), id=stub, snapshot_id=sid)
    incoming: dict[str, list[int]] = {}
    for k, dst in enumerate(rows.neighbour_constraints["dst"]):
        incoming.setdefault(dst, []).append(k + 1)  # 1-based positions in the neighbour columns
    rows.constraints["neighbours"] = [incoming.get(cid, []) for cid in rows.constraints["id"]]
    # -- pre-grasp actions ----------------------------------------------------------------
    seen_actions: set[str] = set()
    for i, a in enumerate(wm.actions):
        f = f"actions[{i}]"
        aid = _new_id(a.id, f"{f}.id", seen_actions, "action id")
        if a.kind not in ("push", "relocate"):
            raise ValidationError(f"{f}.kind", "must be push or relocate")
        if a.object_id not in object_ids:
            raise ValidationError(f"{f}.object_id", f"unknown object {a.object_id!r}")
        if a.enables not in seen_grasps:
            raise ValidationError(f"{f}.enables", f"unknown grasp {a.enables!r}")
        _append(
            rows.actions, uid=node_key(sid, aid), id=aid, snapshot_id=sid, kind=a.kind, object_id=a.object_id,
            object_uid=node_key(sid, a.object_id),
            target_id=_id(a.target_id, f"{f}.target_id"), direction_x=_num(a.direction[0], f"{f}.direction[0]"),
            direction_y=_num(a.direction[1], f"{f}.direction[1]"), distance=_num(a.distance, f"{f}.distance"),
            reason=str(a.reason), enables=a.enables, enables_uid=node_key(sid, a.enables),
        )
    return rows


#: The ``save_*`` queries in the order they run, each with the columns it stores and the
#: columns it takes along: (field of positions into them or None, their columns, prefix).
BATCH_QUERIES: tuple[tuple[str, str, tuple[tuple[str | None, str, str], ...]], ...] = (
    ("save_snapshot", "snapshot", (("objects", "objects", "o_"), (None, "stubs", "st_"))),
    ("save_constraints", "constraints", (("neighbours", "neighbour_constraints", "n_"),)),
    ("save_grasps", "grasps", (("poses", "poses", "p_"),)),
    ("save_via_pose_pose", "via_pose_pose", ()),
    ("save_via_pose_grasp", "via_pose_grasp", ()),
    ("save_neighbour_objects", "neighbour_objects", ()),
    ("save_rejected", "rejected", (("blockers", "blockers", "b_"),)),
    ("save_blocked_by_constraints", "blocked_by_constraints", ()),
    ("save_actions", "actions", ()),
)


def _rows_of(rows: WorldModelRows, name: str) -> Columns:
    if name != "snapshot":
        return getattr(rows, name)
    n = len(rows.objects["uid"])
    return {**{k: [v] for k, v in rows.snapshot.items()}, "objects": [list(range(1, n + 1))]}


def _joined(parts: Sequence[Columns]) -> Columns:
    out: Columns = {k: [] for k in parts[0]}
    for part in parts:
        for k, v in part.items():
            out[k].extend(v)
    return out


def batch_columns(batch: Sequence[WorldModelRows], seqs: Sequence[int]) -> list[tuple[str, Columns]]:
    """The parameters that store the snapshots ``batch`` (``seqs`` their insertion
    counters), one ``(query, columns)`` per ``save_*`` query that has rows, in the
    order they run. The columns of the snapshots follow one another; the positions
    into nested columns are moved past the nested rows of the snapshots before. Each
    query's parameters hold ``snapshot_ids``, the ids of the batch."""
    if len(batch) != len(seqs):
        raise ValueError("one seq per snapshot")
    ids = [r.snapshot["id"] for r in batch]
    out = []
    for query, name, nested in BATCH_QUERIES:
        parts = [_rows_of(r, name) for r in batch]
        if name == "snapshot":
            parts = [{**p, "seq": [int(q)]} for p, q in zip(parts, seqs)]
        key = next(iter(parts[0]))
        if not any(p[key] for p in parts):
            continue
        cols = _joined(parts)
        for positions, inner_name, prefix in nested:
            inner = [getattr(r, inner_name) for r in batch]
            if positions is not None:
                moved: list[list[int]] = []
                offset = 0
                for part, rows_inner in zip(parts, inner):
                    moved.extend([[k + offset for k in ks] for ks in part[positions]] if offset else part[positions])
                    offset += len(next(iter(rows_inner.values())))
                cols[positions] = moved
            cols.update({prefix + k: v for k, v in _joined(inner).items()})
        cols["snapshot_ids"] = ids
        out.append((query, cols))
    return out


def pose_dict(values: Any) -> dict[str, float]:
    """A stored pose (struct or six numbers) as ``{"x", "y", "z", "roll", "pitch", "yaw"}``."""
    if isinstance(values, dict):
        return {k: float(values[k]) for k in _POSE_KEYS}
    x, y, z, roll, pitch, yaw = values
    return {"x": x, "y": y, "z": z, "roll": roll, "pitch": pitch, "yaw": yaw}


__all__ = ["WorldModelRows", "world_model_rows", "batch_columns", "BATCH_QUERIES", "node_key", "robot_key", "rejected_key", "pose_dict"]
