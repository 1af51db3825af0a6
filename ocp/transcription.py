"""Direct multiple shooting of a :class:`~ocp.problem.Problem` over the path's length.

:class:`MultipleShooting` splits the path into ``intervals`` equal pieces in arc
length s; the controls are constant on each. On each interval the dynamics (written
in d/ds, see :mod:`ocp.problem`) are integrated by ``substeps`` steps of the 3-stage
Radau IIA method (order 5, L-stable, stiffly accurate: it copes with the friction
law's stiff velocity modes at any step), whose stage states are decision variables
together with, at every stage point, the drivetrain unknowns z and the unknowns w of
the model's linear system (accelerations, joint force, steering torque), so that all
stage equations are explicit and cheap to differentiate:

- collocation: X_i = X_0 + h sum_j A_ij f(X_j, z_j, w_j, u),
- the model's linear system ``res(X_i, z_i, w_i) = 0`` and the differential
  residuals ``alg(X_i, z_i, w_i) = 0``, exact at every integration point,
- road-wheel loads >= 0 at every stage point (the end wheels of each track, where
  the linear load distribution has its minimum),
- the corridor |e_y| <= tolerance and |zeta| <= zeta_max as bounds at every node and
  stage point,
- continuity x_{k+1} = X_last of interval k.

The intervals are equal in length between the path's breakpoints (joints of its
straights, arcs and clothoids), and a node sits on every breakpoint, so that the
curvature is smooth inside every interval; the collocation polynomial could not
follow a curvature jump inside one. A node sits on each end of the problem's ground
patches too (``Problem.patches``), and the vehicle parameters are an NLP parameter per
interval: each interval drives on one ground.

Co-design (``Problem.design``): static variables, appended after x_N, replace the
chosen vehicle parameters in p and the chosen inputs (differential biases) in every
interval.

The decision variables are ordered stage by stage (x_k, u_k, stage variables of k,
x_{k+1}, ...) and scaled to order one; the constraints are ordered per stage with
an ``equality`` flag vector, as FATROP's structure detection needs. Vehicle
parameters, path curvature, start state and objective scaling are NLP parameters,
so one solver serves every problem of the same structure and size.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable

import casadi as ca
import numpy as np

from atvsteer.dynamics.model import Model, bias_unit, build_model, param_value
from atvsteer.dynamics.pathframe import model_state, path_frame_rates

from .collocation import radau_tableau
from .layouts import Layout, layout_for
from .problem import (
    OBJECTIVES,
    Problem,
    design_target,
    ground_edges,
    integrands,
    parameters_along,
)

__all__ = ["MultipleShooting", "Transcribed", "TERMS", "design_value"]

TERMS = tuple(OBJECTIVES)


@dataclasses.dataclass(frozen=True)
class MultipleShooting:
    """Multiple shooting with Radau IIA steps on each interval.

    Attributes
    ----------
    intervals : int
        N, number of shooting intervals (equal in arc length between breakpoints).
    substeps : int
        Radau IIA steps per interval.
    degree : int
        Stages of the Radau IIA method (3: order 5).
    """

    intervals: int = 100
    substeps: int = 1
    degree: int = 3

    def __post_init__(self):
        if self.intervals < 2 or self.substeps < 1 or self.degree < 1:
            raise ValueError("intervals >= 2, substeps >= 1, degree >= 1")

    def nodes(self, problem: Problem) -> np.ndarray:
        """The arc lengths (m) of the N + 1 nodes on ``problem``'s path and ground."""
        return _node_grid(problem.path, self.intervals, ground_edges(problem))

    def build(self, problem: Problem, model: Model | None = None) -> Transcribed:
        """Transcribe ``problem`` into an NLP (see :class:`Transcribed`)."""
        return Transcribed(self, problem, model or build_model(problem.vehicle))


def design_value(vehicle, key: str) -> float:
    """The vehicle's value of a co-design key (the start of its NLP variable).

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle.
    key : str
        A co-design key (:func:`~ocp.problem.design_target`), its value in SI units.
    """
    kind, name = design_target(vehicle, key)
    return vehicle.unit(bias_unit(name)).bias if kind == "input" else param_value(vehicle, name)


def _node_grid(path, N: int, extra=()) -> np.ndarray:
    """N + 1 node positions: a node on each breakpoint, equal spacing in between.

    ``extra``: more positions that get a node (the ends of the problem's ground
    patches, :func:`~ocp.problem.ground_edges`, so that each interval lies on one
    ground). Each piece between breakpoints gets intervals in proportion to its length
    (at least one; largest remainders first).
    """
    inner = sorted({*path.breakpoints, *extra})
    edges = np.array([0.0, *[e for k, e in enumerate(inner)
                             if k == 0 or e - inner[k - 1] > 1e-9 * path.length],
                      path.length])
    lengths = np.diff(edges)
    if N < len(lengths):
        raise ValueError(f"intervals = {N} is fewer than the path's {len(lengths)} pieces")
    share = lengths / lengths.sum() * N
    n = np.maximum(1, np.floor(share).astype(int))
    while n.sum() < N:
        n[np.argmax(share - n)] += 1
    while n.sum() > N:
        n[np.argmax(np.where(n > 1, n - share, -np.inf))] -= 1
    nodes = [np.linspace(a, b, k + 1)[:-1] for a, b, k in zip(edges[:-1], edges[1:], n,
                                                              strict=True)]
    return np.concatenate(nodes + [[path.length]])


class Transcribed:
    """The NLP of a problem under a transcription, with its layout and scaling.

    Attributes
    ----------
    nlp : dict
        ``{"x", "p", "f", "g"}`` (CasADi MX) for ``nlpsol``.
    equality : list of bool
        Which constraints are equalities (FATROP's structure detection).
    """

    def __init__(self, tr: MultipleShooting, problem: Problem, model: Model):
        self.tr, self.problem, self.model = tr, problem, model
        self.solvers: dict = {}  # nlpsol instances by options, see ocp.solver.make_solver
        v = problem.vehicle
        self.N, self.ms, self.d = tr.intervals, tr.substeps, tr.degree
        self.A, self.b, self.c = radau_tableau(self.d)
        self.layout: Layout = layout_for(problem, model)
        self.states = self.layout.states
        self.controls = self.layout.controls
        self.nxo, self.nz, self.nw = len(self.states), model.nz, len(model.w_names)
        self.nuc = len(self.controls)
        self.npt = self.nxo + self.nz + self.nw
        self.npts = self.ms * self.d  # stage points per interval
        #: path values per stage point in the ``kap`` input: the curvature; on ground that
        #: is not level also the path's pose (x, y, heading), from which the model's pose
        #: follows (the ground's slope depends on where the vehicle is and how it heads)
        self.npath = 1 if v.ground.is_level else 4
        self.nv = self.npts * self.npt
        self.nb = self.nxo + self.nuc + self.nv  # block of one interval
        self.n_load = 4 * len(v.units)
        #: co-design variables (scenario keys), their targets and bounds
        self.design = tuple(problem.design)
        self.design_targets = tuple(design_target(v, k) for k in self.design)
        self.nd = len(self.design)
        self._scales()
        self._build()

    # --- scaling --------------------------------------------------------------------
    def _scales(self):
        pr, v, m = self.problem, self.problem.vehicle, self.model
        V0 = pr.speed
        lay = self.layout
        self.x_scale = np.array([lay.scale[n] for n in self.states])
        self.z_scale = m.alg_scale(V0, v)
        self.w_scale = m.w_scale(v)
        self.u_scale = np.array([lay.scale[n] for n in self.controls])
        self.pt_scale = np.concatenate([self.x_scale, self.z_scale, self.w_scale])
        self.block_scale = np.concatenate([self.x_scale, self.u_scale,
                                           np.tile(self.pt_scale, self.npts)])
        self.d_scale = np.array([max(abs(lo), abs(hi)) for lo, hi in
                                 (self.problem.design[k] for k in self.design)])
        self.dv_scale = np.concatenate([np.tile(self.block_scale, self.N), self.x_scale,
                                        self.d_scale])

    # --- model in d/ds -------------------------------------------------------------
    def model_state(self, st: dict, path):
        """The model's state at a stage point from the problem's states ``st`` (by name).

        ``path``: that point's block of the ``kap`` input. On level ground the pose
        (X, Y, theta) does not enter the model and is 0; on a slope it is the front CG's,
        from the path's pose (x, y, heading) and the path errors (e_y, e_psi).
        """
        names = self.model.state_names
        return model_state(names, st, None if self.npath == 1 else (path[1], path[2], path[3]))

    def path_values(self, path, s_pts) -> np.ndarray:
        """The ``kap`` input's values at stage arc lengths ``s_pts`` (m) of ``path``.

        Per stage point its curvature (1/m) and, on ground that is not level, the path's
        pose (x, y in m, heading in rad): flat, stage point by stage point.
        """
        s_pts = np.asarray(s_pts, float).ravel()
        kap = path.curvature(s_pts)
        if self.npath == 1:
            return kap
        px, py, hd = path.pose(s_pts)
        return np.column_stack([kap, px, py, hd]).ravel()

    def _point(self, X, z, w, uc, ufix, kap, p):
        """Derivatives d/ds, residuals, loads and integrands at one stage point."""
        m, lay = self.model, self.layout
        st = {n: X[k] for k, n in enumerate(self.states)}
        ctl = {n: uc[k] for k, n in enumerate(self.controls)}
        u_full = ca.vertcat(*lay.model_inputs(m, ufix, st.__getitem__, ctl.__getitem__))
        xm = self.model_state(st, kap)
        kap = kap[0]
        res, alg, xdot, y, loads = m.implicit(xm, z, w, u_full, p)
        rates, sdot = path_frame_rates(
            self.states, st, {n: xdot[m.state_names.index(n)] for n in lay.model_states},
            {a: ctl[c] for a, c in lay.actuators.items()}, kap)
        dX = rates / sdot
        idx = {n: k for k, n in enumerate(m.output_names)}
        integ = integrands(lay.spec, m.vehicle.units, lambda n: y[idx[n]],
                           lambda n: p[m.param_names.index(n)], m.vehicle.terrain.is_soil)
        terms = ca.vertcat(*[integ[t] for t in TERMS]) / sdot
        # end wheels of each track (the minimum of the linear load distribution)
        lo = []
        start = 0
        for unit in m.vehicle.units:
            n = m.vehicle.unit(unit).road_wheels
            G = p[m.param_names.index(f"{unit}.mass")] * p[m.param_names.index(
                "terrain.gravity")]
            for j in range(2):
                for i in (0, n - 1):
                    lo.append(loads[start + j * n + i] / (G / (2 * n)))
            start += 2 * n
        if self.problem.max_load_transfer is not None:
            # each unit's load-transfer ratio (left - right) / (left + right): the sum is
            # the normal load, > 0, so the ratio is smooth; bounded by +-max_load_transfer
            start = 0
            for unit in m.vehicle.units:
                n = m.vehicle.unit(unit).road_wheels
                left = ca.sum1(loads[start:start + n])
                right = ca.sum1(loads[start + n:start + 2 * n])
                lo.append((left - right) / (left + right))
                start += 2 * n
        return dX, ca.vertcat(res, alg), ca.vertcat(*lo), terms

    def _stage_function(self):
        m = self.model
        x0 = ca.SX.sym("x0", self.nxo)
        uc = ca.SX.sym("u", self.nuc)
        V = ca.SX.sym("V", self.nv)
        h = ca.SX.sym("h")
        kap = ca.SX.sym("kap", self.npts * self.npath)
        p = ca.SX.sym("p", len(m.param_names))
        ufix = ca.SX.sym("ufix", m.nu)
        # the scales are an input, not constants: the stage function is then the same
        # for every problem of one structure (its compiled code is cached by structure)
        sc = ca.SX.sym("scale", self.nxo + self.nuc + self.npt)
        xs, us, ps = sc[:self.nxo], sc[self.nxo:self.nxo + self.nuc], sc[self.nxo + self.nuc:]
        u_phys = uc * us
        X0 = x0 * xs
        hs = h / self.ms
        eq, ineq, terms = [], [], ca.DM.zeros(len(TERMS))
        for sub in range(self.ms):
            pts = []
            for i in range(self.d):
                q = (sub * self.d + i) * self.npt
                blk = V[q:q + self.npt] * ps
                pts.append((blk[:self.nxo], blk[self.nxo:self.nxo + self.nz],
                            blk[self.nxo + self.nz:]))
            q0 = sub * self.d
            evals = [self._point(X, z, w, u_phys, ufix,
                                 kap[(q0 + i) * self.npath:(q0 + i + 1) * self.npath], p)
                     for i, (X, z, w) in enumerate(pts)]
            for i in range(self.d):
                coll = pts[i][0] - X0 - hs * sum(self.A[i, j] * evals[j][0]
                                                 for j in range(self.d))
                eq += [coll / xs, evals[i][1]]
                ineq.append(evals[i][2])
            terms = terms + hs * sum(self.b[i] * evals[i][3] for i in range(self.d))
            X0 = pts[-1][0]
        xnext = X0 / xs
        return ca.Function("stage", [x0, uc, V, h, kap, p, ufix, sc],
                           [ca.vertcat(*eq), ca.vertcat(*ineq), xnext, terms],
                           ["x0", "u", "V", "h", "kap", "p", "ufix", "scale"],
                           ["eq", "ineq", "xnext", "terms"])

    @property
    def stage_scale(self) -> np.ndarray:
        """The ``scale`` input of the stage function: x, u and stage-point scales."""
        return np.concatenate([self.x_scale, self.u_scale, self.pt_scale])

    # --- NLP ------------------------------------------------------------------------
    def _build(self):
        m, N = self.model, self.N
        self.stage = self._stage_function()
        npar = len(m.param_names)
        self.s_nodes = self.tr.nodes(self.problem)
        # the vehicle's parameters per interval (its ground: Problem.patches)
        self.p_layout = {"p": npar * N, "ufix": m.nu, "x0": self.nxo, "h": N,
                         "kap": N * self.npts * self.npath, "term_scale": len(TERMS),
                         "weights": len(TERMS), "reg": 1}
        P = ca.MX.sym("P", sum(self.p_layout.values()))
        parts = self.parameter_parts(P)
        W = ca.MX.sym("w", N * self.nb + self.nxo + self.nd)
        Xk, Uk, Vk, xN = self.variable_parts(W)
        p_eff, ufix_eff = self.effective(W, P)
        kapm = ca.reshape(parts["kap"], self.npts * self.npath, N)
        F = self.stage.map(N, "serial")
        hrow = ca.reshape(parts["h"], 1, N)
        eq, ineq, xnext, terms = F(Xk, Uk, Vk, hrow, kapm, p_eff, ufix_eff,
                                   ca.DM(self.stage_scale))
        self.n_eq, self.n_ineq = eq.shape[0], ineq.shape[0]
        g = self.constraints(Xk, xN, parts["x0"], eq, ineq, xnext)
        per = [True] * self.nxo + [True] * self.n_eq + [False] * self.n_ineq
        self.equality = ([True] * self.nxo + [True] * self.nxo + [True] * self.n_eq
                         + [False] * self.n_ineq + per * (N - 1))
        lbg0 = np.concatenate([np.zeros(self.nxo * 2 + self.n_eq), np.zeros(self.n_ineq)])
        ubg0 = np.concatenate([np.zeros(self.nxo * 2 + self.n_eq), np.full(self.n_ineq, np.inf)])
        lbg1 = np.concatenate([np.zeros(self.nxo + self.n_eq), np.zeros(self.n_ineq)])
        ubg1 = np.concatenate([np.zeros(self.nxo + self.n_eq), np.full(self.n_ineq, np.inf)])
        self.lbg = np.concatenate([lbg0] + [lbg1] * (N - 1))
        self.ubg = np.concatenate([ubg0] + [ubg1] * (N - 1))
        self._ltr_bounds()
        # objective: weighted, scaled terms plus the control-rate regularisation
        tot = ca.sum2(terms)
        self.terms_fn = ca.Function("terms", [W, P], [tot])
        f = ca.dot(parts["weights"], tot / parts["term_scale"])
        f = f + self.regularisation(Uk, hrow, parts["reg"]) + self.extra_cost(W, hrow)
        self.nlp = {"x": W, "p": P, "f": f, "g": g}
        self._bounds()

    def _ltr_rows(self) -> np.ndarray:
        """The rows of the load-transfer constraints in the constraint vector (or none)."""
        if self.problem.max_load_transfer is None:
            return np.zeros(0, int)
        nu = len(self.model.vehicle.units)
        per_point = self.n_ineq // self.npts
        local = np.concatenate([q * per_point + per_point - nu + np.arange(nu)
                                for q in range(self.npts)])
        return self.constraint_rows()["ineq"][:, local].ravel()

    def _ltr_bounds(self):
        """Bound the load-transfer rows by +-max_load_transfer (the problem's; see rebind)."""
        rows = self._ltr_rows()
        if rows.size:
            lt = self.problem.max_load_transfer
            self.lbg, self.ubg = self.lbg.copy(), self.ubg.copy()
            self.lbg[rows], self.ubg[rows] = -lt, lt

    def effective(self, W, P):
        """The vehicle parameters (npar x N) and fixed inputs the NLP's intervals drive on.

        The problem's, from the parameter vector ``P``, with the co-design variables of
        the decision vector ``W`` in place of the parameters and inputs they design.
        """
        m, N = self.model, self.N
        parts = self.parameter_parts(P)
        p_eff = ca.reshape(parts["p"], len(m.param_names), N)
        ufix_eff = parts["ufix"]
        if self.nd:  # co-design: these parameters and inputs are decision variables
            d = W[N * self.nb + self.nxo:] * ca.DM(self.d_scale)
            pl, ul = ca.vertsplit(p_eff), ca.vertsplit(ufix_eff)
            for j, (kind, name) in enumerate(self.design_targets):
                if kind == "param":  # the same value on every interval
                    pl[m.param_names.index(name)] = ca.repmat(d[j], 1, N)
                else:
                    ul[m.input_names.index(name)] = d[j]
            p_eff, ufix_eff = ca.vertcat(*pl), ca.vertcat(*ul)
        return p_eff, ufix_eff

    def stage_values(self, values: Callable[[Callable, Callable], list], W, P):
        """Quantities at every stage point of the NLP: a matrix (count, N * points).

        ``values(get, par)`` returns expressions of the model outputs (``get(name)``)
        and parameters (``par(name)``) at one stage point, as the objective's integrands
        are written (for a mission's peak constraints: the steering torque, the
        sprocket forces). Evaluated on the decision vector ``W`` and parameters ``P``.
        """
        m = self.model
        uc = ca.SX.sym("u", self.nuc)
        V = ca.SX.sym("V", self.nv)
        p = ca.SX.sym("p", len(m.param_names))
        ufix = ca.SX.sym("ufix", m.nu)
        sc = ca.SX.sym("scale", self.nxo + self.nuc + self.npt)
        us, ps = sc[self.nxo:self.nxo + self.nuc], sc[self.nxo + self.nuc:]
        idx = {n: k for k, n in enumerate(m.output_names)}
        kap = ca.SX.sym("kap", self.npts * self.npath)
        cols = []
        for q in range(self.npts):
            blk = V[q * self.npt:(q + 1) * self.npt] * ps
            X, z, w = blk[:self.nxo], blk[self.nxo:self.nxo + self.nz], blk[self.nxo + self.nz:]
            st = {n: X[k] for k, n in enumerate(self.states)}
            ctl = {n: (uc * us)[k] for k, n in enumerate(self.controls)}
            u_full = ca.vertcat(*self.layout.model_inputs(m, ufix, st.__getitem__,
                                                          ctl.__getitem__))
            xm = self.model_state(st, kap[q * self.npath:(q + 1) * self.npath])
            y = m.implicit(xm, z, w, u_full, p)[3]
            cols.append(ca.vertcat(*values(lambda n, y=y: y[idx[n]],
                                           lambda n: p[m.param_names.index(n)])))
        fn = ca.Function("stage_values", [uc, V, kap, p, ufix, sc], [ca.horzcat(*cols)])
        _, Uk, Vk, _ = self.variable_parts(W)
        p_eff, ufix_eff = self.effective(W, P)
        kapm = ca.reshape(self.parameter_parts(P)["kap"], self.npts * self.npath, self.N)
        out = fn.map(self.N, "serial")(Uk, Vk, kapm, p_eff, ufix_eff, ca.DM(self.stage_scale))
        return out

    def parameter_parts(self, P) -> dict:
        """The NLP parameter vector ``P`` split into its named blocks (:attr:`p_layout`)."""
        parts, k = {}, 0
        for name, n in self.p_layout.items():
            parts[name] = P[k:k + n]
            k += n
        return parts

    def variable_parts(self, W):
        """(X_k, U_k, V_k as columns per interval, x_N) of the decision vector ``W``."""
        N, nxo, nuc, nb = self.N, self.nxo, self.nuc, self.nb
        blocks = ca.reshape(W[:N * nb], nb, N)
        return (blocks[:nxo, :], blocks[nxo:nxo + nuc, :], blocks[nxo + nuc:, :],
                W[N * nb:N * nb + nxo])

    def constraints(self, Xk, xN, x0, eq, ineq, xnext):
        """The constraint vector from the stage outputs, ordered per interval.

        Interval 0: continuity gap, start condition, stage equalities, inequalities;
        every later interval: gap, equalities, inequalities (FATROP's stage order).
        """
        gap = ca.horzcat(Xk[:, 1:], xN) - xnext
        init = Xk[:, 0] - x0 / ca.DM(self.x_scale)
        G = ca.vertcat(gap, eq, ineq)
        g0 = ca.vertcat(gap[:, 0], init, eq[:, 0], ineq[:, 0])
        return ca.vertcat(g0, ca.reshape(G[:, 1:], -1, 1)) if self.N > 1 else g0

    def constraint_rows(self) -> dict:
        """Where each block of :meth:`constraints` sits in the constraint vector.

        ``gap`` (N, nx), ``eq`` (N, stage equalities) and ``ineq`` (N, stage
        inequalities): the rows of interval k; ``init`` (nx,): the start condition.
        """
        N, nxo, n_eq, n_ineq = self.N, self.nxo, self.n_eq, self.n_ineq
        per = nxo + n_eq + n_ineq
        start = np.concatenate([[0], 2 * nxo + n_eq + n_ineq + np.arange(N - 1) * per])
        first = start + nxo + np.where(np.arange(N) == 0, nxo, 0)  # after the gap (, init)
        return {"gap": start[:, None] + np.arange(nxo)[None, :],
                "init": np.arange(nxo, 2 * nxo),
                "eq": first[:, None] + np.arange(n_eq)[None, :],
                "ineq": (first + n_eq)[:, None] + np.arange(n_ineq)[None, :]}

    def extra_cost(self, W, hrow):
        """A cost on the decision vector ``W`` outside the stage function (none here).

        ``hrow``: the intervals' lengths (the NLP parameter, a 1 x N row). A subclass may
        add one (the receding horizon's soft corridor, :mod:`closedloop.mpc`); it enters the
        NLP's objective, and the compiled derivatives differentiate it as they do the
        regularisation.
        """
        return 0

    def soft_corridor(self) -> tuple[str, float] | None:
        """A soft limit |state| <= limit that :meth:`extra_cost` penalises, or None (here).

        ``(state name, limit)``: the cost is then ``sum_k soft_weights(h)_k
        (max(0, |x_k| - limit) / limit)^2`` over the nodes k >= 1, which a solver may
        write in slack form instead (:mod:`closedloop.rti`).
        """
        return None

    def regularisation(self, Uk, hrow, reg):
        """The control-rate penalty: reg L sum_k |U_{k+1} - U_k|^2 / mean(h_k, h_{k+1})."""
        dU = Uk[:, 1:] - Uk[:, :-1]
        hmid = (hrow[:, 1:] + hrow[:, :-1]) / 2
        return reg * self.problem.path.length * ca.sum2(ca.sum1(dU**2) / hmid)

    def _bounds(self):
        pr, lay = self.problem, self.layout
        inf = np.inf
        xl = np.array([lay.lower.get(n, -inf) for n in self.states])
        xu = np.array([lay.upper.get(n, inf) for n in self.states])
        ul = [lay.lower.get(n, -inf) for n in self.controls]
        uu = [lay.upper.get(n, inf) for n in self.controls]
        pl = np.concatenate([xl, np.full(self.nz + self.nw, -inf)])
        pu = np.concatenate([xu, np.full(self.nz + self.nw, inf)])
        bl = np.concatenate([xl, ul, np.tile(pl, self.npts)])
        bu = np.concatenate([xu, uu, np.tile(pu, self.npts)])
        xl_end, xu_end = xl.copy(), xu.copy()
        if pr.terminal == "on_path":  # end on the path, heading along it
            for name in ("e_y", "e_psi"):
                k = lay.index(name)
                xl_end[k] = xu_end[k] = 0.0
        dl = [pr.design[k][0] for k in self.design]
        du = [pr.design[k][1] for k in self.design]
        self.lbx = np.concatenate([np.tile(bl, self.N), xl_end, dl]) / self.dv_scale
        self.ubx = np.concatenate([np.tile(bu, self.N), xu_end, du]) / self.dv_scale

    def rebind(self, problem: Problem) -> Transcribed:
        """Reuse the NLP for another problem of the same structure (no rebuild).

        Vehicle parameters, path curvature, start, objective weights and bounds come from
        ``problem``; the NLP, its solvers and its scaling are shared. The problem must
        have the same vehicle structure, the same named states and controls, and a path
        with the same node grid (length and breakpoints), else ValueError: one NLP never
        silently solves another problem's parameters.
        """
        if problem is self.problem:
            return self
        self.model.p_value(problem.vehicle)  # raises if the structure differs
        lay = layout_for(problem, self.model)
        if tuple(problem.design) != self.design:
            raise ValueError(f"problem co-designs {tuple(problem.design)}, the transcription "
                             f"{self.design}")
        if lay.spec != self.layout.spec:
            raise ValueError(f"problem has the {lay.name} layout, the transcription the "
                             f"{self.layout.name} one")
        if lay.states != self.states or lay.controls != self.controls:
            raise ValueError(f"problem has states {lay.states} and controls {lay.controls}, "
                             f"the transcription {self.states} and {self.controls}")
        nodes = _node_grid(problem.path, self.N, ground_edges(problem))
        if nodes.shape != self.s_nodes.shape or np.max(np.abs(nodes - self.s_nodes)) > \
                1e-9 * max(1.0, problem.path.length):
            raise ValueError("problem's path has another node grid (length, breakpoints or "
                             "patch ends) than the transcription's; build a new "
                             "transcription")
        if (problem.max_load_transfer is None) != (self.problem.max_load_transfer is None):
            raise ValueError("problem's load-transfer constraint (max_load_transfer) is "
                             f"{'off' if problem.max_load_transfer is None else 'on'}, the "
                             "transcription's not; build a new transcription")
        new = copy.copy(self)  # shares nlp, stage function and the solver cache
        new.problem, new.layout = problem, lay
        new._bounds()
        new._ltr_bounds()
        return new

    # --- parameters, packing ---------------------------------------------------------
    def stage_s(self) -> np.ndarray:
        """Arc length (m) of every stage point, shape (N, points per interval)."""
        h = np.diff(self.s_nodes)[:, None]
        loc = np.concatenate([(sub + self.c) / self.ms for sub in range(self.ms)])
        return self.s_nodes[:-1, None] + h * loc[None, :]

    def node_s(self) -> np.ndarray:
        """Arc length of the nodes, m."""
        return self.s_nodes.copy()

    def x0_value(self) -> np.ndarray:
        """Start state: on the path, aligned with it, vx = V0, at rest otherwise."""
        return np.array([self.problem.speed if n == "vx" else 0.0 for n in self.states])

    def parameters(self, term_scale) -> np.ndarray:
        """The NLP parameter vector of this problem, given the objective term scales."""
        pr, m = self.problem, self.model
        ufix = m.default_inputs(pr.speed, pr.vehicle)
        weights = np.array([pr.objective.get(t, 0.0) for t in TERMS])
        mid = (self.s_nodes[:-1] + self.s_nodes[1:]) / 2
        vals = {"p": parameters_along(pr, m, mid), "ufix": ufix, "x0": self.x0_value(),
                "h": np.diff(self.s_nodes),
                # left limit at the stage points: the last point of an interval sits on
                # its end node, which may be a breakpoint where the curvature jumps
                "kap": self.path_values(pr.path, self.stage_s() - 1e-9 * pr.path.length),
                "term_scale": term_scale, "weights": weights, "reg": [pr.regularization]}
        return np.concatenate([np.asarray(vals[k], float).ravel() for k in self.p_layout])

    def pack(self, X, U, V) -> np.ndarray:
        """Scaled decision vector from physical values.

        X: nodes (N+1, nx); U: controls (N, nu); V: stage points (N, points, npt).
        """
        N = self.N
        blocks = np.concatenate([X[:N], U, V.reshape(N, -1)], axis=1)
        v = self.problem.vehicle
        d0 = [float(np.clip(design_value(v, k), *self.problem.design[k])) for k in self.design]
        return np.concatenate([blocks.ravel(), X[N], d0]) / self.dv_scale

    def design_values(self, w) -> dict:
        """Co-design key -> its value at the scaled decision vector ``w``."""
        w = np.asarray(w, float).ravel() * self.dv_scale
        start = self.N * self.nb + self.nxo
        return {k: float(w[start + j]) for j, k in enumerate(self.design)}

    def unpack(self, w) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Physical (X nodes, U controls, V stage points) from a scaled decision vector."""
        w = np.asarray(w, float).ravel() * self.dv_scale
        N = self.N
        blocks = w[:N * self.nb].reshape(N, self.nb)
        X = np.vstack([blocks[:, :self.nxo], w[N * self.nb:N * self.nb + self.nxo]])
        U = blocks[:, self.nxo:self.nxo + self.nuc]
        V = blocks[:, self.nxo + self.nuc:].reshape(N, self.npts, self.npt)
        return X, U, V

    def terms(self, w, term_scale) -> np.ndarray:
        """Unscaled objective terms (slip, torque, steering, time) at ``w``."""
        return np.array(self.terms_fn(w, self.parameters(term_scale))).ravel()

    def p_layout_index(self, name: str) -> int:
        """Start of block ``name`` in the NLP parameter vector."""
        k = 0
        for n, size in self.p_layout.items():
            if n == name:
                return k
            k += size
        raise KeyError(name)

    @property
    def size(self) -> dict:
        """Numbers of variables and constraints."""
        return {"variables": int(self.nlp["x"].numel()), "constraints": int(self.nlp["g"].numel()),
                "intervals": self.N, "substeps": self.ms}

