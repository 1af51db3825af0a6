"""Model-predictive steering on ground the controller does not know: the runs of a case.

A case is an MPC problem (the plan model, its path, its MPC and estimator settings, the
measurement noise). On it this module runs each of the hidden disturbances
(:data:`DISTURBANCES`, which the controller is not told of) with each of the
estimation options (:data:`ESTIMATORS`):

- ``none``: the window starts from the measurement, planned on the plan model;
- ``observer``: the fixed-gain observer (:attr:`~closedloop.mpc.MpcOptions.measurement_gain`
  0.5), on the plan model;
- ``ekf``, ``mhe``: the online estimators of :mod:`closedloop.estimation` with the
  case's settings, the window planned on their estimate;

and the clairvoyant optimum of each disturbance (the plant's vehicle on the plant's
ground, the patches known to the optimiser, no noise: the reference of "the slip over
the clairvoyant optimum", a decision of issue 36).

The disturbances, an assumption where the issue names them only: **ice**, a patch of
mu0 = 0.3 (the plan assumes 0.7) between 10 and 18 m; **snow**, from 12 m to the end
the friction model's snow (mu0 = 0.4, K = 5, f_r = 0.08: more slip for the same pull
and more motion resistance; the soil model's snow is another model structure, which
a run cannot change to); **payload**: both units 30 % heavier from the start.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

from atvsteer.ocp.disturbance import OUTPUT_NOISE, Disturbance, Patch

if TYPE_CHECKING:
    from atvsteer.closedloop.estimation import EstimatorOptions
    from atvsteer.closedloop.mpc import MpcOptions, MpcResult
    from atvsteer.ocp.options import SolveOptions
    from atvsteer.ocp.problem import Problem
    from atvsteer.ocp.transcription import MultipleShooting

__all__ = ["DISTURBANCES", "ESTIMATORS", "HiddenGround", "CaseSetup", "plant_of", "variant",
           "run_estimator", "clairvoyant", "slip_of", "OBSERVER_GAIN"]

#: The estimation options of the comparison (module docstring).
ESTIMATORS = ("none", "observer", "ekf", "mhe")
#: The fixed-gain observer's gain (MpcOptions' default).
OBSERVER_GAIN = 0.5


@dataclasses.dataclass(frozen=True)
class HiddenGround:
    """A disturbance the controller is not told of.

    Attributes
    ----------
    patches : tuple of Patch
        Where the ground differs (front CG arc length, m).
    mass_factor : float
        The plant's masses over the plan's (both units).
    description : str
        For tables.
    """

    patches: tuple = ()
    mass_factor: float = 1.0
    description: str = ""


#: The hidden disturbances (module docstring).
DISTURBANCES: dict[str, HiddenGround] = {
    "ice": HiddenGround((Patch(10.0, 18.0, {"terrain.mu0": 0.3}),),
                        description="a patch of mu0 = 0.3 from 10 to 18 m"),
    "snow": HiddenGround((Patch(12.0, 1e3, {"terrain.mu0": 0.4, "terrain.slip_constant": 5.0,
                                            "terrain.rolling_resistance": 0.08}),),
                         description="snow from 12 m on (mu0 = 0.4, K = 5, f_r = 0.08)"),
    "payload": HiddenGround(mass_factor=1.3, description="both units 30 % heavier"),
}


@dataclasses.dataclass(frozen=True)
class CaseSetup:
    """A case's MPC problem as the scenario states it (what the workers receive; it pickles).

    Attributes
    ----------
    plan : Problem
        The plan model and the path.
    transcription : MultipleShooting
        Of the nominal solve.
    options : SolveOptions
        Of the nominal solve.
    mpc : MpcOptions
    estimator : EstimatorOptions
        The case's EKF/MHE settings (``kind`` is set per run).
    noise : dict
        The plant's measurement noise (``[disturbance] noise``).
    seed : int
        Its seed.
    """

    plan: Problem
    transcription: MultipleShooting
    options: SolveOptions
    mpc: MpcOptions
    estimator: EstimatorOptions
    noise: dict
    seed: int = 0


def plant_of(case: CaseSetup, ground: str) -> tuple[Problem, Disturbance]:
    """The plant's problem (its vehicle) and its disturbance for a hidden ground.

    Parameters
    ----------
    case : CaseSetup
        The case's MPC problem.
    ground : str
        A key of :data:`DISTURBANCES`.
    """
    from atvsteer.dynamics.params import vehicle_with

    hidden = DISTURBANCES[ground]
    v = case.plan.vehicle
    truth = case.plan
    if hidden.mass_factor != 1.0:
        truth = dataclasses.replace(case.plan, vehicle=vehicle_with(v, {
            f"{u}.mass": hidden.mass_factor * getattr(v, u).mass for u in v.units}))
    return truth, Disturbance(hidden.patches, dict(case.noise), case.seed)


def variant(case: CaseSetup, ground: str, estimator: str):
    """The plant, its disturbance and the controller's settings of one run.

    Returns (truth problem, Disturbance, MpcOptions, EstimatorOptions or None): the
    estimators' runs with the case's estimator settings of that ``kind``; the others
    without the sprockets' sensor noise (only an estimator reads those sensors).

    Parameters
    ----------
    case : CaseSetup
        The case's MPC problem.
    ground : str
        A key of :data:`DISTURBANCES`.
    estimator : str
        One of :data:`ESTIMATORS`.
    """
    if estimator not in ESTIMATORS:
        raise ValueError(f"estimator {estimator!r}: allowed are {', '.join(ESTIMATORS)}")
    truth, dist = plant_of(case, ground)
    est = None
    gain = 1.0
    if estimator in ("ekf", "mhe"):
        est = dataclasses.replace(case.estimator, kind=estimator)
    elif estimator == "observer":
        gain = OBSERVER_GAIN
    if est is None:
        dist = dataclasses.replace(dist, noise={k: v for k, v in dist.noise.items()
                                                if k not in OUTPUT_NOISE.values()})
    return truth, dist, dataclasses.replace(case.mpc, measurement_gain=gain), est


def run_estimator(case: CaseSetup, ground: str, estimator: str) -> MpcResult:
    """The closed loop of ``case`` on the hidden ``ground`` with ``estimator``.

    Parameters as :func:`variant`.
    """
    from atvsteer.closedloop.mpc import plan_and_mpc

    truth, dist, mpc, est = variant(case, ground, estimator)
    return plan_and_mpc(case.plan, truth, case.transcription, case.options, mpc,
                        disturbance=dist, estimator=est)


def clairvoyant(case: CaseSetup, ground: str):
    """The optimum of the plant's vehicle on the plant's ground, known in advance.

    Returns (the problem, its :class:`~ocp.solver.OcpResult`): :func:`slip_of` of them
    is the reference.

    Parameters
    ----------
    case : CaseSetup
        The case's MPC problem.
    ground : str
        A key of :data:`DISTURBANCES`.
    """
    from atvsteer.ocp.solver import solve

    truth, dist = plant_of(case, ground)
    known = dataclasses.replace(truth, patches=dist.patches)
    return known, solve(known, case.transcription, case.options)


def slip_of(result, problem: Problem) -> float:
    """The slip energy of the optimum ``result`` of ``problem``'s re-simulation, J.

    NaN if the solve failed (a reference that is not a solution is none).
    """
    from atvsteer.ocp.solver import run_metrics

    if not result.success or result.resim is None:
        return math.nan
    return float(run_metrics(result.resim, problem, problem.vehicle.total_weight)["slip"])
