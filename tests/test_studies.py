"""Design studies: design spaces, resumable store, pool against serial, failed points."""

import numpy as np
import pytest
from test_hostile import run_cli
from texts import ocp_lane_change

from atvsteer.scenarios.loader import read_toml
from atvsteer.scenarios.points import run_point
from atvsteer.scenarios.study_run import load_study, run_study_folder
from atvsteer.studies import Design, Store, point_key, run_study

BASE = """
layout = "articulated"
preset = "scale_model"
duration = 2.0
speed = 0.2
sample_dt = 0.1
[steering]
rate = 3.6
"""


def _study(tmp_path, design: str, extra: str = "") -> str:
    (tmp_path / "base.toml").write_text(BASE)
    return f'base = "base.toml"\n{extra}\n[design]\n{design}\n'


def test_designs():
    g = Design("grid", {"a": [1, 2, 3], "b": [0.1, 0.2]}).points()
    assert len(g) == 6 and g[0] == {"a": 1, "b": 0.1} and g[-1] == {"a": 3, "b": 0.2}
    lst = Design("list", {"a": [1, 2], "b": [5, 6]}).points()
    assert lst == [{"a": 1, "b": 5}, {"a": 2, "b": 6}]
    h = Design("lhs", {"a": [0.0, 1.0], "b": [-2.0, 2.0]}, samples=8, seed=3)
    pts = h.points()
    assert pts == h.points()  # the same seed gives the same points
    for key, (lo, hi) in (("a", (0.0, 1.0)), ("b", (-2.0, 2.0))):
        strata = sorted(int((p[key] - lo) / (hi - lo) * 8) for p in pts)
        assert strata == list(range(8))  # one sample in each of the 8 strata
    assert point_key({"a": 1, "b": 2}) == point_key({"b": 2, "a": 1})
    for bad in (dict(kind="grid", variables={}), dict(kind="lhs", variables={"a": [1.0, 0.0]}),
                dict(kind="list", variables={"a": [1], "b": [1, 2]})):
        with pytest.raises(ValueError):
            Design(**bad)


def _metrics(rows):
    return [(r["key"], r["status"], {k: round(v, 9) for k, v in r["metrics"].items()
                                     if v is not None}) for r in rows]


def test_killed_study_resumes_to_the_same_database(tmp_path):
    text = _study(tmp_path, 'kind = "grid"\n[design.variables]\n"front.bias" = [-0.05, 0.0, '
                            '0.05]\n"terrain.mu0" = [0.6, 0.8]')
    (tmp_path / "study.toml").write_text(text)
    study = load_study(tmp_path / "study.toml")
    whole = Store(tmp_path / "whole.sqlite")
    assert run_study(study.tasks, whole, run_point) == 6
    part = Store(tmp_path / "part.sqlite")
    assert run_study(study.tasks[:4], part, run_point) == 4  # "killed" after four points
    assert run_study(study.tasks, part, run_point) == 2  # the rerun computes only the rest
    assert run_study(study.tasks, part, run_point) == 0
    assert _metrics(part.rows()) == _metrics(whole.rows())
    # the bias is a design variable: the reused model must run each point's own bias
    slip = {r["point"]["front.bias"]: r["metrics"]["slip_energy_J"] for r in whole.rows()
            if r["point"]["terrain.mu0"] == 0.8}
    assert len(set(np.round(list(slip.values()), 6))) == 3


def test_process_pool_gives_the_rows_of_a_serial_run(tmp_path):
    text = _study(tmp_path, 'kind = "lhs"\nsamples = 5\n[design.variables]\n'
                            '"front.cg_height" = [0.08, 0.14]\n"joint.height" = [0.05, 0.1]')
    (tmp_path / "study.toml").write_text(text)
    study = load_study(tmp_path / "study.toml")
    serial, pool = Store(tmp_path / "s.sqlite"), Store(tmp_path / "p.sqlite")
    run_study(study.tasks, serial, run_point, workers=1)
    run_study(study.tasks, pool, run_point, workers=2)
    assert _metrics(pool.rows()) == _metrics(serial.rows())


def test_a_point_that_raises_gets_its_row_with_the_error(tmp_path):
    (tmp_path / "base.toml").write_text(BASE)
    task = {"key": "k", "idx": 0, "point": {}, "command": "steady",  # no [sweep]: raises
            "scenario": read_toml(tmp_path / "base.toml"), "source": "base.toml"}
    row = run_point(task)
    assert row["status"] == "error" and "sweep" in row["error"]
    store = Store(tmp_path / "x.sqlite")
    store.add(row)
    assert store.rows()[0]["error"] == row["error"]
    # reported, but a rerun tries the point again (the cause may be fixed since); a
    # point that ran and failed is done
    assert store.todo([task]) == [task]
    store.add({**row, "status": "failed"})
    assert store.todo([task]) == []


def test_study_command_writes_database_csv_and_figures(tmp_path, capsys):
    text = _study(tmp_path, 'kind = "grid"\n[design.variables]\n"front.bias" = [0.0, 0.05]\n'
                            '"terrain.mu0" = [0.6, 0.8]',
                  'metrics = ["slip_energy_J", "min_load_N"]\n'
                  'pareto = ["slip_energy_J", "min_load_N"]')
    code, lines = run_cli(tmp_path, capsys, "study", text)
    assert code == 0, lines
    out = tmp_path / "out"
    for f in ("study.sqlite", "study.csv", "study_front.bias.png", "study_terrain.mu0.png",
              "study_heatmap.png", "study_pareto.png"):
        assert (out / f).exists(), f
    csv_lines = (out / "study.csv").read_text().splitlines()
    assert csv_lines[0].startswith("idx,front.bias,terrain.mu0,status,slip_energy_J,min_load_N")
    assert len(csv_lines) == 5
    res = run_study_folder(load_study(tmp_path / "s.toml"), out)  # nothing left to run
    assert res["run_now"] == 0 and res["ok"] == 4


@pytest.mark.parametrize("design,extra,needle", [
    ('kind = "grid"\n[design.variables]', "", "design.variables: the design is empty"),
    ('kind = "lhs"\n[design.variables]\n"front.bias" = [0.1, -0.1]', "", "min < max"),
    ('kind = "cube"\n[design.variables]\n"front.bias" = [0.1]', "", "design.kind"),
    ('kind = "grid"\n[design.variables]\n"front.mas" = [1.0]', "", "front.mas: unknown key"),
    ('kind = "grid"\n[design.variables]\n"front.bias" = [2.0]', "", "bias"),
    ('kind = "grid"\n[design.variables]\n"front.bias" = [0.0]', 'metrics = ["fuel"]',
     "metrics: 'fuel' is no metric"),
    ('kind = "grid"\n[design.variables]\n"front.bias" = [0.0]', "colour = 1", "colour"),
])
def test_bad_study_files(tmp_path, capsys, design, extra, needle):
    code, lines = run_cli(tmp_path, capsys, "study", _study(tmp_path, design, extra))
    assert code == 2, lines
    assert len(lines) == 1 and needle in lines[0], lines
    assert sorted(p.name for p in tmp_path.iterdir()) == ["base.toml", "s.toml"]


def test_dask_local_cluster_gives_the_rows_of_the_process_pool(tmp_path):
    text = _study(tmp_path, 'kind = "grid"\n[design.variables]\n"front.bias" = [0.0, 0.05]\n'
                            '"terrain.mu0" = [0.6, 0.8]')
    (tmp_path / "study.toml").write_text(text)
    study = load_study(tmp_path / "study.toml")
    from atvsteer.studies.runner import run_study_dask

    pool, dask = Store(tmp_path / "p.sqlite"), Store(tmp_path / "d.sqlite")
    run_study(study.tasks, pool, run_point, workers=2)
    assert run_study_dask(study.tasks[:2], dask, "local", run_point) == 2
    assert run_study_dask(study.tasks, dask, "local", run_point) == 2  # resumes: the other two
    assert _metrics(dask.rows()) == _metrics(pool.rows())


def test_structural_choices_are_design_variables(tmp_path):
    # locked against split inter-unit coupling: two structures, two models, both rows
    text = _study(tmp_path, 'kind = "grid"\n[design.variables]\n'
                            '"drivetrain.inter_unit" = ["locked", "split"]')
    (tmp_path / "study.toml").write_text(text)
    study = load_study(tmp_path / "study.toml")
    store = Store(tmp_path / "x.sqlite")
    run_study(study.tasks, store, run_point)
    rows = store.rows()
    assert [r["point"]["drivetrain.inter_unit"] for r in rows] == ["locked", "split"]
    assert all(r["status"] == "ok" for r in rows)
    assert rows[0]["scenario_hash"] != rows[1]["scenario_hash"]


def test_a_study_killed_midway_resumes_to_the_uninterrupted_database(tmp_path):
    import signal
    import sqlite3
    import subprocess
    import sys
    import time

    (tmp_path / "base.toml").write_text(BASE.replace("duration = 2.0", "duration = 20.0"))
    (tmp_path / "s.toml").write_text('base = "base.toml"\n[design]\nkind = "lhs"\nsamples = 12\n'
                                     '[design.variables]\n"terrain.mu0" = [0.5, 0.9]\n')
    cmd = [sys.executable, "-m", "atvsteer.scenarios.cli", "study", str(tmp_path / "s.toml")]
    proc = subprocess.Popen(cmd + ["--out", str(tmp_path / "killed")],
                            stderr=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
    db = tmp_path / "killed" / "study.sqlite"
    n = 0
    for _ in range(600):  # until a few rows are in, then kill it hard
        time.sleep(0.05)
        if db.exists():
            try:
                n = sqlite3.connect(db).execute("SELECT COUNT(*) FROM points").fetchone()[0]
            except sqlite3.OperationalError:
                n = 0
            if n >= 3:
                break
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert 3 <= n < 12, n
    assert subprocess.run(cmd + ["--out", str(tmp_path / "killed")]).returncode == 0
    assert subprocess.run(cmd + ["--out", str(tmp_path / "whole")]).returncode == 0
    killed, whole = Store(db), Store(tmp_path / "whole" / "study.sqlite")
    assert len(killed.rows()) == 12
    assert _metrics(killed.rows()) == _metrics(whole.rows())


def test_a_dask_worker_that_dies_midway_costs_no_row(tmp_path):
    # a worker is killed while the points run: its point is run again elsewhere and the
    # study still has exactly one row per point, equal to the process pool's
    import os
    import threading
    import time

    from distributed import Client, LocalCluster

    from atvsteer.studies.runner import run_study_dask

    (tmp_path / "base.toml").write_text(BASE.replace("duration = 2.0", "duration = 30.0"))
    (tmp_path / "s.toml").write_text('base = "base.toml"\n[design]\nkind = "lhs"\nsamples = 8\n'
                                     '[design.variables]\n"terrain.mu0" = [0.5, 0.9]\n')
    study = load_study(tmp_path / "s.toml")
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        store = Store(tmp_path / "d.sqlite")
        box = {}
        th = threading.Thread(target=lambda: box.update(
            n=run_study_dask(study.tasks, Store(tmp_path / "d.sqlite"),
                             cluster.scheduler_address, run_point)))
        th.start()
        killed = False
        for _ in range(400):  # kill one worker once it is busy
            time.sleep(0.05)
            busy = [w for w, ts in client.processing().items() if ts]
            if busy:
                killed = True
                try:
                    client.run(os._exit, 1, workers=[busy[0]])
                except OSError:  # the worker died during the call: that is the point
                    pass
                break
        th.join(timeout=300)
        assert killed and box.get("n") == 8
    pool = Store(tmp_path / "p.sqlite")
    run_study(study.tasks, pool, run_point, workers=2)
    assert len(store.rows()) == 8
    assert _metrics(store.rows()) == _metrics(pool.rows())


def test_a_changed_base_scenario_reruns_its_points(tmp_path):
    """Rows are keyed by the design point and the resolved scenario's hash: after the
    base changes, a rerun into the same folder recomputes every point (no stale row)."""
    text = _study(tmp_path, 'kind = "list"\n[design.variables]\n"front.bias" = [0.0, 0.05]')
    (tmp_path / "study.toml").write_text(text)
    out = tmp_path / "out"
    first = run_study_folder(load_study(tmp_path / "study.toml"), out, timing=False)
    assert first["run_now"] == 2
    again = run_study_folder(load_study(tmp_path / "study.toml"), out, timing=False)
    assert again["run_now"] == 0  # nothing changed: nothing to run
    (tmp_path / "base.toml").write_text(BASE.replace("speed = 0.2", "speed = 0.3"))
    changed = run_study_folder(load_study(tmp_path / "study.toml"), out, timing=False)
    assert changed["run_now"] == 2 and changed["ok"] == 2
    new_hashes = {t["key"]: t["scenario_hash"]
                  for t in load_study(tmp_path / "study.toml").tasks}
    store = Store(out / "study.sqlite")
    try:
        rows = store.rows()
    finally:
        store.close()
    assert len(rows) == 2  # one row per point, the stale ones replaced
    assert all(r["scenario_hash"] == new_hashes[r["key"]] for r in rows)
    assert {r["point"]["front.bias"] for r in first["rows"]} == {0.0, 0.05}
    speed = [r["metrics"]["final.vx_front"] for r in changed["rows"]]
    assert all(v > 0.25 for v in speed), speed  # the 0.3 m/s runs, not the 0.2 m/s ones


def test_a_shrunk_design_reports_its_own_points_only(tmp_path):
    text = _study(tmp_path, 'kind = "list"\n[design.variables]\n"front.bias" = '
                            '[0.0, 0.02, 0.04, 0.06]')
    (tmp_path / "study.toml").write_text(text)
    out = tmp_path / "out"
    run_study_folder(load_study(tmp_path / "study.toml"), out, timing=False)
    (tmp_path / "study.toml").write_text(text.replace("[0.0, 0.02, 0.04, 0.06]",
                                                      "[0.0, 0.02, 0.03]"))
    res = run_study_folder(load_study(tmp_path / "study.toml"), out, timing=False)
    assert res["points"] == 3 and res["run_now"] == 1 and res["ok"] == 3
    with open(out / "study.csv") as fh:
        biases = [line.split(",")[1] for line in fh.read().splitlines()[1:]]
    assert biases == ["0", "0.02", "0.03"]


def test_an_optimize_study_can_warm_start_its_points(tmp_path, capsys):
    (tmp_path / "base.toml").write_text(ocp_lane_change(30))
    design = 'kind = "grid"\n[design.variables]\n"front.bias" = [0.0, 0.02, 0.04]'
    (tmp_path / "study.toml").write_text(f'base = "base.toml"\nwarm_start = true\n'
                                         f'[design]\n{design}\n')
    study = load_study(tmp_path / "study.toml")
    assert all(t["warm_start"] for t in study.tasks)
    rows = [run_point(t) for t in study.tasks]
    assert [r["status"] for r in rows] == ["ok", "ok", "ok"]
    cold = [run_point({**t, "warm_start": False}) for t in study.tasks]
    # the first point has no earlier optimum; the later ones start from their neighbour's
    assert rows[0]["metrics"]["iterations"] == cold[0]["metrics"]["iterations"]
    assert sum(r["metrics"]["iterations"] for r in rows[1:]) < sum(
        r["metrics"]["iterations"] for r in cold[1:])
    for w, c in zip(rows, cold, strict=True):
        assert w["metrics"]["slip_energy_J"] == pytest.approx(c["metrics"]["slip_energy_J"],
                                                              rel=1e-3)


def test_warm_start_is_for_optimize_studies_only(tmp_path, capsys):
    text = _study(tmp_path, 'kind = "grid"\n[design.variables]\n"front.bias" = [0.0, 0.02]',
                  "warm_start = true")
    code, err = run_cli(tmp_path, capsys, "study", text)
    assert code == 2 and len(err) == 1 and "warm_start: for optimize studies only" in err[0]
