"""Compiled stage derivatives (ocp.compiled): the same NLP, its derivatives in C, cached.

Against CasADi's own derivatives of the uncompiled NLP at one point, then the same
optimum, the cache reused by another problem of the structure and by another process,
and the fallbacks.
"""

import dataclasses
import os
import subprocess
import sys
import tomllib

import casadi as ca
import numpy as np
import pytest
from texts import ocp_lane_change

from atvsteer.dynamics import codegen
from atvsteer.dynamics.model import build_model
from atvsteer.ocp import compiled
from atvsteer.ocp.baseline import run_baseline
from atvsteer.ocp.solver import SolveOptions, guess_from_simulation, solve, stage_code
from atvsteer.ocp.transcription import TERMS
from atvsteer.scenarios.loader import parse_scenario
from atvsteer.scenarios.ocp_run import problem_from_scenario


def _problem(layout="articulated", intervals=20, **ocp):
    text = ocp_lane_change(intervals).replace('layout = "articulated"', f'layout = "{layout}"')
    d = tomllib.loads(text)
    d["ocp"].update(ocp)
    s = parse_scenario(d, "lane")
    pr, tr, _ = problem_from_scenario(s)
    return pr, tr, build_model(s.vehicle)


#: co-design variables: a parameter and an input (the joint's position, the front bias)
CO_DESIGN = {"joint.front_to_joint": (2.5, 3.7), "front.bias": (-0.1, 0.1)}


@pytest.mark.parametrize("layout, design", [("articulated", {}), ("single", {}),
                                            ("articulated", CO_DESIGN)])
def test_compiled_derivatives_equal_casadis_own(layout, design):
    pr, tr, model = _problem(layout)
    pr = dataclasses.replace(pr, design=design)
    T = tr.build(pr, model)
    assert T.nd == len(design)
    cs, info = stage_code(T)
    assert cs is not None, info
    opts = compiled.nlp_options(T, cs)
    w = guess_from_simulation(T, run_baseline(pr, model))
    scales = np.maximum(np.abs(T.terms(w, np.ones(len(TERMS)))), 1e-9)
    P = T.parameters(scales)
    ref = ca.nlpsol("ref", "ipopt", T.nlp, {"print_time": False, "ipopt.print_level": 0})
    lam = np.random.default_rng(3).normal(size=T.nlp["g"].numel())
    f0, g0 = (np.array(a).ravel() for a in ref.get_function("nlp_grad_f")(w, P))
    f1, g1 = (np.array(a).ravel() for a in opts["grad_f"](w, P))
    np.testing.assert_allclose(f1, f0, rtol=1e-12)
    np.testing.assert_allclose(g1, g0, rtol=1e-9, atol=1e-12 * np.max(np.abs(g0)))
    ga, Ja = ref.get_function("nlp_jac_g")(w, P)
    gb, Jb = opts["jac_g"](w, P)
    np.testing.assert_allclose(np.array(gb).ravel(), np.array(ga).ravel(), atol=1e-12)
    Ja, Jb = (np.array(ca.densify(J)) for J in (Ja, Jb))
    np.testing.assert_allclose(Jb, Ja, rtol=1e-9, atol=1e-11 * np.max(np.abs(Ja)))
    Ha = np.array(ca.densify(ref.get_function("nlp_hess_l")(w, P, 0.7, lam)))
    Hb = np.array(ca.densify(opts["hess_lag"](w, P, 0.7, lam)))
    assert not np.any(np.tril(Hb, -1))  # IPOPT's upper triangle
    np.testing.assert_allclose(Hb, np.triu(Ha), rtol=1e-8, atol=1e-10 * np.max(np.abs(Ha)))


@pytest.mark.parametrize("layout, design", [("articulated", {}), ("articulated", CO_DESIGN)])
def test_the_first_order_function_equals_the_whole_to_the_last_bit(layout, design):
    """``stage_first`` (no Hessian) gives the whole function's other outputs bit for bit."""
    pr, tr, model = _problem(layout)
    T = tr.build(dataclasses.replace(pr, design=design), model)
    cs, info = stage_code(T)
    assert cs is not None, info
    rng = np.random.default_rng(5)
    x = [rng.normal(size=cs.fn.size_in(i)) for i in range(cs.fn.n_in())]
    x[3] = np.abs(x[3]) + 0.1  # interval lengths
    whole, first = cs.fn(*x), cs.first(*x)
    assert cs.first.n_out() == cs.fn.n_out() - 1 and "hess" not in cs.first.name_out()
    for k in range(cs.first.n_out()):
        assert cs.first.name_out(k) == cs.fn.name_out(k)
        assert np.array_equal(np.array(first[k]), np.array(whole[k]))


def test_compiled_and_uncompiled_give_the_same_optimum():
    pr, tr, model = _problem()
    a = solve(pr, tr, model=model, options=SolveOptions(compile=False))
    b = solve(pr, tr, model=model, options=SolveOptions(compile=True))
    assert a.success and b.success
    assert a.summary["stage_code"]["status"].startswith("uncompiled")
    assert b.summary["stage_code"]["status"] in ("compiled", "cache hit")
    fa, fb = a.summary["objective"]["value_nlp"], b.summary["objective"]["value_nlp"]
    assert abs(fa - fb) <= 1e-8 * abs(fa)
    assert a.summary["iterations"] == b.summary["iterations"]


def test_another_problem_of_the_structure_reuses_the_cache(monkeypatch):
    """Other parameter values, another speed and corridor: no new compile."""
    pr, tr, model = _problem()
    first = solve(pr, tr, model=model)
    assert first.success
    # this structure's libraries (the cache is shared with other test workers)
    mine = f"stage_{first.summary['stage_code']['key']}*.so"
    n_libs = len(list(compiled.cache_dir().glob(mine)))

    def no_compiler(*a, **k):
        raise AssertionError("compiled again")

    monkeypatch.setattr(codegen.subprocess, "run", no_compiler)
    monkeypatch.setattr(codegen.subprocess, "Popen", no_compiler)
    v = pr.vehicle
    other = dataclasses.replace(pr, speed=2.5, tolerance=0.15, vehicle=dataclasses.replace(
        v, terrain=dataclasses.replace(v.terrain, mu0=0.55)))
    res = solve(other, tr, model=model)  # a fresh transcription: the cache on disk
    assert res.success and res.summary["stage_code"]["status"] == "cache hit"
    assert len(list(compiled.cache_dir().glob(mine))) == n_libs >= 1


def test_the_cache_survives_a_process_restart():
    pr, tr, model = _problem()
    stage_code(tr.build(pr, model))  # compiled or found here
    code = (
        "import tomllib, sys\n"
        "sys.path.insert(0, 'tests')\n"
        "from texts import ocp_lane_change\n"
        "from atvsteer.scenarios.loader import parse_scenario\n"
        "from atvsteer.scenarios.ocp_run import problem_from_scenario\n"
        "from atvsteer.ocp.solver import stage_code\n"
        "s = parse_scenario(tomllib.loads(ocp_lane_change(20)), 'lane')\n"
        "pr, tr, _ = problem_from_scenario(s)\n"
        "print(stage_code(tr.build(pr))[1]['status'])\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=os.environ.copy(), cwd=os.path.dirname(os.path.dirname(
                             os.path.abspath(__file__))), timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "cache hit"


def test_without_a_compiler_the_nlp_is_solved_uncompiled(monkeypatch):
    monkeypatch.setattr(compiled, "find_compiler", lambda: None)
    pr, tr, model = _problem(intervals=10)
    res = solve(pr, tr, model=model)
    assert res.success
    assert res.summary["stage_code"]["status"] == "uncompiled (no C compiler found)"


def test_fatrop_stays_uncompiled():
    pr, tr, model = _problem(intervals=10)
    T = tr.build(pr, model)
    assert stage_code(T, "fatrop")[1]["status"].startswith("uncompiled (compiled derivatives")


def test_co_design_compiled_and_uncompiled_give_the_same_optimum():
    """The design's columns and blocks (module docstring): the same co-design optimum."""
    pr, tr, model = _problem(intervals=12)
    pr = dataclasses.replace(pr, design=CO_DESIGN)
    a = solve(pr, tr, model=model, options=SolveOptions(compile=False))
    b = solve(pr, tr, model=model, options=SolveOptions(compile=True))
    assert a.success and b.success
    assert b.summary["stage_code"]["status"] in ("compiled", "cache hit")
    fa, fb = a.summary["objective"]["value_nlp"], b.summary["objective"]["value_nlp"]
    assert abs(fa - fb) <= 1e-8 * abs(fa)
    for key in CO_DESIGN:
        assert abs(a.summary["design"][key] - b.summary["design"][key]) <= 1e-6


def test_a_cache_miss_compiles_quickly_now_and_optimised_for_later(tmp_path, monkeypatch):
    """The first load is the quick library; the background build replaces it later."""
    import time

    monkeypatch.delenv(codegen.BACKGROUND_ENV, raising=False)
    pr, tr, model = _problem("single", intervals=10)
    first = compiled.compiled_stage(tr.build(pr, model), cache=tmp_path)
    assert first.status == "compiled" and first.level == compiled.QUICK_LEVEL
    best = tmp_path / f"stage_{first.key}{compiled.OPT_LEVEL}.so"
    for _ in range(240):  # the optimised compile runs apart (seconds)
        if best.exists():
            break
        time.sleep(0.5)
    assert best.exists(), "the background compile did not finish in 2 minutes"
    again = compiled.compiled_stage(tr.build(pr, model), cache=tmp_path)
    assert again.status == "cache hit" and again.level == compiled.OPT_LEVEL
    assert not list(tmp_path.glob(".stage_*"))  # no partial file left
    # an NLP that loaded the quick library (a study worker) moves to the optimised one
    T = tr.build(pr, model)
    T.solvers["compiled"] = first
    cs, info = stage_code(T)
    assert cs.level == compiled.OPT_LEVEL and info["level"] == compiled.OPT_LEVEL
    assert solve(pr, transcribed=T, model=model).success


def test_in_a_batch_a_cache_miss_compiles_the_optimised_library_once_now(tmp_path,
                                                                        monkeypatch):
    """Build policy "now": no quick library, no background build; the next call loads it."""
    started = []
    monkeypatch.delenv(codegen.BACKGROUND_ENV, raising=False)
    monkeypatch.setattr(compiled, "compile_in_background", lambda *a: started.append(a))
    pr, tr, model = _problem("single", intervals=10)
    with codegen.policy_set("now"):
        first = compiled.compiled_stage(tr.build(pr, model), cache=tmp_path)
        again = compiled.compiled_stage(tr.build(pr, model), cache=tmp_path)
    assert first.status == "compiled" and first.level == compiled.OPT_LEVEL
    assert first.compile_s > 0 and again.status == "cache hit" and again.path == first.path
    assert not started and not list(tmp_path.glob(f"*{compiled.QUICK_LEVEL}.so"))
