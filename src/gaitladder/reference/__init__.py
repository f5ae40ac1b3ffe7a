"""Reference data: Winter's gait table (or a user's), its conversion to each model's reference, markers, the paper's numbers."""
from gaitladder.reference.gait_table import GaitTable, ModelReference, load_gait_table, load_winter1991, model_reference

__all__ = ["GaitTable", "ModelReference", "load_gait_table", "load_winter1991", "model_reference"]
