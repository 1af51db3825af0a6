"""Plane-motion models of articulated, coupled and single tracked vehicles.

The vehicle's structure (:mod:`dynamics.structure`: its units, joints and drives),
parameters and presets (:mod:`dynamics.params`), the ground's geometry
(:mod:`dynamics.ground`: level, a plane, a height map), the symbolic model
(:mod:`dynamics.model`), input programs (:mod:`dynamics.programs`), the simulator
(:mod:`dynamics.simulate`; on a slope the statuses of :mod:`dynamics.stability`), steady
turning (:mod:`dynamics.steady`; turns on a slope, :mod:`dynamics.slopeturn`), the
linearised steering response (:mod:`dynamics.linear`, :mod:`dynamics.response`;
python-control is imported when a state-space model is made) and plots (:mod:`dynamics.plots`,
:mod:`dynamics.response_plots`, imported on demand: they load matplotlib).
"""

from .ground import Feature, GroundParams, HeightGrid, read_height_grid
from .linear import (
    OperatingPoint,
    linearize,
    modes,
    operating_point,
    steady_gain,
    steering_tf,
    step_comparison,
)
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
from .response import ResponseSweep, response_sweep
from .simulate import SimResult, initial_state, simulate, simulate_zoh, summary
from .steady import SteadyPoint, SteadySolver, kinematic_radius, track_speeds
from .structure import STRUCTURES, JointSpec, Structure, structure_of

__all__ = [
    "STRUCTURES",
    "JointSpec",
    "Structure",
    "structure_of",
    "ASSUMED",
    "Feature",
    "GroundParams",
    "HeightGrid",
    "read_height_grid",
    "PRESETS",
    "STATE_NAMES",
    "JointParams",
    "Model",
    "OperatingPoint",
    "ResponseSweep",
    "linearize",
    "modes",
    "operating_point",
    "response_sweep",
    "steady_gain",
    "steering_tf",
    "step_comparison",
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
