"""From a scenario's ``[path]`` and ``[ocp]`` tables to an optimal steering problem.

``[path]`` (lengths in m, angles in deg):

- ``kind = "straight"``: ``length``;
- ``kind = "arc"``: ``radius``, ``angle``, optional ``lead_in``, ``transition``,
  ``lead_out``;
- ``kind = "turn90"`` or ``"uturn"``: ``radius``, optional ``direction`` ("left" or
  "right"), ``lead_in``, ``lead_out`` (default 5 m each), ``transition`` (clothoid
  length, default radius / 3);
- ``kind = "lane_change"``: ``offset``, ``length``, optional ``lead_in``, ``lead_out``;
- ``kind = "segments"``: ``segments = [{kind = "straight", length = ...}, {kind =
  "arc", radius = ..., angle = ...}, {kind = "clothoid", length = ..., k0 = ..., k1 =
  ...}]``;
- ``kind = "waypoints"``: ``points = [[x, y], ...]``, optional ``smoothing``.

``[ocp]``: ``objective`` (a term name or a table of weights, terms ``slip``,
``torque``, ``steering``, ``time``), ``tolerance`` (m; default 0.1 full size, 0.02
scale model), ``zeta_max`` (deg, 45), ``rate_max`` (deg/s, 10), ``free_bias``
(false), ``bias_max`` (0.2), ``free_speed`` (false), ``speed_min``/``speed_max``
(m/s, default 0.5 and 1.5 times ``speed``), ``regularization`` (1e-3), ``intervals``
(N, 100), ``substeps`` (Radau steps per interval, 1), ``solver`` ("ipopt" or
"fatrop"), ``lookahead`` and ``gain`` of the baseline controller.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import pydantic
from pydantic import BaseModel, ConfigDict, Field, Strict

from ocp.path import Path, path_from_spec
from ocp.problem import Problem
from ocp.transcription import MultipleShooting

from .errors import ScenarioError, did_you_mean
from .loader import Scenario

__all__ = ["PathSpec", "OcpSpec", "problem_from_scenario"]

Pos = Annotated[float, Strict(), Field(gt=0, allow_inf_nan=False)]
NonNeg = Annotated[float, Strict(), Field(ge=0, allow_inf_nan=False)]
Real = Annotated[float, Strict(), Field(allow_inf_nan=False)]
_F = ConfigDict(extra="forbid")


class Segment(BaseModel):
    """One piece of a ``segments`` path."""

    model_config = _F
    kind: Literal["straight", "arc", "clothoid"]
    length: Pos | None = None
    radius: Pos | None = None
    angle: Real | None = None
    k0: Real | None = None
    k1: Real | None = None


class PathSpec(BaseModel):
    """``[path]`` of a scenario (see the module docstring)."""

    model_config = _F
    kind: Literal["straight", "arc", "turn90", "uturn", "lane_change", "segments",
                  "waypoints"]
    length: Pos | None = None
    radius: Pos | None = None
    angle: Real | None = None
    offset: Real | None = None
    direction: Literal["left", "right"] = "left"
    lead_in: NonNeg | None = None
    lead_out: NonNeg | None = None
    transition: NonNeg | None = None
    segments: list[Segment] | None = None
    points: list[list[Real]] | None = None
    smoothing: NonNeg = 0.0


_REQUIRED = {"straight": ("length",), "arc": ("radius", "angle"), "turn90": ("radius",),
             "uturn": ("radius",), "lane_change": ("offset", "length"),
             "segments": ("segments",), "waypoints": ("points",)}


class OcpSpec(BaseModel):
    """``[ocp]`` of a scenario (see the module docstring)."""

    model_config = _F
    objective: Literal["slip", "torque", "steering", "time"] | dict[str, NonNeg] = "slip"
    tolerance: Pos | None = None
    zeta_max: Pos = 45.0
    rate_max: Pos = 10.0
    free_bias: bool = False
    bias_max: Annotated[float, Strict(), Field(gt=0, lt=1)] = 0.2
    free_speed: bool = False
    speed_min: Pos | None = None
    speed_max: Pos | None = None
    regularization: NonNeg = 1e-3
    intervals: Annotated[int, Strict(), Field(ge=2, le=2000)] = 100
    substeps: Annotated[int, Strict(), Field(ge=1, le=10)] = 1
    solver: Literal["ipopt", "fatrop"] = "ipopt"
    lookahead: Pos | None = None
    gain: Pos = 5.0


def _fmt(err: pydantic.ValidationError, section: str, model) -> str:
    e = err.errors()[0]
    key = ".".join([section, *(str(p) for p in e["loc"])])
    if e["type"] == "extra_forbidden":
        leaf = str(e["loc"][-1])
        allowed = model.model_fields if len(e["loc"]) == 1 else Segment.model_fields
        return f"{key}: unknown key{did_you_mean(leaf, allowed)}"
    if e["type"] == "missing":
        return f"{key}: missing required key"
    return f"{key}: {e['msg']}, got {e.get('input')!r}"


def problem_from_scenario(s: Scenario):
    """Validate ``[path]`` and ``[ocp]``; return (Problem, MultipleShooting, OcpSpec).

    Raises
    ------
    ScenarioError
        One line naming the offending key.
    """
    src = s.source
    if s.doc.path is None:
        raise ScenarioError(f"{src}: path: missing required table [path]")
    try:
        ps = PathSpec.model_validate(s.doc.path)
    except pydantic.ValidationError as err:
        raise ScenarioError(f"{src}: {_fmt(err, 'path', PathSpec)}") from None
    for key in _REQUIRED[ps.kind]:
        if getattr(ps, key) is None:
            raise ScenarioError(f"{src}: path.{key}: missing required key for kind "
                                f"{ps.kind!r}")
    try:
        os_ = OcpSpec.model_validate(s.doc.ocp or {})
    except pydantic.ValidationError as err:
        raise ScenarioError(f"{src}: {_fmt(err, 'ocp', OcpSpec)}") from None
    if s.doc.layout != "articulated":
        raise ScenarioError(f"{src}: layout: optimal steering needs 'articulated', got "
                            f"{s.doc.layout!r}")
    spec = ps.model_dump(exclude_none=True)
    if ps.segments is not None:
        spec["segments"] = [seg.model_dump(exclude_none=True) for seg in ps.segments]
    try:
        path: Path = path_from_spec(spec)
    except (ValueError, KeyError) as err:
        raise ScenarioError(f"{src}: path: {err}") from None
    objective = {os_.objective: 1.0} if isinstance(os_.objective, str) else os_.objective
    tol = os_.tolerance if os_.tolerance is not None else (
        0.02 if s.doc.preset == "scale_model" else 0.1)
    try:
        pr = Problem(vehicle=s.vehicle, path=path, speed=s.doc.speed, objective=objective,
                     regularization=os_.regularization, tolerance=tol,
                     zeta_max=math.radians(os_.zeta_max), rate_max=math.radians(os_.rate_max),
                     free_bias=os_.free_bias, bias_max=os_.bias_max,
                     free_speed=os_.free_speed,
                     speed_bounds=(os_.speed_min or 0.5 * s.doc.speed,
                                   os_.speed_max or 1.5 * s.doc.speed))
    except ValueError as err:
        raise ScenarioError(f"{src}: ocp: {err}") from None
    return pr, MultipleShooting(os_.intervals, os_.substeps), os_
