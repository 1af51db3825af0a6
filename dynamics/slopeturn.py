"""Turning on a slope: what a held steering input does where no steady turn exists.

On level ground a held steering input settles to a steady turn, a circle
(:mod:`.steady`). On a slope (docs/model.md section 4a) the weight's pull along the
ground turns with the vehicle's heading, so a held input gives no circle: the vehicle
turns on a loop that drifts (on a side slope, mostly downhill) from one revolution to
the next, and its loads go up and down with the heading. :func:`slope_turn` answers with
a time-domain run: it holds the input (reached as :meth:`~.steering.SteeringKind.
hold_program` does), starts straight at the given heading, and measures one full
revolution after the entry: the drift (the displacement of the front CG over exactly one
revolution, zero on a circle), its direction against the downhill one, the mean radius
(the arc length over 2 pi), the period, the peak load-transfer ratio and the smallest
slide margin. A straight input instead measures the straight traverse: its heading
drift per metre and its crab angle.

Statuses (a reason with each): ``ok``; ``lift_off``, ``slides``, ``off_map``
(:mod:`.stability`); ``no_turn`` (the run did not turn a full revolution in its time: it
spun out or crept); ``failed`` (the integrator failed).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .model import Model
from .simulate import SimResult, simulate
from .stability import slope_figures
from .steering import steering_of

__all__ = ["SlopeTurn", "slope_turn", "SLOPE_TURN_COLUMNS"]

#: The time after the held input is reached before the revolution is measured, s (the
#: entry's transient; an assumption).
SETTLE_S = 2.0

#: The longest run :func:`slope_turn` makes to find a revolution, s.
MAX_DURATION_S = 600.0

#: The columns of a table of slope turns (:meth:`SlopeTurn.row`).
SLOPE_TURN_COLUMNS = ("input", "status", "R_m", "drift_m", "drift_from_downhill_deg",
                      "period_s", "heading_drift_deg_per_m", "crab_deg",
                      "peak_load_transfer", "min_slide_margin", "min_track_load_N", "reason")


@dataclasses.dataclass
class SlopeTurn:
    """A held steering input on a slope (see the module docstring).

    Attributes
    ----------
    input : float
        The held input: articulation angle (rad) or steering ratio (-).
    status : str
        ``ok``, ``lift_off``, ``slides``, ``off_map``, ``no_turn`` or ``failed``.
    radius : float
        Mean radius of the measured revolution (its arc length / 2 pi), m; inf when
        straight, NaN without a revolution.
    drift : float
        Displacement of the front CG over the revolution, m (0 on a circle).
    drift_from_downhill : float
        Angle of that displacement from the downhill direction at its start, rad, in
        (-pi, pi] (0: straight down the slope; positive counter-clockwise).
    period : float
        Time of the revolution, s.
    heading_drift : float
        A straight input: the mean yaw change per metre travelled after the entry, rad/m
        (NaN for a turn).
    crab : float
        A straight input: the mean side-slip angle of the front unit, rad (NaN for a turn).
    peak_load_transfer, min_slide_margin, min_track_load : float
        Over the measured part (a revolution or the straight run after the entry):
        the largest load-transfer ratio of a unit, the smallest slide margin of a unit,
        the smallest track load (N).
    reason : str
        Why the status is not ``ok`` (empty if it is).
    run : SimResult
        The run.
    """

    input: float
    status: str
    radius: float = math.nan
    drift: float = math.nan
    drift_from_downhill: float = math.nan
    period: float = math.nan
    heading_drift: float = math.nan
    crab: float = math.nan
    peak_load_transfer: float = math.nan
    min_slide_margin: float = math.nan
    min_track_load: float = math.nan
    reason: str = ""
    run: SimResult | None = dataclasses.field(default=None, repr=False)

    def row(self, layout: str) -> dict:
        """The turn as a row of :data:`SLOPE_TURN_COLUMNS` (the input in scenario units)."""
        return {"input": steering_of(layout).from_si(self.input), "status": self.status,
                "R_m": self.radius, "drift_m": self.drift,
                "drift_from_downhill_deg": math.degrees(self.drift_from_downhill),
                "period_s": self.period,
                "heading_drift_deg_per_m": math.degrees(self.heading_drift),
                "crab_deg": math.degrees(self.crab),
                "peak_load_transfer": self.peak_load_transfer,
                "min_slide_margin": self.min_slide_margin,
                "min_track_load_N": self.min_track_load, "reason": self.reason}


def _figures(c: dict, sel: np.ndarray | None = None) -> dict:
    f = slope_figures(c, sel)
    return {"peak_load_transfer": f["peak_load_transfer"],
            "min_slide_margin": f["min_slide_margin"], "min_track_load": f["min_track_load_N"]}


def slope_turn(model: Model, speed: float, value: float, p: np.ndarray | None = None, *,
               heading: float = 0.0, duration: float | None = None,
               sample_dt: float = 0.05) -> SlopeTurn:
    """Hold the steering input ``value`` on the model's (sloped) ground; measure the turn.

    Parameters
    ----------
    model : Model
        A model on ground that is not level.
    speed : float
        Mean track speed V0, m/s.
    value : float
        The held input: articulation angle (rad) or steering ratio (-).
    p : ndarray, optional
        Parameter vector (default: the model's vehicle).
    heading : float
        The start heading (yaw of the front unit), rad; the run starts straight at
        ``speed`` at the origin.
    duration : float, optional
        Length of the run, s (default: the entry, :data:`SETTLE_S` and two revolutions
        of the no-slip radius, four times longer until a revolution is found, at most
        :data:`MAX_DURATION_S`; a straight input: the entry and 20 s).
    sample_dt : float
        Sample spacing, s (the revolution's ends are interpolated between samples).
    """
    v = model.vehicle
    if v.ground.is_level:
        raise ValueError("slope_turn is for ground that is not level; on level ground a "
                         "held input gives a steady turn (dynamics.steady)")
    kind = steering_of(v.layout)
    straight = value == kind.straight
    entry = kind.hold_entry(value)
    if duration is None:
        if straight:
            duration = entry + SETTLE_S + 20.0
        else:
            from .steady import kinematic_radius

            if kind.name == "articulation":
                jp = v.hinge
                radius = abs(kinematic_radius(jp.front_to_joint, jp.joint_to_rear, value))
            else:
                radius = v.front.tread / 2 * abs((value + 1) / (value - 1))
            duration = entry + SETTLE_S + 2 * 2 * math.pi * radius / speed
        # a slipping turn is wider than the no-slip one: without a revolution the run is
        # made four times longer, up to MAX_DURATION_S
        grow = True
    else:
        grow = False
    x0 = np.zeros(model.nx)
    x0[model.state_names.index("vx")] = speed
    x0[model.state_names.index("theta")] = heading
    prog = kind.hold_program(model, speed, value)
    while True:
        duration = sample_dt * math.ceil(min(duration, MAX_DURATION_S) / sample_dt - 1e-9)
        run = simulate(model, prog, duration, sample_dt, x0, p, warn=False, quiet=True)
        if not grow or duration >= MAX_DURATION_S or not run.success or "slides" in run.stats:
            break
        ka = int(np.searchsorted(run.t, entry + SETTLE_S - 1e-9))
        if np.max(np.abs(run.columns["theta"] - run.columns["theta"][ka])) >= 2 * math.pi:
            break
        duration *= 4
    c, t = run.columns, run.t
    for status in ("lift_off", "off_map"):
        if status in run.stats:
            return SlopeTurn(value, status, reason=run.stats[status], run=run,
                             **_figures(c))
    if not run.success:
        return SlopeTurn(value, "failed", reason=str(run.stats.get("message")), run=run)
    if "slides" in run.stats:
        return SlopeTurn(value, "slides", reason=run.stats["slides"], run=run,
                         **_figures(c))
    start = entry + SETTLE_S
    ka = int(np.searchsorted(t, start - 1e-9))
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(c["X"]), np.diff(c["Y"])))])
    if straight:
        sel = t >= t[ka]
        travelled = arc[-1] - arc[ka]
        return SlopeTurn(value, "ok", radius=math.inf,
                         heading_drift=float((c["theta"][-1] - c["theta"][ka]) / travelled),
                         crab=float(np.mean(np.arctan2(c["vy"][sel], c["vx"][sel]))),
                         run=run, **_figures(c, sel))
    turned = np.abs(c["theta"] - c["theta"][ka])
    past = np.flatnonzero(turned[ka:] >= 2 * math.pi)
    if not past.size:
        return SlopeTurn(value, "no_turn", reason=(
            f"no_turn: the heading turned {math.degrees(turned[-1]):.4g} deg in "
            f"{t[-1] - t[ka]:.4g} s after the entry, not a full revolution"), run=run)
    kb = ka + int(past[0])
    # interpolate the instant of exactly one revolution between samples kb - 1 and kb
    f = (2 * math.pi - turned[kb - 1]) / (turned[kb] - turned[kb - 1])

    def at(col):
        return col[kb - 1] + f * (col[kb] - col[kb - 1])

    dx, dy = at(c["X"]) - c["X"][ka], at(c["Y"]) - c["Y"][ka]
    front = v.units[0]
    gx, gy = c[f"grad_x_{front}"][ka], c[f"grad_y_{front}"][ka]  # the run's slope (its p)
    down = math.atan2(-float(gy), -float(gx))
    direction = math.remainder(math.atan2(dy, dx) - down, 2 * math.pi)
    sel = (t >= t[ka]) & (t <= t[kb])
    return SlopeTurn(value, "ok", radius=float((at(arc) - arc[ka]) / (2 * math.pi)),
                     drift=float(math.hypot(dx, dy)), drift_from_downhill=direction,
                     period=float(at(t) - t[ka]), run=run, **_figures(c, sel))
