"""Steady-turning sweeps of a scenario: the table, its CSV and its figure."""

from __future__ import annotations

import math

from atvsteer.dynamics.io import write_rows
from atvsteer.dynamics.model import build_model
from atvsteer.dynamics.plots import subplots
from atvsteer.dynamics.steady import SteadyPoint, SteadySolver
from atvsteer.dynamics.steering import steering_of

from .errors import ScenarioError
from .loader import LIMITS, Scenario, refuse_unread

__all__ = ["plot_slope_turns", "STEADY_COLUMNS", "SOIL_STEADY_COLUMNS", "SOIL_FORCE_COLUMNS",
           "soil_forces",
           "steady_rows", "run_steady", "write_steady_csv", "plot_steady",
           "steady_force_curves", "sweep_values"]

STEADY_COLUMNS = ("input", "status", "zeta_deg", "eps", "R_m", "R_over_L", "beta_front_deg",
                  "beta_rear_deg", "yaw_rate", "vx_front", "FG_front_left", "FG_front_right",
                  "FG_rear_left", "FG_rear_right", "slip_power_W", "slip_power_front_W",
                  "slip_power_rear_W", "slip_power_per_weight",
                  "joint_torque", "min_load", "max_real_eig", "residual")

#: Per unit and track, the soil's forces (docs/model.md section 3a): the gross thrust and
#: the drawbar pull of each unit, the compaction resistance of each track, N (NaN for
#: the rear of a single unit).
SOIL_FORCE_COLUMNS = ("thrust_front_N", "thrust_rear_N", "drawbar_front_N", "drawbar_rear_N",
                      "compaction_front_left_N", "compaction_front_right_N",
                      "compaction_rear_left_N", "compaction_rear_right_N")

#: The columns the soil model adds (docs/model.md section 3a), after STEADY_COLUMNS.
SOIL_STEADY_COLUMNS = ("sinkage_max_m", "sinkage_front_left_m", "sinkage_front_right_m",
                       "sinkage_rear_left_m", "sinkage_rear_right_m",
                       "compaction_per_weight", *SOIL_FORCE_COLUMNS, "sprocket_power_W",
                       "reason")


def soil_forces(outputs: dict) -> dict:
    """The :data:`SOIL_FORCE_COLUMNS` of a steady turn's model outputs (NaN if none)."""
    def num(key):
        return float(outputs[key]) if key in outputs else math.nan

    out = {}
    for u in ("front", "rear"):
        out[f"thrust_{u}_N"] = num(f"thrust_{u}")
        out[f"drawbar_{u}_N"] = num(f"drawbar_{u}")
        for sd in ("left", "right"):
            out[f"compaction_{u}_{sd}_N"] = num(f"compaction_{u}_{sd}")
    return out


def sweep_values(s: Scenario) -> tuple[str, list[float]]:
    """The swept input of the scenario: ("zeta", rad values) or ("eps", values)."""
    if s.doc.design:
        raise ScenarioError(f"{s.source}: design: co-design is for optimize scenarios only")
    sw = s.doc.sweep
    if sw is None or (sw.zeta is None and sw.eps is None):
        raise ScenarioError(f"{s.source}: sweep: missing required table [sweep] with "
                            "zeta = [...] (deg, articulated) or eps = [...]")
    st = steering_of(s.doc.layout)
    kind = st.variable
    other = next(k for k in ("zeta", "eps") if k != kind)
    if getattr(sw, kind) is None or getattr(sw, other) is not None:
        unit = f" ({st.unit})" if st.unit else ""
        raise ScenarioError(f"{s.source}: sweep: layout {s.doc.layout!r} sweeps "
                            f"{kind}{unit}, not {other}")
    if st.jointed:
        lim = math.degrees(s.vehicle.hinge.articulation_limit)
        bad = [z for z in getattr(sw, kind) if abs(z) > lim]
        if bad:
            raise ScenarioError(f"{s.source}: sweep.{kind} = {bad[0]:g} deg is beyond the "
                                f"joint stop: values must lie in [-{lim:.4g}, {lim:.4g}] deg "
                                "(joint.articulation_limit)")
    refuse_unread(s, "steady")
    values = [st.to_si(z) for z in getattr(sw, kind)]
    steps = continuation_steps(s.doc.layout, values)
    if steps > LIMITS["continuation_steps"]:
        raise ScenarioError(f"{s.source}: sweep.{kind}: the sweep needs {steps} continuation "
                            f"steps, more than the limit of {LIMITS['continuation_steps']}; "
                            "sweep fewer or closer values")
    return kind, values


def continuation_steps(layout: str, values) -> int:
    """Continuation steps a sweep walks (from straight running, then value to value)."""
    walk = [steering_of(layout).straight, *values]
    return sum(SteadySolver.continuation_steps(layout, a, b)
               for a, b in zip(walk[:-1], walk[1:], strict=False))


def steady_rows(points: list[SteadyPoint], kind: str, s: Scenario) -> list[dict]:
    """One row per point (NaN where no solution), keyed by :data:`STEADY_COLUMNS`."""
    v = s.vehicle
    L = v.front.contact_length
    rows = []
    for pt in points:
        o = pt.outputs
        g = o.get

        def num(key, o=o, g=g):
            return float(g(key, math.nan)) if o else math.nan

        row = {"input": pt.input if kind == "eps" else math.degrees(pt.input),
               "status": pt.status,
               "zeta_deg": math.degrees(num("zeta")) if "zeta" in (o or {"zeta": 0}) else 0.0,
               "eps": pt.input if kind == "eps" else math.nan,
               "R_m": num("turn_radius_front"),
               "R_over_L": num("turn_radius_front") / L,
               "beta_front_deg": math.degrees(num("beta_front")),
               "beta_rear_deg": math.degrees(num("beta_rear")),
               "yaw_rate": num("yaw_rate_front"), "vx_front": num("vx_front"),
               "FG_front_left": num("FG_front_left"), "FG_front_right": num("FG_front_right"),
               "FG_rear_left": num("FG_rear_left"), "FG_rear_right": num("FG_rear_right"),
               "slip_power_W": num("slip_power"),
               "slip_power_front_W": num("slip_power_front"),
               "slip_power_rear_W": num("slip_power_rear") if "rear" in v.units else 0.0,
               "slip_power_per_weight": num("slip_power") / v.total_weight,
               "joint_torque": num("joint_torque"), "min_load": num("min_load"),
               "max_real_eig": pt.max_real_eig, "residual": pt.residual}
        if "rear" not in v.units:  # no joint: no angle
            row["zeta_deg"] = 0.0
        if v.terrain.is_soil:
            row["sinkage_max_m"] = num("sinkage_max")
            for u in ("front", "rear"):
                for sd in ("left", "right"):
                    row[f"sinkage_{u}_{sd}_m"] = num(f"sinkage_{u}_{sd}")
            row["compaction_per_weight"] = sum(
                num(f"compaction_{u}_{sd}") for u in v.units
                for sd in ("left", "right")) / v.total_weight
            row.update(soil_forces(o or {}))
            row["sprocket_power_W"] = num("sprocket_power")
            row["reason"] = pt.reason
        rows.append(row)
    return rows


def run_steady(s: Scenario) -> tuple[list[dict], str]:
    """Solve the scenario's sweep; returns the rows and the swept input's name.

    On ground that is not level there is no steady turn: each input is held in a run
    and its drifting turn measured (:func:`~atvsteer.dynamics.slopeturn.slope_turn`),
    one row of :data:`~atvsteer.dynamics.slopeturn.SLOPE_TURN_COLUMNS` each.
    """
    from .console import progress_bar

    kind, values = sweep_values(s)
    if not s.vehicle.ground.is_level:
        from atvsteer.dynamics.slopeturn import slope_turn

        model = build_model(s.vehicle)
        rows = []
        with progress_bar(total=len(values), desc=f"slope turns {kind}", unit="pt",
                          delay=2.0, leave=False) as bar:
            for value in values:
                rows.append(slope_turn(model, s.doc.speed, value).row(s.vehicle.layout))
                bar.update(1)
        return rows, kind
    solver = SteadySolver(build_model(s.vehicle), s.doc.speed)
    with progress_bar(total=len(values), desc=f"steady {kind}", unit="pt", delay=2.0,
              leave=False) as bar:
        points = solver.sweep(values, progress=bar.update)
    return steady_rows(points, kind, s), kind


def write_steady_csv(rows: list[dict], path) -> None:
    """Write the rows with a header; missing values as ``nan``."""
    from atvsteer.dynamics.slopeturn import SLOPE_TURN_COLUMNS

    if rows and "drift_m" in rows[0]:  # turns on a slope
        write_rows(path, rows, SLOPE_TURN_COLUMNS)
        return
    soil = bool(rows) and "reason" in rows[0]
    write_rows(path, rows, STEADY_COLUMNS + (SOIL_STEADY_COLUMNS if soil else ()))


def plot_slope_turns(rows: list[dict], kind: str, layout: str, title: str = ""):
    """Turns on a slope against the held input (rows of :func:`run_steady` on a slope).

    Mean radius, drift per revolution and peak load-transfer ratio, with the inputs whose
    run lifted a track, slid or did not turn marked.

    Parameters
    ----------
    rows : list of dict
        :data:`~atvsteer.dynamics.slopeturn.SLOPE_TURN_COLUMNS` rows.
    kind : str
        The swept input (``zeta`` in deg or ``eps``).
    layout : str
        The vehicle's layout (its straight input).
    title : str
        The figure's title.
    """
    fig, axes = subplots(1, 3, figsize=(12, 4))
    unit = " (deg)" if kind == "zeta" else " (-)"
    ok = [r for r in rows if r["status"] == "ok"]
    straight = steering_of(layout).from_si(steering_of(layout).straight)
    for side, pick in (("left turns", lambda r: r["input"] > straight),
                       ("right turns", lambda r: r["input"] < straight)):
        turns = sorted((r for r in ok if math.isfinite(r["R_m"]) and pick(r)),
                       key=lambda r: r["input"])
        x = [r["input"] for r in turns]
        axes[0].plot(x, [r["R_m"] for r in turns], "o-", ms=3, label=side)
        axes[1].plot(x, [r["drift_m"] for r in turns], "o-", ms=3, label=side)
    axes[0].set_ylabel("mean radius of a revolution (m)")
    axes[1].set_ylabel("drift per revolution (m)")
    axes[0].legend(fontsize=7)
    axes[2].plot([r["input"] for r in ok], [r["peak_load_transfer"] for r in ok], "o-", ms=3,
                 label="ok")
    for status, mark in (("lift_off", "v"), ("slides", "x"), ("no_turn", "s"),
                         ("off_map", "+"), ("failed", "*")):
        bad = [r for r in rows if r["status"] == status]
        if bad:
            axes[2].plot([r["input"] for r in bad], [1.0] * len(bad), mark, ms=7,
                         label=f"{status} ({len(bad)})")
    axes[2].set_ylabel("peak load-transfer ratio (-)")
    axes[2].legend(fontsize=7)
    for ax in axes:
        ax.set_xlabel(f"held {kind}{unit}")
        ax.grid(True, alpha=0.3)
    fig.suptitle(title or "Turns on a slope")
    return fig


def steady_force_curves(ax, label: str, rows: list[dict], color: str) -> list[dict]:
    """Draw F2/G (outer) and F1/G (inner) of the front unit against R/L on ``ax``.

    Unstable steady turns get an open circle; rows without a steady turn, and those
    whose hitch angle is beyond ``joint.articulation_limit``, are counted in the legend.
    Returns the rows that have a steady turn, sorted by R/L.
    """
    good = sorted((r for r in rows if r["status"] in ("ok", "unstable")),
                  key=lambda r: r["R_over_L"])
    rl = [r["R_over_L"] for r in good]
    ax.plot(rl, [r["FG_front_right"] for r in good], "-o", ms=3, color=color,
            label=f"{label}: F2/G (outer)")
    ax.plot(rl, [r["FG_front_left"] for r in good], "--s", ms=3, color=color,
            label=f"{label}: F1/G (inner)")
    uns = [r for r in good if r["status"] == "unstable"]
    if uns:
        ax.plot([r["R_over_L"] for r in uns], [r["FG_front_right"] for r in uns], "o",
                mfc="none", ms=9, color=color, label=f"{label}: unstable steady turn")
    n_none = sum(r["status"] in ("no_solution", "spin") for r in rows)
    if n_none:
        ax.plot([], [], "x", color=color, label=f"{label}: {n_none} inputs with no steady "
                "turn")
    n_hitch = sum(r["status"] == "hitch_limit" for r in rows)
    if n_hitch:
        ax.plot([], [], "+", color=color, label=f"{label}: {n_hitch} inputs whose steady "
                "turn is beyond the hitch limit")
    return good


def plot_steady(series: dict[str, list[dict]], title: str = ""):
    """F1/G (inner) and F2/G (outer) of the front unit against R/L, as the paper's Fig. 10.

    ``series`` maps a label to its rows (see :func:`steady_force_curves`).
    """
    fig, ax = subplots(figsize=(7, 5))
    for k, (label, rows) in enumerate(series.items()):
        steady_force_curves(ax, label, rows, f"C{k}")
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("non-dimensional turning radius R/L (-)")
    ax.set_ylabel("tractive force F/G (-)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(title or "Steady turning: tractive forces of the front unit")
    return fig
