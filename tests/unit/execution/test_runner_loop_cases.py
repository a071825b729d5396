"""The order runner's loop, its attempts and its pre-grasp actions, on a cell and a
planner that are stand-ins (:class:`Cell`, :class:`Plans`): what is announced,
executed and recorded, and when the loop stops.

The stand-in camera sees the objects still in the bin; each executed grasp answers
with the next scripted outcome ("delivered" takes the object out of the bin). The
stand-in planner ranks one top grasp per object of an ordered type, nearest the bin's
centre first, optionally behind a pre-grasp action.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from hardware_adapters.errors import UnreachablePose, CameraError, HandTimeout
from service.domain.catalog import load_default_catalog
from service.domain.hand import DEFAULT_HAND
from service.domain.scene import parse_scene
from service.execution.orders import order_from_types
from service.execution.pick import PickOutcome
from service.execution.runner import OrderRunner, RunnerConfig
from spatial.transforms import Pose6D
from tests.doubles.recorder import EventRecorder
from tests.doubles.scenes import scene_doc


class Cell:
    """A cell whose camera sees ``objects`` ((id, type, x, y) in the bin) until they are
    delivered or damaged; ``script`` answers grasps, ``actions`` pre-grasp actions (an
    exception instance is raised; the last step repeats)."""

    def __init__(self, objects, script=("delivered",), actions=("done",), camera_faults=0):
        self.objects = {o[0]: o for o in objects}
        self.script, self.action_script = list(script), list(actions)
        self.camera_faults = camera_faults
        self.executed: list[tuple[dict, float]] = []
        self.actions: list[tuple[dict, float]] = []
        self.recovered = self.saved = 0
        self.T_robot_bin = np.eye(4)
        self.spec = None
        self.camera = SimpleNamespace(capture=self._capture)
        self.detector = SimpleNamespace(detect=self._detect)

    def _capture(self):
        if self.camera_faults:
            self.camera_faults -= 1
            raise CameraError("no frame")
        return SimpleNamespace(T_robot_camera=np.eye(4), depth=np.zeros((2, 2)), intrinsics=None)

    def _detect(self, frame, spec, catalog):
        doc = scene_doc([(i, t, x, y, 0.0) for i, t, x, y in self.objects.values()])
        return SimpleNamespace(scene=parse_scene(doc), bin_fill=0.25)

    @staticmethod
    def _next(script, n):
        step = script[min(n, len(script)) - 1]
        if isinstance(step, BaseException):
            raise step
        return step

    def execute(self, entry, value):
        self.executed.append((entry, value))
        step = self._next(self.script, len(self.executed))
        oid = entry["object_id"]
        if step == "delivered":
            self.objects.pop(oid, None)
            return PickOutcome(True, "delivered", entry["grasp_type"], duration_s=2.5, body_id=f"true-{oid}")
        if step == "damaged":
            self.objects.pop(oid, None)
            return PickOutcome(False, "damaged", entry["grasp_type"], damaged=True, detail="crushed", duration_s=1.5)
        return PickOutcome(False, step, entry["grasp_type"], detail="scripted", duration_s=1.0)

    def execute_action(self, action, value):
        self.actions.append((action, value))
        step = self._next(self.action_script, len(self.actions))
        return PickOutcome(True, step, "push", detail="pushed", moved=("true-b",))

    def recover(self):
        self.recovered += 1

    def save_state(self):
        self.saved += 1


def _pose(x, y, yaw=0.3):
    return Pose6D(x, y, 0.05, math.pi, 0.0, yaw).to_dict()


class Plans:
    """A planner: one top grasp per object of an ordered type, nearest the bin centre
    first; ``action`` (a kind) puts a pre-grasp action on a copy of the best, ranked first."""

    hand = DEFAULT_HAND

    def __init__(self, action=None, action_stiffness="low", level="low"):
        self.action, self.action_stiffness, self.level = action, action_stiffness, level
        self.calls: list[dict] = []

    def plan(self, scene, **kw):
        self.calls.append({"types": list(kw["order"]), "ranking": kw["ranking"], "depth": kw["depth"]})
        objs = sorted((o for o in scene.objects if o.type in kw["order"]), key=lambda o: math.hypot(o.x, o.y))
        ranked = [
            {"rank": k + 1, "object_id": o.id, "grasp_type": "top", "grasp_id": f"{o.id}:top", "score": 1.0 / (k + 1),
             "stiffness": {"level": self.level, "factors": {"fragility": "low"}},
             "grasp_pose": _pose(o.x, o.y), "pregrasp_pose": _pose(o.x, o.y),
             "object": {"type": o.type, "x": o.x, "y": o.y},
             "finger_plan": {"invoked": True, "status": "initial", "opening": 2.0}}
            for k, o in enumerate(objs)
        ]
        if self.action and ranked:
            best = ranked[0]
            action = {"id": f"b:{self.action}:{best['grasp_id']}", "kind": self.action, "object_id": "b",
                      "pick_pose": best["grasp_pose"], "stiffness": self.action_stiffness}
            ranked = [{**best, "pregrasp_action": action}] + ranked
        return {"world_model_id": f"wm-{len(self.calls)}", "ranked": ranked, "rejected": [{"object_id": "x"}] * 2,
                "timing_ms": {"world_model": 1.25, "sequence": 0.5}}


def run(cell, planner=None, types=("apple",), config=RunnerConfig(), order=None):
    rec = EventRecorder()
    planner = planner or Plans()
    o = OrderRunner(planner, cell, lambda: CATALOG, rec, config).run(order or order_from_types(list(types)))
    return o, rec


CATALOG = load_default_catalog()
APPLE = ("a", "apple", 0.0, 0.0)
ORANGE = ("o", "orange", 0.15, 0.0)


def test_one_delivery_records_the_plan_the_choice_and_the_attempt():
    cell = Cell([APPLE])
    planner = Plans()
    o, rec = run(cell, planner)
    assert (o.state, o.step, o.reason) == ("completed", "done", None)
    (call,) = planner.calls
    assert (call["types"], call["ranking"]) == (["apple"], RunnerConfig().ranking)
    assert call["depth"].bin_fill == 0.25  # the finger planner gets the depth view
    (plan,) = rec.of("plan")
    assert plan == {"world_model_id": "wm-1", "ranked": [
        {"rank": 1, "object_id": "a", "grasp_type": "top", "score": 1.0, "stiffness": "low"}],
        "rejected": 2, "timing_ms": {"world_model": 1.25, "sequence": 0.5}}
    (chosen,) = rec.of("chosen")
    assert chosen == {"object_id": "a", "grasp_type": "top", "grasp_id": "a:top", "stiffness": "low",
                      "hand_yaw": pytest.approx(chosen["hand_yaw"]), "opening": 2.0, "retry": None}
    (a,) = o.attempts
    assert (a.item_index, a.object_id, a.grasp_type, a.grasp_id, a.world_model_id) == (0, "a", "top", "a:top", "wm-1")
    assert (a.stiffness, a.stiffness_value) == ("low", DEFAULT_HAND.stiffness_value("low"))
    assert (a.finger_plan, a.opening, a.retry, a.plan_ms, a.object_xy) == ("initial", 2.0, None, 1.75, (0.0, 0.0))
    assert (a.outcome, a.success, a.damaged, a.duration_s, a.target_id) == ("delivered", True, False, 2.5, "true-a")
    assert a.id.startswith("att-") and len(a.id) == 16
    assert a.started_at <= a.ended_at
    assert cell.executed[0][1] == DEFAULT_HAND.stiffness_value("low")
    [item] = o.items
    assert (item.state, item.attempts, item.object_id, item.grasp_type) == ("delivered", 1, "a", "top")
    steps = [d["step"] for d in rec.of("step")]
    assert steps == ["capture", "perceive", "plan", "execute", "deliver"]
    assert rec.of("item") == [{"index": 0, "type": "apple", "state": "delivered", "attempts": 1}]
    assert cell.saved == 1


def test_a_running_order_is_not_announced_running_again():
    o0 = order_from_types(["apple"]).evolve(state="running")
    o, rec = run(Cell([APPLE]), order=o0)
    assert [d["state"] for d in rec.of("state")] == ["completed"]


def test_a_fixed_stiffness_overrides_the_planned_level_of_the_grasp():
    cell = Cell([APPLE])
    o, rec = run(cell, config=RunnerConfig(stiffness="high"))
    assert o.attempts[0].stiffness == "high" and rec.of("chosen")[0]["stiffness"] == "high"
    assert cell.executed[0][1] == DEFAULT_HAND.stiffness_value("high")


def test_without_the_finger_planner_the_planner_gets_no_depth_view():
    planner = Plans()
    run(Cell([APPLE]), planner, config=RunnerConfig(finger_planner=False, ranking="paper"))
    assert planner.calls[0]["depth"] is None and planner.calls[0]["ranking"] == "paper"


def test_the_item_of_the_chosen_objects_type_is_attempted():
    cell = Cell([APPLE, ORANGE])
    o, rec = run(cell, types=("orange", "apple"))
    assert [(a.object_id, a.item_index) for a in o.attempts] == [("a", 1), ("o", 0)]
    assert o.state == "completed"
    # the pending types are asked for, the delivered ones no more
    assert [d["object_id"] for d in rec.of("chosen")] == ["a", "o"]


def test_a_damaged_item_ends_failed_and_the_order_names_it():
    o, rec = run(Cell([APPLE], script=["damaged"]))
    (item,) = o.items
    assert (item.state, item.reason, item.attempts) == ("damaged", "damaged", 1)
    assert (o.state, o.reason) == ("failed", "damaged")
    assert o.attempts[0].damaged is True and o.attempts[0].detail == "crushed"
    assert "deliver" not in [d["step"] for d in rec.of("step")]


def test_an_item_fails_after_max_attempts():
    cell = Cell([APPLE], script=["missed"])
    o, rec = run(cell, config=RunnerConfig(max_attempts=2))
    (item,) = o.items
    assert (item.state, item.reason, item.attempts) == ("failed", "2 failed attempts", 2)
    assert len(cell.executed) == 2 and o.reason == "2 failed attempts"
    assert [d["attempts"] for d in rec.of("item")] == [1, 2]


def test_an_execution_fault_is_a_failed_attempt_recorded_as_a_fault():
    cell = Cell([APPLE], script=[UnreachablePose("out of reach"), "delivered"])
    o, rec = run(cell)
    first = o.attempts[0]
    assert (first.outcome, first.success, first.damaged, first.duration_s) == ("fault", False, False, 0.0)
    assert first.detail == "UnreachablePose: out of reach" and first.target_id is None
    assert rec.of("fault") == [{"where": "execution", "error": "UnreachablePose: out of reach"}]
    assert cell.recovered == 1
    assert o.state == "completed" and o.items[0].attempts == 2


def test_no_grasp_at_all_fails_the_items_with_that_reason():
    o, rec = run(Cell([ORANGE]), types=("apple",))
    assert (o.state, o.reason) == ("failed", "no feasible grasp for the remaining items")
    assert o.items[0].state == "failed" and not o.attempts


def test_camera_faults_below_the_limit_are_survived():
    cell = Cell([APPLE], camera_faults=2)
    o, rec = run(cell, config=RunnerConfig(max_camera_faults=3))
    assert o.state == "completed"
    assert rec.of("fault") == [{"where": "perception", "error": "CameraError: no frame"}] * 2


def test_the_iteration_limit_fails_what_is_pending():
    cell = Cell([APPLE], script=["missed"])
    o, _ = run(cell, config=RunnerConfig(max_iterations=1, max_attempts=5))
    assert (o.items[0].state, o.items[0].reason, o.reason) == ("failed", "iteration limit reached", "iteration limit reached")


def test_a_pregrasp_action_runs_first_at_its_stiffness_and_is_recorded():
    cell = Cell([APPLE])
    o, rec = run(cell, Plans(action="push"))
    (planned,) = rec.of("pregrasp_planned")
    assert planned["stiffness"] == "low" and planned["enables_grasp"] == "a:top"
    assert planned["action"]["id"] == "b:push:a:top"
    (done,) = rec.of("pregrasp")
    assert done == {"action_id": "b:push:a:top", "action_kind": "push", "object_id": "b", "outcome": "done",
                    "detail": "pushed", "moved": ["true-b"]}
    assert [(a["id"], v) for a, v in cell.actions] == [("b:push:a:top", DEFAULT_HAND.stiffness_value("low"))]
    assert cell.saved == 2  # after the action and after the attempt
    # the same action at the same place is not run again: the grasp follows
    assert o.state == "completed" and len(o.attempts) == 1
    steps = [d["step"] for d in rec.of("step")]
    assert steps == ["capture", "perceive", "plan", "pregrasp", "capture", "perceive", "plan", "execute", "deliver"]
    assert o.items[0].attempts == 1  # an action is no attempt on an item


def test_a_pregrasp_action_without_a_stiffness_runs_at_medium():
    planner = Plans(action="relocate", action_stiffness=None)
    cell = Cell([APPLE])
    orig = planner.plan

    def plan(scene, **kw):
        p = orig(scene, **kw)
        for e in p["ranked"]:
            if e.get("pregrasp_action"):
                e["pregrasp_action"].pop("stiffness")
        return p

    planner.plan = plan
    _, rec = run(cell, planner)
    assert rec.of("pregrasp_planned")[0]["stiffness"] == "medium"
    assert cell.actions[0][1] == DEFAULT_HAND.stiffness_value("medium")


@pytest.mark.parametrize("level", ["medium", "high"])
def test_a_fixed_stiffness_is_used_for_pregrasp_actions_too(level):
    cell = Cell([APPLE])
    _, rec = run(cell, Plans(action="push"), config=RunnerConfig(stiffness=level))
    assert rec.of("pregrasp_planned")[0]["stiffness"] == level
    assert cell.actions[0][1] == DEFAULT_HAND.stiffness_value(level)


def test_a_faulted_pregrasp_action_is_recorded_and_the_hand_recovered():
    cell = Cell([APPLE], actions=[HandTimeout("no answer from the hand")])
    o, rec = run(cell, Plans(action="push"))
    (done,) = rec.of("pregrasp")
    assert (done["outcome"], done["detail"], done["moved"]) == ("fault", "HandTimeout: no answer from the hand", [])
    assert cell.recovered == 1 and o.state == "completed"


def test_pregrasp_actions_that_do_not_clear_the_way_end_the_order():
    # a new action each iteration (the object seems to move 5 cm each time)
    class Moving(Plans):
        def plan(self, scene, **kw):
            p = super().plan(scene, **kw)
            for e in p["ranked"]:
                if e.get("pregrasp_action"):
                    n = len(self.calls)
                    e["pregrasp_action"] = {**e["pregrasp_action"], "pick_pose": _pose(0.05 * n, 0.0)}
            return p

    cell = Cell([APPLE])
    o, rec = run(cell, Moving(action="push"), config=RunnerConfig(max_actions=2))
    assert len(rec.of("pregrasp")) == 3 and not cell.executed
    assert (o.items[0].state, o.items[0].reason) == ("failed", "pre-grasp actions did not clear the way")
    assert o.reason == "pre-grasp actions did not clear the way"
