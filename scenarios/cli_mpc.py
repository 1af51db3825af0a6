"""``atvsteer mpc SCENARIO --out DIR``: model-predictive steering in closed loop.

Solves the scenario's optimal steering problem over the whole path (the nominal
optimum), then drives the truth (``[track.truth]``, under ``[disturbance]``) with the
receding-horizon controller of ``[mpc]`` (:mod:`closedloop.mpc`). Writes the files of
:func:`~atvsteer.scenarios.mpc_run.write_mpc`. Exit status 1 if the nominal solve failed
(its diagnostics are written) or the vehicle did not reach the end of the path.
"""

from __future__ import annotations

import sys

__all__ = ["cmd_mpc"]


def cmd_mpc(args) -> int:
    """Entry of ``atvsteer mpc``."""
    from .console import stage_printer
    from .mpc_run import load_mpc, run_mpc_job, write_mpc
    from .output import staged_output, write_failed_plan

    job = load_mpc(args.scenario)
    s = job.scenario
    res = run_mpc_job(job, progress=stage_printer(s.name))
    if res.mpc is None:
        return write_failed_plan(args.out, s.name, res.optimal, {"scenario": s.name},
                                 "no MPC run")
    with staged_output(args.out) as out:
        write_mpc(out, job, res)
    sm, met = res.mpc.summary, res.metrics
    where = "inside" if met["in_corridor"] else "OUTSIDE"
    print(f"{s.name}: MPC ({job.mpc.mode}) peak |e_y| = {met['max_abs_e_y_m']:.4f} m ({where} "
          f"+-{job.truth.tolerance:g} m), slip {met['slip']:.4g} J "
          f"({met['slip_over_nominal']:.3f} x the nominal optimum); {sm['steps']} steps, "
          f"p99 {sm['step_p99_s'] * 1e3:.1f} ms ({sm['step_p99_over_sample']:.2f} x the "
          f"sample time; feedback p99 {sm['feedback_p99_s'] * 1e3:.1f} ms), "
          f"{sm['fallbacks']} fallbacks")
    if "estimator" in sm:
        est = sm["estimator"]
        last = res.mpc.steps[-1]
        said = ", ".join(f"{n} = {last[f'est_{n}']:.4g} +- {last[f'est_{n}_sd']:.2g}"
                         for n in est["parameters"])
        print(f"{s.name}: the {est['kind'].upper()} estimated {said or 'the state'} at the "
              f"end; its update p99 {sm['estimator_p99_s'] * 1e3:.1f} ms at the measurement "
              f"(prepared before it: p99 {sm['estimator_prepare_p99_s'] * 1e3:.1f} ms), "
              f"{sm['estimator_fallbacks']} fallbacks")
    if not res.mpc.success:
        print(f"error: {s.name}: the vehicle did not reach the end of the path "
              f"({res.mpc.run.stats.get('message')}); written to {args.out}", file=sys.stderr)
        return 1
    print(f"wrote {args.out}")
    return 0
