"""``graspstrat plan`` and ``render`` as a user runs them, and what a bad scene leaves behind."""

from __future__ import annotations

import json

import pytest

from service.cli import main
from service.errors import SceneError
from service.simulation import plan_scene_document
from service.bootstrap import open_runtime
from service.config import Settings
from tests.doubles.scenes import load_scenario, scenario_path


def plan_json(capsys, *args):
    assert main(["plan", *args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.slow
def test_plan_json_follows_the_plan_format(tmp_path, capsys):
    p = plan_json(capsys, str(scenario_path("exp1-wall")), "--data-dir", str(tmp_path))
    assert {"plan_id", "world_model_id", "ranked", "rejected", "timing_ms"} <= set(p)
    first = p["ranked"][0]
    assert first["rank"] == 1 and (first["object_id"], first["grasp_type"]) == ("cucumber-1", "wall")
    assert set(first["components"]) == {"capability", "vision", "mpv"}
    low = {"uncertainty": "low", "fragility": "low", "clutter": "low"}
    assert first["stiffness"] == {"level": "low", "value": pytest.approx(0.2), "factors": low}
    assert set(first["grasp_pose"]) == {"x", "y", "z", "roll", "pitch", "yaw"}
    # a wall grasp slides the cucumber to the wall: its path has poses, every one a full pose
    assert first["path"] and all(set(q) == {"x", "y", "z", "roll", "pitch", "yaw"} for q in first["path"])
    top = next(e for e in p["ranked"] if e["grasp_type"] == "top")
    assert top["path"] == []  # a top grasp has no path


@pytest.mark.slow
def test_walls_do_not_count_as_clutter_for_the_stiffness(tmp_path, capsys):
    """exp1-wall: the cucumber lies alone against the wall. The wall is in its top
    grasp's neighbourhood (MPV > 0) but no stiffness pushes a wall aside, so the
    clutter factor stays low and the hand compliant."""
    p = plan_json(capsys, str(scenario_path("exp1-wall")), "--data-dir", str(tmp_path))
    top = next(e for e in p["ranked"] if (e["object_id"], e["grasp_type"]) == ("cucumber-1", "top"))
    assert top["components"]["mpv"] > 0.01  # more than the clearance prior: the wall is a neighbour
    assert top["stiffness"]["factors"]["clutter"] == "low"
    assert top["stiffness"]["level"] == "low"


@pytest.mark.slow
def test_plan_options_order_remove_ranking(tmp_path, capsys):
    base = [str(scenario_path("exp1-edge")), "--data-dir", str(tmp_path)]
    p = plan_json(capsys, *base, "--remove", "banana-1", "--order", "ticket")
    assert [(e["object_id"], e["grasp_type"]) for e in p["ranked"]] == [("ticket-1", "edge")]
    p = plan_json(capsys, *base, "--ranking", "capability")
    assert p["ranking"] == "capability"
    assert main(["plan", *base]) == 0
    table = capsys.readouterr().out
    assert "banana-1" in table and "path_blocked by banana-1" in table


@pytest.mark.slow
def test_plan_of_the_full_bin_has_finger_plans(tmp_path, capsys):
    p = plan_json(capsys, str(scenario_path("exp2-clutter")), "--ranking", "paper", "--data-dir", str(tmp_path))
    assert p["bin_fill"] >= 0.8
    fps = [e["finger_plan"] for e in p["ranked"]]
    assert all(fp["invoked"] for fp in fps)
    # 18 mangoes packed wall to wall: no placement of the fingers is free for any of them
    assert [(fp["status"], fp["reason"]) for fp in fps] == [("fallback", "no_free_placement")] * len(fps)
    assert all((fp["rotation"], fp["opening"]) == (0.0, 0.0) for fp in fps)
    assert all(len(fp["fingertips"]) == 3 and fp["time_ms"] >= 0 for fp in fps)


@pytest.mark.slow
def test_plan_through_the_simulated_camera_lists_what_was_seen(tmp_path, capsys):
    p = plan_json(capsys, str(scenario_path("exp3-seed0")), "--camera", "sim", "--data-dir", str(tmp_path))
    truth = load_scenario("exp3-seed0")["objects"]
    assert len(p["perceived"]) == len(truth)
    assert sorted(o["type"] for o in p["perceived"]) == sorted(o["type"] for o in truth)
    assert all(0 < o["vision_score"] <= 1 and set(o["pose"]) >= {"x", "y", "yaw"} for o in p["perceived"])
    assert {e["object_id"] for e in p["ranked"]} <= {o["id"] for o in p["perceived"]}


@pytest.mark.parametrize(
    "mutate,field",
    [
        (lambda d: d["objects"][0].update(type="durian"), "objects[0].type"),
        (lambda d: d["objects"][0]["pose"].update(x=float("nan")), "objects[0].pose.x"),
    ],
)
def test_bad_scene_exits_2_naming_the_field_and_stores_nothing(tmp_path, capsys, mutate, field):
    doc = load_scenario("exp3-seed0")
    mutate(doc)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    data = tmp_path / "data"
    assert main(["plan", str(bad), "--data-dir", str(data)]) == 2
    assert field in capsys.readouterr().err
    with open_runtime(Settings(data_dir=data)) as rt:
        assert rt.store.snapshots.list() == []
        with pytest.raises(SceneError):
            plan_scene_document(rt, doc)
        assert rt.store.snapshots.list() == []


def test_unreadable_scene_file(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert main(["plan", str(bad), "--data-dir", str(tmp_path / "d")]) == 2
    assert "scene" in capsys.readouterr().err
    assert main(["plan", str(tmp_path / "missing.json"), "--data-dir", str(tmp_path / "d")]) == 2


@pytest.mark.slow
def test_render_writes_the_pictures(tmp_path, capsys):
    assert main(["render", str(scenario_path("exp2-uncertainty")), "--out", str(tmp_path)]) == 0
    names = {p.name for p in tmp_path.iterdir()}
    assert {"depth.png", "segmentation.png", "rgb.png", "fingers.png"} <= names


@pytest.mark.slow
def test_depth_views_are_cached_by_the_planner_that_owns_them(tmp_path, catalog):
    from service.domain.scene import load_scene
    from service.pipeline import DepthViewCache
    from service.simulation import depth_view_of_scene

    scene = load_scene(load_scenario("exp1-edge"), catalog)
    other = load_scene(load_scenario("exp1-wall"), catalog)
    cache = DepthViewCache(size=1)
    first = depth_view_of_scene(scene, cache)
    assert depth_view_of_scene(scene, cache) is first and len(cache) == 1
    assert depth_view_of_scene(scene) is not first  # without a cache every call renders
    assert depth_view_of_scene(other, cache) is not first and len(cache) == 1  # the oldest view went
    assert depth_view_of_scene(scene, cache) is not first
    with open_runtime(Settings(data_dir=tmp_path)) as rt, open_runtime(Settings(data_dir=tmp_path / "b")) as rt2:
        plan_scene_document(rt, load_scenario("exp1-edge"))
        assert len(rt.planner.views) == 1 and len(rt2.planner.views) == 0  # each planner has its own


def test_a_plan_without_the_store_ranks_like_one_read_back_from_it(tmp_path, catalog):
    from service.domain.scene import load_scene
    from service.pipeline import Planner

    scene = load_scene(load_scenario("exp1-edge"), catalog)
    with open_runtime(Settings(data_dir=tmp_path)) as rt:
        stored = rt.planner.make_plan(scene)
        pure = Planner(capability_for=rt.capability, store=None).make_plan(scene)
        assert stored.ranked and stored.ranked == pure.ranked
        assert [g.id for g in rt.store.snapshots.grasp_nodes(stored.world_model_id)] == sorted(
            e.grasp_id for e in stored.ranked
        )
