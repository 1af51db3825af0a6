"""Steering response over a sweep of operating points (speed x steady steering).

:func:`response_sweep` linearises the model (:mod:`dynamics.linear`) at every
operating point of a grid of mean track speeds and steady steering inputs and
collects, per point, the poles with their damping, the steady gains of yaw rate and
lateral acceleration per unit of steering, and the frequency response and the step
response of the linear model next to the nonlinear simulation of the same small step.
The result is a :class:`ResponseSweep` of plain rows and arrays, saved as CSV.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .interrupt import check, interruptible
from .io import write_rows
from .linear import (
    OperatingPoint,
    linearize,
    modes,
    operating_point,
    steady_gain,
    steering_tf,
    steering_variable,
    step_comparison,
)
from .model import Model
from .params import Vehicle
from .steady import SteadySolver
from .steering import steering_of
from .structure import structure_of

__all__ = ["ResponsePoint", "ResponseSweep", "response_sweep", "GAIN_OUTPUTS"]

#: Outputs whose steady gain and frequency response are reported.
GAIN_OUTPUTS = ("yaw_rate_front", "ay_front")


@dataclasses.dataclass
class ResponsePoint:
    """Linear steering response at one operating point.

    Attributes
    ----------
    op : OperatingPoint or None
        None where the steady solver found no turn (``row["status"]`` says so).
    poles : list of dict
        :func:`dynamics.linear.modes`.
    row : dict
        Gains, least damping, largest real part, step-response errors (see
        :meth:`ResponseSweep.rows`).
    bode : dict
        ``omega`` (rad/s) and, per output of :data:`GAIN_OUTPUTS`, ``mag`` and
        ``phase_deg`` of the transfer function from the steering.
    step : StepComparison or None
        Linear over nonlinear step response (None if the simulation failed).
    sys : control.StateSpace
        The linear model.
    tf : dict of str to control.TransferFunction
    """

    op: OperatingPoint | None
    poles: list
    row: dict
    bode: dict
    step: object
    sys: object
    tf: dict


@dataclasses.dataclass
class ResponseSweep:
    """Steering response of one vehicle over speeds and steady steering inputs."""

    layout: str
    steering: str
    points: list

    def rows(self) -> list[dict]:
        """One row per operating point (``response.csv``)."""
        return [p.row for p in self.points]

    def pole_rows(self) -> list[dict]:
        """One row per pole (``poles.csv``)."""
        out = []
        for p in self.points:
            for k, m in enumerate(p.poles):
                out.append({"speed_m_s": p.op.speed, "steer": p.row["steer"], "pole": k, **m})
        return out

    def bode_rows(self) -> list[dict]:
        """The frequency responses behind the Bode plots, one row per point and frequency.

        Speed (m/s), steer, ``omega`` (rad/s) and, per output of :data:`GAIN_OUTPUTS`,
        its magnitude and phase (deg) per unit of steering.
        """
        rows = []
        for p in self.points:
            b = p.bode
            for k, w in enumerate(b["omega"]):
                row = {"speed_m_s": p.op.speed, "steer": p.row["steer"], "omega": float(w)}
                for out in GAIN_OUTPUTS:
                    row[f"{out}_mag"] = float(b[out]["mag"][k])
                    row[f"{out}_phase_deg"] = float(b[out]["phase_deg"][k])
                rows.append(row)
        return rows

    def save(self, folder: str | Path) -> None:
        """Write ``response.csv``, ``poles.csv``, ``bode.csv`` and ``transfer_functions.txt``."""
        folder = Path(folder)
        write_rows(folder / "response.csv", self.rows())
        write_rows(folder / "poles.csv", self.pole_rows())
        write_rows(folder / "bode.csv", self.bode_rows())
        lines = []
        for p in self.points:
            for name, G in p.tf.items():
                lines.append(f"# speed {p.op.speed:g} m/s, steer {p.row['steer']:g}: "
                             f"{name} per {self.steering}")
                lines.append(str(G).strip())
                lines.append("")
        (folder / "transfer_functions.txt").write_text("\n".join(lines))


def _summary(poles):
    veh = [m for m in poles if m["block"] == "vehicle"]
    complex_ = [m for m in veh if abs(m["imag"]) > 1e-9]
    least = min(complex_, key=lambda m: m["damping"]) if complex_ else None
    moving = [m for m in veh if m["wn"] > 1e-9]
    slow = min(moving, key=lambda m: m["wn"]) if moving else None
    # the articulated layout's neutral steering mode (zeta held: a neighbouring steady
    # turn) sits at s = 0 by design and is left out of the stability margin
    live = [m for m in veh if m["wn"] > 1e-9] or veh
    return {"max_real_pole_1_s": max(m["real"] for m in live),
            "least_damping": least["damping"] if least else math.nan,
            "least_damped_wn_rad_s": least["wn"] if least else math.nan,
            "slowest_pole_1_s": -slow["wn"] if slow and abs(slow["imag"]) < 1e-9 else
            (slow["real"] if slow else math.nan)}


@interruptible()
def response_sweep(model: Model, speeds: Sequence[float] | np.ndarray,
                   steers: Sequence[float] | np.ndarray | None = None,
                   vehicle: Vehicle | None = None, omega: np.ndarray | None = None,
                   step_size: float | None = None, step_duration: float = 5.0,
                   progress: Callable[[], object] | None = None) -> ResponseSweep:
    """Linear steering response at every (speed, steer) of the grid.

    Parameters
    ----------
    model : Model
        Any layout.
    speeds : sequence of float
        Mean track speeds V0, m/s.
    steers : sequence of float, optional
        Steady steering inputs: articulation angle (rad) or track speed ratio eps;
        default straight running only.
    vehicle : Vehicle, optional
        The vehicle of the run if the model was built for another one.
    omega : ndarray, optional
        Frequencies of the Bode data, rad/s (default 0.01 to 100, 200 points).
    step_size : float, optional
        Step of the steering input (default :func:`dynamics.linear.default_step`).
    step_duration : float
        Length of the step responses, s.
    progress : callable, optional
        Called once per operating point.

    Returns
    -------
    ResponseSweep
        A point whose steady motion was not found has status ``no_solution`` and NaN
        values.
    """
    v = model.vehicle if vehicle is None else vehicle
    layout = v.layout
    straight = steering_of(layout).straight
    steers = [straight] if steers is None else list(steers)
    omega = np.logspace(-2, 2, 200) if omega is None else np.asarray(omega, float)
    tau = v.hinge.servo_time_constant if structure_of(layout).servo else None
    points = []
    for V in speeds:
        sv = SteadySolver(model, V, vehicle=v)
        for st in steers:
            check()
            steer = steering_of(layout).from_si(st)
            row: dict[str, Any] = {"speed_m_s": float(V), "steer": steer}
            try:
                op = operating_point(model, V, st, vehicle=v, solver=sv)
            except ValueError:
                row.update(status="no_solution")
                points.append(ResponsePoint(None, [], row, {}, None, None, {}))
                if progress:
                    progress()
                continue
            sys = linearize(model, op, v)
            poles = modes(sys)
            row.update(status=op.status, radius_m=op.radius, beta_deg=math.degrees(op.beta),
                       **_summary(poles))
            tfs: dict[str, Any] = {}
            bode: dict[str, Any] = {"omega": omega}
            for out in GAIN_OUTPUTS:
                row[f"{out}_gain"] = steady_gain(sys, out, layout)
                G = steering_tf(sys, out, layout, tau)
                tfs[out] = G
                resp = G(1j * omega)
                bode[out] = {"mag": np.abs(resp), "phase_deg": np.degrees(np.unwrap(
                    np.angle(resp)))}
            try:
                step = step_comparison(model, op, step_size, step_duration, vehicle=v)
            except RuntimeError:
                step = None
            for out in ("yaw_rate_front", "ay_front", "e_y"):
                row[f"step_error_{out}"] = step.relative_error(out) if step else math.nan
            row["step_size"] = step.size if step else math.nan
            points.append(ResponsePoint(op, poles, row, bode, step, sys, tfs))
            if progress:
                progress()
    return ResponseSweep(layout, steering_variable(layout), points)
