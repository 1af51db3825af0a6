"""``atvsteer linearize SCENARIO --out DIR``: steering response about steady motions.

Writes ``response.csv`` (per operating point: steady motion, gains, stability, step
errors), ``poles.csv``, ``transfer_functions.txt``, ``summary.json`` and the figures
``pole_map.png``, ``bode_yaw_rate.png``, ``bode_lateral_acceleration.png``,
``step.png`` and ``gains.png`` (against speed; with more than two steady steering
inputs also ``gains_steer.png``, against them).
"""

from __future__ import annotations

from .linearize_run import linearize_spec, run_linearize, write_linearize
from .loader import load_scenario
from .output import staged_output, write_json

__all__ = ["cmd_linearize"]


def cmd_linearize(args) -> int:
    """Entry of ``atvsteer linearize``."""
    from .console import progress_bar

    s = load_scenario(args.scenario)
    _, speeds, steers = linearize_spec(s)  # validate before any work
    with progress_bar(total=len(speeds) * len(steers), desc=f"linearize {s.name}", unit="pt",
              delay=2.0, leave=False) as bar:
        sweep = run_linearize(s, progress=bar.update)
    rows = sweep.rows()
    with staged_output(args.out) as out:
        write_linearize(out, sweep, s.name)
        write_json(out / "summary.json", {"scenario": s.resolved(),
                                          "scenario_file": str(s.source),
                                          "steering_input": sweep.steering, "rows": rows})
    bad = [r for r in rows if r["status"] == "no_solution"]
    unstable = [r for r in rows if r["status"] == "unstable"]
    print(f"{s.name}: {len(rows)} operating points linearised ({len(unstable)} unstable, "
          f"{len(bad)} without a steady motion); wrote {args.out}")
    return 0
