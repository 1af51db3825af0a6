"""``atvsteer compare``: every layout on one task, rows never dropped, reasons checked."""

import csv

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


def test_a_layout_beyond_its_reach_is_reported_not_crashed(tmp_path, capsys):
    # the coupled vehicle with a skid-steered rear turns wide: its smallest steady radius
    # (steady solver, eps up to 3) is far above the U-turn's 2 m
    code, lines = run_cli(tmp_path, capsys, "compare", UTURN)
    assert code == 0, lines
    rows = {(r["layout"], r["kind"]): r for r in _rows(tmp_path / "out")}
    bad = rows["coupled_tracks", "optimal"]
    assert bad["status"] == "infeasible"
    assert "smallest steady turning radius" in bad["reason"]
    assert rows["coupled_tracks", "baseline"]["status"] == "infeasible"
    assert rows["single", "optimal"]["status"] == "ok"
    assert any("coupled_tracks: infeasible" in line for line in lines)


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

    problems, tr, spec = load_comparison(CASES / f"{case}.toml")
    cmp = compare(problems, tr)
    for r in cmp.rows:
        if r["kind"] != "optimal":
            continue
        assert r["status"] in ("ok", "infeasible"), (r["layout"], r["status"], r["reason"])
        if r["status"] == "infeasible":
            assert r["reason"], r["layout"]
            continue
        sm = cmp.results[r["layout"]].summary
        assert sm["objective"]["value_resim"] <= sm["objective"]["value_baseline"]
        assert sm["resim_error_m"] < 0.05 * sm["tolerance_m"]
        assert r["in_corridor"]
