"""Scenario files, their loader, the ``atvsteer`` command line and the report.

Study files and their point runner (:mod:`.study_run`, :mod:`.points`) load on first
use of their names (PEP 562), so that the command line starts quickly.
"""

from __future__ import annotations

import importlib

from .errors import ScenarioError
from .loader import Scenario, load_scenario, parse_scenario, require_steering
from .run import program_for, run_simulation

_LAZY = {"Study": "study_run", "StudySpec": "study_run", "command_of": "study_run",
         "load_study": "study_run", "run_study_folder": "study_run",
         "study_tasks": "study_run", "run_point": "points"}

__all__ = [
    "Scenario",
    "ScenarioError",
    "load_scenario",
    "parse_scenario",
    "program_for",
    "require_steering",
    "run_simulation",
    *_LAZY,
]


def __getattr__(name: str):
    """Load a study name from its module on first use."""
    if name in _LAZY:
        value = getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
