"""The baseline: a pure-pursuit steering controller driving the same path.

It gives the optimiser its initial guess and the reference its results are compared
with. Every ``dt`` seconds the controller projects the front CG on the path, takes the
look-ahead point a distance ``lookahead`` further along it and computes the
pure-pursuit curvature kappa = 2 sin(alpha) / d to that point (alpha its bearing in
the front frame, d its distance; :func:`ocp.layouts.pursuit_curvature`). How the
curvature becomes a steering command is the layout's
(:meth:`ocp.layouts.LayoutSpec.baseline_policy`): for the articulated layout a rate
command towards the no-slip articulation angle, for skid steering a ramp of the track
speed difference towards the one of the wanted yaw rate (with yaw-rate feedback).

Mean track speed and biases stay fixed. The loop (projection, IDAS over each control
period, the end of the run) is :func:`ocp.drive.drive`.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

from atvsteer.dynamics.interrupt import interruptible
from atvsteer.dynamics.model import Model
from atvsteer.dynamics.simulate import SimResult

from .drive import drive
from .layouts import zeta_for_curvature
from .problem import Problem

if TYPE_CHECKING:
    import numpy as np

    from .disturbance import Plant

__all__ = ["PurePursuit", "zeta_for_curvature", "run_baseline"]


@dataclasses.dataclass(frozen=True)
class PurePursuit:
    """Pure-pursuit articulation controller.

    Attributes
    ----------
    lookahead : float or None
        Look-ahead distance along the path, m (default: a quarter of the CG-to-CG
        length, (l + l') / 4; short, so that the path is followed closely).
    gain : float
        k_p, gain of the articulation rate (articulated) or of the rate of the track
        speed difference (skid steering), 1/s.
    dt : float
        Control period, s.
    yaw_gain : float
        k_r, skid steering only: yaw-rate feedback gain, dimensionless.
    """

    lookahead: float | None = None
    gain: float = 5.0
    dt: float = 0.05
    yaw_gain: float = 2.0


@interruptible()
def run_baseline(problem: Problem, model: Model, controller: PurePursuit = PurePursuit(),
                 substeps: int = 1, p: np.ndarray | None = None,
                 plant: Plant | None = None) -> SimResult:
    """Drive ``problem.path`` with the controller (the loop of :func:`ocp.drive.drive`).

    Returns a :class:`SimResult` with the columns ``s_path`` and ``e_y`` (projection of
    the front CG on the path) added; ``substeps`` output points per control period.
    ``p``: the parameter vector of the vehicle driven (default: the problem's);
    ``plant``: a disturbance bound to it (:mod:`ocp.disturbance`). Without either, the
    vehicle drives on the problem's ground (:attr:`~ocp.problem.Problem.patches`).
    """
    spec = problem.spec
    if problem.patches:
        if p is not None or plant is not None:
            raise ValueError("a problem with ground patches is driven on its own ground: "
                             "give no p or plant")
        from .disturbance import Disturbance

        plant = Disturbance(problem.patches).plant(problem.vehicle, model)
    lf, lr = spec.pursuit_lengths(problem.vehicle)
    Ld = controller.lookahead or (lf + lr) / 4
    policy, columns = spec.baseline_policy(problem, model, controller, Ld, substeps)
    return drive(problem, model, policy, controller.dt, p=p, substeps=substeps,
                 stats={"controller": dataclasses.asdict(controller), "lookahead_m": Ld},
                 columns=columns, plant=plant)
