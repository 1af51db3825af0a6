"""Closed-loop steering: the vehicle steered around, or instead of, an optimal profile.

The room above the optimal control (:mod:`atvsteer.ocp`), which it uses and which never
uses it: :mod:`closedloop.tracking` closes the loop around an optimal profile (a
path-scheduled LQR, :func:`plan_and_track`), in the OCP's sampled-data loop
(:func:`atvsteer.ocp.drive`); :mod:`closedloop.mpc` steers by a receding-horizon optimum
every sample (:func:`plan_and_mpc`) on a plant under a
:class:`~atvsteer.ocp.Disturbance`, its real-time iteration in :mod:`closedloop.rti`;
:mod:`closedloop.robust` backs an optimal profile off its corridor edge
(:func:`robust_profile`); every strategy scores a run by :func:`tracking_metrics`
(:mod:`closedloop.metrics`). :mod:`closedloop.estimation` estimates the state and chosen
parameters online for the MPC (an EKF, a moving-horizon estimator) and
:mod:`closedloop.observability` says which parameters the sensors tell apart. Plots are
in :mod:`closedloop.tracking_plots` (imported on demand).
"""

from .estimation import Ekf, EstimatorOptions, Mhe, make_estimator
from .metrics import tracking_metrics
from .mpc import MpcOptions, MpcResult, MpcRun, MpcSetup, plan_and_mpc, run_mpc
from .observability import Observability, observability
from .robust import RobustOptions, RobustResult, robust_profile, trade_curve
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
)

__all__ = [
    "Ekf",
    "EstimatorOptions",
    "Mhe",
    "make_estimator",
    "Observability",
    "observability",
    "MpcOptions",
    "MpcResult",
    "MpcRun",
    "MpcSetup",
    "plan_and_mpc",
    "run_mpc",
    "RobustOptions",
    "RobustResult",
    "robust_profile",
    "trade_curve",
    "STRATEGIES",
    "LqrWeights",
    "Reference",
    "TrackResult",
    "plan_and_track",
    "reference_from",
    "run_lqr",
    "run_open_loop",
    "track",
    "tracking_metrics",
]
