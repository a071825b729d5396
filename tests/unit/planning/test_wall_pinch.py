"""Where a planned wall grasp puts the rigid palm: clear of every bin wall at the
pinch, its pregrasp and every slide pose, against the +y wall of exp1-wall with the
shipped capability map and against other walls listed as constraints."""

from __future__ import annotations

import math

import numpy as np
import pytest

from service.domain.hand import DEFAULT_HAND
from service.domain.scene import load_scene
from service.planning.config import DEFAULT_CONFIG
from service.planning.feasibility import PalmCheck
from service.planning.neighbours import Obstacles
from service.planning.world_model import build_world_model
from tests.doubles import UniformMap, load_scenario, scene_doc


def walls(*sides):
    return [{"id": "wall-ec" + s.replace("+", "p").replace("-", "m"), "kind": "wall", "side": s} for s in sides]


def _palm_distances(scene, g):
    palm = PalmCheck.of(Obstacles(scene, margin=DEFAULT_CONFIG.obstacle_margin), DEFAULT_HAND, DEFAULT_CONFIG)
    poses = [g.grasp_pose, g.pregrasp_pose, *(p.pose for p in g.path)]
    return palm.distance(np.array([p.matrix() for p in poses]))


def test_the_planned_wall_grasp_keeps_the_palm_clear_of_every_wall(catalog, planner):
    # exp1-wall with the shipped capability map: the cucumber 1 cm from the +y wall
    scene = load_scene(load_scenario("exp1-wall"), catalog)
    wm = build_world_model(scene, planner.capability_for(scene), DEFAULT_HAND, DEFAULT_CONFIG)
    g = next(g for g in wm.grasps if g.id == "cucumber-1:wall:wall-ec")
    assert _palm_distances(scene, g).min() >= DEFAULT_CONFIG.palm_clearance


@pytest.mark.parametrize("side,pose", [("+y", (0.0, 0.1, 0.0)), ("-x", (-0.2, 0.0, 0.5 * math.pi)),
                                       ("+x", (0.2, 0.0, 0.5 * math.pi))])
def test_wall_grasps_against_other_walls_keep_the_palm_clear(catalog, side, pose):
    scene = load_scene(scene_doc([("c", "cucumber", *pose)], walls(side)), catalog)
    wm = build_world_model(scene, UniformMap(), DEFAULT_HAND, DEFAULT_CONFIG)
    g = next(g for g in wm.grasps if g.grasp_type == "wall")
    assert g.constraint_id == walls(side)[0]["id"]
    assert _palm_distances(scene, g).min() >= DEFAULT_CONFIG.palm_clearance
