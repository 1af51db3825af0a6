"""SolveOptions: built once from [ocp], and every command obeys what it says.

``[ocp] max_wall_time`` is set to 1 ms: IPOPT stops in its first iteration with
``Maximum_WallTime_Exceeded`` and no fallback starts (the cap is used up). Each command
must say so: optimize, compare, a study, track, and the reproduce pipeline (run on
copies of its case files that carry the key).
"""

import json
import math

import pytest
from texts import ocp_lane_change

from atvsteer.ocp.options import MAX_ITER, MAX_WALL_TIME, SolveOptions
from atvsteer.ocp.problem import Problem
from atvsteer.scenarios.cli import main
from atvsteer.scenarios.loader import parse_scenario, read_toml
from atvsteer.scenarios.ocp_run import OcpSpec, problem_from_scenario

CAPPED = "max_wall_time = 0.001\n"
WALL = "Maximum_WallTime_Exceeded"


def _write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_solve_options_are_made_once_from_the_table():
    s = parse_scenario(read_toml_text(ocp_lane_change(20) + "max_iter = 7\ngain = 3.0\n"
                                      "lookahead = 2.5\ncompile = false\n"))
    _, _, opts = problem_from_scenario(s)
    assert opts == SolveOptions(max_iter=7, compile=False,
                                controller=opts.controller.__class__(lookahead=2.5, gain=3.0))
    # the table's defaults are the library's, written once
    assert OcpSpec().max_iter == MAX_ITER and OcpSpec().max_wall_time == MAX_WALL_TIME
    assert SolveOptions().solver_options()["ipopt.max_wall_time"] == MAX_WALL_TIME


def read_toml_text(text):
    import tomllib

    return tomllib.loads(text)


@pytest.mark.parametrize("bad,match", [
    (dict(solver="snopt"), "solver = 'snopt'"),
    (dict(max_iter=0), "max_iter = 0"),
    (dict(max_wall_time=math.inf), "max_wall_time = inf"),
])
def test_bad_solve_options_are_refused(bad, match):
    with pytest.raises(ValueError, match=match):
        SolveOptions(**bad)


def test_the_layout_options_are_one_schema(full):
    """[ocp] keys, Problem fields and the comparison's filter read the same declaration."""
    from atvsteer.ocp.layouts import LAYOUT_OPTIONS, LAYOUTS
    from atvsteer.ocp.path import straight
    from atvsteer.scenarios.ocp_run import OPTION_KEYS, foreign_keys, layout_keys

    assert set(OPTION_KEYS) == set(LAYOUT_OPTIONS)
    assert layout_keys("coupled") == ("eps_max", "eps_rate_max", "hitch_max")
    assert foreign_keys("single", {"hitch_max": 50.0, "eps_max": 2.0, "zeta_max": 3.0}) == [
        "zeta_max", "hitch_max"]
    for name, spec in LAYOUTS.items():
        assert set(spec.option_names) <= set(LAYOUT_OPTIONS), name
    from atvsteer.ocp.layouts import CoupledOptions

    with pytest.raises(ValueError, match="the articulated layout takes ArticulationOptions, "
                                         "not CoupledOptions"):
        Problem(full, straight(10.0), 2.0, options=CoupledOptions(eps_max=2.0))


def test_optimize_obeys_max_wall_time(tmp_path):
    out = tmp_path / "out"
    code = main(["optimize", str(_write(tmp_path, ocp_lane_change(20) + CAPPED)), "--out",
                 str(out)])
    assert code == 1
    sm = json.loads((out / "summary.json").read_text())
    assert sm["solver_status"] == WALL and [a["start"] for a in sm["attempts"]] == ["baseline"]


COMPARE = ocp_lane_change(20) .replace('layout = "articulated"\n', "") + CAPPED + """
[compare]
layouts = ["articulated", "single"]
"""


def test_compare_obeys_max_wall_time(tmp_path):
    out = tmp_path / "out"
    code = main(["compare", str(_write(tmp_path, COMPARE)), "--out", str(out)])
    assert code == 1
    rows = json.loads((out / "summary.json").read_text())["rows"]
    opt = [r for r in rows if r["kind"] == "optimal"]
    assert [r["layout"] for r in opt] == ["articulated", "single"]
    assert all(r["status"] == "not_converged" and WALL in r["reason"] for r in opt), opt


def test_a_study_obeys_max_wall_time(tmp_path):
    from atvsteer.scenarios.study_run import load_study, run_study_folder

    _write(tmp_path, ocp_lane_change(20) + CAPPED, "base.toml")
    study = _write(tmp_path, 'base = "base.toml"\n[design]\nkind = "list"\n'
                             '[design.variables]\n"front.bias" = [0.0, 0.01]\n', "st.toml")
    res = run_study_folder(load_study(study), tmp_path / "out", workers=1, timing=False)
    assert res["failed"] == 2
    assert all(WALL in r["error"] for r in res["rows"]), res["rows"]


def test_track_obeys_max_wall_time(tmp_path):
    out = tmp_path / "out"
    text = ocp_lane_change(20) + CAPPED + '[track]\nmargin = 0.05\n[track.truth]\n' \
        '"terrain.mu0" = 0.6\n'
    code = main(["track", str(_write(tmp_path, text)), "--out", str(out)])
    assert code == 1
    sm = json.loads((out / "optimal" / "summary.json").read_text())
    assert sm["solver_status"] == WALL


def test_the_reproduce_pipeline_obeys_max_wall_time(tmp_path, monkeypatch):
    """reproduce's optimal-steering, comparison and co-design runs read [ocp] as the
    commands do (run here on copies of one case file each, with the cap added)."""
    from atvsteer.scenarios import paper, reproduce

    cases = tmp_path / "cases"
    cases.mkdir()
    for name in ("ocp_lane_change_slip", "compare_lane_change", "codesign_split_bias"):
        text = (paper.CASES / f"{name}.toml").read_text()
        assert "[ocp]\n" in text
        text = text.replace("[ocp]\n", "[ocp]\n" + CAPPED)
        if name.startswith("compare"):  # two layouts are enough to see the key read
            text = text.split("[compare]")[0] + '[compare]\nlayouts = ["articulated", "single"]\n'
        (cases / f"{name}.toml").write_text(text)
    monkeypatch.setattr(paper, "CASES", cases)
    monkeypatch.setattr(paper, "OCP_CASES", ["ocp_lane_change_slip"])
    monkeypatch.setattr(paper, "COMPARE_CASES", ["compare_lane_change"])
    monkeypatch.setattr(paper, "STUDY_CASES", [])
    import atvsteer.dynamics.animation as animation

    gifs = []  # the capped solve's GIF is asked for, not drawn (tests/test_animation.py)
    monkeypatch.setattr(animation, "save_animation",
                        lambda runs, vehicles, path, **kw: gifs.append((list(runs), kw)))
    out = tmp_path / "out"
    out.mkdir()
    row, _ = reproduce.run_job((reproduce.Job("ocp", "ocp_lane_change_slip"), str(out)))
    (cmp, _), _ = reproduce.run_job((reproduce.Job("compare", "compare_lane_change"),
                                     str(out)))
    codesign, _ = reproduce.run_job((reproduce.Job("studies", "codesign_split_bias"),
                                     str(out)))
    assert row["solver_status"] == WALL
    # the capped solve's last iterate is not passed off as the minimum
    [(labels, kw)] = gifs
    assert labels == ["not converged (last iterate) (re-simulated)"]
    assert kw["title"] == f"ocp_lane_change_slip: minimal slip not found ({WALL})"
    solved = [r for r in cmp.rows if r["kind"] == "optimal" and r["status"] != "infeasible"]
    assert solved and all(WALL in r["reason"] for r in solved), solved
    assert codesign["solver_status"] == WALL
    assert read_toml(cases / "codesign_split_bias.toml")["ocp"]["max_wall_time"] == 0.001
