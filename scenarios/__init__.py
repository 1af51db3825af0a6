"""Scenario files, their loader and the ``atvsteer`` command line."""

from .errors import ScenarioError
from .loader import Scenario, load_scenario, parse_scenario, require_steering
from .run import program_for, run_simulation

__all__ = [
    "Scenario",
    "ScenarioError",
    "load_scenario",
    "parse_scenario",
    "program_for",
    "require_steering",
    "run_simulation",
]
