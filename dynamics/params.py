"""Vehicle parameters: frozen dataclasses with units, validation and the paper's presets.

Every numeric field is in SI units. Values marked *assumed* in the presets are not
given by Watanabe & Kitano (1986); they are the defaults of ``docs/model.md`` section 8
and can be overridden from a scenario file.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Annotated, Any, Literal

from pydantic import ConfigDict, Strict

from .ground import LEVEL, GroundParams
from .structure import DRIVES, STRUCTURES, Structure, structure_of

__all__ = [
    "vehicle_with",
    "UnitParams",
    "JointParams",
    "TerrainParams",
    "TERRAIN_MODELS",
    "SOIL_PRESETS",
    "terrain_section",
    "SmoothingParams",
    "Vehicle",
    "LAYOUTS",
    "DRIVES",
    "PRESETS",
    "ASSUMED",
    "preset_sections",
    "vehicle_from_preset",
]

Real = Annotated[float, Strict()]
Count = Annotated[int, Strict()]
Drive = Literal["differential", "tracks", "free"]
Layout = str  # a registered structure's name (dynamics.structure.STRUCTURES)
InterUnit = Literal["locked", "split"]
TerrainModel = Literal["friction", "soil"]

#: The track-ground laws (docs/model.md sections 3 and 3a).
TERRAIN_MODELS: tuple[str, ...] = ("friction", "soil")

LAYOUTS: tuple[str, ...] = tuple(STRUCTURES)
_STRICT = ConfigDict(extra="forbid")


def _positive(obj, *names):
    for name in names:
        value = getattr(obj, name)
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} = {value!r} must be a finite number > 0")


def _nonnegative(obj, *names):
    for name in names:
        value = getattr(obj, name)
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"{name} = {value!r} must be a finite number >= 0")


def _within(obj, name, lo, hi, unit="", *, lo_open=False):
    """Check ``lo <= value <= hi`` (``lo < value`` if ``lo_open``): the plausible range.

    The ranges are wide (a vehicle from a toy to a heavy tracked carrier) but finite,
    so that a typo or a unit mistake (1e300, a mass in grams) is refused with the range
    instead of producing a non-physical run.
    """
    value = getattr(obj, name)
    ok = math.isfinite(value) and (value > lo if lo_open else value >= lo) and value <= hi
    if not ok:
        left = "(" if lo_open else "["
        raise ValueError(f"{name} = {value!r} must lie in {left}{lo:g}, {hi:g}]"
                         + (f" {unit}" if unit else ""))


@dataclasses.dataclass(frozen=True)
class UnitParams:
    """One tracked unit (hull, two tracks, road wheels, differential).

    Attributes
    ----------
    contact_length : float
        L, track-ground contact length, m.
    tread : float
        B, distance between the track centre lines, m.
    mass : float
        m, mass of the unit, kg.
    cg_height : float
        H, height of the centre of gravity above the ground, m.
    road_wheels : int
        n, road wheels per track side (>= 2).
    yaw_inertia : float or None
        Iz, yaw moment of inertia about the CG, kg m^2. ``None`` means the
        assumed rule ``m (L^2 + B^2) / 12`` (docs/model.md section 8).
    internal_friction : float
        F_f, internal friction force of a sprocket, N (assumed 0).
    drive : {"differential", "tracks", "free"}
        Drive mode of the unit (docs/model.md section 6).
    bias : float
        b, differential bias, dimensionless: F_2 - F_1 = b m g.
    track_width : float or None
        b_s, width of a track shoe (the track's contact width), m. Used by the soil
        model only (shoe area, pressure-sinkage); ``None`` is allowed on hard ground. The
        presets set it: full size 0.62 m, the track width of the Hagglunds BV206 (the
        paper's example vehicle; manufacturer's data, *assumed* for Table 1's vehicle),
        scale model 0.10 m (*assumed*: the BV206's ratio of track width to tread,
        0.62 / 1.68, applied to Table 2's tread 0.29 m). It may not exceed the tread.
    """

    __pydantic_config__ = _STRICT

    contact_length: Real
    tread: Real
    mass: Real
    cg_height: Real
    road_wheels: Count = 5
    yaw_inertia: Real | None = None
    internal_friction: Real = 0.0
    drive: Drive = "differential"
    bias: Real = 0.0
    track_width: Real | None = None

    def __post_init__(self):
        _positive(self, "contact_length", "tread", "mass")
        _within(self, "contact_length", 0.01, 50.0, "m", lo_open=True)
        _within(self, "tread", 0.01, 20.0, "m", lo_open=True)
        _within(self, "mass", 0.1, 1e6, "kg")
        _within(self, "cg_height", 0.0, 10.0, "m")
        if not 2 <= self.road_wheels <= 50:
            raise ValueError(f"road_wheels = {self.road_wheels} must be an integer in [2, 50]")
        if self.yaw_inertia is not None:
            _positive(self, "yaw_inertia")
            _within(self, "yaw_inertia", 0.0, 1e9, "kg m^2", lo_open=True)
        # internal friction dissipates: a negative F_f would be a source of thrust
        _within(self, "internal_friction", 0.0, 1e6, "N")
        if not (math.isfinite(self.bias) and abs(self.bias) < 1.0):
            raise ValueError(f"bias = {self.bias!r} must satisfy |bias| < 1")
        if self.track_width is not None:
            _within(self, "track_width", 0.0, self.tread, "m (0 < track_width <= tread)",
                    lo_open=True)

    @property
    def iz(self) -> float:
        """Yaw inertia actually used, kg m^2 (the assumed rule when not given)."""
        if self.yaw_inertia is not None:
            return self.yaw_inertia
        return self.mass * (self.contact_length**2 + self.tread**2) / 12.0


@dataclasses.dataclass(frozen=True)
class JointParams:
    """Articulation joint or tow pin.

    Attributes
    ----------
    front_to_joint : float
        l, distance from the front CG back to the joint, m.
    joint_to_rear : float
        l', distance from the joint back to the rear CG, m.
    height : float
        Hh, joint height above the ground, m (assumed).
    servo_time_constant : float
        tau_s, time constant of the articulation rate servo, s (assumed 0.05).
    articulation_limit : float
        zeta_stop, largest articulation (hitch) angle |zeta| before the units touch,
        rad (assumed 85 deg = 1.4835 rad; the paper's scale model is tested up to
        80 deg). The articulated vehicle's joint has a stop there: the rate servo
        saturates (docs/model.md's servo with a position limit, see
        :func:`dynamics.model.build_model`). A coupled vehicle whose hitch angle
        reaches it has jackknifed: the simulator ends the run there.
    """

    __pydantic_config__ = _STRICT

    front_to_joint: Real
    joint_to_rear: Real
    height: Real
    servo_time_constant: Real = 0.05
    articulation_limit: Real = math.radians(85.0)

    def __post_init__(self):
        _positive(self, "front_to_joint", "joint_to_rear", "servo_time_constant")
        _nonnegative(self, "height")
        _within(self, "front_to_joint", 0.01, 50.0, "m", lo_open=True)
        _within(self, "joint_to_rear", 0.01, 50.0, "m", lo_open=True)
        _within(self, "height", 0.0, 10.0, "m")
        _within(self, "servo_time_constant", 1e-3, 10.0, "s")
        _within(self, "articulation_limit", 0.0, math.pi / 2, "rad (85 deg = 1.4835 rad)",
                lo_open=True)


@dataclasses.dataclass(frozen=True)
class TerrainParams:
    """Ground: the track-ground law and its parameters.

    ``model = "friction"`` (the default, the paper's hard ground, docs/model.md section 3):
    mu = mu0 (1 - exp(-K S)) and a motion resistance f_r per unit load. ``model = "soil"``
    (docs/model.md section 3a): Janosi-Hanamoto shear from the shear displacement,
    Bekker-Wong pressure-sinkage with Lyasko's slip-sinkage, and the compaction
    resistance in place of f_r. Each model ignores the other's keys.

    Attributes
    ----------
    mu0 : float
        Maximum friction coefficient, dimensionless (friction; assumed).
    slip_constant : float
        K of the pull-slip law, dimensionless (friction; assumed 15).
    rolling_resistance : float
        f_r, motion resistance coefficient, dimensionless (friction; assumed 0.03).
    gravity : float
        g, m/s^2.
    model : {"friction", "soil"}
        The track-ground law.
    cohesion : float
        c, soil cohesion, Pa (soil).
    friction_angle : float
        phi, angle of internal shearing resistance of the soil, deg, in [0, 90) (soil).
    shear_modulus : float
        K_j, shear deformation modulus of the Janosi-Hanamoto law, m (soil).
    k_c : float
        Cohesive modulus of the Bekker-Wong pressure-sinkage law, N/m^(n+1) (soil).
    k_phi : float
        Frictional modulus of the pressure-sinkage law, N/m^(n+2) (soil).
    sinkage_exponent : float
        n of the pressure-sinkage law p = (k_c / b + k_phi) z^n, dimensionless (soil).
    slip_sinkage : float
        Weight of Lyasko's slip-sinkage, dimensionless in [0, 1]: 1 is Lyasko's relation,
        0 the static pressure-sinkage alone (soil).
    """

    __pydantic_config__ = _STRICT

    mu0: Real
    slip_constant: Real = 15.0
    rolling_resistance: Real = 0.03
    gravity: Real = 9.81
    model: TerrainModel = "friction"
    cohesion: Real | None = None
    friction_angle: Real | None = None
    shear_modulus: Real | None = None
    k_c: Real | None = None
    k_phi: Real | None = None
    sinkage_exponent: Real | None = None
    slip_sinkage: Real = 1.0

    def __post_init__(self):
        _positive(self, "mu0", "slip_constant", "gravity")
        _nonnegative(self, "rolling_resistance")
        _within(self, "mu0", 0.0, 3.0, lo_open=True)
        _within(self, "slip_constant", 0.0, 1000.0, lo_open=True)
        _within(self, "rolling_resistance", 0.0, 1.0)
        _within(self, "gravity", 0.1, 100.0, "m/s^2")
        if self.model not in TERRAIN_MODELS:
            raise ValueError(f"model = {self.model!r}: allowed are "
                             + ", ".join(repr(m) for m in TERRAIN_MODELS))
        _within(self, "slip_sinkage", 0.0, 1.0)
        if self.model == "friction":
            return
        missing = [k for k in SOIL_KEYS if getattr(self, k) is None]
        if missing:
            raise ValueError(f"{missing[0]}: needed by model = 'soil' (give the soil keys "
                             f"{', '.join(SOIL_KEYS)} or a preset: {', '.join(SOIL_PRESETS)})")
        _within(self, "cohesion", 0.0, 1e6, "Pa")
        phi = self.friction_angle
        if not (math.isfinite(phi) and 0.0 <= phi < 90.0):
            raise ValueError(f"friction_angle = {phi!r} must lie in [0, 90) deg")
        _within(self, "shear_modulus", 0.0, 10.0, "m", lo_open=True)
        _within(self, "k_c", 0.0, 1e9, "N/m^(n+1)")
        _within(self, "k_phi", 0.0, 1e12, "N/m^(n+2)")
        if self.k_c + self.k_phi <= 0:
            raise ValueError(f"k_c = {self.k_c!r} and k_phi = {self.k_phi!r}: at least one "
                             "must be > 0 (the soil must carry a load)")
        _within(self, "sinkage_exponent", 0.0, 5.0, lo_open=True)

    @property
    def is_soil(self) -> bool:
        """Whether the soil model (docs/model.md section 3a) is used."""
        return self.model == "soil"

    @property
    def used_keys(self) -> tuple[str, ...]:
        """The keys only the chosen model reads (:data:`MODEL_KEYS`; gravity is shared)."""
        return MODEL_KEYS[self.model]

    @property
    def unused_keys(self) -> tuple[str, ...]:
        """The keys the chosen model ignores (the other model's)."""
        return tuple(k for m, keys in MODEL_KEYS.items() if m != self.model for k in keys)


#: The keys of :class:`TerrainParams` that only the friction law reads.
FRICTION_KEYS: tuple[str, ...] = ("mu0", "slip_constant", "rolling_resistance")

#: The soil keys of :class:`TerrainParams` (all needed by ``model = "soil"``).
SOIL_KEYS: tuple[str, ...] = ("cohesion", "friction_angle", "shear_modulus", "k_c", "k_phi",
                              "sinkage_exponent")

#: The keys each terrain model reads besides the shared ``gravity``.
MODEL_KEYS: dict[str, tuple[str, ...]] = {"friction": FRICTION_KEYS,
                                          "soil": SOIL_KEYS + ("slip_sinkage",)}

#: Soil presets for ``[terrain] preset = "..."``: the Bekker-Wong and Janosi-Hanamoto
#: parameters (SI; k_c in N/m^(n+1), k_phi in N/m^(n+2), cohesion in Pa, angle in deg).
#: n, k_c, k_phi, c and phi are those of J.Y. Wong, *Theory of Ground Vehicles* (Wiley,
#: 3rd ed. 2001 / 4th ed. 2008), Table 2.3 "Values of terrain values" (after Bekker, the
#: US Army Land Locomotion Laboratory, WES and others): dry sand (LLL), sandy loam
#: (LLL, 15 % moisture), clayey soil (Thailand, 38 % moisture), snow (US). The shear
#: deformation modulus K_j is not in that table; the values are the typical ones Wong
#: gives by terrain class in the same chapter (firm sand about 1 cm, loose sand and
#: fresh snow about 2.5 cm and more, clay at maximum compaction 0.6 cm): *assumed* per
#: preset, override them with measured values.
SOIL_PRESETS: dict[str, dict[str, float | str]] = {
    "dry_sand": {"model": "soil", "sinkage_exponent": 1.1, "k_c": 0.99e3,
                 "k_phi": 1528.43e3, "cohesion": 1.04e3, "friction_angle": 28.0,
                 "shear_modulus": 0.025},
    "sandy_loam": {"model": "soil", "sinkage_exponent": 0.7, "k_c": 5.27e3,
                   "k_phi": 1515.04e3, "cohesion": 1.72e3, "friction_angle": 29.0,
                   "shear_modulus": 0.025},
    "clayey_soil": {"model": "soil", "sinkage_exponent": 0.5, "k_c": 13.19e3,
                    "k_phi": 692.15e3, "cohesion": 4.14e3, "friction_angle": 13.0,
                    "shear_modulus": 0.01},
    "snow": {"model": "soil", "sinkage_exponent": 1.6, "k_c": 4.37e3, "k_phi": 196.72e3,
             "cohesion": 1.03e3, "friction_angle": 19.7, "shear_modulus": 0.04},
}

#: Soil preset values that the source table does not give (the shear moduli).
SOIL_ASSUMED: tuple[str, ...] = ("shear_modulus",)


def terrain_section(values: dict) -> dict:
    """A ``[terrain]`` table with its ``preset`` key resolved (the preset under the keys).

    ``{"preset": "snow", "cohesion": 800.0}`` gives the snow preset with that cohesion.
    A table without ``preset`` is returned as is (a copy).

    Raises
    ------
    ValueError
        If the preset name is unknown, or ``model`` names another terrain model than the
        preset's (whose keys it would not read).
    """
    values = dict(values)
    name = values.pop("preset", None)
    if name is None:
        return values
    if name not in SOIL_PRESETS:
        raise ValueError(f"preset = {name!r}: allowed are {', '.join(SOIL_PRESETS)}")
    own = SOIL_PRESETS[name]["model"]
    if values.get("model", own) != own:  # the preset's keys would do nothing
        raise ValueError(f"model = {values['model']!r}: preset = {name!r} is a {own} preset, "
                         f"which model = {values['model']!r} does not read; drop one of them")
    return {**SOIL_PRESETS[name], **values}


@dataclasses.dataclass(frozen=True)
class SmoothingParams:
    """Smoothing speeds of the friction and resistance laws (docs/model.md section 3), m/s."""

    __pydantic_config__ = _STRICT

    slip_eps: Real = 1e-3
    v_min: Real = 0.05
    v_resist: Real = 0.05

    def __post_init__(self):
        _positive(self, "slip_eps", "v_min", "v_resist")
        _within(self, "slip_eps", 1e-6, 0.1, "m/s")
        _within(self, "v_min", 1e-4, 1.0, "m/s")
        _within(self, "v_resist", 1e-4, 1.0, "m/s")


@dataclasses.dataclass(frozen=True)
class Vehicle:
    """A complete vehicle: layout, units, joints, terrain and smoothing.

    The units and joints are those of the layout's structure (:attr:`structure`), front
    to rear: the first unit is stored in ``front``, the last of two or more in ``rear``,
    those between in ``inner``; the first joint in ``joint``, the others in
    ``more_joints``. :meth:`unit` and :meth:`joint_params` find them by name.

    Attributes
    ----------
    layout : str
        A registered structure (``articulated``, ``coupled``, ``single``, ``train``).
    front : UnitParams
    rear : UnitParams or None
        ``None`` for the single vehicle.
    joint : JointParams or None
        ``None`` for the single vehicle.
    terrain : TerrainParams
    smoothing : SmoothingParams
    inter_unit : {"locked", "split"}
        Coupling of the two units' mean track speeds (docs/model.md section 6).
    torque_split : float
        lambda, share of the total sprocket force taken by the front unit in
        "split" mode, dimensionless in (0, 1).
    inner : tuple of UnitParams
        The units between the front and the rear one (chains of three or more units).
    more_joints : tuple of JointParams
        The joints behind the first (chains of three or more units).
    ground : GroundParams
        The ground's geometry (:mod:`.ground`): level (the default), a plane of constant
        grade and cross slope, or a height map.
    """

    layout: Layout
    front: UnitParams
    rear: UnitParams | None
    joint: JointParams | None
    terrain: TerrainParams
    smoothing: SmoothingParams = SmoothingParams()
    inter_unit: InterUnit = "locked"
    torque_split: float = 0.5
    inner: tuple[UnitParams, ...] = ()
    more_joints: tuple[JointParams, ...] = ()
    ground: GroundParams = LEVEL

    def __post_init__(self):
        st = self.structure
        two = st.jointed
        if two and (self.rear is None or self.joint is None):
            raise ValueError(f"layout {self.layout!r} needs [rear] and [joint]")
        if not two and (self.rear is not None or self.joint is not None):
            raise ValueError(f"layout {self.layout!r} takes no [rear] or [joint]")
        if len(self.inner) != max(0, len(st.units) - 2):
            raise ValueError(f"layout {self.layout!r} has {max(0, len(st.units) - 2)} inner "
                             f"units ({', '.join(st.units[1:-1]) or 'none'}), not "
                             f"{len(self.inner)}")
        if len(self.more_joints) != max(0, len(st.joints) - 1):
            raise ValueError(f"layout {self.layout!r} has {len(st.joints)} joints, not "
                             f"{len(self.more_joints) + (self.joint is not None)}")
        if not 0.0 < self.torque_split < 1.0:
            raise ValueError(f"torque_split = {self.torque_split!r} must lie in (0, 1)")
        if self.inter_unit == "split":
            if (len(st.units) != 2 or self.front.drive != "differential"
                    or self.unit(st.units[1]).drive != "differential"):
                raise ValueError(
                    "inter_unit = 'split' needs two units both with drive = 'differential'"
                )
        if self.front.drive == "free":
            raise ValueError("front.drive = 'free' is not allowed: the front unit must be driven")
        for u in self.units:
            if self.terrain.is_soil and self.unit(u).track_width is None:
                raise ValueError(f"{u}.track_width: needed by terrain.model = 'soil', m")
            ff, w = self.unit(u).internal_friction, self.weight(u)
            if ff >= w:
                raise ValueError(f"{u}.internal_friction = {ff:g} N must be below the unit's "
                                 f"weight m g = {w:g} N")

    @property
    def structure(self) -> Structure:
        """The vehicle's structure: its units, joints and their kinds (:mod:`.structure`)."""
        return structure_of(self.layout)

    @property
    def units(self) -> tuple[str, ...]:
        """Names of the units, front to rear: ``("front",)``, ``("front", "rear")``, ..."""
        return self.structure.units

    def unit(self, name: str) -> UnitParams:
        """Return the parameters of unit ``name`` (``front``, ``rear``, ...)."""
        units = self.units
        if name not in units:
            raise ValueError(f"layout {self.layout!r} has no {name} unit")
        k = units.index(name)
        unit = self.front if k == 0 else self.rear if k == len(units) - 1 else self.inner[k - 1]
        assert unit is not None  # __post_init__ checked the chain
        return unit

    def with_unit(self, name: str, unit: UnitParams) -> Vehicle:
        """The vehicle with unit ``name``'s parameters replaced by ``unit``."""
        self.unit(name)  # a unit of the structure
        units = self.units
        k = units.index(name)
        if k == 0:
            return dataclasses.replace(self, front=unit)
        if k == len(units) - 1:
            return dataclasses.replace(self, rear=unit)
        inner = list(self.inner)
        inner[k - 1] = unit
        return dataclasses.replace(self, inner=tuple(inner))

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The joints' parameter sections, front to rear (``joint``, ``joint2``, ...)."""
        return tuple(j.name for j in self.structure.joints)

    def joint_params(self, name: str) -> JointParams:
        """The parameters of joint ``name`` (its section: ``joint``, ``joint2``, ...)."""
        names = self.joint_names
        if name not in names:
            raise ValueError(f"layout {self.layout!r} has no joint {name!r}")
        k = names.index(name)
        jp = self.joint if k == 0 else self.more_joints[k - 1]
        assert jp is not None
        return jp

    def with_joint(self, name: str, params: JointParams) -> Vehicle:
        """The vehicle with joint ``name``'s parameters replaced by ``params``."""
        self.joint_params(name)  # a joint of the structure
        k = self.joint_names.index(name)
        if k == 0:
            return dataclasses.replace(self, joint=params)
        more = list(self.more_joints)
        more[k - 1] = params
        return dataclasses.replace(self, more_joints=tuple(more))

    @property
    def hinge(self) -> JointParams:
        """The (first) joint's parameters; ValueError for a layout without a joint."""
        if self.joint is None:
            raise ValueError(f"layout {self.layout!r} has no joint")
        return self.joint

    def weight(self, name: str) -> float:
        """G = m g of unit ``name``, N."""
        return self.unit(name).mass * self.terrain.gravity

    @property
    def total_weight(self) -> float:
        """Sum of the unit weights, N."""
        return sum(self.weight(u) for u in self.units)


#: The units of each layout (its structure's).
UNITS: dict[str, tuple[str, ...]] = {n: s.units for n, s in STRUCTURES.items()}


# --- presets (docs/model.md section 8) ---------------------------------------------------

#: Named parameter sets, section -> key -> value. Keys missing here take the dataclass
#: defaults. ``ASSUMED`` lists the values the paper does not give.
PRESETS: dict[str, dict[str, dict[str, float]]] = {
    "full_size": {  # Table 1 of the paper
        "unit": {"contact_length": 3.12, "tread": 1.68, "mass": 5450.0, "cg_height": 0.88,
                 "road_wheels": 5, "track_width": 0.62},
        "joint": {"front_to_joint": 3.12, "joint_to_rear": 3.12, "height": 0.60,
                  "servo_time_constant": 0.05},
        "terrain": {"mu0": 0.70, "slip_constant": 15.0, "rolling_resistance": 0.03,
                    "gravity": 9.81},
    },
    "scale_model": {  # Table 2 of the paper
        "unit": {"contact_length": 0.43, "tread": 0.29, "mass": 55.5, "cg_height": 0.11,
                 "road_wheels": 5, "track_width": 0.10},
        "joint": {"front_to_joint": 0.54, "joint_to_rear": 0.54, "height": 0.08,
                  "servo_time_constant": 0.05},
        "terrain": {"mu0": 0.80, "slip_constant": 15.0, "rolling_resistance": 0.03,
                    "gravity": 9.81},
    },
}

#: Parameters of the presets that the paper does not give (docs/model.md section 8, marked *).
ASSUMED: tuple[str, ...] = (
    "front.yaw_inertia", "rear.yaw_inertia", "front.internal_friction",
    "rear.internal_friction", "joint.height", "joint.servo_time_constant",
    "joint.articulation_limit", "terrain.mu0", "front.track_width", "rear.track_width",
    "terrain.slip_constant", "terrain.rolling_resistance",
)

#: Default drive per layout and unit (docs/model.md section 6; its structure's).
DEFAULT_DRIVE: dict[str, dict[str, str]] = {n: s.default_drive for n, s in STRUCTURES.items()}


def preset_sections(preset: str, layout: str) -> dict[str, dict]:
    """Return the preset as plain section dictionaries for ``layout``.

    Parameters
    ----------
    preset : {"full_size", "scale_model"}
        Name of the parameter set.
    layout : {"articulated", "coupled", "single"}
        Layout, which sets the sections and the default drives.

    Returns
    -------
    dict
        Sections ``front``, ``rear`` (two-unit layouts), ``joint`` (two-unit layouts),
        ``terrain`` and ``smoothing``, each a dict of keys to values.
    """
    if preset not in PRESETS:
        raise ValueError(f"preset = {preset!r}: allowed are {', '.join(PRESETS)}")
    st = structure_of(layout)
    data = PRESETS[preset]
    out: dict[str, dict] = {}
    for unit, drive in st.default_drive.items():
        out[unit] = dict(data["unit"], drive=drive)
    for j in st.joints:  # every joint of a chain the preset's joint (an assumption beyond two)
        out[j.name] = dict(data["joint"])
    out["terrain"] = dict(data["terrain"])
    out["smoothing"] = {}
    return out


def vehicle_from_preset(preset: str, layout: str, **overrides: dict) -> Vehicle:
    """Build a :class:`Vehicle` from a preset with per-section overrides.

    Parameters
    ----------
    preset : str
        "full_size" or "scale_model".
    layout : str
        "articulated", "coupled" or "single".
    **overrides : dict
        Section name -> {key: value}, e.g. ``front={"mass": 60.0}``. The extra keys
        ``inter_unit`` and ``torque_split`` go in a section called ``vehicle``.
    """
    sections = preset_sections(preset, layout)
    vehicle_kw = dict(overrides.pop("vehicle", {}))
    for name, values in overrides.items():
        if name not in sections:
            raise ValueError(f"section [{name}] does not apply to layout {layout!r}")
        if name == "terrain":
            values = terrain_section(values)
        sections[name].update(values)
    return vehicle_from_sections(layout, sections, **vehicle_kw)


def vehicle_from_sections(layout: str, sections: dict, **vehicle_kw) -> Vehicle:
    """A :class:`Vehicle` of ``layout`` from its sections (unit and joint names -> keys).

    Parameters
    ----------
    layout : str
        A registered structure.
    sections : dict
        One table per unit (``front``, ``rear``, ...) and joint (``joint``, ...) of the
        structure, ``terrain`` and ``smoothing`` (SI values, as in scenario files).
    **vehicle_kw
        ``inter_unit``, ``torque_split``.
    """
    st = structure_of(layout)
    units = [UnitParams(**sections[u]) for u in st.units]
    joints = [JointParams(**sections[j.name]) for j in st.joints]
    return Vehicle(
        layout=layout,
        front=units[0],
        rear=units[-1] if len(units) > 1 else None,
        joint=joints[0] if joints else None,
        terrain=TerrainParams(**sections["terrain"]),
        smoothing=SmoothingParams(**sections.get("smoothing", {})),
        inner=tuple(units[1:-1]),
        more_joints=tuple(joints[1:]),
        **vehicle_kw,
    )


def vehicle_with(vehicle: Vehicle, values: dict) -> Vehicle:
    """``vehicle`` with keys (scenario names) set to ``values``.

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle.
    values : dict
        Key -> value: ``front.mass``, ``joint.front_to_joint``, ``terrain.mu0``,
        ``drivetrain.torque_split``, ``ground.cross_slope``, ... (SI units, as in
        scenario files; the ground's slopes in deg, and a slope set makes the ground a
        plane even at zero, so that a sweep through zero keeps one model).
    """
    v = vehicle
    for key, value in values.items():
        section, _, leaf = key.partition(".")
        val: Any = float(value)
        if section in v.units:
            v = v.with_unit(section, dataclasses.replace(v.unit(section), **{leaf: val}))
        elif section in v.joint_names:
            v = v.with_joint(section, dataclasses.replace(v.joint_params(section),
                                                          **{leaf: val}))
        elif section == "drivetrain":
            v = dataclasses.replace(v, **{leaf: val})
        elif section == "ground":  # a slope set, zero included, is a plane's (one model)
            v = dataclasses.replace(v, ground=dataclasses.replace(v.ground, plane=True,
                                                                  **{leaf: val}))
        else:
            v = dataclasses.replace(v, **{section: dataclasses.replace(getattr(v, section),
                                                                       **{leaf: val})})
    return v
