"""Mesh continuation: a failed cold solve retried from the optimum on half the intervals.

The same problem is solved on a grid of N // 2 intervals (by the solve that made the
attempts, ``Attempts.resolve``: :func:`ocp.solver.solve` itself, so recursively, down to
:data:`MESH_MIN_INTERVALS`; this module imports no solver), from the same baseline;
its re-simulated optimum then starts the fine grid, with the objective scaled as in
the cold attempt, so both attempts solve the same NLP. Measured on the random paths of
``benchmarks/bench_success.py``: where the cold N = 100 solve failed, the N = 50 one
converged. Not used with co-design.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .guess import guess_from_simulation

__all__ = ["MESH_MIN_INTERVALS", "mesh_continuation"]

#: Fewest intervals of a coarse grid: a grid of N intervals falls back on N // 2 only
#: if N // 2 is at least this.
MESH_MIN_INTERVALS = 20


def mesh_continuation(at, sol, info):
    """The fallback (see the module docstring); returns the (solution, info) to keep."""
    T, o = at.T, at.options
    coarse_n = T.N // 2
    if not (o.mesh and coarse_n >= MESH_MIN_INTERVALS and not T.nd):
        return sol, info
    at.say(f"not converged: mesh continuation from {coarse_n} intervals")
    coarse = at.resolve(at.problem, dataclasses.replace(T.tr, intervals=coarse_n),
                   o.replace(max_wall_time=o.max_wall_time - at.spent),
                   baseline=at.baseline, model=at.model)
    csm = coarse.summary
    at.log.append({"start": f"coarse grid of {coarse_n} intervals ({csm['guess']})",
                   "status": csm["solver_status"], "converged": coarse.success,
                   "iterations": csm["iterations"], "solve_wall_s": csm["solve_wall_time_s"],
                   "constraint_violation": csm["constraint_violation"]})
    if coarse.success and coarse.resim is not None and coarse.resim.success:
        sol_m, info_m = at.run(f"mesh continuation from {coarse_n} intervals",
                               guess_from_simulation(T, coarse.resim))
        if info_m["converged"] or not np.isfinite(info["constraint_violation"]):
            return sol_m, info_m
    return sol, info
