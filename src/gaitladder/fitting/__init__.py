"""Tracking fits: the initial state and moment nodes whose simulation tracks a reference (collocation or shooting, IPOPT).

Module map: :mod:`.options` (FitOptions, default moment weights), :mod:`.cost`
(error scales, the point integrand, the one quadrature, tracking_cost/metrics),
:mod:`.guess` (initial guesses, perturbations), :mod:`.transcription` (phase
plan from the model's data, event constraints, the compiled-NLP cache),
:mod:`.collocation` (Hermite-Simpson), :mod:`.shooting` (RK4 single shooting),
:mod:`.driver` (the one driver: ``fit``), :mod:`.result` (FitResult),
:mod:`.ipopt` (solver settings).
"""
from gaitladder.fitting.cost import tracking_cost, tracking_metrics
from gaitladder.fitting.driver import fit
from gaitladder.fitting.options import FitOptions, default_moment_weight
from gaitladder.fitting.result import FitResult

__all__ = ["FitOptions", "FitResult", "default_moment_weight", "fit", "tracking_cost", "tracking_metrics"]
