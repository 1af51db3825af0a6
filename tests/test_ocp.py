"""Optimal steering: known optima, transcription agreement, honesty checks."""

import math

import numpy as np
import pytest

from atvsteer.dynamics import build_model, vehicle_from_preset
from atvsteer.dynamics.steady import SteadySolver
from atvsteer.ocp.layouts import ArticulationOptions, SkidOptions
from atvsteer.ocp.path import arc, lane_change, straight
from atvsteer.ocp.problem import Problem
from atvsteer.ocp.solver import OcpResult, SolveOptions, solve
from atvsteer.ocp.transcription import MultipleShooting


def test_straight_path_gives_zero_steering_and_bias(full):
    pr = Problem(full, straight(12.0), 2.0, objective={"slip": 1.0},
                 options=ArticulationOptions(free_bias=True))
    r = solve(pr, MultipleShooting(20))
    assert r.success, r.summary["status"]
    assert np.max(np.abs(r["zeta"])) < 1e-6
    assert np.max(np.abs(r["u_steer_rate"])) < 1e-6
    assert np.max(np.abs(r["u_bias_front"])) < 1e-5
    assert np.max(np.abs(r["u_bias_rear"])) < 1e-5
    assert np.max(np.abs(r["e_y"])) < 1e-6


def test_arc_gives_steady_turning_angle(full):
    # In a tight corridor the optimum on a long arc settles on the circle: its
    # articulation angle is the steady-turning angle of the radius it runs on.
    # (In the default 0.1 m corridor the optimum weaves inside the corridor instead.)
    R = 15.0
    pr = Problem(full, arc(R, 180.0, lead_in=4.0), 2.0, objective={"torque": 1.0},
                 tolerance=0.01)
    r = solve(pr, MultipleShooting(60))
    assert r.success, r.summary["status"]
    steady = SteadySolver(build_model(full), 2.0)
    arc_len = R * math.pi
    mid = (r["s"] > 4.0 + arc_len / 3) & (r["s"] < 4.0 + 2 * arc_len / 3)
    assert mid.sum() >= 10
    for k in np.flatnonzero(mid):
        z_ss = steady.zeta_for_radius(R - r["e_y"][k])
        assert z_ss.status == "ok"
        assert r["zeta"][k] == pytest.approx(z_ss.input, rel=0.01)


def test_one_and_two_radau_steps_per_interval_agree(full):
    pr = Problem(full, lane_change(3.5, 30.0), 2.0)
    runs = {}
    base = None
    for ms in (1, 2):
        runs[ms] = solve(pr, MultipleShooting(30, substeps=ms), baseline=base)
        base = runs[ms].baseline
        assert runs[ms].success, runs[ms].summary["status"]
    f = {ms: r.summary["terms_nlp"]["slip"] for ms, r in runs.items()}
    true = {ms: r.summary["optimal"]["slip"] for ms, r in runs.items()}  # re-simulated
    # the two settings give the same optimum to within their discretisation error, and
    # the NLP's objective is nearer the re-simulation of its own controls with finer
    # steps (measured on 2026-12-18: 6.5 against 1.9, and 0.38 with 4 steps)
    assert abs(true[1] - true[2]) < 1e-3 * true[2]
    assert abs(f[1] - true[1]) > 2 * abs(f[2] - true[2])
    np.testing.assert_allclose(runs[1]["u_steer_rate"], runs[2]["u_steer_rate"], atol=1e-3)
    np.testing.assert_allclose(runs[1]["e_y"], runs[2]["e_y"], atol=2e-3)


def test_lane_change_beats_baseline_and_resimulates(full, tmp_path):
    pr = Problem(full, lane_change(3.5, 30.0), 2.0)
    r = solve(pr, MultipleShooting(40))
    s = r.summary
    assert r.success, s["status"]
    assert s["objective"]["value_resim"] < s["objective"]["value_baseline"]
    assert s["resim_error_m"] < 0.05 * pr.tolerance
    assert s["max_corridor_deviation_m"] <= pr.tolerance * (1 + 1e-6)
    assert s["baseline"]["max_corridor_deviation_m"] <= pr.tolerance
    # warm start from the solution converges at once
    w = solve(pr, MultipleShooting(40), warm_from=r, baseline=r.baseline,
              options=SolveOptions(resimulate=False))
    assert w.summary["success"] and w.summary["iterations"] <= 5
    r.save(tmp_path)
    back = OcpResult.load(tmp_path)
    np.testing.assert_allclose(back["zeta"], r["zeta"], rtol=1e-9, atol=1e-12)
    assert back.summary["resim_error_m"] == pytest.approx(s["resim_error_m"])


def test_failed_solve_is_reported_as_failed(full):
    pr = Problem(full, lane_change(3.5, 30.0), 2.0)
    r = solve(pr, MultipleShooting(20),
              options=SolveOptions(nlp_options={"ipopt.max_iter": 3}, homotopy=False))
    assert not r.success
    assert "did not converge" in r.summary["status"]
    # its figures do not call the last iterate optimal
    from atvsteer.ocp.plots import plot_ocp_controls, plot_ocp_path, plot_ocp_slip

    for fig in (plot_ocp_path(r, pr.path, pr.tolerance), plot_ocp_controls(r),
                plot_ocp_slip(r)):
        labels = [t.get_text() for ax in fig.axes if ax.get_legend()
                  for t in ax.get_legend().get_texts()]
        assert any("not converged (last iterate)" in x for x in labels), labels
        assert not any("optimal" in x for x in labels), labels
    assert r.summary["solver_status"] == "Maximum_Iterations_Exceeded"
    assert r.summary["iterations"] == 3


def test_fatrop_agrees_with_ipopt(full):
    pr = Problem(full, lane_change(3.5, 30.0), 2.0)
    ri = solve(pr, MultipleShooting(20), options=SolveOptions(resimulate=False))
    rf = solve(pr, MultipleShooting(20), baseline=ri.baseline,
               options=SolveOptions(solver="fatrop", resimulate=False))
    assert ri.success
    assert rf.summary["objective"]["value_nlp"] == pytest.approx(
        ri.summary["objective"]["value_nlp"], rel=1e-6)
    np.testing.assert_allclose(rf["zeta"], ri["zeta"], atol=1e-5)


def test_weighted_objective_and_free_speed(full):
    pr = Problem(full, lane_change(3.5, 30.0), 2.0, objective={"slip": 1.0, "time": 0.5},
                 options=ArticulationOptions(free_speed=True, speed_bounds=(1.5, 2.5)))
    r = solve(pr, MultipleShooting(20))
    assert r.success, r.summary["status"]
    assert r.summary["objective"]["name"] == "slip+0.5*time"
    assert np.all(r["u_speed"] >= 1.5 - 1e-9) and np.all(r["u_speed"] <= 2.5 + 1e-9)
    assert r.summary["objective"]["value_resim"] < r.summary["objective"]["value_baseline"]


def test_homotopy_is_tried_after_a_failed_cold_solve(full):
    pr = Problem(full, lane_change(3.5, 30.0), 2.0)
    r = solve(pr, MultipleShooting(20),
              options=SolveOptions(nlp_options={"ipopt.max_iter": 2}, resimulate=False))
    starts = [a["start"] for a in r.summary["attempts"]]
    assert starts[:2] == ["baseline", "baseline, eps_v x 10"]
    assert not r.success


def test_problem_validation(full):
    with pytest.raises(ValueError, match="objective"):
        Problem(full, straight(5.0), 2.0, objective={"fuel": 1.0})
    single = vehicle_from_preset("full_size", "single")
    with pytest.raises(ValueError, match="the single layout takes SkidOptions, not "
                                         "ArticulationOptions"):
        Problem(single, straight(5.0), 2.0, options=ArticulationOptions(free_bias=True))
    with pytest.raises(ValueError, match="eps_max"):
        Problem(single, straight(5.0), 2.0, options=SkidOptions(eps_max=1.0))
    with pytest.raises(ValueError, match="tracks"):
        Problem(vehicle_from_preset("full_size", "single", front={"drive": "differential"}),
                straight(5.0), 2.0)
    with pytest.raises(ValueError, match="speed_bounds"):
        Problem(full, straight(5.0), 2.0, options=ArticulationOptions(free_speed=True))


def test_terminal_on_path_ends_in_the_target_lane(full):
    # free end: the slip optimum of the lane change ends at the corridor's edge; with
    # terminal = "on_path" it must end on the path, heading along it, and still be
    # confirmed by the re-simulation
    path = lane_change(3.5, 30.0)
    free = solve(Problem(full, path, 2.0), MultipleShooting(30))
    on = solve(Problem(full, path, 2.0, terminal="on_path"), MultipleShooting(30))
    assert free.success and on.success, (free.summary["status"], on.summary["status"])
    assert abs(free.summary["final_e_y_m"]) > 0.05
    assert abs(on["e_y"][-1]) < 1e-8 and abs(on["e_psi"][-1]) < 1e-8
    assert on.summary["final_e_y_m"] == pytest.approx(0.0, abs=1e-8)
    _, e_end = path.to_frenet(on.resim["x_front"][-1:], on.resim["y_front"][-1:])
    assert abs(e_end[0]) < on.summary["resim_limit_m"]
    # the end condition costs something: never cheaper than the free end
    assert on.summary["objective"]["value_nlp"] >= free.summary["objective"]["value_nlp"] - 1e-9
    assert on.summary["baseline_in_corridor"] and on.summary["optimal_in_corridor"]


def test_unknown_terminal_is_refused(full):
    with pytest.raises(ValueError, match="terminal"):
        Problem(full, lane_change(3.5, 30.0), 2.0, terminal="parked")


def test_a_reused_nlp_solves_the_problem_it_is_given(full):
    # build for one terrain, solve another through the same NLP: the answer must be the
    # other terrain's optimum (a fresh build gives it), not the first one's
    import dataclasses

    path = lane_change(3.5, 30.0)
    pa = Problem(full, path, 2.0)
    T = MultipleShooting(20).build(pa)
    slick = dataclasses.replace(full, terrain=dataclasses.replace(full.terrain, mu0=0.45))
    pb = Problem(slick, path, 2.0, tolerance=0.15)
    reused = solve(pb, transcribed=T, options=SolveOptions(resimulate=False))
    fresh = solve(pb, MultipleShooting(20), options=SolveOptions(resimulate=False))
    own = solve(pa, transcribed=T, options=SolveOptions(resimulate=False))
    assert reused.success and fresh.success and own.success
    f = {k: r.summary["terms_nlp"]["slip"] for k, r in
         (("reused", reused), ("fresh", fresh), ("own", own))}
    assert f["reused"] == pytest.approx(f["fresh"], rel=1e-6)
    assert abs(f["reused"] - f["own"]) > 0.01 * f["own"]
    assert np.max(np.abs(reused["e_y"])) <= 0.15 + 1e-9  # the given problem's corridor
    assert np.max(np.abs(reused["e_y"])) > 0.1 + 1e-3
    assert T.solvers  # the solver was built once and shared
    with pytest.raises(ValueError, match="node grid"):
        solve(Problem(full, lane_change(3.5, 40.0), 2.0), transcribed=T)


def test_a_used_model_pickles():
    import pickle

    from atvsteer.dynamics import ramp_hold, simulate

    m = build_model(vehicle_from_preset("scale_model", "articulated"))
    r1 = simulate(m, ramp_hold(m, 0.2, 0.05), 1.0, 0.1)
    assert m.cache
    m2 = pickle.loads(pickle.dumps(m))
    r2 = simulate(m2, ramp_hold(m2, 0.2, 0.05), 1.0, 0.1)
    np.testing.assert_array_equal(r1["x_front"], r2["x_front"])


def test_a_reused_nlp_runs_the_given_problems_differential_bias(full):
    # a bias is a model input, not a parameter: the reused NLP must take it from the
    # problem it solves, not from the vehicle it was built for
    import dataclasses

    path = lane_change(3.5, 30.0)
    T = MultipleShooting(20).build(Problem(full, path, 2.0))
    biased = dataclasses.replace(full, front=dataclasses.replace(full.front, bias=0.05))
    pb = Problem(biased, path, 2.0)
    reused = solve(pb, transcribed=T, options=SolveOptions(resimulate=False))
    fresh = solve(pb, MultipleShooting(20), options=SolveOptions(resimulate=False))
    assert reused.success and fresh.success
    assert np.allclose(reused["u_bias_front"], 0.05)
    F = reused["F_front_right"] - reused["F_front_left"]
    assert np.allclose(F / (full.front.mass * full.terrain.gravity), 0.05, atol=1e-6)
    assert reused.summary["terms_nlp"]["slip"] == pytest.approx(
        fresh.summary["terms_nlp"]["slip"], rel=1e-6)


def test_codesign_is_at_least_as_good_as_the_best_grid_point(full):
    # the front bias as a static NLP variable, against a grid of fixed biases: the
    # co-designed optimum must be no worse than the best grid point, and within one grid
    # spacing of it
    import dataclasses

    path = lane_change(3.5, 30.0)
    grid = (-0.05, 0.0, 0.05)
    slip = {}
    for b in grid:
        vb = dataclasses.replace(full, front=dataclasses.replace(full.front, bias=b))
        r = solve(Problem(vb, path, 2.0), MultipleShooting(20),
                  options=SolveOptions(resimulate=False))
        assert r.success
        slip[b] = r.summary["terms_nlp"]["slip"]
    cd = solve(Problem(full, path, 2.0, design={"front.bias": (-0.05, 0.05)}),
               MultipleShooting(20))
    assert cd.success, cd.summary["status"]
    best = min(slip, key=slip.get)
    assert cd.summary["terms_nlp"]["slip"] <= slip[best] * (1 + 1e-6)
    assert abs(cd.summary["design"]["front.bias"] - best) <= 0.05
    # the optimum is applied in the outputs and in the re-simulation
    assert np.allclose(cd["u_bias_front"], cd.summary["design"]["front.bias"])
    assert cd.summary["resim_error_m"] < cd.summary["resim_limit_m"]
    with pytest.raises(ValueError, match="not a design variable"):
        Problem(full, path, 2.0, design={"front.colour": (0.0, 1.0)})
    with pytest.raises(ValueError, match="split"):
        Problem(full, path, 2.0, design={"drivetrain.torque_split": (0.3, 0.7)})


def _double_lane_change():
    """3.5 m over 25 m and back (the held-out case of issue 11)."""
    from atvsteer.ocp.path import Path

    a, b = lane_change(3.5, 25.0), lane_change(-3.5, 25.0)
    return Path.from_curvature(np.concatenate([a.s, a.s[-1] + b.s[1:]]),
                               np.concatenate([a.kappa, b.kappa[1:]]),
                               description={"kind": "double_lane_change"})


@pytest.mark.slow
@pytest.mark.parametrize("path", ["lane_change", "double_lane_change"])
def test_fine_grids_converge(full, path):
    """N = 400: the lane change and the double lane change converge from the baseline.

    Measured (compiled stage code, 2026-12-13): the double lane change takes 16, 16, 20
    and 18 iterations at N = 50, 100, 200, 400 (2.5 s of IPOPT at N = 400), all cold (no
    mesh continuation or homotopy needed).
    """
    p = lane_change(3.5, 30.0) if path == "lane_change" else _double_lane_change()
    pr = Problem(full, p, 2.0)
    res = solve(pr, MultipleShooting(400))
    assert res.success, res.summary["status"]
    assert [a["start"] for a in res.summary["attempts"]] == ["baseline"]  # cold
    assert res.summary["iterations"] < 60
    assert res.summary["optimal_in_corridor"]


def test_ground_over_the_whole_path_is_the_vehicle_on_that_ground(full):
    """Exact identity: a patch covering the path gives the optimum of the vehicle with it."""
    import dataclasses

    from atvsteer.dynamics.params import vehicle_with
    from atvsteer.ocp.disturbance import Patch

    pr = Problem(full, lane_change(3.5, 30.0), 2.0)
    on_patch = dataclasses.replace(pr, patches=(Patch(0.0, 99.0, {"terrain.mu0": 0.6}),))
    on_vehicle = dataclasses.replace(pr, vehicle=vehicle_with(full, {"terrain.mu0": 0.6}))
    a, b = solve(on_patch, MultipleShooting(30)), solve(on_vehicle, MultipleShooting(30))
    assert a.success and b.success
    np.testing.assert_array_equal(a.nlp_solution["x"], b.nlp_solution["x"])
    for run in ("baseline", "resim"):
        ra, rb = getattr(a, run), getattr(b, run)
        np.testing.assert_array_equal(ra["slip_power"], rb["slip_power"])
    assert a.summary["slip_energy_J"] == b.summary["slip_energy_J"]


def test_ground_on_part_of_the_path_is_driven_by_the_nlp_and_the_resimulation_alike(full):
    import dataclasses

    from atvsteer.ocp.disturbance import Patch

    pr = Problem(full, lane_change(3.5, 30.0), 2.0)
    ice = dataclasses.replace(pr, patches=(Patch(8.0, 16.0, {"terrain.mu0": 0.45}),))
    r, r0 = solve(ice, MultipleShooting(40)), solve(pr, MultipleShooting(40))
    s = r.summary
    assert r.success, s["status"]
    # the re-simulation drives the patch too: on the nominal ground it leaves the nodes
    assert s["resim_error_m"] < 0.05 * pr.tolerance
    assert s["slip_energy_J"] < 0.95 * r0.summary["slip_energy_J"]  # less grip, less slip
    assert s["baseline"]["slip"] < 0.95 * r0.summary["baseline"]["slip"]
    # the slip power jumps where the ground changes (a node sits on each patch end)
    k = int(np.flatnonzero(np.isclose(r["s"], 8.0))[0])
    assert r["slip_power"][k] < 0.8 * np.interp(r["t"][k] - 1e-6, r.resim.t,
                                                r.resim["slip_power"])


def test_codesign_on_known_ground(full):
    import dataclasses

    from atvsteer.ocp.disturbance import Patch

    pr = Problem(full, lane_change(3.5, 30.0), 2.0, design={"front.bias": (-0.1, 0.1)},
                 patches=(Patch(8.0, 16.0, {"terrain.mu0": 0.45}),))
    r = solve(pr, MultipleShooting(20))
    assert r.success, r.summary["status"]
    assert -0.1 <= r.summary["design"]["front.bias"] <= 0.1
    assert r.summary["resim_error_m"] < 0.05 * pr.tolerance
    flat = solve(dataclasses.replace(pr, patches=()), MultipleShooting(20))
    assert r.summary["slip_energy_J"] != pytest.approx(flat.summary["slip_energy_J"], rel=1e-3)


def _on_slope(vehicle, **ground):
    import dataclasses

    from atvsteer.dynamics.ground import GroundParams

    return dataclasses.replace(vehicle, ground=GroundParams(**ground))


def test_optimum_on_a_side_slope_resimulates_on_the_full_model(full):
    """The stage points' pose from the path's pose: the nodes equal the re-simulation of
    the controls in the ground frame on the slope (docs/model.md section 4a)."""
    pr = Problem(_on_slope(full, cross_slope=12.0, grade=-3.0), lane_change(3.5, 30.0), 2.0)
    r = solve(pr, MultipleShooting(40))
    assert r.success, r.summary["status"]
    assert r.summary["resim_error_m"] < 1e-3
    level = solve(Problem(full, lane_change(3.5, 30.0), 2.0), MultipleShooting(40))
    # the slope costs slip: the tracks hold the vehicle against the pull along the ground
    assert r.summary["optimal"]["slip"] > 1.5 * level.summary["optimal"]["slip"]
    assert r.summary["optimal"]["peak_load_transfer"] > 0.2
    assert "peak_load_transfer" not in level.summary["optimal"]


def test_load_transfer_bound_holds_and_rebinds(full):
    """max_load_transfer bounds every unit's ratio at every stage point; rebinding moves
    the bound, and a problem without it is refused by a transcription with it."""
    from atvsteer.ocp.transcription import MultipleShooting as MS

    v = _on_slope(full, cross_slope=15.0)
    free = solve(Problem(v, lane_change(3.5, 30.0), 2.0), MS(40))
    assert free.success
    peak = free.summary["optimal"]["peak_load_transfer"]
    limit = peak - 0.004
    pr = Problem(v, lane_change(3.5, 30.0), 2.0, max_load_transfer=limit)
    T = MS(40).build(pr)
    r = solve(pr, transcribed=T)
    assert r.success, r.summary["status"]
    assert r.summary["optimal"]["peak_load_transfer"] < peak
    # the bound at the stage points: the re-simulated run may pass it by its own error
    assert r.summary["optimal"]["peak_load_transfer"] <= limit + 1e-3
    assert r.summary["optimal"]["slip"] >= free.summary["optimal"]["slip"] * (1 - 1e-6)
    looser = T.rebind(Problem(v, lane_change(3.5, 30.0), 2.0, max_load_transfer=0.9))
    rows = looser._ltr_rows()
    assert rows.size and np.all(looser.ubg[rows] == 0.9) and np.all(T.ubg[rows] == limit)
    with pytest.raises(ValueError, match="max_load_transfer"):
        T.rebind(Problem(v, lane_change(3.5, 30.0), 2.0))
    with pytest.raises(ValueError, match="max_load_transfer"):
        Problem(v, lane_change(3.5, 30.0), 2.0, max_load_transfer=1.0)
