"""Winter's anthropometric tables: segment masses, lengths, centres of mass and inertias for any body mass and height.

Source: D. A. Winter, *Biomechanics and Motor Control of Human Movement*
(4th ed., 2009), Table 4.1 (segment mass fraction, centre of mass as a fraction
of segment length from the proximal end, radius of gyration about the centre of
mass as a fraction of segment length; after Dempster 1955) and Figure 4.1
(segment lengths as fractions of body height; after Drillis & Contini 1966).

Geometry the tables do not give (decided here, stated in ``describe``):

* the ankle lies ``ANKLE_FROM_HEEL_FRACTION`` of the foot length ahead of the
  heel and the metatarsal head (MTP) ``MTP_FROM_HEEL_FRACTION`` of it ahead of
  the heel, both on the sole line; the ankle is ``ankle height`` above it;
* Winter's foot segment runs from the lateral malleolus to the head of
  metatarsal II, so its length is the ankle-to-MTP distance and its centre of
  mass is half-way along that line.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

#: Winter (2009) Table 4.1: mass fraction, COM/length from proximal, radius of gyration/length about COM.
WINTER_TABLE = {
    "foot": (0.0145, 0.50, 0.475),   # lateral malleolus / head metatarsal II
    "shank": (0.0465, 0.433, 0.302),  # femoral condyles / medial malleolus
    "thigh": (0.100, 0.433, 0.323),   # greater trochanter / femoral condyles
    "hat": (0.678, 0.626, 0.496),     # greater trochanter / glenohumeral joint
}

#: Winter (2009) Figure 4.1: landmark heights and foot length as fractions of body height.
HEIGHT_FRACTIONS = {
    "ankle_height": 0.039,
    "knee_height": 0.285,
    "hip_height": 0.530,       # greater trochanter
    "shoulder_height": 0.818,  # glenohumeral joint
    "foot_length": 0.152,
}

ANKLE_FROM_HEEL_FRACTION = 0.25
"""Horizontal heel-to-ankle distance as a fraction of foot length (assumption, see module docstring)."""
MTP_FROM_HEEL_FRACTION = 0.75
"""Horizontal heel-to-metatarsal-head distance as a fraction of foot length (assumption)."""


@dataclass(frozen=True)
class SegmentParameters:
    """Inertial parameters of one anatomical segment.

    Attributes
    ----------
    name : str
    mass_kg : float
    length_m : float
        Proximal-to-distal landmark distance.
    com_from_proximal_m : float
        Centre of mass distance from the proximal landmark along the segment.
    inertia_kgm2 : float
        Moment of inertia about the centre of mass (sagittal axis).
    """

    name: str
    mass_kg: float
    length_m: float
    com_from_proximal_m: float
    inertia_kgm2: float


@dataclass(frozen=True)
class Anthropometry:
    """Segment parameters and foot geometry for one subject.

    Attributes
    ----------
    mass_kg, height_m : float
        Body mass and height.
    segments : dict of str to SegmentParameters
        Keys ``foot``, ``shank``, ``thigh``, ``hat`` (one leg's segments).
    ankle_height_m : float
        Ankle joint above the sole.
    heel_to_ankle_m, ankle_to_mtp_m : float
        Horizontal distances along the sole, heel -> ankle -> metatarsal head.
    foot_length_m : float
        Heel to toe tip.
    """

    mass_kg: float
    height_m: float
    segments: dict
    ankle_height_m: float
    heel_to_ankle_m: float
    ankle_to_mtp_m: float
    foot_length_m: float

    def table(self) -> list[dict]:
        """The values used, one dict per segment, for printing."""
        return [
            {"segment": s.name, "mass_kg": s.mass_kg, "length_m": s.length_m,
             "com_from_proximal_m": s.com_from_proximal_m, "inertia_kgm2": s.inertia_kgm2}
            for s in self.segments.values()
        ]


def winter_anthropometry(*, mass_kg: float, height_m: float) -> Anthropometry:
    """Winter's segment parameters for a subject of the given body mass (kg) and height (m).

    Raises
    ------
    ValueError
        If mass or height is not a positive finite number or is outside human range.
    """
    _check_subject(mass_kg, height_m)
    h = HEIGHT_FRACTIONS
    foot_len = h["foot_length"] * height_m
    ankle_h = h["ankle_height"] * height_m
    heel_to_ankle = ANKLE_FROM_HEEL_FRACTION * foot_len
    ankle_to_mtp = (MTP_FROM_HEEL_FRACTION - ANKLE_FROM_HEEL_FRACTION) * foot_len
    lengths = {
        "foot": math.hypot(ankle_to_mtp, ankle_h),
        "shank": (h["knee_height"] - h["ankle_height"]) * height_m,
        "thigh": (h["hip_height"] - h["knee_height"]) * height_m,
        "hat": (h["shoulder_height"] - h["hip_height"]) * height_m,
    }
    segments = {}
    for name, (mass_frac, com_frac, gyr_frac) in WINTER_TABLE.items():
        length = lengths[name]
        mass = mass_frac * mass_kg
        segments[name] = SegmentParameters(
            name=name, mass_kg=mass, length_m=length,
            com_from_proximal_m=com_frac * length,
            inertia_kgm2=mass * (gyr_frac * length) ** 2,
        )
    return Anthropometry(
        mass_kg=mass_kg, height_m=height_m, segments=segments, ankle_height_m=ankle_h,
        heel_to_ankle_m=heel_to_ankle, ankle_to_mtp_m=ankle_to_mtp, foot_length_m=foot_len,
    )


def _check_subject(mass_kg, height_m):
    for label, value, lo, hi, unit in (("mass", mass_kg, 10.0, 300.0, "kg"),
                                       ("height", height_m, 0.5, 2.5, "m")):
        if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
            raise ValueError(f"body {label} must be a positive number in {unit}, got {value!r}")
        if not lo <= value <= hi:
            raise ValueError(
                f"body {label} {value} {unit} is outside the plausible human range "
                f"{lo}-{hi} {unit}; give it in {unit}")
