"""Plane-motion models of articulated, coupled and single tracked vehicles."""

from .model import STATE_NAMES, Model, build_model
from .params import (
    ASSUMED,
    PRESETS,
    JointParams,
    SmoothingParams,
    TerrainParams,
    UnitParams,
    Vehicle,
    preset_sections,
    vehicle_from_preset,
)

__all__ = [
    "ASSUMED",
    "PRESETS",
    "STATE_NAMES",
    "JointParams",
    "Model",
    "SmoothingParams",
    "TerrainParams",
    "UnitParams",
    "Vehicle",
    "build_model",
    "preset_sections",
    "vehicle_from_preset",
]
