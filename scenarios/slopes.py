"""The slopes section of ``reproduce`` (``results/slopes/``): the questions a user asks.

On ground that is not level (docs/model.md section 4a) this section measures, for the
three layouts (the coupled vehicle with its rear towed, the paper's layout) at full size,
with the side-slope limits of :mod:`atvsteer.studies.sideslope`:

- the largest side slope each traverses straight, turning uphill and turning downhill,
  on hard ground and on a soil preset, and what stops it there (a track lifts off, or
  the vehicle slides down), by bisection on the cross slope;
- the lift-off margin (1 - the load-transfer ratio) along those manoeuvres on a side
  slope of 15 degrees: the Gibson-Elliott-Persson observation (J. Terramechanics 8(2),
  65-79, 1971: frame steering lowered the side-slope stability of articulated-frame
  machines when turning uphill) tested on the articulated vehicle against the single
  unit (:func:`slope_claims`);
- the three layouts steered optimally through a lane change across a 15-degree side
  slope and a turn up a 20-percent grade (the comparison files
  :data:`COMPARE_CASES`, written by ``atvsteer compare``'s own writer).
"""

from __future__ import annotations

import math

import numpy as np

from atvsteer.dynamics.io import write_rows
from atvsteer.dynamics.plots import subplots
from atvsteer.studies.sideslope import (
    BRACKET,
    GEP_SLOPE,
    LAYOUTS,
    LIMIT_COLUMNS,
    MANEUVERS,
    SPEED,
    STRAIGHT_S,
    TERRAINS,
    TOLERANCE_DEG,
    TURN_ZETA,
)

from .output import md_row

__all__ = ["COMPARE_CASES", "write_section", "slopes_report", "slope_claims"]

#: The comparison files of the section.
COMPARE_CASES = ("slope_lane_change", "slope_turn_grade")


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
    L += ["", f"Each limit by bisection to within {TOLERANCE_DEG:g} deg; in parentheses what "
          "happens just above it: `slides` (the tracks cannot hold the vehicle on the "
          "slope: the ground under them moving downhill faster than 0.5 m/s at the end of "
          f"the run, {STRAIGHT_S:g} s straight), `lift_off` (a track loses its load), "
          "`no_turn` (the turn did not reach 90 deg in three times a quarter turn's time on "
          f"level ground), `none` (still fine at {BRACKET[1]:g} deg). "
          "![limits](slopes/limits.png)", "",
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
