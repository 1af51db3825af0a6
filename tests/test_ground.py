"""Ground geometry (dynamics/ground.py) and the scenario's [ground] table."""

import dataclasses
import math
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

from atvsteer.dynamics.ground import (
    Feature,
    GroundParams,
    HeightGrid,
    ground_gradient,
    read_height_grid,
)
from atvsteer.scenarios.errors import ScenarioError
from atvsteer.scenarios.loader import parse_scenario

FEATURES = [
    Feature(kind="plane", angle=12.0, direction=20.0),
    Feature(kind="ramp", angle=15.0, direction=-30.0, start=4.0, transition=1.5),
    Feature(kind="ditch", depth=0.3, width=0.8, position=2.0, direction=75.0),
    Feature(kind="hummock", height=-0.5, radius=2.0, x=1.0, y=-1.0),
]


def _grid_file(tmp_path, xs, ys, h, name="map.csv"):
    rows = ["y:x," + ",".join(f"{x:g}" for x in xs)]
    rows += [f"{y:g}," + ",".join(f"{v:.17g}" for v in row) for y, row in zip(ys, h,
                                                                             strict=True)]
    path = tmp_path / name
    path.write_text("\n".join(rows) + "\n")
    return path


@pytest.mark.parametrize("feature", FEATURES, ids=lambda f: f.kind)
def test_gradient_is_the_heights_derivative(feature, rng):
    g = GroundParams(features=(feature,))
    X, Y = rng.uniform(-5, 8, 20), rng.uniform(-5, 8, 20)
    gx, gy = g.gradient(X, Y)
    d = 1e-6
    fx = (g.height(X + d, Y) - g.height(X - d, Y)) / (2 * d)
    fy = (g.height(X, Y + d) - g.height(X, Y - d)) / (2 * d)
    np.testing.assert_allclose(gx, fx, atol=1e-8)
    np.testing.assert_allclose(gy, fy, atol=1e-8)
    assert np.all(np.hypot(gx, gy) <= feature.max_slope + 1e-12)


def test_ramp_goes_from_level_to_its_angle():
    f = Feature(kind="ramp", angle=20.0, direction=0.0, start=10.0, transition=1.0)
    g = GroundParams(features=(f,))
    gx, gy = g.gradient(np.array([-40.0, 10.0, 60.0, 1000.0]), np.zeros(4))
    np.testing.assert_allclose(gx, [0.0, 0.5 * math.sin(math.radians(20)),
                                    math.sin(math.radians(20)), math.sin(math.radians(20))],
                               atol=1e-15)
    np.testing.assert_allclose(gy, 0.0, atol=1e-15)
    assert np.isfinite(g.height(np.array([1e6]), np.array([0.0]))).all()  # no overflow


def test_plane_gradient_is_the_sines():
    g = GroundParams(grade=10.0, cross_slope=-20.0)
    gx, gy = ground_gradient(g, ca.DM(3.0), ca.DM(4.0))
    assert float(gx) == pytest.approx(math.sin(math.radians(10.0)), rel=1e-15)
    assert float(gy) == pytest.approx(math.sin(math.radians(-20.0)), rel=1e-15)
    assert g.kind == "plane" and GroundParams().is_level


def test_grid_spline_through_its_nodes(tmp_path):
    xs, ys = np.linspace(-10, 10, 11), np.linspace(-5, 5, 6)
    h = 0.3 * np.sin(0.3 * xs)[None, :] * np.cos(0.4 * ys)[:, None]
    g = GroundParams(grid=read_height_grid(_grid_file(tmp_path, xs, ys, h)))
    Xg, Yg = np.meshgrid(xs, ys)
    np.testing.assert_allclose(g.height(Xg, Yg), h, atol=1e-12)
    assert g.kind == "map"
    assert g.contains(0.0, 0.0) and not g.contains(10.5, 0.0)
    # a smooth map: the gradient between nodes near the analytic one
    gx, _ = g.gradient(np.array([0.5]), np.array([0.0]))
    assert gx[0] == pytest.approx(0.3 * 0.3 * math.cos(0.3 * 0.5), rel=0.05)


@pytest.mark.parametrize("text, says", [
    ("y:x,0,1,2,3\n0,0,0,0,0\n1,0,0,0\n", "ragged map: row 3"),
    ("y:x,0,1,2,3\n0,0,0,nan,0\n1,0,0,0,0\n2,0,0,0,0\n3,0,0,0,0\n", "not a finite number"),
    ("y:x,0,1,1,3,4,5\n" + "".join(f"{k},0,0,0,0,0,0\n" for k in range(6)),
     "spacing must be > 0"),
    ("y:x,0,1,2,3,4\n" + "".join(f"{k},0,0,0,0,0\n" for k in range(6)), "5 x values; a "
     "height map needs at least 6"),
    ("y:x,0,1,2,3\n0,0,a,0,0\n", "is not a number"),
])
def test_bad_grid_files(tmp_path, text, says):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=says):
        read_height_grid(path)


def test_missing_grid_file(tmp_path):
    with pytest.raises(ValueError, match="cannot read the height map"):
        read_height_grid(tmp_path / "nothere.csv")


@pytest.mark.parametrize("kw, says", [
    (dict(grade=90.0), "grade = 90.0 must lie in"),
    (dict(cross_slope=-95.0), "cross_slope"),
    (dict(grade=50.0, cross_slope=50.0), "90 deg or steeper"),
    (dict(grade=5.0, features=(FEATURES[0],)), "grade: a plane's key"),
    (dict(features=(Feature(kind="ditch", depth=1.0, width=0.5, position=0.0,
                            direction=0.0),)), "may reach 90 deg"),
])
def test_bad_grounds(kw, says):
    with pytest.raises(ValueError, match=says):
        GroundParams(**kw)


@pytest.mark.parametrize("kw, says", [
    (dict(kind="plane", angle=10.0), "direction: missing required key"),
    (dict(kind="plane", angle=10.0, direction=0.0, radius=1.0), "radius: not read by"),
    (dict(kind="ramp", angle=90.0, direction=0.0, start=0.0), "angle = 90.0"),
    (dict(kind="hummock", height=0.0, radius=1.0, x=0.0, y=0.0), "height = 0"),
    (dict(kind="ditch", depth=0.1, width=-1.0, position=0.0, direction=0.0), "width"),
])
def test_bad_features(kw, says):
    with pytest.raises(ValueError, match=says):
        Feature(**kw)


BASE = {"layout": "articulated", "preset": "full_size", "speed": 2.0, "duration": 2.0,
        "steering": {"rate": 2.0}}


@pytest.mark.parametrize("ground, says", [
    ({"grade": 90.0}, "ground.grade: Input should be less than 90"),
    ({"grade": 50.0, "cross_slope": 50.0}, "ground: grade = 50.0 and cross_slope = 50.0"),
    ({"slope": 5.0}, "ground.slope: unknown key"),
    ({"grade": 5.0, "features": [{"kind": "plane", "angle": 3.0, "direction": 0.0}]},
     "ground.grade: a plane's key on a ground with a height map"),
    ({"features": [{"kind": "volcano"}]}, "ground.features[0].kind = 'volcano': allowed"),
    ({"features": [{"kind": "hummock", "height": 1.0, "radius": 2.0, "x": 0.0}]},
     "y: missing required key"),
    ({"map": "nothere.csv"}, "ground.map: "),
    ({"map": 3}, "ground.map: Input should be a valid string"),
])
def test_scenario_ground_errors(ground, says):
    with pytest.raises(ScenarioError) as err:
        parse_scenario({**BASE, "ground": ground})
    assert says in str(err.value)
    assert "\n" not in str(err.value)


def test_scenario_ground_reads_its_map_beside_the_file(tmp_path):
    xs, ys = np.linspace(-20, 40, 7), np.linspace(-20, 20, 6)
    _grid_file(tmp_path, xs, ys, np.zeros((6, 7)) + 0.1 * xs[None, :] / 10)
    s = parse_scenario({**BASE, "ground": {"map": "map.csv"}}, str(tmp_path / "s.toml"))
    assert s.vehicle.ground.kind == "map"
    assert s.resolved()["ground"]["map_digest"] == s.vehicle.ground.grid.digest()
    level = parse_scenario(dict(BASE))
    assert "ground" not in level.resolved()  # level ground: the scenario as it was written


def test_cli_refuses_a_bad_ground_and_writes_nothing(tmp_path):
    scen = tmp_path / "s.toml"
    scen.write_text('layout = "single"\npreset = "full_size"\nspeed = 2.0\nduration = 2.0\n'
                    '[steering]\nratio = 1.2\n[ground]\ncross_slope = 91.0\n')
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "atvsteer.scenarios.cli", "simulate", str(scen),
                        "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "ground.cross_slope: " in r.stderr
    assert "Traceback" not in r.stderr
    assert not out.exists()


def test_height_grid_is_hashable_data():
    c = (0.0, 1.0, 2.0, 3.0, 4.0, 5.0)
    g = HeightGrid(x=c, y=c, heights=tuple(tuple(0.0 for _ in c) for _ in c))
    assert dataclasses.replace(g).digest() == g.digest()
    assert GroundParams(grid=g).key == GroundParams(grid=g).key


def test_a_swept_slope_keeps_one_model_through_zero():
    """vehicle_with sets a slope as a plane's, zero included: one model structure."""
    from atvsteer.dynamics.model import structure
    from atvsteer.dynamics.params import vehicle_from_preset, vehicle_with

    v = vehicle_from_preset("full_size", "articulated")
    a, b = (vehicle_with(v, {"ground.cross_slope": x}) for x in (0.0, 10.0))
    assert a.ground.kind == b.ground.kind == "plane"
    assert structure(a) == structure(b) != structure(v)
