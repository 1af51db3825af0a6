"""Stability on ground that is not level: track lift-off and sliding down the slope.

On a slope (docs/model.md section 4a) the weight's component along the ground moves load
from the uphill track to the downhill one and pulls the vehicle down the slope. Two
answers a run can give about the vehicle on that ground, reported as a status with its
reason (as :mod:`.mobility` reports a vehicle that bogs down), not as a crash or a
number:

- ``lift_off``: a track's load (the sum of its road-wheel loads) falls to zero or below:
  the vehicle would tip about its downhill track (or pitch over), which plane motion does
  not describe, so the run stops at the first such sample and is not a success
  (:func:`lift_off`);
- ``slides``: the vehicle slides down the slope out of control: at the end of the run
  its front CG moves downhill, relative to where its tracks carry it, faster than
  :data:`SLIDE_SPEED` and that speed has not fallen over the run's last tenth
  (:func:`sliding`). The run is kept (the model describes sliding); it is marked.
"""

from __future__ import annotations

import math

import numpy as np

from .model import Model

__all__ = ["SLIDE_SPEED", "lift_off", "sliding", "mark_slope", "stability_summary",
           "slope_figures"]

#: Downhill speed of the ground under the tracks, m/s, above which a run that keeps it to
#: its end counts as sliding out of control (an assumption: a crab angle's controlled
#: drift across a side slope is a few cm/s).
SLIDE_SPEED = 0.5


def _track_columns(columns: dict) -> list[str]:
    return [k for k in columns if k.startswith("track_load_")]


def lift_off(result) -> tuple[int, str] | None:
    """The first sample at which a track's load is <= 0, and the reason; or None.

    ``result`` is a :class:`~dynamics.simulate.SimResult` of a model on ground that is
    not level (it has the ``track_load_<unit>_<side>`` outputs).
    """
    c = result.columns
    names = _track_columns(c)
    if not names or not len(result.t):
        return None
    loads = np.array([c[n] for n in names])
    bad = np.flatnonzero(np.min(loads, axis=0) <= 0)
    if not bad.size:
        return None
    k = int(bad[0])
    which = names[int(np.argmin(loads[:, k]))].removeprefix("track_load_")
    unit, side = which.rsplit("_", 1)
    x, y = c.get(f"x_{unit}", c["X"])[k], c.get(f"y_{unit}", c["Y"])[k]
    return k, (f"lift_off: the {side} track of the {unit} unit lost its load at t = "
               f"{result.t[k]:.4g} s, at X = {x:.4g} m, Y = {y:.4g} m (load-transfer ratio "
               f"{c[f'load_transfer_{unit}'][k]:.3g}): the vehicle would tip over its "
               "other track, which plane motion does not describe; the run stops there")


def sliding(model: Model, result) -> str | None:
    """The reason the run slides down the slope out of control (see the module), or None.

    The downhill slip speed: the front CG's velocity less the mean track speed along its
    body x, in the ground frame, along ``-grad h / |grad h|`` at the CG.
    """
    c = result.columns
    t = result.t
    if len(t) < 2 or model.vehicle.ground.is_level:
        return None
    front = model.vehicle.units[0]
    gx, gy = c[f"grad_x_{front}"], c[f"grad_y_{front}"]  # the run's own slope (its p)
    norm = np.hypot(gx, gy)
    vts = [c[k] for k in c if k.startswith(f"vt_{front}_")]
    vmean = np.mean(vts, axis=0) if vts else np.zeros(len(t))
    sx, sy = c["vx"] - vmean, c["vy"]
    th = c["theta"]
    wx, wy = np.cos(th) * sx - np.sin(th) * sy, np.sin(th) * sx + np.cos(th) * sy
    with np.errstate(invalid="ignore", divide="ignore"):
        down = np.where(norm > 0, -(wx * gx + wy * gy) / norm, 0.0)
    tail = t >= t[-1] - 0.1 * (t[-1] - t[0])
    if down[-1] <= SLIDE_SPEED or down[-1] < np.max(down[tail]) - 1e-9 * abs(down[-1]):
        return None
    beta = math.degrees(math.asin(min(1.0, float(norm[-1]))))
    return (f"slides: at t = {t[-1]:.4g} s the ground under the {front} unit's tracks moves "
            f"downhill at {down[-1]:.3g} m/s and faster (local slope {beta:.3g} deg, slide "
            f"margin {c[f'slide_margin_{front}'][-1]:.3g}): the tracks cannot hold the "
            "vehicle on the slope")


def mark_slope(model: Model, result):
    """Apply the slope's statuses to a finished run (ground that is not level only).

    A track lift-off cuts the run at its first sample, with ``success`` False, the reason
    in ``stats["lift_off"]`` and ``stats["message"]``; so does leaving a gridded height
    map (at the last sample on it, ``stats["off_map"]``: the map says nothing beyond its
    edge); sliding puts its reason in ``stats["slides"]``. Level ground: ``result``
    unchanged. Returns the result.
    """
    ground = model.vehicle.ground
    if ground.is_level:
        return result
    off = lift_off(result)
    if ground.grid is not None and len(result.t):  # the map ends: so does the run
        c = result.columns
        units = model.vehicle.units
        inside = np.all([ground.contains(c.get(f"x_{u}", c["X"]), c.get(f"y_{u}", c["Y"]))
                         for u in units], axis=0)
        out = np.flatnonzero(~inside)
        if out.size and (off is None or out[0] <= off[0]):
            k = int(out[0])
            x0, x1, y0, y1 = ground.grid.bounds
            off = (max(k - 1, 0), "off_map: a unit's CG left the height map "
                   f"({ground.grid.source}: X in [{x0:g}, {x1:g}] m, Y in [{y0:g}, "
                   f"{y1:g}] m) at t = {result.t[k]:.4g} s; the run stops at the last sample on it")
    if off is not None:
        k, reason = off
        status = reason.split(":", 1)[0]
        result = result.head(k, success=False)
        result.stats[status] = reason
        result.stats["message"] = reason
        result.stats["simulated_s"] = float(result.t[-1] - result.t[0])
    slid = sliding(model, result)
    if slid is not None:
        result.stats["slides"] = slid
    return result


def slope_figures(columns: dict, sel: np.ndarray | None = None) -> dict:
    """The slope's figures of a run over the samples ``sel`` (default all).

    The largest load-transfer ratio of a unit (``peak_load_transfer``), the smallest
    slide margin of a unit (``min_slide_margin``) and the smallest track load
    (``min_track_load_N``, N).

    Parameters
    ----------
    columns : dict
        A run's columns (:attr:`~dynamics.simulate.SimResult.columns`) on ground that is
        not level.
    sel : ndarray of bool or of int, optional
        The samples.
    """
    c = columns
    pick: np.ndarray | slice = slice(None) if sel is None else sel
    units = [k.removeprefix("load_transfer_") for k in c if k.startswith("load_transfer_")]
    return {"peak_load_transfer": float(max(np.max(c[f"load_transfer_{u}"][pick])
                                            for u in units)),
            "min_slide_margin": float(min(np.min(c[f"slide_margin_{u}"][pick]) for u in units)),
            "min_track_load_N": float(np.min(c["min_track_load"][pick]))}


def stability_summary(result) -> dict:
    """The slope's figures of a run (empty on level ground), JSON-ready.

    Per unit the peak load-transfer ratio and the smallest slide margin; the smallest
    track load (N); the statuses ``lift_off`` and ``slides`` with their reasons or None.
    """
    c = result.columns
    if not _track_columns(c) or not len(result.t):
        return {}
    units = sorted({k.removeprefix("load_transfer_") for k in c if k.startswith("load_transfer_")})
    return {"peak_load_transfer": {u: float(np.max(c[f"load_transfer_{u}"])) for u in units},
            "min_slide_margin": {u: float(np.min(c[f"slide_margin_{u}"])) for u in units},
            "min_track_load_N": float(np.min(c["min_track_load"])),
            "peak_slope_deg": float(np.degrees(max(np.max(c[f"slope_{u}"]) for u in units))),
            "lift_off": result.stats.get("lift_off"),
            "slides": result.stats.get("slides")}
