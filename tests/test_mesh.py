"""The mesh continuation fallback (ocp.mesh) and the order of the attempts (ocp.strategies)."""

from atvsteer.ocp import lane_change
from atvsteer.ocp.problem import Problem
from atvsteer.ocp.solver import SolveOptions, solve
from atvsteer.ocp.strategies import Attempts
from atvsteer.ocp.transcription import MultipleShooting


def _one_iteration_when(monkeypatch, fail):
    """Patch Attempts.run: the calls for which ``fail(call_number, T)`` holds stop after
    one IPOPT iteration. Returns the list of the grids (N) of every call."""
    real = Attempts.run
    calls = []

    def run(self, *args, **kw):
        calls.append(self.T.N)
        if fail(len(calls), self.T):
            saved = self.options
            self.options = saved.replace(nlp_options={"ipopt.max_iter": 1})
            try:
                return real(self, *args, **kw)
            finally:
                self.options = saved
        return real(self, *args, **kw)

    monkeypatch.setattr(Attempts, "run", run)
    return calls


def test_mesh_continuation_rescues_a_failed_cold_solve(full, monkeypatch):
    """A cold solve that fails falls back on half the intervals and starts from there.

    The cold attempt is made to fail (one iteration); the coarse grid's optimum, re-
    simulated, starts the fine grid, which must reach the cold solve's own optimum.
    """
    pr = Problem(full, lane_change(3.5, 30.0), 2.0)
    ref = solve(pr, MultipleShooting(40))
    assert ref.success and len(ref.summary["attempts"]) == 1
    calls = _one_iteration_when(monkeypatch, lambda k, T: k == 1)
    res = solve(pr, MultipleShooting(40))
    starts = [a["start"] for a in res.summary["attempts"]]
    assert starts == ["baseline", "coarse grid of 20 intervals (baseline)",
                      "mesh continuation from 20 intervals"], starts
    assert calls == [40, 20, 40]
    assert res.success
    a, b = res.summary["objective"]["value_nlp"], ref.summary["objective"]["value_nlp"]
    assert abs(a - b) <= 1e-6 * abs(b)


def test_no_mesh_continuation_below_the_coarsest_grid(full, monkeypatch):
    _one_iteration_when(monkeypatch, lambda k, T: True)
    pr = Problem(full, lane_change(3.5, 30.0), 2.0)
    res = solve(pr, MultipleShooting(30),
                options=SolveOptions(homotopy=False))  # 15 < MESH_MIN_INTERVALS
    assert not res.success
    assert [a["start"] for a in res.summary["attempts"]] == ["baseline"]


def test_the_wall_time_cap_stops_the_fallbacks(full, monkeypatch):
    """A first attempt that used the whole cap leaves no time for a mesh or homotopy."""
    _one_iteration_when(monkeypatch, lambda k, T: True)
    pr = Problem(full, lane_change(3.5, 30.0), 2.0)
    res = solve(pr, MultipleShooting(40), options=SolveOptions(max_wall_time=1e-6))
    assert not res.success
    assert [a["start"] for a in res.summary["attempts"]] == ["baseline"]
