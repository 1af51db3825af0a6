"""Design studies: design spaces, a resumable SQLite store, a process pool, Dask.

:class:`Design` samples the design variables (grid, list, Latin hypercube);
:func:`run_study` runs the tasks without a row in a :class:`Store` (a killed study
resumes) through a point runner it is given, in a local process pool, or on a Dask
distributed cluster (:func:`run_study_dask`); figures are in :mod:`studies.plots`
(imported on demand). :class:`MonteCarlo` samples uncertain parameters as factors on
their nominal values; :func:`run_robustness` runs tracking samples through the same
store and runners. :func:`solve_decomposed` optimises a mission's design outside and
each task's steering inside, its task solves on the same pools. This room knows no
scenario file: the study files, the tasks made from them and the point runner are
:mod:`atvsteer.scenarios.study_run` and :mod:`atvsteer.scenarios.points`.
"""

from .design import DESIGN_KINDS, Design, apply_point, point_key
from .errors import StudyError
from .mission import solve_decomposed
from .montecarlo import GROUPS, MonteCarlo
from .robustness import run_robustness
from .runner import pool_graph, pool_map, run_study, run_study_dask
from .store import Store

__all__ = [
    "DESIGN_KINDS",
    "GROUPS",
    "Design",
    "MonteCarlo",
    "run_robustness",
    "Store",
    "StudyError",
    "apply_point",
    "point_key",
    "pool_graph",
    "pool_map",
    "solve_decomposed",
    "run_study",
    "run_study_dask",
]
