"""The MuJoCo cell in the service: registry, cell builder, catalog friction, CLI and the cross-check figures."""

from __future__ import annotations

import json
from importlib import resources

import mujoco
import pytest

from hardware_adapters import registry
from hardware_adapters.mujoco.arm import MujocoArm
from hardware_adapters.mujoco.camera import MujocoCamera
from hardware_adapters.mujoco.hand import MujocoHand
from service.cli import build_parser
from service.domain.catalog import DEFAULT_FRICTION, load_default_catalog, parse_entry
from service.domain.scene import load_scene
from service.execution.cell import build_scene_cell
from service.errors import ValidationError
from service.execution.crosscheck import CrossCheck, Pair


def _scene(name: str):
    doc = json.loads(resources.files("service.data").joinpath(f"scenarios/{name}.json").read_text())
    return doc, load_scene(doc, load_default_catalog())


def test_registry_knows_the_mujoco_cell():
    for kind in ("arm", "hand", "camera"):
        assert "mujoco" in registry.names(kind)
    assert registry.resolve("arm", "mujoco") is MujocoArm
    assert registry.resolve("hand", "mujoco") is MujocoHand
    assert registry.resolve("camera", "mujoco") is MujocoCamera


def test_mujoco_cell_uses_the_catalog_friction_of_each_type():
    _, scene = _scene("exp1-top")
    cell = build_scene_cell(scene, cell="mujoco")
    assert cell.backend == "mujoco"
    ph = cell.arm.physics
    assert cell.hand.physics is ph and cell.camera.physics is ph
    catalog = load_default_catalog()
    for o in scene.objects:
        g = mujoco.mj_name2id(ph.model, mujoco.mjtObj.mjOBJ_GEOM, "obj:" + o.id)
        assert ph.model.geom_friction[g, 0] == pytest.approx(catalog[o.type].friction)
    cell.close()


def test_catalog_friction_is_optional_with_a_default():
    entry = parse_entry({"type": "plum", "shape": "sphere", "dimensions": [0.05, 0.05, 0.05], "mass": 0.06,
                         "fragility": 0.5, "max_force": 12.0, "grasp_types": ["top"]})
    assert entry.friction is None and entry.mu == DEFAULT_FRICTION
    assert "friction" not in entry.to_dict()
    assert all(e.friction is not None for e in load_default_catalog().values())  # every shipped type has a value


def test_cli_takes_the_cell():
    p = build_parser()
    assert p.parse_args(["demo", "--cell", "mujoco"]).cell == "mujoco"
    assert p.parse_args(["evaluate", "--cell", "mujoco"]).cell == "mujoco"
    assert p.parse_args(["demo"]).cell == "sim"
    args = p.parse_args(["crosscheck", "--suite", "exp3", "--scenes", "2", "--seed", "5", "--json"])
    assert (args.scenes, args.seed, args.json) == (2, 5, True)
    with pytest.raises(SystemExit):
        p.parse_args(["demo", "--cell", "bullet"])


def test_crosscheck_summary_counts_the_confusion_matrix():
    x = CrossCheck(pairs=[
        Pair(0, "top", "delivered", "delivered", 0.5),
        Pair(0, "top", "delivered", "slipped", 0.7),
        Pair(1, "wall", "slide_failed", "delivered", 0.9),
        Pair(1, "top", "missed", "finger_blocked", 0.4),
    ])
    s = x.summary()
    assert s["attempts"] == 4
    assert s["confusion"] == {"sim_delivered/mujoco_delivered": 1, "sim_delivered/mujoco_failed": 1,
                              "sim_failed/mujoco_delivered": 1, "sim_failed/mujoco_failed": 1}
    assert s["agreement"] == pytest.approx(0.5)
    assert [p["mujoco"] for p in s["pairs"]] == ["delivered", "slipped", "delivered", "finger_blocked"]
    assert s["disagreements"] == {"top": {"top: sim delivered / mujoco slipped": 1},
                                  "wall": {"wall: sim slide_failed / mujoco delivered": 1}}


@pytest.mark.slow
def test_demo_in_the_mujoco_cell_runs_the_order_and_draws_each_attempt(tmp_path):
    from service.cli.demo import run_demo

    doc, _ = _scene("exp2-uncertainty")
    lines: list[str] = []
    summary = run_demo(doc, data_dir=str(tmp_path), cell="mujoco", log=lines.append, frames=str(tmp_path / "frames"))
    settled = summary["delivered"] + summary["failed"] + summary["damaged"]
    assert [d["type"] for d in settled] == ["apple"]
    attempts = sum(1 for line in lines if line.lstrip().startswith("attempt on"))
    assert attempts >= 1
    assert len(list((tmp_path / "frames").glob("attempt-*.png"))) == attempts


def test_the_ray_cast_camera_sees_what_the_rule_based_camera_sees_staged_errors_included():
    import numpy as np

    from hardware_adapters.sim.camera import SimCamera
    from service.simulation import sim_world_from_scene

    _, scene = _scene("exp2-uncertainty")  # the apple is seen 3 cm off, with a low vision score
    world = sim_world_from_scene(scene)
    arm = MujocoArm(world)
    mj = MujocoCamera(world, arm=arm, width=160, height=120, noise=False)
    rb = SimCamera(world, width=160, height=120, noise=False)
    a, b = mj.render_truth(), rb.render_truth()
    both = np.isfinite(a.depth) & np.isfinite(b.depth)
    assert np.median(np.abs(a.depth[both] - b.depth[both])) < 1e-3
    assert np.mean(a.labels == b.labels) > 0.99
    apple = a.labels == 0
    u = np.nonzero(apple)[1].mean()  # image x (right) is the bin's +x: the apple is drawn displaced
    assert u > 80 + 2
    assert mj.capture().hints == rb.capture().hints


@pytest.mark.slow
def test_crosscheck_runs_the_bins_of_the_suite_it_is_given():
    # one grocery bin of 3 objects and a 1-item order: every attempt is on a fruit or a
    # vegetable, and each pair names the object, the stiffness and both judges' details
    from service.execution.crosscheck import crosscheck
    from service.execution.suites import GROCERY_TYPES

    x = crosscheck([3], suite="groceries", n_objects=3, order_size=1)
    assert x.pairs
    for p in x.pairs:
        assert p.object_id.rsplit("-", 1)[0] in GROCERY_TYPES
        assert 0.0 <= p.stiffness <= 1.0
        assert p.sim_detail and p.mujoco_detail
    with pytest.raises(ValidationError, match="suite"):
        crosscheck([0], suite="shelf")


@pytest.mark.slow
def test_crosscheck_writes_the_strip_of_the_first_disagreements(tmp_path):
    # exp3 seed 2 holds attempts the two judges disagree on (the crosscheck's own figures)
    from service.execution.crosscheck import crosscheck

    x = crosscheck([2], frames=tmp_path, max_frames=1)
    split = [p for p in x.pairs if (p.sim == "delivered") != (p.mujoco == "delivered")]
    assert split
    written = sorted(f.name for f in tmp_path.glob("*.png"))
    assert written == [split[0].strip]
    assert split[0].object_id in written[0] and f"mujoco-{split[0].mujoco}" in written[0]
    assert (tmp_path / written[0]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert all(not p.strip for p in x.pairs if p is not split[0])
