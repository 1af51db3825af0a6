"""Layouts compared on one task: each steered optimally, each with its baseline.

:func:`compare` takes one problem per layout (same path, speed, corridor, objective),
checks each layout's reach, solves it, and returns a :class:`Comparison`: one row per
layout and input kind (``optimal`` or ``baseline``), with its status, the reason when it
is not ``ok``, whether the run stayed in the corridor, and the metrics per unit weight
of :func:`~ocp.solver.run_metrics`. A layout that cannot follow the path gets a row that
says why; it never stops the comparison.

Statuses: ``ok``; ``infeasible`` (the path asks for a turn beyond the layout's reach,
found before solving: the no-slip reach of :func:`~ocp.problem.check_reach`, or for a
skid-steered or articulated vehicle the smallest steady turning radius of the steady
solver within the steering bound; or the solver found the problem locally infeasible);
``not_converged`` (the solver stopped without a solution, or the baseline controller
could not drive the path, so there was no initial guess).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from atvsteer.dynamics.model import build_model

from .options import SolveOptions
from .problem import PathReachError, Problem, check_reach, windowed_curvature
from .solver import RESIM_LIMIT, BaselineError, OcpResult, run_metrics, solve
from .transcription import MultipleShooting

__all__ = ["Comparison", "compare", "METRICS", "VARIANTS", "steady_reach"]

#: The layout variants a comparison knows: name -> (layout, rear drive or None).
VARIANTS = {"articulated": ("articulated", None), "single": ("single", None),
            "coupled_free": ("coupled", "free"),
            "coupled_differential": ("coupled", "differential"),
            "coupled_tracks": ("coupled", "tracks")}

#: Metrics of a row (all per unit weight or dimensionless) -> (description, better).
METRICS = {
    "slip_energy_per_weight_m": ("slip energy / total weight (J/N)", "lower"),
    "torque": ("integral of sum (F/G)^2 over the tracks (s)", "lower"),
    "peak_FG": ("peak |F|/G of a track", "lower"),
    "peak_dF_FG": ("peak |F2 - F1|/G of a unit", "lower"),
    "steering_effort_s": ("steering effort, integral of (M / (G L))^2 (s)", "lower"),
    "min_load_per_wheel_load": ("smallest road-wheel load / mean wheel load", "higher"),
    "time": ("time to the end of the path (s)", "lower"),
}


@dataclasses.dataclass
class Comparison:
    """The rows of a comparison and the optimal-steering results behind them.

    Attributes
    ----------
    rows : list of dict
        One per layout and kind: ``layout``, ``kind``, ``status``, ``reason``,
        ``in_corridor``, ``max_dev_m``, ``objective`` (the problem's objective, each
        term divided by the layout's own baseline value) and the :data:`METRICS`.
    results : dict of str to OcpResult
        The optimal-steering result of each layout that was solved.
    """

    rows: list
    results: dict

    def winners(self) -> dict:
        """Per metric: the layout of the best ``ok`` optimal row inside its corridor."""
        good = [r for r in self.rows if r["kind"] == "optimal" and r["status"] == "ok"
                and r["in_corridor"]]
        out = {}
        for m, (_, better) in METRICS.items():
            vals = [(r[m], r["layout"]) for r in good if np.isfinite(r[m])]
            if vals:
                out[m] = (min if better == "lower" else max)(vals)[1]
        return out


def steady_reach(problem: Problem, model, steps: int = 40) -> tuple[float, str]:
    """Smallest steady turning radius of the front CG within the steering bound, m.

    Sweeps the steady solver from straight running to the layout's steering bound
    (:meth:`~ocp.layouts.LayoutSpec.steady_sweep`) and keeps the smallest radius
    of a steady turn that exists (``ok`` or ``unstable``). Returns (radius, what was
    swept); the radius is ``inf`` if no steady turn was found.
    """
    from atvsteer.dynamics.steady import SteadySolver

    solver = SteadySolver(model, problem.speed)
    values, what = problem.spec.steady_sweep(problem, steps)
    radii = [p.outputs["turn_radius_front"] for p in solver.sweep(values)
             if p.status in ("ok", "unstable")]
    return (min(radii) if radii else math.inf), what


def _path_radius(problem: Problem) -> float:
    """Smallest radius of the path averaged over one contact length, m (as check_reach)."""
    return 1 / max(float(np.max(windowed_curvature(problem))), 1e-12)


def _row(layout, kind, status, reason, metrics=None, tol=math.nan, objective=math.nan,
         slack=1e-6):
    row = {"layout": layout, "kind": kind, "status": status, "reason": reason,
           "in_corridor": False, "max_dev_m": math.nan, "objective": objective}
    row.update(dict.fromkeys(METRICS, math.nan))
    if metrics:
        dev = metrics.get("max_corridor_deviation_m", math.nan)
        row["max_dev_m"] = dev
        row["in_corridor"] = bool(dev <= tol * (1 + slack))
        row.update({m: metrics[m] for m in METRICS})
    return row


def compare(problems: dict, transcription: MultipleShooting | None = None,
            options: SolveOptions | None = None, *, progress=None) -> Comparison:
    """Solve each layout's problem and tabulate optimal and baseline runs.

    Parameters
    ----------
    problems : dict of str to Problem
        Layout variant name (see :data:`VARIANTS`) -> its problem; the same path,
        speed, corridor and objective for all.
    transcription : MultipleShooting, optional
        The same for every layout (default 100 intervals).
    options : SolveOptions, optional
        How every layout is solved (solver, caps, baseline controller, ...), the same
        for all.
    progress : callable, optional
        ``progress(text)`` as each layout starts.
    """
    say = progress or (lambda text: None)
    rows, results = [], {}
    for name, pr in problems.items():
        say(name)
        tol = pr.tolerance
        try:
            check_reach(pr)
        except PathReachError as err:
            rows += [_row(name, k, "infeasible", str(err)) for k in ("optimal", "baseline")]
            continue
        model = build_model(pr.vehicle)
        r_steady, what = steady_reach(pr, model)
        r_path = _path_radius(pr)
        if r_steady > r_path + 4 * tol:
            why = (f"the path's radius {r_path:.3g} m is below the smallest steady turning "
                   f"radius {r_steady:.3g} m of this layout ({what}, steady solver), even "
                   f"cutting inside the +-{tol:g} m corridor")
            rows += [_row(name, k, "infeasible", why) for k in ("optimal", "baseline")]
            continue
        try:
            res: OcpResult = solve(pr, transcription, options, model=model)
        except BaselineError as err:
            base_m = run_metrics(err.baseline, pr, pr.vehicle.total_weight)
            why = f"{err}: no initial guess"
            rows.append(_row(name, "optimal", "not_converged", why))
            rows.append(_row(name, "baseline", "not_converged",
                             str(err.baseline.stats.get("message")), base_m, tol))
            continue
        results[name] = res
        sm = res.summary
        if res.success:
            status, reason = "ok", ""
        elif sm["solver_status"] == "Infeasible_Problem_Detected":
            status = "infeasible"
            reason = ("the solver found no profile that keeps the corridor (IPOPT: locally "
                      "infeasible)")
        else:
            status, reason = "not_converged", sm["status"]
        ob = sm["objective"]
        # the re-simulation may differ from the nodes by up to RESIM_LIMIT of the corridor
        rows.append(_row(name, "optimal", status, reason, sm["optimal"] or None, tol,
                         ob["value_resim"], slack=RESIM_LIMIT))
        dev_b = sm["baseline"].get("max_corridor_deviation_m", math.nan)
        b_reason = "" if dev_b <= tol * (1 + 1e-6) else (
            f"left the corridor by {dev_b - tol:.3g} m")
        rows.append(_row(name, "baseline", "ok", b_reason, sm["baseline"], tol,
                         ob["value_baseline"]))
        if status != "ok":  # a failed optimum: its numbers are no solution
            rows[-2].update(dict.fromkeys(METRICS, math.nan), objective=math.nan)
    return Comparison(rows, results)
