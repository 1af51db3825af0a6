"""How a problem is solved: one options object, built once and passed whole.

:class:`SolveOptions` holds every setting of :func:`ocp.solver.solve` that is not the
problem or its transcription: the NLP solver, its caps, the compiled derivatives, the
baseline controller (the initial guess), the fallbacks (mesh continuation, homotopy)
and the re-simulation check. A scenario's ``[ocp]`` table makes one
(:func:`atvsteer.scenarios.ocp_run.problem_from_scenario`); ``compare``, ``track``,
studies and ``reproduce`` pass it on unchanged, so every key means the same in every
command. Each default is written here once.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from .baseline import PurePursuit

__all__ = ["SolveOptions", "SOLVERS", "MAX_ITER", "MAX_WALL_TIME"]

#: The NLP solvers.
SOLVERS = ("ipopt", "fatrop")
#: Iteration cap of each solver attempt (the shipped cases need 10-50).
MAX_ITER = 500
#: Wall-time cap of each solver attempt, s; no further attempt (mesh continuation,
#: homotopy) starts once the solve has used it.
MAX_WALL_TIME = 600.0


@dataclasses.dataclass(frozen=True)
class SolveOptions:
    """Settings of a solve (see the module docstring).

    Attributes
    ----------
    solver : {"ipopt", "fatrop"}
        NLP solver.
    max_iter : int
        Iteration cap of each solver attempt.
    max_wall_time : float
        Wall-time cap of each attempt, s (IPOPT's ``max_wall_time``; FATROP has its
        iteration cap only); no further attempt starts once the solve has used it. The
        coarse grid of a mesh continuation gets what is left.
    compile : bool
        Evaluate IPOPT's derivatives through compiled stage code (:mod:`ocp.compiled`).
    controller : PurePursuit
        The baseline controller (initial guess and reference).
    baseline : bool
        Run the baseline controller over the path (its run is the initial guess and the
        reference of the comparison metrics). False: start from the kinematic guess
        (:func:`ocp.guess.kinematic_run`, no closed-loop simulation) and report no
        baseline. Measured on the README's lane change (N = 100): the baseline costs
        0.22 s and saves 14 of 27 iterations (0.5 s), and the kinematic start ends in a
        local optimum 0.17 % worse, so the default stays on, in studies too.
    mesh : bool
        Fallback: the same problem on half the intervals, its optimum as the start.
    homotopy : bool
        Fallback: eps_v 10 times larger, then continue from there.
    resimulate : bool
        Re-simulate the optimal controls (the honesty check; needed for success).
    nlp_options : dict
        Extra ``nlpsol`` options (e.g. ``{"ipopt.tol": 1e-6}``).
    """

    solver: str = "ipopt"
    max_iter: int = MAX_ITER
    max_wall_time: float = MAX_WALL_TIME
    compile: bool = True
    controller: PurePursuit = PurePursuit()
    baseline: bool = True
    mesh: bool = True
    homotopy: bool = True
    resimulate: bool = True
    nlp_options: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        if self.solver not in SOLVERS:
            raise ValueError(f"solver = {self.solver!r}: allowed are {', '.join(SOLVERS)}")
        if not (isinstance(self.max_iter, int) and self.max_iter >= 1):
            raise ValueError(f"max_iter = {self.max_iter!r}: must be an integer >= 1")
        if not (self.max_wall_time > 0 and math.isfinite(self.max_wall_time)):
            raise ValueError(f"max_wall_time = {self.max_wall_time!r}: must be finite and > 0")

    def replace(self, **changes: Any) -> SolveOptions:
        """A copy with ``changes`` (unknown names raise TypeError)."""
        return dataclasses.replace(self, **changes)

    def solver_options(self, wall_time: float | None = None) -> dict:
        """The ``nlpsol`` options of the caps (and ``nlp_options``) for one attempt.

        ``wall_time``: IPOPT's cap, s (default :attr:`max_wall_time`). The options are
        the same for every attempt of a solve, so that one ``nlpsol`` serves them all.
        """
        opts = dict(self.nlp_options)
        key = "ipopt" if self.solver == "ipopt" else "fatrop"
        opts.setdefault(f"{key}.max_iter", int(self.max_iter))
        if self.solver == "ipopt":
            opts.setdefault("ipopt.max_wall_time",
                            float(self.max_wall_time if wall_time is None else wall_time))
        return opts
