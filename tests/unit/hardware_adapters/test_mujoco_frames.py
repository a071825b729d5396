"""The close-up row of the MuJoCo cell's strips: the objects around the hand, seen
straight down without the hand, and where the fingertips are."""

from __future__ import annotations

import numpy as np

from hardware_adapters.mujoco.frames import FrameRecorder
from hardware_adapters.mujoco.physics import MujocoPhysics
from hardware_adapters.sim.world import SimBody, SimWorld

T_RB = np.eye(4)
T_RB[0, 3] = 0.6
DOWN = np.diag([1.0, -1.0, -1.0])


def _physics(x: float) -> MujocoPhysics:
    w = SimWorld(inner_size=(0.6, 0.4, 0.18), wall_thickness=0.02, T_robot_bin=T_RB.copy())
    w.bodies["apple-1"] = SimBody("apple-1", "apple", "sphere", (0.075, 0.075, 0.072), 0.18, 20.0, 0.5,
                                  x, 0.0, 0.036, 0.0, (200, 30, 30))
    return MujocoPhysics(w, friction={"apple": 0.6})


def test_the_close_up_centres_the_object_under_the_hand_between_thumb_and_fingers():
    ph = _physics(0.1)
    rec = FrameRecorder(ph)
    T = np.eye(4)
    T[:3, :3] = DOWN
    T[:3, 3] = (0.1, 0.0, 0.06)  # the fingertips 6 cm up, beside the apple, the thumb toward -x
    ph.place_hand(T)
    ph.run(0.05)
    depth, tips, touching = rec.closeup()
    h, w = depth.shape
    assert (w, h) == rec.closeup_px
    # the hand is left out: the apple's top (0.072 m high) is the nearest surface, at the centre
    centre = depth[h // 2 - 2:h // 2 + 2, w // 2 - 2:w // 2 + 2]
    assert np.allclose(centre, 0.6 - 0.072, atol=0.004)
    # the thumb and the two fingers lie on opposite sides of the image centre, the two
    # fingers side by side, none touching anything
    c = np.array([0.5 * (w - 1), 0.5 * (h - 1)])
    thumb, f1, f2 = tips - c
    assert np.dot(thumb, f1) < 0 and np.dot(thumb, f2) < 0
    assert np.linalg.norm(f1 - f2) > 5.0
    assert not touching.any()
    # the hand outside the bin: the close-up stays where the hand last was inside it
    T[:3, 3] = (0.6, 0.6, 0.35)
    ph.place_hand(T)
    again, _, _ = rec.closeup()
    np.testing.assert_allclose(np.nan_to_num(again), np.nan_to_num(depth), atol=0.002)
