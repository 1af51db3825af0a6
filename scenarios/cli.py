"""The ``atvsteer`` command line.

Exit status: 0 on success, 1 when a solver or integrator fails (its diagnostics are
still written), 2 on bad input (one line on stderr, nothing written).
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings

__all__ = ["main"]


def cmd_simulate(args) -> int:
    """``atvsteer simulate SCENARIO --out DIR``."""
    from atvsteer.dynamics.plots import plot_articulation, plot_forces, plot_paths, plot_slip_power
    from atvsteer.dynamics.simulate import JointStopWarning, WheelLiftWarning, summary

    from .console import progress_bar, sim_columns
    from .loader import load_scenario, require_steering
    from .output import save_figure, staged_output, write_json
    from .run import run_simulation

    s = load_scenario(args.scenario)
    require_steering(s)
    table = "timeseries.parquet" if args.format == "parquet" else "timeseries.csv"
    if args.format == "parquet":
        from atvsteer.dynamics.io import PARQUET_EXTRA, parquet_available

        from .errors import ScenarioError

        if not parquet_available():
            raise ScenarioError(f"--format parquet: needs pyarrow, which is not installed "
                                f"({PARQUET_EXTRA})")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", WheelLiftWarning)
        warnings.simplefilter("always", JointStopWarning)
        with progress_bar(total=s.doc.duration, desc=s.name, unit="s", delay=2.0, leave=False,
                  bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} s simulated") as bar:
            res, _ = run_simulation(s, progress=lambda t: bar.update(t - bar.n))
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    with staged_output(args.out) as out:
        res.save(out / table, sim_columns(res.names))
        summ = summary(res)
        summ["scenario"] = s.resolved()
        summ["scenario_file"] = str(s.source)
        summ["wall_time_s"] = res.stats["wall_time_s"]
        write_json(out / "summary.json", summ)
        save_figure(plot_paths(res, f"{s.name}: paths"), out / "paths.png")
        save_figure(plot_forces(res, f"{s.name}: sprocket forces"), out / "forces.png")
        save_figure(plot_articulation(res, f"{s.name}: articulation"), out / "articulation.png")
        save_figure(plot_slip_power(res, f"{s.name}: slip power"), out / "slip_power.png")
        if not s.vehicle.ground.is_level:  # a slope: its load transfer and slide margin
            from atvsteer.dynamics.plots import plot_stability

            save_figure(plot_stability(res, f"{s.name}: stability on the slope"),
                        out / "stability.png")
        if args.animate:
            from .console import stage_printer, write_animation

            write_animation(out, {s.vehicle.layout: res}, {s.vehicle.layout: s.vehicle},
                            title=s.name, say=stage_printer(s.name))
    if not res.success:
        stopped = ("jackknife" in res.stats["message"] or "lift_off" in res.stats
                   or "off_map" in res.stats)
        what = "run stopped" if stopped else "integration failed"
        print(f"error: {what}: {res.stats['message']}; wrote {args.out}", file=sys.stderr)
        return 1
    if "immobile" in res.stats:
        print(f"{s.name}: immobile: {res.stats['immobile']}; wrote {args.out}")
        return 0
    if "slides" in res.stats:
        print(f"{s.name}: {res.stats['slides']}; wrote {args.out}")
        return 0
    print(f"{s.name}: {res.stats['simulated_s']:g} s simulated in "
          f"{res.stats['wall_time_s']:.3f} s wall; wrote {args.out}")
    return 0


def _commands():
    """The sub-commands (imported here: they pull in the solver and plotting layers)."""
    from .cli_compare import cmd_compare
    from .cli_design import cmd_design
    from .cli_linearize import cmd_linearize
    from .cli_mpc import cmd_mpc
    from .cli_optimize import cmd_optimize
    from .cli_replay import cmd_replay
    from .cli_steady import cmd_steady
    from .cli_study import cmd_study
    from .cli_track import cmd_track
    from .reproduce import cmd_reproduce

    return {"simulate": cmd_simulate, "steady": cmd_steady, "optimize": cmd_optimize,
            "compare": cmd_compare, "study": cmd_study,
            "linearize": cmd_linearize, "track": cmd_track, "mpc": cmd_mpc,
            "replay": cmd_replay, "design": cmd_design,
            "reproduce": cmd_reproduce}


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        print(f"error: {message}", file=sys.stderr)
        raise SystemExit(2)


def _workers(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if not 1 <= n <= 64:
        raise argparse.ArgumentTypeError(f"{text!r}: must be an integer from 1 to 64")
    return n


#: An example command line of each sub-command, shown by its ``--help`` (the scenario
#: files are the repository's, ``scenarios/cases/``).
EXAMPLES = {
    "simulate": "atvsteer simulate scenarios/cases/fig11_articulated.toml --out out/fig11 "
                "--animate",
    "steady": "atvsteer steady scenarios/cases/fig10_articulated.toml --out out/fig10",
    "optimize": "atvsteer optimize scenarios/cases/ocp_lane_change_slip.toml --out out/lane "
                "--animate",
    "compare": "atvsteer compare scenarios/cases/compare_lane_change.toml --out out/compare",
    "linearize": "atvsteer linearize scenarios/cases/response_articulated.toml "
                 "--out out/response",
    "study": "atvsteer study scenarios/cases/study_split_bias.toml --out out/study "
             "--workers 2",
    "track": "atvsteer track scenarios/cases/track_lane_change.toml --out out/track "
             "--workers 2",
    "mpc": "atvsteer mpc scenarios/cases/mpc_lane_change.toml --out out/mpc",
    "replay": "atvsteer replay out/compare/articulated --out out/replay",
    "design": "atvsteer design scenarios/cases/mission_duty.toml --out out/design",
    "reproduce": "atvsteer reproduce --out results",
}


def _sections() -> tuple[str, ...]:
    """The sections of ``reproduce --only`` (its module is imported on first use)."""
    from .reproduce import section_names

    return section_names()


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("atvsteer")
    except PackageNotFoundError:
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``atvsteer``."""
    p = _Parser(prog="atvsteer", description="Steering design of articulated, coupled and "
                "single tracked vehicles\n(the model of Watanabe & Kitano 1986, in CasADi).",
                epilog="Example: " + EXAMPLES["simulate"] + "\nEach command's --help shows "
                "an example; the model is stated in docs/model.md.",
                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"atvsteer {_version()}")
    sub = p.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")

    def add(name, helptext):
        sp = sub.add_parser(name, help=helptext, description=helptext[0].upper()
                            + helptext[1:] + ".", epilog=f"example:\n  {EXAMPLES[name]}",
                            formatter_class=argparse.RawDescriptionHelpFormatter)
        sp.add_argument("--quiet", action="store_true",
                        help="no progress lines on stderr (warnings and errors still)")
        return sp

    for name, helptext in (("simulate", "simulate a scenario"),
                           ("steady", "steady turning sweep of a scenario"),
                           ("optimize", "optimal steering on a path"),
                           ("compare", "every layout steered optimally on one path"),
                           ("linearize", "steering response: poles, gains, Bode, steps")):
        sp = add(name, helptext)
        sp.add_argument("scenario", help="scenario TOML file")
        sp.add_argument("--out", required=True, help="output directory")
        if name in ("simulate", "optimize", "compare"):
            sp.add_argument("--animate", action="store_true",
                            help="also write animation.gif: the units moving along the path")
        if name == "simulate":
            sp.add_argument("--format", choices=("csv", "parquet"), default="csv",
                            help="the time series as timeseries.csv (default) or "
                            "timeseries.parquet (columnar, every bit kept, many times "
                            "faster to write for long runs; needs the [parquet] extra)")
    st = add("study", "a design study: a grid, list or Latin hypercube")
    st.add_argument("scenario", help="study TOML file")
    st.add_argument("--out", required=True, help="output directory (resumable)")
    st.add_argument("--workers", type=_workers, default=1, metavar="N",
                    help="worker processes, 1 to 64 (default 1: this process)")
    st.add_argument("--dask", metavar="ADDRESS", default=None,
                    help="run on a Dask distributed scheduler (or 'local': a LocalCluster)")
    tk = add("track", "an optimal profile tracked by an LQR, open loop and pure pursuit; "
             "Monte Carlo robustness")
    tk.add_argument("scenario", help="scenario TOML file with [path], [ocp] and [track]")
    tk.add_argument("--out", required=True, help="output directory")
    tk.add_argument("--workers", type=_workers, default=1, metavar="N",
                    help="worker processes of the Monte Carlo, 1 to 64 (default 1)")
    tk.add_argument("--dask", metavar="ADDRESS", default=None,
                    help="run the Monte Carlo on a Dask scheduler (or 'local')")
    mp = add("mpc", "model-predictive steering in closed loop: a receding-horizon optimum "
             "every sample, on a disturbed plant")
    mp.add_argument("scenario", help="scenario TOML file with [path], [ocp] and [mpc]")
    mp.add_argument("--out", required=True, help="output directory")
    dz = add("design", "one vehicle design for every task of a mission, with each task's "
             "optimal steering")
    dz.add_argument("scenario", metavar="mission", help="mission TOML file")
    dz.add_argument("--out", required=True, help="output directory")
    dz.add_argument("--method", choices=("joint", "decomposition"), default="joint",
                    help="one NLP of every task and the design (default), or the design "
                    "outside and each task's steering inside, on --workers or --dask")
    dz.add_argument("--workers", type=_workers, default=1, metavar="N",
                    help="worker processes of the decomposition's task solves (default 1)")
    dz.add_argument("--dask", metavar="ADDRESS", default=None,
                    help="the decomposition's task solves on a Dask scheduler (or 'local')")
    rl = add("replay", "play an optimal solution's controls back on its vehicle")
    rl.add_argument("folder", help="a folder of 'atvsteer optimize', or of one layout of "
                    "'atvsteer compare'")
    rl.add_argument("--out", required=True, help="output directory")
    rp = add("reproduce", "reproduce the paper's figures and every example into results/")
    rp.add_argument("--out", default="results", help="output directory (default results)")
    rp.add_argument("--quick", action="store_true", help="the paper's figures, the steering "
                    "response and a short tracking Monte Carlo only (for tests)")
    rp.add_argument("--only", metavar="SECTION", default=None,
                    help="remake one section of an earlier reproduction in --out (its files "
                    "and its part of README.md): one of " + ", ".join(_sections()))
    rp.add_argument("--workers", type=_workers, default=None, metavar="N",
                    help="worker processes, 1 to 64 (default: one per core; 1 runs every "
                    "job in this process)")
    return p


def main(argv=None) -> int:
    """Entry point of ``atvsteer``; returns the exit status.

    0 success; 1 a run that failed (solver, integrator, jackknife; its diagnostics are
    written) or could not write its output; 2 bad input (one line naming the key or
    value, nothing written); 130 interrupted by Ctrl-C, 143 terminated by SIGTERM
    (nothing written, earlier output untouched). No traceback reaches the user: an
    unexpected error is reported in one line (set ``ATVSTEER_DEBUG=1`` to see the
    traceback).
    """
    from atvsteer.dynamics.interrupt import Terminated, interrupted, interruptible, terminated
    from atvsteer.studies.errors import StudyError

    from .errors import ScenarioError
    from .output import check_output_place, input_scope, note_input

    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:  # a bare ``atvsteer``: the usage and the commands
        parser.print_help()
        return 0
    from .console import QUIET

    QUIET["on"] = bool(getattr(args, "quiet", False))
    try:
        with interruptible(), input_scope():
            note_input(getattr(args, "scenario", None) or getattr(args, "folder", None))
            check_output_place(args.out)
            return _commands()[args.command](args)
    except ScenarioError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except StudyError as err:  # a store or a Dask cluster the run cannot use
        print(f"error: {err}", file=sys.stderr)
        return err.status
    except Terminated:
        print("error: terminated (SIGTERM); nothing written", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("error: interrupted (Ctrl-C); nothing written", file=sys.stderr)
        return 130
    except MemoryError:
        print("error: out of memory; make the run smaller (duration, sample_dt, intervals)",
              file=sys.stderr)
        return 1
    except OSError as err:
        print(f"error: {err.filename or ''}: {err.strerror or err}; nothing written",
              file=sys.stderr)
        return 1
    except Exception as err:  # the promise: no traceback, one line
        if interrupted():  # a Ctrl-C that surfaced as another error inside a C call
            if terminated():
                print("error: terminated (SIGTERM); nothing written", file=sys.stderr)
                return 143
            print("error: interrupted (Ctrl-C); nothing written", file=sys.stderr)
            return 130
        if os.environ.get("ATVSTEER_DEBUG"):
            raise
        msg = " ".join(str(err).split())[:300]
        print(f"error: internal error ({type(err).__name__}: {msg}); nothing written; "
              "please report it (ATVSTEER_DEBUG=1 shows the traceback)", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
