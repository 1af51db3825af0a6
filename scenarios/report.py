"""The report of ``atvsteer reproduce``: ``results/README.md`` in words and tables.

Every sentence is made from the measured data (the paper's figures, the sensitivity
study, the optimal-steering examples, the comparisons, the studies, the steering
response and the tracking example); nothing is written by hand. The pipeline that
measures them is :mod:`.reproduce`; the cases and the paper's claims are
:mod:`.paper`.
"""

from __future__ import annotations

import math

from atvsteer.dynamics.params import ASSUMED, PRESETS, JointParams
from atvsteer.dynamics.steering import steering_of
from atvsteer.ocp.compare import CLAIMED_WINNER

from . import paper
from .output import md_row, metric_cell, zero_by_construction

__all__ = ["paper_report", "ocp_report", "compare_report", "study_report",
           "response_report", "tracking_report", "errored_samples"]


def response_report(resp: dict) -> str:
    """Steering response of the three layouts, measured in this run."""
    if not resp:
        return ""
    L = ["", "## Steering response (`atvsteer linearize`)", "",
         "Each layout at full size, linearised about straight running and a steady turn "
         "from 1 to 10 m/s (`response_*.toml`): a python-control state-space model with "
         "named signals (`dynamics.linear`). The steering input is the articulation angle "
         "(articulated, through its rate servo) or the track speed difference dv "
         "(skid-steered single and coupled). Yaw-rate gain is the steady yaw rate per "
         "unit of steering; the largest real part is that of the vehicle's own poles "
         "(the articulated layout's neutral steering mode at 0 left out).", "",
         "| layout | steering | V0 (m/s) | yaw-rate gain | lat. acc. gain | largest real "
         "part (1/s) | least damping | status |", "|---|---|---|---|---|---|---|---|"]
    for layout, sw in resp.items():
        kind = steering_of(layout)
        unit = kind.gain_unit
        for r in sw.rows():
            if r["speed_m_s"] not in (1.0, 5.0, 10.0):
                continue
            st = kind.describe(r["steer"])
            L.append(f"| {layout} | {st} | {r['speed_m_s']:g} | "
                     f"{_fmt(r.get('yaw_rate_front_gain'))} 1/s {unit} | "
                     f"{_fmt(r.get('ay_front_gain'))} | {_fmt(r.get('max_real_pole_1_s'))} | "
                     f"{_fmt(r.get('least_damping'), 2)} | {r['status']} |")
    unstable = [(lay, r["speed_m_s"], r["steer"]) for lay, sw in resp.items()
                for r in sw.rows() if r["status"] == "unstable"]
    errs = [(r.get("step_error_yaw_rate_front", math.nan), lay, r) for lay, sw in
            resp.items() for r in sw.rows() if r["status"] == "ok"]
    errs = [e for e in errs if math.isfinite(e[0])]
    worst = max(errs, key=lambda e: e[0]) if errs else (math.nan, "", {})
    below = sum(e[0] < 0.02 for e in errs)
    if unstable:
        lay, v, st = min(unstable, key=lambda u: u[1])
        lays = sorted({u[0] for u in unstable})
        L += ["", f"Unstable steady motions: {len(unstable)} (layouts: {', '.join(lays)}); "
              f"the slowest at {v:g} m/s ({lay}, steer {st:g}), where a pair of complex "
              "poles crosses into the right half-plane (see the gains figures)."]
    w_err, w_lay, w_row = worst
    L += ["", f"The linear models against the nonlinear simulation of the same small step "
          f"(0.001 rad/s of articulation rate, or dv = 0.002 V0): the relative error in "
          f"yaw rate over 5 s is below 2 % at {below} of the {len(errs)} stable points; "
          f"the largest, {w_err:.2%}, is the {w_lay} layout at "
          f"{w_row.get('speed_m_s', math.nan):g} m/s, steer {w_row.get('steer', math.nan):g} "
          f"(its slowest pole at {w_row.get('max_real_pole_1_s', math.nan):.2f} 1/s, where "
          "the step response drifts furthest from the operating point; the error is of "
          "first order in the step: it halves with the step).", "",
          "![steering response of the layouts](response/layouts.png)", "",
          "Per layout (`response/<layout>/`): [articulated pole map](response/articulated/"
          "pole_map.png), [Bode plot](response/articulated/bode_yaw_rate.png), [step "
          "responses, linear over nonlinear](response/articulated/step.png), [gains and "
          "damping against speed](response/articulated/gains.png); the same for "
          "[coupled](response/coupled/gains.png) and [single](response/single/gains.png); "
          "tables `response.csv`, `poles.csv`, `transfer_functions.txt`.", ""]
    return "\n".join(L) + "\n"


def tracking_report(tr: dict) -> str:
    """The tracking comparison and its Monte Carlo, measured in this run."""
    from atvsteer.closedloop.tracking_plots import LABELS

    if not tr:
        return ""
    job, res = tr["job"], tr["result"]
    L = ["", "## Closed-loop tracking and robustness (`atvsteer track`)", ""]
    if res.reference is None:
        return "\n".join(L + [f"The planning solve failed: {res.optimal.summary['status']}.",
                              ""]) + "\n"
    tol, plan_tol = job.truth.tolerance, job.plan.tolerance
    L += [f"The full-size lane change (`{paper.TRACK_CASE}.toml`) is planned for minimal slip at "
          f"mu0 = {job.plan.vehicle.terrain.mu0:g} in the corridor narrowed by "
          f"{job.spec.margin:.0%} (+-{plan_tol:g} m: an optimum rides the edge of its "
          "corridor, so some room is kept for the tracking error), then driven on "
          f"mu0 = {job.truth.vehicle.terrain.mu0:g} (30 % lower) and judged on the full "
          f"+-{tol:g} m corridor. The LQR (python-control `lqr` of the path-error "
          "dynamics linearised at every node of the profile, scheduled by arc length) "
          "corrects the profile's articulation rate:", "",
          "| strategy | peak abs e_y (m) | in the corridor | slip energy (J) | peak sprocket "
          "force (N) |", "|---|---|---|---|---|"]
    for n, (_, m) in res.runs.items():
        L.append(f"| {LABELS[n]} | {m['max_abs_e_y_m']:.4f} | "
                 f"{'yes' if m['in_corridor'] else 'no'} | {m['slip']:.0f} | "
                 f"{m['peak_sprocket_force_N']:.0f} |")
    vary = ", ".join(f"{k} {next(iter(d))} {next(iter(d.values()))}" for k, d in
                     job.robustness.vary.items())
    L += ["", "![tracking on the slipperier terrain](tracking/offsets.png)", "",
          f"**Monte Carlo** over {len(tr['rows'])} samples (seed {job.robustness.seed}; "
          f"factors on the nominal values: {vary}), every sample driven by the three "
          "strategies through the study machinery (two worker processes):", "",
          "| strategy | corridor violation rate | 95th percentile of the peak abs e_y (m) "
          "| mean slip energy (J) | 95th percentile of the slip energy (J) |",
          "|---|---|---|---|---|"]
    for r in tr["summary"]:
        L.append(f"| {LABELS[r['strategy']]} | {r['violation_rate']:.1%} | "
                 f"{r['p95_max_abs_e_y_m']:.4f} | {r['mean_slip_J']:.0f} | "
                 f"{r['p95_slip_J']:.0f} |")
    L += errored_samples(tr["rows"])
    sm = {r["strategy"]: r for r in tr["summary"]}
    ol, lq, pp = (sm[k] for k in ("open_loop", "lqr", "pure_pursuit"))
    L += ["", f"The open-loop profile is a function of time: on another speed or terrain "
          f"the steering comes at another place, and {ol['violation_rate']:.0%} of its "
          f"runs leave the corridor. Scheduled by where the vehicle is and corrected by "
          f"the LQR, the same profile leaves it in {lq['violation_rate']:.0%} of the "
          f"samples, at a mean slip energy {lq['mean_slip_J'] / pp['mean_slip_J']:.2f} "
          f"times that of pure pursuit (which leaves it in {pp['violation_rate']:.0%}).",
          "",
          "![robustness histograms](tracking/robustness.png)", "",
          "Data: `tracking/robustness_summary.csv`, `tracking/track.csv`; figures: "
          "[controls](tracking/controls.png), [sprocket forces](tracking/forces.png).", ""]
    return "\n".join(L) + "\n"


def errored_samples(rows: list[dict]) -> list[str]:
    """A sentence on the Monte Carlo samples whose run raised, if any (report lines)."""
    bad = [r for r in rows if r["status"] == "error"]
    if not bad:
        return []
    return ["", f"**{len(bad)} of {len(rows)} samples raised an error** and are left out "
            f"of the table (the first: {bad[0]['error'][:160]})."]


def _fmt(x, n=3):
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{n}f}"


_JOINT = JointParams(front_to_joint=1.0, joint_to_rear=1.0, height=0.0)  # defaults only


def paper_report(data, sens, claims) -> str:
    """The paper's figures, claims and the sensitivity study, in words and tables."""
    d6, d7, d10, d11, d12 = (data[k] for k in ("fig06", "fig07_08", "fig10", "fig11", "fig12"))
    fs, sm = PRESETS["full_size"], PRESETS["scale_model"]
    c7 = d7["coupled"]
    L = [
        "# Reproduction of Watanabe & Kitano (1986), Figs. 6, 7, 8, 10, 11, 12",
        "",
        "Made by `atvsteer reproduce --out results` (nothing here is edited by hand). The "
        "model is the one of `docs/model.md`; the paper gives no friction law constants, joint "
        "height or yaw inertia, so these are assumed values (docs/model.md section 8): "
        f"full size mu0 = {fs['terrain']['mu0']}, scale model mu0 = {sm['terrain']['mu0']}, "
        f"K = {fs['terrain']['slip_constant']:g}, f_r = {fs['terrain']['rolling_resistance']}, "
        f"Hh = {fs['joint']['height']} m (full size) and {sm['joint']['height']} m (scale "
        "model), Iz = m (L^2 + B^2)/12, servo time constant "
        f"{_JOINT.servo_time_constant:g} s, joint stop (articulation limit) at "
        f"{math.degrees(_JOINT.articulation_limit):.0f} deg, beyond every angle the paper "
        "uses (it saturates the servo; none of the paper's cases reaches it). Assumed "
        "parameters: "
        + ", ".join(f"`{a}`" for a in ASSUMED) + ". The paper's figure values are not "
        "machine-readable (its text is OCR), so the comparison is in shape and in the "
        "claims the paper makes, measured below.",
        "",
        "The paper does not say how its coupled vehicle's rear unit is driven; every coupled "
        "result names the rear drive it used: towed (`free`, the default and the main "
        "curves), driven through a differential locked to V0 (`differential`) or "
        "skid-steered like the front (`tracks`).",
        "",
        "## The paper's claims, measured",
        "",
        "| figure | claim | measured | holds |",
        "|---|---|---|---|",
    ]
    for c in claims:
        L.append(md_row([c.figure, c.statement, c.measured,
                         "yes" if c.holds else "**no** (known difference)"]))
    y5 = d6["yaw5"]
    drives6 = d6["coupled_drives"]
    L += [
        "",
        "## Fig. 6: turning paths (full size, V0 = 2 m/s, 10 s)",
        "",
        "![fig06](fig06.png)",
        "",
        "The paper shows the articulated vehicle's paths tightening with the articulation "
        "rate delta (2, 4, 6 deg/s) and the coupled vehicle's paths (eps = 1.18, Ts = 1, 2, "
        "3 s) depending on the final ratio, hardly on Ts, and taking longer to reach a "
        "steady circle. Ours: yaw rate at 5 s is "
        + ", ".join(f"{_fmt(y5[d], 4)} rad/s at {d} deg/s" for d in y5)
        + "; the coupled (towed rear) front CG reaches ("
        + "; ".join(f"Ts = {k} s: {_fmt(r['x_front'][-1], 1)}, {_fmt(r['y_front'][-1], 1)} m"
                    for k, r in d6["coupled"].items())
        + ") at 10 s, nearly the same path for all Ts, as in the paper. On the same circle "
        f"(Figs. 7-8 runs) the coupled vehicle needs {_fmt(d7['t90_c'], 2)} s to reach 90 % "
        f"of its final yaw rate against {_fmt(d7['t90_a'], 2)} s for the articulated one. "
        "The right panel shows how much the coupled result depends on the rear drive: "
        + "; ".join(f"{paper.REAR_DRIVES[k]}: final yaw rate "
                    f"{_fmt(r['yaw_rate_front'][-1], 4)} rad/s, hitch angle "
                    f"{_fmt(math.degrees(r['zeta'][-1]), 1)} deg" for k, r in drives6.items())
        + ". Data: `fig06.csv`.",
        "",
        "## Figs. 7 and 8: tractive forces and track slip on the same path (full size)",
        "",
        "![fig07](fig07.png)",
        "",
        "![fig08](fig08.png)",
        "",
        "The paper sets both vehicles on the same path and shows the articulated vehicle's "
        "tractive forces and track slip velocities far smaller than the coupled vehicle's, "
        "above all early in the manoeuvre. Here the coupled vehicle's steady radius at "
        f"eps = 1.18 is {_fmt(d7['radius_m'], 3)} m (steady solver), matched by an "
        f"articulation angle of {_fmt(d7['matched_zeta_deg'], 2)} deg (reached at 4 deg/s "
        f"in {_fmt(d7['matched_zeta_deg'] / 4, 2)} s; `fig07_articulated.toml` records "
        f"{_fmt(d7['file_hold_deg'], 2)} deg). Articulated: F1/G = F2/G ("
        f"{zero_by_construction(d7['diff_a'], 'equal to the drivetrain tolerance')}), "
        f"peak |F|/G {_fmt(d7['peak_a'])}; coupled, towed rear: peak "
        f"|F|/G {_fmt(d7['peak_c'])}, max |F2 - F1|/G {_fmt(d7['diff_c'])}, final F1/G "
        f"{_fmt(c7['free']['FG_front_left'][-1])} and F2/G "
        f"{_fmt(c7['free']['FG_front_right'][-1])}. Mean front slip speed over the first "
        f"4 s: {_fmt(d7['slip_a4'], 4)} m/s articulated against {_fmt(d7['slip_c4'], 4)} m/s "
        f"coupled; over 12 s {_fmt(d7['slip_a'], 4)} against {_fmt(d7['slip_c'], 4)} m/s. "
        f"The forces agree with the paper; the slip speeds are "
        f"{_fmt(100 * (1 - d7['slip_a4'] / d7['slip_c4']), 0)} % smaller for the articulated "
        f"vehicle over the first 4 s but only {_fmt(100 * (1 - d7['slip_a'] / d7['slip_c']), 0)}"
        " % over the whole run: once both are on the circle the articulated vehicle slips "
        "nearly as much as the towed coupled one (see Fig. 10). The coupled vehicle's rear "
        "drive changes its front forces and its path (final F1/G / F2/G and yaw rate: "
        + "; ".join(f"{paper.REAR_DRIVES[k]} {_fmt(r['FG_front_left'][-1])} / "
                    f"{_fmt(r['FG_front_right'][-1])}, {_fmt(r['yaw_rate_front'][-1], 4)} "
                    "rad/s" for k, r in c7.items())
        + "). Data: `fig07.csv`, `fig08.csv`.",
        "",
    ]
    cmp10 = d10["compare"]
    nos = {k: sum(r["status"] == "no_solution" for r in rows) for k, rows in
           d10["coupled"].items()}
    first_none = {k: next((r["input"] for r in rows if r["status"] == "no_solution"), None)
                  for k, rows in d10["coupled"].items()}
    uns = {k: sum(r["status"] == "unstable" for r in rows) for k, rows in d10["coupled"].items()}
    L += [
        "## Fig. 10: steady turning, tractive forces against R/L (scale model, 0.2 m/s)",
        "",
        "![fig10](fig10.png)",
        "",
        "The paper shows large driving (outer) and braking (inner) forces for the single "
        "and the coupled units, and balanced, much smaller forces for the articulated one, "
        "whose slip is also much smaller. Ours, from the steady solver: articulated F1/G = "
        "F2/G at every radius (to 1e-12), rising from "
        f"{_fmt(d10['articulated'][0]['FG_front_left'])} at R/L = "
        f"{_fmt(d10['articulated'][0]['R_over_L'], 1)} to "
        f"{_fmt(d10['articulated'][-1]['FG_front_left'])} at R/L = "
        f"{_fmt(d10['articulated'][-1]['R_over_L'], 2)}; at equal R/L in "
        f"[{_fmt(cmp10['rl'].min(), 2)}, {_fmt(cmp10['rl'].max(), 2)}] the single unit needs "
        f"|F2 - F1|/G = {_fmt(cmp10['dF_single'].min())}-{_fmt(cmp10['dF_single'].max())} and "
        f"the towed coupled one {_fmt(cmp10['dF_coupled'].min())}-"
        f"{_fmt(cmp10['dF_coupled'].max())}. Slip power per unit weight, articulated over "
        f"single: {_fmt(cmp10['ratio_single'].min(), 2)}-{_fmt(cmp10['ratio_single'].max(), 2)}"
        f"; articulated over coupled (towed): {_fmt(cmp10['ratio_coupled'].min())}-"
        f"{_fmt(cmp10['ratio_coupled'].max())} (and "
        f"{_fmt(cmp10['ratio_coupled_all'].min())}-{_fmt(cmp10['ratio_coupled_all'].max())} "
        f"over the whole sweep up to R/L = {_fmt(cmp10['rl_all'].max(), 0)}). "
        "**Known difference:** the paper finds the articulated vehicle's slip considerably "
        "smaller than the coupled one's; the model gives it only a few per cent smaller "
        "than that of the coupled vehicle with a towed rear. Why, as far as the model "
        "shows: with the friction law of docs/model.md section 3 on hard ground, the slip "
        "power of a steady turn is mostly the lateral scrubbing of each unit's contact "
        "patch (slip speed r x_i along the track), which every tracked unit turning at "
        "yaw rate r has, however it is steered; articulation removes the longitudinal "
        "slip of skid steering (no F2 - F1), but a towed rear has none either, so only "
        "the coupled front unit pays for skid steering. " + _slip_split(d10) + " The "
        "paper's scale-model tests also measured sinkage on soft ground, which this "
        "model does not have. " + _sens_sentence(sens) + " We did "
        "not tune the model. The driven-rear coupled vehicle has no steady turn from "
        f"eps = {first_none['differential']} on ({nos['differential']} of "
        f"{len(d10['coupled']['differential'])} ratios: jackknife), and the skid-steered "
        f"rear one, followed by continuation from straight running, turns wide and "
        f"unstably ({uns['tracks']} of {len(d10['coupled']['tracks'])} ratios unstable; "
        "open circles)" + _branches(d10) + ". " + _hitch_sentence(d10) + "Data: `fig10.csv` "
        "(every row, with its status).",
        "",
    ]
    r11 = d11["result"]
    L += [
        "## Fig. 11: paths of both units (scale model, 0.2 m/s, 3.6 deg/s, 15 s)",
        "",
        "![fig11](fig11.png)",
        "",
        "The paper shows the theoretical paths of both CGs against the measured ones, in "
        "good agreement. Ours: at 15 s the front CG is at "
        f"({_fmt(r11['x_front'][-1], 2)}, {_fmt(r11['y_front'][-1], 2)}) m, the rear CG at "
        f"({_fmt(r11['x_rear'][-1], 2)}, {_fmt(r11['y_rear'][-1], 2)}) m, articulation "
        f"{_fmt(math.degrees(r11['zeta'][-1]), 1)} deg, front yaw "
        f"{_fmt(math.degrees(r11['yaw_front'][-1]), 1)} deg. The rear CG runs just outside "
        "the front CG's path ("
        + ", ".join(f"{v * 1000:.1f} mm at {t:g} s" for t, v in d11["offsets"].items())
        + "; negative is outside), the off-tracking the paper describes with Fig. 12 "
        "(the front unit pulls the rear one onto a larger radius). The paper's "
        "experimental path is not available to compare numerically. Data: `fig11.csv`.",
        "",
    ]
    runs12 = d12["runs"]
    L += [
        "## Fig. 12: sprocket forces of front and rear units (scale model, 0.27 m/s)",
        "",
        "![fig12](fig12.png)",
        "",
        "The paper shows the front unit's tractive force growing with time after steering "
        "starts and exceeding the rear unit's, more so at the higher rate: the front unit "
        "pulls the rear one, which turns on a larger radius. Ours: front F/G at 15 s "
        + ", ".join(f"{_fmt((r['FG_front_left'][-1] + r['FG_front_right'][-1]) / 2)} at {d} "
                    f"deg/s (rear {_fmt((r['FG_rear_left'][-1] + r['FG_rear_right'][-1]) / 2)})"
                    for d, r in runs12.items())
        + f"; mean growth {d12['slopes']['1.8']:.2e} and {d12['slopes']['3.6']:.2e} 1/s. "
        + _rear_brakes(runs12)
        + "The gap belongs to the ramp: while zeta grows, the rear unit yaws more slowly "
        "than the front one (r' = r - d(zeta)/dt) and is dragged; in a steady turn at a "
        "fixed angle (Fig. 10 data) the rear unit's force over the front's is "
        + ", ".join(f"{_fmt(q, 3)} at {_fmt(z, 0)} deg" for z, q in _steady_rear_front(d10))
        + ". Data: `fig12.csv`.",
        "",
    ]
    if sens:
        base = sens[0]
        span = {m: (min(r[m] for r in sens), max(r[m] for r in sens))
                for m in paper.SENSITIVITY_METRICS}
        L += [
            "## Sensitivity to the assumed parameters",
            "",
            "![sensitivity](sensitivity.png)",
            "",
            "Each assumed parameter is set to a low and a high plausible value, the others "
            "at their defaults (scale model): "
            + ", ".join(f"{k} {lo:g}/{hi:g}" + (" x rule" if sec == "unit" else "")
                        for k, (sec, _, lo, hi) in paper.SENSITIVITY.items())
            + ". Range of each quantity over all runs (default in brackets): "
            + "; ".join(f"{paper.SENSITIVITY_METRICS[m]}: {_fmt(lo)}-{_fmt(hi)} "
                        f"({_fmt(base[m])})" for m, (lo, hi) in span.items())
            + ". " + _robust(sens) + " Data: "
            "`sensitivity.csv`.",
            "",
        ]
    return "\n".join(L) + "\n"


def _hitch_sentence(d10) -> str:
    """Rows whose steady hitch angle is beyond the joint limit (units overlapping)."""
    parts = []
    for k, rows in d10["coupled"].items():
        hit = [r for r in rows if r["status"] == "hitch_limit"]
        if hit:
            parts.append(f"{paper.REAR_DRIVES[k]}: {len(hit)} of {len(rows)} ratios, from "
                         f"eps = {hit[0]['input']:g} (hitch angle "
                         f"{abs(hit[0]['zeta_deg']):.1f} deg)")
    if not parts:
        return ""
    return ("Steady turns whose hitch angle lies beyond the joint limit of "
            f"{math.degrees(_JOINT.articulation_limit):.0f} deg, where the units would "
            "overlap, are marked `hitch_limit` and left out of the curves and of the "
            "comparisons at equal R/L (" + "; ".join(parts) + "). ")


def _branches(d10) -> str:
    b = d10.get("tracks_branches")
    if not b:
        return ""
    return (f"; at eps = {b['eps']} that branch has R/L = {b['swept_R_over_L']:.1f} "
            f"({b['swept_status']}), while Newton from the kinematic guess finds another "
            f"steady turn with R/L = {b['other_R_over_L']:.1f} ({b['other_status']}): the "
            "hitch angle of this vehicle is nearly neutral, its steady turns are not unique")


def _slip_split(d10) -> str:
    a = [x for x in d10["articulated"] if x["status"] == "ok"]
    c = [x for x in d10["coupled"]["free"] if x["status"] == "ok"]
    ra = min(a, key=lambda x: abs(x["R_over_L"] - 3.0))
    rc = min(c, key=lambda x: abs(x["R_over_L"] - ra["R_over_L"]))
    return (f"Slip power by unit near R/L = 3: articulated (R/L = {ra['R_over_L']:.2f}) "
            f"front {ra['slip_power_front_W']:.2f} W, rear {ra['slip_power_rear_W']:.2f} W; "
            f"coupled with a towed rear (R/L = {rc['R_over_L']:.2f}) front "
            f"{rc['slip_power_front_W']:.2f} W, rear {rc['slip_power_rear_W']:.2f} W.")


def ocp_report(rows) -> str:
    """The optimal-steering examples: one table row per case."""
    if not rows:
        return ""
    L = ["", "## Optimal steering examples (`atvsteer optimize`)", "",
         "The acceptance scenarios of the optimiser (`scenarios/cases/ocp_*.toml`): "
         "articulation-rate profiles that follow the path inside the corridor with "
         "minimal slip energy or minimal integral of (F/G)^2, against the pure-pursuit "
         "baseline controller on the same path (the optimiser's initial guess). "
         "Objective values are those of the independent re-simulation of each profile, "
         "divided by the baseline's value on the optimiser's initial guess (so the "
         "baseline is about 1); `resim_error_m` is the largest distance between the "
         "re-simulated front CG and the optimiser's nodes.", "",
         "| scenario | objective | converged | iterations | optimal | baseline | lower by "
         "| slip energy J (baseline) | peak F/G (baseline) | max \\|e_y\\| m (baseline) "
         "| tolerance m | resim_error_m |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        L.append(f"| {r['scenario']} | {r['objective']} | {'yes' if r['success'] else 'NO'} "
                 f"| {r['iterations']} | {r['optimal']:.4f} | {r['baseline']:.4f} | "
                 f"{r['improvement_percent']:.1f} %{'' if r['baseline_in_corridor'] else ' *'}"
                 f" | {r['slip_energy_J']:.4g} "
                 f"({r['baseline_slip_energy_J']:.4g}) | {r['peak_FG']:.3f} "
                 f"({r['baseline_peak_FG']:.3f}) | {r['max_dev_m']:.4f} "
                 f"({r['baseline_max_dev_m']:.4f}) | {r['tolerance_m']:g} | "
                 f"{r['resim_error_m']:.1e} |")
    ground = [r for r in rows if r.get("patches")]
    if ground:
        L += ["", "On known ground (`[[ocp.patches]]`: the optimiser, the baseline and the "
              "re-simulation all drive on it; shaded in the path figure): " + "; ".join(
                  f"{r['scenario']} ({r['patches']})" for r in ground) + "."]
    outside = [r["scenario"] for r in rows if not r["baseline_in_corridor"]]
    L += ["", ("\\* the baseline left the corridor here (" + ", ".join(outside) + "): it is no "
               "feasible reference, and the improvement is over an infeasible run."
               if outside else "Every baseline run stayed inside its corridor, so each "
               "improvement is over a feasible run.")
          + (" Every optimum's re-simulation stays inside its corridor (to the "
             "re-simulation allowance)." if all(r["optimal_in_corridor"] for r in rows)
             else " Optimum outside its corridor on re-simulation: " + ", ".join(
                 r["scenario"] for r in rows if not r["optimal_in_corridor"]) + ".")]
    L += ["", "Paths (nodes over the re-simulation, baseline in grey): "
          + ", ".join(f"[{r['scenario']}](ocp/{r['scenario']}_path.png)" for r in rows)
          + "; controls: " + ", ".join(f"[{r['scenario']}](ocp/{r['scenario']}_controls.png)"
                                       for r in rows)
          + "; animations (the units moving along the path in the corridor, the articulation "
          "angle and the front sprocket forces beside): "
          + ", ".join(f"[{r['scenario']}](ocp/{r['scenario']}.gif)" for r in rows)
          + ". Data: `ocp/summary.csv`.", "",
          "![lane change, slip](ocp/ocp_lane_change_slip_path.png)", "",
          "![lane change, slip, animated](ocp/ocp_lane_change_slip.gif)", ""]
    return "\n".join(L) + "\n"


def compare_report(comparisons: dict) -> str:
    """The layouts compared, each steered optimally, against the paper's conclusions."""
    if not comparisons:
        return ""
    L = ["", "## Every layout steered optimally (`atvsteer compare`)", "",
         "The paper compares the layouts under fixed, hand-chosen inputs (Figs. 7, 8, 10) "
         "and finds the articulated vehicle needs far smaller sprocket forces and track "
         "slip than the coupled and the single one. Here each layout is steered "
         "optimally on the same path at the same speed, in the same corridor, for "
         "minimal slip energy: the articulated vehicle by its articulation rate, the "
         "single and the coupled vehicle by the rate of their front unit's track speed "
         "difference (speed ratio at most 3, its rate at most 0.5 1/s; coupled hitch "
         "angle at most 60 deg; the coupled vehicle's rear towed, driven through a "
         "differential, or skid-steered like the front). Every optimum is "
         "re-simulated, and every metric is per unit weight; a layout that cannot "
         "follow the path says why. Files: `compare/<case>/compare.csv`, "
         "`compare.md`, the figures, and per layout `<layout>/solution.csv`, "
         "`baseline.csv` and `scenario.json` (`atvsteer replay` plays an optimum back).", "",
         "What these comparisons stand on (since 2026-12-15): every layout within the "
         "no-slip reach of the path is solved, and a row is `infeasible` or "
         "`not_converged` only where the optimiser said so. Before, a steady-turn "
         "pre-check that followed one branch of the steady solutions skipped some "
         "layouts (the coupled vehicle with a skid-steered rear on the U-turn was "
         "called infeasible for a smallest steady radius of 5.02 m; a search across the "
         "whole hitch range finds stable turns down to 0.99 m), and a layout whose "
         "baseline could not drive the path was never solved; such a layout now starts "
         "from the kinematic guess (the `guess` column). A metric that a layout fixes by "
         "construction (the articulated vehicle's |F2 - F1|, set by its differentials) "
         "or that means different things for the layouts (the steering effort: joint "
         "torque against the skid-steering yaw moment) decides no winner.", ""]
    for name, (cmp, problems) in comparisons.items():
        pr = next(iter(problems.values()))
        ok = {r["layout"]: r for r in cmp.rows if r["kind"] == "optimal"
              and r["status"] == "ok" and r["in_corridor"]}
        L += [f"### {name}: {pr.path.description.get('kind')} "
              f"({pr.vehicle.front.mass:g} kg units, {pr.speed:g} m/s, corridor "
              f"+-{pr.tolerance:g} m)", "",
              f"![{name} paths](compare/{name}/compare_paths.png)", ""]
        L += compare_table(cmp)
        L += [_verdict(ok), ""]
        others = [r for r in cmp.rows if r["status"] != "ok" or r["reason"]]
        for r in others:
            L.append(f"- {r['layout']}, {r['kind']}: **{r['status']}**"
                     + (f": {r['reason']}" if r["reason"] else ""))
        L += ["", f"Figures: [steering](compare/{name}/compare_controls.png), "
              f"[front sprocket forces](compare/{name}/compare_forces.png), "
              f"[slip power](compare/{name}/compare_slip.png).", ""]
    return "\n".join(L) + "\n"


def compare_table(cmp) -> list[str]:
    """A comparison's table as Markdown lines (optimal and baseline rows)."""
    short = {"slip_energy_per_weight_m": "slip/G (J/N)", "torque": "int (F/G)^2 (s)",
             "peak_FG": "peak \\|F\\|/G", "peak_dF_FG": "peak \\|F2-F1\\|/G",
             "steering_effort_s": "steering effort (s)",
             "min_load_per_wheel_load": "min load ratio", "time": "time (s)",
             "energy_per_weight_m": "work/G (J/N)", "peak_sinkage_m": "peak sinkage (m)",
             "mean_sinkage_m": "mean sinkage (m)",
             "peak_compaction_per_weight": "peak compaction/G",
             "peak_load_transfer": "peak LTR"}
    metrics = cmp.metrics
    head = ["layout", "kind", "status", "in corridor", *[short[m] for m in metrics]]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in cmp.rows:
        fixed = cmp.fixed.get(r["layout"], {})
        vals = [metric_cell(r[m], m in fixed) for m in metrics]
        out.append("| " + " | ".join([r["layout"], r["kind"], r["status"],
                                      "yes" if r["in_corridor"] else "no", *vals]) + " |")
    return out + [""]


def _verdict(ok: dict) -> str:
    """What the optimal rows say about the paper's conclusion (measured, per weight)."""
    if CLAIMED_WINNER not in ok:
        return f"The {CLAIMED_WINNER} vehicle has no feasible optimum here."
    a = ok[CLAIMED_WINNER]
    rest = {k: r for k, r in ok.items() if k != CLAIMED_WINNER}
    if not rest:
        return "No other layout has a feasible optimum to compare with."
    best_slip = min(rest.items(), key=lambda kv: kv[1]["slip_energy_per_weight_m"])
    best_fg = min(rest.items(), key=lambda kv: kv[1]["peak_FG"])
    rs = a["slip_energy_per_weight_m"] / best_slip[1]["slip_energy_per_weight_m"]
    rf = a["peak_FG"] / best_fg[1]["peak_FG"]
    def how(ratio):
        if ratio >= 1:
            return "does not hold"
        return "holds clearly" if ratio < 0.8 else "holds, but only by a small margin"

    return (f"Articulated, optimal, against the best other optimal layout: slip energy "
            f"per weight {rs:.2f} times that of {best_slip[0]}, peak |F|/G {rf:.2f} times "
            f"that of {best_fg[0]}. With every layout steered optimally, the paper's "
            f"conclusion for the sprocket forces {how(rf)}; for the track slip it "
            f"{how(rs)}.")


def study_report(studies: dict) -> str:
    """The design studies and the co-design, measured in this run."""
    if not studies:
        return ""
    sb_study, sb_rows = studies["study_split_bias"]
    jp_study, jp_rows = studies["study_joint_position"]
    cd = studies[paper.CODESIGN_CASE]
    ok = [r for r in sb_rows if r["status"] == "ok"]
    best = min(ok, key=lambda r: r["metrics"]["slip_energy_J"])
    L = ["", "## Differential design studies (`atvsteer study`) and co-design", "",
         "### Torque split x front differential bias on the lane change (optimal slip)", "",
         "The full-size articulated vehicle with an inter-unit differential (`split`): a "
         "grid of the torque split lambda (front share of the sprocket force) and the "
         "front unit's bias, every point an optimal-steering solve of the lane change "
         "(minimal slip), all through one NLP per worker (`study_split_bias.toml`). "
         "Slip energy (J) of the re-simulated optimum:", "",
         "| lambda \\ front bias | " + " | ".join(
             f"{b:g}" for b in sb_study.design.variables["front.bias"]) + " |",
         "|" + "---|" * (1 + len(sb_study.design.variables["front.bias"]))]
    for lam in sb_study.design.variables["drivetrain.torque_split"]:
        cells = []
        for b in sb_study.design.variables["front.bias"]:
            r = next(r for r in sb_rows if r["point"] == {"drivetrain.torque_split": lam,
                                                            "front.bias": b})
            cells.append(f"{r['metrics']['slip_energy_J']:.1f}" if r["status"] == "ok"
                         else r["status"])
        L.append(f"| {lam:g} | " + " | ".join(cells) + " |")
    d = cd["design"]
    L += ["", f"Best grid point: lambda = {best['point']['drivetrain.torque_split']:g}, "
          f"front bias {best['point']['front.bias']:g}, slip energy "
          f"{best['metrics']['slip_energy_J']:.1f} J. **Co-design** "
          f"(`codesign_split_bias.toml`: lambda and both biases as static variables of one "
          f"NLP, {cd['iterations']} iterations, {'converged' if cd['success'] else 'FAILED'}"
          f"): lambda = {d['drivetrain.torque_split']:.3f}, front bias "
          f"{d['front.bias']:.4f}, rear bias {d['rear.bias']:.4f}, slip energy "
          f"{cd['slip_energy_J']:.1f} J (re-simulated; resim_error_m "
          f"{cd['resim_error_m']:.1e}). Slip is smallest with open differentials (bias "
          "near 0) and an even split: a bias forces a track force difference that the "
          "articulated vehicle does not need to steer.", "",
          "![split x bias](studies/study_split_bias/study_heatmap.png)", "",
          "Data: `studies/study_split_bias/study.csv`; figures: "
          "[against lambda](studies/study_split_bias/study_drivetrain.torque_split.png), "
          "[against the bias](studies/study_split_bias/study_front.bias.png), "
          "[Pareto front of slip and peak F/G](studies/study_split_bias/study_pareto.png).",
          "", "### Joint position on the 90-degree turn (optimal slip)", "",
          "l / (l + l') with l + l' = 6.24 m fixed (`study_joint_position.toml`):", "",
          "| l (m) | l' (m) | l/(l+l') | status | slip energy J | peak F/G |",
          "|---|---|---|---|---|---|"]
    for r in jp_rows:
        lf, lr = r["point"]["joint.front_to_joint"], r["point"]["joint.joint_to_rear"]
        m = r["metrics"]
        L.append(f"| {lf:g} | {lr:g} | {lf / (lf + lr):.2f} | {r['status']} | "
                 + (f"{m['slip_energy_J']:.4g} | {m['optimal.peak_FG']:.3f} |"
                    if r["status"] == "ok" else "n/a | n/a |"))
    L += ["", "Data: `studies/study_joint_position/study.csv`; figure: "
          "[against l](studies/study_joint_position/study_joint.front_to_joint.png).", ""]
    return "\n".join(L) + "\n"


def _rear_brakes(runs12) -> str:
    out = []
    for d, r in runs12.items():
        fr = (r["FG_rear_left"] + r["FG_rear_right"]) / 2
        neg = r.t[fr < 0]
        if neg.size:
            out.append(f"At {d} deg/s the rear unit's force is negative (it brakes) from "
                       f"t = {neg[0]:.1f} s. ")
    return "".join(out)


def _steady_rear_front(d10) -> list[tuple[float, float]]:
    rows = [x for x in d10["articulated"] if x["status"] == "ok"]
    pick = [rows[0], rows[len(rows) // 2], rows[-1]]
    return [(r["zeta_deg"], r["FG_rear_left"] / r["FG_front_left"]) for r in pick]


def _robust(sens) -> str:
    """Which conclusions hold in every run of the sensitivity study (measured)."""
    checks = [
        ("the single unit needs a large track force difference (|F2 - F1|/G > 0.1)",
         all(r["single_dF"] > 0.1 for r in sens)),
        ("the articulated vehicle's slip power per weight is below the single unit's",
         all(r["slip_ratio_single"] < 1 for r in sens)),
        ("it is below the towed coupled vehicle's",
         all(r["slip_ratio_coupled"] < 1 for r in sens)),
        ("it is less than 0.8 of the towed coupled vehicle's",
         all(r["slip_ratio_coupled"] < 0.8 for r in sens)),
        ("the front unit pulls harder than the rear in the Fig. 12 ramp",
         all(r["fig12_gap"] > 0 for r in sens)),
    ]
    hold = [t for t, ok in checks if ok]
    fail = [t for t, ok in checks if not ok]
    out = ""
    if hold:
        out += "Robust (true in every run): " + "; ".join(hold) + "."
    if fail:
        out += " Not robust or not true: " + "; ".join(fail) + "."
    iz = [r for r in sens if r["parameter"] == "Iz"]
    base = sens[0]
    if iz:
        d = max(abs(r["fig12_front"] - base["fig12_front"]) for r in iz)
        out += (f" The yaw inertia does not enter a steady turn and moves the Fig. 12 force "
                f"by at most {d:.1e}.")
    return out


def _sens_sentence(sens) -> str:
    if not sens:
        return "(Sensitivity study not run.)"
    lo = min(r["slip_ratio_coupled"] for r in sens)
    hi = max(r["slip_ratio_coupled"] for r in sens)
    return (f"Over the sensitivity study below (every assumed parameter at a low and a high "
            f"value) this ratio stays in [{lo:.3f}, {hi:.3f}], so the difference belongs to "
            "the model as specified, not to the assumed values.")
