"""The steering-response sweep (dynamics.response) and its figures."""

import csv
import math

import numpy as np
import pytest
from conftest import model_for

from atvsteer.dynamics.response import response_sweep


@pytest.fixture(scope="module")
def sweep():
    return response_sweep(model_for("full_size", "single"), [2.0, 6.0], [1.0, 1.2],
                          omega=np.logspace(-3, 2, 50))


def test_rows_cover_the_grid_and_the_bode_data_meets_the_steady_gain(sweep):
    rows = sweep.rows()
    assert [(r["speed_m_s"], r["steer"]) for r in rows] == [(2.0, 1.0), (2.0, 1.2),
                                                             (6.0, 1.0), (6.0, 1.2)]
    for p in sweep.points:
        assert p.row["status"] == "ok" and p.row["max_real_pole_1_s"] < 0
        # at 1e-3 rad/s the stable skid-steered vehicle answers with its steady gain
        mag = p.bode["yaw_rate_front"]["mag"][0]
        assert mag == pytest.approx(abs(p.row["yaw_rate_front_gain"]), rel=1e-3)
        assert p.row["step_error_yaw_rate_front"] < 0.02


def test_save_writes_every_pole_and_point(sweep, tmp_path):
    sweep.save(tmp_path)
    poles = list(csv.DictReader(open(tmp_path / "poles.csv")))
    assert len(poles) == sum(len(p.poles) for p in sweep.points) == 4 * 5
    for row in poles:
        re, im, wn = (float(row[k]) for k in ("real", "imag", "wn"))
        assert wn == pytest.approx(math.hypot(re, im))
    text = (tmp_path / "transfer_functions.txt").read_text()
    assert text.count("yaw_rate_front per dv") == 4


def test_figures_are_drawn_from_the_sweep(sweep):
    from atvsteer.dynamics.response_plots import plot_bode, plot_gains, plot_pole_map, plot_step

    assert len(plot_pole_map(sweep).axes) == 2  # the map and its colour bar
    fig = plot_bode(sweep, "ay_front", steer=1.2)
    assert len(fig.axes[0].get_lines()) == 2  # one per speed
    assert len(plot_step(sweep, limit=2).axes[0].get_lines()) == 2 * 2
    assert len(plot_gains(sweep, against="steer").axes[0].get_lines()) == 2
