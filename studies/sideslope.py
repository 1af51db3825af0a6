"""Side-slope limits: how steep a slope a vehicle traverses and turns on.

On ground that is not level (docs/model.md section 4a), for a vehicle of a layout at full
size on a ground (hard, or a soil preset), at :data:`SPEED`:

- :func:`maneuver`: one manoeuvre on a plane of given cross slope, classified ``ok``,
  ``lift_off``, ``slides``, ``jackknife``, ``no_turn`` or ``failed`` with its reason,
  and its smallest lift-off margin (1 - the load-transfer ratio) and slide margin;
- :func:`limits`: the largest cross slope at which each manoeuvre ends ``ok``, by
  bisection, what stops it just above, and the margins on a slope of
  :data:`GEP_SLOPE` degrees.

A manoeuvre starts straight across the slope (heading +X, the ground rising to +Y, the
left), at :data:`SPEED`, settled on the traverse first; *uphill* holds a
left turn until the heading has turned 90 degrees (up the fall line), *downhill* a right
turn as far, *straight* the straight input for :data:`STRAIGHT_S`. The turn is the
articulated vehicle's joint held at :data:`TURN_ZETA` (reached at 10 deg/s) and, for
skid steering, the speed ratio whose steady turn on level ground has the same radius
(:func:`turn_input`): assumptions where the paper and the literature are silent on the
manoeuvre.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from atvsteer.dynamics.ground import GroundParams
from atvsteer.dynamics.model import Model, build_model
from atvsteer.dynamics.params import Vehicle, terrain_section, vehicle_from_preset
from atvsteer.dynamics.simulate import SimResult, simulate
from atvsteer.dynamics.stability import lift_off, sliding, slope_figures
from atvsteer.dynamics.steady import SteadySolver
from atvsteer.dynamics.steering import steering_of

__all__ = ["SPEED", "TERRAINS", "LAYOUTS", "MANEUVERS", "GEP_SLOPE", "TURN_ZETA",
           "LIMIT_COLUMNS", "BRACKET", "TOLERANCE_DEG", "turn_input", "maneuver", "limits",
           "vehicle_of"]

#: Mean track speed of the manoeuvres, m/s (the comparison tasks').
SPEED = 2.0
#: The grounds: name -> the ``[terrain]`` table (hard ground: the preset's friction law).
TERRAINS: dict[str, dict] = {"hard": {}, "sandy_loam": {"preset": "sandy_loam"}}
#: The layouts (the coupled vehicle's rear towed).
LAYOUTS = ("articulated", "coupled", "single")
#: The manoeuvres (see the module docstring).
MANEUVERS = ("straight", "uphill", "downhill")
#: The side slope of the margins and the claims, deg.
GEP_SLOPE = 15.0
#: The articulated vehicle's held articulation angle in a turn, rad.
TURN_ZETA = math.radians(25.0)
#: How long the straight traverse runs, s.
STRAIGHT_S = 8.0
#: How long a manoeuvre's start settles on the straight traverse, s.
SETTLE_S = 3.0
#: The bisection's bracket and tolerance on the cross slope, deg.
BRACKET = (0.0, 50.0)
TOLERANCE_DEG = 0.5
LIMIT_COLUMNS = ("terrain", "layout", "maneuver", "input", "limit_deg", "stopped_by",
                 "min_liftoff_margin_at_limit", "min_liftoff_margin_gep",
                 "min_slide_margin_gep", "peak_load_transfer_gep", "reason")


def vehicle_of(layout: str, terrain: str, cross_slope: float = 0.0) -> Vehicle:
    """The full-size vehicle of ``layout`` on ``terrain`` and a plane of that cross slope."""
    over = {"terrain": terrain_section(TERRAINS[terrain])} if TERRAINS[terrain] else {}
    v = vehicle_from_preset("full_size", layout, **over)
    return dataclasses.replace(v, ground=GroundParams(cross_slope=cross_slope, plane=True))


def turn_input(layout: str, terrain: str) -> tuple[float, float]:
    """The held input of a turn and its steady radius on level ground (m).

    :data:`TURN_ZETA` for the articulated vehicle; for skid steering the speed ratio
    whose steady turn on level ground of ``terrain`` has the front-CG radius of the
    articulated vehicle's at :data:`TURN_ZETA` (Brent's method on the steady solutions,
    scipy).
    """
    from scipy.optimize import brentq

    def level(name):
        v = vehicle_of(name, terrain)
        return build_model(dataclasses.replace(v, ground=GroundParams()))

    art = SteadySolver(level("articulated"), SPEED).sweep([TURN_ZETA])[0]
    target = float(art.outputs["turn_radius_front"])
    if steering_of(layout).name == "articulation":
        return TURN_ZETA, target
    sv = SteadySolver(level(layout), SPEED)

    def gap(eps: float) -> float:
        pt = sv.sweep([eps])[0]
        return float(pt.outputs["turn_radius_front"]) - target

    return float(brentq(gap, 1.05, 3.0, xtol=1e-6)), target


def maneuver(model: Model, p: np.ndarray, kind: str, value: float, radius: float) -> dict:
    """One manoeuvre (see the module docstring) with the parameters ``p``.

    ``value`` is the turn's held input, ``radius`` its steady radius on level ground
    (m): a turn runs for its entry and three times a quarter turn's time at that radius
    (a turn that has not turned 90 degrees by then is ``no_turn``).

    Returns ``status`` (``ok``; ``lift_off``, ``slides`` (:mod:`~atvsteer.dynamics.
    stability`); ``jackknife`` (a tow pin at its limit); ``no_turn`` (the heading did
    not turn 90 degrees in the run's time); ``failed`` (the integrator)), ``reason``, the
    run (cut where the heading has turned 90 degrees), its smallest lift-off margin
    (1 - the largest load-transfer ratio of a unit), smallest slide margin and largest
    load-transfer ratio.
    """
    v = model.vehicle
    kind_s = steering_of(v.layout)
    x0 = _settled(model, p)
    if kind == "straight":
        prog, duration = kind_s.hold_program(model, SPEED, kind_s.straight), STRAIGHT_S
    else:
        turn = value if kind == "uphill" else (
            -value if kind_s.name == "articulation" else 1.0 / value)
        prog = kind_s.hold_program(model, SPEED, turn)
        entry = kind_s.hold_entry(turn)
        duration = 0.05 * math.ceil((entry + 3 * (math.pi / 2) * radius / SPEED) / 0.05)
    run = simulate(model, prog, duration, 0.05, x0, p, warn=False, quiet=True)
    off = lift_off(run)
    turned = True
    if kind != "straight":  # up to a quarter turn
        past = np.flatnonzero(np.abs(run.columns["theta"]) >= math.pi / 2)
        turned = bool(past.size)
        if turned:
            run = run.head(int(past[0]))
            if off is not None and off[0] > past[0]:
                off = None
    if off is not None:
        run = run.head(off[0])
        return {"status": "lift_off", "reason": off[1], "run": run, **_margins(run)}
    slid = sliding(model, run)
    if slid is not None:
        return {"status": "slides", "reason": slid, "run": run, **_margins(run)}
    message = str(run.stats.get("message"))
    if not run.success and not (turned and kind != "straight"):
        status = "jackknife" if message.startswith("jackknife") else "failed"
        return {"status": status, "reason": message, "run": run, **_margins(run)}
    if not turned:
        return {"status": "no_turn", "reason": "no_turn: the heading turned "
                f"{math.degrees(float(np.max(np.abs(run.columns['theta'])))):.4g} deg in "
                f"{run.t[-1]:.3g} s, not 90", "run": run, **_margins(run)}
    return {"status": "ok", "reason": "", "run": run, **_margins(run)}


def _settled(model: Model, p: np.ndarray) -> np.ndarray:
    """The start of a manoeuvre: straight across the slope, settled.

    Straight running from rest across the slope for :data:`SETTLE_S` (the crab and the
    load transfer of the traverse build up in a fraction of a second), its pose put back
    to the origin and heading 0: so a turn starts from the traverse, not from a state
    with no lateral force yet. If that run does not end well (the slope is beyond the
    traverse), the plain straight start.
    """
    x0 = np.zeros(model.nx)
    x0[model.state_names.index("vx")] = SPEED
    kind = steering_of(model.vehicle.layout)
    run = simulate(model, kind.hold_program(model, SPEED, kind.straight), SETTLE_S, 0.05, x0,
                   p, warn=False, quiet=True)
    if not run.success or lift_off(run) is not None:
        return x0
    x = np.array([run.columns[n][-1] for n in model.state_names])
    for n in ("X", "Y", "theta"):
        x[model.state_names.index(n)] = 0.0
    return x


def _margins(run: SimResult) -> dict:
    f = slope_figures(run.columns)
    return {"peak_load_transfer": f["peak_load_transfer"],
            "min_liftoff_margin": 1.0 - f["peak_load_transfer"],
            "min_slide_margin": f["min_slide_margin"]}


def limits(terrain: str, layout: str) -> dict:
    """The side-slope limits of one layout on one ground, and its manoeuvres at GEP_SLOPE.

    Returns ``rows`` (:data:`LIMIT_COLUMNS`, one per manoeuvre) and ``runs`` (manoeuvre
    -> the run on the :data:`GEP_SLOPE` side slope, for the figure). The limit is the
    largest cross slope at which the manoeuvre ends ``ok``, by bisection within
    :data:`BRACKET` to :data:`TOLERANCE_DEG`; ``stopped_by`` is the status just above it
    (or ``none`` when the bracket's top is still ``ok``).
    """
    v = vehicle_of(layout, terrain)
    model = build_model(v)
    base = model.p_value()
    k_cross = model.param_names.index("ground.cross_slope")
    value, radius = turn_input(layout, terrain)

    def at(kind: str, slope: float) -> dict:
        p = base.copy()
        p[k_cross] = slope
        return maneuver(model, p, kind, value, radius)

    rows, runs = [], {}
    for kind in MANEUVERS:
        gep = at(kind, GEP_SLOPE)
        runs[kind] = gep
        lo, hi = BRACKET
        top = at(kind, hi)
        if top["status"] == "ok":
            limit, stop, reason, margin = hi, "none", f"ok up to {hi:g} deg", top
        else:
            stop_res = top
            good = at(kind, lo)
            while hi - lo > TOLERANCE_DEG:
                mid = (lo + hi) / 2
                res = at(kind, mid)
                if res["status"] == "ok":
                    lo, good = mid, res
                else:
                    hi, stop_res = mid, res
            limit, stop, reason, margin = lo, stop_res["status"], stop_res["reason"], good
        rows.append({"terrain": terrain, "layout": layout, "maneuver": kind,
                     "input": steering_of(layout).from_si(value if kind != "straight" else
                                                          steering_of(layout).straight),
                     "limit_deg": limit, "stopped_by": stop,
                     "min_liftoff_margin_at_limit": margin["min_liftoff_margin"],
                     "min_liftoff_margin_gep": gep["min_liftoff_margin"],
                     "min_slide_margin_gep": gep["min_slide_margin"],
                     "peak_load_transfer_gep": gep["peak_load_transfer"],
                     "reason": reason})
    return {"rows": rows, "runs": {k: r["run"] for k, r in runs.items()}}
