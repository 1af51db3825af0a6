"""The estimation section of ``reproduce`` (``results/estimation/``): steering on unknown ground.

The cases :data:`CASES` (``scenarios/cases/estimation_*.toml``: the full-size lane change
and 90-degree turn under MPC in its rti mode, the EKF/MHE settings, the measurement
noise) on each hidden disturbance of :mod:`atvsteer.studies.unknown_ground` (an ice
patch, a change to snow, a 30 % heavier payload) with each estimation option (none,
the fixed-gain observer, the EKF, the MHE), against the clairvoyant optimum of the
plant. Each run's tables are ``atvsteer mpc``'s (:func:`.mpc_run.write_mpc`: ``mpc.csv``,
``steps.csv``, ``summary.json``; not the wall times, the per-run figures or the nominal
optimum), in ``estimation/<case>/<ground>/<estimator>/``; the section's table
``estimation.csv``, its figures ``slip.png`` and ``estimates_<case>.png``, and the
observability of the friction with and without the masses (``observability.csv``,
:func:`closedloop.observability.observability`).

The step times are the benchmarks' (``benchmarks/bench_estimation.py``); only
deterministic files are written here.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from atvsteer.dynamics.io import write_rows
from atvsteer.dynamics.plots import subplots
from atvsteer.studies.unknown_ground import DISTURBANCES, ESTIMATORS

from .output import md_row

__all__ = ["CASES", "GOAL_SLIP", "GOAL_SETTLE_M", "OBSERVABILITY_SETS", "job_names",
           "case_setup", "run_piece", "clairvoyant_piece", "observability_rows",
           "write_section", "estimation_report", "ROW_COLUMNS"]

#: The cases (scenario files).
CASES = ("estimation_lane_change", "estimation_turn90")
#: Issue 36's goals: with estimation, the slip within 5 % of the clairvoyant optimum's;
#: the parameter within 10 % within 5 m of entering a new ground where observable.
GOAL_SLIP, GOAL_SETTLE_M = 1.05, 5.0
#: The parameter sets of the observability table.
OBSERVABILITY_SETS = (("terrain.mu0",), ("terrain.mu0", "front.mass", "rear.mass"),
                      ("terrain.mu0", "terrain.slip_constant"))
#: The operating points of the observability table: (label, articulation angle, deg).
OPERATING_POINTS = (("straight", 0.0), ("turn, 5 deg", 5.0), ("turn, 15 deg", 15.0))
#: The columns of ``estimation.csv``.
ROW_COLUMNS = ("case", "ground", "estimator", "slip_J", "slip_over_clairvoyant",
               "max_abs_e_y_m", "in_corridor", "reached_end", "fallbacks", "recovered",
               "estimator_fallbacks", "settled_m_first_change")


def job_names() -> list[str]:
    """The section's jobs: the observability table, each clairvoyant optimum, each run."""
    names = ["observability"]
    for case in CASES:
        for ground in DISTURBANCES:
            names.append(f"{case}/{ground}/clairvoyant")
            names += [f"{case}/{ground}/{est}" for est in ESTIMATORS]
    return names


def case_setup(case: str):
    """The case file's MPC job and its :class:`~studies.unknown_ground.CaseSetup`."""
    from atvsteer.studies.unknown_ground import CaseSetup

    from .mpc_run import load_mpc
    from .paper import CASES as FOLDER

    job = load_mpc(FOLDER / f"{case}.toml")
    assert job.estimator is not None and job.disturbance is not None, "an estimation case"
    return job, CaseSetup(job.plan, job.transcription, job.options, job.mpc, job.estimator,
                          dict(job.disturbance.noise), job.disturbance.seed)


def run_piece(case: str, ground: str, estimator: str, folder) -> dict:
    """One closed loop, its files into ``folder``; its row of ``estimation.csv`` (no ratio)."""
    from atvsteer.studies.unknown_ground import variant

    from .mpc_run import run_mpc_job, write_mpc

    job, setup = case_setup(case)
    truth, dist, mpc, est = variant(setup, ground, estimator)
    job = dataclasses.replace(job, truth=truth, disturbance=dist, mpc=mpc, estimator=est)
    res = run_mpc_job(job)
    folder.mkdir(parents=True, exist_ok=True)
    if res.mpc is None:
        return {"case": case, "ground": ground, "estimator": estimator,
                "reached_end": False, "status": res.optimal.summary.status}
    # the run's own tables (its figures are the section's; the nominal optimum, the
    # same for every run of a case, is optimize's, with its solver's wall times)
    write_mpc(folder, job, res, timing=False, nominal=False, figures=False)
    sm, met = res.mpc.summary, res.metrics
    first = None
    if est is not None:
        grounds = sm["settling_m"][est.parameters[0]]
        first = grounds[1]["settled_m"] if len(grounds) > 1 else None
    return {"case": case, "ground": ground, "estimator": estimator,
            "slip_J": float(met["slip"]), "max_abs_e_y_m": float(met["max_abs_e_y_m"]),
            "in_corridor": bool(met["in_corridor"]), "reached_end": bool(sm["reached_end"]),
            "fallbacks": int(sm["fallbacks"]), "recovered": int(sm["recovered"]),
            "estimator_fallbacks": int(sm.get("estimator_fallbacks", 0)),
            "settled_m_first_change": first,
            "settling": sm.get("settling_m"),
            "estimates": [{"s": r["s"], **{k: r[k] for k in r if k.startswith(("est_",
                                                                                 "true_"))}}
                          for r in res.mpc.steps] if est is not None else None}


def clairvoyant_piece(case: str, ground: str) -> dict:
    """The clairvoyant optimum's slip (J) and status for one case and ground."""
    from atvsteer.studies.unknown_ground import clairvoyant, slip_of

    _, setup = case_setup(case)
    problem, res = clairvoyant(setup, ground)
    return {"case": case, "ground": ground, "slip_J": slip_of(res, problem),
            "status": res.summary.status, "success": bool(res.success)}


def observability_rows() -> list[dict]:
    """The observability of each parameter set at each operating point (full size)."""
    from atvsteer.closedloop.observability import observability
    from atvsteer.dynamics.linear import operating_point
    from atvsteer.dynamics.model import build_model

    job, setup = case_setup(CASES[0])
    v = setup.plan.vehicle
    model = build_model(v)
    rows = []
    for label, deg in OPERATING_POINTS:
        op = operating_point(model, setup.plan.speed, math.radians(deg) if deg else None)
        for params in OBSERVABILITY_SETS:
            o = observability(model, op, dataclasses.replace(setup.estimator,
                                                             parameters=params))
            for n in params:
                rows.append({"operating_point": label, "estimated": " + ".join(params),
                             "parameter": n, "observable": o.observable[n],
                             "sd_share_after_s": o.sd_share[n],
                             "prior_share": o.prior_share, "after_s": o.duration})
    return rows


def _draw_slip(rows: list[dict]):
    fig, axes = subplots(1, len(CASES), figsize=(11, 4), sharey=True)
    width = 0.2
    for ax, case in zip(np.atleast_1d(axes), CASES, strict=True):
        for j, est in enumerate(ESTIMATORS):
            vals = [next(r["slip_over_clairvoyant"] for r in rows if r["case"] == case
                         and r["ground"] == g and r["estimator"] == est)
                    for g in DISTURBANCES]
            x = np.arange(len(DISTURBANCES)) + (j - 1.5) * width
            ax.bar(x, vals, width, label=est)
        ax.axhline(GOAL_SLIP, color="k", lw=0.8, ls="--", label="goal (estimators)")
        ax.axhline(1.0, color="0.5", lw=0.6)
        ax.set_xticks(np.arange(len(DISTURBANCES)), list(DISTURBANCES))
        ax.set_title(case.replace("estimation_", ""))
        ax.set_ylim(0.9, None)
        ax.grid(True, axis="y", alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel("slip energy / clairvoyant optimum's")
    np.atleast_1d(axes)[0].legend(fontsize=8, ncol=2)
    fig.suptitle("MPC on hidden ground: the slip over the optimum that knew the ground",
                 fontsize=11)
    return fig


def _estimated(steps: list[dict]) -> str:
    """The (first) estimated parameter's name in a run's estimate records."""
    return next(k[4:] for k in steps[0] if k.startswith("est_") and not k.endswith("_sd"))


def _draw_estimates(case: str, pieces: dict):
    """mu0's estimate along the path, the EKF and the MHE, on each hidden ground."""
    fig, axes = subplots(1, len(DISTURBANCES), figsize=(12, 3.8), sharey=True)
    for ax, ground in zip(np.atleast_1d(axes), DISTURBANCES, strict=True):
        truth_drawn = False
        for est, color in (("ekf", "tab:blue"), ("mhe", "tab:orange")):
            piece = pieces[(case, ground, est)]
            if not piece.get("estimates"):
                continue
            steps = piece["estimates"]
            s = np.array([r["s"] for r in steps])
            n = _estimated(steps)
            e = np.array([r[f"est_{n}"] for r in steps])
            sd = np.array([r[f"est_{n}_sd"] for r in steps])
            ax.fill_between(s, e - 2 * sd, e + 2 * sd, color=color, alpha=0.12, lw=0)
            ax.plot(s, e, color=color, lw=1.2, label=f"{est.upper()} estimate")
            if not truth_drawn:
                ax.step(s, [r[f"true_{n}"] for r in steps], where="post", color="k",
                        lw=1.0, ls="--", label="the plant's value")
                truth_drawn = True
            ax.set_ylabel(n)
        ax.set_title(f"{ground}: {DISTURBANCES[ground].description}", fontsize=9)
        ax.set_xlabel("arc length s (m)")
        ax.grid(True, alpha=0.3)
    np.atleast_1d(axes)[0].legend(fontsize=7)
    fig.suptitle(f"{case}: the estimate of the friction (+/- 2 sd shaded)", fontsize=11)
    return fig


def write_section(out, pieces: dict, clairvoyant: dict, observability: list[dict]) -> dict:
    """The section's table and figures into ``out/estimation``; what its report needs.

    ``pieces``: (case, ground, estimator) -> :func:`run_piece`'s row; ``clairvoyant``:
    (case, ground) -> :func:`clairvoyant_piece`'s.
    """
    from .output import save_figure

    folder = out / "estimation"
    folder.mkdir(parents=True, exist_ok=True)
    rows = []
    for (case, ground, est), piece in pieces.items():
        ref = clairvoyant[(case, ground)]["slip_J"]
        rows.append({**{k: piece.get(k) for k in ROW_COLUMNS},
                     "slip_over_clairvoyant": piece["slip_J"] / ref
                     if piece.get("slip_J") is not None and ref > 0 else math.nan})
    write_rows(folder / "estimation.csv", rows, ROW_COLUMNS, missing="")
    write_rows(folder / "clairvoyant.csv", list(clairvoyant.values()),
               ("case", "ground", "slip_J", "status", "success"))
    write_rows(folder / "observability.csv", observability,
               ("operating_point", "estimated", "parameter", "observable",
                "sd_share_after_s", "prior_share", "after_s"))
    save_figure(_draw_slip(rows), folder / "slip.png")
    for case in CASES:
        save_figure(_draw_estimates(case, pieces), folder / f"estimates_{case}.png")
    return {"rows": rows, "clairvoyant": clairvoyant, "observability": observability,
            "pieces": pieces}


def estimation_report(data: dict) -> str:
    """The section's block of the report (Markdown), claim by claim."""
    rows, obs = data["rows"], data["observability"]
    L = ["", "## Steering on unknown ground (`results/estimation/`)", "",
         "The full-size articulated vehicle under MPC (rti mode, 40 intervals, 0.1 s) on "
         "the lane change and the 90-degree turn, the plan model the preset (mu0 = 0.7), "
         "with measurement noise on the path errors and the sprockets (the case files "
         "`scenarios/cases/estimation_*.toml`). Hidden from the controller: "
         + "; ".join(f"**{g}**, {d.description}" for g, d in DISTURBANCES.items())
         + ". The estimators estimate the state and mu0 (`studies/unknown_ground.py`); "
         "`none` starts each window from the measurement, `observer` from the fixed-gain "
         "blend with the last plan's prediction; both plan on mu0 = 0.7. The reference is "
         "the clairvoyant optimum: the plant's vehicle on the plant's ground, known in "
         "advance.", "",
         md_row(["case", "ground", *(f"{e}: slip / clairvoyant" for e in ESTIMATORS),
                 "peak abs(e_y) (m), worst", "inside the corridor"]),
         "|---|---|" + "---|" * (len(ESTIMATORS) + 2)]
    for case in CASES:
        for ground in DISTURBANCES:
            rs = {r["estimator"]: r for r in rows if r["case"] == case
                  and r["ground"] == ground}
            L.append(md_row([case.replace("estimation_", ""), ground,
                             *(f"{rs[e]['slip_over_clairvoyant']:.3f}" for e in ESTIMATORS),
                             f"{max(rs[e]['max_abs_e_y_m'] for e in ESTIMATORS):.4f}",
                             "all" if all(rs[e]["in_corridor"] for e in ESTIMATORS) else
                             ", ".join(e for e in ESTIMATORS if not rs[e]["in_corridor"])
                             + " outside"]))
    L += ["", "![slip](estimation/slip.png)", ""]
    L += ["### Claims", "", md_row(["claim", "measured", "holds"]), "|---|---|---|"]
    for c in estimation_claims(data):
        L.append(md_row([c["claim"], c["measured"], "yes" if c["holds"] else "no"]))
    L += ["", *(f"![estimates {c}](estimation/estimates_{c}.png)" for c in CASES), "",
          _snow_note(data), "",
          "### Which parameters the sensors tell apart (`observability.csv`)", "",
          "From the linearisation about straight running and steady turns (the joint held "
          "at the angle given), the parameters appended to the state as constants: "
          "`rank` is the rank test of the sampled system over 2.5 s (5 m at 2 m/s), "
          "`sd` the parameter's standard deviation after those 2.5 s of measurements "
          "from a prior of 30 % of its value, as a share of its value "
          "(`closedloop/observability.py`).", "",
          md_row(["estimated", "parameter", *(lab for lab, _ in OPERATING_POINTS)]),
          "|---|---|" + "---|" * len(OPERATING_POINTS)]
    for params in OBSERVABILITY_SETS:
        for n in params:
            cells = []
            for lab, _ in OPERATING_POINTS:
                r = next(x for x in obs if x["operating_point"] == lab and x["parameter"] == n
                         and x["estimated"] == " + ".join(params))
                cells.append(f"{'rank' if r['observable'] else 'no rank'}, sd "
                             f"{r['sd_share_after_s']:.3f}")
            L.append(md_row([" + ".join(params), n, *cells]))
    L += ["", "Driving straight, mu0 is rank-observable but its standard deviation stays "
          "near the prior: the sprockets' pull at a steady speed is the motion resistance, "
          "whatever the friction; with the slip constant K estimated too, straight running "
          "tells only a combination of the two. A turn's lateral sliding informs mu0; "
          "with the masses estimated too it informs mu0 much less, since the tracks' "
          "friction scales with mu0 times the load.", ""]
    return "\n".join(L) + "\n"


def _final_estimates(data: dict, ground: str) -> str:
    """The EKF's estimate at the end of each case's run on ``ground`` (+- its sd)."""
    finals = []
    for case in CASES:
        steps = data["pieces"].get((case, ground, "ekf"), {}).get("estimates") or []
        if steps:
            n = _estimated(steps)
            finals.append(f"{case.replace('estimation_', '')} {steps[-1][f'est_{n}']:.3f} "
                          f"+- {steps[-1][f'est_{n}_sd']:.3f}")
    return ", ".join(finals)


def _snow_note(data: dict) -> str:
    """What the estimate settles at where the ground differs in more than mu0."""
    return ("On the snow the EKF's mu0 settles at " + _final_estimates(data, "snow")
            + " (the end of the run), not at the snow's 0.4: the snow also lowers the slip "
            "constant K and raises the motion resistance f_r, which the estimator does not "
            "estimate, and mu0 takes up their effect on the pull at a given slip, with a "
            "confidence the model's mismatch does not deserve. With the payload it reads "
            + _final_estimates(data, "payload") + " on ground of 0.7: the tracks' pull "
            "scales with mu0 times the load, and the heavier vehicle's larger pull is taken "
            "for more friction. In both the MPC plans on that effective friction and still "
            "slips less than on the plan's 0.7.")


def estimation_claims(data: dict) -> list[dict]:
    """Issue 36's goals as claims, from the section's rows."""
    rows = data["rows"]
    out = []
    for est in ("ekf", "mhe"):
        mine = [r for r in rows if r["estimator"] == est]
        worst = max(mine, key=lambda r: r["slip_over_clairvoyant"])
        none = {(r["case"], r["ground"]): r["slip_over_clairvoyant"] for r in rows
                if r["estimator"] == "none"}
        better = sum(r["slip_over_clairvoyant"] <= none[(r["case"], r["ground"])]
                     for r in mine)
        out.append({
            "claim": f"With the {est.upper()}, every disturbed run's slip within "
                     f"{(GOAL_SLIP - 1) * 100:.0f} % of the clairvoyant optimum's",
            "measured": f"worst {worst['slip_over_clairvoyant']:.3f} ({worst['case']}, "
                        f"{worst['ground']}); at or below `none`'s in {better} of "
                        f"{len(mine)} runs",
            "holds": all(r["slip_over_clairvoyant"] <= GOAL_SLIP for r in mine)})
    inside = [r for r in rows if r["estimator"] in ("ekf", "mhe")]
    out.append({
        "claim": "With estimation, inside the corridor (one run per case and ground here; "
                 "the 200-sample goal is not measured by this section)",
        "measured": f"{sum(r['in_corridor'] for r in inside)} of {len(inside)} runs",
        "holds": all(r["in_corridor"] for r in inside)})
    for est in ("ekf", "mhe"):
        mine = [r for r in rows if r["estimator"] == est and r["ground"] in ("ice", "snow")]
        dist = [r["settled_m_first_change"] for r in mine]
        out.append({
            "claim": f"The {est.upper()}'s mu0 within 10 % within {GOAL_SETTLE_M:g} m of "
                     "entering the ice or the snow",
            "measured": ", ".join(
                f"{r['case'].replace('estimation_', '')} {r['ground']}: "
                + ("never" if d is None else f"{d:.1f} m") for r, d in zip(mine, dist,
                                                                            strict=True)),
            "holds": all(d is not None and d <= GOAL_SETTLE_M for d in dist)})
    return out
