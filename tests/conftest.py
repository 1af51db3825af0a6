"""Shared problem factories: models of each layout, random states, CLI runner."""

import functools

import numpy as np
import pytest

from atvsteer.dynamics import build_model, vehicle_from_preset


def pytest_addoption(parser):
    parser.addoption("--runslow", action="store_true", default=False, help="run slow tests")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--runslow"):
        return
    skip = pytest.mark.skip(reason="slow: run with --runslow")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(autouse=True, scope="session")
def _compiled_stage_cache(tmp_path_factory):
    """One fresh cache of compiled stage code for the whole test session.

    So the tests never read or fill the user's cache, and each structure is compiled
    once per session (subprocesses inherit the variables): the xdist workers share the
    cache (libraries are written under temporary names and renamed into place, so a
    worker never loads another's half-written file). No background builds: a
    session runs most structures once, so the optimised libraries and the simulator's
    code it would build in the background (about 40 builds) would only take the second
    core from the tests; the quick stage libraries are still compiled and used, and
    tests/test_compiled.py and tests/test_modelcode.py turn the background builds on
    to test them.
    """
    import os

    from atvsteer.dynamics.codegen import BACKGROUND_ENV
    from atvsteer.ocp.compiled import CACHE_ENV

    old = {k: os.environ.get(k) for k in (CACHE_ENV, BACKGROUND_ENV)}
    if os.environ.get("PYTEST_XDIST_WORKER"):  # the session's folder, above the worker's
        cache = tmp_path_factory.getbasetemp().parent / "stage_cache"
        cache.mkdir(exist_ok=True)
    else:
        cache = tmp_path_factory.mktemp("stage_cache")
    os.environ[CACHE_ENV] = str(cache)
    os.environ[BACKGROUND_ENV] = "0"
    yield
    for k, v in old.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


@pytest.fixture(scope="session")
def full():
    """The full-size articulated vehicle (the paper's Table 1)."""
    return vehicle_from_preset("full_size", "articulated")


def lane_change_optimum(intervals: int):
    """The full-size lane change's problem, model and optimum at ``intervals`` intervals.

    (problem, transcription, model, optimum); the solve must succeed.
    """
    import tomllib

    from texts import ocp_lane_change

    from atvsteer.ocp.solver import solve
    from atvsteer.scenarios.loader import parse_scenario
    from atvsteer.scenarios.ocp_run import problem_from_scenario

    s = parse_scenario(tomllib.loads(ocp_lane_change(intervals)), "lane")
    pr, tr, _ = problem_from_scenario(s)
    model = build_model(s.vehicle)
    nom = solve(pr, tr, model=model)
    assert nom.success, nom.summary.status
    return pr, tr, model, nom


@functools.cache
def model_for(preset="scale_model", layout="articulated", **overrides):
    """A cached model; overrides are (section, ((key, value), ...)) pairs."""
    kw = {sec: dict(vals) for sec, vals in overrides.items()}
    return build_model(vehicle_from_preset(preset, layout, **kw))


#: Layout variants covering every drive mode and the inter-unit split.
VARIANTS = {
    "articulated": dict(layout="articulated"),
    "articulated_split": dict(layout="articulated",
                              vehicle=(("inter_unit", "split"), ("torque_split", 0.6))),
    "coupled_towed": dict(layout="coupled"),
    "coupled_driven": dict(layout="coupled", rear=(("drive", "differential"),)),
    "coupled_tracks": dict(layout="coupled", rear=(("drive", "tracks"),)),
    "single": dict(layout="single"),
}


@pytest.fixture(params=sorted(VARIANTS))
def variant_model(request):
    kw = dict(VARIANTS[request.param])
    return model_for("scale_model", **kw)


def random_point(model, rng, speed=0.2):
    """A random but plausible (x, z, u) for ``model``."""
    x = np.zeros(model.nx)
    x[0:3] = rng.normal(size=3)
    x[3] = speed * (1 + 0.3 * rng.normal())
    x[4] = 0.05 * speed * rng.normal()
    x[5] = 0.3 * rng.normal()
    if model.nx == 8:
        x[6] = 0.5 * rng.normal()
        x[7] = 0.1 * rng.normal()
    z = np.array(model.z_guess(x, model.default_inputs(speed), model.p_value())).ravel()
    z = z + 0.02 * speed * rng.normal(size=z.shape)
    u = model.default_inputs(speed)
    for k, name in enumerate(model.input_names):
        if name == "steer_rate":
            u[k] = 0.1 * rng.normal()
        elif name.startswith("bias"):
            u[k] = 0.05 * rng.normal()
        elif name.startswith("vt_"):
            u[k] = speed * (1 + 0.1 * rng.normal())
    return x, z, u


def assert_power_balance(y: dict) -> None:
    """The exact power balance of docs/model.md section 7 at outputs ``y`` (name -> value).

    d(KE)/dt + d(PE)/dt = sum (F_j - F_f) V_tj - P_slip + sum R_j u_j + M d(zeta)/dt, to
    1e-9 of the terms' magnitudes, and P_slip >= 0 (PE: the potential energy on ground that
    is not level, section 4a; none on level ground).
    """
    steer = y.get("steer_power", 0.0)
    # ground that is not level (docs/model.md section 4a): the potential energy's rate
    pe = y.get("potential_energy_rate", 0.0)
    rhs = y["net_sprocket_power"] - y["slip_power"] + y["resist_power"] + steer
    scale = (abs(y["net_sprocket_power"]) + y["slip_power"] + abs(y["resist_power"])
             + abs(steer) + abs(pe))
    assert abs(y["kinetic_energy_rate"] + pe - rhs) <= 1e-9 * scale
    assert y["slip_power"] >= 0


@pytest.fixture
def rng():
    return np.random.default_rng(1234)
