"""Design studies: design spaces, study files, a resumable SQLite store, a process pool.

:class:`Design` samples the design variables (grid, list, Latin hypercube);
:func:`load_study` reads a study file and validates every point's scenario;
:func:`run_study_folder` runs the points without a row (a killed study resumes), in a
local process pool (:func:`run_study`) or on a Dask distributed cluster
(:func:`run_study_dask`), into ``study.sqlite``, and writes ``study.csv`` and the
figures (:mod:`studies.plots`, imported on demand). :class:`MonteCarlo` samples
uncertain parameters as factors on their nominal values; :func:`run_robustness` runs
tracking samples (:mod:`ocp.tracking`) through the same store and runners.
"""

from .design import DESIGN_KINDS, Design, apply_point, point_key
from .montecarlo import GROUPS, MonteCarlo
from .robustness import run_robustness
from .runner import run_point, run_study, run_study_dask
from .store import Store
from .study import Study, StudySpec, command_of, load_study, run_study_folder, study_tasks

__all__ = [
    "DESIGN_KINDS",
    "GROUPS",
    "Design",
    "MonteCarlo",
    "run_robustness",
    "Store",
    "Study",
    "StudySpec",
    "apply_point",
    "command_of",
    "load_study",
    "point_key",
    "run_point",
    "run_study",
    "run_study_dask",
    "run_study_folder",
    "study_tasks",
]
