"""Model-predictive steering (closedloop.mpc), its disturbances and the ``atvsteer mpc`` command.

The case: the full-size lane change, a 20-interval horizon (the default 40 is the
benchmark's, ``benchmarks/bench_mpc.py``), on a plant 15 % heavier than the plan model
with a mu0 = 0.45 patch and measurement noise.
"""

import dataclasses
import filecmp

import numpy as np
import pytest
from conftest import lane_change_optimum
from test_hostile import assert_refused, run_cli
from texts import ocp_lane_change

from atvsteer.closedloop.metrics import tracking_metrics
from atvsteer.closedloop.mpc import MpcOptions, _shift_lam_g, _shift_lam_x, run_mpc
from atvsteer.dynamics.model import build_model
from atvsteer.dynamics.params import vehicle_with
from atvsteer.ocp.disturbance import Disturbance, Patch
from atvsteer.ocp.solver import run_metrics, solve

FAST = MpcOptions(intervals=20)
DIST = Disturbance((Patch(8.0, 16.0, {"terrain.mu0": 0.45}),), {"e_y": 0.005, "e_psi": 0.002},
                   seed=0)
MPC_TABLE = """
[mpc]
intervals = 20
[track.truth]
"front.mass" = 6267.5
"rear.mass" = 6267.5
[disturbance]
seed = 0
noise = { e_y = 0.005 }
[[disturbance.patches]]
start = 8.0
end = 16.0
"terrain.mu0" = 0.45
"""


@pytest.fixture(scope="module")
def case():
    pr, _, model, nom = lane_change_optimum(60)
    v = pr.vehicle
    truth = dataclasses.replace(pr, vehicle=vehicle_with(v, {"front.mass": 1.15 * v.front.mass,
                                                             "rear.mass": 1.15 * v.rear.mass}))
    run = run_mpc(pr, model, nom, FAST, truth=truth, disturbance=DIST)
    return pr, truth, model, nom, run


def test_mpc_keeps_the_disturbed_plant_in_the_corridor(case):
    pr, truth, _, nom, r = case
    met = tracking_metrics(r.run, truth)
    assert r.success and met["reached_end"]
    assert met["in_corridor"], met["max_abs_e_y_m"]
    # the plant is heavier and crosses a slippery patch: more slip than the plan's optimum,
    # but the MPC still steers near it (pure pursuit pays 3.5 times the nominal slip here)
    s_nom = run_metrics(nom.resim, pr, pr.vehicle.total_weight)["slip"]
    assert s_nom < met["slip"] < 1.5 * s_nom
    assert r.summary["steps"] == len(r.steps) >= 140
    assert r.summary["fallbacks"] <= 0.1 * len(r.steps)
    for rec in r.steps:
        assert {"status", "iterations", "solve_s", "step_s", "violation", "fallback"} <= set(rec)
        assert rec["fallback"] or rec["violation"] <= 1e-2


@pytest.mark.slow
def test_same_seed_same_run(case):
    pr, truth, model, nom, r = case
    again = run_mpc(pr, model, nom, FAST, truth=truth, disturbance=DIST)
    assert np.array_equal(again.run["e_y"], r.run["e_y"])
    strip = [{k: v for k, v in s.items() if not k.endswith("_s")} for s in r.steps]
    assert strip == [{k: v for k, v in s.items() if not k.endswith("_s")} for s in again.steps]


def test_a_failed_step_falls_back_to_the_previous_plan_and_says_so(case, monkeypatch):
    pr, truth, model, nom, _ = case
    from atvsteer.closedloop import mpc as mpc_mod

    mpc = mpc_mod.Mpc(pr, model, nom, FAST)
    x0 = mpc.state_vector(0.0, 0.0, {"vx": 2.0, "vy": 0.0, "r": 0.0, "zeta": 0.0,
                                     "zeta_rate": 0.0}, {})
    u0, rec = mpc.plan(0.0, x0)
    assert not rec["fallback"]
    plan_U = mpc.prev[2]
    monkeypatch.setattr(mpc_mod, "STEP_VIOLATION", -1.0)  # every answer counts as failed
    s1 = 1.5 * mpc.h
    u1, rec = mpc.plan(s1, x0)
    assert rec["fallback"] and rec["status"]  # said so, with the solver's status
    assert np.array_equal(u1, plan_U[1])  # the previous plan's controls at s1
    assert mpc.prev[0] == 0.0  # the failed answer did not replace the plan


def test_shifted_multipliers_keep_their_blocks(case):
    pr, _, model, nom, _ = case
    from atvsteer.closedloop.mpc import Mpc

    T = Mpc(pr, model, nom, FAST).T
    lx = np.arange(T.nlp["x"].numel(), dtype=float)
    lg = np.arange(T.nlp["g"].numel(), dtype=float)
    assert np.array_equal(_shift_lam_x(T, lx, 0), lx)
    assert np.array_equal(_shift_lam_g(T, lg, 0), lg)
    one = _shift_lam_x(T, lx, 1)
    assert np.array_equal(one[:T.nb], lx[T.nb:2 * T.nb])  # interval 1 moved to 0
    g1 = _shift_lam_g(T, lg, 1)
    assert np.array_equal(g1[T.nxo:2 * T.nxo], lg[T.nxo:2 * T.nxo])  # the start rows stay


def test_the_soft_corridor_costs_nothing_inside_and_grows_outside(case):
    pr, _, model, nom, _ = case
    import casadi as ca

    from atvsteer.closedloop.mpc import Mpc

    mpc = Mpc(pr, model, nom, FAST)
    T = mpc.T
    hrow = ca.MX.sym("h", 1, T.N)
    cost = ca.Function("c", [T.nlp["x"], hrow], [T.extra_cost(T.nlp["x"], hrow)])
    X, U, V = np.zeros((T.N + 1, T.nxo)), np.zeros((T.N, T.nuc)), np.zeros((T.N, T.npts, T.npt))
    k = T.layout.index("e_y")
    X[:, k] = 0.5 * T.soft_limit
    h, _ = mpc.window_grid(0.0)
    assert float(cost(T.pack(X, U, V), h)) == 0.0
    X[3, k] = 1.5 * T.soft_limit
    assert float(cost(T.pack(X, U, V), h)) == pytest.approx(T.soft_weight * 0.5**2)
    # a node at the end of a shrunk interval (past the path's end) counts as little
    h[2] *= 1e-3
    assert float(cost(T.pack(X, U, V), h)) == pytest.approx(T.soft_weight * 0.5**2 * 1e-3)


def test_the_measurement_gain_pulls_noisy_states_towards_the_plans_prediction(case):
    from atvsteer.closedloop.mpc import Mpc

    pr, _, model, nom, _ = case
    full, half = (Mpc(pr, model, nom, dataclasses.replace(FAST, measurement_gain=g))
                  for g in (1.0, 0.5))
    T = half.T
    x0 = half.state_vector(0.0, 0.0, {"vx": 2.0, "vy": 0.0, "r": 0.0, "zeta": 0.0,
                                      "zeta_rate": 0.0}, {})
    assert np.array_equal(half.estimate(0.0, x0), x0)  # no plan yet: the measurement
    half.plan(0.0, x0)
    full.prev = half.prev
    s0 = 0.3
    sp, X = half.prev[0], half.prev[1]
    pred = np.array([np.interp(s0, sp + half.h * np.arange(T.N + 1), X[:, k])
                     for k in range(T.nxo)])
    meas = pred + 0.01
    meas[T.layout.index("t")] = 0.0
    est = half.estimate(s0, meas)
    for k, name in enumerate(T.layout.states):
        expect = pred[k] + 0.005 if name in ("e_y", "e_psi", "vx", "vy", "r", "zeta",
                                             "zeta_rate") else meas[k]
        assert est[k] == pytest.approx(expect, abs=1e-12), name
    assert np.array_equal(full.estimate(s0, meas), meas)


def test_the_window_shrinks_at_the_paths_end_and_keeps_its_end_condition(case):
    import dataclasses

    from atvsteer.closedloop.mpc import END_SHARE, Mpc

    pr, _, model, nom, _ = case
    mpc = Mpc(pr, model, nom, FAST)
    T, L = mpc.T, pr.path.length
    h, pts = mpc.window_grid(0.0)  # the whole window ahead of the end: equal intervals
    np.testing.assert_allclose(h, mpc.horizon / T.N)
    s0 = L - 2.5 * mpc.h  # two and a half intervals before the end
    h, pts = mpc.window_grid(s0)
    np.testing.assert_allclose(h[:3], [mpc.h, mpc.h, 0.5 * mpc.h])
    np.testing.assert_allclose(h[3:], END_SHARE * mpc.h)
    assert np.all(np.diff(pts.ravel()) > 0) and pts[2, -1] == pytest.approx(L)
    assert mpc.bounds(s0)[0] is mpc.lbx  # a free end: the bounds of every window
    ends = Mpc(dataclasses.replace(pr, terminal="on_path"), model, nom, FAST)
    lbx, ubx = ends.bounds(s0)
    for name in ("e_y", "e_psi"):
        i = T.N * T.nb + T.layout.index(name)
        assert lbx[i] == ubx[i] == 0.0
    lbx0, ubx0 = ends.bounds(0.0)  # the end out of reach: the window's own hard bound
    i = T.N * T.nb + T.layout.index("e_y")
    assert lbx0[i] < 0 < ubx0[i] and lbx0 is ends.lbx
    # the first interval's states are free (the measurement), its controls bounded
    j = T.nxo + T.controls.index("steer_rate")
    assert mpc.lbx[j] == T.lbx[j] and mpc.ubx[j] == T.ubx[j] and np.isfinite(mpc.ubx[j])
    assert np.all(np.isinf(mpc.lbx[:T.nxo]))


def test_bad_mpc_options():
    for kw, needle in [({"mode": "fast"}, "mode"), ({"sample": 0.0}, "sample"),
                       ({"measurement_gain": 1.5}, "measurement_gain"),
                       ({"intervals": 2}, "intervals"), ({"qp": "nope"}, "qp"),
                       ({"margin": 0.8}, "margin")]:
        with pytest.raises(ValueError, match=needle):
            MpcOptions(**kw)


def test_mpc_command_writes_the_same_files_twice(tmp_path, capsys):
    # the lane change at half its length and offset, its patch with it (the same
    # command and files as the full case, on half the samples)
    text = ocp_lane_change(30).replace("offset = 3.5\nlength = 30.0", "offset = 1.75\n"
                                       "length = 15.0") + MPC_TABLE.replace(
        "start = 8.0\nend = 16.0", "start = 4.0\nend = 8.0")
    assert "length = 15.0" in text and "end = 8.0" in text
    code, lines = run_cli(tmp_path, capsys, "mpc", text, out="a")
    assert code == 0, lines
    code, lines = run_cli(tmp_path, capsys, "mpc", text, out="b")
    assert code == 0, lines
    names = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert {"mpc.csv", "steps.csv", "summary.json", "mpc.png", "timing.csv", "optimal"} <= \
        set(names)
    same = [n for n in names if n not in ("timing.csv", "timing.json", "optimal", "mpc.png")]
    match, mismatch, errors = filecmp.cmpfiles(tmp_path / "a", tmp_path / "b", same,
                                               shallow=False)
    assert not mismatch and not errors, mismatch


@pytest.mark.parametrize("extra,needle", [
    ("[mpc]\nmode = 'fast'\n", "mpc.mode"),
    ("[mpc]\nintervals = 1000\n", "mpc.intervals"),
    ("[mpc]\nhorizon = -1.0\n", "mpc.horizon"),
    ("[mpc]\nsampel = 0.1\n", "mpc.sampel"),
    ("[mpc]\nmeasurement_gain = 0.0\n", "mpc.measurement_gain"),
    ("[mpc]\n[disturbance]\nnoise = { speed = 0.1 }\n", "disturbance.noise.speed"),
    ("[mpc]\n[[disturbance.patches]]\nstart = 1.0\nend = 2.0\n\"terrain.mu9\" = 0.4\n",
     "disturbance.patches[0].terrain.mu9"),
    ("[mpc]\n[[disturbance.patches]]\nstart = 3.0\nend = 2.0\n\"terrain.mu0\" = 0.4\n",
     "start < end"),
    ("[mpc]\n[[disturbance.patches]]\nstart = 1.0\nend = 2.0\n\"terrain.mu0\" = -0.4\n",
     "mu0 = -0.4"),
    ("[mpc]\n[[disturbance.patches]]\nend = 2.0\nspeed = 0.9\n", "patches[0].start"),
    ("[mpc]\n[[disturbance.patches]]\nstart = 1.0\nend = 2.0\nspeed = 9.0\n", "speed"),
])
def test_bad_mpc_scenarios_are_refused_in_one_line(tmp_path, capsys, extra, needle):
    assert_refused(tmp_path, capsys, "mpc", ocp_lane_change(60) + extra, needle)


def test_joint_noise_on_a_vehicle_without_a_joint_is_refused(tmp_path, capsys):
    text = ocp_lane_change(60).replace('layout = "articulated"', 'layout = "single"')
    assert_refused(tmp_path, capsys, "mpc", text + "[mpc]\n[disturbance]\n"
                   "noise = { zeta = 0.01 }\n", "disturbance.noise.zeta: the single vehicle")


def test_mpc_needs_its_table(tmp_path, capsys):
    assert_refused(tmp_path, capsys, "mpc", ocp_lane_change(60), "missing required table [mpc]")


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["converged", "rti"])
@pytest.mark.parametrize("layout", ["single", "coupled"])
def test_every_layout_is_steered_by_mpc(layout, mode):
    from atvsteer.dynamics import vehicle_from_preset
    from atvsteer.ocp.path import lane_change
    from atvsteer.ocp.problem import Problem
    from atvsteer.ocp.transcription import MultipleShooting

    v = vehicle_from_preset("full_size", layout)
    model = build_model(v)
    pr = Problem(v, lane_change(3.5, 30.0), 2.0, tolerance=0.1)
    nom = solve(pr, MultipleShooting(60), model=model)
    assert nom.success
    r = run_mpc(pr, model, nom, dataclasses.replace(FAST, mode=mode))
    met = tracking_metrics(r.run, pr)
    assert r.success and met["in_corridor"], met["max_abs_e_y_m"]
    assert f"u_{'dv_rate'}" in r.run.columns  # the skid-steering control, applied
    if mode == "rti":  # the converged mode falls back on the coupled vehicle's first
        assert r.summary["fallbacks"] == 0  # 8 m at max_iter 6 (closedloop.md)


@pytest.mark.slow
def test_rti_mode_keeps_the_corridor(case):
    pr, truth, model, nom, _ = case
    r = run_mpc(pr, model, nom, dataclasses.replace(FAST, mode="rti"), truth=truth,
                disturbance=DIST)
    met = tracking_metrics(r.run, truth)
    assert r.success and met["in_corridor"], met["max_abs_e_y_m"]
    assert r.summary["mean_iterations"] < 2  # one SQP iteration a sample (and recoveries)
    assert r.summary["fallbacks"] == 0
    # every step after the start-up fed back on a window prepared at the step before
    assert all(abs(st["window_s"] - st["s"]) <= 0.05 * (r.summary["horizon_m"] / 20)
               for st in r.steps[1:])


@pytest.mark.parametrize("command", ["mpc", "track"])
def test_a_failed_plan_writes_its_diagnostics_and_exits_1(tmp_path, capsys, command):
    import json

    text = ocp_lane_change(60).replace('objective = "slip"',
                                       'objective = "slip"\nmax_iter = 1') + MPC_TABLE
    code, lines = run_cli(tmp_path, capsys, command, text)
    assert code == 1
    errors = [line for line in lines if line.startswith("error:")]
    assert len(errors) == 1 and "the planning solve failed" in errors[0], lines
    assert "Traceback" not in " ".join(lines)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["success"] is False
    assert (tmp_path / "out" / "optimal" / "solution.csv").exists()
