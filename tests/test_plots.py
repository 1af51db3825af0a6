"""Figures of a simulation: long lines are drawn from a subset that draws the same picture."""

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from atvsteer.dynamics import plots
from atvsteer.dynamics.plots import _series, _trace, subplots


def _pixels(x, y, **style):
    fig, ax = subplots(figsize=(7, 4))
    ax.plot(x, y, **style)
    ax.set_xlim(np.nanmin(x), np.nanmax(x))
    ax.set_ylim(np.nanmin(y), np.nanmax(y))
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba(), float)[..., :3] / 255


def _near(mask):
    """Pixels within one pixel of ``mask`` (8-neighbourhood)."""
    out = mask.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            out |= np.roll(np.roll(mask, dy, axis=0), dx, axis=1)
    return out


def _changed(a, b):
    """Fraction of either picture's line pixels with no line pixel of the other within 1 px.

    A line drawn many times over is darker at its antialiased edges than the same line
    drawn once, so the pictures are compared by where their lines are, not by shade.
    """
    ink_a, ink_b = a.min(axis=2) < 0.5, b.min(axis=2) < 0.5
    return max(float(np.mean(~_near(ink_b)[ink_a])), float(np.mean(~_near(ink_a)[ink_b])))


def test_short_lines_are_drawn_whole():
    t = np.linspace(0, 1, plots.DRAW_ROWS)
    y = np.sin(40 * t)
    ts, ys = _series(t, y)
    assert np.array_equal(ts, t) and np.array_equal(ys, y)
    xs, ys = _trace(t, y)
    assert np.array_equal(xs, t) and np.array_equal(ys, y)


def test_a_long_noisy_series_keeps_each_slice_extremes_and_its_picture():
    rng = np.random.default_rng(1)
    t = np.linspace(0, 3600, 72_001)
    y = np.sin(t / 300) + 0.3 * rng.standard_normal(len(t))
    ts, ys = _series(t, y)
    assert len(ts) <= 2 * plots.DRAW_BINS + 2 and ts[0] == t[0] and ts[-1] == t[-1]
    assert np.all(np.diff(ts) > 0)
    assert ys.max() == y.max() and ys.min() == y.min()
    assert set(ys) <= set(y)  # points of the series, none made up
    # every slice of the rows keeps its own extremes
    k = -(-len(y) // plots.DRAW_BINS)
    for j in (0, 17, plots.DRAW_BINS // 2, len(y) // k - 1):
        part = y[j * k:(j + 1) * k]
        assert part.max() in ys and part.min() in ys
    assert _changed(_pixels(t, y), _pixels(ts, ys)) < 0.01


def test_a_long_series_with_a_gap_is_drawn_whole():
    y = np.ones(20_000)
    y[5] = np.nan
    assert len(_series(np.arange(20_000.0), y)[1]) == 20_000


def test_a_path_driven_round_many_times_is_drawn_once_with_the_same_picture():
    s = np.linspace(0, 300 * 2 * np.pi, 72_001)  # 300 laps of a unit circle, then a drift
    r = 1 + 1e-5 * s / s[-1]
    x, y = r * np.cos(s), r * np.sin(s)
    xs, ys = _trace(x, y)
    assert len(xs) < 2_000  # one lap and a little, against 72,001 points
    finite = np.isfinite(xs)
    assert np.all(np.isin(xs[finite], x)) and xs[finite][0] == x[0] and xs[-1] == x[-1]
    # every point of the path is within 1.5 cells of a drawn point
    h = max(np.ptp(x), np.ptp(y)) / plots.DRAW_CELLS
    d = np.hypot(x[::97, None] - xs[finite][None, :], y[::97, None] - ys[finite][None, :])
    assert d.min(axis=1).max() <= 1.5 * h + 2 * np.pi / 240  # a cell, plus a step along
    assert _changed(_pixels(x, y), _pixels(xs, ys)) < 0.01


def test_a_path_that_spirals_out_keeps_every_lap():
    s = np.linspace(0, 20 * 2 * np.pi, 50_000)
    r = 1 + 0.5 * s / s[-1]  # laps 2.5 cm apart, hundreds of cells
    x, y = r * np.cos(s), r * np.sin(s)
    xs, ys = _trace(x, y)
    assert np.isfinite(xs).all()  # nothing is drawn twice, so no break
    assert _changed(_pixels(x, y), _pixels(xs, ys)) < 0.01


@pytest.mark.parametrize("plot", ["plot_paths", "plot_forces", "plot_articulation",
                                  "plot_slip_power"])
def test_each_figure_of_a_long_run_draws_fewer_points(plot, monkeypatch):
    from atvsteer.dynamics.simulate import SimResult

    n = 30_000
    t = np.linspace(0, 1500, n)
    cols = {name: np.sin(t / (50 + i)) for i, name in enumerate(
        ["x_front", "y_front", "yaw_front", "x_rear", "y_rear", "yaw_rear", "zeta",
         "zeta_rate", "zeta_acc", "slip_power",
         "sprocket_power", "FG_front_left", "FG_front_right", "FG_rear_left",
         "FG_rear_right"])}
    cols["x_front"], cols["y_front"] = t, np.sin(t / 30)  # 1.5 km at 5 cm spacing:
    cols["x_rear"], cols["y_rear"] = t - 5, np.sin((t - 5) / 30)  # several rows a cell
    res = SimResult(t=t, columns=cols, success=True, stats={})
    fig = getattr(plots, plot)(res)
    lines = fig.axes[0].get_lines()
    assert lines and all(len(ln.get_xdata()) < n / 4 for ln in lines)


def test_a_run_on_a_slope_draws_its_stability_and_downhill():
    """On a slope: the load-transfer ratio of each unit and one slide margin where the
    units' agree; the paths show the downhill direction (a labelled arrow)."""
    import dataclasses

    from atvsteer.dynamics import build_model, vehicle_from_preset
    from atvsteer.dynamics.ground import GroundParams
    from atvsteer.dynamics.programs import ramp_hold
    from atvsteer.dynamics.simulate import simulate

    v = dataclasses.replace(vehicle_from_preset("full_size", "articulated"),
                            ground=GroundParams(cross_slope=15.0))
    m = build_model(v)
    run = simulate(m, ramp_hold(m, 2.0, np.radians(4.0), np.radians(20.0)), 6.0, 0.1,
                   compile=False)
    ax = plots.plot_stability(run).axes[0]
    labels = [ln.get_label() for ln in ax.get_lines() if not ln.get_label().startswith("_")]
    assert labels == ["front: load-transfer ratio |L - R| / (L + R)",
                      "rear: load-transfer ratio |L - R| / (L + R)",
                      "slide margin (front = rear)"]
    np.testing.assert_allclose(ax.get_lines()[0].get_ydata(), run["load_transfer_front"])
    paths = plots.plot_paths(run).axes[0]
    assert any(t.get_label().startswith("downhill at the start (15 deg")
               for t in paths.get_lines())
