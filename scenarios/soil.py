"""The soft-ground section of ``reproduce`` (``results/soil/``): the paper's claims, tested.

The paper argues for articulated steering on soft ground ("track slippage and sinkage
increase power requirements when steering on soft ground") and concludes that the
articulated vehicle needs "significantly smaller" sprocket forces, track slippage and
sinkage, "a significant gain in mobility and steerability on soft terrain which would be
impassable for a single unit". Its model, like the default one here, has hard ground
only. On the soil model (docs/model.md section 3a) this section measures:

- steady turns of the three layouts on each soil of :data:`SOILS`, full size and scale
  model: sinkage, slip and sprocket power per weight against the turning radius, and
  where each layout bogs down (:func:`steady_turns`);
- the three layouts steered optimally on :data:`TASKS` on each soil
  (:func:`comparisons`);
- the differential-gear study on snow against the one on hard ground;
- two published predictions reproduced (:func:`validation`);
- the claims, one by one, with the numbers (:func:`soil_claims`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from matplotlib.ticker import NullFormatter, ScalarFormatter

from atvsteer.dynamics.io import write_rows
from atvsteer.dynamics.model import build_model
from atvsteer.dynamics.params import vehicle_from_preset
from atvsteer.dynamics.plots import subplots
from atvsteer.dynamics.steady import SteadyReach, SteadySolver
from atvsteer.dynamics.steering import steering_of
from atvsteer.ocp.compare import CLAIMED_WINNER, SINGLE_UNIT

from .output import md_row
from .paper import CASES, Claim
from .steady_run import SOIL_FORCE_COLUMNS, soil_forces

__all__ = ["SOILS", "TASKS", "SOIL_STUDY", "STEADY_SWEEPS", "steady_turns", "mobility",
           "Mobility", "reach_of", "comparison", "write_section", "validation", "soil_claims",
           "draw_steady", "draw_validation", "STEADY_SOIL_COLUMNS", "SIGNIFICANT"]

#: The soils of the section (presets of :data:`dynamics.params.SOIL_PRESETS`).
SOILS = ("dry_sand", "clayey_soil", "snow")

#: The comparison tasks (scenario files; each run on every soil).
TASKS = ("soil_lane_change", "soil_turn90", "soil_tight_turn")

#: The differential-gear study on snow (and its hard-ground twin, run by reproduce).
SOIL_STUDY = "study_split_bias_snow"
HARD_STUDY = "study_split_bias"

#: A "significantly smaller" value: at least this much below the best other layout's.
SIGNIFICANT = 0.10

#: Steady sweeps: preset -> (speed, {layout: inputs}); inputs in scenario units (the
#: layout's steering variable: articulation angle in deg, or the speed ratio eps); the
#: coupled vehicle's rear towed (the paper's layout).
STEADY_SWEEPS: dict[str, tuple[float, dict[str, list[float]]]] = {
    "full_size": (2.0, {"articulated": list(range(2, 62, 4)),
                        "single": [1.05, 1.1, 1.2, 1.3, 1.5, 1.7, 2.0, 2.5, 3.0],
                        "coupled": [1.05, 1.1, 1.2, 1.3, 1.5, 1.7, 2.0]}),
    "scale_model": (0.2, {"articulated": list(range(2, 62, 4)),
                          "single": [1.05, 1.1, 1.2, 1.3, 1.5, 1.7, 2.0, 2.5, 3.0],
                          "coupled": [1.05, 1.1, 1.2, 1.3, 1.5, 1.7, 2.0]}),
}

STEADY_SOIL_COLUMNS = ("preset", "soil", "layout", "input", "status", "R_m", "R_over_L",
                       "sinkage_max_m", "slip_power_per_weight", "sprocket_power_per_weight",
                       "peak_FG", *SOIL_FORCE_COLUMNS, "reason")


def steady_turns(progress=None) -> tuple[list[dict], dict]:
    """Steady turns of every layout on every soil and preset, and where each bogs down.

    Returns (rows of :data:`STEADY_SOIL_COLUMNS`, edges): ``edges[(preset, soil,
    layout)]`` is ``(input, R)``: the last steady turn, refined by bisection between the
    swept inputs (:meth:`~dynamics.steady.SteadySolver.edge`), before the first swept
    input at which the vehicle bogs down (None where no swept input bogs down), in
    scenario units (deg or ratio) and m.
    """
    rows, edges = [], {}
    for preset, (speed, sweeps) in STEADY_SWEEPS.items():
        for soil in SOILS:
            for layout, inputs in sweeps.items():
                v = vehicle_from_preset(preset, layout, terrain={"preset": soil})
                m = build_model(v)
                st = steering_of(layout)
                vals = [st.to_si(a) for a in inputs]  # scenario units (deg or ratio) to SI
                G, L = v.total_weight, v.front.contact_length
                solver = SteadySolver(m, speed)
                pts = solver.sweep(vals)
                for value, pt in zip(inputs, pts, strict=True):
                    o = pt.outputs
                    def num(k, o=o):
                        return (float(o[k]) if o else math.nan)
                    fg = [abs(num(f"FG_{u}_{s}")) for u in v.units for s in ("left", "right")]
                    rows.append({"preset": preset, "soil": soil, "layout": layout,
                                 "input": value, "status": pt.status,
                                 "R_m": num("turn_radius_front"),
                                 "R_over_L": num("turn_radius_front") / L,
                                 "sinkage_max_m": num("sinkage_max"),
                                 "slip_power_per_weight": num("slip_power") / G,
                                 "sprocket_power_per_weight": num("sprocket_power") / G,
                                 "peak_FG": max(fg), **soil_forces(o or {}),
                                 "reason": pt.reason})
                stuck = next((k for k, pt in enumerate(pts) if pt.status == "immobile"), None)
                edge = None
                if stuck and pts[stuck - 1].status in ("ok", "unstable"):
                    last = solver.edge(vals[stuck - 1], vals[stuck], pts[stuck - 1])
                    edge = (st.from_si(last.input),
                            float(abs(last.outputs["turn_radius_front"])))
                edges[(preset, soil, layout)] = edge
                if progress is not None:
                    progress()
    return rows, edges


@dataclasses.dataclass(frozen=True)
class Mobility:
    """How tight a layout turns steadily on a soil, and where it bogs down.

    Attributes
    ----------
    reach : SteadyReach
        The tightest steady turn within the layout's steering bounds of the optimal
        steering problem (:func:`ocp.compare.steady_reach`: the one search behind every
        "smallest steady turn" the tool reports, a comparison's hints included).
    immobile : int
        Swept inputs (:data:`STEADY_SWEEPS`) at which the vehicle bogs down.
    edge : tuple of (float, float) or None
        (input in scenario units, R in m) of the last steady turn before the first
        swept input that bogs down (:func:`steady_turns`), None if none bogs down.
    """

    reach: SteadyReach
    immobile: int
    edge: tuple[float, float] | None

    def text(self, layout: str) -> str:
        """The facts in words (the report's table and claims)."""
        st = steering_of(layout)
        unit = st.unit
        first = f"R = {self.reach.radius:.4g} m at {_input(st, self.reach.steer)}"
        if self.edge is None:
            return first
        at, R = self.edge
        return (f"{first}; steered tighter, its turn widens to R = {R:.4g} m at "
                f"{at:.4g}{' ' + unit if unit else ''}, beyond which it bogs down "
                f"({self.immobile} swept inputs)")


def _input(st, value: float) -> str:
    """A steady input (SI) in the scenario's words: ``zeta 12.3 deg`` or ``eps 1.17``."""
    v = st.from_si(value)
    return f"{st.variable} {v:.4g}{' ' + st.unit if st.unit else ''}"


def reach_of(preset: str, soil: str) -> dict:
    """(preset, soil, layout) -> the tightest steady turn of each swept layout on ``soil``.

    :func:`ocp.compare.steady_reach` of a problem with the layout's default steering
    bounds at the sweep's speed (:data:`STEADY_SWEEPS`): the same search, on the same
    vehicle, as a comparison's hint.
    """
    from atvsteer.ocp.compare import steady_reach
    from atvsteer.ocp.path import straight
    from atvsteer.ocp.problem import Problem

    speed, sweeps = STEADY_SWEEPS[preset]
    out = {}
    for layout in sweeps:
        v = vehicle_from_preset(preset, layout, terrain={"preset": soil})
        pr = Problem(vehicle=v, path=straight(10 * v.front.contact_length), speed=speed)
        out[(preset, soil, layout)] = steady_reach(pr, build_model(v))
    return out


def mobility(steady_rows: list[dict], edges: dict, reach: dict) -> dict:
    """(preset, soil, layout) -> :class:`Mobility` of every swept vehicle.

    :func:`reach_of`'s turns ``reach``, the sweep's immobile inputs and its edges
    (:func:`steady_turns`).
    """
    return {key: Mobility(r, sum(row["status"] == "immobile" for row in steady_rows
                                 if (row["preset"], row["soil"], row["layout"]) == key),
                          edges[key]) for key, r in reach.items()}


def comparison(task: str, soil: str):
    """One task of :data:`TASKS` on one soil: its :class:`~.compare_run.CompareRun`."""
    from .compare_run import run_comparison

    return run_comparison(CASES / f"{task}.toml", tables={"terrain": {"preset": soil}})


# --- validation against published predictions -------------------------------------------

def _straight_vehicle(soil: str, wheels: int):
    """Full-size single unit with uniform pressure (no CG height: no load transfer)."""
    return vehicle_from_preset("full_size", "single", terrain={"preset": soil},
                               front={"cg_height": 0.0, "road_wheels": wheels})


def janosi_hanamoto(i, A_c, W_tan, K, L):
    """Janosi and Hanamoto's thrust of a uniformly loaded track pair at slip ``i``, N.

    F = (A c + W tan(phi)) (1 - K / (i L) (1 - exp(-i L / K))) (Janosi and Hanamoto 1961;
    Wong, Theory of Ground Vehicles, eq. 2.56 of the 3rd edition).
    """
    i = np.asarray(i, float)
    return (A_c + W_tan) * (1 - K / (i * L) * (1 - np.exp(-i * L / K)))


def validation(soils=("dry_sand", "snow"), wheels=(5, 20)) -> dict:
    """The model against two published predictions for a uniformly loaded full-size unit.

    ``traction``: the gross thrust against slip in straight running (model at n road
    wheels against Janosi and Hanamoto's closed form). ``turning``: the moment of the
    lateral shear of a track pair turning about its centre with no longitudinal slip
    (both tracks running at -r y_j), against Steeds' turning-resistance moment
    M_r = mu_t W L / 4 (Wong, Theory of Ground Vehicles, chapter 7) with the lateral
    resistance coefficient of a fully sheared Mohr-Coulomb soil,
    mu_t = tan(phi) + c A / W (A the contact area of both tracks).
    """
    slips = np.array([0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.6, 0.8])
    traction, turning = [], []
    for soil in soils:
        for n in wheels:
            v = _straight_vehicle(soil, n)
            m = build_model(v)
            u, t = v.front, v.terrain
            W = v.total_weight
            A = 2 * u.track_width * u.contact_length
            tan = math.tan(math.radians(t.friction_angle))
            p = m.p_value()
            V = 2.0
            for i in slips:
                x = np.array([0, 0, 0, V * (1 - i), 0, 0])
                y = _outputs(m, x, m.default_inputs(V), p)
                pred = float(janosi_hanamoto(i, A * t.cohesion, W * tan, t.shear_modulus,
                                             u.contact_length))
                traction.append({"soil": soil, "road_wheels": n, "slip": float(i),
                                 "model_thrust_per_weight": y["thrust_front"] / W,
                                 "janosi_hanamoto_per_weight": pred / W,
                                 "ratio": y["thrust_front"] / pred})
            r = 0.5  # rad/s: shear displacements of metres, far beyond K_j: fully sheared
            B = u.tread
            x = np.array([0, 0, 0, 0.0, 0.0, r])
            uu = m.default_inputs(V)
            uu[m.input_names.index("vt_left")] = r * B / 2 * -1
            uu[m.input_names.index("vt_right")] = r * B / 2
            y = _outputs(m, x, uu, p)
            # the ground's yaw moment less the compaction resistance's (along x, at y_j)
            mz = y["yaw_acc_front"] * u.iz
            mz_res = sum(-yj * y[f"resist_front_{s}"] for s, yj in (("left", B / 2),
                                                                    ("right", -B / 2)))
            model_mr = -(mz - mz_res)
            pred = (tan + A * t.cohesion / W) * W * u.contact_length / 4
            turning.append({"soil": soil, "road_wheels": n, "model_moment_Nm": model_mr,
                            "steeds_moment_Nm": pred, "ratio": model_mr / pred,
                            "discrete_wheels_factor": _wheel_factor(n)})
    return {"traction": traction, "turning": turning}


def _wheel_factor(n: int) -> float:
    """Sum |x_i| / n over the road wheels against L / 4: point loads at the wheels."""
    xs = [0.5 - k / (n - 1) for k in range(n)]
    return sum(abs(x) for x in xs) / n / 0.25


def _outputs(m, x, u, p) -> dict:
    _, y, _ = m.closed(x, u, p)
    return dict(zip(m.output_names, np.array(y).ravel(), strict=True))


# --- claims -----------------------------------------------------------------------------

def _optimal_rows(runs: dict) -> dict:
    """(task, soil) -> {layout: optimal row that is ok and inside the corridor}."""
    out = {}
    for key, run in runs.items():
        out[key] = {r["layout"]: r for r in run.comparison.rows
                    if r["kind"] == "optimal" and r["status"] == "ok" and r["in_corridor"]}
    return out


def _ratio_claim(ok: dict, metric: str, figure: str, statement: str, significant: float):
    """Articulated / best other layout, per (task, soil); holds where all are below 1 - s."""
    parts: list[str] = []
    holds_on: list[str] = []
    fails_on: list[str] = []
    for soil in SOILS:
        ratios = []
        for task in TASKS:
            rows = ok.get((task, soil), {})
            if CLAIMED_WINNER not in rows:
                continue
            others = [r[metric] for n, r in rows.items() if n != CLAIMED_WINNER
                      and math.isfinite(r[metric])]
            if others:
                ratios.append((task, rows[CLAIMED_WINNER][metric] / min(others)))
        if not ratios:
            continue
        good = all(q <= 1 - significant for _, q in ratios)
        (holds_on if good else fails_on).append(soil)
        parts.append(f"{soil}: " + ", ".join(f"{t.removeprefix('soil_')} {q:.3g}"
                                               for t, q in ratios))
    measured = ("articulated / best other layout, optimal steering: " + "; ".join(parts)
                + f". Holds on: {', '.join(holds_on) or 'none'}; not on: "
                f"{', '.join(fails_on) or 'none'}")
    return Claim(figure, statement, measured, bool(holds_on) and not fails_on)


def soil_claims(mob: dict, runs: dict, studies: dict | None = None) -> list[Claim]:
    """The paper's soft-ground claims, each measured (Claim rows of the report).

    ``mob``: :func:`mobility`'s table; ``runs``: :func:`comparisons`.
    """
    ok = _optimal_rows(runs)
    claims = [
        _ratio_claim(ok, "peak_FG", "soil", "articulated vehicles need smaller sprocket "
                     "forces on soft ground (peak |F|/G)", 0.0),
        _ratio_claim(ok, "slip_energy_per_weight_m", "soil", "articulated vehicles have "
                     "less track slippage on soft ground (slip energy per weight)", 0.0),
        _ratio_claim(ok, "peak_sinkage_m", "soil", "articulated vehicles sink "
                     f"significantly less (peak sinkage at least {SIGNIFICANT:.0%} below "
                     "the best other layout)", SIGNIFICANT),
        _ratio_claim(ok, "energy_per_weight_m", "soil", "articulated vehicles need less "
                     "sprocket work on soft ground (per weight)", 0.0),
    ]
    bogs, where = [], []
    for preset in STEADY_SWEEPS:
        for soil in SOILS:
            if (preset, soil, CLAIMED_WINNER) not in mob:  # not swept
                continue
            ma = mob[(preset, soil, CLAIMED_WINNER)]
            for lay in ("single", "coupled"):
                mo = mob[(preset, soil, lay)]
                if mo.edge is not None:
                    bogs.append(f"{preset} on {soil}: the {lay} vehicle's tightest steady "
                                f"turn is {mo.text(lay)}; the articulated one's is "
                                f"{ma.text(CLAIMED_WINNER)}"
                                + ("" if ma.edge is not None else
                                   ", and no swept input bogs it down"))
            ms = mob[(preset, soil, SINGLE_UNIT)]
            if ms.edge is not None and ma.edge is None and \
                    ma.reach.radius < ms.reach.radius:
                where.append(f"{preset} on {soil}: turns tighter than R = "
                             f"{ms.reach.radius:.3g} m, which the single unit cannot turn "
                             "steadily and bogs down when steered harder")
    calm = [f"{p} on {s}" for p in STEADY_SWEEPS for s in SOILS if (p, s, SINGLE_UNIT) in mob
            and all(mob[(p, s, lay)].edge is None for lay in ("articulated", "single",
                                                              "coupled"))]
    tight = [(soil, rows) for (task, soil), rows in ok.items() if task == "soil_tight_turn"]
    ocp = [f"{soil}: {', '.join(sorted(rows)) or 'none'}" for soil, rows in tight]
    measured = ("Steady turns: " + ("; ".join(bogs) or "no layout bogs down")
                + (f"; no layout bogs down in the swept turns {', '.join(calm)}" if calm
                   else "") + ". "
                + (f"Tight turn (scale model, R = 1.5 m) steered optimally, layouts with an "
                   f"ok optimum: {'; '.join(ocp)}. " if ocp else "")
                + f"Holds: {'; '.join(where) or 'nowhere'}")
    claims.append(Claim("soil", "soft terrain passable for the articulated vehicle would be "
                        "impassable for a single unit", measured, bool(where)))
    if studies and SOIL_STUDY in studies and HARD_STUDY in studies:
        best = {}
        for name in (HARD_STUDY, SOIL_STUDY):
            rows = [r for r in studies[name][1] if r["status"] == "ok"]
            b = min(rows, key=lambda r: r["metrics"]["slip_energy_J"])
            best[name] = b["point"]
        same = best[HARD_STUDY] == best[SOIL_STUDY]
        claims.append(Claim("soil", "the torque split and bias that minimise slip on hard "
                            "ground still win on snow",
                            f"hard ground: {best[HARD_STUDY]}; snow: {best[SOIL_STUDY]}",
                            same))
    return claims


# --- figures ----------------------------------------------------------------------------

_COLORS = {"articulated": "C0", "single": "C1", "coupled": "C2"}


def draw_steady(rows: list[dict], value: str, label: str):
    """One panel per preset and soil: ``value`` against R/L per layout; immobile marked."""
    presets = list(STEADY_SWEEPS)
    fig, axes = subplots(len(presets), len(SOILS), figsize=(12, 7), squeeze=False)
    for a, preset in enumerate(presets):
        for b, soil in enumerate(SOILS):
            ax = axes[a][b]
            for layout, color in _COLORS.items():
                sel = [r for r in rows if (r["preset"], r["soil"], r["layout"]) ==
                       (preset, soil, layout)]
                good = sorted((r for r in sel if r["status"] in ("ok", "unstable")),
                              key=lambda r: r["R_over_L"])
                n_imm = sum(r["status"] == "immobile" for r in sel)
                tag = f" ({n_imm} immobile)" if n_imm else ""
                ax.plot([r["R_over_L"] for r in good],
                        [r[value] * (1000 if value == "sinkage_max_m" else 1) for r in good],
                        "o-", ms=3, color=color, label=f"{layout}{tag}")
            ax.set_xscale("log")
            ax.xaxis.set_major_formatter(ScalarFormatter())
            ax.xaxis.set_minor_formatter(NullFormatter())
            ax.set_title(f"{preset.replace('_', ' ')}, {soil.replace('_', ' ')}", fontsize=10)
            ax.set_xlabel("turning radius R / L")
            if b == 0:
                ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7)
    fig.suptitle(f"Steady turns on soil: {label}; immobile: bogs down (no steady turn "
                 "whose ground speed is above a fifth of the track speed)", fontsize=10)
    return fig


def draw_validation(v: dict):
    """Thrust against slip (model vs Janosi-Hanamoto) and the turning moments."""
    fig, (ax, bx) = subplots(1, 2, figsize=(11, 4.2))
    for k, soil in enumerate(sorted({r["soil"] for r in v["traction"]})):
        rows = [r for r in v["traction"] if r["soil"] == soil]
        first = rows[0]["road_wheels"]
        pred = [r for r in rows if r["road_wheels"] == first]
        ax.plot([r["slip"] for r in pred], [r["janosi_hanamoto_per_weight"] for r in pred],
                "-", color=f"C{k}", lw=2, label=f"{soil}: Janosi-Hanamoto")
        for n, mk in zip(sorted({r["road_wheels"] for r in rows}), ("o", "x"), strict=False):
            sel = [r for r in rows if r["road_wheels"] == n]
            ax.plot([r["slip"] for r in sel], [r["model_thrust_per_weight"] for r in sel],
                    mk, color=f"C{k}", label=f"{soil}: model, {n} road wheels")
    ax.set_xlabel("slip ratio i")
    ax.set_ylabel("gross thrust / weight")
    ax.set_title("Straight running, uniform pressure", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    rows = v["turning"]
    labels = [f"{r['soil']}\nn = {r['road_wheels']}" for r in rows]
    xs = np.arange(len(rows))
    bx.bar(xs - 0.2, [r["steeds_moment_Nm"] / 1e3 for r in rows], 0.4,
           label="Steeds, mu_t = tan(phi) + c A / W")
    bx.bar(xs + 0.2, [r["model_moment_Nm"] / 1e3 for r in rows], 0.4, label="model")
    bx.set_xticks(xs, labels, fontsize=8)
    bx.set_ylabel("turning-resistance moment (kN m)")
    bx.set_title("Turning about the centre, lateral shear fully developed", fontsize=10)
    bx.legend(fontsize=7)
    bx.grid(True, axis="y", alpha=0.3)
    return fig


def write_steady(path, rows: list[dict]) -> None:
    """The steady rows as CSV."""
    write_rows(path, rows, STEADY_SOIL_COLUMNS)


# --- the section --------------------------------------------------------------------------

def write_section(out, steady: list[dict], edges: dict, reach: dict, val: dict, runs: dict,
                  studies: dict) -> dict:
    """The section's tables, figures and claims into ``out / "soil"``; the report's data.

    ``steady``, ``edges``: :func:`steady_turns`; ``reach``: every :func:`reach_of`;
    ``val``: :func:`validation`; ``runs``: (task, soil) -> :func:`comparison` (their
    folders are written where they run); ``studies``: the hard-ground and the snow
    differential studies, name -> (study, rows).
    """
    import json

    from atvsteer.dynamics.io import save_figure

    folder = out / "soil"
    folder.mkdir(parents=True, exist_ok=True)
    write_steady(folder / "steady.csv", steady)
    save_figure(draw_steady(steady, "sinkage_max_m", "peak track sinkage (mm)"),
                folder / "steady_sinkage.png")
    save_figure(draw_steady(steady, "slip_power_per_weight", "slip power / weight (m/s)"),
                folder / "steady_slip.png")
    write_rows(folder / "validation_traction.csv", val["traction"],
               list(val["traction"][0]))
    write_rows(folder / "validation_turning.csv", val["turning"], list(val["turning"][0]))
    save_figure(draw_validation(val), folder / "validation.png")
    mob = mobility(steady, edges, reach)
    claims = soil_claims(mob, runs, studies)
    (folder / "claims.json").write_text(json.dumps(
        {"claims": [c.__dict__ for c in claims]}, indent=2) + "\n")
    return {"steady": steady, "mobility": mob, "validation": val, "runs": runs,
            "claims": claims, "studies": studies}


def soil_report(d: dict) -> str:
    """The section of ``results/README.md``: method, figures, tables and the claims."""
    if not d:
        return ""
    mob = d["mobility"]
    L = ["", "## Soft ground: the paper's soft-ground claims on the soil model", "",
         "The paper argues for articulated steering on soft ground and concludes that the "
         "articulated vehicle needs significantly smaller sprocket forces, track slippage "
         "and sinkage, \"a significant gain in mobility and steerability on soft terrain "
         "which would be impassable for a single unit\"; its model (and this tool's "
         "default) has hard ground only. Here the three layouts run on the soil model of "
         "docs/model.md section 3a (Janosi-Hanamoto shear from the shear displacement, "
         "Bekker-Wong pressure-sinkage, Lyasko's slip-sinkage, Bekker's compaction "
         "resistance) on " + ", ".join(SOILS) + " (Bekker-Wong parameters of Wong's Table "
         "2.3; the shear moduli K_j assumed per soil class). Files: `soil/`.", "",
         "### Steady turns", "",
         "![sinkage](soil/steady_sinkage.png)", "", "![slip](soil/steady_slip.png)", "",
         "Tightest steady turn (front-CG radius, m) within the steering bounds of the "
         "optimal steering problem ("
         + "; ".join(sorted({f"{k[2]}: {m.reach.swept}" for k, m in mob.items()}))
         + "; the hitch angle within its bound): the minimum over the input, refined "
         "between the sampled "
         "inputs by a scalar search on the steady solver (`ocp.compare.steady_reach`, "
         "the same search as the comparisons' hints below, so the same vehicle has one "
         "number). Where a swept input of `soil/steady.csv` bogs the vehicle down "
         "(`immobile`: the steady solver found no turn and a simulation at that input "
         "from the last steady turn bogged down, or the turn's ground speed is below "
         "a fifth of the track speed), the last steady turn before it (refined by "
         "bisection on the input) follows in brackets:", "",
         "| preset | soil | articulated | single | coupled (towed rear) |", "|---|---|---|---|---|"]
    for preset in STEADY_SWEEPS:
        for soil in SOILS:
            cells = []
            for lay in ("articulated", "single", "coupled"):
                m = mob[(preset, soil, lay)]
                unit = steering_of(lay).unit
                cell = f"{m.reach.radius:.4g} ({_input(steering_of(lay), m.reach.steer)})"
                if m.edge is not None:
                    cell += (f"; bogs down beyond {m.edge[0]:.4g}{' ' + unit if unit else ''}"
                             f" (R = {m.edge[1]:.4g} m there; {m.immobile} swept inputs)")
                cells.append(cell)
            L.append(f"| {preset} | {soil} | " + " | ".join(cells) + " |")
    L += ["", "### Every layout steered optimally on soil", "",
          "Each task of `scenarios/cases/soil_*.toml` on each soil (the file's `[terrain]` "
          "preset replaced), the articulated, the single and the tow-pin coupled vehicle "
          "(towed rear) steered for minimal slip; every optimum re-simulated. Tables: "
          "`soil/compare/<task>/<soil>/compare.md`.", "",
          "| task | soil | layout | status | slip/G (J/N) | peak \\|F\\|/G | work/G (J/N) | "
          "peak sinkage (m) | reason |", "|---|---|---|---|---|---|---|---|---|"]
    for (task, soil), run in d["runs"].items():
        for r in run.comparison.rows:
            if r["kind"] != "optimal":
                continue
            vals = [f"{r[m]:.4g}" if math.isfinite(r[m]) else "n/a" for m in
                    ("slip_energy_per_weight_m", "peak_FG", "energy_per_weight_m",
                     "peak_sinkage_m")]
            why = r["reason"] or ""
            why = why if len(why) <= 160 else why[:157].rsplit(" ", 1)[0] + " ..."
            L.append(f"| {task.removeprefix('soil_')} | {soil} | {r['layout']} | "
                     f"{r['status']} | " + " | ".join(vals) + f" | {why} |")
    v = d["validation"]
    tr = v["traction"]
    worst = {n: max(abs(r["ratio"] - 1) for r in tr if r["road_wheels"] == n)
             for n in sorted({r["road_wheels"] for r in tr})}
    L += ["", "### Validation against published predictions", "",
          "![validation](soil/validation.png)", "",
          "No published *measurement* of a tracked vehicle steering on deformable ground "
          "with its numbers was at hand offline (Wong and Chiang's skid-steering "
          "experiments and the later articulated-vehicle papers are known by their "
          "figures only); two published *predictions* for a uniformly loaded full-size "
          "unit (CG height 0, so no load transfer) are reproduced instead:", "",
          "- thrust against slip in straight running, against Janosi and Hanamoto's closed "
          "form F = (A c + W tan phi)(1 - K_j/(i L)(1 - exp(-i L/K_j))) (1961; Wong, "
          "Theory of Ground Vehicles): largest relative difference "
          + ", ".join(f"{100 * w:.2g} % with {n} road wheels" for n, w in worst.items())
          + " (`soil/validation_traction.csv`). The model integrates the shear along the "
          "contact by the midpoint rule over the road wheels' shares; the closed form is "
          "the exact integral, and the difference shrinks as the wheels get more;",
          "- the turning-resistance moment of the track pair turning about its centre with "
          "the lateral shear fully developed, against Steeds' M_r = mu_t W L / 4 (Wong, "
          "chapter 7) with mu_t = tan(phi) + c A / W, the coefficient of a fully sheared "
          "Mohr-Coulomb soil: "
          + ", ".join(f"{r['soil']} n = {r['road_wheels']}: {r['ratio']:.4g}"
                      for r in v["turning"])
          + " (model / prediction, `soil/validation_turning.csv`). The difference is the "
          "model's point loads under the road wheels (paper assumption 3): their moment "
          "arm sum |x_i| / n is "
          + ", ".join(f"{_wheel_factor(n):.4g} L/4 for n = {n}"
                      for n in sorted({r['road_wheels'] for r in v['turning']}))
          + ", against L/4 for a uniform pressure; the small rest is the front shoes, whose "
          "shear is not fully developed.", "",
          "### The claims, one by one", "",
          "\"Significantly smaller\" means at least "
          f"{SIGNIFICANT:.0%} below the best other layout (sinkage), or below it at all "
          "(forces, slip, work), in every task where the other layouts have an optimum. "
          "Why the sinkage claim fares worst in this model: the static pressure-sinkage "
          "of a track depends on its load and footprint only, the same for every layout of "
          "the same weight; slip adds to it through Lyasko's factor (1 + i)/(1 - i/2) = "
          "1 + 1.5 i + ..., so the few per cent of slip ratio the articulated vehicle saves "
          "deepen the rut by a few per cent, and the roll load transfer onto the outer "
          "track, similar for all layouts, sets the peak. Where the single or the coupled "
          "vehicle slips enough to dig in, it bogs down: that is the mobility claim.", "",
          "| claim | measured | holds |", "|---|---|---|"]
    for c in d["claims"]:
        L.append(md_row([c.statement, c.measured, "yes" if c.holds else "no"]))
    st = d["studies"].get(SOIL_STUDY)
    if st:
        L += ["", f"Differential-gear study on snow: `soil/{SOIL_STUDY}/study.csv` (the "
              f"grid of `{HARD_STUDY}` on the snow preset; the paper suggests equalising "
              "the units' tractive forces).", ""]
    return "\n".join(L) + "\n"
