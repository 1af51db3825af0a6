"""Compiled stage derivatives: the NLP's per-interval work in C, cached on disk.

IPOPT spends its time in derivatives: the constraint Jacobian and the Hessian of the
Lagrangian, each a sum over the intervals of the same stage function
(:meth:`ocp.transcription.Transcribed._stage_function`). This module writes, for one
interval, the stage outputs, the gradient of the weighted objective terms, the
Jacobian of the stage's constraint rows and the upper triangle of the stage
Lagrangian's Hessian as one SX function, generates its C code with CasADi's code
generator, compiles it with the system C compiler, and loads it with
``casadi.external``, beside the same function without the Hessian (``stage_first``,
:func:`first_order`). The NLP then gets its ``grad_f``, ``jac_g`` and ``hess_lag``
(the ``nlpsol`` options of IPOPT) assembled from that function mapped over the
intervals: block-diagonal pieces, the continuity identities and the control-rate
regularisation, which is quadratic and differentiated by CasADi as before.

The compiled library is cached in :func:`cache_dir` under a hash of the stage function
(:func:`structure_key`), which depends on the model's structure and the
transcription's (layout, drives, road wheels, substeps, degree), not on parameter
values, scales or the number of intervals: a second run of any scenario of the same
structure, and every worker of a study, loads it instead of compiling it. Where no C
compiler is found the NLP is solved uncompiled and the summary says so.

Co-design (static variables appended after x_N, ``Transcribed.design``): the stage
function then takes the designed parameters and inputs as one more input ``d``
(physical values, :func:`design_stage`), its derivatives are taken with respect to
(x0, u, V, d), and the assembly adds each interval's ``d`` columns to the Jacobian, its
(z, d) and (d, d) blocks to the Hessian and sums the (d, d) blocks over the intervals.
The design targets are part of the structure (and of the cache key). Scope: IPOPT.
"""

from __future__ import annotations

import dataclasses
import inspect
import time
from pathlib import Path

import casadi as ca

from atvsteer.dynamics.codegen import (
    CACHE_ENV,
    OPT_LEVEL,
    QUICK_LEVEL,
    build_policy,
    cache_dir,
    compile_in_background,
    compile_now,
    compile_once,
    find_compiler,
    function_key,
    library_path,
    write_source,
)

__all__ = ["CompiledStage", "compiled_stage", "cache_dir", "design_stage", "find_compiler",
           "first_order", "nlp_options", "stage_derivatives", "structure_key", "upgrade",
           "CACHE_ENV", "OPT_LEVEL", "QUICK_LEVEL"]

#: File-name prefix of the stage libraries in the cache.
PREFIX = "stage"


@dataclasses.dataclass
class CompiledStage:
    """A loaded stage-derivative library and how it was obtained.

    Attributes
    ----------
    fn : casadi.Function
        ``stage_derivs(x0, u, V, h, kap, p, ufix, scale, wt, lam_x, lam_eq, lam_ineq)
        -> (eq, ineq, xnext, terms, grad, jac, hess)``.
    first : casadi.Function
        ``stage_first``, the same inputs and every output but ``hess``
        (:func:`first_order`): what the objective's gradient and the constraint
        Jacobian need, at a quarter to two fifths of the cost of the whole (the Hessian
        is three quarters of the stage's instructions).
    status : str
        "cache hit" or "compiled".
    key : str
        The cache key (:func:`structure_key`).
    path : str
        The shared library.
    compile_s : float
        Wall time of code generation and compilation in this call (0 on a cache hit), s.
    level : str
        The compiler's optimisation level of the loaded library.
    """

    fn: ca.Function
    first: ca.Function
    status: str
    key: str
    path: str
    compile_s: float
    level: str = ""

    @classmethod
    def load(cls, lib: Path | str, status: str, key: str, compile_s: float,
             level: str) -> CompiledStage:
        """Both functions of the library ``lib``.

        Parameters
        ----------
        lib : path-like
            The shared library.
        status, key, compile_s, level
            As the attributes.
        """
        return cls(ca.external("stage_derivs", str(lib)), ca.external("stage_first", str(lib)),
                   status, key, str(lib), compile_s, level)


def design_stage(T) -> ca.Function:
    """``T``'s stage function with its co-design targets as one more input ``d``.

    ``stage(x0, u, V, h, kap, p, ufix, scale, d)``: ``d`` (``T.nd``, physical units)
    takes the place of the parameters and inputs ``T.design_targets`` names, as
    :meth:`~ocp.transcription.Transcribed.effective` puts them on every interval.
    ``T.stage`` itself without co-design variables.
    """
    st = T.stage
    if not T.nd:
        return st
    m = T.model
    args = [ca.SX.sym(st.name_in(i), st.sparsity_in(i)) for i in range(st.n_in())]
    d = ca.SX.sym("d", T.nd)
    pl, ul = ca.vertsplit(args[5]), ca.vertsplit(args[6])
    for j, (kind, name) in enumerate(T.design_targets):
        if kind == "param":
            pl[m.param_names.index(name)] = d[j]
        else:
            ul[m.input_names.index(name)] = d[j]
    out = st(*args[:5], ca.vertcat(*pl), ca.vertcat(*ul), args[7])
    return ca.Function("stage_design", [*args, d], out,
                       [st.name_in(i) for i in range(st.n_in())] + ["d"],
                       [st.name_out(i) for i in range(st.n_out())])


def stage_derivatives(T) -> ca.Function:
    """The SX function of one interval's outputs and derivatives (see module docstring).

    Inputs: the stage function's (:func:`design_stage`: with ``d`` last under
    co-design), then ``wt`` (weights of the objective terms), and the multipliers of
    ``xnext``, ``eq`` and ``ineq``. Outputs: the stage outputs, the gradient of
    ``wt . terms`` with respect to the block (x0, u, V[, d]), the Jacobian of
    (xnext, eq, ineq) with respect to it, and the upper triangle of the Hessian of
    ``wt . terms + lam_x . xnext + lam_eq . eq + lam_ineq . ineq``.
    """
    st = design_stage(T)
    args = [ca.SX.sym(st.name_in(i), st.sparsity_in(i)) for i in range(st.n_in())]
    eq, ineq, xnext, terms = st(*args)
    z = ca.vertcat(args[0], args[1], args[2], *args[8:])
    wt = ca.SX.sym("wt", terms.numel())
    lx = ca.SX.sym("lam_x", xnext.numel())
    le = ca.SX.sym("lam_eq", eq.numel())
    li = ca.SX.sym("lam_ineq", ineq.numel())
    obj = ca.dot(wt, terms)
    lag = obj + ca.dot(lx, xnext) + ca.dot(le, eq) + ca.dot(li, ineq)
    jac = ca.jacobian(ca.vertcat(xnext, eq, ineq), z)
    grad = ca.gradient(obj, z)
    hess = ca.triu(ca.hessian(lag, z)[0])
    names = [st.name_in(i) for i in range(st.n_in())] + ["wt", "lam_x", "lam_eq", "lam_ineq"]
    return ca.Function("stage_derivs", [*args, wt, lx, le, li],
                       [eq, ineq, xnext, terms, grad, jac, hess], names,
                       ["eq", "ineq", "xnext", "terms", "grad", "jac", "hess"])


def first_order(full: ca.Function) -> ca.Function:
    """``stage_first``: :func:`stage_derivatives`' function without its ``hess`` output.

    The same expression graph, so every output it has equals the whole function's to the
    last bit; evaluated alone it skips the Hessian (for ``grad_f`` and ``jac_g``, called
    as often as the Hessian).

    Parameters
    ----------
    full : casadi.Function
        :func:`stage_derivatives` of a transcription.
    """
    args = [ca.SX.sym(full.name_in(i), full.sparsity_in(i)) for i in range(full.n_in())]
    out = full(*args)
    keep = [k for k in range(full.n_out()) if full.name_out(k) != "hess"]
    return ca.Function("stage_first", args, [out[k] for k in keep],
                       [full.name_in(i) for i in range(full.n_in())],
                       [full.name_out(k) for k in keep])


def structure_key(T) -> str:
    """The cache key of ``T``'s stage code: a hash of its stage function and the recipe.

    The stage function (CasADi's serialisation of its expression graph,
    :func:`design_stage`) holds the model's and the transcription's structure (and the
    co-design targets) and no parameter value, scale or number of intervals; the recipe
    is the source of :func:`design_stage` and :func:`stage_derivatives` and the CasADi
    version (the optimisation level is in the library's file name).
    """
    return function_key([design_stage(T)], inspect.getsource(design_stage)
                        + inspect.getsource(stage_derivatives)
                        + inspect.getsource(first_order))


def compiled_stage(T, cache: Path | None = None) -> CompiledStage | None:
    """The compiled stage derivatives of ``T``, from the cache or compiled now.

    A cache hit loads the optimised library (:data:`OPT_LEVEL`) if it is there, else
    the quick one (:data:`QUICK_LEVEL`). On a miss the C code is compiled quickly, now,
    and once more optimised by a detached background process that puts its library
    into the cache when done, for later runs: so the first run of a structure pays
    only the quick compile. Under the build policy ``"now"``
    (:func:`~atvsteer.dynamics.codegen.build_policy`, a batch of runs) the optimised
    library is compiled at once instead and waited for, by one process per structure.
    Returns None where no C compiler is found. Libraries are written to temporary names
    and renamed into place, so concurrent workers never load a half-written file.
    """
    cc = find_compiler()
    if cc is None:
        return None
    t0 = time.perf_counter()
    key = structure_key(T)
    folder = Path(cache) if cache is not None else cache_dir()
    best = library_path(folder, PREFIX, key, OPT_LEVEL)
    quick = library_path(folder, PREFIX, key, QUICK_LEVEL)
    for lib, level in ((best, OPT_LEVEL), (quick, QUICK_LEVEL)):
        if lib.exists():
            return CompiledStage.load(lib, "cache hit", key, 0.0, level)
    full = stage_derivatives(T)
    src = write_source(folder, PREFIX, key, [full, first_order(full)])
    if build_policy() == "now":
        spent = compile_once(cc, src, best, OPT_LEVEL)
        return CompiledStage.load(best, "compiled" if spent else "cache hit", key,
                                  time.perf_counter() - t0, OPT_LEVEL)
    compile_now(cc, src, quick, QUICK_LEVEL)
    # the optimised library, for later runs: compiled apart from this process
    compile_in_background(cc, src, best, OPT_LEVEL)
    return CompiledStage.load(quick, "compiled", key, time.perf_counter() - t0, QUICK_LEVEL)


def upgrade(cs: CompiledStage) -> CompiledStage | None:
    """The optimised library of ``cs``'s structure if it has appeared since, else None."""
    best = library_path(Path(cs.path).parent, PREFIX, cs.key, OPT_LEVEL)
    if cs.level == OPT_LEVEL or not best.exists():
        return None
    return CompiledStage.load(best, "cache hit", cs.key, 0.0, OPT_LEVEL)


def nlp_options(T, cs: CompiledStage) -> dict:
    """``nlpsol`` options ``grad_f``, ``jac_g``, ``hess_lag`` of ``T`` from ``cs``.

    Assembled in MX from ``cs.first`` (the gradient and the Jacobian) and ``cs.fn`` (the
    Hessian) mapped over the intervals; the gradient and Hessian
    of the control-rate regularisation come from CasADi's AD of the NLP's own
    expression (it is quadratic and cheap). Co-design variables (scaled in ``W`` by
    ``T.d_scale``) reach every interval: their columns and blocks are each interval's,
    the (d, d) block the sum over the intervals.
    """
    N, nxo, nb, nd = T.N, T.nxo, T.nb, T.nd
    n_eq, n_ineq = T.n_eq, T.n_ineq
    W, P = T.nlp["x"], T.nlp["p"]
    parts = T.parameter_parts(P)
    Xk, Uk, Vk, xN = T.variable_parts(W)
    hrow = ca.reshape(parts["h"], 1, N)
    kapm = ca.reshape(parts["kap"], T.npts * T.npath, N)
    pm = ca.reshape(parts["p"], -1, N)  # the parameters of each interval
    wt = parts["weights"] / parts["term_scale"]
    sc = ca.DM(T.stage_scale)
    dsc = ca.diag(ca.DM(T.d_scale)) if nd else None
    d = [W[N * nb + nxo:] * ca.DM(T.d_scale)] if nd else []  # physical, every interval
    F = cs.fn.map(N, "serial")
    F1 = cs.first.map(N, "serial")  # without the Hessian
    ng = T.nlp["g"].numel()
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", ng)
    # multipliers per interval: stage 0 has [gap, init, eq, ineq], later [gap, eq, ineq]
    n0 = 2 * nxo + n_eq + n_ineq
    per = nxo + n_eq + n_ineq
    L0 = lam_g[:n0]
    Lr = ca.reshape(lam_g[n0:], per, N - 1) if N > 1 else ca.MX(per, 0)
    lgap = ca.horzcat(L0[:nxo], Lr[:nxo, :])
    leq = ca.horzcat(L0[2 * nxo:2 * nxo + n_eq], Lr[nxo:nxo + n_eq, :])
    lin = ca.horzcat(L0[2 * nxo + n_eq:], Lr[nxo + n_eq:, :])
    zero_lam = ca.MX(nxo, N), ca.MX(n_eq, N), ca.MX(n_ineq, N)
    f_reg = T.regularisation(Uk, hrow, parts["reg"]) + T.extra_cost(W, hrow)
    # objective and gradient
    out = F1(Xk, Uk, Vk, hrow, kapm, pm, parts["ufix"], sc, *d, wt, *zero_lam)
    f = ca.dot(wt, ca.sum2(out[3])) + f_reg
    grad = [ca.reshape(out[4][:nb, :], -1, 1), ca.MX(nxo, 1)]
    if nd:
        grad.append(ca.mtimes(dsc, ca.sum2(out[4][nb:, :])))
    grad = ca.vertcat(*grad) + ca.gradient(f_reg, W)
    grad_f = ca.Function("nlp_grad_f", [W, P], [f, grad], ["x", "p"], ["f", "grad"])
    # constraint Jacobian: block rows per interval, then the continuity identities
    jac_blocks = ca.horzsplit(out[5], nb + nd) if N > 1 else [out[5]]
    rows, drows = [], []
    for k, J in enumerate(jac_blocks):
        Jz, Jd = J[:, :nb], J[:, nb:]
        pieces, dpieces = [-Jz[:nxo, :]], [-Jd[:nxo, :]]
        if k == 0:
            pieces.append(ca.MX(nxo, nb))
            dpieces.append(ca.MX(nxo, nd))
        pieces.append(Jz[nxo:, :])
        dpieces.append(Jd[nxo:, :])
        rows.append(ca.vertcat(*pieces))
        drows.append(ca.vertcat(*dpieces))
    J_main = ca.horzcat(ca.diagcat(*rows), ca.MX(ng, nxo),
                        *([ca.mtimes(ca.vertcat(*drows), dsc)] if nd else []))
    C = _identities(T)
    g = T.constraints(Xk, xN, parts["x0"], out[0], out[1], out[2])
    jac_g = ca.Function("nlp_jac_g", [W, P], [g, J_main + C], ["x", "p"], ["g", "jac"])
    # Hessian of the Lagrangian (upper triangle): stage blocks and the regularisation
    outl = F(Xk, Uk, Vk, hrow, kapm, pm, parts["ufix"], sc, *d, lam_f * wt, -lgap, leq,
             lin)
    hess_blocks = ca.horzsplit(outl[6], nb + nd) if N > 1 else [outl[6]]
    H_main = ca.diagcat(*[H[:nb, :nb] for H in hess_blocks], ca.MX(nxo, nxo))
    if nd:
        H_zd = ca.mtimes(ca.vertcat(*[H[:nb, nb:] for H in hess_blocks], ca.MX(nxo, nd)),
                         dsc)
        H_dd = ca.mtimes(ca.mtimes(dsc, sum(H[nb:, nb:] for H in hess_blocks)), dsc)
        H_main = ca.blockcat([[H_main, H_zd], [ca.MX(nd, N * nb + nxo), H_dd]])
    H_reg = ca.triu(ca.hessian(f_reg, W)[0])
    hess = ca.Function("nlp_hess_l", [W, P, lam_f, lam_g], [H_main + lam_f * H_reg],
                       ["x", "p", "lam_f", "lam_g"], ["hess"])
    return {"grad_f": grad_f, "jac_g": jac_g, "hess_lag": hess}


def _identities(T) -> ca.DM:
    """The constant part of the constraint Jacobian.

    +I of x_{k+1} in the continuity gap of interval k, +I of x_0 in the start condition.
    """
    N, nxo, nb = T.N, T.nxo, T.nb
    n_eq, n_ineq = T.n_eq, T.n_ineq
    ng = T.nlp["g"].numel()
    nw = T.nlp["x"].numel()
    rows, cols = [], []
    r = 0
    for k in range(N):
        col_next = (k + 1) * nb if k + 1 < N else N * nb
        rows += list(range(r, r + nxo))
        cols += list(range(col_next, col_next + nxo))
        if k == 0:
            rows += list(range(r + nxo, r + 2 * nxo))
            cols += list(range(0, nxo))
            r += 2 * nxo + n_eq + n_ineq
        else:
            r += nxo + n_eq + n_ineq
    sp = ca.Sparsity.triplet(ng, nw, rows, cols)
    return ca.DM(sp, 1.0)
