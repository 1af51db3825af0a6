"""The slopes section of ``reproduce`` (``results/slopes/``): the questions a user asks.

On ground that is not level (docs/model.md section 4a) this section measures, for the
three layouts (the coupled vehicle with its rear towed, the paper's layout) at full size:

- the largest side slope each traverses straight, turning uphill and turning downhill,
  on hard ground and on a soil preset, and what stops it there (a track lifts off, or
  the vehicle slides down): :func:`limits`, by bisection on the cross slope;
- the lift-off margin (1 - the load-transfer ratio) and the slide margin along those
  manoeuvres on a side slope of :data:`GEP_SLOPE` degrees: the Gibson-Elliott-Persson
  observation (J. Terramechanics 8(2), 65-79, 1971: frame steering lowered the side-slope
  stability of articulated-frame machines when turning uphill) tested on the articulated
  vehicle against the single unit (:func:`slope_claims`);
- the three layouts steered optimally through a lane change across a 15-degree side
  slope and a turn up a 20-percent grade (the comparison files
  :data:`COMPARE_CASES`, written by ``atvsteer compare``'s own writer).

A manoeuvre starts straight across the slope (heading +X, the ground rising to +Y, the
left), at :data:`SPEED`, settled on the traverse (:func:`_settled`); *uphill* holds a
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
from atvsteer.dynamics.io import write_rows
from atvsteer.dynamics.model import Model, build_model
from atvsteer.dynamics.params import Vehicle, terrain_section, vehicle_from_preset
from atvsteer.dynamics.plots import subplots
from atvsteer.dynamics.simulate import SimResult, simulate
from atvsteer.dynamics.stability import lift_off, sliding
from atvsteer.dynamics.steady import SteadySolver
from atvsteer.dynamics.steering import HOLD_RATE, HOLD_RISE, steering_of

from .output import md_row

__all__ = ["SPEED", "TERRAINS", "LAYOUTS", "MANEUVERS", "GEP_SLOPE", "TURN_ZETA",
           "COMPARE_CASES", "LIMIT_COLUMNS", "turn_input", "maneuver", "limits",
           "write_section", "slopes_report", "slope_claims", "vehicle_of"]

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
STRAIGHT_S = 10.0
#: How long a manoeuvre's start settles on the straight traverse, s.
SETTLE_S = 3.0
#: The bisection's bracket and tolerance on the cross slope, deg.
BRACKET = (0.0, 50.0)
TOLERANCE_DEG = 0.25
#: The comparison files of the section.
COMPARE_CASES = ("slope_lane_change", "slope_turn_grade")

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


def _cut(run: SimResult, k: int) -> SimResult:
    return dataclasses.replace(run, t=run.t[:k + 1],
                               columns={n: c[:k + 1] for n, c in run.columns.items()})


def maneuver(model: Model, p: np.ndarray, kind: str, value: float, radius: float) -> dict:
    """One manoeuvre (see the module docstring) with the parameters ``p``.

    ``value`` is the turn's held input, ``radius`` its steady radius on level ground
    (m): a turn runs for its entry and three times a quarter turn's time at that radius.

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
        entry = abs(turn) / HOLD_RATE if kind_s.name == "articulation" else HOLD_RISE
        duration = 0.05 * math.ceil((entry + 3 * (math.pi / 2) * radius / SPEED) / 0.05)
    run = simulate(model, prog, duration, 0.05, x0, p, warn=False)
    off = lift_off(run)
    turned = True
    if kind != "straight":  # up to a quarter turn
        past = np.flatnonzero(np.abs(run.columns["theta"]) >= math.pi / 2)
        turned = bool(past.size)
        if turned:
            run = _cut(run, int(past[0]))
            if off is not None and off[0] > past[0]:
                off = None
    if off is not None:
        run = _cut(run, off[0])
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
                   p, warn=False)
    if not run.success or lift_off(run) is not None:
        return x0
    x = np.array([run.columns[n][-1] for n in model.state_names])
    for n in ("X", "Y", "theta"):
        x[model.state_names.index(n)] = 0.0
    return x


def _margins(run: SimResult) -> dict:
    c = run.columns
    units = [k.removeprefix("load_transfer_") for k in c if k.startswith("load_transfer_")]
    ltr = max(float(np.max(c[f"load_transfer_{u}"])) for u in units)
    return {"peak_load_transfer": ltr, "min_liftoff_margin": 1.0 - ltr,
            "min_slide_margin": min(float(np.min(c[f"slide_margin_{u}"])) for u in units)}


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


def _draw_limits(rows: list[dict]):
    fig, axes = subplots(1, len(TERRAINS), figsize=(11, 4), sharey=True)
    width = 0.25
    for ax, terrain in zip(np.atleast_1d(axes), TERRAINS, strict=True):
        for j, kind in enumerate(MANEUVERS):
            vals = [next(r["limit_deg"] for r in rows if r["terrain"] == terrain
                         and r["layout"] == lay and r["maneuver"] == kind) for lay in LAYOUTS]
            stops = [next(r["stopped_by"] for r in rows if r["terrain"] == terrain
                          and r["layout"] == lay and r["maneuver"] == kind) for lay in LAYOUTS]
            x = np.arange(len(LAYOUTS)) + (j - 1) * width
            bars = ax.bar(x, vals, width, label=kind)
            for b, stop in zip(bars, stops, strict=True):
                mark = {"slides": "s", "lift_off": "L", "none": "+", "failed": "f",
                        "jackknife": "j", "no_turn": "n"}.get(stop, "?")
                ax.text(b.get_x() + b.get_width() / 2, b.get_height() + 0.3, mark,
                        ha="center", fontsize=8)
        ax.set_xticks(np.arange(len(LAYOUTS)), LAYOUTS)
        ax.set_title(f"{terrain}")
        ax.grid(True, axis="y", alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel("largest side slope (deg)")
    np.atleast_1d(axes)[0].legend(fontsize=8, title="manoeuvre", title_fontsize=8)
    fig.suptitle(f"Full size at {SPEED:g} m/s: the largest side slope of each manoeuvre "
                 "(above it s: slides, L: a track lifts off, j: jackknife, n: cannot turn; "
                 "+: beyond the bracket)", fontsize=10)
    return fig


def _draw_margins(runs: dict):
    """Lift-off margin against the heading turned, on the GEP_SLOPE side slope (hard)."""
    fig, axes = subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, kind in zip(axes, ("uphill", "downhill"), strict=True):
        for k, layout in enumerate(LAYOUTS):
            run = runs[("hard", layout)][kind]
            c = run.columns
            units = [n.removeprefix("load_transfer_") for n in c
                     if n.startswith("load_transfer_")]
            margin = 1.0 - np.max([c[f"load_transfer_{u}"] for u in units], axis=0)
            ax.plot(np.degrees(np.abs(c["theta"])), margin, color=f"C{k}", label=layout)
            straight = runs[("hard", layout)]["straight"].columns
            s_margin = 1.0 - max(float(np.max(straight[f"load_transfer_{u}"])) for u in units)
            ax.axhline(s_margin, color=f"C{k}", ls=":", lw=1)
        ax.set_xlabel("heading turned (deg)")
        ax.set_title(f"turning {kind} on a {GEP_SLOPE:g}-degree side slope (hard ground)",
                     fontsize=10)
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("lift-off margin 1 - LTR, smallest unit (-)")
    axes[0].legend(fontsize=8, title="dotted: straight traverse", title_fontsize=8)
    return fig


def write_section(out, limit_runs: dict, comparisons: dict) -> dict:
    """The section's files into ``out/slopes``; returns what its report needs.

    ``limit_runs``: (terrain, layout) -> :func:`limits`' return; ``comparisons``: case ->
    the comparison run (written by the caller with ``atvsteer compare``'s writer).
    """
    from .output import save_figure

    folder = out / "slopes"
    folder.mkdir(parents=True, exist_ok=True)
    rows = [r for t in TERRAINS for lay in LAYOUTS for r in limit_runs[(t, lay)]["rows"]]
    write_rows(folder / "limits.csv", rows, LIMIT_COLUMNS)
    save_figure(_draw_limits(rows), folder / "limits.png")
    runs = {key: val["runs"] for key, val in limit_runs.items()}
    save_figure(_draw_margins(runs), folder / "margins.png")
    return {"rows": rows, "comparisons": comparisons}


def slope_claims(rows: list[dict]) -> list[dict]:
    """The Gibson-Elliott-Persson observation, claim by claim, from the limit rows."""
    def row(terrain, layout, kind):
        return next(r for r in rows if r["terrain"] == terrain and r["layout"] == layout
                    and r["maneuver"] == kind)

    out = []
    a_s, a_u = row("hard", "articulated", "straight"), row("hard", "articulated", "uphill")
    s_s, s_u = row("hard", "single", "straight"), row("hard", "single", "uphill")
    drop_a = a_s["min_liftoff_margin_gep"] - a_u["min_liftoff_margin_gep"]
    drop_s = s_s["min_liftoff_margin_gep"] - s_u["min_liftoff_margin_gep"]
    out.append({
        "claim": f"Turning uphill lowers the articulated vehicle's lift-off margin (on a "
                 f"{GEP_SLOPE:g}-degree side slope, hard ground, {SPEED:g} m/s)",
        "measured": f"smallest 1 - LTR {a_u['min_liftoff_margin_gep']:.3f} turning uphill "
                    f"against {a_s['min_liftoff_margin_gep']:.3f} straight (a drop of "
                    f"{drop_a:.3f})",
        "holds": drop_a > 0, "figure": "margins.png"})
    a_d = row("hard", "articulated", "downhill")
    out.append({
        "claim": "... more than turning downhill does",
        "measured": f"smallest 1 - LTR {a_d['min_liftoff_margin_gep']:.3f} turning downhill, "
                    f"{a_u['min_liftoff_margin_gep']:.3f} uphill: in this model the "
                    "articulated vehicle loses most of the margin in either turn",
        "holds": a_u["min_liftoff_margin_gep"] < a_d["min_liftoff_margin_gep"],
        "figure": "margins.png"})
    out.append({
        "claim": "... and by more than the single unit's, turning on the same radius",
        "measured": f"the single unit's drop {drop_s:.3f} (margin "
                    f"{s_u['min_liftoff_margin_gep']:.3f} uphill, "
                    f"{s_s['min_liftoff_margin_gep']:.3f} straight); the "
                    f"articulated's {drop_a:.3f}",
        "holds": drop_a > drop_s, "figure": "margins.png"})
    for terrain in TERRAINS:
        st, up = row(terrain, "articulated", "straight"), row(terrain, "articulated", "uphill")
        out.append({
            "claim": f"Turning uphill lowers the largest side slope the articulated vehicle "
                     f"masters ({terrain})",
            "measured": f"{up['limit_deg']:.4g} deg turning uphill ({up['stopped_by']} above "
                        f"it) against {st['limit_deg']:.4g} deg straight "
                        f"({st['stopped_by']})",
            "holds": up["limit_deg"] < st["limit_deg"], "figure": "limits.png"})
    return out


def slopes_report(data: dict) -> str:
    """The section's block of the report (Markdown)."""
    from .report import compare_table

    rows = data["rows"]
    L = ["", "## Slopes (`results/slopes/`)", "",
         "Ground that is not level (docs/model.md section 4a): the weight's component "
         "along the ground at each unit's CG, its moments in the load transfer, the "
         "normal load on the road wheels. Full size at "
         f"{SPEED:g} m/s; the coupled vehicle's rear towed. A manoeuvre starts straight "
         "across the slope (the ground rising to the left); *uphill* turns left until "
         "the heading has turned 90 deg, *downhill* right; the articulated vehicle holds "
         f"its joint at {math.degrees(TURN_ZETA):g} deg, the skid-steered ones the speed "
         "ratio of the same steady radius on level ground (`scenarios/slopes.py`).", "",
         "### The largest side slope of each manoeuvre (`limits.csv`, `limits.png`)", "",
         md_row(["ground", "layout", "straight (deg)", "uphill (deg)", "downhill (deg)",
                 f"lift-off margin at {GEP_SLOPE:g} deg: straight / uphill / downhill"]),
         "|---|---|---|---|---|---|"]
    for terrain in TERRAINS:
        for layout in LAYOUTS:
            r = {k: next(x for x in rows if x["terrain"] == terrain and x["layout"] == layout
                         and x["maneuver"] == k) for k in MANEUVERS}
            L.append(md_row([terrain, layout] + [
                f"{r[k]['limit_deg']:.4g} ({r[k]['stopped_by']})" for k in MANEUVERS]
                + [" / ".join(f"{r[k]['min_liftoff_margin_gep']:.3f}" for k in MANEUVERS)]))
    L += ["", "In parentheses what happens just above the limit: `slides` (the tracks cannot "
          "hold the vehicle on the slope), `lift_off` (a track loses its load), `none` "
          f"(still fine at {BRACKET[1]:g} deg). ![limits](slopes/limits.png)", "",
          "### The Gibson-Elliott-Persson observation (`margins.png`)", "",
          "Gibson, Elliott and Persson (J. Terramechanics 8(2), 65-79, 1971) found that "
          "frame steering lowered the side-slope stability of articulated-frame machines "
          "turning uphill. The model here has no roll freedom at the joint and no "
          "suspension roll (docs/model.md section 4a): each unit tips about its own "
          "downhill track, loaded by its own weight, the joint's force and the turn. "
          "The articulated vehicle's margin falls as soon as the joint turns (the joint's "
          "force, at the joint's height, rolls both units); its dip near 20 deg of heading "
          "is where the joint reaches its held angle and the servo stops the rear unit's "
          "yaw (a time constant of 0.05 s).", "",
          md_row(["claim", "measured", "holds", "figure"]), "|---|---|---|---|"]
    for c in slope_claims(rows):
        L.append(md_row([c["claim"], c["measured"], "yes" if c["holds"] else "no",
                         c["figure"]]))
    L += ["", "![margins](slopes/margins.png)", "",
          "### The three layouts steered optimally on slopes (`compare/`)", ""]
    for case, run in data["comparisons"].items():
        cmp = run.comparison
        pr = next(iter(run.problems.values()))
        g = pr.vehicle.ground
        L += [f"#### {case}: {pr.path.description.get('kind')} on grade {g.grade:.4g} deg, "
              f"cross slope {g.cross_slope:.4g} deg (`scenarios/cases/{case}.toml`)", "",
              f"![{case} paths](slopes/compare/{case}/compare_paths.png)", "",
              *compare_table(cmp)]
        names = cmp.metrics
        L += ["Winners (optimal rows `ok` and inside the corridor): " + "; ".join(
            f"{names[m][0]}: {w}" for m, w in cmp.winners().items()) + ".", ""]
        for r in cmp.rows:
            if r["status"] != "ok" or r["reason"]:
                L.append(f"- {r['layout']}, {r['kind']}: **{r['status']}**"
                         + (f": {r['reason']}" if r["reason"] else ""))
    return "\n".join(L) + "\n"
