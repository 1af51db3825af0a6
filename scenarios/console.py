"""Console and output helpers shared by the commands (no command imports another).

The column orders of the time-series files, the progress printer of a command, and the
``--animate`` writer.
"""

from __future__ import annotations

import os
import sys

__all__ = ["SIM_COLUMNS", "SIM_COLUMNS_TWO", "sim_columns", "stage_printer", "quiet",
           "write_animation", "progress_bar"]

SIM_COLUMNS = ("x_front", "y_front", "yaw_front", "vx_front", "vy_front", "yaw_rate_front",
               "vt_front_left", "vt_front_right", "F_front_left", "F_front_right",
               "slip_power", "sprocket_power", "min_load")
SIM_COLUMNS_TWO = ("x_rear", "y_rear", "yaw_rear", "zeta", "zeta_rate", "vt_rear_left",
                   "vt_rear_right", "F_rear_left", "F_rear_right", "joint_torque")


def sim_columns(names) -> list[str]:
    """Columns of ``timeseries.csv``: the required ones first, then every other output."""
    first = list(SIM_COLUMNS) + [c for c in SIM_COLUMNS_TWO if c in names]
    states = {"X", "Y", "theta", "vx", "vy", "r"}
    return first + [n for n in names if n not in first and n not in states]


#: Set by a command's ``--quiet`` (or ``ATVSTEER_QUIET=1``): no progress lines.
QUIET = {"on": False}


def quiet() -> bool:
    """Whether progress lines are silenced (``--quiet`` or ``ATVSTEER_QUIET=1``)."""
    return QUIET["on"] or os.environ.get("ATVSTEER_QUIET") == "1"


def progress_bar(**options):
    """A tqdm progress bar on stderr (``options`` are tqdm's), off when :func:`quiet`."""
    from tqdm import tqdm

    return tqdm(disable=quiet(), **options)


def stage_printer(name: str):
    """A ``progress(stage)`` callback: one line per stage on stderr, with the time so far.

    On a terminal and in a log alike (a stage can take minutes), unless :func:`quiet`.
    """
    import time

    start = time.perf_counter()

    def say(stage: str) -> None:
        if not quiet():
            print(f"{name}: [{time.perf_counter() - start:6.1f} s] {stage} ...", file=sys.stderr,
                  flush=True)

    return say


def write_animation(out, runs: dict, vehicles: dict, corridor=None, title: str = "",
                    say=None) -> None:
    """Write ``animation.gif`` of ``runs`` into the output folder ``out`` (``--animate``).

    ``say(stage)`` hears of every twelfth frame drawn (a GIF takes seconds to minutes).
    """
    from atvsteer.dynamics.animation import DEFAULT_FRAMES, save_animation

    say = say or (lambda stage: None)
    say("writing animation.gif")
    done = [0]

    def frame() -> None:
        done[0] += 1
        if done[0] % 12 == 0:
            say(f"animation.gif: {done[0]} of {DEFAULT_FRAMES} frames")

    save_animation(runs, vehicles, out / "animation.gif", corridor=corridor, title=title,
                   progress=frame)
