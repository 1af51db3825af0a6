"""Ground geometry: level ground, a plane of constant grade and cross slope, or a height map.

The vehicle moves in plane motion on the local tangent plane of the ground
(docs/model.md section 4a). Its coordinates (X, Y) are distances measured along the
ground, and the ground is described by its height h(X, Y) above a horizontal
reference, m, whose gradient ``s = (dh/dX, dh/dY)`` is the sine of the local slope
along each axis: ``|s| = sin(beta)`` at a local slope angle beta, so ``|s| < 1``.
Gravity then splits, per unit of mass, into ``-g s`` along the ground (the pull down
the slope) and ``g sqrt(1 - |s|^2) = g cos(beta)`` into it, and the potential energy
is ``m g h``: the power balance of docs/model.md section 7 holds exactly with it.

Three kinds, one :class:`GroundParams`:

- **level** (the default): no slope, the model of docs/model.md as it was, to the last
  bit (no parameter, no output is added);
- **plane**: a constant ``grade`` (the angle by which the ground's X axis rises, deg)
  and ``cross_slope`` (the angle by which its Y axis rises, deg); both are entries of
  the model's parameter vector (``ground.grade``, ``ground.cross_slope``), so one model
  serves every slope of a sweep. On a plane the coordinates along the ground are exact;
- **map**: a height map, the sum of analytic :class:`Feature` terms (a plane, a ramp, a
  ditch, a hummock) and an optional gridded :class:`HeightGrid` read from a CSV file and
  interpolated by CasADi's quintic B-spline (:data:`SPLINE_DEGREE`; smooth, so the
  optimiser can differentiate it). The map's numbers are part of the model's
  structure. On a curved ground the coordinates along the ground are those of the
  tangent plane developed flat: an approximation of the order of the ground's
  curvature times the vehicle's size, which the model leaves out (docs/model.md section 4a).
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import math
from pathlib import Path
from typing import Annotated, Any, Literal

import casadi as ca
import numpy as np
from pydantic import ConfigDict, Strict

__all__ = ["GroundParams", "Feature", "HeightGrid", "LEVEL", "FEATURE_KINDS",
           "read_height_grid", "ground_gradient", "ground_height", "MAX_SLOPE_DEG",
           "SPLINE_DEGREE"]

Real = Annotated[float, Strict()]
_STRICT = ConfigDict(extra="forbid")

#: Steepest local slope a ground may have, deg: the model needs a finite normal load.
MAX_SLOPE_DEG = 90.0

#: The analytic height terms of a map and the keys each takes (besides ``kind``).
FEATURE_KINDS: dict[str, tuple[str, ...]] = {
    "plane": ("angle", "direction"),
    "ramp": ("angle", "direction", "start", "transition"),
    "ditch": ("depth", "width", "position", "direction"),
    "hummock": ("height", "radius", "x", "y"),
}

#: The degree of a gridded map's interpolating B-spline, in both directions. Quintic, so
#: the height is four times continuously differentiable: the slope forces (the height's
#: gradient) are C3 and the model's Jacobian C2 across the knot lines. A cubic's third
#: derivative jumps at every knot line, and IDAS, whose BDF steps assume a smooth
#: right-hand side, took 1466 steps on the example map against the quintic's 836 (level
#: ground: 752; Fig. 6's run on ``examples/data/rolling_field.csv``,
#: ``benchmarks/bench_slopes.py``, the cubic's with this number set to 3).
SPLINE_DEGREE = 5

#: Each grid's fitted B-spline, by its digest (:meth:`HeightGrid.interpolant`).
_INTERPOLANTS: dict[str, ca.Function] = {}

# the steepest slope of a Gaussian term a exp(-(d / w)^2) is |a| / w sqrt(2) exp(-1/2)
_GAUSS_SLOPE = math.sqrt(2.0) * math.exp(-0.5)


@dataclasses.dataclass(frozen=True)
class Feature:
    """One analytic term of a height map, m (coordinates along the ground, m).

    Attributes
    ----------
    kind : {"plane", "ramp", "ditch", "hummock"}
        ``plane``: h = sin(angle) d, with d the distance along ``direction``;
        ``ramp``: level, then rising at ``angle`` along ``direction`` from ``start``,
        the slope growing smoothly over ``transition`` (a logistic in d);
        ``ditch``: a straight trough across ``direction``,
        h = -depth exp(-((d - position) / width)^2);
        ``hummock``: a round bump (a pit if ``height`` < 0) at (x, y),
        h = height exp(-(r / radius)^2).
    angle : float
        Slope angle of a plane or of the ramp's far side, deg, in (-90, 90).
    direction : float
        Direction (in the ground frame, counter-clockwise from X) in which the plane or
        the ramp rises and across which the ditch runs, deg.
    start : float
        Distance along ``direction`` from the origin at which the ramp's slope has
        reached half its angle, m.
    transition : float
        Length over which the ramp's slope grows (the logistic's scale), m, > 0.
    depth, width, position : float
        The ditch's depth (m, > 0), half-width (the Gaussian's e-folding distance, m,
        > 0) and distance of its bottom along ``direction`` from the origin (m).
    height, radius, x, y : float
        The hummock's height (m, nonzero), radius (m, > 0) and centre (m).
    """

    __pydantic_config__ = _STRICT

    kind: Literal["plane", "ramp", "ditch", "hummock"]
    angle: Real | None = None
    direction: Real | None = None
    start: Real | None = None
    transition: Real | None = None
    depth: Real | None = None
    width: Real | None = None
    position: Real | None = None
    height: Real | None = None
    radius: Real | None = None
    x: Real | None = None
    y: Real | None = None

    def __post_init__(self):
        if self.kind not in FEATURE_KINDS:
            raise ValueError(f"kind = {self.kind!r}: allowed are {', '.join(FEATURE_KINDS)}")
        own = FEATURE_KINDS[self.kind]
        for f in dataclasses.fields(self):
            if f.name == "kind":
                continue
            value = getattr(self, f.name)
            if f.name not in own and value is not None:
                raise ValueError(f"{f.name}: not read by kind = {self.kind!r} (it reads "
                                 f"{', '.join(own)})")
            if f.name in own and value is None and not (f.name == "transition"):
                raise ValueError(f"{f.name}: missing required key of kind = {self.kind!r}")
            if value is not None and not math.isfinite(value):
                raise ValueError(f"{f.name} = {value!r} must be a finite number")
        if self.kind in ("plane", "ramp") and not abs(self.angle) < MAX_SLOPE_DEG:
            raise ValueError(f"angle = {self.angle!r} must lie in (-90, 90) deg")
        if self.kind == "ramp" and self.transition is not None and not self.transition > 0:
            raise ValueError(f"transition = {self.transition!r} must be > 0 m")
        for name in ("width", "depth", "radius"):
            if name in own and not getattr(self, name) > 0:
                raise ValueError(f"{name} = {getattr(self, name)!r} must be > 0 m")
        if self.kind == "hummock" and self.height == 0:
            raise ValueError("height = 0: a hummock of no height does nothing")

    @property
    def ramp_transition(self) -> float:
        """The ramp's transition length, m (2 m when not given: an assumption)."""
        return 2.0 if self.transition is None else float(self.transition)

    def num(self, name: str) -> float:
        """The value of key ``name`` of this kind (given: checked when it was made)."""
        value = getattr(self, name)
        if value is None:  # pragma: no cover - __post_init__ requires the kind's keys
            raise ValueError(f"{name}: missing required key of kind = {self.kind!r}")
        return float(value)

    @property
    def max_slope(self) -> float:
        """The largest ``|grad h|`` of this term alone (the sine of its steepest slope)."""
        n = self.num
        if self.kind in ("plane", "ramp"):
            return abs(math.sin(math.radians(n("angle"))))
        if self.kind == "ditch":
            return n("depth") / n("width") * _GAUSS_SLOPE
        return abs(n("height")) / n("radius") * _GAUSS_SLOPE

    def height_at(self, X: Any, Y: Any) -> Any:
        """The term's height at (X, Y), m (CasADi symbols or numpy arrays)."""
        lib = ca if isinstance(X, (ca.SX, ca.MX)) else np
        n = self.num
        if self.kind == "hummock":
            return n("height") * lib.exp(-((X - n("x")) ** 2 + (Y - n("y")) ** 2)
                                         / n("radius") ** 2)
        a = math.radians(n("direction"))
        d = math.cos(a) * X + math.sin(a) * Y
        if self.kind == "plane":
            return math.sin(math.radians(n("angle"))) * d
        if self.kind == "ditch":
            return -n("depth") * lib.exp(-((d - n("position")) / n("width")) ** 2)
        w = self.ramp_transition
        t = (d - n("start")) / w
        # w softplus(t), written so that exp never overflows: log(1 + e^-|t|) + max(t, 0)
        soft = lib.log1p(lib.exp(-lib.fabs(t))) + lib.fmax(t, 0)
        return math.sin(math.radians(n("angle"))) * w * soft


@dataclasses.dataclass(frozen=True)
class HeightGrid:
    """A gridded height map, m, on a rectangular grid of ground coordinates, m.

    Attributes
    ----------
    x, y : tuple of float
        The grid's coordinates, strictly increasing, at least
        ``SPLINE_DEGREE + 1`` (6) each (the quintic B-spline's), m.
    heights : tuple of tuple of float
        ``heights[i][k]`` is the height at ``(x[k], y[i])``, m: one row per y.
    source : str
        Where it was read from (for messages).
    """

    x: tuple[float, ...]
    y: tuple[float, ...]
    heights: tuple[tuple[float, ...], ...]
    source: str = "<grid>"

    def __post_init__(self):
        for name in ("x", "y"):
            c = np.asarray(getattr(self, name), float)
            if c.size < SPLINE_DEGREE + 1:
                raise ValueError(f"{self.source}: {c.size} {name} values; a height map needs "
                                 f"at least {SPLINE_DEGREE + 1} in each direction (a quintic "
                                 f"spline)")
            if not np.all(np.isfinite(c)):
                raise ValueError(f"{self.source}: a {name} coordinate is not a finite number")
            if np.any(np.diff(c) <= 0):
                k = int(np.flatnonzero(np.diff(c) <= 0)[0])
                raise ValueError(f"{self.source}: {name} = {c[k]:g} then {c[k + 1]:g}: the "
                                 f"grid's {name} spacing must be > 0 (strictly increasing)")
        rows = [len(r) for r in self.heights]
        if len(rows) != len(self.y) or any(n != len(self.x) for n in rows):
            raise ValueError(f"{self.source}: ragged map: {len(self.y)} y values and "
                             f"{len(self.x)} x values need {len(self.y)} rows of "
                             f"{len(self.x)} heights")
        h = np.asarray(self.heights, float)
        if not np.all(np.isfinite(h)):
            i, k = np.argwhere(~np.isfinite(h))[0]
            raise ValueError(f"{self.source}: the height at x = {self.x[k]:g}, y = "
                             f"{self.y[i]:g} is not a finite number")

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(x min, x max, y min, y max), m."""
        return self.x[0], self.x[-1], self.y[0], self.y[-1]

    def digest(self) -> str:
        """A short hash of the grid's numbers (the model's structure names it)."""
        data = np.concatenate([np.asarray(self.x), np.asarray(self.y),
                               np.asarray(self.heights, float).ravel()])
        return hashlib.sha256(data.tobytes()).hexdigest()[:16]

    def interpolant(self) -> ca.Function:
        """CasADi's quintic B-spline through the grid, ``h([X, Y])`` (m).

        Fitted once per grid (the fit solves a linear system) and kept by its digest.
        """
        key = self.digest()
        if key not in _INTERPOLANTS:
            values = np.asarray(self.heights, float).T.ravel(order="F")  # x fastest
            _INTERPOLANTS[key] = ca.interpolant(f"height_{key}", "bspline",
                                                [list(self.x), list(self.y)],
                                                values.tolist(),
                                                {"degree": [SPLINE_DEGREE] * 2})
        return _INTERPOLANTS[key]

    def contains(self, X: Any, Y: Any) -> np.ndarray:
        """Whether each point (X, Y) lies on the map (arrays, m)."""
        x0, x1, y0, y1 = self.bounds
        X, Y = np.asarray(X, float), np.asarray(Y, float)
        return (X >= x0) & (X <= x1) & (Y >= y0) & (Y <= y1)


def read_height_grid(path: str | Path) -> HeightGrid:
    """Read a gridded height map from a CSV file.

    The first row holds the x coordinates after one leading cell (its text is free, for
    example ``y:x``); every following row holds one y coordinate and the heights along
    x at it. Coordinates and heights in m.

    Parameters
    ----------
    path : str or Path
        The CSV file.

    Raises
    ------
    ValueError
        The file is missing or unreadable, ragged, holds a value that is not a finite
        number, or its coordinates are not strictly increasing (one line naming it).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise ValueError(f"{path}: cannot read the height map ({err.strerror})") from None
    rows = [r for r in csv.reader(text.splitlines()) if r and any(c.strip() for c in r)]
    if len(rows) < 2:
        raise ValueError(f"{path}: a height map needs a row of x values and rows of heights")

    def num(cell: str, where: str) -> float:
        try:
            value = float(cell)
        except ValueError:
            raise ValueError(f"{path}: {where}: {cell.strip()!r} is not a number") from None
        if not math.isfinite(value):
            raise ValueError(f"{path}: {where}: {cell.strip()!r} is not a finite number")
        return value

    xs = tuple(num(c, f"row 1, column {k + 2}") for k, c in enumerate(rows[0][1:]))
    ys, hs = [], []
    for i, r in enumerate(rows[1:], start=2):
        if len(r) != len(xs) + 1:
            raise ValueError(f"{path}: ragged map: row {i} has {len(r) - 1} heights, the "
                             f"first row {len(xs)} x values")
        ys.append(num(r[0], f"row {i}, column 1"))
        hs.append(tuple(num(c, f"row {i}, column {k + 2}") for k, c in enumerate(r[1:])))
    return HeightGrid(x=xs, y=tuple(ys), heights=tuple(hs), source=str(path))


@dataclasses.dataclass(frozen=True)
class GroundParams:
    """The ground's geometry (see the module docstring).

    Attributes
    ----------
    grade : float
        Angle by which the ground's X axis rises, deg, in (-90, 90): a plane's grade
        (a climb for a vehicle heading along +X when > 0). 20 % is atan(0.2) = 11.31 deg.
    cross_slope : float
        Angle by which the ground's Y axis rises, deg, in (-90, 90): a plane's side slope
        for a vehicle heading along X (> 0: the ground falls to its right).
    features : tuple of Feature
        The analytic terms of a height map.
    grid : HeightGrid or None
        A gridded height map added to the features.
    plane : bool
        A plane even where both slopes are zero (its model, with the outputs of
        docs/model.md section 4a, the same numbers as level ground's): so that a sweep of
        the slopes through zero keeps one model and its outputs. A scenario's ``[ground]``
        with ``grade`` or ``cross_slope`` sets it. False: level ground when both are 0.
    """

    __pydantic_config__ = _STRICT

    grade: Real = 0.0
    cross_slope: Real = 0.0
    features: tuple[Feature, ...] = ()
    grid: HeightGrid | None = None
    plane: bool = False

    def __post_init__(self):
        for name in ("grade", "cross_slope"):
            value = getattr(self, name)
            if not (math.isfinite(value) and abs(value) < MAX_SLOPE_DEG):
                raise ValueError(f"{name} = {value!r} must lie in (-90, 90) deg")
        sg, sc = (math.sin(math.radians(a)) for a in (self.grade, self.cross_slope))
        if sg**2 + sc**2 >= 1:
            raise ValueError(f"grade = {self.grade!r} and cross_slope = {self.cross_slope!r} "
                             "deg make a plane of 90 deg or steeper (sin^2 grade + sin^2 "
                             "cross_slope must be below 1)")
        mapped = bool(self.features) or self.grid is not None
        if mapped and (self.grade or self.cross_slope or self.plane):
            name = "grade" if self.grade else "cross_slope" if self.cross_slope else "plane"
            raise ValueError(f"{name}: a plane's key on a ground with a height map; give the "
                             "plane as a feature of kind 'plane' instead")
        if self.features and sum(f.max_slope for f in self.features) >= 1:
            raise ValueError("features: their slopes together may reach 90 deg (the sum of "
                             "each feature's steepest sin(slope) is "
                             f"{sum(f.max_slope for f in self.features):.3g}, must be below 1)")

    @property
    def kind(self) -> str:
        """``"level"``, ``"plane"`` or ``"map"``."""
        if self.features or self.grid is not None:
            return "map"
        return "plane" if (self.plane or self.grade or self.cross_slope) else "level"

    @property
    def is_level(self) -> bool:
        """Whether the ground is level (the model of docs/model.md without section 4a)."""
        return self.kind == "level"

    @property
    def key(self) -> tuple:
        """What of the ground a model is built for: its kind and a map's numbers."""
        if self.kind != "map":
            return (self.kind,)
        feats = tuple(dataclasses.astuple(f) for f in self.features)
        return ("map", feats, self.grid.digest() if self.grid is not None else None)

    def height(self, X: Any, Y: Any) -> np.ndarray:
        """The ground's height at (X, Y), m (numpy; a plane's from its grade and slope)."""
        X, Y = np.asarray(X, float), np.asarray(Y, float)
        if self.kind == "plane":
            return (math.sin(math.radians(self.grade)) * X
                    + math.sin(math.radians(self.cross_slope)) * Y)
        h = np.zeros(np.broadcast(X, Y).shape)
        for f in self.features:
            h = h + f.height_at(X, Y)
        if self.grid is not None:
            fn = self.grid.interpolant()
            pts = np.vstack([np.ravel(X * np.ones_like(h)), np.ravel(Y * np.ones_like(h))])
            h = h + np.asarray(fn(pts)).reshape(h.shape)
        return h

    def gradient(self, X: Any, Y: Any) -> tuple[np.ndarray, np.ndarray]:
        """(dh/dX, dh/dY) at the points (X, Y) (numpy arrays; the sines of the slope)."""
        X, Y = np.broadcast_arrays(np.asarray(X, float), np.asarray(Y, float))
        if self.is_level:
            return np.zeros(X.shape), np.zeros(X.shape)
        P = ca.SX.sym("P", 2)
        fn = ca.Function("grad", [P], [ca.vertcat(*ground_gradient(self, P[0], P[1]))])
        out = np.asarray(fn.map(X.size)(np.vstack([X.ravel(), Y.ravel()])))
        return out[0].reshape(X.shape), out[1].reshape(X.shape)

    def contains(self, X: Any, Y: Any) -> np.ndarray:
        """Whether each point lies on the ground (off a gridded map's edge: False)."""
        X, Y = np.asarray(X, float), np.asarray(Y, float)
        if self.grid is None:
            return np.ones(np.broadcast(X, Y).shape, bool)
        return self.grid.contains(X, Y)


#: Level ground, the default.
LEVEL = GroundParams()


def ground_height(ground: GroundParams, X: Any, Y: Any, grade: Any = None,
                  cross: Any = None) -> Any:
    """The height h(X, Y) (m) as a CasADi expression of the position (m).

    Parameters
    ----------
    ground : GroundParams
        The ground (not level).
    X, Y : casadi.SX
        The position along the ground, m.
    grade, cross : casadi.SX, optional
        A plane's grade and cross slope, deg (the model's parameters); the plane's own
        values when not given.
    """
    if ground.kind == "plane":
        g = ground.grade if grade is None else grade
        c = ground.cross_slope if cross is None else cross
        return ca.sin(g * (math.pi / 180)) * X + ca.sin(c * (math.pi / 180)) * Y
    h = 0
    for f in ground.features:
        h = h + f.height_at(X, Y)
    if ground.grid is not None:
        h = h + ground.grid.interpolant()(ca.vertcat(X, Y))
    return h


def ground_gradient(ground: GroundParams, X: Any, Y: Any, grade: Any = None,
                    cross: Any = None) -> tuple[Any, Any]:
    """The gradient (dh/dX, dh/dY) at (X, Y): the sines of the slope along X and Y.

    Parameters as :func:`ground_height`. A plane's is constant: (sin grade, sin cross).
    """
    if ground.kind == "plane":
        g = ground.grade if grade is None else grade
        c = ground.cross_slope if cross is None else cross
        return ca.sin(g * (math.pi / 180)), ca.sin(c * (math.pi / 180))
    P = ca.SX.sym("P", 2)
    h = ground_height(ground, P[0], P[1])
    grad = ca.Function("ground_gradient", [P], [ca.gradient(h, P)])
    out = grad(ca.vertcat(X, Y))
    return out[0], out[1]
