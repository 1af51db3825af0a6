"""Optimal steering: path-following optimal control by direct multiple shooting.

The problem (:class:`Problem`: path, objective, bounds) is kept apart from its
transcription (:class:`MultipleShooting`: intervals, Radau IIA steps); :func:`solve`
joins them under :class:`SolveOptions`, starts from the pure-pursuit baseline
(:func:`run_baseline`), falls back on the strategies of :mod:`ocp.strategies` and
:mod:`ocp.mesh`, and checks the answer by re-simulation (:class:`OcpSummary`). Each
layout is declared once in :mod:`ocp.layouts` (:class:`LayoutSpec`, :func:`register`);
:func:`compare` steers every layout optimally on one task. The NLP itself
(:mod:`ocp.transcription`, :func:`ocp.strategies.make_solver`) is one level down.
:func:`drive` is the sampled-data loop the baseline drives (closed-loop steering
above it is :mod:`atvsteer.closedloop`). :mod:`ocp.mission` designs one vehicle for every task of
a :class:`Mission` (:func:`solve_mission`: one NLP of every task's steering and the
shared design; :func:`pareto`). Plots are in :mod:`ocp.plots` and
:mod:`ocp.mission_plots` (imported on demand).
"""

from .baseline import PurePursuit, run_baseline, zeta_for_curvature
from .compare import METRICS, VARIANTS, Comparison, compare
from .disturbance import Disturbance, Patch
from .drive import Observation, drive
from .layouts import (
    LAYOUTS,
    ArticulationOptions,
    CoupledOptions,
    Layout,
    LayoutSpec,
    SkidOptions,
    Variable,
    layout_for,
    register,
)
from .mission import DesignVariable, Limit, Mission, MissionResult, Task, pareto, solve_mission
from .options import SolveOptions
from .path import (
    PATH_KINDS,
    Path,
    arc,
    from_segments,
    from_waypoints,
    lane_change,
    path_from_spec,
    straight,
    turn,
)
from .problem import OBJECTIVES, PathReachError, Problem, check_reach, integrands
from .solver import OcpResult, solve
from .summary import Attempt, OcpSummary
from .transcription import MultipleShooting

__all__ = [
    "DesignVariable",
    "Limit",
    "Mission",
    "MissionResult",
    "Task",
    "pareto",
    "solve_mission",
    "Disturbance",
    "Patch",
    "Observation",
    "drive",
    "METRICS",
    "VARIANTS",
    "Comparison",
    "LAYOUTS",
    "Layout",
    "LayoutSpec",
    "ArticulationOptions",
    "SkidOptions",
    "CoupledOptions",
    "Variable",
    "register",
    "SolveOptions",
    "Attempt",
    "OcpSummary",
    "PathReachError",
    "check_reach",
    "compare",
    "integrands",
    "layout_for",
    "OBJECTIVES",
    "PATH_KINDS",
    "MultipleShooting",
    "OcpResult",
    "Path",
    "Problem",
    "PurePursuit",
    "arc",
    "from_segments",
    "from_waypoints",
    "lane_change",
    "path_from_spec",
    "run_baseline",
    "solve",
    "straight",
    "turn",
    "zeta_for_curvature",
]
