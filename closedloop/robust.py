"""Robust optimal profiles: a corridor back-off found from the closed loop's errors.

An optimal profile rides the corridor's edge wherever the corridor is active, so any
tracking error leaves it. :func:`robust_profile` plans in a corridor narrowed by a
back-off and finds the back-off from the closed-loop error distribution
(constraint tightening by the observed quantile, as in stochastic MPC):

1. plan in the corridor ``tolerance - b`` (start: b = 0);
2. track the profile with its LQR (:func:`closedloop.tracking.run_lqr`) on each *tuning*
   sample (the truth drawn from the stated uncertainty);
3. measure each run's excess over the corridor it was planned in, max_t |e_y(t)| -
   (tolerance - b), and take its ``probability`` quantile q, the split-conformal one
   (:func:`conformal_quantile`: for a fresh sample exchangeable with the tuning ones,
   P(excess <= q) >= probability whatever the distribution, where the empirical
   quantile of few samples falls short);
4. stop when q <= b: this profile's back-off covers its own quantile, so a fresh run
   stays inside the full corridor with at least the stated probability; else set
   b = q and plan again (at most ``iterations`` plans).

The answer is then checked on *fresh* samples, drawn with another seed, that were not
used to tune it: the share of them the LQR keeps inside the full corridor is the
reported probability. :func:`trade_curve` gives the price: the optimum's slip energy
against the in-corridor share, over planning margins.

The samples are :class:`~ocp.problem.Problem` instances of the truth (the problem's path
and corridor, other vehicle parameters or speed); the caller draws them
(:class:`~atvsteer.studies.montecarlo.MonteCarlo` in a scenario's ``[robustness]``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from atvsteer.dynamics.model import Model, build_model
from atvsteer.ocp.disturbance import Disturbance
from atvsteer.ocp.problem import Problem
from atvsteer.ocp.solver import OcpResult, run_metrics, solve

from .metrics import tracking_metrics
from .tracking import LqrWeights, Reference, reference_from, run_lqr

if TYPE_CHECKING:
    from atvsteer.ocp.options import SolveOptions
    from atvsteer.ocp.transcription import MultipleShooting

__all__ = ["RobustOptions", "RobustResult", "robust_profile", "trade_curve",
           "lqr_share", "conformal_quantile"]


@dataclasses.dataclass(frozen=True)
class RobustOptions:
    """Settings of :func:`robust_profile`.

    Attributes
    ----------
    probability : float
        Stated probability of staying inside the corridor, in (0.5, 1).
    iterations : int
        Most plans made.
    max_backoff : float
        Largest back-off, as a share of the corridor half-width.
    """

    probability: float = 0.95
    iterations: int = 4
    max_backoff: float = 0.6

    def __post_init__(self):
        if not (isinstance(self.probability, (int, float)) and 0.5 < self.probability < 1):
            raise ValueError(f"probability = {self.probability!r}: must lie in (0.5, 1)")
        if not (isinstance(self.iterations, int) and 1 <= self.iterations <= 20):
            raise ValueError(f"iterations = {self.iterations!r}: an integer in [1, 20]")
        if not (isinstance(self.max_backoff, (int, float)) and 0 < self.max_backoff < 1):
            raise ValueError(f"max_backoff = {self.max_backoff!r}: must lie in (0, 1)")


@dataclasses.dataclass
class RobustResult:
    """A robust profile and how it was found.

    Attributes
    ----------
    optimal : OcpResult
        The last plan (in the corridor narrowed by ``backoff_m``).
    reference : Reference or None
        Its profile and LQR gains (None if the plan failed).
    backoff_m : float
        The back-off, m.
    history : list of dict
        Per plan: ``backoff_m``, ``slip_J`` (the plan's optimum), ``quantile_m`` (the
        conformal quantile of the excess on the tuning samples), ``tuning_in_corridor``.
    check_in_corridor : float
        Share of the fresh samples kept inside the corridor.
    check_samples : int
    success : bool
        Whether the fresh samples stayed inside with at least the stated probability.
    """

    optimal: OcpResult
    reference: Reference | None
    backoff_m: float
    history: list
    check_in_corridor: float
    check_samples: int
    success: bool


def conformal_quantile(values, probability: float) -> float:
    """The ceil((n + 1) p)-th smallest of n values (the largest if that exceeds n).

    The split-conformal quantile: a fresh sample exchangeable with the n is at most it
    with probability >= p, for any distribution (Vovk et al. 2005), where the plain
    empirical quantile falls short on few samples.
    """
    v = np.sort(np.asarray(values, float))
    if not len(v) or not np.all(np.isfinite(v)):
        return math.inf
    k = min(math.ceil((len(v) + 1) * probability), len(v))
    return float(v[k - 1])


def lqr_share(ref: Reference, samples, model: Model, disturbance=None,
              planned: float | None = None):
    """Track ``ref`` by its LQR on each sample: (in-corridor flags, excesses, metrics).

    A run's excess is its peak |e_y| beyond the corridor ``planned`` (m) the profile was
    planned in, max_t |e_y(t)| - planned (negative inside it; infinite for a run that
    did not reach the end); default ``planned``: each sample's own corridor.
    """
    inside, exc, mets = [], [], []
    for pr in samples:
        plant = None if disturbance is None or disturbance.empty else \
            disturbance.plant(pr.vehicle, model)
        run = run_lqr(pr, model, ref, model.p_value(pr.vehicle), plant=plant)
        met = tracking_metrics(run, pr)
        inside.append(bool(met["in_corridor"] and met["reached_end"]))
        edge = pr.tolerance if planned is None else planned
        exc.append(met["max_abs_e_y_m"] - edge if run.success else math.inf)
        mets.append(met)
    return np.array(inside), np.array(exc), mets


def _plan(problem: Problem, backoff: float, transcription, options, model, weights):
    plan = dataclasses.replace(problem, tolerance=problem.tolerance - backoff)
    res = solve(plan, transcription, options, model=model)
    ref = reference_from(res, plan, model, weights) if res.success else None
    slip = run_metrics(res.resim, plan, plan.vehicle.total_weight)["slip"] \
        if res.success and res.resim is not None else math.nan
    return res, ref, slip


def robust_profile(problem: Problem, tuning: Sequence[Problem], check: Sequence[Problem],
                   transcription: MultipleShooting | None = None,
                   options: SolveOptions | None = None,
                   robust: RobustOptions = RobustOptions(), *,
                   weights: LqrWeights = LqrWeights(), model: Model | None = None,
                   disturbance: Disturbance | None = None,
                   progress: Callable[[str], object] | None = None) -> RobustResult:
    """The robust profile of ``problem`` over the ``tuning`` samples, checked on ``check``.

    See the module docstring. ``tuning`` and ``check`` are lists of truth problems;
    ``disturbance`` acts on every run's plant.
    """
    say = progress or (lambda stage: None)
    model = model or build_model(problem.vehicle)
    tol, p = problem.tolerance, robust.probability
    b, history = 0.0, []
    res: OcpResult | None = None
    ref: Reference | None = None
    for it in range(robust.iterations):
        say(f"robust profile: plan {it + 1} with a back-off of {b * 100:.2f} cm")
        res, ref, slip = _plan(problem, b, transcription, options, model, weights)
        if ref is None:
            history.append({"backoff_m": b, "slip_J": math.nan, "quantile_m": math.nan,
                            "tuning_in_corridor": math.nan})
            break
        inside, excess, _ = lqr_share(ref, tuning, model, disturbance, tol - b)
        q = conformal_quantile(excess, p)
        history.append({"backoff_m": b, "slip_J": slip, "quantile_m": q,
                        "tuning_in_corridor": float(inside.mean())})
        if q <= b:  # this profile's back-off covers its own quantile: done
            break
        b = min(q, robust.max_backoff * tol)
    assert res is not None  # iterations >= 1
    if ref is None:
        return RobustResult(res, None, b, history, math.nan, len(check), False)
    say(f"robust profile: checking on {len(check)} fresh samples")
    inside, _, _ = lqr_share(ref, check, model, disturbance)
    share = float(inside.mean()) if len(inside) else math.nan
    return RobustResult(res, ref, history[-1]["backoff_m"], history, share, len(check),
                        bool(share >= p))


def trade_curve(problem: Problem, check: Sequence[Problem], backoffs: Sequence[float],
                transcription: MultipleShooting | None = None,
                options: SolveOptions | None = None, *,
                weights: LqrWeights = LqrWeights(), model: Model | None = None,
                disturbance: Disturbance | None = None,
                progress: Callable[[str], object] | None = None) -> list[dict]:
    """The planned optimum against the in-corridor share, one row per back-off (m).

    Row: ``backoff_m``, ``margin`` (its share of the half-width), ``objective`` (the
    optimum's re-simulated slip energy, J; nan where the plan failed), ``in_corridor``
    (share of ``check`` the LQR kept inside), ``p95_max_abs_e_y_m``.
    """
    say = progress or (lambda stage: None)
    model = model or build_model(problem.vehicle)
    rows = []
    for b in backoffs:
        say(f"trade curve: back-off {b * 100:.2f} cm")
        res, ref, slip = _plan(problem, b, transcription, options, model, weights)
        if ref is None:
            rows.append({"backoff_m": b, "margin": b / problem.tolerance,
                         "objective": math.nan, "in_corridor": math.nan,
                         "p95_max_abs_e_y_m": math.nan})
            continue
        inside, _, mets = lqr_share(ref, check, model, disturbance)
        e = np.array([m["max_abs_e_y_m"] for m in mets])
        rows.append({"backoff_m": b, "margin": b / problem.tolerance, "objective": slip,
                     "in_corridor": float(inside.mean()),
                     "p95_max_abs_e_y_m": float(np.percentile(e, 95))})
    return rows
