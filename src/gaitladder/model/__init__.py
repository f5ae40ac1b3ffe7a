"""Model descriptions: segments, phases, contacts and events as plain data; anthropometry; the ladder of models."""
from gaitladder.model.description import (FootContact, ModelDescription, Phase, Segment, Transition,
                                          MODEL_NUMBERS, MODEL_TITLES, PAPER_SUBJECT, build_model)

__all__ = ["FootContact", "ModelDescription", "Phase", "Segment", "Transition", "MODEL_NUMBERS", "MODEL_TITLES",
           "PAPER_SUBJECT", "build_model"]
