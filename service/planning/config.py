"""Planner parameters, with the values used throughout as defaults."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from service.planning.fingers.config import FingerPlannerConfig


@dataclass(frozen=True)
class StiffnessThresholds:
    """Category boundaries of the stiffness decision tree (paper Section II-C).

    uncertainty from the vision score v: low if v >= vision_low_uncertainty,
    high if v < vision_high_uncertainty, medium between; where perception measured
    the position's sigma s, also medium if s >= sigma_medium_uncertainty and high if
    s >= sigma_high_uncertainty (the larger of the two levels counts). 5 mm is the
    position error perception is held to, 15 mm more than a finger's clearance.
    fragility f (catalog, 0..1): low if f < fragility_medium, high if f >= fragility_high.
    clutter from r = neighbourhood MPV / HIR length: low if r < clutter_medium,
    high if r >= clutter_high.
    """

    vision_low_uncertainty: float = 0.8
    vision_high_uncertainty: float = 0.6
    sigma_medium_uncertainty: float = 0.005
    sigma_high_uncertainty: float = 0.015
    fragility_medium: float = 0.35
    fragility_high: float = 0.65
    clutter_medium: float = 0.05
    clutter_high: float = 0.15


@dataclass(frozen=True)
class PlannerConfig:
    """Geometric and scoring parameters of the world-model builder and the ranking.

    Attributes:
        path_step: spacing of intermediate poses toward a constraint (m), 5 cm in the paper.
        obstacle_margin: an object hinders a grasp only if its top is this much above
            the support the fingers descend to (m); flat things (a ticket) do not.
        top_max_tilt: largest tilt of a top grasp's approach from straight down (rad).
        wall_tilt: tilt of the wall grasp's approach toward the wall (rad).
        wall_contact_gap: the object ends this far from the wall after the slide (m).
        wall_region_depth: depth of the arm/hand interaction region on the open side
            of a wall grasp (m); None uses the hand's thumb-to-fingers distance.
        edge_overhang: share of the object's extent across the edge that overhangs
            after the slide.
        edge_pitch: downward pitch of the edge grasp's approach, which points across the
            edge (rad): 75°, 15° from straight down (the edge pinch posture,
            :mod:`spatial.edge_pinch`, comes down beside the overhang; the LWR reaches a
            far edge leaning 10-45° away from it, not straight down).
        edge_max_tilt: tolerance around the edge grasp's approach when checking reachability (rad).
        mpv_epsilon: clearance prior added to every MPV magnitude before normalising
            (m): keeps Algorithm 1's division finite and makes a zero-MPV grasp
            outrank an otherwise equal one with a larger MPV.
        collision_tolerance: overlap (m) below which two footprints are not in contact.
        finger_fill_threshold, finger_mpv_fraction: triggers of the finger position
            planner (bin fill; a neighbour's MPV over the HIR length).
        finger_wall_depth: the finger position planner also runs when the hand would
            reach into a bin wall deeper than this (m); None turns this trigger off.
        fingers: the finger position planner's thresholds (crop, binarisation,
            rotation limits, openings).
        pregrasp_actions: plan pre-grasp actions (push, relocate) with the
            ``finger-aware`` ranking.
        off_centre_margin: a top grasp shifted away from a wall keeps this much (m) of
            the gap between object and fingertip.
        palm_clearance: the rigid palm (:func:`service.planning.poses.palm_corners`)
            keeps this far (m) from every bin wall at the grasp and pregrasp poses,
            on the descent between them and along a wall or edge grasp's slide
            (the arm's tracking and the walls' position are known to about 1 cm).
    """

    path_step: float = 0.05
    obstacle_margin: float = 0.005
    top_max_tilt: float = math.radians(40.0)
    wall_tilt: float = math.radians(20.0)
    wall_contact_gap: float = 0.0
    wall_region_depth: float | None = None
    edge_overhang: float = 0.4
    edge_pitch: float = math.radians(75.0)
    edge_max_tilt: float = math.radians(30.0)
    mpv_epsilon: float = 0.01
    collision_tolerance: float = 0.001
    off_centre_margin: float = 0.005
    palm_clearance: float = 0.01
    stiffness: StiffnessThresholds = field(default_factory=StiffnessThresholds)
    finger_fill_threshold: float = 0.8
    finger_mpv_fraction: float = 0.9
    finger_wall_depth: float | None = 0.01
    finger_always: bool = False
    pregrasp_actions: bool = True
    fingers: FingerPlannerConfig = field(default_factory=FingerPlannerConfig)


DEFAULT_CONFIG = PlannerConfig()
