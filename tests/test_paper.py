"""The paper's claims as measurable checks (issue 3).

A claim that the model as specified does not reproduce is kept as a documented known
difference (``xfail(strict=True)``): if the model ever starts to reproduce it, the
test fails and the documentation must change.
"""

import functools

import pytest

from atvsteer.scenarios import paper


@functools.cache
def data(name):
    return getattr(paper, name)()


def claim(name, text):
    found = [c for c in data(name)["claims"] if c.statement.startswith(text)]
    assert len(found) == 1, text
    return found[0]


def test_fig10_articulated_needs_no_force_difference():
    assert claim("fig10", "articulated: |F2 - F1|/G = 0").holds


def test_fig10_skid_steered_units_need_large_force_difference():
    c = claim("fig10", "single and coupled units need large")
    assert c.holds, c.measured


def test_fig10_articulated_slip_lower_than_single_and_coupled():
    for text in ("articulated slip power per unit weight lower than the single",
                 "articulated slip power per unit weight lower than the coupled"):
        c = claim("fig10", text)
        assert c.holds, c.measured


@pytest.mark.xfail(strict=True, reason="known difference, results/README.md: the model's "
                   "articulated slip is only 2-13 % below the towed coupled vehicle's")
def test_fig10_articulated_slip_considerably_lower_than_coupled():
    c = claim("fig10", "articulated slip considerably smaller")
    assert c.holds, c.measured


def test_fig06_yaw_rate_grows_with_delta():
    y5 = data("fig06")["yaw5"]
    assert y5[2] < y5[4] < y5[6]


def test_coupled_takes_longer_to_settle():
    d = data("fig07_08")
    assert d["t90_c"] > d["t90_a"]


def test_fig07_matched_radius_and_file_agree():
    d = data("fig07_08")
    r = d["articulated"]
    assert r["turn_radius_front"][-1] == pytest.approx(d["radius_m"], rel=1e-3)
    assert d["file_hold_deg"] == pytest.approx(d["matched_zeta_deg"], abs=0.01)


def test_fig07_fig08_articulated_forces_and_slip_smaller():
    for text in ("articulated: left and right", "articulated tractive forces",
                 "articulated track slip"):
        c = claim("fig07_08", text)
        assert c.holds, c.measured


def test_fig12_front_exceeds_rear_and_grows_faster_at_higher_rate():
    for c in data("fig12")["claims"]:
        assert c.holds, c.measured
    s = data("fig12")["slopes"]
    assert s["3.6"] > s["1.8"] > 0


def test_fig11_rear_runs_outside_the_front_path():
    c = claim("fig11", "the front unit pulls the rear one")
    assert c.holds, c.measured
    assert all(v < 0 for v in data("fig11")["offsets"].values())


@pytest.mark.slow
def test_reproduce_quick_writes_the_report_with_every_section(tmp_path):
    from atvsteer.scenarios.cli import main

    out = tmp_path / "results"
    assert main(["reproduce", "--quick", "--out", str(out)]) == 0
    text = (out / "README.md").read_text()
    for head in ("## Steering response (`atvsteer linearize`)",
                 "## Closed-loop tracking and robustness (`atvsteer track`)"):
        assert head in text
    for f in ("response/layouts.png", "response/articulated/pole_map.png",
              "response/coupled/response.csv", "tracking/offsets.png",
              "tracking/robustness.png", "tracking/robustness_summary.csv"):
        assert (out / f).exists(), f
    assert not (out / "tracking" / "robustness.sqlite").exists()
