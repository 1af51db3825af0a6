"""``atvsteer compare``: every layout on one task, rows never dropped, reasons checked."""

import csv

import numpy as np
import pytest
from test_hostile import assert_refused, run_cli

LANE = """
preset = "full_size"
speed = 2.0
[path]
kind = "lane_change"
offset = 3.5
length = 30.0
[ocp]
objective = "slip"
intervals = 20
[compare]
layouts = ["articulated", "single"]
"""

UTURN = """
preset = "scale_model"
speed = 0.2
[path]
kind = "uturn"
radius = 2.0
lead_in = 0.5
lead_out = 0.5
[ocp]
objective = "slip"
tolerance = 0.02
intervals = 30
[compare]
layouts = ["coupled_tracks", "single"]
"""


def _rows(out):
    with open(out / "compare.csv") as fh:
        return list(csv.DictReader(fh))


def test_compare_writes_table_figures_and_winners(tmp_path, capsys):
    code, lines = run_cli(tmp_path, capsys, "compare", LANE)
    assert code == 0, lines
    out = tmp_path / "out"
    for f in ("compare.csv", "compare.md", "summary.json", "compare_paths.png",
              "compare_controls.png", "compare_forces.png", "compare_slip.png"):
        assert (out / f).exists(), f
    rows = _rows(out)
    assert [(r["layout"], r["kind"]) for r in rows] == [
        ("articulated", "optimal"), ("articulated", "baseline"), ("single", "optimal"),
        ("single", "baseline")]
    assert all(r["status"] == "ok" and r["in_corridor"] == "True" for r in rows)
    by = {(r["layout"], r["kind"]): r for r in rows}
    for lay in ("articulated", "single"):  # each optimum at most its own baseline
        assert float(by[lay, "optimal"]["slip_energy_per_weight_m"]) <= float(
            by[lay, "baseline"]["slip_energy_per_weight_m"])
    # the articulated vehicle has no force difference between its tracks
    assert float(by["articulated", "optimal"]["peak_dF_FG"]) < 1e-6
    assert float(by["single", "optimal"]["peak_dF_FG"]) > 0.05
    md = (out / "compare.md").read_text()
    assert "Winner per metric" in md and "Does the articulated vehicle still win" in md


def test_a_row_whose_baseline_fails_is_still_attempted(tmp_path, capsys, monkeypatch):
    """The coupled vehicle with a skid-steered rear on the scale-model U-turn of 2 m.

    Steady turns down to R = 0.99 m exist for it (eps 1.8, hitch 56.9 deg: the steady
    search over the whole hitch range finds them), so the row is solved, not skipped.
    Its baseline spins out of the path, so the optimiser starts from the kinematic
    guess, and what the row says is what the optimiser said.
    """
    from atvsteer.scenarios import cli_compare

    gifs = []  # what --animate would draw (the drawing: tests/test_animation.py)
    monkeypatch.setattr(cli_compare, "write_animation",
                        lambda out, runs, vehicles, **kw: gifs.append(sorted(runs)))
    code, lines = run_cli(tmp_path, capsys, "compare", UTURN, extra=["--animate"])
    rows = {(r["layout"], r["kind"]): r for r in _rows(tmp_path / "out")}
    opt, base = rows["coupled_tracks", "optimal"], rows["coupled_tracks", "baseline"]
    # a failed solve's last iterate is not shown as an optimum (named as in the figures)
    assert gifs == [sorted(["single", "coupled_tracks" if opt["status"] == "ok" else
                            "coupled_tracks (no solution: the solver stopped here)"])], gifs
    assert opt["guess"] == "kinematic"
    assert base["status"] == "not_converged" and "did not drive the whole path" in base["reason"]
    if opt["status"] != "ok":
        assert ("IPOPT" in opt["reason"] or "solver" in opt["reason"]), opt["reason"]
        assert "the smallest steady turn found has R = 0.9276 m" in opt["reason"]
        assert any(f"coupled_tracks: {opt['status']}" in line for line in lines)
    assert rows["single", "optimal"]["status"] == "ok"
    assert code == (1 if opt["status"] == "not_converged" else 0), lines


def test_kinematic_reach_is_checked_per_layout(tmp_path, capsys):
    text = LANE.replace('kind = "lane_change"\noffset = 3.5\nlength = 30.0',
                        'kind = "uturn"\nradius = 4.0').replace(
        'layouts = ["articulated", "single"]', 'layouts = ["articulated"]')
    code, _ = run_cli(tmp_path, capsys, "compare", text)
    assert code == 0
    row = _rows(tmp_path / "out")[0]
    assert row["status"] == "infeasible" and "smallest turning radius" in row["reason"]


@pytest.mark.parametrize("old,new,needle", [
    ('layouts = ["articulated", "single"]', 'layouts = ["articulated", "tank"]',
     "compare.layouts"),
    ('layouts = ["articulated", "single"]', "layouts = []", "compare.layouts"),
    ('layouts = ["articulated", "single"]', 'layouts = ["single", "single"]', "twice"),
    ('layouts = ["articulated", "single"]', 'layout = ["single"]', "compare.layout"),
    ("[compare]", '[rear]\ndrive = "free"\n[compare]', "rear.drive"),
    ('preset = "full_size"', 'layout = "single"\npreset = "full_size"', "layout"),
    ("intervals = 20", "intervals = 20\neps_max = 0.5", "ocp.eps_max"),
    ("intervals = 20", "intervals = 20\nhitch_max = -1.0", "ocp.hitch_max"),
    ("intervals = 20", "intervals = 20\neps_rate_max = 0.0", "ocp.eps_rate_max"),
])
def test_compare_bad_input(tmp_path, capsys, old, new, needle):
    assert_refused(tmp_path, capsys, "compare", LANE.replace(old, new), needle)


@pytest.mark.slow
@pytest.mark.parametrize("case", ["compare_lane_change", "compare_turn90", "compare_uturn"])
def test_acceptance_every_layout_converges_or_says_why(case):
    from atvsteer.ocp.compare import compare
    from atvsteer.scenarios.compare_run import load_comparison
    from atvsteer.scenarios.paper import CASES

    problems, tr, options = load_comparison(CASES / f"{case}.toml")
    cmp = compare(problems, tr, options)
    for r in cmp.rows:
        if r["kind"] != "optimal":
            continue
        assert r["status"] in ("ok", "infeasible"), (r["layout"], r["status"], r["reason"])
        if r["status"] == "infeasible":
            assert r["reason"], r["layout"]
            continue
        sm = cmp.results[r["layout"]].summary
        if sm["baseline_reached_end"]:
            assert sm["objective"]["value_resim"] <= sm["objective"]["value_baseline"]
        assert sm["resim_error_m"] < 0.05 * sm["tolerance_m"]
        assert r["in_corridor"]


def test_the_steady_search_finds_the_stable_tight_turns_of_the_towed_tracks():
    """coupled_tracks at 0.2 m/s (scale model): the branch continued from straight
    running turns wide (R > 5 m); starting across the hitch range finds the turns of
    R = 3.25, 1.43 and 0.99 m at speed ratios 1.2, 1.5 and 1.8 (hitch 18.9, 41.2 and
    56.9 deg), within the 60 deg hitch bound, as an independent implementation gives."""
    import math

    from atvsteer.dynamics import build_model
    from atvsteer.dynamics.steady import SteadySolver
    from atvsteer.ocp.compare import steady_reach
    from atvsteer.scenarios.compare_run import load_comparison
    from atvsteer.scenarios.paper import CASES

    problems, _, _ = load_comparison(CASES / "compare_uturn.toml")
    pr = problems["coupled_tracks"]
    model = build_model(pr.vehicle)
    reach = steady_reach(pr, model)
    # the sampled ratios give R = 0.99 m at 1.8 (the search from the samples misses the
    # branch at 1.85); refined along the branch, the turn tightens until the hitch angle
    # reaches its 60 deg bound, at 1.875, R = 0.928 m
    assert reach.refined and reach.status == "ok"
    assert reach.radius == pytest.approx(0.9276, abs=1e-4)
    assert reach.steer == pytest.approx(1.875, abs=1e-3)
    assert math.degrees(reach.angle) == pytest.approx(60.0, abs=0.01)
    sv = SteadySolver(model, pr.speed)
    # the branch of the 1.8 turn, continued to the refined input, has that turn; a step
    # further leaves the hitch bound
    p18 = next(p for p in sv.multistart(1.8, np.linspace(-1, 1, 9) * pr.options.hitch_max)
               if p.status == "ok" and abs(p.outputs["turn_radius_front"] - 0.99) < 0.01)
    w18 = np.array([p18.x[3], p18.x[4], p18.x[5], p18.x[6], *p18.z])
    at = sv.solve(reach.steer, w18, from_value=1.8)
    assert abs(at.outputs["turn_radius_front"]) == pytest.approx(reach.radius, rel=1e-6)
    beyond = sv.solve(reach.steer + 0.01, w18, from_value=1.8)
    assert beyond.status not in ("ok", "unstable") or abs(beyond.x[6]) > pr.options.hitch_max
    for eps, R, hitch in ((1.2, 3.25, 18.9), (1.5, 1.43, 41.2), (1.8, 0.99, 56.9)):
        pts = [p for p in sv.multistart(eps, np.linspace(-1, 1, 9) * pr.options.hitch_max)
               if p.status == "ok" and abs(p.x[6]) <= pr.options.hitch_max]
        assert any(abs(p.outputs["turn_radius_front"] - R) < 0.01
                   and abs(math.degrees(p.x[6]) - hitch) < 0.2 for p in pts), (eps, pts)


def test_a_metric_fixed_or_incomparable_by_construction_wins_nothing():
    from atvsteer.ocp.compare import METRICS, Comparison

    def row(layout, **m):
        r = {"layout": layout, "kind": "optimal", "status": "ok", "in_corridor": True}
        r.update(dict.fromkeys(METRICS, 1.0))
        r.update(m)
        return r

    rows = [row("articulated", peak_dF_FG=5e-10, steering_effort_s=0.1, torque=0.5),
            row("single", peak_dF_FG=0.3, steering_effort_s=0.9, torque=0.8)]
    fixed = {"articulated": {"peak_dF_FG": "the differentials fix F2 - F1"}, "single": {}}
    torques = {"articulated": "the joint torque M", "single": "the yaw moment"}
    cmp = Comparison(rows, {}, fixed, torques)
    win, skip = cmp.winners(), cmp.excluded()
    assert set(skip) == {"peak_dF_FG", "steering_effort_s"}
    assert "peak_dF_FG" not in win and "steering_effort_s" not in win
    assert win["torque"] == "articulated"
    # between layouts with the same steering torque, the effort counts again
    same = Comparison(rows, {}, {}, {"articulated": "M", "single": "M"})
    assert same.winners()["steering_effort_s"] == "articulated"


@pytest.mark.parametrize("ground", ["", '[[ocp.patches]]\nstart = 8.0\nend = 16.0\n'
                                          '"terrain.mu0" = 0.45\n'], ids=["preset", "patch"])
def test_compare_writes_each_layout_and_replay_plays_it_back(tmp_path, capsys, ground):
    """From the files of a comparison alone, ``atvsteer replay`` gives the comparison's
    own re-simulation of a layout's optimum to 1e-6 m (on known ground too: every layout
    and the replay drive the scenario's patches)."""
    import json

    from atvsteer.dynamics.simulate import SimResult
    from atvsteer.scenarios.cli import main
    from atvsteer.scenarios.compare_run import run_comparison, write_comparison

    (tmp_path / "lane.toml").write_text(LANE + ground)
    run = run_comparison(tmp_path / "lane.toml")
    assert all(bool(pr.patches) == bool(ground) for pr in run.problems.values())
    out = tmp_path / "out"
    out.mkdir()
    write_comparison(out, run, "lane")
    md = (out / "compare.md").read_text()
    assert "peak |F2 - F1|/G of a unit: not counted, the differentials fix" in md
    assert "steering effort" in md and "not counted, it sets" in md
    for lay in ("articulated", "single"):
        for f in ("solution.csv", "baseline.csv", "scenario.json"):
            assert (out / lay / f).exists(), (lay, f)
        assert json.loads((out / lay / "scenario.json").read_text())["layout"] == lay
    rep = tmp_path / "rep"
    assert main(["replay", str(out / "single"), "--out", str(rep)]) == 0
    played = SimResult.load(rep / "timeseries.csv")
    resim = run.comparison.results["single"].resim
    assert len(played.t) == len(resim.t)
    np.testing.assert_allclose(played.t, resim.t, atol=1e-9)
    dist = np.hypot(played["x_front"] - resim["x_front"], played["y_front"] - resim["y_front"])
    assert np.max(dist) < 1e-6
    summ = json.loads((rep / "summary.json").read_text())
    assert summ["reached_end"] and summ["in_corridor"] and summ["layout"] == "single"
    assert summ["max_distance_from_nodes_m"] < 0.05 * 0.1


def test_replay_of_a_folder_without_a_solution_is_refused(tmp_path, capsys):
    from atvsteer.scenarios.cli import main

    (tmp_path / "empty").mkdir()
    code = main(["replay", str(tmp_path / "empty"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "scenario.json: missing" in err[0]
    assert not (tmp_path / "o").exists()


def test_equal_weight_gives_every_vehicle_the_longest_ones_weight(tmp_path):
    from atvsteer.scenarios.compare_run import load_comparison

    text = LANE.replace('layouts = ["articulated", "single"]',
                        'layouts = ["train", "articulated", "single"]\nequal_weight = true'
                        ) + "[middle]\nmass = 5000.0\n"
    (tmp_path / "c.toml").write_text(text)
    problems, _, _ = load_comparison(tmp_path / "c.toml")
    v = {n: pr.vehicle for n, pr in problems.items()}
    masses = {n: [v[n].unit(u).mass for u in v[n].units] for n in v}
    total = sum(masses["train"])
    assert masses["train"][1] == 5000.0  # the train's own [middle] stays its own
    assert masses["articulated"] == [total / 2] * 2 and masses["single"] == [total]
    assert len({round(x.total_weight, 6) for x in v.values()}) == 1
    # the other vehicles' geometry is not the train's: no middle unit, one joint
    assert v["articulated"].units == ("front", "rear") and v["single"].units == ("front",)
    (tmp_path / "d.toml").write_text(text.replace("equal_weight = true", ""))
    problems, _, _ = load_comparison(tmp_path / "d.toml")
    assert problems["single"].vehicle.total_weight < problems["train"].vehicle.total_weight


@pytest.mark.parametrize("old,new,needle", [
    ("[compare]", "[rear]\nmass = 4000.0\n[compare]", "rear.mass: set by compare.equal_weight"),
    ("equal_weight = true", "equal_weight = 1", "compare.equal_weight"),
    ("equal_weight = true", "equal_weight = true\nequal_mass = true", "compare.equal_mass"),
])
def test_equal_weight_bad_input(tmp_path, capsys, old, new, needle):
    text = LANE.replace('layouts = ["articulated", "single"]',
                        'layouts = ["train", "articulated"]\nequal_weight = true')
    assert_refused(tmp_path, capsys, "compare", text.replace(old, new), needle)
