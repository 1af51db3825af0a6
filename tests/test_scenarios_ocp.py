"""The optimal-steering acceptance scenarios (slow: six full solves, about a minute)."""

import json

import pytest

from atvsteer.scenarios import load_scenario
from atvsteer.scenarios.cli import main
from atvsteer.scenarios.paper import CASES

NAMES = [f"ocp_{case}_{obj}" for case in ("lane_change", "turn90", "uturn")
         for obj in ("slip", "torque")]


@pytest.mark.parametrize("name", NAMES)
def test_scenario_files_validate(name):
    s = load_scenario(CASES / f"{name}.toml")
    assert s.doc.path is not None and s.doc.ocp is not None


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_acceptance_scenario(name, tmp_path):
    out = tmp_path / name
    assert main(["optimize", str(CASES / f"{name}.toml"), "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["success"]
    assert s["objective"]["value_resim"] < s["objective"]["value_baseline"]
    assert s["resim_error_m"] < 0.05 * s["tolerance_m"]
    assert s["baseline"]["max_corridor_deviation_m"] <= s["tolerance_m"]
