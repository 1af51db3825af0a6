"""Scenario files (TOML): schema, validation and the resolved scenario.

A scenario names a layout and a preset, overrides any parameter of docs/model.md section 8
in its ``[front]``, ``[rear]``, ``[joint]``, ``[terrain]`` and ``[smoothing]`` tables,
and says what to run (``[steering]`` for simulations, ``[sweep]`` for steady turning,
``[path]`` and ``[ocp]`` for optimal steering). Validation uses pydantic on the
parameter dataclasses themselves, so a key, a type or a value that the model would
refuse is refused here, with one line naming it.

Units in scenario files: SI, except the steering inputs that the paper gives in
degrees (``steering.rate`` in deg/s, ``steering.hold`` and ``sweep.zeta`` in deg).
``[initial]`` takes state names (``X, Y, theta, vx, vy, r, zeta, zeta_rate``) in SI
units, angles in rad.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

import pydantic
from pydantic import BaseModel, ConfigDict, Field, Strict

from atvsteer.dynamics.ground import FEATURE_KINDS, Feature, GroundParams, read_height_grid
from atvsteer.dynamics.model import state_names_of
from atvsteer.dynamics.params import (
    JointParams,
    SmoothingParams,
    TerrainParams,
    UnitParams,
    Vehicle,
    preset_sections,
    terrain_section,
)
from atvsteer.dynamics.steering import steering_of
from atvsteer.dynamics.structure import SERVO_KEYS, STRUCTURES, structure_of

from .errors import ScenarioError, clean_loc, did_you_mean, short_repr

__all__ = ["Scenario", "load_scenario", "parse_scenario", "read_toml", "LIMITS", "COMMON_KEYS",
           "COMMAND_KEYS", "refuse_unread", "ground_section", "GROUND_KEYS", "GroundSpec"]

Real = Annotated[float, Strict(), Field(allow_inf_nan=False)]
PosReal = Annotated[float, Strict(), Field(gt=0, allow_inf_nan=False)]
_FORBID = ConfigDict(extra="forbid")

#: Limits on the size of the work a scenario asks for, checked before any work starts
#: (a run beyond them is refused with exit status 2, naming the limit). Each is far
#: beyond the paper's cases and what a design study needs, and within what one run on
#: a 2-core machine finishes in minutes and writes in tens of MB.
LIMITS = {
    "duration_s": 3600.0,  # one hour of driving (about 3 s with IDAS on compiled code)
    "samples": 200_000,  # rows of timeseries.csv (about 150 MB of CSV)
    "radau_steps": 400_000,  # fixed Radau IIA steps of one simulation
    "sweep_values": 2000,  # points of a steady sweep
    "continuation_steps": 50_000,  # continuation steps of a steady sweep
    "speed_min": 0.01,  # m/s
    "speed_max": 30.0,  # m/s
    "steer_rate_deg_s": 90.0,  # |steering.rate|, deg/s
    "eps_min": 0.1,  # steering ratio V_t2 / V_t1
    "eps_max": 10.0,
}

#: Plausible ranges of the ``[initial]`` states (SI units, angles in rad); the
#: articulation angle is further bounded by ``joint.articulation_limit``.
INITIAL_RANGE = {"X": 1e5, "Y": 1e5, "theta": 2 * math.pi, "vx": 30.0, "vy": 30.0,
                 "r": 10.0, "zeta_rate": 10.0}


class Steering(BaseModel):
    """``[steering]``: articulated ``rate``/``hold``; coupled and single ``ratio``/``rise_time``.

    rate in deg/s (commanded articulation rate), hold in deg, ratio dimensionless
    (V_t2 / V_t1, > 1 turns left), rise_time in s.
    """

    model_config = _FORBID
    rate: Annotated[float, Strict(), Field(ge=-LIMITS["steer_rate_deg_s"],
                                           le=LIMITS["steer_rate_deg_s"],
                                           allow_inf_nan=False)] | None = None
    hold: PosReal | None = None
    ratio: Annotated[float, Strict(), Field(ge=LIMITS["eps_min"], le=LIMITS["eps_max"],
                                            allow_inf_nan=False)] | None = None
    rise_time: Annotated[float, Strict(), Field(ge=0, le=LIMITS["duration_s"],
                                                allow_inf_nan=False)] | None = None


class Integrator(BaseModel):
    """``[integrator]``: method ("idas" or "radau"), IDAS tolerances, Radau step (s)."""

    model_config = _FORBID
    method: Literal["idas", "radau"] = "idas"
    rtol: Annotated[float, Strict(), Field(ge=1e-14, le=1e-3)] = 1e-10
    atol: Annotated[float, Strict(), Field(ge=1e-16, le=1e-3)] = 1e-11
    step: Annotated[float, Strict(), Field(ge=1e-5, le=0.1)] = 0.01


class Drivetrain(BaseModel):
    """``[drivetrain]``: inter_unit ("locked" or "split") and torque_split lambda."""

    model_config = _FORBID
    inter_unit: Literal["locked", "split"] = "locked"
    torque_split: Annotated[float, Strict(), Field(gt=0, lt=1)] = 0.5


class Sweep(BaseModel):
    """``[sweep]``: steady-turning sweep, ``zeta`` (deg, articulated) or ``eps``."""

    model_config = _FORBID
    zeta: Annotated[list[Real], Field(min_length=1, max_length=LIMITS["sweep_values"])] \
        | None = None
    eps: Annotated[list[Annotated[float, Strict(), Field(ge=LIMITS["eps_min"],
                                                         le=LIMITS["eps_max"],
                                                         allow_inf_nan=False)]],
                   Field(min_length=1, max_length=LIMITS["sweep_values"])] | None = None


class Document(BaseModel):
    """Top level of a scenario file (vehicle sections are checked separately)."""

    model_config = _FORBID
    name: str | None = None
    description: str | None = None
    layout: str
    preset: Literal["full_size", "scale_model"]
    speed: Annotated[float, Strict(), Field(ge=LIMITS["speed_min"], le=LIMITS["speed_max"],
                                            allow_inf_nan=False)]
    duration: Annotated[float, Strict(), Field(gt=0, le=LIMITS["duration_s"],
                                               allow_inf_nan=False)] | None = None
    sample_dt: Annotated[float, Strict(), Field(ge=1e-4, le=10.0,
                                                allow_inf_nan=False)] = 0.05
    steering: Steering | None = None
    integrator: Integrator = Integrator()
    drivetrain: Drivetrain = Drivetrain()
    sweep: Sweep | None = None
    initial: dict[str, Real] = {}
    front: dict[str, Any] = {}
    rear: dict[str, Any] = {}
    joint: dict[str, Any] = {}
    terrain: dict[str, Any] = {}
    smoothing: dict[str, Any] = {}
    ground: dict[str, Any] = {}
    path: dict[str, Any] | None = None
    ocp: dict[str, Any] | None = None
    design: dict[str, Annotated[list[Real], Field(min_length=2, max_length=2)]] | None = None
    linearize: dict[str, Any] | None = None
    track: dict[str, Any] | None = None
    robustness: dict[str, Any] | None = None
    mpc: dict[str, Any] | None = None
    disturbance: dict[str, Any] | None = None
    estimator: dict[str, Any] | None = None

    @pydantic.field_validator("layout")
    @classmethod
    def _registered(cls, value: str) -> str:
        if value not in STRUCTURES:
            names = [repr(n) for n in STRUCTURES]
            raise ValueError(f"Input should be {', '.join(names[:-1])} or {names[-1]}, "
                             f"got {value!r}")
        return value


_SECTIONS = {"front": UnitParams, "rear": UnitParams, "joint": JointParams,
             "terrain": TerrainParams, "smoothing": SmoothingParams}


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A validated scenario.

    Attributes
    ----------
    doc : Document
        The file's content, validated.
    vehicle : Vehicle
        The vehicle with the preset and the overrides applied.
    source : str
        Where it came from (a path or "<string>").
    """

    doc: Document
    vehicle: Vehicle
    source: str

    @property
    def name(self) -> str:
        """Scenario name (the file stem unless the file sets ``name``)."""
        return self.doc.name or Path(self.source).stem

    def resolved(self) -> dict:
        """Every parameter as used, defaults included (JSON-ready)."""
        v = self.vehicle
        d = self.doc.model_dump(exclude={"front", "rear", "joint", "terrain", "smoothing",
                                         "ground"})
        for unit in v.units:
            d[unit] = dataclasses.asdict(v.unit(unit))
            d[unit]["yaw_inertia"] = v.unit(unit).iz
            d[unit]["yaw_inertia_assumed_rule"] = v.unit(unit).yaw_inertia is None
        for joint in v.joint_names:
            d[joint] = dataclasses.asdict(v.joint_params(joint))
        d["terrain"] = dataclasses.asdict(v.terrain)
        for key in v.terrain.unused_keys:  # not read by this terrain model: no value
            d["terrain"][key] = None
        d["smoothing"] = dataclasses.asdict(v.smoothing)
        if not v.ground.is_level:  # level ground: the scenario as it always was written
            g = v.ground
            d["ground"] = {"kind": g.kind, "grade": g.grade, "cross_slope": g.cross_slope,
                           "features": [{k: val for k, val in dataclasses.asdict(f).items()
                                         if val is not None} for f in g.features],
                           "map": self.doc.ground.get("map"),
                           "map_digest": g.grid.digest() if g.grid is not None else None}
        return d


def _format(err: pydantic.ValidationError, prefix: str, allowed: dict) -> str:
    e = err.errors()[0]
    key = ".".join(str(p) for p in (prefix, *clean_loc(e["loc"])) if p != "")
    kind = e["type"]
    if kind in ("extra_forbidden", "unexpected_keyword_argument"):
        parent = ".".join(key.split(".")[:-1])
        leaf = key.split(".")[-1]
        return f"{key}: unknown key{did_you_mean(leaf, allowed.get(parent, ()))}"
    if kind == "missing" or kind == "missing_argument":
        return f"{key}: missing required key"
    msg = e["msg"].removeprefix("Value error, ")
    if "input" in e and kind != "value_error":
        return f"{key}: {msg}, got {short_repr(e['input'])}"
    return f"{key + ': ' if key else ''}{msg}"


def _allowed_keys() -> dict:
    out = {"": set(Document.model_fields)}
    for name, model in (("steering", Steering), ("integrator", Integrator),
                        ("drivetrain", Drivetrain), ("sweep", Sweep)):
        out[name] = set(model.model_fields)
    for name, cls in _SECTIONS.items():
        out[name] = {f.name for f in dataclasses.fields(cls)}
    out["terrain"].add("preset")
    return out


def max_units() -> int:
    """The most units a chain in a scenario file may have: the longest registered structure's.

    A chain of units is a registered structure (the model itself covers up to
    :data:`~atvsteer.dynamics.structure.MAX_UNITS`); read when a file is read, so a
    structure registered after this module's import counts.
    """
    return max(len(st.units) for st in STRUCTURES.values())


def chain_tables(data: dict) -> dict:
    """A scenario written as a chain (``[[units]]``, ``[[joints]]``) in its table form.

    The units are listed front to rear, each a table of ``[front]`` keys (``drive``
    included) with an optional ``name`` (its position's: ``front``, ``rear``); the
    joints between neighbours each name their ``kind`` (``servo``: a steered
    articulation joint; ``free``: a tow pin) and take ``[joint]`` keys, with optional
    ``ahead`` and ``behind`` (the neighbours). The chain is the registered structure
    (:data:`~atvsteer.dynamics.structure.STRUCTURES`) it matches: its ``layout``, its
    units' tables ``[front]``, ``[rear]`` and ``[joint]``. ``data`` without ``units`` or
    ``joints`` is returned as it is.

    Raises
    ------
    ScenarioError
        One line naming the key: the chain's tables beside ``[front]``/``[rear]``/
        ``[joint]``, joints without units, more units than :func:`max_units`, a joint
        count that does not join the units, an unknown joint kind, a joint that does not
        join neighbours, an unknown key, a ``layout`` the chain does not make.
    """
    from atvsteer.dynamics.structure import JOINT_KINDS

    if "units" not in data and "joints" not in data:
        return data
    if "units" not in data:
        raise ScenarioError("joints: needs units, the chain of units they join")
    for table in ("front", "rear", "joint"):
        if table in data:
            raise ScenarioError(f"{table}: the vehicle is written as units and joints; put "
                                "these keys in its unit's or joint's table instead")
    units, joints = data["units"], data.get("joints", [])
    if not isinstance(units, list) or not units or not all(isinstance(u, dict) for u in units):
        raise ScenarioError("units: a list of tables, one per unit, front to rear "
                            "([[units]])")
    if not isinstance(joints, list) or not all(isinstance(j, dict) for j in joints):
        raise ScenarioError("joints: a list of tables, one per joint ([[joints]])")
    if len(units) > max_units():
        raise ScenarioError(f"units: {len(units)} units; this version's model covers chains "
                            f"of at most {max_units()} units")
    # the units' names by position: those of the registered chains of that length
    names = next(st.units for st in STRUCTURES.values() if len(st.units) == len(units))
    unit_keys = {f.name for f in dataclasses.fields(UnitParams)}
    joint_keys = {f.name for f in dataclasses.fields(JointParams)}
    out = {k: v for k, v in data.items() if k not in ("units", "joints")}
    for k, (u, name) in enumerate(zip(units, names, strict=True)):
        if u.get("name", name) != name:
            raise ScenarioError(f"units[{k}].name = {u['name']!r}: the units of this version "
                                f"are named {' and '.join(names)}, front to rear")
        for key in u:
            if key != "name" and key not in unit_keys:
                raise ScenarioError(f"units[{k}].{key}: unknown key"
                                    f"{did_you_mean(key, sorted(unit_keys))}")
        out[name] = {key: v for key, v in u.items() if key != "name"}
    if len(joints) != len(units) - 1:
        need = "takes no joint" if len(units) == 1 else f"needs {len(units) - 1} joint"
        raise ScenarioError(f"joints: a chain of {len(units)} unit{'s' if len(units) > 1 else ''}"
                            f" {need}, got {len(joints)}")
    kinds = []
    tables = []
    for k, j in enumerate(joints):
        if "kind" not in j:
            raise ScenarioError(f"joints[{k}].kind: missing required key (allowed: "
                                f"{', '.join(JOINT_KINDS)})")
        if j["kind"] not in JOINT_KINDS:
            raise ScenarioError(f"joints[{k}].kind = {j['kind']!r}: allowed are "
                                f"{', '.join(JOINT_KINDS)}")
        pair = (j.get("ahead", names[k]), j.get("behind", names[k + 1]))
        if pair != names[k:k + 2]:
            raise ScenarioError(f"joints[{k}] joins {pair[0]!r} and {pair[1]!r}, not the "
                                f"neighbours {names[k]!r} and {names[k + 1]!r}")
        for key in j:
            if key not in ("kind", "ahead", "behind") and key not in joint_keys:
                raise ScenarioError(f"joints[{k}].{key}: unknown key"
                                    f"{did_you_mean(key, sorted(joint_keys))}")
        kinds.append(j["kind"])
        tables.append({key: v for key, v in j.items() if key not in ("kind", "ahead",
                                                                      "behind")})
    made = next((n for n, st in STRUCTURES.items()
                 if st.units == names and tuple(jt.kind for jt in st.joints) == tuple(kinds)),
                None)
    if made is None:
        raise ScenarioError(f"joints: no registered structure has {len(units)} units joined "
                            f"by {', '.join(kinds)} joints (registered: {', '.join(STRUCTURES)})")
    if "layout" in data and data["layout"] != made:
        raise ScenarioError(f"layout = {data['layout']!r}: the units and joints make "
                            f"{made!r}; remove the key or make them agree")
    for jt, tab in zip(STRUCTURES[made].joints, tables, strict=True):
        out[jt.name] = tab  # each joint's table under its section ([joint], [joint2], ...)
    out["layout"] = made
    return out


def parse_scenario(data: dict, source: str = "<string>") -> Scenario:
    """Validate a scenario given as a dict (the parsed TOML).

    Raises
    ------
    ScenarioError
        With one line naming the offending key and what is allowed.
    """
    allowed = _allowed_keys()
    data = chain_tables(data)
    # the sections of a longer chain's units and joints beyond [front], [rear] and
    # [joint] ([middle], [joint2], ...): named by its structure, validated below
    name = data.get("layout")
    st = STRUCTURES.get(name) if isinstance(name, str) else None
    more: dict[str, Any] = {}
    if st is not None:
        classes = {**{u: UnitParams for u in st.units}, **{j.name: JointParams for j in st.joints}}
        for name in classes:
            if name not in _SECTIONS and name in data:
                if not isinstance(data[name], dict):
                    raise ScenarioError(f"{name}: a table of keys ([{name}])")
                more[name] = data[name]
                allowed[name] = {f.name for f in dataclasses.fields(classes[name])}
        data = {k: v for k, v in data.items() if k not in more}
    try:
        doc = Document.model_validate(data)
    except pydantic.ValidationError as err:
        raise ScenarioError(_format(err, "", allowed)) from None
    st = structure_of(doc.layout)
    sections: dict[str, Any] = preset_sections(doc.preset, doc.layout)
    kinds = {**_SECTIONS, **{u: UnitParams for u in st.units},
             **{j.name: JointParams for j in st.joints}}
    for name, cls in kinds.items():
        given = more[name] if name in more else getattr(doc, name, {})
        if given and name not in sections:
            raise ScenarioError(f"[{name}]: not used by layout {doc.layout!r}")
        if name not in sections:
            continue
        if name == "terrain":
            try:
                given = terrain_section(given)
            except ValueError as err:
                raise ScenarioError(f"terrain.{err}") from None
        merged = dict(sections[name], **given)
        try:
            sections[name] = pydantic.TypeAdapter(cls).validate_python(merged)
        except pydantic.ValidationError as err:
            raise ScenarioError(_format(err, name, allowed)) from None
    for key in doc.terrain:
        if key in sections["terrain"].unused_keys:
            raise ScenarioError(f"terrain.{key}: not used by terrain.model = "
                                f"{sections['terrain'].model!r}")
    given_of = {**{n: getattr(doc, n) for n in _SECTIONS}, **more}
    for jt in st.free_joints:
        for key, what in SERVO_KEYS.items():
            if key in given_of.get(jt.name, {}):
                raise ScenarioError(f"{jt.name}.{key}: {what}; the {jt.name} of layout "
                                    f"{doc.layout!r} is a free tow pin (no servo), so it "
                                    "would do nothing")
    if not sections["terrain"].is_soil:  # the track width sets only the soil's pressure
        for unit in st.units:
            if "track_width" in given_of.get(unit, {}):
                raise ScenarioError(f"{unit}.track_width: read by the soil model only "
                                    "(terrain.model = 'soil' or a soil preset); on hard "
                                    "ground it does nothing")
    given = doc.model_fields_set
    if "drivetrain" in given and "torque_split" in doc.drivetrain.model_fields_set \
            and doc.drivetrain.inter_unit != "split":
        raise ScenarioError("drivetrain.torque_split: acts with inter_unit = 'split' only "
                            "(the locked propeller shaft sets the units' speeds, not the "
                            "split of their forces)")
    if "integrator" in given:
        own = {"idas": ("rtol", "atol"), "radau": ("step",)}
        for key in doc.integrator.model_fields_set - {"method"}:
            if key not in own[doc.integrator.method]:
                raise ScenarioError(f"integrator.{key}: not read by method = "
                                    f"{doc.integrator.method!r} (it reads "
                                    f"{', '.join(own[doc.integrator.method])})")
    units = [sections[u] for u in st.units]
    joints = [sections[j.name] for j in st.joints]
    ground = ground_section(doc.ground, source)
    try:
        vehicle = Vehicle(
            layout=doc.layout, front=units[0], rear=units[-1] if len(units) > 1 else None,
            joint=joints[0] if joints else None, terrain=sections["terrain"],
            smoothing=sections["smoothing"], inter_unit=doc.drivetrain.inter_unit,
            torque_split=doc.drivetrain.torque_split, inner=tuple(units[1:-1]),
            more_joints=tuple(joints[1:]), ground=ground)
    except ValueError as err:
        raise ScenarioError(f"vehicle: {err}") from None
    states = state_names_of(doc.layout)
    angles = {j.angle: j.name for j in st.joints}
    rates = {j.rate for j in st.joints}
    for key, val in doc.initial.items():
        if key not in states:
            raise ScenarioError(f"initial.{key}: unknown state{did_you_mean(key, states)}")
        lim = (vehicle.joint_params(angles[key]).articulation_limit if key in angles
               else INITIAL_RANGE["zeta_rate"] if key in rates else INITIAL_RANGE[key])
        if abs(val) > lim:
            unit = {"X": "m", "Y": "m", "vx": "m/s", "vy": "m/s", "r": "rad/s"}.get(
                key, "rad/s" if key in rates else "rad")
            what = f" ({angles[key]}.articulation_limit)" if key in angles else ""
            raise ScenarioError(f"initial.{key} = {val!r} must lie in [-{lim:.6g}, {lim:.6g}] "
                                f"{unit}{what}")
    if doc.duration is not None and doc.sample_dt > doc.duration:
        raise ScenarioError(f"sample_dt = {doc.sample_dt} must not exceed duration")
    if doc.duration is not None:
        n = doc.duration / doc.sample_dt
        if abs(n - round(n)) > 1e-9 * max(1.0, n):
            raise ScenarioError(
                f"duration = {doc.duration} must be a whole multiple of sample_dt = "
                f"{doc.sample_dt}")
        if n + 1 > LIMITS["samples"]:
            raise ScenarioError(
                f"sample_dt = {doc.sample_dt}: duration / sample_dt gives {int(n) + 1} rows, "
                f"more than the limit of {LIMITS['samples']}; choose a larger sample_dt")
        steps = doc.duration / doc.integrator.step
        if doc.integrator.method == "radau" and steps > LIMITS["radau_steps"]:
            raise ScenarioError(
                f"integrator.step = {doc.integrator.step}: {steps:.3g} Radau steps, more "
                f"than the limit of {LIMITS['radau_steps']}; choose a larger step or idas")
        if doc.integrator.method == "radau" and doc.integrator.step > doc.sample_dt:
            raise ScenarioError(f"integrator.step = {doc.integrator.step} must not exceed "
                                f"sample_dt = {doc.sample_dt}")
    return Scenario(doc=doc, vehicle=vehicle, source=source)


class GroundSpec(BaseModel):
    """``[ground]``: the ground's geometry (docs/model.md section 4a; level when empty).

    ``grade`` and ``cross_slope`` (deg, in (-90, 90)) make a plane: the angles by which
    the ground's X and Y axes rise. ``map`` (a CSV file of heights, relative to the
    scenario file's folder) and ``[[ground.features]]`` (analytic terms, each a table
    with ``kind`` = plane, ramp, ditch or hummock and its keys) make a height map; a
    plane's keys beside a map are refused.
    """

    model_config = _FORBID
    grade: Annotated[float, Strict(), Field(gt=-90, lt=90, allow_inf_nan=False)] = 0.0
    cross_slope: Annotated[float, Strict(), Field(gt=-90, lt=90, allow_inf_nan=False)] = 0.0
    map: Annotated[str, Strict(), Field(min_length=1)] | None = None
    features: Annotated[list[dict[str, Any]], Field(max_length=100)] = []


#: The keys of ``[ground]``: a plane's, or a height map's (``map``, a CSV file, and
#: ``[[ground.features]]``, analytic terms).
GROUND_KEYS = tuple(GroundSpec.model_fields)


def ground_section(table: dict, source: str = "<string>") -> GroundParams:
    """The ground of a ``[ground]`` table (:class:`~atvsteer.dynamics.ground.GroundParams`).

    ``grade`` and ``cross_slope`` (deg) make a plane; ``map`` (a CSV file of heights,
    m, relative to the scenario file's folder, :func:`~atvsteer.dynamics.ground.
    read_height_grid`) and ``[[ground.features]]`` (tables with ``kind`` and its keys) a
    height map. An empty table is level ground.

    Raises
    ------
    ScenarioError
        One line naming the key: an unknown key, a slope of 90 degrees or more, a map
        file that is missing, ragged, holds NaN or a zero spacing, a feature's missing or
        foreign key, a plane's key beside a height map.
    """
    if not table:
        return GroundParams()
    try:
        GroundSpec.model_validate(table)
    except pydantic.ValidationError as err:
        raise ScenarioError(_format(err, "ground", {"ground": set(GROUND_KEYS)})) from None
    mapped = "map" in table or "features" in table
    for key in ("grade", "cross_slope"):
        if key in table and mapped:
            raise ScenarioError(f"ground.{key}: a plane's key on a ground with a height map "
                                "(map or features); give the plane as a feature of kind "
                                "'plane' instead")
    grid = None
    if "map" in table:
        path = Path(table["map"])
        if not path.is_absolute() and source != "<string>":
            path = Path(source).parent / path
        try:
            grid = read_height_grid(path)
        except ValueError as err:
            raise ScenarioError(f"ground.map: {err}") from None
    features = table.get("features", [])
    feats = []
    for k, f in enumerate(features):
        where = f"ground.features[{k}]"
        if "kind" not in f:
            raise ScenarioError(f"{where}.kind: missing required key (allowed: "
                                f"{', '.join(FEATURE_KINDS)})")
        if f["kind"] not in FEATURE_KINDS:
            raise ScenarioError(f"{where}.kind = {short_repr(f['kind'])}: allowed are "
                                f"{', '.join(FEATURE_KINDS)}")
        try:
            feats.append(pydantic.TypeAdapter(Feature).validate_python(f))
        except pydantic.ValidationError as err:
            allowed = {where: set(FEATURE_KINDS[f["kind"]]) | {"kind"}}
            raise ScenarioError(_format(err, where, allowed)) from None
    try:
        plane = {k: v for k, v in table.items() if k in ("grade", "cross_slope")}
        return pydantic.TypeAdapter(GroundParams).validate_python(
            plane | {"features": tuple(feats), "grid": grid, "plane": bool(plane)})
    except pydantic.ValidationError as err:
        raise ScenarioError(_format(err, "ground", {"ground": set(GROUND_KEYS)})) from None


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file.

    Raises
    ------
    ScenarioError
        On a missing or malformed file or any invalid content (one line).
    """
    path = Path(path)
    data = read_toml(path)
    try:
        return parse_scenario(data, str(path))
    except ScenarioError as err:
        raise ScenarioError(f"{path}: {err}") from None


def read_toml(path: str | Path) -> dict:
    """The parsed TOML of a scenario file (at most 1 MB of UTF-8 text).

    Raises
    ------
    ScenarioError
        The file cannot be read, is too large, is not UTF-8 or is not TOML.
    """
    from .output import note_input

    path = Path(path)
    note_input(path)  # no output may land on it
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise ScenarioError(f"{path}: cannot read ({err.strerror})") from None
    if len(raw) > 1_000_000:
        raise ScenarioError(f"{path}: {len(raw)} bytes; a scenario file is at most 1 MB")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ScenarioError(f"{path}: not a UTF-8 text file (byte {err.start}: "
                            f"{raw[err.start:err.start + 1]!r}); save it as UTF-8") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{path}: malformed TOML: {err}") from None
    try:  # a vehicle written as a chain of units and joints: its tables (one form after)
        return chain_tables(data)
    except ScenarioError as err:
        raise ScenarioError(f"{path}: {err}") from None


#: The top-level keys every command reads: the labels and the vehicle.
COMMON_KEYS = ("name", "description", "layout", "preset", "speed", "front", "rear", "joint",
               "terrain", "smoothing", "drivetrain", "ground")

#: The other top-level keys each command reads. A key that the running command does not
#: read is refused (:func:`refuse_unread`): it would do nothing. (``mpc`` reads
#: ``[track]`` for its ``truth`` only.)
COMMAND_KEYS: dict[str, tuple[str, ...]] = {
    "simulate": ("duration", "sample_dt", "steering", "integrator", "initial"),
    "steady": ("sweep",),
    "optimize": ("path", "ocp", "design"),
    "compare": ("path", "ocp"),
    "linearize": ("linearize",),
    "track": ("path", "ocp", "track", "robustness", "mpc", "disturbance", "estimator"),
    "mpc": ("path", "ocp", "mpc", "track", "disturbance", "estimator"),
}


def refuse_unread(s: Scenario, command: str) -> None:
    """Refuse a top-level key of ``s`` that ``command`` does not read (one line).

    Only the keys the file gives count (a default is no key). Raises ScenarioError
    naming the key, the commands that read it, and what to do.
    """
    given = s.doc.model_fields_set
    own = set(COMMON_KEYS) | set(COMMAND_KEYS[command])
    for key in Document.model_fields:
        if key in given and key not in own:
            readers = [c for c, keys in COMMAND_KEYS.items() if key in keys]
            raise ScenarioError(f"{s.source}: {key}: not read by 'atvsteer {command}' (read "
                                f"by {', '.join(readers)}); remove it, or run a command "
                                "that reads it")
    if command == "mpc" and s.doc.track:
        extra = sorted(set(s.doc.track) - {"truth"})
        if extra:
            raise ScenarioError(f"{s.source}: track.{extra[0]}: not read by 'atvsteer mpc' "
                                "(it reads track.truth only; the rest is for 'atvsteer "
                                "track'); remove it")


def require_steering(s: Scenario) -> Steering:
    """The ``[steering]`` table checked against the layout (for simulations)."""
    if s.doc.design:
        raise ScenarioError(f"{s.source}: design: co-design is for optimize scenarios only")
    st = s.doc.steering
    if st is None:
        raise ScenarioError(f"{s.source}: steering: missing required table [steering]")
    if s.doc.duration is None:
        raise ScenarioError(f"{s.source}: duration: missing required key")
    kind = steering_of(s.doc.layout)
    first = kind.program_keys[0]
    if getattr(st, first) is None:
        unit = " (deg/s)" if kind.unit == "deg" else ""
        raise ScenarioError(f"{s.source}: steering.{first}: missing required key{unit}")
    for k in Steering.model_fields:
        if k not in kind.program_keys and getattr(st, k) is not None:
            raise ScenarioError(f"{s.source}: steering.{k}: not used by layout "
                                f"{s.doc.layout!r} (allowed: {', '.join(kind.program_keys)})")
    if kind.jointed and st.hold is not None:
        lim = math.degrees(s.vehicle.hinge.articulation_limit)
        if st.hold > lim:
            raise ScenarioError(f"{s.source}: steering.hold = {st.hold:g} deg is beyond the "
                                f"joint stop (joint.articulation_limit = {lim:.4g} deg)")
        reach = abs(st.rate) * s.doc.duration if st.rate is not None else 0.0
        if st.hold >= reach:
            raise ScenarioError(f"{s.source}: steering.hold = {st.hold:g} deg is never held: "
                                f"at rate = {st.rate:g} deg/s the run of duration = "
                                f"{s.doc.duration:g} s ends at {reach:.4g} deg")
    refuse_unread(s, "simulate")
    return st
