"""The rigid palm in the planner's checks, and hand orientations that a slide holds.

The palm box (:func:`service.planning.poses.palm_corners`) must keep
``PlannerConfig.palm_clearance`` from every bin wall at a top grasp's grasp and
pregrasp poses and at every pose of a wall or edge grasp's slide (the contact on the
object's top included); a slide keeps one hand orientation from the contact to its
end. Geometry only: the capability map reaches everywhere unless the real one is named.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from service.domain.hand import DEFAULT_HAND
from service.domain.scene import load_scene
from service.planning.config import DEFAULT_CONFIG
from service.planning.poses import DOWN, palm_corners, tcp_pose, wall_clearance
from service.planning.world_model import build_world_model
from spatial.transforms import Pose6D
from tests.doubles import UniformMap, load_scenario, scene_doc

WALL = {"id": "wall-ec", "kind": "wall", "side": "+y"}
CLEAR = DEFAULT_CONFIG.palm_clearance


def palm_to_walls(scene, T: np.ndarray) -> float:
    """Least distance (m) of the palm at TCP pose ``T`` (bin frame) to any wall of ``scene``."""
    C = palm_corners(T, DEFAULT_HAND)
    return min(float(wall_clearance(C, w.point, w.inward, scene.inner_size[2])) for w in scene.walls)


def test_wall_clearance_is_the_distance_in_the_walls_cross_section():
    point, inward, top = np.array([0.0, 0.2]), np.array([0.0, -1.0]), 0.18
    # a hand pointing down 10 cm from the wall face, palm 8 cm above the fingertips
    T = tcp_pose(np.array([0.0, 0.1, 0.05]), DOWN, np.array([0.0, 1.0, 0.0])).matrix()
    assert float(wall_clearance(palm_corners(T, DEFAULT_HAND), point, inward, top)) == pytest.approx(0.1 - 0.045)
    # 3 cm in from the face and 4 cm above the top: the distance to the top's inner corner
    T[:3, 3] = (0.0, 0.2 - 0.045 - 0.03, 0.18 + 0.04 - 0.08)
    assert float(wall_clearance(palm_corners(T, DEFAULT_HAND), point, inward, top)) == pytest.approx(0.05)
    # a palm that hangs over the wall top, low enough to rest on it, touches it
    T[:3, 3] = (0.0, 0.18, 0.10)
    assert float(wall_clearance(palm_corners(T, DEFAULT_HAND), point, inward, top)) == 0.0


@pytest.mark.parametrize("gap", [0.043, 0.045, 0.05])
def test_a_top_grasp_beside_a_wall_tilts_so_that_its_palm_clears_the_wall(catalog, gap):
    # an apple whose centre lies ``gap`` from the +y wall: its fingertips fit beside the
    # wall at some yaw, but a hand pointing straight down would bring the palm (3.5 to
    # 4.5 cm half extent) within 1 cm of the wall
    doc = scene_doc([("l", "apple", 0.0, 0.2 - gap, 0.0)], [WALL])
    scene = load_scene(doc, catalog)
    wm = build_world_model(scene, UniformMap(), DEFAULT_HAND, DEFAULT_CONFIG)
    g = next(g for g in wm.grasps if g.grasp_type == "top")
    assert g.finger_feasible
    yaw = g.finger_rotation
    for pose in (g.grasp_pose, g.pregrasp_pose):
        T = pose.matrix()
        T[:3, :3] = T[:3, :3] @ np.array([[math.cos(-yaw), -math.sin(-yaw), 0], [math.sin(-yaw), math.cos(-yaw), 0], [0, 0, 1]])
        assert palm_to_walls(scene, T) >= CLEAR - 1e-6
    # the approach leans toward the wall (the palm away from it), within the top grasps' tilt
    a = g.grasp_pose.matrix()[:3, 2]
    assert a[1] > 0.0 and math.acos(-a[2]) <= DEFAULT_CONFIG.top_max_tilt + 1e-6


def test_the_wall_slide_presses_with_the_palm_off_the_wall_top(planner, catalog):
    # exp1-wall: the cucumber lies 1 cm from the +y wall; its slide ends against it
    scene = load_scene(load_scenario("exp1-wall"), catalog)
    plan = planner.plan(scene)
    e = next(e for e in plan["ranked"] if e["object_id"] == "cucumber-1" and e["grasp_type"] == "wall")
    path = [Pose6D(**p).matrix() for p in e["path"]]
    contact = path[0].copy()
    contact[:2, 3] = (e["object"]["x"], e["object"]["y"])  # the pick sequence presses here first
    for T in [contact, *path]:
        assert palm_to_walls(scene, T) >= CLEAR - 1e-6


def _slide_entry(planner, catalog, scenario, grasp_type, drop=()):
    doc = load_scenario(scenario)
    doc["objects"] = [o for o in doc["objects"] if o["id"] not in drop]
    plan = planner.plan(load_scene(doc, catalog))
    return next(e for e in plan["ranked"] if e["grasp_type"] == grasp_type and e["path"])


@pytest.mark.parametrize("scenario,kind,drop", [("exp1-edge", "edge", ("banana-1",)), ("exp1-wall", "wall", ())])
def test_a_slide_keeps_one_hand_orientation_within_a_degree(planner, catalog, scenario, kind, drop):
    e = _slide_entry(planner, catalog, scenario, kind, drop)
    Rs = [Pose6D(**p).matrix()[:3, :3] for p in e["path"]]
    for R in Rs[1:]:
        turn = math.degrees(math.acos(np.clip((np.trace(Rs[0].T @ R) - 1.0) / 2.0, -1.0, 1.0)))
        assert turn <= 1.0


def test_the_palm_checks_bound_gives_the_verdict_of_the_exact_distance(catalog):
    # poses all over the bin and above its walls, tilted up to 40 deg and turned freely:
    # the check that skips far poses by a lower bound must agree with the exact distance
    from service.planning.feasibility import PalmCheck
    from service.planning.poses import tilted

    scene = load_scene(scene_doc([("a", "apple", 0.0, 0.0, 0.0)], [WALL]), catalog)
    palm = PalmCheck(tuple(scene.walls), float(scene.inner_size[2]), DEFAULT_HAND, CLEAR)
    rng = np.random.default_rng(7)
    n = 4000
    pos = np.column_stack([rng.uniform(-0.36, 0.36, n), rng.uniform(-0.26, 0.26, n), rng.uniform(0.0, 0.35, n)])
    T = np.repeat(np.eye(4)[None], n, axis=0)
    for k in range(n):
        toward = np.array([*rng.normal(size=2), 0.0])
        a = tilted(DOWN, toward / np.linalg.norm(toward), float(rng.uniform(0.0, math.radians(40.0))))
        T[k] = tcp_pose(pos[k], a, np.array([math.cos(rng.uniform(0, 6.3)), math.sin(rng.uniform(0, 6.3)), 0.0])).matrix()
    exact = palm.distance(T) >= CLEAR
    assert 0.2 < exact.mean() < 0.9  # both verdicts occur often
    assert np.array_equal(palm.clears(T), exact)
    assert np.array_equal(palm.clears(T.reshape(40, 100, 4, 4)), exact.reshape(40, 100))
