"""Top grasps of a mango packed among mangoes in the MuJoCo cell (paper Experiment II-2).

The fingertip placements are the planner's (:func:`service.planning.placement.search_placement`
on the scene); the physics judges them from the true world: across the minor axis the
fingertips come down on the neighbours' tops and the guarded descent stops; turned so
that they go down into the gaps beyond the mango's rounded ends, the hand cages the
mango and delivers it.
"""

from __future__ import annotations

import json
import math
from importlib import resources

import numpy as np
import pytest

from hardware_adapters.mujoco.arm import MujocoArm
from hardware_adapters.mujoco.hand import MujocoHand
from service.domain.catalog import load_default_catalog
from service.domain.hand import DEFAULT_HAND
from service.domain.scene import load_scene
from service.execution.pick import PickCommand, PickSequence
from service.planning.config import PlannerConfig
from service.planning.fingers import ELONGATED_LIMIT_DEG
from service.planning.fingers.search import limit_for
from service.planning.neighbours import Obstacles
from service.planning.placement import search_placement
from service.simulation import sim_world_from_scene

pytestmark = pytest.mark.slow  # two picks in the physics: several seconds of CPU


def _scene():
    doc = json.loads(resources.files("service.data").joinpath("scenarios/exp2-clutter.json").read_text())
    return load_scene(doc, load_default_catalog())


def _command(o, yaw: float, stiffness: float) -> PickCommand:
    """A top grasp with the TCP at the mango's centre, the hand's x axis at ``yaw`` (bin frame), pointing down."""
    c, s = math.cos(yaw), math.sin(yaw)
    G = np.eye(4)
    G[:3, :3] = [[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]]
    G[:3, 3] = (o.x, o.y, o.z)
    P = G.copy()
    P[2, 3] += 0.10
    return PickCommand(o.id, "top", G, P, stiffness=stiffness)


def _pick(scene, cmd: PickCommand):
    world = sim_world_from_scene(scene)
    arm = MujocoArm(world, friction={o.type: o.entry.mu for o in scene.objects})
    hand = MujocoHand(world, arm=arm)
    out = PickSequence(arm, hand, np.asarray(world.T_robot_bin, float), float(world.inner_size[2])).run(cmd)
    return out, world


def test_packed_mango_is_delivered_when_the_fingers_go_down_beyond_its_ends():
    scene = _scene()
    o = scene.object("mango-9")  # middle row, neighbours on every side
    axis = o.yaw + 0.5 * math.pi
    obstacles = Obstacles(scene)
    medium = DEFAULT_HAND.stiffness_values["medium"]
    narrow = search_placement(o, obstacles, DEFAULT_HAND, base_yaw=axis, centre=(o.x, o.y), limit_deg=ELONGATED_LIMIT_DEG)
    out, world = _pick(scene, _command(o, narrow.yaw, medium))
    assert out.reason == "finger_blocked", out.detail
    assert world.delivered == []

    free = search_placement(
        o, obstacles, DEFAULT_HAND, base_yaw=axis, centre=(o.x, o.y),
        limit_deg=limit_for(PlannerConfig().fingers, o.entry.shape, o.entry.dimensions, DEFAULT_HAND.max_aperture),
    )
    out, world = _pick(scene, _command(o, free.yaw, medium))
    assert out.reason == "delivered", out.detail
    assert [b.id for b in world.delivered] == ["mango-9"]
    assert len(world.bodies) == len(scene.objects) - 1  # nothing else left the bin or was damaged
