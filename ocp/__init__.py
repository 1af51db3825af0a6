"""Optimal steering: path-following optimal control by direct multiple shooting.

The problem (:class:`Problem`: path, objective, bounds) is kept apart from its
transcription (:class:`MultipleShooting`: intervals, Radau IIA steps); :func:`solve`
joins them, starts from the pure-pursuit baseline (:func:`run_baseline`) and checks the
answer by re-simulation. Plots are in :mod:`ocp.plots` (imported on demand).
"""

from .baseline import PurePursuit, run_baseline, zeta_for_curvature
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
from .problem import OBJECTIVES, Problem
from .solver import OcpResult, make_solver, solve
from .transcription import MultipleShooting, Transcribed

__all__ = [
    "OBJECTIVES",
    "PATH_KINDS",
    "MultipleShooting",
    "OcpResult",
    "Path",
    "Problem",
    "PurePursuit",
    "Transcribed",
    "arc",
    "from_segments",
    "from_waypoints",
    "lane_change",
    "make_solver",
    "path_from_spec",
    "run_baseline",
    "solve",
    "straight",
    "turn",
    "zeta_for_curvature",
]
