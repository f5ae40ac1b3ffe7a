"""Equations of motion: Lagrange's equations of any description with the subject's numbers as parameters, kinematics, actuation, Newton-Euler inverse dynamics."""
import importlib

# The package's names are loaded on first use (PEP 562): the equations import CasADi (about 0.3 s),
# which the numpy-only modules (kinematics, inverse, leg_chain: e.g. `gaitladder trial`) do not need.
_LAZY = {"OUTPUT_NAMES": "equations", "ParametricEquations": "equations", "PhaseEquations": "equations",
         "derive": "lagrange", "MomentSchedule": "actuation", "node_times": "actuation"}

_SUBMODULES = ("actuation", "cache", "constraints", "equations", "inverse", "kinematics", "lagrange", "leg_chain",
               "linalg", "parameters", "symbolic")

__all__ = ["OUTPUT_NAMES", "ParametricEquations", "PhaseEquations", "derive", "MomentSchedule", "node_times"]


def __getattr__(name):
    if name in _LAZY:
        value = getattr(importlib.import_module(f"gaitladder.dynamics.{_LAZY[name]}"), name)
        globals()[name] = value
        return value
    if name in _SUBMODULES:  # as before, when importing the package loaded them
        return importlib.import_module(f"gaitladder.dynamics.{name}")
    raise AttributeError(f"module 'gaitladder.dynamics' has no attribute {name!r}")
