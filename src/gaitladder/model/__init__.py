"""Model descriptions: segments, phases, contacts and events as plain data; anthropometry; the ladder of models."""
from gaitladder.model.description import (Contact, FootContact, ModelDescription, Phase, Segment, Transition)
from gaitladder.model.events import EVENTS, EventSpec
from gaitladder.model.ladder import MODEL_NUMBERS, MODEL_TITLES, PAPER_SUBJECT, RUNGS, Rung, build_model

__all__ = ["Contact", "FootContact", "ModelDescription", "Phase", "Segment", "Transition", "EVENTS", "EventSpec",
           "MODEL_NUMBERS", "MODEL_TITLES", "PAPER_SUBJECT", "RUNGS", "Rung", "build_model"]
