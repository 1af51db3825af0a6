"""What the compiled code costs to build and to run: the two libraries' trimmed parts.

Measured in one run, one process (ratios printed):

1. the simulator's library of the full-size articulated model with its objective
   quadratures (the drive loop of tracking and closed-loop runs): its Jacobian with the
   blocks IDAS uses (states and algebraic unknowns; ``dynamics.modelcode.dae_jacobian``)
   against the whole Jacobian (every block, what the library held before): SX
   instructions, the -O1 compile, and one IDAS interval of 0.05 s, the same states to
   the last bit;
2. the NLP's stage library (the full-size lane change at N intervals, slip objective):
   one solve's callback times, and one call of the function without the Hessian
   (``ocp.compiled.first_order``, what ``grad_f`` and ``jac_g`` call) over the
   intervals against one of the whole stage function (what they called before).

Run: ``python benchmarks/bench_codegen.py [N]`` (default 100).
"""

import os
import subprocess
import sys
import tempfile
import time
import tomllib

import casadi as ca
import numpy as np

from atvsteer.dynamics import build_model, codegen, modelcode
from atvsteer.dynamics.simulate import IDAS_QUIET, ZohStepper
from atvsteer.ocp.drive import integrand_function
from atvsteer.ocp.solver import solve
from atvsteer.scenarios.loader import parse_scenario
from atvsteer.scenarios.ocp_run import problem_from_scenario

LANE = """
layout = "articulated"
preset = "full_size"
speed = 2.0
[path]
kind = "lane_change"
offset = 3.5
length = 30.0
[ocp]
objective = "slip"
intervals = {n}
"""


def _whole_jacobian(dae: dict) -> ca.Function:
    """Every block of the DAE's Jacobian (IDAS's own for x and z): the former library."""
    f = modelcode.dae_function(dae)
    jac_idas = ca.integrator("j", "idas", dae, 0.0, [1.0]).get_function("jacF")
    args = [ca.SX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    outs = f(*args)
    blocks = dict(zip(jac_idas.name_out(), jac_idas(*args), strict=True))
    names, jacs = [], []
    for io, on in enumerate(f.name_out()):
        for ii, inn in enumerate(f.name_in()):
            names.append(f"jac_{on}_{inn}")
            jacs.append(blocks[names[-1]] if names[-1] in blocks
                        else ca.jacobian(outs[io], args[ii]))
    nominal = [ca.SX.sym(f"out_{f.name_out(i)}", f.sparsity_out(i)) for i in range(f.n_out())]
    return ca.Function("jac_simdae", args + nominal, jacs,
                       [*f.name_in(), *(f"out_{n}" for n in f.name_out())], names)


def _library(folder: str, name: str, functions) -> tuple[str, float]:
    cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    for fn in functions:
        cg.add(fn)
    cg.generate(folder + os.sep)
    t0 = time.perf_counter()
    subprocess.run([codegen.find_compiler(), "-shared", "-fPIC", codegen.OPT_LEVEL,
                    f"{folder}/{name}.c", "-o", f"{folder}/{name}.so", "-lm"], check=True)
    return f"{folder}/{name}.so", time.perf_counter() - t0


def _simulator(pr, model) -> None:
    qnames, qfun = integrand_function(pr, model)
    ZohStepper(model, "idas", 1, quadrature=qfun, compile=False)
    dae = next(v for k, v in model.cache.items() if k[0] == "zoh_dae")
    f, trimmed, out = modelcode._functions(model, dae)
    whole = _whole_jacobian(dae)
    p = model.p_value(pr.vehicle)
    u = np.array(model.default_inputs(pr.speed, pr.vehicle), float)
    x0 = np.zeros(model.nx)
    x0[model.state_names.index("vx")] = pr.speed
    z0 = np.array(model.solve_z(model.z_guess(x0, u, p), x0, u, p)).ravel()
    runs = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, jac in (("trimmed", trimmed), ("whole", whole)):
            lib, compile_s = _library(tmp, name, [f, jac, out])
            integ = ca.integrator("z", "idas", ca.external("simdae", lib), 0.0, [1.0],
                                  {"reltol": 1e-8, "abstol": 1e-9, **IDAS_QUIET})
            best, xs = np.inf, None
            for _ in range(3):
                x, z, t0, traj = x0, z0, time.perf_counter(), []
                for k in range(200):
                    a = u.copy()
                    a[0], b = 0.05 * np.sin(0.025 * k), u.copy()
                    b[0] = 0.05 * np.sin(0.025 * (k + 1))
                    r = integ(x0=x, z0=z, p=np.concatenate([[0.05], a, b, p]))
                    x, z = np.array(r["xf"]).ravel(), np.array(r["zf"]).ravel()
                    traj.append(x)
                best, xs = min(best, (time.perf_counter() - t0) / 200), np.array(traj)
            runs[name] = (jac.n_instructions(), compile_s, best, xs)
    (ni_t, c_t, s_t, x_t), (ni_w, c_w, s_w, x_w) = runs["trimmed"], runs["whole"]
    print(f"simulator library, Jacobian with the blocks IDAS uses / every block: "
          f"{ni_t} / {ni_w} SX instructions = {ni_t / ni_w:.2f}; -O1 compile "
          f"{c_t:.1f} / {c_w:.1f} s = {c_t / c_w:.2f}; an IDAS interval of 0.05 s "
          f"{1e3 * s_t:.3f} / {1e3 * s_w:.3f} ms = {s_t / s_w:.2f}; the same states to the "
          f"last bit: {np.array_equal(x_t, x_w)}")


def _stage(pr, tr, model) -> None:
    T = tr.build(pr, model)
    solve(pr, transcribed=T, model=model)  # compiles (or loads) the stage library
    cs = T.solvers["compiled"]
    solver = [v for v in T.solvers.values() if hasattr(v, "stats")][-1]
    st = solver.stats()
    print(f"stage library (N = {T.N}): one solve calls grad_f {st['n_call_nlp_grad_f']} and "
          f"jac_g {st['n_call_nlp_jac_g']} times, the Hessian {st['n_call_nlp_hess_l']} "
          f"times; in this solve grad_f {st['t_wall_nlp_grad_f']:.3f} s, jac_g "
          f"{st['t_wall_nlp_jac_g']:.3f} s, hess_l {st['t_wall_nlp_hess_l']:.3f} s")
    x = [np.random.default_rng(1).normal(size=cs.fn.size_in(i)) for i in range(cs.fn.n_in())]
    x[3] = np.abs(x[3]) + 0.1
    F1, F = cs.first.map(T.N, "serial"), cs.fn.map(T.N, "serial")
    xm = [np.tile(a, (1, T.N)) if a.shape[1] == 1 else a for a in x]
    for fn in (F1, F):
        fn(*xm)
    per = {}
    for name, fn in (("first", F1), ("whole", F)):
        t0 = time.perf_counter()
        for _ in range(50):
            fn(*xm)
        per[name] = (time.perf_counter() - t0) / 50
    print(f"one call over the {T.N} intervals, without the Hessian / the whole stage "
          f"function: {1e3 * per['first']:.2f} / {1e3 * per['whole']:.2f} ms = "
          f"{per['first'] / per['whole']:.2f} (grad_f and jac_g each make one such call)")


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 100
    s = parse_scenario(tomllib.loads(LANE.format(n=n)), "lane")
    pr, tr, _ = problem_from_scenario(s)
    model = build_model(s.vehicle)
    _simulator(pr, model)
    _stage(pr, tr, model)


if __name__ == "__main__":
    main()
