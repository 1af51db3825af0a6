"""The closed-loop section of ``reproduce`` (``results/closedloop/``).

1. MPC against the LQR around the optimal profile, pure pursuit and the open-loop
   profile, on the full-size lane change and 90-degree turn with a low-friction patch,
   a 15 % heavier vehicle and measurement noise (``scenarios/cases/closedloop_*.toml``),
   each with its Monte Carlo (the study machinery): the runs and
   tables of ``atvsteer track`` (:func:`.track_run.run_track`,
   :func:`.track_run.write_track_tables`).
2. The robust profile of the lane change (:func:`ocp.robust.robust_profile`): its
   back-off tuned on :data:`TUNING` samples of ``track_lane_change.toml``'s uncertainty,
   checked on :data:`CHECK` fresh ones (another seed), and the trade curve of the
   planned slip against the in-corridor share (:func:`ocp.robust.trade_curve`).

Only deterministic files are written (no wall times): the MPC's step times are
measured by ``benchmarks/bench_mpc.py`` and printed by ``atvsteer mpc``.
"""

from __future__ import annotations

import dataclasses

from . import paper

__all__ = ["CASES", "TUNING", "CHECK", "case_part", "robust_part", "closedloop_report",
           "sample_problems"]

#: The closed-loop cases (scenario files).
CASES = ("closedloop_lane_change", "closedloop_turn90")
#: Samples the robust back-off is tuned on, and fresh samples it is checked on.
TUNING, CHECK = 60, 100
#: Planning back-offs of the trade curve, in shares of the robust one.
TRADE_SHARES = (0.0, 0.5, 2.0, 4.0)


#: Strategies whose runs here amplify round-off: the open-loop profile on the disturbed
#: plant (no feedback: a path error, once made, grows), so that two machines' last bits
#: give numbers that differ in the second digit (0.1416 against 0.1547 m seen). They are
#: reported to the digits that hold (:data:`ROUGH_NOTE`); their CSV files keep all.
ROUGH = ("open_loop",)
ROUGH_NOTE = ("\\* The open loop on the disturbed plant has no feedback, so its path "
              "amplifies round-off: its numbers differ between machines from the second "
              "digit on, and are given to one or two significant digits (its violation "
              "rate to the nearest 10 %); `track.csv` and `robustness_summary.csv` hold "
              "this machine's values in full.")


def sample_problems(job, samples: int, seed: int) -> list:
    """Truth problems drawn from the job's ``[robustness.vary]`` with ``seed``."""
    from atvsteer.studies.design import apply_point
    from atvsteer.studies.montecarlo import MonteCarlo

    from .loader import parse_scenario
    from .ocp_run import problem_from_scenario
    from .track_run import _nominal

    mc = MonteCarlo(dict(job.robustness.vary), samples, seed)
    out = []
    for pt in mc.points(_nominal(job.scenario)):
        scen = apply_point(job.data, pt)
        for k in ("track", "robustness", "mpc", "disturbance"):
            scen.pop(k, None)
        out.append(problem_from_scenario(parse_scenario(scen, str(job.scenario.source)),
                                         check=False)[0])
    return out


def case_part(out, name: str) -> str:
    """Run one closed-loop case into ``out / "closedloop" / name``; its part of the report."""
    from atvsteer.studies.robustness import STORE_NAME

    from .track_run import load_track, run_track, write_track_tables

    job = load_track(paper.CASES / f"{name}.toml")
    folder = out / "closedloop" / name
    folder.mkdir(parents=True, exist_ok=True)
    run = run_track(job, folder, workers=1)
    if (folder / STORE_NAME).exists():
        (folder / STORE_NAME).unlink()  # a working file of the run, not a result
    if run.success:
        write_track_tables(folder, run, f"{name}: mu0 0.45 patch, mass +15 %, noise")
    return _case_report(name, run)


def robust_part(out) -> str:
    """The robust profile and its trade curve into ``out / "closedloop" / "robust"``."""
    from atvsteer.ocp.robust import RobustOptions, robust_profile, trade_curve
    from atvsteer.ocp.tracking_plots import plot_robust_trade

    from .output import save_figure
    from .track_run import load_track, write_csv

    job = load_track(paper.CASES / f"{paper.TRACK_CASE}.toml")
    assert job.robustness is not None, f"{paper.TRACK_CASE}: [robustness] needed"
    seed = job.robustness.seed
    tuning = sample_problems(job, TUNING, seed + 100)
    check = sample_problems(job, CHECK, seed + 101)
    nominal = dataclasses.replace(job.plan, tolerance=job.truth.tolerance)
    robust = RobustOptions()
    rob = robust_profile(nominal, tuning, check, job.transcription, job.options, robust,
                         weights=job.weights)
    rows = []
    if rob.reference is not None:
        b = rob.backoff_m
        rows = trade_curve(nominal, check, [f * b for f in TRADE_SHARES], job.transcription,
                           job.options, weights=job.weights)
        rows.append({"backoff_m": b, "margin": b / nominal.tolerance,
                     "objective": rob.history[-1]["slip_J"],  # the robust plan's optimum
                     "in_corridor": rob.check_in_corridor, "p95_max_abs_e_y_m": float("nan"),
                     "robust": True})
        rows.sort(key=lambda r: r["backoff_m"])
        folder = out / "closedloop" / "robust"
        folder.mkdir(parents=True, exist_ok=True)
        write_csv(folder / "trade.csv", [{k: r.get(k, False) for k in
                                          ("backoff_m", "margin", "objective", "in_corridor",
                                           "p95_max_abs_e_y_m", "robust")} for r in rows])
        write_csv(folder / "history.csv", rob.history)
        title = (f"{paper.TRACK_CASE}: the price of robustness\n(the LQR on {CHECK} fresh "
                 "samples)")
        save_figure(plot_robust_trade(rows, robust.probability, title), folder / "trade.png")
    return _robust_report(rob, rows)


def closedloop_report(parts: list[str]) -> str:
    """The section of ``results/README.md``: its introduction and each part's text.

    ``parts``: what :func:`case_part` and :func:`robust_part` returned, in order.
    """
    if not parts:
        return ""
    L = ["", "## Closed-loop steering: MPC, LQR, pure pursuit (`atvsteer track` with "
         "`[mpc]`)", "",
         "Each case plans the minimal-slip optimum on the preset (mu0 = 0.7) and drives a "
         "plant that is 15 % heavier, crosses a patch of mu0 = 0.45 and is measured with "
         "noise (sd 5 mm on e_y, 2 mrad on e_psi). The MPC solves the layout's spatial "
         "optimal control problem over the next two vehicle lengths (40 intervals) every "
         "0.1 s, warm-started from its previous plan shifted, with a soft corridor at 90 % "
         "of the half-width (`ocp/mpc.py`). The slip ratio is against the nominal optimum's "
         "re-simulated slip on the plan model.", ""]
    return "\n".join(L) + "\n" + "".join(parts)


def _case_report(name: str, run) -> str:
    """One closed-loop case's tables (:func:`closedloop_report`)."""
    from atvsteer.ocp.solver import run_metrics
    from atvsteer.ocp.tracking_plots import LABELS

    from .report import errored_samples

    if not run.success:
        return (f"`{name}`: the planning solve failed "
                f"({run.result.optimal.summary['status']}).\n\n")
    res, plan = run.result, run.job.plan
    s_nom = run_metrics(res.optimal.resim, plan, plan.vehicle.total_weight)["slip"]
    L = [f"**`{name}.toml`** (nominal optimum slip {s_nom:.0f} J):", "",
         "| strategy | peak abs e_y (m) | in the corridor | slip energy (J) | slip / "
         "nominal | peak sprocket force (N) |", "|---|---|---|---|---|---|"]
    for n, (_, m) in res.runs.items():
        if n in ROUGH:  # its path amplifies round-off: the digits that hold
            L.append(f"| {LABELS[n]} * | {m['max_abs_e_y_m']:.1g} | "
                     f"{'yes' if m['in_corridor'] else 'no'} | {m['slip']:.2g} | "
                     f"{m['slip'] / s_nom:.2g} | {m['peak_sprocket_force_N']:.2g} |")
            continue
        L.append(f"| {LABELS[n]} | {m['max_abs_e_y_m']:.4f} | "
                 f"{'yes' if m['in_corridor'] else 'no'} | {m['slip']:.0f} | "
                 f"{m['slip'] / s_nom:.3f} | {m['peak_sprocket_force_N']:.0f} |")
    L += ["", f"![{name}](closedloop/{name}/offsets.png)", "",
          f"Monte Carlo over {len(run.rows)} samples on top of the disturbance:", "",
          "| strategy | corridor violation rate | 95th pct. peak abs e_y (m) | mean slip "
          "(J) |", "|---|---|---|---|"]
    for r in run.summary:
        if r["strategy"] in ROUGH:
            L.append(f"| {LABELS[r['strategy']]} * | {round(r['violation_rate'], 1):.0%} | "
                     f"{r['p95_max_abs_e_y_m']:.1g} | {r['mean_slip_J']:.2g} |")
            continue
        L.append(f"| {LABELS[r['strategy']]} | {r['violation_rate']:.1%} | "
                 f"{r['p95_max_abs_e_y_m']:.4f} | {r['mean_slip_J']:.0f} |")
    L += ["", ROUGH_NOTE]
    L += errored_samples(run.rows)
    L.append("")
    return "\n".join(L) + "\n"


def _robust_report(rob, trade: list[dict]) -> str:
    """The robust profile's paragraph and table (:func:`closedloop_report`)."""
    L = ["### Robust optimal profile (`ocp.robust`)", ""]
    if rob.reference is None:
        return "\n".join(L + ["The robust plan failed.", ""]) + "\n"
    L += [f"The lane change of `{paper.TRACK_CASE}.toml` is planned in the corridor narrowed "
          f"by a back-off tuned on {TUNING} samples of its uncertainty (the split-conformal "
          "95 % quantile of the LQR runs' excess over the corridor the profile was planned "
          "in, replanned until the back-off covers its own profile's quantile): back-off "
          f"{rob.backoff_m * 100:.2f} cm after {len(rob.history)} plans. "
          f"On {rob.check_samples} fresh samples (another seed) the LQR keeps "
          f"{rob.check_in_corridor:.0%} inside the corridor "
          f"({'meets' if rob.success else 'misses'} the stated 95 %).", "",
          "| back-off (cm) | planned slip (J) | fresh samples inside |", "|---|---|---|"]
    for r in trade:
        tag = " (robust)" if r.get("robust") else ""
        L.append(f"| {r['backoff_m'] * 100:.2f}{tag} | {r['objective']:.0f} | "
                 f"{r['in_corridor']:.0%} |")
    L += ["", "![trade curve](closedloop/robust/trade.png)", ""]
    return "\n".join(L) + "\n"
