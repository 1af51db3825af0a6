"""Closed-loop tracking (closedloop.tracking) and its Monte Carlo (studies.montecarlo, robustness).

The acceptance case: the full-size lane change, planned at mu0 = 0.7 in the corridor
narrowed by 5 %, driven at mu0 = 0.49 (30 % lower). Measured (N = 60): open loop peak
|e_y| 0.1053 m (leaves the 0.1 m corridor), with the LQR 0.0983 m (inside).
"""

import dataclasses
import pickle

import numpy as np
import pytest
from texts import ocp_lane_change

from atvsteer.closedloop.tracking import LqrWeights, TrackResult, reference_from, run_lqr, track
from atvsteer.dynamics.model import build_model
from atvsteer.ocp.path import straight
from atvsteer.scenarios.loader import parse_scenario
from atvsteer.scenarios.ocp_run import problem_from_scenario
from atvsteer.studies.montecarlo import MonteCarlo

MARGIN = 0.05


def _with_mu(problem, factor):
    v = problem.vehicle
    return dataclasses.replace(problem, vehicle=dataclasses.replace(
        v, terrain=dataclasses.replace(v.terrain, mu0=v.terrain.mu0 * factor)))


@pytest.fixture(scope="module")
def planned():
    from atvsteer.ocp.solver import solve

    s = parse_scenario(__import__("tomllib").loads(ocp_lane_change(60)), "lane")
    pr, tr, _ = problem_from_scenario(s)
    plan = dataclasses.replace(pr, tolerance=pr.tolerance * (1 - MARGIN))
    model = build_model(s.vehicle)
    res = solve(plan, tr, model=model)
    assert res.success
    return pr, plan, model, res, reference_from(res, plan, model)


def test_lqr_keeps_the_corridor_where_the_open_loop_profile_leaves_it(planned):
    pr, plan, model, _, ref = planned
    out = track(_with_mu(pr, 0.7), model, ref)
    ol, lqr, pp = (out[k][1] for k in ("open_loop", "lqr", "pure_pursuit"))
    assert ol["reached_end"] and lqr["reached_end"] and pp["reached_end"]
    assert not ol["in_corridor"] and ol["max_abs_e_y_m"] > pr.tolerance + 0.003
    assert lqr["in_corridor"] and lqr["max_abs_e_y_m"] < pr.tolerance - 0.001
    assert pp["in_corridor"]
    # the profile's slip advantage survives the feedback (pure pursuit slips far more)
    assert lqr["slip"] < 0.8 * pp["slip"]


def test_on_the_nominal_vehicle_the_lqr_follows_the_profile(planned):
    pr, plan, model, res, ref = planned
    run = run_lqr(pr, model, ref)
    e_ref = np.interp(run["s_path"], ref.s, ref.X[:, ref.states.index("e_y")])
    assert run.success
    assert np.max(np.abs(run["e_y"] - e_ref)) < 0.003  # m, the sampling of dt = 0.05 s
    # the feedback stays small: the controls follow the profile's
    u_ref = np.array([ref.at(s)[1][0] for s in run["s_path"]])
    assert np.median(np.abs(run["u_steer_rate"] - u_ref)) < 0.1 * np.max(np.abs(ref.U))


def test_reference_pickles_and_interpolates_at_the_nodes(planned):
    *_, ref = planned
    back = pickle.loads(pickle.dumps(ref))
    for k in (0, 7, len(ref.s) - 2):
        x, u, K = back.at(ref.s[k])
        np.testing.assert_allclose(x, ref.X[k])
        np.testing.assert_allclose(u, ref.U[k])
        np.testing.assert_allclose(K, ref.gains[k])
    assert ref.lqr_failed == 0
    assert np.all(np.isfinite(ref.gains))


def test_gains_are_those_of_python_control_lqr(planned):
    """At a node the gain solves the Riccati equation of the frozen linearisation."""
    import control

    pr, plan, model, res, ref = planned
    from atvsteer.closedloop.tracking import E_PSI_SCALE, _error_dynamics
    from atvsteer.ocp.layouts import layout_for

    lay = layout_for(plan, model)
    k = 20
    A, B = (np.array(a) for a in _error_dynamics(model, lay)(
        ref.X[k], ref.U[k], model.default_inputs(plan.speed), model.p_value(),
        plan.path.curvature(ref.s[k]), np.array(plan.path.pose(ref.s[k]))))
    scale = {n: lay.scale[n] for n in ref.states} | {"e_y": plan.tolerance,
                                                      "e_psi": E_PSI_SCALE}
    w = LqrWeights()
    Q = np.diag([(w.e_y if n == "e_y" else w.e_psi if n == "e_psi" else w.motion)
                 / scale[n] ** 2 for n in ref.states])
    R = np.array([[w.control / lay.upper["steer_rate"] ** 2]])
    K, S, E = control.lqr(A, B[:, [0]], Q, R)
    np.testing.assert_allclose(ref.gains[k], np.asarray(K).ravel(), rtol=1e-8)
    assert np.all(np.real(E) < 0)  # the frozen closed loop is stable


def test_a_profile_of_another_path_is_refused(planned):
    pr, plan, model, _, ref = planned
    with pytest.raises(ValueError, match="profile is for"):
        track(dataclasses.replace(pr, path=straight(20.0)), model, ref)


def test_weights_are_validated():
    with pytest.raises(ValueError, match="e_y"):
        LqrWeights(e_y=0.0)
    with pytest.raises(ValueError, match="dt"):
        LqrWeights(dt=float("nan"))


# --- Monte Carlo ------------------------------------------------------------------------

def test_monte_carlo_is_reproducible_and_within_its_bounds():
    mc = MonteCarlo({"terrain.mu0": {"normal": 0.1}, "mass": {"uniform": [0.9, 1.2]}},
                    500, seed=3)
    a, b = mc.factors(), mc.factors()
    assert a == b
    mu = np.array([f["terrain.mu0"] for f in a])
    assert mu.min() >= 0.7 - 1e-12 and mu.max() <= 1.3 + 1e-12
    assert abs(mu.mean() - 1.0) < 0.02 and abs(mu.std() - 0.1) < 0.02
    nominal = {"terrain.mu0": 0.5, "front.mass": 1000.0, "rear.mass": 2000.0}.get
    pts = mc.points(nominal, ("front", "rear"))
    ratio = np.array([p["rear.mass"] / p["front.mass"] for p in pts])
    np.testing.assert_allclose(ratio, 2.0)  # one factor for the group
    three = {"front.mass": 1000.0, "middle.mass": 1500.0, "rear.mass": 2000.0}.get
    for p in mc.points(three, ("front", "middle", "rear")):  # every unit of a train
        assert p["middle.mass"] / p["front.mass"] == pytest.approx(1.5)
        assert p["rear.mass"] / p["front.mass"] == pytest.approx(2.0)
    assert MonteCarlo(mc.variables, 500, seed=4).factors() != a


@pytest.mark.parametrize("variables,needle", [
    ({}, "at least one"),
    ({"terrain.mu0": {"normal": 0.0}}, "standard deviation"),
    ({"terrain.mu0": {"normal": 0.5}}, "standard deviation"),
    ({"terrain.mu0": {"uniform": [1.2, 1.1]}}, "low < high"),
    ({"terrain.mu0": {"beta": 1}}, "unknown distribution"),
    ({"terrain.mu0": 0.1}, "give one of"),
])
def test_monte_carlo_refuses_bad_distributions(variables, needle):
    with pytest.raises(ValueError, match=needle):
        MonteCarlo(variables, 10)


def test_robustness_rows_resume_and_belong_to_one_profile(planned, tmp_path):
    """A second run computes nothing; another profile's samples get their own rows."""
    from atvsteer.scenarios.points import run_point
    from atvsteer.scenarios.track_run import load_track, robustness_tasks
    from atvsteer.studies.robustness import run_robustness
    from atvsteer.studies.runner import run_study
    from atvsteer.studies.store import Store

    pr, plan, model, res, ref = planned
    text = ocp_lane_change(60) + """
[track]
margin = 0.05
[robustness]
samples = 2
seed = 5
[robustness.vary]
"terrain.mu0" = { uniform = [0.7, 1.0] }
"""
    path = tmp_path / "t.toml"
    path.write_text(text)
    job = load_track(path)
    tasks = robustness_tasks(job, TrackResult(res, ref, {}))
    rows = run_robustness(tasks, tmp_path / "out", run_point)
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert rows[0]["metrics"]["lqr.in_corridor"] == 1.0
    store = Store(tmp_path / "out" / "robustness.sqlite")
    assert run_study(tasks, store, run_point) == 0  # resumed: nothing to run
    other = dataclasses.replace(ref, gains=ref.gains * 1.01)
    keys = {t["key"] for t in robustness_tasks(job, TrackResult(res, other, {}))}
    assert not keys & store.done()
    store.close()


def test_skid_steering_lqr_corrects_the_track_speed_difference():
    """Single unit: on mu0 30 % lower the LQR follows its profile far closer than open loop."""
    from atvsteer.ocp.solver import solve

    text = ocp_lane_change(40).replace('layout = "articulated"', 'layout = "single"')
    s = parse_scenario(__import__("tomllib").loads(text), "lane")
    pr, tr, _ = problem_from_scenario(s)
    plan = dataclasses.replace(pr, tolerance=pr.tolerance * (1 - MARGIN))
    model = build_model(s.vehicle)
    res = solve(plan, tr, model=model)
    assert res.success
    ref = reference_from(res, plan, model)
    assert ref.steer == "dv_rate" and "dv" in ref.states
    out = track(_with_mu(pr, 0.7), model, ref, strategies=("open_loop", "lqr"))
    e_ref = ref.X[:, ref.states.index("e_y")]

    def tracking_error(run):
        return np.max(np.abs(run["e_y"] - np.interp(run["s_path"], ref.s, e_ref)))

    ol, lqr = (out[k][0] for k in ("open_loop", "lqr"))
    assert tracking_error(lqr) < 0.3 * tracking_error(ol)
    assert out["lqr"][1]["in_corridor"] and not out["open_loop"][1]["in_corridor"]
    assert np.max(np.abs(lqr["dv"])) <= plan.dv_max + 1e-12
