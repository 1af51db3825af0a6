"""``atvsteer steady SCENARIO --out DIR``: a steady-turning sweep."""

from __future__ import annotations

from .loader import load_scenario
from .output import save_figure, staged_output, write_json
from .steady_run import run_steady, sweep_values, write_steady_csv

__all__ = ["cmd_steady"]


def cmd_steady(args) -> int:
    """Solve the sweep of the scenario; write steady.csv, steady.json and steady.png."""
    s = load_scenario(args.scenario)
    sweep_values(s)  # validate before any work
    rows, kind = run_steady(s)
    from .steady_run import plot_slope_turns, plot_steady

    sloped = not s.vehicle.ground.is_level
    with staged_output(args.out) as out:
        write_steady_csv(rows, out / "steady.csv")
        write_json(out / "steady.json", {"scenario": s.resolved(), "swept": kind,
                                         "rows": rows})
        fig = (plot_slope_turns(rows, kind, s.vehicle.layout,
                                f"{s.name}: turns on a slope (no steady turn)")
               if sloped else plot_steady({s.name: rows}, f"{s.name}: steady turning"))
        save_figure(fig, out / "steady.png")
    names = (("ok", "lift_off", "slides", "no_turn", "off_map", "failed") if sloped else
             ("ok", "unstable", "spin", "hitch_limit", "no_solution", "immobile"))
    counts = {st: sum(r["status"] == st for r in rows) for st in names}
    said = ", ".join(f"{n} {st}" for st, n in counts.items() if n)
    print(f"{s.name}: {len(rows)} swept inputs ({said}); wrote {args.out}")
    return 0
