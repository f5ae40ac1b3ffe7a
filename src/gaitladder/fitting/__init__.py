"""Tracking fits: the initial state and moment nodes whose simulation tracks a reference (collocation or shooting, IPOPT)."""
from gaitladder.fitting.collocation import (FitOptions, FitResult, default_moment_weight, fit, tracking_cost,
                                            tracking_metrics)

__all__ = ["FitOptions", "FitResult", "default_moment_weight", "fit", "tracking_cost", "tracking_metrics"]
