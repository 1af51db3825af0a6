"""Mission design (:mod:`atvsteer.ocp.mission`): identities first, then the command.

The identities: a mission of one task is today's co-design of that task; two identical
tasks of weights w1, w2 are one task times w1 + w2; the sensitivities read from the
multipliers are the derivatives of the re-solved optimum (central differences).
"""

import dataclasses
import json
import math

import casadi as ca
import numpy as np
import pytest

from atvsteer.dynamics import vehicle_from_preset
from atvsteer.ocp.mission import (
    DesignVariable,
    Limit,
    Mission,
    MissionError,
    Task,
    prepare,
    solve_mission,
)
from atvsteer.ocp.path import lane_change
from atvsteer.ocp.problem import Problem
from atvsteer.ocp.solver import solve
from atvsteer.ocp.transcription import MultipleShooting

GRID = MultipleShooting(16)
JOINT = "joint.front_to_joint"


@pytest.fixture(scope="module")
def lane():
    """The full-size lane change at 2 m/s (its vehicle the paper's Table 1)."""
    return Problem(vehicle_from_preset("full_size", "articulated"), lane_change(3.5, 30.0),
                   2.0)


def _mission(pr, weights=(1.0,), lower=2.5, start=3.0, limit=None):
    tasks = tuple(Task(f"t{k}", pr, w, GRID) for k, w in enumerate(weights))
    limits = (Limit("peak_sprocket_force", limit),) if limit else ()
    return Mission(tasks, (DesignVariable(JOINT, lower, 3.7, start),), limits)


def test_one_task_is_the_codesign_of_that_task(lane):
    start = lane.vehicle.joint.front_to_joint
    cd = solve(dataclasses.replace(lane, design={JOINT: (2.5, 3.7)}), GRID)
    assert cd.success, cd.summary["status"]
    r = solve_mission(_mission(lane, start=start))
    assert r.success, r.status
    assert r.design[JOINT] == pytest.approx(cd.summary["design"][JOINT], abs=1e-6)
    assert r.objective == pytest.approx(cd.summary["objective"]["value_nlp"], rel=1e-7)
    # the task's own result is checked as optimize checks one: re-simulated, applied
    t = r.tasks["t0"]
    assert t.success and t.summary["resim_error_m"] < t.summary["resim_limit_m"]
    assert t.summary["design"][JOINT] == pytest.approx(r.design[JOINT])
    assert r.shares == {"t0": pytest.approx(1.0)}


def test_compiled_mission_derivatives_equal_casadis_own(lane):
    """The tasks' compiled blocks mapped into the mission (compile_derivatives), with a
    rating, a limit and the sizing cost on top: CasADi's derivatives of the whole NLP.
    The tasks' names are no CasADi names (a dot, a dash): they need not be."""
    tasks = (Task("lane 3.5m", lane, 2.0, GRID),
             Task("lane-1.5m/s", dataclasses.replace(lane, speed=1.5), 1.0, GRID))
    design = (DesignVariable(JOINT, 2.5, 3.7, 3.0), DesignVariable("front.bias", -0.05,
                                                                   0.05, 0.0),
              DesignVariable("steering.torque_max", 2000.0, 40000.0, 40000.0))
    joint = prepare(Mission(tasks, design, (Limit("peak_sprocket_force", 2e4),)))
    assert joint.stage_code == "compiled"
    ref = ca.nlpsol("ref", "ipopt", joint.nlp, {"print_time": False})
    rng = np.random.default_rng(5)
    x = joint.x0 * (1 + 0.01 * rng.normal(size=joint.x0.size))
    lam = rng.normal(size=joint.lbg.size)
    f0, g0 = (np.array(a).ravel() for a in ref.get_function("nlp_grad_f")(x, []))
    f1, g1 = (np.array(a).ravel() for a in joint.options["grad_f"](x, []))
    np.testing.assert_allclose(f1, f0, rtol=1e-12)
    np.testing.assert_allclose(g1, g0, rtol=1e-9, atol=1e-12 * np.max(np.abs(g0)))
    ga, Ja = ref.get_function("nlp_jac_g")(x, [])
    gb, Jb = joint.options["jac_g"](x, [])
    np.testing.assert_allclose(np.array(gb).ravel(), np.array(ga).ravel(), atol=1e-12)
    Ja, Jb = (np.array(ca.densify(J)) for J in (Ja, Jb))
    np.testing.assert_allclose(Jb, Ja, rtol=1e-9, atol=1e-11 * np.max(np.abs(Ja)))
    Ha = np.array(ca.densify(ref.get_function("nlp_hess_l")(x, [], 0.7, lam)))
    Hb = np.array(ca.densify(joint.options["hess_lag"](x, [], 0.7, lam)))
    assert not np.any(np.tril(Hb, -1))  # IPOPT's upper triangle
    np.testing.assert_allclose(Hb, np.triu(Ha), rtol=1e-8, atol=1e-10 * np.max(np.abs(Ha)))


def test_two_identical_tasks_are_one_task_times_the_sum_of_weights(lane):
    one = solve_mission(_mission(lane), resimulate=False)
    two = solve_mission(_mission(lane, weights=(2.0, 0.5)), resimulate=False)
    assert one.success and two.success
    assert two.objective == pytest.approx(2.5 * one.objective, rel=1e-7)
    assert two.design[JOINT] == pytest.approx(one.design[JOINT], abs=1e-6)
    assert two.shares == {"t0": pytest.approx(0.8), "t1": pytest.approx(0.2)}
    # the iterations grow little from one task to two (the blocks are independent)
    assert two.solver["iterations"] <= 1.5 * one.solver["iterations"] + 2


def test_sensitivities_are_the_derivatives_of_the_resolved_optimum(lane):
    free = solve_mission(_mission(lane))
    limit = 0.95 * free.tasks["t0"].summary["peak_sprocket_force_N"]
    base = solve_mission(_mission(lane, limit=limit), resimulate=False)
    assert base.success, base.status
    sens = {s["key"]: s for s in base.sensitivities}
    assert sens[JOINT]["active"] and sens[JOINT]["bound"] == "lower"
    lim = sens["limits.peak_sprocket_force"]
    assert lim["active"] and lim["d_objective_d_bound"] < 0  # a looser limit helps

    def resolved(**kw):
        r = solve_mission(_mission(lane, **{"limit": limit, **kw}), resimulate=False)
        assert r.success, r.status
        return r.objective

    h = 3e-3  # m of the joint's lower bound; the start (and so the scaling) stays put
    fd = (resolved(lower=2.5 + h) - resolved(lower=2.5 - h)) / (2 * h)
    assert sens[JOINT]["d_objective_d_bound"] == pytest.approx(fd, rel=1e-4)
    h = 3e-4 * limit  # N
    fd = (resolved(limit=limit + h) - resolved(limit=limit - h)) / (2 * h)
    assert lim["d_objective_d_bound"] == pytest.approx(fd, rel=1e-4)
    # an inactive bound is worth nothing, and says so
    assert not sens[JOINT]["bound"] == "upper"


def test_a_mission_that_no_design_can_do_fails_naming_the_task_and_limit(lane):
    r = solve_mission(_mission(lane, limit=1.0), resimulate=False)
    assert not r.success
    assert "task t0: the limit peak_sprocket_force <= 1 N" in r.status, r.status


@pytest.mark.parametrize("build,needle", [
    (lambda pr: Mission(()), "at least one task"),
    (lambda pr: Mission((Task("a", pr), Task("a", pr))), "two tasks are named 'a'"),
    (lambda pr: Mission((Task("a", pr),), (DesignVariable("front.colour", 0, 1, 0.5),)),
     "design.front.colour"),
    (lambda pr: Mission((Task("a", pr),), (), (Limit("peak_sinkage", 0.1),)),
     "no task reports it"),
    (lambda pr: Mission((Task("a", pr),), (), (Limit("peak_sprocket_force", 1e3, ("b",)),)),
     "task 'b' is not in the mission"),
    (lambda pr: Task("a", pr, -1.0), "weight = -1.0"),
    (lambda pr: Task("a", pr, math.inf), "weight = inf"),
    (lambda pr: DesignVariable(JOINT, 2.5, 3.7, 4.0), "start = 4 lies outside"),
    (lambda pr: DesignVariable(JOINT, 3.7, 2.5, 3.0), "must be below"),
    (lambda pr: Limit("peak_slip", 1.0), "allowed are"),
])
def test_bad_missions_are_refused_in_one_line(lane, build, needle):
    with pytest.raises(MissionError, match=needle.replace(".", r"\.").replace("(", r"\(")):
        build(lane)


# --- the command --------------------------------------------------------------------------

_MISSION = """
name = "small"
[vehicle]
layout = "articulated"
preset = "full_size"
speed = 2.0
[[tasks]]
name = "lane"
weight = 2.0
path = {{ kind = "lane_change", offset = 3.5, length = 30.0 }}
ocp = {{ objective = "slip", intervals = 16 }}
[[tasks]]
name = "turn"
weight = 1.0
path = {{ kind = "turn90", radius = 15.0, lead_in = 5.0, lead_out = 5.0 }}
ocp = {{ objective = "slip", intervals = 16 }}
{extra}
[design]
"joint.front_to_joint" = {{ min = 2.5, max = 3.7 }}
"steering.torque_max" = {{ min = 2000.0, max = 40000.0 }}
[check]
study_samples = {samples}
"""


def _write(tmp_path, extra="", samples=0, swap=()):
    text = _MISSION.format(extra=extra, samples=samples)
    for old, new in swap:
        assert old in text
        text = text.replace(old, new, 1)
    f = tmp_path / "m.toml"
    f.write_text(text)
    return f


@pytest.mark.parametrize("swap,extra,needle", [
    ((), '[[tasks]]\nname = "x"\nscenario = "missing.toml"\n', "tasks.x"),
    ((('name = "turn"', 'name = "lane"'),), "", "two tasks are named 'lane'"),
    ((("weight = 1.0", "weight = -1.0"),), "", "tasks.turn.weight = -1.0"),
    ((("weight = 1.0", "weight = nan"),), "", "tasks.turn.weight = nan"),
    ((('"joint.front_to_joint"', '"front.colour"'),), "", "design.front.colour"),
    ((("min = 2.5, max = 3.7", "min = 2.5, max = 3.7, start = 4.0"),), "", "start = 4 lies"),
    ((), "[limits]\npeak_sinkage = 0.1\n", "limits.peak_sinkage: no task reports it"),
    ((), "[limits]\npeak_slip = 0.1\n", "limits.peak_slip"),
    ((("intervals = 16 }", "intervals = 16, colour = 1 }"),), "", "tasks.lane"),
])
def test_design_refuses_bad_missions_in_one_line_writing_nothing(tmp_path, capsys, swap,
                                                                   extra, needle):
    from atvsteer.scenarios.cli import main

    f = _write(tmp_path, extra, swap=swap)
    out = tmp_path / "out"
    code = main(["design", str(f), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and needle in err[0], err
    assert not out.exists()


def test_design_refuses_its_output_over_its_mission(tmp_path, capsys):
    from atvsteer.scenarios.cli import main

    f = _write(tmp_path)
    code = main(["design", str(f), "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "reads" in err[0], err


def test_design_writes_a_design_each_task_replays(tmp_path, capsys):
    from atvsteer.scenarios.cli import main

    f = _write(tmp_path, samples=2)
    out = tmp_path / "out"
    assert main(["design", str(f), "--out", str(out), "--quiet"]) == 0, \
        capsys.readouterr().err
    d = json.loads((out / "design.json").read_text())
    assert d["success"] and d["status"] == "ok"
    assert set(d["tasks"]) == {"lane", "turn"}
    # the starting design, solved with every task's own steering, is no better
    assert d["objective"] <= d["objective_start"] * (1 + 1e-8)
    # nor is any point of the check study
    assert d["objective"] <= d["study_best"]["objective"] * (1 + 1e-8)
    assert sum(d["shares"].values()) == pytest.approx(1.0)
    # the torque rating is the largest steering torque a task needs (it costs a little):
    # every node keeps it, and the re-simulated peak is it to the transcription's error
    rating = d["design"]["steering.torque_max"]
    nodes = max(abs(v) for n in ("lane", "turn") for v in _column(
        out / "tasks" / n / "solution.csv", "joint_torque"))
    resim = max(t["peak_steering_torque_Nm"] for t in d["tasks"].values())
    assert nodes <= rating * (1 + 1e-8)
    assert resim == pytest.approx(rating, rel=0.05)
    for name in ("lane", "turn"):
        rp = tmp_path / f"replay_{name}"
        assert main(["replay", str(out / "tasks" / name), "--out", str(rp), "--quiet"]) == 0
    for png in ("design.png",):
        assert (out / png).stat().st_size > 10_000


def _column(path, name):
    from atvsteer.dynamics.io import read_columns

    return read_columns(path)[name]


@pytest.mark.slow
def test_the_decomposition_finds_the_joint_optimum(tmp_path):
    from atvsteer.scenarios.mission_run import load_mission, run_design

    job = load_mission(_write(tmp_path))
    joint = run_design(job, "joint").result
    dec = run_design(job, "decomposition", workers=2).result
    assert joint.success and dec.success, (joint.status, dec.status)
    assert dec.objective == pytest.approx(joint.objective, rel=1e-6)
    for k, v in joint.design.items():
        assert dec.design[k] == pytest.approx(v, rel=1e-4, abs=1e-6)


@pytest.mark.slow
def test_the_front_ends_at_the_first_bound_found_infeasible(lane):
    from atvsteer.ocp.mission import pareto, prepare

    m = Mission((Task("t0", lane, 1.0, GRID),),
                (DesignVariable("steering.torque_max", 1.0, 40000.0, 40000.0),))
    joint = prepare(m, second="steering.torque_max")
    best = solve_mission(m, second="steering.torque_max", resimulate=False)
    assert best.success, best.status
    rating = best.design["steering.torque_max"]
    front = pareto(joint, m, best, [0.9 * rating, 10.0, 5.0])
    assert [f.solver["second_bound"] for f in front] == [0.9 * rating, 10.0]
    assert front[0].success and front[0].objective > best.objective
    assert not front[1].success and "Infeasible" in front[1].status


def test_a_task_on_a_slope_carries_its_ground(tmp_path):
    """A task's ``ground`` table puts that task (and only it) on a slope."""
    from atvsteer.scenarios.mission_run import load_mission

    job = load_mission(_write(tmp_path, swap=(
        ('ocp = {{ objective = "slip", intervals = 16 }}\n[[tasks]]\nname = "turn"'.replace(
            "{{", "{").replace("}}", "}"),
         'ocp = { objective = "slip", intervals = 16 }\nground = { cross_slope = 12.0 }\n'
         '[[tasks]]\nname = "turn"'),)))
    grounds = {t.name: t.problem.vehicle.ground for t in job.mission.tasks}
    assert grounds["lane"].kind == "plane" and grounds["lane"].cross_slope == 12.0
    assert grounds["turn"].is_level
    assert job.scenarios["lane"]["ground"] == {"cross_slope": 12.0}
