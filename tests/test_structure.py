"""The vehicle's structure (dynamics.structure): the registered chains and their checks."""

import pytest

from atvsteer.dynamics import vehicle_from_preset
from atvsteer.dynamics.linear import STEERING_INPUT
from atvsteer.dynamics.params import DEFAULT_DRIVE, LAYOUTS, UNITS
from atvsteer.dynamics.steering import ARTICULATION, SKID, STEERING
from atvsteer.dynamics.structure import STRUCTURES, JointSpec, Structure, structure_of


def test_the_registered_structures_are_todays_layouts():
    """What the tables keyed by layout said before they were read from the structures.

    (And the three-unit train of issue 34 after them.)
    """
    assert LAYOUTS == ("articulated", "coupled", "single", "train")
    assert UNITS == {"articulated": ("front", "rear"), "coupled": ("front", "rear"),
                     "single": ("front",), "train": ("front", "middle", "rear")}
    assert DEFAULT_DRIVE == {"articulated": {"front": "differential", "rear": "differential"},
                             "coupled": {"front": "tracks", "rear": "free"},
                             "single": {"front": "tracks"},
                             "train": dict.fromkeys(("front", "middle", "rear"),
                                                    "differential")}
    assert STEERING == {"articulated": ARTICULATION, "coupled": SKID, "single": SKID,
                        "train": ARTICULATION}
    assert STEERING_INPUT == {"articulated": "steer_rate", "coupled": "dv", "single": "dv",
                              "train": "steer_all"}
    from atvsteer.ocp.compare import VARIANTS  # the comparison's rows, in their order

    assert list(VARIANTS.items()) == [
        ("articulated", ("articulated", None)), ("single", ("single", None)),
        ("coupled_free", ("coupled", "free")),
        ("coupled_differential", ("coupled", "differential")),
        ("coupled_tracks", ("coupled", "tracks"))]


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
    s = Structure("hauler", ("front", "middle", "rear"),
                  (JointSpec("servo", "front", "middle"),
                   JointSpec("free", "middle", "rear", "hitch", "psi")),
                  ("differential", "tracks", "free"))
    assert s.servo and s.free and s.jointed
    assert s.default_drive["middle"] == "tracks"
    assert s.states[6:] == ("zeta", "zeta_rate", "psi", "psi_rate")
    assert "hauler" not in STRUCTURES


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
    (lambda: Structure("x", ("front", "middle", "rear"),
                       (JointSpec("servo", "front", "middle"), JointSpec("servo", "middle",
                                                                          "rear")),
                       ("tracks",) * 3), "a joint name used twice in ['joint', 'joint']"),
    (lambda: JointSpec("servo", "front", "rear", "joint 2"), "joint name = 'joint 2': a name"),
    (lambda: Structure("x", tuple(f"u{k}" for k in range(7)),
                       tuple(JointSpec("free", f"u{k}", f"u{k + 1}", f"j{k}", f"z{k}")
                             for k in range(6)), ("tracks",) * 7),
     "7 units; the model covers chains of at most 6 units"),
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


# --- the scenario file's chain form: [[units]] and [[joints]] --------------------------

def _chain(layout):
    units = [{"drive": "differential", "mass": 5000.0}, {"mass": 4000.0}]
    joints = [{"kind": "servo", "front_to_joint": 3.0}]
    if layout == "coupled":
        units[0]["drive"] = "tracks"
        joints = [{"kind": "free", "joint_to_rear": 2.9}]
    if layout == "single":
        units, joints = [{"drive": "tracks", "mass": 5000.0}], []
    return {"preset": "full_size", "speed": 2.0, "units": units, "joints": joints}


def _tables(layout):
    d = {"layout": layout, "preset": "full_size", "speed": 2.0}
    chain = _chain(layout)
    for name, u in zip(("front", "rear"), chain["units"], strict=False):
        d[name] = u
    if chain["joints"]:
        d["joint"] = {k: v for k, v in chain["joints"][0].items() if k != "kind"}
    return d


@pytest.mark.parametrize("layout", ["articulated", "coupled", "single"])
def test_a_chain_of_units_and_joints_is_the_layout_it_makes(layout):
    """The same vehicle as today's tables: the structure the chain matches."""
    from atvsteer.scenarios.loader import parse_scenario

    a = parse_scenario(_chain(layout)).vehicle
    b = parse_scenario(_tables(layout)).vehicle
    assert a == b and a.layout == layout


def _with(base, **changes):
    d = _chain(base)
    for key, value in changes.items():
        d[key] = value
    return d


@pytest.mark.parametrize("data, needle", [
    (_with("articulated", joints=[{"kind": "servo", "ahead": "rear", "behind": "front"}]),
     "joints[0] joins 'rear' and 'front', not the neighbours 'front' and 'rear'"),
    (_with("articulated", joints=[{"kind": "hinge"}]),
     "joints[0].kind = 'hinge': allowed are servo, free"),
    (_with("articulated", joints=[{"front_to_joint": 3.0}]),
     "joints[0].kind: missing required key (allowed: servo, free)"),
    (_with("coupled", joints=[{"kind": "free", "servo_time_constant": 0.1}]),
     "joint.servo_time_constant: the time constant of a steering servo"),
    (_with("single", joints=[{"kind": "servo"}]),
     "joints: a chain of 1 unit takes no joint, got 1"),
    (_with("articulated", joints=[]), "joints: a chain of 2 units needs 1 joint, got 0"),
    (_with("articulated", units=[{}] * 4),
     "units: 4 units; this version's model covers chains of at most 3 units"),
    (_with("articulated", joints=[{"kind": "servo", "front_to_joint": 0.0}]),
     "joint: front_to_joint = 0.0 must be a finite number > 0"),
    (_with("articulated", units=[{"mass": -1.0}, {}]),
     "front: mass = -1.0 must be a finite number > 0"),
    (_with("articulated", units=[{"name": "middle"}, {}]),
     "units[0].name = 'middle': the units of this version are named front and rear"),
    (_with("articulated", units=[{"masss": 1.0}, {}]), "units[0].masss: unknown key"),
    (_with("articulated", front={"mass": 1.0}), "front: the vehicle is written as units"),
    (_with("articulated", layout="coupled"),
     "layout = 'coupled': the units and joints make 'articulated'"),
    ({"preset": "full_size", "speed": 2.0, "joints": [{"kind": "servo"}]},
     "joints: needs units"),
])
def test_a_bad_chain_is_refused_in_one_line_naming_the_key(data, needle):
    from atvsteer.scenarios.errors import ScenarioError
    from atvsteer.scenarios.loader import parse_scenario

    with pytest.raises(ScenarioError) as err:
        parse_scenario(data)
    assert needle in str(err.value) and "\n" not in str(err.value), str(err.value)


def test_the_commands_read_a_chain_and_refuse_a_bad_one_writing_nothing(tmp_path):
    import subprocess
    import sys

    good = tmp_path / "chain.toml"
    good.write_text('preset = "scale_model"\nspeed = 0.2\nduration = 2.0\n'
                    '[steering]\nrate = 3.6\n'
                    '[[units]]\nname = "front"\n[[units]]\nname = "rear"\n'
                    '[[joints]]\nkind = "servo"\nfront_to_joint = 0.5\n')
    run = [sys.executable, "-m", "atvsteer.scenarios.cli", "simulate"]
    ok = subprocess.run([*run, str(good), "--out", str(tmp_path / "ok")],
                        capture_output=True, text=True, timeout=300)
    assert ok.returncode == 0, ok.stderr
    assert (tmp_path / "ok" / "timeseries.csv").exists()
    bad = tmp_path / "bad.toml"
    bad.write_text(good.read_text().replace('kind = "servo"', 'kind = "hinge"'))
    no = subprocess.run([*run, str(bad), "--out", str(tmp_path / "no")],
                        capture_output=True, text=True, timeout=300)
    assert no.returncode == 2
    assert no.stderr.strip().count("\n") == 0 and "joints[0].kind = 'hinge'" in no.stderr
    assert "Traceback" not in no.stderr and not (tmp_path / "no").exists()
