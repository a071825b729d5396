"""The order state machine (paper Section III, last paragraph).

::

    order received ─► capture ─► perceive ─► plan (world model of the ordered items,
        sequence, stiffness, finger positions when triggered) ─► execute the best
        grasp ─► deliver ─► repeat
                 ▲                                   │ failure
                 └───────────── capture again ◄──────┘

After a failed attempt the best grasp that has not already failed at the same place
is preferred (beyond the paper: the ids of a new perception do not identify objects,
positions do). The order ends when every item is delivered, or when no item is left
that can still be tried: an item is failed after ``max_attempts`` (3) failed attempts, or when the
planner finds no feasible grasp for the remaining items (no option left). A damaged
item is not retried. Adapter faults (camera error, unreachable pose, motion error,
hand timeout) are recorded and handled here, never raised: a camera that keeps failing
ends the order with a reason, an arm or hand fault counts as a failed attempt.

:class:`OrderRunner` works on an :class:`~service.domain.order.Order` value: every
transition makes a new order, reported to a :class:`Recorder`, and :meth:`OrderRunner.run`
returns the finished one. It does not know about threads, queues or HTTP.
"""

from __future__ import annotations

import math
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, Protocol

from hardware_adapters.errors import AdapterError
from service.domain.hand import STIFFNESS_LEVELS
from service.domain.order import (
    FINISHED_STATES,
    Attempt,
    ItemState,
    Order,
    OrderItem,
    OrderState,
)
from service.domain.plan import DEFAULT_RANKING, Ranking
from spatial.transforms import Pose6D
from service.domain.scene import ResolvedScene, resolve_scene
from service.execution.cell import Cell
from service.pipeline import DepthView, Planner, turn_hand
from spatial.transforms import invert


#: A failed grasp is not retried on an object perceived within this distance (m) of
#: where it failed, while other options remain.
RETRY_RADIUS = 0.025


#: Two attempts with hand yaws closer than this (rad) are the same grasp.
SAME_YAW = 0.05


def hand_yaw(entry: dict) -> float:
    """Direction (rad, bin frame) of the hand's x axis of a plan entry, seen from above."""
    R = Pose6D(**entry["grasp_pose"]).matrix()
    return math.atan2(R[1, 0], R[0, 0])


def attempt_key(entry: dict, level: str) -> tuple[str, float, float, str]:
    """What makes two attempts at one place the same: grasp type, hand yaw, opening, stiffness."""
    opening = float((entry.get("finger_plan") or {}).get("opening", 0.0) or 0.0)
    return entry["grasp_type"], hand_yaw(entry), opening, level


def same_attempt(key: tuple[str, float, float, str], a: Attempt) -> bool:
    """Whether the attempt ``a`` executed the grasp ``key`` (see :func:`attempt_key`)."""
    gt, yaw, opening, level = key
    if a.grasp_type != gt or a.stiffness != level:
        return False
    if abs(a.opening - opening) > 0.5:
        return False
    if gt != "top":
        return True  # a wall or edge grasp has one hand orientation
    ya = a.hand_yaw
    return ya is None or abs(math.atan2(math.sin(ya - yaw), math.cos(ya - yaw))) < SAME_YAW


def _walled_in(entry: dict) -> bool:
    """Whether a plan entry is a top grasp whose fingertip placement was searched and
    found none that lands clear (``finger_plan.source`` ``placement``, ``feasible``
    False): every yaw and opening of it puts a fingertip in a wall, a table or on a
    box that a wall holds."""
    fp = entry.get("finger_plan") or {}
    return entry.get("grasp_type") == "top" and fp.get("source") == "placement" and fp.get("feasible") is False


def _all_held(entry: dict) -> bool:
    """Whether every neighbour the fingertip placement of a top grasp puts a fingertip
    on is held by a wall (``finger_plan.contacts`` all in ``bound``, at least one): no
    stiffer finger pushes such a neighbour aside."""
    fp = entry.get("finger_plan") or {}
    contacts = fp.get("contacts") or []
    return fp.get("source") == "placement" and bool(contacts) and set(contacts) <= set(fp.get("bound") or [])


def retry_variants(entry: dict, outcome: str | None, *, stiffness_fixed: bool = False) -> list[dict]:
    """Other ways to try a plan entry that failed at its place, best first.

    After ``finger_blocked`` a stiffer hand (one level up; high only for an object of
    low fragility, as in the stiffness tree) pierces what the finger met, unless every
    neighbour the placement puts a fingertip on is held by a wall (:func:`_all_held`:
    a stiffer finger would press it against the wall); for a top grasp, the mirrored hand
    (thumb and fingers swap sides) and a metacarpal opening 4 degrees wider land the
    fingertips elsewhere. Each variant carries ``retry`` naming what changed.

    A top grasp whose fingertip placement was searched (``finger_plan.source``
    ``placement``) and found no placement clear of the walls (``feasible`` False) has
    no variant: the search already checked the mirrored hand and the wider openings
    against the walls, and no stiffness pushes a wall.
    """
    out: list[dict] = []
    if _walled_in(entry):
        return out
    st = entry.get("stiffness") or {}
    level = st.get("level")
    if outcome == "finger_blocked" and not stiffness_fixed and level in ("low", "medium") and not _all_held(entry):
        up = "medium" if level == "low" else "high"
        if not (up == "high" and (st.get("factors") or {}).get("fragility") != "low"):
            out.append({**entry, "stiffness": {**st, "level": up, "raised_from": level}, "retry": "stiffer"})
    if entry["grasp_type"] == "top":
        fp = dict(entry.get("finger_plan") or {})
        mirrored = {
            **entry,
            "grasp_pose": turn_hand(Pose6D(**entry["grasp_pose"]), math.pi).to_dict(),
            "pregrasp_pose": turn_hand(Pose6D(**entry["pregrasp_pose"]), math.pi).to_dict(),
            "finger_plan": {**fp, "invoked": True, "status": "mirrored"},
            "retry": "mirrored",
        }
        out.append(mirrored)
        opening = float(fp.get("opening", 0.0) or 0.0) + 4.0
        out.append({**entry, "finger_plan": {**fp, "invoked": True, "status": "opened", "opening": opening}, "retry": "opened"})
    return out


def _action_key(entry: dict) -> tuple:
    """A pre-grasp action by kind and where the moved object was (2 cm cells)."""
    a = entry["pregrasp_action"]
    p = a["pick_pose"]
    return a["kind"], round(p["x"] / RETRY_RADIUS), round(p["y"] / RETRY_RADIUS)


class Recorder(Protocol):
    """Where the runner reports: the order service persists, an evaluation just counts.
    Each call gets the order as it is at that moment (a value; it never changes later)."""

    def event(self, order: Order, kind: str, data: dict) -> None: ...

    def attempt(self, order: Order, attempt: Attempt) -> None:
        """Store ``order`` (whose last attempt is ``attempt``), the attempt record and its
        ``attempt`` event (data: :meth:`Attempt.to_dict`) together: all or nothing."""
        ...

    def save(self, order: Order) -> None: ...


class NullRecorder:
    """A recorder that keeps nothing (evaluation episodes)."""

    def event(self, order: Order, kind: str, data: dict) -> None:
        pass

    def attempt(self, order: Order, attempt: Attempt) -> None:
        pass

    def save(self, order: Order) -> None:
        pass


@dataclass(frozen=True)
class RunnerConfig:
    """Parameters of the loop.

    Attributes:
        max_attempts: failed attempts after which an item is given up.
        max_camera_faults: consecutive capture/perception faults that end the order.
        ranking: Algorithm 1 or an ablation.
        stiffness: ``planned`` (the decision tree) or a fixed level for every grasp.
        finger_planner: plan finger positions when triggered.
        max_iterations: a hard bound on iterations of one order.
        max_actions: pre-grasp actions (push, relocate) one order may run.
    """

    max_attempts: int = 3
    max_camera_faults: int = 3
    ranking: Ranking = DEFAULT_RANKING
    stiffness: str = "planned"
    finger_planner: bool = True
    max_iterations: int = 200
    max_actions: int = 6

    def __post_init__(self) -> None:
        if self.stiffness != "planned" and self.stiffness not in STIFFNESS_LEVELS:
            raise ValueError(f"stiffness must be planned, low, medium or high, got {self.stiffness!r}")


class OrderRunner:
    """Runs orders on one cell with one planner."""

    def __init__(
        self,
        planner: Planner,
        cell: Cell,
        catalog: Callable[[], dict],
        recorder: Recorder | None = None,
        config: RunnerConfig = RunnerConfig(),
    ) -> None:
        self.planner = planner
        self.cell = cell
        self.catalog = catalog
        self.recorder = recorder or NullRecorder()
        self.config = config

    # ------------------------------------------------------------------ helpers
    def _event(self, order: Order, kind: str, **data: Any) -> Order:
        order = order.evolve(updated_at=time.time())
        self.recorder.event(order, kind, data)
        return order

    def _step(self, order: Order, step: str) -> Order:
        return self._event(order.evolve(step=step), "step", step=step)

    def _set_state(self, order: Order, state: OrderState, reason: str | None = None) -> Order:
        order = order.evolve(
            state=state, reason=reason, step="done" if state in FINISHED_STATES else order.step, updated_at=time.time()
        )
        self.recorder.save(order)
        return self._event(order, "state", state=state, reason=reason)

    def _item_event(self, order: Order, item: OrderItem) -> Order:
        return self._event(order, "item", index=item.index, type=item.type, state=item.state, attempts=item.attempts)

    # ------------------------------------------------------------------ the loop
    def run(self, order: Order, should_cancel: Callable[[], bool] = lambda: False) -> Order:
        """Run ``order`` until it is finished; returns the finished order (``order``
        itself is a value and stays as it was)."""
        if order.finished:
            return order
        if order.state != "running":
            order = self._set_state(order, "running")
        camera_faults = 0
        actions_run = 0
        actions_done: set[tuple] = set()  # a pre-grasp action is not run twice on an object at one place
        for _ in range(self.config.max_iterations):
            pending = order.pending()
            if not pending:
                break
            if should_cancel() or order.cancel_requested:
                return self._set_state(order, "cancelled", "cancelled by request")
            try:
                order = self._step(order, "capture")
                frame = self.cell.camera.capture()
                self.cell.last_frame = frame
                order = self._step(order, "perceive")
                scene, view = self._perceive(order, frame)
                camera_faults = 0
            except (AdapterError, ValueError) as exc:
                camera_faults += 1
                order = self._event(order, "fault", where="perception", error=f"{type(exc).__name__}: {exc}")
                if camera_faults >= self.config.max_camera_faults:
                    order = self._fail_pending(order, "failed", "camera unavailable")
                    break
                continue
            types = [it.type for it in pending]
            order = self._step(order, "plan")
            plan = self.planner.plan(
                scene, order=types, ranking=self.config.ranking, depth=view if self.config.finger_planner else None
            )
            order = self._event(
                order.evolve(plan=plan),
                "plan",
                world_model_id=plan["world_model_id"],
                ranked=[
                    {k: e[k] for k in ("rank", "object_id", "grasp_type", "score")} | {"stiffness": e["stiffness"]["level"]}
                    for e in plan["ranked"][:5]
                ],
                rejected=len(plan["rejected"]),
                timing_ms=plan["timing_ms"],
            )
            ranked = [e for e in plan["ranked"] if not (e.get("pregrasp_action") and _action_key(e) in actions_done)]
            entry = self._choose(order, ranked)
            if entry is None:
                reason = "no untried grasp left" if plan["ranked"] else "no feasible grasp for the remaining items"
                order = self._fail_pending(order, "failed", reason)
                break
            if entry.get("pregrasp_action"):
                order = self._pregrasp(order, entry)
                actions_done.add(_action_key(entry))
                actions_run += 1
                if actions_run > self.config.max_actions:
                    order = self._fail_pending(order, "failed", "pre-grasp actions did not clear the way")
                    break
                continue
            item = next(it for it in pending if it.type == scene.object(entry["object_id"]).type)
            order = self._attempt(order, item, entry)
            self.recorder.save(order)
        if order.pending():
            order = self._fail_pending(order, "failed", "iteration limit reached")
        if all(it.state == "delivered" for it in order.items):
            return self._set_state(order, "completed")
        reasons = sorted({it.reason or it.state for it in order.items if it.state != "delivered"})
        return self._set_state(order, "failed", "; ".join(reasons))

    def _perceive(self, order: Order, frame: Any) -> tuple[ResolvedScene, DepthView]:
        """The perceived resolved scene of a captured frame and its depth view."""

        catalog = self.catalog()
        result = self.cell.detector.detect(frame, self.cell.spec, catalog)
        doc = result.scene.model_copy(update={"name": order.id})
        scene = resolve_scene(doc, catalog)
        T_bin_camera = invert(self.cell.T_robot_bin) @ frame.T_robot_camera
        self.cell.last_perception = result
        return scene, DepthView(frame.depth, frame.intrinsics, T_bin_camera, result.bin_fill)

    def _choose(self, order: Order, ranked: list[dict]) -> dict | None:
        """The grasp to execute: never one that already failed, unchanged, in this bin.

        The camera sees the bin anew each iteration, so ids change; a failed attempt
        is remembered by where it was (object position within ``RETRY_RADIUS``), its
        grasp type, hand yaw, opening and stiffness, until the next delivery changes
        the bin. Options, best first: the best ranked grasp that has not failed at its
        place; after a blocked finger, that grasp again with the stiffness one level
        higher (within the fragility limit, :func:`retry_variants`); another ranked
        grasp that has not failed; then the variants of the failed ones (the mirrored
        hand, a wider opening). A top grasp whose placement search found no placement
        clear of the walls (:func:`_walled_in`) is tried once at its place, whatever
        yaw the next plan gives it. None when every option was tried.
        """
        if not ranked:
            return None
        since = 0  # a delivery changes the bin: failures before it say nothing any more
        for k, a in enumerate(order.attempts):
            if a.success:
                since = k + 1
        failed = [a for a in order.attempts[since:] if not a.success and a.object_xy]
        planned = self.config.stiffness == "planned"

        def at_place(e: dict) -> list[Attempt]:
            o = e.get("object")
            if not o:
                return []
            return [
                a for a in failed
                if a.grasp_type == e["grasp_type"] and a.object_xy is not None
                and (a.object_xy[0] - o["x"]) ** 2 + (a.object_xy[1] - o["y"]) ** 2 <= RETRY_RADIUS**2
            ]

        def untried(e: dict, before: list[Attempt]) -> bool:
            if before and _walled_in(e):
                return False  # tried once at its place: another yaw of it meets the same walls
            key = attempt_key(e, e["stiffness"]["level"] if planned else self.config.stiffness)
            return not any(same_attempt(key, a) for a in before)

        later: list[dict] = []
        for e in ranked:
            before = at_place(e)
            if not before:
                return e
            variants = retry_variants(e, before[-1].outcome, stiffness_fixed=not planned)
            stiffer = [v for v in variants if v.get("retry") == "stiffer"]
            for v in stiffer:
                if untried(v, before):
                    return v
            later += [v for v in ([e] + variants) if v not in stiffer]
        for v in later:
            if untried(v, at_place(v)):
                return v
        return None

    def _pregrasp(self, order: Order, entry: dict) -> Order:
        """Run the pre-grasp action that enables ``entry`` (announced first); the bin
        is perceived and planned anew afterwards. Recorded as an event, not as an
        attempt on an item."""
        action = entry["pregrasp_action"]
        level = action.get("stiffness", "medium") if self.config.stiffness == "planned" else self.config.stiffness
        order = self._event(order, "pregrasp_planned", action=action, enables_grasp=entry.get("grasp_id"), stiffness=level)
        order = self._step(order, "pregrasp")
        try:
            outcome = self.cell.execute_action(action, self.planner.hand.stiffness_value(level))
            result, detail = outcome.reason, outcome.detail
            moved = list(getattr(outcome, "moved", ()) or ())
        except AdapterError as exc:
            result, detail, moved = "fault", f"{type(exc).__name__}: {exc}", []
            self.cell.recover()
        self.cell.save_state()
        return self._event(order, "pregrasp", action_id=action["id"], action_kind=action["kind"],
                           object_id=action["object_id"], outcome=result, detail=detail, moved=moved)

    def _fail_pending(self, order: Order, state: ItemState, reason: str) -> Order:
        for it in order.pending():
            item = replace(it, state=state, reason=reason)
            order = self._item_event(order.with_item(item), item)
        return order

    def _attempt(self, order: Order, item: OrderItem, entry: dict) -> Order:
        level = entry["stiffness"]["level"] if self.config.stiffness == "planned" else self.config.stiffness
        # announce what is executed (a retry may differ from the plan's entry)
        order = self._event(
            order, "chosen", object_id=entry["object_id"], grasp_type=entry["grasp_type"],
            grasp_id=entry.get("grasp_id"), stiffness=level, hand_yaw=hand_yaw(entry),
            opening=float((entry.get("finger_plan") or {}).get("opening", 0.0) or 0.0), retry=entry.get("retry"),
        )
        value = self.planner.hand.stiffness_value(level)
        plan = order.plan or {}
        opening = float((entry.get("finger_plan") or {}).get("opening", 0.0) or 0.0)
        started = dict(
            id=f"att-{uuid.uuid4().hex[:12]}",
            item_index=item.index,
            object_id=entry["object_id"],
            grasp_type=entry["grasp_type"],
            grasp_id=entry.get("grasp_id"),
            world_model_id=plan["world_model_id"],
            stiffness=level,
            stiffness_value=value,
            finger_plan=entry.get("finger_plan", {}).get("status"),
            hand_yaw=hand_yaw(entry),
            opening=opening,
            retry=entry.get("retry"),
            plan_ms=round(sum(plan["timing_ms"].values()), 3),
            object_xy=(entry["object"]["x"], entry["object"]["y"]) if entry.get("object") else None,
            started_at=time.time(),
        )
        order = self._step(order, "execute")
        target_id = None
        try:
            outcome = self.cell.execute(entry, value)
            success, damaged = bool(outcome.success), bool(outcome.damaged)
            result, detail, duration = outcome.reason, outcome.detail, float(outcome.duration_s)
            target_id = getattr(outcome, "body_id", None)
        except AdapterError as exc:
            success, damaged, duration = False, False, 0.0
            result, detail = "fault", f"{type(exc).__name__}: {exc}"
            order = self._event(order, "fault", where="execution", error=detail)
            self.cell.recover()
        attempt = Attempt(
            **started, target_id=target_id,
            outcome=result, success=success, damaged=damaged, detail=detail, duration_s=duration,
            ended_at=time.time(),
        )
        tries = item.attempts + 1
        if success:
            item = replace(item, attempts=tries, state="delivered", object_id=entry["object_id"], grasp_type=entry["grasp_type"])
        elif damaged:
            item = replace(item, attempts=tries, state="damaged", reason="damaged")
        elif tries >= self.config.max_attempts:
            item = replace(item, attempts=tries, state="failed", reason=f"{tries} failed attempts")
        else:
            item = replace(item, attempts=tries)
        order = order.evolve(attempts=(*order.attempts, attempt), updated_at=time.time()).with_item(item)
        # the order, the attempt record and its event are stored in one transaction, and
        # before the cell's state: a crash from here on loses no delivery and no attempt
        self.recorder.attempt(order, attempt)
        self.cell.save_state()
        if success:
            order = self._step(order, "deliver")
        return self._item_event(order, item)
