"""Layouts compared on one task: each steered optimally, each with its baseline.

:func:`compare` takes one problem per layout (same path, speed, corridor, objective),
checks each layout's no-slip reach, solves it, and returns a :class:`Comparison`: one
row per layout and input kind (``optimal`` or ``baseline``), with its status, the
reason when it is not ``ok``, whether the run stayed in the corridor, the start of the
solve (``guess``) and the metrics per unit weight of :func:`~ocp.solver.run_metrics`.
A layout that cannot follow the path gets a row that says why; it never stops the
comparison.

Every row within the no-slip reach is attempted: a baseline that cannot drive the
path only changes the optimiser's start (the kinematic guess, :mod:`ocp.guess`).
Statuses: ``ok``; ``infeasible`` (the path asks for a turn beyond the no-slip reach of
:func:`~ocp.problem.check_reach`, a bound no steering within the problem's bounds can
beat, found before solving; or the solver found the problem locally infeasible);
``not_converged`` (the solver stopped without a solution). A failed solve's reason
names the tightest steady turn found (:func:`steady_reach`), a hint, never a verdict.

Winners: per metric, the best ``ok`` optimal row inside its corridor, counted only over
metrics every compared layout can vary and that mean the same for all of them
(:meth:`Comparison.excluded` says which were left out, and why).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from atvsteer.dynamics.mobility import straight_immobile
from atvsteer.dynamics.model import build_model
from atvsteer.dynamics.steady import SteadyReach
from atvsteer.dynamics.structure import DRIVES, STRUCTURES

from .options import SolveOptions
from .problem import PathReachError, Problem, check_reach
from .solver import RESIM_LIMIT, OcpResult, solve
from .transcription import MultipleShooting

__all__ = ["Comparison", "compare", "METRICS", "SOIL_METRICS", "SLOPE_METRICS", "metrics_for",
           "VARIANTS",
           "ALL_VARIANTS",
           "steady_reach", "SteadyReach", "CLAIMED_WINNER", "SINGLE_UNIT"]

#: The layout the paper concludes is best (Watanabe & Kitano 1986: the articulated
#: vehicle steers with the least slip): the claim the comparisons test, named once.
CLAIMED_WINNER = "articulated"

#: The one-unit vehicle the comparisons and the mobility tables measure others against.
SINGLE_UNIT = "single"

def _variants() -> dict[str, tuple[str, str | None]]:
    """The comparison's rows, from the registered structures (:data:`VARIANTS`).

    The structures of the paper's comparison (``Structure.paper``); a train is compared
    in its own study (issue 34).
    """
    paper = {n: st for n, st in STRUCTURES.items() if st.paper}
    fixed = {n: (n, None) for n, st in paper.items() if not st.free}
    towed = {}
    for n, st in paper.items():
        if st.free:  # the unit behind a tow pin may be towed, skid-steered or driven
            first = st.drives[-1]
            for drive in (first, *(d for d in DRIVES if d != first)):
                towed[f"{n}_{drive}"] = (n, drive)
    return {**fixed, **towed}


#: The layout variants a comparison knows: name -> (layout, rear drive or None): each
#: registered structure, and one per drive of the unit behind a free joint (its
#: default first): articulated, single, coupled_free, coupled_differential,
#: coupled_tracks.
VARIANTS = _variants()

#: Every variant a comparison may list: the paper's (:data:`VARIANTS`, the default) and
#: each other registered structure without a free joint under its own name (``train``).
ALL_VARIANTS = {**VARIANTS, **{n: (n, None) for n, st in STRUCTURES.items()
                               if not st.paper and not st.free}}

#: Metrics of a row (all per unit weight or dimensionless) -> (description, better).
METRICS = {
    "slip_energy_per_weight_m": ("slip energy / total weight (J/N)", "lower"),
    "torque": ("integral of sum (F/G)^2 over the tracks (s)", "lower"),
    "peak_FG": ("peak |F|/G of a track", "lower"),
    "peak_dF_FG": ("peak |F2 - F1|/G of a unit", "lower"),
    "steering_effort_s": ("steering effort, integral of (M / (G L))^2 (s)", "lower"),
    "min_load_per_wheel_load": ("smallest road-wheel load / mean wheel load", "higher"),
    "time": ("time to the end of the path (s)", "lower"),
    "energy_per_weight_m": ("sprocket work / total weight (J/N)", "lower"),
}

#: Metrics the soil model adds (docs/model.md section 3a).
SOIL_METRICS = {
    "peak_sinkage_m": ("peak sinkage of a track (m)", "lower"),
    "mean_sinkage_m": ("time mean of the deepest track's sinkage (m)", "lower"),
    "peak_compaction_per_weight": ("peak compaction resistance / total weight", "lower"),
}


#: Metrics ground that is not level adds (docs/model.md section 4a).
SLOPE_METRICS = {
    "peak_load_transfer": ("peak load-transfer ratio of a unit", "lower"),
}


def metrics_for(problems) -> dict:
    """The metrics of a comparison of ``problems`` (name -> description, better)."""
    soil = any(pr.vehicle.terrain.is_soil for pr in problems)
    slope = any(not pr.vehicle.ground.is_level for pr in problems)
    return {**METRICS, **(SOIL_METRICS if soil else {}), **(SLOPE_METRICS if slope else {})}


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
    fixed: dict = dataclasses.field(default_factory=dict)
    torques: dict = dataclasses.field(default_factory=dict)
    #: the metrics of the rows: :data:`METRICS`, and :data:`SOIL_METRICS` on soil
    metrics: dict = dataclasses.field(default_factory=lambda: dict(METRICS))

    def _good(self) -> list:
        return [r for r in self.rows if r["kind"] == "optimal" and r["status"] == "ok"
                and r["in_corridor"]]

    def excluded(self) -> dict:
        """Metrics that decide no winner here: metric -> why (in words).

        A metric that one of the compared layouts fixes by construction
        (:meth:`~ocp.layouts.LayoutSpec.fixed_metrics`), and the steering effort where
        the compared layouts' steering torques are different quantities.
        """
        names = [r["layout"] for r in self._good()]
        out: dict[str, str] = {}
        for n in names:
            for m, why in self.fixed.get(n, {}).items():
                out.setdefault(m, why)
        kinds = {str(self.torques.get(n)) for n in names}
        if len(kinds) > 1:
            out["steering_effort_s"] = ("it sets " + " against ".join(sorted(kinds)) +
                                        ": different quantities")
        return out

    def winners(self) -> dict:
        """Per metric that is not :meth:`excluded`: the best ``ok`` optimal row's layout.

        Only rows inside their corridor count.
        """
        good, skip = self._good(), self.excluded()
        out = {}
        for m, (_, better) in self.metrics.items():
            vals = [(r[m], r["layout"]) for r in good if np.isfinite(r[m])]
            if vals and m not in skip:
                out[m] = (min if better == "lower" else max)(vals)[1]
        return out


#: Hitch angles (fractions of the layout's bound) that start the steady search.
_STARTS = np.linspace(-1.0, 1.0, 9)


def steady_reach(problem: Problem, model, steps: int = 40) -> SteadyReach:
    """The smallest steady turning radius of the front CG within the layout's bounds.

    The inputs from straight running to the layout's steering bound
    (:meth:`~ocp.layouts.LayoutSpec.steady_sweep`, ``steps`` of them) are searched by
    :meth:`~dynamics.steady.SteadySolver.tightest`: at each, every steady turn that
    Newton finds from the kinematic guess and, for a hitch angle that is an unknown,
    nine starts across its bound, that exists (``ok`` or ``unstable``) and keeps the
    model states within the layout's bounds (the hitch angle within ``hitch_max``);
    the smallest radius, refined between its neighbouring inputs, wins. The one
    search behind every "smallest steady turn" the tool reports (a comparison's
    hints, the soft-ground mobility table). A search, not a proof: a turn it does not
    find may exist, so a comparison uses it as a hint, never as a reason to skip a
    solve.
    """
    from atvsteer.dynamics.steady import SteadySolver

    solver = SteadySolver(model, problem.speed, vehicle=problem.vehicle)
    values, what = problem.spec.steady_sweep(problem, steps)
    lay = problem.spec.variables(problem, model)
    bounded = [(k, lay.lower[n], lay.upper[n]) for k, n in enumerate(model.state_names)
               if n in lay.variables and n in lay.model_states]
    hitch = lay.upper.get("zeta", 0.0) if model.vehicle.structure.jointed else 0.0
    starts = _STARTS * (hitch if math.isfinite(hitch) else 1.0)
    return solver.tightest(list(values), list(starts), bounded, what)


def _row(layout, kind, status, reason, metrics=None, tol=math.nan, objective=math.nan,
         slack=1e-6, guess="", names=tuple(METRICS)):
    row = {"layout": layout, "kind": kind, "status": status, "reason": reason,
           "in_corridor": False, "max_dev_m": math.nan, "objective": objective,
           "guess": guess}
    row.update(dict.fromkeys(names, math.nan))
    if metrics:
        dev = metrics.get("max_corridor_deviation_m", math.nan)
        row["max_dev_m"] = dev
        row["in_corridor"] = bool(dev <= tol * (1 + slack))
        row.update({m: metrics[m] for m in names})
    return row


def compare(problems: dict, transcription: MultipleShooting | None = None,
            options: SolveOptions | None = None, *,
            progress: Callable[[str], object] | None = None) -> Comparison:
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
    rows, results, fixed, torques = [], {}, {}, {}
    metrics = metrics_for(problems.values())
    names = tuple(metrics)
    for name, pr in problems.items():
        say(name)
        tol = pr.tolerance
        fixed[name] = pr.spec.fixed_metrics(pr)
        torques[name] = pr.spec.steering_torque_name
        try:
            check_reach(pr)
        except PathReachError as err:
            rows += [_row(name, k, "infeasible", str(err), names=names)
                     for k in ("optimal", "baseline")]
            continue
        model = build_model(pr.vehicle)
        stuck = (straight_immobile(model, model.p_value(pr.vehicle), pr.speed)
                 if pr.vehicle.terrain.is_soil else None)
        if stuck is not None:  # an exhaustive check: no slip carries even straight running
            rows += [_row(name, k, "immobile", stuck, names=names)
                     for k in ("optimal", "baseline")]
            continue
        # the baseline rows need the baseline run, whatever the options say
        res: OcpResult = solve(pr, transcription, (options or SolveOptions()).replace(
            baseline=True), model=model)
        results[name] = res
        sm = res.summary
        if res.success:
            status, reason = "ok", ""
        else:
            hint = steady_reach(pr, model).text()
            if sm["solver_status"] == "Infeasible_Problem_Detected":
                status = "infeasible"
                reason = ("the solver found no profile that keeps the corridor (IPOPT: "
                          f"locally infeasible, from the {sm['guess']} guess); {hint}")
            else:
                status, reason = "not_converged", (f"{sm['status']} (from the {sm['guess']} "
                                                   f"guess); {hint}")
        ob = sm["objective"]
        # the re-simulation may differ from the nodes by up to RESIM_LIMIT of the corridor
        bogged = res.resim.stats.get("immobile") if res.resim is not None else None
        if res.success and bogged:  # the optimum's own controls bog the plant down
            status, reason = "immobile", f"the re-simulated optimum {bogged}"
        rows.append(_row(name, "optimal", status, reason, sm["optimal"] or None, tol,
                         ob["value_resim"], slack=RESIM_LIMIT, guess=sm["guess"],
                         names=names))
        base = res.baseline
        assert base is not None  # solved with baseline=True
        if sm["baseline_reached_end"]:
            dev_b = sm["baseline"].get("max_corridor_deviation_m", math.nan)
            b_reason = "" if dev_b <= tol * (1 + 1e-6) else (
                f"left the corridor by {dev_b - tol:.3g} m")
            b_stuck = base.stats.get("immobile")
            rows.append(_row(name, "baseline", "immobile" if b_stuck else "ok",
                             f"the baseline {b_stuck}" if b_stuck else b_reason,
                             sm["baseline"], tol, ob["value_baseline"], names=names))
        else:  # its metrics cover part of the path only: no numbers
            b_stuck = base.stats.get("immobile")
            rows.append(_row(name, "baseline", "not_converged",
                             f"the baseline did not drive the whole path: "
                             f"{b_stuck or base.stats.get('message')}", names=names))
        if status != "ok":  # a failed optimum: its numbers are no solution
            rows[-2].update(dict.fromkeys(names, math.nan), objective=math.nan)
    return Comparison(rows, results, fixed, torques, metrics)
