"""Animated GIFs of runs: the units' outlines and tracks moving in the plane.

:func:`save_animation` takes one or more time series (a simulation, the re-simulation
of an optimal steering, every layout of a comparison), the vehicles that made them, and
optionally the path with its corridor, and writes a GIF with Pillow (as matplotlib's
Pillow writer does, but drawing on each frame only the parts that move: about half the
time). Left: the plane, the corridor shaded, the path, each unit's hull and its two
track footprints at the current time, the front CG's trace so far. Where the run is
much longer than the vehicle the view follows the vehicle (a window of about two
vehicle lengths), so that the units and a narrow corridor stay visible. Right, against
time: the articulation (or hitch) angle, the front unit's sprocket forces F/G and, with
a corridor, the front CG's lateral offset inside it at its true width, with a marker at
the current time. It draws on a figure of its own (no pyplot, no backend chosen) and
runs no solver.

The outlines are drawn to scale from the vehicle's parameters: each unit's track
footprints are its contact length L long, centred at y = +-B/2, a quarter of the tread
wide; its hull is 1.15 L long and spans the tracks (an assumption for the picture only:
the model has no hull dimensions). For two units a line joins the CGs through the joint
(l behind the front CG, l' ahead of the rear one).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .params import UnitParams, Vehicle
from .plots import subplots
from .simulate import SimResult

__all__ = ["save_animation", "frame_indices", "unit_outline", "DEFAULT_FRAMES", "DEFAULT_FPS"]

#: Frames of a GIF unless asked otherwise (at most one per sample of the run).
DEFAULT_FRAMES = 48
#: Frames per second of a GIF.
DEFAULT_FPS = 12
#: Hull length over contact length, and track width over tread (picture only).
HULL_OVER_CONTACT = 1.15
TRACK_OVER_TREAD = 0.25


def frame_indices(t: np.ndarray, frames: int) -> np.ndarray:
    """Sample indices of ``frames`` frames spread evenly in time (first and last kept)."""
    t = np.asarray(t, float)
    if frames < 2:
        raise ValueError(f"frames = {frames}: at least 2 are needed")
    n = min(frames, len(t))
    want = np.linspace(t[0], t[-1], n)
    idx = np.searchsorted(t, want).clip(0, len(t) - 1)
    return np.unique(idx)


def _rect(cx, cy, yaw, length, width, dx=0.0, dy=0.0) -> np.ndarray:
    """Corners (4, 2) of a length x width rectangle centred at (dx, dy) in a body frame."""
    x = np.array([1, 1, -1, -1]) * length / 2 + dx
    y = np.array([1, -1, -1, 1]) * width / 2 + dy
    c, s = math.cos(yaw), math.sin(yaw)
    return np.column_stack([cx + c * x - s * y, cy + s * x + c * y])


def unit_outline(unit: UnitParams, x: float, y: float, yaw: float):
    """Hull and left and right track footprints of a unit at CG (x, y) and ``yaw``.

    Returns three (4, 2) corner arrays in the ground frame (m).
    """
    L, B = unit.contact_length, unit.tread
    w = TRACK_OVER_TREAD * B
    hull = _rect(x, y, yaw, HULL_OVER_CONTACT * L, B + w)
    left = _rect(x, y, yaw, L, w, dy=B / 2)
    right = _rect(x, y, yaw, L, w, dy=-B / 2)
    return hull, left, right


def _length(vehicle: Vehicle) -> float:
    """Overall length of the vehicle's outline, m (both hulls and the joint between)."""
    n = HULL_OVER_CONTACT * vehicle.front.contact_length / 2
    if vehicle.rear is None or vehicle.joint is None:
        return 2 * n
    r = HULL_OVER_CONTACT * vehicle.rear.contact_length / 2
    joints = sum(vehicle.joint_params(j).front_to_joint + vehicle.joint_params(j).joint_to_rear
                 for j in vehicle.joint_names)
    return n + joints + r


def _units(vehicle: Vehicle, run: SimResult):
    """(unit params, x, y, yaw columns) of the units present in ``run``."""
    return [(vehicle.unit(u), run[f"x_{u}"], run[f"y_{u}"], run[f"yaw_{u}"])
            for u in vehicle.units if f"x_{u}" in run.columns]


def save_animation(runs: dict[str, SimResult], vehicles: dict[str, Vehicle], path,
                   *, corridor=None, frames: int = DEFAULT_FRAMES, fps: int = DEFAULT_FPS,
                   title: str = "", dpi: int = 64, progress=None) -> int:
    """Write an animated GIF of ``runs`` to ``path``; return the number of frames.

    Parameters
    ----------
    runs : dict of str to SimResult
        Label -> time series with the model's outputs (``x_front``, ``yaw_front``, ...,
        ``FG_front_left``; ``zeta`` for two units). All are shown at the same times,
        from the earliest start to the latest end; a run that ended earlier stays at
        its last sample.
    vehicles : dict of str to Vehicle
        Label -> the vehicle of that run (for its outlines).
    path : str or pathlib.Path
        The GIF to write.
    corridor : tuple (path, tolerance), optional
        An :class:`ocp.path.Path` (its ``s``, ``x``, ``y`` and ``to_cartesian``) and the
        corridor half-width (m), drawn shaded.
    frames, fps : int
        Number of frames (at most one per sample of the longest run) and frame rate.
    title : str
        Figure title.
    dpi : int
        Resolution of the frames.
    progress : callable, optional
        ``progress()`` after each frame is drawn.

    Notes
    -----
    With several runs, each has a plane of its own (stacked on the left, each following
    its vehicle), so that vehicles on the same path do not hide each other; the panels
    against time overlay them.
    """
    images = []
    for image, _ in _frames(runs, vehicles, corridor=corridor, frames=frames, title=title,
                            dpi=dpi):
        images.append(image)
        if progress is not None:
            progress()
    images[0].save(Path(path), save_all=True, append_images=images[1:],
                   duration=int(1000 / fps), loop=0)
    return len(images)


def _frames(runs, vehicles, *, corridor, frames, title, dpi):
    """The frames of :func:`save_animation` (PIL images), each with the figure drawn."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.patches import Polygon
    from PIL import Image

    if not runs:
        raise ValueError("no run to animate")
    missing = [k for k in runs if k not in vehicles]
    if missing:
        raise ValueError(f"no vehicle for run(s) {', '.join(missing)}")
    longest = max(runs.values(), key=lambda r: r.t[-1] - r.t[0])
    t_frames = longest.t[frame_indices(longest.t, frames)]
    offsets = corridor is not None and all("e_y" in r.columns for r in runs.values())
    rows = 3 if offsets else 2
    n_planes = len(runs)
    fig, axes = subplots(rows, 2, figsize=(11, max(6.0, 2.3 * n_planes)),
                         gridspec_kw={"width_ratios": [1.4, 1]})
    gs = axes[0, 0].get_gridspec()
    for ax in axes[:, 0]:
        ax.remove()
    left = gs[:, 0].subgridspec(n_planes, 1)
    planes = [fig.add_subplot(left[k]) for k in range(n_planes)]
    ang_ax, force_ax = axes[0, 1], axes[1, 1]
    side = [ang_ax, force_ax]
    if offsets:
        ey_ax = axes[2, 1]
        side.append(ey_ax)
        ey_ax.axhspan(-corridor[1] * 100, corridor[1] * 100, color="C2", alpha=0.3, lw=0)
    # each plane: corridor, path, the run's full trace faint, then the moving parts
    moving = []
    for k, (label, run) in enumerate(runs.items()):
        plane = planes[k]
        color = f"C{k}" if k < 2 else f"C{k + 1}"  # C2 is the corridor's
        xs, ys = [], []
        if corridor is not None:
            ref, tol = corridor
            s = ref.s
            lx, ly = ref.to_cartesian(s, np.full_like(s, tol))
            rx, ry = ref.to_cartesian(s, np.full_like(s, -tol))
            plane.fill(np.concatenate([lx, rx[::-1]]), np.concatenate([ly, ry[::-1]]),
                       color="C2", alpha=0.3, lw=0, label=f"corridor +-{tol:g} m")
            plane.plot(ref.x, ref.y, "k-", lw=0.6, label="path")
            xs += [lx, rx]
            ys += [ly, ry]
        units = _units(vehicles[label], run)
        size = _length(vehicles[label])
        for unit, x, y, _ in units:
            reach = HULL_OVER_CONTACT * unit.contact_length
            xs += [x - reach, x + reach]
            ys += [y - reach, y + reach]
        plane.plot(run["x_front"], run["y_front"], "-", color=color, lw=0.6, alpha=0.35)
        failed = "" if run.success else " (run failed)"
        trace, = plane.plot([], [], "-", color=color, lw=1.4,
                            label=f"{label}: front CG{failed}")
        patches = []
        for _ in units:
            hull = Polygon(np.zeros((4, 2)), closed=True, fc=color, alpha=0.25, ec=color)
            lt = Polygon(np.zeros((4, 2)), closed=True, fc="0.2", ec="none", alpha=0.8)
            rt = Polygon(np.zeros((4, 2)), closed=True, fc="0.2", ec="none", alpha=0.8)
            for p in (hull, lt, rt):
                plane.add_patch(p)
            patches.append((hull, lt, rt))
        # the CG-joint-CG link in grey: in the trace's colour it read as a kink in the path
        link, = plane.plot([], [], "-", color="0.3", lw=1.2, marker="o", ms=2.5) \
            if len(units) == 2 else (None,)
        # the view: everything at every time, or a window that follows the vehicle
        allx, ally = np.concatenate(xs), np.concatenate(ys)
        half = 1.1 * size
        follow = max(np.ptp(allx), np.ptp(ally)) > 1.5 * (2 * half)
        if follow:
            plane.set_aspect("equal", adjustable="box")
        else:
            plane.update_datalim(np.column_stack([allx, ally]))
            plane.set_aspect("equal", adjustable="datalim")
            plane.autoscale_view()
        plane.set_ylabel("Y (m)")
        plane.grid(True, alpha=0.3)
        plane.legend(loc="best", fontsize=8 if n_planes == 1 else 7)
        moving.append((run, vehicles[label], units, trace, patches, link, color, plane,
                       follow, half))
    planes[-1].set_xlabel("X (m)")
    plane = planes[0]
    clock = plane.text(0.02, 0.97, "", transform=plane.transAxes, va="top", fontsize=9)
    # a run that failed (a jackknife, an integration that broke off) says so in its plane
    # from where it ended
    ended = [(m[7].text(0.02, 0.88, "", transform=m[7].transAxes, va="top", fontsize=8,
                        color="C3"), label, run)
             for (label, run), m in zip(runs.items(), moving, strict=True) if not run.success]
    # against time: the articulation angle and the front sprocket forces
    for run, vehicle, units, _, _, _, color, *_ in moving:
        if "zeta" in run.columns:
            ang_ax.plot(run.t, np.degrees(run["zeta"]), "-", color=color)
        force_ax.plot(run.t, run["FG_front_left"], "-", color=color, lw=1.2)
        force_ax.plot(run.t, run["FG_front_right"], "--", color=color, lw=1.2)
    has_angle = any("zeta" in r.columns for r in runs.values())
    ang_ax.set_title("articulation angle (deg)" if has_angle else "(no joint)", fontsize=9)
    ang_ax.grid(True, alpha=0.3)
    force_ax.set_title("front sprocket forces F/G (left solid, right dashed)", fontsize=9)
    force_ax.grid(True, alpha=0.3)
    if offsets:
        for run, _, _, _, _, _, color, *_ in moving:
            ey_ax.plot(run.t, run["e_y"] * 100, "-", color=color, lw=1.2)
        ey_ax.set_title("front CG offset e_y (cm), corridor shaded", fontsize=9)
        ey_ax.grid(True, alpha=0.3)
    side[-1].set_xlabel("t (s)")
    for ax in side[:-1]:
        ax.tick_params(labelbottom=False)
    now = [ax.axvline(t_frames[0], color="0.3", lw=0.8, zorder=3) for ax in side]
    fig.suptitle(title or ", ".join(runs))
    fig.tight_layout()

    def draw(t_now: float) -> None:
        for run, vehicle, units, trace, patches, link, _, ax, follow, half in moving:
            i = min(int(np.searchsorted(run.t, t_now)), len(run.t) - 1)
            trace.set_data(run["x_front"][:i + 1], run["y_front"][:i + 1])
            for (unit, x, y, yaw), polys in zip(units, patches, strict=True):
                for poly, corners in zip(polys, unit_outline(unit, x[i], y[i], yaw[i]),
                                         strict=True):
                    poly.set_xy(corners)
            if link is not None:
                (_, xf, yf, yawf), (_, xr, yr, yawr) = units
                j = vehicle.hinge
                jx = xf[i] - j.front_to_joint * math.cos(yawf[i])
                jy = yf[i] - j.front_to_joint * math.sin(yawf[i])
                link.set_data([xf[i], jx, xr[i]], [yf[i], jy, yr[i]])
            if follow:  # each plane follows its own vehicle
                cx, cy = run["x_front"][i], run["y_front"][i]
                ax.set_xlim(cx - half, cx + half)
                ax.set_ylim(cy - half, cy + half)
        for line in now:
            line.set_xdata([t_now, t_now])
        clock.set_text(f"t = {t_now:.1f} s")
        for text, label, run in ended:
            stop = run.t[-1] if len(run.t) else 0.0
            text.set_text(f"{label} stopped at t = {stop:.1f} s: "
                          f"{run.stats.get('message', 'failed')}"[:90] if t_now >= stop else "")

    # Each frame draws only what moves: the panels against time are drawn once, without
    # their time markers, and kept as a background; a frame restores it, draws each plane
    # whole (its view, ticks and moving outlines) and the markers on top. The markers
    # are drawn above everything else in their axes (zorder 3, also in the background's
    # draw), so a frame's pixels are those of drawing the whole figure.
    canvas = FigureCanvasAgg(fig)
    fig.set_dpi(dpi)
    hidden = [*planes, *now]
    for artist in hidden:
        artist.set_visible(False)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    for artist in hidden:
        artist.set_visible(True)
    renderer = canvas.get_renderer()
    for t_now in t_frames:
        draw(float(t_now))
        canvas.restore_region(background)
        for ax in planes:
            ax.draw(renderer)
        for line in now:
            line.axes.draw_artist(line)
        im = Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba(), "raw",
                              "RGBA", 0, 1)
        # as matplotlib's PillowWriter: opaque frames in RGB, which GIF quantises better
        yield (im.convert("RGB") if im.getextrema()[3][0] == 255 else im.copy()), fig
