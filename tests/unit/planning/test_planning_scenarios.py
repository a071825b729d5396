"""The reference scenes' descriptions, on the real capability map, and on variants
(mirrored, shifted, renamed) so that nothing is tuned to one layout."""

from __future__ import annotations

import pytest

from service.capability import default_capability_map
from service.domain.scene import load_scene
from service.pipeline import Planner
from tests.doubles.scenes import load_scenario
from tests.doubles.scene_variants import mirror, rename, shift


@pytest.fixture(scope="session")  # read-only: one per worker, its tests spread over the workers
def planner():
    cmap = default_capability_map()
    return Planner(capability_for=lambda scene: cmap)


def plan(planner, doc, catalog, remove=()):
    sc = load_scene(doc, catalog)
    if remove:
        sc = sc.without(set(remove))
    return planner.plan(sc, ranking="paper")  # the reference scenes reproduce the paper's Algorithm 1


def grasp_ids(p):
    return [(e["object_id"], e["grasp_type"]) for e in p["ranked"]]


def variants(name):
    doc = load_scenario(name)
    out = [("reference", doc, {}), ("mirror-y", mirror(doc, "y"), {}), ("mirror-x", mirror(doc, "x"), {})]
    renamed, names = rename(doc)
    out.append(("renamed", renamed, names))
    return out


def ident(names, oid):
    return names.get(oid, oid)


@pytest.mark.parametrize("variant", ["reference", "mirror-y", "mirror-x", "renamed", "shift"])
def test_exp1_top(planner, catalog, variant):
    doc = load_scenario("exp1-top")
    names = {}
    if variant == "shift":
        doc = shift(doc, -0.02, -0.01)
    elif variant == "renamed":
        doc, names = rename(doc)
    elif variant.startswith("mirror"):
        doc = mirror(doc, variant[-1])
    p = plan(planner, doc, catalog)
    cucumber = ident(names, "cucumber-1")
    assert grasp_ids(p)[0] == (cucumber, "top")
    walls = [e for e in p["ranked"] if e["grasp_type"] == "wall"]
    assert [e["object_id"] for e in walls] == [cucumber]
    assert not [e for e in p["ranked"] if e["grasp_type"] == "edge"]
    ranked_objects = {e["object_id"] for e in p["ranked"] if e["grasp_type"] == "top"}
    assert ranked_objects == {ident(names, o["id"]) for o in load_scenario("exp1-top")["objects"]}
    top = next(e for e in p["ranked"] if e["object_id"] == cucumber and e["grasp_type"] == "top")
    assert top["components"]["mpv"] == 0.0  # the only object with no neighbours
    assert all(e["components"]["mpv"] > 0 for e in p["ranked"] if e["object_id"] != cucumber)


@pytest.mark.parametrize("variant", ["reference", "mirror-y", "mirror-x", "renamed"])
def test_exp1_wall(planner, catalog, variant):
    name_doc = {v: (d, n) for v, d, n in variants("exp1-wall")}
    doc, names = name_doc[variant]
    p = plan(planner, doc, catalog)
    cucumber = ident(names, "cucumber-1")
    first = p["ranked"][0]
    assert (first["object_id"], first["grasp_type"]) == (cucumber, "wall")
    assert first["components"]["mpv"] == pytest.approx(0.01, abs=1e-6)  # 1 cm from the wall
    top = next(e for e in p["ranked"] if e["object_id"] == cucumber and e["grasp_type"] == "top")
    assert top["components"]["mpv"] > first["components"]["mpv"]  # the wall hinders the top grasp


@pytest.mark.parametrize("variant", ["reference", "mirror-y", "mirror-x", "renamed"])
def test_exp1_edge_two_iterations(planner, catalog, variant):
    doc, names = {v: (d, n) for v, d, n in variants("exp1-edge")}[variant]
    banana, ticket = ident(names, "banana-1"), ident(names, "ticket-1")
    p1 = plan(planner, doc, catalog)
    assert grasp_ids(p1) == [(banana, "top")]
    rej = [r for r in p1["rejected"] if r["object_id"] == ticket]
    assert [(r["grasp_type"], r["reason"], r["blocking"]) for r in rej] == [("edge", "path_blocked", [banana])]
    p2 = plan(planner, doc, catalog, remove=[banana])
    assert grasp_ids(p2)[0] == (ticket, "edge")
    assert len(p2["ranked"][0]["path"]) >= 2


def test_exp2_uncertainty_gives_low_stiffness(planner, catalog):
    p = plan(planner, load_scenario("exp2-uncertainty"), catalog)
    s = p["ranked"][0]["stiffness"]
    assert s["factors"]["uncertainty"] == "high" and s["factors"]["clutter"] == "low"
    assert s["level"] == "low"


def test_exp2_clutter_medium_stiffness_and_capability_then_free_spots(planner, catalog):
    doc = load_scenario("exp2-clutter")
    p = plan(planner, doc, catalog)
    assert len(p["ranked"]) == 18 and not p["rejected"]
    for e in p["ranked"]:
        assert e["stiffness"]["factors"] == {"uncertainty": "low", "fragility": "medium", "clutter": "high"}
        # medium to pierce, unless a fingertip's neighbour is held by a wall: then compliant
        assert e["stiffness"]["level"] == ("low" if e["stiffness"].get("pinned") else "medium")
    assert p["ranked"][0]["stiffness"]["level"] == "medium"
    middle_row = [e for e in p["ranked"] if abs(load_scene(doc, catalog).object(e["object_id"]).y) < 0.01]
    assert middle_row and all(e["stiffness"]["level"] == "medium" for e in middle_row)
    # similar neighbourhoods: the first choice is among the most capable
    caps = sorted((e["components"]["capability"] for e in p["ranked"]), reverse=True)
    assert p["ranked"][0]["components"]["capability"] >= caps[2]
    # after a pick, a mango next to the free spot is preferred
    first = p["ranked"][0]["object_id"]
    p2 = plan(planner, doc, catalog, remove=[first])
    sc = load_scene(doc, catalog)
    gone = sc.object(first)
    best = sc.object(p2["ranked"][0]["object_id"])
    assert abs(best.x - gone.x) < 0.1 and abs(best.y - gone.y) < 0.01
    before = {e["object_id"]: e["components"]["mpv"] for e in p["ranked"]}
    assert p2["ranked"][0]["components"]["mpv"] < before[best.id]


def test_plan_numbers_are_finite_and_sorted(planner, catalog):
    import math

    for name in ("exp1-top", "exp1-wall", "exp1-edge", "exp2-clutter", "exp2-uncertainty", "exp3-seed0"):
        p = plan(planner, load_scenario(name), catalog)
        scores = [e["score"] for e in p["ranked"]]
        assert scores == sorted(scores, reverse=True)
        for e in p["ranked"]:
            nums = [e["score"], *e["components"].values(), *e["grasp_pose"].values(), *e["pregrasp_pose"].values()]
            assert all(math.isfinite(v) for v in nums)
