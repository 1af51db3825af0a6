"""The vehicle's structure (dynamics.structure): the registered chains and their checks."""

import pytest

from atvsteer.dynamics import vehicle_from_preset
from atvsteer.dynamics.linear import STEERING_INPUT
from atvsteer.dynamics.params import DEFAULT_DRIVE, LAYOUTS, UNITS
from atvsteer.dynamics.steering import ARTICULATION, SKID, STEERING
from atvsteer.dynamics.structure import STRUCTURES, JointSpec, Structure, structure_of


def test_the_registered_structures_are_todays_layouts():
    """What the tables keyed by layout said before they were read from the structures."""
    assert LAYOUTS == ("articulated", "coupled", "single")
    assert UNITS == {"articulated": ("front", "rear"), "coupled": ("front", "rear"),
                     "single": ("front",)}
    assert DEFAULT_DRIVE == {"articulated": {"front": "differential", "rear": "differential"},
                             "coupled": {"front": "tracks", "rear": "free"},
                             "single": {"front": "tracks"}}
    assert STEERING == {"articulated": ARTICULATION, "coupled": SKID, "single": SKID}
    assert STEERING_INPUT == {"articulated": "steer_rate", "coupled": "dv", "single": "dv"}


@pytest.mark.parametrize("layout, servo, free, jointed", [
    ("articulated", True, False, True), ("coupled", False, True, True),
    ("single", False, False, False)])
def test_a_structure_says_what_it_is_made_of(layout, servo, free, jointed):
    s = structure_of(layout)
    assert (s.servo, s.free, s.jointed) == (servo, free, jointed)
    v = vehicle_from_preset("full_size", layout)
    assert v.structure is s and v.units == s.units
    assert {u: v.unit(u).drive for u in v.units} == s.default_drive


def test_a_new_structure_is_data():
    """A chain of three units declared here, checked as the registered ones are."""
    s = Structure("train", ("front", "middle", "rear"),
                  (JointSpec("servo", "front", "middle"), JointSpec("free", "middle", "rear")),
                  ("differential", "tracks", "free"))
    assert s.servo and s.free and s.jointed
    assert s.default_drive["middle"] == "tracks"
    assert "train" not in STRUCTURES


@pytest.mark.parametrize("build, needle", [
    (lambda: JointSpec("hinge", "front", "rear"), "joint kind = 'hinge': allowed are servo, free"),
    (lambda: Structure("x", ("front",), (JointSpec("servo", "front", "rear"),), ("tracks",)),
     "1 units need 0 joints, not 1"),
    (lambda: Structure("x", ("front", "rear"), (JointSpec("servo", "rear", "front"),),
                       ("tracks", "free")), "joint 0 joins 'rear' and 'front', not the "
                                            "neighbours ('front', 'rear')"),
    (lambda: Structure("x", ("front", "front"), (JointSpec("free", "front", "front"),),
                       ("tracks", "free")), "a unit named twice"),
    (lambda: Structure("x", ("front",), (), ("wheels",)),
     "drive = 'wheels': allowed are differential, tracks, free"),
    (lambda: Structure("x", (), (), ()), "no unit"),
    (lambda: structure_of("tandem"), "layout = 'tandem': allowed are articulated, coupled, "
                                     "single"),
])
def test_a_bad_structure_is_refused_in_one_line(build, needle):
    with pytest.raises(ValueError) as err:
        build()
    assert needle in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("layout, refused", [("coupled", True), ("articulated", False)])
def test_a_servo_key_on_a_free_joint_is_refused(layout, refused):
    """``joint.servo_time_constant`` acts on a servo joint only: a tow pin has none."""
    from atvsteer.scenarios.errors import ScenarioError
    from atvsteer.scenarios.loader import parse_scenario

    data = {"layout": layout, "preset": "full_size", "speed": 2.0,
            "joint": {"servo_time_constant": 0.1}}
    if refused:
        with pytest.raises(ScenarioError) as err:
            parse_scenario(data)
        assert str(err.value).startswith("joint.servo_time_constant: ")
        assert "free tow pin" in str(err.value) and "\n" not in str(err.value)
    else:
        assert parse_scenario(data).vehicle.hinge.servo_time_constant == 0.1
