"""The closed-loop section of ``reproduce`` (``results/closedloop/``).

1. MPC against the LQR around the optimal profile, pure pursuit and the open-loop
   profile, on the full-size lane change and 90-degree turn with a low-friction patch,
   a 15 % heavier vehicle and measurement noise (``scenarios/cases/closedloop_*.toml``),
   each with its Monte Carlo (the study machinery): the runs and
   tables of ``atvsteer track`` (:func:`.track_run.run_track`,
   :func:`.track_run.write_track_tables`).
2. The robust profile of the lane change (:func:`closedloop.robust.robust_profile`): its
   back-off tuned on :data:`TUNING` samples of ``track_lane_change.toml``'s uncertainty,
   checked on :data:`CHECK` fresh ones (another seed), and the trade curve of the
   planned slip against the in-corridor share (:func:`closedloop.robust.trade_curve`).

Only deterministic files are written (no wall times): the MPC's step times are
measured by ``benchmarks/bench_mpc.py`` and printed by ``atvsteer mpc``.
"""

from __future__ import annotations

import dataclasses

from . import paper

__all__ = ["CASES", "TUNING", "CHECK", "TRADE_SHARES", "case_plan", "case_part",
           "robust_plan", "robust_check", "robust_trade", "robust_part", "closedloop_report",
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
    for pt in mc.points(_nominal(job.scenario), job.scenario.vehicle.units):
        scen = apply_point(job.data, pt)
        for k in ("track", "robustness", "mpc", "disturbance", "estimator"):
            scen.pop(k, None)
        out.append(problem_from_scenario(parse_scenario(scen, str(job.scenario.source)),
                                         check=False)[0])
    return out


def case_plan(name: str):
    """A closed-loop case's plan and its Monte Carlo tasks: (job, TrackResult, tasks)."""
    from .track_run import load_track, plan_samples

    job = load_track(paper.CASES / f"{name}.toml")
    res, tasks = plan_samples(job)
    return job, res, tasks


def case_part(out, name: str, job, res, rows: list[dict]) -> str:
    """A closed-loop case's tables into ``out / "closedloop" / name``; its report part.

    ``job``, ``res``: :func:`case_plan`'s; ``rows``: its Monte Carlo samples' rows
    (:func:`.track_run.run_samples`).
    """
    from .track_run import track_run_of, write_track_tables

    run = track_run_of(job, res, rows)
    folder = out / "closedloop" / name
    folder.mkdir(parents=True, exist_ok=True)
    if run.success:
        write_track_tables(folder, run, f"{name}: mu0 0.45 patch, mass +15 %, noise")
    return _case_report(name, run)


def _robust_setting():
    """The robust profile's case: (job, nominal problem, tuning samples, check samples)."""
    from .track_run import load_track

    job = load_track(paper.CASES / f"{paper.TRACK_CASE}.toml")
    assert job.robustness is not None, f"{paper.TRACK_CASE}: [robustness] needed"
    seed = job.robustness.seed
    nominal = dataclasses.replace(job.plan, tolerance=job.truth.tolerance)
    return (job, nominal, sample_problems(job, TUNING, seed + 100),
            sample_problems(job, CHECK, seed + 101))


def robust_plan():
    """The robust profile tuned on :data:`TUNING` samples.

    Its check on fresh samples is a job of its own (:func:`robust_check`).
    """
    from atvsteer.closedloop.robust import RobustOptions, robust_profile

    job, nominal, tuning, _ = _robust_setting()
    return robust_profile(nominal, tuning, [], job.transcription, job.options,
                          RobustOptions(), weights=job.weights)


def robust_check(rob) -> float:
    """The share of the :data:`CHECK` fresh samples the robust profile's LQR keeps inside."""
    from atvsteer.closedloop.robust import lqr_share
    from atvsteer.dynamics.model import build_model

    if rob.reference is None:
        return float("nan")
    _, nominal, _, check = _robust_setting()
    inside, _, _ = lqr_share(rob.reference, check, build_model(nominal.vehicle))
    return float(inside.mean())


def robust_trade(rob, share: float) -> dict:
    """One point of the trade curve: the plan at ``share`` times the robust back-off."""
    from atvsteer.closedloop.robust import trade_curve

    job, nominal, _, check = _robust_setting()
    return trade_curve(nominal, check, [share * rob.backoff_m], job.transcription,
                       job.options, weights=job.weights)[0]


def robust_part(out, rob, check_share: float, trade: list[dict]) -> str:
    """The robust profile's files into ``out / "closedloop" / "robust"``; its report part.

    ``rob``: :func:`robust_plan`'s; ``check_share``: :func:`robust_check`'s; ``trade``:
    :func:`robust_trade`'s rows (:data:`TRADE_SHARES`).
    """
    from atvsteer.closedloop.robust import RobustOptions
    from atvsteer.closedloop.tracking_plots import plot_robust_trade

    from .output import save_figure
    from .track_run import write_csv

    robust = RobustOptions()
    rob = dataclasses.replace(rob, check_in_corridor=check_share, check_samples=CHECK,
                              success=bool(check_share >= robust.probability))
    rows = []
    if rob.reference is not None:
        nominal = _robust_setting()[1]
        rows = [*trade, {"backoff_m": rob.backoff_m, "margin": rob.backoff_m /
                         nominal.tolerance, "objective": rob.history[-1]["slip_J"],
                         "in_corridor": rob.check_in_corridor,
                         "p95_max_abs_e_y_m": float("nan"), "robust": True}]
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
         "noise (sd 5 mm on e_y, 2 mrad on e_psi). The MPC steers by the layout's spatial "
         "optimal control problem over the next two vehicle lengths (40 intervals) every "
         "0.1 s, in its real-time mode (`[mpc] mode = \"rti\"`: one exact-Hessian SQP "
         "step per sample on the QP condensed to the controls, `closedloop/rti.py`), from its "
         "previous plan shifted, with a soft corridor at 90 % of the half-width "
         "(`closedloop/mpc.py`). The slip ratio is against the nominal optimum's re-simulated "
         "slip on the plan model.", ""]
    return "\n".join(L) + "\n" + "".join(parts)


def _case_report(name: str, run) -> str:
    """One closed-loop case's tables (:func:`closedloop_report`)."""
    from atvsteer.closedloop.tracking_plots import LABELS
    from atvsteer.ocp.solver import run_metrics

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
    L = ["### Robust optimal profile (`closedloop.robust`)", ""]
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
