"""The transfer to the delivery bin keeps the hand's approach pointing down.

A straight joint-space line from a lifted grasp to the delivery pose can turn the hand
over on the way (the LWR's IK takes another branch at the delivery pose) and drop what
it holds; the pick sequence's transfer keeps the approach within the grasp's own tilt
of straight down. Run on the rule-based cell's arm (its IK, collision check and
planner) with a hand that detects a grasp after every close.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hardware_adapters.hand import GraspState, HandGeometry, HandReport
from hardware_adapters.sim.arm import SimArm
from service.domain.scene import load_scene
from service.execution.pick import PickCommand, PickSequence
from service.planning.poses import DOWN, planar_axis, tcp_pose, tilted
from service.simulation import sim_world_from_scene
from tests.doubles import load_scenario


class HoldingHand:
    """A hand that holds whatever it closes on."""

    geometry = HandGeometry()
    stiffness_range = (0.0, 1.0)
    stiffness = 0.5

    def __init__(self) -> None:
        self._closed = False

    def set_stiffness(self, value: float) -> None: ...

    def preshape(self, rotation: float, opening_deg: float, grasp_type="top") -> None: ...

    def close_fingers(self) -> GraspState:
        self._closed = True
        return GraspState(True, True, (0.5, 0.3, 0.3), 0.01, 0.07, 0.5, 0.0)

    def open_fingers(self) -> None:
        self._closed = False

    def grasp_detected(self) -> bool:
        return self._closed

    def report(self) -> HandReport:
        return HandReport()


def _tilt_deg(T_bin_tcp: np.ndarray) -> float:
    return math.degrees(math.acos(float(np.clip(-T_bin_tcp[2, 2], -1.0, 1.0))))


@pytest.mark.parametrize("x,y,tilt,toward,yaw", [
    (0.112, 0.012, 11.1, -122.2, 169.2),  # a straight joint move turns this hand over (171 deg)
    (-0.10, -0.05, 20.0, 180.0, 30.0),
])
def test_the_transfer_keeps_the_approach_within_the_grasps_tilt_of_down(catalog, x, y, tilt, toward, yaw):
    doc = load_scenario("exp1-wall")
    doc["objects"] = []
    scene = load_scene(doc, catalog)
    arm = SimArm(sim_world_from_scene(scene), seed=0)
    a = tilted(DOWN, planar_axis(math.radians(toward)), math.radians(tilt))
    p = np.array([x, y, 0.04])
    cmd = PickCommand("a", "top", tcp_pose(p, a, planar_axis(math.radians(yaw))).matrix(),
                      tcp_pose(p - 0.10 * a, a, planar_axis(math.radians(yaw))).matrix())
    results = []
    move = arm.move

    def recorded(path, impedance):
        r = move(path, impedance)
        results.append(r)
        return r

    arm.move = recorded  # type: ignore[method-assign]
    pick = PickSequence(arm, HoldingHand(), scene.T_robot_bin, wall_height=scene.inner_size[2])
    out = pick.run(cmd)
    assert out.reason == "delivered"
    phases = [p for p, _ in pick.log.phases if p not in ("open", "stiffness", "preshape", "close", "release", "home")]
    transfer = results[phases.index("transfer")]
    T_bin_robot = np.linalg.inv(scene.T_robot_bin)
    tilts = [_tilt_deg(T_bin_robot @ arm.kin.fk(q)) for q in transfer.q]
    assert max(tilts) <= tilt + 1.0
    np.testing.assert_allclose(arm.kin.fk(transfer.q[-1])[:3, 3], pick.T_robot_delivery[:3, 3], atol=1e-3)
