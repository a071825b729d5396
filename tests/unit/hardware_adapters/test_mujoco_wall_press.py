"""The MuJoCo cell follows a planned wall slide: the press on the object's top and the
slide reach their targets (the palm clears the wall top)."""

from __future__ import annotations

import numpy as np
import pytest

from service.domain.scene import load_scene
from service.execution.cell import build_mujoco_cell
from tests.doubles import load_scenario

pytestmark = pytest.mark.slow  # a planned slide in the physics


def test_the_planned_wall_slide_presses_where_it_is_sent(planner, catalog):
    # exp1-wall: the cucumber lies 1 cm from the +y wall, its centre 3 cm from the wall face
    scene = load_scene(load_scenario("exp1-wall"), catalog)
    entry = next(e for e in planner.plan(scene)["ranked"] if e["object_id"] == "cucumber-1" and e["grasp_type"] == "wall")
    cell = build_mujoco_cell(scene, seed=0)
    moves = []
    move = cell.arm.move

    def recorded(path, impedance):
        r = move(path, impedance)
        target = None if hasattr(path, "waypoints") else np.asarray(list(path)[-1], float)  # a JointPath: home
        moves.append((r, target, cell.arm.tcp_pose()))
        return r

    cell.arm.move = recorded  # type: ignore[method-assign]
    cell.execute(entry, 0.2)
    cell.close()
    # a wall grasp's motions: above the contact, the contact, the slide, ...
    (contact, target, measured), (slide, _, _) = moves[1], moves[2]
    assert not contact.stopped and not slide.stopped
    # the hand pressed the object's top where it was sent: the palm did not land on the wall top
    np.testing.assert_allclose(measured[:3, 3], target[:3, 3], atol=0.01)
