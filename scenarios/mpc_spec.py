"""The ``[mpc]``, ``[estimator]`` and ``[disturbance]`` tables of a scenario, validated.

Read by ``atvsteer mpc`` (:mod:`.mpc_run`) and by ``atvsteer track`` (:mod:`.track_run`),
whose strategies gain the MPC (and its estimator) and whose plants the disturbance.
"""

from __future__ import annotations

import dataclasses
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, Strict

from atvsteer.closedloop.estimation import KINDS, EstimatorOptions
from atvsteer.closedloop.mpc import MpcOptions
from atvsteer.ocp.disturbance import NOISE_KEYS, OUTPUT_NOISE, Disturbance

from .errors import ScenarioError, validate_table
from .loader import Scenario, parse_scenario
from .ocp_run import patch_from_table

__all__ = ["MpcSpec", "DisturbanceSpec", "EstimatorSpec", "mpc_options", "estimator_options",
           "load_disturbance", "MHE_KEYS"]

_O: dict[str, Any] = {f.name: f.default for f in dataclasses.fields(MpcOptions)}
_F = ConfigDict(extra="forbid")
Pos = Annotated[float, Strict(), Field(gt=0, allow_inf_nan=False)]


class MpcSpec(BaseModel):
    """``[mpc]`` (see the module docstring; the bounds are :class:`~closedloop.mpc.MpcOptions`')."""

    model_config = _F
    mode: Literal["converged", "rti"] = _O["mode"]
    sample: Pos = _O["sample"]
    intervals: Annotated[int, Strict()] = _O["intervals"]
    horizon: Annotated[float, Field(ge=0, allow_inf_nan=False)] = _O["horizon"]
    max_iter: Annotated[int, Strict()] = _O["max_iter"]
    tol: Pos = _O["tol"]
    margin: Annotated[float, Field(ge=0, le=0.5, allow_inf_nan=False)] = _O["margin"]
    corridor_weight: Pos = _O["corridor_weight"]
    qp: str = _O["qp"]
    measurement_gain: Annotated[float, Field(gt=0, le=1, allow_inf_nan=False)] = \
        _O["measurement_gain"]


#: The largest standard deviation of each noise key (SI units; 1 where not listed).
NOISE_MAX = {"track_force": 1e4}

_E: dict[str, Any] = {f.name: f.default for f in dataclasses.fields(EstimatorOptions)
                      if f.default is not dataclasses.MISSING}
#: The keys only the MHE reads.
MHE_KEYS = ("horizon", "iterations", "qp")


class EstimatorSpec(BaseModel):
    """``[estimator]`` (:class:`~closedloop.estimation.EstimatorOptions` checks the values)."""

    model_config = _F
    kind: Literal[KINDS] = _E["kind"]  # type: ignore[valid-type]
    parameters: list[Annotated[str, Strict()]] = list(_E["parameters"])
    noise: dict[str, Annotated[float, Strict(), Field(allow_inf_nan=False)]] = {}
    process: dict[str, Annotated[float, Strict(), Field(allow_inf_nan=False)]] = {}
    prior_share: Annotated[float, Field(allow_inf_nan=False)] = _E["prior_share"]
    walk_share: Annotated[float, Field(allow_inf_nan=False)] = _E["walk_share"]
    walk: dict[str, Annotated[float, Strict(), Field(allow_inf_nan=False)]] = {}
    horizon: Annotated[int, Strict()] = _E["horizon"]
    iterations: Annotated[int, Strict()] = _E["iterations"]
    elements: Annotated[int, Strict()] = _E["elements"]
    qp: str = _E["qp"]


def estimator_options(s: Scenario) -> EstimatorOptions | None:
    """The scenario's ``[estimator]`` (None without the table), every value checked.

    Refused in one line: a key of the MHE's with ``kind = "ekf"``, an estimated
    parameter that is not in this vehicle's model (its terrain model's keys only), a
    standard deviation of zero or below, an MHE window of zero, an ``[estimator]``
    beside ``mpc.measurement_gain`` (the fixed-gain observer it replaces) or without an
    ``[mpc]`` to serve.
    """
    from atvsteer.dynamics.model import parameter_names

    if s.doc.estimator is None:
        return None
    src = s.source
    if s.doc.mpc is None:
        raise ScenarioError(f"{src}: estimator: the MPC's estimator, and there is no [mpc]; "
                            "add one or remove it")
    if "measurement_gain" in s.doc.mpc:
        raise ScenarioError(f"{src}: mpc.measurement_gain: the fixed-gain observer, which "
                            "[estimator] replaces; remove one of them")
    spec = validate_table(EstimatorSpec, s.doc.estimator, src, "estimator")
    if spec.kind == "ekf":
        for key in MHE_KEYS:
            if key in spec.model_fields_set:
                raise ScenarioError(f"{src}: estimator.{key}: the MHE's; kind = 'ekf' does "
                                    "not use it")
    names = parameter_names(s.vehicle)
    for k, n in enumerate(spec.parameters):
        if n not in names:
            terrain = "soil" if s.vehicle.terrain.is_soil else "friction"
            own = [m for m in names if m.startswith("terrain.")]
            raise ScenarioError(f"{src}: estimator.parameters[{k}]: {n!r} is not a parameter "
                                f"of this vehicle's model (its {terrain} terrain has "
                                f"{', '.join(own)}; or front.mass, front.cg_height, ...)")
    try:
        return EstimatorOptions(**{**spec.model_dump(), "parameters": tuple(spec.parameters)})
    except ValueError as err:
        raise ScenarioError(f"{src}: estimator.{err}") from None


class DisturbanceSpec(BaseModel):
    """``[disturbance]`` (see the module docstring)."""

    model_config = _F
    seed: Annotated[int, Strict(), Field(ge=0)] = 0
    noise: dict[str, Annotated[float, Field(ge=0, allow_inf_nan=False)]] = {}
    patches: list[dict] = []


def mpc_options(s: Scenario, path_length: float) -> MpcOptions | None:
    """The scenario's ``[mpc]`` as :class:`~closedloop.mpc.MpcOptions` (None without the table).

    ``path_length`` (m): a ``horizon`` longer than the path is refused (it would preview
    past the path's end in every window; :func:`closedloop.mpc.check_horizon`).
    """
    from atvsteer.closedloop.mpc import check_horizon

    if s.doc.mpc is None:
        return None
    src = s.source
    spec = validate_table(MpcSpec, s.doc.mpc, src, "mpc")
    if spec.mode == "converged" and "qp" in spec.model_fields_set:
        raise ScenarioError(f"{src}: mpc.qp: the rti mode's QP solver; mode = 'converged' "
                            "solves each window with IPOPT and does not use it")
    try:
        # with an estimator the window starts from its estimate: no fixed-gain observer
        gain = {"measurement_gain": 1.0} if s.doc.estimator is not None else {}
        options = MpcOptions(**{**spec.model_dump(), **gain})
        check_horizon(options, path_length)
    except ValueError as err:
        raise ScenarioError(f"{src}: mpc.{err}") from None
    return options


def load_disturbance(s: Scenario, data: dict, nominal, path_length: float
                     ) -> Disturbance | None:
    """The scenario's ``[disturbance]`` (None without it), every value validated.

    ``nominal(key)``: the scenario's numeric value of a key (None: no such parameter);
    ``path_length`` (m): a patch that starts at or beyond the path's end is refused (it
    would act nowhere).
    """
    from atvsteer.studies.design import apply_point

    if s.doc.disturbance is None:
        return None
    src = s.source
    spec = validate_table(DisturbanceSpec, s.doc.disturbance, src, "disturbance")
    if "seed" in spec.model_fields_set and not spec.noise:
        raise ScenarioError(f"{src}: disturbance.seed: seeds the measurement noise, and "
                            "there is none (disturbance.noise); remove it or add noise")
    for k in spec.noise:
        if k not in NOISE_KEYS:
            raise ScenarioError(f"{src}: disturbance.noise.{k}: allowed are "
                                f"{', '.join(NOISE_KEYS)}")
        cap = NOISE_MAX.get(k, 1.0)
        if spec.noise[k] > cap:
            raise ScenarioError(f"{src}: disturbance.noise.{k}: Input should be less than or "
                                f"equal to {cap:g}, got {spec.noise[k]!r}")
        if k in OUTPUT_NOISE.values() and s.doc.estimator is None:
            raise ScenarioError(f"{src}: disturbance.noise.{k}: the noise of a sensor only "
                                "an estimator reads, and there is no [estimator]; remove it "
                                "or add one")
        if k in ("zeta", "zeta_rate") and not s.vehicle.joint_names:
            raise ScenarioError(f"{src}: disturbance.noise.{k}: the {s.vehicle.layout} "
                                "vehicle has no joint to measure")
    patches = []
    for i, raw in enumerate(spec.patches):
        where = f"{src}: disturbance.patches[{i}]"
        for k in raw:
            if k not in ("start", "end", "speed") and nominal(k) is None:
                raise ScenarioError(f"{where}.{k}: no numeric parameter of this vehicle "
                                    "(e.g. terrain.mu0, front.mass; speed: a factor on the "
                                    "track speeds)")
        patch = patch_from_table(raw, where)
        if patch.start >= path_length:
            raise ScenarioError(f"{where}: [{patch.start:g}, {patch.end:g}] m starts at or "
                                f"beyond the path's end ({path_length:.4g} m), so it acts "
                                "nowhere")
        values = patch.values
        scen = apply_point(data, {k: v for k, v in values.items() if k != "speed"})
        try:
            parse_scenario(scen, src)
        except ScenarioError as err:
            raise ScenarioError(f"disturbance.patches[{i}]: {err}") from None
        patches.append(patch)
    try:
        return Disturbance(tuple(patches), dict(spec.noise), spec.seed)
    except ValueError as err:
        raise ScenarioError(f"{src}: disturbance: {err}") from None
