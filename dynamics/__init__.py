"""Plane-motion models of articulated, coupled and single tracked vehicles.

Parameters and presets (:mod:`dynamics.params`), the symbolic model
(:mod:`dynamics.model`), input programs (:mod:`dynamics.programs`), the simulator
(:mod:`dynamics.simulate`), steady turning (:mod:`dynamics.steady`) and plots
(:mod:`dynamics.plots`, imported on demand: it loads matplotlib).
"""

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
from .programs import Program, constant, ramp_hold, track_ramp
from .simulate import SimResult, initial_state, simulate, simulate_zoh, summary
from .steady import SteadyPoint, SteadySolver, kinematic_radius, track_speeds

__all__ = [
    "ASSUMED",
    "PRESETS",
    "STATE_NAMES",
    "JointParams",
    "Model",
    "Program",
    "SimResult",
    "SmoothingParams",
    "SteadyPoint",
    "SteadySolver",
    "TerrainParams",
    "UnitParams",
    "Vehicle",
    "build_model",
    "constant",
    "initial_state",
    "kinematic_radius",
    "preset_sections",
    "ramp_hold",
    "simulate",
    "simulate_zoh",
    "summary",
    "track_ramp",
    "track_speeds",
    "vehicle_from_preset",
]
