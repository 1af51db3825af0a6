"""The typed summary of an optimal steering solve (what ``summary.json`` holds).

:class:`OcpSummary` is a dataclass of named fields; :class:`Attempt` one solver run of
the solve, :class:`Objective` the objective and its scaling. The summary reads like the
nested dict it writes (``summary["objective"]["value_resim"]``, a :class:`Mapping`), so
that tables and messages index it by the names of the file; :meth:`OcpSummary.as_dict`
is that file's content, key for key in the order below.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

__all__ = ["Attempt", "Objective", "OcpSummary"]


def _num(v):
    """A JSON value back as a float (null: NaN)."""
    return math.nan if v is None else v


@dataclasses.dataclass
class Attempt:
    """One solver run of a solve (a strategy of :mod:`ocp.strategies`).

    Attributes
    ----------
    start : str
        Where it started: ``baseline``, ``warm``, ``mesh continuation from N intervals``,
        ``coarse grid of N intervals (baseline)``, ``baseline, eps_v x 10``, ...
    status : str
        The solver's return status.
    converged : bool
    iterations : int
    solve_wall_s : float
        Wall time of the run, s.
    constraint_violation : float
        Largest bound or constraint violation at its last iterate (physical units).
    """

    start: str
    status: str
    converged: bool
    iterations: int
    solve_wall_s: float
    constraint_violation: float

    @classmethod
    def from_dict(cls, d: dict) -> Attempt:
        """From a log entry or a file's dict (extra keys are ignored)."""
        return cls(d["start"], d["status"], bool(d["converged"]), int(d["iterations"]),
                   _num(d["solve_wall_s"]), _num(d["constraint_violation"]))

    def as_dict(self) -> dict:
        """The entry as written (``status``, ``converged``, ... ``start`` last)."""
        return {"status": self.status, "converged": self.converged,
                "iterations": self.iterations, "solve_wall_s": self.solve_wall_s,
                "constraint_violation": self.constraint_violation, "start": self.start}


@dataclasses.dataclass
class Objective:
    """The objective of a solve, its values and its scaling.

    Attributes
    ----------
    name : str
        ``slip``, ``slip+0.5*time``, ...
    terms : dict
        Term -> weight.
    value_nlp, value_resim, value_baseline : float
        The scaled objective at the optimiser's solution, on its re-simulation and on
        the baseline run (dimensionless: each term over its value on the initial
        guess). ``value_nlp`` is the NLP's objective and includes the control-rate
        regularisation; the other two are the objective terms alone. NaN for a baseline
        that did not reach the end of the path.
    improvement_vs_baseline_percent : float
    term_scales : dict
        Term -> its value on the initial guess (the scale it is divided by).
    units : dict
        Term -> its unit, in words.
    """

    name: str
    terms: dict
    value_nlp: float
    value_resim: float
    value_baseline: float
    improvement_vs_baseline_percent: float
    term_scales: dict
    units: dict

    @classmethod
    def from_dict(cls, d: dict) -> Objective:
        """From a file's dict."""
        return cls(d["name"], dict(d["terms"]), _num(d["value_nlp"]), _num(d["value_resim"]),
                   _num(d["value_baseline"]), _num(d["improvement_vs_baseline_percent"]),
                   {k: _num(v) for k, v in d["term_scales"].items()}, dict(d["units"]))

    def as_dict(self) -> dict:
        """The fields as a dict, in order."""
        return dataclasses.asdict(self)


@dataclasses.dataclass
class OcpSummary(Mapping):
    """Status, objective, metrics, checks and costs of one solve (module docstring).

    Attributes
    ----------
    success : bool
        Converged and the re-simulation agrees (see :mod:`ocp.solver`).
    status : str
        ``ok`` or why not, in words.
    solver, solver_status : str
    iterations : int
        Of the attempt kept.
    constraint_violation : float
    solve_wall_time_s, build_wall_time_s, baseline_wall_time_s : float
        Solver time (all attempts), NLP build and baseline run, s.
    attempts : list of Attempt
    objective : Objective
    terms_nlp : dict
        Unscaled objective terms at the solution.
    optimal, baseline : dict
        Metrics of the re-simulated optimum and of the baseline run
        (:func:`ocp.solver.run_metrics`).
    slip_energy_J, peak_sprocket_force_N : float
        Of the re-simulated optimum.
    max_corridor_deviation_m, max_corridor_deviation_resim_m : float
        Largest |e_y| at the nodes and on the re-simulation.
    resim_error_m, resim_limit_m : float
        Largest distance of the re-simulated front CG from the nodes, and its limit.
    resim_steps_per_interval : int
    tolerance_m, path_length_m : float
    terminal : str
    final_e_y_m, final_e_psi_rad, final_time_s : float
    baseline_in_corridor, optimal_in_corridor : bool
    layout : str
    design : dict
        Co-design key -> optimal value.
    transcription : dict
        Sizes of the NLP.
    controls : list of str
    guess : str
        The start of the first attempt: ``baseline`` (the pure-pursuit run) or
        ``kinematic`` (no-slip steady turns along the path, when the baseline did not
        reach the end: :mod:`ocp.guess`).
    baseline_reached_end : bool
        Whether the baseline drove the whole path (if not, its objective is NaN).
    wall_time_s : float
        The whole call, s.
    stage_code : dict
        Whether IPOPT's derivatives ran through compiled code, and why.
    extra : dict
        Keys a writer added (scenario, path, ...), written after the others.
    """

    success: bool
    status: str
    solver: str
    solver_status: str
    iterations: int
    constraint_violation: float
    solve_wall_time_s: float
    build_wall_time_s: float
    baseline_wall_time_s: float
    attempts: list
    objective: Objective
    terms_nlp: dict
    optimal: dict
    baseline: dict
    slip_energy_J: float
    peak_sprocket_force_N: float
    max_corridor_deviation_m: float
    max_corridor_deviation_resim_m: float
    resim_error_m: float
    resim_limit_m: float
    resim_steps_per_interval: int
    tolerance_m: float
    path_length_m: float
    terminal: str
    final_e_y_m: float
    final_e_psi_rad: float
    baseline_in_corridor: bool
    optimal_in_corridor: bool
    final_time_s: float
    layout: str
    design: dict
    transcription: dict
    controls: list
    guess: str = "baseline"
    baseline_reached_end: bool = True
    wall_time_s: float = math.nan
    stage_code: dict = dataclasses.field(default_factory=dict)
    extra: dict = dataclasses.field(default_factory=dict)

    _NESTED = {"attempts", "objective"}

    def as_dict(self) -> dict:
        """The content of ``summary.json`` (nested plain values)."""
        out = {}
        for f in dataclasses.fields(self):
            if f.name == "extra":
                continue
            v = getattr(self, f.name)
            if f.name == "attempts":
                v = [a.as_dict() for a in v]
            elif f.name == "objective":
                v = v.as_dict()
            out[f.name] = v
        out.update(self.extra)
        return out

    @classmethod
    def from_dict(cls, d: dict) -> OcpSummary:
        """From the content of a ``summary.json`` (keys it does not know go to ``extra``)."""
        names = {f.name for f in dataclasses.fields(cls)} - {"extra"}
        kw = {k: d[k] for k in names if k in d}
        kw["attempts"] = [Attempt.from_dict(a) for a in d.get("attempts", [])]
        kw["objective"] = Objective.from_dict(d["objective"])
        for k in ("constraint_violation", "resim_error_m", "slip_energy_J", "final_time_s",
                  "peak_sprocket_force_N", "max_corridor_deviation_resim_m", "wall_time_s"):
            if k in kw:
                kw[k] = _num(kw[k])
        kw["extra"] = {k: v for k, v in d.items() if k not in names}
        return cls(**kw)

    # --- read as the file's dict ---------------------------------------------------------
    def __getitem__(self, key):
        if key in self.extra:
            return self.extra[key]
        if key == "extra" or key not in self.__dataclass_fields__:
            raise KeyError(key)
        v = getattr(self, key)
        if key in self._NESTED:
            return [a.as_dict() for a in v] if key == "attempts" else v.as_dict()
        return v

    def __iter__(self):
        return iter(self.as_dict())

    def __len__(self):
        return len(self.as_dict())
