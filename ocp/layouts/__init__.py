"""The optimal-steering layouts, each declared once, and their registry.

A layout is a :class:`LayoutSpec` subclass (see :mod:`.base` for what it declares),
registered by name with :func:`register`. A problem's layout is
``Problem.layout`` (a registered name), by default the one named as its vehicle's
layout: :class:`Articulated` (``articulated``), :class:`Single` (``single``),
:class:`Coupled` (``coupled``), :class:`Train` (``train``, three units). A new
layout is one module with one class and one
``register`` call; nothing else changes.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .articulated import Articulated, Train, zeta_for_curvature
from .base import Layout, LayoutSpec, Series, Variable, pursuit_curvature
from .options import (
    LAYOUT_OPTIONS,
    ArticulationOptions,
    CoupledOptions,
    NoOptions,
    SkidOptions,
)
from .skid import Coupled, Single, SkidSteering

if TYPE_CHECKING:
    from atvsteer.dynamics.model import Model

    from ..problem import Problem

__all__ = ["LAYOUTS", "LAYOUT_OPTIONS", "Layout", "LayoutSpec", "Series", "Variable",
           "Articulated", "Single", "Coupled", "Train", "SkidSteering", "register", "get_layout",
           "layout_for", "pursuit_curvature", "zeta_for_curvature", "option_owners",
           "NoOptions", "ArticulationOptions", "SkidOptions", "CoupledOptions"]

#: Registered layouts by name (registration order is the order of listings).
LAYOUTS: dict[str, LayoutSpec] = {}


def register(spec: LayoutSpec) -> LayoutSpec:
    """Register the layout ``spec`` under ``spec.name`` (replacing one of that name)."""
    if not spec.name or not spec.vehicle_layout:
        raise ValueError(f"{spec!r}: a layout needs a name and a vehicle_layout")
    unknown = set(spec.option_names) - set(LAYOUT_OPTIONS)
    if unknown:
        raise ValueError(f"{spec.name}: options {sorted(unknown)} are not layout options "
                         f"({', '.join(LAYOUT_OPTIONS)})")
    LAYOUTS[spec.name] = spec
    return spec


for _spec in (Articulated(), Single(), Coupled(), Train()):
    register(_spec)


def get_layout(name: str) -> LayoutSpec:
    """The registered layout ``name``; ValueError naming the registered ones."""
    try:
        return LAYOUTS[name]
    except KeyError:
        raise ValueError(f"layout {name!r}: registered are {', '.join(LAYOUTS)}") from None


def option_owners(option: str) -> list[str]:
    """The registered layouts that accept the Problem option ``option``."""
    return [n for n, s in LAYOUTS.items() if option in s.option_names]


def layout_for(problem: Problem, model: Model) -> Layout:
    """The :class:`Layout` of ``problem`` on ``model`` (bounds from the problem)."""
    return problem.spec.variables(problem, model)
