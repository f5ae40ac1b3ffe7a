"""gaitladder: a ladder of forward-dynamic models of human walking (McGrath, Howard & Baker 2015) and beyond.

The public API is importable from here; names are loaded on first use, so the
command line starts without importing the numerical stack it does not need.
"""
import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "build_model": "gaitladder.model", "ModelDescription": "gaitladder.model", "Segment": "gaitladder.model",
    "Phase": "gaitladder.model", "Transition": "gaitladder.model", "FootContact": "gaitladder.model",
    "derive": "gaitladder.dynamics", "PhaseEquations": "gaitladder.dynamics", "MomentSchedule": "gaitladder.dynamics",
    "node_times": "gaitladder.dynamics",
    "simulate": "gaitladder.simulation", "InitialState": "gaitladder.simulation", "SimulationResult": "gaitladder.simulation",
    "fit": "gaitladder.fitting", "FitOptions": "gaitladder.fitting", "FitResult": "gaitladder.fitting",
    "model_reference": "gaitladder.reference", "load_gait_table": "gaitladder.reference",
    "load_winter1991": "gaitladder.reference", "ModelReference": "gaitladder.reference", "GaitTable": "gaitladder.reference",
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'gaitladder' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(__all__)
