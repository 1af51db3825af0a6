"""The attempts a solve makes, each a named strategy over one :class:`Attempts` record.

- :func:`cold`: IPOPT or FATROP from the baseline's guess;
- :func:`warm`: from a previous solution of the same transcription (primal and dual);
- :func:`~ocp.mesh.mesh_continuation` (:mod:`ocp.mesh`): the same problem on half the
  intervals, its re-simulated optimum as the start;
- :func:`homotopy`: eps_v (the friction law's smoothing speed) 10 times larger from
  the guess, then the problem itself from there.

:func:`ocp.solver.solve` runs :func:`cold` (or :func:`warm`), then each fallback of
:data:`FALLBACKS` that its options enable while no attempt has converged and the
wall-time cap is not used up.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from atvsteer.dynamics.interrupt import check

from .mesh import mesh_continuation
from .options import SolveOptions

if TYPE_CHECKING:
    from atvsteer.dynamics.model import Model
    from atvsteer.dynamics.simulate import SimResult

    from .compiled import CompiledStage
    from .problem import Problem
    from .transcription import Transcribed

__all__ = ["Attempts", "cold", "warm", "homotopy", "FALLBACKS", "make_solver", "violation"]


#: IPOPT's warm-start settings: ``resolve`` for the same NLP parameters as the start's
#: (a re-solve: 1 iteration on the README's lane change), ``neighbour`` for changed ones
#: (a study's next point, a rebound problem). Measured on the lane change at N = 100
#: (``benchmarks/bench_warm.py``): the resolve settings take 16-21 iterations on a
#: neighbour (front bias +0.05 and mu0 0.8; mu0 0.75; front bias 0.02), more than a cold
#: start's 13-15; the neighbour settings take 5-7 there (and 4 on a re-solve).
WARM_OPTIONS = {
    "resolve": {"ipopt.mu_init": 1e-4, "ipopt.warm_start_bound_push": 1e-6,
                "ipopt.warm_start_mult_bound_push": 1e-6},
    "neighbour": {"ipopt.mu_init": 1e-6, "ipopt.warm_start_bound_push": 1e-3,
                  "ipopt.warm_start_mult_bound_push": 1e-3,
                  "ipopt.warm_start_slack_bound_push": 1e-3},
}


def make_solver(T, solver: str = "ipopt", warm: bool | str = False,
                options: dict | None = None, compiled=None):
    """An ``nlpsol`` for ``T`` (cached on it): IPOPT (exact Hessian) or FATROP.

    ``options`` are extra ``nlpsol`` options (the caps of :meth:`SolveOptions.solver_options`);
    ``compiled``: a :class:`~ocp.compiled.CompiledStage`; IPOPT then evaluates the
    gradient, the constraint Jacobian and the Lagrangian Hessian through it.
    """
    if warm is True:
        warm = "resolve"
    key = (solver, warm, json.dumps(options or {}, sort_keys=True), compiled is not None)
    cache = T.solvers
    if key in cache:
        return cache[key]
    if solver == "ipopt":
        opts = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                "ipopt.tol": 1e-8}
        if warm:
            opts.update({"ipopt.warm_start_init_point": "yes", **WARM_OPTIONS[warm]})
    elif solver == "fatrop":
        opts = {"print_time": False, "structure_detection": "auto",
                "equality": T.equality, "fatrop.print_level": 0, "fatrop.tol": 1e-8}
        if warm:
            opts["fatrop.mu_init"] = 1e-4
    else:
        raise ValueError(f"solver = {solver!r}: allowed are 'ipopt', 'fatrop'")
    defaults = SolveOptions(solver=solver).solver_options()
    opts.update(defaults)
    opts.update(options or {})
    if compiled is not None:
        from .compiled import nlp_options

        if "compiled_nlp" not in cache:
            cache["compiled_nlp"] = nlp_options(T, compiled)
        opts.update(cache["compiled_nlp"])
    cache[key] = ca.nlpsol("ocp", solver, T.nlp, opts)
    return cache[key]


def violation(T, sol_x, g, lbx=None, ubx=None) -> float:
    """Largest violation of a bound or constraint at a solution (physical units).

    ``lbx``, ``ubx``: the variable bounds the solve used (default ``T``'s).
    """
    g = np.asarray(g).ravel()
    x = np.asarray(sol_x).ravel()
    lbx = T.lbx if lbx is None else lbx
    ubx = T.ubx if ubx is None else ubx
    vg = np.maximum(np.maximum(T.lbg - g, g - T.ubg), 0.0)
    vx = np.maximum(np.maximum(lbx - x, x - ubx), 0.0) * T.dv_scale
    return float(max(np.max(vg, initial=0.0), np.max(vx, initial=0.0)))


@dataclasses.dataclass
class Attempts:
    """What every strategy of one solve shares, and the attempts made so far.

    Attributes
    ----------
    T : Transcribed
    P : ndarray
        The NLP parameters of the problem.
    w_guess : ndarray
        The baseline's guess (scaled).
    options : SolveOptions
    compiled : CompiledStage or None
    problem, model, baseline, scales
        The solve's problem, model, baseline run and objective term scales.
    say : callable
        Progress text.
    guess : str
        What ``w_guess`` was made from: ``baseline`` or ``kinematic``.
    log : list of dict
        One entry per attempt: ``start``, ``status``, ``converged``, ``iterations``,
        ``solve_wall_s``, ``constraint_violation``.
    solver_build_s : float
        Wall time spent building ``nlpsol`` instances for the attempts (cached on ``T``
        by options: zero for a reused NLP), s; part of the solve's build time.
    resolve : callable or None
        The solve these attempts belong to (:func:`ocp.solver.solve`), for a fallback
        that solves the problem again on another grid (:func:`~ocp.mesh.mesh_continuation`).
    """

    T: Transcribed
    P: np.ndarray
    w_guess: np.ndarray
    options: SolveOptions
    compiled: CompiledStage | None
    problem: Problem
    model: Model
    baseline: SimResult | None
    scales: np.ndarray
    say: Callable[[str], object]
    guess: str = "baseline"
    log: list = dataclasses.field(default_factory=list)
    solver_build_s: float = 0.0
    resolve: Callable[..., Any] | None = None

    @property
    def spent(self) -> float:
        """Solver wall time used by the attempts so far, s."""
        return sum(a["solve_wall_s"] for a in self.log)

    def budget_left(self, info) -> bool:
        """Whether a further attempt may start after the attempt ``info``."""
        return (self.spent < self.options.max_wall_time
                and info["status"] != "Maximum_WallTime_Exceeded")

    def run(self, start: str, w0, lam=None, warm: bool | str = False, P=None):
        """One solver run from ``w0``, logged as ``start``; returns (solution, info)."""
        T, o = self.T, self.options
        t_make = time.perf_counter()
        S = make_solver(T, o.solver, warm, o.solver_options(), self.compiled)
        self.solver_build_s += time.perf_counter() - t_make
        args = dict(x0=w0, p=self.P if P is None else P, lbx=T.lbx, ubx=T.ubx, lbg=T.lbg,
                    ubg=T.ubg)
        if lam is not None:
            args["lam_x0"], args["lam_g0"] = lam
        t0 = time.perf_counter()
        sol = S(**args)
        check()  # IPOPT and FATROP report a Ctrl-C as a failed solve: stop, do not retry
        wall = time.perf_counter() - t0
        st = S.stats()
        status = st.get("return_status", "unknown")
        # IPOPT: only a full success counts (not "Solved_To_Acceptable_Level"); FATROP
        # reports an integer code and CasADi's success flag
        ok = status == "Solve_Succeeded" if o.solver == "ipopt" else bool(st.get("success",
                                                                                  False))
        if o.solver == "fatrop":
            status = f"fatrop return code {status} ({'success' if ok else 'not converged'})"
        info = {"status": status, "converged": ok,
                "iterations": int(st.get("iter_count", -1)), "solve_wall_s": wall,
                "constraint_violation": violation(T, sol["x"], sol["g"]), "start": start}
        self.log.append(info)
        return sol, info


def cold(at: Attempts):
    """From the guess (the baseline's run, or the kinematic guess)."""
    return at.run(at.guess, at.w_guess)


def warm(at: Attempts, previous):
    """From ``previous`` (an OcpResult of the same transcription), primal and dual.

    A start solved with the same NLP parameters is re-solved with the ``resolve``
    settings of :data:`WARM_OPTIONS`, any other (a neighbour) with the ``neighbour`` ones.
    """
    ns = previous.nlp_solution
    p = ns.get("p")
    same = p is not None and np.array_equal(np.asarray(p), np.asarray(at.P))
    kind = "resolve" if same else "neighbour"
    return at.run(f"warm ({kind})", ns["x"], (ns["lam_x"], ns["lam_g"]), kind)


def homotopy(at: Attempts, sol, info):
    """eps_v x 10 from the guess; if that converges, the problem from its solution."""
    if not at.options.homotopy:
        return sol, info
    at.say("not converged: homotopy from eps_v x 10")
    T = at.T
    npar = len(at.model.param_names)
    i_eps = T.p_layout_index("p") + at.model.param_names.index("smoothing.slip_eps") + \
        npar * np.arange(T.N)  # on every interval
    P_h = at.P.copy()
    P_h[i_eps] *= 10
    sol_h, info_h = at.run(f"{at.guess}, eps_v x 10", at.w_guess, P=P_h)
    if info_h["converged"]:
        return at.run("homotopy from eps_v x 10", sol_h["x"],
                      (sol_h["lam_x"], sol_h["lam_g"]), True)
    return sol, info


#: The fallbacks after a failed cold start, in order.
FALLBACKS = (mesh_continuation, homotopy)
