"""Optimal steering: path-following optimal control by direct multiple shooting.

The problem (:class:`Problem`: path, objective, bounds) is kept apart from its
transcription (:class:`MultipleShooting`: intervals, Radau IIA steps); :func:`solve`
joins them, starts from the pure-pursuit baseline (:func:`run_baseline`) and checks the
answer by re-simulation. Each layout's states, controls and bounds are named in
:mod:`ocp.layouts`; :func:`compare` steers every layout optimally on one task.
:mod:`ocp.tracking` closes the loop around an optimal profile (a path-scheduled LQR,
:func:`plan_and_track`), in the sampled-data loop of :func:`drive`. Plots are in
:mod:`ocp.plots` and :mod:`ocp.tracking_plots` (imported on demand).
"""

from .baseline import PurePursuit, run_baseline, zeta_for_curvature
from .compare import METRICS, VARIANTS, Comparison, compare
from .drive import Observation, drive
from .layouts import Layout, layout_for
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
from .solver import BaselineError, OcpResult, make_solver, solve
from .tracking import (
    STRATEGIES,
    LqrWeights,
    Reference,
    TrackResult,
    plan_and_track,
    reference_from,
    run_lqr,
    run_open_loop,
    track,
    tracking_metrics,
)
from .transcription import MultipleShooting, Transcribed

__all__ = [
    "STRATEGIES",
    "LqrWeights",
    "Observation",
    "Reference",
    "TrackResult",
    "drive",
    "plan_and_track",
    "reference_from",
    "run_lqr",
    "run_open_loop",
    "track",
    "tracking_metrics",
    "METRICS",
    "VARIANTS",
    "BaselineError",
    "Comparison",
    "Layout",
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
