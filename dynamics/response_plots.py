"""Figures of a steering-response sweep (:class:`dynamics.response.ResponseSweep`).

Laid out as python-control draws them: a pole map in the complex plane, Bode plots
(magnitude in dB and phase in degrees over a logarithmic frequency axis), step
responses. Each function takes the sweep and returns the figure; none solves anything.

Every function returns its figure and takes ``ax=``: the axes to draw into (as many
as its figure has), else it makes a new figure.
"""

from __future__ import annotations

import math

import numpy as np

from .linear import steering_input
from .plots import subplots
from .steering import steering_of
from .structure import structure_of

__all__ = ["plot_pole_map", "plot_bode", "plot_step", "plot_gains", "plot_layout_gains"]

_LABEL = {"yaw_rate_front": "yaw rate", "ay_front": "lateral acceleration",
          "e_y": "lateral offset"}


def _unit_in(sweep) -> str:
    """The unit of the steering a sweep's responses are per (rad of articulation, m/s)."""
    return steering_of(sweep.layout).gain_unit.removeprefix("per ")

_UNIT_OUT = {"yaw_rate_front": "1/s", "ay_front": "m/s^2", "e_y": "m"}


def _steer_text(sweep, steer: float) -> str:
    return steering_of(sweep.layout).describe(steer)


def _solved(sweep):
    return [p for p in sweep.points if p.op is not None]


def plot_pole_map(sweep, title: str = "", ax=None):
    """Poles of the vehicle block in the complex plane, coloured by speed.

    One marker per steady steering input; the path-error poles (a double pole at 0 in
    straight running, +-j kappa0 V in a turn) are left out, as are poles faster than
    the 60th percentile times 3, which are named in a note so the slow ones stay legible.
    """
    from matplotlib import cm, colors

    pts = _solved(sweep)
    speeds = sorted({p.op.speed for p in pts})
    norm = colors.Normalize(min(speeds), max(speeds) if len(speeds) > 1 else min(speeds) + 1)
    cmap = cm.viridis
    steers = sorted({p.row["steer"] for p in pts})
    markers = "xo^sdv<>"
    fig, ax = subplots(figsize=(7, 5), ax=ax)
    allp = np.array([complex(m["real"], m["imag"]) for p in pts for m in p.poles
                     if m["block"] == "vehicle"])
    cut = 3 * np.percentile(np.abs(allp), 60) if len(allp) else np.inf
    hidden = 0
    for j, st in enumerate(steers):
        first = True
        for p in pts:
            if p.row["steer"] != st:
                continue
            lam = np.array([complex(m["real"], m["imag"]) for m in p.poles
                            if m["block"] == "vehicle"])
            keep = np.abs(lam) <= cut
            hidden += int(np.sum(~keep))
            ax.scatter(lam[keep].real, lam[keep].imag, marker=markers[j % len(markers)],
                       color=cmap(norm(p.op.speed)), s=28,
                       label=_steer_text(sweep, st) if first else None)
            first = False
    ax.axvline(0, color="0.3", lw=0.8)
    ax.axhline(0, color="0.3", lw=0.8)
    ax.set_xlabel("Real (1/s)")
    ax.set_ylabel("Imaginary (rad/s)")
    ax.grid(True, alpha=0.3)
    if len(steers) > 1:
        ax.legend(fontsize=8, loc="upper left")
    sm = cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=ax, label="mean track speed V0 (m/s)")
    if hidden:
        ax.text(0.01, 0.01, f"{hidden} faster poles (|s| > {cut:.3g} 1/s) not shown",
                transform=ax.transAxes, fontsize=7, color="0.4")
    ax.set_title(title or f"Pole map of the {sweep.layout} vehicle")
    return fig


def plot_bode(sweep, output: str = "yaw_rate_front", steer: float | None = None,
              title: str = "", ax=None):
    """Bode plot of ``output`` per steering input at each speed (one steady steering).

    ``steer``: which steady steering of the sweep (default: the first).
    """
    pts = _solved(sweep)
    if steer is None and pts:
        steer = pts[0].row["steer"]
    pts = [p for p in pts if p.row["steer"] == steer]
    fig, (am, ap) = subplots(2, 1, figsize=(7, 6), sharex=True, ax=ax)
    for k, p in enumerate(pts):
        b = p.bode
        am.semilogx(b["omega"], 20 * np.log10(np.maximum(b[output]["mag"], 1e-300)),
                    color=f"C{k % 10}", label=f"{p.op.speed:g} m/s")
        ap.semilogx(b["omega"], b[output]["phase_deg"], color=f"C{k % 10}")
    unit_in = _unit_in(sweep)
    am.set_ylabel(f"Magnitude (dB re 1 {_UNIT_OUT.get(output, '')} per {unit_in})")
    ap.set_ylabel("Phase (deg)")
    ap.set_xlabel("Frequency (rad/s)")
    for a in (am, ap):
        a.grid(True, which="both", alpha=0.3)
    if pts:
        am.legend(fontsize=7, ncol=2)
    which = "no steady turn" if steer is None else _steer_text(sweep, steer)
    am.set_title(title or f"{_LABEL.get(output, output)} per {sweep.steering}, {which}")
    return fig


def plot_step(sweep, outputs=("yaw_rate_front", "ay_front", "e_y"), limit: int = 3,
              title: str = "", ax=None):
    """Step responses: the linear model (dashed) over the nonlinear simulation (solid).

    Up to ``limit`` operating points (spread over the sweep), one panel per output.
    """
    pts = [p for p in _solved(sweep) if p.step is not None]
    if len(pts) > limit:
        pts = [pts[i] for i in np.linspace(0, len(pts) - 1, limit).round().astype(int)]
    fig, axes = subplots(len(outputs), 1, figsize=(7, 2.4 * len(outputs)), sharex=True, ax=ax)
    axes = np.atleast_1d(axes)
    for k, p in enumerate(pts):
        st = p.step
        lab = f"{p.op.speed:g} m/s, {_steer_text(sweep, p.row['steer'])}, step {st.size:g}"
        for ax, out in zip(axes, outputs, strict=True):
            ax.plot(st.t, st.nonlinear[out], color=f"C{k}", lw=1.6,
                    label=f"{lab} nonlinear" if out == outputs[0] else None)
            ax.plot(st.t, st.linear[out], color="k", ls="--", lw=0.9,
                    label="linear model" if out == outputs[0] and k == 0 else None)
    for ax, out in zip(axes, outputs, strict=True):
        ax.set_ylabel(f"{_LABEL.get(out, out)}\n({_UNIT_OUT.get(out, '')})")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("Time (s)")
    if pts:
        axes[0].legend(fontsize=7)
        unit = f"{steering_input(sweep.layout)} (" + (
            "rad/s" if structure_of(sweep.layout).servo else "m/s") + ")"
        axes[0].set_title(title or f"Step of {unit}: change from the steady motion",
                          fontsize=10)
    return fig


def plot_gains(sweep, title: str = "", against: str = "speed", ax=None):
    """Yaw-rate gain, least damping and largest real pole, one line per speed or steer.

    ``against="speed"``: against the mean track speed, a line per steady steering;
    ``against="steer"``: against the steady articulation angle or speed ratio, a line
    per speed.
    """
    pts = _solved(sweep)
    by_speed = against == "speed"
    groups = sorted({p.row["steer"] if by_speed else p.op.speed for p in pts})
    fig, axes = subplots(3, 1, figsize=(7, 7.5), sharex=True, ax=ax)
    for k, g in enumerate(groups):
        sel = [p for p in pts if (p.row["steer"] if by_speed else p.op.speed) == g]
        sel.sort(key=lambda p: p.op.speed if by_speed else p.row["steer"])
        xs = [p.op.speed if by_speed else p.row["steer"] for p in sel]
        lab = _steer_text(sweep, g) if by_speed else f"{g:g} m/s"
        axes[0].plot(xs, [p.row["yaw_rate_front_gain"] for p in sel], "o-", color=f"C{k % 10}",
                     label=lab)
        axes[1].plot(xs, [p.row["least_damping"] for p in sel], "o-", color=f"C{k % 10}")
        axes[2].plot(xs, [p.row["max_real_pole_1_s"] for p in sel], "o-", color=f"C{k % 10}")
    axes[0].set_ylabel(f"yaw-rate gain\n(1/s per {_unit_in(sweep)})")
    axes[1].set_ylabel("least damping ratio\n(complex poles)")
    axes[2].set_ylabel("largest real part\nof a pole (1/s)")
    axes[2].axhline(0, color="0.3", lw=0.8)
    axes[2].set_xlabel("Mean track speed V0 (m/s)" if by_speed else (
        f"Steady articulation angle {sweep.steering} (deg)" if structure_of(sweep.layout).servo
        else "Steady track speed ratio eps"))
    for a in axes:
        a.grid(True, alpha=0.3)
    if pts:
        axes[0].legend(fontsize=7, ncol=2)
    if not any(math.isfinite(p.row["least_damping"]) for p in pts):
        axes[1].text(0.5, 0.5, "no complex poles: every mode is real", ha="center",
                     va="center", transform=axes[1].transAxes, color="0.4")
    axes[0].set_title(title or f"Steering response of the {sweep.layout} vehicle")
    return fig


def plot_layout_gains(sweeps: dict, title: str = "", ax=None):
    """Straight-running response of several layouts against speed.

    ``sweeps``: layout name -> :class:`ResponseSweep` (straight running included).
    Upper: lateral-acceleration gain per unit steering (each layout in its own
    steering unit, so the axis is logarithmic); lower: largest real part of a pole.
    """
    fig, axes = subplots(2, 1, figsize=(7, 6), sharex=True, ax=ax)
    for k, (name, sw) in enumerate(sweeps.items()):
        sel = sorted((p for p in _solved(sw) if p.op.kappa == 0), key=lambda p: p.op.speed)
        V = [p.op.speed for p in sel]
        unit = _unit_in(sw)
        axes[0].semilogy(V, [p.row["ay_front_gain"] for p in sel], "o-", color=f"C{k}",
                         label=f"{name} (per {unit} of {sw.steering})")
        axes[1].plot(V, [p.row["max_real_pole_1_s"] for p in sel], "o-", color=f"C{k}")
    axes[0].set_ylabel("lateral-acceleration gain\n(m/s^2 per unit steering)")
    axes[1].set_ylabel("largest real part\nof a pole (1/s)")
    axes[1].set_xlabel("Mean track speed V0 (m/s)")
    for a in axes:
        a.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[0].set_title(title or "Straight running: steering response against speed")
    return fig
