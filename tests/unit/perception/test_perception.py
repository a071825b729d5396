"""Depth perception: generated bins, staged errors, bin fill, bad frames, the scene it returns."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from hardware_adapters.sim.camera import SimCamera, render_depth
from hardware_adapters.sim.world import SimBody
from service.cli import main
from service.domain.scene import OVERLAP_TOLERANCE, load_scene, resolve_scene
from service.errors import ValidationError
from service.perception import BackgroundModel, CellSpec, DepthDetector, Detector, bin_fill
from service.bench.perception import evaluate_frame, match_objects
from service.perception.binfill import bin_fill_of_depth, fill_from_masks, finger_disk_px
from service.perception.classify import Classifier, symmetric_yaw
from service.perception.scenefit import Candidate, build_scene
from service.scenegen import floor_coverage, generate_bin
from service.simulation import TYPE_COLOURS, render_empty_cell, sim_detector, sim_world_from_scene
from tests.doubles.scenes import load_scenario, scenario_path


def _capture(doc: dict, catalog, *, seed: int = 0, noise: bool = True):
    truth = load_scene(doc, catalog)
    world = sim_world_from_scene(truth)
    cam = SimCamera(world, seed=seed, noise=noise)
    return truth, world, cam, cam.capture()


def _yaw_err(a: float, b: float) -> float:
    return abs((a - b + 0.5 * math.pi) % math.pi - 0.5 * math.pi)


# --------------------------------------------------------------------------- generator


def test_generated_bins_are_valid_reproducible_and_exp3_like(catalog):
    a = generate_bin(7)
    assert a == generate_bin(7)
    assert a != generate_bin(8)
    resolved = load_scene(a, catalog)
    assert len(resolved.objects) == 12
    assert 0.55 <= floor_coverage(a, catalog) <= 0.60
    assert tuple(a["bin"]["inner_size"]) == (0.54, 0.37, 0.18)
    assert len(a["order"]) == 5
    types = [o.type for o in resolved.objects]
    for t in set(a["order"]):
        assert a["order"].count(t) <= types.count(t)
    assert len({o.id for o in resolved.objects}) == 12


def test_generator_options_and_bad_arguments(catalog):
    doc = generate_bin(3, n_objects=6, coverage=(0.2, 0.3), types=("apple", "orange", "mango"), order_size=2, vision_scores=None)
    resolved = load_scene(doc, catalog)
    assert {o.type for o in resolved.objects} <= {"apple", "orange", "mango"}
    assert all("vision_score" not in o for o in doc["objects"])
    assert 0.2 <= floor_coverage(doc, catalog) <= 0.3
    with pytest.raises(ValidationError, match="types"):
        generate_bin(0, types=("dragonfruit",))
    with pytest.raises(ValidationError, match="coverage"):
        generate_bin(0, n_objects=2, coverage=(0.55, 0.6), types=("ticket",), order_size=1)
    with pytest.raises(ValidationError, match="order_size"):
        generate_bin(0, n_objects=3, order_size=4)


# --------------------------------------------------------------------------- detection


@pytest.mark.parametrize("seed", [11, 12, 13])
@pytest.mark.slow
def test_perception_recovers_types_and_poses_on_generated_bins(seed, catalog, detector):
    truth, world, cam, frame = _capture(generate_bin(seed), catalog, seed=seed)
    p = detector.detect(frame, CellSpec.from_scene(truth), catalog)
    resolve_scene(p.scene, catalog)  # a valid scene
    matches = match_objects(truth, p, radius=0.03)
    assert len(matches) == len(truth.objects) == len(p.scene.objects)
    for i, j, dist in matches:
        t, o = truth.objects[i], p.scene.objects[j]
        assert o.type == t.type, (t.id, o.id)
        assert dist < 0.005, (t.id, dist)
        if t.entry.shape != "sphere":
            assert _yaw_err(o.pose.yaw, t.yaw) < math.radians(4), (t.id, o.pose.yaw, t.yaw)
        assert 0.0 < o.vision_score <= 1.0
        assert o.id.startswith(f"{o.type}-")
    assert p.labels.shape == (480, 640) and p.labels.dtype == np.int32
    assert set(np.unique(p.labels)) == {-1, *range(len(p.segments))}
    assert 0.0 <= p.bin_fill <= 1.0 and p.time_ms > 0


def test_perceived_scene_keeps_the_cell(catalog, detector):
    truth, _, _, frame = _capture(load_scenario("exp1-edge"), catalog)
    cell = CellSpec.from_scene(truth)
    p = detector.detect(frame, cell, catalog)
    assert p.scene.bin == truth.scene.bin
    assert p.scene.constraints == truth.scene.constraints
    r = resolve_scene(p.scene, catalog)
    on_table = {o.type: o.support for o in r.objects}
    assert on_table["banana"] == "table" and on_table["ticket"] == "table"  # the ticket is seen by colour
    assert on_table["apple"] == "floor"


def test_staged_offset_and_score_show_up(catalog, detector):
    truth, _, _, frame = _capture(load_scenario("exp2-uncertainty"), catalog)
    p = detector.detect(frame, CellSpec.from_scene(truth), catalog)
    (apple,) = p.scene.objects
    assert apple.type == "apple"
    assert apple.pose.x == pytest.approx(0.05 + 0.03, abs=0.004)
    assert apple.pose.y == pytest.approx(0.0, abs=0.004)
    assert apple.vision_score == pytest.approx(0.45)


def test_without_the_stage_the_score_is_the_detectors(catalog, detector):
    doc = load_scenario("exp2-uncertainty")
    del doc["sim"]
    truth, _, _, frame = _capture(doc, catalog)
    (apple,) = detector.detect(frame, CellSpec.from_scene(truth), catalog).scene.objects
    assert apple.pose.x == pytest.approx(0.05, abs=0.004)
    assert apple.vision_score > 0.8


@pytest.mark.slow
def test_learned_background_works_like_the_rendered_one(catalog):
    doc = generate_bin(21)
    truth, world, cam, _ = _capture(doc, catalog, seed=5)
    bodies = dict(world.bodies)
    world.bodies.clear()
    empty = cam.capture()
    world.bodies.update(bodies)
    frame = cam.capture()
    cell = CellSpec.from_scene(truth)
    colours = Classifier(colours=TYPE_COLOURS)
    learned = DepthDetector(background=BackgroundModel.from_frame(empty), classifier=colours).detect(frame, cell, catalog)
    rendered = sim_detector().detect(frame, cell, catalog)
    assert sorted(o.type for o in learned.scene.objects) == sorted(o.type for o in truth.objects)
    assert sorted(o.type for o in rendered.scene.objects) == sorted(o.type for o in truth.objects)


def test_unknown_things_are_reported_not_invented(catalog, detector):
    truth, world, cam, _ = _capture(load_scenario("exp2-uncertainty"), catalog)
    world.perception_errors.clear()
    # a crate the catalog does not know
    world.bodies["crate"] = SimBody("crate", "crate", "box", (0.2, 0.15, 0.12), 1.0, 50.0, 0.1, -0.15, 0.05, 0.06, 0.3, (90, 160, 200))
    p = detector.detect(cam.capture(), CellSpec.from_scene(truth), catalog)
    assert [o.type for o in p.scene.objects] == ["apple"]
    unknown = [s for s in p.segments if s.object_id is None]
    assert len(unknown) == 1 and unknown[0].note == "unknown"
    assert unknown[0].x == pytest.approx(-0.15, abs=0.02)


def test_detector_protocol(detector):
    assert isinstance(detector, Detector)


# --------------------------------------------------------------------------- bad frames


def test_empty_bin_gives_an_empty_scene(catalog, detector):
    truth, world, cam, _ = _capture(load_scenario("exp3-seed0"), catalog)
    world.bodies.clear()
    p = detector.detect(cam.capture(), CellSpec.from_scene(truth), catalog)
    assert p.scene.objects == () and p.segments == ()
    assert p.bin_fill < 0.01
    assert (p.labels == -1).all()


def test_all_nan_frame_gives_an_empty_scene_and_a_warning(catalog, detector):
    truth, _, _, frame = _capture(load_scenario("exp3-seed0"), catalog)
    for rgb in (frame.rgb, np.zeros_like(frame.rgb)):
        bad = dataclasses.replace(frame, depth=np.full_like(frame.depth, np.nan), rgb=rgb)
        p = detector.detect(bad, CellSpec.from_scene(truth), catalog)
        assert p.scene.objects == ()
        assert p.bin_fill == 0.0
        assert p.warnings and "depth missing" in p.warnings[0]


@pytest.mark.parametrize(
    "change,field",
    [
        (lambda f: {"depth": f.depth[:, :320]}, "frame.depth"),
        (lambda f: {"depth": np.nan_to_num(f.depth * 1000).astype(np.uint16)}, "frame.depth"),
        (lambda f: {"depth": [[0.9]]}, "frame.depth"),
        (lambda f: {"rgb": f.rgb[..., 0]}, "frame.rgb"),
        (lambda f: {"rgb": f.rgb.astype(np.float32)}, "frame.rgb"),
        (lambda f: {"T_robot_camera": np.eye(3)}, "frame.T_robot_camera"),
        (lambda f: {"T_robot_camera": np.full((4, 4), np.nan)}, "frame.T_robot_camera"),
        (lambda f: {"T_robot_camera": 2 * np.eye(4)}, "frame.T_robot_camera"),
        (lambda f: {"intrinsics": dataclasses.replace(f.intrinsics, fx=-1.0)}, "frame.intrinsics.fx"),
        (lambda f: {"hints": {"vision_scores": [(0.0, 0.0, 2.0)]}}, "frame.hints.vision_scores[0]"),
    ],
)
def test_bad_frames_raise_validation_errors_naming_the_field(change, field, catalog, detector):
    truth, _, _, frame = _capture(load_scenario("exp2-uncertainty"), catalog)
    bad = dataclasses.replace(frame, **change(frame))
    with pytest.raises(ValidationError) as exc:
        detector.detect(bad, CellSpec.from_scene(truth), catalog)
    assert exc.value.field == field


def test_not_a_frame_or_cell(catalog, detector):
    truth, _, _, frame = _capture(load_scenario("exp2-uncertainty"), catalog)
    with pytest.raises(ValidationError, match="frame"):
        detector.detect("frame", CellSpec.from_scene(truth), catalog)
    with pytest.raises(ValidationError, match="cell"):
        detector.detect(frame, truth, catalog)


# --------------------------------------------------------------------------- bin fill


def test_fill_counts_gaps_narrower_than_the_disk():
    floor = np.ones((60, 200), bool)
    occ = np.zeros_like(floor)
    occ[:, 40:80] = True
    occ[:, 85:120] = True  # a 5 px gap: closed by an 11 px disk
    occ[:, 150:170] = True  # a 30 px gap before it: stays free
    f = fill_from_masks(occ, floor, 11)
    free_cols = 200 - (40 + 35 + 20 + 5)  # 0..40 touches the border: an obstacle, but 40 px wide
    assert f == pytest.approx(1.0 - free_cols / 200, abs=0.02)
    assert fill_from_masks(np.zeros_like(floor), floor, 11) < 0.005  # only the corners
    assert fill_from_masks(occ, np.zeros_like(floor), 11) == 0.0
    assert finger_disk_px(577.0, 0.9, 0.022) == 15


@pytest.mark.slow
def test_bin_fill_empty_vs_full(catalog):
    truth, world, cam, frame = _capture(load_scenario("exp2-clutter"), catalog)
    cell = CellSpec.from_scene(truth)
    empty = render_empty_cell(cell, cam.intrinsics, cam.T_robot_camera)
    full = bin_fill(frame, cell, empty)
    assert full >= 0.8
    clean_depth, _ = render_depth(world, cam.intrinsics, cam.T_robot_camera)
    assert bin_fill_of_depth(clean_depth, cell, empty) >= 0.8
    assert bin_fill(frame, cell, empty, clearance=0.0) < full  # the bare finger fits into more gaps
    top = load_scene(load_scenario("exp1-top"), catalog)
    top_frame = _capture(load_scenario("exp1-top"), catalog)[3]
    top_cell = CellSpec.from_scene(top)
    sparse = bin_fill(top_frame, top_cell, render_empty_cell(top_cell, top_frame.intrinsics, top_frame.T_robot_camera))
    assert 0.05 < sparse < 0.5
    world.bodies.clear()
    assert bin_fill(cam.capture(), cell, empty) < 0.01


# --------------------------------------------------------------------------- scene fitting


def test_overlapping_and_outside_candidates_are_nudged_into_a_valid_scene(catalog):
    cell = CellSpec.from_scene(load_scenario("exp3-seed0"))
    cands = [
        Candidate(0, "apple", 0.0, 0.0, 0.0, 0.9),
        Candidate(1, "apple", 0.068, 0.0, 0.0, 0.8),  # 7 mm into the first
        Candidate(2, "cucumber", 0.2, 0.12, 0.0, 0.9),  # reaches 4 cm past the +x wall
    ]
    scene, ids, dropped = build_scene(cands, cell, catalog)
    r = resolve_scene(scene, catalog)
    assert not dropped and len(r.objects) == 3
    a, b, c = r.objects
    assert b.x - a.x >= 0.075 - OVERLAP_TOLERANCE
    assert c.x + 0.11 <= 0.27 + 1e-9
    assert ids == {0: "apple-1", 1: "apple-2", 2: "cucumber-1"}


def test_inseparable_candidates_drop_the_less_confident(catalog):
    cell = CellSpec.from_scene(load_scenario("exp3-seed0"))
    cands = [Candidate(0, "book", 0.0, 0.0, 0.0, 0.5), Candidate(1, "book", 0.0, 0.0, 0.0, 0.9)]
    scene, ids, dropped = build_scene(cands, cell, catalog)
    resolve_scene(scene, catalog)
    assert len(scene.objects) == 1 and 1 in ids and 0 in dropped


def test_symmetric_yaw():
    assert symmetric_yaw("sphere", 1.2) == 0.0
    assert symmetric_yaw("box", math.pi - 0.1) == pytest.approx(-0.1)
    assert -math.pi / 2 <= symmetric_yaw("ellipsoid", 2.0) < math.pi / 2


def test_evaluation_counts(catalog, detector):
    truth, _, _, frame = _capture(load_scenario("exp2-uncertainty"), catalog)
    p = detector.detect(frame, CellSpec.from_scene(truth), catalog)
    r = evaluate_frame(truth, p, {0}, radius=0.05)
    assert r["visible"] == 1 and r["matched"] == 1 and r["correct"] == 1
    assert r["position_errors"][0] == pytest.approx(0.03, abs=0.004)
    assert evaluate_frame(truth, p, {0}, radius=0.01)["matched"] == 0


# --------------------------------------------------------------------------- commands


def test_perceive_command_writes_pictures(tmp_path, capsys):
    assert main(["perceive", str(scenario_path("exp3-seed0")), "--json", "--out", str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["scene"]["objects"]) == 12
    assert {p.rsplit("/", 1)[-1] for p in out["files"]} == {"rgb.png", "depth.png", "segmentation.png"}
    for name in ("rgb.png", "depth.png", "segmentation.png"):
        assert (tmp_path / name).stat().st_size > 1000


def test_perceive_command_bad_input(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    assert main(["perceive", str(bad)]) == 2
    assert "scene" in capsys.readouterr().err


@pytest.mark.slow
def test_bench_perception_prints_figures(capsys):
    assert main(["bench", "perception", "--json", "--scenes", "1", "--suite", "exp3"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["camera"]["name"] == "structured-light"
    assert out["camera"]["parameters"]["baseline"] == 0.075
    exp3 = out["suites"]["exp3"]
    for key in ("render_ms", "perception_ms", "position_error_mm", "yaw_error_deg", "classification", "recall",
                "precision", "confusion", "score_at_least_0.8"):
        assert key in exp3
    assert exp3["perception_ms"]["p50"] > 0
    assert sum(sum(row.values()) for row in exp3["confusion"].values()) == exp3["objects_eligible"]
    assert out["bin_fill"]["exp2-clutter"] >= 0.8


def test_a_type_without_a_reference_colour_does_not_steal_matches(catalog):
    from service.domain.catalog import parse_entry
    from service.perception.classify import Features, chromaticity

    pear = parse_entry({"type": "pear", "shape": "sphere", "dimensions": [0.075, 0.075, 0.072], "mass": 0.18,
                        "fragility": 0.5, "max_force": 20.0, "grasp_types": ["top"]})
    cat = {**catalog, "pear": pear}
    clf = Classifier(colours=TYPE_COLOURS)
    red = Features(0.071, 0.075 / 4, 0.075 / 4, chromaticity((172, 26, 30)))
    assert clf.match(red, cat).type == "apple"
    blue = Features(0.071, 0.075 / 4, 0.075 / 4, chromaticity((40, 60, 200)))
    assert clf.match(blue, cat).type == "pear"  # the geometry fits, no known colour does


# --------------------------------------------------------------------------- independence of the simulator


@pytest.mark.slow
def test_perception_does_not_import_the_simulator():
    import subprocess
    import sys

    code = (
        "import sys, service.perception, service.perception.background, service.perception.binfill, "
        "service.perception.classify, service.perception.depth, service.perception.detector, "
        "service.perception.images, service.perception.scenefit\n"
        "print(sorted(m for m in sys.modules if m.startswith(('hardware_adapters.sim', 'service.simulation'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_a_detector_without_an_empty_bin_reference_is_refused(catalog):
    truth, _, _, frame = _capture(load_scenario("exp1-top"), catalog)
    with pytest.raises(ValidationError, match="background"):
        DepthDetector().detect(frame, CellSpec.from_scene(truth), catalog)


@pytest.mark.slow
def test_the_background_source_is_asked_once_per_camera_pose(catalog):
    truth, _, cam, frame = _capture(load_scenario("exp1-top"), catalog)
    cell = CellSpec.from_scene(truth)
    calls = []

    def source(c, k, T):
        calls.append((c, k, np.array(T)))
        return render_empty_cell(c, k, T)

    det = DepthDetector(background_source=source, classifier=Classifier(colours=TYPE_COLOURS))
    first = det.detect(frame, cell, catalog)
    det.detect(cam.capture(), cell, catalog)
    assert len(calls) == 1
    assert calls[0][0] == cell and calls[0][1] == frame.intrinsics
    np.testing.assert_array_equal(calls[0][2], frame.T_robot_camera)
    # the same result as a detector given that background outright
    fixed = DepthDetector(background=render_empty_cell(cell, frame.intrinsics, frame.T_robot_camera),
                          classifier=Classifier(colours=TYPE_COLOURS)).detect(frame, cell, catalog)
    assert first.scene == fixed.scene and first.bin_fill == fixed.bin_fill
    assert sorted(o.type for o in first.scene.objects) == sorted(o.type for o in truth.objects)


# --------------------------------------------------------------------------- uncertainty from the image


def test_position_sigma_grows_with_what_the_segment_misses(catalog, detector):
    mango = catalog["mango"]
    full = detector.position_sigma(mango, mango.length, mango.width, 1.0, 0.0015)
    hidden = detector.position_sigma(mango, mango.length - 0.04, mango.width, 1.0, 0.0015)
    holes = detector.position_sigma(mango, mango.length, mango.width, 0.5, 0.0015)
    assert full == pytest.approx(0.0015)
    assert hidden >= 0.02 > full
    assert holes > full


@pytest.mark.slow
def test_perceived_objects_carry_a_position_sigma_and_an_image_score(catalog, detector):
    truth, world, cam, frame = _capture(generate_bin(1003), catalog, seed=1)
    p = detector.detect(frame, CellSpec.from_scene(truth), catalog)
    assert p.scene.objects
    for o in p.scene.objects:
        assert o.position_sigma is not None and 0.0 < o.position_sigma < 0.05
        assert 0.0 < o.vision_score <= 1.0
    resolved = resolve_scene(p.scene, catalog)
    assert all(o.position_sigma is not None for o in resolved.objects)
    # the same object with half of its depth lost scores lower and is less sure of its place
    seg = max((s for s in p.segments if s.object_id), key=lambda s: s.vision_score)
    depth = frame.depth.copy()
    rows, cols = np.nonzero(p.labels == seg.index)
    drop = np.random.default_rng(0).random(rows.size) < 0.5
    depth[rows[drop], cols[drop]] = np.nan
    p2 = detector.detect(dataclasses.replace(frame, depth=depth), CellSpec.from_scene(truth), catalog)
    overlap = np.bincount(p2.labels[rows, cols][p2.labels[rows, cols] >= 0])
    near = next(s for s in p2.segments if s.index == int(overlap.argmax()))
    assert near.vision_score < 0.9 * seg.vision_score
    assert near.position_sigma > seg.position_sigma


def test_the_position_sigma_reaches_the_stiffness_tree(catalog):
    from service.capability import default_capability_map
    from service.pipeline import Planner

    cmap = default_capability_map()
    planner = Planner(capability_for=lambda scene: cmap)
    doc = load_scenario("exp1-top")
    sure = planner.make_plan(load_scene(doc, catalog))
    vague_doc = json.loads(json.dumps(doc))
    for o in vague_doc["objects"]:
        o["position_sigma"] = 0.02
    vague = planner.make_plan(load_scene(vague_doc, catalog))
    assert {e.stiffness["factors"]["uncertainty"] for e in vague.ranked} == {"high"}
    assert "high" not in {e.stiffness["level"] for e in vague.ranked}
    assert {e.stiffness["factors"]["uncertainty"] for e in sure.ranked} != {"high"}


@pytest.mark.slow
def test_white_balance_undoes_the_colour_cast_of_the_sensor_model(catalog, detector):
    from service.perception.background import cell_geometry

    truth, world, cam, frame = _capture(generate_bin(1004), catalog, seed=2)
    cell = CellSpec.from_scene(truth)
    geo = cell_geometry(cell, render_empty_cell(cell, frame.intrinsics, frame.T_robot_camera))
    valid = np.isfinite(frame.depth)
    floor = geo.support & valid & (cam.render_truth().labels < 0)  # the true free floor
    before = frame.rgb[floor].mean(axis=0) - geo.bg_rgb[floor].mean(axis=0)
    after = detector.white_balance(frame, geo, valid).rgb[floor].mean(axis=0) - geo.bg_rgb[floor].mean(axis=0)
    assert np.abs(before).max() > 1.5  # the model's warm cast
    assert np.abs(after).max() < 0.6 * np.abs(before).max()
