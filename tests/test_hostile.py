"""Hostile input, impossible work and bad output places: the promise of the command line.

Bad input: exit status 2, exactly one line on stderr naming the key or value, no
traceback, nothing written (not even a staging folder). Each case runs in-process
(``main`` must return, never raise) unless it needs a process of its own.
"""

import json
import math

import pytest
from texts import SIM, ocp_lane_change, vehicle_only

from atvsteer.scenarios.cli import main

COUPLED = SIM.replace('layout = "articulated"', 'layout = "coupled"').replace(
    "rate = 3.6", "ratio = 1.2\nrise_time = 1.0")
SWEEP = vehicle_only(SIM) + "[sweep]\nzeta = [5.0, 10.0]\n"
SWEEP_EPS = vehicle_only(COUPLED) + \
    "[sweep]\neps = [1.1]\n"
OCP = ocp_lane_change(30)


def run_cli(tmp_path, capsys, command, content, out="out", extra=()):
    """Write the scenario, run the command in-process; return (status, stderr lines).

    ``extra``: more command-line arguments."""
    path = tmp_path / "s.toml"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    args = [command, str(path)] if command != "reproduce" else [command]
    code = main([*args, "--out", str(tmp_path / out) if out is not None else "", *extra])
    err = capsys.readouterr().err
    return code, [line for line in err.splitlines() if line.strip()]


def assert_refused(tmp_path, capsys, command, content, needle, out="out"):
    code, lines = run_cli(tmp_path, capsys, command, content, out)
    assert code == 2, lines
    assert len(lines) == 1, lines
    assert needle in lines[0], lines[0]
    assert "Traceback" not in lines[0] and "internal error" not in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]  # nothing written


# --- 1. reading -----------------------------------------------------------------------

@pytest.mark.parametrize("content,needle", [
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe", "not a UTF-8 text file"),
    (SIM.replace("scale_model", "scale_model\" # caf\xe9").encode("latin-1"),
     "not a UTF-8 text file"),
    ("\ufeff".encode("utf-16") + SIM.encode("utf-16-le"), "not a UTF-8 text file"),
    (b"", "layout: missing required key"),
    (b"layout = \"articulated\"\x00\n", "malformed TOML"),
    (("# " + "x" * 1_100_000 + "\n").encode(), "at most 1 MB"),
])
def test_reading(tmp_path, capsys, content, needle):
    assert_refused(tmp_path, capsys, "simulate", content, needle)


def test_scenario_is_a_folder(tmp_path, capsys):
    (tmp_path / "d.toml").mkdir()
    code = main(["simulate", str(tmp_path / "d.toml"), "--out", str(tmp_path / "o")])
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "cannot read" in lines[0]
    assert not (tmp_path / "o").exists()


# --- 2. values ------------------------------------------------------------------------

@pytest.mark.parametrize("extra,needle", [
    ("[initial]\nvx = nan\n", "initial.vx"),
    ("[design]\n\"front.bias\" = [-0.1, 0.1]\n", "design: co-design is for optimize"),
    ("[initial]\nvy = inf\n", "initial.vy"),
    ("[initial]\ntheta = 1e300\n", "initial.theta"),
    ("[initial]\nzeta = 1.6\n", "initial.zeta"),
    ("[initial]\nr = -inf\n", "initial.r"),
    ("[initial]\nzeta_rate = 1e9\n", "initial.zeta_rate"),
    ("[initial]\nX = 1e12\n", "initial.X"),
    ("[front]\ninternal_friction = -1000.0\n", "internal_friction"),
    ("[front]\ninternal_friction = 1e5\n", "internal_friction"),
    ("[front]\nmass = 1e300\n", "mass"),
    ("[front]\nmass = nan\n", "mass"),
    ("[front]\ncg_height = inf\n", "cg_height"),
    ("[front]\nroad_wheels = 1000000000\n", "road_wheels"),
    ("[front]\nyaw_inertia = -5.0\n", "yaw_inertia"),
    ("[front]\ncontact_length = 1e-9\n", "contact_length"),
    ("[terrain]\nmu0 = nan\n", "mu0"),
    ("[terrain]\nmu0 = 50.0\n", "mu0"),
    ("[terrain]\nslip_constant = 1e9\n", "slip_constant"),
    ("[terrain]\nrolling_resistance = 2.0\n", "rolling_resistance"),
    ("[terrain]\ngravity = 0.0\n", "gravity"),
    ("[smoothing]\nslip_eps = 1.0\n", "slip_eps"),
    ("[smoothing]\nv_min = 1e-300\n", "v_min"),
    ("[joint]\nservo_time_constant = 1e-9\n", "servo_time_constant"),
    ("[joint]\narticulation_limit = 85.0\n", "articulation_limit"),
    ("[joint]\nfront_to_joint = inf\n", "front_to_joint"),
    ("[integrator]\nrtol = 1.0\n", "integrator.rtol"),
    ("[integrator]\natol = 0.5\n", "integrator.atol"),
    ("[integrator]\nmethod = \"radau\"\nstep = 1.0\n", "integrator.step"),
    ("[drivetrain]\ntorque_split = 1.0\n", "torque_split"),
    ("[drivetrain]\ninter_unit = \"open\"\n", "inter_unit"),
])
def test_values(tmp_path, capsys, extra, needle):
    assert_refused(tmp_path, capsys, "simulate", SIM + extra, needle)


@pytest.mark.parametrize("old,new,needle", [
    ("rate = 3.6", "rate = inf", "steering.rate"),
    ("rate = 3.6", "rate = nan", "steering.rate"),
    ("rate = 3.6", "rate = 1e6", "steering.rate"),
    ("rate = 3.6", "rate = 3.6\nhold = 120.0", "steering.hold"),
    ("speed = 0.2", "speed = 0.0", "speed"),
    ("speed = 0.2", "speed = 1e6", "speed"),
    ("speed = 0.2", "speed = nan", "speed"),
    ("duration = 2.0", "duration = -1.0", "duration"),
    ("duration = 2.0", "duration = inf", "duration"),
    ("sample_dt = 0.05", "sample_dt = nan", "sample_dt"),
    ("sample_dt = 0.05", "sample_dt = 0.0", "sample_dt"),
])
def test_simulate_values(tmp_path, capsys, old, new, needle):
    assert_refused(tmp_path, capsys, "simulate", SIM.replace(old, new), needle)


@pytest.mark.parametrize("old,new,needle", [
    ("rise_time = 1.0", "rise_time = inf", "steering.rise_time"),
    ("ratio = 1.2", "ratio = 0.0", "steering.ratio"),
    ("ratio = 1.2", "ratio = 1e6", "steering.ratio"),
    ("ratio = 1.2", "ratio = nan", "steering.ratio"),
])
def test_coupled_values(tmp_path, capsys, old, new, needle):
    assert_refused(tmp_path, capsys, "simulate", COUPLED.replace(old, new), needle)


@pytest.mark.parametrize("base,old,new,needle", [
    (SWEEP, "zeta = [5.0, 10.0]", "zeta = [5.0, nan]", "sweep.zeta"),
    (SWEEP, "zeta = [5.0, 10.0]", "zeta = []", "sweep.zeta"),
    (SWEEP, "zeta = [5.0, 10.0]", "zeta = [89.0]", "sweep.zeta"),
    (SWEEP, "zeta = [5.0, 10.0]", "zeta = [inf]", "sweep.zeta"),
    (SWEEP_EPS, "eps = [1.1]", "eps = []", "sweep.eps"),
    (SWEEP_EPS, "eps = [1.1]", "eps = [nan]", "sweep.eps"),
    (SWEEP_EPS, "eps = [1.1]", "eps = [1e6]", "sweep.eps"),
    (SWEEP_EPS, "eps = [1.1]", "eps = [-1.0]", "sweep.eps"),
])
def test_sweep_values(tmp_path, capsys, base, old, new, needle):
    assert_refused(tmp_path, capsys, "steady", base.replace(old, new), needle)


@pytest.mark.parametrize("old,new,needle", [
    ('objective = "slip"', "objective = {slip = 0.0, torque = 0.0}", "ocp.objective"),
    ('objective = "slip"', "objective = {slip = nan}", "ocp.objective"),
    ('objective = "slip"', "objective = {}", "ocp.objective"),
    ("length = 30.0", "length = 1e-6", "path"),
    ("offset = 3.5", "offset = nan", "path.offset"),
    ("intervals = 30", "intervals = 30\ntolerance = 0.0", "ocp.tolerance"),
    ("intervals = 30", "intervals = 30\nzeta_max = 120.0", "ocp.zeta_max"),
    ("intervals = 30", "intervals = 30\nrate_max = -1.0", "ocp.rate_max"),
    ("intervals = 30", "intervals = 30\nmax_iter = 0", "ocp.max_iter"),
    ("intervals = 30", "intervals = 30\nmax_wall_time = inf", "ocp.max_wall_time"),
    ("intervals = 30", "intervals = 30\nfree_speed = true\nspeed_min = 3.0", "ocp"),
    ("intervals = 30", "intervals = 30.5", "ocp.intervals"),
    ("intervals = 30", "intervals = 30\nterminal = \"parked\"", "ocp.terminal"),
    ("intervals = 30", "intervals = 30\n[design]\n\"front.colour\" = [0.0, 1.0]",
     "design.front.colour: not a design variable"),
    ("intervals = 30", "intervals = 30\n[design]\n\"front.bias\" = [0.1, -0.1]",
     "design.front.bias"),
    ("intervals = 30", "intervals = 30\n[design]\n\"front.bias\" = [0.1]", "design.front.bias"),
    ("intervals = 30", "intervals = 30\nsolver = \"fatrop\"\n[design]\n\"front.bias\" = "
                       "[-0.1, 0.1]", "ocp.solver"),
])
def test_ocp_values(tmp_path, capsys, old, new, needle):
    assert_refused(tmp_path, capsys, "optimize", OCP.replace(old, new), needle)


# --- 3. physics: the joint stop ---------------------------------------------------------

def test_articulation_holds_at_the_joint_stop(tmp_path, capsys):
    text = SIM.replace("duration = 2.0", "duration = 30.0").replace("rate = 3.6", "rate = 6.0")
    code, lines = run_cli(tmp_path, capsys, "simulate", text)
    assert code == 0, lines
    assert any("joint stop" in line for line in lines)
    summ = json.loads((tmp_path / "out" / "summary.json").read_text())
    joint = summ["joint"]
    assert joint["joint_stop_reached"] is True
    assert joint["articulation_limit_deg"] == pytest.approx(85.0)
    assert joint["max_abs_zeta_deg"] <= 85.0 + 1e-6  # critically damped: no overshoot
    assert joint["joint_stop_first_t_s"] == pytest.approx(85.0 / 6.0, abs=0.5)


def test_joint_limit_of_the_scenario_applies(tmp_path, capsys):
    lim = math.radians(30.0)
    text = SIM.replace("duration = 2.0", "duration = 10.0").replace("rate = 3.6", "rate = 6.0")
    code, _ = run_cli(tmp_path, capsys, "simulate", text + f"[joint]\narticulation_limit = "
                                                           f"{lim}\n")
    assert code == 0
    summ = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summ["joint"]["max_abs_zeta_deg"] == pytest.approx(30.0, abs=1e-3)


def test_coupled_jackknife_stops_the_run_and_says_so(tmp_path, capsys):
    # a driven rear pushes: beyond a steering ratio of about 1.3 the hitch folds
    text = COUPLED.replace("duration = 2.0", "duration = 40.0").replace(
        "ratio = 1.2", "ratio = 2.0") + "[rear]\ndrive = \"differential\"\n"
    code, lines = run_cli(tmp_path, capsys, "simulate", text)
    assert code == 1, lines
    assert "jackknife" in lines[-1]
    summ = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summ["success"] is False and summ["joint"]["jackknife"] is True
    assert summ["final"]["zeta"] == pytest.approx(math.radians(85.0), abs=0.1)


# --- 4. size of the work -----------------------------------------------------------------

@pytest.mark.parametrize("command,text,needle", [
    ("simulate", SIM.replace("duration = 2.0", "duration = 1e9"), "duration"),
    ("simulate", SIM.replace("sample_dt = 0.05", "sample_dt = 0.0001").replace(
        "duration = 2.0", "duration = 100.0"), "limit of 200000"),
    ("simulate", SIM.replace("duration = 2.0", "duration = 3000.0") +
     "[integrator]\nmethod = \"radau\"\nstep = 0.0001\n", "Radau steps"),
    ("steady", SWEEP_EPS.replace("eps = [1.1]", "eps = [9.9, 0.11, 9.9, 0.11, 9.9, 0.11, "
                                 "9.9, 0.11, 9.9, 0.11, 9.9, 0.11]"), "continuation steps"),
    ("steady", SWEEP.replace("zeta = [5.0, 10.0]", "zeta = [" + ", ".join(["1.0"] * 2001) + "]"),
     "sweep.zeta"),
    ("optimize", OCP.replace("length = 30.0", "length = 1e5"), "path.length"),
    ("optimize", OCP.replace("offset = 3.5\nlength = 30.0", "offset = 3.5\nlength = 3000.0"),
     "to drive"),
    ("optimize", OCP.replace("intervals = 30", "intervals = 2000\nsubsteps = 10"),
     "Radau steps"),
    ("optimize", OCP.replace('kind = "lane_change"\noffset = 3.5\nlength = 30.0',
                             'kind = "segments"\nsegments = [{kind = "straight", length = 1e9}]'),
     "path.segments"),
])
def test_size(tmp_path, capsys, command, text, needle):
    assert_refused(tmp_path, capsys, command, text, needle)


# --- 5. impossible paths ------------------------------------------------------------------

def _ocp_path(path_table: str) -> str:
    head, _, rest = OCP.partition("[path]\n")
    return head + "[path]\n" + path_table + "\n[ocp]" + rest.partition("[ocp]")[2]


@pytest.mark.parametrize("path_table,needle", [
    ('kind = "arc"\nradius = 1.0\nangle = 90.0\nlead_in = 2.0', "smallest turning radius"),
    ('kind = "uturn"\nradius = 3.0', "smallest turning radius"),
    ('kind = "waypoints"\npoints = [[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [10.0, 0.01], '
     '[0.0, 0.02]]', "cusp"),
    ('kind = "waypoints"\npoints = [[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [21.0, 0.5], '
     '[20.0, 1.0], [10.0, 1.0], [0.0, 1.0]]', "path"),
    ('kind = "segments"\nsegments = [{kind = "straight", length = 5.0}, {kind = "clothoid", '
     'length = 1.0, k0 = 0.0, k1 = 100.0}]', "cusp"),
    ('kind = "segments"\nsegments = [{kind = "straight", length = 5.0}, {kind = "clothoid", '
     'length = 1.0, k0 = 0.0}]', "path.segments.1.k1"),
    ('kind = "waypoints"\npoints = [[0.0, 0.0], [1.0, 1.0]]', "path.points"),
    ('kind = "waypoints"\npoints = [[0.0, 0.0], [1.0], [2.0, 2.0], [3.0, 3.0]]', "path.points"),
    ('kind = "waypoints"\npoints = [[0.0, 0.0], [0.0, 0.0], [2.0, 2.0], [3.0, 3.0]]',
     "waypoints must be distinct"),
    ('kind = "arc"\nradius = 20.0\nangle = 0.0', "path"),
    ('kind = "straight"\nlength = 1e-6', "at least the front unit's contact length"),
    ('kind = "turn90"\nradius = 20.0\ntransition = 40.0', "transition"),
])
def test_impossible_paths(tmp_path, capsys, path_table, needle):
    assert_refused(tmp_path, capsys, "optimize", _ocp_path(path_table), needle)


def test_impossible_path_is_refused_by_the_library_too():
    from atvsteer.dynamics.params import vehicle_from_preset
    from atvsteer.ocp.path import arc
    from atvsteer.ocp.problem import PathReachError, Problem
    from atvsteer.ocp.solver import solve

    pr = Problem(vehicle=vehicle_from_preset("full_size", "articulated"),
                 path=arc(1.0, 90.0, lead_in=2.0), speed=2.0)
    with pytest.raises(PathReachError, match="smallest turning radius"):
        solve(pr)


# --- 6. the output place ------------------------------------------------------------------

def test_out_empty(tmp_path, capsys):
    assert_refused(tmp_path, capsys, "simulate", SIM, "--out: empty", out=None)


def test_out_is_a_file(tmp_path, capsys):
    (tmp_path / "f").write_text("keep me")
    code, lines = run_cli(tmp_path, capsys, "simulate", SIM, out="f")
    assert code == 2 and len(lines) == 1 and "exists and is not a folder" in lines[0]
    assert (tmp_path / "f").read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f", "s.toml"]


def test_out_below_a_file(tmp_path, capsys):
    (tmp_path / "f").write_text("keep me")
    code, lines = run_cli(tmp_path, capsys, "simulate", SIM, out="f/sub/out")
    assert code == 2 and len(lines) == 1 and "is a file" in lines[0]


def test_out_unwritable(tmp_path, capsys):
    (tmp_path / "s.toml").write_text(SIM)
    code = main(["simulate", str(tmp_path / "s.toml"), "--out", "/proc/atvsteer-test/out"])
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "cannot write" in lines[0]


def test_out_checked_before_the_run(tmp_path, capsys):
    (tmp_path / "f").write_text("x")
    # the scenario is valid and long: the bad --out must be refused before the work
    code, lines = run_cli(tmp_path, capsys, "optimize", OCP.replace("intervals = 30",
                                                                    "intervals = 400"), out="f")
    assert code == 2 and "not a folder" in lines[0]


def test_bad_input_leaves_earlier_output_untouched(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "timeseries.csv").write_text("old")
    code, _ = run_cli(tmp_path, capsys, "simulate", SIM + "[front]\nmass = nan\n")
    assert code == 2 and (out / "timeseries.csv").read_text() == "old"
    assert sorted(p.name for p in out.iterdir()) == ["timeseries.csv"]


def test_failure_during_the_run_cleans_up(tmp_path, capsys, monkeypatch):
    import atvsteer.scenarios.run as run_mod

    def boom(*a, **k):
        raise RuntimeError("a bug deep inside")

    monkeypatch.setattr(run_mod, "simulate", boom)
    code, lines = run_cli(tmp_path, capsys, "simulate", SIM)
    assert code == 1 and len(lines) == 1 and "internal error" in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_a_failed_baseline_is_no_failed_problem(tmp_path, capsys, monkeypatch):
    """The baseline is only a start: when it fails the optimiser starts from the
    kinematic guess, and the summary says so (no objective against a partial run)."""
    import atvsteer.ocp.solver as solver_mod

    real = solver_mod.run_baseline

    def failing(problem, model, controller):
        res = real(problem, model, controller)
        res.success = False
        res.stats["message"] = "baseline integration failed at t = 1 s (test)"
        return res

    monkeypatch.setattr(solver_mod, "run_baseline", failing)
    code, lines = run_cli(tmp_path, capsys, "optimize", OCP)
    summ = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summ["guess"] == "kinematic" and summ["baseline_reached_end"] is False
    assert summ["attempts"][0]["start"] == "kinematic"
    assert summ["objective"]["value_baseline"] is None  # NaN: no full baseline run
    assert summ["baseline_in_corridor"] is False
    assert code == (0 if summ["success"] else 1), lines
    assert summ["success"], summ["status"]
    assert (tmp_path / "out" / "baseline.csv").exists()


@pytest.mark.slow
def test_path_at_the_edge_of_reach_fails_honestly(tmp_path, capsys):
    # passes the quick reach check (7.3 m against 7.53 m less the corner cut), but no
    # profile stays in the corridor: the solver must say infeasible, exit 1, and hint
    text = _ocp_path('kind = "turn90"\nradius = 7.3').replace("intervals = 30", "intervals = 40")
    code, lines = run_cli(tmp_path, capsys, "optimize", text)
    assert code == 1, lines
    assert any("Infeasible_Problem_Detected" in line or "Restoration_Failed" in line
               for line in lines)
    assert lines[-1].startswith("hint: the path's smallest radius is 7.3 m")
    summ = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summ["success"] is False


# --- linearize and track ----------------------------------------------------------------

LIN = vehicle_only(SIM) + "[linearize]\nspeeds = [0.1, 0.2]\n"


@pytest.mark.parametrize("old,new,needle", [
    ("speeds = [0.1, 0.2]", "speeds = [0.1, 0.2]\nfoo = 1", "linearize.foo: unknown key"),
    ("speeds = [0.1, 0.2]", "speeds = []", "linearize.speeds"),
    ("speeds = [0.1, 0.2]", "speeds = [0.1, 99.0]", "linearize.speeds.1"),
    ("speeds = [0.1, 0.2]", "speeds = [0.1]\nsteer = [90.0]", "linearize.steer.0"),
    ("speeds = [0.1, 0.2]", "speeds = [0.1]\nomega = [10.0, 1.0]", "linearize.omega"),
    ("speeds = [0.1, 0.2]", "speeds = [0.1]\nstep = 0.5", "linearize.step"),
    ("speeds = [0.1, 0.2]", "speeds = [0.1]\nstep_duration = 1e9", "linearize.step_duration"),
    ("speeds = [0.1, 0.2]", "speeds = [" + ", ".join(["0.1"] * 100) + "]\nsteer = [" +
     ", ".join(["1.0"] * 5) + "]", "operating points"),
])
def test_linearize_values(tmp_path, capsys, old, new, needle):
    assert_refused(tmp_path, capsys, "linearize", LIN.replace(old, new), needle)


def test_linearize_skid_steer_is_a_ratio(tmp_path, capsys):
    text = vehicle_only(COUPLED) + "[linearize]\nsteer = [0.0]\n"
    assert_refused(tmp_path, capsys, "linearize", text, "linearize.steer.0")


TRK = OCP + "[track]\nmargin = 0.05\n"


@pytest.mark.parametrize("extra,needle", [
    ("", "track: missing required table"),
    ("[track]\nmargin = 0.9\n", "track.margin"),
    ("[track]\nweights = { e_y = -1.0 }\n", "track.weights.e_y"),
    ("[track]\nbogus = 1\n", "track.bogus: unknown key"),
    ("[track.truth]\n\"terrain.mu00\" = 0.4\n", "track.truth.terrain.mu00"),
    ("[track.truth]\n\"terrain.mu0\" = -0.4\n", "track.truth: terrain: mu0 = -0.4"),
    ("[track]\n[robustness]\nsamples = 2\n", "robustness.vary: missing required key"),
    ("[track]\n[robustness]\n[robustness.vary]\n\"terrain.mu0\" = { normal = 2.0 }\n",
     "standard deviation"),
    ("[track]\n[robustness]\n[robustness.vary]\nwheels = { normal = 0.1 }\n",
     "robustness.vary.wheels"),
    ("[track]\n[robustness]\nsamples = 0\n[robustness.vary]\nmass = { normal = 0.1 }\n",
     "robustness.samples"),
    ("[track]\n[robustness]\n[robustness.vary]\n\"front.road_wheels\" = { normal = 0.1 }\n",
     "road_wheels"),
])
def test_track_values(tmp_path, capsys, extra, needle):
    assert_refused(tmp_path, capsys, "track", OCP + extra, needle)


def test_track_sample_with_an_impossible_value_is_refused(tmp_path, capsys):
    text = TRK + "[robustness]\nsamples = 50\n[robustness.vary]\n" \
        "\"terrain.mu0\" = { uniform = [0.05, 5.0] }\n"
    assert_refused(tmp_path, capsys, "track", text, "robustness sample")


@pytest.mark.parametrize("command,table", [("track", "[track]\nmargin = 0.05\n"),
                                           ("mpc", "[mpc]\n")])
def test_closed_loops_refuse_known_ground(tmp_path, capsys, command, table):
    text = OCP + table + '[[ocp.patches]]\nstart = 8.0\nend = 16.0\n"terrain.mu0" = 0.45\n'
    assert_refused(tmp_path, capsys, command, text,
                   "ocp.patches: known ground is for open-loop runs")


def test_track_refuses_a_co_design(tmp_path, capsys):
    text = TRK + '[design]\n"front.bias" = [-0.1, 0.1]\n'
    assert_refused(tmp_path, capsys, "track", text, "design: a co-design profile")


# --- 7. files read back: replay ---------------------------------------------------------

#: A short optimum to replay (scale model, a 2 m straight, few intervals).
SHORT = """
layout = "articulated"
preset = "scale_model"
speed = 0.2
[path]
kind = "lane_change"
offset = 0.1
length = 2.0
[ocp]
intervals = 12
baseline = false
"""


@pytest.fixture(scope="module")
def optimum(tmp_path_factory):
    """An optimize folder (solution.csv, scenario.json, ...) of :data:`SHORT`."""
    root = tmp_path_factory.mktemp("opt")
    (root / "s.toml").write_text(SHORT)
    assert main(["optimize", str(root / "s.toml"), "--out", str(root / "run")]) == 0
    return root / "run"


def _edit_table(path, edit):
    lines = path.read_text().splitlines()
    path.write_text("\n".join(edit(lines)) + "\n")


def _nan_node(lines):
    head = lines[0].split(",")
    cells = lines[3].split(",")
    cells[head.index("e_y")] = "nan"
    return [*lines[:3], ",".join(cells), *lines[4:]]


def _swap_rows(lines):
    return [lines[0], lines[1], lines[3], lines[2], *lines[4:]]


def _extra_column(lines):
    return [lines[0] + ",mine", *(ln + ",1" for ln in lines[1:])]


def _ragged(lines):
    return [*lines[:2], lines[2] + ",1", *lines[3:]]


@pytest.mark.parametrize("file,edit,needle", [
    ("solution.csv", _nan_node, "column 'e_y', row 3: nan; every value must be finite"),
    ("solution.csv", lambda ln: ln[: len(ln) // 2], "rows; the grid of the scenario's [ocp]"),
    ("solution.csv", _swap_rows, "does not increase"),
    ("solution.csv", _extra_column, "column 'mine' is not one this table has"),
    ("solution.csv", _ragged, "row 2 has"),
    ("solution.csv", lambda ln: [ln[0]], "0 rows of numbers"),
    ("solution.csv", lambda ln: [], "no header"),
    ("scenario.json", lambda ln: ['{"layout": "single"'], "cannot read it as JSON"),
    ("scenario.json", lambda ln: ["[1, 2]"], "a JSON object of tables, not list"),
    ("scenario.json", lambda ln: [x.replace('"articulated"', '"single"') for x in ln],
     "layout of scenario.json"),
    ("scenario.json", lambda ln: [x.replace('"intervals": 12', '"intervals": 14')
                                  for x in ln], "has 15 nodes"),
    ("scenario.json", lambda ln: [x.replace('"speed": 0.2', '"speed": NaN') for x in ln],
     "speed"),
])
def test_replay_validates_what_it_reads(tmp_path, capsys, optimum, file, edit, needle):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(optimum, run)
    _edit_table(run / file, edit)
    code = main(["replay", str(run), "--out", str(tmp_path / "o")])
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert code == 2, lines
    assert len(lines) == 1 and needle in lines[0], lines
    assert str(run / file) in lines[0] or file in lines[0]
    assert "internal error" not in lines[0] and "Traceback" not in lines[0]
    assert not (tmp_path / "o").exists()


def test_replay_of_its_own_folder_plays_back(tmp_path, optimum):
    code = main(["replay", str(optimum), "--out", str(tmp_path / "o")])
    assert code == 0
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["reached_end"]
