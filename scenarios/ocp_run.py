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

Every length is at most 5 km and the path at most 10 km (:data:`OCP_LIMITS`); a path
the vehicle cannot turn, or one tighter than the corridor, is refused before any work
(:func:`ocp.problem.check_reach`).

``[design]`` (co-design): scenario keys with ``[min, max]``, e.g. ``"front.bias" =
[-0.1, 0.1]`` or ``"drivetrain.torque_split" = [0.3, 0.7]`` (with ``inter_unit =
"split"``): static NLP variables optimised together with the steering.

``[ocp]``: ``objective`` (a term name or a table of weights, terms ``slip``,
``torque``, ``steering``, ``time``), ``tolerance`` (m; default 0.1 full size, 0.02
scale model), ``zeta_max`` (deg, 45), ``rate_max`` (deg/s, 10) (every joint's; a
table ``[ocp.joints.<joint>]`` with ``zeta_max`` and, on a servo joint, ``rate_max``
gives one joint of a train its own), ``free_bias``
(false), ``bias_max`` (0.2), ``free_speed`` (false), ``speed_min``/``speed_max``
(m/s, default 0.5 and 1.5 times ``speed``), ``regularization`` (1e-3), ``intervals``
(N, 100), ``substeps`` (Radau steps per interval, 1), ``solver`` ("ipopt" or
"fatrop"), ``terminal`` ("free" or "on_path": lateral offset and heading error zero
at the end), ``eps_max`` (3) and ``eps_rate_max`` (1/s, 0.5) for skid steering (single,
coupled), ``hitch_max`` (deg, 60) for the coupled layout, ``max_iter`` and
``max_wall_time`` (s) of each solver attempt (defaults
:data:`ocp.solver.MAX_ITER`, :data:`ocp.solver.MAX_WALL_TIME`), ``lookahead`` and
``gain`` of the baseline controller, ``compile`` (true: IPOPT's derivatives through
compiled stage code cached on disk, :mod:`ocp.compiled`), ``baseline`` (run the
baseline controller: the initial guess and the reference; default true, always true in
a comparison; false starts from the kinematic guess and reports no baseline).

``[[ocp.patches]]`` (known ground, at most 100): ``start`` and ``end`` (the front CG's
arc length, m) and terrain keys of the vehicle's terrain model with their values
inside, e.g. ``{start = 8.0, end = 16.0, "terrain.mu0" = 0.45}``: the optimiser, the
baseline run and the re-simulation drive on it (:attr:`ocp.problem.Problem.patches`).
Closed-loop runs refuse it (their ground is ``[[disturbance.patches]]``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Annotated, Any, Literal

import pydantic
from pydantic import BaseModel, ConfigDict, Field, Strict

from atvsteer.ocp.baseline import PurePursuit
from atvsteer.ocp.disturbance import Patch
from atvsteer.ocp.layouts import (
    LAYOUT_OPTIONS,
    ArticulationOptions,
    CoupledOptions,
    get_layout,
    option_owners,
)
from atvsteer.ocp.options import MAX_ITER, MAX_WALL_TIME, SolveOptions
from atvsteer.ocp.path import PATH_KEYS, SEGMENT_KEYS, Path, path_from_spec
from atvsteer.ocp.problem import OBJECTIVES, PathReachError, Problem, check_reach, open_loop_only
from atvsteer.ocp.transcription import MultipleShooting

from .errors import ScenarioError, validation_line
from .loader import Scenario

__all__ = ["PathSpec", "OcpSpec", "problem_from_scenario", "solve_options", "run_optimize",
           "run_replay",
           "OCP_LIMITS", "patch_from_table", "refuse_ground",
           "OPTION_KEYS", "layout_keys", "foreign_keys"]

#: Limits on the size of an optimal-steering run, checked before any work: lengths and
#: radii of a path (m), its length, its driving time at the scenario's speed (the
#: baseline controller drives it in steps of 0.05 s), and the Radau steps of the NLP
#: (intervals x substeps; a solve at 1000 takes minutes on 2 cores).
OCP_LIMITS = {"length_m": 5000.0, "path_length_m": 10000.0, "drive_time_s": 1000.0,
              "stages": 1000, "segments": 1000, "waypoints": 5000, "angle_deg": 3600.0,
              "patches": 100}

Pos = Annotated[float, Strict(), Field(gt=0, allow_inf_nan=False)]
Length = Annotated[float, Strict(), Field(gt=0, le=OCP_LIMITS["length_m"], allow_inf_nan=False)]
NonNegLength = Annotated[float, Strict(), Field(ge=0, le=OCP_LIMITS["length_m"],
                                                allow_inf_nan=False)]
NonNeg = Annotated[float, Strict(), Field(ge=0, allow_inf_nan=False)]
Real = Annotated[float, Strict(), Field(allow_inf_nan=False)]
Angle = Annotated[float, Strict(), Field(ge=-OCP_LIMITS["angle_deg"], le=OCP_LIMITS["angle_deg"],
                                         allow_inf_nan=False)]
Curvature = Annotated[float, Strict(), Field(ge=-1e3, le=1e3, allow_inf_nan=False)]
Coord = Annotated[float, Strict(), Field(ge=-1e5, le=1e5, allow_inf_nan=False)]
_F = ConfigDict(extra="forbid")


class Segment(BaseModel):
    """One piece of a ``segments`` path."""

    model_config = _F
    kind: Literal["straight", "arc", "clothoid"]
    length: Length | None = None
    radius: Length | None = None
    angle: Angle | None = None
    k0: Curvature | None = None
    k1: Curvature | None = None


class PathSpec(BaseModel):
    """``[path]`` of a scenario (see the module docstring)."""

    model_config = _F
    kind: Literal["straight", "arc", "turn90", "uturn", "lane_change", "segments",
                  "waypoints"]
    length: Length | None = None
    radius: Length | None = None
    angle: Angle | None = None
    offset: Annotated[float, Strict(), Field(ge=-OCP_LIMITS["length_m"],
                                             le=OCP_LIMITS["length_m"],
                                             allow_inf_nan=False)] | None = None
    direction: Literal["left", "right"] = "left"
    lead_in: NonNegLength | None = None
    lead_out: NonNegLength | None = None
    transition: NonNegLength | None = None
    segments: Annotated[list[Segment], Field(min_length=1,
                                             max_length=OCP_LIMITS["segments"])] | None = None
    points: Annotated[list[Annotated[list[Coord], Field(min_length=2, max_length=2)]],
                      Field(min_length=4, max_length=OCP_LIMITS["waypoints"])] | None = None
    smoothing: Annotated[float, Strict(), Field(ge=0, le=1e6, allow_inf_nan=False)] = 0.0


_REQUIRED = {"straight": ("length",), "arc": ("radius", "angle"), "turn90": ("radius",),
             "uturn": ("radius",), "lane_change": ("offset", "length"),
             "segments": ("segments",), "waypoints": ("points",)}


#: The library's defaults of the problem (written once, in :class:`ocp.problem.Problem`).
_DEFAULT: dict[str, Any] = {f.name: f.default for r in (Problem, ArticulationOptions,
                                                         CoupledOptions)
                            for f in dataclasses.fields(r)}


class _JointBounds(BaseModel):
    """``[ocp.joints.<joint>]``: one joint's own bounds (deg, deg/s)."""

    model_config = _F
    zeta_max: Annotated[float, Strict(), Field(gt=0, le=90.0, allow_inf_nan=False)] | None = \
        None
    rate_max: Annotated[float, Strict(), Field(gt=0, le=90.0, allow_inf_nan=False)] | None = \
        None


class OcpSpec(BaseModel):
    """``[ocp]`` of a scenario (see the module docstring)."""

    model_config = _F
    objective: Literal[tuple(OBJECTIVES)] | dict[  # type: ignore[valid-type]
        str, Annotated[float, Strict(), Field(ge=0, le=1e6, allow_inf_nan=False)]] = "slip"
    tolerance: Annotated[float, Strict(), Field(gt=0, le=100.0, allow_inf_nan=False)] \
        | None = None
    zeta_max: Annotated[float, Strict(), Field(gt=0, le=90.0, allow_inf_nan=False)] = \
        round(math.degrees(_DEFAULT["zeta_max"]), 9)
    rate_max: Annotated[float, Strict(), Field(gt=0, le=90.0, allow_inf_nan=False)] = \
        round(math.degrees(_DEFAULT["rate_max"]), 9)
    joints: dict[str, _JointBounds] = {}
    free_bias: bool = False
    bias_max: Annotated[float, Strict(), Field(gt=0, lt=1)] = _DEFAULT["bias_max"]
    free_speed: bool = False
    speed_min: Pos | None = None
    speed_max: Pos | None = None
    regularization: Annotated[float, Strict(), Field(ge=0, le=1e3, allow_inf_nan=False)] = \
        _DEFAULT["regularization"]
    intervals: Annotated[int, Strict(), Field(ge=2, le=2000)] = 100
    substeps: Annotated[int, Strict(), Field(ge=1, le=10)] = 1
    solver: Literal["ipopt", "fatrop"] = "ipopt"
    terminal: Literal["free", "on_path"] = "free"
    eps_max: Annotated[float, Strict(), Field(gt=1, le=10.0, allow_inf_nan=False)] = \
        _DEFAULT["eps_max"]
    eps_rate_max: Annotated[float, Strict(), Field(gt=0, le=100.0, allow_inf_nan=False)] = \
        _DEFAULT["eps_rate_max"]
    hitch_max: Annotated[float, Strict(), Field(gt=0, le=90.0, allow_inf_nan=False)] = \
        round(math.degrees(_DEFAULT["hitch_max"]), 9)
    max_iter: Annotated[int, Strict(), Field(ge=1, le=10000)] = MAX_ITER
    max_wall_time: Annotated[float, Strict(), Field(gt=0, le=86400.0,
                                                    allow_inf_nan=False)] = MAX_WALL_TIME
    lookahead: Annotated[float, Strict(), Field(gt=0, le=OCP_LIMITS["length_m"],
                                                allow_inf_nan=False)] | None = None
    gain: Annotated[float, Strict(), Field(gt=0, le=100.0, allow_inf_nan=False)] = \
        PurePursuit.gain
    compile: bool = True
    baseline: bool | None = None
    patches: Annotated[list[dict], Field(max_length=OCP_LIMITS["patches"])] = []
    max_load_transfer: Annotated[float, Strict(), Field(gt=0, lt=1, allow_inf_nan=False)] \
        | None = None


#: The ``[ocp]`` keys of each layout option of :class:`ocp.problem.Problem` (the layouts
#: declare which options they take: :attr:`ocp.layouts.LayoutSpec.options`).
OPTION_KEYS = {"zeta_max": ("zeta_max",), "rate_max": ("rate_max",),
               "joint_bounds": ("joints",),
               "free_bias": ("free_bias",), "bias_max": ("bias_max",),
               "free_speed": ("free_speed",), "speed_bounds": ("speed_min", "speed_max"),
               "eps_max": ("eps_max",), "eps_rate_max": ("eps_rate_max",),
               "hitch_max": ("hitch_max",)}


def layout_keys(layout: str) -> tuple[str, ...]:
    """The layout-specific ``[ocp]`` keys that ``layout`` accepts."""
    return tuple(k for o in get_layout(layout).option_names for k in OPTION_KEYS[o])


def foreign_keys(layout: str, table: dict) -> list[str]:
    """The keys of ``table`` (an ``[ocp]`` table) that belong to other layouts only."""
    own = set(layout_keys(layout))
    return [k for o in LAYOUT_OPTIONS for k in OPTION_KEYS[o] if k in table and k not in own]


def _layout_options(os_: OcpSpec, layout: str, speed: float):
    """The options record of ``layout`` from the table (SI units; ``Problem.options``)."""
    values = {"zeta_max": math.radians(os_.zeta_max), "rate_max": math.radians(os_.rate_max),
              "joint_bounds": {name: {k: math.radians(v) for k, v in b.model_dump().items()
                                      if v is not None} for name, b in os_.joints.items()},
              "free_bias": os_.free_bias, "bias_max": os_.bias_max,
              "free_speed": os_.free_speed,
              "speed_bounds": (os_.speed_min or 0.5 * speed, os_.speed_max or 1.5 * speed),
              "eps_max": os_.eps_max, "eps_rate_max": os_.eps_rate_max,
              "hitch_max": math.radians(os_.hitch_max)}
    spec = get_layout(layout)
    return spec.options(**{o: values[o] for o in spec.option_names})


def solve_options(os_: OcpSpec) -> SolveOptions:
    """The :class:`~ocp.options.SolveOptions` of an ``[ocp]`` table: made once, here."""
    extra: dict[str, Any] = {} if os_.baseline is None else {"baseline": os_.baseline}
    return SolveOptions(solver=os_.solver, max_iter=os_.max_iter,
                        max_wall_time=os_.max_wall_time, compile=os_.compile,
                        controller=PurePursuit(lookahead=os_.lookahead, gain=os_.gain),
                        **extra)


def patch_from_table(raw: dict, where: str) -> Patch:
    """A :class:`~ocp.disturbance.Patch` from its table: ``start``, ``end`` (m), values.

    ``where`` names the table in the errors (``file: ocp.patches[0]``). Every value must
    be a finite number; which keys a patch may hold is checked by its user (the ground
    of :class:`~ocp.problem.Problem`, the plant of a disturbance).
    """
    missing = [k for k in ("start", "end") if k not in raw]
    if missing:
        raise ScenarioError(f"{where}.{missing[0]}: missing required key (the front CG's "
                            "arc length, m)")
    for k, v in raw.items():
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
            raise ScenarioError(f"{where}.{k} = {v!r}: must be a finite number")
    values = {k: v for k, v in raw.items() if k not in ("start", "end")}
    try:
        return Patch(float(raw["start"]), float(raw["end"]), dict(values))
    except ValueError as err:
        raise ScenarioError(f"{where}: {err}") from None


def _fmt(err: pydantic.ValidationError, section: str, model) -> str:
    return validation_line(err, section, lambda loc: model.model_fields if len(loc) == 1
                           else Segment.model_fields)


def problem_from_scenario(s: Scenario, check: bool = True):
    """Validate ``[path]`` and ``[ocp]``; return (Problem, MultipleShooting, SolveOptions).

    ``check`` also refuses a path beyond the vehicle's reach
    (:func:`ocp.problem.check_reach`); a comparison checks that itself, per layout.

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
    for key in sorted(ps.model_fields_set - {"kind"} - set(PATH_KEYS[ps.kind])):
        raise ScenarioError(f"{src}: path.{key}: not read by kind {ps.kind!r} (it reads "
                            f"{', '.join(PATH_KEYS[ps.kind])})")
    try:
        os_ = OcpSpec.model_validate(s.doc.ocp or {})
    except pydantic.ValidationError as err:
        raise ScenarioError(f"{src}: {_fmt(err, 'ocp', OcpSpec)}") from None
    given = os_.model_fields_set
    for key, needs, value in (("bias_max", "free_bias", os_.free_bias),
                              ("speed_min", "free_speed", os_.free_speed),
                              ("speed_max", "free_speed", os_.free_speed)):
        if key in given and not value:
            raise ScenarioError(f"{src}: ocp.{key}: acts with {needs} = true only (the "
                                f"controls are fixed otherwise)")
    if os_.baseline is False:
        for key in ("lookahead", "gain"):
            if key in given:
                raise ScenarioError(f"{src}: ocp.{key}: a setting of the baseline "
                                    "controller, which baseline = false does not run")
    layout = s.doc.layout
    foreign = foreign_keys(layout, s.doc.ocp or {})
    if foreign:
        key = foreign[0]
        owner = next(o for o, keys in OPTION_KEYS.items() if key in keys)
        own = layout_keys(layout)
        owners = option_owners(owner)
        raise ScenarioError(f"{src}: ocp.{key}: an option of the {' and '.join(owners)} "
                            f"layout{'s' if len(owners) > 1 else ''}, not of "
                            f"{layout!r} (its own: {', '.join(own) or 'none'})")
    for k, seg in enumerate(ps.segments or ()):
        for key in SEGMENT_KEYS[seg.kind]:
            if getattr(seg, key) is None:
                raise ScenarioError(f"{src}: path.segments.{k}.{key}: missing required key "
                                    f"for a {seg.kind!r} segment")
        for key in sorted(seg.model_fields_set - {"kind"} - set(SEGMENT_KEYS[seg.kind])):
            raise ScenarioError(f"{src}: path.segments.{k}.{key}: not read by a {seg.kind!r} "
                                f"segment (it reads {', '.join(SEGMENT_KEYS[seg.kind])})")
    spec = ps.model_dump(exclude_none=True)
    if ps.segments is not None:
        spec["segments"] = [seg.model_dump(exclude_none=True) for seg in ps.segments]
    try:
        path: Path = path_from_spec(spec)
    except (ValueError, KeyError) as err:
        raise ScenarioError(f"{src}: path: {err}") from None
    objective = {os_.objective: 1.0} if isinstance(os_.objective, str) else os_.objective
    if not any(w > 0 for w in objective.values()):
        raise ScenarioError(f"{src}: ocp.objective: every weight is 0; give at least one "
                            "term a weight > 0 (terms: slip, torque, steering, time)")
    L = s.vehicle.front.contact_length
    if not L <= path.length <= OCP_LIMITS["path_length_m"]:
        raise ScenarioError(f"{src}: path: length {path.length:.4g} m must lie in "
                            f"[{L:g}, {OCP_LIMITS['path_length_m']:g}] m (at least the "
                            "front unit's contact length)")
    slowest = (os_.speed_min or 0.5 * s.doc.speed) if os_.free_speed else s.doc.speed
    drive = path.length / slowest
    if drive > OCP_LIMITS["drive_time_s"]:
        raise ScenarioError(f"{src}: path: {path.length:.4g} m at {s.doc.speed:g} m/s takes "
                            f"{drive:.4g} s to drive, more than the limit of "
                            f"{OCP_LIMITS['drive_time_s']:g} s; shorten the path")
    stages = os_.intervals * os_.substeps
    if stages > OCP_LIMITS["stages"]:
        raise ScenarioError(f"{src}: ocp.intervals: {os_.intervals} intervals x "
                            f"{os_.substeps} substeps = {stages} Radau steps, more than the "
                            f"limit of {OCP_LIMITS['stages']}")
    own = get_layout(layout).option_names
    lim = math.degrees(s.vehicle.hinge.articulation_limit) if s.vehicle.joint else math.inf
    for key, what in (("hitch_max", "beyond the joint limit"), ("zeta_max", "beyond the joint "
                                                                "stop")):
        if key in own and getattr(os_, key) > lim:
            raise ScenarioError(f"{src}: ocp.{key} = {getattr(os_, key):g} deg is {what} "
                                f"(joint.articulation_limit = {lim:.4g} deg)")
    if "joint_bounds" in own:
        _check_joint_bounds(s, os_, src)
    tol = os_.tolerance if os_.tolerance is not None else (
        0.02 if s.doc.preset == "scale_model" else 0.1)
    ground = tuple(patch_from_table(raw, f"{src}: ocp.patches[{i}]")
                   for i, raw in enumerate(os_.patches))
    try:
        pr = Problem(vehicle=s.vehicle, path=path, speed=s.doc.speed, objective=objective,
                     regularization=os_.regularization, tolerance=tol,
                     terminal=os_.terminal, patches=ground,
                     max_load_transfer=os_.max_load_transfer,
                     design={k: tuple(v) for k, v in (s.doc.design or {}).items()},
                     options=_layout_options(os_, layout, s.doc.speed))
    except ValueError as err:
        msg = str(err)  # design.<key>: ..., patches[i]...: ... (ocp.patches), or an option
        where = "" if msg.startswith(("design.", "path: ")) else "ocp." if \
            msg.startswith("patches") else "ocp: "
        raise ScenarioError(f"{src}: {where}{err}") from None
    if pr.design and os_.solver != "ipopt":
        raise ScenarioError(f"{src}: ocp.solver: co-design ([design]) needs 'ipopt'")
    try:
        if check:
            check_reach(pr)
    except PathReachError as err:
        raise ScenarioError(f"{src}: path: {err}") from None
    return pr, MultipleShooting(os_.intervals, os_.substeps), solve_options(os_)


def _check_joint_bounds(s: Scenario, os_: OcpSpec, src: str) -> None:
    """``[ocp.joints.<joint>]``: a joint of the vehicle, its keys its kind's, within its stop."""
    structure = s.vehicle.structure
    names = [j.name for j in structure.joints]
    for name, b in os_.joints.items():
        if name not in names:
            raise ScenarioError(f"{src}: ocp.joints.{name}: the {s.vehicle.layout} vehicle "
                                f"has no such joint (it has {', '.join(names) or 'none'})")
        if not b.model_fields_set:
            raise ScenarioError(f"{src}: ocp.joints.{name}: give zeta_max or rate_max")
        joint = structure.joint(name)
        if b.rate_max is not None and not joint.servo:
            raise ScenarioError(f"{src}: ocp.joints.{name}.rate_max: {name} is a free joint "
                                "(a tow pin): no rate to command")
        lim = math.degrees(s.vehicle.joint_params(name).articulation_limit)
        if b.zeta_max is not None and b.zeta_max > lim:
            raise ScenarioError(f"{src}: ocp.joints.{name}.zeta_max = {b.zeta_max:g} deg is "
                                f"beyond the joint stop ({name}.articulation_limit = "
                                f"{lim:.4g} deg)")


def refuse_ground(problem: Problem, src: str) -> None:
    """A closed-loop command's check for ``[[ocp.patches]]``, before any work.

    The library's check (:func:`~ocp.problem.open_loop_only`), in the scenario's words.
    """
    try:
        open_loop_only(problem, "closed loop")
    except ValueError:
        raise ScenarioError(f"{src}: ocp.patches: known ground is for open-loop runs "
                            "(optimize, compare, replay, study); give a closed loop's "
                            "ground as [[disturbance.patches]]") from None


def run_optimize(s: Scenario, progress=None):
    """``atvsteer optimize``'s run: (Problem, MultipleShooting, OcpResult) of a scenario.

    The command, ``reproduce`` and the co-design call this; the solve gets the
    scenario's :class:`~ocp.options.SolveOptions` whole. Raises
    :class:`~ocp.solver.BaselineError` when the baseline cannot drive the path.
    """
    from atvsteer.ocp.solver import solve

    from .loader import refuse_unread

    refuse_unread(s, "optimize")
    problem, transcription, options = problem_from_scenario(s)
    return problem, transcription, solve(problem, transcription, options, progress=progress)


def run_replay(folder):
    """``atvsteer replay``'s run: a solution folder's node controls played back.

    ``folder`` holds ``scenario.json`` (the scenario as a dict; written by ``optimize``
    and by ``compare`` per layout) and ``solution.csv``. Returns (Scenario, Problem,
    node columns, the replayed run: :func:`ocp.solver.replay`, the re-simulation's
    integrator and steps).

    Raises
    ------
    ScenarioError
        A missing or unreadable file, an invalid scenario, or a solution that is not one
        of that scenario (:func:`ocp.solver.read_solution`); one line naming the file.
    """
    import json
    from pathlib import Path

    from atvsteer.dynamics.io import TableError
    from atvsteer.dynamics.model import build_model
    from atvsteer.ocp.solver import RESIM_FACTOR, read_solution, replay

    from .loader import parse_scenario
    from .output import note_input

    folder = Path(folder)
    note_input(folder)  # no output may land on the run it replays
    for name in ("scenario.json", "solution.csv"):
        if not (folder / name).is_file():
            raise ScenarioError(f"{folder}: {name}: missing (a folder written by "
                                "'atvsteer optimize' or by 'atvsteer compare' per layout)")
    where = folder / "scenario.json"
    try:
        data = json.loads(where.read_bytes().decode("utf-8"))
    except (OSError, ValueError) as err:  # UnicodeDecodeError and JSONDecodeError too
        raise ScenarioError(f"{where}: cannot read it as JSON ({' '.join(str(err).split())})"
                            ) from None
    if not isinstance(data, dict):
        raise ScenarioError(f"{where}: a scenario is a JSON object of tables, not "
                            f"{type(data).__name__}")
    try:
        s = parse_scenario(data, str(where))
    except ScenarioError as err:
        raise ScenarioError(f"{where}: {err}") from None
    problem, tr, _ = problem_from_scenario(s, check=False)
    model = build_model(problem.vehicle)
    try:
        columns = read_solution(folder / "solution.csv", problem, model, tr)
    except TableError as err:
        raise ScenarioError(f"{err} (the solution of the {problem.layout_name!r} layout "
                            f"of {where.name})") from None
    run = replay(columns, problem, model, RESIM_FACTOR * tr.substeps)
    return s, problem, columns, run
