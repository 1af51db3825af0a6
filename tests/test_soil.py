"""Every command on soil, and the soft-ground section of reproduce (scenarios/soil.py)."""

import json

import pytest
from texts import SIM, ocp_lane_change

from atvsteer.dynamics.params import SOIL_PRESETS
from atvsteer.scenarios import soil
from atvsteer.scenarios.cli import main

SOILS = sorted(SOIL_PRESETS)


def _write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _on(text: str, preset: str) -> str:
    return text + f'\n[terrain]\npreset = "{preset}"\n'


STEADY = """
layout = "single"
preset = "full_size"
speed = 2.0
[sweep]
eps = [1.1, 1.3]
"""

LINEARIZE = """
layout = "articulated"
preset = "full_size"
speed = 2.0
[linearize]
speeds = [2.0]
steer = [0.0, 10.0]
"""


@pytest.mark.parametrize("preset", SOILS)
def test_simulate_steady_linearize_on_each_soil(tmp_path, preset):
    out = tmp_path / "sim"
    assert main(["simulate", str(_write(tmp_path, _on(SIM, preset))), "--out", str(out)]) == 0
    summ = json.loads((out / "summary.json").read_text())
    assert summ["success"] and "immobile" not in summ
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    for col in ("sinkage_front_left", "sinkage_rear_right", "compaction_front_left",
                "thrust_front", "drawbar_rear", "sprocket_power"):
        assert col in header, col
    out = tmp_path / "steady"
    assert main(["steady", str(_write(tmp_path, _on(STEADY, preset))), "--out", str(out)]) == 0
    rows = json.loads((out / "steady.json").read_text())["rows"]
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert all(r["sinkage_max_m"] > 0 for r in rows)
    out = tmp_path / "lin"
    assert main(["linearize", str(_write(tmp_path, _on(LINEARIZE, preset))),
                 "--out", str(out)]) == 0
    assert (out / "response.csv").exists()


def test_optimize_on_snow_with_the_soil_objectives(tmp_path):
    text = _on(ocp_lane_change(30), "snow").replace(
        'objective = "slip"', 'objective = {slip = 1.0, energy = 0.5, sinkage = 0.5}')
    out = tmp_path / "o"
    assert main(["optimize", str(_write(tmp_path, text)), "--out", str(out)]) == 0
    summ = json.loads((out / "summary.json").read_text())
    assert summ["success"]
    opt = summ["optimal"]
    assert 0.15 < opt["peak_sinkage_m"] < 0.3  # snow, full size: about 0.2 m
    assert opt["energy"] > 0 and opt["sinkage"] > 0


def test_sinkage_objective_needs_soil(tmp_path, capsys):
    text = ocp_lane_change(30).replace('objective = "slip"', 'objective = "sinkage"')
    assert main(["optimize", str(_write(tmp_path, text)), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "needs terrain.model = 'soil'" in err[0]


def test_friction_keys_are_refused_on_soil(tmp_path, capsys):
    text = _on(SIM, "snow") + "mu0 = 0.5\n"
    assert main(["simulate", str(_write(tmp_path, text)), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "terrain.mu0: not used by terrain.model = 'soil'" in err[0]


@pytest.mark.slow
@pytest.mark.parametrize("preset", SOILS)
def test_compare_track_study_on_each_soil(tmp_path, preset):
    text = _on(ocp_lane_change(30), preset).replace('layout = "articulated"\n', "")
    text += '[compare]\nlayouts = ["articulated", "single"]\n'
    out = tmp_path / "cmp"
    assert main(["compare", str(_write(tmp_path, text, "c.toml")), "--out", str(out)]) == 0
    head = (out / "compare.csv").read_text().splitlines()[0]
    assert "peak_sinkage_m" in head and "energy_per_weight_m" in head
    track = _on(ocp_lane_change(30), preset) + (
        '[track]\nmargin = 0.05\n[track.truth]\n"terrain.friction_angle" = 20.0\n'
        '[robustness]\nsamples = 2\nseed = 1\n[robustness.vary]\n'
        '"terrain.cohesion" = { uniform = [0.8, 1.2] }\n')
    assert main(["track", str(_write(tmp_path, track, "t.toml")),
                 "--out", str(tmp_path / "trk")]) == 0
    _write(tmp_path, _on(ocp_lane_change(30), preset), "base.toml")
    study = ('base = "base.toml"\ncommand = "optimize"\n[design]\nkind = "grid"\n'
             '[design.variables]\n"front.bias" = [-0.02, 0.02]\n')
    assert main(["study", str(_write(tmp_path, study, "st.toml")),
                 "--out", str(tmp_path / "st"), "--workers", "1"]) == 0


def test_validation_against_the_published_predictions():
    """Janosi-Hanamoto's thrust and Steeds' turning moment, as results/soil/ reports them.

    The model's midpoint rule over n road wheels converges to Janosi and Hanamoto's
    integral; its turning moment is Steeds' times the point-load factor of the wheels,
    less a little for the front shoes, whose lateral shear is not fully developed.
    """
    v = soil.validation(soils=("snow",), wheels=(5, 20, 40))
    by_n = {}
    for r in v["traction"]:
        by_n.setdefault(r["road_wheels"], []).append(abs(r["ratio"] - 1))
    assert max(by_n[5]) < 0.03
    assert max(by_n[40]) < max(by_n[20]) < 0.007 < max(by_n[5])
    for r in v["turning"]:
        assert 0.98 * r["discrete_wheels_factor"] < r["ratio"] <= r["discrete_wheels_factor"]
    assert v["turning"][0]["ratio"] == pytest.approx(1.2, rel=1e-3)  # n = 5


def _mob(R, edge=None):
    from atvsteer.dynamics.steady import SteadyReach

    return soil.Mobility(SteadyReach(R, 1.2, 0.0, "ok", "speed ratio up to 3"),
                         0 if edge is None else 3, edge)


def test_impassable_claim_holds_only_where_the_single_bogs_and_the_articulated_not():
    mob = {(preset, s, lay): _mob(R) for preset in soil.STEADY_SWEEPS for s in soil.SOILS
           for lay, R in (("articulated", 3.0), ("single", 5.0), ("coupled", 5.0))}
    assert not soil.soil_claims(mob, {})[-1].holds
    mob[("scale_model", "snow", "single")] = _mob(5.0, (1.6, 7.5))
    claim = soil.soil_claims(mob, {})[-1]
    assert claim.holds and "scale_model on snow" in claim.measured
    # what the results show: the tightest turn, then wider turns, then bogging down
    assert "R = 5 m at eps 1.2; steered tighter, its turn widens to R = 7.5 m at 1.6" \
        in claim.measured
    mob[("scale_model", "snow", "articulated")] = _mob(3.0, (50.0, 4.0))
    assert not soil.soil_claims(mob, {})[-1].holds
    mob[("scale_model", "snow", "articulated")] = _mob(6.0)  # no tighter than the single
    assert not soil.soil_claims(mob, {})[-1].holds


def test_differential_claim_compares_the_slip_optima_of_both_studies():
    def rows(best):
        return [{"status": "ok", "point": {"drivetrain.torque_split": s},
                 "metrics": {"slip_energy_J": abs(s - best) + 1.0}} for s in (0.4, 0.5, 0.6)]

    same = {soil.HARD_STUDY: (None, rows(0.5)), soil.SOIL_STUDY: (None, rows(0.5))}
    assert soil.soil_claims({}, {}, same)[-1].holds
    moved = {soil.HARD_STUDY: (None, rows(0.5)), soil.SOIL_STUDY: (None, rows(0.6))}
    claim = soil.soil_claims({}, {}, moved)[-1]
    assert not claim.holds and "0.6" in claim.measured
