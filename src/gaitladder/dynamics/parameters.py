"""The subject's numbers as a parameter vector: names, values, structural zeros, and the structure key of a description.

Every number of a description that enters the equations of motion -- segment
masses (kg), inertias (kg*m^2), centres of mass, joint positions and landmarks
(m, local frames), gravity (m/s^2) and the root origin (m) -- is one entry of a
parameter vector ``p``, named ``"<segment>.<field>[.<label>].<x|y>"``,
``"gravity_mps2"`` or ``"root_origin_m.<x|y>"``. Entries that are exactly 0 in
the description are *structural zeros*: they are not in ``p`` and the
equations are derived with them as 0. Which entries are zero is part of the
model's structure, so two subjects of one model (scaled anthropometry) share
one parameter layout and one derivation.
"""
from __future__ import annotations

import functools
import hashlib
import json
from pathlib import Path

import numpy as np

_AXES = ("x", "y")


def all_numbers(model) -> dict:
    """Every number of ``model`` that enters the equations, by parameter name (zeros included), in layout order."""
    out = {}
    for i, s in enumerate(model.segments):
        out[f"{s.name}.mass_kg"] = float(s.mass_kg)
        out[f"{s.name}.inertia_kgm2"] = float(s.inertia_kgm2)
        for ax, v in zip(_AXES, s.com_m):
            out[f"{s.name}.com_m.{ax}"] = float(v)
        if i:  # the root's joint is the root origin (pinned) or the root coordinates (free)
            for ax, v in zip(_AXES, s.joint_position_in_parent_m):
                out[f"{s.name}.joint_position_in_parent_m.{ax}"] = float(v)
        for label, vec in s.points_m.items():
            for ax, v in zip(_AXES, vec):
                out[f"{s.name}.points_m.{label}.{ax}"] = float(v)
    out["gravity_mps2"] = float(model.gravity_mps2)
    for ax, v in zip(_AXES, model.root_origin_m):
        out[f"root_origin_m.{ax}"] = float(v)
    return out


def parameter_names(model) -> tuple[str, ...]:
    """Names of the entries of ``p`` (the non-zero numbers of ``model``), in layout order."""
    return tuple(k for k, v in all_numbers(model).items() if v != 0.0)


def parameter_values(model) -> np.ndarray:
    """The subject's parameter vector ``p``, shape (P,), in :func:`parameter_names` order (SI units of each name)."""
    return np.array([v for v in all_numbers(model).values() if v != 0.0], dtype=float)


class Geometry:
    """The numbers of a description looked up by name: a parameter (number or symbol) or a structural zero (0.0).

    ``lookup`` maps parameter names to values of any algebra (floats, numpy,
    CasADi SX, sympy); names absent from it are structural zeros.
    """

    def __init__(self, model, lookup):
        self.model = model
        self._lookup = lookup

    def value(self, name: str):
        return self._lookup.get(name, 0.0)

    def vec(self, name: str) -> tuple:
        return (self.value(f"{name}.x"), self.value(f"{name}.y"))

    def mass(self, seg: str):
        return self.value(f"{seg}.mass_kg")

    def inertia(self, seg: str):
        return self.value(f"{seg}.inertia_kgm2")

    def com(self, seg: str) -> tuple:
        return self.vec(f"{seg}.com_m")

    def joint(self, seg: str) -> tuple:
        """The segment's joint in its parent's local frame (m); (0, 0) for the root."""
        return self.vec(f"{seg}.joint_position_in_parent_m")

    def point(self, seg: str, label: str) -> tuple:
        return self.vec(f"{seg}.points_m.{label}")

    @property
    def gravity(self):
        return self.value("gravity_mps2")

    @property
    def origin(self) -> tuple:
        return self.vec("root_origin_m")


def numeric_geometry(model) -> Geometry:
    """The description's own numbers (floats)."""
    return Geometry(model, {k: v for k, v in all_numbers(model).items() if v != 0.0})


def symbolic_geometry(model, p) -> Geometry:
    """The description's numbers as entries of ``p`` (a CasADi or sympy vector of length P)."""
    return Geometry(model, {name: p[i] for i, name in enumerate(parameter_names(model))})


# --------------------------------------------------------------------------- structure

def _pattern(value):
    """A number replaced by its zero pattern (0 or 1); containers recursively; strings and booleans kept."""
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, (int, float)):
        return 0 if value == 0 else 1
    if isinstance(value, dict):
        return {k: _pattern(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_pattern(v) for v in value]
    return repr(value)


def pattern_of_description(model) -> dict:
    """``model.to_dict()`` without the subject: metadata dropped, every number but the locked angles as its zero pattern."""
    d = model.to_dict()
    d.pop("mass_kg", None)
    d.pop("height_m", None)
    phases = d.pop("phases")  # locked angles are structure (constants of the derivation), not subject numbers
    base = _pattern(d)
    base["phases"] = phases
    return base


def structure_of(model) -> dict:
    """A JSON-able dict of ``model`` without the subject's numbers: names, tree, phases (locked angles kept), zero pattern.

    Uses ``model.structure()`` when the description provides it; otherwise
    ``model.to_dict()`` with every geometric or inertial number replaced by
    its zero pattern. Either way the parameter layout is added, so the zero
    pattern of every parameter is part of the structure.
    """
    base = model.structure() if hasattr(model, "structure") else pattern_of_description(model)
    return {"description": base, "parameters": list(parameter_names(model)),
            "root": getattr(model, "root", "pinned"),
            "contacts": {p.name: [[c.segment, c.point] for c in getattr(p, "contacts", ())] for p in model.phases}}


_DERIVATION_SOURCES = ("parameters.py", "kinematics.py", "lagrange.py", "symbolic.py", "linalg.py",
                       "constraints.py", "equations.py")


@functools.lru_cache(maxsize=1)
def derivation_source_digest() -> str:
    """sha256 of the modules that derive the equations: a changed derivation never reuses old cache entries."""
    here = Path(__file__).parent
    h = hashlib.sha256()
    for name in _DERIVATION_SOURCES:
        path = here / name
        if path.is_file():
            h.update(name.encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


def structure_key(model, phase: str) -> str:
    """Hex digest of the structure of ``model``, the phase and the derivation source: equal for every subject."""
    from importlib.metadata import version
    from gaitladder import __version__
    text = json.dumps({"structure": structure_of(model), "phase": phase}, sort_keys=True, default=repr)
    parts = [text, __version__, version("casadi"), version("sympy"), derivation_source_digest()]
    return hashlib.sha256("|".join(parts).encode()).hexdigest()
