"""Equations of motion: Lagrange's equations of any description, joint-moment actuation, Newton-Euler inverse dynamics."""
from gaitladder.dynamics.lagrange import OUTPUT_NAMES, PhaseEquations, derive
from gaitladder.dynamics.actuation import MomentSchedule, node_times

__all__ = ["OUTPUT_NAMES", "PhaseEquations", "derive", "MomentSchedule", "node_times"]
