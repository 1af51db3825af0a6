"""The sampled-data driving loop (ocp.drive): what a policy sees and when the run ends."""

import numpy as np

from atvsteer.dynamics import build_model
from atvsteer.ocp.drive import drive, wrap
from atvsteer.ocp.path import straight
from atvsteer.ocp.problem import Problem


def test_drive_reaches_the_end_of_a_straight_path_on_its_line(full):
    """Straight running on a straight path: s advances at V0 dt per period, e_y stays 0."""
    pr = Problem(full, straight(6.0), 2.0)
    model = build_model(full)
    u = model.default_inputs(pr.speed)
    seen = []

    def policy(obs):
        seen.append((obs.t, obs.s, obs.e_y, obs.e_psi))
        return u, u

    run = drive(pr, model, policy, 0.1)
    assert run.success and run["s_path"][-1] >= 6.0 - 1e-9
    np.testing.assert_allclose(run["e_y"], 0, atol=1e-9)
    t, s, e, psi = np.array(seen).T
    np.testing.assert_allclose(np.diff(t), 0.1)
    assert np.all(np.diff(s) > 0.9 * 0.1 * pr.speed) and np.all(np.abs(psi) < 1e-9)


def test_a_vehicle_too_slow_for_the_path_ends_the_run_as_failed(full):
    """A policy far slower than V0 does not reach the end: cut at 4 x the nominal time."""
    pr = Problem(full, straight(4.0), 2.0)
    model = build_model(full)
    slow = model.default_inputs(pr.speed)
    slow[model.input_names.index("speed")] = 0.2  # 10 % of V0: 20 s for the 4 m
    x0 = np.zeros(model.nx)
    x0[model.state_names.index("vx")] = 0.2  # already at that speed
    run = drive(pr, model, lambda obs: (slow, slow), 0.5, x0=x0)
    assert not run.success
    assert "did not reach the end of the path" in run.stats["message"]
    assert run.t[-1] >= 4 * 4.0 / 2.0 - 1e-9


def test_wrap_is_an_angle_in_minus_pi_to_pi():
    a = np.linspace(-20, 20, 401)
    w = np.array([wrap(x) for x in a])
    assert np.all((w >= -np.pi) & (w < np.pi))
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-12)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
