"""The paper's cases (docs/model.md section 9): run them and measure the paper's claims.

Everything here returns data (simulation results, steady tables, claim records); the
figures are drawn by :mod:`scenarios.figures` and the report written by
:mod:`scenarios.reproduce`. The claims are measured, never assumed: each
:class:`Claim` says what the paper states, what the model gives, and whether it holds.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from atvsteer.dynamics.model import DRIVETRAIN_TOLERANCE, build_model
from atvsteer.dynamics.simulate import SimResult
from atvsteer.dynamics.steady import SteadySolver

from .loader import Scenario, parse_scenario, require_steering
from .output import zero_by_construction
from .run import run_simulation
from .steady_run import steady_rows, sweep_values

__all__ = ["CASES", "REAR_DRIVES", "SENSITIVITY", "SENSITIVITY_METRICS", "Claim", "case",
           "fig06", "fig07_08", "fig10", "fig11", "fig12", "matched_hold", "path_offset",
           "sensitivity",
           "time_to_fraction", "at_equal_radius"]

CASES = Path(__file__).parent / "cases"

#: The cases of ``atvsteer reproduce`` besides the paper's figures (scenarios/cases/).
OCP_CASES = [f"ocp_{case}_{obj}" for case in ("lane_change", "turn90", "uturn")
             for obj in ("slip", "torque")] + ["ocp_lane_change_ice"]
COMPARE_CASES = ["compare_lane_change", "compare_turn90", "compare_uturn"]
STUDY_CASES = ["study_split_bias", "study_joint_position"]
CODESIGN_CASE = "codesign_split_bias"
RESPONSE_CASES = {"articulated": "response_articulated", "coupled": "response_coupled",
                  "single": "response_single"}
TRACK_CASE = "track_lane_change"
#: The mission of reproduce's mission section (a mission file in ``cases/``).
MISSION_CASE = "mission_duty"


#: The three readings of the coupled vehicle's rear drive (docs/model.md section 6).
#: How a difference the differentials fix at zero reads in the claims (its round-off, below
#: the drivetrain's tolerance, differs between machines).
ZERO = f"0 (by construction, below the drivetrain's tolerance of {DRIVETRAIN_TOLERANCE:g} G)"

REAR_DRIVES = {"free": "towed rear (free)", "differential": "driven rear (differential)",
               "tracks": "skid-steered rear (tracks)"}


@dataclasses.dataclass
class Claim:
    """One statement of the paper, measured on the model."""

    figure: str
    statement: str
    measured: str
    holds: bool


def case(name: str, **overrides) -> Scenario:
    """Load ``scenarios/cases/NAME.toml`` with nested overrides, validated as a file is.

    ``overrides`` maps a top-level key or table name to a value or a dict merged into
    that table, e.g. ``case("fig07_coupled", rear={"drive": "tracks"})``.
    """
    path = CASES / f"{name}.toml"
    data = tomllib.loads(path.read_text())
    data = copy.deepcopy(data)
    for key, val in overrides.items():
        if isinstance(val, dict):
            data.setdefault(key, {}).update(val)
        else:
            data[key] = val
    if overrides:
        tag = ",".join(f"{k}={v}" for k, v in overrides.items())
        data["name"] = f"{data.get('name', name)}[{tag}]"
    return parse_scenario(data, str(path))


def _sim(s: Scenario) -> SimResult:
    res, _ = run_simulation(s)
    if not res.success:
        raise RuntimeError(f"{s.name}: simulation failed: {res.stats['message']}")
    return res


def time_to_fraction(res: SimResult, column: str, target: float, frac: float = 0.9) -> float:
    """First time (s) at which ``column`` reaches ``frac`` of ``target`` (NaN if never)."""
    y = res[column] / target
    idx = np.flatnonzero(y >= frac)
    if idx.size == 0:
        return math.nan
    k = idx[0]
    if k == 0:
        return float(res.t[0])
    t0, t1, y0, y1 = res.t[k - 1], res.t[k], y[k - 1], y[k]
    return float(t0 + (frac - y0) * (t1 - t0) / (y1 - y0))


def fig06() -> dict:
    """Fig. 6: front-CG paths, articulated (2, 4, 6 deg/s) and coupled (Ts = 1, 2, 3 s).

    Also the coupled Ts = 2 s case with each rear drive.
    """
    out: dict[str, Any] = {"articulated": {}, "coupled": {}, "coupled_drives": {}}
    for d in (2, 4, 6):
        out["articulated"][d] = _sim(case(f"fig06_articulated_d{d}"))
    for ts in (1, 2, 3):
        out["coupled"][ts] = _sim(case(f"fig06_coupled_ts{ts}"))
    for drive in REAR_DRIVES:
        out["coupled_drives"][drive] = _sim(case("fig06_coupled_ts2", rear={"drive": drive}))
    yaw5 = {d: float(np.interp(5.0, r.t, r["yaw_rate_front"]))
            for d, r in out["articulated"].items()}
    grows = yaw5[2] < yaw5[4] < yaw5[6]
    out["claims"] = [Claim(
        "fig06", "yaw rate grows with the articulation rate delta",
        "yaw rate at 5 s: " + ", ".join(f"{yaw5[d]:.4f} rad/s at {d} deg/s" for d in yaw5),
        grows)]
    out["yaw5"] = yaw5
    return out


def matched_hold(coupled: Scenario, articulated: Scenario) -> tuple[float, float]:
    """Articulation angle (deg) whose steady radius equals the coupled vehicle's.

    Returns ``(zeta_deg, radius_m)``: the coupled vehicle's steady radius at its final
    steering ratio, and the articulated angle giving that radius (steady solver).
    """
    ratio = require_steering(coupled).ratio
    if ratio is None:
        raise ValueError(f"{coupled.source}: steering.ratio is needed")
    pc = SteadySolver(build_model(coupled.vehicle), coupled.doc.speed).sweep([ratio])[0]
    if pc.status == "no_solution":
        raise RuntimeError(f"{coupled.name}: no steady turn at eps = {ratio}")
    radius = pc.outputs["turn_radius_front"]
    pa = SteadySolver(build_model(articulated.vehicle), articulated.doc.speed) \
        .zeta_for_radius(radius)
    if pa.status == "no_solution":
        raise RuntimeError(f"{articulated.name}: no articulation angle for R = {radius:.3f} m")
    return math.degrees(pa.input), radius


def fig07_08() -> dict:
    """Figs. 7 and 8: coupled (eps 1.18, Ts 2 s) against the radius-matched articulated."""
    coupled = case("fig07_coupled")
    art_file = case("fig07_articulated")
    zeta_deg, radius = matched_hold(coupled, art_file)
    art = case("fig07_articulated", steering={"rate": 4.0, "hold": round(zeta_deg, 2)})
    out: dict[str, Any] = {"matched_zeta_deg": zeta_deg, "radius_m": radius,
           "file_hold_deg": require_steering(art_file).hold,
           "articulated": _sim(art), "coupled": {}}
    for drive in REAR_DRIVES:
        out["coupled"][drive] = _sim(case("fig07_coupled", rear={"drive": drive}))
    a, c = out["articulated"], out["coupled"]["free"]
    diff_a = np.max(np.abs(a["FG_front_right"] - a["FG_front_left"]))
    diff_c = np.max(np.abs(c["FG_front_right"] - c["FG_front_left"]))
    peak_a = max(np.max(np.abs(a["FG_front_left"])), np.max(np.abs(a["FG_front_right"])))
    peak_c = max(np.max(np.abs(c["FG_front_left"])), np.max(np.abs(c["FG_front_right"])))
    slip_a = np.mean(a["slip_speed_front_left"] + a["slip_speed_front_right"]) / 2
    slip_c = np.mean(c["slip_speed_front_left"] + c["slip_speed_front_right"]) / 2
    early = a.t <= 4.0
    slip_a4 = np.mean((a["slip_speed_front_left"] + a["slip_speed_front_right"])[early]) / 2
    slip_c4 = np.mean((c["slip_speed_front_left"] + c["slip_speed_front_right"])[early]) / 2
    # time to 90 % of the final (steady) yaw rate, both on the same circle
    t90_a = time_to_fraction(a, "yaw_rate_front", a["yaw_rate_front"][-1])
    t90_c = time_to_fraction(c, "yaw_rate_front", c["yaw_rate_front"][-1])
    out.update(diff_a=diff_a, diff_c=diff_c, peak_a=peak_a, peak_c=peak_c, slip_a=slip_a,
               slip_c=slip_c, slip_a4=slip_a4, slip_c4=slip_c4, t90_a=t90_a, t90_c=t90_c)
    out["claims"] = [
        Claim("fig07", "articulated: left and right sprocket forces equal (differential)",
              f"max |F2 - F1|/G = {zero_by_construction(diff_a, ZERO)} (articulated), "
              f"{diff_c:.3f} (coupled)", diff_a <= DRIVETRAIN_TOLERANCE and diff_c > 0.05),
        Claim("fig07", "articulated tractive forces far smaller than the coupled vehicle's",
              f"peak |F|/G = {peak_a:.3f} (articulated) vs {peak_c:.3f} (coupled, towed rear)",
              peak_a < 0.5 * peak_c),
        Claim("fig08", "articulated track slip velocities smaller, especially early",
              f"mean front slip speed {slip_a:.4f} vs {slip_c:.4f} m/s over 12 s, "
              f"{slip_a4:.4f} vs {slip_c4:.4f} m/s over the first 4 s",
              slip_a < slip_c and slip_a4 < slip_c4),
        Claim("fig06", "the coupled vehicle takes longer to settle on its circle",
              f"time to 90 % of the final yaw rate on the same circle: {t90_a:.2f} s "
              f"(articulated) vs {t90_c:.2f} s (coupled)", t90_c > t90_a),
    ]
    return out


def at_equal_radius(rows_a: list[dict], rows_b: list[dict], key_a, key_b, grid):
    """Interpolate two steady tables at the same R/L values (log-linear in R/L).

    Returns arrays of ``key_a(row)`` and ``key_b(row)`` at the points of ``grid`` that
    lie inside both tables' R/L ranges, and those R/L values.
    """
    def series(rows, key):
        good = [r for r in rows if r["status"] in ("ok", "unstable")]
        rl = np.array([r["R_over_L"] for r in good])
        val = np.array([key(r) for r in good])
        order = np.argsort(rl)
        return np.log(rl[order]), val[order]

    la, va = series(rows_a, key_a)
    lb, vb = series(rows_b, key_b)
    g = np.log(np.asarray(grid, float))
    inside = (g >= max(la[0], lb[0])) & (g <= min(la[-1], lb[-1]))
    g = g[inside]
    return np.interp(g, la, va), np.interp(g, lb, vb), np.exp(g)


def _steady(s: Scenario) -> list[dict]:
    kind, values = sweep_values(s)
    solver = SteadySolver(build_model(s.vehicle), s.doc.speed)
    return steady_rows(solver.sweep(values), kind, s)


def fig10(overrides: dict | None = None, drives=tuple(REAR_DRIVES)) -> dict:
    """Fig. 10: steady turning of the three layouts (and the coupled rear drives)."""
    ov = overrides or {}
    out: dict[str, Any] = {"articulated": _steady(case("fig10_articulated", **ov)),
           "single": _steady(case("fig10_single", **_only(ov, single=True))),
           "coupled": {}}
    for drive in drives:
        rear = dict(ov.get("rear", {}), drive=drive)
        out["coupled"][drive] = _steady(case("fig10_coupled", **dict(ov, rear=rear)))
    if "tracks" in drives:
        # the skid-steered rear has more than one steady turn at a ratio: the sweep
        # follows the one connected to straight running; record another one, found
        # by Newton from the kinematic guess, at eps = 1.1
        sc = case("fig10_coupled", **dict(ov, rear=dict(ov.get("rear", {}), drive="tracks")))
        other = SteadySolver(build_model(sc.vehicle), sc.doc.speed).solve(1.1)
        swept = next(r for r in out["coupled"]["tracks"] if abs(r["input"] - 1.1) < 1e-12)
        out["tracks_branches"] = {
            "eps": 1.1, "swept_R_over_L": swept["R_over_L"], "swept_status": swept["status"],
            "other_R_over_L": other.outputs.get("turn_radius_front", math.nan)
            / sc.vehicle.front.contact_length, "other_status": other.status}
    # compare at equal radius over the paper's Fig. 10 axis (R/L up to 4) and, for the
    # record, over the whole sweep
    grid_paper = np.geomspace(1.5, 4.0, 12)
    grid_all = np.geomspace(1.5, 40.0, 48)

    def dF(r):
        return abs(r["FG_front_right"] - r["FG_front_left"])

    def sp(r):
        return r["slip_power_per_weight"]

    a_rows, s_rows, c_rows = out["articulated"], out["single"], out["coupled"]["free"]
    da = max(dF(r) for r in a_rows if r["status"] in ("ok", "unstable"))
    _, ds, rl_s = at_equal_radius(a_rows, s_rows, dF, dF, grid_paper)
    _, dc, rl_c = at_equal_radius(a_rows, c_rows, dF, dF, grid_paper)
    pa_s, ps, _ = at_equal_radius(a_rows, s_rows, sp, sp, grid_paper)
    pa_c, pc, _ = at_equal_radius(a_rows, c_rows, sp, sp, grid_paper)
    qa_c, qc, rl_all = at_equal_radius(a_rows, c_rows, sp, sp, grid_all)
    qa_s, qs, _ = at_equal_radius(a_rows, s_rows, sp, sp, grid_all)
    ratio_c, ratio_s = pa_c / pc, pa_s / ps
    out["compare"] = {"rl": rl_s, "dF_single": ds, "dF_coupled": dc,
                      "ratio_single": ratio_s, "ratio_coupled": ratio_c,
                      "rl_all": rl_all, "ratio_single_all": qa_s / qs,
                      "ratio_coupled_all": qa_c / qc}
    rng = f"R/L in [{rl_s.min():.2f}, {rl_s.max():.2f}]"
    out["claims"] = [
        Claim("fig10", "articulated: |F2 - F1|/G = 0 (open differential) at every radius",
              f"max over the sweep {zero_by_construction(da, ZERO)}",
              da <= DRIVETRAIN_TOLERANCE),
        Claim("fig10", "single and coupled units need large braking/driving force differences",
              f"|F2 - F1|/G at equal {rng}: single {ds.min():.3f}-{ds.max():.3f}, coupled "
              f"(towed rear) {dc.min():.3f}-{dc.max():.3f}, articulated 0",
              bool(ds.min() > 0.05 and dc.min() > 0.05)),
        Claim("fig10", "articulated slip power per unit weight lower than the single unit's",
              f"ratio articulated/single {ratio_s.min():.2f}-{ratio_s.max():.2f} at {rng}",
              bool(np.all(ratio_s < 1))),
        Claim("fig10", "articulated slip power per unit weight lower than the coupled vehicle's",
              f"ratio articulated/coupled (towed rear) {ratio_c.min():.3f}-{ratio_c.max():.3f}"
              f" at {rng}", bool(np.all(ratio_c < 1))),
        Claim("fig10", "articulated slip considerably smaller (ratio < 0.8) than the coupled "
              "vehicle's",
              f"ratio articulated/coupled (towed rear) {ratio_c.min():.3f}-{ratio_c.max():.3f}"
              f" at {rng}; {(qa_c / qc).min():.3f}-{(qa_c / qc).max():.3f} over the whole "
              f"sweep (R/L up to {rl_all.max():.0f})", bool(np.all(ratio_c < 0.8))),
    ]
    return out


def _only(ov: dict, single: bool) -> dict:
    """Overrides applicable to a single vehicle (no rear unit, no joint)."""
    return {k: v for k, v in ov.items() if not single or k not in ("rear", "joint")}


def path_offset(res: SimResult, t: float) -> float:
    """Signed distance (m) of the rear CG at time ``t`` from the front CG's path.

    Positive to the left of the path: in a left turn, positive is inside the front
    unit's path, negative outside (a larger radius).
    """
    px, py = res["x_front"], res["y_front"]
    i = int(np.argmin(np.abs(res.t - t)))
    xr, yr = res["x_rear"][i], res["y_rear"][i]
    k = min(int(np.argmin(np.hypot(px - xr, py - yr))), len(px) - 2)
    tx, ty = px[k + 1] - px[k], py[k + 1] - py[k]
    cross = tx * (yr - py[k]) - ty * (xr - px[k])
    return float(np.sign(cross) * np.hypot(px[k] - xr, py[k] - yr))


def fig11() -> dict:
    """Fig. 11: scale model, 3.6 deg/s, 15 s: paths of both CGs."""
    r = _sim(case("fig11_articulated"))
    offs = {t: path_offset(r, t) for t in (5.0, 10.0, 15.0)}
    return {"result": r, "offsets": offs, "claims": [Claim(
        "fig11", "the front unit pulls the rear one, which turns on a larger radius "
        "(stated with Fig. 12)",
        "rear CG offset from the front CG's path (negative = outside): "
        + ", ".join(f"{v * 1000:.1f} mm at {t:g} s" for t, v in offs.items()),
        all(v < 0 for v in offs.values()))]}


def fig12(overrides: dict | None = None) -> dict:
    """Fig. 12: scale model, 0.27 m/s, 1.8 and 3.6 deg/s: sprocket forces of both units."""
    ov = overrides or {}
    out: dict[str, Any] = {"runs": {d: _sim(case(f"fig12_d{d.replace('.', '')}", **ov))
                    for d in ("1.8", "3.6")}}
    claims = []
    slopes = {}
    for d, r in out["runs"].items():
        ff = (r["FG_front_left"] + r["FG_front_right"]) / 2
        fr = (r["FG_rear_left"] + r["FG_rear_right"]) / 2
        late = r.t >= 1.0  # after the servo's start-up transient
        exceeds = bool(np.all(ff[late] > fr[late]))
        slope = np.polyfit(r.t[late], ff[late], 1)[0]
        grows = bool(ff[-1] > ff[np.searchsorted(r.t, 1.0)] and slope > 0)
        slopes[d] = slope
        claims.append(Claim("fig12", f"{d} deg/s: front tractive force exceeds the rear's and "
                            "grows with time",
                            f"front F/G {ff[np.searchsorted(r.t, 1.0)]:.4f} at 1 s -> "
                            f"{ff[-1]:.4f} at 15 s, rear {fr[-1]:.4f} at 15 s; mean slope "
                            f"{slope:.2e} 1/s", exceeds and grows))
    claims.append(Claim("fig12", "the front force grows faster at 3.6 than at 1.8 deg/s",
                        f"mean slope {slopes['3.6']:.2e} vs {slopes['1.8']:.2e} 1/s",
                        slopes["3.6"] > slopes["1.8"]))
    out["claims"] = claims
    out["slopes"] = slopes
    return out


#: Assumed parameters varied in the sensitivity study: (label, low, high), applied to
#: the scale model of Figs. 10 and 12 (defaults: mu0 0.8, K 15, Hh 0.08 m, Iz by the
#: rule m (L^2 + B^2)/12, f_r 0.03).
SENSITIVITY = {
    "mu0": ("terrain", "mu0", 0.5, 1.0),
    "K": ("terrain", "slip_constant", 8.0, 30.0),
    "Hh": ("joint", "height", 0.04, 0.12),
    "Iz": ("unit", "yaw_inertia", 0.5, 2.0),  # factors on the rule
    "f_r": ("terrain", "rolling_resistance", 0.01, 0.06),
}

#: Metrics of the sensitivity study and their labels.
SENSITIVITY_METRICS = {
    "art_FG": "Fig. 10, R/L = 3: articulated F/G (each track)",
    "single_dF": "Fig. 10, R/L = 3: single |F2 - F1|/G",
    "coupled_dF": "Fig. 10, R/L = 3: coupled (towed) |F2 - F1|/G",
    "slip_ratio_single": "Fig. 10, R/L = 3: slip power/weight, articulated / single",
    "slip_ratio_coupled": "Fig. 10, R/L = 3: slip power/weight, articulated / coupled",
    "fig12_front": "Fig. 12, 3.6 deg/s: front F/G at 15 s",
    "fig12_gap": "Fig. 12, 3.6 deg/s: front - rear F/G at 15 s",
}


def _sensitivity_metrics(ov: dict) -> dict:
    d10 = fig10(ov, drives=("free",))
    a, s, c = d10["articulated"], d10["single"], d10["coupled"]["free"]

    def fg(r):
        return r["FG_front_left"]

    def dF(r):
        return abs(r["FG_front_right"] - r["FG_front_left"])

    def sp(r):
        return r["slip_power_per_weight"]

    grid = [3.0]
    art_fg = at_equal_radius(a, a, fg, fg, grid)[0]
    sdf = at_equal_radius(a, s, dF, dF, grid)[1]
    cdf = at_equal_radius(a, c, dF, dF, grid)[1]
    pa, ps, _ = at_equal_radius(a, s, sp, sp, grid)
    qa, qc, _ = at_equal_radius(a, c, sp, sp, grid)
    r = fig12(ov)["runs"]["3.6"]
    ff = (r["FG_front_left"][-1] + r["FG_front_right"][-1]) / 2
    fr = (r["FG_rear_left"][-1] + r["FG_rear_right"][-1]) / 2

    def one(v):
        return float(v[0]) if len(v) else math.nan

    return {"art_FG": one(art_fg), "single_dF": one(sdf), "coupled_dF": one(cdf),
            "slip_ratio_single": one(pa / ps) if len(ps) else math.nan,
            "slip_ratio_coupled": one(qa / qc) if len(qc) else math.nan,
            "fig12_front": float(ff), "fig12_gap": float(ff - fr)}


def sensitivity(progress=None) -> list[dict]:
    """Each assumed parameter at its low and high value, the others at their defaults.

    Returns one row per run: parameter, level, value, and the metrics of
    :data:`SENSITIVITY_METRICS`. ``progress`` (optional) is called after each run.
    """
    from atvsteer.dynamics.params import PRESETS

    unit = PRESETS["scale_model"]["unit"]
    iz_rule = unit["mass"] * (unit["contact_length"] ** 2 + unit["tread"] ** 2) / 12
    rows = [dict(parameter="baseline", level="default", value=math.nan, value_label="",
                 **_sensitivity_metrics({}))]
    if progress:
        progress()
    for label, (section, key, lo, hi) in SENSITIVITY.items():
        for level, val in (("low", lo), ("high", hi)):
            if section == "unit":
                v = val * iz_rule
                ov = {"front": {key: v}, "rear": {key: v}}
                vlabel = f"{val:g} x rule"
            else:
                ov = {section: {key: val}}
                vlabel = f"{val:g}"
            rows.append(dict(parameter=label, level=level, value=val, value_label=vlabel,
                             **_sensitivity_metrics(ov)))
            if progress:
                progress()
    return rows
