"""Model descriptions as data: segments in a tree rooted at the stance contact, phases that lock coordinates, and the paper's five models.

A model is a :class:`ModelDescription`; nothing else about a model is coded
anywhere. :mod:`gaitladder.dynamics.lagrange` derives the equations of motion of any
description, so adding a model (or removing a mechanism) means writing a new
description. Geometry follows :mod:`gaitladder.conventions`: every point of a
segment is given in its local frame, i.e. in the upright standing pose relative
to the segment's own inboard joint.

The contralateral leg in Models 1-4 is lumped into the HAT as a rigid straight
leg (foot flat) hanging below the hip: the HAT's mass, centre of mass and
inertia are those of HAT + that leg, so every model has the full body mass.
"""
from __future__ import annotations

from dataclasses import dataclass, field, asdict
import math
from gaitladder.frozen import FrozenMap
from typing import Mapping

from gaitladder.model.anthropometry import Anthropometry, winter_anthropometry
from gaitladder.conventions import GRAVITY_MPS2, DEG_PER_RAD

Vec2 = tuple[float, float]

COP_REACHES_MTP = "cop_reaches_mtp"
"""Phase transition condition: the centre of pressure reaches the metatarsal head."""


@dataclass(frozen=True)
class Segment:
    """One rigid segment of a planar tree.

    Attributes
    ----------
    name : str
    parent : str or None
        Parent segment; ``None`` for the root, which pivots on the ground at the
        model's ``root_origin_m``.
    joint : str
        Name of the joint to the parent (``"ground"`` for the root pivot).
    joint_position_in_parent_m : (2,) tuple of float
        The joint in the parent's local frame, m (``(0, 0)`` for the root).
    com_m : (2,) tuple of float
        Centre of mass in the segment's local frame, m.
    mass_kg : float
    inertia_kgm2 : float
        Moment of inertia about the centre of mass, kg*m^2.
    actuated : bool
        Whether a joint moment acts at ``joint`` (the root pivot never is).
    points_m : mapping of str to (2,) tuple
        Named landmarks in the local frame (for drawing, exports and contact).
    """

    name: str
    parent: str | None
    joint: str
    joint_position_in_parent_m: Vec2
    com_m: Vec2
    mass_kg: float
    inertia_kgm2: float
    actuated: bool
    points_m: Mapping[str, Vec2] = field(default_factory=FrozenMap)


@dataclass(frozen=True)
class Phase:
    """A phase of single support: which segment angles are held fixed.

    Attributes
    ----------
    name : str
    locked_rad : mapping of str to float
        Segment name -> its fixed absolute angle, rad.
    """

    name: str
    locked_rad: Mapping[str, float] = field(default_factory=FrozenMap)


@dataclass(frozen=True)
class Transition:
    """Switch from one phase to another when ``condition`` becomes true (an event in the simulator)."""

    from_phase: str
    to_phase: str
    condition: str


@dataclass(frozen=True)
class FootContact:
    """The stance foot's sole landmarks used for the centre of pressure checks and the heel-rise event.

    Attributes
    ----------
    segment : str
        The stance foot segment.
    heel_m, mtp_m : (2,) tuple of float
        Heel and metatarsal head on the sole, in the foot's local frame, m.
    """

    segment: str
    heel_m: Vec2
    mtp_m: Vec2


@dataclass(frozen=True)
class ModelDescription:
    """A planar single-support model as data.

    Attributes
    ----------
    name : str
    segments : tuple of Segment
        In tree order (every parent before its children); the first is the root.
    phases : tuple of Phase
        The first is the phase a simulation starts in.
    transitions : tuple of Transition
    gravity_mps2 : float
        Magnitude of gravity, m/s^2, acting in -y.
    root_origin_m : (2,) tuple of float
        World position of the root pivot, m.
    foot_contact : FootContact or None
        Sole landmarks; ``None`` when the contact is the root pivot itself.
    mass_kg, height_m : float or None
        Body mass and height the description was built for (metadata).
    """

    name: str
    segments: tuple
    phases: tuple
    transitions: tuple
    gravity_mps2: float
    root_origin_m: Vec2
    foot_contact: FootContact | None
    mass_kg: float | None = None
    height_m: float | None = None

    def __post_init__(self):
        validate_description(self)

    @property
    def segment_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.segments)

    @property
    def moment_joints(self) -> tuple[str, ...]:
        """Actuated joints in tree order: the order of every moment vector."""
        return tuple(s.joint for s in self.segments if s.actuated)

    @property
    def total_mass_kg(self) -> float:
        return sum(s.mass_kg for s in self.segments)

    def segment(self, name: str) -> Segment:
        for s in self.segments:
            if s.name == name:
                return s
        raise KeyError(f"model {self.name} has no segment {name!r}; it has {', '.join(self.segment_names)}")

    def phase(self, name: str) -> Phase:
        for p in self.phases:
            if p.name == name:
                return p
        raise KeyError(f"model {self.name} has no phase {name!r}; it has {', '.join(p.name for p in self.phases)}")

    def free_segments(self, phase: str) -> tuple[str, ...]:
        """Segments whose angles are generalised coordinates in ``phase``, in tree order."""
        locked = self.phase(phase).locked_rad
        return tuple(n for n in self.segment_names if n not in locked)

    def transition_from(self, phase: str) -> Transition | None:
        for t in self.transitions:
            if t.from_phase == phase:
                return t
        return None

    def to_dict(self) -> dict:
        """The JSON-able description (angles in deg) printed by ``gaitladder describe --json``."""
        return {
            "model": self.name,
            "mass_kg": self.mass_kg,
            "height_m": self.height_m,
            "gravity_mps2": self.gravity_mps2,
            "root_origin_m": list(self.root_origin_m),
            "segments": [
                {"name": s.name, "parent": s.parent, "joint": s.joint,
                 "joint_position_in_parent_m": list(s.joint_position_in_parent_m),
                 "com_m": list(s.com_m), "mass_kg": s.mass_kg, "inertia_kgm2": s.inertia_kgm2,
                 "actuated": s.actuated, "points_m": {k: list(v) for k, v in s.points_m.items()}}
                for s in self.segments
            ],
            "phases": [{"name": p.name, "locked": {k: v * DEG_PER_RAD for k, v in p.locked_rad.items()}}
                       for p in self.phases],
            "transitions": [asdict(t) for t in self.transitions],
            "foot_contact": None if self.foot_contact is None else {
                "segment": self.foot_contact.segment, "heel_m": list(self.foot_contact.heel_m),
                "mtp_m": list(self.foot_contact.mtp_m)},
            "moments": list(self.moment_joints),
        }


def validate_description(d: ModelDescription) -> None:
    """Raise ValueError naming the first structural problem of a description."""
    if not d.segments:
        raise ValueError(f"model {d.name}: a description needs at least one segment")
    seen: set[str] = set()
    for i, s in enumerate(d.segments):
        if s.name in seen:
            raise ValueError(f"model {d.name}: segment name {s.name!r} is used twice")
        if i == 0:
            if s.parent is not None or s.actuated:
                raise ValueError(f"model {d.name}: the first segment ({s.name}) is the root: parent None, not actuated")
        elif s.parent not in seen:
            raise ValueError(f"model {d.name}: segment {s.name!r} has parent {s.parent!r}, which is not listed before it")
        if not (s.mass_kg > 0 and s.inertia_kgm2 >= 0 and math.isfinite(s.mass_kg)):
            raise ValueError(f"model {d.name}: segment {s.name!r} needs a positive mass and non-negative inertia")
        seen.add(s.name)
    joints = [s.joint for s in d.segments]
    if len(set(joints)) != len(joints):
        raise ValueError(f"model {d.name}: joint names must be unique, got {joints}")
    if not d.phases:
        raise ValueError(f"model {d.name}: a description needs at least one phase")
    names = {p.name for p in d.phases}
    for p in d.phases:
        for seg in p.locked_rad:
            if seg not in seen:
                raise ValueError(f"model {d.name}: phase {p.name!r} locks unknown segment {seg!r}")
        if len(p.locked_rad) == len(d.segments):
            raise ValueError(f"model {d.name}: phase {p.name!r} locks every segment")
    for t in d.transitions:
        if t.from_phase not in names or t.to_phase not in names:
            raise ValueError(f"model {d.name}: transition {t} names an unknown phase")
        if t.condition != COP_REACHES_MTP:
            raise ValueError(f"model {d.name}: unknown transition condition {t.condition!r}")
        if d.foot_contact is None:
            raise ValueError(f"model {d.name}: transition {t.condition} needs foot_contact")
    if d.gravity_mps2 < 0:
        raise ValueError(f"model {d.name}: gravity_mps2 is a magnitude (acting in -y) and must be >= 0")


# --------------------------------------------------------------------------- the paper's models

MODEL_NUMBERS = (1, 2, 3, 4, 5)
MODEL_TITLES = {
    1: "inverted pendulum + HAT, hip moment",
    2: "+ knee",
    3: "+ static foot and ankle moment",
    4: "+ heel rise about the metatarsal head",
    5: "+ swing leg",
}


def _lump(parts):
    """Mass (kg), centre of mass (m) and inertia about it (kg*m^2) of rigid parts [(m, (x, y), I)]."""
    m = sum(p[0] for p in parts)
    cx = sum(p[0] * p[1][0] for p in parts) / m
    cy = sum(p[0] * p[1][1] for p in parts) / m
    inertia = sum(p[2] + p[0] * ((p[1][0] - cx) ** 2 + (p[1][1] - cy) ** 2) for p in parts)
    return m, (cx, cy), inertia


def _leg_parts(a: Anthropometry, *, origin_at: str):
    """Foot, shank and thigh of a straight leg in standing, as (m, com, I).

    ``origin_at='ground'``: the origin is on the ground below the ankle (stance
    leg pointing up). ``origin_at='hip'``: the origin is the hip (leg hanging).
    """
    sg = a.segments
    h_a, d_am = a.ankle_height_m, a.ankle_to_mtp_m
    l_s, l_t = sg["shank"].length_m, sg["thigh"].length_m
    if origin_at == "ground":
        foot_com = (d_am / 2, h_a / 2)
        shank_com = (0.0, h_a + l_s - sg["shank"].com_from_proximal_m)
        thigh_com = (0.0, h_a + l_s + l_t - sg["thigh"].com_from_proximal_m)
    else:
        thigh_com = (0.0, -sg["thigh"].com_from_proximal_m)
        shank_com = (0.0, -l_t - sg["shank"].com_from_proximal_m)
        foot_com = (d_am / 2, -l_t - l_s - h_a / 2)
    return [
        (sg["foot"].mass_kg, foot_com, sg["foot"].inertia_kgm2),
        (sg["shank"].mass_kg, shank_com, sg["shank"].inertia_kgm2),
        (sg["thigh"].mass_kg, thigh_com, sg["thigh"].inertia_kgm2),
    ]


def _hat(a: Anthropometry, *, with_contralateral_leg: bool) -> Segment:
    hat = a.segments["hat"]
    parts = [(hat.mass_kg, (0.0, hat.com_from_proximal_m), hat.inertia_kgm2)]
    if with_contralateral_leg:
        parts += _leg_parts(a, origin_at="hip")
    m, com, inertia = _lump(parts)
    return m, com, inertia, {"hip": (0.0, 0.0), "shoulder": (0.0, hat.length_m)}


def _stance_chain(a: Anthropometry, *, first: str, joint_in_first: Vec2, with_contralateral_leg: bool):
    """Stance thigh (if ``first`` is not the whole leg) and HAT segments above ``first``."""
    sg = a.segments
    l_t = sg["thigh"].length_m
    out = []
    if first != "stance_leg":
        out.append(Segment(
            name="stance_thigh", parent=first, joint="stance_knee",
            joint_position_in_parent_m=joint_in_first,
            com_m=(0.0, l_t - sg["thigh"].com_from_proximal_m), mass_kg=sg["thigh"].mass_kg,
            inertia_kgm2=sg["thigh"].inertia_kgm2, actuated=True,
            points_m=FrozenMap({"knee": (0.0, 0.0), "hip": (0.0, l_t)})))
        hip_parent, hip_pos = "stance_thigh", (0.0, l_t)
    else:
        hip_parent, hip_pos = first, joint_in_first
    m, com, inertia, pts = _hat(a, with_contralateral_leg=with_contralateral_leg)
    out.append(Segment(
        name="hat", parent=hip_parent, joint="stance_hip", joint_position_in_parent_m=hip_pos,
        com_m=com, mass_kg=m, inertia_kgm2=inertia, actuated=True, points_m=FrozenMap(pts)))
    return out


def _swing_leg(a: Anthropometry) -> list[Segment]:
    sg = a.segments
    l_t, l_s = sg["thigh"].length_m, sg["shank"].length_m
    h_a, d_am, d_ha = a.ankle_height_m, a.ankle_to_mtp_m, a.heel_to_ankle_m
    toe = a.foot_length_m - d_ha
    return [
        Segment(name="swing_thigh", parent="hat", joint="swing_hip", joint_position_in_parent_m=(0.0, 0.0),
                com_m=(0.0, -sg["thigh"].com_from_proximal_m), mass_kg=sg["thigh"].mass_kg,
                inertia_kgm2=sg["thigh"].inertia_kgm2, actuated=True,
                points_m=FrozenMap({"hip": (0.0, 0.0), "knee": (0.0, -l_t)})),
        Segment(name="swing_shank", parent="swing_thigh", joint="swing_knee",
                joint_position_in_parent_m=(0.0, -l_t),
                com_m=(0.0, -sg["shank"].com_from_proximal_m), mass_kg=sg["shank"].mass_kg,
                inertia_kgm2=sg["shank"].inertia_kgm2, actuated=True,
                points_m=FrozenMap({"knee": (0.0, 0.0), "ankle": (0.0, -l_s)})),
        Segment(name="swing_foot", parent="swing_shank", joint="swing_ankle",
                joint_position_in_parent_m=(0.0, -l_s),
                com_m=(d_am / 2, -h_a / 2), mass_kg=sg["foot"].mass_kg,
                inertia_kgm2=sg["foot"].inertia_kgm2, actuated=True,
                points_m=FrozenMap({"ankle": (0.0, 0.0), "heel": (-d_ha, -h_a),
                                           "mtp": (d_am, -h_a), "toe": (toe, -h_a)})),
    ]


def build_model(number: int, *, mass_kg: float, height_m: float) -> ModelDescription:
    """The paper's Model ``number`` (1-5) for a subject of the given mass (kg) and height (m)."""
    if number not in MODEL_NUMBERS:
        raise ValueError(f"unknown model {number!r}; choose one of 1, 2, 3, 4, 5")
    a = winter_anthropometry(mass_kg=mass_kg, height_m=height_m)
    sg = a.segments
    h_a, d_am, d_ha = a.ankle_height_m, a.ankle_to_mtp_m, a.heel_to_ankle_m
    l_s, l_t = sg["shank"].length_m, sg["thigh"].length_m
    common = dict(gravity_mps2=GRAVITY_MPS2, root_origin_m=(0.0, 0.0), mass_kg=mass_kg, height_m=height_m)
    single = (Phase(name="single_support"),)

    if number == 1:
        m, com, inertia = _lump(_leg_parts(a, origin_at="ground"))
        hip = (0.0, h_a + l_s + l_t)
        leg = Segment(name="stance_leg", parent=None, joint="ground", joint_position_in_parent_m=(0.0, 0.0),
                      com_m=com, mass_kg=m, inertia_kgm2=inertia, actuated=False,
                      points_m=FrozenMap({"contact": (0.0, 0.0), "ankle": (0.0, h_a),
                                                 "knee": (0.0, h_a + l_s), "hip": hip}))
        segs = [leg] + _stance_chain(a, first="stance_leg", joint_in_first=hip, with_contralateral_leg=True)
        return ModelDescription(name="model1", segments=tuple(segs), phases=single, transitions=(),
                                foot_contact=None, **common)
    if number == 2:
        m, com, inertia = _lump(_leg_parts(a, origin_at="ground")[:2])
        knee = (0.0, h_a + l_s)
        shank = Segment(name="stance_shank", parent=None, joint="ground", joint_position_in_parent_m=(0.0, 0.0),
                        com_m=com, mass_kg=m, inertia_kgm2=inertia, actuated=False,
                        points_m=FrozenMap({"contact": (0.0, 0.0), "ankle": (0.0, h_a), "knee": knee}))
        segs = [shank] + _stance_chain(a, first="stance_shank", joint_in_first=knee, with_contralateral_leg=True)
        return ModelDescription(name="model2", segments=tuple(segs), phases=single, transitions=(),
                                foot_contact=None, **common)

    heel, mtp, toe = (-(d_am + d_ha), 0.0), (0.0, 0.0), (a.foot_length_m - d_ha - d_am, 0.0)
    ankle = (-d_am, h_a)
    foot = Segment(name="stance_foot", parent=None, joint="ground", joint_position_in_parent_m=(0.0, 0.0),
                   com_m=(-d_am / 2, h_a / 2), mass_kg=sg["foot"].mass_kg, inertia_kgm2=sg["foot"].inertia_kgm2,
                   actuated=False,
                   points_m=FrozenMap({"mtp": mtp, "ankle": ankle, "heel": heel, "toe": toe}))
    shank = Segment(name="stance_shank", parent="stance_foot", joint="stance_ankle",
                    joint_position_in_parent_m=ankle, com_m=(0.0, l_s - sg["shank"].com_from_proximal_m),
                    mass_kg=sg["shank"].mass_kg, inertia_kgm2=sg["shank"].inertia_kgm2, actuated=True,
                    points_m=FrozenMap({"ankle": (0.0, 0.0), "knee": (0.0, l_s)}))
    segs = [foot, shank] + _stance_chain(a, first="stance_shank", joint_in_first=(0.0, l_s),
                                         with_contralateral_leg=(number != 5))
    if number == 5:
        segs += _swing_leg(a)
    flat = Phase(name="foot_flat", locked_rad=FrozenMap({"stance_foot": 0.0}))
    contact = FootContact(segment="stance_foot", heel_m=heel, mtp_m=mtp)
    if number == 3:
        phases, transitions = (flat,), ()
    else:
        phases = (flat, Phase(name="heel_rise"))
        transitions = (Transition("foot_flat", "heel_rise", COP_REACHES_MTP),)
    return ModelDescription(name=f"model{number}", segments=tuple(segs), phases=phases,
                            transitions=transitions, foot_contact=contact, **common)


PAPER_SUBJECT = FrozenMap({"mass_kg": 80.0, "height_m": 1.8})
"""The paper's subject: 80 kg, 1.8 m."""
