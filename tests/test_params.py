"""Parameter dataclasses: presets, assumed values, validation."""

import pytest

from atvsteer.dynamics import ASSUMED, PRESETS, UnitParams, vehicle_from_preset


def test_presets_match_tables():
    full = vehicle_from_preset("full_size", "articulated")
    assert (full.front.contact_length, full.front.tread, full.front.mass) == (3.12, 1.68, 5450.0)
    assert full.joint.front_to_joint == 3.12
    scale = vehicle_from_preset("scale_model", "articulated")
    assert (scale.front.mass, scale.joint.joint_to_rear) == (55.5, 0.54)
    assert set(PRESETS) == {"full_size", "scale_model"}
    assert "terrain.mu0" in ASSUMED and "joint.height" in ASSUMED


def test_default_drives_per_layout():
    assert vehicle_from_preset("full_size", "coupled").rear.drive == "free"
    assert vehicle_from_preset("full_size", "coupled").front.drive == "tracks"
    assert vehicle_from_preset("full_size", "articulated").rear.drive == "differential"
    assert vehicle_from_preset("full_size", "single").rear is None


def test_yaw_inertia_rule():
    u = vehicle_from_preset("full_size", "single").front
    assert u.iz == pytest.approx(5450 * (3.12**2 + 1.68**2) / 12)


@pytest.mark.parametrize("key,value,match", [
    ("mass", 0.0, "mass"), ("road_wheels", 1, "road_wheels"), ("tread", -1.0, "tread"),
    ("bias", 1.5, "bias"), ("cg_height", float("nan"), "cg_height"),
])
def test_unit_validation(key, value, match):
    kw = dict(contact_length=1.0, tread=1.0, mass=1.0, cg_height=0.5)
    kw[key] = value
    with pytest.raises(ValueError, match=match):
        UnitParams(**kw)


def test_split_needs_differentials():
    with pytest.raises(ValueError, match="split"):
        vehicle_from_preset("full_size", "coupled", vehicle={"inter_unit": "split"})
