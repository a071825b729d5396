"""The hand interface: a variable-stiffness, adaptive three-finger hand (CLASH-like).

Hand frame (the TCP): origin between the fingertips in the pregrasp configuration,
z along the approach direction (into the object), x from the thumb toward the two
opposing fingers, y = z × x. Lengths in metres, angles in radians unless the name
says ``_deg``, torques in Nm.

Stiffness is the hand's passive finger stiffness setting, normalised to
``stiffness_range`` (default 0..1). The adaptive close moves the metacarpal joints
until contact and then the distal joints around the object; it stops at contact and
never squeezes beyond what the passive stiffness gives. The grasp observers (finger
torques, palm proximity sensor) tell whether something is held.

Naming: ``close_fingers`` / ``open_fingers`` move the fingers; ``close`` releases the
adapter, as for every adapter.

Errors (:mod:`hardware_adapters.errors`)::

    HandError
    ├── HandCommandError    a malformed command (stiffness out of range, NaN)
    └── HandTimeout         the hand did not finish a command in time
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

import numpy as np

from hardware_adapters.errors import HandError

PreshapeKind = Literal["top", "wall", "edge"]


class HandCommandError(HandError, ValueError):
    """A command the hand cannot interpret (the message names the field)."""


@dataclass(frozen=True)
class HandGeometry:
    """Geometry of the three-finger hand, m.

    The defaults equal the planner's hand description (``service.domain.hand``) for
    the CLASH hand; a configuration can change both together.

    Attributes:
        finger_width: width of each finger.
        thumb_to_fingers: thumb to opposing fingers in the pregrasp configuration.
        finger_spacing: between the two opposing fingers.
        max_aperture: largest object extent the hand can enclose.
        metacarpal_length: metacarpal joint to fingertip; opening the metacarpal
            joints by ``a`` moves each fingertip outward by ``metacarpal_length * sin(a)``.
        palm_height: fingertip plane to the palm (its proximity sensor), along -z.
        palm_half_extent: (x, y) half sizes of the rigid palm, m.
        flange_offset: TCP to the arm flange, along -z.
    """

    finger_width: float = 0.022
    thumb_to_fingers: float = 0.13
    finger_spacing: float = 0.06
    max_aperture: float = 0.13
    metacarpal_length: float = 0.09
    palm_height: float = 0.08
    palm_half_extent: tuple[float, float] = (0.045, 0.035)
    flange_offset: float = 0.16

    def __post_init__(self) -> None:
        for name in ("finger_width", "thumb_to_fingers", "finger_spacing", "max_aperture",
                     "metacarpal_length", "palm_height", "flange_offset"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise HandCommandError(f"geometry.{name} must be a positive finite length, got {v!r}")
        if len(self.palm_half_extent) != 2 or not all(math.isfinite(v) and v > 0 for v in self.palm_half_extent):
            raise HandCommandError("geometry.palm_half_extent must be two positive lengths")

    def spread(self, opening_deg: float) -> float:
        """Outward fingertip displacement (m) for a metacarpal opening of ``opening_deg``."""
        return self.metacarpal_length * math.sin(math.radians(opening_deg))

    def fingertips(self, rotation: float = 0.0, opening_deg: float = 0.0) -> np.ndarray:
        """(3, 2) fingertip centres in the hand's xy plane: thumb, finger 1, finger 2.

        ``rotation`` turns the layout about the approach axis (rad).
        """
        hx = 0.5 * self.thumb_to_fingers + self.spread(opening_deg)
        hy = 0.5 * self.finger_spacing
        local = np.array([[-hx, 0.0], [hx, -hy], [hx, hy]])
        c, s = math.cos(rotation), math.sin(rotation)
        return local @ np.array([[c, s], [-s, c]])


@dataclass(frozen=True)
class GraspState:
    """State after an adaptive close (or the current state, from the observers).

    Attributes:
        contact: the fingers stopped at contact (they did not close on nothing).
        grasp_detected: the hand's observer verdict (torques and palm proximity).
        finger_torques: (3,) joint torques of thumb, finger 1, finger 2, Nm.
        palm_proximity: palm sensor distance to the nearest surface, m (its range
            maximum when nothing is in front).
        aperture: fingertip opening at the end of the close, m.
        stiffness: the stiffness setting used.
        duration_s: time the command took, s.
    """

    contact: bool
    grasp_detected: bool
    finger_torques: tuple[float, float, float]
    palm_proximity: float
    aperture: float
    stiffness: float
    duration_s: float


@runtime_checkable
class Hand(Protocol):
    """A variable-stiffness adaptive hand with grasp observers."""

    @property
    def geometry(self) -> HandGeometry: ...

    @property
    def stiffness_range(self) -> tuple[float, float]: ...

    @property
    def stiffness(self) -> float: ...

    def set_stiffness(self, value: float) -> None:
        """Set the passive finger stiffness (within ``stiffness_range``)."""
        ...

    def preshape(self, rotation: float, opening_deg: float, grasp_type: PreshapeKind = "top") -> None:
        """Take the pregrasp configuration for ``grasp_type``.

        ``opening_deg`` opens the metacarpal joints beyond the default pregrasp.
        ``rotation`` (rad) is the planned hand rotation about the approach axis: the
        CLASH hand cannot turn its fingers, so the arm realises it by turning the TCP;
        the hand records it with its state.
        """
        ...

    def close_fingers(self) -> GraspState:
        """Adaptive close: metacarpal joints until contact, then the distal joints."""
        ...

    def open_fingers(self) -> None: ...

    def grasp_detected(self) -> bool:
        """Observer: an object is held (finger torques and palm proximity agree)."""
        ...

    def finger_torques(self) -> np.ndarray:
        """(3,) current finger joint torques, Nm."""
        ...

    def palm_proximity(self) -> float:
        """Palm proximity sensor distance, m."""
        ...

    def close(self) -> None: ...

    def __enter__(self) -> "Hand": ...

    def __exit__(self, *exc: object) -> None: ...
