"""The pure-pursuit baseline (ocp.baseline): exact geometry, then every layout driving."""

import math

import numpy as np
import pytest

from atvsteer.dynamics import build_model, vehicle_from_preset
from atvsteer.ocp.baseline import PurePursuit, run_baseline
from atvsteer.ocp.drive import Observation
from atvsteer.ocp.layouts import pursuit_curvature, zeta_for_curvature
from atvsteer.ocp.path import arc, lane_change
from atvsteer.ocp.problem import Problem


@pytest.mark.parametrize("kappa", [-0.3, -0.05, 0.0, 0.01, 0.1, 0.25])
def test_the_no_slip_angle_inverts_the_turning_geometry(kappa):
    """kappa = sin(zeta) / (l' + l cos(zeta)) at the angle zeta_for_curvature gives."""
    lf, lr = 3.12, 2.5
    z = float(zeta_for_curvature(kappa, lf, lr))
    assert math.sin(z) / (lr + lf * math.cos(z)) == pytest.approx(kappa, abs=1e-12)


@pytest.mark.parametrize("radius", [5.0, 20.0, -8.0])
def test_pure_pursuit_of_a_point_on_the_circle_gives_its_curvature(radius):
    """On a circle, tangent to the heading, every look-ahead point gives kappa = 1/R."""
    path = arc(abs(radius), math.copysign(120.0, radius))
    names = ("X", "Y", "theta", "vx", "vy", "r")
    x0, y0, th0 = path.pose(0.0)
    obs = Observation(0.0, np.array([x0, y0, th0, 1, 0, 0]), 0.0, 0.0, 0.0, names)
    # (the path is a table of points: 1e-5 is its interpolation error)
    assert pursuit_curvature(obs, path, 3.0) == pytest.approx(1 / radius, rel=1e-5)


@pytest.mark.parametrize("layout,kw", [("articulated", {}), ("single", {}),
                                       ("coupled", {}),
                                       ("coupled", {"rear": {"drive": "tracks"}})])
def test_every_layout_drives_a_lane_change_to_its_end(layout, kw):
    v = vehicle_from_preset("full_size", layout, **kw)
    pr = Problem(v, lane_change(3.5, 30.0), 2.0)
    model = build_model(v)
    run = run_baseline(pr, model, PurePursuit())
    assert run.success, run.stats["message"]
    assert run["s_path"][-1] >= pr.path.length - 1e-9
    assert np.max(np.abs(run["e_y"])) < 0.5  # it follows the path (not optimally)
    # the actuator states and rates its layout declares are in the run
    lay = pr.spec.variables(pr, model)
    for a, c in lay.actuators.items():
        assert a in run.columns and f"u_{c}" in run.columns
        assert np.max(np.abs(run[a])) <= lay.upper[a] + 1e-12
        np.testing.assert_allclose(np.diff(run[a]), run[f"u_{c}"][1:] * 0.05, atol=1e-12)


def test_the_look_ahead_defaults_to_a_quarter_of_the_cg_to_cg_length(full):
    pr = Problem(full, lane_change(3.5, 30.0), 2.0)
    run = run_baseline(pr, build_model(full))
    j = full.joint
    assert run.stats["lookahead_m"] == pytest.approx((j.front_to_joint + j.joint_to_rear) / 4)
