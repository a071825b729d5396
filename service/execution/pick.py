"""The pick sequence of every cell, written against the Arm and Hand protocols only.

:class:`PickSequence` runs one planned grasp (:class:`PickCommand`, poses in the bin
frame) on any :class:`~hardware_adapters.arm.Arm` and
:class:`~hardware_adapters.hand.Hand`: the rule-based simulated cell, a physics cell
or a real arm driver. Whatever the world does (fingers landing on neighbours, slides,
the grasp itself, the delivery) happens inside the adapters; the sequence reads only
what they report: motion results (a guarded stop of a contact motion), the hand's
observers and its :meth:`~hardware_adapters.hand.Hand.report`.

Sequence (poses turned by ``rotation`` about the approach axis, as the arm's last
joint does; ``joint`` / ``cart`` the impedance mode of each motion)::

    open, set stiffness, preshape
    top:   pregrasp (joint) -> descend to the grasp (cart; stopped -> finger_blocked)
    wall/edge: [press posture] above the contact pose (joint) -> contact (cart, the
           hand presses on the object) -> along the path (cart, the object slides)
           -> up 3 cm (cart) -> [preshape] pregrasp (joint) -> grasp (cart);  no path: pregrasp (joint) -> grasp (cart)
    close -> lift (cart) -> grasp detected by the hand's observers?
           no: open, home; the reason is the hand's report (slipped, slide_failed,
               too_large, missed) or "missed"
           yes: delivery pose (transfer) -> open -> the hand's report after the release
               (delivered, damaged, missed) -> home

transfer: a Cartesian motion (straight TCP lines, the orientation interpolated) to
above the bin's centre, where the approach has turned straight down, then on to the
delivery pose with the approach kept down: the held object stays in the hand, as it
would not if the arm swung the hand over on a straight joint-space line. The hand
keeps its yaw over the delivery bin (a release needs no particular yaw); where the
arm cannot, the yaw turns to the delivery pose's on the way; where no such line is
free, one joint move is made.

[press posture] / [preshape]: ``slide_posture(True / False)`` where the hand has
one (the physics hand curls its fingers to press on the object's top).

Pre-grasp actions (``action``): a ``push`` runs the wall/edge start (above the
contact, contact, along the path, up 3 cm) and goes home (reason ``pushed``); a
``relocate`` runs the top grasp and, once the grasp is detected, moves above
``T_bin_place`` by the pregrasp's height (transfer), down to it (cart), opens, lifts and goes home
(reason ``relocated``; the adapters decide where the object really ends).

The poses follow the planner's conventions: a top grasp's TCP at the object's
centre; a wall or edge grasp's ``path`` holds the intermediate TCP poses on top of
the object along the slide (every ``path_step``, the last where the slide ends, the
start itself excluded), and its grasp and pregrasp poses are those of the final pinch.

Adapter faults (:class:`UnreachablePose`, :class:`MotionError`, any other arm or hand
error) end the attempt with reason ``unreachable``, ``collision`` or
``hand_timeout`` after a best-effort recovery (open, up, home); with
``catch_faults=False`` they are re-raised after the recovery.

Durations: arm motions report theirs; hand commands are timed by the hand's
simulated clock where it keeps one (an ``elapsed_s`` attribute), else by the wall clock.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from hardware_adapters.arm import Arm, Impedance, JointPath
from hardware_adapters.errors import AdapterError, ArmError, HandError, MotionError, UnreachablePose
from hardware_adapters.hand import Hand
from spatial.transforms import invert, rot_z, transform, wrap_angle

#: Every reason a :class:`PickOutcome` can give.
REASONS: tuple[str, ...] = (
    "delivered", "finger_blocked", "missed", "damaged", "slipped", "slide_failed", "too_large",
    "unreachable", "collision", "hand_timeout", "pushed", "relocated",
)
_HAND_FAILURES = frozenset({"missed", "slipped", "slide_failed", "too_large"})



class PickCommandError(AdapterError, ValueError):
    """A malformed pick command (the message names the field)."""


@dataclass(frozen=True)
class PickCommand:
    """One planned grasp, as plain data.

    Attributes:
        object_id_hint: the planner's (perceived) object id, for logs only.
        grasp_type: ``top``, ``wall`` or ``edge``.
        T_bin_grasp: (4, 4) TCP pose of the grasp, bin frame (for wall and edge
            grasps: the pose at the constraint, where the pinch happens).
        T_bin_pregrasp: (4, 4) TCP pose above the grasp (top) or above the object's
            start (wall, edge), bin frame.
        path: (4, 4) TCP poses of the slide, bin frame, in order, after the contact
            pose; the last is where the slide ends. Empty for top grasps; for a wall
            or edge grasp an empty path means the object is already at the constraint.
        stiffness: hand stiffness setting (within the hand's range).
        rotation: hand rotation about the approach axis, rad (finger planner).
        opening_deg: metacarpal opening, degrees (finger planner).
        T_bin_contact: (4, 4) where the hand first presses on the object (on top of
            its perceived centre), bin frame.
        object_xy: the perceived object centre (x, y), bin frame, m: when
            ``T_bin_contact`` is None the contact pose is the first path pose moved
            to it. Give one of the two for wall and edge grasps; with neither, the
            first path pose is moved back by one path interval (the spacing of the
            first two path poses, or ``path_step`` for a one-pose path), which
            misses the object when its slide is shorter than that.
        path_step: the planner's spacing of path poses, m.
        action: None for a pick that delivers; ``push`` (a pre-grasp push: press on
            the object at the contact pose and drag it along ``path``, then let go,
            as a wall or edge grasp's slide does; no pinch) or ``relocate`` (a top
            grasp that puts the object down at ``T_bin_place`` in the bin).
        T_bin_place: (4, 4) TCP pose where a relocated object is released, bin frame.
    """

    object_id_hint: str
    grasp_type: str
    T_bin_grasp: np.ndarray
    T_bin_pregrasp: np.ndarray
    path: tuple[np.ndarray, ...] = ()
    stiffness: float = 0.5
    rotation: float = 0.0
    opening_deg: float = 0.0
    T_bin_contact: np.ndarray | None = None
    object_xy: tuple[float, float] | None = None
    path_step: float = 0.05
    action: str | None = None
    T_bin_place: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.grasp_type not in ("top", "wall", "edge"):
            raise PickCommandError(f"grasp_type must be top, wall or edge, got {self.grasp_type!r}")
        if self.action not in (None, "push", "relocate"):
            raise PickCommandError(f"action must be None, push or relocate, got {self.action!r}")
        if self.action == "relocate":
            if self.grasp_type != "top" or self.T_bin_place is None:
                raise PickCommandError("a relocate is a top grasp with a T_bin_place")
            object.__setattr__(self, "T_bin_place", _pose(self.T_bin_place, "T_bin_place"))
        if self.action == "push" and (self.grasp_type == "top" or not self.path):
            raise PickCommandError("a push presses like a wall or edge grasp and needs a path")
        object.__setattr__(self, "T_bin_grasp", _pose(self.T_bin_grasp, "T_bin_grasp"))
        object.__setattr__(self, "T_bin_pregrasp", _pose(self.T_bin_pregrasp, "T_bin_pregrasp"))
        object.__setattr__(self, "path", tuple(_pose(T, f"path[{i}]") for i, T in enumerate(self.path)))
        if self.T_bin_contact is not None:
            object.__setattr__(self, "T_bin_contact", _pose(self.T_bin_contact, "T_bin_contact"))
        if self.object_xy is not None:
            xy = tuple(float(v) for v in np.asarray(self.object_xy, float).reshape(-1))
            if len(xy) != 2 or not all(math.isfinite(v) for v in xy):
                raise PickCommandError("object_xy must be two finite numbers (m)")
            object.__setattr__(self, "object_xy", xy)
        for name in ("stiffness", "rotation", "opening_deg", "path_step"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise PickCommandError(f"{name} must be a finite number, got {v!r}")
        if self.path_step <= 0:
            raise PickCommandError("path_step must be positive")

    def contact_pose(self) -> np.ndarray | None:
        """(4, 4) the pose where a wall or edge slide starts (see ``T_bin_contact``), or None."""
        if self.T_bin_contact is not None:
            return self.T_bin_contact.copy()
        if not self.path:
            return None
        p0 = self.path[0][:3, 3]
        if self.object_xy is not None:
            T = self.path[0].copy()
            T[:2, 3] = self.object_xy
            return T
        if len(self.path) >= 2:
            back = p0 - self.path[1][:3, 3]
        else:
            a = self.T_bin_grasp[:3, 2]  # the final approach leans toward the constraint
            back = -np.array([a[0], a[1], 0.0])
            n = float(np.linalg.norm(back))
            if n < 1e-9:
                return None
            back = back / n * self.path_step
        back[2] = 0.0
        T = self.path[0].copy()
        T[:3, 3] = p0 + back
        return T


def _pose(T: np.ndarray, name: str) -> np.ndarray:
    A = np.asarray(T, dtype=float)
    if A.shape != (4, 4) or not np.isfinite(A).all():
        raise PickCommandError(f"{name} must be a finite (4, 4) transform")
    R = A[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise PickCommandError(f"{name} must have a rotation in its upper-left (3, 3)")
    return A.copy()


@dataclass(frozen=True)
class PickOutcome:
    """What one pick did.

    Attributes:
        success: the object was released at the delivery pose, undamaged.
        reason: one of :data:`REASONS`.
        grasp_type: ``top``, ``wall`` or ``edge``.
        detail: a readable explanation.
        damaged: the hand reported the object damaged.
        duration_s: time of the attempt (arm motions and hand commands), s.
        stiffness: the hand's stiffness setting used.
        body_id: the true body the hand acted on, where the cell knows its ground
            truth (simulation), else None.
        moved: ids of true bodies that moved (pushed, slid, dropped), in order, where
            the cell knows them.
    """

    success: bool
    reason: str
    grasp_type: str
    detail: str = ""
    damaged: bool = False
    duration_s: float = 0.0
    stiffness: float = 0.0
    body_id: str | None = None
    moved: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        return {
            "success": self.success, "reason": self.reason, "grasp_type": self.grasp_type, "body_id": self.body_id,
            "moved": list(self.moved), "damaged": self.damaged, "duration_s": self.duration_s,
            "detail": self.detail, "stiffness": self.stiffness,
        }


def default_T_robot_delivery() -> np.ndarray:
    """(4, 4) TCP pose above the delivery bin, beside the cell (robot frame), hand down."""
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = (0.05, 0.55, 0.35)
    return T


@dataclass
class PickLog:
    """Timing of the last pick: seconds per phase, compute time and the planners the arm used."""

    phases: list[tuple[str, float]] = field(default_factory=list)
    compute_ms: float = 0.0
    planners: list[str] = field(default_factory=list)


class _Done(Exception):
    """Ends a pick early with its outcome."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(reason)
        self.reason, self.detail = reason, detail


class PickSequence:
    """Runs picks on an arm and a hand (see the module docstring).

    Args:
        arm: the arm adapter.
        hand: the hand adapter, mounted at the arm's TCP.
        T_robot_bin: (4, 4) pose of the bin in the robot frame.
        wall_height: height of the bin's walls above its floor, m.
        T_robot_delivery: TCP pose above the delivery bin (robot frame).
        lift_height: TCP height above the bin floor after a grasp, m (default: 10 cm
            above the walls).
        catch_faults: turn adapter faults into failed outcomes (else re-raise).
    """

    def __init__(
        self,
        arm: Arm,
        hand: Hand,
        T_robot_bin: np.ndarray,
        wall_height: float,
        *,
        T_robot_delivery: np.ndarray | None = None,
        lift_height: float | None = None,
        catch_faults: bool = True,
    ) -> None:
        self.arm, self.hand = arm, hand
        self.T_robot_bin = np.asarray(T_robot_bin, float)
        self.wall_height = float(wall_height)
        self.T_robot_delivery = (
            default_T_robot_delivery() if T_robot_delivery is None else _pose(T_robot_delivery, "T_robot_delivery")
        )
        self.lift_height = float(self.wall_height + 0.10 if lift_height is None else lift_height)
        self.catch_faults = bool(catch_faults)
        self.log = PickLog()
        self._t = 0.0

    # ------------------------------------------------------------------ public
    def run(self, cmd: PickCommand) -> PickOutcome:
        """Run one pick; the world is changed as the attempt changes it."""
        t0 = time.perf_counter()
        self.log = PickLog()
        self._t = 0.0
        try:
            try:
                reason, detail, damaged = self._run(cmd)
            except _Done as done:
                reason, detail, damaged = done.reason, done.detail, False
        except (ArmError, HandError) as exc:
            reason = (
                "unreachable" if isinstance(exc, UnreachablePose)
                else "collision" if isinstance(exc, MotionError)
                else "hand_timeout"
            )
            detail, damaged = f"{type(exc).__name__}: {exc}", False
            self._recover()
            if not self.catch_faults:
                self.log.compute_ms = (time.perf_counter() - t0) * 1e3
                raise
        self.log.compute_ms = (time.perf_counter() - t0) * 1e3
        return PickOutcome(
            success=reason == "delivered", reason=reason, grasp_type=cmd.grasp_type, detail=detail,
            damaged=damaged, duration_s=float(self._t), stiffness=float(cmd.stiffness),
        )

    # ------------------------------------------------------------------ steps
    def _run(self, cmd: PickCommand) -> tuple[str, str, bool]:
        hand = self.hand
        Rz = transform(rot_z(cmd.rotation))
        T_grasp = cmd.T_bin_grasp @ Rz
        T_pre = cmd.T_bin_pregrasp @ Rz
        self._hand("open", hand.open_fingers)
        self._hand("stiffness", lambda: hand.set_stiffness(cmd.stiffness))
        self._hand("preshape", lambda: hand.preshape(cmd.rotation, cmd.opening_deg, cmd.grasp_type))

        if cmd.grasp_type == "top":
            self._move("pregrasp", [T_pre], Impedance.joint())
            r = self._move("descend", [T_grasp], Impedance.cartesian())
            if r.stopped:
                self._retreat()
                raise _Done("finger_blocked", r.stop_detail)
        else:
            contact = cmd.contact_pose()
            if contact is None:  # already at the constraint: straight to the pinch
                self._move("pregrasp", [T_pre], Impedance.joint())
            else:
                contact = contact @ Rz
                chain = [T @ Rz for T in cmd.path]
                above = contact.copy()
                above[2, 3] += float(np.linalg.norm(cmd.T_bin_pregrasp[:3, 3] - cmd.T_bin_grasp[:3, 3])) or 0.10
                self._posture(True)
                self._move("approach", [above], Impedance.joint())
                self._move("contact", [contact], Impedance.cartesian())
                self._move("slide", chain, Impedance.cartesian())
                off = (chain[-1] if chain else contact).copy()
                off[2, 3] += 0.03  # leave the object, then reposition for the pinch
                self._move("release", [off], Impedance.cartesian())
                self._posture(False)
                if cmd.action == "push":
                    self._home()
                    return "pushed", "", False
                self._move("pregrasp", [T_pre], Impedance.joint())
            self._move("grasp", [T_grasp], Impedance.cartesian())

        self._hand("close", hand.close_fingers)
        closed = hand.report()
        self._lift()
        if not hand.grasp_detected():
            after = hand.report()
            self._hand("open", hand.open_fingers)
            self._home()
            reason = after.reason if after.reason in _HAND_FAILURES else "missed"
            return reason, after.detail, False
        if cmd.action == "relocate":
            assert cmd.T_bin_place is not None
            above = cmd.T_bin_place.copy()  # as far above the spot as the pregrasp was above the grasp
            above[2, 3] += float(np.linalg.norm(cmd.T_bin_pregrasp[:3, 3] - cmd.T_bin_grasp[:3, 3])) or 0.10
            self._transfer(self.T_robot_bin @ above, keep_yaw=False)
            self._move("place", [cmd.T_bin_place @ Rz], Impedance.cartesian())
            self._hand("release", hand.open_fingers)
            self._lift()
            self._home()
            return "relocated", "", False
        self._transfer(self.T_robot_delivery, keep_yaw=True)
        self._hand("release", hand.open_fingers)
        released = hand.report()
        self._home()
        if released.reason in ("missed", "damaged"):
            return released.reason, released.detail, released.damaged
        return "delivered", released.detail if released.reason == "delivered" else closed.detail, False

    # ------------------------------------------------------------------ helpers
    def _move(self, phase: str, poses: list[np.ndarray], imp: Impedance, frame: str = "bin"):
        robot = poses if frame == "robot" else [self.T_robot_bin @ p for p in poses]
        r = self.arm.move(robot, imp)
        self._t += r.duration_s
        self.log.phases.append((phase, r.duration_s))
        self.log.planners.append(r.planner)
        return r

    def _transfer(self, T_robot_goal: np.ndarray, keep_yaw: bool) -> None:
        """From the hand's pose now to ``T_robot_goal`` (robot frame, hand down) with
        the approach turned down and kept down (see the module docstring); ``keep_yaw``:
        the hand may arrive at its own yaw instead of the goal's."""
        T0 = np.asarray(self.arm.tcp_pose(), float)
        down = self.T_robot_bin[:3, :3] @ np.array([0.0, 0.0, -1.0])
        z_bin = max((invert(self.T_robot_bin) @ T)[2, 3] for T in (T0, T_robot_goal))
        via = (self.T_robot_bin @ np.array([0.0, 0.0, max(z_bin, self.lift_height), 1.0]))[:3]
        for way in ([0.0] if keep_yaw else []) + [1.0, -1.0]:
            try:
                self._move("transfer", upright_transfer(T0, T_robot_goal, via, down, way), Impedance.cartesian(),
                           frame="robot")
                return
            except (UnreachablePose, MotionError):
                pass
        self._move("transfer", [T_robot_goal], Impedance.joint(), frame="robot")

    def _hand(self, phase: str, fn: Callable[[], object]) -> None:
        clock = getattr(self.hand, "elapsed_s", None)
        t0 = time.perf_counter()
        fn()
        dt = self.hand.elapsed_s - clock if clock is not None else time.perf_counter() - t0
        self._t += dt
        self.log.phases.append((phase, dt))

    def _posture(self, sliding: bool) -> None:
        """The hand's press posture for a slide (True) and back (False), where the hand
        has one (``slide_posture``; a hand without one slides in its preshape)."""
        fn = getattr(self.hand, "slide_posture", None)
        if fn is not None:
            self._hand("posture", lambda: fn(sliding))

    def _lift(self) -> None:
        """Straight up to ``lift_height``; near the edge of the workspace, as high as it goes."""
        T0 = invert(self.T_robot_bin) @ self.arm.tcp_pose()
        heights = [self.lift_height, self.wall_height + 0.06, T0[2, 3] + 0.06]
        error: ArmError | None = None
        for h in heights:
            T = T0.copy()
            T[2, 3] = max(T0[2, 3], h)
            try:
                self._move("lift", [T], Impedance.cartesian())
                return
            except (UnreachablePose, MotionError) as exc:
                error = error or exc
        assert error is not None
        raise error

    def _retreat(self) -> None:
        self._hand("open", self.hand.open_fingers)
        self._lift()
        self._home()

    def _home(self) -> None:
        """Back to the arm's home configuration, where the arm has one (``home()``)."""
        home = getattr(self.arm, "home", None)
        if home is None:
            return
        r = self.arm.move(JointPath(np.asarray(home(), float)[None]), Impedance.joint())
        self._t += r.duration_s
        self.log.phases.append(("home", r.duration_s))

    def _recover(self) -> None:
        """After a fault: open the hand, go up and home, ignoring further faults."""
        for step in (lambda: self.hand.open_fingers(), self._lift, self._home):
            try:
                step()
            except AdapterError:
                pass


def _turn_onto(R: np.ndarray, z_goal: np.ndarray) -> np.ndarray:
    """(3, 3) ``R`` turned by the least rotation that takes its z axis onto ``z_goal`` (3,)."""
    z = R[:, 2]
    axis = np.cross(z, z_goal)
    s, c = float(np.linalg.norm(axis)), float(np.clip(z @ z_goal, -1.0, 1.0))
    if s < 1e-12:
        return R.copy() if c > 0 else R @ np.diag([1.0, -1.0, -1.0])
    k = axis / s
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return (np.eye(3) + s * K + (1.0 - c) * K @ K) @ R


def upright_transfer(
    T_start: np.ndarray, T_goal: np.ndarray, via: np.ndarray, down: np.ndarray, way: float
) -> list[np.ndarray]:
    """(4, 4) waypoints (the frame of the inputs) of a transfer that keeps the approach down.

    The first waypoint is at ``via`` (3,), the rest on the line from there to
    ``T_goal``'s position; each holds ``T_start``'s orientation turned so that its
    approach points along ``down`` (3,, unit), then turned about ``down``. ``way``: 0
    keeps the hand's yaw; 1 turns it to ``T_goal``'s orientation the short way
    round, -1 the long way (``T_goal`` must point along ``down``), the turn shared
    out along the waypoints in pieces of at most a quarter turn, the first at ``via``.
    """
    R0 = _turn_onto(np.asarray(T_start, float)[:3, :3], down)
    p0, p1 = np.asarray(via, float), np.asarray(T_goal, float)[:3, 3]
    turn = 0.0
    if way != 0.0:
        rel = R0.T @ np.asarray(T_goal, float)[:3, :3]  # a turn about the hand's z (both point down)
        turn = float(wrap_angle(math.atan2(rel[1, 0], rel[0, 0])))
        if way < 0.0 and abs(turn) > 1e-9:
            turn -= math.copysign(2.0 * math.pi, turn)
    n = max(2, int(math.ceil(abs(turn) / (0.5 * math.pi) - 1e-9)) + 1)
    return [transform(R0 @ rot_z(k / n * turn), p0 + (k - 1) / (n - 1) * (p1 - p0)) for k in range(1, n + 1)]
