"""The train of three units against two and one of the same weight (``reproduce``'s part).

Issue 34 asks: does a third unit cost slip or sprocket force on the lane change and the
90-degree turn, and how much off-tracking does it add? Each task is a comparison file
(:data:`CASES`, ``equal_weight = true``: the train of three full-size units, the
two-unit articulated vehicle and the single unit each carrying the train's total weight)
run by ``atvsteer compare``'s own functions; this module tabulates what they found and
draws the units' paths. The off-tracking of a run is the largest distance of its last
unit's CG from the path, measured where that CG is on the path's length (the front CG
keeps the corridor by construction).
"""

from __future__ import annotations

import itertools

import numpy as np

from atvsteer.dynamics.plots import subplots, units_in

__all__ = ["CASES", "offtracking", "train_report", "plot_train_paths"]

#: The comparison files of the train's part, in the report's order.
CASES = ("train_lane_change", "train_turn90")

#: The rows of the train's table: the comparison's layouts, the train first.
LAYOUTS = ("train", "articulated", "single")


def _rear_offset(resim, path):
    """(s, e) of the rearmost unit's CG of a run, where it projects inside the path."""
    rear = units_in(resim.columns)[-1]
    s, e = path.to_frenet(resim[f"x_{rear}"], resim[f"y_{rear}"])
    inside = (s > 1e-6) & (s < path.length - 1e-6)
    return s[inside], e[inside]


def offtracking(res, path) -> float:
    """Largest distance (m) of the rearmost unit's re-simulated CG from ``path``.

    Over the samples whose projection falls inside the path's length (before the start,
    the rear units are still on the lead-in behind it). NaN without a re-simulation.

    Parameters
    ----------
    res : OcpResult
        An optimum (its ``resim``).
    path : Path
        The path it follows.
    """
    if res.resim is None:
        return float("nan")
    _, e = _rear_offset(res.resim, path)
    return float(np.max(np.abs(e))) if e.size else float("nan")


def plot_train_paths(comparisons: dict, title: str = ""):
    """Each layout's optimum per task: every unit's CG path, and the rearmost one's offset.

    Upper row: the re-simulated CG paths of every unit in the plane; lower row: the
    rearmost unit's CG offset from the path against its arc length (cm), where the
    off-tracking shows at its true size. One column per task.

    Parameters
    ----------
    comparisons : dict
        Task -> (Comparison, problems), as :func:`train_report` takes.
    title : str
        The figure's title.
    """
    fig, axes = subplots(2, len(comparisons), figsize=(6 * len(comparisons), 8),
                         squeeze=False, gridspec_kw={"height_ratios": [3, 2]})
    for col, (task, (cmp, problems)) in enumerate(comparisons.items()):
        ax, bx = axes[0][col], axes[1][col]
        path = next(iter(problems.values())).path
        ax.plot(path.x, path.y, color="0.6", lw=3, alpha=0.5, label="path")
        for k, name in enumerate(LAYOUTS):
            res = cmp.results.get(name)
            if res is None or res.resim is None:
                continue
            units = units_in(res.resim.columns)
            for u, ls in zip(units, itertools.cycle(("-", "--", ":", "-.")), strict=False):
                ax.plot(res.resim[f"x_{u}"], res.resim[f"y_{u}"], ls, color=f"C{k}", lw=1.2,
                        label=f"{name}: {u} CG")
            sr, er = _rear_offset(res.resim, path)
            bx.plot(sr, 100 * er, color=f"C{k}", label=f"{name}: {units[-1]} CG")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("X (m)")
        ax.set_ylabel("Y (m)")
        ax.grid(True, alpha=0.3)
        ax.set_title(task, fontsize=10)
        ax.legend(fontsize=7)
        bx.axhline(0, color="0.5", lw=0.8)
        bx.set_xlabel("arc length of the rearmost CG's projection s (m)")
        bx.set_ylabel("rearmost CG offset from the path (cm)")
        bx.grid(True, alpha=0.3)
        bx.legend(fontsize=7)
    fig.suptitle(title or "Optimal paths of every unit, equal total weight")
    return fig


def _row(cmp, problems, name) -> dict:
    row = next((r for r in cmp.rows if r["layout"] == name and r["kind"] == "optimal"), None)
    res = cmp.results.get(name)
    pr = problems[name]
    return {"ok": bool(row and row["status"] == "ok" and row["in_corridor"]),
            "status": row["status"] if row else "missing",
            "slip": row["slip_energy_per_weight_m"] if row else float("nan"),
            "peak": row["peak_FG"] if row else float("nan"),
            "torque": row["torque"] if row else float("nan"),
            "off": offtracking(res, pr.path) if res is not None else float("nan"),
            "units": len(pr.vehicle.units), "tracks": 2 * len(pr.vehicle.units)}


def _pct(new: float, old: float) -> str:
    """The change from ``old`` to ``new`` in per cent, to the digits that show it."""
    d = 100 * (new / old - 1)
    return f"{d:+.1f} %" if abs(d) >= 0.1 else f"{d:+.2f} %"


def train_report(comparisons: dict, folder: str = "trains") -> str:
    """The train's part of the report: a claims-style table and what it says.

    Parameters
    ----------
    comparisons : dict
        Task (a name of :data:`CASES`) -> (Comparison, problems) of its comparison.
    folder : str
        Where the part's files are, relative to the report (for the links).
    """
    L = ["", "## A train of three units (`layout = \"train\"`)", "",
         "A chain of three full-size units (Table 1's unit three times, each joint the "
         "paper's joint: an assumption, no such vehicle is in the paper) steered at both "
         "joints, one optimal rate profile per joint (docs/model.md section 5a), against "
         "the two-unit articulated vehicle and the single unit **of the same total "
         "weight** (their units' masses scaled up, their dimensions kept: an assumption), "
         "each steered optimally for minimal slip in the same corridor "
         "(`atvsteer compare` with `equal_weight = true`). Off-tracking: the largest "
         "distance of the rearmost CG from the path, over the part of the path it covers "
         "while the front CG drives the whole (the lower panels). Files: `trains/<task>/` (a "
         "comparison's files) and `trains/paths.png`.", "",
         f"![paths of every unit]({folder}/paths.png)", "",
         "| task | layout | status | slip/G (J/N) | peak \\|F\\|/G | int (F/G)^2 (s) | "
         "off-tracking (m) |", "|---|---|---|---|---|---|---|"]
    verdicts = []
    for task, (cmp, problems) in comparisons.items():
        rows = {n: _row(cmp, problems, n) for n in LAYOUTS if n in problems}
        for n, r in rows.items():
            off = f"{r['off']:.3g}" if r["units"] > 1 else "- (one unit \\*)"
            L.append(f"| {task} | {n} | {r['status']} | {r['slip']:.4g} | {r['peak']:.4g} | "
                     f"{r['torque']:.4g} | {off} |")
        t, a = rows.get("train"), rows.get("articulated")
        if t and a and t["ok"] and a["ok"]:
            verdicts.append(
                f"- {task}: the third unit changes the slip energy per weight by "
                f"{_pct(t['slip'], a['slip'])}, the peak sprocket force per "
                f"weight by {_pct(t['peak'], a['peak'])}, and the "
                f"off-tracking of the rearmost CG from {a['off']:.3g} m to "
                f"{t['off']:.3g} m.")
        else:
            verdicts.append(f"- {task}: no pair of feasible optima to compare "
                            f"(train {t['status'] if t else 'missing'}, articulated "
                            f"{a['status'] if a else 'missing'}).")
    L += ["", "Does a third unit cost slip or sprocket force, and how much off-tracking "
          "does it add (train against the two-unit articulated vehicle of the same "
          "weight, both optimal)?", "", *verdicts, "",
          "\\* A single unit's only CG is the front CG, which the corridor holds: its "
          "offset is the corridor's, not off-tracking, and is not compared.", "",
          "The integral of (F/G)^2 sums over the tracks (the train six, the articulated "
          "vehicle four, the single unit two): the same total sprocket force shared by "
          "n tracks adds up to 1/n of one track's square, so it measures the drive's "
          "effort with the number of sprockets included (the torque objective, the "
          "comparison's winner on it); the peak |F|/G is per track.", ""]
    return "\n".join(L) + "\n"
