"""Figures of a simulation result. Each function takes a result and returns the figure.

Each takes ``ax=``: the axes to draw into, else it makes a new figure.

A line of more than :data:`DRAW_ROWS` points (an hour of output every 0.05 s has 72,000)
is drawn from a subset of its points that draws the same picture: a series against time
from the smallest and largest value of each of :data:`DRAW_BINS` equal slices of its rows
(with the first and last row), a path in the plane without the points and segments that
fall, to within 1/:data:`DRAW_CELLS` of the plot's extent, on ones already drawn (a path
driven round many times is drawn once). A slice or cell is a fraction of a pixel at the
figures' size, so the reduction cannot be seen; it saves most of the drawing time of
long runs (matplotlib's legend placement and layout visit every point). A line with a
non-finite value is drawn whole. The data files are never reduced.
"""

from __future__ import annotations

import math

import numpy as np

from .simulate import SimResult

__all__ = ["plot_paths", "plot_forces", "plot_articulation", "plot_slip_power", "plot_stability",
           "subplots",
           "same_line", "DRAW_ROWS", "DRAW_BINS", "DRAW_CELLS"]

#: Lines of more points than this are drawn from a subset of them (module docstring).
DRAW_ROWS = 10_000
#: Slices of a long series against time, each drawn from its smallest and largest value.
DRAW_BINS = 2_500
#: Cells per extent of a long path: points and segments inside drawn cells are dropped.
DRAW_CELLS = 5_000


def _series(t, y):
    """(t, y) to draw: the min-max envelope of DRAW_BINS slices of a long series."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    n = len(y)
    if n <= DRAW_ROWS or not np.all(np.isfinite(y)):
        return t, y
    k = -(-n // DRAW_BINS)  # rows per slice
    m = -(-n // k)
    padded = np.concatenate([y, np.repeat(y[-1], m * k - n)]).reshape(m, k)
    base = np.arange(m) * k
    idx = np.concatenate([[0], base + padded.argmin(axis=1), base + padded.argmax(axis=1),
                          [n - 1]])
    idx = np.unique(np.minimum(idx, n - 1))
    return t[idx], y[idx]


def _trace(x, y):
    """(x, y) to draw of a long path: what falls on drawn cells left out (NaN breaks)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    n = len(x)
    if n <= DRAW_ROWS or not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        return x, y
    h = max(float(np.ptp(x)), float(np.ptp(y))) / DRAW_CELLS
    if h == 0.0:
        return x[[0, -1]], y[[0, -1]]
    ix = np.floor((x - x.min()) / h).astype(np.int64)
    iy = np.floor((y - y.min()) / h).astype(np.int64)
    cell = ix * (int(iy.max()) + 1) + iy
    # 1. a run of points in one cell: its first point (and the path's last)
    keep = np.ones(n, bool)
    keep[1:] = cell[1:] != cell[:-1]
    keep[-1] = True
    x, y, cell = x[keep], y[keep], cell[keep]
    # 2. a segment between two cells already joined (either way round): left out
    a, b = np.minimum(cell[:-1], cell[1:]), np.maximum(cell[:-1], cell[1:])
    pair = a * (int(cell.max()) + 1) + b
    first = np.zeros(len(pair), bool)
    first[np.unique(pair, return_index=True)[1]] = True
    need = np.zeros(len(x), bool)
    need[:-1] |= first
    need[1:] |= first
    brk = np.zeros(len(x), bool)  # a break after a point whose next segment is left out
    brk[:-1] = need[:-1] & ~first
    pos = np.cumsum(need)[brk]  # insert positions in the kept points
    return (np.insert(x[need], pos, np.nan), np.insert(y[need], pos, np.nan))


def subplots(*args, figsize=None, ax=None, **kwargs):
    """A figure and its axes, as ``pyplot.subplots`` makes them, without pyplot.

    The figure belongs to no backend and no GUI (it renders with Agg when saved) and
    lives as long as a reference to it: plotting never changes matplotlib's global
    state, and importing a plotting module selects no backend. ``ax``: axes given by
    the caller (one, or as many as the figure would have) are returned with their
    figure instead, so that a plot can draw into a figure of the caller's.
    """
    from matplotlib.figure import Figure

    if ax is not None:
        first = ax if hasattr(ax, "figure") else next(iter(np.ravel(ax)))
        return first.figure, ax

    fig = Figure(figsize=figsize)
    return fig, fig.subplots(*args, **kwargs)


def same_line(a, b) -> bool:
    """Whether two series would draw as one line (equal to 1e-6 of their size)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = max(float(np.max(np.abs(a), initial=0.0)), float(np.max(np.abs(b), initial=0.0)),
                1e-300)
    return bool(a.shape == b.shape and np.max(np.abs(a - b), initial=0.0) <= 1e-6 * scale)


def angles_in(columns) -> list[str]:
    """The joint angles of a run, front to rear: columns with ``_rate`` and ``_acc`` ones."""
    return [k for k in columns if f"{k}_rate" in columns and f"{k}_acc" in columns]


def units_in(columns) -> list[str]:
    """The units of a run, front to rear (in the columns' order, the model's).

    Those with ``x_<unit>``, ``y_<unit>`` and ``yaw_<unit>`` columns.
    """
    return [k[2:] for k in columns if k.startswith("x_") and f"y_{k[2:]}" in columns
            and f"yaw_{k[2:]}" in columns]


def plot_paths(res: SimResult, title: str = "", ax=None):
    """Paths of the CGs in the ground frame (m), equal axes."""
    fig, ax = subplots(figsize=(6, 5), ax=ax)
    for k, u in enumerate(units_in(res.columns)):
        ax.plot(*_trace(res[f"x_{u}"], res[f"y_{u}"]), "-" if k == 0 else ("--", ":", "-.")[
            (k - 1) % 3], label=f"{u} CG")
    c = res.columns
    if "grad_x_front" in c and len(res.t):  # a slope: which way is down, at the start
        gx, gy = float(c["grad_x_front"][0]), float(c["grad_y_front"][0])
        norm = math.hypot(gx, gy)
        if norm > 1e-12:
            span = max(float(np.ptp(c["X"])), float(np.ptp(c["Y"])), 1.0)
            ax.annotate("", xy=(c["X"][0] - 0.15 * span * gx / norm,
                                c["Y"][0] - 0.15 * span * gy / norm),
                        xytext=(c["X"][0], c["Y"][0]),
                        arrowprops={"arrowstyle": "->", "color": "0.4"})
            ax.plot([], [], color="0.4",
                    label=f"downhill at the start ({math.degrees(math.asin(norm)):.3g} deg)")
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title(title or "Paths of the centres of gravity")
    return fig


def plot_stability(res: SimResult, title: str = "", ax=None):
    """A run on a slope: each unit's load-transfer ratio and slide margin against time.

    Parameters
    ----------
    res : SimResult
        A run on ground that is not level (its ``load_transfer_<unit>`` columns).
    title : str
        The figure's title.
    ax : matplotlib Axes, optional
        Draw into it (default: a new figure).
    """
    fig, ax = subplots(figsize=(7, 4), ax=ax)
    units = units_in(res.columns)
    for k, unit in enumerate(units):
        ls = ("-", "--", ":", "-.")[k % 4]
        ax.plot(*_series(res.t, res[f"load_transfer_{unit}"]), ls, color="C0",
                label=f"{unit}: load-transfer ratio |L - R| / (L + R)")
    margins = [res[f"slide_margin_{u}"] for u in units]
    if all(same_line(margins[0], m) for m in margins[1:]):  # one line, said so
        ax.plot(*_series(res.t, margins[0]), "-", color="C1",
                label="slide margin (" + " = ".join(units) + ")")
    else:
        for k, (unit, m) in enumerate(zip(units, margins, strict=True)):
            ax.plot(*_series(res.t, m), ("-", "--", ":", "-.")[k % 4], color="C1",
                    label=f"{unit}: slide margin")
    ax.axhline(1.0, color="k", lw=0.5)
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("ratio, margin (-)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title((title or "Stability on the slope")
                 + "\n(a track lifts at a ratio of 1; the vehicle slides below a margin of 0)",
                 fontsize=10)
    return fig


def plot_forces(res: SimResult, title: str = "", ax=None):
    """Sprocket forces per unit weight F/G of every track against time."""
    fig, ax = subplots(figsize=(7, 4), ax=ax)
    units = units_in(res.columns)
    for unit, ls in zip(units, ("-", "--", ":", "-.") * 2, strict=False):
        left, right = res[f"FG_{unit}_left"], res[f"FG_{unit}_right"]
        if same_line(left, right):  # one line, said so: no legend entry without a line
            ax.plot(*_series(res.t, left), ls, label=f"{unit} F1/G = F2/G (left = right)")
            continue
        for side, label in (("left", "F1/G (left)"), ("right", "F2/G (right)")):
            ax.plot(*_series(res.t, res[f"FG_{unit}_{side}"]), ls, label=f"{unit} {label}")
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("sprocket force F/G (-)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title or "Sprocket forces")
    return fig


def plot_articulation(res: SimResult, title: str = "", ax=None):
    """Articulation (hitch) angle and its rate against time, deg and deg/s."""
    fig, ax = subplots(figsize=(7, 4), ax=ax)
    angles = angles_in(res.columns)
    for a in angles:
        ax.plot(*_series(res.t, np.rad2deg(res[a])), label=f"{a} (deg)")
        ax.plot(*_series(res.t, np.rad2deg(res[f"{a}_rate"])), "--", label=f"d {a}/dt (deg/s)")
    if angles:
        ax.legend()
    else:
        ax.text(0.5, 0.5, "single vehicle: no articulation", ha="center",
                transform=ax.transAxes)
    ax.set_xlabel("time t (s)")
    ax.grid(True, alpha=0.3)
    ax.set_title(title or "Articulation angle")
    return fig


def plot_slip_power(res: SimResult, title: str = "", ax=None):
    """Slip power (W) against time, with the sprocket power for scale."""
    fig, ax = subplots(figsize=(7, 4), ax=ax)
    ax.plot(*_series(res.t, res["slip_power"]), label="slip power")
    ax.plot(*_series(res.t, res["sprocket_power"]), "--", label="sprocket power")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("power (W)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title(title or "Slip power")
    return fig
