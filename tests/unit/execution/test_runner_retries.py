"""How the order runner tells attempts apart and what it tries after a failure: the
hand yaw and key of a plan entry, when an attempt executed a grasp, the variants of a
failed grasp and the choice of the next grasp, on plan entries built here (no cell,
no planner)."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from service.domain.order import Attempt, order_from_types
from service.execution.runner import (
    RETRY_RADIUS,
    OrderRunner,
    RunnerConfig,
    _action_key,
    attempt_key,
    hand_yaw,
    retry_variants,
    same_attempt,
)
from spatial.transforms import Pose6D


def _pose(yaw: float, x: float = 0.0) -> dict:
    """A hand pointing down (roll pi) whose x axis points along ``yaw`` (rad, bin frame)."""
    return Pose6D(x, 0.0, 0.1, math.pi, 0.0, yaw).to_dict()


def entry(grasp_type="top", yaw=0.3, *, level="low", fragility="low", opening=None, at=(0.0, 0.0),
          finger_plan=None, object_id="o-1") -> dict:
    """A plan entry with the fields the runner reads."""
    fp = dict(finger_plan or {})
    if opening is not None:
        fp["opening"] = opening
    out = {
        "object_id": object_id, "grasp_type": grasp_type, "grasp_id": f"{object_id}-{grasp_type}",
        "grasp_pose": _pose(yaw), "pregrasp_pose": _pose(yaw), "object": {"x": at[0], "y": at[1]},
        "stiffness": {"level": level, "factors": {"fragility": fragility}},
    }
    if fp:
        out["finger_plan"] = fp
    return out


def failed(e: dict, outcome="missed", *, at=None, level=None, yaw=None, success=False) -> Attempt:
    """The attempt record of executing ``e``, as the runner writes it."""
    x, y = at if at is not None else (e["object"]["x"], e["object"]["y"])
    return Attempt(
        id="att-1", grasp_type=e["grasp_type"], stiffness=level or e["stiffness"]["level"],
        hand_yaw=hand_yaw(e) if yaw is None else yaw,
        opening=float((e.get("finger_plan") or {}).get("opening", 0.0) or 0.0),
        object_xy=(x, y), outcome="delivered" if success else outcome, success=success,
    )


# ---------------------------------------------------------------- keys


@pytest.mark.parametrize("yaw", [0.0, 0.7, 2.5, -2.0])
@pytest.mark.parametrize("pitch", [0.0, 0.4])
def test_the_hand_yaw_is_the_direction_of_the_hands_x_axis(yaw, pitch):
    # pointing down, or tilted about its y axis as for a wall or edge grasp
    pose = {**_pose(yaw), "pitch": pitch}
    assert hand_yaw({"grasp_pose": pose}) == pytest.approx(yaw)


def test_an_attempt_key_is_type_yaw_opening_and_level():
    assert attempt_key(entry(yaw=0.7, opening=12.0), "medium") == ("top", pytest.approx(0.7), 12.0, "medium")
    # no finger plan, or one without an opening: opening 0
    assert attempt_key(entry(yaw=0.7), "low")[2] == 0.0
    assert attempt_key(entry(yaw=0.7, finger_plan={"opening": None}), "low")[2] == 0.0


def test_an_attempt_executed_a_grasp_of_its_type_level_opening_and_yaw():
    e = entry(yaw=0.3, opening=10.0)
    key = attempt_key(e, "low")
    a = failed(e)
    assert same_attempt(key, a)
    assert not same_attempt(attempt_key(entry("wall", yaw=0.3, opening=10.0), "low"), a)  # another type
    assert not same_attempt(attempt_key(e, "medium"), a)  # another level
    # openings within half a degree are one
    assert same_attempt(attempt_key(entry(yaw=0.3, opening=10.5), "low"), a)
    assert not same_attempt(attempt_key(entry(yaw=0.3, opening=10.6), "low"), a)
    assert not same_attempt(attempt_key(entry(yaw=0.3, opening=9.4), "low"), a)


def test_top_grasps_differ_by_hand_yaw_and_other_types_do_not():
    e = entry(yaw=0.3)
    a = failed(e)
    assert same_attempt(attempt_key(entry(yaw=0.34), "low"), a)  # 0.04 rad apart
    assert not same_attempt(attempt_key(entry(yaw=0.36), "low"), a)
    assert not same_attempt(attempt_key(entry(yaw=0.24), "low"), a)
    assert not same_attempt(attempt_key(entry(yaw=0.3 + math.pi), "low"), a)  # the mirrored hand
    # yaws are compared across ±pi
    near_pi = failed(entry(yaw=math.pi - 0.01))
    assert same_attempt(attempt_key(entry(yaw=-math.pi + 0.01), "low"), near_pi)
    # an attempt without a recorded yaw executed any top grasp of its key
    assert same_attempt(attempt_key(entry(yaw=2.0), "low"), replace(failed(e), hand_yaw=None))
    # a wall grasp has one hand orientation
    w = entry("wall", yaw=0.3)
    assert same_attempt(attempt_key(entry("wall", yaw=1.3), "low"), failed(w))


def test_a_pregrasp_action_is_keyed_by_kind_and_a_grid_cell_of_the_moved_object():
    def key(kind, x, y):
        return _action_key({"pregrasp_action": {"kind": kind, "pick_pose": {"x": x, "y": y}}})

    assert key("push", 0.05, -0.03) == ("push", 2, -1)
    assert key("push", 0.05, -0.03) == key("push", 0.055, -0.026)
    assert key("push", 0.05, -0.03) != key("relocate", 0.05, -0.03)
    assert key("push", 0.05, -0.03) != key("push", 0.08, -0.03)
    assert key("push", 0.05, -0.03) != key("push", 0.05, -0.06)
    assert RETRY_RADIUS == 0.025


# ---------------------------------------------------------------- variants


def test_a_blocked_finger_raises_the_stiffness_one_level():
    e = entry(level="low", opening=6.0)
    stiffer, mirrored, opened = retry_variants(e, "finger_blocked")
    assert stiffer == {**e, "stiffness": {"level": "medium", "factors": {"fragility": "low"}, "raised_from": "low"},
                       "retry": "stiffer"}
    assert [mirrored["retry"], opened["retry"]] == ["mirrored", "opened"]
    up = retry_variants(entry(level="medium", fragility="low"), "finger_blocked")[0]
    assert (up["retry"], up["stiffness"]["level"], up["stiffness"]["raised_from"]) == ("stiffer", "high", "medium")


@pytest.mark.parametrize(
    "level, fragility, outcome, fixed",
    [
        ("medium", "medium", "finger_blocked", False),  # high only for an object of low fragility
        ("medium", "high", "finger_blocked", False),
        ("high", "low", "finger_blocked", False),  # nothing above high
        ("low", "low", "missed", False),  # only a blocked finger asks for more stiffness
        ("low", "low", None, False),
        ("low", "low", "finger_blocked", True),  # a fixed stiffness stays
    ],
)
def test_no_stiffer_variant(level, fragility, outcome, fixed):
    variants = retry_variants(entry(level=level, fragility=fragility), outcome, stiffness_fixed=fixed)
    assert [v["retry"] for v in variants] == ["mirrored", "opened"]


def test_no_stiffer_retry_when_every_neighbour_under_a_fingertip_is_held_by_a_wall():
    held = {"source": "placement", "feasible": True, "contacts": ["a", "b"], "bound": ["a", "b"]}
    assert [v["retry"] for v in retry_variants(entry(level="low", finger_plan=held), "finger_blocked")] == [
        "mirrored", "opened"]
    # one neighbour that can give way: a stiffer finger may push it aside
    some = {**held, "bound": ["a"]}
    assert [v["retry"] for v in retry_variants(entry(level="low", finger_plan=some), "finger_blocked")] == [
        "stiffer", "mirrored", "opened"]
    # no neighbour foreseen under a fingertip: what stopped the finger is unknown, so stiffer
    free = {**held, "contacts": [], "bound": []}
    assert retry_variants(entry(level="low", finger_plan=free), "finger_blocked")[0]["retry"] == "stiffer"


def test_a_raised_medium_level_needs_no_fragility_factor():
    st = {"level": "low"}  # no factors recorded
    e = {**entry(), "stiffness": st}
    assert retry_variants(e, "finger_blocked")[0]["stiffness"] == {"level": "medium", "raised_from": "low"}
    assert [v["retry"] for v in retry_variants({**e, "stiffness": {"level": "medium"}}, "finger_blocked")] == [
        "mirrored", "opened"]


def test_a_top_grasp_is_retried_mirrored_and_opened_wider():
    e = entry(yaw=0.3, opening=6.0, finger_plan={"status": "planned", "source": "placement", "feasible": True})
    mirrored, opened = retry_variants(e, "missed")
    assert hand_yaw(mirrored) == pytest.approx(0.3 - math.pi)
    assert hand_yaw({"grasp_pose": mirrored["pregrasp_pose"]}) == pytest.approx(0.3 - math.pi)
    assert mirrored["grasp_pose"]["x"] == pytest.approx(e["grasp_pose"]["x"])
    assert mirrored["finger_plan"] == {**e["finger_plan"], "invoked": True, "status": "mirrored"}
    assert mirrored["retry"] == "mirrored"
    assert opened == {**e, "finger_plan": {**e["finger_plan"], "invoked": True, "status": "opened", "opening": 10.0},
                      "retry": "opened"}
    # without a finger plan the opening starts from 0
    assert retry_variants(entry(), "missed")[1]["finger_plan"]["opening"] == 4.0
    # the entry itself is left as it was
    assert e["finger_plan"] == {"status": "planned", "source": "placement", "feasible": True, "opening": 6.0}


def test_an_edge_or_wall_grasp_has_only_the_stiffer_variant():
    assert retry_variants(entry("wall"), "missed") == []
    assert [v["retry"] for v in retry_variants(entry("edge", level="low"), "finger_blocked")] == ["stiffer"]


def test_a_placement_search_that_found_nothing_clear_of_the_walls_has_no_variant():
    fp = {"source": "placement", "feasible": False}
    assert retry_variants(entry(level="low", finger_plan=fp), "finger_blocked") == []
    # another source, or a feasible placement: the variants stay
    assert len(retry_variants(entry(level="low", finger_plan={**fp, "source": "planner"}), "finger_blocked")) == 3
    assert len(retry_variants(entry(level="low", finger_plan={**fp, "feasible": None}), "finger_blocked")) == 3


# ---------------------------------------------------------------- the choice


def choose(ranked, attempts=(), config=RunnerConfig()):
    runner = OrderRunner(None, None, lambda: {}, config=config)  # _choose needs neither planner nor cell
    order = order_from_types(["apple"]).evolve(attempts=tuple(attempts))
    return runner._choose(order, ranked)


def test_nothing_ranked_nothing_chosen_and_with_no_failure_the_best_grasp():
    a, b = entry(object_id="a", at=(0.0, 0.0)), entry(object_id="b", at=(0.1, 0.0))
    assert choose([]) is None
    assert choose([a, b]) is a


def test_a_grasp_failed_at_its_place_gives_way_to_the_next_ranked():
    a, b = entry(object_id="a", at=(0.0, 0.0)), entry(object_id="b", at=(0.1, 0.0))
    assert choose([a, b], [failed(a)]) is b
    # within the retry radius the object is the one that failed; beyond it another
    assert choose([a, b], [failed(a, at=(0.02, 0.01))]) is b
    assert choose([a, b], [failed(a, at=(RETRY_RADIUS + 0.001, 0.0))]) is a
    for dy in (RETRY_RADIUS + 0.001, -RETRY_RADIUS - 0.001):  # the radius is a circle: across y too
        assert choose([a, b], [failed(a, at=(0.0, dy))]) is a
    assert choose([a, b], [failed(a, at=(0.015, -0.015))]) is b
    # a failure of another grasp type at the place says nothing about this one
    assert choose([a, b], [failed(entry("wall", at=(0.0, 0.0)))]) is a
    # an attempt without a recorded place is not remembered
    assert choose([a, b], [Attempt(id="att-1", grasp_type="top", stiffness="low", hand_yaw=0.3)]) is a
    # an entry without an object position is never at a failed place
    c = {k: v for k, v in a.items() if k != "object"}
    assert choose([c, b], [failed(a)]) is c


def test_after_a_blocked_finger_the_same_grasp_stiffer_comes_first():
    a, b = entry(object_id="a", level="low"), entry(object_id="b", at=(0.1, 0.0))
    chosen = choose([a, b], [failed(a, "finger_blocked")])
    assert (chosen["object_id"], chosen["retry"], chosen["stiffness"]["level"]) == ("a", "stiffer", "medium")
    # tried stiffer too: the next ranked grasp
    assert choose([a, b], [failed(a, "finger_blocked"), failed(a, "finger_blocked", level="medium")]) is b
    # the last failure at the place decides: a miss after the block asks for no stiffness
    assert choose([a, b], [failed(a, "finger_blocked"), failed(a, "missed", yaw=1.0)]) is b


def test_when_every_ranked_grasp_failed_the_variants_of_the_failed_ones_follow():
    a, b = entry(object_id="a", opening=6.0), entry(object_id="b", at=(0.1, 0.0))
    fa, fb = failed(a), failed(b)
    first = choose([a, b], [fa, fb])
    assert (first["object_id"], first["retry"]) == ("a", "mirrored")
    mirrored = failed(first)
    second = choose([a, b], [fa, fb, mirrored])
    assert (second["object_id"], second["retry"]) == ("a", "opened")
    third = choose([a, b], [fa, fb, mirrored, failed(second)])
    assert (third["object_id"], third["retry"]) == ("b", "mirrored")
    tried = [fa, fb, mirrored, failed(second), failed(third), failed(retry_variants(b, "missed")[1])]
    assert choose([a, b], tried) is None


def test_a_delivery_forgets_the_failures_before_it():
    a, b = entry(object_id="a"), entry(object_id="b", at=(0.1, 0.0))
    delivered = failed(b, success=True)
    assert choose([a, b], [failed(a), delivered]) is a
    assert choose([a, b], [delivered, failed(a)]) is b
    assert choose([a, b], [failed(a), delivered, failed(a)]) is b


def test_a_fixed_stiffness_keys_the_attempts_by_that_level():
    a = entry(object_id="a", level="low")
    fixed = RunnerConfig(stiffness="high")
    # executed at high (the fixed level), though the plan said low: the same grasp
    tried = [failed(a, level="high"), failed(a, level="high", yaw=hand_yaw(a) - math.pi),
             failed({**a, "finger_plan": {"opening": 4.0}}, level="high")]
    assert choose([a], tried, fixed) is None
    # no stiffer variant with a fixed stiffness, even after a blocked finger
    assert choose([a], [failed(a, "finger_blocked", level="high")], fixed)["retry"] == "mirrored"
    # planned: the plan's level keys them, and those attempts at high were other grasps
    assert choose([a], tried) is a


def test_with_a_fixed_stiffness_a_blocked_finger_moves_on_to_the_next_grasp():
    # the mirrored hand was blocked on "a": the next ranked grasp, not "a" again stiffer
    a, b = entry(object_id="a", level="low"), entry(object_id="b", at=(0.1, 0.0))
    blocked = failed(a, "finger_blocked", level="high", yaw=hand_yaw(a) - math.pi)
    assert choose([a, b], [blocked], RunnerConfig(stiffness="high")) is b
    # planned: the same grasp one level stiffer
    assert choose([a, b], [replace(blocked, stiffness="low")])["retry"] == "stiffer"
