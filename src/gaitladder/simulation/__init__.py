"""Forward simulation: integrate a description's equations through its phases and events."""
from gaitladder.simulation.simulator import (SAMPLE_INTERVAL_S, Event, InitialState, SimulationResult, SimWarning,
                                             default_tolerances, simulate)

__all__ = ["SAMPLE_INTERVAL_S", "Event", "InitialState", "SimulationResult", "SimWarning", "default_tolerances",
           "simulate"]
