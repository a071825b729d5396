"""The MuJoCo cell: model, contact-only grasping, determinism, compliance, damage, adapters."""

from __future__ import annotations

import json
import time
from importlib import resources

import mujoco  # a test dependency (pyproject [test]): a missing install fails here, never skips
import numpy as np
import pytest

from hardware_adapters.arm import Arm, Impedance
from hardware_adapters.camera import Camera
from hardware_adapters.hand import Hand
from hardware_adapters.mujoco.arm import MujocoArm
from hardware_adapters.mujoco.camera import MujocoCamera
from hardware_adapters.mujoco.hand import MujocoHand
from hardware_adapters.mujoco.physics import MujocoPhysics
from hardware_adapters.sim.world import SimBody, SimWorld
from service.domain.catalog import load_default_catalog
from service.domain.scene import load_scene
from service.execution.pick import PickCommand, PickSequence
from service.simulation import sim_world_from_scene

T_RB = np.eye(4)
T_RB[0, 3] = 0.6
DOWN = np.diag([1.0, -1.0, -1.0])


def _lone(body: SimBody) -> SimWorld:
    w = SimWorld(inner_size=(0.6, 0.4, 0.18), wall_thickness=0.02, T_robot_bin=T_RB.copy())
    w.bodies[body.id] = body
    return w


def _apple(x=0.0, y=0.0, max_force=20.0) -> SimBody:
    return SimBody("apple-1", "apple", "sphere", (0.075, 0.075, 0.072), 0.18, max_force, 0.5, x, y, 0.036, 0.0, (200, 30, 35))


def _top(x: float, y: float, z: float, stiffness: float) -> PickCommand:
    G = np.eye(4)
    G[:3, :3] = DOWN
    G[:3, 3] = (x, y, z)
    P = G.copy()
    P[2, 3] += 0.15
    return PickCommand("apple-1", "top", G, P, stiffness=stiffness)


def _exp3_world() -> SimWorld:
    doc = json.loads(resources.files("service.data").joinpath("scenarios/exp3-seed0.json").read_text())
    return sim_world_from_scene(load_scene(doc, load_default_catalog()))


def test_model_of_a_12_object_scene_compiles_fast_and_has_no_equality_constraint():
    world = _exp3_world()
    assert len(world.bodies) == 12
    ph = MujocoPhysics(world)
    t0 = time.perf_counter()
    model = mujoco.MjModel.from_xml_string(ph.xml)
    compile_ms = (time.perf_counter() - t0) * 1e3
    assert model.neq == 0  # no weld, connect or coupling anywhere: grasping is by contact only
    assert compile_ms < 200  # target 50 ms alone; slack for a loaded CI machine
    # every object is a free body moved by physics, not a mocap/kinematic body
    assert model.nmocap == 0
    for oid in world.bodies:
        b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "obj:" + oid)
        assert model.jnt_type[model.body_jntadr[b]] == mujoco.mjtJoint.mjJNT_FREE
    # objects rest on the floor after the settle
    for oid, body in world.bodies.items():
        assert ph.object_position(oid)[2] == pytest.approx(body.z, abs=0.01)


def test_adapters_satisfy_the_protocols():
    world = _lone(_apple())
    arm = MujocoArm(world)
    hand = MujocoHand(world, arm=arm)
    cam = MujocoCamera(world, arm=arm, width=64, height=48)
    assert isinstance(arm, Arm) and isinstance(hand, Hand) and isinstance(cam, Camera)
    frame = cam.capture()
    assert frame.depth.shape == (48, 64) and frame.rgb.shape == (48, 64, 3) and frame.rgb.dtype == np.uint8
    truth = cam.render_truth()
    assert (truth.labels == 0).any()  # the apple is seen and segmented
    centre = truth.depth[24, 32]
    assert centre == pytest.approx(0.9 - 0.072, abs=0.01)  # camera 0.9 m above the floor, apple top


@pytest.mark.slow
def test_top_grasp_of_a_lone_apple_delivers_and_is_deterministic():
    outs = []
    for _ in range(2):
        world = _lone(_apple())
        arm = MujocoArm(world, friction={"apple": 0.6})
        hand = MujocoHand(world, arm=arm)
        out = PickSequence(arm, hand, T_RB, 0.18).run(_top(0.0, 0.0, 0.036, 0.5))
        outs.append((out.reason, out.duration_s, float(arm.physics.peak_force[0]), arm.tcp_pose().tobytes()))
        assert out.reason == "delivered", out.detail
        assert [b.id for b in world.delivered] == ["apple-1"]
    assert outs[0] == outs[1]


@pytest.mark.slow
def test_fragile_object_is_damaged_when_the_squeeze_exceeds_its_max_force():
    world = _lone(_apple(max_force=5.0))
    arm = MujocoArm(world, friction={"apple": 0.6})
    hand = MujocoHand(world, arm=arm)
    out = PickSequence(arm, hand, T_RB, 0.18).run(_top(0.0, 0.0, 0.036, 1.0))  # high stiffness: ~15 N
    assert out.reason == "damaged" and out.damaged
    assert world.delivered == [] and "apple-1" not in world.bodies


def test_a_finger_landing_on_a_wall_bends_and_does_not_pass_through():
    world = _lone(_apple(x=-0.25))
    arm = MujocoArm(world)
    hand = MujocoHand(world, arm=arm)
    hand.set_stiffness(0.0)
    hand.preshape(0.0, 0.0)
    ph = arm.physics
    # the two fingers (hand +x, 0.065 m from the TCP) turned toward +y, straight above the +y wall
    # (inner face y = 0.20, outer 0.22, top 0.18)
    G = np.eye(4)
    G[:3, :3] = [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]
    G[:3, 3] = (0.0, 0.20 - 0.065 + 0.008, 0.25)
    arm.move([T_RB @ G], Impedance.joint())
    G2 = G.copy()
    G2[2, 3] = 0.14  # 4 cm below the rim: the impedance presses the fingertips onto the wall
    r = arm.move([T_RB @ G2], Impedance.cartesian())
    assert r.stopped  # a guarded stop: the hand cannot go where the wall is
    ph.set_hand_target(G2)  # keep pressing (force-limited)
    ph.run(1.0)
    tip = ph.data.site_xpos[mujoco.mj_name2id(ph.model, mujoco.mjtObj.mjOBJ_SITE, "finger1:tip")]
    bend = np.abs(ph.finger_angles()[1, 1:]).max()
    assert bend > 0.15  # the finger bends at its compliant joints
    assert ph.hand_pose()[2, 3] > 0.17  # the hand yields above the rim
    assert not (0.205 < tip[1] < 0.215 and tip[2] < 0.175)  # and is not inside the wall
