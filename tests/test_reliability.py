"""The study machinery, stores, Dask and signals under hostile conditions.

The promise: one line on stderr, exit 2 for bad input and 1 for a run that could not
go on (with a reason), 130 for Ctrl-C and 143 for SIGTERM, nothing written half-way, no
"internal error", and a resumed study with exactly one row per current design point,
none from an interrupted point.
"""

import os
import signal
import sqlite3
import subprocess
import sys
import time

import pytest
from test_interrupt import default_sigint
from texts import SIM, ocp_lane_change

from atvsteer.scenarios.cli import main

#: A simulate base of about a second per point (scale model, 12 s of steering).
BASE = SIM.replace("duration = 2.0", "duration = 12.0")


def _study(tmp_path, design='kind = "list"\n[design.variables]\n"front.bias" = '
                             '[0.0, 0.02]', extra=""):
    (tmp_path / "base.toml").write_text(BASE)
    p = tmp_path / "study.toml"
    p.write_text(f'base = "base.toml"\n{extra}\n[design]\n{design}\n')
    return p


def _run(tmp_path, capsys, *args):
    code = main(list(args))
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()
           and not line.startswith(("study: [", "base: ["))]
    return code, err


def _one_line(code, err, status, needle):
    assert code == status, err
    assert len(err) == 1, err
    assert needle in err[0], err[0]
    assert "internal error" not in err[0] and "Traceback" not in err[0]


# --- stores -----------------------------------------------------------------------------

def test_a_corrupted_store_is_refused_in_one_line(tmp_path, capsys):
    study = _study(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / "study.sqlite").write_bytes(os.urandom(4096))
    code, err = _run(tmp_path, capsys, "study", str(study), "--out", str(out))
    _one_line(code, err, 2, "study.sqlite: not a study database")
    assert sorted(p.name for p in out.iterdir()) == ["study.sqlite"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes a read-only file anyway")
def test_a_read_only_store_with_points_to_run_says_so(tmp_path, capsys):
    study = _study(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    sqlite3.connect(out / "study.sqlite").close()
    os.chmod(out / "study.sqlite", 0o444)
    code, err = _run(tmp_path, capsys, "study", str(study), "--out", str(out))
    _one_line(code, err, 1, "cannot record")


def test_a_read_only_store_is_refused_before_any_point_runs(tmp_path):
    """As root a file's mode does not stop a write: a query-only database stands in."""
    from atvsteer.studies import Store, StudyError

    store = Store(tmp_path / "s.sqlite")
    store.db.execute("PRAGMA query_only = ON")
    with pytest.raises(StudyError, match="cannot record the study's points"):
        store.check_writable()
    with pytest.raises(StudyError, match="cannot record the point"):
        store.add({"key": "k", "idx": 0, "point": {}, "scenario_hash": "h",
                   "status": "ok", "metrics": {}, "wall_time_s": 0.0})


def test_two_writers_of_one_point_leave_one_row(tmp_path):
    """Two study runs into one folder at once: the second row of a point replaces the
    first (it was "IntegrityError: UNIQUE constraint" before)."""
    from atvsteer.studies import Store

    a, b = Store(tmp_path / "s.sqlite"), Store(tmp_path / "s.sqlite")
    row = {"key": "k", "idx": 0, "point": {"x": 1}, "scenario_hash": "h", "status": "ok",
           "metrics": {"m": 1.0}, "wall_time_s": 0.1}
    a.add(row)
    b.add({**row, "metrics": {"m": 2.0}})
    assert [r["metrics"] for r in a.rows()] == [{"m": 2.0}]
    a.close()
    b.close()


# --- Dask -------------------------------------------------------------------------------

@pytest.mark.parametrize(("address", "status", "needle"), [
    ("tcp://127.0.0.1:9", 1, "no scheduler answered within 1 s"),  # unreachable: a failed run
    ("no such scheme://x", 2, "no scheduler address"),  # no address at all: bad input
])
def test_a_scheduler_that_cannot_serve_writes_nothing(tmp_path, capsys, monkeypatch, address,
                                                      status, needle):
    from atvsteer.studies import runner

    # wait 1 s for the unreachable scheduler, not the default 10 s
    monkeypatch.setattr(runner.connect, "__defaults__", (1.0,))
    study = _study(tmp_path)
    out = tmp_path / "out"
    code, err = _run(tmp_path, capsys, "study", str(study), "--out", str(out), "--dask",
                     address)
    _one_line(code, err, status, needle)
    assert not out.exists()


# --- work limits and study semantics ----------------------------------------------------

def test_a_huge_grid_is_refused_before_any_work(tmp_path, capsys):
    values = "[" + ", ".join(str(0.01 * k) for k in range(20)) + "]"
    keys = ["front.bias", "rear.bias", "front.cg_height", "rear.cg_height", "terrain.mu0",
            "terrain.slip_constant", "front.mass", "rear.mass"]
    design = 'kind = "grid"\n[design.variables]\n' + "\n".join(
        f'"{k}" = {values}' for k in keys)
    study = _study(tmp_path, design)
    t0 = time.perf_counter()
    code, err = _run(tmp_path, capsys, "study", str(study), "--out", str(tmp_path / "out"))
    _one_line(code, err, 2, "2.56e+10 points, more than the limit")
    assert time.perf_counter() - t0 < 10
    assert not (tmp_path / "out").exists()


def test_a_command_the_base_cannot_run_is_refused(tmp_path, capsys):
    study = _study(tmp_path, extra='command = "steady"')
    code, err = _run(tmp_path, capsys, "study", str(study), "--out", str(tmp_path / "out"))
    _one_line(code, err, 2, "sweep: missing required table [sweep]")
    assert not (tmp_path / "out").exists()


def test_a_pareto_of_unknown_metrics_is_refused(tmp_path, capsys):
    study = _study(tmp_path, extra='pareto = ["slip_energy_J", "no_such_metric"]')
    code, err = _run(tmp_path, capsys, "study", str(study), "--out", str(tmp_path / "out"))
    _one_line(code, err, 2, "pareto: 'no_such_metric' is no metric")
    assert not (tmp_path / "out").exists()


# --- old cases --------------------------------------------------------------------------

def test_a_hold_at_the_start_runs(tmp_path, capsys):
    (tmp_path / "s.toml").write_text(BASE.replace("rate = 3.6", "rate = 3.6\nhold = 1e-9"))
    code, err = _run(tmp_path, capsys, "simulate", str(tmp_path / "s.toml"), "--out",
                     str(tmp_path / "out"), "--quiet")
    assert code == 0, err


def test_a_reversed_waypoint_path_says_one_line(tmp_path, capsys):
    text = ocp_lane_change(30).replace(
        'kind = "lane_change"\noffset = 3.5\nlength = 30.0',
        'kind = "waypoints"\npoints = [[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [10.0, 0.0], '
        '[0.0, 0.0]]')
    (tmp_path / "s.toml").write_text(text)
    code, err = _run(tmp_path, capsys, "optimize", str(tmp_path / "s.toml"), "--out",
                     str(tmp_path / "out"))
    _one_line(code, err, 2, "waypoints reverse")


# --- signals ----------------------------------------------------------------------------

def test_an_interrupted_point_leaves_no_row(monkeypatch):
    """A Ctrl-C that a CasADi call turned into an error raises; it is no error row."""
    from atvsteer.dynamics import interrupt
    from atvsteer.scenarios import points

    def swallowed(s):
        interrupt._STATE["hit"] = True  # what the SIGINT handler records
        raise RuntimeError("IDAS failed (it caught the KeyboardInterrupt)")

    monkeypatch.setitem(points._RUNNERS, "simulate", swallowed)
    monkeypatch.setitem(interrupt._STATE, "hit", False)
    task = {"key": "k", "idx": 0, "point": {}, "command": "simulate",
            "scenario": __import__("tomllib").loads(BASE), "source": "<test>"}
    with pytest.raises(KeyboardInterrupt):
        points.run_point(task)


def _start(args, tmp_path):
    env = dict(os.environ, ATVSTEER_PROGRESS="1")
    return subprocess.Popen([sys.executable, "-m", "atvsteer.scenarios.cli", *args],
                            stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                            env=env, cwd=tmp_path, preexec_fn=default_sigint)


def test_sigterm_during_a_solve_cleans_up_and_exits_143(tmp_path):
    (tmp_path / "s.toml").write_text(ocp_lane_change(400))
    out = tmp_path / "out"
    out.mkdir()
    (out / "earlier.csv").write_text("earlier result\n")
    proc = _start(["optimize", str(tmp_path / "s.toml"), "--out", str(out)], tmp_path)
    for line in proc.stderr:
        if "solving with ipopt" in line:
            break
    else:
        pytest.fail("the solve never started")
    time.sleep(1.0)
    assert proc.poll() is None
    t0 = time.perf_counter()
    proc.send_signal(signal.SIGTERM)
    err = proc.communicate(timeout=60)[1]
    assert time.perf_counter() - t0 < 20
    assert proc.returncode == 143, err
    assert err.strip().splitlines()[-1].startswith("error: terminated (SIGTERM)")
    assert sorted(p.name for p in out.iterdir()) == ["earlier.csv"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "s.toml"]  # no staging


def _rows(db):
    with sqlite3.connect(db) as con:
        return con.execute("SELECT key, status FROM points").fetchall()


@pytest.mark.parametrize("sig,status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
@pytest.mark.parametrize("workers", [1, pytest.param(2, marks=pytest.mark.slow),
                                     pytest.param("dask", marks=pytest.mark.slow)])
def test_a_study_stopped_during_a_point_resumes_with_one_row_per_point(
        tmp_path, sig, status, workers):
    """1 worker (this process), 2 pool workers, or a Dask LocalCluster of two."""
    # optimize points (a few seconds each), so that the signal falls during one
    design = 'kind = "list"\n[design.variables]\n"front.bias" = [0.0, 0.01, 0.02, 0.03]'
    study = _study(tmp_path, design)
    (tmp_path / "base.toml").write_text(ocp_lane_change(40))
    out = tmp_path / "out"
    args = ["study", str(study), "--out", str(out)] + (
        ["--dask", "local"] if workers == "dask" else ["--workers", str(workers)])
    proc = _start(args, tmp_path)
    db = out / "study.sqlite"
    t_end = time.time() + 120
    while time.time() < t_end and not (db.exists() and _rows(db)):
        time.sleep(0.2)  # the first point is done: the others are under way
    assert proc.poll() is None, "the study finished before the signal"
    proc.send_signal(sig)
    err = proc.communicate(timeout=60)[1]
    assert proc.returncode == status, err
    before = _rows(db)
    assert 1 <= len(before) < 4 and all(st == "ok" for _, st in before), before
    done = subprocess.run([sys.executable, "-m", "atvsteer.scenarios.cli", *args],
                          capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert done.returncode == 0, done.stderr
    after = _rows(db)
    assert len(after) == 4 and len({k for k, _ in after}) == 4
    assert all(st == "ok" for _, st in after), after


def test_sigterm_to_a_background_job_cleans_up_too(tmp_path):
    """A job started with SIGINT ignored (a shell's background job, some schedulers)
    still handles SIGTERM: exit 143 and no staging folder left (it was killed as is)."""
    (tmp_path / "s.toml").write_text(ocp_lane_change(400))
    out = tmp_path / "out"
    env = dict(os.environ)
    proc = subprocess.Popen([sys.executable, "-m", "atvsteer.scenarios.cli", "optimize",
                             str(tmp_path / "s.toml"), "--out", str(out)],
                            stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    for line in proc.stderr:
        if "solving with ipopt" in line:
            break
    else:
        pytest.fail("the solve never started")
    proc.send_signal(signal.SIGTERM)
    err = proc.communicate(timeout=60)[1]
    assert proc.returncode == 143, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]  # no staging, no out


def test_track_asks_the_scheduler_before_it_plans(tmp_path, capsys, monkeypatch):
    """A closed loop with a Monte Carlo on --dask: a scheduler that does not answer stops
    the run before the planning solve (which would take seconds), nothing written."""
    from texts import ocp_lane_change

    from atvsteer.ocp import solver
    from atvsteer.studies import runner

    monkeypatch.setattr(runner.connect, "__defaults__", (1.0,))
    planned = []
    monkeypatch.setattr(solver, "solve", lambda *a, **k: planned.append(1))
    scen = tmp_path / "t.toml"
    scen.write_text(ocp_lane_change(10) + '[track]\n[robustness]\nsamples = 2\n'
                    '[robustness.vary]\n"terrain.mu0" = { uniform = [0.9, 1.1] }\n')
    out = tmp_path / "out"
    code, err = _run(tmp_path, capsys, "track", str(scen), "--out", str(out), "--dask",
                     "tcp://127.0.0.1:9")
    _one_line(code, err, 1, "no scheduler answered within 1 s")
    assert not planned and not out.exists()


@pytest.mark.parametrize("flag", [["--dask", "local"], ["--workers", "2"]])
def test_track_refuses_a_pool_without_a_monte_carlo(tmp_path, capsys, flag):
    from texts import ocp_lane_change

    scen = tmp_path / "t.toml"
    scen.write_text(ocp_lane_change(10) + '[track]\nmargin = 0.05\n')
    code, err = _run(tmp_path, capsys, "track", str(scen), "--out", str(tmp_path / "o"), *flag)
    _one_line(code, err, 2, f"{flag[0]}: ")
    assert "no [robustness] Monte Carlo" in err[0]
