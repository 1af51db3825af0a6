"""The real-time iteration of a window: one SQP step on the condensed QP.

One step of Newton's method on the window's NLP (:class:`~ocp.transcription.Transcribed`)
from the previous plan shifted, as the real-time iteration scheme of Diehl et al. (2005)
makes it, with the exact Hessian of the Lagrangian.

**Condensing the stage points.** The NLP's stage points (the lifted Radau stage states,
drivetrain unknowns and linear-system unknowns of every interval: 48 of the 57
variables of an articulated interval) enter the QP only through their stage equations,
which are square and regular in them. The linearised equations give each interval's
stage points as an affine function of its node state and controls,

    dV_k = a_k + M_k (dx_k, du_k),   a_k = -E_V^-1 eq_k,   M_k = -E_V^-1 E_y,

and substituting it (exactly) leaves a QP in the nodes and controls alone: the
continuity rows dx_{k+1} = A_k (dx_k, du_k) + c_k, the road-wheel loads and the stage
points' bounds as rows on (dx_k, du_k), and the reduced Hessian Z_k' H_k Z_k with
Z_k = [I; M_k] (the condensing of lifted collocation, as acados' implicit integrators
do it). E_V is solved by its structure: each stage point's model equations involve its
own (z, w) only, so those are eliminated point by point and the collocation rows'
Schur complement is left (:func:`_block_inverse`).

**Condensing the states.** The continuity rows then give every node's state step as
an affine function of the controls' steps and of the start state's step dx_0. The QP is
dense in the controls' steps (40 variables at a 40-interval horizon of the articulated
vehicle), with the loads, the stage points' and the nodes' bounds as its rows, and
solved by a dense QP solver CasADi ships (DAQP, a dual active-set method, by default).

**Convexity.** Each interval's reduced Hessian block is made positive definite by
clipping its eigenvalues at :data:`CLIP` times its largest (the "project"
convexification); the control-rate regularisation, convex, is added unchanged.

**A soft corridor** (:meth:`~ocp.transcription.Transcribed.soft_corridor`, the MPC's
window) enters the QP in slack form: |e_k| <= L (1 + s_k), s_k >= 0, at the cost
weight_k s_k^2 for each node k >= 1. This is the NLP with its penalty
weight_k (max(0, |e_k| - L) / L)^2 written with slack variables (the same optimum), so
that the QP sees the corridor wherever the iterate lies: the penalty's own curvature is
zero inside the corridor, and one step from inside it would not see it.

**Preparation and feedback** (the real-time iteration's two phases): :meth:`prepare`
linearises and condenses at the shifted plan before the measurement is known, with the
QP's vectors affine in dx_0 (the start state enters the NLP linearly, through the
collocation rows, so the linearisation does not depend on it); :meth:`feedback` solves
the QP from the measured start and returns the first controls, which is all the
actuators need; :meth:`expand`, after the controls are out, expands the step: the stage
points from the affine map, the continuity rows' multipliers by the adjoint recursion,
the stage equations' from stationarity in the stage points, so that the next step's
Hessian is the exact one. The step is taken in full (no line search, as the real-time
iteration does).

**A working set of rows.** Of the dense QP's rows (1,525 at a 40-interval horizon of the
articulated vehicle: every road wheel's load at every stage point, the stage points' and
the nodes' bounds, the corridor's slacks) a handful are active. The QP is solved on the
rows within :data:`WORKING_MARGIN` of their bounds at the prepared point (the distance in
the QP's variables, a row's slack over its norm), and the solution is checked against
every row: the rows it violates join the set and the QP is solved again. The QP is
strictly convex, so the relaxation's solution that satisfies every row is the full QP's
solution (its multipliers on the rows left out are zero), to the QP solver's tolerance;
the full QP is solved where the set fills half the rows, or after six solves. The soft
corridor's slack of a node whose two rows are left out is zero at that solution (it
enters nothing else but its own cost), so it is left out of the QP too. On the disturbed
lane change the set holds 22 rows (p50, at most 40) and three steps in 150 needed a
second solve; DAQP on all rows took 2.6 ms (p50) a QP, the working set's whole call
0.5 ms, the three-unit train's 1.1 ms (measured 2026-12-25). The first working set's
matrices are built by :meth:`prepare`.

Called as a CasADi NLP solver is (``x0, p, lbx, ubx, lbg, ubg, lam_x0, lam_g0 -> x, f,
g, lam_x, lam_g``, with :meth:`CondensedRti.stats`), it is :meth:`prepare`,
:meth:`feedback` and :meth:`expand`.
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np
import scipy.sparse as sps

__all__ = ["CondensedRti", "CLIP", "WORKING_MARGIN", "ROW_TOL", "quiet_qp_options"]

#: Eigenvalues of a reduced Hessian block are clipped at this share of its largest.
CLIP = 1e-6

#: A row joins the QP's working set where its slack at the prepared point, over the row's
#: norm, is below this (a distance in the QP's scaled variables; module docstring).
WORKING_MARGIN = 0.02

#: A row left out of the working set is violated where the solution passes its bound by
#: more than this (the QP's own feasibility tolerance, DAQP's default ``primal_tol``).
ROW_TOL = 1e-6

#: The smallest QP of the working set, rows (the sizes double from it).
_MIN_ROWS = 32
#: Working-set solves before the QP on all rows decides.
_MAX_SOLVES = 6
#: The working set's QPs keep the corridor's slacks in groups of this many.
_SLACK_STEP = 8


def quiet_qp_options(qp: str) -> dict:
    """Quiet, deterministic options of a CasADi ``conic`` plugin (the rti mode's, the MHE's).

    No printing, and a failure reported in the solver's statistics, not raised.

    Parameters
    ----------
    qp : str
        The plugin's name.
    """
    table: dict[str, dict] = {"osqp": {"osqp": {"verbose": False, "eps_abs": 1e-5, "eps_rel": 1e-5,
                              "max_iter": 20000, "polish": True}, "error_on_fail": False},
            "qrqp": {"print_iter": False, "print_header": False, "error_on_fail": False},
            "hpipm": {"error_on_fail": False},
            "piqp": {"piqp": {"verbose": False}, "error_on_fail": False},
            "qpoases": {"printLevel": "none", "error_on_fail": False}}
    return table.get(qp, {"error_on_fail": False})


class CondensedRti:
    """One real-time iteration on a window's NLP (module docstring).

    Parameters
    ----------
    T : Transcribed
        The window's NLP (no co-design variables).
    stage_fn : casadi.Function
        The stage derivatives (:func:`ocp.compiled.stage_derivatives`, compiled or not).
    qp : str
        A CasADi ``conic`` plugin for the dense QP.
    qp_options : dict
        Its options.
    working_margin : float or None
        The working set's margin (:data:`WORKING_MARGIN`); None solves the QP on all its
        rows.
    """

    def __init__(self, T, stage_fn: ca.Function, qp: str = "daqp",
                 qp_options: dict | None = None,
                 working_margin: float | None = WORKING_MARGIN):
        if T.nd:
            raise ValueError("the real-time iteration does not cover co-design variables")
        self.T = T
        N, nxo, nuc, nv = T.N, T.nxo, T.nuc, T.nv
        if T.n_eq != nv:
            raise ValueError(f"the stage equations ({T.n_eq}) are not square in the stage "
                             f"points ({nv})")
        self.ny = ny = nxo + nuc
        self.nq = N * ny + nxo
        self._index(T)
        self._stage_call(T, stage_fn)
        self._StageInverse = _block_inverse(T, self._Jsp, ny)
        W, P = T.nlp["x"], T.nlp["p"]
        parts = T.parameter_parts(P)
        _, Uk, _, _ = T.variable_parts(W)
        hrow = ca.reshape(parts["h"], 1, N)
        # a soft corridor goes into the QP in slack form (module docstring); any other
        # extra cost is differentiated with the regularisation
        self.soft = T.soft_corridor()
        f_reg = T.regularisation(Uk, hrow, parts["reg"])
        if self.soft is None:
            f_reg = f_reg + T.extra_cost(W, hrow)
        Hr, gr = ca.hessian(f_reg, W)
        self.reg = _Buffered(ca.Function("reg", [W, P], [f_reg, gr, Hr]).expand())
        self.g_fn = _Buffered(ca.Function("g", [W, P], [T.nlp["g"]]).expand())
        used = np.array(ca.jacobian(f_reg, W).sparsity().get_triplet()[1], int)
        rr, cr = (np.array(v, int) for v in Hr.sparsity().get_triplet())
        if np.any(self.qp_of_w[np.concatenate([used, rr, cr])] < 0):
            raise ValueError("the regularisation reaches the stage points")
        # the regularisation's Hessian on the (x, u) variables as a CSR pattern
        qr, qc = self.qp_of_w[rr], self.qp_of_w[cr]
        order = np.lexsort((qc, qr))
        self._reg_order = order
        self._reg_indices = qc[order]
        self._reg_indptr = np.searchsorted(qr[order], np.arange(self.nq + 1))
        self.vb = self._stage_bounded()
        # the dense QP in the controls' steps: its rows are the loads, the stage points'
        # bounds and the node states' bounds (nodes k >= 1: x_0 is the start)
        self.nz = N * nuc
        self.n_rows = N * (T.n_ineq + len(self.vb)) + len(self.x_rows)
        # the soft corridor's slacks: one per node k >= 1, two rows each
        self.ns = 0
        if self.soft is not None:
            name, limit = self.soft
            k = T.layout.index(name)
            self.soft_q = np.concatenate([np.arange(1, N) * ny + k, [N * ny + k]])
            self.soft_scaled = limit / float(T.x_scale[k])
            self.ns = N
        nv_qp, nr_qp = self.nz + self.ns, self.n_rows + 2 * self.ns
        self.working_margin = working_margin
        self.qp = ca.conic("rti_qp", qp, {"h": ca.Sparsity.dense(nv_qp, nv_qp),
                                          "a": ca.Sparsity.dense(nr_qp, nv_qp)},
                           qp_options or {})
        self._qp = _Buffered(self.qp)
        # the working set's QPs: rows doubling from _MIN_ROWS up to half the rows; the
        # controls' steps and the slacks of the corridor rows in the set (a slack whose
        # rows are left out is zero), in steps of _SLACK_STEP
        self._qps: dict[tuple[int, int], _Buffered] = {}
        self._row_sizes: list[int] = []
        self._slack_sizes = sorted({min(k, self.ns) for k in
                                    range(0, self.ns + _SLACK_STEP, _SLACK_STEP)})
        n = _MIN_ROWS
        while working_margin is not None and n <= nr_qp // 2:
            self._row_sizes.append(n)
            for k in self._slack_sizes:
                S = ca.conic(f"rti_qp_{n}_{k}", qp,
                             {"h": ca.Sparsity.dense(self.nz + k, self.nz + k),
                              "a": ca.Sparsity.dense(n, self.nz + k)}, qp_options or {})
                self._qps[n, k] = _Buffered(S)
            n *= 2
        self._stats: dict = {}
        self._prep: dict = {}
        self.last: dict = {}

    # --- index maps ---------------------------------------------------------------------
    def _index(self, T):
        """Where the QP's variables and the NLP's constraint blocks sit in W and g."""
        N, nxo, nb, ny = T.N, T.nxo, T.nb, self.ny
        base = np.arange(N)[:, None] * nb
        self.w_y = (base + np.arange(ny)[None, :]).ravel()  # (x_k, u_k), k < N
        self.w_V = base + ny + np.arange(T.nv)[None, :]  # (N, nv)
        self.w_xN = N * nb + np.arange(nxo)
        self.w_q = np.concatenate([self.w_y, self.w_xN])  # (x, u) variable i -> W index
        self.qp_of_w = np.full(T.nlp["x"].numel(), -1)
        self.qp_of_w[self.w_q] = np.arange(len(self.w_q))
        q = np.arange(self.nq)
        is_u = np.zeros(self.nq, bool)
        is_u[:N * ny] = (q[:N * ny] % ny) >= nxo
        self.u_rows = q[is_u]
        # node states k >= 1 with a finite bound somewhere (the whole x_N: its bounds
        # change at the path's end, Mpc.bounds)
        lq, uq = T.lbx[self.w_q], T.ubx[self.w_q]
        keep = ~is_u & (q >= ny) & (np.isfinite(lq) | np.isfinite(uq) | (q >= N * ny))
        self.x_rows = q[keep]
        rows = T.constraint_rows()
        self.g_gap, self.g_init = rows["gap"], rows["init"]
        self.g_eq, self.g_ineq = rows["eq"], rows["ineq"]

    def _stage_bounded(self) -> np.ndarray:
        """The stage-point entries with a finite bound on some interval (a row each).

        Every interval gets these rows; where the bounds of a call are infinite (the
        MPC's interval 0, which starts at the measured state) they hold trivially.
        """
        T = self.T
        lo, hi = T.lbx[self.w_V], T.ubx[self.w_V]
        return np.flatnonzero(np.any(np.isfinite(lo) | np.isfinite(hi), axis=0))

    def _stage_call(self, T, stage_fn):
        """The stage derivatives mapped over the intervals, evaluated into numpy buffers.

        The Jacobian's and Hessian's nonzeros land in preallocated arrays (CasADi's
        function buffer, no conversion of sparse matrices) and are scattered into dense
        per-interval blocks by fixed index maps.
        """
        N, nb = T.N, T.nb
        Fm = stage_fn.map(N, "serial")
        shapes = {"ufix": (T.model.nu, 1), "scale": (len(T.stage_scale), 1),
                  "wt": (T.p_layout["weights"], 1)}
        ins = []
        for i in range(Fm.n_in()):
            name = Fm.name_in(i)
            rows = Fm.size1_in(i)
            ins.append(ca.MX.sym(name, *shapes.get(name, (rows, N))))
        out = Fm(*ins)
        self._Jsp = out[5].sparsity()
        Hsp = out[6].sparsity()
        G = ca.Function("rti_stage", ins, [ca.densify(o) for o in out[:5]]
                        + [out[5].nz[:], out[6].nz[:]])
        self._stage = _Buffered(G)
        self._out_shape = [(G.size1_out(i), G.size2_out(i)) for i in range(5)]
        jr, jc = (np.array(v, int) for v in self._Jsp.get_triplet())
        hr, hc = (np.array(v, int) for v in Hsp.get_triplet())
        nj = self._Jsp.size1()
        # flat positions in the (N, rows, nb) and (N, nb, nb) blocks
        self._J_at = (jc // nb) * nj * nb + jr * nb + jc % nb
        self._H_at = (hc // nb) * nb * nb + hr * nb + hc % nb

    def _evaluate(self, args: list) -> tuple:
        """(eq, ineq, xnext, terms, grad, J, H) of every interval, H symmetric."""
        T = self.T
        N, nb = T.N, T.nb
        out = self._stage.raw(*args)
        vals = [out[i].reshape(self._out_shape[i], order="F").copy() for i in range(5)]
        J, Hu = np.zeros((N, self._Jsp.size1(), nb)), np.zeros((N, nb, nb))
        J.put(self._J_at, out[5])
        Hu.put(self._H_at, out[6])
        d = np.arange(nb)
        H = Hu + Hu.transpose(0, 2, 1)
        H[:, d, d] = Hu[:, d, d]
        return (*vals, J, H)

    def _subproblem(self, work: np.ndarray, h: np.ndarray, A: np.ndarray,
                    lbx: np.ndarray, ubx: np.ndarray) -> dict | None:
        """The working set's QP on rows ``work``: what does not depend on the start.

        Its rows, the controls' steps and the slacks of the corridor rows in the set
        (node j's rows: ``n_rows + j`` and ``n_rows + ns + j``), padded to the QP built
        for that size; None where the set is too large (the full QP decides).
        """
        nz, ns = self.nz, self.ns
        size = next((n for n in self._row_sizes if n >= len(work)), None)
        if size is None:
            return None
        slack = np.unique((work[work >= self.n_rows] - self.n_rows) % max(ns, 1))
        k = next(m for m in self._slack_sizes if m >= len(slack))
        cols = np.concatenate([np.arange(nz), nz + slack])
        padv = k - len(slack)
        H = np.zeros((nz + k, nz + k))
        H[:len(cols), :len(cols)] = h[np.ix_(cols, cols)]
        H[len(cols):, len(cols):] = np.eye(padv)  # free padding variables, zero
        Asub = np.zeros((size, nz + k))
        Asub[:len(work), :len(cols)] = A[np.ix_(work, cols)]
        free = np.full(padv, np.inf)
        return {"work": work, "key": (size, k), "cols": cols, "h": H, "a": Asub,
                "lbx": np.concatenate([lbx[cols], -free]),
                "ubx": np.concatenate([ubx[cols], free])}

    def _qp_solve(self, **args) -> tuple[dict, dict]:
        """The dense QP on its working set of rows (module docstring): (solution, stats).

        The stats are the last solve's, with ``rows`` (the working set's size, all rows
        for the full QP) and ``solves`` (QP solves in this call). The first working set's
        matrices are the preparation's.
        """
        A, lba, uba = args["a"], args["lba"], args["uba"]
        n_all, nz, ns = len(lba), self.nz, self.ns
        sub = self._prep.get("sub")
        solves = 0
        while sub is not None:
            work, cols, (size, k) = sub["work"], sub["cols"], sub["key"]
            pad, padv = size - len(work), k - (len(cols) - nz)
            part, st = self._qps[size, k].named({
                "h": sub["h"], "a": sub["a"], "lbx": sub["lbx"], "ubx": sub["ubx"],
                "g": np.concatenate([args["g"][cols], np.zeros(padv)]),
                "lba": np.concatenate([lba[work], np.full(pad, -np.inf)]),
                "uba": np.concatenate([uba[work], np.full(pad, np.inf)])})
            solves += 1
            if not st.get("success", False):
                break  # the full QP decides
            x = np.zeros(nz + ns)
            x[cols] = part["x"][:len(cols)]
            # the rows left out that the solution violates (those in the set are the QP
            # solver's to hold, to its own tolerance)
            r = A @ x
            bad = np.flatnonzero((r < lba - ROW_TOL) | (r > uba + ROW_TOL))
            bad = np.setdiff1d(bad, work, assume_unique=True)
            if len(bad) == 0:
                lam_a, lam_x = np.zeros(n_all), np.zeros(nz + ns)
                lam_a[work] = part["lam_a"][:len(work)]
                lam_x[cols] = part["lam_x"][:len(cols)]
                return ({**part, "x": x, "lam_a": lam_a, "lam_x": lam_x},
                        {**st, "rows": len(work), "solves": solves})
            if solves >= _MAX_SOLVES:
                break
            sub = self._subproblem(np.union1d(work, bad), args["h"], A, args["lbx"],
                                   args["ubx"])
        sol, st = self._qp.named(args)
        return sol, {**st, "rows": n_all, "solves": solves + 1}

    # --- the solver interface ---------------------------------------------------------------
    def stats(self) -> dict:
        """``return_status``, ``iter_count``, ``success`` and the timers of the last call."""
        return dict(self._stats)

    def __call__(self, x0, p, lbx, ubx, lbg, ubg, lam_x0=None, lam_g0=None) -> dict:
        """One real-time iteration from ``x0`` (scaled W) with multipliers ``lam_g0``.

        :meth:`prepare`, :meth:`feedback` from the start state in ``p`` and
        :meth:`expand`: ``x`` (the new iterate), ``f`` (the objective at ``x0``), ``g``
        (the constraints at ``x``), ``lam_x`` and ``lam_g`` (the QP solution's
        multipliers, the next iteration's). ``lam_x0`` is not used: the Hessian needs the
        constraints' multipliers only.
        """
        self.prepare(x0, p, lbx, ubx, lbg, ubg, lam_g0)
        T = self.T
        i = T.p_layout_index("x0")
        self.feedback(np.asarray(p, float).ravel()[i:i + T.nxo])
        return self.expand()

    def prepare(self, x0, p, lbx, ubx, lbg, ubg, lam_g0=None) -> None:
        """The preparation phase: linearise at ``x0`` (scaled W) and condense.

        Everything of the QP but its start: the QP's matrices, and its vectors as affine
        functions of the start state's step dx_0 (the state sensitivities of the
        continuity rows), so that :meth:`feedback` is the QP solve.
        """
        t0 = time.perf_counter()
        T = self.T
        N, nxo, nuc, nb, nv, ny, nz = T.N, T.nxo, T.nuc, T.nb, T.nv, self.ny, self.nz
        w = np.asarray(x0, float).ravel()
        P = np.asarray(p, float).ravel()
        lam_g = (np.zeros(T.nlp["g"].numel()) if lam_g0 is None
                 else np.asarray(lam_g0, float).ravel())
        lbx, ubx = np.asarray(lbx, float).ravel(), np.asarray(ubx, float).ravel()
        lbg, ubg = np.asarray(lbg, float).ravel(), np.asarray(ubg, float).ravel()
        parts = T.parameter_parts(P)
        blocks = w[:N * nb].reshape(N, nb)
        Xk, Uk, Vk = blocks[:, :nxo].T, blocks[:, nxo:ny].T, blocks[:, ny:].T
        xN = w[N * nb:]
        wt = parts["weights"] / parts["term_scale"]
        eq, ineq, xnext, terms, grad, J, H = self._evaluate(
            [Xk, Uk, Vk, parts["h"][None, :], parts["kap"].reshape(N, -1).T,
             parts["p"].reshape(N, -1).T, parts["ufix"], T.stage_scale, wt,
             -lam_g[self.g_gap].T, lam_g[self.g_eq].T, lam_g[self.g_ineq].T])
        grad = grad.T  # (N, nb)
        t_eval = time.perf_counter()
        # 1. condense the stage points: dV = a + M dy, dy = (dx_k, du_k)
        Jx, Je, Ji = J[:, :nxo], J[:, nxo:nxo + nv], J[:, nxo + nv:]
        Ey, EV = Je[:, :, :ny], Je[:, :, ny:]
        inv = self._StageInverse(EV)
        Sol = inv.solve(np.concatenate([Ey, eq.T[:, :, None]], axis=2))
        M, a = -Sol[:, :, :ny], -Sol[:, :, ny]
        Xy, XV = Jx[:, :, :ny], Jx[:, :, ny:]
        A = Xy + XV @ M  # continuity: dx_{k+1} = A_k dy_k + c_k
        c = xnext.T + _mv(XV, a) - np.vstack([Xk.T[1:], xN[None, :]])
        Iy, IV = Ji[:, :, :ny], Ji[:, :, ny:]
        Ired = Iy + IV @ M  # loads: ineq_k + IV a + Ired dy
        ilin = ineq.T + _mv(IV, a)
        Hyy, HyV, HVV = H[:, :ny, :ny], H[:, :ny, ny:], H[:, ny:, ny:]
        HM = HyV @ M
        Mt = M.transpose(0, 2, 1)
        Hred = Hyy + HM + HM.transpose(0, 2, 1) + Mt @ HVV @ M
        gy, gV = grad[:, :ny], grad[:, ny:]
        gred = gy + _mv(Mt, gV) + _mv(HyV, a) + _mv(Mt, _mv(HVV, a))
        ev, Q = np.linalg.eigh(0.5 * (Hred + Hred.transpose(0, 2, 1)))
        floor = CLIP * np.maximum(np.abs(ev).max(axis=1, keepdims=True), 1e-12)
        Hc = (Q * np.maximum(ev, floor)[:, None, :]) @ Q.transpose(0, 2, 1)
        f_reg, g_reg, H_reg = self.reg(w, P)
        g_reg = g_reg[self.w_q]
        Hreg = sps.csr_matrix((H_reg[self._reg_order], self._reg_indices, self._reg_indptr),
                              shape=(self.nq, self.nq))
        # 2. condense the states: (dy_0, ..., dy_{N-1}, dx_N) = S z + S0 dx_0 + sig, with
        # z the controls' steps and dx_0 the start state's step (known at the feedback)
        nc = nz + nxo
        Ax, Au = A[:, :, :nxo], A[:, :, nxo:]
        Sx = np.zeros((N + 1, nxo, nc))
        Sx[0, :, nz:] = np.eye(nxo)
        sx = np.zeros((N + 1, nxo))
        for k in range(N):
            Sx[k + 1] = Ax[k] @ Sx[k]
            Sx[k + 1, :, k * nuc:(k + 1) * nuc] += Au[k]
            sx[k + 1] = Ax[k] @ sx[k] + c[k]
        Sy = np.zeros((N, ny, nc))
        Sy[:, :nxo] = Sx[:N]
        kk = np.arange(N)[:, None]
        Sy[kk, nxo + np.arange(nuc)[None, :], kk * nuc + np.arange(nuc)[None, :]] = 1.0
        sy = np.zeros((N, ny))
        sy[:, :nxo] = sx[:N]
        Sf = np.concatenate([Sy.reshape(N * ny, nc), Sx[N]])
        sig = np.concatenate([sy.ravel(), sx[N]])
        HSf = np.concatenate([(Hc @ Sy).reshape(N * ny, nc), np.zeros((nxo, nc))]) + Hreg @ Sf
        Hq = Sf[:, :nz].T @ HSf  # (nz, nc): the z rows of Sf' H Sf
        Hsig = np.concatenate([_mv(Hc, sy).ravel(), np.zeros(nxo)]) + Hreg @ sig
        q = np.concatenate([gred.ravel(), np.zeros(nxo)]) + g_reg
        gd = Sf[:, :nz].T @ (Hsig + q)
        wq = w[self.w_q]
        lq, uq = lbx[self.w_q] - wq, ubx[self.w_q] - wq
        vbM = M[:, self.vb, :]
        Vb = (Vk.T + a)[:, self.vb]
        wVb = self.w_V[:, self.vb]
        xr = self.x_rows
        Af = np.concatenate([(Ired @ Sy).reshape(-1, nc), (vbM @ Sy).reshape(-1, nc),
                             Sf[xr]])
        off = np.concatenate([(ilin + _mv(Ired, sy)).ravel(),
                              (Vb + _mv(vbM, sy)).ravel(), sig[xr]])
        lo = np.concatenate([lbg[self.g_ineq].ravel(), lbx[wVb].ravel(), lq[xr]]) - off
        hi = np.concatenate([ubg[self.g_ineq].ravel(), ubx[wVb].ravel(), uq[xr]]) - off
        Hd = Hq[:, :nz]
        Hd = 0.5 * (Hd + Hd.T)
        G0 = Hq[:, nz:]
        lbz, ubz = lq[self.u_rows], uq[self.u_rows]
        f_soft = 0.0
        if self.ns:
            # |e_k + de_k| <= L (1 + s_k), s_k >= 0, cost sum_k weight_k s_k^2
            L, sq, ns = self.soft_scaled, self.soft_q, self.ns
            wts = np.asarray(T.soft_weights(parts["h"]), float).ravel()
            Hd = np.block([[Hd, np.zeros((nz, ns))], [np.zeros((ns, nz)), np.diag(2 * wts)]])
            G0 = np.vstack([G0, np.zeros((ns, nxo))])
            gd = np.concatenate([gd, np.zeros(ns)])
            eye = L * np.eye(ns)
            Es = Sf[sq]
            Af = np.block([[Af[:, :nz], np.zeros((len(Af), ns)), Af[:, nz:]],
                           [Es[:, :nz], -eye, Es[:, nz:]], [Es[:, :nz], eye, Es[:, nz:]]])
            e = wq[sq] + sig[sq]
            lo = np.concatenate([lo, np.full(ns, -np.inf), -L - e])
            hi = np.concatenate([hi, L - e, np.full(ns, np.inf)])
            lbz = np.concatenate([lbz, np.zeros(ns)])
            ubz = np.concatenate([ubz, np.full(ns, np.inf)])
            f_soft = float(np.dot(wts, (np.maximum(np.abs(wq[sq]) - L, 0) / L) ** 2))
        nqv = nz + self.ns
        Ad = Af[:, :nqv]
        sub = None
        if self.working_margin is not None and self._qps:
            with np.errstate(invalid="ignore"):
                slack = np.minimum(-lo, hi) / np.maximum(np.linalg.norm(Ad, axis=1), 1e-300)
            sub = self._subproblem(np.flatnonzero(slack < self.working_margin), Hd, Ad, lbz,
                                   ubz)
        self._prep = {
            "w": w, "P": P, "wq": wq, "Vk": Vk, "Hd": Hd, "gd": gd, "G0": G0,
            "Ad": Ad, "R0": Af[:, nqv:], "sub": sub, "lba": lo, "uba": hi, "lbz": lbz,
            "ubz": ubz, "Sf": Sf, "sig": sig, "a": a, "M": M, "Hc": Hc, "gred": gred,
            "Ired": Ired, "vbM": vbM, "Hreg": Hreg, "g_reg": g_reg, "Ax": Ax, "gV": gV,
            "HyV": HyV, "HVV": HVV, "XV": XV, "IV": IV, "inv": inv,
            "f": float(np.dot(wt, terms.sum(axis=1)) + f_reg[0]) + f_soft,
            "shift": Hc - Hred, "clipped": int(np.sum(ev < floor)),
            "t_eval": t_eval - t0, "t_condense": time.perf_counter() - t_eval}

    def feedback(self, x0: np.ndarray) -> np.ndarray | None:
        """The feedback phase: the QP from start state ``x0`` (physical), the first controls.

        Needs a :meth:`prepare` first. Returns the first interval's controls (physical),
        or None where the QP failed; :meth:`expand` then makes the step's iterate.
        """
        t0 = time.perf_counter()
        T, pr = self.T, self._prep
        nxo, ny, nz = T.nxo, self.ny, self.nz
        w = pr["w"]
        dx0 = np.asarray(x0, float).ravel() / T.x_scale - w[:nxo]
        shift = pr["R0"] @ dx0
        sol, qst = self._qp_solve(h=pr["Hd"], g=pr["gd"] + pr["G0"] @ dx0, a=pr["Ad"],
                                  lba=pr["lba"] - shift, uba=pr["uba"] - shift,
                                  lbx=pr["lbz"], ubx=pr["ubz"])
        z = sol["x"][:nz]
        ok = bool(qst.get("success", False)) and bool(np.all(np.isfinite(z)))
        # the controls of interval 0 are the QP's first variables (their node rows' step
        # is z itself: module docstring)
        u0 = (w[nxo:ny] + z[:T.nuc]) * T.u_scale if ok else None
        self._fb = {"x0": np.asarray(x0, float).ravel().copy(), "dx0": dx0, "sol": sol,
                    "qst": qst, "ok": ok, "t_qp": time.perf_counter() - t0}
        return u0

    def expand(self) -> dict:
        """The step of the last :meth:`feedback`: what :meth:`__call__` returns.

        The nodes, controls and stage points of the new iterate, its multipliers and its
        constraints (module docstring); the statistics of the iteration.
        """
        t_e = time.perf_counter()
        T, pr, fb = self.T, self._prep, self._fb
        N, nxo, nv, ny, nz = T.N, T.nxo, T.nv, self.ny, self.nz
        w, wq, dx0, x0, sol, qst = pr["w"], pr["wq"], fb["dx0"], fb["x0"], fb["sol"], fb["qst"]
        z, mu = sol["x"][:nz], sol["lam_a"][:self.n_rows]
        # 3. expand: the nodes, controls and stage points of the step
        Sf = pr["Sf"]
        d = Sf[:, :nz] @ z + Sf[:, nz:] @ dx0 + pr["sig"]
        dy = d[:N * ny].reshape(N, ny)
        M, Hc, Ired, vbM, Ax = pr["M"], pr["Hc"], pr["Ired"], pr["vbM"], pr["Ax"]
        dV = pr["a"] + _mv(M, dy)
        w_new = w.copy()
        w_new[self.w_q] = wq + d
        w_new[self.w_V] = pr["Vk"].T + dV
        # multipliers: the dense QP's rows and bounds; the continuity rows' by the
        # adjoint recursion of stationarity in the node states; the stage equations'
        # from stationarity in the stage points
        ni, nvr = N * T.n_ineq, N * len(self.vb)
        lin = mu[:ni].reshape(N, -1)
        lV = np.zeros((N, nv))
        lV[:, self.vb] = mu[ni:ni + nvr].reshape(N, -1)
        nu_q = np.zeros(self.nq)
        nu_q[self.x_rows] = mu[ni + nvr:]
        nu_q[self.u_rows] = sol["lam_x"][:nz]
        rq = pr["Hreg"] @ d + pr["g_reg"] + nu_q
        ry = _mv(Hc, dy) + pr["gred"] + _mv(Ired.transpose(0, 2, 1), lin)
        ry += _mv(vbM.transpose(0, 2, 1), lV[:, self.vb])
        rq[:N * ny] += ry.ravel()
        rx = np.vstack([rq[:N * ny].reshape(N, ny)[:, :nxo], rq[N * ny:]])
        lgap = np.zeros((N, nxo))
        lgap[N - 1] = -rx[N]
        for j in range(N - 1, 0, -1):
            lgap[j - 1] = Ax[j].T @ lgap[j] - rx[j]
        lam_x = np.zeros_like(w)
        lam_x[self.w_q] = nu_q
        lam_x[self.w_V] = lV
        rV = (pr["gV"] + _mv(pr["HyV"].transpose(0, 2, 1), dy) + _mv(pr["HVV"], dV)
              - _mv(pr["XV"].transpose(0, 2, 1), lgap) + _mv(pr["IV"].transpose(0, 2, 1), lin)
              + lV)
        leq = -pr["inv"].solve_transposed(rV[:, :, None])[:, :, 0]
        lam = np.zeros(T.nlp["g"].numel())
        lam[self.g_gap] = lgap
        lam[self.g_init] = Ax[0].T @ lgap[0] - rx[0]
        lam[self.g_eq] = leq
        lam[self.g_ineq] = lin
        t_g = time.perf_counter()
        P = pr["P"].copy()
        i = T.p_layout_index("x0")
        P[i:i + nxo] = x0
        g_new = self.g_fn(w_new, P)[0]
        ok = fb["ok"] and bool(np.all(np.isfinite(w_new)))
        self.last = {"shift": pr["shift"], "clipped": pr["clipped"]}
        status = ("Maximum_Iterations_Exceeded" if ok
                  else f"QP failed: {qst.get('return_status', 'unknown')}")
        self._stats = {"return_status": status, "iter_count": 1, "success": ok,
                       "slack": float(sol["x"][nz:].max(initial=0.0)),
                       "qp_iter": qst.get("iter_count", -1), "qp_rows": qst["rows"],
                       "qp_solves": qst["solves"], "t_eval": pr["t_eval"],
                       "t_condense": pr["t_condense"], "t_qp": fb["t_qp"],
                       "t_expand": t_g - t_e, "t_g": time.perf_counter() - t_g}
        return {"x": w_new, "f": pr["f"], "g": g_new, "lam_x": lam_x, "lam_g": lam}


def _block_inverse(T, jac_sp: ca.Sparsity, ny: int):
    """Solves with the stage equations' Jacobian in the stage points, by their structure.

    The rows of a stage point's model equations (the linear system and the differential
    residuals) depend on that point's unknowns z, w only, not on another point's: their
    block in (z, w) is block-diagonal, one small square block per point. Eliminating
    (z, w) with those blocks leaves the collocation rows' Schur complement in the stage
    states, one square matrix per interval. The solve is exact (block elimination); if
    the Jacobian's pattern has another structure, a dense solve of the whole block.
    """
    nxo, npt, npts = T.nxo, T.npt, T.npts
    pts = np.arange(npts)[:, None] * npt
    cX = (pts + np.arange(nxo)).ravel()  # stage states: columns and collocation rows
    cZ = (pts + np.arange(nxo, npt)).ravel()  # (z, w): columns and model-equation rows
    jr, jc = (np.array(v, int) for v in jac_sp.get_triplet())
    nb = T.nb
    row, col = jr - nxo, jc % nb - ny  # eq rows and stage-point columns
    sel = (row >= 0) & (row < T.n_eq) & (col >= 0)
    row, col = row[sel], col[sel]
    in_z = np.isin(row, cZ) & np.isin(col, cZ)
    block_diag = bool(np.all(row[in_z] // npt == col[in_z] // npt))
    nzw = npt - nxo

    class Inverse:
        block_diagonal = block_diag

        def __init__(self, EV: np.ndarray):
            self.EV = EV
            if not block_diag:
                return
            n = EV.shape[0]
            R = EV[:, cZ][:, :, cZ].reshape(n, npts, nzw, npts, nzw)
            blocks = R[:, np.arange(npts), :, np.arange(npts), :].transpose(1, 0, 2, 3)
            Ri = np.linalg.inv(blocks)  # (n, points, nzw, nzw)
            self.Rzi = np.zeros((n, npts * nzw, npts * nzw))
            for i in range(npts):
                self.Rzi[:, i * nzw:(i + 1) * nzw, i * nzw:(i + 1) * nzw] = Ri[:, i]
            self.CX, self.CZ = EV[:, cX][:, :, cX], EV[:, cX][:, :, cZ]
            self.RX = EV[:, cZ][:, :, cX]
            self.Si = np.linalg.inv(self.CX - self.CZ @ (self.Rzi @ self.RX))

        def solve(self, b: np.ndarray) -> np.ndarray:
            """EV^-1 b for b (n, rows, columns)."""
            if not block_diag:
                return np.linalg.solve(self.EV, b)
            bc, br = b[:, cX], b[:, cZ]
            vX = self.Si @ (bc - self.CZ @ (self.Rzi @ br))
            v = np.empty_like(b)
            v[:, cX] = vX
            v[:, cZ] = self.Rzi @ (br - self.RX @ vX)
            return v

        def solve_transposed(self, r: np.ndarray) -> np.ndarray:
            """EV^-T r for r (n, columns, k)."""
            if not block_diag:
                return np.linalg.solve(self.EV.transpose(0, 2, 1), r)
            rX, rZ = r[:, cX], r[:, cZ]
            RziT = self.Rzi.transpose(0, 2, 1)
            lc = self.Si.transpose(0, 2, 1) @ (rX - self.RX.transpose(0, 2, 1) @ (RziT @ rZ))
            lam = np.empty_like(r)
            lam[:, cX] = lc
            lam[:, cZ] = RziT @ (rZ - self.CZ.transpose(0, 2, 1) @ lc)
            return lam

    return Inverse


class _Buffered:
    """A CasADi function evaluated on numpy arrays through its buffer (no conversion)."""

    def __init__(self, fn: ca.Function):
        self.fn = fn
        self._buf, self._trigger = fn.buffer()
        self._in = [np.zeros(fn.nnz_in(i)) for i in range(fn.n_in())]
        self._out = [np.zeros(fn.nnz_out(i)) for i in range(fn.n_out())]
        for i, a in enumerate(self._in):
            self._buf.set_arg(i, a.data)
        for i, a in enumerate(self._out):
            self._buf.set_res(i, a.data)

    def set(self, i: int, value) -> None:
        """Input ``i``'s nonzeros from ``value`` (column-major)."""
        self._in[i][:] = np.asarray(value, float).reshape(-1, order="F")

    def raw(self, *args) -> list:
        """Evaluate (inputs from ``args`` in order, the others as set); the output buffers.

        The buffers are overwritten by the next evaluation.
        """
        for i, a in enumerate(args):
            self.set(i, a)
        self._trigger()
        return self._out

    def __call__(self, *args) -> list:
        """The outputs' nonzeros (copies), from the inputs' values."""
        return [o.copy() for o in self.raw(*args)]

    def named(self, args: dict) -> tuple[dict, dict]:
        """Evaluate with the inputs named in ``args`` (the others as set).

        Returns the outputs' nonzeros (copies) by name, and the statistics.
        """
        for name, value in args.items():
            self.set(self.fn.index_in(name), value)
        out = self.raw()
        return {self.fn.name_out(i): o.copy() for i, o in enumerate(out)}, self.stats()

    def stats(self) -> dict:
        """The function's statistics of the last evaluation."""
        return self._buf.stats()


def _mv(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Batched matrix-vector products: A (k, m, n) times x (k, n)."""
    return (A @ x[..., None])[..., 0]
