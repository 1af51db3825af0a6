"""The train's part of the report (scenarios.train): off-tracking and the verdicts."""

import math
import types

import numpy as np
import pytest

from atvsteer.dynamics import vehicle_from_preset
from atvsteer.ocp.path import straight
from atvsteer.scenarios.train import LAYOUTS, offtracking, plot_train_paths, train_report


class _Run:
    """What offtracking and the figure read of a re-simulation: columns by name."""

    def __init__(self, columns):
        self.columns = columns

    def __getitem__(self, name):
        return self.columns[name]


def _resim(units, offsets):
    """A straight run along +X: unit k's CG ``offsets[k]`` m left of the path, 6 m apart."""
    x = np.linspace(-20.0, 30.0, 501)
    cols = {}
    for k, (u, e) in enumerate(zip(units, offsets, strict=True)):
        cols[f"x_{u}"], cols[f"y_{u}"] = x - 6.0 * k, np.full_like(x, e)
        cols[f"yaw_{u}"] = np.zeros_like(x)
    return _Run(cols)


def test_offtracking_is_the_rearmost_cgs_largest_distance_on_the_path():
    path = straight(20.0)
    res = types.SimpleNamespace(resim=_resim(("front", "middle", "rear"), (0.0, 0.1, -0.3)))
    assert offtracking(res, path) == pytest.approx(0.3)
    # a bump before the path's start (the rear still on the lead-in) does not count
    res.resim.columns["y_rear"][res.resim.columns["x_rear"] < 0] = 5.0
    assert offtracking(res, path) == pytest.approx(0.3)
    assert math.isnan(offtracking(types.SimpleNamespace(resim=None), path))


def _comparison(slips, offs):
    path = straight(20.0)
    rows, results, problems = [], {}, {}
    for name, slip, off in zip(LAYOUTS, slips, offs, strict=True):
        v = vehicle_from_preset("full_size", name)
        rows.append({"layout": name, "kind": "optimal", "status": "ok", "in_corridor": True,
                     "slip_energy_per_weight_m": slip, "peak_FG": 0.02, "torque": 0.1})
        results[name] = types.SimpleNamespace(resim=_resim(v.units, (0.0,) * (
            len(v.units) - 1) + (off,)))
        problems[name] = types.SimpleNamespace(path=path, vehicle=v)
    return types.SimpleNamespace(rows=rows, results=results), problems


def test_the_report_states_the_third_units_price_from_the_rows():
    cmp = _comparison((0.05, 0.06, 0.13), (0.25, 0.2, 0.0))
    text = train_report({"lane": cmp})
    assert "| lane | train | ok | 0.05 |" in text
    assert "changes the slip energy per weight by -16.7 %" in text
    assert "off-tracking of the rearmost CG from 0.2 m to 0.25 m" in text
    assert "](trains/paths.png)" in text
    # a single unit's offset is the corridor's, not off-tracking: not reported as such
    assert "| lane | single | ok | 0.13 | 0.02 | 0.1 | - (one unit \\*) |" in text
    same = _comparison((0.05, 0.05003, 0.13), (0.25, 0.2, 0.0))
    assert "slip energy per weight by -0.06 %" in train_report({"lane": same})
    # a failed optimum gives no verdict, and says which
    cmp[0].rows[0]["status"] = "not_converged"
    assert "no pair of feasible optima to compare (train not_converged" in train_report(
        {"lane": cmp})


def test_the_paths_figure_draws_every_unit():
    fig = plot_train_paths({"lane": _comparison((0.05, 0.06, 0.13), (0.25, 0.2, 0.0))})
    plane = fig.axes[0]
    labels = [ln.get_label() for ln in plane.lines]
    assert {"train: front CG", "train: middle CG", "train: rear CG",
            "articulated: rear CG", "single: front CG"} <= set(labels)
