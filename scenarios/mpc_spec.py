"""The ``[mpc]`` and ``[disturbance]`` tables of a scenario, validated (see :mod:`.mpc_run`).

Read by ``atvsteer mpc`` (:mod:`.mpc_run`) and by ``atvsteer track`` (:mod:`.track_run`),
whose strategies gain the MPC and whose plants the disturbance.
"""

from __future__ import annotations

import dataclasses
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, Strict

from atvsteer.closedloop.mpc import MpcOptions
from atvsteer.ocp.disturbance import NOISE_KEYS, Disturbance

from .errors import ScenarioError, validate_table
from .loader import Scenario, parse_scenario
from .ocp_run import patch_from_table

__all__ = ["MpcSpec", "DisturbanceSpec", "mpc_options", "load_disturbance"]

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


class DisturbanceSpec(BaseModel):
    """``[disturbance]`` (see the module docstring)."""

    model_config = _F
    seed: Annotated[int, Strict(), Field(ge=0)] = 0
    noise: dict[str, Annotated[float, Field(ge=0, le=1.0, allow_inf_nan=False)]] = {}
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
        options = MpcOptions(**spec.model_dump())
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
