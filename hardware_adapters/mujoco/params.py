"""Physical parameters of the MuJoCo cell, each with where its value comes from.

None of these is fitted to agree with the rule-based cell
(:mod:`hardware_adapters.sim.outcome`); each is a physical value, a documented
design value of the real cell, or a numerical setting of the integrator.

Units SI: m, kg, s, N, N·m/rad.
"""

from __future__ import annotations

from dataclasses import dataclass, field

#: Coulomb friction used for an object type whose catalog entry gives none: the
#: middle of the 0.3-0.7 span of the sources of ``service/data/catalog.json``.
DEFAULT_FRICTION = 0.5  # the same default as service.domain.catalog.DEFAULT_FRICTION


@dataclass(frozen=True)
class HandPhysics:
    """The CLASH-like hand.

    Attributes:
        stiffness_levels: passive flexion stiffness (N·m/rad) of the normalised
            settings 0, 0.5 and 1 (low, medium, high); values between are
            interpolated. CLASH varies the passive stiffness of its fingers by
            antagonistic, differentially coupled flexors (Friedl & Roa, Front. Robot.
            AI 6:138, 2020); we take 0.3 / 0.8 / 1.6 N·m/rad, which at the 0.07 m
            lever of a fingertip and about a radian of closing deflection give
            fingertip forces of about 4 / 11 / 23 N, the span of squeeze forces CLASH
            is built for (fruit handled at a few newtons, rigid groceries at about
            twenty). The exact joint values of the paper's stiffness table were not
            checked here: see the README.
        grasp_stiffness: the flexion stiffness once the object is caged, N·m/rad (the
            paper, Section IV: the stiffness is raised to grasp; its level is not given
            there: we take the medium level, a modelling choice, since the highest is
            meant for piercing in clutter). A planned stiffness above it is kept.
        flex_close: (proximal, distal) flexion targets of a close, rad (a finger
            straightened at 0); the proximal joints close first, then the distal ones
            (CLASH's adaptive close: the paper, Section IV, and Friedl & Roa 2020).
        proximal_share: share of ``close_time`` the proximal joints take before the
            distal ones start.
        flex_range: (min, max) flexion joint range, rad; negative bends outward.
        spread_range: (min, max) metacarpal opening joint range, rad.
        spread_stiffness: gain of the metacarpal opening servo, N·m/rad: the opening
            is a commanded position (the planner's ``opening_deg``), held by the servo,
            not by the variable-stiffness flexors.
        close_time: the servos ramp the flexion targets over this time, s
            (CLASH closes in under a second; the rule-based hand times it 0.8 s).
        settle_time: held after the ramp so the fingers come to rest, s.
        finger_mass: mass of each phalanx, kg (3D-printed links with servos in the
            palm: tens of grams).
        palm_mass: kg (the CLASH hand weighs about 0.9 kg with its servos).
        joint_damping: viscous damping of each finger joint, N·m·s/rad.
        pad_friction: Coulomb friction of the rubber finger and palm pads on paper
            and cardboard: 0.8, the middle of 0.65-0.90, the static friction of rubber
            on uncoated paper that paper-transport rollers are designed for (Epson
            printer repair notes, "Precision paper transport",
            epsonprinterrepair.com/blog4.html; soft rubber on dry wood 0.95 and hard
            rubber 0.7 in the common engineering tables bracket it). Used between the
            hand and box-shaped objects (explicit contact pairs,
            :mod:`~hardware_adapters.mujoco.model`), whose catalog friction (paper on
            paper, ISO 15359) is what they slide on; fruit meet the pads with their
            catalog friction. The hand's own geoms carry it too (against the bin,
            objects' friction wins by priority).
        press_depth: in a slide (wall and edge grasps, pushes) the fingers are
            curled straight inward until their tips lie this far below the TCP
            plane, so that a contact pose on the object's top presses on it by the
            arm's impedance: 2000 N/m x 5 mm = 10 N, the few-newton press of
            sliding manipulation (a design value of the pick strategy, m).
        torque_threshold: observer: a finger whose flexion torques sum above this is
            loaded, N·m (0.05 N·m: 0.1 kg hanging 5 cm from a finger joint).
        proximity_range: palm proximity sensor range, m.
        proximity_threshold: palm distance below which an object is in the hand, m
            (top grasps); None: the hand's ``palm_height`` (something between the
            palm and the fingertip plane).
    """

    stiffness_levels: tuple[float, float, float] = (0.3, 0.8, 1.6)
    grasp_stiffness: float = 0.8
    flex_close: tuple[float, float] = (0.9, 0.6)
    proximal_share: float = 0.6
    flex_range: tuple[float, float] = (-0.6, 1.7)
    spread_range: tuple[float, float] = (-0.3, 0.8)
    spread_stiffness: float = 5.0
    close_time: float = 0.5
    settle_time: float = 0.3
    finger_mass: float = 0.03
    palm_mass: float = 0.8
    joint_damping: float = 0.02
    pad_friction: float = 0.8
    press_depth: float = 0.005
    torque_threshold: float = 0.05
    proximity_range: float = 0.15
    proximity_threshold: float | None = None


@dataclass(frozen=True)
class ArmPhysics:
    """How the arm's impedance controller carries the hand.

    The floating hand base follows the TCP trajectory the LWR model planned, through
    six actuated joints whose stiffness is the Cartesian impedance of the pick's
    contact motions (:meth:`hardware_adapters.arm.Impedance.cartesian`: 2000 N/m and
    150 N·m/rad, damping ratio 0.7), force-limited so that the hand yields when it
    presses into the bin.

    Attributes:
        translational_stiffness: N/m. rotational_stiffness: N·m/rad.
        damping_ratio: of both.
        force_limit: largest force the controller exerts, N (the LWR's
            impedance controller with a 2 cm contact error: 2000 N/m x 0.02 m = 40 N;
            beyond it the hand yields).
        torque_limit: largest torque, N·m.
        stop_error: a descent ends early (guarded stop) when the hand lags its target
            by more than this, m (the same 2 cm).
        settle_time: time the controller is given at the end of each motion, s.
        hold_time: after a lift above the bin rim with the fingers closed, the arm
            holds still this long before the grasp is judged, s.
        control_period: the target is updated this often, s.
    """

    translational_stiffness: float = 2000.0
    rotational_stiffness: float = 150.0
    damping_ratio: float = 0.7
    force_limit: float = 40.0
    torque_limit: float = 6.0
    stop_error: float = 0.02
    settle_time: float = 0.15
    hold_time: float = 1.0
    control_period: float = 0.01


@dataclass(frozen=True)
class PhysicsParams:
    """Everything the MuJoCo cell needs beyond the world and the hand's geometry.

    Attributes:
        timestep: integrator step, s (2 ms: MuJoCo's default, stable for a 0.03 kg
            phalanx on a 0.3 N·m/rad spring).
        gravity: m/s².
        bin_friction: the bin's floor and walls (powder-coated steel against the
            objects' catalog friction, which takes precedence).
        contact_timeconst: time constant of every contact's soft constraint, s: the
            stiffest MuJoCo recommends for the step (twice the timestep and a bit; its
            documentation, "Solver parameters"): fruit, plastic and cardboard are rigid
            at the scale of a grasp, and softer contacts creep out of a pinch.
        noslip_iterations: MuJoCo's post-solver that removes the slip soft contacts allow
            (recommended there for grasping).
        rolling_resistance: dimensionless rolling-resistance coefficient of the
            objects (the resisting torque is this times the normal force times the
            object's rolling radius): fruit and packed goods are deformable and not
            quite round, like a tyre on a hard floor: 0.02, between ordinary car tyres
            on concrete (0.010-0.015) and on asphalt (0.03), Engineering ToolBox,
            "Rolling friction and rolling resistance". Without it a sphere or a
            lying cylinder or ellipsoid rolls on across the bin after any touch.
        sleep: MuJoCo's island sleeping (a numerical setting): an object whose
            velocity stays below ``sleep_tolerance`` for a while is no longer
            integrated until a contact with an awake body (the hand, or something
            the hand moves) wakes it. The hand is actuated and never sleeps. It
            leaves the resting objects of the bin out of most steps: on exp3 bins an
            attempt costs about half the CPU, with the same outcomes (the README's
            figures).
        sleep_tolerance: the velocity below which an object may sleep, m/s (MuJoCo's
            default).
        settle: time the objects are given to come to rest when the model is built, s.
        lift_min: a grasp counts only when the object rose at least this much with the
            hand, m (the 15 cm lift of the delivery criterion).
        damage_window: the contact force on an object is averaged over this window
            before it is compared with the catalog's ``max_force``, s (impact spikes of a
            single step are not a squeeze).
    """

    timestep: float = 0.002
    gravity: float = 9.81
    bin_friction: float = 0.4
    contact_timeconst: float = 0.005
    noslip_iterations: int = 3
    rolling_resistance: float = 0.02
    sleep: bool = True
    sleep_tolerance: float = 0.001
    settle: float = 0.3
    lift_min: float = 0.15
    damage_window: float = 0.02
    hand: HandPhysics = field(default_factory=HandPhysics)
    arm: ArmPhysics = field(default_factory=ArmPhysics)


DEFAULT_PHYSICS = PhysicsParams()
