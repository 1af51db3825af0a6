"""atvsteer: steering design of articulated, tow-pin coupled and single tracked vehicles.

The plane-motion model of Watanabe & Kitano (1986) in CasADi (``docs/model.md`` states
it), its simulation, steady turns and linearised steering response
(:mod:`atvsteer.dynamics`), optimal steering by direct multiple shooting, layout
comparisons and mission design (:mod:`atvsteer.ocp`), closed-loop steering (tracking,
MPC, robust profiles: :mod:`atvsteer.closedloop`), design studies
(:mod:`atvsteer.studies`), and scenario files with the ``atvsteer`` command
(:mod:`atvsteer.scenarios`).

The names below are the API, importable from here; each is loaded from its subpackage
on first use, so ``import atvsteer`` itself is quick and loads neither matplotlib nor
python-control::

    import atvsteer as atv
    v = atv.vehicle_from_preset("scale_model", "articulated")
    m = atv.build_model(v)
    run = atv.simulate(m, atv.ramp_hold(m, 0.2, 0.0628), 15.0, 0.05)
"""

from __future__ import annotations

import importlib
from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("atvsteer")
except PackageNotFoundError:  # run from a source tree that is not installed
    __version__ = "unknown"

#: Where each name of the API lives.
_API = {
    "dynamics": ("Vehicle", "UnitParams", "JointParams", "TerrainParams", "SmoothingParams",
                 "PRESETS", "ASSUMED", "vehicle_from_preset", "Model", "build_model",
                 "Program", "constant", "ramp_hold", "track_ramp", "SimResult", "simulate",
                 "simulate_zoh", "SteadySolver", "SteadyPoint", "linearize", "modes",
                 "steering_tf", "response_sweep", "operating_point"),
    "ocp": ("Path", "from_segments", "lane_change", "straight", "arc", "turn",
            "from_waypoints", "Problem", "MultipleShooting", "OcpResult", "solve",
            "run_baseline", "PurePursuit", "compare", "Comparison",
            "SolveOptions", "LayoutSpec", "ArticulationOptions", "SkidOptions",
            "CoupledOptions", "register", "Disturbance", "Patch"),
    "closedloop": ("plan_and_track", "track", "Reference", "LqrWeights", "MpcOptions",
                   "plan_and_mpc", "run_mpc", "RobustOptions", "robust_profile",
                   "trade_curve"),
    "studies": ("Design", "Store", "run_study", "run_study_dask", "MonteCarlo"),
    "scenarios": ("load_scenario", "load_study", "study_tasks", "run_study_folder",
                  "run_point"),
}
_WHERE = {name: sub for sub, names in _API.items() for name in names}

__all__ = ["__version__", "dynamics", "ocp", "closedloop", "scenarios", "studies", *_WHERE]


def __getattr__(name: str):
    """Load ``name`` from its subpackage on first use (PEP 562)."""
    if name in ("dynamics", "ocp", "closedloop", "scenarios", "studies"):
        return importlib.import_module(f"{__name__}.{name}")
    if name in _WHERE:
        value = getattr(importlib.import_module(f"{__name__}.{_WHERE[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
