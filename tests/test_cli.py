"""The command line: a good run writes its files; bad input exits 2 with one line."""

import json
import subprocess
import sys

import numpy as np
import pytest
from texts import ocp_lane_change, vehicle_only

from atvsteer.scenarios.cli import main

GOOD = """
layout = "articulated"
preset = "scale_model"
duration = 3.0
speed = 0.2
sample_dt = 0.05
[steering]
rate = 3.6
"""


def _write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_simulate_writes_outputs(tmp_path):
    out = tmp_path / "out"
    assert main(["simulate", str(_write(tmp_path, GOOD)), "--out", str(out)]) == 0
    for f in ("timeseries.csv", "summary.json", "paths.png", "forces.png",
              "articulation.png", "slip_power.png"):
        assert (out / f).exists(), f
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    for col in ("t", "x_front", "F_front_left", "min_load", "zeta", "joint_torque",
                "vt_rear_right"):
        assert col in header
    data = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1)
    assert data.shape[0] == 61 and data[-1, 0] == pytest.approx(3.0)
    summ = json.loads((out / "summary.json").read_text())
    assert summ["scenario"]["front"]["mass"] == 55.5
    assert summ["scenario"]["terrain"]["mu0"] == 0.8
    assert "wall_time_s" in summ and "slip_energy_J" in summ


@pytest.mark.parametrize("text,needle", [
    (GOOD + "[front]\nmas = 3.0\n", "front.mas: unknown key (did you mean 'mass'?)"),
    (GOOD.replace('speed = 0.2', 'speed = "fast"'), "speed"),
    (GOOD + "[front]\nmass = -1.0\n", "front: mass"),
    (GOOD + "[front]\nroad_wheels = 1\n", "road_wheels"),
    (GOOD + "[terrain]\nmu0 = 0.0\n", "mu0"),
    (GOOD.replace('layout = "articulated"\n', ''), "layout: missing required key"),
    (GOOD.replace('layout = "articulated"', 'layout = "artic"'), "layout"),
    (GOOD + "this is = not toml [", "malformed TOML"),
    (GOOD.replace("rate = 3.6", "ratio = 1.2"), "steering"),
    ("durration = 3\n" + GOOD, "did you mean 'duration'"),
    (GOOD.replace("sample_dt = 0.05", "sample_dt = 0.07"), "sample_dt"),
])
def test_bad_input_exits_2_with_one_line(tmp_path, text, needle):
    assert_bad_input(tmp_path, "simulate", text, needle)


def assert_bad_input(tmp_path, command, text, needle):
    """Run the command in a fresh process: exit 2, one line naming ``needle``, no files."""
    out = tmp_path / "out"
    path = _write(tmp_path, text)
    proc = subprocess.run([sys.executable, "-m", "atvsteer.scenarios.cli", command, str(path),
                           "--out", str(out)], capture_output=True, text=True)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert needle in lines[0]
    assert "Traceback" not in proc.stderr
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["s.toml"]  # no staging left


def test_missing_file_exits_2(tmp_path, capsys):
    assert main(["simulate", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "o")]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_wheel_lift_warns_on_stderr(tmp_path, capsys):
    text = GOOD.replace('preset = "scale_model"', 'preset = "full_size"').replace(
        "speed = 0.2", "speed = 6.5").replace("rate = 3.6", "rate = 10.0\nhold = 30.0")
    text = text.replace("duration = 3.0", "duration = 6.0")
    text += "[front]\ncg_height = 1.5\ntread = 1.2\n[rear]\ncg_height = 1.5\ntread = 1.2\n"
    assert main(["simulate", str(_write(tmp_path, text)), "--out", str(tmp_path / "o")]) == 0
    assert "warning: a road wheel lifts" in capsys.readouterr().err


OCP = ocp_lane_change(30)


def test_simulate_animate_writes_a_gif_of_every_frame(tmp_path):
    from PIL import Image

    from atvsteer.dynamics.animation import DEFAULT_FRAMES

    out = tmp_path / "out"
    assert main(["simulate", str(_write(tmp_path, GOOD)), "--out", str(out), "--animate"]) == 0
    with Image.open(out / "animation.gif") as gif:
        assert gif.n_frames == DEFAULT_FRAMES  # 61 samples, 48 frames spread over them


def test_version_prints_the_installed_version():
    from importlib.metadata import version

    proc = subprocess.run([sys.executable, "-m", "atvsteer.scenarios.cli", "--version"],
                          capture_output=True, text=True)
    assert proc.returncode == 0
    assert proc.stdout.strip() == f"atvsteer {version('atvsteer')}"


def test_bare_command_prints_the_usage(capsys):
    from atvsteer.scenarios.cli import EXAMPLES

    assert main([]) == 0
    text = capsys.readouterr().out
    assert text.startswith("usage: atvsteer")
    for name in EXAMPLES:
        assert name in text


@pytest.mark.parametrize("command", ["simulate", "steady", "optimize", "compare", "linearize",
                                     "study", "track", "replay", "reproduce"])
def test_every_help_shows_an_example(command, capsys):
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    example = text.split("example:")[1].strip().splitlines()[0]
    assert example.startswith(f"atvsteer {command} ")
    if command not in ("reproduce", "replay"):  # the example's file is in the repository
        from pathlib import Path

        case = example.split()[2]
        assert (Path(__file__).parents[1] / case).exists(), case


def test_optimize_writes_outputs(tmp_path):
    out = tmp_path / "o"
    assert main(["optimize", str(_write(tmp_path, OCP)), "--out", str(out), "--animate"]) == 0
    assert (out / "animation.gif").exists()
    for f in ("solution.csv", "summary.json", "resim.csv", "baseline.csv", "path.png",
              "controls.png", "forces.png", "slip_power.png", "nlp_solution.npz"):
        assert (out / f).exists(), f
    summ = json.loads((out / "summary.json").read_text())
    assert summ["success"] and summ["resim_error_m"] < 0.005
    assert summ["objective"]["value_resim"] < summ["objective"]["value_baseline"]
    header = (out / "solution.csv").read_text().splitlines()[0].split(",")
    for col in ("t", "x_front", "F_front_left", "zeta", "u_steer_rate", "e_y", "s"):
        assert col in header
    assert len((out / "solution.csv").read_text().splitlines()) == 32  # header + N + 1


@pytest.mark.parametrize("text,needle", [
    (OCP.replace('kind = "lane_change"', 'kind = "spiral"'), "path.kind"),
    (OCP.replace("offset = 3.5", "ofset = 3.5"),
     "path.ofset: unknown key (did you mean 'offset'?)"),
    (OCP.replace("offset = 3.5\n", ""), "path.offset: missing required key"),
    (OCP.replace('objective = "slip"', 'objective = "fuel"'), "ocp.objective"),
    (OCP.replace("intervals = 30", "intervals = 1"), "ocp.intervals"),
    (OCP.replace('layout = "articulated"', 'layout = "single"').replace(
        "intervals = 30", "intervals = 30\nzeta_max = 30.0"),
     "ocp.zeta_max: an option of the articulated and train layouts"),
    (OCP.replace("intervals = 30", "intervals = 30\nhitch_max = 30.0"), "ocp.hitch_max"),
])
def test_optimize_bad_input_exits_2(tmp_path, text, needle):
    assert_bad_input(tmp_path, "optimize", text, needle)


PATCH = '\n[[ocp.patches]]\nstart = 8.0\nend = 16.0\n"terrain.mu0" = 0.45\n'


@pytest.mark.parametrize("extra,needle", [
    (PATCH.replace('"terrain.mu0" = 0.45', "speed = 0.9"),
     "ocp.patches[0].speed: not a key of the ground (a factor on the plant's track speeds"),
    (PATCH.replace("terrain.mu0", "terrain.mu9"), "ocp.patches[0].terrain.mu9: not a key"),
    (PATCH.replace("0.45", "-0.45"), "ocp.patches[0]: "),
    (PATCH.replace("0.45", '"ice"'), "ocp.patches[0].terrain.mu0 = 'ice': must be a finite"),
    (PATCH.replace("start = 8.0\n", ""), "ocp.patches[0].start: missing required key"),
    (PATCH.replace("end = 16.0", "end = 4.0"), "ocp.patches[0]: patch [8.0, 4.0]"),
    (PATCH + PATCH.replace("start = 8.0", "start = 12.0").replace("16.0", "20.0"),
     "ocp.patches [8, 16] and [12, 20] overlap"),
    (PATCH * 101, "ocp.patches"),
])
def test_bad_ground_exits_2(tmp_path, extra, needle):
    assert_bad_input(tmp_path, "optimize", OCP + extra, needle)


def test_optimize_on_known_ground_shows_it_and_replays_it(tmp_path):
    out = tmp_path / "o"
    assert main(["optimize", str(_write(tmp_path, OCP + PATCH)), "--out", str(out)]) == 0
    summ = json.loads((out / "summary.json").read_text())
    assert summ["success"] and summ["resim_error_m"] < 0.005
    assert summ["scenario"]["ocp"]["patches"] == [{"start": 8.0, "end": 16.0,
                                                    "terrain.mu0": 0.45}]
    header = (out / "solution.csv").read_text().splitlines()[0].split(",")
    s = np.loadtxt(out / "solution.csv", delimiter=",", skiprows=1,
                   usecols=[header.index("s")])
    assert len(s) == 31  # N + 1 nodes, one on each patch end
    assert np.min(np.abs(s - 8.0)) < 1e-9 and np.min(np.abs(s - 16.0)) < 1e-9
    rep = tmp_path / "r"
    assert main(["replay", str(out), "--out", str(rep)]) == 0
    back = json.loads((rep / "summary.json").read_text())
    assert back["max_distance_from_nodes_m"] < 0.005  # replayed on the same ground


@pytest.mark.parametrize("text,needle", [
    (GOOD, "sweep: missing required table [sweep]"),
    (GOOD + "[sweep]\neps = [1.1]\n", "sweeps zeta"),
    (GOOD + "[sweep]\nzeta = [95.0]\n", "sweep.zeta"),
])
def test_steady_bad_input_exits_2(tmp_path, text, needle):
    assert_bad_input(tmp_path, "steady", text, needle)


def test_steady_writes_rows_for_every_input(tmp_path):
    text = vehicle_only(GOOD.replace('layout = "articulated"', 'layout = "coupled"')) + \
        '[rear]\ndrive = "differential"\n[sweep]\neps = [1.1, 2.0]\n'
    out = tmp_path / "st"
    assert main(["steady", str(_write(tmp_path, text)), "--out", str(out)]) == 0
    rows = (out / "steady.csv").read_text().splitlines()
    assert len(rows) == 3 and ",no_solution," in rows[2] and ",ok," in rows[1]
    assert (out / "steady.png").exists() and (out / "steady.json").exists()


def test_optimize_failure_exits_1_and_keeps_diagnostics(tmp_path):
    # a solver that runs out of iterations (every attempt capped at 2) is reported failed
    out = tmp_path / "o"
    text = OCP + "max_iter = 2\n"  # OCP ends in its [ocp] table
    assert main(["optimize", str(_write(tmp_path, text)), "--out", str(out)]) == 1
    summ = json.loads((out / "summary.json").read_text())
    assert summ["success"] is False and summ["iterations"] == 2
    assert "did not converge" in summ["status"]
    assert all(a["iterations"] <= 2 for a in summ["attempts"] if "coarse" not in a["start"])


LINEARIZE = """
layout = "coupled"
preset = "full_size"
speed = 4.0
[linearize]
speeds = [2.0, 6.0]
steer = [1.0, 1.2]
"""


def test_linearize_writes_tables_and_figures(tmp_path):
    import csv

    out = tmp_path / "out"
    assert main(["linearize", str(_write(tmp_path, LINEARIZE)), "--out", str(out)]) == 0
    for f in ("response.csv", "poles.csv", "transfer_functions.txt", "summary.json",
              "pole_map.png", "bode_yaw_rate.png", "bode_lateral_acceleration.png",
              "step.png", "gains.png"):
        assert (out / f).exists(), f
    rows = list(csv.DictReader(open(out / "response.csv")))
    assert [(float(r["speed_m_s"]), float(r["steer"])) for r in rows] == [
        (2.0, 1.0), (2.0, 1.2), (6.0, 1.0), (6.0, 1.2)]
    # the coupled vehicle loses its stability in the tight turn at speed (measured:
    # largest real part of a pole +0.02 1/s at 6 m/s, eps = 1.2)
    status = {(r["speed_m_s"], r["steer"]): r["status"] for r in rows}
    assert status["2", "1"] == "ok" and status["6", "1.2"] == "unstable"
    poles = list(csv.DictReader(open(out / "poles.csv")))
    assert {p["block"] for p in poles} == {"vehicle", "path"}
    assert len(poles) == 4 * 7  # seven states of the coupled layout per point


TRACK = ocp_lane_change(40) + """
[track]
margin = 0.05
[track.truth]
"terrain.mu0" = 0.49
[robustness]
samples = 2
[robustness.vary]
"terrain.mu0" = { uniform = [0.7, 1.0] }
speed = { normal = 0.02 }
"""


def test_track_writes_the_comparison_and_the_monte_carlo(tmp_path, capsys):
    import csv

    out = tmp_path / "out"
    assert main(["track", str(_write(tmp_path, TRACK)), "--out", str(out)]) == 0
    for f in ("track.csv", "open_loop.csv", "lqr.csv", "pure_pursuit.csv", "gains.csv",
              "optimal/solution.csv", "summary.json", "offsets.png", "controls.png",
              "forces.png", "robustness.csv", "robustness_summary.csv", "robustness.png",
              "robustness.sqlite"):
        assert (out / f).exists(), f
    rows = {r["strategy"]: r for r in csv.DictReader(open(out / "track.csv"))}
    assert set(rows) == {"open_loop", "lqr", "pure_pursuit"}
    summ = json.loads((out / "summary.json").read_text())
    assert summ["corridor_m"] == 0.1 and summ["planning_corridor_m"] == pytest.approx(0.095)
    assert summ["truth"] == {"terrain.mu0": 0.49}
    assert len(summ["robustness"]["summary"]) == 3
    mc = list(csv.DictReader(open(out / "robustness.csv")))
    assert len(mc) == 2 and all(r["status"] == "ok" for r in mc)
    assert "lqr.max_abs_e_y_m" in mc[0] and "terrain.mu0" in mc[0]
    text = capsys.readouterr().out
    assert "optimal + LQR" in text and "violation rate" in text


def test_simulate_writes_parquet_with_every_bit(tmp_path):
    """``--format parquet``: the same columns as the CSV, the values to the last bit (the
    CSV keeps 10 digits), read back by SimResult.load."""
    from atvsteer.dynamics.simulate import SimResult

    scen = _write(tmp_path, GOOD)
    assert main(["simulate", str(scen), "--out", str(tmp_path / "c")]) == 0
    assert main(["simulate", str(scen), "--out", str(tmp_path / "p"), "--format",
                 "parquet"]) == 0
    assert not (tmp_path / "p" / "timeseries.csv").exists()
    csv = SimResult.load(tmp_path / "c" / "timeseries.csv")
    pq = SimResult.load(tmp_path / "p" / "timeseries.parquet")
    assert list(pq.columns) == list(csv.columns)
    np.testing.assert_allclose(pq.t, csv.t, rtol=1e-9, atol=1e-12)
    for name, col in csv.columns.items():
        np.testing.assert_allclose(pq[name], col, rtol=1e-9, atol=1e-300)
    assert any(np.any(pq[n] != csv[n]) for n in csv.columns)  # more digits than the CSV


def test_parquet_without_pyarrow_is_refused(tmp_path, capsys, monkeypatch):
    from atvsteer.dynamics import io

    monkeypatch.setattr(io, "parquet_available", lambda: False)
    code = main(["simulate", str(_write(tmp_path, GOOD)), "--out", str(tmp_path / "p"),
                 "--format", "parquet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "atvsteer[parquet]" in err[0]
    assert not (tmp_path / "p").exists()
