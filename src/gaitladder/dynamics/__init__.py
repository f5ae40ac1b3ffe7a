"""Equations of motion: Lagrange's equations of any description with the subject's numbers as parameters, kinematics, actuation, Newton-Euler inverse dynamics."""
from gaitladder.dynamics.equations import OUTPUT_NAMES, ParametricEquations, PhaseEquations
from gaitladder.dynamics.lagrange import derive
from gaitladder.dynamics.actuation import MomentSchedule, node_times

__all__ = ["OUTPUT_NAMES", "ParametricEquations", "PhaseEquations", "derive", "MomentSchedule", "node_times"]
