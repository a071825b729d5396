"""The MJCF model of a cell, built from its TRUE world (:class:`~hardware_adapters.sim.world.SimWorld`).

World frame of the model = the bin frame (origin at the centre of the inner floor,
z up). Contents:

- the bin: a floor box and four walls from ``inner_size`` and ``wall_thickness``;
- the tables standing in the bin (boxes; their sides are the edges);
- a delivery floor under the delivery pose beside the cell (robot frame
  ``T_robot_delivery``), where released objects land;
- every object as a primitive of its catalog shape with its catalog mass and
  friction and a rolling resistance: ``sphere`` a sphere (diameter the mean of the dimensions), ``ellipsoid``
  an ellipsoid, ``cylinder`` a capsule along its x, ``box`` a box; each on a free joint;
- the hand (:mod:`hardware_adapters.mujoco.hand_model`) on an actuated floating base.

Grasping is by contact only: the model has no equality constraint at all (no weld,
connect or joint coupling), and objects are moved only by contact forces.

Contact filtering: static geoms and objects have ``contype = conaffinity = 1``; hand
geoms ``contype = 2, conaffinity = 1``, so the hand touches the world and the objects
but not itself. Objects have geom priority 1, so their catalog friction is the one
used in their contacts with the hand and the bin, except between the hand and a
box-shaped object (paper, cardboard): there an explicit contact pair gives the rubber
pads' friction (``HandPhysics.pad_friction``). Geom groups: 0 objects, 1 static,
3 hand (the camera's rays see groups 0-2 only).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from hardware_adapters.mujoco.hand_model import FINGERS, hand_xml
from hardware_adapters.mujoco.params import DEFAULT_FRICTION, DEFAULT_PHYSICS, PhysicsParams
from hardware_adapters.sim.world import SimWorld
from spatial.hand import HandGeometry

#: Prefix of the MuJoCo body and geom name of each object.
OBJECT_PREFIX = "obj:"


@dataclass(frozen=True)
class DeliveryArea:
    """Where released objects land: centre (x, y) in the bin frame and half sizes, m."""

    x: float
    y: float
    half: tuple[float, float] = (0.25, 0.2)


def _f(v: float) -> str:
    return f"{float(v):.6g}"


def _vec(*vs: float) -> str:
    return " ".join(_f(v) for v in vs)


def _yaw_quat(yaw: float) -> str:
    return _vec(math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw))


def object_geom(shape: str, dims: tuple[float, float, float]) -> tuple[str, str]:
    """``(type, size or fromto attribute)`` of the primitive of a catalog shape with ``dims`` (x, y, z), m."""
    dx, dy, dz = (float(v) for v in dims)
    if shape == "sphere":
        return "sphere", f'size="{_f((dx + dy + dz) / 6.0)}"'
    if shape == "ellipsoid":
        return "ellipsoid", f'size="{_vec(dx / 2, dy / 2, dz / 2)}"'
    if shape == "cylinder":
        r = 0.5 * min(dy, dz)
        h = max(0.5 * dx - r, 1e-4)
        return "capsule", f'fromto="{_vec(-h, 0, 0, h, 0, 0)}" size="{_f(r)}"'
    if shape == "box":
        return "box", f'size="{_vec(dx / 2, dy / 2, dz / 2)}"'
    raise ValueError(f"unknown shape {shape!r}")


def build_mjcf(
    world: SimWorld,
    *,
    friction: Mapping[str, float] | None = None,
    geometry: HandGeometry | None = None,
    params: PhysicsParams = DEFAULT_PHYSICS,
    delivery: DeliveryArea | None = None,
) -> str:
    """The MJCF text of ``world`` (see the module docstring).

    Args:
        world: the true world; its bodies' current poses are the initial state.
        friction: Coulomb friction per object TYPE (catalog ``friction``);
            :data:`~hardware_adapters.mujoco.params.DEFAULT_FRICTION` for others.
        geometry: the hand's shape.
        params: physical parameters.
        delivery: the delivery floor (default: under the robot-frame point
            (0.05, 0.55), the pick sequence's default delivery pose).
    """
    friction = dict(friction or {})
    g = geometry if geometry is not None else HandGeometry()
    lx, ly, h = (float(v) for v in world.inner_size)
    t = float(world.wall_thickness)
    if delivery is None:
        p = np.linalg.inv(np.asarray(world.T_robot_bin, float)) @ np.array([0.05, 0.55, 0.0, 1.0])
        delivery = DeliveryArea(float(p[0]), float(p[1]))
    bf = _f(params.bin_friction)
    static = [
        f'<geom name="bin_floor" type="box" pos="0 0 {_f(-t / 2)}" size="{_vec(lx / 2 + t, ly / 2 + t, t / 2)}"/>',
        f'<geom name="wall:+x" type="box" pos="{_vec(lx / 2 + t / 2, 0, h / 2)}" size="{_vec(t / 2, ly / 2 + t, h / 2)}"/>',
        f'<geom name="wall:-x" type="box" pos="{_vec(-lx / 2 - t / 2, 0, h / 2)}" size="{_vec(t / 2, ly / 2 + t, h / 2)}"/>',
        f'<geom name="wall:+y" type="box" pos="{_vec(0, ly / 2 + t / 2, h / 2)}" size="{_vec(lx / 2, t / 2, h / 2)}"/>',
        f'<geom name="wall:-y" type="box" pos="{_vec(0, -ly / 2 - t / 2, h / 2)}" size="{_vec(lx / 2, t / 2, h / 2)}"/>',
        f'<geom name="delivery_floor" type="box" pos="{_vec(delivery.x, delivery.y, -0.01)}" '
        f'size="{_vec(delivery.half[0], delivery.half[1], 0.01)}"/>',
    ]
    for tb in world.tables:
        sx, sy, sz = (float(v) for v in tb.size)
        static.append(
            f'<geom name="table:{tb.id}" type="box" pos="{_vec(tb.x, tb.y, sz / 2)}" quat="{_yaw_quat(tb.yaw)}" '
            f'size="{_vec(sx / 2, sy / 2, sz / 2)}"/>'
        )
    objects = []
    for b in world.bodies.values():
        kind, size = object_geom(b.shape, b.dimensions)
        mu = float(friction.get(b.type, DEFAULT_FRICTION))
        rgba = _vec(*(c / 255.0 for c in b.colour), 1.0)
        roll = params.rolling_resistance * 0.5 * min(b.dimensions)  # MuJoCo's rolling friction is a length
        objects.append(
            f'<body name="{OBJECT_PREFIX}{b.id}" pos="{_vec(b.x, b.y, b.z)}" quat="{_yaw_quat(b.yaw)}">'
            f'<freejoint name="{OBJECT_PREFIX}{b.id}"/>'
            f'<geom name="{OBJECT_PREFIX}{b.id}" type="{kind}" {size} mass="{_f(b.mass)}" '
            f'friction="{_vec(mu, 0.005, roll)}" priority="1" condim="6" group="0" rgba="{rgba}"/>'
            f'</body>'
        )
    hand_body, hand_actuators = hand_xml(g, params)
    pads = _pad_pairs(world, params)
    return f"""<mujoco model="graspstrat-cell">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{_f(params.timestep)}" gravity="0 0 {_f(-params.gravity)}" integrator="implicitfast"
          cone="elliptic" impratio="10" noslip_iterations="{params.noslip_iterations}"
          sleep_tolerance="{_f(params.sleep_tolerance)}">
    <flag sleep="{'enable' if params.sleep else 'disable'}"/>
  </option>
  <default>
    <geom contype="1" conaffinity="1" friction="{bf} 0.005 0.0001" group="1" solref="{_f(params.contact_timeconst)} 1"/>
  </default>
  <worldbody>
    {chr(10).join('    ' + s for s in static).strip()}
    {chr(10).join('    ' + s for s in objects).strip()}
    {hand_body}
  </worldbody>
  <contact>
    {pads}
  </contact>
  <actuator>
    {hand_actuators}
  </actuator>
</mujoco>
"""


#: hand geoms (:func:`~hardware_adapters.mujoco.hand_model.hand_xml`)
HAND_GEOMS: tuple[str, ...] = ("palm", "wrist") + tuple(f"{f}:{link}" for f in FINGERS for link in ("meta", "prox", "dist"))


def _pad_pairs(world: SimWorld, params: PhysicsParams) -> str:
    """Explicit contact pairs of the rubber pads with every box-shaped object (paper and
    cardboard goods), friction ``HandPhysics.pad_friction`` (rubber on paper): the
    catalog friction of those is paper on paper (ISO 15359), what they slide on, not
    what the pads grip them with. Other objects meet the pads with their catalog
    friction (fruit skin on the pads)."""
    hp = params.hand
    out = []
    for b in world.bodies.values():
        if b.shape != "box":
            continue
        roll = params.rolling_resistance * 0.5 * min(b.dimensions)
        fr = _vec(hp.pad_friction, hp.pad_friction, 0.005, roll, roll)
        for hg in HAND_GEOMS:
            out.append(f'<pair geom1="{hg}" geom2="{OBJECT_PREFIX}{b.id}" condim="6" friction="{fr}" '
                       f'solref="{_f(params.contact_timeconst)} 1"/>')
    return "".join(out)


def equality_count(model) -> int:
    """Number of equality constraints of a compiled model (0 in every cell model)."""
    return int(model.neq)
