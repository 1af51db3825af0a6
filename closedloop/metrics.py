"""What a closed-loop run scores: its corridor and energy figures.

One module below the strategies (:mod:`closedloop.tracking`, :mod:`closedloop.mpc`,
:mod:`closedloop.robust`), so that each scores a run the same way and none imports
another for it.
"""

from __future__ import annotations

import numpy as np

from atvsteer.dynamics.simulate import SimResult
from atvsteer.ocp.problem import Problem
from atvsteer.ocp.solver import run_metrics

__all__ = ["tracking_metrics"]


def tracking_metrics(run: SimResult, problem: Problem) -> dict:
    """Corridor and energy figures of one run (plain floats).

    ``max_abs_e_y_m``, ``p95_abs_e_y_m`` (95th percentile of |e_y| over the run's
    samples, in time), ``outside_share`` (share of the run's time outside the corridor),
    ``in_corridor``, ``reached_end``, and :func:`ocp.solver.run_metrics` (slip energy,
    peak sprocket force, ...).
    """
    e = np.abs(run["e_y"])
    t = run.t
    tol = problem.tolerance
    dt = np.diff(t)
    out_t = float(np.sum(dt * ((e[1:] > tol) | (e[:-1] > tol)))) if len(t) > 1 else 0.0
    m = run_metrics(run, problem, problem.vehicle.total_weight)
    m.update({"max_abs_e_y_m": float(np.max(e)),
              "p95_abs_e_y_m": float(np.percentile(e, 95)),
              "outside_share": out_t / float(t[-1] - t[0]) if len(t) > 1 else 0.0,
              "in_corridor": bool(np.max(e) <= tol * (1 + 1e-6)),
              "reached_end": bool(run.success),
              "final_s_m": float(run["s_path"][-1])})
    return m
